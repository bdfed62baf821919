//! Transient runs of a problem: start at the static equilibrium, integrate
//! (through the executor, which keeps the work), and reduce the histories
//! to the figures an engineer reads: orbits per disk, the spectrum of the
//! first disk's motion and, for a run-up, its spectrogram (the waterfall).

use super::shared_run::RunUpChecks;
use super::transient::{run_kept, CANCEL_CHECK_STEPS};
use super::work::{ProfileKind, TransientKey, Work};
use super::{Built, DesignKind, DesignResult};
use crate::analysis::spectrum::{amplitude_spectrum, orbit_figures, peaks, Line};
/// The integration scheme a report names (the report reads it from here).
pub use crate::analysis::transient::Scheme;
use crate::analysis::transient::{
    InitialState, Integrator, Outcome, Quantity, SharedFactors, SpeedProfile, Status,
    TransientResult, TransientSettings,
};
use crate::damper::FittedDamper;
use crate::error::StudyError;
use crate::input::Problem;
use crate::model::{Axis, Dof};
use crate::units::rad_s_to_rpm;
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// What one disk did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DiskFigures {
    /// Mean x over the window (um).
    pub mean_x_um: f64,
    /// Mean y over the window, the static sag included (um).
    pub mean_y_um: f64,
    /// Once-per-revolution orbit major semi-axis, last 0.2 s (constant speed only) (um).
    pub one_x_major_um: Option<f64>,
    /// Largest distance from the mean over the last 0.2 s (um).
    pub r_max_um: f64,
    /// Largest distance from the static position over the run (um).
    pub max_amplitude_um: f64,
    /// Speed at that moment (rpm).
    pub at_rpm: f64,
}

/// Short-time amplitude spectra of the first disk's x motion over a
/// run-up: [`WATERFALL_WINDOW_S`] windows every 0.05 s, lines up to 150 Hz.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spectrogram {
    /// `(speed at the window's middle (rpm), frequency (Hz), amplitude (um))`.
    pub cells: Vec<(f64, f64, f64)>,
    /// Windows along the run.
    pub columns: usize,
    /// Frequency resolution (Hz).
    pub df_hz: f64,
}

/// A transient run, reduced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransientReport {
    /// Design.
    pub design: DesignKind,
    /// Unbalance case.
    pub case: String,
    /// Constant speed (rpm), if constant.
    pub rpm: Option<f64>,
    /// Run-up from, to (rpm), if a ramp.
    pub run_up_rpm: Option<[f64; 2]>,
    /// Simulated time asked for (s).
    pub duration_s: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// Integration scheme, with its parameter.
    pub scheme: Scheme,
    /// Completed, or stopped at a physical limit (the figures then cover the run up to the stop).
    pub outcome: Outcome,
    /// Per disk.
    pub disks: BTreeMap<String, DiskFigures>,
    /// Main peaks of the first disk's x motion over the last half of the run (um).
    pub spectrum: Vec<Line>,
    /// Ball-passage (varying compliance) frequency at the final speed (Hz).
    pub varying_compliance_hz: Option<f64>,
    /// Newton iterations per step, on average.
    pub newton_per_step: f64,
    /// A constant-speed check's steady state, and the linear value beside it.
    pub steady: Option<SteadyCheck>,
    /// A constant-speed check's difference from the linear value, step by
    /// step of the bearing model.
    pub mechanisms: Option<super::mechanisms::Mechanisms>,
    /// The same run at half the step, where it was run: whether the
    /// figures are converged in the step.
    pub step_check: Option<RunStepCheck>,
    /// The whole spectrum the peaks come from (um); not in summary.json.
    #[serde(skip)]
    pub full_spectrum: Vec<Line>,
    /// A run-up's spectrogram; not in summary.json.
    #[serde(skip)]
    pub spectrogram: Option<Spectrogram>,
    /// Each disk's static position `(x, y)` (m), model order; not in summary.json.
    #[serde(skip)]
    pub disk_static_m: Vec<(f64, f64)>,
    /// Wall time of the integration (s); not in summary.json.
    #[serde(skip)]
    pub seconds: f64,
    /// The histories.
    #[serde(skip)]
    pub result: TransientResult,
    /// Whether `result.peaks` are the whole run's (not a run continued
    /// from a kept snapshot, whose peaks start there); not in summary.json.
    #[serde(skip)]
    pub whole_peaks: bool,
}

impl TransientReport {
    /// Whether the run went to its end.
    pub fn completed(&self) -> bool {
        self.outcome == Outcome::Completed
    }
}

impl TransientJob {
    /// The same run from a cage angle [`CAGE_PERTURBATION_RAD`] further,
    /// kept under its own name.
    pub fn perturbed(&self) -> TransientJob {
        TransientJob {
            settings: TransientSettings {
                cage_start_rad: self.settings.cage_start_rad + CAGE_PERTURBATION_RAD,
                ..self.settings
            },
            key: self.key.perturbed(),
            ..self.clone()
        }
    }
}

/// `settings` for a run along `profile`: a run-up or speed table takes
/// the modified Newton of [`super::run_up::REFACTOR_RAD_S`] (its Jacobian
/// factorised again each 1 rad/s of speed, the residual exact, so the
/// same step equations to the Newton tolerance), as `run`'s run-ups do;
/// factorising at every step made a run-up ten times the cost of a
/// constant-speed run of the same length.
pub fn settings_for(profile: &SpeedProfile, settings: TransientSettings) -> TransientSettings {
    TransientSettings {
        refactor_rad_s: match profile {
            SpeedProfile::Constant(_) => settings.refactor_rad_s,
            _ => Some(super::run_up::REFACTOR_RAD_S),
        },
        ..settings
    }
}

