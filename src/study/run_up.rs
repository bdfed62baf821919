//! The run-up study: every design judged on the problem's run-up profile
//! by the nonlinear transient, the dampers and their semi-active windows
//! optimised for it, and the run-up peak against the rate.
//!
//! The full FE model's run-up peak scatters by a percent or two with the
//! cage angle at the start (the shaft rattles in the bearing clearance:
//! a chaotic response), so each design is run from several cage start
//! angles and the measure is their mean, with the spread beside it. The
//! optimiser evaluates designs on a Craig-Bampton reduction of the same
//! model (same contact laws; a second-order integrator at the file's
//! `reduced_dt_s`, its error measured); every design it reports is run
//! again on the full model, and both figures are reported.

use super::observe::Counter;
use super::shared_run::{Claim, RunUpChecks};
use super::work::{Work, WorkKey};
use super::{Built, DesignKind, DesignResult, TransientReport};
use crate::analysis::excursion::RunPeaks;
use crate::analysis::transient::{
    coordinates, NewtonStop, Scheme, SharedFactors, SpeedProfile, TransientSettings,
};
use crate::damper::{DamperDesign, FittedDamper};
use crate::error::StudyError;
use crate::input::run_up::{Operation, RunUpSpec as InputRunUp};
use crate::input::Problem;
use crate::optimise::run_up::{EarlyEnd, RunUpModel, RunUpProblem, RunUpSpec, Windowed, NOISE};
use crate::optimise::slp::{self, Linearised, Minimax, SlpResult, SlpSettings, Termination};
use crate::optimise::DesignSpec;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::{Mutex, OnceLock};

/// A modified Newton within this speed change (rad/s, about 10 rpm): no
/// step's speed is further than this from its Jacobian's (the full model
/// builds each Jacobian this far ahead, so refactorises once per twice this
/// change), the residual exact at every step.
pub const REFACTOR_RAD_S: f64 = 1.0;

/// The full model's run-up scheme: generalised-alpha, second order, with
/// a little dissipation at its highest frequencies. Wilson-theta's
/// dissipation reaches down to the modes that carry the run-up peak: on
/// lp_rotor's full model at 1e-4 s and at 5e-5 s it read 2 % low against
/// the converged figure (generalised-alpha and Wilson-theta at 2.5e-5 and
/// 1.25e-5 s agree), and a halving did not show it; this scheme at 2e-4 s
/// reads within the references' spread (about 0.4 %) at 0.6 of the cost
/// (benches/README.md, session 16).
pub const RUN_UP_SCHEME: Scheme = Scheme::GeneralisedAlpha(RUN_UP_RHO);
/// Its spectral radius at infinite frequency: at 0.7 the full model at
/// 2e-4 s read 1.4 to 1.8 % low, at 0.8 (and 0.9, the hand design) within
/// the references' spread.
pub const RUN_UP_RHO: f64 = 0.8;

/// The reduced model's scheme: generalised-alpha with a little more
/// dissipation. At 2e-4 s on lp_rotor its ensemble mean is within 1 % of
/// its own converged figure (0.8 at 2e-4 s: within 0.3 %, but the
/// optimiser's path, which this scheme has been validated on, would move);
/// Wilson-theta there read 1.6 % low at 1e-4 s and 3 % low at 2e-4 s
/// (benches/README.md, issue 12 session 7).
pub const REDUCED_SCHEME: Scheme = Scheme::GeneralisedAlpha(REDUCED_RHO);
/// Its spectral radius at infinite frequency.
pub const REDUCED_RHO: f64 = 0.7;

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
    /// The optimiser's end point and its start, judged on the full model
    /// (the measure of the cross table): the optimum is the better one.
    pub candidates: Vec<Candidate>,
    /// Which candidate is the optimum.
    pub chosen: Origin,
}

/// Where a candidate of the run-up optimum comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Origin {
    /// Where the optimiser stopped.
    EndPoint,
    /// Where it started (the steady optimum, or the hand design).
    Start,
}

/// A candidate of the run-up optimum on the full model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// Which one.
    pub origin: Origin,
    /// The full model's run-up measure over the ensemble.
    pub full: RunUpMeasure,
    /// Whether every constraint holds: the support orbits on the full
    /// model, the rest (design rules, power, energy) as the optimiser sees them.
    pub feasible: bool,
    /// The design.
    #[serde(skip)]
    pub windowed: Windowed,
    /// Its runs, `[cage start][case]`, for the cross table.
    #[serde(skip)]
    pub peaks: Vec<Vec<RunPeaks>>,
    /// As the optimiser sees it.
    #[serde(skip)]
    pub reduced: Reduced,
}

