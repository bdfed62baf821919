//! Craig-Bampton reduction of the linear part of a rotor model onto the
//! DOFs where nonlinear or switched forces act (ball bearings, dampers).
//!
//! Basis `q = T z`: one constraint mode per interface DOF (the static shape
//! of a unit displacement there, the other interface DOFs held), the
//! fixed-interface modes below a cut-off, and static vectors of the loads
//! on the inner DOFs (gravity, each disk's unbalance) made M-orthogonal to
//! the kept modes. The static vectors carry what the dropped modes would
//! have carried statically, so every static response to those loads is
//! exact, the static equilibrium included; the interface DOFs stay physical,
//! so the contact laws act on them unchanged.

use crate::error::AnalysisError;
use faer::linalg::solvers::Solve;
use faer::Mat;

/// A reduction basis.
#[derive(Debug, Clone)]
pub struct Reduction {
    /// `T` (n x r): physical DOFs from reduced coordinates.
    pub t: Mat<f64>,
    /// Physical DOF of each of the first `interface.len()` coordinates.
    pub interface: Vec<usize>,
    /// Fixed-interface modes kept.
    pub modes: usize,
    /// Static load vectors kept.
    pub static_vectors: usize,
}

impl Reduction {
    /// Size of the reduced model.
    pub fn len(&self) -> usize {
        self.t.ncols()
    }

    /// Whether the basis is empty.
    pub fn is_empty(&self) -> bool {
        self.t.ncols() == 0
    }

    /// `T^T A T`.
    pub fn project(&self, a: &Mat<f64>) -> Mat<f64> {
        let x = a * &self.t;
        self.t.transpose() * &x
    }

    /// `T^T f`.
    pub fn project_vector(&self, f: &[f64]) -> Vec<f64> {
        (0..self.len())
            .map(|c| (0..f.len()).map(|i| self.t[(i, c)] * f[i]).sum())
            .collect()
    }

    /// Row `i` of `T`: the physical DOF `i` as a combination of the reduced ones.
    pub fn row(&self, i: usize) -> Vec<f64> {
        (0..self.len()).map(|c| self.t[(i, c)]).collect()
    }

    /// Reduced coordinate of an interface DOF.
    pub fn coordinate_of(&self, dof: usize) -> Option<usize> {
        self.interface.iter().position(|&i| i == dof)
    }

    /// Reduced coordinates of a physical state by M-projection: exact
    /// when `q` lies in the basis (the static equilibrium does).
    pub fn coordinates(&self, m: &Mat<f64>, q: &[f64]) -> Vec<f64> {
        let n = q.len();
        let qm = Mat::<f64>::from_fn(n, 1, |i, _| q[i]);
        let mq = m * &qm;
        let rhs = self.t.transpose() * &mq;
        let mr = self.project(m);
        let z = mr.partial_piv_lu().solve(&rhs);
        (0..self.len()).map(|c| z[(c, 0)]).collect()
    }
}

