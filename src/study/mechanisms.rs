//! Why a constant-speed check's nonlinear steady state differs from the
//! linear (harmonic) one: the same constant-speed run, same design, case
//! and duration, with the bearing model changed one step at a time.
//!
//! 1. Linear bearings: each ball bearing as the isotropic spring the linear
//!    analyses use (the Hertz tangent at the static equilibrium), gravity
//!    kept. It must give the harmonic amplitude: what it misses is the
//!    integration and the steady-state detection, not physics.
//! 2. Hertz contact without clearance: every ball preloaded by gravity,
//!    the stiffness moving with the orbit (hardening about the static load).
//! 3. Hertz contact with the bearings' clearance: the check itself. Under
//!    gravity one ball at the bottom carries the rotor and gives no
//!    horizontal stiffness at that cage position; the shaft rattles.
//!
//! Steps 1 and 2 run on the Craig-Bampton reduction ([`MECHANISM_CUTOFF_HZ`]),
//! whose error against the full model is measured in the tests; step 3 is
//! the full-model check already run.

use super::transient_run::{envelope, envelope_steps, STEADY_CHANGE};
use super::work::Work;
use super::Built;
use crate::analysis::spectrum::orbit_figures;
use crate::analysis::transient::{
    InitialState, Integrator, Outcome, Quantity, SpeedProfile, TransientSettings,
};
use crate::checkpoint::{Cancel, Store};
use crate::damper::FittedDamper;
use crate::error::StudyError;
use crate::input::Problem;
use crate::model::{Axis, Model};
use serde::Serialize;

/// Fixed-interface modes kept by the reduced model of steps 1 and 2 (Hz):
/// the run-up optimiser's default cut-off.
pub const MECHANISM_CUTOFF_HZ: f64 = 1000.0;

/// Steps 1 and 2 run this many times as long as the check (ten time
/// constants of its mode instead of five): from the static equilibrium at
/// a critical speed the start-up leaves e^-5 of the 1x amplitude after
/// the check's five, 0.9 % on lp_rotor, more than the linear limit's
/// 0.5 % test; after ten, e^-10.
pub const MECHANISM_LENGTH: f64 = 2.0;

/// The length of steps 1 and 2 for a check that ran `check_s` (s).
pub fn mechanism_duration_s(check_s: f64) -> f64 {
    (MECHANISM_LENGTH * check_s).min(crate::analysis::transient::MAX_DURATION_S)
}

/// The bearing model of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BearingModel {
    /// Isotropic linear springs of the linear analyses.
    LinearBearings,
    /// Hertz contact, every bearing's clearance set to zero.
    HertzNoClearance,
    /// Hertz contact with each bearing's own clearance.
    HertzClearance,
}

impl BearingModel {
    /// The three steps, in order.
    pub const STEPS: [BearingModel; 3] = [
        BearingModel::LinearBearings,
        BearingModel::HertzNoClearance,
        BearingModel::HertzClearance,
    ];

    /// What the step's run is, in words.
    pub fn scenario(self) -> &'static str {
        match self {
            BearingModel::LinearBearings => "linear bearings (isotropic Hertz tangent at the static equilibrium), gravity, constant speed, steady state, reduced model",
            BearingModel::HertzNoClearance => "nonlinear: Hertz ball bearings with zero clearance (all balls preloaded by gravity), constant speed, steady state, reduced model",
            BearingModel::HertzClearance => "nonlinear: Hertz ball bearings with their clearance (the transient check), constant speed, steady state, full model",
        }
    }

    /// `settings` changed to this bearing model.
    pub fn settings(self, settings: TransientSettings) -> TransientSettings {
        match self {
            BearingModel::LinearBearings => TransientSettings {
                linear_bearings: true,
                ..settings
            },
            BearingModel::HertzNoClearance => TransientSettings {
                bearing_clearance_m: Some(0.0),
                ..settings
            },
            BearingModel::HertzClearance => settings,
        }
    }

    /// The model whose static equilibrium the step starts from.
    fn static_model(self, model: &Model) -> Model {
        let mut m = model.clone();
        for b in &mut m.bearings {
            match self {
                BearingModel::LinearBearings => b.ball = None,
                BearingModel::HertzNoClearance => {
                    if let Some(ball) = b.ball.as_mut() {
                        ball.clearance_m = 0.0;
                    }
                }
                BearingModel::HertzClearance => {}
            }
        }
        m
    }
}

