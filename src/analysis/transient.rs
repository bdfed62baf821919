//! Nonlinear transient response (MODEL.md sections 1-4, 6): Wilson-theta
//! (theta = 1.4) or Newmark average acceleration, Newton iterations on the
//! implicit equations at each step, with the ball bearings' Hertz contact
//! and clearance, gravity, the unbalance with its run-up terms, and the
//! dampers' electromagnet states switching with their speed windows.
//!
//! The integrator is a stepper, as an argmin solver is: [`Integrator::new`]
//! validates the settings and sets up the run, [`Integrator::step`] takes
//! one step, [`Integrator::state`] and [`Integrator::resume`] let an
//! executor keep and restore a run. It keeps nothing and polls nothing
//! itself; [`simulate`] is the plain loop. A physical limit (a damper's air
//! gap, a ball bearing beyond the Hertz law, a diverging displacement) ends
//! the run with [`Outcome::Stopped`], the history kept up to the stop: that
//! is a verdict about the design, not a failure to compute.

use super::excursion::{certainly_within, row_value, Row, RunPeaks, Tracker};
pub use super::history::{Channel, History, Quantity};
use super::reduction::{craig_bampton, Reduction};
use crate::damper::FittedDamper;
use crate::error::{AnalysisError, TransientError};
use crate::model::{dof, Axis, BallBearing, BearingTreatment, Dof, Model, UnbalanceCase};
use crate::units::rad_s_to_rpm;
use faer::linalg::solvers::{PartialPivLu, Solve};
use faer::Mat;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::sync::{Arc, Mutex};

/// Shaft speed against time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum SpeedProfile {
    /// Constant speed (rad/s).
    Constant(f64),
    /// Linear ramp from one speed to another (rad/s) over a time (s).
    Ramp {
        /// Start speed (rad/s).
        from: f64,
        /// End speed (rad/s).
        to: f64,
        /// Ramp time (s); constant at `to` afterwards.
        duration: f64,
    },
    /// Piecewise-linear table of (time s, speed rad/s), times ascending.
    Table(Vec<(f64, f64)>),
}

impl SpeedProfile {
    /// Speed (rad/s) and acceleration (rad/s^2) at `t`. Inlined where a
    /// step asks for it (a few times a step), the table's search apart.
    #[inline(always)]
    pub fn speed(&self, t: f64) -> (f64, f64) {
        match self {
            SpeedProfile::Constant(w) => (*w, 0.0),
            SpeedProfile::Ramp { from, to, duration } => {
                if t >= *duration {
                    (*to, 0.0)
                } else {
                    let a = (to - from) / duration;
                    (from + a * t, a)
                }
            }
            SpeedProfile::Table(v) => table_speed(v, t),
        }
    }

    /// Time (s) the speed spends between `lo` and `hi` (rad/s) during the
    /// first `duration_s` seconds: how long a damper with that window is on.
    pub fn time_within(&self, lo: f64, hi: f64, duration_s: f64) -> f64 {
        // the speed is linear between these instants
        let mut knots = vec![0.0];
        match self {
            SpeedProfile::Constant(_) => {}
            SpeedProfile::Ramp { duration, .. } => knots.push(duration.min(duration_s)),
            SpeedProfile::Table(v) => {
                knots.extend(v.iter().map(|p| p.0).filter(|&t| t > 0.0 && t < duration_s))
            }
        }
        knots.push(duration_s);
        let mut total = 0.0;
        for w in knots.windows(2) {
            let (t0, t1) = (w[0], w[1]);
            if t1 <= t0 {
                continue;
            }
            let (w0, w1) = (self.speed(t0).0, self.speed(t1 - 1e-12 * (t1 - t0)).0);
            let (a, b) = (w0.min(w1), w0.max(w1));
            total += if b == a {
                if a >= lo && a <= hi {
                    t1 - t0
                } else {
                    0.0
                }
            } else {
                (t1 - t0) * ((b.min(hi) - a.max(lo)).max(0.0) / (b - a))
            };
        }
        total
    }

    /// Shaft angle (rad) at `t`: the integral of the speed. Inlined as
    /// [`SpeedProfile::speed`] is.
    #[inline(always)]
    pub fn angle(&self, t: f64) -> f64 {
        match self {
            SpeedProfile::Constant(w) => w * t,
            SpeedProfile::Ramp { from, to, duration } => {
                let tr = t.min(*duration);
                from * tr + 0.5 * (to - from) / duration * tr * tr + to * (t - tr)
            }
            SpeedProfile::Table(v) => table_angle(v, t),
        }
    }
}

/// [`SpeedProfile::speed`] of a table.
#[inline(never)]
fn table_speed(v: &[(f64, f64)], t: f64) -> (f64, f64) {
    let k = v.iter().position(|p| p.0 > t).unwrap_or(v.len());
    if k == 0 {
        (v[0].1, 0.0)
    } else if k == v.len() {
        (v[v.len() - 1].1, 0.0)
    } else {
        let (t0, w0) = v[k - 1];
        let (t1, w1) = v[k];
        let a = (w1 - w0) / (t1 - t0);
        (w0 + a * (t - t0), a)
    }
}

/// [`SpeedProfile::angle`] of a table.
#[inline(never)]
fn table_angle(v: &[(f64, f64)], t: f64) -> f64 {
    let mut phi = 0.0;
    let mut prev = (0.0f64.min(v[0].0), v[0].1);
    for &(ti, wi) in v.iter() {
        let t1 = ti.min(t);
        if t1 > prev.0 {
            let (wa, _) = table_speed(v, prev.0);
            let (wb, _) = table_speed(v, t1);
            phi += 0.5 * (wa + wb) * (t1 - prev.0);
        }
        if ti >= t {
            return phi;
        }
        prev = (ti, wi);
    }
    phi + v[v.len() - 1].1 * (t - prev.0).max(0.0)
}

/// The integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Wilson-theta with this theta (1.4 by default; >= 1.37 is unconditionally stable).
    WilsonTheta(f64),
    /// Newmark, average acceleration (gamma 1/2, beta 1/4).
    NewmarkAverage,
    /// Generalised-alpha (Chung and Hulbert 1993) with this spectral radius
    /// at infinite frequency (0..1): second order, its dissipation
    /// confined to the high frequencies (1: none, the trapezoidal rule).
    GeneralisedAlpha(f64),
}

/// The generalised-alpha constants `(alpha_m, alpha_f, gamma, beta)` of
/// spectral radius `rho` at infinite frequency (Chung and Hulbert 1993):
/// the equation of motion holds with the inertia at `t + (1 - alpha_m) dt`
/// and every other force at `t + (1 - alpha_f) dt`.
pub fn generalised_alpha(rho: f64) -> (f64, f64, f64, f64) {
    let am = (2.0 * rho - 1.0) / (rho + 1.0);
    let af = rho / (rho + 1.0);
    let gamma = 0.5 - am + af;
    (am, af, gamma, 0.25 * (1.0 - am + af).powi(2))
}

/// When a step's Newton iterations have converged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum NewtonStop {
    /// When the last correction is within the tolerance: the accepted
    /// displacement is then far closer than the tolerance, at the price of
    /// one iteration that only shows the correction is small.
    Correction,
    /// Also when the error left, estimated from the contraction rate
    /// `theta = |dx_k| / |dx_k-1|` of the step's last two corrections as
    /// `theta / (1 - theta) |dx_k|` (Hairer and Wanner, Radau5), is within
    /// the tolerance: the iteration that only confirms is saved. The rate
    /// is the step's own (from its second iteration on), so a resumed run
    /// takes the same iterations.
    Contraction,
}

/// Settings with their defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TransientSettings {
    /// Time step (s); 1e-4.
    pub dt_s: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Scheme; Wilson-theta 1.4.
    pub scheme: Scheme,
    /// Gravity (m/s^2) in -y; 9.81.
    pub gravity_m_per_s2: f64,
    /// Ball bearings as their linear stiffness instead of the Hertz law.
    pub linear_bearings: bool,
    /// Newton tolerance on the displacement correction, relative to the largest displacement; 1e-6 (0.1 nm on lp_rotor).
    pub tolerance: f64,
    /// Newton iterations before the step is refused; 30.
    pub max_newton: usize,
    /// When Newton's iterations stop; [`NewtonStop::Correction`].
    pub newton_stop: NewtonStop,
    /// A displacement beyond this (m) is a diverging run; 0.01.
    pub divergence_m: f64,
    /// Integrate a Craig-Bampton reduction on the bearing and support DOFs,
    /// keeping fixed-interface modes up to this frequency (Hz), instead of
    /// the full model; `None` (the default): the full model.
    pub reduction_cutoff_hz: Option<f64>,
    /// Angle of the ball cage at t = 0 (rad), from ball 1 along +x; 0.
    pub cage_start_rad: f64,
    /// In a run-up, factorise the Jacobian again only when the speed has
    /// moved this far (rad/s) from the one it was built at, the residual
    /// staying exact (a modified Newton); after the first, the full model's
    /// are each built this far ahead on the profile, so that each serves
    /// twice this span, where the gyroscopic term is all a speed change
    /// moves (not with speed-dependent bearings or seals:
    /// `Integrator::reference_speed`); `None` (the default): at every step.
    pub refactor_rad_s: Option<f64>,
    /// Record the history at every step; without it only the peaks are kept.
    pub record: bool,
    /// Every ball bearing's radial clearance (m) instead of its own, the
    /// rest of its Hertz law kept (zero: the contact nonlinearity without
    /// the clearance); `None` (the default): each bearing's own.
    pub bearing_clearance_m: Option<f64>,
}

impl Default for TransientSettings {
    fn default() -> Self {
        TransientSettings {
            dt_s: 1e-4,
            duration_s: 1.0,
            scheme: Scheme::WilsonTheta(1.4),
            gravity_m_per_s2: 9.81,
            linear_bearings: false,
            tolerance: 1e-6,
            max_newton: 30,
            newton_stop: NewtonStop::Correction,
            divergence_m: 0.01,
            reduction_cutoff_hz: None,
            cage_start_rad: 0.0,
            refactor_rad_s: None,
            record: true,
            bearing_clearance_m: None,
        }
    }
}

/// The start of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InitialState {
    /// Displacements (m, rad).
    pub q: Vec<f64>,
    /// Velocities.
    pub v: Vec<f64>,
    /// Electromagnet forces, two per damper (N).
    pub f: Vec<f64>,
}

/// Longest run (s).
pub const MAX_DURATION_S: f64 = 60.0;
/// Largest time step (s).
pub const MAX_DT_S: f64 = 1e-2;
/// Most steps in one run.
pub const MAX_STEPS: f64 = 2e6;

impl TransientSettings {
    /// The number of steps of the run, if the time step and the duration
    /// are in range.
    pub fn steps(&self) -> Result<usize, TransientError> {
        let (d, dt) = (self.duration_s, self.dt_s);
        let sane = d.is_finite()
            && d > 0.0
            && d <= MAX_DURATION_S
            && dt.is_finite()
            && dt > 0.0
            && dt <= MAX_DT_S;
        if !sane || d / dt > MAX_STEPS {
            return Err(TransientError::Settings {
                duration_s: d,
                dt_s: dt,
                max_duration_s: MAX_DURATION_S,
                max_dt_s: MAX_DT_S,
                max_steps: MAX_STEPS,
            });
        }
        Ok((d / dt).round() as usize)
    }
}

/// A physical limit a run reached.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Limit {
    /// A damper's support reached its air gap: the armature would strike the magnet.
    AirGap {
        /// The damper.
        damper: String,
        /// Orbit radius of its support (m).
        orbit_m: f64,
        /// Its gap (m).
        gap_m: f64,
    },
    /// A ball bearing is deformed beyond the Hertz law's range.
    Hertz {
        /// The bearing.
        bearing: String,
        /// Contact deformation (m).
        deformation_m: f64,
        /// The largest trusted ([`MAX_CONTACT_STRAIN`] of the ball diameter) (m).
        allowed_m: f64,
    },
    /// A displacement grew beyond [`TransientSettings::divergence_m`].
    Diverged {
        /// The largest displacement (m, rad).
        displacement_m: f64,
    },
}

impl Limit {
    /// What happened, and what to change.
    pub fn describe(&self) -> (String, &'static str) {
        match self {
            Limit::AirGap { damper, orbit_m, gap_m } => (
                format!(
                    "the support of damper \"{damper}\" reached its air gap: orbit radius {:.4} mm, gap {:.4} mm",
                    orbit_m * 1e3,
                    gap_m * 1e3
                ),
                "the armature would strike the magnet: a larger gap, more damping or less unbalance",
            ),
            Limit::Hertz { bearing, deformation_m, .. } => (
                format!(
                    "ball bearing \"{bearing}\" is deformed by {:.1} um, beyond {} % of the ball diameter: outside the Hertz law, the races would yield",
                    deformation_m * 1e6,
                    MAX_CONTACT_STRAIN * 100.0
                ),
                "the bearing is overloaded: less unbalance, a stiffer or larger bearing, or more damping",
            ),
            Limit::Diverged { displacement_m } => (
                format!("a displacement reached {displacement_m:.3e} m"),
                "the response diverges: the design is unstable or the bearing clearance is exceeded; add damping or shorten the run",
            ),
        }
    }
}

/// Where and why a run stopped early.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stop {
    /// Simulated time (s).
    pub time_s: f64,
    /// Shaft speed then (rad/s).
    pub speed_rad_s: f64,
    /// The limit reached.
    pub limit: Limit,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// The whole duration was simulated.
    Completed,
    /// A physical limit was reached; the history ends there.
    Stopped(Stop),
}

/// Where a run stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// More steps to take.
    Running,
    /// Finished, one way or the other.
    Done(Outcome),
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct TransientResult {
    /// Recorded channels, up to the end or the stop.
    pub history: History,
    /// State at the end.
    pub last: InitialState,
    /// Newton iterations over all steps.
    pub newton_iterations: usize,
    /// Steps asked for.
    pub steps: usize,
    /// Steps taken (fewer than `steps` if the run stopped).
    pub steps_taken: usize,
    /// Jacobian factorisations over all steps.
    pub factorisations: usize,
    /// Completed, or stopped at a limit.
    pub outcome: Outcome,
    /// The largest excursions from the start, refined between steps.
    pub peaks: RunPeaks,
}

/// The integrator's state between two steps: enough to continue a run
/// exactly (the same steps from the same numbers).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IntegratorState {
    /// Steps taken.
    pub step: usize,
    /// Displacements (m, rad).
    pub q: Vec<f64>,
    /// Velocities.
    pub v: Vec<f64>,
    /// Accelerations.
    pub a: Vec<f64>,
    /// Electromagnet forces, two per damper (N).
    pub f: Vec<f64>,
    /// Newton iterations so far.
    pub newton_iterations: usize,
    /// Factorisations so far.
    pub factorisations: usize,
    /// The speed (rad/s) and damper stiffnesses (N/m) the Jacobian in use
    /// was factorised at: a modified Newton keeps it over steps, so a
    /// resumed run must rebuild it there, not at the speed it resumes at.
    #[serde(default)]
    pub factorised_at: Option<(f64, Vec<f64>)>,
}

/// A ball bearing in the time-domain model.
#[derive(Debug, Clone)]
struct Ball {
    law: BallBearing,
    name: String,
    /// `(cos, sin)` of each ball's angle with the cage at 0.
    base: Vec<(f64, f64)>,
    /// Coordinate of the shaft's x at the bearing.
    shaft: usize,
    /// Coordinate of the support's x, if the outer race sits on one.
    outer: Option<usize>,
}

/// The time-domain model: matrices without the ball bearings, the bearings'
/// contact laws, the dampers, and the loads.
///
/// It works in coordinates `z`: the model's DOFs themselves, or those of a
/// Craig-Bampton [`Reduction`] (`q = T z`) whose first coordinates are the
/// bearing and support DOFs, so the contact and damper forces act on
/// coordinates that are physical displacements either way.
#[derive(Clone)]
struct Dynamics {
    model: Model,
    basis: Option<Reduction>,
    dampers: Vec<FittedDamper>,
    case: UnbalanceCase,
    profile: SpeedProfile,
    m: Mat<f64>,
    c: Mat<f64>,
    g: Mat<f64>,
    k: Mat<f64>,
    gravity: Vec<f64>,
    balls: Vec<Ball>,
    /// Coordinate of each damper's support x.
    sdofs: Vec<usize>,
    /// Per disk, its x and y.
    disks: Vec<[Row; 2]>,
    cage_start_rad: f64,
    /// Each damper's impedance with its voltage on.
    impedances: Vec<crate::damper::Impedance>,
    /// The nonzeros of `m`, `c` and `g`, where few (the unreduced model).
    nz: [Option<Sparse>; 3],
    /// The columns of `g` with a nonzero: those of `J^-1 G` are zero elsewhere.
    g_cols: Vec<usize>,
    /// [`Dynamics::g_cols`] as runs of consecutive columns, `(first, length)`.
    g_runs: Vec<(usize, usize)>,
    /// Per limit of [`Dynamics::limit_reached`] (the dampers', then the
    /// ball bearings'), its coordinates' x (the shaft's and the outer
    /// race's for a bearing) and the square of its radius within which
    /// [`certainly_within`] holds ([`Dynamics::within_limits`]).
    limit_checks: Vec<(usize, Option<usize>, f64)>,
}

/// Column `j` of `a` as a slice.
fn column(a: &Mat<f64>, j: usize) -> &[f64] {
    a.col(j).try_as_col_major().expect("contiguous").as_slice()
}

#[inline(always)]
fn matvec(a: &Mat<f64>, x: &[f64], out: &mut [f64], scale: f64) {
    for (j, &x) in x.iter().enumerate() {
        let xj = x * scale;
        if xj != 0.0 {
            let col = a.col(j).try_as_col_major().expect("contiguous").as_slice();
            for (o, c) in out.iter_mut().zip(col) {
                *o += c * xj;
            }
        }
    }
}

/// A matrix's nonzeros column by column: the products of an unreduced FE
/// matrix (banded, most of it zero) skip its zeros.
#[derive(Clone)]
struct Sparse {
    start: Vec<usize>,
    rows: Vec<usize>,
    vals: Vec<f64>,
}

impl Sparse {
    /// The nonzeros of `a`, if they are fewer than a third of it (a dense
    /// product is faster otherwise).
    fn of(a: &Mat<f64>) -> Option<Self> {
        let nz = (0..a.ncols())
            .map(|j| (0..a.nrows()).filter(|&i| a[(i, j)] != 0.0).count())
            .sum::<usize>();
        if 3 * nz > a.nrows() * a.ncols() {
            return None;
        }
        let mut s = Sparse {
            start: vec![0],
            rows: Vec::with_capacity(nz),
            vals: Vec::with_capacity(nz),
        };
        for j in 0..a.ncols() {
            for i in (0..a.nrows()).filter(|&i| a[(i, j)] != 0.0) {
                s.rows.push(i);
                s.vals.push(a[(i, j)]);
            }
            s.start.push(s.rows.len());
        }
        Some(s)
    }
}

/// `out += scale a x` as [`matvec`] sums it (column by column, in order),
/// over the nonzeros of `a` alone where `nz` has them: a zero entry's
/// product adds nothing to the sum. Not inlined into the vectorised step:
/// its scatter takes more instructions there (callgrind).
#[inline(never)]
fn product(a: &Mat<f64>, nz: Option<&Sparse>, x: &[f64], out: &mut [f64], scale: f64) {
    let Some(s) = nz else {
        return matvec(a, x, out, scale);
    };
    for (j, &x) in x.iter().enumerate() {
        let xj = x * scale;
        if xj != 0.0 {
            let span = s.start[j]..s.start[j + 1];
            for (&i, &c) in s.rows[span.clone()].iter().zip(&s.vals[span]) {
                out[i] += c * xj;
            }
        }
    }
}

/// Physical DOF `i` as a sparse row over the working coordinates: itself
/// in the full model, its row of the basis in the reduced one.
fn basis_row(basis: Option<&Reduction>, i: usize) -> Row {
    match basis {
        None => vec![(i, 1.0)],
        Some(b) => b
            .row(i)
            .into_iter()
            .enumerate()
            .filter(|(_, c)| *c != 0.0)
            .collect(),
    }
}