/// The Craig-Bampton basis of `(m, k)` on `interface` (physical DOFs, kept
/// as coordinates in that order), with fixed-interface modes up to
/// `cutoff_rad_s` and static vectors for `loads` (physical load patterns).
/// `k` must hold everything linear (links, supports, linear bearings,
/// dampers' springs) but not the ball bearings.
pub fn craig_bampton(
    m: &Mat<f64>,
    k: &Mat<f64>,
    interface: &[usize],
    cutoff_rad_s: f64,
    loads: &[Vec<f64>],
) -> Result<Reduction, AnalysisError> {
    let n = m.nrows();
    let inner: Vec<usize> = (0..n).filter(|i| !interface.contains(i)).collect();
    let (ni, no) = (interface.len(), inner.len());
    let koo = Mat::<f64>::from_fn(no, no, |a, b| k[(inner[a], inner[b])]);
    let moo = Mat::<f64>::from_fn(no, no, |a, b| m[(inner[a], inner[b])]);
    let koi = Mat::<f64>::from_fn(no, ni, |a, b| k[(inner[a], interface[b])]);
    let lu = koo.partial_piv_lu();
    let psi = -lu.solve(&koi);
    if (0..no).any(|i| (0..ni).any(|j| !psi[(i, j)].is_finite())) {
        return Err(AnalysisError::Singular {
            context: "reducing the model on its bearing and support DOFs (the rotor is not held by the interface)".into(),
            speed_rpm: 0.0,
            pivot_ratio: 0.0,
        });
    }
    // fixed-interface modes: the symmetric problem L^-1 K L^-T, as the modal basis does
    let llt = moo
        .llt(faer::Side::Lower)
        .map_err(|_| AnalysisError::MassNotPositive)?;
    let l = llt.L();
    let mut x = koo.clone();
    l.solve_lower_triangular_in_place(x.as_mut());
    let mut s = x.transpose().to_owned();
    l.solve_lower_triangular_in_place(s.as_mut());
    let s = nalgebra::DMatrix::<f64>::from_fn(no, no, |i, j| 0.5 * (s[(i, j)] + s[(j, i)]));
    let eig = nalgebra::SymmetricEigen::new(s);
    let mut order: Vec<usize> = (0..no).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let keep: Vec<usize> = order
        .into_iter()
        .filter(|&j| eig.eigenvalues[j] <= cutoff_rad_s * cutoff_rad_s)
        .collect();
    let mut phi = Mat::<f64>::from_fn(no, keep.len(), |i, c| eig.eigenvectors[(i, keep[c])]);
    l.transpose().solve_upper_triangular_in_place(phi.as_mut());
    let mut cols: Vec<Vec<f64>> = (0..keep.len())
        .map(|c| (0..no).map(|i| phi[(i, c)]).collect())
        .collect();
    let modes = cols.len();
    // `moo` by rows, each a slice: the sums below go along a row, which
    // the column-major matrix holds strided
    let rows: Vec<f64> = (0..no)
        .flat_map(|i| (0..no).map(move |j| (i, j)))
        .map(|(i, j)| moo[(i, j)])
        .collect();
    let mdot = |a: &[f64], b: &[f64]| -> f64 {
        let mut s = 0.0;
        for (&ai, m) in a.iter().zip(rows.chunks_exact(no.max(1))) {
            if ai != 0.0 {
                let row = m.iter().zip(b).fold(0.0, |r, (mij, bj)| r + mij * bj);
                s += ai * row;
            }
        }
        s
    };
    for f in loads {
        let fo: Vec<f64> = inner.iter().map(|&i| f[i]).collect();
        if fo.iter().all(|v| *v == 0.0) {
            continue;
        }
        let sol = lu.solve(&Mat::<f64>::from_fn(no, 1, |i, _| fo[i]));
        let mut v: Vec<f64> = (0..no).map(|i| sol[(i, 0)]).collect();
        let n0 = mdot(&v, &v).sqrt();
        // twice: one Gram-Schmidt pass loses orthogonality in round-off
        for _ in 0..2 {
            for c in &cols {
                let p = mdot(c, &v);
                for i in 0..no {
                    v[i] -= p * c[i];
                }
            }
        }
        let nv = mdot(&v, &v).sqrt();
        if nv > 1e-8 * n0 {
            v.iter_mut().for_each(|x| *x /= nv);
            cols.push(v);
        }
    }
    let r = ni + cols.len();
    let mut t = Mat::<f64>::zeros(n, r);
    for (c, &i) in interface.iter().enumerate() {
        t[(i, c)] = 1.0;
    }
    for (a, &i) in inner.iter().enumerate() {
        for c in 0..ni {
            t[(i, c)] = psi[(a, c)];
        }
        for (c, col) in cols.iter().enumerate() {
            t[(i, ni + c)] = col[a];
        }
    }
    Ok(Reduction {
        t,
        interface: interface.to_vec(),
        modes,
        static_vectors: cols.len() - modes,
    })
}
