//! Deep-groove ball bearing with radial clearance and Hertzian point contacts
//! (MODEL.md section 2), and the static equilibrium of the rotor under gravity
//! on such bearings, which gives their linearised stiffness.

use super::{BearingTreatment, Model, Point};
use crate::error::AnalysisError;

/// Geometry and contact law of a ball bearing (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BallBearing {
    /// Number of balls.
    pub balls: usize,
    /// Radial clearance r0 (m).
    pub clearance_m: f64,
    /// Hertz contact stiffness C_b (N/m^1.5).
    pub contact_stiffness_n_per_m1_5: f64,
    /// Inner race radius r (m).
    pub inner_race_radius_m: f64,
    /// Outer race radius R (m).
    pub outer_race_radius_m: f64,
}

impl BallBearing {
    /// Ball radius (R - r) / 2 (m).
    pub fn ball_radius_m(&self) -> f64 {
        (self.outer_race_radius_m - self.inner_race_radius_m) / 2.0
    }
    /// Cage angular speed Omega r / (R + r) (rad/s) for shaft speed `omega`.
    pub fn cage_speed_rad_s(&self, omega_rad_s: f64) -> f64 {
        omega_rad_s * self.inner_race_radius_m
            / (self.outer_race_radius_m + self.inner_race_radius_m)
    }
    /// Ball passage ("varying compliance") frequency N_b omega_cage (rad/s).
    pub fn varying_compliance_rad_s(&self, omega_rad_s: f64) -> f64 {
        self.balls as f64 * self.cage_speed_rad_s(omega_rad_s)
    }
    /// Angle of ball `j` (0-based) for cage angle `cage_rad`.
    pub fn ball_angle_rad(&self, j: usize, cage_rad: f64) -> f64 {
        2.0 * std::f64::consts::PI * j as f64 / self.balls as f64 + cage_rad
    }

    /// Contact force on the shaft (N) and its tangent stiffness
    /// `[[kxx, kxy], [kyx, kyy]]` (N/m, as `-dF/dd`) for the inner race
    /// displaced by `(dx, dy)` (m) relative to the outer race.
    pub fn force_and_stiffness(
        &self,
        dx: f64,
        dy: f64,
        cage_rad: f64,
    ) -> ([f64; 2], [[f64; 2]; 2]) {
        let mut f = [0.0; 2];
        let mut k = [[0.0; 2]; 2];
        for j in 0..self.balls {
            let th = self.ball_angle_rad(j, cage_rad);
            let (s, c) = th.sin_cos();
            let delta = dx * c + dy * s - self.clearance_m;
            if delta > 0.0 {
                let load = self.contact_stiffness_n_per_m1_5 * delta * delta.sqrt();
                let kt = 1.5 * self.contact_stiffness_n_per_m1_5 * delta.sqrt();
                f[0] -= load * c;
                f[1] -= load * s;
                k[0][0] += kt * c * c;
                k[0][1] += kt * c * s;
                k[1][0] += kt * s * c;
                k[1][1] += kt * s * s;
            }
        }
        (f, k)
    }

    /// Cage angle that puts ball 1 at the bottom, the position at which
    /// the static linearisation is made (symmetric about the vertical).
    pub fn bottom_cage_rad() -> f64 {
        -std::f64::consts::FRAC_PI_2
    }
}

/// The static equilibrium under gravity and the bearings' linearisation there.
#[derive(Debug, Clone, PartialEq)]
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

fn relative_y(
    model: &Model,
    q: &[f64],
    node: usize,
    support: Option<usize>,
) -> (usize, Option<usize>, f64) {
    let ys = 4 * node + 1;
    let yo = support.map(|j| model.x_dof(Point::Support(j)) + 1);
    let d = q[ys] - yo.map_or(0.0, |i| q[i]);
    (ys, yo, d)
}

