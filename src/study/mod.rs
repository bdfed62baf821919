//! The study of a problem, and the executor of its long jobs: the model and
//! its static equilibrium, the linear analyses of each design (baseline,
//! hand, optimised), the optimiser and the Pareto fronts, and the nonlinear
//! transient checks. Its results are plain data (they derive `Serialize`)
//! for the report, which only formats them.
//!
//! - `linear`: one design's Campbell diagram, critical speeds, verdict,
//!   unbalance response and damper tables;
//! - `optimisation`: the optimiser's executor (starts kept, fronts sequenced);
//! - `transient_run`: one transient run and its reduction, and the checks;
//! - `mechanisms`: a constant-speed check's difference from the linear
//!   steady state, bearing model by bearing model;
//! - `transient`: the transient executor (snapshots, cancellation, resume);
//! - `schedule`: each design's transient work as soon as the design is
//!   known, beside the optimisers;
//! - `work`: what a long job runs with, and the names of kept work;
//! - `findings`: what decides the design, for the verdict;
//! - `observe`: progress.

pub mod findings;
pub mod linear;
pub mod mechanisms;
pub mod observe;
pub mod optimisation;
pub mod robust;
pub mod run_up;
mod schedule;
mod shared_run;
pub mod transient;
pub mod transient_run;
pub mod work;

pub use crate::analysis::campbell::{Branch, Campbell, CriticalSpeed};
pub use crate::analysis::modal::{EigenAccuracy, NaturalFrequencies, Whirl};
pub use crate::analysis::shape::ModeShape;
pub use crate::analysis::spectrum::Line;
pub use crate::analysis::statics::{BearingStiffness, StaticEquilibrium, StiffnessSource};
pub use crate::analysis::transient::{Channel, History, Limit, Outcome, Quantity, Stop};
pub use crate::analysis::unbalance::{Peak, ResponsePoint, Sweep};
pub use crate::model::tolerance::Distribution;
pub use crate::model::Axis;
pub use crate::optimise::slp::Termination;
pub use crate::optimise::{
    DesignSpec, LeastPowerPoint, LocalOptimum, Optimum, ParetoFold, ParetoPoint,
};
pub use findings::{Findings, SupportOrbitCurve};
pub use linear::{CEq, DamperReport};
use observe::Stage;
pub use observe::{Observer, Silent};
pub use optimisation::{FoldBranch, FoldDamper, FoldReport, Optimisation, VIOLATED};
pub use transient_run::{DiskFigures, Spectrogram, TransientJob, TransientReport};
pub use work::{Front, TransientKey, Work};

use crate::analysis::modal::{modes_at, ModalResult};
use crate::analysis::statics::linearise_bearings;
use crate::analysis::LinearSystem;
use crate::checkpoint::{Cancel, Store};
use crate::damper::{DamperDesign, FittedDamper};
use crate::error::{AnalysisError, StudyError};
use crate::input::{Problem, Source};
use crate::model::Model;
use crate::units::rad_s_to_rpm;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The modal analyses find the full model's eigenvalues with `|lambda|`
/// up to 2 pi times this (estimates from the undamped modes below it plus
/// static corrections, each refined on the full model); the harmonic
/// response always uses the full model.
pub const MODAL_CUTOFF_HZ: f64 = 3000.0;

/// Which damper configuration a result is of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub enum DesignKind {
    /// No dampers.
    #[serde(rename = "baseline")]
    Baseline,
    /// The file's hand design.
    #[serde(rename = "hand")]
    Hand,
    /// The optimiser's design.
    #[serde(rename = "optimized")]
    Optimised,
    /// The optimiser's design for the run-up, with its windows.
    #[serde(rename = "optimized_run_up")]
    OptimisedRunUp,
    /// The robust optimiser's design: the worst case over the tolerances.
    #[serde(rename = "robust")]
    Robust,
}