/// A design as the run-up optimiser sees it: the reduced model from cage angle 0.
#[derive(Debug, Clone, PartialEq)]
pub struct Reduced {
    /// The objective (m).
    pub objective_m: f64,
    /// Constraints active (within 1e-4).
    pub active: Vec<String>,
    /// Whether every constraint holds.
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

/// Whether the full model's run-up peak is converged in its time step:
/// the first design (the baseline) from cage angle 0 again at half the step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepCheck {
    /// The full model's step (s).
    pub dt_s: f64,
    /// The largest disk excursion over the cases at that step (m).
    pub peak_m: f64,
    /// The same at half the step (m).
    pub half_step_peak_m: f64,
    /// `(half - full) / half`.
    pub change: f64,
    /// The change allowed: the chaotic scatter a perturbation alone brings
    /// (the design's range over the cage angles, relative), at least
    /// [`STEP_TOLERANCE`].
    pub tolerance: f64,
    /// Whether the change is inside it.
    pub converged: bool,
}

/// The least change a halving of the step may bring before the run-up is
/// said not to be converged: single runs of lp_rotor's run-up, converged in
/// its step as an ensemble (0.1 % per halving), move by up to 3 % under a
/// halving, as under any perturbation (the chaos of the rattle in the
/// clearance); an unconverged step moves them by far more (17 % on the
/// tapered rotor on ball bearings at 1e-4 s).
pub const STEP_TOLERANCE: f64 = 0.05;

/// Everything the run-up study found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunUpStudy {
    /// The profile.
    pub profile: ProfileFacts,
    /// The full model's time step checked.
    pub step_check: StepCheck,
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
            scheme: RUN_UP_SCHEME,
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
                scheme: REDUCED_SCHEME,
                dt_s: spec.reduced_dt_s,
                newton_stop: NewtonStop::Contraction,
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

/// Iterations of the run-up optimiser at most: an accepted step costs a
/// run per case and per difference (eleven for two dampers), a rejected
/// one a run per case. lp_rotor's converges in 10.
pub const MAX_ITERATIONS: usize = 20;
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
/// The optimiser sees the reduced model from one cage angle, which cannot
/// tell designs apart below the scatter of the peak; so the best start's
/// end point and the start itself are run on the full model over the
/// ensemble (the cross table's measure), and the better feasible one is
/// the optimum: a step the full model does not confirm is not taken.
pub(super) fn optimise(
    (setup, checks): (&Setup, Option<&RunUpChecks>),
    spec: &RunUpSpec,
    warm: &[Windowed],
    max_iterations: usize,
    ends: impl Fn(&Windowed) -> Option<EarlyEnd>,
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
    let x0s: Vec<Vec<f64>> = warm
        .iter()
        .map(|w| slp::clipped(&w.variables(), &lo, &hi))
        .collect();
    let counter = Counter::new(work.observer, "run-up optimiser, starts", warm.len());
    let runs: Vec<SlpResult> = x0s
        .par_iter()
        .enumerate()
        .map(|(index, x0)| {
            let _item = counter.item();
            work.cached(&WorkKey::RunUpStart { index }, || {
                Ok(slp::solve(&problem, x0, &settings)?)
            })
        })
        .collect::<Result<_, StudyError>>()?;
    let feasible =
        |r: &SlpResult| r.termination != Termination::Infeasible && r.violation <= FEASIBILITY;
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
    // the start as given where the bounds leave it (the cross table runs
    // the same design: a chaotic run-up must see the same bits to agree)
    let x0 = &x0s[best];
    let start = if *x0 == warm[best].variables() {
        warm[best].clone()
    } else {
        Windowed::of(x0)
    };
    // an optimiser that took no step ends on its start's own bits
    let end = if r.x == *x0 {
        start.clone()
    } else {
        Windowed::of(&r.x)
    };
    let mut picks = vec![(Origin::EndPoint, end)];
    if picks[0].1 != start {
        picks.push((Origin::Start, start));
    }
    let candidates = picks
        .into_iter()
        .enumerate()
        .map(|(index, (origin, w))| {
            let end = ends(&w);
            candidate(
                (setup, checks),
                spec,
                &problem,
                (index, origin),
                (w, end),
                work,
            )
        })
        .collect::<Result<Vec<_>, StudyError>>()?;
    // the feasible one of the smaller mean; the end point on a tie
    let pick = candidates
        .iter()
        .enumerate()
        .min_by(|a, b| {
            (!a.1.feasible)
                .cmp(&!b.1.feasible)
                .then(a.1.full.mean_m.total_cmp(&b.1.full.mean_m))
                .then(a.0.cmp(&b.0))
        })
        .map(|(i, _)| i)
        .expect("the end point is a candidate");
    let chosen = &candidates[pick];
    let (objective_m, active_constraints, feasible_reduced) = match chosen.origin {
        Origin::EndPoint => (r.objective * 1e-6, r.active.clone(), feasible(r)),
        Origin::Start => {
            let o = &chosen.reduced;
            (o.objective_m, o.active.clone(), o.feasible)
        }
    };
    Ok(Some(RunUpOptimum {
        designs: chosen.windowed.designs.clone(),
        windows_rad_s: chosen.windowed.windows.clone(),
        objective_m,
        termination: r.termination,
        iterations: r.iterations,
        evaluations: runs.iter().map(|o| o.evaluations).sum(),
        starts: runs.len(),
        active_constraints,
        feasible: feasible_reduced,
        chosen: chosen.origin,
        candidates,
    }))
}

