//! Nonlinear transient response (MODEL.md sections 1-4, 6): Wilson-theta
//! (theta = 1.4) or Newmark average acceleration, Newton iterations on the
//! implicit equations at each step, with the ball bearings' Hertz contact
//! and clearance, gravity, the unbalance with its run-up terms, and the
//! dampers' electromagnet states switching with their speed windows.

use super::unbalance::UnbalanceCase;
use super::{rad_s_to_rpm, FittedDamper};
use crate::checkpoint::Checkpoints;
use crate::error::AnalysisError;
use crate::model::{BallBearing, BearingTreatment, Model, Point};
use faer::linalg::solvers::Solve;
use faer::Mat;
use serde::{Deserialize, Serialize};

/// Shaft speed against time.
#[derive(Debug, Clone, PartialEq)]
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
    /// Speed (rad/s) and acceleration (rad/s^2) at `t`.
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
            SpeedProfile::Table(v) => {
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
        }
    }

    /// Shaft angle (rad) at `t`: the integral of the speed.
    pub fn angle(&self, t: f64) -> f64 {
        match self {
            SpeedProfile::Constant(w) => w * t,
            SpeedProfile::Ramp { from, to, duration } => {
                let tr = t.min(*duration);
                from * tr + 0.5 * (to - from) / duration * tr * tr + to * (t - tr)
            }
            SpeedProfile::Table(v) => {
                let mut phi = 0.0;
                let mut prev = (0.0f64.min(v[0].0), v[0].1);
                for &(ti, wi) in v.iter() {
                    let t1 = ti.min(t);
                    if t1 > prev.0 {
                        let (wa, _) = self.speed(prev.0);
                        let (wb, _) = self.speed(t1);
                        phi += 0.5 * (wa + wb) * (t1 - prev.0);
                    }
                    if ti >= t {
                        return phi;
                    }
                    prev = (ti, wi);
                }
                phi + v[v.len() - 1].1 * (t - prev.0).max(0.0)
            }
        }
    }
}

/// The integration scheme.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Scheme {
    /// Wilson-theta with this theta (1.4 by default; >= 1.37 is unconditionally stable).
    WilsonTheta(f64),
    /// Newmark, average acceleration (gamma 1/2, beta 1/4).
    NewmarkAverage,
}

/// Settings with their defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// A displacement beyond this (m) is a diverging run; 0.01.
    pub divergence_m: f64,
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
            divergence_m: 0.01,
        }
    }
}

/// The start of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct InitialState {
    /// Displacements (m, rad).
    pub q: Vec<f64>,
    /// Velocities.
    pub v: Vec<f64>,
    /// Electromagnet forces, two per damper (N).
    pub f: Vec<f64>,
}

/// Channels recorded at every step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct History {
    /// Time (s).
    pub t: Vec<f64>,
    /// Shaft speed (rad/s).
    pub speed_rad_s: Vec<f64>,
    /// Channel names, e.g. "LPT_x_m".
    pub names: Vec<String>,
    /// `values[channel][step]`.
    pub values: Vec<Vec<f64>>,
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct TransientResult {
    /// Recorded channels.
    pub history: History,
    /// State at the end.
    pub last: InitialState,
    /// Newton iterations over all steps.
    pub newton_iterations: usize,
    /// Steps taken.
    pub steps: usize,
    /// Jacobian factorisations over all steps.
    pub factorisations: usize,
}

/// The time-domain model: matrices without the ball bearings, the bearings'
/// contact laws, the dampers, and the loads.
struct Dynamics<'a> {
    model: &'a Model,
    m: Mat<f64>,
    c: Mat<f64>,
    g: Mat<f64>,
    k: Mat<f64>,
    gravity: Vec<f64>,
    balls: Vec<(usize, Option<usize>, BallBearing)>,
    case: &'a UnbalanceCase,
}