impl DesignKind {
    /// The name in tables, file names and summary.json.
    pub fn label(self) -> &'static str {
        match self {
            DesignKind::Baseline => "baseline",
            DesignKind::Hand => "hand",
            DesignKind::Optimised => "optimized",
            DesignKind::OptimisedRunUp => "optimized_run_up",
            DesignKind::Robust => "robust",
        }
    }
}

impl fmt::Display for DesignKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

/// What a study runs beyond the linear analyses of each design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Plan {
    /// The modal analyses of the baseline and the hand design: Campbell
    /// diagrams, critical speeds, stability, damper tables; no unbalance sweep.
    Campbell,
    /// Those and the unbalance response.
    Linear,
    /// Those and the optimiser at the problem's budget.
    Optimise,
    /// Those and the Pareto fronts.
    Pareto,
    /// Everything, with the transient checks.
    Full,
}

impl Plan {
    /// Whether the unbalance response is swept.
    pub fn sweeps(self) -> bool {
        !matches!(self, Plan::Campbell)
    }
    /// Whether the optimiser runs.
    pub fn optimises(self) -> bool {
        !matches!(self, Plan::Campbell | Plan::Linear)
    }
    /// Whether the fronts run.
    pub fn fronts(self) -> bool {
        matches!(self, Plan::Pareto | Plan::Full)
    }
    /// Whether the transient checks run.
    pub fn transients(self) -> bool {
        matches!(self, Plan::Full)
    }
    /// Whether the run-up study runs for `problem`: with everything, or
    /// with the optimiser when the design is judged on the run-up.
    pub fn runs_up(self, problem: &Problem) -> bool {
        problem.run_up.is_some()
            && match self {
                Plan::Full => true,
                Plan::Optimise | Plan::Pareto => {
                    problem.objective == crate::input::run_up::Objective::RunUp
                }
                Plan::Campbell | Plan::Linear => false,
            }
    }

    /// The plan that makes sense for `problem`, and why it differs if it
    /// does: a ROSS rotor without damper data gets the linear analyses only.
    pub fn effective(self, problem: &Problem) -> PlanRecord {
        let without_dampers = problem.source == Source::RossRotor && problem.dampers.is_empty();
        if self == Plan::Full && without_dampers {
            return PlanRecord {
                asked: self,
                ran: Plan::Linear,
                note: Some("without damper data: the model, Campbell diagram, critical speeds and unbalance response only".into()),
            };
        }
        PlanRecord {
            asked: self,
            ran: self,
            note: None,
        }
    }
}

/// The plan asked for, the plan run, and why they differ.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct PlanRecord {
    /// Asked for.
    pub asked: Plan,
    /// Run.
    pub ran: Plan,
    /// Why they differ.
    pub note: Option<String>,
}

/// The verdict on a damper configuration.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every eigenvalue decays over the Campbell range and every damper has
    /// a positive static stiffness.
    Stable,
    /// A damper's static stiffness `k_m + k_EM` is not positive: the support
    /// would be pulled onto a magnet.
    NonPositiveStaticStiffness {
        /// The damper.
        damper: String,
        /// `k_m + k_EM` (N/m).
        k_eq_n_per_m: f64,
    },
    /// An eigenvalue grows within the Campbell range.
    Unstable {
        /// The first speed at which one grows (rad/s).
        onset_rad_s: f64,
        /// The largest real part over the range (1/s).
        max_real_part_per_s: f64,
    },
}

impl Verdict {
    /// Whether the verdict is [`Verdict::Stable`].
    pub fn is_stable(&self) -> bool {
        *self == Verdict::Stable
    }

    /// What it means, for people, with what to change.
    pub fn describe(&self) -> String {
        match self {
            Verdict::Stable => "stable".into(),
            Verdict::NonPositiveStaticStiffness { damper, k_eq_n_per_m } => format!(
                "damper \"{damper}\": k_eq = k_m + k_EM = {k_eq_n_per_m:.1} N/m <= 0; raise k_m or lower V"
            ),
            Verdict::Unstable {
                onset_rad_s,
                max_real_part_per_s,
            } => format!(
                "an eigenvalue grows from {:.0} rpm (largest real part {:.3e} 1/s within the Campbell range); add damping or move the damper zero",
                rad_s_to_rpm(*onset_rad_s),
                max_real_part_per_s
            ),
        }
    }
}

