//! Semi-active magnetic damper (MODEL.md section 4).
//!
//! Per axis the damper pushes on its support mass with `F = -Z(s) u`,
//! `Z(s) = k_m + k_EM / (1 + s / w_RL)`: a mechanical spring in parallel with
//! a differential pair of electromagnets biased at constant voltage.

pub mod monomial;
pub mod var;

use faer::c64;
use serde::Serialize;

pub use monomial::Monomial;
pub use var::{PerVar, Var};

/// Vacuum permeability (H/m), CODATA 2018.
pub const MU0_H_PER_M: f64 = 1.256_637_062_12e-6;

/// The five design variables of one damper (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct DamperDesign {
    /// Total circuit resistance R (ohm).
    pub r_ohm: f64,
    /// Turns per electromagnet N.
    pub n_turns: f64,
    /// Supply voltage V (V).
    pub v_volt: f64,
    /// Nominal air gap G (m).
    pub gap_m: f64,
    /// Mechanical spring k_m (N/m).
    pub k_m_n_per_m: f64,
}

/// The fixed construction of one damper (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DamperGeometry {
    /// Pole area at the air gap A (m^2).
    pub pole_area_m2: f64,
    /// Copper wire diameter (m).
    pub wire_diameter_m: f64,
    /// Mean length of one turn (m).
    pub turn_length_m: f64,
    /// Wire resistivity (ohm m).
    pub resistivity_ohm_m: f64,
}

impl DamperGeometry {
    /// Wire cross-section (m^2).
    pub fn wire_area_m2(&self) -> f64 {
        std::f64::consts::PI / 4.0 * self.wire_diameter_m.powi(2)
    }
}

/// Everything that follows from a design and its geometry (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DamperProperties {
    /// Inductance of one electromagnet at the nominal gap, mu0 N^2 A / (2 G) (H).
    pub l0_h: f64,
    /// Electrical pole R / L0 (rad/s).
    pub w_rl_rad_s: f64,
    /// Negative stiffness of the biased pair, -2 V^2 / (R G^2 w_RL) (N/m).
    pub k_em_n_per_m: f64,
    /// Static stiffness k_m + k_EM (N/m).
    pub k_eq_n_per_m: f64,
    /// Zero w_RL k_eq / k_m (rad/s).
    pub w_z_rad_s: f64,
    /// Electrical power of one pair (one axis), V^2 / R (W).
    pub power_w: f64,
    /// Coil current V / R (A).
    pub current_a: f64,
    /// Current density in the wire (A/m^2).
    pub current_density_a_per_m2: f64,
    /// Bias flux density mu0 N I / (2 G) (T).
    pub flux_density_t: f64,
    /// Resistance of the coil wire alone (ohm).
    pub coil_resistance_ohm: f64,
    /// The paper's nominal damping k_m / w_RL (N s/m).
    pub c_nominal_ns_per_m: f64,
}

/// Inductance of one electromagnet at the nominal gap, `mu0 N^2 A / (2 G)` (H).
pub fn inductance_h(n_turns: f64, gap_m: f64, geom: &DamperGeometry) -> f64 {
    MU0_H_PER_M * n_turns.powi(2) * geom.pole_area_m2 / (2.0 * gap_m)
}

impl DamperDesign {
    /// Derived quantities for this design built with `geom`.
    pub fn properties(&self, geom: &DamperGeometry) -> DamperProperties {
        let l0 = inductance_h(self.n_turns, self.gap_m, geom);
        let w_rl = self.r_ohm / l0;
        let k_em = -2.0 * self.v_volt.powi(2) / (self.r_ohm * self.gap_m.powi(2) * w_rl);
        let k_eq = self.k_m_n_per_m + k_em;
        let current = self.v_volt / self.r_ohm;
        DamperProperties {
            l0_h: l0,
            w_rl_rad_s: w_rl,
            k_em_n_per_m: k_em,
            k_eq_n_per_m: k_eq,
            w_z_rad_s: w_rl * k_eq / self.k_m_n_per_m,
            power_w: self.v_volt.powi(2) / self.r_ohm,
            current_a: current,
            current_density_a_per_m2: current / geom.wire_area_m2(),
            flux_density_t: MU0_H_PER_M * self.n_turns * current / (2.0 * self.gap_m),
            coil_resistance_ohm: geom.resistivity_ohm_m * self.n_turns * geom.turn_length_m
                / geom.wire_area_m2(),
            c_nominal_ns_per_m: self.k_m_n_per_m / w_rl,
        }
    }

