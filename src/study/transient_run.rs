//! Transient runs of a problem: start at the static equilibrium, integrate
//! (through the executor, which keeps the work), and reduce the histories
//! to the figures an engineer reads: orbits per disk, the spectrum of the
//! first disk's motion and, for a run-up, its spectrogram (the waterfall).

use super::transient::run_kept;
use super::work::{ProfileKind, TransientKey, Work};
use super::{Built, DesignKind, DesignResult};
use crate::analysis::spectrum::{amplitude_spectrum, orbit_figures, peaks, Line};
use crate::analysis::transient::{
    InitialState, Integrator, Outcome, Quantity, SpeedProfile, TransientResult, TransientSettings,
};
use crate::damper::FittedDamper;
use crate::error::StudyError;
use crate::input::Problem;
use crate::model::{Axis, Dof};
use crate::units::{rad_s_to_rpm, rpm_to_rad_s};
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
}

impl TransientReport {
    /// Whether the run went to its end.
    pub fn completed(&self) -> bool {
        self.outcome == Outcome::Completed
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
    let n = built.model.dofs();
    let q0 = built.static_position();
    // the static equilibrium unless asked to start at rest at the centre
    let start = InitialState {
        q: if job.from_rest {
            vec![0.0; n]
        } else {
            q0.clone()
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
    let result = run_kept(work, job.key, it)?;
    let seconds = t0.elapsed().as_secs_f64();
    Ok(reduce(built, job, &case.name, &q0, result, seconds))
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
        outcome: result.outcome.clone(),
        disks,
        spectrum: peaks(&full_spectrum, 8),
        varying_compliance_hz,
        newton_per_step: result.newton_iterations as f64 / result.steps.max(1) as f64,
        spectrogram: run_up_rpm.map(|_| spectrogram(signal, &h.speed_rad_s, dt)),
        full_spectrum,
        disk_static_m,
        seconds,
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

/// Constant speed at the baseline's first forward critical speed (0.5 s)
/// and a run-up through the band (2 s), for every design, in the case that
/// governs the baseline's objective; the runs go in parallel.
pub fn transient_checks(
    problem: &Problem,
    built: &Built,
    designs: &[DesignResult],
    work: &Work,
) -> Result<Vec<TransientReport>, StudyError> {
    let base = &designs[0];
    let case = (0..problem.cases.len())
        .max_by(|&a, &b| {
            base.peaks[a]
                .band_peak
                .amplitude_m
                .total_cmp(&base.peaks[b].band_peak.amplitude_m)
        })
        .unwrap_or(0);
    // the critical speed as printed in rpm, back in rad/s: the checks have
    // always run at this value (an ulp from the root at most), kept so
    // that their results do not move
    let crit = base
        .critical_speeds
        .iter()
        .find(|c| c.whirl == crate::analysis::modal::Whirl::Forward)
        .map_or(problem.band_rad_s.0, |c| rpm_to_rad_s(c.speed_rpm()));
    let (lo, hi) = problem.band_rad_s;
    let settings = TransientSettings {
        gravity_m_per_s2: problem.analysis.gravity_m_per_s2,
        ..Default::default()
    };
    let mut jobs = Vec::new();
    for d in designs {
        for (profile, duration, kind) in [
            (SpeedProfile::Constant(crit), 0.5, ProfileKind::Constant),
            (
                SpeedProfile::Ramp {
                    from: 0.8 * lo,
                    to: 1.1 * hi,
                    duration: 2.0,
                },
                2.0,
                ProfileKind::RunUp,
            ),
        ] {
            jobs.push(TransientJob {
                design: d.kind,
                dampers: d.dampers.clone(),
                case,
                profile,
                settings: TransientSettings {
                    duration_s: duration,
                    ..settings
                },
                from_rest: false,
                key: TransientKey::Check {
                    design: d.kind,
                    profile: kind,
                },
            });
        }
    }
    let counter = super::observe::Counter::new(work.observer, "transient checks", jobs.len());
    jobs.par_iter()
        .map(|job| {
            let _item = counter.item();
            run(problem, built, job, work)
        })
        .collect()
}
