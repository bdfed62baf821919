//! The run-up design problem: the dampers judged on how far the disks move
//! while the machine runs through its profile, from the nonlinear
//! transient (Hertz ball bearings with clearance, gravity, the
//! electromagnet states, the semi-active windows), and each damper's
//! switch-on and switch-off speeds chosen with its five variables.
//!
//! Variables per damper: `ln [R, N, V, G, k_m, w_on, w_off]`. The rotor
//! sees a damper only through `k_m`, `k_EM`, `w_RL` and its window, so the
//! objective's sensitivities are taken there, by forward differences (five
//! extra runs per damper, each a change of one of them alone), and carried
//! to the variables through the monomials exactly. The nonlinear run-up peak
//! scatters by a percent or two with details no design controls (the cage
//! angle at the start, round-off: the shaft rattles in the bearing
//! clearance), so the difference steps are wide ([`FD_STEP`]: a secant over
//! the scatter, not a tangent to it) and the solver stops once it predicts
//! less than [`NOISE`] of improvement.

use super::design::{limits, NVAR};
use super::name::{Bound, Label, Name, What};
use super::slp::{Linearised, Minimax, Rejected, Values};
use super::spec::DesignSpec;
use crate::analysis::excursion::{certainly_within, RunPeaks};
use crate::analysis::transient::{
    shared_steps, InitialState, Integrator, SharedFactors, SpeedProfile, Status, TransientSettings,
};
use crate::damper::{DamperDesign, DamperSite, FittedDamper, Monomial, PerVar, Var};
use crate::error::AnalysisError;
use crate::model::{Model, UnbalanceCase};
use rayon::prelude::*;
use std::sync::Mutex;

/// Variables per damper: the five design variables and the window.
pub const NRUN: usize = NVAR + 2;
/// Slot of the switch-on speed in a damper's variables.
pub const ON: usize = NVAR;
/// Slot of the switch-off speed.
pub const OFF: usize = NVAR + 1;
/// Step of the forward differences, in the logarithms.
pub const FD_STEP: f64 = 0.05;
/// Step of the window speeds' differences, in their logarithms (about 1.5 %).
pub const FD_WINDOW_STEP: f64 = 0.015;
/// Relative scatter of the nonlinear run-up peak the solver cannot see
/// below (measured on lp_rotor: +-1..2 %).
pub const NOISE: f64 = 0.01;

/// A run-up of one rotor: the transient set up once, run for any designs.
#[derive(Debug, Clone)]
pub struct RunUpModel {
    /// The model (bearings with their contact laws).
    pub model: Model,
    /// Damper sites in design order (their windows are replaced per design).
    pub sites: Vec<DamperSite>,
    /// The unbalance cases run.
    pub cases: Vec<UnbalanceCase>,
    /// The speed profile.
    pub profile: SpeedProfile,
    /// Its duration (s).
    pub duration_s: f64,
    /// Start displacement (the static equilibrium).
    pub start_q: Vec<f64>,
    /// The integrator's settings (full or reduced model, time step).
    pub settings: TransientSettings,
}

/// A design and its windows (rad/s), per damper.
#[derive(Debug, Clone, PartialEq)]
pub struct Windowed {
    /// The five variables.
    pub designs: Vec<DamperDesign>,
    /// `(on, off)` speeds (rad/s).
    pub windows: Vec<(f64, f64)>,
}

impl Windowed {
    /// The fitted dampers on `sites`.
    pub fn fitted(&self, sites: &[DamperSite]) -> Vec<FittedDamper> {
        sites
            .iter()
            .zip(&self.designs)
            .zip(&self.windows)
            .map(|((s, d), w)| FittedDamper {
                site: DamperSite {
                    window_rad_s: *w,
                    ..s.clone()
                },
                design: *d,
            })
            .collect()
    }

    /// From the optimiser's variables.
    pub fn of(x: &[f64]) -> Self {
        let nd = x.len() / NRUN;
        Windowed {
            designs: (0..nd)
                .map(|d| DamperDesign::from_log(&PerVar::from_fn(|v| x[NRUN * d + v.index()])))
                .collect(),
            windows: (0..nd)
                .map(|d| (x[NRUN * d + ON].exp(), x[NRUN * d + OFF].exp()))
                .collect(),
        }
    }

    /// The optimiser's variables.
    pub fn variables(&self) -> Vec<f64> {
        self.designs
            .iter()
            .zip(&self.windows)
            .flat_map(|(d, w)| {
                let mut v = d.to_log().0.to_vec();
                v.extend([w.0.ln(), w.1.ln()]);
                v
            })
            .collect()
    }
}

impl RunUpModel {
    /// The peaks of each case, for the designs with their windows, the cage
    /// starting at `cage_start_rad`; the cases run in parallel, sharing
    /// their factorisations.
    pub fn peaks(&self, w: &Windowed, cage_start_rad: f64) -> Result<Vec<RunPeaks>, AnalysisError> {
        let jobs: Vec<usize> = (0..self.cases.len()).collect();
        let factors = SharedFactors::new();
        jobs.par_iter()
            .map(|&c| self.run_sharing(w, c, cage_start_rad, &factors))
            .collect()
    }