/// Candidate `index` of the run-up optimum, `w` from `origin`: its runs on
/// the full model (kept in the store; each ended where `end` lets it) and
/// its constraints.
fn candidate(
    (setup, checks): (&Setup, Option<&RunUpChecks>),
    spec: &RunUpSpec,
    problem: &RunUpProblem,
    (index, origin): (usize, Origin),
    (w, end): (Windowed, Option<EarlyEnd>),
    work: &Work,
) -> Result<Candidate, StudyError> {
    let peaks = work
        .cached(&WorkKey::RunUpCandidate { index }, || {
            full_runs((setup, checks), &w, end, work)
        })?
        .into_peaks();
    let full = measure(&setup.full, &peaks);
    let (samples, cons) = problem.trial(&w.variables())?;
    // the reduced model's orbits are replaced by the full model's
    let rest: Vec<Linearised> = cons
        .iter()
        .filter(|c| c.name.bound() != Some(crate::optimise::name::Bound::SupportOrbit))
        .cloned()
        .collect();
    let orbits = full
        .support_max_m
        .iter()
        .zip(&w.designs)
        .enumerate()
        .all(|(d, (o, x))| {
            *o <= spec.design.dampers[d].limits.gap_ratio * x.gap_m * (1.0 + FEASIBILITY)
        });
    Ok(Candidate {
        origin,
        full,
        feasible: slp::violation(&rest) <= FEASIBILITY && orbits,
        reduced: Reduced {
            objective_m: 1e-6 * slp::objective(&samples),
            active: slp::active(&cons),
            feasible: slp::violation(&cons) <= FEASIBILITY,
        },
        windowed: w,
        peaks,
    })
}

/// The constraints' tolerance: the SLP's own.
const FEASIBILITY: f64 = 1e-5;

/// A candidate's full-model runs as the store keeps them (a table per
/// cage start: the store's format has no arrays of arrays of tables).
#[derive(Serialize, serde::Deserialize)]
struct FullRuns {
    starts: Vec<StartRuns>,
}

#[derive(Serialize, serde::Deserialize)]
struct StartRuns {
    cases: Vec<RunPeaks>,
}

impl FullRuns {
    fn into_peaks(self) -> Vec<Vec<RunPeaks>> {
        self.starts.into_iter().map(|s| s.cases).collect()
    }
}

/// `w`'s full-model runs over the cage starts and cases, in parallel, each
/// ended where `end` lets it; the one that is a design's run-up check
/// (`checks`) that check's run, to the profile's end, made once
/// ([`RunUpChecks`]), its factorisations the others'.
fn full_runs(
    (setup, checks): (&Setup, Option<&RunUpChecks>),
    w: &Windowed,
    end: Option<EarlyEnd>,
    work: &Work,
) -> Result<FullRuns, StudyError> {
    let nc = setup.full.cases.len();
    let jobs: Vec<(usize, usize)> = (0..setup.cage_starts_rad.len())
        .flat_map(|k| (0..nc).map(move |c| (k, c)))
        .collect();
    let claim = checks.and_then(|s| Some((s, s.claim(w, &setup.full)?)));
    let factors = match &claim {
        Some((_, (_, Claim::Took(_, Some(f))))) => f.clone(),
        _ => SharedFactors::new(),
    };
    let flat: Vec<RunPeaks> = jobs
        .par_iter()
        .map(|&(k, c)| {
            work.check()?;
            let start = setup.cage_starts_rad[k];
            let Some((checks, (_, claim))) = claim.as_ref().filter(|m| (k, c) == (0, m.1 .0))
            else {
                return Ok(setup.full.run_sharing_ending(w, c, start, &factors, end)?);
            };
            let made = match claim {
                Claim::Took(peaks, _) => peaks.clone(),
                Claim::Make(job) => checks.make(job, &factors, work)?,
                Claim::Own => None,
            };
            // the check's run is to the profile's end: so is its own
            match made {
                Some(p) => Ok(p),
                None => Ok(setup.full.run_sharing_ending(w, c, start, &factors, None)?),
            }
        })
        .collect::<Result<_, StudyError>>()?;
    Ok(FullRuns {
        starts: flat
            .chunks(nc)
            .map(|c| StartRuns { cases: c.to_vec() })
            .collect(),
    })
}

