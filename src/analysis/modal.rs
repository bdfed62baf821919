//! Complex modal analysis at one speed: the full model's eigenvalues.
//!
//! Estimates come from the first-order form in a reduced basis (undamped
//! modes plus static correction vectors, [`super::basis`]), state
//! `z = [w_k eta_k, eta_k', f]`, where `f` holds one electromagnet force per
//! damper axis (`f' = w_RL (k_EM u - f)`, force on the support
//! `-(k_m u + f)`). Each estimate is then refined on the full model's
//! quadratic eigenproblem with the same electromagnet states
//! ([`super::quadratic`]), so the eigenvalues are the full model's, exact
//! for the frequency-dependent damper; the estimates are checked against the
//! refined pairs (shift and shape) and against a wider basis.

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
    /// How the eigenvalues were found and how accurate they are.
    pub accuracy: EigenAccuracy,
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

/// `sum |a_i|^2` summed as [`mac`] sums it.
pub(crate) fn norm_sqr(a: &[c64]) -> f64 {
    a.iter().fold(0.0, |s, x| s + x.norm_sqr())
}

/// [`mac`] of two shapes of one length with their [`norm_sqr`] given: the
/// same value to the bit (each sum in the same order), one pass instead of
/// three when many pairs share shapes (the Campbell tracking).
pub(crate) fn mac_with_norms(a: &[c64], aa: f64, b: &[c64], bb: f64) -> f64 {
    debug_assert_eq!(a.len(), b.len());
    let ab = a
        .iter()
        .zip(b)
        .fold(c64::new(0.0, 0.0), |s, (x, y)| s + x.conj() * y);
    if aa == 0.0 || bb == 0.0 {
        return 0.0;
    }
    ab.norm_sqr() / (aa * bb)
}