    /// The same run-up at another time step.
    pub fn at_step(&self, dt_s: f64) -> Self {
        RunUpModel {
            settings: TransientSettings {
                dt_s,
                ..self.settings
            },
            ..self.clone()
        }
    }

    /// One case.
    pub fn run(
        &self,
        w: &Windowed,
        case: usize,
        cage_start_rad: f64,
    ) -> Result<RunPeaks, AnalysisError> {
        to_end(self.integrator(w, case, cage_start_rad, None)?)
    }

    /// [`RunUpModel::run`], its factorisations shared with the other runs
    /// of `factors` (the same bits as alone).
    pub fn run_sharing(
        &self,
        w: &Windowed,
        case: usize,
        cage_start_rad: f64,
        factors: &SharedFactors,
    ) -> Result<RunPeaks, AnalysisError> {
        to_end(self.integrator(w, case, cage_start_rad, Some(factors))?)
    }

    /// [`RunUpModel::run_sharing`], ended where `end` lets it end (the
    /// same peaks: see [`EarlyEnd`]).
    pub fn run_sharing_ending(
        &self,
        w: &Windowed,
        case: usize,
        cage_start_rad: f64,
        factors: &SharedFactors,
        end: Option<EarlyEnd>,
    ) -> Result<RunPeaks, AnalysisError> {
        let it = self.integrator(w, case, cage_start_rad, Some(factors))?;
        to_end_or_early(it, end, &self.profile, self.settings.dt_s)
    }

    /// One case ended where `end` lets it end: the whole result (its
    /// steps taken beside the steps of the profile).
    pub fn run_ending(
        &self,
        w: &Windowed,
        case: usize,
        cage_start_rad: f64,
        end: Option<EarlyEnd>,
    ) -> Result<crate::analysis::transient::TransientResult, AnalysisError> {
        let mut it = self.integrator(w, case, cage_start_rad, None)?;
        step_to_end_or_early(&mut it, end, &self.profile, self.settings.dt_s)?;
        Ok(it.finish())
    }

    /// One case of the designs `w`, at its start, sharing its
    /// factorisations with the runs of `factors` if given.
    fn integrator(
        &self,
        w: &Windowed,
        case: usize,
        cage_start_rad: f64,
        factors: Option<&SharedFactors>,
    ) -> Result<Integrator, AnalysisError> {
        let dampers = w.fitted(&self.sites);
        let n = self.start_q.len();
        let start = InitialState {
            q: self.start_q.clone(),
            v: vec![0.0; n],
            f: vec![0.0; 2 * dampers.len()],
        };
        let settings = TransientSettings {
            cage_start_rad,
            ..self.settings
        };
        let it = Integrator::new(
            &self.model,
            &dampers,
            &self.cases[case],
            &self.profile,
            &start,
            &settings,
        )
        .map_err(|e| AnalysisError::NonFinite {
            context: format!("setting up the run-up: {e}"),
            hint: "check [run_up]".into(),
        })?;
        Ok(match factors {
            Some(f) => it.sharing(f),
            None => it,
        })
    }

    /// One case of `w`, leaving for each of `variants` whose run shares
    /// its first steps with this one ([`shared_steps`]) a copy of the run
    /// after those steps, refitted with the variant's dampers: continued
    /// to its end, each gives that variant's run to the last bit, without
    /// its common part. `None` for a variant that differs from the start.
    pub fn run_forking(
        &self,
        w: &Windowed,
        variants: &[Windowed],
        case: usize,
        cage_start_rad: f64,
    ) -> Result<(RunPeaks, Vec<Option<Integrator>>), AnalysisError> {
        self.run_forking_sharing(w, variants, case, cage_start_rad, None)
    }

    /// [`RunUpModel::run_forking`], its factorisations (and its forks')
    /// shared with the other runs of `factors` if given.
    pub fn run_forking_sharing(
        &self,
        w: &Windowed,
        variants: &[Windowed],
        case: usize,
        cage_start_rad: f64,
        factors: Option<&SharedFactors>,
    ) -> Result<(RunPeaks, Vec<Option<Integrator>>), AnalysisError> {
        let forks = self.forks(w, variants);
        let mut run = self.forking(w, &forks, case, cage_start_rad, factors)?;
        run.advance(&forks, usize::MAX)?;
        Ok(run.finish(&forks))
    }

    /// Each of `variants`' dampers and the step where it first acts
    /// differently from `w` ([`shared_steps`]): the same in every case and
    /// from every cage angle, so found once for all of a point's runs.
    fn forks(&self, w: &Windowed, variants: &[Windowed]) -> Forks {
        let own = w.fitted(&self.sites);
        let fitted: Vec<_> = variants.iter().map(|v| v.fitted(&self.sites)).collect();
        let at = fitted
            .iter()
            .map(|v| shared_steps(&self.profile, &self.settings, &own, v))
            .collect();
        Forks { fitted, at }
    }