/// The run-up optimum of `problem` from one start: the steady optimum
/// among `designs`, else the hand design (each start costs eleven runs per
/// case and iteration).
pub(super) fn optimise_from(
    (problem, built, checks): (&Problem, &Built, Option<&RunUpChecks>),
    input: &InputRunUp,
    design: &DesignSpec,
    designs: &[DesignResult],
    work: &Work,
) -> Result<Option<RunUpOptimum>, StudyError> {
    let setup = Setup::new(problem, built, input);
    let spec = spec_of(design, input);
    let warm: Vec<_> = warm_start(designs).into_iter().collect();
    let max_it = problem.optimizer.max_iterations.min(MAX_ITERATIONS);
    // a candidate analysed as a design (its critical speeds known) may end
    // its runs early, as the study's own runs of it do
    let ends = |w: &Windowed| {
        let d = designs.iter().position(|d| windowed(&d.dampers) == *w)?;
        early_end(designs, d, &setup.full.profile)
    };
    optimise((&setup, checks), &spec, &warm, max_it, ends, work)
}

/// Where the run-up optimiser starts among `designs`: the steady optimum,
/// else the hand design.
pub fn warm_start(designs: &[DesignResult]) -> Option<Windowed> {
    designs
        .iter()
        .rev()
        .find(|d| matches!(d.kind, DesignKind::Optimised | DesignKind::Hand))
        .map(|d| windowed(&d.dampers))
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

/// One run of the study: a design on a model of one setup, one case, one
/// cage start angle.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
struct Job {
    design: usize,
    /// `None`: the profile's own setup; `Some(r)`: the rate study's `r`-th.
    rate: Option<usize>,
    full: bool,
    /// The full model at half its step (the step check).
    half_step: bool,
    start: usize,
    case: usize,
}

impl Job {
    /// A run of the cross table.
    fn cross(design: usize, full: bool, start: usize, case: usize) -> Self {
        Job {
            design,
            rate: None,
            full,
            half_step: false,
            start,
            case,
        }
    }

    /// The rate study's run of `design` at rate `r` in `case` (the reduced
    /// model from cage angle 0): the cross table's own where the rate's
    /// setup is the profile's (`rates[r]` is `None`).
    fn at_rate(rates: &[Option<Setup>], design: usize, r: usize, case: usize) -> Self {
        Job {
            rate: rates[r].as_ref().map(|_| r),
            ..Job::cross(design, false, 0, case)
        }
    }

    /// The step check's run of `case`: the first design on the full model
    /// from cage angle 0 at half the step.
    fn half_step(case: usize) -> Self {
        Job {
            half_step: true,
            ..Job::cross(0, true, 0, case)
        }
    }

    /// The runs that factorise the same Jacobians as this one: the same
    /// design on the same model and profile, any cage angle and case.
    fn group(self) -> Job {
        Job {
            start: 0,
            case: 0,
            ..self
        }
    }

    /// Every run of the study, each once: the step check's, the cross
    /// table's, then the rate study's not among them.
    fn all(designs: usize, starts: usize, cases: usize, rates: &[Option<Setup>]) -> Vec<Job> {
        let mut jobs: Vec<Job> = (0..cases).map(Job::half_step).collect();
        for d in 0..designs {
            for full in [true, false] {
                for k in 0..starts {
                    jobs.extend((0..cases).map(|c| Job::cross(d, full, k, c)));
                }
            }
        }
        for d in 0..designs {
            for r in 0..rates.len() {
                for c in 0..cases {
                    let j = Job::at_rate(rates, d, r, c);
                    if !jobs.contains(&j) {
                        jobs.push(j);
                    }
                }
            }
        }
        jobs
    }
}

/// What the run-up study runs on: the profile's set-up, each rate's where
/// it differs from the profile's, the step check's model, and the reduced
/// model's size. Each design's runs need only its own analyses and the
/// baseline's, so they can be made as soon as the design is known.
pub struct Prepared {
    setup: Setup,
    rates: Vec<Option<Setup>>,
    half: RunUpModel,
    reduced_coordinates: usize,
}

impl Prepared {
    /// The study's set-up of `input`, the run-up of `problem`.
    pub fn new(problem: &Problem, built: &Built, input: &InputRunUp) -> Self {
        let setup = Setup::new(problem, built, input);
        let rates = input
            .rates_rad_s2
            .iter()
            .map(|&r| {
                let op = input.operation.at_rate(r);
                (op != input.operation).then(|| Setup::at(problem, built, input, &op))
            })
            .collect();
        let reduced_coordinates =
            coordinates(&setup.reduced.model, &[], &setup.reduced.settings).unwrap_or(0);
        let half = setup.full.at_step(0.5 * setup.full.settings.dt_s);
        Prepared {
            setup,
            rates,
            half,
            reduced_coordinates,
        }
    }

    /// The model a run is made on.
    fn model_of(&self, j: &Job) -> &RunUpModel {
        let s = j
            .rate
            .and_then(|r| self.rates[r].as_ref())
            .unwrap_or(&self.setup);
        if j.half_step {
            &self.half
        } else if j.full {
            &s.full
        } else {
            &s.reduced
        }
    }

    /// Every run of the study of the designs `own`, each once: a design
    /// equal to an earlier one (the run-up optimum kept at the steady
    /// optimum) is that one's runs.
    fn jobs(&self, own: &[Windowed]) -> Vec<Job> {
        let first = super::first_equal(own);
        let (nk, nc) = (
            self.setup.cage_starts_rad.len(),
            self.setup.full.cases.len(),
        );
        let mut jobs = Job::all(own.len(), nk, nc, &self.rates);
        jobs.retain(|j| first[j.design] == j.design);
        jobs
    }

    /// `jobs` in parallel, in one pool, the longest first (a run's cost:
    /// its steps times its coordinates; a run `reused` gives costs
    /// nothing), the runs of a design on one model and profile sharing
    /// their factorisations; each result in its job's place.
    fn run(
        &self,
        (designs, own, checks): (&[DesignResult], &[Windowed], Option<&RunUpChecks>),
        jobs: &[Job],
        reused: impl Fn(&Job) -> Option<RunPeaks> + Sync,
        stage: &str,
        work: &Work,
    ) -> Result<Vec<RunPeaks>, StudyError> {
        let cost = |j: &Job| -> f64 {
            if reused(j).is_some() {
                return 0.0;
            }
            let m = self.model_of(j);
            let n = [self.reduced_coordinates, self.setup.facts.full_dofs][usize::from(j.full)];
            m.duration_s / m.settings.dt_s * n as f64
        };
        let counter = Counter::new(work.observer, stage, jobs.len());
        // a design's full-model cross table factorises what its run-up
        // check did
        let seed = |g: &Job| {
            let cross = g.full && g.rate.is_none() && !g.half_step;
            checks.filter(|_| cross)?.take_factors(&own[g.design])
        };
        let groups = FactorGroups::new(jobs.iter().filter(|j| reused(j).is_none()), seed);
        longest_first(jobs, cost, |j| {
            let _item = counter.item();
            if let Some(p) = reused(j) {
                return Ok(p);
            }
            work.check()?;
            let (start, m) = (self.setup.cage_starts_rad[j.start], self.model_of(j));
            let end = early_end(designs, j.design, &m.profile);
            Ok(groups.within(j, |f| {
                m.run_sharing_ending(&own[j.design], j.case, start, f, end)
            })?)
        })
    }
}

/// Runs of the run-up study made ahead of it, beside the optimisers.
#[derive(Default)]
pub struct Made(Vec<(Job, RunPeaks)>);

/// The run-up study's runs of `designs[from..]` that nothing made later
/// can give, made now, in parallel: every run but those a transient check
/// gives or may give (cage angle 0: `checks` are the checks run so far,
/// `None` where the plan runs none) and the full-model cross table's of a
/// design the run-up optimiser may run as its candidate (its start,
/// `warm`, `Some(None)` where it does not run): those of the designs with
/// dampers last, once the start is known (not yet known, they are left to
/// the study). A design's full-model cross table begins with its run-up
/// check's factorisations (`shared`). `designs[..from]` are another part's.
pub(super) fn runs_ahead(
    prep: &Prepared,
    designs: &[DesignResult],
    from: usize,
    (warm, checks): (&OnceLock<Option<Windowed>>, Option<&[&TransientReport]>),
    shared: Option<&RunUpChecks>,
    stage: &str,
    work: &Work,
) -> Result<Made, StudyError> {
    let own: Vec<Windowed> = designs.iter().map(|d| windowed(&d.dampers)).collect();
    // a check of the design ran here: whether it gives a run is known
    let checked = |d: usize| {
        checks.is_none_or(|c| {
            c.iter()
                .any(|r| r.design == designs[d].kind && r.run_up_rpm.is_some())
        })
    };
    let from_check =
        |j: &Job| checks.and_then(|c| kept_run(j, &prep.setup, designs, &own[j.design], &[], c));
    let cross_full = |j: &Job| j.full && j.rate.is_none() && !j.half_step;
    let free = |j: &Job| j.start != 0 || checked(j.design) && from_check(j).is_none();
    let gated = |j: &Job| cross_full(j) && !designs[j.design].dampers.is_empty();
    let jobs = prep.jobs(&own);
    let mine = |j: &&Job| j.design >= from && (!cross_full(j) || free(j));
    let first: Vec<Job> = jobs
        .iter()
        .filter(mine)
        .filter(|j| !gated(j))
        .copied()
        .collect();
    let mut made = prep.run((designs, &own, shared), &first, |_| None, stage, work)?;
    let not_candidate = |j: &Job| {
        warm.get()
            .is_some_and(|w| w.as_ref() != Some(&own[j.design]))
    };
    let then: Vec<Job> = jobs
        .iter()
        .filter(mine)
        .filter(|j| gated(j) && not_candidate(j))
        .copied()
        .collect();
    // counted apart: under the same name its count would start again
    let then_stage =
        format!("{stage}: the full-model cross tables once the run-up optimiser's start is known");
    made.extend(prep.run((designs, &own, shared), &then, |_| None, &then_stage, work)?);
    Ok(Made(first.into_iter().chain(then).zip(made).collect()))
}

/// Every design on the run-up measure (full and reduced model, every cage
/// start angle and case), and the rate study; the runs not `made` ahead
/// go in parallel, in one pool, the longest first. The full-model runs of
/// the optimum's candidates, and a check run of the same design, case and
/// cage angle 0 (`checks`), are used instead of running them again, and a
/// rate of the study equal to the profile's takes its runs from the designs'.
/// A design's full-model cross table begins with its run-up check's
/// factorisations where no group has taken them yet (`shared`).
pub(super) fn study(
    (problem, prep, input): (&Problem, &Prepared, &InputRunUp),
    designs: &[DesignResult],
    optimum: Option<RunUpOptimum>,
    (checks, shared): (&[TransientReport], Option<&RunUpChecks>),
    made: &[Made],
    work: &Work,
) -> Result<RunUpStudy, StudyError> {
    let own: Vec<Windowed> = designs.iter().map(|d| windowed(&d.dampers)).collect();
    let jobs = prep.jobs(&own);
    let candidates = optimum.as_ref().map_or(&[][..], |o| &o.candidates[..]);
    let checks: Vec<&TransientReport> = checks.iter().collect();
    let done: HashMap<Job, &RunPeaks> = made
        .iter()
        .flat_map(|m| m.0.iter().map(|(j, p)| (*j, p)))
        .collect();
    let reused = |j: &Job| {
        done.get(j)
            .map(|p| (*p).clone())
            .or_else(|| kept_run(j, &prep.setup, designs, &own[j.design], candidates, &checks))
    };
    let stage = "run-up: designs over the cage angles and rates";
    let flat = prep.run((designs, &own, shared), &jobs, reused, stage, work)?;
    Ok(tables(
        problem,
        prep,
        input,
        designs,
        (&jobs, &flat),
        optimum,
    ))
}

/// The study's tables from its runs, `flat[i]` the peaks of `jobs[i]`.
fn tables(
    problem: &Problem,
    prep: &Prepared,
    input: &InputRunUp,
    designs: &[DesignResult],
    (jobs, flat): (&[Job], &[RunPeaks]),
    optimum: Option<RunUpOptimum>,
) -> RunUpStudy {
    let (setup, rates) = (&prep.setup, &prep.rates);
    let (nk, nc) = (setup.cage_starts_rad.len(), setup.full.cases.len());
    let own: Vec<Windowed> = designs.iter().map(|d| windowed(&d.dampers)).collect();
    let first = super::first_equal(&own);
    let peaks_of = |j: Job| -> &RunPeaks {
        let j = Job {
            design: first[j.design],
            ..j
        };
        &flat[jobs
            .iter()
            .position(|&x| x == j)
            .expect("every job is listed")]
    };
    let per = |d: usize, full: bool| -> Vec<Vec<RunPeaks>> {
        (0..nk)
            .map(|k| {
                (0..nc)
                    .map(|c| peaks_of(Job::cross(d, full, k, c)).clone())
                    .collect()
            })
            .collect()
    };
    let out: Vec<RunUpDesign> = designs
        .iter()
        .enumerate()
        .map(|(d, res)| design_of(problem, setup, res, &per(d, true), &per(d, false)))
        .collect();
    let largest = |f: &dyn Fn(usize) -> Job| {
        (0..nc)
            .map(|c| peaks_of(f(c)).disk_max_m())
            .fold(0.0, f64::max)
    };
    // each design's run-up peak at each rate, on the reduced model from cage angle 0
    let curves = rate_curves(designs, &input.rates_rad_s2, |d, r| {
        largest(&|c| Job::at_rate(rates, d, r, c))
    });
    let mut facts = setup.facts.clone();
    facts.reduced_coordinates = prep.reduced_coordinates;
    let step_check = step_check(
        setup.full.settings.dt_s,
        largest(&|c| Job::cross(0, true, 0, c)),
        largest(&Job::half_step),
        (out[0].full.range_m.1 - out[0].full.range_m.0) / out[0].full.mean_m,
    );
    RunUpStudy {
        profile: facts,
        step_check,
        designs: mark_scatter(out),
        optimum,
        rates: curves,
    }
}

/// Where a run of design `d` along `profile` may end before the profile
/// does ([`EarlyEnd`]): beyond its own and the bare rotor's (the first
/// design's) critical speeds, every whirl (a safeguard: a window switches
/// the dampers, and the design's diagram is of the dampers on), and beyond
/// its dampers' window edges, as far as both Campbell diagrams reach.
fn early_end(designs: &[DesignResult], d: usize, profile: &SpeedProfile) -> Option<EarlyEnd> {
    let pair = [&designs[0], &designs[d]];
    let critical: Vec<f64> = pair
        .iter()
        .flat_map(|r| r.critical_speeds.iter().map(|c| c.speed_rad_s))
        .collect();
    let known = pair
        .iter()
        .map(|r| r.campbell.speeds_rad_s.last().copied().unwrap_or(0.0))
        .fold(f64::INFINITY, f64::min);
    let edges: Vec<f64> = windowed(&designs[d].dampers)
        .windows
        .iter()
        .flat_map(|&(on, off)| [on, off])
        .collect();
    EarlyEnd::past(profile, &critical, known, &edges)
}

/// The study's groups of runs that share their factorisations, each
/// with the runs it has still to see end: a group's factorisations are
/// dropped as its last run ends (the longest first lists a group's runs
/// together: the same cost, in the jobs' order).
struct FactorGroups(Mutex<HashMap<Job, (SharedFactors, usize)>>);

impl FactorGroups {
    /// The groups of the runs to make, each begun with `seed`'s
    /// factorisations of it where it has some.
    fn new<'a>(
        runs: impl Iterator<Item = &'a Job>,
        seed: impl Fn(&Job) -> Option<SharedFactors>,
    ) -> Self {
        let mut map: HashMap<Job, (SharedFactors, usize)> = HashMap::new();
        for j in runs {
            let g = j.group();
            map.entry(g)
                .or_insert_with(|| (seed(&g).unwrap_or_default(), 0))
                .1 += 1;
        }
        FactorGroups(Mutex::new(map))
    }

    /// `run` (the run `job`) with its group's factorisations; the group's
    /// are dropped when its last run has ended.
    fn within<T>(&self, job: &Job, run: impl FnOnce(&SharedFactors) -> T) -> T {
        let group = job.group();
        let factors = {
            let map = self.0.lock().expect("not poisoned");
            map.get(&group)
                .map_or_else(SharedFactors::new, |(f, _)| f.clone())
        };
        let out = run(&factors);
        let mut map = self.0.lock().expect("not poisoned");
        if let Some((_, left)) = map.get_mut(&group) {
            *left -= 1;
            if *left == 0 {
                map.remove(&group);
            }
        }
        out
    }
}