/// Peak response of one design in one unbalance case (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ResponsePeaks {
    /// Largest disk orbit over the whole sweep.
    pub peak: Peak,
    /// Largest disk orbit inside the operating band.
    pub band_peak: Peak,
}

/// Everything computed for one damper configuration.
#[derive(Debug, Clone, Serialize)]
pub struct DesignResult {
    /// Which configuration.
    pub kind: DesignKind,
    /// Dampers fitted (empty for the baseline).
    #[serde(skip)]
    pub dampers: Vec<FittedDamper>,
    /// Stable, or why not.
    pub verdict: Verdict,
    /// Campbell diagram.
    pub campbell: Campbell,
    /// Critical speeds.
    pub critical_speeds: Vec<CriticalSpeed>,
    /// Unbalance sweep, all cases (complex amplitudes: in the response CSVs).
    #[serde(skip)]
    pub sweep: Sweep,
    /// Peaks per case, in problem case order.
    pub peaks: Vec<ResponsePeaks>,
    /// Each damper's tables.
    pub damper_reports: Vec<DamperReport>,
}

impl DesignResult {
    /// The objective: the largest band peak over the cases (m).
    pub fn objective_m(&self) -> f64 {
        self.peaks
            .iter()
            .map(|p| p.band_peak.amplitude_m)
            .fold(0.0, f64::max)
    }

    /// Whether the verdict lets the design be used: a damper design must be
    /// stable; the bare rotor's own instability (cross-coupled seals, say)
    /// is a finding about the rotor.
    pub fn acceptable(&self) -> bool {
        self.kind == DesignKind::Baseline || self.verdict.is_stable()
    }
}

/// The model as the linear analyses use it: the problem on its refined
/// mesh, ball bearings linearised at the static equilibrium.
#[derive(Debug, Clone)]
pub struct Built {
    /// The model (refined mesh).
    pub model: Model,
    /// Refined node index of each input node.
    pub input_nodes: Vec<usize>,
    /// How each bearing's linear stiffness was found.
    pub bearing_stiffness: Vec<BearingStiffness>,
    /// The static equilibrium under gravity, if computed.
    pub static_equilibrium: Option<StaticEquilibrium>,
}

impl Built {
    /// The static displacement of every DOF (zero without gravity loads on ball bearings).
    pub fn static_position(&self) -> Vec<f64> {
        self.static_equilibrium
            .as_ref()
            .map_or_else(|| vec![0.0; self.model.dofs()], |s| s.q.clone())
    }
}

/// The integration methods a run's kept transient work was made with (the
/// checks' scheme and step, the run-ups' schemes, and a run-up candidate's
/// run that is a design's run-up check made as that check, to the
/// profile's end, so its kept peaks are that run's; the speed ahead the full
/// model's run-ups factorise at): part of a store's stamp,
/// so that a resume cannot go on with another method from a state an
/// earlier binary kept (the snapshots hold no scheme).
pub fn kept_work_methods() -> String {
    format!(
        "checks {:?} at {:e} s; run-ups {:?}, reduced {:?}; a candidate's run that is a check's to the profile's end; full run-ups factorised {:e} rad/s ahead",
        transient_run::CHECK_SCHEME,
        transient_run::CHECK_DT_S,
        run_up::RUN_UP_SCHEME,
        run_up::REDUCED_SCHEME,
        run_up::REFACTOR_RAD_S
    )
}