/// The Craig-Bampton basis of a run: the interface where contact and
/// damper forces act (ball-bearing journals, every support), the
/// fixed-interface modes below `hz`, and static vectors of gravity and of
/// unit loads at the disks, where the unbalance acts.
fn reduction(
    model: &Model,
    contact: &[&crate::model::BearingSite],
    gravity: &[f64],
    m: &faer::Mat<f64>,
    k: &faer::Mat<f64>,
    hz: f64,
) -> Result<Reduction, AnalysisError> {
    let map = model.dof_map();
    let mut interface: Vec<usize> = contact
        .iter()
        .flat_map(|b| [dof::rotor(b.node, Dof::X), dof::rotor(b.node, Dof::Y)])
        .chain((0..model.supports.len()).flat_map(|j| {
            let x = map.support(j, Axis::X);
            [x, x + 1]
        }))
        .collect();
    interface.sort_unstable();
    interface.dedup();
    let mut loads = vec![gravity.to_vec()];
    for d in &model.disks {
        for dof_ in [Dof::X, Dof::Y] {
            let mut f = vec![0.0; map.len()];
            f[dof::rotor(d.node, dof_)] = 1.0;
            loads.push(f);
        }
    }
    craig_bampton(m, k, &interface, 2.0 * std::f64::consts::PI * hz, &loads)
}

/// `(k_EM, w_RL, k_m)` per damper over the step from `t` to `t + dt` of
/// `profile` (see [`Dynamics::em_step`]). Inlined into the step (its speeds
/// too: a call of its own a step was some 30 instructions).
#[inline(always)]
fn em_step(
    profile: &SpeedProfile,
    dampers: &[FittedDamper],
    impedances: &[crate::damper::Impedance],
    t: f64,
    dt: f64,
    out: &mut Vec<(f64, f64, f64)>,
) {
    let (w0, w1) = (profile.speed(t).0, profile.speed(t + dt).0);
    // written in place: the buffer keeps its length from step to step (an
    // `extend` was a call of its own a step)
    out.resize(dampers.len(), (0.0, 0.0, 0.0));
    for (o, (d, z)) in out.iter_mut().zip(dampers.iter().zip(impedances)) {
        let on = d.site.on_fraction(w0, w1);
        *o = (z.k_em_n_per_m * on, z.w_rl_rad_s, z.k_m_n_per_m);
    }
}

fn impedances(dampers: &[FittedDamper]) -> Vec<crate::damper::Impedance> {
    dampers
        .iter()
        .map(|d| crate::damper::Impedance::of(&d.design, &d.site.geometry))
        .collect()
}

/// Whether two sets of dampers are the same to the rotor while their
/// electromagnets are off: the same sites, `k_m` and air gaps.
fn same_mechanics(a: &[FittedDamper], b: &[FittedDamper]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.site.name == y.site.name
                && x.site.support == y.site.support
                && x.design.k_m_n_per_m == y.design.k_m_n_per_m
                && x.design.gap_m == y.design.gap_m
        })
}

/// How many steps of a run with dampers `b` are the same, to the last bit,
/// as those of the same run with dampers `a`: all of them up to the first
/// step where an electromagnet acts differently. Before a damper's window
/// first opens its electromagnet force is exactly zero whatever its `k_EM`
/// and `w_RL`, so a change of either, or of the window, changes nothing
/// until then; a change of what the rotor always sees (`k_m`, the site,
/// the air gap) changes the run from its first step (0).
pub fn shared_steps(
    profile: &SpeedProfile,
    settings: &TransientSettings,
    a: &[FittedDamper],
    b: &[FittedDamper],
) -> usize {
    let Ok(steps) = settings.steps() else {
        return 0;
    };
    if !same_mechanics(a, b) {
        return 0;
    }
    let (za, zb) = (impedances(a), impedances(b));
    let (mut acted, dt) = (vec![false; a.len()], settings.dt_s);
    let (mut pa, mut pb) = (Vec::new(), Vec::new());
    for s in 0..steps {
        // the time exactly as the stepper computes it
        let t = s as f64 * dt;
        em_step(profile, a, &za, t, dt, &mut pa);
        em_step(profile, b, &zb, t, dt, &mut pb);
        for d in 0..a.len() {
            acted[d] |= pa[d].0 != 0.0 || pb[d].0 != 0.0;
            if pa[d].0 != pb[d].0 || (acted[d] && pa[d].1 != pb[d].1) {
                return s;
            }
        }
    }
    steps
}

/// Largest Hertz contact deformation, as a fraction of the ball diameter,
/// that the contact law is trusted for: beyond it the races would yield.
pub const MAX_CONTACT_STRAIN: f64 = 0.01;

/// The largest full model whose step goes through [`Dense`]: its
/// operators cost three n^3 products a factorisation and three n^2 products
/// a step, against one LU solve of n^2 a step, a win where the solve's own
/// overhead dominates (lp_rotor's 56 DOFs: 0.59 of a run-up's
/// instructions) and a loss at hundreds of DOFs (776: a factorisation 6
/// times the LU's, 0.127 against 0.021 s). Between the two measured sizes
/// the crossover is estimated from those counts, not measured.
pub const DENSE_MAX_DOFS: usize = 100;

impl Dynamics {
    fn new(
        model: &Model,
        dampers: &[FittedDamper],
        case: &UnbalanceCase,
        profile: &SpeedProfile,
        settings: &TransientSettings,
    ) -> Result<Self, AnalysisError> {
        // at constant speed the tabulated coefficients are those of that speed
        let model = match profile {
            SpeedProfile::Constant(w) if model.speed_dependent() => model.at_speed(*w),
            _ => model.clone(),
        };
        let (lin, treatment) = if settings.linear_bearings {
            (model.clone(), BearingTreatment::Linear)
        } else {
            // bearings without a contact law stay linear springs
            (model.without_contact_bearings(), BearingTreatment::Omitted)
        };
        let mats = lin.assemble(treatment);
        let mut k = mats.K.clone();
        let map = model.dof_map();
        let support_x: Vec<usize> = dampers
            .iter()
            .map(|d| map.support(d.site.support, Axis::X))
            .collect();
        for (d, &x) in dampers.iter().zip(&support_x) {
            k[(x, x)] += d.design.k_m_n_per_m;
            k[(x + 1, x + 1)] += d.design.k_m_n_per_m;
        }
        let contact: Vec<&crate::model::BearingSite> = if settings.linear_bearings {
            Vec::new()
        } else {
            model.bearings.iter().filter(|b| b.ball.is_some()).collect()
        };
        let gravity = model.gravity_load(settings.gravity_m_per_s2);
        let basis = settings
            .reduction_cutoff_hz
            .map(|hz| reduction(&model, &contact, &gravity, &mats.M, &k, hz))
            .transpose()?;
        // a physical DOF in the working coordinates
        let coordinate = |i: usize| -> usize {
            basis
                .as_ref()
                .map_or(i, |b| b.coordinate_of(i).expect("an interface DOF"))
        };
        let row = |i: usize| basis_row(basis.as_ref(), i);
        let balls = contact
            .iter()
            .filter_map(|b| {
                b.ball.map(|law| Ball {
                    law: BallBearing {
                        clearance_m: settings.bearing_clearance_m.unwrap_or(law.clearance_m),
                        ..law
                    },
                    name: b.name.clone(),
                    base: (0..law.balls)
                        .map(|j| {
                            let (s, c) = law.ball_angle_rad(j, 0.0).sin_cos();
                            (c, s)
                        })
                        .collect(),
                    shaft: coordinate(dof::rotor(b.node, Dof::X)),
                    outer: b.support.map(|j| coordinate(map.support(j, Axis::X))),
                })
            })
            .collect();
        let disks = model
            .disks
            .iter()
            .map(|d| {
                [
                    row(dof::rotor(d.node, Dof::X)),
                    row(dof::rotor(d.node, Dof::Y)),
                ]
            })
            .collect();
        let sdofs = support_x.iter().map(|&x| coordinate(x)).collect();
        let (m, c, g, k, gravity) = match &basis {
            None => (mats.M, mats.C, mats.G, k, gravity),
            Some(b) => (
                b.project(&mats.M),
                b.project(&mats.C),
                b.project(&mats.G),
                b.project(&k),
                b.project_vector(&gravity),
            ),
        };
        let nz = [Sparse::of(&m), Sparse::of(&c), Sparse::of(&g)];
        let g_cols: Vec<usize> = (0..g.ncols())
            .filter(|&j| (0..g.nrows()).any(|i| g[(i, j)] != 0.0))
            .collect();
        let mut sys = Dynamics {
            g_runs: runs_of(&g_cols),
            nz,
            g_cols,
            gravity,
            basis,
            model,
            dampers: dampers.to_vec(),
            case: case.clone(),
            profile: profile.clone(),
            m,
            c,
            g,
            k,
            balls,
            sdofs,
            disks,
            cage_start_rad: settings.cage_start_rad,
            impedances: impedances(dampers),
            limit_checks: Vec::new(),
        };
        sys.limit_checks = sys.limit_checks();
        Ok(sys)
    }

    /// [`Dynamics::limit_checks`]: each limit's radius `r` (a damper's air
    /// gap, a bearing's clearance and Hertz range) as `certainly_within`
    /// squares it, `(r (1 - 1e-12))^2`, or minus infinity where it holds
    /// nowhere (`r` not above 1e-100).
    fn limit_checks(&self) -> Vec<(usize, Option<usize>, f64)> {
        let squared = |r: f64| {
            let inner = r * (1.0 - 1e-12);
            if r > 1e-100 {
                inner * inner
            } else {
                f64::NEG_INFINITY
            }
        };
        let supports = (self.dampers.iter().zip(&self.sdofs))
            .map(|(d, &x)| (x, None, squared(d.design.gap_m)));
        let balls = self.balls.iter().map(|ball| {
            let b = ball.law;
            let ball_d = b.outer_race_radius_m - b.inner_race_radius_m;
            let (a, s) = self.ball_dofs(ball);
            (a, s, squared(b.clearance_m + MAX_CONTACT_STRAIN * ball_d))
        });
        supports.chain(balls).collect()
    }

    /// Whether `q` is within every limit by [`certainly_within`]'s test
    /// (the same sums and squares as [`Dynamics::limit_reached`]'s, the
    /// radii squared once): then that finds no limit.
    #[inline(always)]
    fn within_limits(&self, q: &[f64]) -> bool {
        self.limit_checks.iter().all(|&(a, s, r2)| {
            let (mut x, mut y) = (q[a], q[a + 1]);
            if let Some(s) = s {
                x -= q[s];
                y -= q[s + 1];
            }
            x * x + y * y < r2
        })
    }

    /// Number of coordinates.
    fn len(&self) -> usize {
        self.m.nrows()
    }

    /// A physical DOF in the working coordinates.
    fn row(&self, i: usize) -> Row {
        basis_row(self.basis.as_ref(), i)
    }

    /// Physical displacements from working coordinates.
    fn physical(&self, z: &[f64]) -> Vec<f64> {
        match &self.basis {
            None => z.to_vec(),
            Some(b) => (0..b.t.nrows())
                .map(|i| (0..b.len()).map(|c| b.t[(i, c)] * z[c]).sum())
                .collect(),
        }
    }

    /// The shaft's and the support's x coordinates of a ball bearing.
    fn ball_dofs(&self, b: &Ball) -> (usize, Option<usize>) {
        (b.shaft, b.outer)
    }

    /// Speed-dependent coefficients' change from the assembled ones at
    /// `speed_rad_s`, `(row, column, dK, dC)` in the working coordinates.
    fn speed_delta(&self, speed_rad_s: f64) -> Vec<(usize, usize, f64, f64)> {
        let delta = self.model.speed_delta(speed_rad_s);
        let Some(b) = &self.basis else {
            return delta;
        };
        if delta.is_empty() {
            return delta;
        }
        let r = b.len();
        let (mut dk, mut dc) = (vec![0.0; r * r], vec![0.0; r * r]);
        for (i, j, vk, vc) in delta {
            let (ri, rj) = (b.row(i), b.row(j));
            for a in 0..r {
                if ri[a] == 0.0 {
                    continue;
                }
                for c in 0..r {
                    dk[a * r + c] += ri[a] * vk * rj[c];
                    dc[a * r + c] += ri[a] * vc * rj[c];
                }
            }
        }
        (0..r * r)
            .filter(|&e| dk[e] != 0.0 || dc[e] != 0.0)
            .map(|e| (e / r, e % r, dk[e], dc[e]))
            .collect()
    }

    /// Each ball's `(cos, sin)` at shaft angle `phi`, bearing after bearing:
    /// once a step, not once an iteration. Bearings whose cages turn alike
    /// share one `sin_cos` (the same angle to the bit).
    #[inline(always)]
    fn ball_angles(&self, phi: f64, out: &mut Vec<(f64, f64)>) {
        let balls: usize = self.balls.iter().map(|b| b.base.len()).sum();
        // written in place: the buffer keeps its length from step to step
        out.resize(balls, (0.0, 0.0));
        let mut last: Option<(f64, (f64, f64))> = None;
        let mut first = 0;
        for ball in &self.balls {
            let bb = ball.law;
            let cage = self.cage_start_rad
                + phi * bb.inner_race_radius_m / (bb.outer_race_radius_m + bb.inner_race_radius_m);
            let (sc, cc) = match last {
                Some((a, sc)) if a.to_bits() == cage.to_bits() => sc,
                _ => cage.sin_cos(),
            };
            last = Some((cage, (sc, cc)));
            let own = &mut out[first..first + ball.base.len()];
            first += ball.base.len();
            for (o, &(c, s)) in own.iter_mut().zip(&ball.base) {
                *o = (c * cc - s * sc, s * cc + c * sc);
            }
        }
    }

    /// Each ball bearing's contact force at `q`, `fu[2 k]`, `fu[2 k + 1]`
    /// (x, y on the shaft of bearing `k`; the support takes minus it), and
    /// its 2x2 tangent in `tangents`, the balls at `angles` (of
    /// [`Dynamics::ball_angles`]).
    #[inline(always)]
    fn contacts(
        &self,
        q: &[f64],
        angles: &[(f64, f64)],
        fu: &mut [f64],
        tangents: &mut [[[f64; 2]; 2]],
    ) {
        let mut first = 0;
        for (k, ball) in self.balls.iter().enumerate() {
            let bb = ball.law;
            let (a, b) = self.ball_dofs(ball);
            let (dx, dy) = (
                q[a] - b.map_or(0.0, |i| q[i]),
                q[a + 1] - b.map_or(0.0, |i| q[i + 1]),
            );
            let own = &angles[first..first + ball.base.len()];
            first += ball.base.len();
            let (f, kt) = bb.contacts_of(dx, dy, own);
            fu[2 * k] = f[0];
            fu[2 * k + 1] = f[1];
            tangents[k] = kt;
        }
    }

    /// Add the contact forces at `q` to `out` (shaft and support) and put
    /// each bearing's 2x2 tangent in `tangents`, the balls at `angles` (of
    /// [`Dynamics::ball_angles`]).
    fn bearings_and_tangents(
        &self,
        q: &[f64],
        angles: &[(f64, f64)],
        fu: &mut [f64],
        out: &mut [f64],
        tangents: &mut [[[f64; 2]; 2]],
    ) {
        self.contacts(q, angles, fu, tangents);
        for (k, ball) in self.balls.iter().enumerate() {
            let (a, b) = self.ball_dofs(ball);
            let f = [fu[2 * k], fu[2 * k + 1]];
            out[a] += f[0];
            out[a + 1] += f[1];
            if let Some(b) = b {
                out[b] -= f[0];
                out[b + 1] -= f[1];
            }
        }
    }

    /// Each disk's unbalance force at `t`, `(disk, fx, fy)` (disks without a
    /// phase in the case have none). Disks at the same angle share one
    /// `sin_cos`.
    #[inline(always)]
    fn unbalance_each(&self, t: f64, each: impl FnMut(usize, f64, f64)) {
        self.unbalance_at(self.profile.speed(t), self.profile.angle(t), each)
    }

    /// [`Dynamics::unbalance_each`] at the speed, acceleration and angle
    /// `(w, a)`, `phi` of its time, where the step has them already.
    #[inline(always)]
    fn unbalance_at(&self, (w, a): (f64, f64), phi: f64, mut each: impl FnMut(usize, f64, f64)) {
        let mut last: Option<(f64, (f64, f64))> = None;
        for (d, disk) in self.model.disks.iter().enumerate() {
            let Some(phase) = self.case.disk_phase_rad(d) else {
                continue;
            };
            let me = disk.mass_kg * disk.eccentricity_m;
            let ph = phi + phase;
            let (s, c) = match last {
                Some((x, sc)) if x.to_bits() == ph.to_bits() => sc,
                _ => ph.sin_cos(),
            };
            last = Some((ph, (s, c)));
            each(d, me * (w * w * c + a * s), me * (w * w * s - a * c));
        }
    }

    fn unbalance(&self, t: f64, out: &mut [f64]) {
        self.unbalance_each(t, |d, fx, fy| {
            let rows = &self.disks[d];
            for &(k, v) in &rows[0] {
                out[k] += fx * v;
            }
            for &(k, v) in &rows[1] {
                out[k] += fy * v;
            }
        });
    }

    /// Contact forces on the shaft (added to `out` on shaft and support), one
    /// per bearing, at shaft angle `phi`.
    fn bearings(&self, q: &[f64], phi: f64, out: &mut [f64]) -> Vec<[f64; 2]> {
        let mut tangents = vec![[[0.0; 2]; 2]; self.balls.len()];
        let mut own = vec![0.0; out.len()];
        let mut angles = Vec::new();
        let mut fu = vec![0.0; 2 * self.balls.len()];
        self.ball_angles(phi, &mut angles);
        self.bearings_and_tangents(q, &angles, &mut fu, &mut own, &mut tangents);
        for (o, v) in out.iter_mut().zip(&own) {
            *o += v;
        }
        self.balls
            .iter()
            .map(|b| [own[b.shaft], own[b.shaft + 1]])
            .collect()
    }

    /// `(k_EM, w_RL, k_m)` per damper over the step from `t` to `t + dt`:
    /// the electromagnet stiffness scaled by the part of the step the
    /// damper's window is on, so that a run depends continuously on the
    /// switching speeds (the switch falls inside a step, not on one).
    #[inline(always)]
    fn em_step(&self, t: f64, dt: f64, out: &mut Vec<(f64, f64, f64)>) {
        em_step(&self.profile, &self.dampers, &self.impedances, t, dt, out)
    }

    /// Everything but `M a` at `t`: F_ext + contact - (C + W G) v - K q - damper forces.
    fn forces_at(&self, t: f64, q: &[f64], v: &[f64], f: &[f64], out: &mut [f64]) {
        out.iter_mut().zip(&self.gravity).for_each(|(o, g)| *o = *g);
        self.unbalance(t, out);
        let (w, _) = self.profile.speed(t);
        self.bearings(q, self.profile.angle(t), out);
        matvec(&self.c, v, out, -1.0);
        matvec(&self.g, v, out, -w);
        matvec(&self.k, q, out, -1.0);
        for (i, j, dk, dc) in self.speed_delta(w) {
            out[i] -= dk * q[j] + dc * v[j];
        }
        for (d, &x) in self.sdofs.iter().enumerate() {
            out[x] -= f[2 * d];
            out[x + 1] -= f[2 * d + 1];
        }
    }

    /// The physical limits of a state: each damper's support inside its air
    /// gap, each ball bearing's deformation inside the Hertz law's range.
    fn limit_reached(&self, q: &[f64]) -> Option<Limit> {
        for (d, &x) in self.dampers.iter().zip(&self.sdofs) {
            if certainly_within(q[x], q[x + 1], d.design.gap_m) {
                continue;
            }
            let r = q[x].hypot(q[x + 1]);
            if r >= d.design.gap_m {
                return Some(Limit::AirGap {
                    damper: d.site.name.clone(),
                    orbit_m: r,
                    gap_m: d.design.gap_m,
                });
            }
        }
        for ball in &self.balls {
            let b = ball.law;
            let (a, s) = self.ball_dofs(ball);
            let (mut ex, mut ey) = (q[a], q[a + 1]);
            if let Some(x) = s {
                ex -= q[x];
                ey -= q[x + 1];
            }
            let ball_d = b.outer_race_radius_m - b.inner_race_radius_m;
            if certainly_within(ex, ey, b.clearance_m + MAX_CONTACT_STRAIN * ball_d) {
                continue;
            }
            let deformation = ex.hypot(ey) - b.clearance_m;
            if deformation > MAX_CONTACT_STRAIN * ball_d {
                return Some(Limit::Hertz {
                    bearing: ball.name.clone(),
                    deformation_m: deformation,
                    allowed_m: MAX_CONTACT_STRAIN * ball_d,
                });
            }
        }
        None
    }