impl Dynamics<'_> {
    /// Add the contact forces at `q` to `out` (shaft and support) and put
    /// each bearing's 2x2 tangent in `tangents`.
    fn bearings_and_tangents(
        &self,
        q: &[f64],
        phi: f64,
        out: &mut [f64],
        tangents: &mut [[[f64; 2]; 2]],
    ) {
        for (k, &(node, support, bb)) in self.balls.iter().enumerate() {
            let a = 4 * node;
            let b = support.map(|j| self.model.x_dof(Point::Support(j)));
            let (dx, dy) = (
                q[a] - b.map_or(0.0, |i| q[i]),
                q[a + 1] - b.map_or(0.0, |i| q[i + 1]),
            );
            let cage =
                phi * bb.inner_race_radius_m / (bb.outer_race_radius_m + bb.inner_race_radius_m);
            let (f, kt) = bb.force_and_stiffness(dx, dy, cage);
            out[a] += f[0];
            out[a + 1] += f[1];
            if let Some(b) = b {
                out[b] -= f[0];
                out[b + 1] -= f[1];
            }
            tangents[k] = kt;
        }
    }

    fn unbalance(&self, profile: &SpeedProfile, t: f64, out: &mut [f64]) {
        let (w, a) = profile.speed(t);
        let phi = profile.angle(t);
        for (d, disk) in self.model.disks.iter().enumerate() {
            let me = disk.mass_kg * disk.eccentricity_m;
            let ph = phi + self.case.phases_rad.get(d).copied().unwrap_or(0.0);
            let (s, c) = ph.sin_cos();
            out[4 * disk.node] += me * (w * w * c + a * s);
            out[4 * disk.node + 1] += me * (w * w * s - a * c);
        }
    }

    /// Contact forces on the shaft (added to `out` on shaft and support), one
    /// per bearing, at shaft angle `phi`.
    fn bearings(&self, q: &[f64], phi: f64, out: &mut [f64]) -> Vec<[f64; 2]> {
        let mut tangents = vec![[[0.0; 2]; 2]; self.balls.len()];
        let mut own = vec![0.0; out.len()];
        self.bearings_and_tangents(q, phi, &mut own, &mut tangents);
        for (o, v) in out.iter_mut().zip(&own) {
            *o += v;
        }
        self.balls
            .iter()
            .map(|&(node, _, _)| [own[4 * node], own[4 * node + 1]])
            .collect()
    }
}

fn matvec(a: &Mat<f64>, x: &[f64], out: &mut [f64], scale: f64) {
    let n = x.len();
    for j in 0..n {
        let xj = x[j] * scale;
        if xj != 0.0 {
            let col = a.col(j);
            for i in 0..n {
                out[i] += col[i] * xj;
            }
        }
    }
}

/// Integrate the response from `start` (or rest at the static equilibrium `q0`).
pub fn simulate(
    model: &Model,
    dampers: &[FittedDamper],
    case: &UnbalanceCase,
    profile: &SpeedProfile,
    start: &InitialState,
    settings: &TransientSettings,
) -> Result<TransientResult, AnalysisError> {
    simulate_kept(
        model,
        dampers,
        case,
        profile,
        start,
        settings,
        &Checkpoints::none(),
        "",
    )
}

/// Largest Hertz contact deformation, as a fraction of the ball diameter,
/// that the contact law is trusted for: beyond it the races would yield.
pub const MAX_CONTACT_STRAIN: f64 = 0.01;

/// The physical limits of a state: each damper's support inside its air
/// gap, each ball bearing's deformation inside the Hertz law's range.
/// `Err((what happened, what to change))` otherwise.
fn limits_hold(
    model: &Model,
    dampers: &[FittedDamper],
    sdofs: &[usize],
    balls: &[(usize, Option<usize>, BallBearing)],
    q: &[f64],
) -> Result<(), (String, String)> {
    for (d, &x) in dampers.iter().zip(sdofs) {
        let r = q[x].hypot(q[x + 1]);
        if r >= d.design.gap_m {
            return Err((
                format!(
                    "the support of damper \"{}\" reached its air gap: orbit radius {:.4} mm, gap {:.4} mm",
                    d.site.name,
                    r * 1e3,
                    d.design.gap_m * 1e3
                ),
                "the armature would strike the magnet: a larger gap, more damping or less unbalance".into(),
            ));
        }
    }
    for &(node, support, b) in balls {
        let (mut ex, mut ey) = (q[4 * node], q[4 * node + 1]);
        if let Some(j) = support {
            let x = model.x_dof(Point::Support(j));
            ex -= q[x];
            ey -= q[x + 1];
        }
        let deformation = ex.hypot(ey) - b.clearance_m;
        let ball_d = b.outer_race_radius_m - b.inner_race_radius_m;
        if deformation > MAX_CONTACT_STRAIN * ball_d {
            let name = model
                .bearings
                .iter()
                .find(|s| s.node == node)
                .map_or("?", |s| s.name.as_str());
            return Err((
                format!(
                    "ball bearing \"{name}\" is deformed by {:.1} um, beyond {} % of the ball diameter: outside the Hertz law, the races would yield",
                    deformation * 1e6,
                    MAX_CONTACT_STRAIN * 100.0
                ),
                "the bearing is overloaded: less unbalance, a stiffer or larger bearing, or more damping".into(),
            ));
        }
    }
    Ok(())
}

