//! Command line: clap definitions only; the work is in the library.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// `--version`: the version and the commit it was built from.
const VERSION: &str = concat!(
    env!("CARGO_PKG_VERSION"),
    " (commit ",
    env!("SAMD_OPT_COMMIT"),
    ")"
);

/// Which chart files to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum ChartChoice {
    /// SVG, inlined in report.html (what the report needs).
    #[default]
    Svg,
    /// PNG, linked from report.html.
    Png,
    /// SVG and PNG.
    Both,
    /// No charts (report.html has the tables only).
    None,
}

/// samd-opt designs semi-active magnetic dampers (SAMD) for flexible rotors:
/// it builds the finite element model of the rotor from a TOML problem file,
/// finds its critical speeds, computes the unbalance response and evaluates
/// damper designs.
///
/// Example: samd-opt run problems/lp_rotor.toml
#[derive(Debug, Parser)]
#[command(name = "samd-opt", version = VERSION, about, long_about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// Worker threads, 1 or more (default: all cores). Results do not
    /// depend on it.
    #[arg(long, global = true, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub threads: Option<usize>,
    /// Print nothing but errors.
    #[arg(long, global = true)]
    pub quiet: bool,
    /// How to print results on stdout.
    #[arg(long, global = true, value_enum, default_value_t = Format::Text)]
    pub format: Format,
}

/// Where a command writes, and which chart files.
#[derive(Debug, Clone, Args)]
pub struct Output {
    /// Output folder (default: see above). A folder that holds a richer
    /// run, or another command's results, is refused.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Chart files to write.
    #[arg(long, value_enum, default_value_t = ChartChoice::Svg)]
    pub charts: ChartChoice,
}

/// Where a long command writes, and whether it continues kept work.
#[derive(Debug, Clone, Args)]
pub struct Keep {
    /// Output folder and charts.
    #[command(flatten)]
    pub output: Output,
    /// Continue an interrupted run from the work it kept in
    /// OUT/.checkpoint; the result is the same as an uninterrupted run's.
    /// Give the same command and input as before.
    #[arg(long)]
    pub resume: bool,
}

/// The integration scheme of a transient run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SchemeChoice {
    /// Wilson-theta, theta 1.4 (the source paper's): its numerical damping
    /// and period error read run-ups low at 1e-4 s (lp_rotor's profile:
    /// 2 %).
    WilsonTheta,
    /// Generalised-alpha, spectral radius 0.8 at infinite frequency
    /// (Chung and Hulbert), run's for its transient checks and run-ups:
    /// second order, its dissipation confined to the high frequencies.
    GeneralisedAlpha,
}

impl SchemeChoice {
    /// The scheme with its parameter.
    pub fn scheme(self) -> samd_opt::analysis::transient::Scheme {
        use samd_opt::analysis::transient::Scheme;
        match self {
            SchemeChoice::WilsonTheta => Scheme::WilsonTheta(1.4),
            SchemeChoice::GeneralisedAlpha => samd_opt::study::run_up::RUN_UP_SCHEME,
        }
    }
}

/// The dampers of a transient run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DesignChoice {
    /// No dampers (the baseline; also "none").
    #[value(alias = "none")]
    Baseline,
    /// The file's hand design.
    Hand,
    /// The optimiser's design (runs the optimiser first).
    Optimized,
    /// The run-up optimiser's design with its semi-active windows (runs
    /// both optimisers first; the file needs a [run_up]).
    OptimizedRunUp,
}

/// What the optimiser minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ObjectiveChoice {
    /// The linear steady-state band peak (the dampers always on).
    Steady,
    /// The nonlinear run-up peak over the file's [run_up] profile, the
    /// windows chosen too (after the steady optimum, from it).
    RunUp,
}

/// A speed range FROM:TO (rpm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpmRange {
    /// First speed (rpm).
    pub from: f64,
    /// Last speed (rpm).
    pub to: f64,
}