/// One transient run of a problem.
#[derive(Debug, Clone)]
pub struct TransientJob {
    /// Which design.
    pub design: DesignKind,
    /// Its dampers.
    pub dampers: Vec<FittedDamper>,
    /// Unbalance case (index in the problem).
    pub case: usize,
    /// Speed against time.
    pub profile: SpeedProfile,
    /// Step, duration, scheme.
    pub settings: TransientSettings,
    /// Start at rest at the centre instead of the static equilibrium.
    pub from_rest: bool,
    /// Under which name its work is kept.
    pub key: TransientKey,
}

/// Run one transient from the static equilibrium (or at rest at the centre
/// with `from_rest`), and reduce it.
pub fn run(
    problem: &Problem,
    built: &Built,
    job: &TransientJob,
    work: &Work,
) -> Result<TransientReport, StudyError> {
    run_sharing(problem, built, job, work, None)
}

/// [`run`], its factorisations shared with the other runs of `factors` if
/// given (the same bits as alone).
pub fn run_sharing(
    problem: &Problem,
    built: &Built,
    job: &TransientJob,
    work: &Work,
    factors: Option<&SharedFactors>,
) -> Result<TransientReport, StudyError> {
    let ran = integrate(problem, built, job, work, factors)?;
    Ok(report(problem, built, job, ran))
}

/// A run integrated, not yet reduced: its result, whether its peaks are
/// the whole run's ([`run_kept`]), and the integration's wall time (s).
pub(super) type Ran = (TransientResult, bool, f64);

/// [`run_sharing`]'s integration.
pub(super) fn integrate(
    problem: &Problem,
    built: &Built,
    job: &TransientJob,
    work: &Work,
    factors: Option<&SharedFactors>,
) -> Result<Ran, StudyError> {
    let n = built.model.dofs();
    // the static equilibrium unless asked to start at rest at the centre
    let start = InitialState {
        q: if job.from_rest {
            vec![0.0; n]
        } else {
            built.static_position()
        },
        v: vec![0.0; n],
        f: vec![0.0; 2 * job.dampers.len()],
    };
    let case = &problem.cases[job.case];
    let t0 = std::time::Instant::now();
    let it = Integrator::new(
        &built.model,
        &job.dampers,
        case,
        &job.profile,
        &start,
        &job.settings,
    )?;
    let it = match factors {
        Some(f) => it.sharing(f),
        None => it,
    };
    let (result, whole_peaks) = run_kept(work, job.key, it)?;
    Ok((result, whole_peaks, t0.elapsed().as_secs_f64()))
}

/// A run to its end, its history recorded over its last `keep` instants
/// alone (a figure of the run's end reads no more), `new(record)` the run
/// from its start recording from there or not: the steps, and so those
/// instants, are the bits of a run recording all. A run that stops before
/// its end is made again recording all (its last instants are not those
/// kept). The cancel token is looked at every [`CANCEL_CHECK_STEPS`] steps;
/// nothing is kept.
pub(super) fn run_tail(
    new: impl Fn(bool) -> Result<Integrator, crate::error::TransientError>,
    keep: usize,
    work: &Work,
) -> Result<TransientResult, StudyError> {
    let it = new(false)?;
    // the first instant kept: 0 is recorded by the start itself
    // at least the last instant: a reader takes the history's end
    let from = (it.steps() + 1).saturating_sub(keep.max(1));
    let to_end = |mut it: Integrator, from: usize| -> Result<TransientResult, StudyError> {
        loop {
            let step = it.state().step;
            if step.is_multiple_of(CANCEL_CHECK_STEPS) && work.cancel.is_set() {
                return Err(work.interrupted());
            }
            if step + 1 == from {
                it.set_recording(true);
            }
            if it.step()? != Status::Running {
                return Ok(it.finish());
            }
        }
    };
    let r = if from == 0 {
        to_end(new(true)?, 0)?
    } else {
        to_end(it, from)?
    };
    if from > 0 && r.outcome != Outcome::Completed {
        return to_end(new(true)?, 0);
    }
    Ok(r)
}

/// [`headline_m`] of constant-speed `job`'s run, and nothing else of it:
/// its largest 1x orbit over the last 0.2 s, that stretch alone recorded
/// ([`run_tail`]), its factorisations shared with the runs of `factors`.
fn orbit_of(
    problem: &Problem,
    built: &Built,
    job: &TransientJob,
    work: &Work,
    factors: &SharedFactors,
) -> Result<f64, StudyError> {
    let (dt, q) = (job.settings.dt_s, built.static_position());
    let n = q.len();
    let start = InitialState {
        q,
        v: vec![0.0; n],
        f: vec![0.0; 2 * job.dampers.len()],
    };
    let new = |record: bool| {
        let settings = TransientSettings {
            record,
            ..job.settings
        };
        let case = &problem.cases[job.case];
        Integrator::new(
            &built.model,
            &job.dampers,
            case,
            &job.profile,
            &start,
            &settings,
        )
        .map(|it| it.sharing(factors))
    };
    let tail = (0.2 / dt).round() as usize;
    let r = run_tail(new, tail, work)?;
    let h = &r.history;
    let k0 = h.len() - tail.min(h.len());
    let w_end = h.speed_rad_s[h.len() - 1];
    // as `reduce` and `headline_m` make it: a figure per disk name, in um
    let mut um = BTreeMap::new();
    for (i, d) in built.model.disks.iter().enumerate() {
        let x = h.series(Quantity::Disk(i), Axis::X).expect("recorded");
        let y = h.series(Quantity::Disk(i), Axis::Y).expect("recorded");
        let fig = orbit_figures(&h.t[k0..], &x[k0..], &y[k0..], w_end);
        um.insert(d.name.clone(), fig.one_x_major_m * 1e6);
    }
    Ok(1e-6 * um.into_values().fold(0.0, f64::max))
}

/// The report of `job`'s run `ran`.
pub(super) fn report(
    problem: &Problem,
    built: &Built,
    job: &TransientJob,
    (result, whole_peaks, seconds): Ran,
) -> TransientReport {
    let q0 = built.static_position();
    let case = &problem.cases[job.case].name;
    TransientReport {
        whole_peaks,
        ..reduce(built, job, case, &q0, result, seconds)
    }
}