/// Steps between kept snapshots of a run.
pub const SNAPSHOT_STEPS: usize = 5000;
/// Steps between looks at whether the user asked to stop.
const CANCEL_CHECK_STEPS: usize = 250;

/// The integrator's state after `step` steps; the history recorded up to
/// then is in `segments` binary files beside it.
#[derive(Debug, Serialize, Deserialize)]
struct Snapshot {
    step: usize,
    segments: usize,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    f: Vec<f64>,
    newton_iterations: usize,
    factorisations: usize,
}

/// Keep the history recorded since the last snapshot, then the state.
fn keep_snapshot(
    keep: &Checkpoints,
    key: &str,
    hist: &History,
    saved: &mut usize,
    snap: &mut Snapshot,
) -> Result<(), AnalysisError> {
    if keep.dir().is_none() {
        return Ok(());
    }
    let mut rows = Vec::with_capacity((hist.t.len() - *saved) * (2 + hist.values.len()));
    for k in *saved..hist.t.len() {
        rows.push(hist.t[k]);
        rows.push(hist.speed_rad_s[k]);
        rows.extend(hist.values.iter().map(|c| c[k]));
    }
    keep.save_f64s(&format!("{key}-seg{}", snap.segments), &rows)?;
    snap.segments += 1;
    *saved = hist.t.len();
    keep.save(key, &*snap)
}

/// A kept snapshot and its history, if whole and of this run's shape.
fn resume_snapshot(
    keep: &Checkpoints,
    key: &str,
    hist: &mut History,
    n: usize,
) -> Option<Snapshot> {
    let snap: Snapshot = keep.load(key)?;
    if snap.q.len() != n {
        return None;
    }
    let width = 2 + hist.values.len();
    hist.t.clear();
    hist.speed_rad_s.clear();
    hist.values.iter_mut().for_each(Vec::clear);
    for s in 0..snap.segments {
        let rows = keep.load_f64s(&format!("{key}-seg{s}"))?;
        if !rows.len().is_multiple_of(width) {
            return None;
        }
        for r in rows.chunks_exact(width) {
            hist.t.push(r[0]);
            hist.speed_rad_s.push(r[1]);
            for (c, v) in hist.values.iter_mut().zip(&r[2..]) {
                c.push(*v);
            }
        }
    }
    (hist.t.len() == snap.step + 1).then_some(snap)
}