    /// The recorded channels and the DOF of each displacement channel.
    fn channels(&self) -> (Vec<Channel>, Vec<Row>) {
        let model = &self.model;
        let map = model.dof_map();
        let mut channels = Vec::new();
        let mut dofs = Vec::new();
        let mut both = |quantity: Quantity, element: &str, x: Option<usize>| {
            for axis in Axis::BOTH {
                channels.push(Channel {
                    quantity,
                    axis,
                    element: element.to_string(),
                });
                if let Some(x) = x {
                    dofs.push(self.row(x + axis.offset()));
                }
            }
        };
        for (i, d) in model.disks.iter().enumerate() {
            both(Quantity::Disk(i), &d.name, Some(map.rotor(d.node, Dof::X)));
        }
        for (i, b) in model.bearings.iter().enumerate() {
            both(
                Quantity::Bearing(i),
                &b.name,
                Some(map.rotor(b.node, Dof::X)),
            );
        }
        for (j, s) in model.supports.iter().enumerate() {
            both(Quantity::Support(j), &s.name, Some(map.support(j, Axis::X)));
        }
        for (i, b) in self.balls.iter().enumerate() {
            both(Quantity::Contact(i), &b.name, None);
        }
        for (d, dm) in self.dampers.iter().enumerate() {
            both(Quantity::Damper(d), &dm.site.name, None);
        }
        (channels, dofs)
    }
}

/// A factorised Jacobian: `J_lin = A + K_d` and what the push-through
/// update needs of it.
#[derive(Clone)]
struct Factorised {
    lu: PartialPivLu<f64>,
    /// `J_lin^-1`, for a reduced model (a dense product beats the
    /// triangular solves at its size) and for a [`Dense`] step.
    inverse: Option<Mat<f64>>,
    /// `J_lin^-1 U`.
    z: Mat<f64>,
    /// `U^T J_lin^-1 U`, row-major.
    w: Vec<f64>,
    /// The damper stiffnesses it was built with.
    kd: Vec<f64>,
    /// The linear part and the speed it was built at.
    a_ref: Mat<f64>,
    speed_rad_s: f64,
    /// `J_lin^-1 G` in a run-up without speed tables: the Jacobian at
    /// another speed differs by `c2 (w - w_ref) G` only.
    h_gyro: Option<Mat<f64>>,
    /// `J_lin^-1` on the sparse DOFs' unit vectors.
    cols: Mat<f64>,
    /// The constant part's operators of a step without a solve (see [`Dense`]).
    dense: Option<Dense>,
}

/// Factorisations shared by runs that make the same ones. A run's
/// sequence of Jacobians depends on its model, settings, speed profile and
/// damper windows, not on its unbalance case, its cage start angle or its
/// state: a design's runs over several cases and cage angles factorise the
/// same matrices at the same speeds. The first run to need one makes it,
/// the others take it, so every run sees the bits it would have made
/// itself. One per group of such runs ([`Integrator::sharing`]), dropped
/// when they end (a full-model run-up keeps some 260 of about 200 kB); a
/// run whose Jacobians differ finds none of its own and makes them, kept
/// beside the others. The store holds at most its cap of bytes
/// ([`SharedFactors::DEFAULT_CAP_BYTES`]): past it a run keeps what it
/// makes to itself, as alone (the same bits either way), so that a large
/// model's group costs no more memory than the cap.
#[derive(Clone)]
pub struct SharedFactors(Arc<Mutex<Store>>);

/// The factorisations of a [`SharedFactors`] and their bytes.
struct Store {
    map: HashMap<FactorKey, Arc<Factorised>>,
    bytes: usize,
    cap_bytes: usize,
}

impl Default for SharedFactors {
    fn default() -> Self {
        Self::with_cap_bytes(Self::DEFAULT_CAP_BYTES)
    }
}

/// What a factorisation is made of: the run's fixed part (a fingerprint of
/// its matrices and scheme, [`fixed_fingerprint`]), the speed, the damper
/// stiffnesses, and at constant speed the damping operator `D` (its
/// fingerprint) that a [`Dense`] step takes in.
#[derive(Clone, PartialEq, Eq, Hash)]
struct FactorKey {
    fixed: u64,
    speed: u64,
    kd: Vec<u64>,
    damping: Option<u64>,
}

impl SharedFactors {
    /// The bytes a store keeps at most: a full lp_rotor run-up's group
    /// keeps some 52 MB; a model of a few hundred DOFs would keep
    /// gigabytes a group without a cap.
    pub const DEFAULT_CAP_BYTES: usize = 256 << 20;

    /// An empty store.
    pub fn new() -> Self {
        Self::default()
    }

    /// An empty store that keeps at most `cap_bytes` of factorisations.
    pub fn with_cap_bytes(cap_bytes: usize) -> Self {
        SharedFactors(Arc::new(Mutex::new(Store {
            map: HashMap::new(),
            bytes: 0,
            cap_bytes,
        })))
    }

    /// Factorisations kept.
    pub fn len(&self) -> usize {
        self.0.lock().expect("not poisoned").map.len()
    }

    /// The bytes of the factorisations kept (their matrices and vectors).
    pub fn bytes(&self) -> usize {
        self.0.lock().expect("not poisoned").bytes
    }

    /// Whether none is kept.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The one kept under `key`, if it was made of the same linear part
    /// `a_lin` to the bit (the key's fingerprint is no proof).
    fn find(&self, key: &FactorKey, a_lin: &Mat<f64>) -> Option<Arc<Factorised>> {
        let store = self.0.lock().expect("not poisoned");
        store
            .map
            .get(key)
            .filter(|l| same_bits(&l.a_ref, a_lin))
            .cloned()
    }

    /// Keep `lin` under `key`, unless another run kept one first (made of
    /// the same inputs, so the same bits): the one kept, or `lin` itself
    /// where the key's holds another linear part or the store is full.
    fn keep(&self, key: FactorKey, lin: Factorised) -> Arc<Factorised> {
        let mut store = self.0.lock().expect("not poisoned");
        match store.map.get(&key) {
            Some(l) if same_bits(&l.a_ref, &lin.a_ref) => l.clone(),
            // another linear part under the same fingerprint: the run's own
            Some(_) => Arc::new(lin),
            None => {
                let bytes = lin.bytes();
                if store.bytes + bytes > store.cap_bytes {
                    return Arc::new(lin);
                }
                store.bytes += bytes;
                let lin = Arc::new(lin);
                store.map.insert(key, lin.clone());
                lin
            }
        }
    }
}

impl Factorised {
    /// Its bytes: its matrices' and vectors' entries, the LU's
    /// permutations.
    fn bytes(&self) -> usize {
        let mat = |m: &Mat<f64>| m.nrows() * m.ncols();
        let n = self.a_ref.nrows();
        let mut entries = n * n
            + mat(&self.z)
            + self.w.len()
            + self.kd.len()
            + mat(&self.a_ref)
            + mat(&self.cols)
            + self.inverse.as_ref().map_or(0, mat)
            + self.h_gyro.as_ref().map_or(0, mat);
        if let Some(d) = &self.dense {
            entries += d.ops.data.len()
                + d.gyro
                    .as_ref()
                    .map_or(0, |(a, b)| a.data.len() + b.data.len())
                + d.gravity.len()
                + d.disks
                    .iter()
                    .map(|[x, y]| x.len() + y.len())
                    .sum::<usize>();
        }
        let pairs = self.dense.as_ref().and_then(|d| d.pairs.as_ref());
        8 * entries + 2 * n * std::mem::size_of::<usize>() + pairs.map_or(0, Pairs::bytes)
    }
}

/// Whether two matrices are the same to the bit.
fn same_bits(a: &Mat<f64>, b: &Mat<f64>) -> bool {
    a.nrows() == b.nrows()
        && a.ncols() == b.ncols()
        && (0..a.ncols()).all(|j| {
            // the differing bits of a column at once (no exit at the first
            // entry, so that the loop vectorises)
            let diff = column(a, j)
                .iter()
                .zip(column(b, j))
                .fold(0u64, |d, (x, y)| d | (x.to_bits() ^ y.to_bits()));
            diff == 0
        })
}

/// Feed a matrix's shape and bits to `h`.
fn hash_mat(a: &Mat<f64>, h: &mut impl Hasher) {
    (a.nrows(), a.ncols()).hash(h);
    for j in 0..a.ncols() {
        for x in column(a, j) {
            x.to_bits().hash(h);
        }
    }
}

/// A fingerprint of what a run's factorisations take besides the speed,
/// the damper stiffnesses and the linear part: its mass, damping,
/// gyroscopic and stiffness matrices, loads, the contact and damper
/// coordinates, and the scheme's constants.
fn fixed_fingerprint(sys: &Dynamics, s: &Structure, settings: &TransientSettings) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    for a in [&sys.m, &sys.c, &sys.g, &sys.k, &s.u_mat] {
        hash_mat(a, &mut h);
    }
    sys.gravity.iter().for_each(|x| x.to_bits().hash(&mut h));
    // each row's length too: two splits of the same entries are two loads
    for row in sys.disks.iter().flatten() {
        row.len().hash(&mut h);
        for &(k, v) in row {
            (k, v.to_bits()).hash(&mut h);
        }
    }
    (&sys.sdofs, &sys.g_cols, &s.sparse).hash(&mut h);
    (sys.basis.is_some(), sys.model.speed_dependent()).hash(&mut h);
    (s.c0.to_bits(), s.c2.to_bits()).hash(&mut h);
    (s.run_up, s.lazy_gyro, s.dense_full).hash(&mut h);
    settings.refactor_rad_s.map(f64::to_bits).hash(&mut h);
    h.finish()
}

/// What a step without a solve applies of one factorisation (a run-up
/// corrected by the gyroscopic term alone, either model; the full model at
/// constant speed, `D = C + w G` then in `c`): with `J_lin^-1 M`,
/// `J_lin^-1 C` (and `J_lin^-1 G`, [`Factorised::h_gyro`]) the
/// step's `J_lin^-1 b` is one pass over the state, without `b` and a solve
/// of it; `J_lin^-1` of gravity and of each disk's unit loads put the loads
/// in directly.
#[derive(Clone)]
struct Dense {
    /// Column `j` of `J_lin^-1 M`, of `J_lin^-1 C` (`J_lin^-1 D` at
    /// constant speed) and, in a run-up, of `H = J_lin^-1 G`
    /// ([`Factorised::h_gyro`]): one group a column; in a run-up where
    /// each column of `J_lin^-1 C` or of `H` is zeros, only the other
    /// ([`Dense::pairs`]).
    ops: Packed,
    /// A run-up's `ops` in pairs: which column a group keeps and the
    /// signs of the zeros it leaves out ([`add_pairs`]).
    pairs: Option<Pairs>,
    /// `H`'s nonzero columns ([`Dynamics::g_cols`]) four a group, and the
    /// rest one a group, in a run-up.
    gyro: Option<(Packed, Packed)>,
    gravity: Vec<f64>,
    /// Per disk, `J_lin^-1` of its x and y unit loads (rows of the basis).
    disks: Vec<[Vec<f64>; 2]>,
}

/// A dense Newton correction: `dq = (c - qt) + Z g`, the columns of `Z`
/// summed in order, `qt += dq`; the largest `|dq|`.
#[inline(always)]
fn dense_correction(z: &Mat<f64>, c: &[f64], qt: &mut [f64], dq: &mut [f64], g: &[f64]) -> f64 {
    let n = c.len();
    if let [g0, g1, g2, g3] = g[..] {
        let (z0, z1) = (&column(z, 0)[..n], &column(z, 1)[..n]);
        let (z2, z3) = (&column(z, 2)[..n], &column(z, 3)[..n]);
        for i in 0..n {
            let d = c[i] - qt[i] + z0[i] * g0 + z1[i] * g1 + z2[i] * g2 + z3[i] * g3;
            dq[i] = d;
            qt[i] += d;
        }
    } else {
        for i in 0..n {
            let mut d = c[i] - qt[i];
            for (col, &gc) in g.iter().enumerate() {
                d += column(z, col)[i] * gc;
            }
            dq[i] = d;
            qt[i] += d;
        }
    }
    largest_abs(dq)
}

/// The largest `|x|` (0 for none, NaNs passed over as `f64::max` does),
/// four lanes at a time: a maximum is exact, so any order gives the same
/// value, and the lanes vectorise where one running maximum cannot.
#[inline(always)]
fn largest_abs(x: &[f64]) -> f64 {
    let mut lanes = [0.0f64; 4];
    let mut quads = x.chunks_exact(4);
    for q in &mut quads {
        for k in 0..4 {
            lanes[k] = lanes[k].max(q[k].abs());
        }
    }
    for &v in quads.remainder() {
        lanes[0] = lanes[0].max(v.abs());
    }
    lanes[0].max(lanes[1]).max(lanes[2].max(lanes[3]))
}

/// Groups of `K` columns of `n` rows packed for [`add_groups`]: strip
/// after strip of rows ([`strips`]), in each strip group after group, in
/// each group its `K` columns' rows of the strip, so that a strip reads one
/// contiguous block in order.
#[derive(Clone)]
struct Packed {
    n: usize,
    groups: usize,
    /// Its [`strips`], listed once (not an iterator's chain a call).
    strips: Vec<(usize, usize)>,
    data: Vec<f64>,
}

/// The strips of `n` rows [`add_groups`] takes for groups of `k` columns,
/// `(first row, rows)`: for one or two columns 28 rows at a time (seven AVX
/// registers of sums, so that each factor's broadcast and each group's
/// loop serve 28 rows; with more columns the compiler spills them), else
/// 16 (four registers); then one of 16, of 8 and of 4 where they fit, the
/// last rows one by one. A lone last row after strips of 16 (a reduced
/// model of 17 coordinates) joins the last of them, a strip of 17: its
/// row then shares that strip's broadcasts and loop.
fn strips(n: usize, k: usize) -> impl Iterator<Item = (usize, usize)> {
    let (wides, rest) = if k <= 2 { (n / 28, n % 28) } else { (0, n) };
    let seventeen = (rest >= 17 && rest % 16 == 1) as usize;
    let sixteens = rest / 16 - seventeen;
    let eight = (rest % 16) / 8;
    let four = (rest % 8) / 4;
    let ones = rest % 4 - seventeen;
    let widths = std::iter::repeat_n(28, wides)
        .chain(std::iter::repeat_n(16, sixteens))
        .chain(std::iter::repeat_n(17, seventeen))
        .chain(std::iter::repeat_n(8, eight))
        .chain(std::iter::repeat_n(4, four))
        .chain(std::iter::repeat_n(1, ones));
    widths.scan(0, |i, w| {
        let at = *i;
        *i += w;
        Some((at, w))
    })
}

impl Packed {
    /// Group `p`'s `K` columns `column(p, k)`, `groups` of them, each of `n` rows.
    fn new<'a, const K: usize>(
        n: usize,
        groups: usize,
        column: impl Fn(usize, usize) -> &'a [f64],
    ) -> Self {
        let mut data = Vec::with_capacity(n * groups * K);
        let strips: Vec<(usize, usize)> = strips(n, K).collect();
        for &(i0, w) in &strips {
            for p in 0..groups {
                for k in 0..K {
                    data.extend_from_slice(&column(p, k)[i0..i0 + w]);
                }
            }
        }
        Packed {
            n,
            groups,
            strips,
            data,
        }
    }
}

/// `out[i] += t_i(p)` for the groups `p` of `a` in order, where group `p`
/// is `K` columns `col_k` with factors `x[K p + k]` and `t_i(p) =
/// ((col_0[i] x_0 + col_1[i] x_1) + ...)`: the sums a pass per group over
/// `out` makes (`out[i] += col_0[i] x_0 + col_1[i] x_1 + ...`), so the
/// same bits, but a strip of rows at a time with the strip's sums held in
/// registers over all the groups (one load and store of `out` a strip,
/// not a group).
#[inline(always)]
fn add_groups<const K: usize>(out: &mut [f64], a: &Packed, x: &[f64]) {
    add_groups_from::<K>(None, out, a, x)
}

/// [`add_groups`] with the sums started from `from` (of `out`'s length,
/// where given) instead of `out`'s own values: `out = from + ...`, the
/// same operations.
#[inline(always)]
fn add_groups_from<const K: usize>(from: Option<&[f64]>, out: &mut [f64], a: &Packed, x: &[f64]) {
    let n = out.len();
    assert_eq!(n, a.n, "packed for this length");
    let from = from.map(|f| &f[..n]);
    let x = &x[..K * a.groups];
    let mut at = 0;
    for &(i0, w) in &a.strips {
        let len = K * w * a.groups;
        let block = &a.data[at..at + len];
        at += len;
        let (f, o) = (from.map(|f| &f[i0..i0 + w]), &mut out[i0..i0 + w]);
        match w {
            // (only groups of one or two columns take 28 rows: the arm is
            // not compiled for the others)
            28 if K <= 2 => add_groups_strip::<K, 28>(f, o, block, x),
            16 => add_groups_strip::<K, 16>(f, o, block, x),
            17 => add_groups_strip::<K, 17>(f, o, block, x),
            8 => add_groups_strip::<K, 8>(f, o, block, x),
            4 => add_groups_strip::<K, 4>(f, o, block, x),
            1 => add_groups_strip::<K, 1>(f, o, block, x),
            _ => unreachable!("strips are 28 (one or two columns), 17, 16, 8, 4 or 1 rows"),
        }
    }
}

/// [`add_groups_from`] on one strip of `W` rows, `out` (and `from`) those
/// rows, `block` their packed columns.
#[inline(always)]
fn add_groups_strip<const K: usize, const W: usize>(
    from: Option<&[f64]>,
    out: &mut [f64],
    block: &[f64],
    x: &[f64],
) {
    let out: &mut [f64; W] = out.try_into().expect("a strip of W rows");
    let start = match from {
        Some(f) => f.try_into().expect("a strip of W rows"),
        None => *out,
    };
    *out = strip_sums::<K, W>(start, block, x);
}

/// [`add_groups_strip`]'s sums from `acc`, the strip's values before.
#[inline(always)]
fn strip_sums<const K: usize, const W: usize>(
    mut acc: [f64; W],
    block: &[f64],
    x: &[f64],
) -> [f64; W] {
    for (g, xs) in block.chunks_exact(K * W).zip(x.chunks_exact(K)) {
        if W == 28 {
            // a row at a time (a register of four): its group's sum, then
            // the add to `acc` (the same operations as below), so that the
            // wide strip holds its sums, the factors and one product
            let cols: [&[f64; W]; K] =
                std::array::from_fn(|k| g[k * W..(k + 1) * W].try_into().expect("W rows"));
            for l in 0..W {
                let mut t = cols[0][l] * xs[0];
                for k in 1..K {
                    t += cols[k][l] * xs[k];
                }
                acc[l] += t;
            }
            continue;
        }
        let mut t = [0.0f64; W];
        for k in 0..K {
            let col: &[f64; W] = g[k * W..(k + 1) * W].try_into().expect("W rows");
            let xk = xs[k];
            for l in 0..W {
                // the first product as it is: 0 + (-0) would be +0
                t[l] = if k == 0 {
                    col[l] * xk
                } else {
                    t[l] + col[l] * xk
                };
            }
        }
        for l in 0..W {
            acc[l] += t[l];
        }
    }
    acc
}

/// The pairs of a run-up's dense step ([`Dense::pairs`]): per column `j`,
/// whether the second of its pair is `J_lin^-1 C`'s column `j` (`H`'s is
/// a zero in every entry) or `H`'s (`J_lin^-1 C`'s is), and the signs of
/// the zeros left out, `words` of 64 bits a column.
#[derive(Clone, Debug, PartialEq)]
struct Pairs {
    second: Vec<bool>,
    words: usize,
    signs: Vec<u64>,
}

