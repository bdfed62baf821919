//! The static equilibrium of the rotor under gravity on its bearings, and
//! the linearisation of the ball bearings there: the stiffness the linear
//! analyses use. Newton's method on the nonlinear contact law (ball 1 at
//! the bottom), in the vertical plane.

use crate::error::AnalysisError;
use crate::model::{
    dof, Axis, BallBearing, BearingEntry, BearingSite, BearingTreatment, Dof, Model,
};
use faer::linalg::solvers::Solve;
use faer::Mat;
use serde::Serialize;

/// The static equilibrium under gravity and the bearings' linearisation there.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StaticEquilibrium {
    /// Displacement of every DOF (m, rad).
    pub q: Vec<f64>,
    /// Per bearing: vertical load carried (N, positive upward on the shaft).
    pub bearing_load_n: Vec<f64>,
    /// Per bearing: vertical tangent stiffness (N/m).
    pub vertical_stiffness_n_per_m: Vec<f64>,
    /// Per bearing: horizontal tangent stiffness (N/m).
    pub horizontal_stiffness_n_per_m: Vec<f64>,
    /// Per bearing: balls in contact.
    pub balls_in_contact: Vec<usize>,
    /// Newton iterations used.
    pub iterations: usize,
}

/// Where a bearing's linear stiffness comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum StiffnessSource {
    /// Given in the problem file.
    #[serde(rename = "given")]
    Given,
    /// The vertical Hertz tangent at the static equilibrium.
    #[serde(rename = "hertz_static_equilibrium")]
    HertzStatic,
    /// A coefficient table at one speed.
    #[serde(rename = "coefficients")]
    Table,
    /// A coefficient table over speed (its first speed reported).
    #[serde(rename = "coefficients_over_speed")]
    TableOverSpeed,
}

impl std::fmt::Display for StiffnessSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            StiffnessSource::Given => "given",
            StiffnessSource::HertzStatic => "hertz_static_equilibrium",
            StiffnessSource::Table => "coefficients",
            StiffnessSource::TableOverSpeed => "coefficients_over_speed",
        })
    }
}

/// How a bearing's linear stiffness was obtained.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BearingStiffness {
    /// Bearing name.
    pub name: String,
    /// Where it comes from.
    pub method: StiffnessSource,
    /// Vertical tangent stiffness (N/m).
    pub vertical_n_per_m: f64,
    /// Horizontal tangent stiffness (N/m).
    pub horizontal_n_per_m: f64,
    /// The isotropic value the linear analyses use (N/m).
    pub used_n_per_m: f64,
    /// Static load carried (N).
    pub static_load_n: f64,
    /// Balls in contact at equilibrium.
    pub balls_in_contact: usize,
}

/// A model with its ball bearings linearised.
#[derive(Debug, Clone)]
pub struct Linearised {
    /// The model, each ball bearing's linear stiffness set.
    pub model: Model,
    /// Per bearing of the problem, in problem order.
    pub stiffness: Vec<BearingStiffness>,
    /// The static equilibrium under gravity, if it was needed.
    pub equilibrium: Option<StaticEquilibrium>,
}