fn pair(s: &str) -> Option<(f64, f64)> {
    let (a, b) = s.split_once(':')?;
    let (a, b) = (a.trim().parse::<f64>().ok()?, b.trim().parse::<f64>().ok()?);
    (a.is_finite() && b.is_finite()).then_some((a, b))
}

/// A run-up (or run-down) FROM:TO, both speeds >= 0.
pub fn run_up(s: &str) -> Result<RpmRange, String> {
    pair(s)
        .filter(|&(a, b)| a >= 0.0 && b >= 0.0)
        .map(|(from, to)| RpmRange { from, to })
        .ok_or_else(|| "give FROM:TO in rpm, both >= 0, e.g. 1500:5000".into())
}

/// An operating band FROM:TO, 0 <= FROM < TO.
pub fn band(s: &str) -> Result<RpmRange, String> {
    pair(s)
        .filter(|&(a, b)| a >= 0.0 && b > a)
        .map(|(from, to)| RpmRange { from, to })
        .ok_or_else(|| "give FROM:TO in rpm, FROM < TO, e.g. 3000:9000".into())
}

/// A speed table: `(time s, speed rpm)` pairs, times increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedTable(pub Vec<(f64, f64)>);

/// A speed table T:RPM,T:RPM,... (times may be negative; speeds >= 0).
pub fn speed_table(s: &str) -> Result<SpeedTable, String> {
    let mut table: Vec<(f64, f64)> = Vec::new();
    for item in s.split(',') {
        match pair(item) {
            Some((t, r)) if r >= 0.0 && table.last().is_none_or(|p| t > p.0) => table.push((t, r)),
            _ => {
                return Err(
                    "give T:RPM pairs with times increasing and speeds >= 0, e.g. 0:1500,2:5000"
                        .into(),
                )
            }
        }
    }
    Ok(SpeedTable(table))
}

/// A length or amplitude >= 0.
pub fn non_negative(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v >= 0.0)
        .ok_or_else(|| "give a finite value >= 0".into())
}

/// Output format of what is printed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// For people.
    Text,
    /// For scripts.
    Json,
}