    /// [`RunUpModel::run_forking_sharing`] with the variants' [`Forks`]
    /// known, at its start, to be stepped ([`ForkingRun::advance`]).
    fn forking(
        &self,
        w: &Windowed,
        forks: &Forks,
        case: usize,
        cage_start_rad: f64,
        factors: Option<&SharedFactors>,
    ) -> Result<ForkingRun, AnalysisError> {
        Ok(ForkingRun {
            it: self.integrator(w, case, cage_start_rad, factors)?,
            forks: vec![None; forks.fitted.len()],
            ended: false,
        })
    }

    /// Electrical energy of one run-up, all dampers, both axes (J): each
    /// pair takes `V^2 / R` while its window is on.
    pub fn energy_j(&self, w: &Windowed) -> f64 {
        w.designs
            .iter()
            .zip(&w.windows)
            .map(|(d, win)| {
                2.0 * d.v_volt.powi(2) / d.r_ohm
                    * self.profile.time_within(win.0, win.1, self.duration_s)
            })
            // not sum(): an empty f64 sum is -0.0
            .fold(0.0, |a, e| a + e)
    }
}

/// A point's forks: each variant's fitted dampers and the step where its
/// run leaves the point's.
struct Forks {
    fitted: Vec<Vec<FittedDamper>>,
    at: Vec<usize>,
}

/// A run of [`RunUpModel::run_forking_sharing`] on its way: stepped in stretches
/// it is the same run, to the bit, as stepped at once.
struct ForkingRun {
    it: Integrator,
    /// The copies left so far, per variant.
    forks: Vec<Option<Integrator>>,
    /// Whether the run has ended (its last step taken).
    ended: bool,
}

impl ForkingRun {
    /// Up to `steps` more steps, leaving each variant its copy at its
    /// fork's step.
    fn advance(&mut self, forks: &Forks, steps: usize) -> Result<(), AnalysisError> {
        for _ in 0..steps {
            if self.ended {
                break;
            }
            let s = self.it.state().step;
            for (k, &a) in forks.at.iter().enumerate() {
                if a == s && a > 0 {
                    self.forks[k] = Some(self.it.clone());
                }
            }
            self.ended = self.it.step()? != Status::Running;
        }
        Ok(())
    }

    /// The peaks on the step grid so far (each at most the run's own at
    /// its end, [`Tracker::on_grid`](crate::analysis::excursion::Tracker::on_grid)),
    /// or the run's own once ended.
    fn peaks_so_far(&self) -> RunPeaks {
        if self.ended {
            // what `finish` gives, but its stop (not a value)
            self.it.tracker().refined()
        } else {
            self.it.tracker().on_grid()
        }
    }

    /// The ended run's peaks and the variants' copies, refitted with their
    /// dampers.
    fn finish(self, Forks { fitted, at }: &Forks) -> (RunPeaks, Vec<Option<Integrator>>) {
        debug_assert!(self.ended, "a run finished before its end");
        let (it, mut forks) = (self.it, self.forks);
        // a run that ended inside the common part ends the variant's the same way
        for (k, &a) in at.iter().enumerate() {
            if a > 0 && forks[k].is_none() {
                forks[k] = Some(it.clone());
            }
        }
        for (f, d) in forks.iter_mut().zip(fitted) {
            if let Some(f) = f {
                let fits = f.refit(d);
                debug_assert!(fits, "shared steps imply the same mechanics");
            }
        }
        (it.finish().peaks, forks)
    }
}

/// A run continued to its end: its peaks.
pub fn to_end(mut it: Integrator) -> Result<RunPeaks, AnalysisError> {
    while it.step()? == Status::Running {}
    Ok(it.finish().peaks)
}

/// Where a rising run-up may end before its profile does, its peaks
/// settled: beyond every resonance the profile reaches and every window
/// edge ([`EarlyEnd::past`]), once every tracked point (each disk and
/// support) has stayed within [`EARLY_END_FRACTION`] of its own peak
/// through three checks in a row: the first step past that speed, then
/// each window of [`EARLY_END_REVOLUTIONS`] revolutions. There the
/// start-up's and the resonance passages' free motion has decayed and the
/// forced response may rise towards the profile's end by at most
/// [`EARLY_END_RISE`] (the single-mode bound below, from the critical
/// speeds above it and the Campbell diagram's end): in a linear rotor what
/// is left then stays below half the peak, so the peaks are those of the
/// whole run; the margin is for the bearings' nonlinearity. The critical
/// speeds are those of the Campbell diagram's tracked branches, and
/// sub-harmonic and ball-pass resonances of the clearance are not among
/// them: validated on lp_rotor (benches/README.md, session 15: every run
/// so ended has the whole run's peaks, to the bit; tests/run_up.rs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EarlyEnd {
    /// The speed past which the run may end (rad/s).
    pub past_rad_s: f64,
}

