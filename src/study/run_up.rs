//! The run-up study: every design judged on the problem's run-up profile
//! by the nonlinear transient, the dampers and their semi-active windows
//! optimised for it, and the run-up peak against the rate.
//!
//! The full FE model's run-up peak scatters by a percent or two with the
//! cage angle at the start (the shaft rattles in the bearing clearance:
//! a chaotic response), so each design is run from several cage start
//! angles and the measure is their mean, with the spread beside it. The
//! optimiser evaluates designs on a Craig-Bampton reduction of the same
//! model (same contact laws, same integrator and step); every design it
//! reports is run again on the full model, and both figures are reported.

use super::observe::Counter;
use super::work::{Work, WorkKey};
use super::{Built, DesignKind, DesignResult, TransientReport};
use crate::analysis::excursion::RunPeaks;
use crate::analysis::transient::{SpeedProfile, TransientSettings};
use crate::damper::{DamperDesign, FittedDamper};
use crate::error::StudyError;
use crate::input::run_up::{Operation, RunUpSpec as InputRunUp};
use crate::input::Problem;
use crate::optimise::run_up::{RunUpModel, RunUpProblem, RunUpSpec, Windowed, NOISE};
use crate::optimise::slp::{self, Minimax, SlpResult, SlpSettings, Termination};
use crate::optimise::DesignSpec;
use rayon::prelude::*;
use serde::Serialize;

/// A modified Newton within this speed change (rad/s, about 10 rpm): the
/// run-up factorises its Jacobian once per step of this size, the residual
/// exact at every step.
pub const REFACTOR_RAD_S: f64 = 1.0;

/// The profile as the study ran it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProfileFacts {
    /// Start speed (rad/s).
    pub from_rad_s: f64,
    /// End speed (rad/s).
    pub to_rad_s: f64,
    /// Mean rate of change of the speed (rad/s^2).
    pub rate_rad_s2: f64,
    /// Duration (s).
    pub duration_s: f64,
    /// Unbalance cases run.
    pub cases: Vec<String>,
    /// Cage start angles of the ensemble (rad).
    pub cage_starts_rad: Vec<f64>,
    /// Coordinates of the reduced model the optimiser uses, and of the full one.
    pub reduced_coordinates: usize,
    /// DOFs of the full model.
    pub full_dofs: usize,
    /// Cut-off of the reduced model's fixed-interface modes (Hz).
    pub reduction_cutoff_hz: f64,
}

/// One design's run-up figures over the ensemble of cage start angles.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunUpMeasure {
    /// Per cage start angle, the largest disk excursion over the cases and
    /// disks (m).
    pub per_start_m: Vec<f64>,
    /// Their mean (m): the run-up measure.
    pub mean_m: f64,
    /// Their smallest and largest (m).
    pub range_m: (f64, f64),
    /// Speed (rad/s), case and disk of the largest one.
    pub at_rad_s: f64,
    /// Its case.
    pub case: String,
    /// Its disk.
    pub disk: String,
    /// Per damper, the largest excursion of its support over the ensemble (m).
    pub support_max_m: Vec<f64>,
    /// Whether a run stopped at a physical limit (the figures cover it up to the stop).
    pub stopped: bool,
}

/// One design on the run-up measure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunUpDesign {
    /// Which design.
    pub kind: DesignKind,
    /// Each damper's window (rad/s).
    pub windows_rad_s: Vec<(f64, f64)>,
    /// From the full model.
    pub full: RunUpMeasure,
    /// From the reduced model the optimiser uses, same ensemble.
    pub predicted: RunUpMeasure,
    /// Electrical energy of one run-up, all dampers, both axes (J).
    pub energy_j: f64,
    /// Whether its mean run-up peak differs from the baseline's by more
    /// than the two half-ranges over the cage start angles together.
    pub beyond_scatter: bool,
    /// Per damper, the air-gap limit `eta G` of its support's orbit (m),
    /// where the file gives limits.
    pub support_limits_m: Vec<Option<f64>>,
    /// Whether every support's largest run-up orbit on the full model, over
    /// the cage angles and cases, stays inside its limit.
    pub orbits_within_limits: bool,
}

