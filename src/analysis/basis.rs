//! The reduced bases in which eigenvalue estimates are found: undamped,
//! non-rotating modes of `(K_s, M)` (bearings and supports included,
//! dampers not) plus static correction vectors, in widening levels.
//!
//! Bearing damping, cross-coupling, speed-dependent coefficients and dampers
//! act at a few DOFs and couple the kept modes to the dropped ones. The
//! quasi-static part of that coupling is the residual flexibility of the
//! dropped modes at those DOFs, which the static responses to unit loads
//! there span: with them, a basis that stops at the analysis range gives
//! estimates that refinement on the full model turns into exact eigenvalues.

use super::krylov::{lowest_modes, ShiftedStiffness};
use super::quadratic::{Part, SparseModel};
use crate::error::AnalysisError;
use crate::model::{Model, Point, SystemMatrices};
use faer::Mat;

/// Models with at most this many DOFs get every undamped mode from a dense
/// symmetric eigen-solution; larger ones the lowest by Lanczos.
pub const DENSE_BASIS_DOFS: usize = 250;

/// Basis levels: the undamped modes up to the analysis range alone, then
/// with the static corrections the modes up to these multiples of the
/// range, then (dense) every mode.
pub const LEVEL_FACTORS: [f64; 3] = [1.0, 2.0, 4.0];

/// A K- and M-orthogonal basis and the model projected on it.
///
/// Each vector's state is scaled by its own frequency, `[w_k eta_k, eta_k']`,
/// so the state matrix has entries of size w rather than w^2. Without that
/// the spread between the support-mass modes and the rotor modes costs
/// several digits of the low eigenvalues.
#[derive(Debug, Clone)]
#[allow(non_snake_case)]
pub struct ModalBasis {
    /// Mass-normalised vectors, one column each (n x m).
    pub phi: Mat<f64>,
    /// `phi^T K_s phi` (rad^2/s^2), ascending: the squared natural
    /// frequencies of the modes, and of the Ritz vectors the static
    /// corrections become.
    pub omega2: Vec<f64>,
    /// Projected damping (m x m).
    pub C: Mat<f64>,
    /// Projected gyroscopic matrix (m x m).
    pub G: Mat<f64>,
    /// Projected skew-symmetric part of the stiffness (cross-coupled
    /// bearings and seals), which the symmetric basis does not hold; `None`
    /// when the stiffness is symmetric.
    pub K_skew: Option<Mat<f64>>,
    /// How many of the vectors are undamped modes (the rest stand for the
    /// static corrections).
    pub modes: usize,
}

impl ModalBasis {
    /// All undamped modes of the system, or those below `cutoff_rad_s`, from
    /// a dense symmetric eigen-solution (no static corrections).
    #[allow(non_snake_case)]
    pub fn new(m: &SystemMatrices, cutoff_rad_s: Option<f64>) -> Result<Self, AnalysisError> {
        let (phi, w2) = dense_modes(m)?;
        let keep = match cutoff_rad_s {
            Some(c) => w2.iter().filter(|&&v| v <= c * c).count().max(1),
            None => w2.len(),
        };
        let sparse = SparseModel::new(m, &[]);
        let V = Mat::<f64>::from_fn(phi.nrows(), keep, |i, k| phi[(i, k)]);
        Ok(Self::projected(&sparse, V, w2[..keep].to_vec(), keep))
    }

    /// The basis of `vectors` (any independent columns): M-orthonormalised
    /// and turned into Ritz vectors of `(K_s, M)`, so that it is K- and
    /// M-orthogonal; `modes` of them are undamped modes.
    pub fn ritz(sparse: &SparseModel, vectors: Mat<f64>, modes: usize) -> Self {
        let n = sparse.n;
        let q = super::krylov::orthonormalise_block(sparse, &[], &[], vectors);
        let r = q.len();
        let qm = Mat::<f64>::from_fn(n, r, |i, c| q[c][i]);
        let kq = sparse.times(Part::SymmetricStiffness, &qm);
        let t = nalgebra::DMatrix::<f64>::from_fn(r, r, |a, b| {
            let ab: f64 = (0..n).map(|i| qm[(i, a)] * kq[(i, b)]).sum();
            let ba: f64 = (0..n).map(|i| qm[(i, b)] * kq[(i, a)]).sum();
            0.5 * (ab + ba)
        });
        let eig = nalgebra::SymmetricEigen::new(t);
        let mut order: Vec<usize> = (0..r).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let s = Mat::<f64>::from_fn(r, r, |a, c| eig.eigenvectors[(a, order[c])]);
        let phi = &qm * &s;
        let w2 = order.iter().map(|&k| eig.eigenvalues[k]).collect();
        Self::projected(sparse, phi, w2, modes.min(r))
    }