/// How far [`run_checked`]'s perturbed run starts the ball cage from the
/// run's own start (rad): far too little to change a run that is not
/// chaotic (a thousandth of a ball's pitch of 0.8 rad), enough for one
/// through the clearance's rattle to take another path.
pub const CAGE_PERTURBATION_RAD: f64 = 1e-3;

/// Run one transient as [`run`] does and, beside it in parallel, the same
/// run at half its step and the same run from a cage angle perturbed by
/// [`CAGE_PERTURBATION_RAD`], to say whether its figures are converged in
/// the step. An implicit scheme stays stable at any step but loses amplitude
/// and phase where the step does not resolve the contacts' and the stiff
/// modes' periods, and no a priori bound tells by how much; and a run
/// through the clearance is chaotic, so a halving moves it by what any
/// perturbation does besides its step error: the perturbed run measures
/// that part.
pub fn run_checked(
    problem: &Problem,
    built: &Built,
    job: &TransientJob,
    work: &Work,
) -> Result<TransientReport, StudyError> {
    let half = TransientJob {
        settings: TransientSettings {
            dt_s: 0.5 * job.settings.dt_s,
            ..job.settings
        },
        key: TransientKey::CommandHalfStep,
        ..job.clone()
    };
    let perturbed = job.perturbed();
    // the run and its perturbed twin factorise the same Jacobians
    let factors = SharedFactors::new();
    let go = |job: &TransientJob| run_sharing(problem, built, job, work, Some(&factors));
    // the half step, the longest, first: it alone takes as long as the other two
    let (at_half, (at_step, other)) = rayon::join(
        || run(problem, built, &half, work),
        || rayon::join(|| go(job), || go(&perturbed)),
    );
    let mut r = at_step?;
    r.step_check = Some(judge_step(&r, &at_half?, &other?));
    Ok(r)
}

/// Whether a run's figure moved under a halving of its step by more than
/// a perturbation alone moves it, and which figure: [`run_checked`]'s
/// verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunStepCheck {
    /// The figure compared.
    pub figure: &'static str,
    /// The figure of the run from the perturbed cage angle (m).
    pub perturbed_m: f64,
    /// `|perturbed - run| / run`: the chaotic scatter.
    pub scatter: f64,
    /// The three runs ended alike (all completed, or all stopped at a
    /// limit); otherwise the step is not converged whatever the figures say.
    pub same_outcome: bool,
    /// The figure at the step and at half of it, within the larger of
    /// [`super::run_up::STEP_TOLERANCE`] and twice the scatter.
    #[serde(flatten)]
    pub check: super::run_up::StepCheck,
}

/// The figure a run's step is judged by, the one its report leads with: at
/// constant speed the largest 1x orbit of a disk over the last 0.2 s (the
/// steady orbit), otherwise the largest excursion of a disk from its
/// static position over the run (m).
fn headline_m(r: &TransientReport) -> (&'static str, f64) {
    let largest =
        |f: &dyn Fn(&DiskFigures) -> f64| 1e-6 * r.disks.values().map(f).fold(0.0, f64::max);
    if r.rpm.is_some() {
        (
            "largest 1x orbit major semi-axis of a disk over the last 0.2 s",
            largest(&|d| d.one_x_major_um.unwrap_or(0.0)),
        )
    } else {
        (
            "largest excursion of a disk from its static position over the run",
            largest(&|d| d.max_amplitude_um),
        )
    }
}

/// The step check of run `r` against the same run `half` at half its step
/// and `perturbed` from a perturbed start: the halving's change is within
/// [`super::run_up::STEP_TOLERANCE`] or twice the change the perturbation
/// brought, where that is more (two paths of a chaotic run differ by up to
/// about twice a typical difference whatever the step).
pub fn judge_step(
    r: &TransientReport,
    half: &TransientReport,
    perturbed: &TransientReport,
) -> RunStepCheck {
    let (figure, at_step) = headline_m(r);
    let (_, at_half) = headline_m(half);
    let (_, perturbed_m) = headline_m(perturbed);
    let scatter = (perturbed_m - at_step).abs() / at_step;
    let same_outcome = r.completed() == half.completed() && r.completed() == perturbed.completed();
    let mut check = super::run_up::step_check(r.dt_s, at_step, at_half, 2.0 * scatter);
    check.converged &= same_outcome;
    RunStepCheck {
        figure,
        perturbed_m,
        scatter,
        same_outcome,
        check,
    }
}