/// Whirl from the rotor-node translations of a shape.
pub fn whirl_of(shape: &[c64], rotor_nodes: usize) -> Whirl {
    let (mut fw, mut bw) = (0.0, 0.0);
    let i = c64::new(0.0, 1.0);
    for n in 0..rotor_nodes {
        // the squared forward and backward radii (times 4) of the node's orbit
        let xi = crate::model::dof::rotor(n, crate::model::Dof::X);
        let (x, y) = (shape[xi], shape[xi + 1]);
        fw += (x + i * y).norm_sqr();
        bw += (x - i * y).norm_sqr();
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

pub use super::basis::ModalBasis;
use super::quadratic::{refine_cluster, Family, Pencil, RefineFailure, Refined};

/// How a set of eigenvalues was found and how accurate it is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EigenAccuracy {
    /// What was done, in words.
    pub method: String,
    /// Eigenvalues are found for `|lambda|` up to this (rad/s); `None`: all of them.
    pub range_rad_s: Option<f64>,
    /// The widest basis level any estimate came from (0 the narrowest).
    pub basis_level: usize,
    /// Undamped modes in that level's basis.
    pub basis_modes: usize,
    /// Static correction vectors in it.
    pub static_vectors: usize,
    /// Whether a wider basis found the same eigenvalues (or the basis was complete).
    pub verified: bool,
    /// Eigenvalues refined on the full model.
    pub eigenvalues: usize,
    /// Largest last correction of an eigenvalue relative to `|lambda|`: the
    /// refinement converges cubically, so this bounds each relative error.
    pub max_relative_error: f64,
    /// Largest error bound of a logarithmic decrement, `2 pi |d lambda| / Im lambda`.
    pub max_log_decrement_error: f64,
    /// Largest relative backward error `||T(lambda) x|| / (||T|| ||x||)`.
    pub max_backward_error: f64,
    /// Largest distance of a reduced-basis estimate from its refined
    /// eigenvalue, relative: what a truncated basis alone would have given.
    pub max_estimate_shift: f64,
}

impl EigenAccuracy {
    /// The accuracy of two sets together.
    pub fn merge(&mut self, other: &EigenAccuracy) {
        if other.basis_level > self.basis_level {
            self.basis_level = other.basis_level;
            self.basis_modes = other.basis_modes;
            self.static_vectors = other.static_vectors;
            self.method.clone_from(&other.method);
        }
        self.verified &= other.verified;
        self.eigenvalues += other.eigenvalues;
        self.max_relative_error = self.max_relative_error.max(other.max_relative_error);
        self.max_log_decrement_error = self
            .max_log_decrement_error
            .max(other.max_log_decrement_error);
        self.max_backward_error = self.max_backward_error.max(other.max_backward_error);
        self.max_estimate_shift = self.max_estimate_shift.max(other.max_estimate_shift);
    }
}

/// The real state matrix at speed `omega` (rad/s) in the scaled modal
/// state `[w_k eta_k, eta_k', f]` of the system's (narrowest) basis.
pub fn state_matrix(sys: &LinearSystem, omega_rad_s: f64) -> Mat<f64> {
    state_matrix_in(sys, &sys.basis, omega_rad_s)
}

/// The state matrix in basis `b`.
#[allow(non_snake_case)]
fn state_matrix_in(sys: &LinearSystem, b: &ModalBasis, omega_rad_s: f64) -> Mat<f64> {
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

/// Estimates within this relative distance of each other are refined as
/// one cluster (a symmetric rotor's pairs at rest are exactly double).
const CLUSTER: f64 = 1e-3;
/// An estimate of an eigenvalue inside the range that moved more than this
/// (relative) under refinement, or whose shape the refined cluster's span
/// holds by less than [`SAME_MODE_MAC`], came from a basis too narrow for
/// it: the next level is tried. (Heavily damped modes move by a few per cent
/// from a basis of the range's undamped modes alone; that the refined set
/// is complete, the next level checks.)
const WIDEN_SHIFT: f64 = 5e-2;
/// See [`WIDEN_SHIFT`].
const SAME_MODE_MAC: f64 = 0.9;
/// Estimates up to this factor above the range are refined (the refined
/// eigenvalue may fall inside).
const RANGE_MARGIN: f64 = 1.1;

/// An estimate whose shape the stiffness annihilates to this relative
/// round-off, `||K x|| <= RIGID || |K| |x| ||`, is a rigid-body motion of a
/// free rotor: its eigenvalue is zero, with the defective (Jordan)
/// structure `q = a + b t` that no refinement converges on.
const RIGID: f64 = 1e-10;

/// `||K x|| / || |K| |x| ||` for the DOF part `x`.
fn stiffness_residual(sparse: &super::quadratic::SparseModel, x: &[c64]) -> f64 {
    let mut r = vec![c64::new(0.0, 0.0); sparse.n];
    let mut a = vec![0.0; sparse.n];
    for &(i, j, v) in &sparse.entries {
        r[i] += v[3] * x[j];
        a[i] += v[3].abs() * (x[j].re.abs() + x[j].im.abs());
    }
    let rr: f64 = r.iter().map(|v| v.norm_sqr()).sum();
    let aa: f64 = a.iter().map(|v| v * v).sum();
    (rr / aa.max(f64::MIN_POSITIVE)).sqrt()
}

/// One estimate from the reduced model.
struct Estimate {
    lambda: c64,
    /// Its vector over the full model's DOFs then states (model order).
    vector: Vec<c64>,
    real: bool,
    /// A rigid-body motion: reported as the eigenvalue zero, not refined.
    rigid: bool,
}

/// The reduced model's eigenvalues in (and near) the range, with their
/// vectors mapped to the full unknowns.
fn estimates(
    sys: &LinearSystem,
    level: usize,
    omega_rad_s: f64,
) -> Result<Vec<Estimate>, AnalysisError> {
    let b = &sys.bases.levels[level];
    let (n, m) = (sys.dofs(), b.len());
    let a = state_matrix_in(sys, b, omega_rad_s);
    let full_len = n + a.nrows() - 2 * m;
    let failed = || AnalysisError::EigenFailed {
        speed_rpm: rad_s_to_rpm(omega_rad_s),
    };
    let eig = a.eigen().map_err(|_| failed())?;
    let (s, u) = (eig.S(), eig.U());
    let limit = sys
        .bases
        .range_rad_s
        .map_or(f64::INFINITY, |r| RANGE_MARGIN * r);
    let top = b.omega2.iter().fold(0.0f64, |t, &v| t.max(v));
    let mut out = Vec::new();
    for k in 0..a.nrows() {
        let lam = s[k];
        if !(lam.re.is_finite() && lam.im.is_finite()) {
            return Err(failed());
        }
        if (lam.im.abs() > 1e-9 * lam.norm() && lam.im < 0.0) || lam.norm() > limit {
            continue;
        }
        let mut full = vec![c64::new(0.0, 0.0); full_len];
        for j in 0..m {
            let eta = u[(j, k)] / b.scale(j);
            // a column as a slice: the same sums in the same order, without
            // an index check per entry (this mapping was half the estimates' cost)
            add_real_multiple(&mut full[..n], eta, b.phi.col_as_slice(j));
        }
        for f in n..full_len {
            full[f] = u[(2 * m + f - n, k)];
        }
        // only an eigenvalue far below the basis' spectrum can be a rigid motion
        let rigid = lam.norm_sqr() <= 1e-6 * top
            && stiffness_residual(&sys.bases.sparse, &full[..n]) <= RIGID;
        let real = rigid || lam.im.abs() <= 1e-9 * lam.norm();
        if real {
            for v in &mut full {
                v.im = 0.0;
            }
        }
        out.push(Estimate {
            lambda: if rigid {
                c64::new(0.0, 0.0)
            } else if real {
                c64::new(lam.re, 0.0)
            } else {
                lam
            },
            vector: full,
            real,
            rigid,
        });
    }
    Ok(out)
}

/// `f[i] += eta p[i]` for a real `p` (`eta p = (eta.re p, eta.im p)`),
/// two entries a step with AVX: the same products and sums, the same bits.
fn add_real_multiple(f: &mut [c64], eta: c64, p: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    if super::banded::has_avx() {
        // SAFETY: the CPU has AVX
        unsafe { add_real_multiple_avx(f, eta, p) };
        return;
    }
    for (f, &p) in f.iter_mut().zip(p) {
        *f += eta * p;
    }
}

/// [`add_real_multiple`] with AVX: `[eta.re, eta.im, eta.re, eta.im]`
/// times `[p0, p0, p1, p1]`, added.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn add_real_multiple_avx(f: &mut [c64], eta: c64, p: &[f64]) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_castpd128_pd256, _mm256_insertf128_pd, _mm256_loadu_pd,
        _mm256_mul_pd, _mm256_permute_pd, _mm256_setr_pd, _mm256_storeu_pd, _mm_loadu_pd,
    };
    let n = f.len();
    assert!(p.len() >= n);
    let e = _mm256_setr_pd(eta.re, eta.im, eta.re, eta.im);
    let fp = f.as_mut_ptr().cast::<f64>();
    for k in 0..n / 2 {
        // SAFETY: entries 2k and 2k + 1 are inside both slices; c64 is
        // `repr(C)` (re, im)
        unsafe {
            let two = _mm_loadu_pd(p.as_ptr().add(2 * k));
            let both = _mm256_insertf128_pd(_mm256_castpd128_pd256(two), two, 1);
            // [p0, p1 | p0, p1] -> [p0, p0 | p1, p1]
            let pp = _mm256_permute_pd(both, 0b1100);
            let fv = _mm256_loadu_pd(fp.add(4 * k));
            _mm256_storeu_pd(fp.add(4 * k), _mm256_add_pd(fv, _mm256_mul_pd(e, pp)));
        }
    }
    if n % 2 == 1 {
        f[n - 1] += eta * p[n - 1];
    }
}