/// Mesh the problem and linearise its ball bearings at the static equilibrium.
pub fn build(problem: &Problem) -> Result<Built, AnalysisError> {
    let meshed = problem.mesh();
    let lin = linearise_bearings(
        meshed.model,
        &meshed.bearings,
        problem.analysis.gravity_m_per_s2,
    )?;
    Ok(Built {
        model: lin.model,
        input_nodes: meshed.input_nodes,
        bearing_stiffness: lin.stiffness,
        static_equilibrium: lin.equilibrium,
    })
}

/// The model's linear system without dampers; its modal analyses give the
/// full model's eigenvalues up to [`MODAL_CUTOFF_HZ`].
pub fn base_system(built: &Built) -> Result<LinearSystem, AnalysisError> {
    LinearSystem::with_cutoff(built.model.clone(), vec![], modal_cutoff_rad_s())
}

/// [`MODAL_CUTOFF_HZ`] in rad/s, as the systems take it.
fn modal_cutoff_rad_s() -> Option<f64> {
    Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ)
}

/// Facts of the model for the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelFacts {
    /// DOFs.
    pub dofs: usize,
    /// Rotor DOFs (the rest are the supports').
    pub rotor_dofs: usize,
    /// Shaft elements of the refined mesh.
    pub elements: usize,
    /// Rotor nodes of the refined mesh.
    pub rotor_nodes: usize,
    /// Rotor mass without support masses (kg).
    pub total_mass_kg: f64,
    /// Shaft mass alone (kg).
    pub shaft_mass_kg: f64,
}

impl ModelFacts {
    /// The facts of `model`.
    pub fn of(model: &Model) -> Self {
        ModelFacts {
            dofs: model.dofs(),
            rotor_dofs: model.dof_map().rotor_dofs(),
            elements: model.elements.len(),
            rotor_nodes: model.rotor_nodes(),
            total_mass_kg: model.rotor_mass_kg(),
            shaft_mass_kg: model
                .elements
                .iter()
                .map(|e| e.section.mass_kg())
                .sum::<f64>(),
        }
    }
}

/// The study of a problem.
#[derive(Debug, Clone, Serialize)]
pub struct Study {
    /// The problem as given.
    #[serde(skip)]
    pub problem: Problem,
    /// The built model.
    #[serde(skip)]
    pub built: Built,
    /// Facts of the model.
    pub model: ModelFacts,
    /// What ran.
    pub plan: PlanRecord,
    /// Damped natural frequencies at rest (rad/s, `Im lambda`), ascending.
    pub natural_frequencies_rad_s: Vec<f64>,
    /// Undamped and damped natural frequencies, damping ratios and log
    /// decrements at rest, with their accuracy.
    pub at_rest: NaturalFrequencies,
    /// Baseline first, then the hand design if the problem has one, then
    /// the optimised design if the optimiser found a feasible one.
    pub designs: Vec<DesignResult>,
    /// Where the response is reported.
    pub points: Vec<ResponsePoint>,
    /// Indices into `points` of the disk nodes.
    pub disk_points: Vec<usize>,
    /// Speeds (rpm) at which the damper tables give c_eq.
    pub c_eq_speeds_rpm: Vec<f64>,
    /// What each of those speeds is (band start, a critical speed, ...).
    pub c_eq_speed_labels: Vec<String>,
    /// The optimisation, if the problem allows one and it was asked for.
    pub optimisation: Option<Optimisation>,
    /// Transient checks: per design, a constant-speed run and a run-up.
    pub transients: Vec<TransientReport>,
    /// Every design on the problem's run-up, and the run-up optimum, if
    /// the problem has a run-up and the plan runs it.
    pub run_up: Option<run_up::RunUpStudy>,
    /// The robust design: the robust optimum, worst cases and Monte Carlo
    /// under the problem's tolerances, if it states any and the plan optimises.
    pub robust: Option<robust::RobustStudy>,
    /// What decides the design.
    pub findings: Findings,
    /// The supports' orbits over the sweep, for the chart; not in summary.json.
    #[serde(skip)]
    pub support_orbits: Vec<SupportOrbitCurve>,
}

