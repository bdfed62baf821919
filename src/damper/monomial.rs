//! The damper's monomials, each written once: inductance L0, pole w_RL,
//! negative stiffness -k_EM, current, bias flux density, power and coil
//! resistance are all `c * R^a N^b V^c G^d k_m^e`. The optimiser works in
//! the logarithms of the variables, where each is exactly linear; its
//! constraints and its tie-break are built from these and nothing else, and
//! a test checks them against [`DamperDesign::properties`].
//!
//! The coefficient is kept as its logarithm, and limits enter it in the
//! order the optimiser has always summed them (`times`, `per`): the
//! logarithms are then the same floats, and the optimum the same bits.

use super::{DamperDesign, DamperGeometry, PerVar, Var, MU0_H_PER_M};

/// `exp(log_coeff) * prod_v x_v^exps[v]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Monomial {
    /// Natural logarithm of the coefficient (SI).
    pub log_coeff: f64,
    /// Exponent of each variable.
    pub exps: PerVar<f64>,
}

impl Monomial {
    const fn new(log_coeff: f64, exps: [f64; 5]) -> Self {
        Monomial {
            log_coeff,
            exps: PerVar(exps),
        }
    }

    /// One variable alone.
    pub fn variable(v: Var) -> Self {
        Monomial {
            log_coeff: 0.0,
            exps: PerVar::unit(v),
        }
    }

    /// Inductance of one electromagnet, `L0 = mu0 A N^2 / (2 G)` (H).
    pub fn l0(g: &DamperGeometry) -> Self {
        Self::new(
            (MU0_H_PER_M * g.pole_area_m2 / 2.0).ln(),
            [0.0, 2.0, 0.0, -1.0, 0.0],
        )
    }

    /// Electrical pole, `w_RL = R / L0 = 2 G R / (mu0 A N^2)` (rad/s).
    pub fn w_rl(g: &DamperGeometry) -> Self {
        Self::new(
            (2.0 / (MU0_H_PER_M * g.pole_area_m2)).ln(),
            [1.0, -2.0, 0.0, 1.0, 0.0],
        )
    }

    /// Negative stiffness of the biased pair, `-k_EM = 2 V^2 / (R G^2 w_RL)
    /// = mu0 A N^2 V^2 / (R^2 G^3)` (N/m).
    pub fn neg_k_em(g: &DamperGeometry) -> Self {
        Self::new(
            (MU0_H_PER_M * g.pole_area_m2).ln(),
            [-2.0, 2.0, 2.0, -3.0, 0.0],
        )
    }

    /// Coil current, `I = V / R` (A).
    pub fn current() -> Self {
        Self::new(0.0, [-1.0, 0.0, 1.0, 0.0, 0.0])
    }

    /// Bias flux density over `limit_t`, `mu0 N I / (2 G limit)`; the limit
    /// inside the logarithm, as the constraint has always computed it.
    pub fn flux_density_per(limit_t: f64) -> Self {
        Self::new(
            (MU0_H_PER_M / (2.0 * limit_t)).ln(),
            [-1.0, 1.0, 1.0, -1.0, 0.0],
        )
    }

    /// Bias flux density, `B = mu0 N I / (2 G)` (T).
    pub fn flux_density() -> Self {
        Self::flux_density_per(1.0)
    }

    /// Electrical power of one pair (one axis), `V^2 / R` (W).
    pub fn power() -> Self {
        Self::new(0.0, [-1.0, 0.0, 2.0, 0.0, 0.0])
    }

    /// Resistance of the coil wire, `rho N l_turn / a_wire` (ohm).
    pub fn coil_resistance(g: &DamperGeometry) -> Self {
        Self::new(
            (g.resistivity_ohm_m * g.turn_length_m / g.wire_area_m2()).ln(),
            [0.0, 1.0, 0.0, 0.0, 0.0],
        )
    }

    /// Divided by the variable `v`.
    pub fn per_var(mut self, v: Var) -> Self {
        self.exps[v] -= 1.0;
        self
    }

    /// Its reciprocal.
    pub fn inverse(self) -> Self {
        Monomial {
            log_coeff: 0.0 - self.log_coeff,
            exps: self.exps.map(|e| 0.0 - e),
        }
    }

    /// Multiplied by the constant `k > 0`.
    pub fn times(mut self, k: f64) -> Self {
        self.log_coeff += k.ln();
        self
    }

    /// Divided by the constant `k > 0`.
    pub fn per(mut self, k: f64) -> Self {
        self.log_coeff += -k.ln();
        self
    }

    /// Its logarithm at the logarithms `log_x` of the variables.
    pub fn log_at(&self, log_x: &PerVar<f64>) -> f64 {
        self.log_coeff + self.exps.dot(log_x)
    }

    /// Its value for a design.
    pub fn at(&self, d: &DamperDesign) -> f64 {
        self.log_at(&d.to_log()).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: the damper's closed-form properties (damper/mod.rs), which
    // compute each quantity by its own chain of formulas, not by exponents.
    #[test]
    fn monomials_are_the_damper_properties() {
        let d = DamperDesign {
            r_ohm: 1.1,
            n_turns: 345.0,
            v_volt: 0.2,
            gap_m: 0.5e-3,
            k_m_n_per_m: 1934.24,
        };
        let g = DamperGeometry {
            pole_area_m2: 2.0e-5,
            wire_diameter_m: 0.5e-3,
            turn_length_m: 0.03,
            resistivity_ohm_m: 1.72e-8,
        };
        let p = d.properties(&g);
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-13 * b.abs();
        assert!(close(Monomial::l0(&g).at(&d), p.l0_h));
        assert!(close(Monomial::w_rl(&g).at(&d), p.w_rl_rad_s));
        assert!(close(Monomial::neg_k_em(&g).at(&d), -p.k_em_n_per_m));
        assert!(close(Monomial::current().at(&d), p.current_a));
        assert!(close(Monomial::flux_density().at(&d), p.flux_density_t));
        assert!(close(Monomial::power().at(&d), p.power_w));
        assert!(close(
            Monomial::coil_resistance(&g).at(&d),
            p.coil_resistance_ohm
        ));
        // the composed forms: w_z / w_RL = 1 - (-k_EM / k_m)
        let rho = Monomial::neg_k_em(&g).per_var(Var::Km).at(&d);
        assert!(close(1.0 - rho, p.w_z_rad_s / p.w_rl_rad_s));
        let inv = Monomial::w_rl(&g).inverse().times(3.0).at(&d);
        assert!(close(inv, 3.0 / p.w_rl_rad_s));
        assert!(close(
            Monomial::current().per(2.0).at(&d),
            p.current_a / 2.0
        ));
    }
}