/// One step's steady constant-speed run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MechanismRun {
    /// The bearing model.
    pub bearing_model: BearingModel,
    /// Its scenario, in words.
    pub scenario: &'static str,
    /// The largest disk's 1x orbit major semi-axis, last 0.2 s (m).
    pub amplitude_m: f64,
    /// Ran to its end and its 1x envelope stopped changing.
    pub steady: bool,
    /// The envelope's relative change over the last two windows.
    pub envelope_change: f64,
    /// Ran to its end, or stopped at a physical limit (the amplitude is
    /// then that of the run up to the stop).
    pub outcome: Outcome,
}

/// Which step makes the difference between the linear and the nonlinear
/// steady state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Dominant {
    /// Harmonic to linear-bearing transient: the integration or the run's
    /// length (a defect if it dominates).
    Integration,
    /// Linear bearings to Hertz without clearance: the contact law's
    /// stiffness moving with the orbit.
    BearingLinearisation,
    /// Hertz without to Hertz with clearance.
    Clearance,
}

impl Dominant {
    /// What the step changes, in words.
    pub fn describe(self) -> &'static str {
        match self {
            Dominant::Integration => "the integration and the run's length (harmonic to the linear-bearing transient; it should be about 1)",
            Dominant::BearingLinearisation => "the bearing linearisation: the Hertz stiffness moving with the orbit about the static load, all balls in contact",
            Dominant::Clearance => "the clearance: one ball at the bottom carries the weight with no horizontal stiffness at that cage position, and the shaft rattles",
        }
    }
}

/// The decomposition of one check's difference from the linear value.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mechanisms {
    /// Harmonic (linear, steady state) largest disk orbit (m).
    pub linear_harmonic_m: f64,
    /// Step 1, 2, 3.
    pub runs: [MechanismRun; 3],
    /// Each step's amplitude over the one before it: step 1 over the
    /// harmonic, step 2 over step 1, step 3 over step 2.
    pub ratios: [f64; 3],
    /// The step whose amplitude ratio is farthest from one.
    pub dominant: Dominant,
    /// Where the design's nonlinear run-up check peaked (rpm), and its
    /// largest disk displacement there (m): the nonlinear resonance, if
    /// the run-up peaked within 10 % of this check's speed.
    pub run_up_peak: Option<(f64, f64)>,
}

impl Mechanisms {
    /// Put the three steps beside the harmonic value.
    pub fn new(linear_harmonic_m: f64, runs: [MechanismRun; 3]) -> Self {
        let ratio = |a: f64, b: f64| a.max(1e-30) / b.max(1e-30);
        let ratios = [
            ratio(runs[0].amplitude_m, linear_harmonic_m),
            ratio(runs[1].amplitude_m, runs[0].amplitude_m),
            ratio(runs[2].amplitude_m, runs[1].amplitude_m),
        ];
        let dominant = [
            Dominant::Integration,
            Dominant::BearingLinearisation,
            Dominant::Clearance,
        ]
        .into_iter()
        .zip(ratios)
        .max_by(|a, b| a.1.ln().abs().total_cmp(&b.1.ln().abs()))
        .map_or(Dominant::Clearance, |s| s.0);
        Mechanisms {
            linear_harmonic_m,
            runs,
            ratios,
            dominant,
            run_up_peak: None,
        }
    }
}