/// The run-up optimum.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunUpOptimum {
    /// The designs.
    pub designs: Vec<DamperDesign>,
    /// Their windows (rad/s).
    pub windows_rad_s: Vec<(f64, f64)>,
    /// The optimiser's objective there, the reduced model from cage angle 0 (m).
    pub objective_m: f64,
    /// Why the best start stopped.
    pub termination: Termination,
    /// Its iterations.
    pub iterations: usize,
    /// Evaluations over all starts (each one run per case and difference).
    pub evaluations: usize,
    /// Starts run.
    pub starts: usize,
    /// Constraints active at the optimum.
    pub active_constraints: Vec<String>,
    /// Whether every constraint holds (on the reduced model).
    pub feasible: bool,
}

/// One design's run-up peak against the rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RateCurve {
    /// Which design.
    pub kind: DesignKind,
    /// `(rate (rad/s^2), largest disk excursion over the cases (m))`, from
    /// the reduced model at cage angle 0.
    pub points: Vec<(f64, f64)>,
}

/// Everything the run-up study found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunUpStudy {
    /// The profile.
    pub profile: ProfileFacts,
    /// Each design on the run-up measure.
    pub designs: Vec<RunUpDesign>,
    /// The run-up optimum, if optimised.
    pub optimum: Option<RunUpOptimum>,
    /// The rate study.
    pub rates: Vec<RateCurve>,
}

/// The speed profile of an operation.
pub fn profile_of(op: &Operation) -> SpeedProfile {
    match op {
        Operation::Ramp {
            from_rad_s,
            to_rad_s,
            ..
        } => SpeedProfile::Ramp {
            from: *from_rad_s,
            to: *to_rad_s,
            duration: op.duration_s(),
        },
        Operation::Table(v) => SpeedProfile::Table(v.clone()),
    }
}

/// The full and the reduced run-up of a problem, and the ensemble's cage angles.
pub struct Setup {
    /// The full FE model.
    pub full: RunUpModel,
    /// Its Craig-Bampton reduction.
    pub reduced: RunUpModel,
    /// Cage start angles (rad): evenly over one ball pitch.
    pub cage_starts_rad: Vec<f64>,
    /// The profile's facts.
    pub facts: ProfileFacts,
}

impl Setup {
    /// Set up `spec`'s run-up of `problem`.
    pub fn new(problem: &Problem, built: &Built, spec: &InputRunUp) -> Self {
        Self::at(problem, built, spec, &spec.operation)
    }

    /// The same at another operation (the rate study).
    pub fn at(problem: &Problem, built: &Built, spec: &InputRunUp, op: &Operation) -> Self {
        let duration = op.duration_s();
        let settings = TransientSettings {
            dt_s: spec.dt_s,
            duration_s: duration,
            gravity_m_per_s2: problem.analysis.gravity_m_per_s2,
            refactor_rad_s: Some(REFACTOR_RAD_S),
            record: false,
            ..Default::default()
        };
        let full = RunUpModel {
            model: built.model.clone(),
            sites: problem.dampers.iter().map(|d| d.site.clone()).collect(),
            cases: spec
                .cases
                .iter()
                .map(|&c| problem.cases[c].clone())
                .collect(),
            profile: profile_of(op),
            duration_s: duration,
            start_q: built.static_position(),
            settings,
        };
        let reduced = RunUpModel {
            settings: TransientSettings {
                reduction_cutoff_hz: Some(spec.reduction_cutoff_hz),
                ..settings
            },
            ..full.clone()
        };
        let pitch = built
            .model
            .bearings
            .iter()
            .find_map(|b| b.ball)
            .map_or(2.0 * std::f64::consts::PI, |b| {
                2.0 * std::f64::consts::PI / b.balls as f64
            });
        let k = spec.cage_phases;
        let cage_starts_rad: Vec<f64> = (0..k).map(|i| pitch * i as f64 / k as f64).collect();
        let (lo, hi) = op.speed_range_rad_s();
        let _ = (lo, hi);
        let facts = ProfileFacts {
            from_rad_s: match op {
                Operation::Ramp { from_rad_s, .. } => *from_rad_s,
                Operation::Table(v) => v[0].1,
            },
            to_rad_s: match op {
                Operation::Ramp { to_rad_s, .. } => *to_rad_s,
                Operation::Table(v) => v[v.len() - 1].1,
            },
            rate_rad_s2: op.mean_rate_rad_s2(),
            duration_s: duration,
            cases: full.cases.iter().map(|c| c.name.clone()).collect(),
            cage_starts_rad: cage_starts_rad.clone(),
            reduced_coordinates: 0,
            full_dofs: built.model.dofs(),
            reduction_cutoff_hz: spec.reduction_cutoff_hz,
        };
        Setup {
            full,
            reduced,
            cage_starts_rad,
            facts,
        }
    }
}