/// The fraction of each point's peak its motion must stay within for the
/// run to end early.
pub const EARLY_END_FRACTION: f64 = 0.25;
/// Revolutions (at the speed then) of each window that must stay within
/// it; at least [`EARLY_END_MIN_WINDOW_S`].
pub const EARLY_END_REVOLUTIONS: f64 = 5.0;
/// The shortest window (s).
pub const EARLY_END_MIN_WINDOW_S: f64 = 0.05;
/// How far beyond a critical speed or a window edge (relative) its
/// resonance or switch may still peak: the bearings' clearance and Hertz
/// law move lp_rotor's critical speeds by about 1 %, the run-up's lag is
/// in the windows' test.
pub const EARLY_END_MARGIN: f64 = 0.1;
/// The largest rise of the forced response from the end's speed to the
/// profile's end that lets a run end: with [`EARLY_END_FRACTION`] it keeps
/// what is left below half the peak.
pub const EARLY_END_RISE: f64 = 2.0;

impl EarlyEnd {
    /// For a run along `profile` of a rotor whose critical speeds
    /// (rad/s, every whirl) are `critical_rad_s`, known up to `known_to_rad_s`,
    /// with its dampers switched at `edges_rad_s`: `None` unless the profile
    /// rises only, every resonance it reaches (a critical speed up to
    /// `1 + EARLY_END_MARGIN` times its end, all known) and every edge
    /// inside it lies `EARLY_END_MARGIN` below its end, and no mode above
    /// (a critical speed beyond that, or one at the Campbell diagram's end,
    /// where an unknown mode may lie) lifts the undamped single-mode
    /// response `w^2 / (wc^2 - w^2)` from there to the end by more than
    /// [`EARLY_END_RISE`].
    pub fn past(
        profile: &SpeedProfile,
        critical_rad_s: &[f64],
        known_to_rad_s: f64,
        edges_rad_s: &[f64],
    ) -> Option<Self> {
        let SpeedProfile::Ramp { from, to, .. } = *profile else {
            return None;
        };
        let reach = to * (1.0 + EARLY_END_MARGIN);
        if !(to > from) || known_to_rad_s < reach {
            return None;
        }
        let top = critical_rad_s
            .iter()
            .chain(edges_rad_s.iter().filter(|&&e| e < to))
            .copied()
            .filter(|&w| w <= reach)
            .fold(from, f64::max);
        let past = top * (1.0 + EARLY_END_MARGIN);
        let forced = |w: f64, wc: f64| w * w / (wc * wc - w * w);
        let rises = critical_rad_s
            .iter()
            .copied()
            .filter(|&w| w > reach)
            .chain([known_to_rad_s])
            .any(|wc| forced(to, wc) > EARLY_END_RISE * forced(past, wc));
        (past < to && !rises).then_some(EarlyEnd { past_rad_s: past })
    }
}

/// A run continued to its end, or to where `end` lets it end: its peaks.
pub fn to_end_or_early(
    mut it: Integrator,
    end: Option<EarlyEnd>,
    profile: &SpeedProfile,
    dt_s: f64,
) -> Result<RunPeaks, AnalysisError> {
    step_to_end_or_early(&mut it, end, profile, dt_s)?;
    Ok(it.finish().peaks)
}

/// Step `it` (a run along `profile` at step `dt_s`) to its end, or to
/// where `end` lets it end.
pub fn step_to_end_or_early(
    it: &mut Integrator,
    end: Option<EarlyEnd>,
    profile: &SpeedProfile,
    dt_s: f64,
) -> Result<(), AnalysisError> {
    let past = end.map_or(f64::INFINITY, |e| e.past_rad_s);
    // each point's largest distance in the window so far, and the
    // window's steps still to come
    let mut window: Vec<f64> = Vec::new();
    let (mut left, mut quiet) = (0usize, 0usize);
    while it.step()? == Status::Running {
        let w = profile.speed(it.state().step as f64 * dt_s).0;
        if w < past {
            continue;
        }
        if window.is_empty() {
            window = it.tracker().positions().map(|_| 0.0).collect();
        }
        for (m, (now, peak)) in window.iter_mut().zip(it.tracker().positions()) {
            // a step certainly within its share of the peak so far is
            // within the window's end's (the peak only grows, the share is
            // exact): it cannot unsettle the window, its distance is not
            // needed; the others' largest decides as the whole window's
            if !certainly_within(now[0], now[1], EARLY_END_FRACTION * peak) {
                *m = m.max(now[0].hypot(now[1]));
            }
        }
        if left > 0 {
            left -= 1;
            continue;
        }
        // a window ended (the first one, of this step alone, only starts
        // them): it counts if every point stayed near rest
        let settled = window
            .iter()
            .zip(it.tracker().positions())
            .all(|(m, (_, peak))| *m <= EARLY_END_FRACTION * peak);
        quiet = if settled { quiet + 1 } else { 0 };
        if quiet > 2 {
            break;
        }
        window.iter_mut().for_each(|m| *m = 0.0);
        let seconds = (EARLY_END_REVOLUTIONS * std::f64::consts::TAU / w.max(1e-9))
            .max(EARLY_END_MIN_WINDOW_S);
        left = (seconds / dt_s).ceil() as usize;
    }
    Ok(())
}

/// What the run-up problem asks for besides the steady design's limits.
#[derive(Debug, Clone, PartialEq)]
pub struct RunUpSpec {
    /// Bounds, limits, power budget and rules of the five variables.
    pub design: DesignSpec,
    /// Where the windows may lie (rad/s): the profile's speeds.
    pub window_range_rad_s: (f64, f64),
    /// Narrowest window (rad/s).
    pub window_min_rad_s: f64,
    /// Energy budget per run-up (J).
    pub energy_budget_j: Option<f64>,
}