impl Pairs {
    /// The pairs of `c` and `h`, or `None` if a column of both has an
    /// entry that is not a zero.
    fn of(c: &Mat<f64>, h: &Mat<f64>) -> Option<Self> {
        // counted, not short-circuited, and the signs a word at a time, so
        // that both loops vectorise (a factorisation's scan of the full
        // model's 56 x 56 took some 60 k instructions entry by entry)
        let zero = |a: &Mat<f64>, j: usize| column(a, j).iter().filter(|&&v| v != 0.0).count() == 0;
        let words = c.nrows().div_ceil(64);
        let (mut second, mut signs) = (Vec::new(), vec![0u64; words * c.ncols()]);
        for j in 0..c.ncols() {
            let c_zero = zero(c, j);
            let left_out = match (c_zero, c_zero || zero(h, j)) {
                (false, false) => return None,
                (true, _) => c,
                (false, true) => h,
            };
            second.push(!c_zero);
            let w = &mut signs[j * words..(j + 1) * words];
            for (word, chunk) in w.iter_mut().zip(column(left_out, j).chunks(64)) {
                *word = sign_bits(chunk);
            }
        }
        Some(Pairs {
            second,
            words,
            signs,
        })
    }

    /// The zero left out of column `j`'s group at row `i`.
    fn left_out(&self, j: usize, i: usize) -> f64 {
        if self.signs[j * self.words + i / 64] >> (i % 64) & 1 == 1 {
            -0.0
        } else {
            0.0
        }
    }

    fn bytes(&self) -> usize {
        self.second.len() + 8 * self.signs.len()
    }
}

/// The sign bits of up to 64 values, the first in bit 0.
fn sign_bits(x: &[f64]) -> u64 {
    x.iter()
        .enumerate()
        .fold(0, |w, (i, v)| w | (v.to_bits() >> 63) << i)
}

/// `c += J^-1 M (-pa) + J^-1 C (-pv) + H (-w pv - k qt)`: the factors column
/// after column, in pairs where one of each column's products is zeros
/// (the full groups' bits kept, see [`add_pairs`]), else in groups of three
/// (gyroscopic) or two. `true` where the sums are in `acc` instead (the
/// pairs', [`add_pairs`]), `c` then as it was.
#[inline(always)]
fn constant_part(
    ops: &Dense,
    (pa, pv, qt): (&[f64], &[f64], &[f64]),
    (w_t, k): (f64, f64),
    c: &mut [f64],
    terms: &mut [f64],
    acc: &mut [f64],
) -> bool {
    let n = c.len();
    if let Some(pairs) = &ops.pairs {
        // the pairs' factors, and whether every factor of the full
        // groups is finite (a NaN or an infinity times +0 is not a zero)
        let mut inf = 0u64;
        let exp = |v: f64| (!v.to_bits() & (0x7ff << 52) == 0) as u64;
        let qts = &qt[..n];
        for (((x, j), (pa, pv)), &sc) in terms[..2 * n]
            .chunks_exact_mut(2)
            .zip(qts)
            .zip(pa.iter().zip(pv))
            .zip(&pairs.second)
        {
            let (x1, x2) = (-pv, -w_t * pv - k * j);
            x[0] = -pa;
            x[1] = if sc { x1 } else { x2 };
            // (a finite x2 has a finite pv: 0 times infinity is a NaN)
            inf |= exp(*pa) | exp(x2);
        }
        let full = |x3: &mut [f64]| {
            for ((x, j), (pa, pv)) in x3.chunks_exact_mut(3).zip(qt).zip(pa.iter().zip(pv)) {
                x[0] = -pa;
                x[1] = -pv;
                x[2] = -w_t * pv - k * j;
            }
        };
        return add_pairs(c, &ops.ops, pairs, &mut terms[..3 * n], inf == 0, full, acc);
    } else if ops.gyro.is_some() {
        for ((x, j), (pa, pv)) in terms.chunks_exact_mut(3).zip(qt).zip(pa.iter().zip(pv)) {
            x[0] = -pa;
            x[1] = -pv;
            x[2] = -w_t * pv - k * j;
        }
        add_groups::<3>(c, &ops.ops, terms);
    } else {
        for (x, (pa, pv)) in terms.chunks_exact_mut(2).zip(pa.iter().zip(pv)) {
            x[0] = -pa;
            x[1] = -pv;
        }
        add_groups::<2>(c, &ops.ops, terms);
    }
    false
}

/// [`add_groups`]`::<3>` of the groups `(m, c, h)` with factors `x3` (three
/// a group) from `a`, their pairs `(m, c)` or `(m, h)` ([`Pairs`]): the
/// same sums without the products of the columns of zeros, `x2` the
/// pairs' factors (two a group). A zero times a finite factor is a zero,
/// and adding a zero to a partial sum changes it only if that sum is a
/// zero itself (a zero's sign); so, with every factor finite, each entry
/// comes out the full sums' value or both are zeros. Where an entry is a
/// zero or a factor is not finite, the full sums are taken
/// ([`add_pairs_exact`]): the same bits always (a NaN's sign and payload
/// apart, which the compiler's order of operands decides). `terms`: the
/// pairs' factors in its first two a group, on the full sums' path the
/// full factors (three a group, put there by `x3`: scratch kept from step
/// to step, no allocation); `finite`: whether every factor of the full
/// groups is finite; `sums`, scratch of `out`'s length. The pairs' sums
/// go into `sums` (from `out`'s values, which stay as they were, so that
/// the full sums need no copy to start again): `true` where they are
/// taken (the result is then `sums`, for the caller to swap in), `false`
/// where the full sums are (in `out`).
#[inline(always)]
fn add_pairs(
    out: &mut [f64],
    a: &Packed,
    pairs: &Pairs,
    terms: &mut [f64],
    finite: bool,
    x3: impl FnOnce(&mut [f64]),
    sums: &mut [f64],
) -> bool {
    add_groups_from::<2>(Some(out), sums, a, &terms[..2 * a.groups]);
    if finite && !any_zero(sums) {
        return true;
    }
    let x3s = &mut terms[..3 * a.groups];
    x3(x3s);
    add_pairs_exact(out, a, pairs, x3s);
    false
}

/// [`add_groups`]`::<3>` from the pairs of [`add_pairs`], the zeros of
/// each group put back: the full sums, zeros' signs and all.
fn add_pairs_exact(out: &mut [f64], a: &Packed, pairs: &Pairs, x3: &[f64]) {
    let mut at = 0;
    for &(i0, w) in &a.strips {
        let block = &a.data[at..at + 2 * w * a.groups];
        at += 2 * w * a.groups;
        for (l, o) in out[i0..i0 + w].iter_mut().enumerate() {
            let mut acc = *o;
            for (p, g) in block.chunks_exact(2 * w).enumerate() {
                let (m, kept, zero) = (g[l], g[w + l], pairs.left_out(p, i0 + l));
                let (c, h) = if pairs.second[p] {
                    (kept, zero)
                } else {
                    (zero, kept)
                };
                let t = m * x3[3 * p] + c * x3[3 * p + 1];
                acc += t + h * x3[3 * p + 2];
            }
            *o = acc;
        }
    }
}

/// Whether an entry of `x` is a zero (either sign): a count, so that it
/// vectorises (no short circuit).
#[inline(always)]
fn any_zero(x: &[f64]) -> bool {
    x.iter().filter(|&&v| v == 0.0).count() != 0
}

/// `c -= k H dq` over the gyroscopic columns, four columns a group
/// (`c += h0 x0 + h1 x1 + h2 x2 + h3 x3`, `x = -k dq`), then the rest one
/// at a time (`h`: [`Dense::gyro`]); the columns as `runs` of consecutive
/// ones ([`Dynamics::g_runs`]), `x` scratch of their number.
#[inline(always)]
fn gyro_correction(
    h: &(Packed, Packed),
    runs: &[(usize, usize)],
    k: f64,
    dq: &[f64],
    x: &mut [f64],
    c: &mut [f64],
) {
    let mut at = 0;
    for &(lo, len) in runs {
        // the products a column at a time, over slices (vectorises)
        for (x, d) in x[at..at + len].iter_mut().zip(&dq[lo..lo + len]) {
            *x = -k * d;
        }
        at += len;
    }
    let quads = 4 * h.0.groups;
    add_groups::<4>(c, &h.0, &x[..quads]);
    add_groups::<1>(c, &h.1, &x[quads..at]);
}

/// `cols` (ascending) as runs of consecutive columns, `(first, length)`.
fn runs_of(cols: &[usize]) -> Vec<(usize, usize)> {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &j in cols {
        match runs.last_mut() {
            Some((lo, len)) if *lo + *len == j => *len += 1,
            _ => runs.push((j, 1)),
        }
    }
    runs
}

/// `acc = H qt` over the gyroscopic columns `cols`, from zero, the columns
/// summed in order four a pass (`((acc + h0 q0) + h1 q1) + ...`: the same
/// sums as one column a pass).
#[inline(always)]
fn gyro_product(h: &Mat<f64>, cols: &[usize], qt: &[f64], acc: &mut [f64]) {
    let n = acc.len();
    acc.fill(0.0);
    let mut quads = cols.chunks_exact(4);
    for q in &mut quads {
        let x = [qt[q[0]], qt[q[1]], qt[q[2]], qt[q[3]]];
        let (h0, h1) = (&column(h, q[0])[..n], &column(h, q[1])[..n]);
        let (h2, h3) = (&column(h, q[2])[..n], &column(h, q[3])[..n]);
        for i in 0..n {
            acc[i] = acc[i] + h0[i] * x[0] + h1[i] * x[1] + h2[i] * x[2] + h3[i] * x[3];
        }
    }
    for &j in quads.remainder() {
        let x = qt[j];
        for (a, c) in acc.iter_mut().zip(column(h, j)) {
            *a += c * x;
        }
    }
}

/// The dense passes of a full-model Newton iteration ([`Integrator::newton`]):
/// `y = c - qt`, plus `J_lin^-1`'s column of each sparse DOF times its force
/// `res`, minus `k H qt` at a speed off the factorisation's (`gyro`).
struct Residual<'a> {
    c: &'a [f64],
    qt: &'a [f64],
    cols: &'a Mat<f64>,
    sparse: &'a [usize],
    res: &'a [f64],
    gyro: Option<(&'a Mat<f64>, f64)>,
    g_cols: &'a [usize],
    acc: &'a mut [f64],
    y: &'a mut [f64],
}

impl Residual<'_> {
    #[inline(always)]
    fn run(self) {
        let n = self.y.len();
        let (c, qt, y) = (&self.c[..n], &self.qt[..n], &mut self.y[..n]);
        for i in 0..n {
            y[i] = c[i] - qt[i];
        }
        for (k, &sd) in self.sparse.iter().enumerate() {
            let v = self.res[sd];
            if v != 0.0 {
                let col = &column(self.cols, k)[..n];
                for i in 0..n {
                    y[i] += col[i] * v;
                }
            }
        }
        if let Some((h, k)) = self.gyro {
            // y = J_ref^-1 R(qt) at this speed: J_lin - J_ref = c2 (w - w_ref) G;
            // (H qt)_i summed over j in order, all rows at once
            let acc = &mut self.acc[..n];
            gyro_product(h, self.g_cols, qt, acc);
            for i in 0..n {
                y[i] -= k * acc[i];
            }
        }
    }
}

/// `rhs = J^-1 rhs` as [`Solve::solve_in_place`] computes it (the same
/// routine and parallelism), its scratch memory in `buf` instead of an
/// allocation a call.
fn solve_in_place(
    lu: &PartialPivLu<f64>,
    rhs: faer::MatMut<'_, f64>,
    buf: &mut Vec<std::mem::MaybeUninit<u8>>,
) {
    use faer::linalg::lu::partial_pivoting::solve;
    let par = faer::get_global_parallelism();
    let req = solve::solve_in_place_scratch::<usize, f64>(lu.L().nrows(), rhs.ncols(), par);
    let bytes = req.unaligned_bytes_required();
    if buf.len() < bytes {
        buf.resize(bytes, std::mem::MaybeUninit::uninit());
    }
    let stack = faer::dyn_stack::MemStack::new(&mut buf[..]);
    solve::solve_in_place_with_conj(lu.L(), lu.U(), lu.P(), faer::Conj::No, rhs, par, stack);
}

/// `out += a x`, `x` and `out` of one length (so that the loop vectorises).
#[inline(always)]
fn axpy(a: f64, x: &[f64], out: &mut [f64]) {
    assert_eq!(x.len(), out.len(), "one length");
    for i in 0..out.len() {
        out[i] += a * x[i];
    }
}

/// Matrices that change only with the speed or the damper windows.
#[derive(Clone)]
struct Cache {
    a_lin: Option<Mat<f64>>,
    d_mat: Mat<f64>,
    /// Shared with the runs of a [`SharedFactors`]: clones and forks of a
    /// run share it too.
    lin: Option<Arc<Factorised>>,
    /// `A - A_ref` when the factorisation was built at another speed
    /// (the modified Newton of [`TransientSettings::refactor_rad_s`]).
    stale: Option<Mat<f64>>,
}

/// The fixed structure of the Newton update.
#[derive(Clone)]
struct Structure {
    /// DOFs where the contact and damper forces act.
    sparse: Vec<usize>,
    /// Per bearing axis: the shaft DOF and the support DOF.
    u_pairs: Vec<(usize, Option<usize>)>,
    /// One column per bearing axis, +1 on the shaft, -1 on the support.
    u_mat: Mat<f64>,
    /// Scheme constants.
    tau: f64,
    theta: f64,
    c0: f64,
    c1: f64,
    c2: f64,
    /// Generalised-alpha's `(alpha_m, alpha_f, gamma, beta)` and its state
    /// terms' factors `(ka, kv, kva)` ([`Integrator::state_terms`]): made
    /// once, not every step (zeros for the other schemes).
    ga: (f64, f64, f64, f64),
    ga_terms: (f64, f64, f64),
    /// The speed enters the Jacobian through the gyroscopic term.
    run_up: bool,
    /// A run-up whose Jacobian is kept over a speed step and corrected by
    /// the gyroscopic term alone: the linear part is built only when it is
    /// factorised, and `D = C + w G` never.
    lazy_gyro: bool,
    /// The full model's step through [`Dense`] where it can (else by the
    /// LU solve of `J_lin^-1 b`; the tests compare the two).
    dense_full: bool,
}

/// Scratch vectors of one step.
#[derive(Clone)]
struct Scratch {
    ybuf: Vec<f64>,
    /// The constant part of the residual and its two products.
    b: Vec<f64>,
    pa: Vec<f64>,
    pv: Vec<f64>,
    /// `J_ref^-1 G qt`.
    acc: Vec<f64>,
    /// `J_lin^-1 b` of the step.
    c: Vec<f64>,
    cbuf: Mat<f64>,
    /// The LU solve's scratch memory, kept from step to step.
    solve_buf: Vec<std::mem::MaybeUninit<u8>>,
    tangents: Vec<[[f64; 2]; 2]>,
    /// Each ball's `(cos, sin)` at `t + tau`.
    angles: Vec<(f64, f64)>,
    /// Each ball bearing's contact force, x and y (the columns of `U`).
    fu: Vec<f64>,
    dq: Vec<f64>,
    qt: Vec<f64>,
    res: Vec<f64>,
    /// The acceleration and the electromagnet forces at `t + tau`.
    acc_t: Vec<f64>,
    ft: Vec<f64>,
    /// `(k_EM, w_RL, k_m)` per damper over the step, the lags' `alpha` and
    /// the damper stiffnesses of the Jacobian.
    par: Vec<(f64, f64, f64)>,
    alpha: Vec<f64>,
    kd: Vec<f64>,
    small: SmallSystem,
    /// A dense step's factors of `J^-1 M`, `J^-1 C`, `H` (see
    /// [`Integrator::newton_dense`]) and of the gyroscopic correction.
    terms: Vec<f64>,
    gx: Vec<f64>,
    rec: RecordScratch,
}

/// [`Integrator::record`]'s buffers of the contact forces.
#[derive(Clone)]
struct RecordScratch {
    angles: Vec<(f64, f64)>,
    fu: Vec<f64>,
    own: Vec<f64>,
    tangents: Vec<[[f64; 2]; 2]>,
}

impl RecordScratch {
    /// For `n` coordinates and `bearings` ball bearings.
    fn new(n: usize, bearings: usize) -> Self {
        RecordScratch {
            angles: Vec::new(),
            fu: vec![0.0; 2 * bearings],
            own: vec![0.0; n],
            tangents: vec![[[0.0; 2]; 2]; bearings],
        }
    }
}

/// A step run through [`pulp::Arch::dispatch`], so that its loops are
/// compiled for the CPU's widest vectors (AVX2 where it has them): the same
/// operations in the same order (no contraction into fused multiply-adds),
/// so the same bits, in fewer instructions.
struct Step<'a>(&'a mut Integrator);

impl pulp::WithSimd for Step<'_> {
    type Output = Result<Status, AnalysisError>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
        self.0.step_here()
    }
}

/// A transient run, one step at a time.
#[derive(Clone)]
pub struct Integrator {
    sys: Dynamics,
    settings: TransientSettings,
    steps: usize,
    /// Each displacement channel in the working coordinates.
    recorded: Vec<Row>,
    structure: Structure,
    cache: Cache,
    /// Where its factorisations are shared, with its fixed part's
    /// fingerprint ([`Integrator::sharing`]).
    shared: Option<(SharedFactors, u64)>,
    scratch: Scratch,
    state: IntegratorState,
    history: History,
    done: Option<Outcome>,
    peaks: Tracker,
    /// A reduced model's bound of [`Integrator::largest_displacement`],
    /// per coordinate the largest `|c|` of it in a recorded row (1 for an
    /// interface coordinate, a displacement itself); empty for the full
    /// model.
    bounds: Vec<f64>,
}

impl Structure {
    fn new(sys: &Dynamics, settings: &TransientSettings) -> Self {
        let n = sys.len();
        let dt = settings.dt_s;
        let (tau, theta) = match settings.scheme {
            Scheme::WilsonTheta(th) => (th * dt, th),
            Scheme::NewmarkAverage => (dt, 1.0),
            Scheme::GeneralisedAlpha(rho) => {
                let af = generalised_alpha(rho).1;
                ((1.0 - af) * dt, 1.0 - af)
            }
        };
        let (c0, c1, c2) = match settings.scheme {
            Scheme::WilsonTheta(_) => (6.0 / (tau * tau), 6.0 / tau, 3.0 / tau),
            Scheme::NewmarkAverage => (4.0 / (dt * dt), 4.0 / dt, 2.0 / dt),
            Scheme::GeneralisedAlpha(rho) => {
                // d a_m / d u, d v_f / d u with u the displacement at t + tau
                let (am, af, gamma, beta) = generalised_alpha(rho);
                (
                    (1.0 - am) / ((1.0 - af) * beta * dt * dt),
                    (1.0 - am) / (beta * dt),
                    gamma / (beta * dt),
                )
            }
        };
        let mut sparse: Vec<usize> = sys
            .balls
            .iter()
            .flat_map(|ball| {
                let (a, b) = sys.ball_dofs(ball);
                let mut v = vec![a, a + 1];
                if let Some(x) = b {
                    v.extend([x, x + 1]);
                }
                v
            })
            .chain(sys.sdofs.iter().flat_map(|&x| [x, x + 1]))
            .collect();
        sparse.sort_unstable();
        sparse.dedup();
        let u_pairs: Vec<(usize, Option<usize>)> = (0..2 * sys.balls.len())
            .map(|k| {
                let (a, b) = sys.ball_dofs(&sys.balls[k / 2]);
                (a + k % 2, b.map(|x| x + k % 2))
            })
            .collect();
        let u_mat = Mat::<f64>::from_fn(n, 2 * sys.balls.len(), |i, k| {
            let (a, b) = u_pairs[k];
            if i == a {
                1.0
            } else if Some(i) == b {
                -1.0
            } else {
                0.0
            }
        });
        let (ga, ga_terms) = match settings.scheme {
            Scheme::GeneralisedAlpha(rho) => {
                // a_m = (1 - am) a1 + am a and v_f = (1 - af) v1 + af v,
                // with q1 = (u - af q) / (1 - af) and Newmark's a1, v1
                let (am, af, gamma, beta) = generalised_alpha(rho);
                let ka = am - (1.0 - am) * (0.5 / beta - 1.0);
                let kv = 1.0 - (1.0 - af) * gamma / beta;
                let kva = (1.0 - af) * dt * ((1.0 - gamma) - gamma * (0.5 / beta - 1.0));
                ((am, af, gamma, beta), (ka, kv, kva))
            }
            _ => ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        };
        Structure {
            sparse,
            u_pairs,
            u_mat,
            tau,
            theta,
            c0,
            c1,
            c2,
            ga,
            ga_terms,
            run_up: !matches!(sys.profile, SpeedProfile::Constant(_)),
            lazy_gyro: !matches!(sys.profile, SpeedProfile::Constant(_))
                && settings.refactor_rad_s.is_some()
                && !sys.model.speed_dependent(),
            dense_full: n <= DENSE_MAX_DOFS,
        }
    }
}

