//! Command line: clap definitions only; the work is in the library.

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// samd-opt designs semi-active magnetic dampers (SAMD) for flexible rotors:
/// it builds the finite element model of the rotor from a TOML problem file,
/// finds its critical speeds, computes the unbalance response and evaluates
/// damper designs.
///
/// Example: samd-opt run problems/lp_rotor.toml
#[derive(Debug, Parser)]
#[command(name = "samd-opt", version, about, long_about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// Print nothing but errors.
    #[arg(long, global = true)]
    pub quiet: bool,
    /// How to print results on stdout.
    #[arg(long, global = true, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Continue an interrupted optimize, pareto, transient or run from the
    /// work it kept in OUT/.checkpoint; the result is the same as an
    /// uninterrupted run's. Give the same command and input as before.
    #[arg(long, global = true)]
    pub resume: bool,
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
#[derive(Debug, Subcommand)]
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
    /// Campbell diagram and critical speeds (baseline and hand design);
    /// writes campbell*.csv.
    ///
    /// Example: samd-opt campbell problems/lp_rotor.toml --out /tmp/lp
    Campbell {
        /// Problem file.
        file: PathBuf,
        /// Output folder (default results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Unbalance response sweeps per case (baseline and hand design);
    /// writes response_<case>.csv.
    ///
    /// Example: samd-opt response problems/lp_rotor.toml
    Response {
        /// Problem file.
        file: PathBuf,
        /// Output folder (default results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Optimise the dampers at the problem's power budget: minimise the
    /// largest disk orbit over the band and the unbalance cases, subject to
    /// the pole/zero rules, the budget, stability and the physical limits.
    ///
    /// Example: samd-opt optimize problems/lp_rotor.toml
    Optimize {
        /// Problem file.
        file: PathBuf,
        /// Output folder (default results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// The Pareto fronts of peak response against total power, with and
    /// without the paper's pole/zero rules; writes pareto.csv and pareto.json.
    ///
    /// Example: samd-opt pareto problems/lp_rotor.toml
    Pareto {
        /// Problem file.
        file: PathBuf,
        /// Output folder (default results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Nonlinear transient response (Wilson-theta, Hertz ball bearings,
    /// gravity, damper states), from the static equilibrium, at constant
    /// speed or in a run-up; writes transient.json, the time histories
    /// (CSV) and a chart.
    ///
    /// Example: samd-opt transient problems/lp_rotor.toml --speed-rpm 2680 --duration-s 1
    ///
    /// Example: samd-opt transient problems/lp_rotor.toml --run-up 1500:5000 --duration-s 4 --design hand
    Transient {
        /// Problem file.
        file: PathBuf,
        /// Constant speed (rpm).
        #[arg(long, conflicts_with = "run_up")]
        speed_rpm: Option<f64>,
        /// Linear run-up FROM:TO (rpm) over the duration.
        #[arg(long, conflicts_with = "speed_table")]
        run_up: Option<String>,
        /// Speed table T:RPM,T:RPM,... (s, rpm), linear between points.
        #[arg(long, conflicts_with = "speed_rpm")]
        speed_table: Option<String>,
        /// Start at rest at the centre instead of the static equilibrium.
        #[arg(long)]
        from_rest: bool,
        /// Simulated time (s).
        #[arg(long, default_value_t = 1.0)]
        duration_s: f64,
        /// Time step (s).
        #[arg(long, default_value_t = 1e-4)]
        dt_s: f64,
        /// Unbalance case (default: the first in the file).
        #[arg(long)]
        case: Option<String>,
        /// Dampers: none, hand, or optimized (runs the optimiser first).
        #[arg(long, default_value = "none")]
        design: String,
        /// Output folder (default results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Read a rotor saved by ROSS (ross.Rotor.save, TOML or JSON) and write
    /// it as a samd-opt problem file, with a header saying where it came
    /// from and what was assumed. Any command also reads a ROSS file directly.
    ///
    /// Example: samd-opt import-ross rotor.toml --out problems/rotor.toml
    ImportRoss {
        /// ROSS rotor file (.toml or .json).
        file: PathBuf,
        /// Problem file to write (default problems/<name>.toml).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Operating band FROM:TO (rpm); ROSS saves none (default: the
        /// rotor's min_w..max_w, else the coefficient tables' range).
        #[arg(long)]
        band_rpm: Option<String>,
        /// Eccentricity on every disk (um) for the unbalance case (default 10).
        #[arg(long)]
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
    /// the Pareto fronts, nonlinear transient checks; writes summary.json,
    /// the tables, the charts and report.html to results/<name>/ (or --out).
    ///
    /// Example: samd-opt run problems/lp_rotor.toml
    Run {
        /// Problem file.
        file: PathBuf,
        /// Output folder (default results/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}