/// Iterations of the run-up optimiser at most: each costs a run per case
/// and per difference (eleven for two dampers).
pub const MAX_ITERATIONS: usize = 5;
/// First trust radius of the run-up optimiser (in the logarithms): a
/// refinement about its start, not a global search.
pub const RADIUS: f64 = 0.2;

/// The problem's dampers with `designs` fitted and their windows set.
pub fn windowed_dampers(
    problem: &Problem,
    designs: &[DamperDesign],
    windows: &[(f64, f64)],
) -> Vec<FittedDamper> {
    Windowed {
        designs: designs.to_vec(),
        windows: windows.to_vec(),
    }
    .fitted(
        &problem
            .dampers
            .iter()
            .map(|d| d.site.clone())
            .collect::<Vec<_>>(),
    )
}

/// A design's dampers with their windows.
pub fn windowed(dampers: &[FittedDamper]) -> Windowed {
    Windowed {
        designs: dampers.iter().map(|d| d.design).collect(),
        windows: dampers.iter().map(|d| d.site.window_rad_s).collect(),
    }
}

/// The run-up problem's constraints from the steady spec.
pub fn spec_of(design: &DesignSpec, input: &InputRunUp) -> RunUpSpec {
    RunUpSpec {
        design: design.clone(),
        window_range_rad_s: input.operation.speed_range_rad_s(),
        window_min_rad_s: input.window_min_rad_s,
        energy_budget_j: input.energy_budget_j,
    }
}

/// Optimise the dampers and their windows for the run-up, from `warm`
/// starts (the steady optimum, the hand design), each kept in the store.
pub fn optimise(
    setup: &Setup,
    spec: &RunUpSpec,
    warm: &[Windowed],
    max_iterations: usize,
    work: &Work,
) -> Result<Option<RunUpOptimum>, StudyError> {
    if warm.is_empty() {
        return Ok(None);
    }
    let problem = RunUpProblem::new(&setup.reduced, spec);
    let settings = SlpSettings {
        max_iterations,
        radius: RADIUS,
        // the scatter of the nonlinear peak: no step promises less
        tolerance: NOISE,
        ..Default::default()
    };
    let (lo, hi) = problem.bounds();
    let counter = Counter::new(work.observer, "run-up optimiser, starts", warm.len());
    let runs: Vec<SlpResult> = warm
        .par_iter()
        .enumerate()
        .map(|(index, w)| {
            let _item = counter.item();
            let x0: Vec<f64> = w
                .variables()
                .iter()
                .zip(lo.iter().zip(&hi))
                .map(|(v, (l, h))| v.clamp(*l, *h))
                .collect();
            work.cached(&WorkKey::RunUpStart { index }, || {
                Ok(slp::solve(&problem, &x0, &settings)?)
            })
        })
        .collect::<Result<_, StudyError>>()?;
    let feasible = |r: &SlpResult| r.termination != Termination::Infeasible && r.violation <= 1e-5;
    let best = runs
        .iter()
        .enumerate()
        .min_by(|a, b| {
            (!feasible(a.1))
                .cmp(&!feasible(b.1))
                .then(a.1.objective.total_cmp(&b.1.objective))
                .then(a.0.cmp(&b.0))
        })
        .map(|(i, _)| i)
        .expect("at least one start");
    let r = &runs[best];
    let w = Windowed::of(&r.x);
    Ok(Some(RunUpOptimum {
        designs: w.designs,
        windows_rad_s: w.windows,
        objective_m: r.objective * 1e-6,
        termination: r.termination,
        iterations: r.iterations,
        evaluations: runs.iter().map(|o| o.evaluations).sum(),
        starts: runs.len(),
        active_constraints: r.active.clone(),
        feasible: feasible(r),
    }))
}