/// [`Integrator::bounds`] of a run in `n` coordinates recording `recorded`.
fn displacement_bounds(basis: Option<&Reduction>, recorded: &[Row], n: usize) -> Vec<f64> {
    let Some(b) = basis else {
        return Vec::new();
    };
    (0..n)
        .map(|k| {
            let own = if k < b.interface.len() { 1.0 } else { 0.0 };
            recorded
                .iter()
                .flatten()
                .filter(|&&(i, _)| i == k)
                .fold(own, |m: f64, &(_, c)| m.max(c.abs()))
        })
        .collect()
}

impl Integrator {
    /// Set up a run of `model` with `dampers` in unbalance `case` from
    /// `start`: validates the settings and the start's size, computes the
    /// initial acceleration and records the first instant. A start already
    /// beyond a physical limit gives a run that is done at once.
    pub fn new(
        model: &Model,
        dampers: &[FittedDamper],
        case: &UnbalanceCase,
        profile: &SpeedProfile,
        start: &InitialState,
        settings: &TransientSettings,
    ) -> Result<Self, TransientError> {
        let steps = settings.steps()?;
        let n = model.dofs();
        for (what, expected, got) in [
            ("displacements", n, start.q.len()),
            ("velocities", n, start.v.len()),
            ("damper forces", 2 * dampers.len(), start.f.len()),
        ] {
            if expected != got {
                return Err(TransientError::Start {
                    what,
                    expected,
                    got,
                });
            }
        }
        let sys = Dynamics::new(model, dampers, case, profile, settings)
            .map_err(TransientError::Reduction)?;
        let (q, v) = match &sys.basis {
            None => (start.q.clone(), start.v.clone()),
            Some(b) => {
                let m = model
                    .without_contact_bearings()
                    .assemble(BearingTreatment::Omitted)
                    .M;
                (b.coordinates(&m, &start.q), b.coordinates(&m, &start.v))
            }
        };
        let f = start.f.clone();
        let n = sys.len();
        let mlu = sys.m.partial_piv_lu();
        let mut rhs = vec![0.0; n];
        sys.forces_at(0.0, &q, &v, &f, &mut rhs);
        let a: Vec<f64> = {
            let r = Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
            let s = mlu.solve(&r);
            (0..n).map(|i| s[(i, 0)]).collect()
        };
        let (channels, recorded) = sys.channels();
        let history = History {
            t: Vec::with_capacity(steps + 1),
            speed_rad_s: Vec::with_capacity(steps + 1),
            values: vec![Vec::with_capacity(steps + 1); channels.len()],
            channels,
        };
        let support_rows: Vec<[Row; 2]> = sys
            .sdofs
            .iter()
            .map(|&x| [vec![(x, 1.0)], vec![(x + 1, 1.0)]])
            .collect();
        let peaks = Tracker::new(&sys.disks, &support_rows, &q, &v, profile);
        let bounds = displacement_bounds(sys.basis.as_ref(), &recorded, sys.len());
        let mut it = Integrator {
            peaks,
            bounds,
            structure: Structure::new(&sys, settings),
            cache: Cache {
                a_lin: None,
                d_mat: Mat::<f64>::zeros(n, n),
                lin: None,
                stale: None,
            },
            shared: None,
            scratch: Scratch {
                ybuf: vec![0.0; n],
                b: vec![0.0; n],
                pa: vec![0.0; n],
                pv: vec![0.0; n],
                acc: vec![0.0; n],
                c: vec![0.0; n],
                cbuf: Mat::<f64>::zeros(n, 1),
                solve_buf: Vec::new(),
                tangents: vec![[[0.0; 2]; 2]; sys.balls.len()],
                angles: Vec::new(),
                fu: vec![0.0; 2 * sys.balls.len()],
                dq: vec![0.0; n],
                qt: vec![0.0; n],
                res: vec![0.0; n],
                acc_t: vec![0.0; n],
                ft: vec![0.0; 2 * dampers.len()],
                par: Vec::with_capacity(dampers.len()),
                alpha: Vec::with_capacity(dampers.len()),
                kd: Vec::with_capacity(dampers.len()),
                small: SmallSystem::new(2 * sys.balls.len()),
                terms: vec![0.0; 3 * n],
                gx: vec![0.0; n],
                rec: RecordScratch::new(n, sys.balls.len()),
            },
            sys,
            settings: *settings,
            steps,
            recorded,
            state: IntegratorState {
                step: 0,
                q,
                v,
                a,
                f,
                newton_iterations: 0,
                factorisations: 0,
                factorised_at: None,
            },
            history,
            done: None,
        };
        if settings.record {
            it.record(0.0);
        }
        it.done = it.stop_at(0.0).map(Outcome::Stopped);
        Ok(it)
    }

    /// The same run, its factorisations shared with the other runs of
    /// `factors` ([`SharedFactors`]): the same bits as alone, each
    /// factorisation made once in the group.
    pub fn sharing(mut self, factors: &SharedFactors) -> Self {
        let fixed = fixed_fingerprint(&self.sys, &self.structure, &self.settings);
        self.shared = Some((factors.clone(), fixed));
        self
    }

    /// Steps the run has in all.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The state after the steps taken so far.
    pub fn state(&self) -> &IntegratorState {
        &self.state
    }

    /// The history recorded so far.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// How the run ended, once it has.
    pub fn outcome(&self) -> Option<&Outcome> {
        self.done.as_ref()
    }

    /// Continue from a kept state with its history and, if it had ended
    /// early, its stop: the run then takes the same steps from the same
    /// numbers as one never interrupted. `false` (nothing changed) if they
    /// do not fit this run.
    pub fn resume(&mut self, state: IntegratorState, history: History, stop: Option<Stop>) -> bool {
        let n = self.state.q.len();
        let fits = state.q.len() == n
            && state.v.len() == n
            && state.a.len() == n
            && state.f.len() == self.state.f.len()
            && state.step <= self.steps
            && history.channels == self.history.channels
            && history.len() == state.step + 1;
        if fits {
            // the factorisation the run had when its state was kept (not
            // counted again: the uninterrupted run made it once)
            if let Some((w, kd)) = state.factorised_at.clone() {
                self.linear_part(w);
                self.factorise(&kd, w, true);
            }
            self.state = state;
            self.history = history;
            self.done = match stop {
                Some(s) => Some(Outcome::Stopped(s)),
                None if self.state.step == self.steps => Some(Outcome::Completed),
                None => None,
            };
        }
        fits
    }

    /// Go on with `dampers` instead of the run's own, from the steps taken
    /// so far: the run then continues as one with `dampers` from its start
    /// would, provided the steps so far are [`shared_steps`] of the two.
    /// `false` (nothing changed) if `dampers` differ in what the rotor sees
    /// from the first step (their number, sites, `k_m`, air gaps).
    pub fn refit(&mut self, dampers: &[FittedDamper]) -> bool {
        let fits = same_mechanics(&self.sys.dampers, dampers);
        if fits {
            self.sys.dampers = dampers.to_vec();
            self.sys.impedances = impedances(dampers);
            self.sys.limit_checks = self.sys.limit_checks();
        }
        fits
    }

    /// An empty history with this run's channels, to resume into.
    pub fn empty_history(&self) -> History {
        self.history.cleared()
    }

    /// The run's result (the history up to where it is).
    pub fn finish(self) -> TransientResult {
        TransientResult {
            last: InitialState {
                q: self.sys.physical(&self.state.q),
                v: self.sys.physical(&self.state.v),
                f: self.state.f,
            },
            peaks: RunPeaks {
                stopped: matches!(self.done, Some(Outcome::Stopped(_))),
                ..self.peaks.refined()
            },
            newton_iterations: self.state.newton_iterations,
            steps: self.steps,
            steps_taken: self.state.step,
            factorisations: self.state.factorisations,
            outcome: self.done.unwrap_or(Outcome::Completed),
            history: self.history,
        }
    }

    fn record(&mut self, t: f64) {
        let (sys, hist, q, f) = (&self.sys, &mut self.history, &self.state.q, &self.state.f);
        let rec = &mut self.scratch.rec;
        let w = sys.profile.speed(t).0;
        hist.t.push(t);
        hist.speed_rad_s.push(w);
        for (c, row) in self.recorded.iter().enumerate() {
            hist.values[c].push(row_value(row, q));
        }
        // the contact forces on the shaft (`Dynamics::bearings`' sums),
        // in buffers kept from step to step
        sys.ball_angles(sys.profile.angle(t), &mut rec.angles);
        rec.own.fill(0.0);
        sys.bearings_and_tangents(q, &rec.angles, &mut rec.fu, &mut rec.own, &mut rec.tangents);
        let mut c = self.recorded.len();
        for b in &sys.balls {
            hist.values[c].push(rec.own[b.shaft]);
            hist.values[c + 1].push(rec.own[b.shaft + 1]);
            c += 2;
        }
        for ((d, &x), dm) in sys.sdofs.iter().enumerate().zip(&sys.dampers) {
            // total damper force on the support: -(k_m u + f); k_m is the
            // design's, on or off (`impedance_at_speed`'s without the rest)
            let k_m = dm.design.k_m_n_per_m;
            hist.values[c].push(-(k_m * q[x] + f[2 * d]));
            hist.values[c + 1].push(-(k_m * q[x + 1] + f[2 * d + 1]));
            c += 2;
        }
    }

    /// The largest displacement: of any DOF for the full model, of the
    /// recorded points and the interface for a reduced one (its modal
    /// coordinates are not displacements).
    #[inline(always)]
    fn largest_displacement(&self) -> f64 {
        let q = &self.state.q;
        match &self.sys.basis {
            None => largest_abs(q),
            Some(b) => self
                .recorded
                .iter()
                .map(|r| row_value(r, q).abs())
                .chain(q[..b.interface.len()].iter().map(|x| x.abs()))
                .fold(0.0f64, f64::max),
        }
    }

    /// [`Integrator::largest_displacement`] where it may matter, else an
    /// upper bound of it below the divergence limit: for a reduced model
    /// `sum_k b_k |z_k|` ([`Integrator::bounds`]) bounds every recorded
    /// point and interface coordinate, and a bound below the limit (with a
    /// margin far beyond the roundings of either sum) answers both of the
    /// step's questions (finite? beyond the limit?) as the exact value
    /// does, without the recorded rows' products. A NaN or an infinity in
    /// `z` makes the bound one too, so the exact value is taken.
    #[inline(always)]
    fn largest_displacement_or_bound(&self) -> f64 {
        if !self.bounds.is_empty() {
            let bound: f64 = self
                .bounds
                .iter()
                .zip(&self.state.q)
                .map(|(b, z)| b * z.abs())
                .sum();
            if bound * (1.0 + 1e-9) <= self.settings.divergence_m {
                return bound;
            }
        }
        self.largest_displacement()
    }

    /// The peaks so far (on the step grid; [`TransientResult::peaks`] refines them).
    pub fn peaks(&self) -> RunPeaks {
        self.peaks.refined()
    }

    /// What tracks the run's peaks: where each point is now, and its largest so far.
    pub fn tracker(&self) -> &Tracker {
        &self.peaks
    }

    /// The stop at time `t` if the state is beyond a physical limit.
    fn stop_at(&self, t: f64) -> Option<Stop> {
        self.stop_with(t, self.largest_displacement())
    }

    /// The same with the largest displacement known, or a bound of it
    /// ([`Integrator::largest_displacement_or_bound`]): at a step, where
    /// the state is certainly within every limit, by a test inlined into
    /// the step; else [`Integrator::stop_checked`].
    #[inline(always)]
    fn stop_with(&self, t: f64, worst: f64) -> Option<Stop> {
        if worst > self.settings.divergence_m || !self.sys.within_limits(&self.state.q) {
            return self.stop_checked(t, worst);
        }
        None
    }

    /// [`Integrator::stop_with`]'s limits one by one.
    #[inline(never)]
    fn stop_checked(&self, t: f64, worst: f64) -> Option<Stop> {
        let limit = if worst > self.settings.divergence_m {
            Some(Limit::Diverged {
                displacement_m: worst,
            })
        } else {
            self.sys.limit_reached(&self.state.q)
        };
        limit.map(|limit| Stop {
            time_s: t,
            speed_rad_s: self.sys.profile.speed(t).0,
            limit,
        })
    }

    /// Take one step. `Done` once the duration is simulated or a physical
    /// limit is reached (then the state and the history end there); an
    /// error only when the step cannot be computed.
    pub fn step(&mut self) -> Result<Status, AnalysisError> {
        pulp::Arch::new().dispatch(Step(self))
    }

    /// [`Integrator::step`], inlined into [`Step`]'s vectorised context with
    /// what it calls of its own loops.
    #[inline(always)]
    fn step_here(&mut self) -> Result<Status, AnalysisError> {
        if let Some(o) = &self.done {
            return Ok(Status::Done(o.clone()));
        }
        let dt = self.settings.dt_s;
        let t = self.state.step as f64 * dt;
        let tt = t + self.structure.tau;
        let (w_t, accel) = self.sys.profile.speed(tt);
        // the step's damper parameters, in buffers kept from step to step
        let (mut par, mut alpha, mut kd) = (
            std::mem::take(&mut self.scratch.par),
            std::mem::take(&mut self.scratch.alpha),
            std::mem::take(&mut self.scratch.kd),
        );
        self.sys.em_step(t, dt, &mut par);
        let (q, v, a) = (&self.state.q, &self.state.v, &self.state.a);
        let tau = self.structure.tau;
        // predictor: constant acceleration
        let n = q.len();
        // slices of one length, so that the loop vectorises
        let (qt, q, v, a) = (&mut self.scratch.qt[..n], &q[..n], &v[..n], &a[..n]);
        for i in 0..n {
            qt[i] = q[i] + tau * v[i] + 0.5 * tau * tau * a[i];
        }
        // written in place, as `em_step`'s (an `extend` was a call of its own)
        alpha.resize(par.len(), 0.0);
        for (a, p) in alpha.iter_mut().zip(&par) {
            *a = 0.5 * tau * p.1;
        }
        let scale = largest_abs(&self.scratch.qt).max(1e-9);
        kd.resize(par.len(), 0.0);
        for ((k, a), p) in kd.iter_mut().zip(&alpha).zip(&par) {
            *k = a * p.0 / (1.0 + a);
        }
        let refactor = self.needs_factorisation(&kd, w_t);
        let w_ref = match refactor {
            true => self.reference_speed(tt, w_t),
            false => w_t,
        };
        if refactor || !self.structure.lazy_gyro {
            self.linear_part(w_ref);
        }
        let (mut pa, mut pv, mut b) = (
            std::mem::take(&mut self.scratch.pa),
            std::mem::take(&mut self.scratch.pv),
            std::mem::take(&mut self.scratch.b),
        );
        self.factorise(&kd, w_ref, refactor);
        let dense = self.cache.lin.as_ref().is_some_and(|l| l.dense.is_some());
        let (converged, iters) = if dense {
            self.state_terms(&mut pa, &mut pv);
            let at = ((w_t, accel), self.sys.profile.angle(tt));
            self.newton_dense(at, &alpha, &par, &pa, &pv, scale)
        } else {
            self.constant_part(tt, w_t, &mut pa, &mut pv, &mut b);
            self.newton(tt, &alpha, &par, &b, scale)
        };
        (self.scratch.pa, self.scratch.pv, self.scratch.b) = (pa, pv, b);
        self.state.newton_iterations += iters;
        if !converged {
            return Err(AnalysisError::TransientFailed {
                time_s: tt,
                speed_rpm: rad_s_to_rpm(w_t),
                detail: format!(
                    "Newton did not converge in {} iterations",
                    self.settings.max_newton
                ),
                hint: "halve the time step (--dt-s), or check the bearing clearance and contact stiffness".into(),
            });
        }
        self.advance(&alpha, &par);
        (self.scratch.par, self.scratch.alpha, self.scratch.kd) = (par, alpha, kd);
        let worst = self.largest_displacement_or_bound();
        if !worst.is_finite() {
            return Err(AnalysisError::TransientFailed {
                time_s: t + dt,
                speed_rpm: rad_s_to_rpm(self.sys.profile.speed(t + dt).0),
                detail: format!("a displacement reached {worst:.3e} m"),
                hint: "the response diverges: the design is unstable or the bearing clearance is exceeded; add damping or shorten the run".into(),
            });
        }
        self.state.step += 1;
        if self.settings.record {
            self.record(t + dt);
        }
        self.peaks.track(&self.state.q, &self.state.v, t + dt);
        self.done = match self.stop_with(t + dt, worst) {
            Some(stop) => Some(Outcome::Stopped(stop)),
            None if self.state.step == self.steps => Some(Outcome::Completed),
            None => None,
        };
        Ok(match &self.done {
            Some(o) => Status::Done(o.clone()),
            None => Status::Running,
        })
    }

    /// `A = c0 M + c2 (C + w G) + K` and `D = C + w G` at speed `w_t`, once
    /// at constant speed, at every step of a run-up.
    fn linear_part(&mut self, w_t: f64) {
        let (s, sys) = (&self.structure, &self.sys);
        if self.cache.a_lin.is_some() && !s.run_up {
            return;
        }
        let n = sys.len();
        let (c0, c2) = (s.c0, s.c2);
        // column by column over slices (an entry's operations as before),
        // into the last linear part's matrix where there is one (each entry
        // is written: an allocation and its zeros a factorisation saved)
        let mut al = match self.cache.a_lin.take() {
            Some(a) if (a.nrows(), a.ncols()) == (n, n) => a,
            _ => Mat::<f64>::zeros(n, n),
        };
        for j in 0..n {
            let (m, c) = (&column(&sys.m, j)[..n], &column(&sys.c, j)[..n]);
            let (g, k) = (&column(&sys.g, j)[..n], &column(&sys.k, j)[..n]);
            let a = al
                .col_mut(j)
                .try_as_col_major_mut()
                .expect("contiguous")
                .as_slice_mut();
            for i in 0..n {
                a[i] = c0 * m[i] + c2 * (c[i] + w_t * g[i]) + k[i];
            }
        }
        // a run-up corrected by the gyroscopic term alone never reads `D`
        // (its residual takes `C` and `G` apart, its factorisations `C`)
        let lazy = s.lazy_gyro;
        let mut d_mat =
            (!lazy).then(|| Mat::<f64>::from_fn(n, n, |r, c| sys.c[(r, c)] + w_t * sys.g[(r, c)]));
        // bearings and seals whose coefficients follow the speed
        for (i, j, dk, dc) in sys.speed_delta(w_t) {
            al[(i, j)] += c2 * dc + dk;
            if let Some(d) = &mut d_mat {
                d[(i, j)] += dc;
            }
        }
        self.cache.a_lin = Some(al);
        if let Some(d) = d_mat {
            self.cache.d_mat = d;
        }
    }

    /// `b`: everything in the residual that does not depend on the
    /// displacement at `t + tau`, `R(qt) = b - A qt + F_contact(qt) - f_theta(qt)`.
    #[inline(always)]
    fn constant_part(&self, tt: f64, w_t: f64, pa: &mut [f64], pv: &mut [f64], b: &mut [f64]) {
        let (s, sys) = (&self.structure, &self.sys);
        let n = self.state.q.len();
        self.state_terms(pa, pv);
        b.copy_from_slice(&sys.gravity);
        sys.unbalance(tt, b);
        let [m_nz, c_nz, g_nz] = &sys.nz;
        if s.lazy_gyro && sys.nz.iter().all(Option::is_none) {
            // dense (a reduced model): the three products in one pass over b
            for j in 0..n {
                let (xa, xc, xg) = (-pa[j], -pv[j], -w_t * pv[j]);
                let (cm, cc, cg) = (column(&sys.m, j), column(&sys.c, j), column(&sys.g, j));
                for i in 0..n {
                    b[i] += cm[i] * xa + cc[i] * xc + cg[i] * xg;
                }
            }
            return;
        }
        product(&sys.m, m_nz.as_ref(), pa, b, -1.0);
        if s.lazy_gyro {
            product(&sys.c, c_nz.as_ref(), pv, b, -1.0);
            product(&sys.g, g_nz.as_ref(), pv, b, -w_t);
        } else {
            matvec(&self.cache.d_mat, pv, b, -1.0);
        }
    }