/// Linearise the ball bearings of `model` whose stiffness is not given at
/// the static equilibrium under `gravity_m_per_s2`, and report every
/// bearing's stiffness (`bearings`: the problem's bearings as the model holds them).
pub fn linearise_bearings(
    mut model: Model,
    bearings: &[BearingEntry],
    gravity_m_per_s2: f64,
) -> Result<Linearised, AnalysisError> {
    let needs_static = bearings
        .iter()
        .any(|b| matches!(b, BearingEntry::Site { given: false, .. }));
    let equilibrium = if needs_static {
        Some(static_equilibrium(&model, gravity_m_per_s2)?)
    } else {
        None
    };
    let mut stiffness = Vec::new();
    for b in bearings {
        let entry = match b {
            BearingEntry::Table {
                name,
                stiffness: k,
                over_speed,
            } => BearingStiffness {
                name: name.clone(),
                method: if *over_speed {
                    StiffnessSource::TableOverSpeed
                } else {
                    StiffnessSource::Table
                },
                vertical_n_per_m: k[1][1],
                horizontal_n_per_m: k[0][0],
                used_n_per_m: k[0][0],
                static_load_n: 0.0,
                balls_in_contact: 0,
            },
            &BearingEntry::Site { index: i, given } => {
                let site: &mut BearingSite = &mut model.bearings[i];
                match (given, &equilibrium) {
                    (true, _) => BearingStiffness {
                        name: site.name.clone(),
                        method: StiffnessSource::Given,
                        vertical_n_per_m: site.linear_stiffness_n_per_m,
                        horizontal_n_per_m: site.linear_stiffness_n_per_m,
                        used_n_per_m: site.linear_stiffness_n_per_m,
                        static_load_n: equilibrium.as_ref().map_or(0.0, |s| s.bearing_load_n[i]),
                        balls_in_contact: 0,
                    },
                    (false, Some(s)) => {
                        let kv = s.vertical_stiffness_n_per_m[i];
                        if !(kv > 0.0) {
                            return Err(AnalysisError::UnloadedBearing {
                                bearing: site.name.clone(),
                                iterations: s.iterations,
                            });
                        }
                        site.linear_stiffness_n_per_m = kv;
                        BearingStiffness {
                            name: site.name.clone(),
                            method: StiffnessSource::HertzStatic,
                            vertical_n_per_m: kv,
                            horizontal_n_per_m: s.horizontal_stiffness_n_per_m[i],
                            used_n_per_m: kv,
                            static_load_n: s.bearing_load_n[i],
                            balls_in_contact: s.balls_in_contact[i],
                        }
                    }
                    (false, None) => {
                        unreachable!("a bearing to linearise triggers the static solve")
                    }
                }
            }
        };
        stiffness.push(entry);
    }
    Ok(Linearised {
        model,
        stiffness,
        equilibrium,
    })
}

/// The vertical DOF of a bearing's shaft node, of its support if any, and
/// their relative displacement in `q`.
fn relative_y(
    model: &Model,
    q: &[f64],
    node: usize,
    support: Option<usize>,
) -> (usize, Option<usize>, f64) {
    let ys = dof::rotor(node, Dof::Y);
    let yo = support.map(|j| model.dof_map().support(j, Axis::Y));
    let d = q[ys] - yo.map_or(0.0, |i| q[i]);
    (ys, yo, d)
}

/// The vertical-plane problem: `K q = f_gravity + f_contact(q)` on the
/// y and theta_x DOFs of the rotor and the y DOFs of the supports.
struct Vertical<'a> {
    model: &'a Model,
    /// Stiffness without the ball bearings on the vertical DOFs (`vdofs`
    /// by `vdofs`), row by row (the residual's order; the Jacobian's
    /// matrix is made from it).
    k_rows: Vec<f64>,
    /// Gravity load.
    f: Vec<f64>,
    /// The vertical-plane DOFs.
    vdofs: Vec<usize>,
    /// Position of each DOF among `vdofs` (usize::MAX if not one).
    pos: Vec<usize>,
    balls: Vec<(&'a BearingSite, BallBearing)>,
    /// Stiffness used where a ball has lost contact.
    k_floor: f64,
    cage: f64,
}

impl<'a> Vertical<'a> {
    fn new(model: &'a Model, gravity_m_per_s2: f64) -> Self {
        let n = model.dofs();
        let mut lin = model.clone();
        lin.bearings.retain(|b| b.ball.is_none());
        let k = lin.assemble_stiffness(BearingTreatment::Linear);
        let map = model.dof_map();
        let vdofs: Vec<usize> = (0..n)
            .filter(|&i| matches!(map.describe(i).1, Dof::Y | Dof::ThetaX))
            .collect();
        let mut pos = vec![usize::MAX; n];
        for (k, &i) in vdofs.iter().enumerate() {
            pos[i] = k;
        }
        // read column by column, as the dense K is stored
        let nv = vdofs.len();
        let mut k_rows = vec![0.0; nv * nv];
        for (b, &j) in vdofs.iter().enumerate() {
            let col = k.col_as_slice(j);
            for (a, &i) in vdofs.iter().enumerate() {
                k_rows[a * nv + b] = col[i];
            }
        }
        Vertical {
            model,
            k_rows,
            f: model.gravity_load(gravity_m_per_s2),
            vdofs,
            pos,
            balls: model
                .bearings
                .iter()
                .filter_map(|b| b.ball.map(|bb| (b, bb)))
                .collect(),
            k_floor: model
                .links
                .iter()
                .map(|l| l.stiffness_n_per_m[1][1].abs())
                .fold(0.0, f64::max)
                .max(1e5),
            cage: BallBearing::bottom_cage_rad(),
        }
    }