/// The problem handed to the SLP.
pub struct RunUpProblem<'a> {
    /// The run-up the designs are judged on (a reduced model, usually).
    pub model: &'a RunUpModel,
    /// The constraints.
    pub spec: &'a RunUpSpec,
    /// The base runs of the latest trial points, with their forks, ended
    /// or given up on their way: an accepted trial's differences continue
    /// from them, a trial tried again goes on from them.
    trials: Mutex<Vec<TrialRuns>>,
    /// The base runs' peaks of the latest evaluated points: a trial of one
    /// of them (the optimum's candidates are judged at points the solver
    /// evaluated) takes them instead of running them again.
    evaluated: Mutex<Vec<(Vec<f64>, Vec<RunPeaks>)>>,
}

/// A point's runs in each case, and the forks of its differences, with
/// the factorisations they share (the differences not forked share them
/// too).
struct BaseRuns {
    cases: Vec<(RunPeaks, Vec<Option<Integrator>>)>,
    factors: SharedFactors,
}

/// A trial point's runs in each case on their way (or ended), with the
/// forks of its differences and the factorisations they share.
struct TrialRuns {
    x: Vec<f64>,
    runs: Vec<ForkingRun>,
    forks: Forks,
    factors: SharedFactors,
}

impl TrialRuns {
    /// Each run `steps` further (in parallel).
    fn advance(&mut self, steps: usize) -> Result<(), AnalysisError> {
        let forks = &self.forks;
        self.runs
            .par_iter_mut()
            .try_for_each(|r| r.advance(forks, steps))
    }

    /// The ended runs' peaks and forks.
    fn ended(self) -> BaseRuns {
        let forks = &self.forks;
        BaseRuns {
            cases: self.runs.into_iter().map(|r| r.finish(forks)).collect(),
            factors: self.factors,
        }
    }
}

/// Steps a trial given up as it runs takes between its tests: a test is
/// some thousandth of a stretch's steps.
const TRIAL_STRETCH: usize = 250;

/// Trial points whose base runs are kept (one per start running at once
/// is enough; a point not kept is run again, to the same numbers).
const KEPT_TRIALS: usize = 4;

/// One perturbation of the forward differences: which damper, which of
/// its dynamic parameters, and the change of the variables that makes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Param {
    Km,
    KEm,
    WRl,
    On,
    Off,
}

const PARAMS: [Param; 5] = [Param::Km, Param::KEm, Param::WRl, Param::On, Param::Off];

impl Param {
    fn step(self) -> f64 {
        match self {
            Param::On | Param::Off => FD_WINDOW_STEP,
            _ => FD_STEP,
        }
    }

    /// The variables moved by the step, changing this parameter alone
    /// (`-k_EM ~ R^-2 N^2 V^2 G^-3`, `w_RL ~ R N^-2 G`).
    fn apply(self, x: &mut [f64], d: usize) {
        let h = self.step();
        let slot = |v: Var| NRUN * d + v.index();
        match self {
            Param::Km => x[slot(Var::Km)] += h,
            Param::KEm => x[slot(Var::V)] += 0.5 * h,
            Param::WRl => {
                x[slot(Var::R)] += h;
                x[slot(Var::V)] += h;
            }
            Param::On => x[NRUN * d + ON] += h,
            Param::Off => x[NRUN * d + OFF] += h,
        }
    }

    /// d ln(parameter) / d x for the variables of its damper.
    fn exponents(self, g: &crate::damper::DamperGeometry) -> [f64; NRUN] {
        let mut e = [0.0; NRUN];
        match self {
            Param::Km => e[Var::Km.index()] = 1.0,
            Param::KEm => e[..NVAR].copy_from_slice(&Monomial::neg_k_em(g).exps.0),
            Param::WRl => e[..NVAR].copy_from_slice(&Monomial::w_rl(g).exps.0),
            Param::On => e[ON] = 1.0,
            Param::Off => e[OFF] = 1.0,
        }
        e
    }
}

/// A value at the base point and at each perturbation, for one output.
struct Differenced {
    base: f64,
    /// Per damper, per parameter.
    perturbed: Vec<[f64; 5]>,
}

impl<'a> RunUpProblem<'a> {
    /// The problem of designing for `model`'s run-up within `spec`.
    pub fn new(model: &'a RunUpModel, spec: &'a RunUpSpec) -> Self {
        RunUpProblem {
            model,
            spec,
            trials: Mutex::new(Vec::new()),
            evaluated: Mutex::new(Vec::new()),
        }
    }
}