/// The run-up optimum of `problem` from one start: the steady optimum
/// among `designs`, else the hand design (each start costs eleven runs per
/// case and iteration).
pub fn optimise_from(
    problem: &Problem,
    built: &Built,
    input: &InputRunUp,
    design: &DesignSpec,
    designs: &[DesignResult],
    work: &Work,
) -> Result<Option<RunUpOptimum>, StudyError> {
    let setup = Setup::new(problem, built, input);
    let spec = spec_of(design, input);
    let warm: Vec<_> = designs
        .iter()
        .rev()
        .find(|d| matches!(d.kind, DesignKind::Optimised | DesignKind::Hand))
        .map(|d| windowed(&d.dampers))
        .into_iter()
        .collect();
    let max_it = problem.optimizer.max_iterations.min(MAX_ITERATIONS);
    optimise(&setup, &spec, &warm, max_it, work)
}

/// The measure of one design from its runs: `peaks[start][case]`.
fn measure(model: &RunUpModel, peaks: &[Vec<RunPeaks>]) -> RunUpMeasure {
    let mut per_start = Vec::new();
    let mut worst = (0.0f64, 0.0, 0usize, 0usize);
    let nd = model.sites.len();
    let mut support_max = vec![0.0f64; nd];
    for per_case in peaks {
        let mut m = 0.0f64;
        for (c, p) in per_case.iter().enumerate() {
            for (i, e) in p.disks.iter().enumerate() {
                m = m.max(e.distance_m);
                if e.distance_m > worst.0 {
                    worst = (e.distance_m, e.speed_rad_s, c, i);
                }
            }
            for (d, e) in p.supports.iter().enumerate() {
                support_max[d] = support_max[d].max(e.distance_m);
            }
        }
        per_start.push(m);
    }
    let mean = per_start.iter().sum::<f64>() / per_start.len().max(1) as f64;
    let range = per_start
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    RunUpMeasure {
        per_start_m: per_start,
        mean_m: mean,
        range_m: range,
        at_rad_s: worst.1,
        case: model
            .cases
            .get(worst.2)
            .map_or(String::new(), |c| c.name.clone()),
        disk: model
            .model
            .disks
            .get(worst.3)
            .map_or(String::new(), |d| d.name.clone()),
        support_max_m: support_max,
        stopped: peaks.iter().flatten().any(|p| p.stopped),
    }
}