    /// The state's part of the residual: `b = F - M pa - D pv`.
    #[inline(always)]
    fn state_terms(&self, pa: &mut [f64], pv: &mut [f64]) {
        let s = &self.structure;
        let n = self.state.q.len();
        let (q, v, a) = (&self.state.q[..n], &self.state.v[..n], &self.state.a[..n]);
        let (pa, pv) = (&mut pa[..n], &mut pv[..n]);
        let (c0, c1, c2) = (s.c0, s.c1, s.c2);
        match self.settings.scheme {
            Scheme::WilsonTheta(_) => {
                for i in 0..n {
                    pa[i] = -c0 * q[i] - c1 * v[i] - 2.0 * a[i];
                    pv[i] = -c2 * q[i] - 2.0 * v[i] - 0.5 * s.tau * a[i];
                }
            }
            Scheme::NewmarkAverage => {
                for i in 0..n {
                    pa[i] = -c0 * q[i] - c1 * v[i] - a[i];
                    pv[i] = -c2 * q[i] - v[i];
                }
            }
            Scheme::GeneralisedAlpha(_) => {
                let (ka, kv, kva) = s.ga_terms;
                for i in 0..n {
                    pa[i] = -c0 * q[i] - c1 * v[i] + ka * a[i];
                    pv[i] = -c2 * q[i] + kv * v[i] + kva * a[i];
                }
            }
        }
    }

    /// Factorise `J_lin = A + K_d` when the damper stiffnesses change (a
    /// window switching) or the speed does (a run-up).
    ///
    /// Exact Newton by the push-through identity: `J_lin` is factorised
    /// once per speed, the contact tangents enter as a rank-2 update per
    /// bearing, `J = J_lin + U S U^T`.
    fn needs_factorisation(&self, kd: &[f64], w_t: f64) -> bool {
        match (&self.cache.lin, self.settings.refactor_rad_s) {
            (None, _) => true,
            (Some(l), _) if l.kd != kd => true,
            (Some(_), _) if !self.structure.run_up => false,
            (Some(_), None) => true,
            (Some(l), Some(x)) => (l.speed_rad_s - w_t).abs() > x,
        }
    }

    /// The speed a run-up refactorising at `tt` (speed `w_t`) factorises
    /// at: where the profile will be [`TransientSettings::refactor_rad_s`]
    /// further on, at most that far from `w_t`. The factorisation then
    /// serves the speeds on both sides of it: twice the span it would from
    /// `w_t`, with the same largest change `|w - w_ref|` (so the gyroscopic
    /// term the residual carries, and the contraction it costs Newton, no
    /// larger).
    ///
    /// Only where that term is all a speed change moves (a run-up corrected
    /// by it alone), on the full model, and not at the first factorisation
    /// (the run's start, from its static position, is Newton proper); else
    /// `w_t`. Not on the reduced model: its runs feed the run-up
    /// optimiser's search, whose path moves with any bit of them (on
    /// lp_rotor to 16 evaluations from 9 and a design of its own for `run`
    /// to check: more work in all, not less).
    fn reference_speed(&self, tt: f64, w_t: f64) -> f64 {
        let (Some(x), true, None, Some(_)) = (
            self.settings.refactor_rad_s,
            self.structure.lazy_gyro,
            &self.sys.basis,
            &self.cache.lin,
        ) else {
            return w_t;
        };
        let rate = self.sys.profile.speed(tt).1.abs();
        if !(rate > 0.0 && x > 0.0) {
            return w_t;
        }
        let ahead = self.sys.profile.speed(tt + x / rate).0;
        w_t + (ahead - w_t).clamp(-x, x)
    }

    fn factorise(&mut self, kd: &[f64], w_t: f64, refactor: bool) {
        let s = &self.structure;
        if !refactor {
            // keep the factorisation; the residual stays exact with A - A_ref
            let l = self.cache.lin.as_ref().expect("factorised before");
            self.cache.stale = (s.run_up && l.speed_rad_s != w_t && l.h_gyro.is_none())
                .then(|| self.cache.a_lin.as_ref().expect("set before") - &l.a_ref);
            return;
        }
        self.cache.stale = None;
        self.state.factorisations += 1;
        self.state.factorised_at = Some((w_t, kd.to_vec()));
        let Some((factors, fixed)) = &self.shared else {
            self.cache.lin = Some(Arc::new(self.factorised(kd, w_t)));
            return;
        };
        let key = FactorKey {
            fixed: *fixed,
            speed: w_t.to_bits(),
            kd: kd.iter().map(|x| x.to_bits()).collect(),
            damping: (!s.run_up).then(|| {
                let mut h = std::collections::hash_map::DefaultHasher::new();
                hash_mat(&self.cache.d_mat, &mut h);
                h.finish()
            }),
        };
        let a_lin = self.cache.a_lin.as_ref().expect("set before");
        let lin = match factors.find(&key, a_lin) {
            Some(l) => l,
            None => factors.keep(key, self.factorised(kd, w_t)),
        };
        self.cache.lin = Some(lin);
    }

    /// `J_lin = A + K_d` at speed `w_t` with the damper stiffnesses `kd`,
    /// factorised, and what a step applies of it: a function of the run's
    /// model, settings and linear part at `w_t` alone.
    fn factorised(&self, kd: &[f64], w_t: f64) -> Factorised {
        let s = &self.structure;
        let a_lin = self.cache.a_lin.as_ref().expect("set before");
        let n = self.state.q.len();
        let mut j = a_lin.clone();
        for (d, &x) in self.sys.sdofs.iter().enumerate() {
            j[(x, x)] += kd[d];
            j[(x + 1, x + 1)] += kd[d];
        }
        let lu = j.partial_piv_lu();
        let z = lu.solve(&s.u_mat);
        let nb = s.u_mat.ncols();
        // W = U^T Z row-major, each entry summed in order over the rows (on
        // the columns' slices: an indexed entry was a bounds check of both)
        let w: Vec<f64> = (0..nb * nb)
            .map(|k| {
                let (u, zc) = (column(&s.u_mat, k / nb), column(&z, k % nb));
                u[..n].iter().zip(&zc[..n]).map(|(u, z)| u * z).sum()
            })
            .collect();
        let a_ref = a_lin.clone();
        let h_gyro = (s.run_up
            && self.settings.refactor_rad_s.is_some()
            && !self.sys.model.speed_dependent())
        .then(|| lu.solve(&self.sys.g));
        // a run whose damping operator is fixed between factorisations (a
        // run-up corrected by the gyroscopic term alone, or constant speed)
        // applies J_lin^-1 M and J_lin^-1 D per step instead of solving;
        // a reduced model only in a run-up (its constant-speed runs keep
        // their one product with J_lin^-1)
        let dense_step = match self.sys.basis {
            Some(_) => h_gyro.is_some() && s.lazy_gyro,
            None => s.dense_full && ((h_gyro.is_some() && s.lazy_gyro) || !s.run_up),
        };
        // the sparse DOFs' columns of J_lin^-1, for the solved step only
        // (a dense step takes them from the inverse)
        let cols =
            if dense_step {
                Mat::<f64>::zeros(n, 0)
            } else {
                let e = Mat::<f64>::from_fn(n, s.sparse.len(), |i, k| {
                    if i == s.sparse[k] {
                        1.0
                    } else {
                        0.0
                    }
                });
                lu.solve(&e)
            };
        // a small dense system (the reduced model): J_lin^-1 itself, so
        // that a step's solve is one product
        let inverse =
            (self.sys.basis.is_some() || dense_step).then(|| lu.solve(Mat::<f64>::identity(n, n)));
        let dense = inverse.as_ref().filter(|_| dense_step).map(|inv| {
            // products with J_lin^-1 (as the old step's c = J_lin^-1 b was)
            let apply = |x: &[f64]| {
                let mut out = vec![0.0; n];
                matvec(inv, x, &mut out, 1.0);
                out
            };
            let unit = |row: &Row| {
                let mut x = vec![0.0; n];
                for &(k, v) in row {
                    x[k] += v;
                }
                apply(&x)
            };
            // a run-up's G through h_gyro; at constant speed D = C + w G
            let d = if s.run_up {
                &self.sys.c
            } else {
                &self.cache.d_mat
            };
            let (m, c) = (inv * &self.sys.m, inv * d);
            let pairs = h_gyro.as_ref().and_then(|h| Pairs::of(&c, h));
            Dense {
                ops: match (&h_gyro, &pairs) {
                    (Some(h), Some(p)) => Packed::new::<2>(n, n, |j, k| {
                        column([&m, if p.second[j] { &c } else { h }][k], j)
                    }),
                    (Some(h), None) => Packed::new::<3>(n, n, |j, k| column([&m, &c, h][k], j)),
                    (None, _) => Packed::new::<2>(n, n, |j, k| column([&m, &c][k], j)),
                },
                pairs,
                gyro: h_gyro.as_ref().map(|h| {
                    let cols = &self.sys.g_cols;
                    let quads = cols.len() / 4;
                    let rest = &cols[4 * quads..];
                    (
                        Packed::new::<4>(n, quads, |p, k| column(h, cols[4 * p + k])),
                        Packed::new::<1>(n, rest.len(), |p, _| column(h, rest[p])),
                    )
                }),
                gravity: apply(&self.sys.gravity),
                disks: self
                    .sys
                    .disks
                    .iter()
                    .map(|[x, y]| [unit(x), unit(y)])
                    .collect(),
            }
        });
        Factorised {
            lu,
            inverse,
            z,
            w,
            kd: kd.to_vec(),
            cols,
            a_ref,
            speed_rad_s: w_t,
            h_gyro,
            dense,
        }
    }

    /// Newton's iterations on the displacement at `t + tau`, in
    /// `scratch.qt`; whether they converged, and how many were taken.
    ///
    /// With `R(qt) = b - J_lin qt + F_c(qt) - d0` (d0: the damper force's
    /// part that does not move with qt), `J_lin^-1 R = c - qt + J_lin^-1
    /// (F_c - d0)`, `c = J_lin^-1 b` once per step, the last term on the few
    /// contact and support DOFs only.
    #[inline(always)]
    fn newton(
        &mut self,
        tt: f64,
        alpha: &[f64],
        par: &[(f64, f64, f64)],
        b: &[f64],
        scale: f64,
    ) -> (bool, usize) {
        let (s, sys, st) = (&self.structure, &self.sys, &self.state);
        let w = &mut self.scratch;
        let lin = self.cache.lin.as_ref().expect("factorised before");
        let n = st.q.len();
        sys.ball_angles(sys.profile.angle(tt), &mut w.angles);
        let w_t = sys.profile.speed(tt).0;
        if let Some(inv) = &lin.inverse {
            w.c.iter_mut().for_each(|c| *c = 0.0);
            matvec(inv, b, &mut w.c, 1.0);
        } else {
            w.cbuf
                .col_mut(0)
                .try_as_col_major_mut()
                .expect("contiguous")
                .as_slice_mut()
                .copy_from_slice(b);
            solve_in_place(&lin.lu, w.cbuf.as_mut(), &mut w.solve_buf);
            w.c.copy_from_slice(column(&w.cbuf, 0));
        }
        let nb = s.u_mat.ncols();
        let gyro = lin
            .h_gyro
            .as_ref()
            .filter(|_| lin.speed_rad_s != w_t)
            .map(|h| (h, s.c2 * (w_t - lin.speed_rad_s)));
        let tolerance = self.settings.tolerance * scale;
        let by_rate = self.settings.newton_stop == NewtonStop::Contraction;
        let mut last = f64::INFINITY;
        let mut iters = 0;
        while iters < self.settings.max_newton {
            iters += 1;
            // F_c - d0 on the sparse DOFs
            for &i in &s.sparse {
                w.res[i] = 0.0;
            }
            sys.bearings_and_tangents(&w.qt, &w.angles, &mut w.fu, &mut w.res, &mut w.tangents);
            for (d, &x) in sys.sdofs.iter().enumerate() {
                for ax in 0..2 {
                    let i = 2 * d + ax;
                    w.res[x + ax] -= (st.f[i] * (1.0 - alpha[d])
                        + alpha[d] * par[d].0 * st.q[x + ax])
                        / (1.0 + alpha[d]);
                }
            }
            Residual {
                c: &w.c,
                qt: &w.qt,
                cols: &lin.cols,
                sparse: &s.sparse,
                res: &w.res,
                gyro,
                g_cols: &sys.g_cols,
                acc: &mut w.acc,
                y: &mut w.ybuf,
            }
            .run();
            if let (None, Some(delta)) = (gyro, &self.cache.stale) {
                // y = J_ref^-1 R(qt) with the linear part at this speed:
                // subtract J_ref^-1 (A - A_ref) qt
                let dq_lin = Mat::<f64>::from_fn(n, 1, |i, _| w.qt[i]);
                let mut corr = delta * &dq_lin;
                lin.lu.solve_in_place(corr.as_mut());
                for i in 0..n {
                    w.ybuf[i] -= corr[(i, 0)];
                }
            }
            w.dq.copy_from_slice(&w.ybuf);
            if nb > 0 {
                contact_update(s, lin, &w.tangents, &w.ybuf, &mut w.dq, &mut w.small);
            }
            let mut norm = 0.0f64;
            for i in 0..n {
                w.qt[i] += w.dq[i];
                norm = norm.max(w.dq[i].abs());
            }
            match verdict(norm, last, iters, tolerance, by_rate) {
                Some(true) => return (true, iters),
                Some(false) => break,
                None => last = norm,
            }
        }
        (false, iters)
    }

    /// [`Integrator::newton`] for a [`Dense`] factorisation: the same
    /// iteration on the same equations, its products regrouped. `J_ref^-1
    /// R(qt) = c - qt + Z f(qt)` with `c = J_ref^-1 (b - d0) - k H qt` (`H =
    /// J_ref^-1 G`, `k = c2 (w - w_ref)`) built in one pass over the state and
    /// the predictor, then moved by `-k H dq` after each correction, and `Z f`
    /// the contact forces through `J_ref^-1 U`: the contact update then
    /// costs `dq = (c - qt) + Z (f - c')` with `U^T Z = W` known.
    ///
    /// `((w, a), phi)`: the speed, acceleration and angle at the step's
    /// `t + tau` (the step's, not evaluated again here).
    #[inline(always)]
    fn newton_dense(
        &mut self,
        ((w_t, accel), phi): ((f64, f64), f64),
        alpha: &[f64],
        par: &[(f64, f64, f64)],
        pa: &[f64],
        pv: &[f64],
        scale: f64,
    ) -> (bool, usize) {
        let (s, sys, st) = (&self.structure, &self.sys, &self.state);
        let w = &mut self.scratch;
        let lin = self.cache.lin.as_ref().expect("factorised before");
        let (Some(ops), Some(inv)) = (&lin.dense, &lin.inverse) else {
            unreachable!("a dense factorisation has its operators")
        };
        let n = st.q.len();
        sys.ball_angles(phi, &mut w.angles);
        let k = if lin.speed_rad_s != w_t {
            s.c2 * (w_t - lin.speed_rad_s)
        } else {
            0.0
        };
        // c = J^-1 (F - M pa - (C + w G) pv - d0) - k H qt
        w.c.copy_from_slice(&ops.gravity);
        sys.unbalance_at((w_t, accel), phi, |d, fx, fy| {
            // slices of one length, so that the loop vectorises
            let [x, y] = &ops.disks[d];
            let (c, x, y) = (&mut w.c[..n], &x[..n], &y[..n]);
            for i in 0..n {
                c[i] += fx * x[i] + fy * y[i];
            }
        });
        let in_acc = constant_part(
            ops,
            (&pa[..n], &pv[..n], &w.qt[..n]),
            (w_t, k),
            &mut w.c[..n],
            &mut w.terms,
            &mut w.acc[..n],
        );
        if in_acc {
            std::mem::swap(&mut w.c, &mut w.acc);
        }
        for (d, &x) in sys.sdofs.iter().enumerate() {
            for ax in 0..2 {
                let i = 2 * d + ax;
                let d0 = (st.f[i] * (1.0 - alpha[d]) + alpha[d] * par[d].0 * st.q[x + ax])
                    / (1.0 + alpha[d]);
                if d0 != 0.0 {
                    axpy(-d0, &column(inv, x + ax)[..n], &mut w.c[..n]);
                }
            }
        }
        let nb = s.u_mat.ncols();
        let tolerance = self.settings.tolerance * scale;
        let by_rate = self.settings.newton_stop == NewtonStop::Contraction;
        let mut last = f64::INFINITY;
        let mut iters = 0;
        while iters < self.settings.max_newton {
            iters += 1;
            sys.contacts(&w.qt, &w.angles, &mut w.fu, &mut w.tangents);
            let (c, qt) = (&w.c, &w.qt);
            if nb == 4 {
                // two ball bearings: the same sums as below on arrays of
                // their size, U^T y in registers, no scratch
                let (wm, fu): (&[f64; 16], [f64; 4]) = (
                    lin.w[..16].try_into().expect("4x4"),
                    w.fu[..4].try_into().expect("4"),
                );
                let mut uty = [0.0f64; 4];
                for (r, u) in uty.iter_mut().enumerate() {
                    let (a, b) = s.u_pairs[r];
                    let wf: f64 = wm[4 * r..4 * r + 4]
                        .iter()
                        .zip(&fu)
                        .map(|(w, f)| w * f)
                        .sum();
                    *u = (c[a] - qt[a]) - b.map_or(0.0, |b| c[b] - qt[b]) + wf;
                }
                if let Some(x) = contact_solve_4(&w.tangents, &lin.w, &uty) {
                    for (g, c) in w.fu[..4].iter_mut().zip(&x) {
                        *g -= c;
                    }
                }
            } else if nb > 0 {
                let small = &mut w.small;
                // U^T y = U^T (c - qt) + W f
                let fu = &w.fu[..nb];
                for (r, (&(a, b), wr)) in s.u_pairs.iter().zip(lin.w.chunks_exact(nb)).enumerate() {
                    let wf: f64 = wr.iter().zip(fu).map(|(w, f)| w * f).sum();
                    small.uty[r] = (c[a] - qt[a]) - b.map_or(0.0, |b| c[b] - qt[b]) + wf;
                }
                if small.contact_solve(&w.tangents, &lin.w, nb) {
                    for (g, c) in w.fu.iter_mut().zip(&small.rhs) {
                        *g -= c;
                    }
                }
            }
            let norm = dense_correction(&lin.z, &w.c[..n], &mut w.qt[..n], &mut w.dq[..n], &w.fu);
            match verdict(norm, last, iters, tolerance, by_rate) {
                Some(true) => return (true, iters),
                Some(false) => break,
                None => last = norm,
            }
            if let (Some(h), true) = (&ops.gyro, k != 0.0) {
                gyro_correction(h, &sys.g_runs, k, &w.dq, &mut w.gx, &mut w.c[..n]);
            }
        }
        (false, iters)
    }