impl RunUpProblem<'_> {
    fn dampers(&self) -> usize {
        self.spec.design.dampers.len()
    }

    /// The gradient in the variables of an output known at the base point
    /// and at every perturbation, through the parameters' exponents.
    fn gradient(&self, o: &Differenced, scale: f64) -> Vec<f64> {
        let nd = self.dampers();
        let mut grad = vec![0.0; NRUN * nd];
        for d in 0..nd {
            let g = &self.model.sites[d].geometry;
            for (k, p) in PARAMS.iter().enumerate() {
                let dp = (o.perturbed[d][k] - o.base) / p.step() * scale;
                let e = p.exponents(g);
                for v in 0..NRUN {
                    grad[NRUN * d + v] += dp * e[v];
                }
            }
        }
        grad
    }

    /// Each damper's five perturbations of `x`, in order.
    fn perturbed(&self, x: &[f64]) -> Vec<Windowed> {
        (0..self.dampers())
            .flat_map(|d| {
                PARAMS.iter().map(move |p| {
                    let mut y = x.to_vec();
                    p.apply(&mut y, d);
                    Windowed::of(&y)
                })
            })
            .collect()
    }

    /// The base point's run in every case (in parallel), with the forks of
    /// its perturbations, sharing their factorisations.
    fn base_runs(&self, x: &[f64]) -> Result<BaseRuns, AnalysisError> {
        let mut runs = self.trial_runs(x)?;
        runs.advance(usize::MAX)?;
        Ok(runs.ended())
    }

    /// [`RunUpProblem::base_runs`] at their start.
    fn trial_runs(&self, x: &[f64]) -> Result<TrialRuns, AnalysisError> {
        let (w, variants) = (Windowed::of(x), self.perturbed(x));
        let forks = self.model.forks(&w, &variants);
        let factors = SharedFactors::new();
        let runs = (0..self.model.cases.len())
            .into_par_iter()
            .map(|c| self.model.forking(&w, &forks, c, 0.0, Some(&factors)))
            .collect::<Result<_, _>>()?;
        Ok(TrialRuns {
            x: x.to_vec(),
            runs,
            forks,
            factors,
        })
    }

    /// The values-only samples and constraints of `runs` from their peaks
    /// so far: the trial's own once they have ended, lower bounds of them
    /// before (each peak only grows, and every value with it).
    fn values_so_far(&self, runs: &TrialRuns) -> (Vec<Linearised>, Vec<Linearised>) {
        let peaks: Vec<RunPeaks> = runs.runs.iter().map(ForkingRun::peaks_so_far).collect();
        self.assemble(&runs.x, &vec![peaks; 1 + 5 * self.dampers()])
    }

    /// `runs` continued to their ends, or (`false`) only until `rejected`
    /// holds of their values so far, tested every [`TRIAL_STRETCH`] steps.
    fn go_on(
        &self,
        runs: &mut TrialRuns,
        rejected: Option<&Rejected<'_>>,
    ) -> Result<bool, AnalysisError> {
        let Some(rejected) = rejected else {
            runs.advance(usize::MAX)?;
            return Ok(true);
        };
        while !runs.runs.iter().all(|r| r.ended) {
            let (s, c) = self.values_so_far(runs);
            if rejected(&s, &c) {
                return Ok(false);
            }
            runs.advance(TRIAL_STRETCH)?;
        }
        Ok(true)
    }

    /// [`Minimax::trial_unless`], `rejected` or not: a point evaluated
    /// lately takes its base runs' peaks, a point tried lately goes on from
    /// its runs (ended or given up), and a point new to the store is run
    /// and kept.
    fn tried(
        &self,
        x: &[f64],
        rejected: Option<&Rejected<'_>>,
    ) -> Result<Option<Values>, AnalysisError> {
        let known = {
            let e = self.evaluated.lock().expect("not poisoned");
            e.iter()
                .find(|(y, _)| same_bits(y, x))
                .map(|(_, p)| p.clone())
        };
        if let Some(peaks) = known {
            return Ok(Some(self.assemble(x, &vec![peaks; 1 + 5 * self.dampers()])));
        }
        // a point tried before (a rejected step the SLP's stationarity
        // re-check proposes again at a restored radius that does not bind)
        // has its base runs kept, made from the same inputs; taken out
        // while they go on, put back in their place
        let kept = {
            let mut t = self.trials.lock().expect("not poisoned");
            t.iter()
                .position(|b| same_bits(&b.x, x))
                .map(|i| (i, t.remove(i)))
        };
        let (place, mut runs) = match kept {
            Some((i, r)) => (Some(i), r),
            None => (None, self.trial_runs(x)?),
        };
        let ended = self.go_on(&mut runs, rejected)?;
        let out = ended.then(|| self.values_so_far(&runs));
        let mut t = self.trials.lock().expect("not poisoned");
        match place {
            Some(i) => {
                let i = i.min(t.len());
                t.insert(i, runs);
            }
            None => {
                if t.len() >= KEPT_TRIALS {
                    t.remove(0);
                }
                t.push(runs);
            }
        }
        Ok(out)
    }

    /// Every run the evaluation needs, `[point][case]`: the base point,
    /// then each damper's five perturbations. A perturbation continues the
    /// base run from where it first acts differently (bit-identical to its
    /// own run from the start); the base runs of a trial point are reused.
    fn runs(&self, x: &[f64]) -> Result<Vec<Vec<RunPeaks>>, AnalysisError> {
        let kept = {
            let mut t = self.trials.lock().expect("not poisoned");
            t.iter()
                .position(|b| same_bits(&b.x, x))
                .map(|i| t.remove(i))
        };
        let base = match kept {
            Some(mut b) => {
                b.advance(usize::MAX)?;
                b.ended()
            }
            None => self.base_runs(x)?,
        };
        let variants = self.perturbed(x);
        let nc = base.cases.len();
        let factors = base.factors;
        let mut jobs: Vec<(usize, usize, Option<Integrator>)> = Vec::new();
        let mut peaks: Vec<RunPeaks> = Vec::with_capacity(nc);
        for (c, (p, forks)) in base.cases.into_iter().enumerate() {
            peaks.push(p);
            jobs.extend(forks.into_iter().enumerate().map(|(k, f)| (k, c, f)));
        }
        let flat: Vec<RunPeaks> = jobs
            .into_par_iter()
            .map(|(k, c, fork)| match fork {
                Some(it) => to_end(it),
                None => self.model.run_sharing(&variants[k], c, 0.0, &factors),
            })
            .collect::<Result<_, _>>()?;
        {
            let mut e = self.evaluated.lock().expect("not poisoned");
            if e.len() >= KEPT_TRIALS {
                e.remove(0);
            }
            e.push((x.to_vec(), peaks.clone()));
        }
        let mut out = vec![peaks];
        for k in 0..variants.len() {
            out.push(
                (0..nc)
                    .map(|c| flat[c * variants.len() + k].clone())
                    .collect(),
            );
        }
        Ok(out)
    }

    /// Damper `d`'s monomial limits, its rules over its window, and the
    /// window's order.
    fn damper_constraints(&self, x: &[f64], d: usize, cons: &mut Vec<Linearised>) {
        let nv = x.len();
        let spec = &self.spec.design.dampers[d];
        let site = &self.model.sites[d];
        let g = &site.geometry;
        let xd = PerVar::from_fn(|v| x[NRUN * d + v.index()]);
        let (on, off) = (x[NRUN * d + ON], x[NRUN * d + OFF]);
        let mut push = |name: Name, log_value: f64, exps: [f64; NRUN]| {
            let v = log_value.exp();
            let mut grad = vec![0.0; nv];
            for k in 0..NRUN {
                grad[NRUN * d + k] = v * exps[k];
            }
            cons.push(Linearised {
                name,
                value: v - 1.0,
                grad,
            });
        };
        for l in limits(spec, g, None, self.spec.design.support_power_budget_w) {
            let mut e = [0.0; NRUN];
            e[..NVAR].copy_from_slice(&l.m.exps.0);
            push(Name::damper(d, &site.name, l.bound), l.m.log_at(&xd), e);
        }
        if self.spec.design.pole_zero_rules {
            // w_off / w_RL <= 1
            let pole = Monomial::w_rl(g);
            let mut e = [0.0; NRUN];
            for v in Var::ALL {
                e[v.index()] = -pole.exps[v];
            }
            e[OFF] = 1.0;
            push(
                Name::damper(d, &site.name, Bound::PoleAboveWindow),
                off - pole.log_at(&xd),
                e,
            );
        }
        // w_on + w_min <= w_off
        let m = self.spec.window_min_rad_s;
        let (w_on, w_off) = (on.exp(), off.exp());
        let mut grad = vec![0.0; nv];
        grad[NRUN * d + ON] = w_on / w_off;
        grad[NRUN * d + OFF] = -(w_on + m) / w_off;
        cons.push(Linearised {
            name: Name::damper(d, &site.name, Bound::WindowOrder),
            value: (w_on + m) / w_off - 1.0,
            grad,
        });
        if self.spec.design.pole_zero_rules {
            // w_z / w_on = w_RL (1 - rho) / w_on <= 1, rho = -k_EM / k_m
            let (pole, ratio) = (Monomial::w_rl(g), Monomial::neg_k_em(g).per_var(Var::Km));
            let (wrl, rho) = (pole.log_at(&xd).exp(), ratio.log_at(&xd).exp());
            let value = wrl * (1.0 - rho) / w_on;
            let mut grad = vec![0.0; nv];
            for v in Var::ALL {
                let (ew, er) = (pole.exps[v], ratio.exps[v]);
                grad[NRUN * d + v.index()] = (wrl * ew - wrl * rho * (ew + er)) / w_on;
            }
            grad[NRUN * d + ON] = -value;
            cons.push(Linearised {
                name: Name::damper(d, &site.name, Bound::ZeroBelowWindow),
                value: value - 1.0,
                grad,
            });
        }
    }

    /// Total power over the budget, and energy per run-up over its budget.
    fn power_and_energy(&self, x: &[f64], cons: &mut Vec<Linearised>) {
        let nd = self.dampers();
        let budget = self.spec.design.power_budget_w;
        let power = Monomial::power();
        let mut grad = vec![0.0; x.len()];
        let mut total = 0.0;
        for d in 0..nd {
            let xd = PerVar::from_fn(|v| x[NRUN * d + v.index()]);
            let p = 2.0 * power.log_at(&xd).exp();
            total += p;
            for v in Var::ALL {
                grad[NRUN * d + v.index()] = power.exps[v] * p / budget;
            }
        }
        cons.push(Linearised {
            name: Name::text("total_power"),
            value: total / budget - 1.0,
            grad,
        });
        let Some(e_max) = self.spec.energy_budget_j else {
            return;
        };
        let w = Windowed::of(x);
        let e = self.model.energy_j(&w);
        let mut grad = vec![0.0; x.len()];
        for d in 0..nd {
            let xd = PerVar::from_fn(|v| x[NRUN * d + v.index()]);
            let p = 2.0 * power.log_at(&xd).exp();
            let t_on = self.model.profile.time_within(
                w.windows[d].0,
                w.windows[d].1,
                self.model.duration_s,
            );
            for v in Var::ALL {
                grad[NRUN * d + v.index()] = power.exps[v] * p * t_on / e_max;
            }
            // the time in the window, by central differences of a piecewise-linear function
            for (slot, k) in [(ON, 0), (OFF, 1)] {
                let h: f64 = 1e-6;
                let at = |s: f64| {
                    let mut win = w.windows[d];
                    if k == 0 {
                        win.0 *= s;
                    } else {
                        win.1 *= s;
                    }
                    self.model
                        .profile
                        .time_within(win.0, win.1, self.model.duration_s)
                };
                grad[NRUN * d + slot] = p * (at((h).exp()) - at((-h).exp())) / (2.0 * h) / e_max;
            }
        }
        cons.push(Linearised {
            name: Name::text("run_up_energy"),
            value: e / e_max - 1.0,
            grad,
        });
    }
}