/// A full-model run of the cross table already made: by the run-up
/// optimiser's candidates (any cage angle), or by a transient check (cage
/// angle 0).
fn kept_run(
    j: &Job,
    setup: &Setup,
    designs: &[DesignResult],
    own: &Windowed,
    candidates: &[Candidate],
    checks: &[&TransientReport],
) -> Option<RunPeaks> {
    (j.full && j.rate.is_none() && !j.half_step).then_some(())?;
    if let Some(c) = candidates.iter().find(|c| c.windowed == *own) {
        return Some(c.peaks[j.start][j.case].clone());
    }
    (j.start == 0).then_some(())?;
    checks
        .iter()
        .find(|r| {
            r.design == designs[j.design].kind
                && r.run_up_rpm.is_some()
                && r.case == setup.full.cases[j.case].name
                && r.duration_s == setup.full.duration_s
                && (r.scheme, r.dt_s) == (setup.full.settings.scheme, setup.full.settings.dt_s)
                // a check resumed from a kept snapshot has the peaks of its
                // resumed part only: the study makes the run again
                && r.whole_peaks
        })
        .map(|r| r.result.peaks.clone())
}

/// Each design's run-up peak at each rate (`peak(design, rate)`).
fn rate_curves(
    designs: &[DesignResult],
    rates_rad_s2: &[f64],
    peak: impl Fn(usize, usize) -> f64,
) -> Vec<RateCurve> {
    designs
        .iter()
        .enumerate()
        .map(|(d, res)| RateCurve {
            kind: res.kind,
            points: rates_rad_s2
                .iter()
                .enumerate()
                .map(|(r, &rate)| (rate, peak(d, r)))
                .collect(),
        })
        .collect()
}