/// Every design on the run-up measure (full and reduced model, every cage
/// start angle and case), and the rate study; the runs go in parallel. A
/// check run of the same design, case and cage angle 0 (`checks`) is used
/// instead of running it again.
pub fn study(
    problem: &Problem,
    built: &Built,
    input: &InputRunUp,
    designs: &[DesignResult],
    optimum: Option<RunUpOptimum>,
    checks: &[TransientReport],
    work: &Work,
) -> Result<RunUpStudy, StudyError> {
    let setup = Setup::new(problem, built, input);
    let nk = setup.cage_starts_rad.len();
    let nc = setup.full.cases.len();
    // (design, full?, start, case)
    let jobs: Vec<(usize, bool, usize, usize)> = (0..designs.len())
        .flat_map(|d| {
            [true, false].into_iter().flat_map(move |full| {
                (0..nk).flat_map(move |k| (0..nc).map(move |c| (d, full, k, c)))
            })
        })
        .collect();
    let reused = |d: usize, full: bool, k: usize, c: usize| -> Option<RunPeaks> {
        (full && k == 0).then_some(())?;
        checks
            .iter()
            .find(|r| {
                r.design == designs[d].kind
                    && r.run_up_rpm.is_some()
                    && r.case == setup.full.cases[c].name
                    && r.duration_s == setup.full.duration_s
            })
            .map(|r| r.result.peaks.clone())
    };
    let counter = Counter::new(
        work.observer,
        "run-up: designs over the cage angles",
        jobs.len(),
    );
    let flat: Vec<RunPeaks> = jobs
        .par_iter()
        .map(|&(d, full, k, c)| {
            let _item = counter.item();
            if let Some(p) = reused(d, full, k, c) {
                return Ok(p);
            }
            let model = if full { &setup.full } else { &setup.reduced };
            work.check()?;
            Ok(model.run(&windowed(&designs[d].dampers), c, setup.cage_starts_rad[k])?)
        })
        .collect::<Result<_, StudyError>>()?;
    let per = |d: usize, full: bool| -> Vec<Vec<RunPeaks>> {
        (0..nk)
            .map(|k| {
                (0..nc)
                    .map(|c| {
                        let i = jobs
                            .iter()
                            .position(|&j| j == (d, full, k, c))
                            .expect("every job is listed");
                        flat[i].clone()
                    })
                    .collect()
            })
            .collect()
    };
    let out: Vec<RunUpDesign> = designs
        .iter()
        .enumerate()
        .map(|(d, res)| {
            let w = windowed(&res.dampers);
            let full = measure(&setup.full, &per(d, true));
            let support_limits_m: Vec<Option<f64>> = problem
                .dampers
                .iter()
                .zip(&w.designs)
                .map(|(spec, x)| spec.limits.map(|l| l.gap_ratio * x.gap_m))
                .collect();
            let orbits_within_limits = full
                .support_max_m
                .iter()
                .zip(&support_limits_m)
                .all(|(o, l)| l.is_none_or(|l| *o <= l));
            RunUpDesign {
                kind: res.kind,
                windows_rad_s: w.windows.clone(),
                full,
                support_limits_m,
                orbits_within_limits,
                predicted: measure(&setup.reduced, &per(d, false)),
                energy_j: setup.full.energy_j(&w),
                beyond_scatter: false,
            }
        })
        .collect();
    let out = mark_scatter(out);
    let rates = rate_study(problem, built, input, designs, work)?;
    let mut facts = setup.facts.clone();
    facts.reduced_coordinates =
        crate::analysis::transient::coordinates(&setup.reduced.model, &[], &setup.reduced.settings)
            .unwrap_or(0);
    Ok(RunUpStudy {
        profile: facts,
        designs: out,
        optimum,
        rates,
    })
}

/// Mark each design whose run-up peak stands out of the scatter against
/// the baseline's (the first design).
fn mark_scatter(mut out: Vec<RunUpDesign>) -> Vec<RunUpDesign> {
    let half = |m: &RunUpMeasure| 0.5 * (m.range_m.1 - m.range_m.0);
    if let Some(base) = out.first().map(|d| d.full.clone()) {
        for d in out.iter_mut().skip(1) {
            d.beyond_scatter = (d.full.mean_m - base.mean_m).abs() > half(&d.full) + half(&base);
        }
    }
    out
}

/// Each design's run-up peak at each rate of `input.rates_rad_s2`, on the
/// reduced model from cage angle 0.
fn rate_study(
    problem: &Problem,
    built: &Built,
    input: &InputRunUp,
    designs: &[DesignResult],
    work: &Work,
) -> Result<Vec<RateCurve>, StudyError> {
    let setups: Vec<Setup> = input
        .rates_rad_s2
        .iter()
        .map(|&r| Setup::at(problem, built, input, &input.operation.at_rate(r)))
        .collect();
    let nc = input.cases.len();
    let jobs: Vec<(usize, usize, usize)> = (0..designs.len())
        .flat_map(|d| (0..setups.len()).flat_map(move |r| (0..nc).map(move |c| (d, r, c))))
        .collect();
    let counter = Counter::new(work.observer, "run-up: rate study", jobs.len());
    let flat: Vec<f64> = jobs
        .par_iter()
        .map(|&(d, r, c)| {
            let _item = counter.item();
            work.check()?;
            let p = setups[r]
                .reduced
                .run(&windowed(&designs[d].dampers), c, 0.0)?;
            Ok(p.disk_max_m())
        })
        .collect::<Result<_, StudyError>>()?;
    Ok(designs
        .iter()
        .enumerate()
        .map(|(d, res)| RateCurve {
            kind: res.kind,
            points: (0..setups.len())
                .map(|r| {
                    let peak = (0..nc)
                        .map(|c| {
                            let i = jobs.iter().position(|&j| j == (d, r, c)).expect("listed");
                            flat[i]
                        })
                        .fold(0.0, f64::max);
                    (input.rates_rad_s2[r], peak)
                })
                .collect(),
        })
        .collect())
}