impl Minimax for RunUpProblem<'_> {
    type Error = AnalysisError;

    fn dim(&self) -> usize {
        NRUN * self.dampers()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (wlo, whi) = self.spec.window_range_rad_s;
        let side = |pick: fn(&(f64, f64)) -> f64, w: f64| -> Vec<f64> {
            self.spec
                .design
                .dampers
                .iter()
                .flat_map(|d| {
                    let mut v: Vec<f64> = d.bounds.0.iter().map(|b| pick(b).ln()).collect();
                    v.extend([w.ln(), w.ln()]);
                    v
                })
                .collect()
        };
        (side(|b| b.0, wlo), side(|b| b.1, whi))
    }

    fn evaluate(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        Ok(self.assemble(x, &self.runs(x)?))
    }

    /// The base runs alone (their perturbations' runs continue from them if
    /// the point is accepted): the values, without the runs' gradients.
    fn trial(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        Ok(self.tried(x, None)?.expect("a trial not given up ends"))
    }

    /// [`Minimax::trial`], its runs (the cases side by side) given up
    /// where `rejected` holds of their peaks so far: a peak (of a disk or
    /// a support) only grows along a run, and the values with it.
    fn trial_unless(
        &self,
        x: &[f64],
        rejected: &Rejected<'_>,
    ) -> Result<Option<Values>, AnalysisError> {
        self.tried(x, Some(rejected))
    }

    fn trial_values_only(&self) -> bool {
        true
    }
}