/// The step check from the peak at the step `dt_s` and at half of it, the
/// tolerance from `scatter`, the ensemble's range over its mean.
pub fn step_check(dt_s: f64, peak_m: f64, half_step_peak_m: f64, scatter: f64) -> StepCheck {
    let change = (half_step_peak_m - peak_m) / half_step_peak_m;
    let tolerance = STEP_TOLERANCE.max(scatter);
    StepCheck {
        dt_s,
        peak_m,
        half_step_peak_m,
        change,
        tolerance,
        converged: change.abs() <= tolerance,
    }
}

/// One design of the cross table from its runs, `peaks[start][case]` on
/// the full and on the reduced model.
fn design_of(
    problem: &Problem,
    setup: &Setup,
    res: &DesignResult,
    full_peaks: &[Vec<RunPeaks>],
    reduced_peaks: &[Vec<RunPeaks>],
) -> RunUpDesign {
    let w = windowed(&res.dampers);
    let full = measure(&setup.full, full_peaks);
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
        predicted: measure(&setup.reduced, reduced_peaks),
        energy_j: setup.full.energy_j(&w),
        beyond_scatter: false,
    }
}

/// `f` of each job, on the rayon pool's threads, the costliest started
/// first (so no long run is left for one thread at the end); each result
/// in its job's place, whatever the order the runs took. The first error
/// (in the jobs' order, of those run) stops the jobs not yet started.
fn longest_first<J: Sync, T: Send>(
    jobs: &[J],
    cost: impl Fn(&J) -> f64,
    f: impl Fn(&J) -> Result<T, StudyError> + Sync,
) -> Result<Vec<T>, StudyError> {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let costs: Vec<f64> = jobs.iter().map(cost).collect();
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&a, &b| costs[b].total_cmp(&costs[a]).then(a.cmp(&b)));
    let (next, failed) = (AtomicUsize::new(0), AtomicBool::new(false));
    let slots: Vec<Mutex<Option<Result<T, StudyError>>>> =
        jobs.iter().map(|_| Mutex::new(None)).collect();
    let workers = rayon::current_num_threads().clamp(1, jobs.len().max(1));
    (0..workers).into_par_iter().for_each(|_| {
        while !failed.load(Ordering::Relaxed) {
            let Some(&j) = order.get(next.fetch_add(1, Ordering::Relaxed)) else {
                break;
            };
            let r = f(&jobs[j]);
            failed.fetch_or(r.is_err(), Ordering::Relaxed);
            *slots[j].lock().expect("no job panics") = Some(r);
        }
    });
    let mut out = Vec::with_capacity(jobs.len());
    for slot in slots {
        match slot.into_inner().expect("no job panics") {
            Some(Ok(v)) => out.push(v),
            Some(Err(e)) => return Err(e),
            // not started after another job failed: its error follows
            None => {}
        }
    }
    Ok(out)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn pool(n: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    }

    #[test]
    fn every_job_s_result_is_in_its_own_place_whatever_the_order() {
        // Truth: a sequential map of the same jobs; the costs put the jobs
        // in an order unlike theirs (some equal), so a result in the wrong
        // place shows
        let jobs: Vec<u64> = (0..37).collect();
        let cost = |j: &u64| ((j * 7) % 5) as f64;
        let f = |j: &u64| -> Result<u64, StudyError> { Ok(j * j + 3) };
        let expected: Vec<u64> = jobs.iter().map(|j| f(j).unwrap()).collect();
        for n in [1, 2, 3] {
            let got = pool(n).install(|| longest_first(&jobs, cost, f)).unwrap();
            assert_eq!(got, expected, "{n} threads");
        }
        let none: Vec<u64> = Vec::new();
        assert!(longest_first(&none, cost, f).unwrap().is_empty());
    }

    #[test]
    fn a_failing_job_s_error_is_returned() {
        // Truth: job 5 fails, so no result can be returned; the error is its
        // own (it says how many pieces of work: 5)
        let jobs: Vec<usize> = (0..12).collect();
        let f = |j: &usize| -> Result<usize, StudyError> {
            if *j == 5 {
                Err(StudyError::Interrupted {
                    kept: *j,
                    dir: None,
                })
            } else {
                Ok(*j)
            }
        };
        for n in [1, 2] {
            let e = pool(n)
                .install(|| longest_first(&jobs, |j| *j as f64, f))
                .unwrap_err();
            assert!(e.to_string().contains(" 5 completed"), "{n} threads: {e}");
        }
    }
}
