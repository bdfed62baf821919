//! Complex modal analysis of the first-order form at one speed.
//!
//! State `z = [q, q', f]`, where `f` holds one electromagnet force per damper
//! axis (`f' = w_RL (k_EM u - f)`, force on the support `-(k_m u + f)`), so
//! the eigenvalues are exact for the frequency-dependent damper.

use super::LinearSystem;
use crate::error::AnalysisError;
use crate::units::rad_s_to_rpm;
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
    /// Largest real part of any eigenvalue (1/s).
    pub max_real_part: f64,
    /// Largest `Re(lambda) / |lambda|` (the negative of the smallest damping
    /// ratio); above [`UNSTABLE_GROWTH`] the system is unstable.
    pub max_growth: f64,
}

/// Relative growth rate above which an eigenvalue counts as unstable: an
/// undamped mode (no shaft damping, a node at the supports) sits at zero up
/// to round-off, about 1e-13 relative.
pub const UNSTABLE_GROWTH: f64 = 1e-9;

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
        let x = crate::model::dof::rotor(i, crate::model::Dof::X);
        let (f, b) = super::orbit_radii(shape[x], shape[x + 1]);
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

/// The undamped, non-rotating modes of `(K, M)` (bearings and supports
/// included, dampers not): the basis in which the first-order form is built.
///
/// Each mode's state is scaled by its own frequency, `[w_k eta_k, eta_k']`,
/// so the state matrix has entries of size w rather than w^2. Without that
/// the spread between the support-mass modes and the rotor modes costs
/// several digits of the low eigenvalues.
#[derive(Debug, Clone)]
#[allow(non_snake_case)]
pub struct ModalBasis {
    /// Mass-normalised shapes, one column per mode (n x m).
    pub phi: Mat<f64>,
    /// Squared natural frequencies (rad^2/s^2), ascending.
    pub omega2: Vec<f64>,
    /// Projected damping (m x m).
    pub C: Mat<f64>,
    /// Projected gyroscopic matrix (m x m).
    pub G: Mat<f64>,
    /// Projected skew-symmetric part of the stiffness (cross-coupled
    /// bearings and seals), which the symmetric basis does not hold; `None`
    /// when the stiffness is symmetric.
    pub K_skew: Option<Mat<f64>>,
}

impl ModalBasis {
    /// All modes of the system, or those below `cutoff_rad_s`.
    #[allow(non_snake_case)]
    pub fn new(
        m: &crate::model::SystemMatrices,
        cutoff_rad_s: Option<f64>,
    ) -> Result<Self, AnalysisError> {
        let n = m.M.nrows();
        let llt =
            m.M.llt(faer::Side::Lower)
                .map_err(|_| AnalysisError::MassNotPositive)?;
        let L = llt.L();
        let mut X = m.K.clone();
        L.solve_lower_triangular_in_place(X.as_mut());
        let mut S = X.transpose().to_owned();
        L.solve_lower_triangular_in_place(S.as_mut());
        // nalgebra's symmetric QR, not faer's self_adjoint_eigen: the latter
        // returned a wrong eigenvector pair (residual 1e8) on this very
        // matrix at 200 DOFs (lp_rotor, refine 8), while its eigenvalues were right.
        let S = nalgebra::DMatrix::<f64>::from_fn(n, n, |i, j| 0.5 * (S[(i, j)] + S[(j, i)]));
        let eig = nalgebra::SymmetricEigen::new(S);
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let w2: Vec<f64> = order.iter().map(|&k| eig.eigenvalues[k]).collect();
        let keep = match cutoff_rad_s {
            Some(c) => w2.iter().filter(|&&v| v <= c * c).count().max(1),
            None => n,
        };
        let mut V = Mat::<f64>::from_fn(n, keep, |i, k| eig.eigenvectors[(i, order[k])]);
        L.transpose().solve_upper_triangular_in_place(V.as_mut());
        let project = |A: &Mat<f64>| -> Mat<f64> {
            let t = A * &V;
            V.transpose() * &t
        };
        let skew = Mat::<f64>::from_fn(n, n, |i, j| 0.5 * (m.K[(i, j)] - m.K[(j, i)]));
        let scale = (0..n).map(|i| m.K[(i, i)].abs()).fold(0.0, f64::max);
        let has_skew = (0..n).any(|i| (0..n).any(|j| skew[(i, j)].abs() > 1e-14 * scale));
        Ok(ModalBasis {
            K_skew: has_skew.then(|| project(&skew)),
            C: project(&m.C),
            G: project(&m.G),
            omega2: w2[..keep].to_vec(),
            phi: V,
        })
    }

    /// Number of modes kept.
    pub fn len(&self) -> usize {
        self.omega2.len()
    }

    /// Whether no mode is kept.
    pub fn is_empty(&self) -> bool {
        self.omega2.is_empty()
    }

    fn scale(&self, k: usize) -> f64 {
        self.omega2[k].max(1.0).sqrt()
    }
}