impl RunUpProblem<'_> {
    /// The samples and constraints from the runs `[point][case]`.
    fn assemble(&self, x: &[f64], runs: &[Vec<RunPeaks>]) -> (Vec<Linearised>, Vec<Linearised>) {
        let nd = self.dampers();
        let nc = self.model.cases.len();
        let differenced = |f: &dyn Fn(&RunPeaks) -> f64, c: usize| Differenced {
            base: f(&runs[0][c]),
            perturbed: (0..nd)
                .map(|d| std::array::from_fn(|k| f(&runs[1 + 5 * d + k][c])))
                .collect(),
        };
        let mut samples = Vec::new();
        for c in 0..nc {
            for (i, disk) in self.model.model.disks.iter().enumerate() {
                let o = differenced(&|r: &RunPeaks| r.disks[i].distance_m, c);
                samples.push(Linearised {
                    name: Name::of(What::Disk {
                        label: Label::new(&self.model.cases[c].name),
                        disk: Label::new(&disk.name),
                    }),
                    value: o.base * 1e6,
                    grad: self.gradient(&o, 1e6),
                });
            }
        }
        let mut cons = Vec::new();
        for d in 0..nd {
            self.damper_constraints(x, d, &mut cons);
        }
        self.power_and_energy(x, &mut cons);
        // each support's run-up orbit within gap_ratio G, in every case
        for d in 0..nd {
            let g_m = x[NRUN * d + Var::G.index()].exp();
            let allow = self.spec.design.dampers[d].limits.gap_ratio * g_m;
            for c in 0..nc {
                let o = differenced(&|r: &RunPeaks| r.supports[d].distance_m, c);
                let value = o.base / allow;
                let mut grad = self.gradient(&o, 1.0 / allow);
                grad[NRUN * d + Var::G.index()] -= value;
                cons.push(Linearised {
                    name: Name::damper(d, &self.model.sites[d].name, Bound::SupportOrbit),
                    value: value - 1.0,
                    grad,
                });
            }
        }
        (samples, cons)
    }
}

/// Whether two points are the same to the bit (-0.0 is not 0.0: the runs
/// of one need not be the other's).
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(u, v)| u.to_bits() == v.to_bits())
}