/// The figures of a finished run.
fn reduce(
    built: &Built,
    job: &TransientJob,
    case: &str,
    q0: &[f64],
    result: TransientResult,
    seconds: f64,
) -> TransientReport {
    let h = &result.history;
    let dt = job.settings.dt_s;
    let tail = ((0.2 / dt).round() as usize).min(h.len());
    let k0 = h.len() - tail;
    let map = built.model.dof_map();
    let mut disks = BTreeMap::new();
    let mut disk_static_m = Vec::new();
    for (i, d) in built.model.disks.iter().enumerate() {
        let x = h
            .series(Quantity::Disk(i), Axis::X)
            .expect("disks are recorded");
        let y = h
            .series(Quantity::Disk(i), Axis::Y)
            .expect("disks are recorded");
        let (sx, sy) = (q0[map.rotor(d.node, Dof::X)], q0[map.rotor(d.node, Dof::Y)]);
        disk_static_m.push((sx, sy));
        let (mut worst, mut at) = (0.0f64, 0usize);
        for k in 0..h.len() {
            let r = ((x[k] - sx).powi(2) + (y[k] - sy).powi(2)).sqrt();
            if r > worst {
                worst = r;
                at = k;
            }
        }
        let fig = orbit_figures(&h.t[k0..], &x[k0..], &y[k0..], h.speed_rad_s[h.len() - 1]);
        disks.insert(
            d.name.clone(),
            DiskFigures {
                mean_x_um: fig.mean_x_m * 1e6,
                mean_y_um: fig.mean_y_m * 1e6,
                one_x_major_um: matches!(job.profile, SpeedProfile::Constant(_))
                    .then_some(fig.one_x_major_m * 1e6),
                r_max_um: fig.r_max_m * 1e6,
                max_amplitude_um: worst * 1e6,
                at_rpm: rad_s_to_rpm(h.speed_rad_s[at]),
            },
        );
    }
    // the first disk's x, or the first recorded point's without disks
    let signal: &[f64] = h
        .series(Quantity::Disk(0), Axis::X)
        .or_else(|| h.values.first().map(Vec::as_slice))
        .unwrap_or(&[]);
    let half = h.len() / 2;
    let full_spectrum: Vec<Line> = amplitude_spectrum(&signal[half.min(signal.len())..], dt)
        .into_iter()
        .map(|l| Line {
            freq_hz: l.freq_hz,
            amp: l.amp * 1e6,
        })
        .collect();
    let w_end = h.speed_rad_s[h.len() - 1];
    let varying_compliance_hz = built
        .model
        .bearings
        .iter()
        .find_map(|b| b.ball)
        .map(|bb| bb.varying_compliance_rad_s(w_end) / (2.0 * std::f64::consts::PI));
    let (rpm, run_up_rpm) = match &job.profile {
        SpeedProfile::Constant(w) => (Some(rad_s_to_rpm(*w)), None),
        SpeedProfile::Ramp { from, to, .. } => {
            (None, Some([rad_s_to_rpm(*from), rad_s_to_rpm(*to)]))
        }
        SpeedProfile::Table(v) => (
            None,
            Some([rad_s_to_rpm(v[0].1), rad_s_to_rpm(v[v.len() - 1].1)]),
        ),
    };
    TransientReport {
        design: job.design,
        case: case.to_string(),
        rpm,
        run_up_rpm,
        duration_s: job.settings.duration_s,
        dt_s: dt,
        scheme: job.settings.scheme,
        outcome: result.outcome.clone(),
        disks,
        spectrum: peaks(&full_spectrum, 8),
        varying_compliance_hz,
        newton_per_step: result.newton_iterations as f64 / result.steps.max(1) as f64,
        steady: None,
        mechanisms: None,
        step_check: None,
        spectrogram: run_up_rpm.map(|_| spectrogram(signal, &h.speed_rad_s, dt)),
        full_spectrum,
        disk_static_m,
        seconds,
        whole_peaks: true,
        result,
    }
}

/// The waterfall's window (s): 2.5 Hz lines, fine enough to part modes
/// 10 Hz apart (lp_rotor's 47 and 59 Hz forward modes); a run-up of
/// 1200 rpm/s moves 480 rpm within one.
pub const WATERFALL_WINDOW_S: f64 = 0.4;

/// Short-time spectra of `x` (m) against the speed.
fn spectrogram(x: &[f64], speed_rad_s: &[f64], dt: f64) -> Spectrogram {
    let win = (WATERFALL_WINDOW_S / dt) as usize;
    let hop = ((0.05 / dt) as usize).max(1);
    let f_max = 150.0f64;
    let mut cells = Vec::new();
    let mut k = 0;
    while win > 0 && k + win <= x.len() {
        let spec = amplitude_spectrum(&x[k..k + win], dt);
        let rpm = rad_s_to_rpm(speed_rad_s[k + win / 2]);
        for l in spec.iter().filter(|l| l.freq_hz <= f_max) {
            cells.push((rpm, l.freq_hz, l.amp * 1e6));
        }
        k += hop;
    }
    Spectrogram {
        cells,
        columns: (x.len().saturating_sub(win) / hop).max(1),
        df_hz: 1.0 / (win.max(1) as f64 * dt),
    }
}

/// Time constants of the least damped mode a constant-speed check runs
/// for: the start-up transient has decayed to e^-5 = 0.7 % by then.
pub const TIME_CONSTANTS: f64 = 5.0;
/// Shortest and longest constant-speed check (s).
pub const CHECK_SECONDS: (f64, f64) = (0.5, 20.0);
/// The 1x orbit changing by less than this between the last two windows
/// of a constant-speed run: its envelope has stopped changing. Not tighter:
/// with the bearings' clearance the shaft rattles, and the 1x amplitude of
/// a run that has settled still wanders by 1 to 4 % (lp_rotor, 2820 and
/// 3558 rpm, 4.5 to 4.7 time constants).
pub const STEADY_CHANGE: f64 = 0.05;

/// Whether a constant-speed run reached its steady state, and the linear
/// (harmonic) amplitude it is to be set beside.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SteadyCheck {
    /// The envelope stopped changing (the 1x orbit moved by less than
    /// [`STEADY_CHANGE`] between the last two windows).
    pub steady: bool,
    /// The relative change of the 1x orbit between those windows.
    pub envelope_change: f64,
    /// Time constants `1 / (zeta w)` of the least damped mode at this speed simulated.
    pub time_constants: f64,
    /// The time constant (s).
    pub time_constant_s: f64,
    /// The largest disk orbit of the linear harmonic response at this speed (m).
    pub linear_m: f64,
    /// `run`'s checks: the same run's largest 1x orbit from a cage angle
    /// [`CAGE_PERTURBATION_RAD`] further (m); through the clearance's
    /// rattle the settled orbit is chaotic, and the two differ by its scatter.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub perturbed_m: Option<f64>,
}

/// The duration of a constant-speed check at `speed` for a design whose
/// mode there has damping ratio `zeta`: [`TIME_CONSTANTS`] of it, within
/// [`CHECK_SECONDS`].
pub fn check_duration_s(zeta: f64, speed_rad_s: f64) -> (f64, f64) {
    let tau = 1.0 / (zeta.max(1e-6) * speed_rad_s.max(1e-6));
    (
        (TIME_CONSTANTS * tau).clamp(CHECK_SECONDS.0, CHECK_SECONDS.1),
        tau,
    )
}