    /// One variable's value (SI).
    pub fn get(&self, v: Var) -> f64 {
        match v {
            Var::R => self.r_ohm,
            Var::N => self.n_turns,
            Var::V => self.v_volt,
            Var::G => self.gap_m,
            Var::Km => self.k_m_n_per_m,
        }
    }

    /// The variables.
    pub fn to_vars(&self) -> PerVar<f64> {
        PerVar::from_fn(|v| self.get(v))
    }

    /// The design of these variables (SI).
    pub fn from_vars(x: &PerVar<f64>) -> Self {
        DamperDesign {
            r_ohm: x[Var::R],
            n_turns: x[Var::N],
            v_volt: x[Var::V],
            gap_m: x[Var::G],
            k_m_n_per_m: x[Var::Km],
        }
    }

    /// The logarithms of the variables: the optimiser's coordinates.
    pub fn to_log(&self) -> PerVar<f64> {
        PerVar::from_fn(|v| self.get(v).ln())
    }

    /// The design whose variables have these logarithms.
    pub fn from_log(x: &PerVar<f64>) -> Self {
        Self::from_vars(&x.map(|v| v.exp()))
    }

    /// The same design with the voltage off: the damper is the spring k_m.
    pub fn switched_off(&self) -> DamperDesign {
        DamperDesign {
            v_volt: 0.0,
            ..*self
        }
    }
}

/// The two parameters through which a damper acts on the rotor, besides k_m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impedance {
    /// k_m (N/m).
    pub k_m_n_per_m: f64,
    /// k_EM (N/m), 0 when the voltage is off.
    pub k_em_n_per_m: f64,
    /// w_RL (rad/s).
    pub w_rl_rad_s: f64,
}

impl Impedance {
    /// From a design and its geometry.
    pub fn of(design: &DamperDesign, geom: &DamperGeometry) -> Self {
        let p = design.properties(geom);
        Impedance {
            k_m_n_per_m: design.k_m_n_per_m,
            k_em_n_per_m: p.k_em_n_per_m,
            w_rl_rad_s: p.w_rl_rad_s,
        }
    }
    /// Dynamic stiffness Z(s) (N/m).
    pub fn at(&self, s: c64) -> c64 {
        let w = self.w_rl_rad_s;
        c64::new(self.k_m_n_per_m, 0.0) + c64::new(self.k_em_n_per_m * w, 0.0) / (s + w)
    }
    /// Exact equivalent viscous damping Im Z(i w) / w (N s/m).
    pub fn c_eq_ns_per_m(&self, w_rad_s: f64) -> f64 {
        self.at(c64::new(0.0, w_rad_s)).im / w_rad_s
    }
}

/// Derivatives of Z(s) with respect to each variable (N/m per SI unit).
pub fn impedance_gradient(design: &DamperDesign, geom: &DamperGeometry, s: c64) -> PerVar<c64> {
    let z = Impedance::of(design, geom);
    let (a, w) = (z.k_em_n_per_m, z.w_rl_rad_s);
    let dz_da = c64::new(w, 0.0) / (s + w);
    let dz_dw = s * a / ((s + w) * (s + w));
    // k_EM = -V^2 mu0 N^2 A / (R^2 G^3), w_RL = 2 G R / (mu0 N^2 A)
    let d = design;
    let da = PerVar([
        -2.0 * a / d.r_ohm,
        2.0 * a / d.n_turns,
        2.0 * a / d.v_volt.max(f64::MIN_POSITIVE),
        -3.0 * a / d.gap_m,
        0.0,
    ]);
    let dw = PerVar([w / d.r_ohm, -2.0 * w / d.n_turns, 0.0, w / d.gap_m, 0.0]);
    let mut g = PerVar::from_fn(|v| dz_da * da[v] + dz_dw * dw[v]);
    g[Var::Km] += c64::new(1.0, 0.0);
    if d.v_volt == 0.0 {
        // k_EM = 0 identically; only its V-derivative would need V != 0, and it is 0 there too
        g[Var::V] = c64::new(0.0, 0.0);
    }
    g
}

/// The gradient of Z(s) of a damper whose voltage is off: only k_m acts.
pub fn switched_off_gradient() -> PerVar<c64> {
    PerVar::from_fn(|v| c64::new(if v == Var::Km { 1.0 } else { 0.0 }, 0.0))
}

