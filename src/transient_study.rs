//! Transient runs of a problem: start at the static equilibrium, integrate,
//! and reduce the histories to the figures an engineer reads.

use crate::analysis::spectrum::{amplitude_spectrum, orbit_figures, peaks, Line};
use crate::analysis::transient::{
    simulate_kept, InitialState, SpeedProfile, TransientResult, TransientSettings,
};
use crate::analysis::{rad_s_to_rpm, FittedDamper};
use crate::checkpoint::Checkpoints;
use crate::error::AnalysisError;
use crate::input::{Built, Problem};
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

/// A transient run, reduced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TransientReport {
    /// Design label ("none", "hand", "optimized").
    pub design: String,
    /// Unbalance case.
    pub case: String,
    /// Constant speed (rpm), if constant.
    pub rpm: Option<f64>,
    /// Run-up from, to (rpm), if a ramp.
    pub run_up_rpm: Option<[f64; 2]>,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Time step (s).
    pub dt_s: f64,
    /// Per disk.
    pub disks: BTreeMap<String, DiskFigures>,
    /// Main peaks of the first disk's x motion over the last half of the run (um).
    pub spectrum: Vec<Line>,
    /// Ball-passage (varying compliance) frequency at the final speed (Hz).
    pub varying_compliance_hz: Option<f64>,
    /// Newton iterations per step, on average.
    pub newton_per_step: f64,
    /// Wall time of the integration (s); left out of summary.json.
    #[serde(skip)]
    pub seconds: f64,
    /// The histories.
    #[serde(skip)]
    pub result: TransientResult,
}

/// Run one transient, from the static equilibrium (or at rest at the centre with `from_rest`).
#[allow(clippy::too_many_arguments)] // each is one independent choice of the run
pub fn run(
    problem: &Problem,
    built: &Built,
    design: &str,
    dampers: &[FittedDamper],
    case: usize,
    profile: SpeedProfile,
    settings: &TransientSettings,
    from_rest: bool,
    keep: &Checkpoints,
    key: &str,
) -> Result<TransientReport, AnalysisError> {
    let n = built.model.dofs();
    let q0 = built
        .static_equilibrium
        .as_ref()
        .map_or_else(|| vec![0.0; n], |s| s.q.clone());
    // the static equilibrium unless asked to start at rest at the centre
    let start = InitialState {
        q: if from_rest { vec![0.0; n] } else { q0.clone() },
        v: vec![0.0; n],
        f: vec![0.0; 2 * dampers.len()],
    };
    let case_ref = &problem.cases[case];
    let t0 = std::time::Instant::now();
    let result = simulate_kept(
        &built.model,
        dampers,
        case_ref,
        &profile,
        &start,
        settings,
        keep,
        key,
    )?;
    let seconds = t0.elapsed().as_secs_f64();
    let h = &result.history;
    let dt = settings.dt_s;
    let tail = ((0.2 / dt).round() as usize).min(h.t.len());
    let k0 = h.t.len() - tail;
    let mut disks = BTreeMap::new();
    for (i, d) in built.model.disks.iter().enumerate() {
        let (x, y) = (&h.values[2 * i], &h.values[2 * i + 1]);
        let (sx, sy) = (q0[4 * d.node], q0[4 * d.node + 1]);
        let (mut worst, mut at) = (0.0f64, 0usize);
        for k in 0..h.t.len() {
            let r = ((x[k] - sx).powi(2) + (y[k] - sy).powi(2)).sqrt();
            if r > worst {
                worst = r;
                at = k;
            }
        }
        let fig = orbit_figures(&h.t[k0..], &x[k0..], &y[k0..], h.speed_rad_s[h.t.len() - 1]);
        disks.insert(
            d.name.clone(),
            DiskFigures {
                mean_x_um: fig.mean_x_m * 1e6,
                mean_y_um: fig.mean_y_m * 1e6,
                one_x_major_um: matches!(profile, SpeedProfile::Constant(_))
                    .then_some(fig.one_x_major_m * 1e6),
                r_max_um: fig.r_max_m * 1e6,
                max_amplitude_um: worst * 1e6,
                at_rpm: rad_s_to_rpm(h.speed_rad_s[at]),
            },
        );
    }
    let half = h.t.len() / 2;
    let spec: Vec<Line> = amplitude_spectrum(&h.values[0][half..], dt)
        .into_iter()
        .map(|l| Line {
            freq_hz: l.freq_hz,
            amp: l.amp * 1e6,
        })
        .collect();
    let w_end = h.speed_rad_s[h.t.len() - 1];
    let vc = built
        .model
        .bearings
        .iter()
        .find_map(|b| b.ball)
        .map(|bb| bb.varying_compliance_rad_s(w_end) / (2.0 * std::f64::consts::PI));
    let (rpm, run_up_rpm) = match &profile {
        SpeedProfile::Constant(w) => (Some(rad_s_to_rpm(*w)), None),
        SpeedProfile::Ramp { from, to, .. } => {
            (None, Some([rad_s_to_rpm(*from), rad_s_to_rpm(*to)]))
        }
        SpeedProfile::Table(v) => (
            None,
            Some([rad_s_to_rpm(v[0].1), rad_s_to_rpm(v[v.len() - 1].1)]),
        ),
    };
    Ok(TransientReport {
        design: design.into(),
        case: case_ref.name.clone(),
        rpm,
        run_up_rpm,
        duration_s: settings.duration_s,
        dt_s: dt,
        disks,
        spectrum: peaks(&spec, 8),
        varying_compliance_hz: vc,
        newton_per_step: result.newton_iterations as f64 / result.steps.max(1) as f64,
        seconds,
        result,
    })
}

/// The time histories as CSV, every `every`-th step, in um and N.
pub fn history_csv(r: &TransientReport, every: usize) -> String {
    use std::fmt::Write as _;
    let h = &r.result.history;
    let mut s = String::from("time_s,speed_rpm");
    for n in &h.names {
        let _ = write!(s, ",{}", n.replace("_m", "_um"));
    }
    s.push('\n');
    for k in (0..h.t.len()).step_by(every.max(1)) {
        let _ = write!(s, "{:.5},{:.3}", h.t[k], rad_s_to_rpm(h.speed_rad_s[k]));
        for (c, n) in h.names.iter().enumerate() {
            let v = h.values[c][k];
            let _ = if n.ends_with("_m") {
                write!(s, ",{:.5}", v * 1e6)
            } else {
                write!(s, ",{:.5}", v)
            };
        }
        s.push('\n');
    }
    s
}
