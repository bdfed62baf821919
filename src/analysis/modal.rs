//! Complex modal analysis of the first-order form at one speed.
//!
//! State `z = [q, q', f]`, where `f` holds one electromagnet force per damper
//! axis (`f' = w_RL (k_EM u - f)`, force on the support `-(k_m u + f)`), so
//! the eigenvalues are exact for the frequency-dependent damper.

use super::{rad_s_to_rpm, LinearSystem};
use crate::error::AnalysisError;
use faer::linalg::solvers::Solve;
use faer::{c64, Mat};
use serde::Serialize;

/// Whirl direction of a mode, from its orbit at the rotor nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Whirl {
    /// Orbit in the sense of the spin.
    Forward,
    /// Orbit against the spin.
    Backward,
    /// Planar motion (or no rotor motion).
    Mixed,
}

impl Whirl {
    /// Lower-case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Whirl::Forward => "forward",
            Whirl::Backward => "backward",
            Whirl::Mixed => "mixed",
        }
    }
}

/// One vibration mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Eigenvalue (1/s).
    pub eigenvalue: c64,
    /// Damped natural frequency (rad/s).
    pub frequency_rad_s: f64,
    /// Damping ratio -Re / |lambda|.
    pub damping_ratio: f64,
    /// Whirl direction.
    pub whirl: Whirl,
    /// Displacement part of the eigenvector, unit 2-norm.
    pub shape: Vec<c64>,
}

impl Mode {
    /// Logarithmic decrement -2 pi Re / Im.
    pub fn log_decrement(&self) -> f64 {
        -2.0 * std::f64::consts::PI * self.eigenvalue.re / self.eigenvalue.im
    }
}

/// Modes at one speed, ascending damped frequency; overdamped (real)
/// eigenvalues are listed apart.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalResult {
    /// Shaft speed (rad/s).
    pub speed_rad_s: f64,
    /// Oscillating modes.
    pub modes: Vec<Mode>,
    /// Real eigenvalues (1/s), e.g. the electrical poles.
    pub real_eigenvalues: Vec<f64>,
    /// Largest real part of any eigenvalue (1/s); positive is unstable.
    pub max_real_part: f64,
}

/// Modal Assurance Criterion of two complex shapes.
pub fn mac(a: &[c64], b: &[c64]) -> f64 {
    let mut ab = c64::new(0.0, 0.0);
    let (mut aa, mut bb) = (0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        ab += x.conj() * y;
        aa += x.norm_sqr();
        bb += y.norm_sqr();
    }
    if aa == 0.0 || bb == 0.0 {
        return 0.0;
    }
    ab.norm_sqr() / (aa * bb)
}

/// Whirl from the rotor-node translations of a shape.
pub fn whirl_of(shape: &[c64], rotor_nodes: usize) -> Whirl {
    let (mut fw, mut bw) = (0.0, 0.0);
    for i in 0..rotor_nodes {
        let (f, b) = super::orbit_radii(shape[4 * i], shape[4 * i + 1]);
        fw += f * f;
        bw += b * b;
    }
    let total = fw + bw;
    if total == 0.0 || (fw - bw).abs() < 1e-6 * total {
        Whirl::Mixed
    } else if fw > bw {
        Whirl::Forward
    } else {
        Whirl::Backward
    }
}

/// The real state matrix at speed `omega` (rad/s).
#[allow(non_snake_case)]
pub fn state_matrix(sys: &LinearSystem, omega_rad_s: f64) -> Result<Mat<f64>, AnalysisError> {
    let n = sys.dofs();
    let m = &sys.matrices;
    let dampers = sys.damper_impedances(omega_rad_s);
    let nf = 2 * dampers.len();
    // right-hand sides [K' | C + Omega G | B] solved with M
    let mut rhs = Mat::<f64>::zeros(n, 2 * n + nf);
    for i in 0..n {
        for j in 0..n {
            rhs[(i, j)] = m.K[(i, j)];
            rhs[(i, n + j)] = m.C[(i, j)] + omega_rad_s * m.G[(i, j)];
        }
    }
    for (d, (x, z)) in dampers.iter().enumerate() {
        for a in 0..2 {
            rhs[(x + a, x + a)] += z.k_m_n_per_m;
            rhs[(x + a, 2 * n + 2 * d + a)] = 1.0;
        }
    }
    let dim = 2 * n + nf;
    let lu = m.M.partial_piv_lu();
    let sol = lu.solve(&rhs);
    if !(0..n).all(|i| (0..rhs.ncols()).all(|j| sol[(i, j)].is_finite())) {
        return Err(AnalysisError::MassNotPositive);
    }
    let mut A = Mat::<f64>::zeros(dim, dim);
    for i in 0..n {
        A[(i, n + i)] = 1.0;
        for j in 0..dim {
            A[(n + i, j)] = -sol[(i, j)];
        }
    }
    for (d, (x, z)) in dampers.iter().enumerate() {
        for a in 0..2 {
            let r = 2 * n + 2 * d + a;
            A[(r, x + a)] = z.w_rl_rad_s * z.k_em_n_per_m;
            A[(r, r)] = -z.w_rl_rad_s;
        }
    }
    Ok(A)
}

/// Modes at speed `omega` (rad/s).
pub fn modes_at(sys: &LinearSystem, omega_rad_s: f64) -> Result<ModalResult, AnalysisError> {
    let n = sys.dofs();
    let a = state_matrix(sys, omega_rad_s)?;
    let eig = a.eigen().map_err(|_| AnalysisError::EigenFailed { speed_rpm: rad_s_to_rpm(omega_rad_s) })?;
    let s = eig.S();
    let u = eig.U();
    let dim = a.nrows();
    let mut modes = Vec::new();
    let mut real_eigenvalues = Vec::new();
    let mut max_real_part = f64::NEG_INFINITY;
    for k in 0..dim {
        let lam = s[k];
        if !(lam.re.is_finite() && lam.im.is_finite()) {
            return Err(AnalysisError::EigenFailed { speed_rpm: rad_s_to_rpm(omega_rad_s) });
        }
        max_real_part = max_real_part.max(lam.re);
        if lam.im.abs() <= 1e-9 * lam.norm().max(1e-12) {
            real_eigenvalues.push(lam.re);
            continue;
        }
        if lam.im < 0.0 {
            continue;
        }
        let mut shape: Vec<c64> = (0..n).map(|i| u[(i, k)]).collect();
        let norm = shape.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
        if norm > 0.0 {
            // fix the phase so the largest component is real: reproducible shapes
            let big = *shape.iter().max_by(|a, b| a.norm().total_cmp(&b.norm())).unwrap();
            let rot = big.conj() / (big.norm() * norm);
            for v in &mut shape {
                *v *= rot;
            }
        }
        modes.push(Mode {
            eigenvalue: lam,
            frequency_rad_s: lam.im,
            damping_ratio: -lam.re / lam.norm(),
            whirl: whirl_of(&shape, sys.model.rotor_nodes()),
            shape,
        });
    }
    modes.sort_by(|a, b| a.frequency_rad_s.total_cmp(&b.frequency_rad_s));
    real_eigenvalues.sort_by(f64::total_cmp);
    Ok(ModalResult { speed_rad_s: omega_rad_s, modes, real_eigenvalues, max_real_part })
}