/// A rigid-body motion as an eigenpair: the eigenvalue zero.
fn rigid_motion(e: &Estimate) -> Refined {
    let n = e
        .vector
        .iter()
        .map(|v| v.norm_sqr())
        .sum::<f64>()
        .sqrt()
        .max(f64::MIN_POSITIVE);
    Refined {
        lambda: c64::new(0.0, 0.0),
        vector: e.vector.iter().map(|v| v / n).collect(),
        last_correction: 0.0,
        backward_error: 0.0,
        estimate_shift: 0.0,
    }
}

/// Groups of estimates closer than [`CLUSTER`] to one another (transitively);
/// rigid-body motions form one group.
fn clusters(est: &[Estimate]) -> Vec<Vec<usize>> {
    let n = est.len();
    let mut group: Vec<usize> = (0..n).collect();
    fn root(g: &mut [usize], mut i: usize) -> usize {
        while g[i] != i {
            g[i] = g[g[i]];
            i = g[i];
        }
        i
    }
    for i in 0..n {
        for j in i + 1..n {
            let (a, b) = (est[i].lambda, est[j].lambda);
            let near = (a - b).norm() <= CLUSTER * a.norm().max(b.norm());
            if (near && est[i].real == est[j].real && !est[i].rigid && !est[j].rigid)
                || (est[i].rigid && est[j].rigid)
            {
                let (ri, rj) = (root(&mut group, i), root(&mut group, j));
                group[ri.max(rj)] = ri.min(rj);
            }
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    let mut slot = vec![usize::MAX; n];
    for i in 0..n {
        let r = root(&mut group, i);
        if slot[r] == usize::MAX {
            slot[r] = out.len();
            out.push(Vec::new());
        }
        out[slot[r]].push(i);
    }
    out
}

/// How much of `x` (DOF part) lies in the span of `basis` (orthonormalised):
/// the MAC of one vector with a subspace.
/// An orthonormal basis of the span of `vectors` by Gram-Schmidt with
/// `passes` orthogonalisation passes; vectors whose remainder is below 1e-10
/// are dropped.
fn orthonormal<'a>(vectors: impl Iterator<Item = &'a [c64]>, passes: usize) -> Vec<Vec<c64>> {
    let mut q: Vec<Vec<c64>> = Vec::new();
    for b in vectors {
        let mut v = b.to_vec();
        for _ in 0..passes {
            for e in &q {
                let p: c64 = e.iter().zip(&v).map(|(a, b)| a.conj() * b).sum();
                for (vi, ei) in v.iter_mut().zip(e) {
                    *vi -= p * ei;
                }
            }
        }
        let nv = v.iter().map(|a| a.norm_sqr()).sum::<f64>().sqrt();
        if nv > 1e-10 {
            q.push(v.into_iter().map(|a| a / nv).collect());
        }
    }
    q
}

fn subspace_mac(x: &[c64], basis: &[&[c64]]) -> f64 {
    let q = orthonormal(basis.iter().copied(), 2);
    let xx: f64 = x.iter().map(|a| a.norm_sqr()).sum();
    if xx == 0.0 {
        return 0.0;
    }
    q.iter()
        .map(|e| {
            e.iter()
                .zip(x)
                .map(|(a, b)| a.conj() * b)
                .sum::<c64>()
                .norm_sqr()
        })
        .sum::<f64>()
        / xx
}

/// The pencils the refinement works on at `omega`: the whole model, or
/// for an isotropic rotor its forward and backward halves.
fn pencils(sys: &LinearSystem, omega_rad_s: f64) -> Vec<Pencil> {
    let families = match sys.harmonic {
        super::unbalance::HarmonicSolver::Isotropic(_) => vec![Family::Forward, Family::Backward],
        super::unbalance::HarmonicSolver::General | super::unbalance::HarmonicSolver::Banded(_) => {
            vec![Family::All]
        }
    };
    families
        .into_iter()
        .map(|f| Pencil::new(sys, &sys.bases.sparse, omega_rad_s, f))
        .collect()
}

/// A cluster's estimates shared out among the pencils, as (estimate
/// indices, start vectors in the pencil's unknowns): in an isotropic rotor
/// as many go to the forward half as the cluster's span holds forward
/// motion (a symmetric pair at rest: one each), those with the most
/// forward content first, each start independent of the others in its half
/// (two dampers' x and y poles at one frequency project pairwise alike).
fn share_out(
    pencils: &[Pencil],
    est: &[Estimate],
    group: &[usize],
) -> Vec<(Vec<usize>, Vec<Vec<c64>>)> {
    if pencils.len() == 1 {
        let starts = group
            .iter()
            .map(|&i| pencils[0].from_full(&est[i].vector))
            .collect();
        return vec![(group.to_vec(), starts)];
    }
    let mut span: Vec<Vec<c64>> = group.iter().map(|&i| est[i].vector.clone()).collect();
    gram_schmidt(&mut span, 0.0);
    let held: f64 = span.iter().map(|v| pencils[0].family_fraction(v)).sum();
    let forward = (held.round().max(0.0) as usize).min(group.len());
    let mut out = Vec::with_capacity(2);
    for (p, want) in [(0, forward), (1, group.len() - forward)] {
        let mut by: Vec<(f64, usize)> = group
            .iter()
            .map(|&i| (pencils[p].family_fraction(&est[i].vector), i))
            .collect();
        by.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let (mut picked, mut starts) = (Vec::new(), Vec::new());
        for (_, i) in by {
            if picked.len() == want {
                break;
            }
            let mut cand = starts.clone();
            cand.push(pencils[p].from_full(&est[i].vector));
            let wanted = cand.len();
            if gram_schmidt(&mut cand, 1e-6) == wanted {
                picked.push(i);
                starts.push(pencils[p].from_full(&est[i].vector));
            }
        }
        out.push((picked, starts));
    }
    out
}

/// Orthonormalise `cols` in place (twice), dropping those that keep less
/// than `drop` of their norm; the number kept.
fn gram_schmidt(cols: &mut Vec<Vec<c64>>, drop: f64) -> usize {
    let mut kept: Vec<Vec<c64>> = Vec::with_capacity(cols.len());
    for mut v in cols.drain(..) {
        let before = v.iter().map(|a| a.norm_sqr()).sum::<f64>().sqrt();
        for _ in 0..2 {
            for q in &kept {
                let p: c64 = q.iter().zip(&v).map(|(a, b)| a.conj() * b).sum();
                v.iter_mut().zip(q).for_each(|(x, e)| *x -= p * e);
            }
        }
        let after = v.iter().map(|a| a.norm_sqr()).sum::<f64>().sqrt();
        if after > drop * before && after > 0.0 {
            v.iter_mut().for_each(|x| *x /= after);
            kept.push(v);
        }
    }
    *cols = kept;
    cols.len()
}

/// Refine every estimate; `Err(why)` when the basis level is not good
/// enough. The refined vectors are full (DOFs then states, model order).
fn refine_all(
    pencils: &[Pencil],
    est: &[Estimate],
    range_rad_s: f64,
) -> Result<Vec<(usize, Refined)>, String> {
    let mut lus: Vec<_> = pencils.iter().map(Pencil::workspace).collect();
    let mut out: Vec<(usize, Refined)> = Vec::with_capacity(est.len());
    for (g, group) in clusters(est).into_iter().enumerate() {
        if group.iter().all(|&i| est[i].rigid) {
            for &i in &group {
                out.push((g, rigid_motion(&est[i])));
            }
            continue;
        }
        let mut found: Vec<Refined> = Vec::with_capacity(group.len());
        for (p, (part, x0)) in share_out(pencils, est, &group).into_iter().enumerate() {
            if part.is_empty() {
                continue;
            }
            let pencil = &pencils[p];
            let mu: Vec<c64> = part.iter().map(|&i| est[i].lambda).collect();
            let real = pencil.family == Family::All && part.iter().all(|&i| est[i].real);
            let refined = refine_cluster(pencil, &mut lus[p], &mu, &x0, real).map_err(|e| match e {
                RefineFailure::Dependent => format!(
                    "{} estimates near {:.4e} 1/s led to dependent eigenvectors",
                    mu.len(),
                    mu[0]
                ),
                RefineFailure::NotConverged { last_correction } => format!(
                    "the refinement near {:.4e} 1/s stopped at a relative correction {last_correction:.2e}",
                    mu[0]
                ),
            })?;
            for mut r in refined {
                r.vector = pencil.to_full(&r.vector);
                found.push(r);
            }
        }
        if found.len() < group.len() {
            return Err(format!(
                "{} estimates near {:.4e} 1/s span fewer independent whirls",
                group.len(),
                est[group[0]].lambda
            ));
        }
        let n = pencils[0].dofs_full();
        let span: Vec<&[c64]> = found.iter().map(|r| &r.vector[..n]).collect();
        for (&i, r) in group.iter().zip(found.iter()) {
            if r.lambda.norm() > range_rad_s {
                continue;
            }
            let mac = subspace_mac(&est[i].vector[..n], &span);
            if r.estimate_shift > WIDEN_SHIFT || mac < SAME_MODE_MAC {
                return Err(format!(
                    "the estimate {:.4e} 1/s moved by {:.1e} (relative) to {:.4e} 1/s, shape MAC {mac:.3}",
                    est[i].lambda, r.estimate_shift, r.lambda
                ));
            }
        }
        out.extend(found.into_iter().map(|r| (g, r)));
    }
    // two clusters must not have found the same mode (inside a cluster the
    // vectors were checked independent)
    for a in 0..out.len() {
        for b in a + 1..out.len() {
            let (ra, rb) = (&out[a].1, &out[b].1);
            if out[a].0 != out[b].0
                && (ra.lambda - rb.lambda).norm() <= 1e-8 * ra.lambda.norm()
                && mac(&ra.vector, &rb.vector) > 0.5
            {
                return Err(format!(
                    "two estimates converged to the same eigenvalue {:.6e} 1/s",
                    ra.lambda
                ));
            }
        }
    }
    Ok(out)
}

/// The modes at `omega` from basis level `level`, or why that level is not enough.
fn attempt(
    sys: &LinearSystem,
    level: usize,
    omega_rad_s: f64,
) -> Result<Result<ModalResult, String>, AnalysisError> {
    let pencils = pencils(sys, omega_rad_s);
    let est = estimates(sys, level, omega_rad_s)?;
    let range = sys.bases.range_rad_s.unwrap_or(f64::INFINITY);
    let refined = match refine_all(&pencils, &est, range) {
        Ok(r) => r,
        Err(why) => return Ok(Err(why)),
    };
    Ok(Ok(assemble(sys, level, omega_rad_s, refined)))
}

/// The modes from refined eigenpairs: those inside the range, sorted.
fn assemble(
    sys: &LinearSystem,
    level: usize,
    omega_rad_s: f64,
    refined: Vec<(usize, Refined)>,
) -> ModalResult {
    let range = sys.bases.range_rad_s.unwrap_or(f64::INFINITY);
    let basis = &sys.bases.levels[level];
    let mut accuracy = EigenAccuracy {
        method: sys.eigen_method(level),
        range_rad_s: sys.bases.range_rad_s,
        basis_level: level,
        basis_modes: basis.modes,
        static_vectors: basis.len() - basis.modes,
        verified: sys.bases.complete && level + 1 == sys.bases.levels.len(),
        eigenvalues: 0,
        max_relative_error: 0.0,
        max_log_decrement_error: 0.0,
        max_backward_error: 0.0,
        max_estimate_shift: 0.0,
    };
    let mut modes = Vec::new();
    let mut real_eigenvalues = Vec::new();
    let mut max_real_part = f64::NEG_INFINITY;
    let mut max_growth = f64::NEG_INFINITY;
    for (_, r) in refined {
        let lam = r.lambda;
        if lam.norm() > range {
            continue;
        }
        accuracy.eigenvalues += 1;
        accuracy.max_relative_error = accuracy.max_relative_error.max(r.last_correction);
        accuracy.max_backward_error = accuracy.max_backward_error.max(r.backward_error);
        accuracy.max_estimate_shift = accuracy.max_estimate_shift.max(r.estimate_shift);
        max_real_part = max_real_part.max(lam.re);
        max_growth = max_growth.max(lam.re / lam.norm().max(1e-300));
        if lam.im.abs() <= 1e-9 * lam.norm() {
            real_eigenvalues.push(lam.re);
            continue;
        }
        accuracy.max_log_decrement_error = accuracy
            .max_log_decrement_error
            .max(2.0 * std::f64::consts::PI * r.last_correction * lam.norm() / lam.im.abs());
        let mut shape = r.vector[..sys.dofs()].to_vec();
        let norm = shape.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
        if norm > 0.0 {
            // fix the phase so the largest component is real: reproducible shapes
            let big = *shape
                .iter()
                .max_by(|a, b| a.norm_sqr().total_cmp(&b.norm_sqr()))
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
    modes.sort_by(|a, b| {
        a.frequency_rad_s
            .total_cmp(&b.frequency_rad_s)
            .then(a.eigenvalue.re.total_cmp(&b.eigenvalue.re))
    });
    real_eigenvalues.sort_by(f64::total_cmp);
    ModalResult {
        speed_rad_s: omega_rad_s,
        modes,
        real_eigenvalues,
        max_real_part,
        max_growth,
        accuracy,
    }
}

/// The modes at `omega` from the narrowest basis level at or above `level`
/// whose estimates all refine to distinct modes of the full model.
pub fn modes_from_level(
    sys: &LinearSystem,
    level: usize,
    omega_rad_s: f64,
) -> Result<ModalResult, AnalysisError> {
    let mut why = String::from("no basis");
    for l in level..sys.bases.levels.len() {
        match attempt(sys, l, omega_rad_s)? {
            Ok(r) => return Ok(r),
            Err(w) => why = w,
        }
    }
    Err(AnalysisError::EigenNotConverged {
        speed_rpm: rad_s_to_rpm(omega_rad_s),
        detail: why,
    })
}

/// Whether two results hold the same eigenvalues (to 1e-9 relative).
pub fn same_eigenvalues(a: &ModalResult, b: &ModalResult) -> bool {
    let values = |r: &ModalResult| -> Vec<c64> {
        let mut v: Vec<c64> = r.modes.iter().map(|m| m.eigenvalue).collect();
        v.extend(r.real_eigenvalues.iter().map(|&x| c64::new(x, 0.0)));
        v
    };
    let (va, vb) = (values(a), values(b));
    va.len() == vb.len()
        && va.iter().all(|x| {
            vb.iter()
                .any(|y| (x - y).norm() <= 1e-9 * x.norm().max(y.norm()))
        })
}

/// The narrowest basis level, from `level` up, whose eigenvalues at
/// `omega` a wider level confirms (or the complete basis): its result.
pub(crate) fn verified_from(
    sys: &LinearSystem,
    level: usize,
    omega_rad_s: f64,
) -> Result<ModalResult, AnalysisError> {
    let mut a = modes_from_level(sys, level, omega_rad_s)?;
    loop {
        let next = a.accuracy.basis_level + 1;
        if next >= sys.bases.levels.len() {
            return Ok(a);
        }
        let b = modes_from_level(sys, next, omega_rad_s)?;
        if same_eigenvalues(&a, &b) {
            a.accuracy.verified = true;
            return Ok(a);
        }
        a = b;
    }
}

/// The full model's modes at speed `omega` (rad/s) with `|lambda|` inside
/// the system's range: estimates from the narrowest basis level, each
/// refined on the full quadratic eigenproblem, confirmed by the next wider
/// level (widening until two agree).
pub fn modes_at(sys: &LinearSystem, omega_rad_s: f64) -> Result<ModalResult, AnalysisError> {
    verified_from(sys, 0, omega_rad_s)
}

/// The mode at `omega` that continues `reference` (a shape with damped
/// frequency `reference_freq`): from basis level `level` (or wider), the
/// cluster of estimates whose span holds the reference best, refined alone
/// on the full model; in a double eigenvalue the reference's projection on
/// the eigenspace. What the critical-speed search needs, at the cost of one
/// refinement.
pub(crate) fn mode_near(
    sys: &LinearSystem,
    level: usize,
    omega_rad_s: f64,
    reference: &[c64],
    reference_freq: f64,
) -> Result<(Mode, EigenAccuracy), AnalysisError> {
    let mut why = String::from("no basis");
    for l in level..sys.bases.levels.len() {
        let pencils = pencils(sys, omega_rad_s);
        let est = estimates(sys, l, omega_rad_s)?;
        let n = sys.dofs();
        let groups: Vec<Vec<usize>> = clusters(&est)
            .into_iter()
            .filter(|g| g.iter().all(|&i| !est[i].real))
            .collect();
        let score = |g: &Vec<usize>| {
            let shapes: Vec<Vec<c64>> = g.iter().map(|&i| est[i].vector[..n].to_vec()).collect();
            let span: Vec<&[c64]> = shapes.iter().map(|s| s.as_slice()).collect();
            let f = est[g[0]].lambda.im;
            let closeness = 1.0 / (1.0 + ((f - reference_freq) / reference_freq.max(1.0)).abs());
            subspace_mac(reference, &span) + 1e-3 * closeness
        };
        // each group scored once (a comparison would score both sides again)
        let scores: Vec<f64> = groups.iter().map(score).collect();
        let Some(best) = (0..groups.len())
            .max_by(|&a, &b| {
                scores[a]
                    .total_cmp(&scores[b])
                    .then(groups[b][0].cmp(&groups[a][0]))
            })
            .map(|g| &groups[g])
        else {
            why = "no oscillating mode".into();
            continue;
        };
        let group: Vec<Estimate> = best
            .iter()
            .map(|&i| Estimate {
                lambda: est[i].lambda,
                vector: est[i].vector.clone(),
                real: est[i].real,
                rigid: est[i].rigid,
            })
            .collect();
        let range = sys.bases.range_rad_s.unwrap_or(f64::INFINITY);
        let refined = match refine_all(&pencils, &group, range) {
            Ok(r) => r,
            Err(w) => {
                why = w;
                continue;
            }
        };
        let r = assemble(sys, l, omega_rad_s, refined);
        let Some(mut m) = r
            .modes
            .iter()
            .max_by(|a, b| mac(reference, &a.shape).total_cmp(&mac(reference, &b.shape)))
            .cloned()
        else {
            why = "the matching mode left the range".into();
            continue;
        };
        let double = r.modes.len() > 1
            && r.modes
                .iter()
                .all(|o| (o.eigenvalue - m.eigenvalue).norm() <= 1e-9 * m.eigenvalue.norm());
        if double {
            m.shape = projection(reference, &r.modes);
            m.whirl = whirl_of(&m.shape, sys.model.rotor_nodes());
        }
        return Ok((m, r.accuracy));
    }
    Err(AnalysisError::EigenNotConverged {
        speed_rpm: rad_s_to_rpm(omega_rad_s),
        detail: why,
    })
}

/// `reference` projected on the span of the modes' shapes, unit norm,
/// phased so its largest component is real.
fn projection(reference: &[c64], modes: &[Mode]) -> Vec<c64> {
    let q = orthonormal(modes.iter().map(|m| m.shape.as_slice()), 1);
    let mut out = vec![c64::new(0.0, 0.0); reference.len()];
    for e in &q {
        let p: c64 = e.iter().zip(reference).map(|(a, b)| a.conj() * b).sum();
        for (o, ei) in out.iter_mut().zip(e) {
            *o += p * ei;
        }
    }
    let norm = out.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
    let big = out
        .iter()
        .copied()
        .max_by(|a, b| a.norm_sqr().total_cmp(&b.norm_sqr()))
        .unwrap_or(c64::new(1.0, 0.0));
    if norm > 0.0 && big.norm() > 0.0 {
        let rot = big.conj() / (big.norm() * norm);
        for v in &mut out {
            *v *= rot;
        }
    }
    out
}

/// The natural frequencies of a system at one speed (at rest, in the
/// summary), each named for what it is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NaturalFrequencies {
    /// `|lambda|` of each mode (rad/s): its natural frequency `omega_n` in
    /// `lambda = -zeta omega_n +- i omega_n sqrt(1 - zeta^2)`, which
    /// rotordynamics calls the undamped natural frequency (ROSS's `wn`).
    pub undamped_rad_s: Vec<f64>,
    /// `Im lambda` (rad/s): the damped natural frequency (ROSS's `wd`).
    pub damped_rad_s: Vec<f64>,
    /// `-Re lambda / |lambda|`.
    pub damping_ratios: Vec<f64>,
    /// `-2 pi Re lambda / Im lambda`.
    pub log_decrements: Vec<f64>,
    /// How they were found and how accurate they are.
    pub accuracy: EigenAccuracy,
}

impl ModalResult {
    /// The oscillating modes' natural frequencies, ascending damped frequency.
    pub fn natural_frequencies(&self) -> NaturalFrequencies {
        NaturalFrequencies {
            undamped_rad_s: self.modes.iter().map(|m| m.eigenvalue.norm()).collect(),
            damped_rad_s: self.modes.iter().map(|m| m.frequency_rad_s).collect(),
            damping_ratios: self.modes.iter().map(|m| m.damping_ratio).collect(),
            log_decrements: self.modes.iter().map(Mode::log_decrement).collect(),
            accuracy: self.accuracy.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: the written-out `f += eta p` (complex times real: each part
    // times p, then the sum), entry by entry: the AVX mapping gives it to
    // the bit, odd and even lengths.
    #[test]
    fn real_multiple_is_the_written_out_sum_to_the_bit() {
        let mut seed = 9u64;
        let mut rnd = || super::super::band::tests::rnd(&mut seed);
        for n in [1, 2, 7, 30] {
            let p: Vec<f64> = (0..n).map(|_| rnd()).collect();
            let f0: Vec<c64> = (0..n).map(|_| c64::new(rnd(), rnd())).collect();
            let eta = c64::new(rnd(), rnd());
            let mut expected = f0.clone();
            for (f, &q) in expected.iter_mut().zip(&p) {
                *f += eta * q;
            }
            let mut got = f0;
            add_real_multiple(&mut got, eta, &p);
            for (g, e) in got.iter().zip(&expected) {
                assert_eq!(
                    (g.re.to_bits(), g.im.to_bits()),
                    (e.re.to_bits(), e.im.to_bits())
                );
            }
        }
    }
}
