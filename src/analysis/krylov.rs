//! The lowest undamped, non-rotating modes of a large model, without a
//! dense eigen-solution: block shift-invert Lanczos on the band-ordered
//! `(K_s, M)` (`K_s` the symmetric part of the stiffness), with full
//! re-orthogonalisation in the mass inner product and a Sturm count that
//! proves no mode below the limit is missing. Its cost grows as
//! `n (band^2 + k^2)` for `k` Krylov vectors, not as `n^3`.

use super::band::SymmetricBandLdl;
use super::quadratic::{Part, SparseModel};
use crate::error::AnalysisError;
use faer::Mat;

/// The shifted stiffness `K_s - s M` in band form, factorised.
pub struct ShiftedStiffness {
    ldl: SymmetricBandLdl,
    position: Vec<usize>,
    /// Number of eigenvalues of `(K_s, M)` below the shift.
    pub below: usize,
}

impl ShiftedStiffness {
    /// Factorise `K_s - shift M`; `None` when the shift sits on an eigenvalue.
    pub fn new(sparse: &SparseModel, shift: f64) -> Option<Self> {
        let pos = &sparse.ordering.position;
        let half = sparse
            .ordering
            .bandwidth(sparse.entries.iter().map(|&(i, j, _)| (i, j)));
        let mut ldl = SymmetricBandLdl::new(sparse.n, half);
        for &(i, j, v) in &sparse.entries {
            // each entry gives half of the symmetric part at (i, j) = (j, i)
            let half_or_all = if i == j { 1.0 } else { 0.5 };
            ldl.add(pos[i], pos[j], half_or_all * (v[3] - shift * v[0]));
        }
        let below = ldl.factor()?;
        Some(ShiftedStiffness {
            ldl,
            position: pos.clone(),
            below,
        })
    }

    /// Solve `(K_s - shift M) x = b` for each column of `b`.
    pub fn solve(&self, b: &Mat<f64>) -> Mat<f64> {
        let n = b.nrows();
        let mut out = Mat::<f64>::zeros(n, b.ncols());
        let mut w = vec![0.0; n];
        for c in 0..b.ncols() {
            for i in 0..n {
                w[self.position[i]] = b[(i, c)];
            }
            self.ldl.solve(&mut w);
            for i in 0..n {
                out[(i, c)] = w[self.position[i]];
            }
        }
        out
    }
}

/// Number of undamped modes strictly below `omega2` (rad^2/s^2), by the
/// inertia of `K_s - omega2 M` (moved by 1e-9 relative if it is singular).
pub fn modes_below(sparse: &SparseModel, omega2: f64) -> Option<usize> {
    [0.0, 1e-9, -1e-9, 1e-7]
        .iter()
        .find_map(|e| ShiftedStiffness::new(sparse, omega2 * (1.0 + e)).map(|s| s.below))
}

/// M-orthonormalise the columns of `v` against `q` (already M-orthonormal,
/// with `mq = M q`) and among themselves, twice; columns that fall below
/// 1e-8 of their norm (dependent) are dropped.
pub(crate) fn orthonormalise_block(
    sparse: &SparseModel,
    q: &[Vec<f64>],
    mq: &[Vec<f64>],
    v: Mat<f64>,
) -> Vec<Vec<f64>> {
    let n = v.nrows();
    let mut out: Vec<Vec<f64>> = Vec::new();
    let mut mout: Vec<Vec<f64>> = Vec::new();
    for c in 0..v.ncols() {
        let mut x: Vec<f64> = (0..n).map(|i| v[(i, c)]).collect();
        let m_norm = |x: &[f64]| -> f64 {
            let xm = Mat::<f64>::from_fn(n, 1, |i, _| x[i]);
            let mx = sparse.times(Part::Mass, &xm);
            (0..n)
                .map(|i| x[i] * mx[(i, 0)])
                .sum::<f64>()
                .max(0.0)
                .sqrt()
        };
        let before = m_norm(&x);
        if !(before > 0.0) {
            continue;
        }
        for _ in 0..2 {
            for (b, mb) in q.iter().zip(mq).chain(out.iter().zip(&mout)) {
                let p: f64 = x.iter().zip(mb).map(|(a, m)| a * m).sum();
                for (xi, bi) in x.iter_mut().zip(b) {
                    *xi -= p * bi;
                }
            }
        }
        let after = m_norm(&x);
        if !(after > 1e-8 * before) {
            continue;
        }
        for xi in &mut x {
            *xi /= after;
        }
        let xm = Mat::<f64>::from_fn(n, 1, |i, _| x[i]);
        let mx = sparse.times(Part::Mass, &xm);
        mout.push((0..n).map(|i| mx[(i, 0)]).collect());
        out.push(x);
    }
    out
}