    /// The state at `t + dt` from the converged displacement at `t + tau`.
    #[inline(always)]
    fn advance(&mut self, alpha: &[f64], par: &[(f64, f64, f64)]) {
        let (s, sdofs) = (&self.structure, &self.sys.sdofs);
        let (qt, acc_t, ft) = (
            &self.scratch.qt,
            &mut self.scratch.acc_t,
            &mut self.scratch.ft,
        );
        let st = &mut self.state;
        let n = st.q.len();
        let (c0, c1, theta, dt) = (s.c0, s.c1, s.theta, self.settings.dt_s);
        if let Scheme::GeneralisedAlpha(_) = self.settings.scheme {
            return generalised_alpha_advance(s.ga, dt, theta, qt, alpha, par, sdofs, st);
        }
        // the acceleration at t + tau: c0 dq - c1 v - 2 a (Wilson-theta), - a (Newmark)
        let a_coef = match self.settings.scheme {
            Scheme::WilsonTheta(_) => 2.0,
            _ => 1.0,
        };
        {
            // slices of one length, so that the loop vectorises
            let (qt, acc_t) = (&qt[..n], &mut acc_t[..n]);
            let (q, v, a) = (&st.q[..n], &st.v[..n], &st.a[..n]);
            for i in 0..n {
                acc_t[i] = c0 * (qt[i] - q[i]) - c1 * v[i] - a_coef * a[i];
            }
        }
        // the electromagnet forces at t + tau
        for (d, &x) in sdofs.iter().enumerate() {
            for ax in 0..2 {
                ft[2 * d + ax] = em_force_at_tau(
                    st.f[2 * d + ax],
                    alpha[d],
                    par[d].0,
                    st.q[x + ax],
                    qt[x + ax],
                );
            }
        }
        let newmark = matches!(self.settings.scheme, Scheme::NewmarkAverage);
        let (qt, acc_t) = (&qt[..n], &acc_t[..n]);
        let (sq, sv, sa) = (&mut st.q[..n], &mut st.v[..n], &mut st.a[..n]);
        for i in 0..n {
            let (q, v, a) = (sq[i], sv[i], sa[i]);
            let a1 = a + (acc_t[i] - a) / theta;
            let v1 = v + 0.5 * dt * (a + a1);
            let q1 = q + dt * v + dt * dt / 6.0 * (a1 + 2.0 * a);
            let q1 = if newmark { qt[i] } else { q1 };
            sa[i] = a1;
            sv[i] = v1;
            sq[i] = q1;
        }
        for i in 0..st.f.len() {
            st.f[i] += (ft[i] - st.f[i]) / theta;
        }
    }

    /// Record the history from the next step on, or no longer: the steps
    /// are the same either way, so a run read over its last stretch alone
    /// may record only that (its history then begins there).
    pub fn set_recording(&mut self, record: bool) {
        self.settings.record = record;
    }
}

/// A Newton iteration's verdict on the norm of its correction: `Some(true)`
/// converged, `Some(false)` not finite (give up), `None` go on.
fn verdict(norm: f64, last: f64, iters: usize, tolerance: f64, by_rate: bool) -> Option<bool> {
    if !norm.is_finite() {
        return Some(false);
    }
    if norm <= tolerance {
        return Some(true);
    }
    // the first correction has no rate of its own: it is not judged by one
    let theta = norm / last;
    (by_rate && iters > 1 && theta < 1.0 && theta / (1.0 - theta) * norm <= tolerance)
        .then_some(true)
}

/// A damper's electromagnet force at `t + tau` from `f` at `t`: the lag
/// `f' = w_RL (k_EM u - f)` by the trapezoidal rule over `tau` (`alpha =
/// w_RL tau / 2`), the support displacement going from `u0` to `u1`.
fn em_force_at_tau(f: f64, alpha: f64, k_em: f64, u0: f64, u1: f64) -> f64 {
    (f * (1.0 - alpha) + alpha * k_em * (u0 + u1)) / (1.0 + alpha)
}

/// The generalised-alpha state at `t + dt` from the converged displacement
/// `u` at `t + tau`, `tau = (1 - alpha_f) dt = theta dt`: Newmark's update
/// of `q1 = (u - alpha_f q) / (1 - alpha_f)`; the electromagnet forces as
/// the other schemes advance them (trapezoidal over `tau`, carried to
/// `t + dt`).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn generalised_alpha_advance(
    (_, af, gamma, beta): (f64, f64, f64, f64),
    dt: f64,
    theta: f64,
    u: &[f64],
    alpha: &[f64],
    par: &[(f64, f64, f64)],
    sdofs: &[usize],
    st: &mut IntegratorState,
) {
    for (d, &x) in sdofs.iter().enumerate() {
        for ax in 0..2 {
            let f = st.f[2 * d + ax];
            let ft = em_force_at_tau(f, alpha[d], par[d].0, st.q[x + ax], u[x + ax]);
            st.f[2 * d + ax] = f + (ft - f) / theta;
        }
    }
    // slices of one length, so that the loop vectorises
    let n = st.q.len();
    let (sq, sv, sa, u) = (&mut st.q[..n], &mut st.v[..n], &mut st.a[..n], &u[..n]);
    for i in 0..n {
        let (q, v, a) = (sq[i], sv[i], sa[i]);
        let q1 = (u[i] - af * q) / (1.0 - af);
        let a1 = (q1 - q - dt * v) / (beta * dt * dt) - (0.5 / beta - 1.0) * a;
        sv[i] = v + dt * ((1.0 - gamma) * a + gamma * a1);
        sa[i] = a1;
        sq[i] = q1;
    }
}

/// The contact tangents' rank-2 update per bearing: with `S` the 2x2
/// tangent of each bearing on its (x, y) relative motion,
/// `(I + S W) c = S U^T y`, `dq = y - Z c`.
#[inline(always)]
fn contact_update(
    s: &Structure,
    lin: &Factorised,
    tangents: &[[[f64; 2]; 2]],
    y: &[f64],
    dq: &mut [f64],
    small: &mut SmallSystem,
) {
    let nb = s.u_mat.ncols();
    let (z, w) = (&lin.z, &lin.w);
    // U is +1 on the shaft DOF and -1 on the support DOF of each column
    for (k, &(a, b)) in s.u_pairs.iter().enumerate() {
        small.uty[k] = y[a] - b.map_or(0.0, |b| y[b]);
    }
    if !small.contact_solve(tangents, w, nb) {
        return;
    }
    // dq -= Z c, bit for bit: c * (-ck) is -(c * ck) exactly
    matvec(z, &small.rhs[..nb], dq, -1.0);
}

/// The few-unknown system `(I + S W) c = S U^T y` of the contact update,
/// solved in place by Gaussian elimination with partial pivoting.
#[derive(Clone)]
struct SmallSystem {
    m: Vec<f64>,
    rhs: Vec<f64>,
    uty: Vec<f64>,
}

impl SmallSystem {
    fn new(nb: usize) -> Self {
        SmallSystem {
            m: vec![0.0; nb * nb],
            rhs: vec![0.0; nb],
            uty: vec![0.0; nb],
        }
    }

    /// `I + S W` and `S U^T y` from `uty` (`U^T y`), the tangents `S` and
    /// `W` (row-major).
    fn contact_system(&mut self, tangents: &[[[f64; 2]; 2]], w: &[f64], nb: usize) {
        fill_contact_system(tangents, w, &self.uty, &mut self.m, &mut self.rhs, nb);
    }

    /// `rhs` becomes the solution; `false` for a singular matrix.
    fn solve(&mut self, n: usize) -> bool {
        eliminate(&mut self.m, &mut self.rhs, n)
    }

    /// [`SmallSystem::contact_system`] and [`SmallSystem::solve`]; for two
    /// ball bearings the same operations at a size the compiler unrolls
    /// ([`contact_solve_4`]).
    #[inline(always)]
    fn contact_solve(&mut self, tangents: &[[[f64; 2]; 2]], w: &[f64], nb: usize) -> bool {
        if nb != 4 {
            self.contact_system(tangents, w, nb);
            return self.solve(nb);
        }
        let uty = <[f64; 4]>::try_from(&self.uty[..4]).expect("4");
        let solved = contact_solve_4(tangents, w, &uty);
        if let Some(c) = solved {
            self.rhs[..4].copy_from_slice(&c);
        }
        solved.is_some()
    }
}

/// [`SmallSystem::contact_system`] into `m` and `rhs` (inlined, so that a
/// fixed size unrolls).
#[inline(always)]
fn fill_contact_system(
    tangents: &[[[f64; 2]; 2]],
    w: &[f64],
    uty: &[f64],
    m: &mut [f64],
    rhs: &mut [f64],
    nb: usize,
) {
    // S is block diagonal: each bearing's 2x2 tangent on its own two columns
    for r in 0..nb {
        let (bearing, row) = (r / 2, r % 2);
        let kt = &tangents[bearing][row];
        for c in 0..nb {
            m[r * nb + c] = if r == c { 1.0 } else { 0.0 }
                + kt[0] * w[(2 * bearing) * nb + c]
                + kt[1] * w[(2 * bearing + 1) * nb + c];
        }
        rhs[r] = kt[0] * uty[2 * bearing] + kt[1] * uty[2 * bearing + 1];
    }
}

/// Gaussian elimination with partial pivoting of the `n x n` row-major
/// `a`, `b` becoming the solution; `false` for a singular matrix (inlined,
/// so that a fixed size unrolls).
#[inline(always)]
fn eliminate(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs()))
            .unwrap_or(k);
        if a[p * n + k] == 0.0 || !a[p * n + k].is_finite() {
            return false;
        }
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
            b.swap(k, p);
        }
        for i in k + 1..n {
            let l = a[i * n + k] / a[k * n + k];
            if l != 0.0 {
                for j in k..n {
                    a[i * n + j] -= l * a[k * n + j];
                }
                b[i] -= l * b[k];
            }
        }
    }
    for k in (0..n).rev() {
        let mut v = b[k];
        for j in k + 1..n {
            v -= a[k * n + j] * b[j];
        }
        b[k] = v / a[k * n + k];
    }
    true
}

/// [`SmallSystem::contact_system`] and [`SmallSystem::solve`] at a fixed
/// size `N` (`NN = N N`), the same operations in the same order: the
/// solution, or `None` for a singular matrix: the step's solve before
/// [`contact_solve_4`], which the tests hold it to.
#[cfg(test)]
fn contact_solve<const N: usize, const NN: usize>(
    tangents: &[[[f64; 2]; 2]],
    w: &[f64],
    uty: &[f64; N],
) -> Option<[f64; N]> {
    let (mut m, mut rhs) = ([0.0; NN], [0.0; N]);
    fill_contact_system(tangents, &w[..NN], uty, &mut m, &mut rhs, N);
    eliminate(&mut m, &mut rhs, N).then_some(rhs)
}

/// [`contact_solve`] for two ball bearings (`N = 4`), row by row: each
/// row operation of [`eliminate`] on all four entries of a row at once
/// (the entries left of the pivot column are never read again, so what
/// they become does not matter), the pivot the last largest `|a|` as
/// `max_by` takes it. The same operations on every entry that is read, so
/// the same bits.
#[inline(always)]
fn contact_solve_4(tangents: &[[[f64; 2]; 2]], w: &[f64], uty: &[f64; 4]) -> Option<[f64; 4]> {
    let w: &[f64; 16] = w[..16].try_into().expect("4x4");
    let mut a = [[0.0f64; 4]; 4];
    let mut b = [0.0f64; 4];
    for (r, (row, br)) in a.iter_mut().zip(&mut b).enumerate() {
        let (bearing, axis) = (r / 2, r % 2);
        let kt = &tangents[bearing][axis];
        let (w0, w1) = (
            &w[8 * bearing..8 * bearing + 4],
            &w[8 * bearing + 4..8 * bearing + 8],
        );
        for c in 0..4 {
            let unit = if r == c { 1.0 } else { 0.0 };
            row[c] = unit + kt[0] * w0[c] + kt[1] * w1[c];
        }
        *br = kt[0] * uty[2 * bearing] + kt[1] * uty[2 * bearing + 1];
    }
    // one column at a time at fixed indices, so that the rows stay in
    // registers (a swap with a row found at run time would put them in memory)
    if !(eliminate_4::<0>(&mut a, &mut b)
        && eliminate_4::<1>(&mut a, &mut b)
        && eliminate_4::<2>(&mut a, &mut b)
        && eliminate_4::<3>(&mut a, &mut b))
    {
        return None;
    }
    for k in (0..4).rev() {
        let mut v = b[k];
        for j in k + 1..4 {
            v -= a[k][j] * b[j];
        }
        b[k] = v / a[k][k];
    }
    Some(b)
}

/// Column `K` of [`contact_solve_4`]'s elimination: the pivot the last
/// largest `|a|` of rows `K..4` (as `max_by(total_cmp)` takes it: `|a|`
/// has no sign bit, so its bits order as `total_cmp` does), `false` if it
/// is a zero or not finite (its bits those of a zero, or at least an
/// infinity's), the rows swapped and the rows below reduced as
/// [`eliminate`] does, the entries left of `K` too (never read again).
#[inline(always)]
fn eliminate_4<const K: usize>(a: &mut [[f64; 4]; 4], b: &mut [f64; 4]) -> bool {
    let (mut p, mut best) = (K, a[K][K].abs().to_bits());
    for (i, row) in a.iter().enumerate().skip(K + 1) {
        let m = row[K].abs().to_bits();
        if m >= best {
            (p, best) = (i, m);
        }
    }
    if best == 0 || best >= f64::INFINITY.to_bits() {
        return false;
    }
    for i in K + 1..4 {
        if p == i {
            a.swap(K, i);
            b.swap(K, i);
        }
    }
    let (pivot, bk) = (a[K], b[K]);
    for i in K + 1..4 {
        let l = a[i][K] / pivot[K];
        if l != 0.0 {
            for j in 0..4 {
                a[i][j] -= l * pivot[j];
            }
            b[i] -= l * bk;
        }
    }
    true
}

/// The number of coordinates the integrator works in for `model` with
/// `dampers` under `settings`: its DOFs, or the size of its reduction.
pub fn coordinates(
    model: &Model,
    dampers: &[FittedDamper],
    settings: &TransientSettings,
) -> Result<usize, AnalysisError> {
    let profile = SpeedProfile::Constant(0.0);
    let case = UnbalanceCase::phased("", Vec::new());
    Ok(Dynamics::new(model, dampers, &case, &profile, settings)?.len())
}

/// Integrate the response from `start` to the end of the run or the first
/// physical limit: the plain loop over [`Integrator::step`].
pub fn simulate(
    model: &Model,
    dampers: &[FittedDamper],
    case: &UnbalanceCase,
    profile: &SpeedProfile,
    start: &InitialState,
    settings: &TransientSettings,
) -> Result<TransientResult, SimulateError> {
    let mut it = Integrator::new(model, dampers, case, profile, start, settings)?;
    while it.step()? == Status::Running {}
    Ok(it.finish())
}

/// Why [`simulate`] has no result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulateError {
    /// The settings or the start do not fit.
    #[error(transparent)]
    Settings(#[from] TransientError),
    /// A step could not be computed.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
}

#[cfg(test)]
mod tests {
    use super::*;

    /// lp_rotor's full model, hand dampers, case 0, from its static
    /// position at rest: its run-up profile (or `constant_rad_s`) over
    /// `duration_s`, the step through [`Dense`] or by the LU solve of
    /// `J_lin^-1 b` (`dense`); the last displacements, the steps and the
    /// Newton iterations.
    fn full_run(
        constant_rad_s: Option<f64>,
        model: (bool, Option<Scheme>),
        duration_s: f64,
        dense: bool,
    ) -> (Vec<f64>, usize, usize) {
        let mut it = full_integrator(constant_rad_s, model, duration_s);
        it.structure.dense_full = dense;
        while it.step().unwrap() == Status::Running {}
        let r = it.finish();
        (r.last.q, r.steps_taken, r.newton_iterations)
    }

    /// [`full_run`]'s integrator, before its first step.
    fn full_integrator(
        constant_rad_s: Option<f64>,
        model: (bool, Option<Scheme>),
        duration_s: f64,
    ) -> Integrator {
        // lp_rotor's run-up, 2000 to 4500 rpm in 5 s (its [run_up])
        let rpm = std::f64::consts::PI / 30.0;
        let profile = constant_rad_s.map_or(
            SpeedProfile::Ramp {
                from: 2000.0 * rpm,
                to: 4500.0 * rpm,
                duration: 5.0,
            },
            SpeedProfile::Constant,
        );
        integrator_on(&profile, model, duration_s)
    }

    /// lp_rotor's full model with the hand dampers on `profile`, before its
    /// first step.
    fn integrator_on(
        profile: &SpeedProfile,
        (linear_bearings, scheme): (bool, Option<Scheme>),
        duration_s: f64,
    ) -> Integrator {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
        let p = crate::input::Problem::from_file(&path).unwrap();
        let g = p.analysis.gravity_m_per_s2;
        let meshed = p.mesh();
        let lin =
            super::super::statics::linearise_bearings(meshed.model, &meshed.bearings, g).unwrap();
        let q0 = lin
            .equilibrium
            .expect("ball bearings: a static equilibrium")
            .q;
        let hand = p.hand_dampers().unwrap();
        // the run-up study's full-model settings: its step, and a modified
        // Newton over 1 rad/s of speed
        let settings = TransientSettings {
            dt_s: 1e-4,
            duration_s,
            gravity_m_per_s2: g,
            refactor_rad_s: Some(1.0),
            record: false,
            linear_bearings,
            scheme: scheme.unwrap_or(Scheme::WilsonTheta(1.4)),
            ..Default::default()
        };
        let start = InitialState {
            v: vec![0.0; q0.len()],
            q: q0,
            f: vec![0.0; 2 * hand.len()],
        };
        let case = p.cases.iter().find(|c| c.name == "static").unwrap();
        Integrator::new(&lin.model, &hand, case, profile, &start, &settings).unwrap()
    }

    // Truth: the modified Newton's promise (TransientSettings::refactor_rad_s):
    // whatever the profile does (rise, hold, fall, then constant past its
    // end), every step's speed lies within refactor_rad_s (1 rad/s) of the
    // speed its Jacobian was built at, up to the speed's change within the
    // step (0.02 rad/s here); building each Jacobian ahead serves 2 rad/s of
    // travel, so the 26 rad/s this profile travels need at most 0.6 of the
    // 26 factorisations one per 1 rad/s would take; at constant speed one.
    #[test]
    fn every_step_is_within_the_refactorisation_band_of_its_jacobian() {
        let rpm = std::f64::consts::PI / 30.0;
        let table = vec![
            (0.0, 2000.0 * rpm),
            (0.05, 2100.0 * rpm),
            (0.10, 2100.0 * rpm),
            (0.15, 1950.0 * rpm),
        ];
        let travel = (100.0 + 150.0) * rpm;
        let profile = SpeedProfile::Table(table);
        let alpha = (false, Some(Scheme::GeneralisedAlpha(0.8)));
        let mut it = integrator_on(&profile, alpha, 0.2);
        let (x, dt) = (1.0, it.settings.dt_s);
        assert_eq!(it.settings.refactor_rad_s, Some(x));
        let mut largest = 0.0f64;
        while it.step().unwrap() == Status::Running {
            let s = it.state();
            let w = profile.speed(s.step as f64 * dt).0;
            let (w_ref, _) = s.factorised_at.clone().expect("factorised");
            largest = largest.max((w - w_ref).abs());
        }
        let made = it.state().factorisations;
        println!(
            "largest |w - w_ref| {largest:.4} rad/s, {made} factorisations over {travel:.1} rad/s"
        );
        assert!(
            largest <= x + 0.02,
            "a step {largest} rad/s from its Jacobian"
        );
        assert!(
            made as f64 <= 0.6 * travel / x + 2.0,
            "{made} factorisations"
        );
        let mut constant = integrator_on(&SpeedProfile::Constant(2000.0 * rpm), alpha, 0.01);
        while constant.step().unwrap() == Status::Running {}
        assert_eq!(constant.state().factorisations, 1);
    }

    /// The run-up and a constant-speed run (3558 rpm) of [`full_run`],
    /// both ways: per run, how far the last displacements part, the larger
    /// one's size and the steps.
    fn both_ways(model: (bool, Option<Scheme>), duration_s: f64) -> Vec<(f64, f64, usize)> {
        [None, Some(3558.0 * std::f64::consts::PI / 30.0)]
            .into_iter()
            .map(|constant| {
                let (new, steps, iters) = full_run(constant, model, duration_s, true);
                let (old, _, iters_old) = full_run(constant, model, duration_s, false);
                let d = new
                    .iter()
                    .zip(&old)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                let scale = largest_abs(&new);
                println!(
                    "{constant:?}: {steps} steps, apart {d:.3e} m of {scale:.3e} m; Newton iterations {iters} and {iters_old}"
                );
                (d, scale, steps)
            })
            .collect()
    }