/// Subcommands.
#[derive(Debug, Clone, Subcommand)]
pub enum Command {
    /// Validate a problem file and print the model: nodes, elements, DOFs,
    /// masses, inertias, and each bearing's linear stiffness and its origin.
    ///
    /// Example: samd-opt check problems/lp_rotor.toml
    Check {
        /// Problem file.
        file: PathBuf,
    },
    /// Run the paper's analytic damper design (section 3.2) on the file's
    /// hand designs and print every derived quantity with the exact
    /// equivalent damping at the band edges and critical speeds.
    ///
    /// Example: samd-opt design problems/lp_rotor.toml
    Design {
        /// Problem file.
        file: PathBuf,
    },
    /// Campbell diagram, critical speeds, stability and mode shapes of the
    /// baseline and the hand design (no unbalance response). Writes to
    /// results/<name>-campbell/: campbell.csv, campbell_hand.csv, the
    /// Campbell, mode-shape and damper charts, summary.json, report.html,
    /// manifest.json, timings.json.
    ///
    /// Example: samd-opt campbell problems/lp_rotor.toml --out /tmp/lp
    Campbell {
        /// Problem file.
        file: PathBuf,
        /// Output folder and charts.
        #[command(flatten)]
        output: Output,
    },
    /// What campbell does, and the unbalance response of every case.
    /// Writes to results/<name>-response/: campbell*.csv,
    /// response_<case>.csv, the Campbell, response, support-orbit,
    /// mode-shape and damper charts, summary.json, report.html,
    /// manifest.json, timings.json.
    ///
    /// Example: samd-opt response problems/lp_rotor.toml
    Response {
        /// Problem file.
        file: PathBuf,
        /// Output folder and charts.
        #[command(flatten)]
        output: Output,
    },
    /// Optimise the dampers at the problem's power budget: minimise the
    /// largest disk orbit over the band and the unbalance cases, subject to
    /// the pole/zero rules, the budget, stability and the physical limits.
    /// Writes what response writes, for the optimised design too, to
    /// results/<name>-optimize/.
    ///
    /// Example: samd-opt optimize problems/lp_rotor.toml
    Optimize {
        /// Problem file.
        file: PathBuf,
        /// What to minimise (default: the file's [design] objective).
        #[arg(long, value_enum)]
        objective: Option<ObjectiveChoice>,
        /// Also minimise the worst case over the file's [[uncertain]]
        /// tolerances (default: the file's [design] robust).
        #[arg(long)]
        robust: bool,
        /// Output folder and resumption.
        #[command(flatten)]
        keep: Keep,
    },
    /// The Pareto fronts of peak response against total power, with and
    /// without the paper's pole/zero rules. Writes what optimize writes and
    /// pareto.csv, pareto.json and the Pareto chart, to
    /// results/<name>-pareto/.
    ///
    /// Example: samd-opt pareto problems/lp_rotor.toml
    Pareto {
        /// Problem file.
        file: PathBuf,
        /// Output folder and resumption.
        #[command(flatten)]
        keep: Keep,
    },
    /// Nonlinear transient response (Wilson-theta or generalised-alpha,
    /// Hertz ball bearings, gravity, damper states), from the static equilibrium, at constant
    /// speed or in a run-up. Writes to results/<name>-transient/:
    /// transient.json (with, at constant speed, whether the run reached its
    /// steady state), the time history transient_<design>_constant_<rpm>_rpm.csv
    /// or transient_<design>_run_up.csv, its chart, manifest.json,
    /// timings.json. run's check at the first forward critical speed is
    /// --speed-rpm 2820.3 --case couple --scheme generalised-alpha --dt-s
    /// 1.25e-4 for lp_rotor (its duration, five time constants of the mode,
    /// is the default).
    ///
    /// Example: samd-opt transient problems/lp_rotor.toml --speed-rpm 2820.3 --case couple --scheme generalised-alpha --dt-s 1.25e-4
    ///
    /// Example: samd-opt transient problems/lp_rotor.toml --run-up 1500:5000 --duration-s 4 --design hand
    #[command(allow_negative_numbers = true)]
    Transient {
        /// Problem file.
        file: PathBuf,
        /// Constant speed (rpm).
        #[arg(long, conflicts_with = "run_up", value_parser = non_negative)]
        speed_rpm: Option<f64>,
        /// Linear run-up FROM:TO (rpm) over the duration.
        #[arg(long, conflicts_with = "speed_table", value_parser = run_up, allow_hyphen_values = true, value_name = "FROM:TO")]
        run_up: Option<RpmRange>,
        /// Speed table T:RPM,T:RPM,... (s, rpm), linear between points.
        #[arg(long, conflicts_with = "speed_rpm", value_parser = speed_table, allow_hyphen_values = true, value_name = "T:RPM,...")]
        speed_table: Option<SpeedTable>,
        /// Start at rest at the centre instead of the static equilibrium.
        #[arg(long)]
        from_rest: bool,
        /// Simulated time (s). Default: at constant speed, five time
        /// constants 1/(zeta w) of the design's forward mode nearest the
        /// speed (0.5 to 20 s), so that the run reaches its steady state
        /// (transient.json says whether it did); a run-up 1 s.
        #[arg(long)]
        duration_s: Option<f64>,
        /// Time step (s). The run is made again at half this step and
        /// from a cage angle 1 mrad further, beside it (in parallel), and
        /// transient.json's `step_check` says whether the halving moved its
        /// figure by more than 5 % or twice what the perturbation did (not
        /// converged in the step: set a smaller one). A halving sees a
        /// step error only in its asymptotic range: fast run-ups on
        /// Wilson-theta can read several % low at 1e-4 s while a halving
        /// moves them less (see --scheme).
        #[arg(long, default_value_t = 1e-4)]
        dt_s: f64,
        /// Integration scheme. On lp_rotor run up at 1200-1500 rpm/s,
        /// against generalised-alpha at 2.5e-5 s: Wilson-theta at 1e-4 s
        /// reads 6-7 % low, generalised-alpha at 1e-4 s 0.7-2.3 %; at
        /// run's 500 rpm/s Wilson-theta reads 1.7 % low. run's transient
        /// checks take generalised-alpha (spectral radius 0.8) at 1.25e-4 s
        /// at constant speed, at [run_up] dt_s in the run-up.
        #[arg(long, value_enum, default_value_t = SchemeChoice::WilsonTheta)]
        scheme: SchemeChoice,
        /// Leave out the runs of the step check (a quarter of the work;
        /// the figures' step error then goes unchecked).
        #[arg(long)]
        no_step_check: bool,
        /// Unbalance case (default: the first in the file).
        #[arg(long)]
        case: Option<String>,
        /// Dampers.
        #[arg(long, value_enum, default_value_t = DesignChoice::Baseline)]
        design: DesignChoice,
        /// Output folder and resumption.
        #[command(flatten)]
        keep: Keep,
    },
    /// Read a rotor saved by ROSS (ross.Rotor.save, TOML or JSON) and write
    /// it as a samd-opt problem file, with a header saying where it came
    /// from and what was assumed. Any command also reads a ROSS file directly.
    ///
    /// Example: samd-opt import-ross rotor.toml --out problems/rotor.toml
    #[command(allow_negative_numbers = true)]
    ImportRoss {
        /// ROSS rotor file (.toml or .json).
        file: PathBuf,
        /// Problem file to write (default problems/<name>.toml).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Operating band FROM:TO (rpm); ROSS saves none (default: the
        /// rotor's min_w..max_w, else the coefficient tables' range).
        #[arg(long, value_parser = band, allow_hyphen_values = true, value_name = "FROM:TO")]
        band_rpm: Option<RpmRange>,
        /// Eccentricity on every disk (um) for the unbalance case (default 10).
        #[arg(long, value_parser = non_negative)]
        eccentricity_um: Option<f64>,
    },
    /// Write a problem as a ROSS rotor file, loadable by ross.Rotor.load.
    ///
    /// Example: samd-opt export-ross problems/lp_rotor.toml --out lp_rotor_ross.toml --without-dampers
    ExportRoss {
        /// Problem file.
        file: PathBuf,
        /// ROSS file to write (default <name>_ross.toml).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Leave the dampers out (ROSS has no semi-active magnetic damper).
        #[arg(long)]
        without_dampers: bool,
    },
    /// The whole job: model, Campbell diagram, critical speeds, unbalance
    /// response of the baseline, the hand design and the optimised design,
    /// the Pareto fronts, nonlinear transient checks. Writes to
    /// results/<name>/: summary.json (the verdict's facts under
    /// "findings"), report.html (the verdict first), campbell*.csv,
    /// response_<case>.csv, pareto.csv, pareto.json, transient_*.csv, the
    /// charts, manifest.json, timings.json.
    ///
    /// Example: samd-opt run problems/lp_rotor.toml
    Run {
        /// Problem file.
        file: PathBuf,
        /// Output folder and resumption.
        #[command(flatten)]
        keep: Keep,
    },
}

impl Command {
    /// The command as its kept work is stamped with: every argument but
    /// `--resume` and `--charts`, so that the resumed command matches the
    /// interrupted one.
    pub fn stamp(&self) -> String {
        let mut c = self.clone();
        if let Command::Optimize { keep, .. }
        | Command::Pareto { keep, .. }
        | Command::Transient { keep, .. }
        | Command::Run { keep, .. } = &mut c
        {
            keep.resume = false;
            keep.output.charts = ChartChoice::Svg;
        }
        format!("{c:?}")
    }
}