/// Solve `K q = f_gravity + f_contact(q)` in the vertical plane by Newton's
/// method with backtracking. Ball bearings use their Hertz law with the cage
/// at [`BallBearing::bottom_cage_rad`]; other bearings their linear stiffness.
/// The horizontal plane carries no load and stays centred by symmetry.
#[allow(non_snake_case)]
pub fn static_equilibrium(
    model: &Model,
    gravity_m_per_s2: f64,
) -> Result<StaticEquilibrium, AnalysisError> {
    let n = model.dofs();
    let mut lin = model.clone();
    lin.bearings.retain(|b| b.ball.is_none());
    let K = lin.assemble(BearingTreatment::Linear).K;
    let f = model.gravity_load(gravity_m_per_s2);
    // vertical-plane DOFs: y and theta_x of rotor nodes, y of supports
    let vdofs: Vec<usize> = (0..n)
        .filter(|&i| {
            if i < 4 * model.rotor_nodes() {
                i % 4 == 1 || i % 4 == 2
            } else {
                (i - 4 * model.rotor_nodes()) % 2 == 1
            }
        })
        .collect();
    let nv = vdofs.len();
    let mut pos = vec![usize::MAX; n];
    for (k, &i) in vdofs.iter().enumerate() {
        pos[i] = k;
    }
    let balls: Vec<_> = model
        .bearings
        .iter()
        .filter_map(|b| b.ball.map(|bb| (b, bb)))
        .collect();
    let k_floor = model
        .links
        .iter()
        .map(|l| l.stiffness_n_per_m[1][1].abs())
        .fold(0.0, f64::max)
        .max(1e5);
    let cage = BallBearing::bottom_cage_rad();
    let fnorm = f.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-30);

    let residual = |q: &[f64]| -> Vec<f64> {
        let mut r = vec![0.0; n];
        for &i in &vdofs {
            let mut s = -f[i];
            for &j in &vdofs {
                s += K[(i, j)] * q[j];
            }
            r[i] = s;
        }
        for (b, bb) in &balls {
            let (ys, yo, d) = relative_y(model, q, b.node, b.support);
            let (fc, _) = bb.force_and_stiffness(0.0, d, cage);
            r[ys] -= fc[1];
            if let Some(yo) = yo {
                r[yo] += fc[1];
            }
        }
        r
    };
    let norm = |r: &[f64]| vdofs.iter().map(|&i| r[i] * r[i]).sum::<f64>().sqrt();

    // Start on the stiff side of the contact law, where Newton converges
    // monotonically: a linear solve with a secant stiffness softer than the
    // true one (about twice the deflection of one ball carrying its share).
    let share = (model.rotor_mass_kg() * gravity_m_per_s2).max(1e-9) / balls.len().max(1) as f64;
    let mut q = vec![0.0; n];
    {
        let mut J = faer::Mat::<f64>::zeros(nv, nv);
        let mut rhs = faer::Mat::<f64>::zeros(nv, 1);
        for (a, &i) in vdofs.iter().enumerate() {
            rhs[(a, 0)] = f[i];
            for (b, &j) in vdofs.iter().enumerate() {
                J[(a, b)] = K[(i, j)];
            }
        }
        for (b, bb) in &balls {
            let delta = 2.0 * (share / bb.contact_stiffness_n_per_m1_5).powf(2.0 / 3.0);
            let k = share / delta;
            let (ys, yo, _) = relative_y(model, &q, b.node, b.support);
            let (a, o) = (pos[ys], yo.map(|i| pos[i]));
            J[(a, a)] += k;
            rhs[(a, 0)] -= k * bb.clearance_m;
            if let Some(o) = o {
                J[(o, o)] += k;
                J[(a, o)] -= k;
                J[(o, a)] -= k;
                rhs[(o, 0)] += k * bb.clearance_m;
            }
        }
        use faer::linalg::solvers::Solve;
        let x = J.partial_piv_lu().solve(&rhs);
        for (a, &i) in vdofs.iter().enumerate() {
            if x[(a, 0)].is_finite() {
                q[i] = x[(a, 0)];
            }
        }
    }
    let mut r = residual(&q);
    let mut iterations = 0;
    let mut previous = f64::INFINITY;
    while norm(&r) > 1e-10 * fnorm {
        if iterations >= 200 {
            return Err(AnalysisError::StaticNotConverged {
                iterations,
                residual_n: norm(&r),
                hint: "check that every bearing can carry load (clearance, contact stiffness) and the rotor is supported".into(),
            });
        }
        iterations += 1;
        let mut J = faer::Mat::<f64>::zeros(nv, nv);
        for (a, &i) in vdofs.iter().enumerate() {
            for (b, &j) in vdofs.iter().enumerate() {
                J[(a, b)] = K[(i, j)];
            }
        }
        for (b, bb) in &balls {
            let (ys, yo, d) = relative_y(model, &q, b.node, b.support);
            let (_, kt) = bb.force_and_stiffness(0.0, d, cage);
            let k = if kt[1][1] > 0.0 { kt[1][1] } else { k_floor };
            let (a, o) = (pos[ys], yo.map(|i| pos[i]));
            J[(a, a)] += k;
            if let Some(o) = o {
                J[(o, o)] += k;
                J[(a, o)] -= k;
                J[(o, a)] -= k;
            }
        }
        let mut rhs = faer::Mat::<f64>::zeros(nv, 1);
        for (a, &i) in vdofs.iter().enumerate() {
            rhs[(a, 0)] = -r[i];
        }
        use faer::linalg::solvers::Solve;
        let step = J.partial_piv_lu().solve(&rhs);
        if !(0..nv).all(|a| step[(a, 0)].is_finite()) {
            return Err(AnalysisError::StaticNotConverged {
                iterations,
                residual_n: norm(&r),
                hint: "the vertical stiffness matrix is singular or out of range: the rotor needs bearings or supports, or a stiffness is extreme".into(),
            });
        }
        // a stiff, fine mesh leaves a residual at the round-off of K q, above
        // the load-relative tolerance: small and no longer falling is converged
        if norm(&r) <= 1e-7 * fnorm && norm(&r) > 0.5 * previous {
            break;
        }
        previous = norm(&r);
        let r0 = norm(&r);
        let mut alpha = 1.0;
        loop {
            let mut trial = q.clone();
            for (a, &i) in vdofs.iter().enumerate() {
                trial[i] += alpha * step[(a, 0)];
            }
            let rt = residual(&trial);
            if norm(&rt) < (1.0 - 1e-4 * alpha) * r0 || alpha < 1e-6 {
                q = trial;
                r = rt;
                break;
            }
            alpha *= 0.5;
        }
    }
    let mut out = StaticEquilibrium {
        q,
        bearing_load_n: Vec::new(),
        vertical_stiffness_n_per_m: Vec::new(),
        horizontal_stiffness_n_per_m: Vec::new(),
        balls_in_contact: Vec::new(),
        iterations,
    };
    for b in &model.bearings {
        let (_, _, d) = relative_y(model, &out.q, b.node, b.support);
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
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper_bearing() -> BallBearing {
        BallBearing {
            balls: 8,
            clearance_m: 20e-6,
            contact_stiffness_n_per_m1_5: 3.527e9,
            inner_race_radius_m: 20.046e-3,
            outer_race_radius_m: 31.95e-3,
        }
    }

    // Truth: hand evaluation of F = -sum C_b delta^1.5 (cos, sin) for the
    // balls at 0, 45, ..., 315 degrees; inside the clearance no ball is loaded.
    #[test]
    fn force_law_against_hand_values() {
        let b = paper_bearing();
        assert!((b.ball_radius_m() - 5.952e-3).abs() < 1e-9);
        let (f, k) = b.force_and_stiffness(15e-6, -10e-6, 0.0);
        assert_eq!(f, [0.0, 0.0]);
        assert_eq!(k, [[0.0; 2]; 2]);
        // 30 um along +x: ball 0 (delta 10 um) loaded; balls at +-45 deg: 30 cos45 = 21.2 um -> 1.21 um
        let (f, _) = b.force_and_stiffness(30e-6, 0.0, 0.0);
        let d0: f64 = 10e-6;
        let d45: f64 = 30e-6 * (0.5f64).sqrt() - 20e-6;
        let expect = -3.527e9 * (d0.powf(1.5) + 2.0 * d45.powf(1.5) * (0.5f64).sqrt());
        assert!(
            (f[0] - expect).abs() < 1e-9 * expect.abs(),
            "{} vs {}",
            f[0],
            expect
        );
        assert!(f[1].abs() < 1e-9 * expect.abs());
        // 25 um straight down: only the ball at 270 deg, 5 um
        let (f, k) = b.force_and_stiffness(0.0, -25e-6, 0.0);
        let d: f64 = 5e-6;
        assert!((f[1] - 3.527e9 * d.powf(1.5)).abs() < 1e-6);
        assert!((k[1][1] - 1.5 * 3.527e9 * d.sqrt()).abs() < 1e-3);
        assert!(k[0][0].abs() < 1e-6 * k[1][1]);
    }

    // Truth: the tangent stiffness is the derivative of the force (central differences).
    #[test]
    fn stiffness_is_derivative_of_force() {
        let b = paper_bearing();
        let (dx, dy, cage) = (12e-6, -21e-6, 0.3);
        let (_, k) = b.force_and_stiffness(dx, dy, cage);
        let h = 1e-9;
        let fxp = b.force_and_stiffness(dx + h, dy, cage).0;
        let fxm = b.force_and_stiffness(dx - h, dy, cage).0;
        let fyp = b.force_and_stiffness(dx, dy + h, cage).0;
        let fym = b.force_and_stiffness(dx, dy - h, cage).0;
        let num = [
            [
                -(fxp[0] - fxm[0]) / (2.0 * h),
                -(fyp[0] - fym[0]) / (2.0 * h),
            ],
            [
                -(fxp[1] - fxm[1]) / (2.0 * h),
                -(fyp[1] - fym[1]) / (2.0 * h),
            ],
        ];
        for i in 0..2 {
            for j in 0..2 {
                assert!(
                    (num[i][j] - k[i][j]).abs() < 1e-5 * k[1][1].abs(),
                    "{i}{j}: {} vs {}",
                    num[i][j],
                    k[i][j]
                );
            }
        }
    }
}