/// Inputs of the paper's analytic procedure (section 3.2) for one support.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperProcedure {
    /// Target damping ratio zeta.
    pub damping_ratio: f64,
    /// Support mass (kg).
    pub support_mass_kg: f64,
    /// Support stiffness k_s (N/m).
    pub support_stiffness_n_per_m: f64,
    /// Electrical pole w_RL (rad/s).
    pub pole_rad_s: f64,
    /// Zero w_z (rad/s).
    pub zero_rad_s: f64,
    /// Air gap G (m).
    pub gap_m: f64,
    /// Supply voltage V (V).
    pub voltage_v: f64,
}

/// What the paper's procedure yields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperDesign {
    /// Damping as the paper computes it, zeta sqrt(k_s / m) (printed as N s/m).
    pub c_paper_ns_per_m: f64,
    /// Dimensionally consistent damping for that ratio, 2 zeta sqrt(k_s m) (N s/m).
    pub c_critical_ns_per_m: f64,
    /// k_m = c w_RL with the paper's c (N/m).
    pub k_m_n_per_m: f64,
    /// V^2 / R = 0.5 G^2 w_RL k_m (1 - w_z / w_RL) (W).
    pub power_w: f64,
    /// R = V^2 / P (ohm).
    pub r_ohm: f64,
    /// L0 = R / w_RL (H).
    pub l0_h: f64,
    /// N^2 A = 2 G L0 / mu0 (m^2).
    pub n2a_m2: f64,
}

/// The paper's damping rule as printed: zeta sqrt(k_s / m). It has units of
/// 1/s, not N s/m (a slip); [`PaperDesign::c_critical_ns_per_m`] is the
/// consistent value. Kept because the paper's k_m follows from it.
pub fn paper_damping(damping_ratio: f64, k_s_n_per_m: f64, mass_kg: f64) -> f64 {
    damping_ratio * (k_s_n_per_m / mass_kg).sqrt()
}

/// The paper's k_m for a hand design given by its damping ratio, `k_m = c
/// w_RL` with the paper's `c` (section 3.2), for a damper on a support of
/// stiffness `k_s` and mass `m`.
pub fn paper_k_m(
    damping_ratio: f64,
    k_s_n_per_m: f64,
    mass_kg: f64,
    r_ohm: f64,
    n_turns: f64,
    gap_m: f64,
    geom: &DamperGeometry,
) -> f64 {
    // L0 with its products in the order problem files have always been
    // read with, so that a hand design keeps its numbers to the last bit
    let w_rl = r_ohm / (MU0_H_PER_M * n_turns * n_turns * geom.pole_area_m2 / (2.0 * gap_m));
    paper_damping(damping_ratio, k_s_n_per_m, mass_kg) * w_rl
}

impl PaperProcedure {
    /// Run the procedure.
    pub fn solve(&self) -> PaperDesign {
        let c = paper_damping(
            self.damping_ratio,
            self.support_stiffness_n_per_m,
            self.support_mass_kg,
        );
        let k_m = c * self.pole_rad_s;
        let p = 0.5
            * self.gap_m.powi(2)
            * self.pole_rad_s
            * k_m
            * (1.0 - self.zero_rad_s / self.pole_rad_s);
        let r = self.voltage_v.powi(2) / p;
        let l0 = r / self.pole_rad_s;
        PaperDesign {
            c_paper_ns_per_m: c,
            c_critical_ns_per_m: 2.0
                * self.damping_ratio
                * (self.support_stiffness_n_per_m * self.support_mass_kg).sqrt(),
            k_m_n_per_m: k_m,
            power_w: p,
            r_ohm: r,
            l0_h: l0,
            n2a_m2: 2.0 * self.gap_m * l0 / MU0_H_PER_M,
        }
    }
}

/// A damper fitted to a support, with its semi-active speed window.
#[derive(Debug, Clone, PartialEq)]
pub struct DamperSite {
    /// Name from the problem file.
    pub name: String,
    /// Support mass index it acts on.
    pub support: usize,
    /// Construction.
    pub geometry: DamperGeometry,
    /// Speeds (rad/s) between which the voltage is on.
    pub window_rad_s: (f64, f64),
}

