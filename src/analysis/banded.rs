//! Dense-stored banded LU with partial pivoting (the scheme of LAPACK's
//! gbtrf/gbtrs), for the small, narrow systems of a shaft-line FE model.

use faer::c64;

/// Solve `A X = B` in place for a matrix with `kl` sub- and `ku`
/// super-diagonals, stored row-major and dense in `a` (n x n); `b` is
/// n x nrhs row-major. Returns the ratio of the smallest to the largest
/// pivot magnitude (0 for a singular matrix, in which case `b` is garbage).
pub fn solve_in_place(
    a: &mut [c64],
    n: usize,
    kl: usize,
    ku: usize,
    b: &mut [c64],
    nrhs: usize,
) -> f64 {
    debug_assert_eq!(a.len(), n * n);
    debug_assert_eq!(b.len(), n * nrhs);
    let width = kl + ku;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for k in 0..n {
        let last_row = (k + kl).min(n - 1);
        let last_col = (k + width).min(n - 1);
        let mut p = k;
        let mut best = a[k * n + k].norm_sqr();
        for i in k + 1..=last_row {
            let v = a[i * n + k].norm_sqr();
            if v > best {
                best = v;
                p = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return 0.0;
        }
        if p != k {
            for j in k..=last_col {
                a.swap(k * n + j, p * n + j);
            }
            for r in 0..nrhs {
                b.swap(k * nrhs + r, p * nrhs + r);
            }
        }
        let piv = a[k * n + k];
        lo = lo.min(piv.norm());
        hi = hi.max(piv.norm());
        let inv = c64::new(1.0, 0.0) / piv;
        for i in k + 1..=last_row {
            let l = a[i * n + k] * inv;
            if l == c64::new(0.0, 0.0) {
                continue;
            }
            for j in k + 1..=last_col {
                let u = a[k * n + j];
                a[i * n + j] -= l * u;
            }
            for r in 0..nrhs {
                let u = b[k * nrhs + r];
                b[i * nrhs + r] -= l * u;
            }
        }
    }
    for k in (0..n).rev() {
        let last_col = (k + width).min(n - 1);
        let inv = c64::new(1.0, 0.0) / a[k * n + k];
        for r in 0..nrhs {
            let mut s = b[k * nrhs + r];
            for j in k + 1..=last_col {
                s -= a[k * n + j] * b[j * nrhs + r];
            }
            b[k * nrhs + r] = s * inv;
        }
    }
    if hi > 0.0 {
        lo / hi
    } else {
        0.0
    }
}

/// Lower and upper bandwidth of the nonzero pattern `nz(i, j)` of an n x n matrix.
pub fn bandwidths(n: usize, nz: impl Fn(usize, usize) -> bool) -> (usize, usize) {
    let (mut kl, mut ku) = (0, 0);
    for i in 0..n {
        for j in 0..n {
            if nz(i, j) {
                if i > j {
                    kl = kl.max(i - j);
                } else {
                    ku = ku.max(j - i);
                }
            }
        }
    }
    (kl, ku)
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::Solve;

    // Truth: faer's dense LU on the same banded system (random, seeded),
    // including a matrix whose leading entries force row swaps.
    #[test]
    fn matches_dense_lu() {
        let n = 17;
        let (kl, ku) = (3, 2);
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        let mut a = vec![c64::new(0.0, 0.0); n * n];
        for i in 0..n {
            for j in 0..n {
                if j + kl >= i && i + ku >= j {
                    a[i * n + j] = c64::new(rnd(), rnd());
                }
            }
            a[i * n + i] *= 1e-3; // small diagonal: pivoting needed
        }
        let dense = faer::Mat::<c64>::from_fn(n, n, |i, j| a[i * n + j]);
        let rhs = faer::Mat::<c64>::from_fn(n, 2, |i, r| c64::new(i as f64 + 1.0, r as f64));
        let x = dense.partial_piv_lu().solve(&rhs);
        let mut b: Vec<c64> = (0..n * 2).map(|k| rhs[(k / 2, k % 2)]).collect();
        assert_eq!(
            bandwidths(n, |i, j| a[i * n + j] != c64::new(0.0, 0.0)),
            (kl, ku)
        );
        let ratio = solve_in_place(&mut a, n, kl, ku, &mut b, 2);
        assert!(ratio > 0.0);
        for i in 0..n {
            for r in 0..2 {
                assert!((b[i * 2 + r] - x[(i, r)]).norm() < 1e-9 * x[(i, r)].norm().max(1.0));
            }
        }
    }
}