    #[allow(non_snake_case)]
    fn projected(sparse: &SparseModel, V: Mat<f64>, omega2: Vec<f64>, modes: usize) -> Self {
        let project = |p: Part| -> Mat<f64> {
            let t = sparse.times(p, &V);
            V.transpose() * &t
        };
        let scale = sparse
            .entries
            .iter()
            .filter(|e| e.0 == e.1)
            .map(|e| e.2[3].abs())
            .fold(0.0, f64::max);
        let mut has_skew = false;
        for &(i, j, v) in &sparse.entries {
            if i != j {
                let back = sparse
                    .entries
                    .binary_search_by(|e| (e.0, e.1).cmp(&(j, i)))
                    .map_or(0.0, |k| sparse.entries[k].2[3]);
                has_skew |= (v[3] - back).abs() > 2e-14 * scale;
            }
        }
        ModalBasis {
            K_skew: has_skew.then(|| project(Part::SkewStiffness)),
            C: project(Part::Damping),
            G: project(Part::Gyroscopic),
            omega2,
            phi: V,
            modes,
        }
    }

    /// Number of vectors.
    pub fn len(&self) -> usize {
        self.omega2.len()
    }

    /// Whether it has no vector.
    pub fn is_empty(&self) -> bool {
        self.omega2.is_empty()
    }

    /// The state scale of vector `k`: its frequency (at least 1 rad/s).
    pub fn scale(&self, k: usize) -> f64 {
        self.omega2[k].max(1.0).sqrt()
    }
}

/// Every undamped mode of `(K_s, M)`: mass-normalised shapes and `omega^2`, ascending.
#[allow(non_snake_case)]
fn dense_modes(m: &SystemMatrices) -> Result<(Mat<f64>, Vec<f64>), AnalysisError> {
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
    let mut V = Mat::<f64>::from_fn(n, n, |i, k| eig.eigenvectors[(i, order[k])]);
    L.transpose().solve_upper_triangular_in_place(V.as_mut());
    Ok((V, w2))
}

/// The DOFs where the model is not what its undamped modes hold: every
/// support mass (dampers attach there), and both ends of every link or
/// bearing with damping, cross-coupled or speed-dependent coefficients.
pub fn local_dofs(model: &Model) -> Vec<usize> {
    let mut dofs = Vec::new();
    let mut add = |p: Point| {
        let x = model.x_dof(p);
        dofs.extend([x, x + 1]);
    };
    for j in 0..model.supports.len() {
        add(Point::Support(j));
    }
    for l in &model.links {
        let k = l.stiffness_n_per_m;
        let c = l.damping_ns_per_m;
        let damped = c.iter().flatten().any(|&v| v != 0.0);
        if damped || k[0][1] != 0.0 || k[1][0] != 0.0 || l.table.is_some() {
            add(l.a);
            if let Some(b) = l.b {
                add(b);
            }
        }
    }
    for b in &model.bearings {
        if b.linear_damping_ns_per_m != 0.0 {
            add(Point::Rotor(b.node));
            if let Some(s) = b.support {
                add(Point::Support(s));
            }
        }
    }
    dofs.sort_unstable();
    dofs.dedup();
    dofs
}

/// How the estimate bases were built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BasisMethod {
    /// Every undamped mode from a dense symmetric eigen-solution.
    Dense,
    /// The lowest modes by block shift-invert Lanczos on the band, Sturm-checked.
    Lanczos,
}

/// The widening bases of a system, with what the refinement needs.
#[derive(Debug, Clone)]
pub struct Bases {
    /// Eigenvalues are found for `|lambda|` up to this (rad/s); `None`: all.
    pub range_rad_s: Option<f64>,
    /// Narrowest first; with `range_rad_s = None` the single full modal basis.
    pub levels: Vec<ModalBasis>,
    /// Whether the widest level is the complete modal basis.
    pub complete: bool,
    /// How the modes were found.
    pub method: BasisMethod,
    /// The assembled model in sparse, band-ordered form.
    pub sparse: SparseModel,
}