/// Whether a finished constant-speed run at `w` reached its steady state:
/// it ran to its end, gave the mode of time constant `tau` at least
/// [`super::findings::STEADY_TIME_CONSTANTS`] of them, and its 1x envelope moved by less
/// than [`STEADY_CHANGE`] between its last two windows (ten revolutions,
/// at least 0.2 s, each).
pub fn judge_steady(
    r: &TransientReport,
    w: f64,
    tau: f64,
    linear_m: f64,
    ndisks: usize,
    dt_s: f64,
) -> SteadyCheck {
    let width = (10.0 * 2.0 * std::f64::consts::PI / w).max(0.2);
    let (a, b) = envelope(&r.result.history, ndisks, width, dt_s);
    let change = if b > 0.0 {
        (b - a).abs() / b
    } else {
        f64::INFINITY
    };
    let time_constants = r.result.steps_taken as f64 * dt_s / tau;
    SteadyCheck {
        steady: r.completed()
            && change < STEADY_CHANGE
            && time_constants >= super::findings::STEADY_TIME_CONSTANTS,
        envelope_change: change,
        time_constants,
        time_constant_s: tau,
        linear_m,
        perturbed_m: None,
    }
}

/// What a constant-speed run at `w` with `dampers` in `case` needs to be
/// judged steady: its duration (from the modal analysis at `w`: the
/// forward mode nearest `w`, see [`check_duration_s`]), the mode's time
/// constant, and the linear steady state there (m).
pub fn steady_plan(
    problem: &Problem,
    built: &Built,
    dampers: &[FittedDamper],
    case: usize,
    w: f64,
) -> Result<(f64, f64, f64), StudyError> {
    let sys = crate::analysis::LinearSystem::new(built.model.clone(), dampers.to_vec())?;
    let modes = crate::analysis::modal::modes_at(&sys, w)?;
    let zeta = modes
        .modes
        .iter()
        .filter(|m| m.whirl == crate::analysis::modal::Whirl::Forward && m.damping_ratio > 0.0)
        .min_by(|a, b| {
            (a.frequency_rad_s - w)
                .abs()
                .total_cmp(&(b.frequency_rad_s - w).abs())
        })
        .map_or(0.005, |m| m.damping_ratio);
    let (duration, tau) = check_duration_s(zeta, w);
    let x = crate::analysis::unbalance::response_at(&sys, &problem.cases[case..=case], w)?;
    Ok((duration, tau, largest_disk_orbit_m(&built.model, &x)))
}

/// The 1x orbit major semi-axis of every disk over the last two windows
/// of `width_s` of a run: `(earlier, last)`, the largest over the disks.
pub(super) fn envelope(
    h: &crate::analysis::transient::History,
    disks: usize,
    width_s: f64,
    dt: f64,
) -> (f64, f64) {
    let w = envelope_steps(width_s, dt);
    if h.len() < 2 * w {
        return (0.0, 0.0);
    }
    let n = h.len();
    let omega = h.speed_rad_s[n - 1];
    let one_x = |a: usize, b: usize| -> f64 {
        (0..disks)
            .map(|i| {
                let x = h.series(Quantity::Disk(i), Axis::X).expect("recorded");
                let y = h.series(Quantity::Disk(i), Axis::Y).expect("recorded");
                orbit_figures(&h.t[a..b], &x[a..b], &y[a..b], omega).one_x_major_m
            })
            .fold(0.0, f64::max)
    };
    (one_x(n - 2 * w, n - w), one_x(n - w, n))
}

/// The instants of each of [`envelope`]'s windows of `width_s`.
pub(super) fn envelope_steps(width_s: f64, dt: f64) -> usize {
    ((width_s / dt).round() as usize).max(2)
}

/// The baseline's forward critical speeds in the band (at most three),
/// else its first forward one, else the band's lower end (rad/s).
fn check_speeds_rad_s(base: &DesignResult, (lo, hi): (f64, f64)) -> Vec<f64> {
    let forward = || {
        base.critical_speeds
            .iter()
            .filter(|c| c.whirl == crate::analysis::modal::Whirl::Forward)
            .map(|c| c.speed_rad_s)
    };
    let crits: Vec<f64> = forward().filter(|&w| w >= lo && w <= hi).take(3).collect();
    if crits.is_empty() {
        vec![forward().next().unwrap_or(lo)]
    } else {
        crits
    }
}

/// The largest disk orbit major semi-axis of the first case of `x` (m).
fn largest_disk_orbit_m(model: &crate::model::Model, x: &faer::Mat<faer::c64>) -> f64 {
    model
        .disks
        .iter()
        .map(|disk| {
            let i = model.dof_map().rotor(disk.node, Dof::X);
            crate::analysis::orbit_major(x[(i, 0)], x[(i + 1, 0)])
        })
        .fold(0.0, f64::max)
}

/// What the nonlinear steady checks and the run-up check of every design
/// run with: the case that governs the baseline's objective, the
/// baseline's forward critical speeds in the band (a constant-speed run at
/// each, long enough for its start-up transient to decay: the steady state
/// of the nonlinear model, to set beside the linear one), and the
/// problem's run-up profile (or, without one, 0.8 to 1.1 times the band in
/// 2 s). A design's checks need only its own linear analyses and the
/// baseline's, so each runs as soon as its design is known.
pub struct CheckPlan {
    case: usize,
    crits: Vec<f64>,
    settings: TransientSettings,
    run_up: SpeedProfile,
    run_up_s: f64,
    run_up_dt_s: f64,
}

/// The constant-speed checks' scheme: generalised-alpha with spectral
/// radius 0.8, the run-ups' (second order, its dissipation confined to the
/// high frequencies).
pub const CHECK_SCHEME: Scheme = super::run_up::RUN_UP_SCHEME;