/// A steady constant-speed run at `w` (rad/s) for `duration_s` with the
/// bearing model `bearings` (on the full or the reduced model as
/// `settings` says), from its own static equilibrium; the largest disk's
/// 1x orbit and whether its envelope stopped changing.
#[allow(clippy::too_many_arguments)]
pub fn mechanism_run(
    problem: &Problem,
    built: &Built,
    dampers: &[FittedDamper],
    case: usize,
    w: f64,
    duration_s: f64,
    bearings: BearingModel,
    settings: TransientSettings,
) -> Result<MechanismRun, StudyError> {
    let q = mechanism_start(built, bearings, settings.gravity_m_per_s2)?;
    let (store, cancel) = (Store::none(), Cancel::never());
    let work = Work {
        store: &store,
        cancel: &cancel,
        observer: &super::Silent,
    };
    let run = (dampers, case, w, duration_s);
    mechanism_run_from((problem, built, &work), run, (bearings, settings), q)
}

/// Where `bearings`' runs start: the static equilibrium of the model with
/// that bearing model under gravity `g` (m/s^2), the same for every
/// design (the dampers carry no static load).
pub(super) fn mechanism_start(
    built: &Built,
    bearings: BearingModel,
    g: f64,
) -> Result<Vec<f64>, StudyError> {
    Ok(if built.static_equilibrium.is_some() {
        crate::analysis::statics::static_equilibrium(&bearings.static_model(&built.model), g)?.q
    } else {
        vec![0.0; built.model.dofs()]
    })
}

/// [`mechanism_run`] of `(dampers, case, w, duration_s)` from `q`, its
/// bearing model's start ([`mechanism_start`]), under `work`'s cancel token.
pub(super) fn mechanism_run_from(
    (problem, built, work): (&Problem, &Built, &Work),
    (dampers, case, w, duration_s): (&[FittedDamper], usize, f64, f64),
    (bearings, settings): (BearingModel, TransientSettings),
    q: Vec<f64>,
) -> Result<MechanismRun, StudyError> {
    let settings = TransientSettings {
        duration_s,
        ..bearings.settings(settings)
    };
    let n = built.model.dofs();
    let start = InitialState {
        q,
        v: vec![0.0; n],
        f: vec![0.0; 2 * dampers.len()],
    };
    let profile = SpeedProfile::Constant(w);
    let new = |record: bool| {
        let settings = TransientSettings { record, ..settings };
        Integrator::new(
            &built.model,
            dampers,
            &problem.cases[case],
            &profile,
            &start,
            &settings,
        )
    };
    let width = (10.0 * std::f64::consts::TAU / w).max(0.2);
    let tail = (0.2 / settings.dt_s).round() as usize;
    // the orbit's last 0.2 s and the envelope's two windows: no more is read
    let keep = tail.max(2 * envelope_steps(width, settings.dt_s));
    let r = super::transient_run::run_tail(new, keep, work)?;
    let h = &r.history;
    let ndisks = built.model.disks.len();
    let tail = tail.min(h.len());
    let k0 = h.len() - tail;
    let amplitude_m = (0..ndisks)
        .map(|i| {
            let x = h.series(Quantity::Disk(i), Axis::X).expect("recorded");
            let y = h.series(Quantity::Disk(i), Axis::Y).expect("recorded");
            orbit_figures(&h.t[k0..], &x[k0..], &y[k0..], w).one_x_major_m
        })
        .fold(0.0, f64::max);
    let (a, b) = envelope(h, ndisks, width, settings.dt_s);
    let change = if b > 0.0 {
        (b - a).abs() / b
    } else {
        f64::INFINITY
    };
    Ok(MechanismRun {
        bearing_model: bearings,
        scenario: bearings.scenario(),
        amplitude_m,
        steady: r.outcome == Outcome::Completed && change < STEADY_CHANGE,
        envelope_change: change,
        outcome: r.outcome,
    })
}