    fn residual(&self, q: &[f64]) -> Vec<f64> {
        let mut r = vec![0.0; q.len()];
        let nv = self.vdofs.len();
        for (a, &i) in self.vdofs.iter().enumerate() {
            let mut s = -self.f[i];
            for (&kij, &j) in self.k_rows[a * nv..(a + 1) * nv].iter().zip(&self.vdofs) {
                s += kij * q[j];
            }
            r[i] = s;
        }
        for (b, bb) in &self.balls {
            let (ys, yo, d) = relative_y(self.model, q, b.node, b.support);
            let (fc, _) = bb.force_and_stiffness(0.0, d, self.cage);
            r[ys] -= fc[1];
            if let Some(yo) = yo {
                r[yo] += fc[1];
            }
        }
        r
    }

    fn norm(&self, r: &[f64]) -> f64 {
        self.vdofs.iter().map(|&i| r[i] * r[i]).sum::<f64>().sqrt()
    }

    /// `K` on the vertical DOFs.
    fn jacobian_base(&self) -> Mat<f64> {
        let nv = self.vdofs.len();
        Mat::from_fn(nv, nv, |a, b| self.k_rows[a * nv + b])
    }

    /// Add a spring `k` between a bearing's shaft node and its support.
    fn add_spring(&self, j: &mut Mat<f64>, ys: usize, yo: Option<usize>, k: f64) {
        let (a, o) = (self.pos[ys], yo.map(|i| self.pos[i]));
        j[(a, a)] += k;
        if let Some(o) = o {
            j[(o, o)] += k;
            j[(a, o)] -= k;
            j[(o, a)] -= k;
        }
    }

    /// The start on the stiff side of the contact law, where Newton
    /// converges monotonically: a linear solve with a secant stiffness
    /// softer than the true one (about twice the deflection of one ball
    /// carrying its share).
    fn start(&self, gravity_m_per_s2: f64) -> Vec<f64> {
        let n = self.model.dofs();
        let share = (self.model.rotor_mass_kg() * gravity_m_per_s2).max(1e-9)
            / self.balls.len().max(1) as f64;
        let mut q = vec![0.0; n];
        let mut jac = self.jacobian_base();
        let mut rhs = Mat::<f64>::zeros(self.vdofs.len(), 1);
        for (a, &i) in self.vdofs.iter().enumerate() {
            rhs[(a, 0)] = self.f[i];
        }
        for (b, bb) in &self.balls {
            let delta = 2.0 * (share / bb.contact_stiffness_n_per_m1_5).powf(2.0 / 3.0);
            let k = share / delta;
            let (ys, yo, _) = relative_y(self.model, &q, b.node, b.support);
            self.add_spring(&mut jac, ys, yo, k);
            rhs[(self.pos[ys], 0)] -= k * bb.clearance_m;
            if let Some(o) = yo.map(|i| self.pos[i]) {
                rhs[(o, 0)] += k * bb.clearance_m;
            }
        }
        let x = jac.partial_piv_lu().solve(&rhs);
        for (a, &i) in self.vdofs.iter().enumerate() {
            if x[(a, 0)].is_finite() {
                q[i] = x[(a, 0)];
            }
        }
        q
    }

    /// The Newton step at `q` with residual `r`, or `None` if singular.
    fn newton_step(&self, q: &[f64], r: &[f64]) -> Option<Mat<f64>> {
        let mut jac = self.jacobian_base();
        for (b, bb) in &self.balls {
            let (ys, yo, d) = relative_y(self.model, q, b.node, b.support);
            let (_, kt) = bb.force_and_stiffness(0.0, d, self.cage);
            let k = if kt[1][1] > 0.0 {
                kt[1][1]
            } else {
                self.k_floor
            };
            self.add_spring(&mut jac, ys, yo, k);
        }
        let nv = self.vdofs.len();
        let mut rhs = Mat::<f64>::zeros(nv, 1);
        for (a, &i) in self.vdofs.iter().enumerate() {
            rhs[(a, 0)] = -r[i];
        }
        let step = jac.partial_piv_lu().solve(&rhs);
        (0..nv).all(|a| step[(a, 0)].is_finite()).then_some(step)
    }