/// [`simulate`], keeping a snapshot every [`SNAPSHOT_STEPS`] steps and at
/// the end under `key` in `keep`, and continuing from a kept one: the
/// resumed run takes the same steps from the same state, so its result is
/// bit-identical. Stops with `Interrupted` (after a last snapshot) when
/// `keep` is cancelled.
#[allow(clippy::too_many_arguments)] // simulate's inputs, and where to keep it
pub fn simulate_kept(
    model: &Model,
    dampers: &[FittedDamper],
    case: &UnbalanceCase,
    profile: &SpeedProfile,
    start: &InitialState,
    settings: &TransientSettings,
    keep: &Checkpoints,
    key: &str,
) -> Result<TransientResult, AnalysisError> {
    let frozen;
    let model = match profile {
        // at constant speed the tabulated coefficients are those of that speed
        SpeedProfile::Constant(w) if model.speed_dependent() => {
            frozen = model.at_speed(*w);
            &frozen
        }
        _ => model,
    };
    let n = model.dofs();
    let treatment = if settings.linear_bearings {
        BearingTreatment::Linear
    } else {
        BearingTreatment::Omitted
    };
    let mut lin = model.clone();
    if !settings.linear_bearings {
        // bearings without a contact law stay linear springs
        lin.bearings.retain(|b| b.ball.is_none());
        lin.links.extend(
            model
                .bearings
                .iter()
                .filter(|b| b.ball.is_none())
                .map(|b| model.bearing_link(b)),
        );
        lin.bearings.clear();
    }
    let mats = lin.assemble(treatment);
    let mut k = mats.K.clone();
    let sdofs: Vec<usize> = dampers
        .iter()
        .map(|d| model.x_dof(Point::Support(d.site.support)))
        .collect();
    for (d, &x) in dampers.iter().zip(&sdofs) {
        k[(x, x)] += d.design.k_m_n_per_m;
        k[(x + 1, x + 1)] += d.design.k_m_n_per_m;
    }
    let balls = if settings.linear_bearings {
        Vec::new()
    } else {
        model
            .bearings
            .iter()
            .filter_map(|b| b.ball.map(|bb| (b.node, b.support, bb)))
            .collect()
    };
    let dyn_ = Dynamics {
        model,
        m: mats.M.clone(),
        c: mats.C.clone(),
        g: mats.G.clone(),
        k,
        gravity: model.gravity_load(settings.gravity_m_per_s2),
        balls,
        case,
    };
    let dt = settings.dt_s;
    let steps = (settings.duration_s / dt).round() as usize;
    let (tau, theta) = match settings.scheme {
        Scheme::WilsonTheta(th) => (th * dt, th),
        Scheme::NewmarkAverage => (dt, 1.0),
    };
    let (c0, c1, c2) = match settings.scheme {
        Scheme::WilsonTheta(_) => (6.0 / (tau * tau), 6.0 / tau, 3.0 / tau),
        Scheme::NewmarkAverage => (4.0 / (dt * dt), 4.0 / dt, 2.0 / dt),
    };
    let em = |t: f64| -> Vec<(f64, f64, f64)> {
        // (k_EM, w_RL, k_m) per damper at time t
        let (w, _) = profile.speed(t);
        dampers
            .iter()
            .map(|d| {
                let z = d.site.impedance_at_speed(&d.design, w);
                (z.k_em_n_per_m, z.w_rl_rad_s, z.k_m_n_per_m)
            })
            .collect()
    };
    let forces_at = |t: f64, q: &[f64], v: &[f64], f: &[f64], out: &mut Vec<f64>| {
        // everything but M a: F_ext + contact - (C + W G) v - K q - damper forces
        out.iter_mut().zip(&dyn_.gravity).for_each(|(o, g)| *o = *g);
        dyn_.unbalance(profile, t, out);
        let (w, _) = profile.speed(t);
        dyn_.bearings(q, profile.angle(t), out);
        matvec(&dyn_.c, v, out, -1.0);
        matvec(&dyn_.g, v, out, -w);
        matvec(&dyn_.k, q, out, -1.0);
        for (i, j, dk, dc) in model.speed_delta(w) {
            out[i] -= dk * q[j] + dc * v[j];
        }
        for (d, &x) in sdofs.iter().enumerate() {
            out[x] -= f[2 * d];
            out[x + 1] -= f[2 * d + 1];
        }
    };
    let mlu = dyn_.m.partial_piv_lu();
    let (mut q, mut v, mut f) = (start.q.clone(), start.v.clone(), start.f.clone());
    let mut rhs = vec![0.0; n];
    forces_at(0.0, &q, &v, &f, &mut rhs);
    let mut a: Vec<f64> = {
        let r = Mat::<f64>::from_fn(n, 1, |i, _| rhs[i]);
        let s = mlu.solve(&r);
        (0..n).map(|i| s[(i, 0)]).collect()
    };
    // channels: disks, bearing nodes and supports (x, y), contact forces, damper forces
    let mut names = Vec::new();
    let mut dofs = Vec::new();
    for d in &model.disks {
        names.extend([
            format!("disk_{}_x_m", d.name),
            format!("disk_{}_y_m", d.name),
        ]);
        dofs.extend([4 * d.node, 4 * d.node + 1]);
    }
    for b in &model.bearings {
        names.extend([
            format!("bearing_{}_x_m", b.name),
            format!("bearing_{}_y_m", b.name),
        ]);
        dofs.extend([4 * b.node, 4 * b.node + 1]);
    }
    for s in 0..model.supports.len() {
        let x = model.x_dof(Point::Support(s));
        names.extend([
            format!("support_{}_x_m", model.supports[s].name),
            format!("support_{}_y_m", model.supports[s].name),
        ]);
        dofs.extend([x, x + 1]);
    }
    let nd = dofs.len();
    for &(node, _, _) in &dyn_.balls {
        let b = model
            .bearings
            .iter()
            .find(|b| b.node == node)
            .expect("ball bearing site");
        names.extend([
            format!("contact_{}_fx_n", b.name),
            format!("contact_{}_fy_n", b.name),
        ]);
    }
    for d in dampers {
        names.extend([
            format!("damper_{}_fx_n", d.site.name),
            format!("damper_{}_fy_n", d.site.name),
        ]);
    }
    let mut hist = History {
        t: Vec::with_capacity(steps + 1),
        speed_rad_s: Vec::with_capacity(steps + 1),
        values: vec![Vec::with_capacity(steps + 1); names.len()],
        names,
    };
    let record = |hist: &mut History, t: f64, q: &[f64], f: &[f64]| {
        hist.t.push(t);
        hist.speed_rad_s.push(profile.speed(t).0);
        for (c, &i) in dofs.iter().enumerate() {
            hist.values[c].push(q[i]);
        }
        let mut scratch = vec![0.0; n];
        let contact = dyn_.bearings(q, profile.angle(t), &mut scratch);
        let mut c = nd;
        for fc in contact {
            hist.values[c].push(fc[0]);
            hist.values[c + 1].push(fc[1]);
            c += 2;
        }
        let par = em(t);
        for (d, &x) in sdofs.iter().enumerate() {
            // total damper force on the support: -(k_m u + f)
            hist.values[c].push(-(par[d].2 * q[x] + f[2 * d]));
            hist.values[c + 1].push(-(par[d].2 * q[x + 1] + f[2 * d + 1]));
            c += 2;
        }
    };
    record(&mut hist, 0.0, &q, &f);
    let mut newton_total = 0;
    let mut factorisations = 0usize;
    let mut first = 0;
    if let Some(s) = resume_snapshot(keep, key, &mut hist, n) {
        (q, v, a, f) = (s.q, s.v, s.a, s.f);
        (first, newton_total, factorisations) = (s.step, s.newton_iterations, s.factorisations);
    }
    let mut saved = 0;
    let mut snap = Snapshot {
        step: first,
        segments: 0,
        q: Vec::new(),
        v: Vec::new(),
        a: Vec::new(),
        f: Vec::new(),
        newton_iterations: 0,
        factorisations: 0,
    };
    if first > 0 {
        // the kept segments stay; new ones follow them
        saved = hist.t.len();
        snap.segments = keep.load::<Snapshot>(key).map_or(0, |s| s.segments);
    }
    let mut take_snapshot = |step: usize,
                             hist: &History,
                             q: &[f64],
                             v: &[f64],
                             a: &[f64],
                             f: &[f64],
                             newton: usize,
                             facts: usize|
     -> Result<(), AnalysisError> {
        snap.step = step;
        snap.q = q.to_vec();
        snap.v = v.to_vec();
        snap.a = a.to_vec();
        snap.f = f.to_vec();
        snap.newton_iterations = newton;
        snap.factorisations = facts;
        keep_snapshot(keep, key, hist, &mut saved, &mut snap)
    };
    let mut a_lin: Option<Mat<f64>> = None;
    let mut d_mat = Mat::<f64>::zeros(n, n);
    #[allow(clippy::type_complexity)]
    let mut lin: Option<(
        faer::linalg::solvers::PartialPivLu<f64>,
        Mat<f64>,
        Vec<f64>,
        Vec<f64>,
        Mat<f64>,
    )> = None;
    let mut ybuf = Mat::<f64>::zeros(n, 1);
    let mut cbuf = Mat::<f64>::zeros(n, 1);
    // DOFs where the contact and damper forces act
    let mut sparse: Vec<usize> = dyn_
        .balls
        .iter()
        .flat_map(|&(node, support, _)| {
            let mut v = vec![4 * node, 4 * node + 1];
            if let Some(j) = support {
                let x = model.x_dof(Point::Support(j));
                v.extend([x, x + 1]);
            }
            v
        })
        .chain(sdofs.iter().flat_map(|&x| [x, x + 1]))
        .collect();
    sparse.sort_unstable();
    sparse.dedup();
    let mut tangents = vec![[[0.0; 2]; 2]; dyn_.balls.len()];
    let mut dq = vec![0.0; n];
    let u_pairs: Vec<(usize, Option<usize>)> = (0..2 * dyn_.balls.len())
        .map(|k| {
            let (node, support, _) = dyn_.balls[k / 2];
            (
                4 * node + k % 2,
                support.map(|j| model.x_dof(Point::Support(j)) + k % 2),
            )
        })
        .collect();
    // U: one column per bearing axis, +1 on the shaft, -1 on the support
    let u_mat = Mat::<f64>::from_fn(n, 2 * dyn_.balls.len(), |i, k| {
        let (node, support, _) = dyn_.balls[k / 2];
        let a = 4 * node + k % 2;
        let b = support.map(|j| model.x_dof(Point::Support(j)) + k % 2);
        if i == a {
            1.0
        } else if Some(i) == b {
            -1.0
        } else {
            0.0
        }
    });
    // the speed enters the Jacobian through the gyroscopic term
    let run_up = !matches!(profile, SpeedProfile::Constant(_));
    let mut qt = vec![0.0; n];
    let mut res = vec![0.0; n];
    let at_limit = |t: f64, q: &[f64]| {
        limits_hold(model, dampers, &sdofs, &dyn_.balls, q).map_err(|(detail, hint)| {
            AnalysisError::TransientFailed {
                time_s: t,
                speed_rpm: rad_s_to_rpm(profile.speed(t).0),
                detail,
                hint,
            }
        })
    };
    at_limit(first as f64 * dt, &q)?;
    for step in first..steps {
        if step % CANCEL_CHECK_STEPS == 0 && keep.cancelled() {
            take_snapshot(step, &hist, &q, &v, &a, &f, newton_total, factorisations)?;
            keep.check()?;
        }
        let t = step as f64 * dt;
        let tt = t + tau;
        let (w_t, _) = profile.speed(tt);
        let par = em(tt);
        // predictor: constant acceleration
        for i in 0..n {
            qt[i] = q[i] + tau * v[i] + 0.5 * tau * tau * a[i];
        }
        let alpha: Vec<f64> = par.iter().map(|p| 0.5 * tau * p.1).collect();
        let f_theta = |qt: &[f64]| -> Vec<f64> {
            let mut out = vec![0.0; f.len()];
            for (d, &x) in sdofs.iter().enumerate() {
                for ax in 0..2 {
                    let (u0, u1) = (q[x + ax], qt[x + ax]);
                    out[2 * d + ax] = (f[2 * d + ax] * (1.0 - alpha[d])
                        + alpha[d] * par[d].0 * (u0 + u1))
                        / (1.0 + alpha[d]);
                }
            }
            out
        };
        let mut converged = false;
        let mut iters = 0;
        let scale = qt.iter().fold(1e-9f64, |m, x| m.max(x.abs()));
        // R(qt) = b - A qt + F_contact(qt) - f_theta(qt), with b everything
        // that does not depend on qt: one matrix-vector product per iteration
        let (pa, pv): (Vec<f64>, Vec<f64>) = match settings.scheme {
            Scheme::WilsonTheta(_) => (
                (0..n)
                    .map(|i| -c0 * q[i] - c1 * v[i] - 2.0 * a[i])
                    .collect(),
                (0..n)
                    .map(|i| -c2 * q[i] - 2.0 * v[i] - 0.5 * tau * a[i])
                    .collect(),
            ),
            Scheme::NewmarkAverage => (
                (0..n).map(|i| -c0 * q[i] - c1 * v[i] - a[i]).collect(),
                (0..n).map(|i| -c2 * q[i] - v[i]).collect(),
            ),
        };
        if a_lin.is_none() || run_up {
            let mut al = Mat::<f64>::from_fn(n, n, |r, c| {
                c0 * dyn_.m[(r, c)] + c2 * (dyn_.c[(r, c)] + w_t * dyn_.g[(r, c)]) + dyn_.k[(r, c)]
            });
            d_mat = Mat::<f64>::from_fn(n, n, |r, c| dyn_.c[(r, c)] + w_t * dyn_.g[(r, c)]);
            // bearings and seals whose coefficients follow the speed
            for (i, j, dk, dc) in model.speed_delta(w_t) {
                al[(i, j)] += c2 * dc + dk;
                d_mat[(i, j)] += dc;
            }
            a_lin = Some(al);
        }
        let mut b = dyn_.gravity.clone();
        dyn_.unbalance(profile, tt, &mut b);
        matvec(&dyn_.m, &pa, &mut b, -1.0);
        matvec(&d_mat, &pv, &mut b, -1.0);
        let a_mat = a_lin.as_ref().expect("set above");
        let phi_t = profile.angle(tt);
        // exact Newton by the push-through identity: the linear part
        // J_lin = A + K_d is factorised once per speed, the contact tangents
        // enter as a rank-2 update per bearing, J = J_lin + U S U^T. With
        // R(qt) = b - J_lin qt + F_c(qt) - d0 (d0: the damper force's part
        // that does not move with qt), J_lin^-1 R = c - qt + J_lin^-1 (F_c - d0),
        // c = J_lin^-1 b once per step, the last term on the few contact and
        // support DOFs only.
        let kd: Vec<f64> = sdofs
            .iter()
            .enumerate()
            .map(|(d, _)| alpha[d] * par[d].0 / (1.0 + alpha[d]))
            .collect();
        if lin.as_ref().is_none_or(|l| l.3 != kd) || run_up {
            let mut j = a_mat.clone();
            for (d, &x) in sdofs.iter().enumerate() {
                j[(x, x)] += kd[d];
                j[(x + 1, x + 1)] += kd[d];
            }
            let lu = j.partial_piv_lu();
            factorisations += 1;
            let z = lu.solve(&u_mat);
            let nb = u_mat.ncols();
            let w: Vec<f64> = (0..nb * nb)
                .map(|k| (0..n).map(|i| u_mat[(i, k / nb)] * z[(i, k % nb)]).sum())
                .collect();
            let e = Mat::<f64>::from_fn(
                n,
                sparse.len(),
                |i, k| if i == sparse[k] { 1.0 } else { 0.0 },
            );
            let cols = lu.solve(&e);
            lin = Some((lu, z, w, kd, cols));
        }
        let (lu, z, w, _, cols) = lin.as_ref().expect("factorised above");
        for i in 0..n {
            cbuf[(i, 0)] = b[i];
        }
        lu.solve_in_place(cbuf.as_mut());
        while iters < settings.max_newton {
            iters += 1;
            // F_c - d0 on the sparse DOFs
            for &i in &sparse {
                res[i] = 0.0;
            }
            dyn_.bearings_and_tangents(&qt, phi_t, &mut res, &mut tangents);
            for (d, &x) in sdofs.iter().enumerate() {
                for ax in 0..2 {
                    let i = 2 * d + ax;
                    res[x + ax] -= (f[i] * (1.0 - alpha[d]) + alpha[d] * par[d].0 * q[x + ax])
                        / (1.0 + alpha[d]);
                }
            }
            for i in 0..n {
                ybuf[(i, 0)] = cbuf[(i, 0)] - qt[i];
            }
            for (k, &sd) in sparse.iter().enumerate() {
                let v = res[sd];
                if v != 0.0 {
                    let col = cols.col(k);
                    for i in 0..n {
                        ybuf[(i, 0)] += col[i] * v;
                    }
                }
            }
            let y = &ybuf;
            let nb = u_mat.ncols();
            for i in 0..n {
                dq[i] = y[(i, 0)];
            }
            if nb > 0 {
                // S: the 2x2 tangent of each bearing on its (x, y) relative motion
                let mut sm = vec![0.0; nb * nb];
                for (b, kt) in tangents.iter().enumerate() {
                    for r in 0..2 {
                        for c in 0..2 {
                            sm[(2 * b + r) * nb + 2 * b + c] = kt[r][c];
                        }
                    }
                }
                // (I + S W) c = S U^T y; dq = y - Z c
                // U is +1 on the shaft DOF and -1 on the support DOF of each column
                let uty: Vec<f64> = u_pairs
                    .iter()
                    .map(|&(a, b)| y[(a, 0)] - b.map_or(0.0, |b| y[(b, 0)]))
                    .collect();
                let mut m4 = vec![0.0; nb * nb];
                let mut rhs4 = vec![0.0; nb];
                for r in 0..nb {
                    for c in 0..nb {
                        m4[r * nb + c] = if r == c { 1.0 } else { 0.0 }
                            + (0..nb).map(|k| sm[r * nb + k] * w[k * nb + c]).sum::<f64>();
                    }
                    rhs4[r] = (0..nb).map(|k| sm[r * nb + k] * uty[k]).sum();
                }
                let mm = nalgebra::DMatrix::from_row_slice(nb, nb, &m4);
                let cc = mm
                    .lu()
                    .solve(&nalgebra::DVector::from_vec(rhs4))
                    .unwrap_or_else(|| nalgebra::DVector::zeros(nb));
                for i in 0..n {
                    dq[i] -= (0..nb).map(|k| z[(i, k)] * cc[k]).sum::<f64>();
                }
            }
            let mut norm = 0.0f64;
            for i in 0..n {
                qt[i] += dq[i];
                norm = norm.max(dq[i].abs());
            }
            if !norm.is_finite() {
                break;
            }
            if norm <= settings.tolerance * scale {
                converged = true;
                break;
            }
        }
        newton_total += iters;
        if !converged {
            return Err(AnalysisError::TransientFailed {
                time_s: tt,
                speed_rpm: rad_s_to_rpm(w_t),
                detail: format!("Newton did not converge in {} iterations", settings.max_newton),
                hint: "halve the time step (--dt-s), or check the bearing clearance and contact stiffness".into(),
            });
        }
        // the state at t + dt from the state at t + tau
        let acc_t: Vec<f64> = match settings.scheme {
            Scheme::WilsonTheta(_) => (0..n)
                .map(|i| c0 * (qt[i] - q[i]) - c1 * v[i] - 2.0 * a[i])
                .collect(),
            Scheme::NewmarkAverage => (0..n)
                .map(|i| c0 * (qt[i] - q[i]) - c1 * v[i] - a[i])
                .collect(),
        };
        let ft = f_theta(&qt);
        for i in 0..n {
            let a1 = a[i] + (acc_t[i] - a[i]) / theta;
            let v1 = v[i] + 0.5 * dt * (a[i] + a1);
            let q1 = q[i] + dt * v[i] + dt * dt / 6.0 * (a1 + 2.0 * a[i]);
            let q1 = if matches!(settings.scheme, Scheme::NewmarkAverage) {
                qt[i]
            } else {
                q1
            };
            a[i] = a1;
            v[i] = v1;
            q[i] = q1;
        }
        for i in 0..f.len() {
            f[i] += (ft[i] - f[i]) / theta;
        }
        let worst = q.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if !worst.is_finite() || worst > settings.divergence_m {
            return Err(AnalysisError::TransientFailed {
                time_s: t + dt,
                speed_rpm: rad_s_to_rpm(profile.speed(t + dt).0),
                detail: format!("a displacement reached {:.3e} m", worst),
                hint: "the response diverges: the design is unstable or the bearing clearance is exceeded; add damping or shorten the run".into(),
            });
        }
        at_limit(t + dt, &q)?;
        record(&mut hist, t + dt, &q, &f);
        if (step + 1) % SNAPSHOT_STEPS == 0 || step + 1 == steps {
            take_snapshot(
                step + 1,
                &hist,
                &q,
                &v,
                &a,
                &f,
                newton_total,
                factorisations,
            )?;
        }
    }
    Ok(TransientResult {
        history: hist,
        last: InitialState { q, v, f },
        newton_iterations: newton_total,
        steps,
        factorisations,
    })
}