/// The real state matrix at speed `omega` (rad/s) in the scaled modal
/// state `[w_k eta_k, eta_k', f]`.
#[allow(non_snake_case)]
pub fn state_matrix(sys: &LinearSystem, omega_rad_s: f64) -> Mat<f64> {
    let b = &sys.basis;
    let m = b.len();
    let dampers = sys.damper_impedances(omega_rad_s);
    let nf = 2 * dampers.len();
    let dim = 2 * m + nf;
    let mut A = Mat::<f64>::zeros(dim, dim);
    for k in 0..m {
        let sk = b.scale(k);
        A[(k, m + k)] = sk;
        A[(m + k, k)] = -b.omega2[k] / sk;
        for j in 0..m {
            A[(m + k, m + j)] = -(b.C[(k, j)] + omega_rad_s * b.G[(k, j)]);
        }
    }
    // what the symmetric, speed-independent basis leaves out: the skew part
    // of the stiffness and the change of speed-dependent coefficients
    let mut dk = b.K_skew.clone();
    let delta = sys.model.speed_delta(omega_rad_s);
    let mut dc = None;
    if !delta.is_empty() {
        let (pk, pc) = project_entries(&b.phi, &delta);
        dk = Some(dk.map_or(pk.clone(), |s| s + pk));
        dc = Some(pc);
    }
    if let Some(dk) = dk {
        for k in 0..m {
            for j in 0..m {
                A[(m + k, j)] -= dk[(k, j)] / b.scale(j);
            }
        }
    }
    if let Some(dc) = dc {
        for k in 0..m {
            for j in 0..m {
                A[(m + k, m + j)] -= dc[(k, j)];
            }
        }
    }
    for (d, (x, z)) in dampers.iter().enumerate() {
        for a in 0..2 {
            let dof = x + a;
            let r = 2 * m + 2 * d + a;
            for k in 0..m {
                let pk = b.phi[(dof, k)];
                // spring k_m on the support: -phi_k k_m phi_j eta_j
                for j in 0..m {
                    A[(m + k, j)] -= pk * z.k_m_n_per_m * b.phi[(dof, j)] / b.scale(j);
                }
                // electromagnet force -f on the support
                A[(m + k, r)] = -pk;
                // f' = w (k_EM u - f), u = sum phi_j eta_j
                A[(r, k)] = z.w_rl_rad_s * z.k_em_n_per_m * pk / b.scale(k);
            }
            A[(r, r)] = -z.w_rl_rad_s;
        }
    }
    A
}

/// `phi^T D phi` for the stiffness and damping parts of sparse entries
/// `(row, column, dK, dC)`.
fn project_entries(phi: &Mat<f64>, entries: &[(usize, usize, f64, f64)]) -> (Mat<f64>, Mat<f64>) {
    let m = phi.ncols();
    let mut pk = Mat::<f64>::zeros(m, m);
    let mut pc = Mat::<f64>::zeros(m, m);
    for &(r, c, vk, vc) in entries {
        for k in 0..m {
            let a = phi[(r, k)];
            if a == 0.0 {
                continue;
            }
            for j in 0..m {
                let p = a * phi[(c, j)];
                pk[(k, j)] += p * vk;
                pc[(k, j)] += p * vc;
            }
        }
    }
    (pk, pc)
}

/// Modes at speed `omega` (rad/s).
pub fn modes_at(sys: &LinearSystem, omega_rad_s: f64) -> Result<ModalResult, AnalysisError> {
    let n = sys.dofs();
    let b = &sys.basis;
    let m = b.len();
    let a = state_matrix(sys, omega_rad_s);
    let eig = a.eigen().map_err(|_| AnalysisError::EigenFailed {
        speed_rpm: rad_s_to_rpm(omega_rad_s),
    })?;
    let s = eig.S();
    let u = eig.U();
    let dim = a.nrows();
    let mut modes = Vec::new();
    let mut real_eigenvalues = Vec::new();
    let mut max_real_part = f64::NEG_INFINITY;
    let mut max_growth = f64::NEG_INFINITY;
    for k in 0..dim {
        let lam = s[k];
        if !(lam.re.is_finite() && lam.im.is_finite()) {
            return Err(AnalysisError::EigenFailed {
                speed_rpm: rad_s_to_rpm(omega_rad_s),
            });
        }
        max_real_part = max_real_part.max(lam.re);
        max_growth = max_growth.max(lam.re / lam.norm().max(1e-300));
        if lam.im.abs() <= 1e-9 * lam.norm().max(1e-12) {
            real_eigenvalues.push(lam.re);
            continue;
        }
        if lam.im < 0.0 {
            continue;
        }
        let eta: Vec<c64> = (0..m).map(|j| u[(j, k)] / b.scale(j)).collect();
        let mut shape: Vec<c64> = (0..n)
            .map(|i| (0..m).map(|j| eta[j] * b.phi[(i, j)]).sum())
            .collect();
        let norm = shape.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
        if norm > 0.0 {
            // fix the phase so the largest component is real: reproducible shapes
            let big = *shape
                .iter()
                .max_by(|a, b| a.norm().total_cmp(&b.norm()))
                .expect("n > 0");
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
    Ok(ModalResult {
        speed_rad_s: omega_rad_s,
        modes,
        real_eigenvalues,
        max_real_part,
        max_growth,
    })
}