    // Truth: the physical limits as MODEL.md states them, written out: a
    // damper's support orbit `hypot(x, y)` at or beyond its air gap, a ball
    // bearing's eccentricity (shaft less outer race) less its clearance
    // beyond MAX_CONTACT_STRAIN of the ball diameter. The step's stop test,
    // which asks no limit one by one where the state is certainly within
    // them all, stops exactly where these find a limit, with the same
    // limit first, over states swept across every limit.
    #[test]
    fn the_stop_test_finds_the_limits_written_out() {
        let mut it = full_integrator(None, (false, None), 0.01);
        let checks = it.sys.limit_checks.clone();
        assert_eq!(checks.len(), 4, "two dampers, two ball bearings");
        // every coordinate a limit reads, and the largest limit's radius
        let dofs: Vec<usize> = (checks.iter())
            .flat_map(|&(a, s, _)| std::iter::once(a).chain(s))
            .flat_map(|x| [x, x + 1])
            .collect();
        let reach = checks.iter().map(|c| c.2.sqrt()).fold(0.0, f64::max);
        let sys = it.sys.clone();
        let written_out = |q: &[f64]| -> Option<&'static str> {
            for (d, &x) in sys.dampers.iter().zip(&sys.sdofs) {
                if q[x].hypot(q[x + 1]) >= d.design.gap_m {
                    return Some("air gap");
                }
            }
            for ball in &sys.balls {
                let b = ball.law;
                let (ox, oy) = ball.outer.map_or((0.0, 0.0), |o| (q[o], q[o + 1]));
                let e = (q[ball.shaft] - ox).hypot(q[ball.shaft + 1] - oy);
                let ball_d = b.outer_race_radius_m - b.inner_race_radius_m;
                if e - b.clearance_m > MAX_CONTACT_STRAIN * ball_d {
                    return Some("Hertz");
                }
            }
            None
        };
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        };
        let (mut stops, n) = ([0usize; 2], it.state.q.len());
        for k in 0..6000 {
            let mut q = vec![0.0; n];
            for &i in &dofs {
                // swept from rest to beyond every limit
                q[i] = 2.0 * reach * (k as f64 / 6000.0) * next();
            }
            it.state.q = q;
            let stop = it.stop_with(0.0, largest_abs(&it.state.q));
            let kind = stop.map(|s| match s.limit {
                Limit::AirGap { .. } => "air gap",
                Limit::Hertz { .. } => "Hertz",
                Limit::Diverged { .. } => "diverged",
            });
            assert_eq!(kind, written_out(&it.state.q), "state {k}");
            stops[kind.is_some() as usize] += 1;
        }
        // the sweep crossed the limits (some hundreds of states within
        // them all: the bearings' reach, 139 um, is a quarter of the gaps')
        println!("states within every limit, beyond one: {stops:?}");
        assert!(stops[0] > 100 && stops[1] > 100, "{stops:?}");
    }

    // Truth: both steps solve the same Wilson-theta step equations, `J_lin^-1`
    // applied by the LU's triangular solves (a solve a step) or through the
    // products `J_lin^-1 M`, `J_lin^-1 C`, `J_lin^-1 G` formed once per
    // factorisation. With linear bearings the step is linear, Newton's first
    // correction solves it and the second is round-off: the two runs may
    // part by round-off alone, far below the Newton tolerance (1e-6 of the
    // state a step), over a run-up (gyroscopic correction between
    // factorisations) and at constant speed.
    #[test]
    fn the_full_models_dense_step_solves_the_linear_step_equations_to_round_off() {
        for (d, scale, _) in both_ways((true, None), 0.05) {
            assert!(
                d <= 1e-10 * scale,
                "the linear runs part by more than round-off"
            );
        }
    }

    // Truth: the same equations with the Hertz contacts; each run stops
    // Newton within its tolerance (1e-6 of the state), so the two runs may
    // part by at most that a step, summed over the steps (as the
    // contraction stop's test bounds it).
    #[test]
    fn the_full_models_dense_step_solves_the_same_contact_steps() {
        for (d, scale, steps) in both_ways((false, None), 0.02) {
            assert!(
                d <= 1e-6 * scale * steps as f64,
                "the two steps' states part by more than the tolerance"
            );
        }
    }

    // Truth: as the linear test above, with generalised-alpha (rho_inf 0.7;
    // its own step constants and state terms): the same step equations
    // both ways, so round-off apart.
    #[test]
    fn the_full_models_dense_step_solves_generalised_alpha_s_linear_steps_to_round_off() {
        for (d, scale, _) in both_ways((true, Some(Scheme::GeneralisedAlpha(0.7))), 0.05) {
            assert!(
                d <= 1e-10 * scale,
                "the linear runs part by more than round-off"
            );
        }
    }

    // Truth: one running maximum of `|x|` from 0 (`f64::max`, which passes
    // over NaNs), for every length round the four lanes, signs, NaNs and
    // infinities among the entries.
    // Truth: the sums of one pass over `out` per group, in order (`out[i]
    // += c0[i] x0 + c1[i] x1 + ...`, the step's loops before the packed
    // strips): the packed strips give them to the bit for every length
    // 0-60 (each strip width, 28 rows (one or two columns) to 4, and the
    // rows one by one) and group size,
    // zeros of either sign among the factors.
    #[test]
    fn the_packed_strips_sum_as_one_pass_a_group() {
        fn check<const K: usize>(n: usize, groups: usize) {
            let value = |a: usize, b: usize| match (a * 13 + b * 7) % 17 {
                0 => 0.0,
                1 => -0.0,
                j => (j as f64 - 8.7) * 1.37f64.powi((a % 9) as i32) / (b + 1) as f64,
            };
            let cols: Vec<Vec<f64>> = (0..K * groups)
                .map(|c| (0..n).map(|i| value(i, c)).collect())
                .collect();
            let x: Vec<f64> = (0..K * groups).map(|c| value(c, 3 * c + 1)).collect();
            let start: Vec<f64> = (0..n).map(|i| value(i + 5, 2)).collect();
            let mut passes = start.clone();
            for p in 0..groups {
                for (i, o) in passes.iter_mut().enumerate() {
                    let mut t = cols[K * p][i] * x[K * p];
                    for k in 1..K {
                        t += cols[K * p + k][i] * x[K * p + k];
                    }
                    *o += t;
                }
            }
            let packed = Packed::new::<K>(n, groups, |p, k| &cols[K * p + k][..]);
            let mut strips = start;
            add_groups::<K>(&mut strips, &packed, &x);
            for (a, b) in strips.iter().zip(&passes) {
                assert_eq!(a.to_bits(), b.to_bits(), "n {n}, K {K}, groups {groups}");
            }
        }
        for n in 0..61 {
            for groups in [0, 1, 5, 17] {
                check::<1>(n, groups);
                check::<2>(n, groups);
                check::<3>(n, groups);
                check::<4>(n, groups);
            }
        }
    }

    // Truth: the definition of the pairs, column by column: a column of
    // `c` that is all zeros leaves `c` out, else one of `h` that is all
    // zeros leaves `h` out, else there are no pairs; and each left-out
    // zero's sign is the entry's own, for lengths over several 64-bit words
    // (1-140) and zeros of both signs anywhere in a column.
    #[test]
    fn the_pairs_keep_each_left_out_zero_s_sign() {
        for n in [1, 17, 56, 63, 64, 65, 127, 128, 129, 140] {
            let sign = |i: usize, j: usize| (i * 7 + j * 3) % 5 < 2;
            let zeros = |i: usize, j: usize| if sign(i, j) { -0.0 } else { 0.0 };
            let value = |i: usize, j: usize| 1.0 + (i + 2 * j) as f64;
            // column j: c zeros where j is even, else h zeros
            let c = Mat::<f64>::from_fn(
                n,
                9,
                |i, j| if j % 2 == 0 { zeros(i, j) } else { value(i, j) },
            );
            let h = Mat::<f64>::from_fn(
                n,
                9,
                |i, j| if j % 2 == 0 { value(i, j) } else { zeros(i, j) },
            );
            let pairs = Pairs::of(&c, &h).expect("one of each column zeros");
            for j in 0..9 {
                assert_eq!(pairs.second[j], j % 2 == 1, "n {n}, column {j}");
                for i in 0..n {
                    assert_eq!(
                        pairs.left_out(j, i).to_bits(),
                        zeros(i, j).to_bits(),
                        "n {n}, ({i}, {j})"
                    );
                }
            }
            // a nonzero in both c and h (the last row, NaN included) refuses
            for last in [1e-300, f64::NAN] {
                let mut c2 = c.clone();
                c2[(n - 1, 4)] = last;
                let mut h2 = h.clone();
                h2[(n - 1, 4)] = 1.0;
                assert!(Pairs::of(&c2, &h2).is_none(), "n {n}");
            }
        }
    }

    // Truth: `add_groups::<3>` over the full groups `(m, c, h)` (the step's
    // sums before the pairs, themselves one pass a group: the test above),
    // with the +0 column of each group written out: the pairs give them to
    // the bit, zeros' signs included, for every length 1-60, columns of
    // either kind, both +0, zeros of both signs among the entries, the
    // factors and the starting values (sums that end in a zero, where the
    // full sums are taken), and NaN and infinite factors (`+0 x` is then
    // not a zero; a NaN where the full sums give one).
    #[test]
    fn the_pairs_sum_as_the_full_groups_to_the_bit() {
        let value = |a: usize, b: usize| match (a * 13 + b * 7) % 19 {
            0 => 0.0,
            1 => -0.0,
            j => (j as f64 - 9.7) * 1.37f64.powi((a % 9) as i32) / (b + 1) as f64,
        };
        for n in 1..61 {
            for groups in [0, 1, 6, 17] {
                for case in 0..4 {
                    // column kinds: which of c and h is +0 (both for kind 2)
                    let kind = |p: usize| (p * 5 + case) % 3;
                    let col = |p: usize, k: usize| -> Vec<f64> {
                        let zero = (k == 1 && kind(p) != 0) || (k == 2 && kind(p) != 1);
                        let signed = |i: usize| {
                            if (i + p + k).is_multiple_of(3) {
                                -0.0
                            } else {
                                0.0
                            }
                        };
                        (0..n)
                            .map(|i| {
                                if zero {
                                    signed(i)
                                } else {
                                    value(i + case, 3 * p + k)
                                }
                            })
                            .collect()
                    };
                    let cols: Vec<Vec<f64>> = (0..3 * groups).map(|c| col(c / 3, c % 3)).collect();
                    let mut x3: Vec<f64> =
                        (0..3 * groups).map(|c| value(c, 5 * c + case)).collect();
                    if case == 3 && groups > 1 {
                        x3[4] = f64::INFINITY;
                        x3[3 * groups - 1] = f64::NAN;
                    }
                    let start: Vec<f64> = (0..n).map(|i| value(i + 7, case)).collect();
                    let full = Packed::new::<3>(n, groups, |p, k| &cols[3 * p + k][..]);
                    let mut truth = start.clone();
                    add_groups::<3>(&mut truth, &full, &x3);
                    let mats: Vec<Mat<f64>> = (1..3)
                        .map(|k| Mat::<f64>::from_fn(n, groups, |i, p| cols[3 * p + k][i]))
                        .collect();
                    let pairs = Pairs::of(&mats[0], &mats[1]).expect("c or h zeros");
                    let second = &pairs.second;
                    let packed = Packed::new::<2>(n, groups, |p, k| {
                        &cols[3 * p
                            + if k == 0 {
                                0
                            } else if second[p] {
                                1
                            } else {
                                2
                            }][..]
                    });
                    let x2: Vec<f64> = (0..2 * groups)
                        .map(|c| {
                            let p = c / 2;
                            x3[3 * p
                                + if c % 2 == 0 {
                                    0
                                } else if second[p] {
                                    1
                                } else {
                                    2
                                }]
                        })
                        .collect();
                    let finite = x3.iter().all(|v| v.is_finite());
                    let mut out = start.clone();
                    let mut scratch = vec![0.0; n];
                    let mut terms = vec![f64::NAN; 3 * groups];
                    terms[..2 * groups].copy_from_slice(&x2);
                    let in_scratch = add_pairs(
                        &mut out,
                        &packed,
                        &pairs,
                        &mut terms,
                        finite,
                        |t| t.copy_from_slice(&x3),
                        &mut scratch,
                    );
                    if in_scratch {
                        // the pairs' sums taken: `out` as it was
                        assert!(start
                            .iter()
                            .zip(&out)
                            .all(|(a, b)| a.to_bits() == b.to_bits()));
                        out = scratch;
                    }
                    let mut exact = start.clone();
                    add_pairs_exact(&mut exact, &packed, &pairs, &x3);
                    // (a NaN's sign and payload are not the arithmetic's:
                    // the compiler may swap an addition's operands; a NaN
                    // is matched by a NaN)
                    let same =
                        |a: f64, t: f64| a.to_bits() == t.to_bits() || a.is_nan() && t.is_nan();
                    for ((&a, &b), &t) in out.iter().zip(&exact).zip(&truth) {
                        let what =
                            format!("n {n}, groups {groups}, case {case}: {a:e} {b:e} {t:e}");
                        assert!(same(a, t), "{what}");
                        assert!(same(b, t), "{what}, exact");
                    }
                }
            }
        }
        // a column with another entry in both c and h has no pairs
        let c = Mat::<f64>::from_fn(3, 2, |i, j| if j == 1 && i == 2 { 1.0 } else { 0.0 });
        let h = Mat::<f64>::from_fn(3, 2, |i, j| {
            if j == 1 {
                1e-300
            } else if i == 0 {
                -0.0
            } else {
                0.0
            }
        });
        assert_eq!(Pairs::of(&c, &h), None);
        let p = Pairs::of(&c, &Mat::zeros(3, 2)).expect("pairs");
        assert_eq!(p.second, vec![false, true]);
        let h = Mat::<f64>::from_fn(3, 2, |i, j| {
            if j == 0 {
                2.0
            } else if i == 1 {
                -0.0
            } else {
                0.0
            }
        });
        let p = Pairs::of(&c, &h).expect("pairs");
        assert_eq!(p.second, vec![false, true]);
        let zeros: Vec<u64> = (0..3).map(|i| p.left_out(1, i).to_bits()).collect();
        assert_eq!(zeros, [0, (-0.0f64).to_bits(), 0]);
    }

    // Truth: the correction written out a row at a time (`dq[i] = c[i] -
    // qt[i] + z0[i] g0 + ... + z3[i] g3`, `qt[i] += dq[i]`) and one running
    // maximum of `|dq|` from 0 (`f64::max`): `dense_correction` (its four
    // columns' loop and `largest_abs`'s lanes) gives the same `dq`, `qt`
    // and largest to the bit, for every length round the lanes, zeros of
    // both signs, NaNs and infinities among the entries (a NaN matched by
    // a NaN).
    #[test]
    fn the_dense_correction_is_the_written_out_correction_to_the_bit() {
        let value = |i: usize, k: usize| match (i * 11 + k * 5) % 23 {
            0 => 0.0,
            1 => -0.0,
            2 if k == 3 => f64::NAN,
            3 if k == 4 => f64::INFINITY,
            j => (j as f64 - 11.3) * 1.21f64.powi((i % 13) as i32) / (k + 1) as f64,
        };
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || a.is_nan() && b.is_nan();
        for n in 0..27 {
            for case in 0..6 {
                let z = Mat::<f64>::from_fn(n, 4, |i, j| value(i + case, j + 5));
                let g: Vec<f64> = (0..4).map(|j| value(j + 2 * case, 7)).collect();
                let c: Vec<f64> = (0..n).map(|i| value(i, case)).collect();
                let qt0: Vec<f64> = (0..n).map(|i| value(i + 3, case + 1)).collect();
                let (mut qt, mut written) = (qt0.clone(), qt0.clone());
                let mut truth = vec![0.0; n];
                for i in 0..n {
                    let d = c[i] - written[i]
                        + z[(i, 0)] * g[0]
                        + z[(i, 1)] * g[1]
                        + z[(i, 2)] * g[2]
                        + z[(i, 3)] * g[3];
                    truth[i] = d;
                    written[i] += d;
                }
                let largest = truth.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let mut dq = vec![0.0; n];
                let got = dense_correction(&z, &c, &mut qt, &mut dq, &g);
                assert_eq!(got.to_bits(), largest.to_bits(), "n {n}, case {case}");
                for i in 0..n {
                    assert!(same(dq[i], truth[i]), "n {n}, case {case}, row {i}");
                    assert!(same(qt[i], written[i]), "n {n}, case {case}, row {i}");
                }
            }
        }
    }

    #[test]
    fn the_four_lane_maximum_is_the_running_maximum() {
        for n in 0..23 {
            for k in 0..4 {
                let x: Vec<f64> = (0..n)
                    .map(|i| match (i * 7 + k * 3) % 11 {
                        0 if k == 1 => f64::NAN,
                        1 if k == 2 => f64::NEG_INFINITY,
                        j => (j as f64 - 5.3) * 1.1f64.powi(i),
                    })
                    .collect();
                let running = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                assert_eq!(largest_abs(&x).to_bits(), running.to_bits());
            }
        }
    }

    // Truth: the dense column-by-column sum of every entry, zeros included
    // (`matvec`). Leaving out exact zeros adds nothing to any partial sum,
    // so the sparse product of a banded matrix must equal it to the last
    // bit, for vectors of both signs with zero entries among them.
    #[test]
    fn the_sparse_product_is_the_dense_sum_to_the_last_bit() {
        let n = 40;
        let a = Mat::<f64>::from_fn(n, n, |i, j| {
            let d = i.abs_diff(j);
            // zeros inside the band too, skipped as those outside it are
            if d <= 3 && (i + 2 * j) % 9 != 0 {
                ((i * 7 + j * 13) % 11) as f64 * 0.37 - 1.9 + d as f64 * 1e-3
            } else {
                0.0
            }
        });
        let nz = Sparse::of(&a).expect("a band of 7 in 40 is sparse");
        assert!(Sparse::of(&Mat::<f64>::from_fn(5, 5, |_, _| 1.0)).is_none());
        for k in 0..5 {
            let x: Vec<f64> = (0..n)
                .map(|i| {
                    if (i + k) % 5 == 0 {
                        0.0
                    } else {
                        ((i * 31 + k * 17) % 23) as f64 * 1.7e-3 - 0.019
                    }
                })
                .collect();
            let (mut dense, mut sparse) = (vec![0.25; n], vec![0.25; n]);
            matvec(&a, &x, &mut dense, -1.3);
            product(&a, Some(&nz), &x, &mut sparse, -1.3);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&sparse), bits(&dense));
        }
    }
    // Truth: the contact update's solve before the row-wise one (the
    // generic fill and elimination with partial pivoting, `contact_solve`):
    // the same solution to the bit, or the same refusal, for two bearings
    // loaded, one or none (zero tangents: the skipped row operations), ties
    // for the pivot, entries of both signs and spans of magnitude, and a
    // tangent that is not finite.
    #[test]
    fn the_row_wise_contact_solve_is_the_elimination_to_the_bit() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let bits = |x: Option<[f64; 4]>| x.map(|v| v.map(f64::to_bits));
        for case in 0..4000 {
            let scale = 10f64.powi(case % 7 - 3);
            let mut tangents = [[[0.0; 2]; 2]; 2];
            for (b, t) in tangents.iter_mut().enumerate() {
                let loaded = match case % 4 {
                    0 => true,
                    1 => b == 0,
                    2 => b == 1,
                    _ => case % 8 == 3,
                };
                if loaded {
                    let (d, o) = (next().abs() * 1e8 * scale, next() * 3e7 * scale);
                    *t = [[d, o], [o, d + next().abs() * 1e7]];
                }
            }
            let mut w = [0.0; 16];
            for r in 0..4 {
                for c in r..4 {
                    let v = if r == c {
                        next().abs() * 1e-7
                    } else {
                        next() * 4e-8
                    };
                    w[4 * r + c] = v;
                    w[4 * c + r] = v;
                }
            }
            if case % 13 == 0 {
                // equal pivot candidates
                w[4] = w[0];
                tangents[0][1] = tangents[0][0];
            }
            if case == 7 {
                tangents[1][0][0] = f64::NAN;
            }
            let uty = [next() * 1e-5, next() * 1e-5, -0.0, next() * 1e-6];
            assert_eq!(
                bits(contact_solve_4(&tangents, &w, &uty)),
                bits(contact_solve::<4, 16>(&tangents, &w, &uty)),
                "case {case}"
            );
        }
    }
}