/// The constant-speed checks' step (s), and their bearing-model runs'.
/// Measured on lp_rotor (baseline and hand design at 2820 and 3558 rpm,
/// couple case, benches/README.md session 17) against the converged
/// figures (both schemes at 2.5e-5 and 1.25e-5 s, agreeing to 0.1 % on the
/// regular runs): on the regular bearing-model runs it errs by 0.75 to 0.8
/// times what Wilson-theta 1.4 at 1e-4 s (the paper's) does (the sharp
/// linear resonance at 3558 rpm 1.4 % against 1.8 %), and the settled
/// orbit's mean over 24 cage angles by at most 2.0 % against Wilson-theta's
/// 2.7 %, in 0.8 of the steps.
pub const CHECK_DT_S: f64 = 1.25e-4;

/// A check to run, with its steady check's `(time constant, linear
/// value)` at constant speed.
type PlannedCheck = (TransientJob, Option<(f64, f64)>);

impl CheckPlan {
    /// The checks' plan of `problem` from the baseline's analyses.
    pub fn new(problem: &Problem, base_design: &DesignResult) -> Self {
        // concrete phases only: a worst-phase case is no one transient's forcing
        let case = (0..problem.cases.len())
            .filter(|&c| problem.cases[c].is_concrete())
            .max_by(|&a, &b| {
                base_design.peaks[a]
                    .band_peak
                    .amplitude_m
                    .total_cmp(&base_design.peaks[b].band_peak.amplitude_m)
            })
            .unwrap_or(0);
        let (lo, hi) = problem.band_rad_s;
        let settings = TransientSettings {
            gravity_m_per_s2: problem.analysis.gravity_m_per_s2,
            scheme: CHECK_SCHEME,
            dt_s: CHECK_DT_S,
            ..Default::default()
        };
        // the run-up on the run-up study's step (and scheme, `jobs_of`),
        // so that the study takes this run as its own
        let (run_up, run_up_s, run_up_dt_s) = match &problem.run_up {
            Some(r) => (
                super::run_up::profile_of(&r.operation),
                r.operation.duration_s(),
                r.dt_s,
            ),
            None => (
                SpeedProfile::Ramp {
                    from: 0.8 * lo,
                    to: 1.1 * hi,
                    duration: 2.0,
                },
                2.0,
                TransientSettings::default().dt_s,
            ),
        };
        CheckPlan {
            case,
            crits: check_speeds_rad_s(base_design, (lo, hi)),
            settings,
            run_up,
            run_up_s,
            run_up_dt_s,
        }
    }

    /// Design `d`'s checks: constant speed at each check speed, each with
    /// the time constant of the design's mode nearest it, then the run-up.
    /// No harmonic solve: the linear values are solved for the runs made
    /// alone ([`CheckPlan::part`]), once each.
    pub fn jobs_of(&self, d: &DesignResult) -> Vec<(TransientJob, Option<f64>)> {
        let (case, settings) = (self.case, self.settings);
        let mut jobs = Vec::new();
        for (k, &w) in self.crits.iter().enumerate() {
            // the design's own mode nearest this speed sets how long to run
            let zeta = d
                .critical_speeds
                .iter()
                .filter(|c| c.whirl == crate::analysis::modal::Whirl::Forward)
                .min_by(|a, b| {
                    (a.speed_rad_s - w)
                        .abs()
                        .total_cmp(&(b.speed_rad_s - w).abs())
                })
                .map_or(0.005, |c| c.damping_ratio);
            let (duration, tau) = check_duration_s(zeta, w);
            let job = TransientJob {
                design: d.kind,
                dampers: d.dampers.clone(),
                case,
                profile: SpeedProfile::Constant(w),
                settings: TransientSettings {
                    duration_s: duration,
                    ..settings
                },
                from_rest: false,
                key: TransientKey::Check {
                    design: d.kind,
                    profile: ProfileKind::Constant(k),
                },
            };
            jobs.push((job, Some(tau)));
        }
        let run_up = &self.run_up;
        let settings = TransientSettings {
            duration_s: self.run_up_s,
            dt_s: self.run_up_dt_s,
            scheme: super::run_up::RUN_UP_SCHEME,
            ..settings
        };
        let job = TransientJob {
            design: d.kind,
            dampers: d.dampers.clone(),
            case,
            profile: run_up.clone(),
            settings: settings_for(run_up, settings),
            from_rest: false,
            key: TransientKey::Check {
                design: d.kind,
                profile: ProfileKind::RunUp,
            },
        };
        jobs.push((job, None));
        jobs
    }

    /// The checks of `designs`, in order, each design's [`CheckPlan::jobs_of`]
    /// one after the other, and the first job equal to each (a design
    /// equal to an earlier one, the run-up optimum kept at the steady
    /// optimum, takes that one's runs under its own name).
    fn jobs(&self, designs: &[DesignResult]) -> (Vec<(TransientJob, Option<f64>)>, Vec<usize>) {
        let jobs: Vec<_> = designs.iter().flat_map(|d| self.jobs_of(d)).collect();
        let runs: Vec<_> = jobs
            .iter()
            .map(|(a, _)| (&a.dampers, a.case, &a.profile, &a.settings, a.from_rest))
            .collect();
        let first = super::first_equal(&runs);
        (jobs, first)
    }