/// Limits a real damper must respect (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DamperLimits {
    /// Supply voltage limit (V).
    pub v_max_volt: f64,
    /// Current density limit (A/m^2).
    pub current_density_max_a_per_m2: f64,
    /// Bias flux density limit (T).
    pub flux_density_max_t: f64,
    /// Smallest buildable gap (m).
    pub gap_min_m: f64,
    /// Largest support orbit as a fraction of the gap.
    pub gap_ratio: f64,
    /// Required stability margin: k_m >= (1 + margin)(-k_EM).
    pub stability_margin: f64,
}

/// A damper with the design it is evaluated at.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedDamper {
    /// Where and how it is built.
    pub site: DamperSite,
    /// Its design variables.
    pub design: DamperDesign,
}

impl DamperSite {
    /// The impedance at shaft speed `omega`, honouring the window.
    pub fn impedance_at_speed(&self, design: &DamperDesign, omega_rad_s: f64) -> Impedance {
        if self.is_on(omega_rad_s) {
            Impedance::of(design, &self.geometry)
        } else {
            Impedance::of(&design.switched_off(), &self.geometry)
        }
    }
    /// The part of a linear speed segment from `w0` to `w1` (rad/s) that lies
    /// inside the window: 1 or 0 away from its edges, in between at one.
    pub fn on_fraction(&self, w0: f64, w1: f64) -> f64 {
        let (lo, hi) = self.window_rad_s;
        if w0 == w1 {
            return if self.is_on(w0) { 1.0 } else { 0.0 };
        }
        let (a, b) = (w0.min(w1), w0.max(w1));
        ((b.min(hi) - a.max(lo)).max(0.0) / (b - a)).clamp(0.0, 1.0)
    }

    /// Whether the voltage is on at this speed.
    pub fn is_on(&self, omega_rad_s: f64) -> bool {
        omega_rad_s >= self.window_rad_s.0 && omega_rad_s <= self.window_rad_s.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lpc() -> (DamperDesign, DamperGeometry) {
        let n = 345.0;
        let g = 0.5e-3;
        let a = 2.0 * g * 2.5e-3 / (MU0_H_PER_M * n * n);
        (
            DamperDesign {
                r_ohm: 1.1,
                n_turns: n,
                v_volt: 0.2,
                gap_m: g,
                k_m_n_per_m: 1934.24,
            },
            DamperGeometry {
                pole_area_m2: a,
                wire_diameter_m: 0.5e-3,
                turn_length_m: 0.03,
                resistivity_ohm_m: 1.72e-8,
            },
        )
    }

    // Truth: central finite differences of Z(s) in each of R, N, V, G, k_m.
    #[test]
    fn impedance_gradient_matches_finite_differences() {
        let (d, g) = lpc();
        for w in [100.0, 281.0, 440.0, 2000.0] {
            let s = c64::new(0.0, w);
            let grad = impedance_gradient(&d, &g, s);
            let x = d.to_vars();
            for v in Var::ALL {
                let h = 1e-6 * x[v];
                let mut p = x;
                let mut m = x;
                p[v] += h;
                m[v] -= h;
                let mk = DamperDesign::from_vars;
                let fd = (Impedance::of(&mk(&p), &g).at(s) - Impedance::of(&mk(&m), &g).at(s))
                    / (2.0 * h);
                let err = (fd - grad[v]).norm();
                assert!(
                    err <= 1e-6 * grad[v].norm().max(1e-3),
                    "{v:?} at {w}: fd {fd} vs {}",
                    grad[v]
                );
            }
        }
    }

    // Truth: Z -> k_eq as s -> 0 and Z -> k_m as s -> infinity; c_eq equals
    // 2 P / (G^2 (w_RL^2 + w^2)) and never exceeds 2 P / (G^2 w^2).
    #[test]
    fn asymptotes_and_damping_bound() {
        let (d, g) = lpc();
        let p = d.properties(&g);
        let z = Impedance::of(&d, &g);
        assert!((z.at(c64::new(0.0, 1e-3)).re - p.k_eq_n_per_m).abs() < 1e-6 * p.k_eq_n_per_m);
        assert!((z.at(c64::new(0.0, 1e9)).re - d.k_m_n_per_m).abs() < 1e-4);
        for w in [50.0, 281.1, 394.5, 1000.0] {
            let exact = 2.0 * p.power_w / (d.gap_m.powi(2) * (p.w_rl_rad_s.powi(2) + w * w));
            let c = z.c_eq_ns_per_m(w);
            assert!((c - exact).abs() < 1e-10 * exact);
            assert!(c <= 2.0 * p.power_w / (d.gap_m.powi(2) * w * w));
        }
    }
}