impl Study {
    /// The design of a kind, if analysed.
    pub fn design(&self, kind: DesignKind) -> Option<&DesignResult> {
        self.designs.iter().find(|d| d.kind == kind)
    }

    /// Whether every verdict lets the results be used: damper designs
    /// stable, transients to their end.
    pub fn acceptable(&self) -> bool {
        self.designs.iter().all(DesignResult::acceptable)
            && self.transients.iter().all(TransientReport::completed)
    }

    /// Run the study, keeping nothing and never cancelled.
    pub fn run(problem: &Problem, plan: Plan) -> Result<Study, StudyError> {
        let (store, cancel) = (Store::none(), Cancel::never());
        let work = Work {
            store: &store,
            cancel: &cancel,
            observer: &Silent,
        };
        Self::run_with(problem, plan, &work)
    }

    /// Run the study under `work`: its observer is told each stage, its
    /// store keeps the long stages' finished work, its token stops them.
    pub fn run_with(problem: &Problem, plan: Plan, work: &Work) -> Result<Study, StudyError> {
        let obs = work.observer;
        let plan = plan.effective(problem);
        if plan.ran.fronts() {
            if let Some(e) = problem.front_budgets_refused() {
                return Err(e.into());
            }
        }
        let stage = Stage::begin(obs, "model and static equilibrium");
        let built = build(problem)?;
        let (points, disk_points) = linear::response_points(problem, &built.input_nodes);
        let sweeps = plan.ran.sweeps();
        let what = if sweeps {
            "Campbell diagram, critical speeds, unbalance response"
        } else {
            "Campbell diagram, critical speeds"
        };
        let hand = problem.hand_dampers().filter(|h| !h.is_empty());
        let who = if hand.is_some() {
            "baseline and hand design"
        } else {
            "baseline"
        };
        drop(stage);
        let stage = Stage::begin(obs, format!("{who}: {what}"));
        let (base, rest, mut designs) =
            first_designs(problem, &built, (&points, &disk_points), sweeps, hand)?;
        drop(stage);
        let analyse = |kind, dampers| {
            linear::analyse_design(problem, &base, kind, dampers, &points, &disk_points, sweeps)
        };
        let natural = rest.modes.iter().map(|m| m.frequency_rad_s).collect();
        let at_rest = rest.natural_frequencies();
        let later = schedule::Transients::new((problem, &built, &base), plan.ran, &designs);
        let ((optimisation, robust_study, run_up_optimum), parts) = if plan.ran.optimises() {
            // the first designs' transient work beside every optimiser
            let first = designs.clone();
            let ((staged, optimised), ahead) = work.join(
                |work| {
                    optimise_stage(
                        problem,
                        (&built, &base),
                        (plan.ran.fronts(), plan.ran.runs_up(problem)),
                        &mut designs,
                        (&analyse, &later),
                        work,
                    )
                },
                |work| later.ahead(&first, 0, (&format!("the {who}"), "the optimisers"), work),
            )?;
            (staged, vec![ahead, optimised])
        } else {
            ((None, None, None), Vec::new())
        };
        let c_eq_speeds_rpm = linear::c_eq_speeds_rpm(problem, &designs[0].critical_speeds);
        let c_eq_speed_labels = linear::c_eq_speed_labels(&designs[0].critical_speeds);
        linear::attach_damper_reports(problem, &mut designs, &c_eq_speeds_rpm);
        let (transients, run_up) = later.finish(&designs, run_up_optimum, parts, work)?;
        let (findings, support_orbits) = findings::Inputs {
            problem,
            designs: &designs,
            points: &points,
            disk_points: &disk_points,
            optimisation: optimisation.as_ref(),
            transients: &transients,
        }
        .findings();
        Ok(Study {
            problem: problem.clone(),
            model: ModelFacts::of(&built.model),
            built,
            plan,
            natural_frequencies_rad_s: natural,
            at_rest,
            designs,
            points,
            disk_points,
            c_eq_speeds_rpm,
            c_eq_speed_labels,
            optimisation,
            transients,
            run_up,
            robust: robust_study,
            findings,
            support_orbits,
        })
    }
}