    /// The checks of `designs[from..]` not equal to an earlier design's,
    /// run in parallel now (`designs[..from]` are another part's), each
    /// constant-speed one beside its linear value.
    pub(super) fn part(
        &self,
        (problem, built, base): (&Problem, &Built, &crate::analysis::LinearSystem),
        (designs, from): (&[DesignResult], usize),
        shared: &RunUpChecks,
        work: &Work,
    ) -> Result<CheckPart, StudyError> {
        // every design has as many checks
        let before = from * (self.crits.len() + 1);
        let (jobs, first) = self.jobs(designs);
        let mine: Vec<usize> = (before..jobs.len()).filter(|&i| first[i] == i).collect();
        let planned = mine
            .iter()
            .map(|&i| {
                let (job, tau) = &jobs[i];
                let check = match (tau, &job.profile) {
                    (Some(tau), SpeedProfile::Constant(w)) => {
                        let sys = base.with_dampers(job.dampers.clone());
                        let cases = &problem.cases[job.case..=job.case];
                        let x = crate::analysis::unbalance::response_at(&sys, cases, *w)?;
                        Some((*tau, largest_disk_orbit_m(&built.model, &x)))
                    }
                    _ => None,
                };
                Ok((job.clone(), check))
            })
            .collect::<Result<Vec<PlannedCheck>, StudyError>>()?;
        let (jobs_u, checks_u): (Vec<TransientJob>, Vec<_>) = planned.into_iter().unzip();
        let reports = run_checks((problem, built, shared), &jobs_u, &checks_u, work)?;
        Ok(CheckPart(mine.into_iter().zip(reports).collect()))
    }

    /// Every design's checks, in the designs' order, from the `parts`
    /// that ran them.
    pub fn assemble(&self, designs: &[DesignResult], parts: &[CheckPart]) -> Vec<TransientReport> {
        let (jobs, first) = self.jobs(designs);
        let ran = |i: usize| {
            parts
                .iter()
                .flat_map(|p| &p.0)
                .find(|(j, _)| *j == i)
                .map(|(_, r)| r)
                .expect("every first job ran in a part")
        };
        jobs.iter()
            .zip(&first)
            .map(|((job, _), &f)| TransientReport {
                design: job.design,
                ..ran(f).clone()
            })
            .collect()
    }
}

/// Checks run by one part of the study: `(index among every design's
/// checks, report)`.
pub struct CheckPart(Vec<(usize, TransientReport)>);

impl CheckPart {
    /// The reports, each of the design whose checks ran it.
    pub fn reports(&self) -> impl Iterator<Item = &TransientReport> {
        self.0.iter().map(|(_, r)| r)
    }
}

/// Run `jobs` in parallel, each constant-speed one judged steady against
/// its `checks` entry `(time constant, linear value)`, and their mechanisms.
fn run_checks(
    (problem, built, shared): (&Problem, &Built, &RunUpChecks),
    jobs: &[TransientJob],
    checks: &[Option<(f64, f64)>],
    work: &Work,
) -> Result<Vec<TransientReport>, StudyError> {
    let counter = super::observe::Counter::new(work.observer, "transient checks", jobs.len());
    let ndisks = built.model.disks.len();
    let mut reports = jobs
        .par_iter()
        .zip(checks)
        .map(|(job, check)| {
            let _item = counter.item();
            let (Some((tau, linear_m)), SpeedProfile::Constant(w)) = (check, &job.profile) else {
                // a run-up: the run-up study's run too, made once
                let ran = shared.check(job, work)?;
                return Ok(report(problem, built, job, ran));
            };
            // the settled orbit's chaotic scatter: the same run from a
            // perturbed cage (the same factorisations), of which only that
            // orbit is read (not kept: a resume makes it again)
            let factors = SharedFactors::new();
            let (r, twin) = rayon::join(
                || run_sharing(problem, built, job, work, Some(&factors)),
                || orbit_of(problem, built, &job.perturbed(), work, &factors),
            );
            let mut r = r?;
            r.steady = Some(SteadyCheck {
                perturbed_m: Some(twin?),
                ..judge_steady(&r, *w, *tau, *linear_m, ndisks, job.settings.dt_s)
            });
            Ok(r)
        })
        .collect::<Result<Vec<_>, StudyError>>()?;
    attach_mechanisms(problem, built, jobs, &mut reports, work)?;
    Ok(reports)
}