    /// The bearings' loads and tangents at the equilibrium `q`.
    fn report(&self, q: Vec<f64>, iterations: usize) -> StaticEquilibrium {
        let mut out = StaticEquilibrium {
            q,
            bearing_load_n: Vec::new(),
            vertical_stiffness_n_per_m: Vec::new(),
            horizontal_stiffness_n_per_m: Vec::new(),
            balls_in_contact: Vec::new(),
            iterations,
        };
        let cage = self.cage;
        for b in &self.model.bearings {
            let (_, _, d) = relative_y(self.model, &out.q, b.node, b.support);
            match b.ball {
                Some(bb) => {
                    let (fc, kt) = bb.force_and_stiffness(0.0, d, cage);
                    let contacts = (0..bb.balls)
                        .filter(|&j| d * bb.ball_angle_rad(j, cage).sin() - bb.clearance_m > 0.0)
                        .count();
                    out.bearing_load_n.push(fc[1]);
                    out.vertical_stiffness_n_per_m.push(kt[1][1]);
                    // cos^2 of the bottom ball is round-off, not stiffness
                    out.horizontal_stiffness_n_per_m
                        .push(if kt[0][0] < 1e-12 * kt[1][1] {
                            0.0
                        } else {
                            kt[0][0]
                        });
                    out.balls_in_contact.push(contacts);
                }
                None => {
                    out.bearing_load_n.push(-b.linear_stiffness_n_per_m * d);
                    out.vertical_stiffness_n_per_m
                        .push(b.linear_stiffness_n_per_m);
                    out.horizontal_stiffness_n_per_m
                        .push(b.linear_stiffness_n_per_m);
                    out.balls_in_contact.push(0);
                }
            }
        }
        out
    }
}

/// Solve `K q = f_gravity + f_contact(q)` in the vertical plane by Newton's
/// method with backtracking. Ball bearings use their Hertz law with the cage
/// at [`BallBearing::bottom_cage_rad`]; other bearings their linear stiffness.
/// The horizontal plane carries no load and stays centred by symmetry.
pub fn static_equilibrium(
    model: &Model,
    gravity_m_per_s2: f64,
) -> Result<StaticEquilibrium, AnalysisError> {
    let v = Vertical::new(model, gravity_m_per_s2);
    let fnorm = v.f.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-30);
    let mut q = v.start(gravity_m_per_s2);
    let mut r = v.residual(&q);
    let mut iterations = 0;
    let mut previous = f64::INFINITY;
    while v.norm(&r) > 1e-10 * fnorm {
        if iterations >= 200 {
            return Err(AnalysisError::StaticNotConverged {
                iterations,
                residual_n: v.norm(&r),
                hint: "check that every bearing can carry load (clearance, contact stiffness) and the rotor is supported".into(),
            });
        }
        iterations += 1;
        let Some(step) = v.newton_step(&q, &r) else {
            return Err(AnalysisError::StaticNotConverged {
                iterations,
                residual_n: v.norm(&r),
                hint: "the vertical stiffness matrix is singular or out of range: the rotor needs bearings or supports, or a stiffness is extreme".into(),
            });
        };
        // a stiff, fine mesh leaves a residual at the round-off of K q, above
        // the load-relative tolerance: small and no longer falling is converged
        if v.norm(&r) <= 1e-7 * fnorm && v.norm(&r) > 0.5 * previous {
            break;
        }
        previous = v.norm(&r);
        let r0 = v.norm(&r);
        let mut alpha = 1.0;
        loop {
            let mut trial = q.clone();
            for (a, &i) in v.vdofs.iter().enumerate() {
                trial[i] += alpha * step[(a, 0)];
            }
            let rt = v.residual(&trial);
            if v.norm(&rt) < (1.0 - 1e-4 * alpha) * r0 || alpha < 1e-6 {
                q = trial;
                r = rt;
                break;
            }
            alpha *= 0.5;
        }
    }
    Ok(v.report(q, iterations))
}