impl Bases {
    /// The bases of `model` (assembled as `m`) for eigenvalues up to
    /// `range_rad_s`, the modes found densely up to [`DENSE_BASIS_DOFS`]
    /// DOFs and by Lanczos above.
    pub fn new(
        model: &Model,
        m: &SystemMatrices,
        range_rad_s: Option<f64>,
    ) -> Result<Self, AnalysisError> {
        Self::with_method(model, m, range_rad_s, None)
    }

    /// As [`Bases::new`], with the way the modes are found given (`None`: by size).
    pub fn with_method(
        model: &Model,
        m: &SystemMatrices,
        range_rad_s: Option<f64>,
        method: Option<BasisMethod>,
    ) -> Result<Self, AnalysisError> {
        Self::with_sparse(
            model,
            m,
            range_rad_s,
            method,
            SparseModel::of_model(model, m),
        )
    }

    /// As [`Bases::with_method`], with the sparse model
    /// ([`SparseModel::of_model`]) already made.
    pub fn with_sparse(
        model: &Model,
        m: &SystemMatrices,
        range_rad_s: Option<f64>,
        method: Option<BasisMethod>,
        sparse: SparseModel,
    ) -> Result<Self, AnalysisError> {
        let n = sparse.n;
        let Some(range) = range_rad_s else {
            let full = ModalBasis::new(m, None)?;
            return Ok(Bases {
                range_rad_s,
                levels: vec![full],
                complete: true,
                method: BasisMethod::Dense,
                sparse,
            });
        };
        let widest = range * LEVEL_FACTORS[LEVEL_FACTORS.len() - 1];
        let local = local_dofs(model);
        let shift = -1e-3 * widest * widest;
        let stiff = ShiftedStiffness::new(&sparse, shift)
            .filter(|s| s.below == 0)
            .ok_or(AnalysisError::Singular {
                context: "finding the static correction vectors".into(),
                speed_rpm: 0.0,
                pivot_ratio: 0.0,
            })?;
        let loads = Mat::<f64>::from_fn(n, local.len(), |i, c| f64::from(u8::from(local[c] == i)));
        let statics = stiff.solve(&loads);
        let dense = method.map_or(n <= DENSE_BASIS_DOFS, |m| m == BasisMethod::Dense);
        let (phi, w2, method) = if dense {
            let (p, w) = dense_modes(m)?;
            (p, w, BasisMethod::Dense)
        } else {
            let (p, w) = lowest_modes(&sparse, widest * widest, &statics)?;
            (p, w, BasisMethod::Lanczos)
        };
        let mut levels = Vec::new();
        let below = |f: f64| {
            let lim = (f * range).powi(2);
            w2.iter()
                .filter(|&&v| v <= lim)
                .count()
                .max(1)
                .min(phi.ncols())
        };
        // the narrowest: the modes of the range alone, enough when the model
        // is nearly proportional (light damping, no cross-coupling)
        let keep = below(LEVEL_FACTORS[0]);
        let first = Mat::<f64>::from_fn(n, keep, |i, c| phi[(i, c)]);
        levels.push(ModalBasis::projected(
            &sparse,
            first,
            w2[..keep].to_vec(),
            keep,
        ));
        for f in LEVEL_FACTORS {
            let keep = below(f);
            if keep == n {
                break;
            }
            if levels.len() > 1 && levels.last().is_some_and(|l: &ModalBasis| l.modes == keep) {
                continue;
            }
            let b = Mat::<f64>::from_fn(n, keep + statics.ncols(), |i, c| {
                if c < keep {
                    phi[(i, c)]
                } else {
                    statics[(i, c - keep)]
                }
            });
            levels.push(ModalBasis::ritz(&sparse, b, keep));
        }
        let complete = method == BasisMethod::Dense;
        if complete && levels.last().is_some_and(|l| l.modes < n) {
            levels.push(ModalBasis::projected(&sparse, phi, w2, n));
        }
        Ok(Bases {
            range_rad_s,
            levels,
            complete,
            method,
            sparse,
        })
    }
}