/// Decompose each constant-speed check's difference from the linear value
/// ([`super::mechanisms`]): its linear-bearing and zero-clearance runs, in
/// parallel, on the reduced model, beside the check itself and the
/// design's run-up peak.
fn attach_mechanisms(
    problem: &Problem,
    built: &Built,
    jobs: &[TransientJob],
    reports: &mut [TransientReport],
    work: &Work,
) -> Result<(), StudyError> {
    use super::mechanisms::{mechanism_run_from, mechanism_start};
    use super::mechanisms::{BearingModel, MechanismRun, Mechanisms};
    let extra: Vec<(usize, BearingModel)> = reports
        .iter()
        .enumerate()
        .filter(|(_, r)| r.steady.is_some())
        .flat_map(|(i, _)| {
            [BearingModel::LinearBearings, BearingModel::HertzNoClearance].map(|m| (i, m))
        })
        .collect();
    // each bearing model's static equilibrium, every design's start
    let steps = [BearingModel::LinearBearings, BearingModel::HertzNoClearance];
    let g = problem.analysis.gravity_m_per_s2;
    let starts = match extra.is_empty() {
        true => Vec::new(),
        false => steps
            .par_iter()
            .map(|&m| mechanism_start(built, m, g))
            .collect::<Result<Vec<_>, StudyError>>()?,
    };
    let counter = super::observe::Counter::new(work.observer, "bearing-model steps", extra.len());
    let runs = extra
        .par_iter()
        .map(|&(i, model)| {
            let _item = counter.item();
            if work.cancel.is_set() {
                return Err(work.interrupted());
            }
            let (job, r) = (&jobs[i], &reports[i]);
            let SpeedProfile::Constant(w) = job.profile else {
                unreachable!("steady checks run at constant speed")
            };
            let duration = super::mechanisms::mechanism_duration_s(r.duration_s);
            let settings = TransientSettings {
                reduction_cutoff_hz: Some(super::mechanisms::MECHANISM_CUTOFF_HZ),
                ..job.settings
            };
            let q = starts[steps.iter().position(|&s| s == model).expect("a step")].clone();
            let run = (&job.dampers[..], job.case, w, duration);
            mechanism_run_from((problem, built, work), run, (model, settings), q)
        })
        .collect::<Result<Vec<MechanismRun>, StudyError>>()?;
    let peaks: Vec<(DesignKind, (f64, f64))> = reports
        .iter()
        .filter(|r| r.run_up_rpm.is_some())
        .filter_map(|r| {
            r.disks
                .values()
                .max_by(|a, b| a.max_amplitude_um.total_cmp(&b.max_amplitude_um))
                .map(|d| (r.design, (d.at_rpm, d.max_amplitude_um * 1e-6)))
        })
        .collect();
    for (pair, run) in extra.chunks(2).zip(runs.chunks(2)) {
        let r = &mut reports[pair[0].0];
        let check = MechanismRun {
            bearing_model: BearingModel::HertzClearance,
            scenario: BearingModel::HertzClearance.scenario(),
            amplitude_m: r
                .disks
                .values()
                .filter_map(|d| d.one_x_major_um)
                .fold(0.0, f64::max)
                * 1e-6,
            steady: r.steady.as_ref().is_some_and(|s| s.steady),
            envelope_change: r
                .steady
                .as_ref()
                .map_or(f64::INFINITY, |s| s.envelope_change),
            outcome: r.outcome.clone(),
        };
        let linear_m = r.steady.as_ref().map_or(0.0, |s| s.linear_m);
        let mut m = Mechanisms::new(linear_m, [run[0].clone(), run[1].clone(), check]);
        // the run-up's peak is this resonance's only if it lies near it
        let near = |rpm: f64| r.rpm.is_some_and(|c| (rpm - c).abs() <= 0.1 * c);
        m.run_up_peak = peaks
            .iter()
            .find(|p| p.0 == r.design && near(p.1 .0))
            .map(|p| p.1);
        r.mechanisms = Some(m);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint::{Cancel, Store};

    fn lp_rotor() -> (Problem, Built) {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/lp_rotor.toml");
        let p = Problem::from_file(std::path::Path::new(path)).unwrap();
        let b = crate::study::build(&p).unwrap();
        (p, b)
    }

    /// Work kept nowhere, never cancelled, told to no one.
    fn silent<'a>(store: &'a Store, cancel: &'a Cancel) -> Work<'a> {
        Work {
            store,
            cancel,
            observer: &crate::study::Silent,
        }
    }

    /// A check-like constant-speed run of the hand design at 2820 rpm.
    fn job(p: &Problem, settings: TransientSettings) -> TransientJob {
        TransientJob {
            design: DesignKind::Hand,
            dampers: p.hand_dampers().unwrap(),
            case: p.cases.iter().position(|c| c.name == "couple").unwrap(),
            profile: SpeedProfile::Constant(2820.0 * std::f64::consts::PI / 30.0),
            settings,
            from_rest: false,
            key: TransientKey::Check {
                design: DesignKind::Hand,
                profile: ProfileKind::Constant(0),
            },
        }
    }

    // Truth: the same run recording every instant. Its last `keep`
    // instants are those a run recording them alone holds, bit for bit;
    // and one that stops before its end (here at once, its divergence
    // limit below the static sag) is made again recording all.
    #[test]
    fn a_run_recording_its_last_stretch_alone_has_those_instants_bits() {
        let (p, b) = lp_rotor();
        let (store, cancel) = (Store::none(), Cancel::never());
        let work = silent(&store, &cancel);
        let settings = TransientSettings {
            dt_s: CHECK_DT_S,
            duration_s: 0.3,
            scheme: CHECK_SCHEME,
            reduction_cutoff_hz: Some(super::super::mechanisms::MECHANISM_CUTOFF_HZ),
            ..Default::default()
        };
        for (divergence_m, keep) in [(0.01, 700), (1e-9, 700), (0.01, 5000)] {
            let j = job(&p, settings);
            let q = b.static_position();
            let start = InitialState {
                v: vec![0.0; q.len()],
                q,
                f: vec![0.0; 2 * j.dampers.len()],
            };
            let new = |record: bool| {
                let s = TransientSettings {
                    record,
                    divergence_m,
                    ..j.settings
                };
                Integrator::new(
                    &b.model,
                    &j.dampers,
                    &p.cases[j.case],
                    &j.profile,
                    &start,
                    &s,
                )
            };
            let mut all = new(true).unwrap();
            while all.step().unwrap() == Status::Running {}
            let all = all.finish();
            let tail = run_tail(new, keep, &work).unwrap();
            let (h, t) = (&all.history, &tail.history);
            let from = match all.outcome {
                Outcome::Completed => h.len().saturating_sub(keep),
                _ => 0,
            };
            assert_eq!(t.len(), h.len() - from, "keep {keep}, limit {divergence_m}");
            assert_eq!(format!("{:?}", &h.t[from..]), format!("{:?}", t.t));
            for (a, b) in h.values.iter().zip(&t.values) {
                assert_eq!(format!("{:?}", &a[from..]), format!("{b:?}"));
            }
            assert_eq!(all.outcome, tail.outcome);
        }
    }

    // Truth: the figure the perturbed twin gave as a whole run, its report's
    // headline (the largest 1x orbit of a disk over the last 0.2 s).
    #[test]
    fn a_twin_s_orbit_is_its_whole_run_s_headline() {
        let (p, b) = lp_rotor();
        let (store, cancel) = (Store::none(), Cancel::never());
        let work = silent(&store, &cancel);
        let j = job(
            &p,
            TransientSettings {
                dt_s: CHECK_DT_S,
                duration_s: 0.5,
                scheme: CHECK_SCHEME,
                ..Default::default()
            },
        )
        .perturbed();
        let whole = run(&p, &b, &j, &work).unwrap();
        let orbit = orbit_of(&p, &b, &j, &work, &SharedFactors::new()).unwrap();
        assert_eq!(headline_m(&whole).1.to_bits(), orbit.to_bits());
        assert!(orbit > 0.0);
    }
}