/// The model's base system, its modes at rest, and the baseline's and the
/// hand design's linear analyses. The unbalance sweeps need no modal
/// basis: they run while the bases are found (one thread's Lanczos solve at
/// hundreds of DOFs, which would otherwise hold up every other core), then
/// the designs' modal analyses side by side. Each result comes from the
/// same inputs whatever runs beside it: the same numbers with any threads.
fn first_designs(
    problem: &Problem,
    built: &Built,
    (points, disk_points): (&[ResponsePoint], &[usize]),
    sweeps: bool,
    hand: Option<Vec<FittedDamper>>,
) -> Result<(LinearSystem, ModalResult, Vec<DesignResult>), StudyError> {
    let harmonic = LinearSystem::harmonic_only(built.model.clone(), vec![]);
    let sweep = |dampers: Vec<FittedDamper>| {
        let sys = harmonic.with_dampers(dampers);
        linear::harmonic_part(problem, &sys, points, disk_points)
    };
    let (base, (responses, hand_responses)) = rayon::join(
        || harmonic.clone().with_modal_bases(modal_cutoff_rad_s()),
        || match sweeps {
            true => rayon::join(
                || sweep(vec![]).map(Some),
                || hand.clone().map(sweep).transpose(),
            ),
            false => (Ok(None), Ok(None)),
        },
    );
    let (base, responses, hand_responses) = (base?, responses?, hand_responses?);
    let analyse = |kind, dampers, harmonic| {
        linear::analyse_modes(problem, &base, kind, dampers, points, harmonic)
    };
    let ((rest, baseline), hand) = rayon::join(
        || {
            rayon::join(
                || modes_at(&base, 0.0),
                || analyse(DesignKind::Baseline, vec![], responses),
            )
        },
        || {
            hand.map(|h| analyse(DesignKind::Hand, h, hand_responses))
                .transpose()
        },
    );
    let rest = rest?;
    let mut designs = vec![baseline?];
    designs.extend(hand?);
    Ok((base, rest, designs))
}

