//! Deep-groove ball bearing with radial clearance and Hertzian point contacts
//! (MODEL.md section 2). The static equilibrium on such bearings, which
//! gives their linearised stiffness, is an analysis (`analysis::statics`).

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
        self.contacts(
            dx,
            dy,
            (0..self.balls).map(|j| {
                let (s, c) = self.ball_angle_rad(j, cage_rad).sin_cos();
                (c, s)
            }),
        )
    }

    /// [`BallBearing::force_and_stiffness`] with the balls' angles given
    /// as `(cos, sin)`: a transient turns a table of them with the cage
    /// instead of taking a sine and a cosine per ball and step.
    #[inline(always)]
    pub fn contacts(
        &self,
        dx: f64,
        dy: f64,
        angles: impl Iterator<Item = (f64, f64)>,
    ) -> ([f64; 2], [[f64; 2]; 2]) {
        let mut f = [0.0; 2];
        let mut k = [[0.0; 2]; 2];
        for (c, s) in angles {
            let delta = dx * c + dy * s - self.clearance_m;
            if delta > 0.0 {
                self.add_ball(delta, c, s, &mut f, &mut k);
            }
        }
        (f, k)
    }

    /// [`BallBearing::contacts`] over a slice of angles, the balls'
    /// compressions four at a time: most balls sit in the clearance, so a
    /// group of four without a loaded ball is passed over at once. The
    /// loaded balls are added in the same order, so the same sums.
    #[inline(always)]
    pub fn contacts_of(
        &self,
        dx: f64,
        dy: f64,
        angles: &[(f64, f64)],
    ) -> ([f64; 2], [[f64; 2]; 2]) {
        let mut f = [0.0; 2];
        let mut k = [[0.0; 2]; 2];
        let mut quads = angles.chunks_exact(4);
        for q in &mut quads {
            // (not `array::from_fn`: its closure is not inlined)
            let mut delta = [0.0f64; 4];
            for (d, &(c, s)) in delta.iter_mut().zip(q) {
                *d = dx * c + dy * s - self.clearance_m;
            }
            // no short circuit, so that the four tests are one vector compare
            let loaded = (delta[0] > 0.0) | (delta[1] > 0.0) | (delta[2] > 0.0) | (delta[3] > 0.0);
            if loaded {
                for (&d, &(c, s)) in delta.iter().zip(q) {
                    if d > 0.0 {
                        self.add_ball(d, c, s, &mut f, &mut k);
                    }
                }
            }
        }
        for &(c, s) in quads.remainder() {
            let delta = dx * c + dy * s - self.clearance_m;
            if delta > 0.0 {
                self.add_ball(delta, c, s, &mut f, &mut k);
            }
        }
        (f, k)
    }

    /// One ball compressed by `delta > 0` at `(cos, sin)`: its load on the
    /// shaft into `f`, its tangent into `k`.
    #[inline(always)]
    fn add_ball(&self, delta: f64, c: f64, s: f64, f: &mut [f64; 2], k: &mut [[f64; 2]; 2]) {
        let root = delta.sqrt();
        let load = self.contact_stiffness_n_per_m1_5 * delta * root;
        let kt = 1.5 * self.contact_stiffness_n_per_m1_5 * root;
        f[0] -= load * c;
        f[1] -= load * s;
        k[0][0] += kt * c * c;
        k[0][1] += kt * c * s;
        k[1][0] += kt * s * c;
        k[1][1] += kt * s * s;
    }

    /// Cage angle that puts ball 1 at the bottom, the position at which
    /// the static linearisation is made (symmetric about the vertical).
    pub fn bottom_cage_rad() -> f64 {
        -std::f64::consts::FRAC_PI_2
    }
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