/// The undamped modes with `omega^2 <= limit2`: mass-normalised shapes
/// (n x m) and `omega^2`, ascending. `start` seeds the Krylov space (the
/// static responses to loads where the model is not proportional); four
/// generic vectors are added so that no mode is invisible to it.
pub fn lowest_modes(
    sparse: &SparseModel,
    limit2: f64,
    start: &Mat<f64>,
) -> Result<(Mat<f64>, Vec<f64>), AnalysisError> {
    let n = sparse.n;
    let fail = |why: &str| AnalysisError::NonFinite {
        context: format!(
            "finding the undamped modes below {:.0} Hz: {why}",
            limit2.sqrt() / (2.0 * std::f64::consts::PI)
        ),
        hint: "check that every DOF has mass and that the rotor is held by bearings or supports"
            .into(),
    };
    let count = modes_below(sparse, limit2).ok_or_else(|| fail("the Sturm count failed"))?;
    let shift = -1e-3 * limit2;
    let op = ShiftedStiffness::new(sparse, shift)
        .filter(|s| s.below == 0)
        .ok_or_else(|| fail("the stiffness is not positive definite"))?;
    let generic = 4;
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let v0 = Mat::<f64>::from_fn(n, start.ncols() + generic, |i, c| {
        if c < start.ncols() {
            start[(i, c)]
        } else {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    });
    let mut q: Vec<Vec<f64>> = Vec::new();
    let mut mq: Vec<Vec<f64>> = Vec::new();
    let mut block = orthonormalise_block(sparse, &q, &mq, v0);
    let cap = n.min(3 * count + start.ncols() + 60);
    loop {
        let b = Mat::<f64>::from_fn(n, block.len(), |i, c| block[c][i]);
        let mb = sparse.times(Part::Mass, &b);
        for (c, col) in block.into_iter().enumerate() {
            mq.push((0..n).map(|i| mb[(i, c)]).collect());
            q.push(col);
        }
        if q.len() >= count + 8 || q.len() >= n {
            if let Some(modes) = ritz_converged(sparse, &q, limit2, count) {
                return Ok(modes);
            }
        }
        if q.len() >= cap {
            return Err(fail(&format!(
                "{} of {count} modes converged in {} Krylov vectors",
                ritz_count(sparse, &q, limit2),
                q.len()
            )));
        }
        let w = op.solve(&mb);
        block = orthonormalise_block(sparse, &q, &mq, w);
        if block.is_empty() {
            // the Krylov space is invariant: every mode it can hold is in it
            return ritz_converged(sparse, &q, limit2, count)
                .ok_or_else(|| fail("the Krylov space closed before every mode was found"));
        }
    }
}

/// Rayleigh-Ritz of `(K_s, M)` on the M-orthonormal `q`: (values, Q^T K_s Q eigenvectors).
fn ritz(
    sparse: &SparseModel,
    q: &[Vec<f64>],
) -> (Mat<f64>, nalgebra::SymmetricEigen<f64, nalgebra::Dyn>) {
    let n = sparse.n;
    let qm = Mat::<f64>::from_fn(n, q.len(), |i, c| q[c][i]);
    let kq = sparse.times(Part::SymmetricStiffness, &qm);
    let k = q.len();
    let t = nalgebra::DMatrix::<f64>::from_fn(k, k, |a, b| {
        let ab: f64 = (0..n).map(|i| qm[(i, a)] * kq[(i, b)]).sum();
        let ba: f64 = (0..n).map(|i| qm[(i, b)] * kq[(i, a)]).sum();
        0.5 * (ab + ba)
    });
    (qm, nalgebra::SymmetricEigen::new(t))
}

fn ritz_count(sparse: &SparseModel, q: &[Vec<f64>], limit2: f64) -> usize {
    let (_, e) = ritz(sparse, q);
    e.eigenvalues.iter().filter(|&&v| v <= limit2).count()
}

/// The Ritz pairs below `limit2` if there are `count` of them and each has
/// a relative residual below 1e-8.
fn ritz_converged(
    sparse: &SparseModel,
    q: &[Vec<f64>],
    limit2: f64,
    count: usize,
) -> Option<(Mat<f64>, Vec<f64>)> {
    let (qm, e) = ritz(sparse, q);
    let mut order: Vec<usize> = (0..q.len()).collect();
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let wanted: Vec<usize> = order
        .into_iter()
        .filter(|&k| e.eigenvalues[k] <= limit2)
        .collect();
    if wanted.len() != count {
        return None;
    }
    let n = sparse.n;
    let s = Mat::<f64>::from_fn(q.len(), wanted.len(), |a, c| e.eigenvectors[(a, wanted[c])]);
    let x = &qm * &s;
    let kx = sparse.times(Part::SymmetricStiffness, &x);
    let mx = sparse.times(Part::Mass, &x);
    for (c, &k) in wanted.iter().enumerate() {
        // backward error: the residual against the round-off of K x and M x
        // (a fine mesh's low modes cannot do better than eps |K| |x|)
        let th = e.eigenvalues[k];
        let mut scale = vec![0.0f64; n];
        for &(i, j, v) in &sparse.entries {
            scale[i] += (0.5 * (v[3].abs() + v[3].abs()) + th * v[0].abs()) * x[(j, c)].abs();
        }
        let r: f64 = (0..n)
            .map(|i| (kx[(i, c)] - th * mx[(i, c)]).powi(2))
            .sum::<f64>()
            .sqrt();
        let s: f64 = scale.iter().map(|v| v * v).sum::<f64>().sqrt();
        if !(r <= 1e-9 * s.max(f64::MIN_POSITIVE)) {
            return None;
        }
    }
    Some((x, wanted.iter().map(|&k| e.eigenvalues[k]).collect()))
}