/// The nominal optimum (and the Pareto fronts if asked), then side by side
/// the robust design with every design's Monte Carlo (when the problem
/// states tolerances), the run-up optimum (when it asks for one and
/// `runs_up`) and the steady optimum's transient work (`later`): none
/// needs another, and each alone leaves a core idle for a part of its
/// time. Each feasible optimum is analysed like the hand design and joins
/// `designs`, in that order whichever finished first.
fn optimise_stage(
    problem: &Problem,
    (built, base): (&Built, &LinearSystem),
    (fronts, runs_up): (bool, bool),
    designs: &mut Vec<DesignResult>,
    (analyse, later): (&Analyse<'_>, &schedule::Transients<'_>),
    work: &Work,
) -> Result<(Staged, schedule::Ahead), StudyError> {
    let Some((ev, spec)) = optimisation::optimiser_setup(problem, built, base)? else {
        later.set_warm(None, designs);
        return Ok(((None, None, None), schedule::Ahead::default()));
    };
    let opt = optimisation::run_optimisation(problem, base, &ev, spec, fronts, work)?;
    let first = designs.len();
    if opt.optimum.feasible {
        let fitted = fit(problem, &opt.optimum.designs);
        designs.push(analyse(DesignKind::Optimised, fitted)?);
    }
    let runs_up = runs_up && problem.run_up.is_some();
    later.set_warm(run_up::warm_start(designs).filter(|_| runs_up), designs);
    let ev = std::sync::Arc::new(ev);
    let nominal: &[DesignResult] = designs;
    let robust_branch = |work: &Work| -> Result<_, StudyError> {
        if problem.tolerances.is_empty() {
            return Ok((None, None));
        }
        let t = std::time::Instant::now();
        work.check()?;
        let o = robust::optimise(problem, &ev, &opt.spec, &opt.optimum.designs, work)?;
        let seconds = t.elapsed().as_secs_f64();
        work.check()?;
        let design = match o.as_ref().filter(|r| r.optimum.feasible) {
            Some(r) => {
                let _stage = Stage::begin(work.observer, "robust design: its analyses");
                Some(analyse(
                    DesignKind::Robust,
                    fit(problem, &r.optimum.designs),
                )?)
            }
            None => None,
        };
        let with_robust: Vec<DesignResult> = nominal.iter().chain(&design).cloned().collect();
        let study = robust::verify(problem, &ev, &opt.spec, o, &with_robust, work, seconds)?;
        Ok((design, Some(study)))
    };
    let run_up_branch = |work: &Work| -> Result<_, StudyError> {
        let (true, Some(input)) = (runs_up, &problem.run_up) else {
            return Ok((None, None));
        };
        let _stage = Stage::begin(
            work.observer,
            "run-up optimiser: dampers and windows on the reduced model",
        );
        let on = (problem, built, Some(later.shared()));
        let o = run_up::optimise_from(on, input, &opt.spec, nominal, work)?;
        // its linear analyses too, beside the robust branch's Monte Carlo
        let design = match o.as_ref().filter(|o| o.feasible) {
            Some(o) => {
                let fitted = run_up::windowed_dampers(problem, &o.designs, &o.windows_rad_s);
                Some(analyse(DesignKind::OptimisedRunUp, fitted)?)
            }
            None => None,
        };
        Ok((o, design))
    };
    let beside = ("the steady optimum", "the robust and the run-up optimisers");
    let ahead = |work: &Work| later.ahead(nominal, first, beside, work);
    // the run-up optimiser first: its serial chain of runs is the longest
    let ((run_up_optimum, run_up_design), ((robust_design, robust_study), ahead)) =
        work.join(run_up_branch, |work| work.join(robust_branch, ahead))?;
    designs.extend(robust_design);
    designs.extend(run_up_design);
    Ok(((Some(opt), robust_study, run_up_optimum), ahead))
}

/// A design's linear analyses, as [`linear::analyse_design`] makes them.
type Analyse<'a> =
    dyn Fn(DesignKind, Vec<FittedDamper>) -> Result<DesignResult, AnalysisError> + Sync + 'a;

/// For each item, the index of the first item equal to it.
fn first_equal<T: PartialEq>(items: &[T]) -> Vec<usize> {
    (0..items.len())
        .map(|i| (0..i).find(|&j| items[j] == items[i]).unwrap_or(i))
        .collect()
}

/// What the optimisation stages give: the nominal optimisation, the robust
/// study, the run-up optimum.
type Staged = (
    Option<Optimisation>,
    Option<robust::RobustStudy>,
    Option<run_up::RunUpOptimum>,
);

/// The problem's dampers with `designs` fitted.
pub fn fit(problem: &Problem, designs: &[DamperDesign]) -> Vec<FittedDamper> {
    problem
        .dampers
        .iter()
        .zip(designs)
        .map(|(d, x)| FittedDamper {
            site: d.site.clone(),
            design: *x,
        })
        .collect()
}

/// What the `design` command shows: each hand damper's tables with the
/// paper's procedure, c_eq at the band edges and the baseline's critical
/// speeds (only the baseline's Campbell diagram is computed for those).
pub fn hand_damper_reports(problem: &Problem) -> Result<Vec<DamperReport>, StudyError> {
    let base = base_system(&build(problem)?)?;
    let c = crate::analysis::campbell::campbell(
        &base,
        &problem.analysis.campbell.speeds(),
        crate::analysis::campbell::CampbellSettings {
            branches: problem.analysis.branches,
        },
    )?;
    let crit = crate::analysis::campbell::critical_speeds(&base, &c, 0.01)?;
    let speeds = linear::c_eq_speeds_rpm(problem, &crit);
    let hand = problem.hand_dampers().unwrap_or_default();
    Ok(linear::damper_reports(problem, &hand, &speeds, true))
}
