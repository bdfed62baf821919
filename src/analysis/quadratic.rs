//! The full model's eigenproblem at one speed, and the refinement of
//! eigenvalue estimates on it.
//!
//! With the dampers' electromagnet forces `f` as unknowns beside the DOFs
//! `q` (one per damper axis, `f' = w_RL (k_EM u - f)`, force `-(k_m u + f)`
//! on the support), the free vibration `xi e^{lambda t}` of the whole model
//! solves the quadratic eigenproblem
//!
//! `T(lambda) xi = (lambda^2 M_a + lambda C_a + K_a) xi = 0`, with
//! `M_a = [M 0; 0 0]`, `C_a = [C + Omega G + dC(Omega) 0; 0 I]`,
//! `K_a = [K + dK(Omega) + k_m E E^T  E; -w_RL k_EM E^T  w_RL I]`,
//!
//! whose eigenvalues are exactly those of the first-order form with the
//! electromagnet states. It is stored sparse, ordered for a narrow band, and
//! each estimate is refined by two-sided inverse iteration with a band LU of
//! `T(sigma)` and a Petrov-Galerkin projection onto the iterated right and
//! left vectors (the two-sided Rayleigh functional, cubically convergent for
//! a simple eigenvalue); estimates that lie close together are refined as one
//! cluster, which keeps both vectors of a double eigenvalue (a symmetric
//! rotor at rest).

use super::band::{reverse_cuthill_mckee, BandLu, Ordering};
use super::banded::has_avx;
use super::LinearSystem;
use crate::model::SystemMatrices;
use faer::{c64, Mat};

/// Speed-independent sparse form of the assembled matrices, with a band ordering.
#[derive(Debug, Clone)]
pub struct SparseModel {
    /// Number of DOFs.
    pub n: usize,
    /// Nonzero entries `(row, column, [M, C, G, K])`, row-major, merged.
    pub entries: Vec<(usize, usize, [f64; 4])>,
    /// Band ordering of the DOFs (links to support masses included).
    pub ordering: Ordering,
}

impl SparseModel {
    /// From dense matrices; `extra` are further index pairs that will carry
    /// entries (speed-dependent links) and must stay inside the band.
    pub fn new(m: &SystemMatrices, extra: &[(usize, usize)]) -> Self {
        let n = m.M.nrows();
        // read column by column, as the dense matrices are stored (row by
        // row, every entry was a cache miss: 19 MB at 776 DOFs), each row's
        // entries gathered in ascending column: the row-major list
        let mut rows: Vec<Vec<(usize, [f64; 4])>> = vec![Vec::new(); n];
        for j in 0..n {
            let cols = [&m.M, &m.C, &m.G, &m.K].map(|a| a.col_as_slice(j));
            for (i, row) in rows.iter_mut().enumerate() {
                let v = [cols[0][i], cols[1][i], cols[2][i], cols[3][i]];
                if v.iter().any(|&x| x != 0.0) {
                    row.push((j, v));
                }
            }
        }
        let entries: Vec<(usize, usize, [f64; 4])> = rows
            .into_iter()
            .enumerate()
            .flat_map(|(i, row)| row.into_iter().map(move |(j, v)| (i, j, v)))
            .collect();
        let mut adj = vec![Vec::new(); n];
        for &(i, j) in entries
            .iter()
            .map(|(i, j, _)| (*i, *j))
            .collect::<Vec<_>>()
            .iter()
            .chain(extra)
        {
            if i != j {
                adj[i].push(j);
                adj[j].push(i);
            }
        }
        for a in &mut adj {
            a.sort_unstable();
            a.dedup();
        }
        SparseModel {
            n,
            entries,
            ordering: reverse_cuthill_mckee(&adj),
        }
    }

    /// No entries, of no DOFs: the place of the sparse model in a system
    /// made without it ([`super::LinearSystem::harmonic_solves_only`]).
    pub fn empty() -> Self {
        SparseModel {
            n: 0,
            entries: Vec::new(),
            ordering: Ordering::from_order(Vec::new()),
        }
    }

    /// The sparse form of a model's assembled matrices, the band ordering
    /// kept for its speed-dependent links.
    pub fn of_model(model: &crate::model::Model, m: &SystemMatrices) -> Self {
        let pairs: Vec<(usize, usize)> =
            model.speed_delta(0.0).iter().map(|e| (e.0, e.1)).collect();
        Self::new(m, &pairs)
    }

    /// `A B` for the dense n x m matrix `B` and the sparse matrix `which`.
    pub fn times(&self, which: Part, b: &Mat<f64>) -> Mat<f64> {
        let mut out = Mat::<f64>::zeros(self.n, b.ncols());
        for &(i, j, v) in &self.entries {
            let (a, transposed) = match which {
                Part::Mass => (v[0], 0.0),
                Part::Damping => (v[1], 0.0),
                Part::Gyroscopic => (v[2], 0.0),
                Part::Stiffness => (v[3], 0.0),
                Part::SymmetricStiffness => (0.5 * v[3], 0.5 * v[3]),
                Part::SkewStiffness => (0.5 * v[3], -0.5 * v[3]),
            };
            if a == 0.0 {
                continue;
            }
            for c in 0..b.ncols() {
                out[(i, c)] += a * b[(j, c)];
            }
            if transposed != 0.0 {
                for c in 0..b.ncols() {
                    out[(j, c)] += transposed * b[(i, c)];
                }
            }
        }
        out
    }
}

/// Which assembled matrix [`SparseModel::times`] applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// M.
    Mass,
    /// C.
    Damping,
    /// G (per unit spin speed).
    Gyroscopic,
    /// K.
    Stiffness,
    /// (K + K^T) / 2.
    SymmetricStiffness,
    /// (K - K^T) / 2: cross-coupled bearings and seals.
    SkewStiffness,
}

/// Which eigen-solutions a pencil holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Every one: the whole model.
    All,
    /// Of an isotropic rotor, the forward-whirling ones: `y = -i x` on
    /// translations, `theta_x = i theta_y` (and their conjugates).
    Forward,
    /// Of an isotropic rotor, the backward-whirling ones (conjugate factors).
    Backward,
}

/// The quadratic eigenproblem of a system at one speed, sparse and ordered.
///
/// For an isotropic rotor (same coefficients in both planes, cross terms
/// only skew) every eigenvector whirls purely forward or purely backward:
/// with the y-z plane's unknowns `t` times their x-z partners, the x-z
/// equations alone carry each family in half the unknowns, a quarter of the
/// band LU's cost (the harmonic solver's half system, here for free
/// vibration).
#[derive(Debug, Clone)]
pub struct Pencil {
    /// Number of unknowns.
    pub dim: usize,
    /// How many of them are DOFs (the rest are electromagnet states).
    pub dofs: usize,
    /// The solutions it holds.
    pub family: Family,
    /// Band ordering of the unknowns (states next to their support DOFs).
    pub ordering: Ordering,
    /// Sub- and super-diagonals in that ordering.
    pub bands: (usize, usize),
    /// Entries `(row, column, m, c, k)` in the band ordering (repeated
    /// positions add up): `T(lambda)[row, column] += lambda^2 m + lambda c + k`.
    pub entries: Vec<(usize, usize, c64, c64, c64)>,
    /// Largest absolute entry of `M_a`, `C_a`, `K_a` (for backward errors).
    pub norms: [f64; 3],
    /// Per unknown (before ordering): its index among the full model's
    /// DOFs and states, and the partner it stands for with its factor.
    expand: Vec<(usize, Option<(usize, c64)>)>,
    /// Length of a full vector: DOFs plus states.
    full_len: usize,
    /// Number of full DOFs.
    full_dofs: usize,
}

/// What a full DOF or state is in a pencil: its own unknown, a partner of
/// one (times a factor), or left out.
#[derive(Debug, Clone, Copy)]
enum Role {
    Own(usize),
    Partner(usize, c64),
}

impl Pencil {
    /// The pencil of `sys` at shaft speed `omega` (rad/s) for `family`
    /// ([`Family::All`] unless the system's harmonic solver found it isotropic).
    pub fn new(sys: &LinearSystem, sparse: &SparseModel, omega_rad_s: f64, family: Family) -> Self {
        let n = sparse.n;
        let dampers = sys.damper_impedances(omega_rad_s);
        let full_len = n + 2 * dampers.len();
        let (roles, order, expand) = layout(sys, sparse, family, &dampers);
        let dim = expand.len();
        let dofs = expand.iter().filter(|e| e.0 < n).count();
        let ordering = Ordering::from_order(order);
        let pos = &ordering.position;
        let mut entries = Vec::with_capacity(sparse.entries.len() + 8 * dampers.len());
        let add = |i: usize, j: usize, v: [f64; 3], entries: &mut Vec<_>| {
            let Role::Own(a) = roles[i] else { return };
            let (b, t) = match roles[j] {
                Role::Own(b) => (b, c64::new(1.0, 0.0)),
                Role::Partner(b, t) => (b, t),
            };
            entries.push((pos[a], pos[b], t * v[0], t * v[1], t * v[2]));
        };
        for &(i, j, v) in &sparse.entries {
            add(i, j, [v[0], v[1] + omega_rad_s * v[2], v[3]], &mut entries);
        }
        for (i, j, dk, dc) in sys.model.speed_delta(omega_rad_s) {
            add(i, j, [0.0, dc, dk], &mut entries);
        }
        for (d, (x, z)) in dampers.iter().enumerate() {
            for a in 0..2 {
                let (u, f) = (x + a, n + 2 * d + a);
                add(u, u, [0.0, 0.0, z.k_m_n_per_m], &mut entries);
                add(u, f, [0.0, 0.0, 1.0], &mut entries);
                add(
                    f,
                    u,
                    [0.0, 0.0, -z.w_rl_rad_s * z.k_em_n_per_m],
                    &mut entries,
                );
                add(f, f, [0.0, 1.0, z.w_rl_rad_s], &mut entries);
            }
        }
        let (mut kl, mut ku) = (0, 0);
        for &(i, j, ..) in &entries {
            if i > j {
                kl = kl.max(i - j);
            } else {
                ku = ku.max(j - i);
            }
        }
        let entries = merged(entries, dim, (kl, ku));
        let mut norms = [0.0f64; 3];
        for &(_, _, m, c, k) in &entries {
            norms[0] = norms[0].max(m.norm());
            norms[1] = norms[1].max(c.norm());
            norms[2] = norms[2].max(k.norm());
        }
        Pencil {
            dim,
            dofs,
            family,
            ordering,
            bands: (kl, ku),
            entries,
            norms,
            expand,
            full_len,
            full_dofs: n,
        }
    }

    /// A full vector (DOFs then states, model order) as this pencil's
    /// unknowns in band order: for a half pencil its projection on the family.
    pub fn from_full(&self, full: &[c64]) -> Vec<c64> {
        let mut v = vec![c64::new(0.0, 0.0); self.dim];
        for (l, &(own, partner)) in self.expand.iter().enumerate() {
            v[self.ordering.position[l]] = match partner {
                None => full[own],
                Some((p, t)) => (full[own] + t.conj() * full[p]) * 0.5,
            };
        }
        v
    }

    /// This pencil's vector as a full one (DOFs then states, model order).
    pub fn to_full(&self, v: &[c64]) -> Vec<c64> {
        let mut full = vec![c64::new(0.0, 0.0); self.full_len];
        for (l, &(own, partner)) in self.expand.iter().enumerate() {
            let x = v[self.ordering.position[l]];
            full[own] = x;
            if let Some((p, t)) = partner {
                full[p] = t * x;
            }
        }
        full
    }

    /// Number of the full model's DOFs.
    pub fn dofs_full(&self) -> usize {
        self.full_dofs
    }

    /// The DOF part of this pencil's vector, in model order.
    pub fn dof_part(&self, v: &[c64]) -> Vec<c64> {
        let mut full = self.to_full(v);
        full.truncate(self.full_dofs);
        full
    }

    /// Of a full vector's norm squared, the part this pencil's family holds
    /// (1 for [`Family::All`]).
    pub fn family_fraction(&self, full: &[c64]) -> f64 {
        if self.family == Family::All {
            return 1.0;
        }
        let total: f64 = full.iter().map(|v| v.norm_sqr()).sum();
        // each unknown stands for itself and its partner, |t| = 1
        let held: f64 = 2.0
            * self
                .from_full(full)
                .iter()
                .map(|v| v.norm_sqr())
                .sum::<f64>();
        held / total.max(f64::MIN_POSITIVE)
    }

    /// `out = T(lambda) x` (`derivative`: `T'(lambda) x`).
    pub fn apply(&self, lambda: c64, x: &[c64], out: &mut [c64], derivative: bool) {
        self.apply_side(lambda, x, out, derivative, false);
    }

    /// `out = T(lambda)^H y` (`derivative`: `T'(lambda)^H y`).
    pub fn apply_adjoint(&self, lambda: c64, y: &[c64], out: &mut [c64], derivative: bool) {
        self.apply_side(lambda, y, out, derivative, true);
    }

    /// An entry of `T(lambda)` (`derivative`: of `T'(lambda)`), `l2` = lambda^2.
    #[inline]
    fn entry_value(lambda: c64, l2: c64, (m, c, k): (c64, c64, c64), derivative: bool) -> c64 {
        if derivative {
            lambda * 2.0 * m + c
        } else {
            l2 * m + lambda * c + k
        }
    }

    fn apply_side(&self, lambda: c64, x: &[c64], out: &mut [c64], derivative: bool, adjoint: bool) {
        out.fill(c64::new(0.0, 0.0));
        let l2 = lambda * lambda;
        if !adjoint {
            #[cfg(target_arch = "x86_64")]
            if has_avx() {
                // SAFETY: the CPU has AVX
                unsafe { kernels::apply_avx(&self.entries, lambda, l2, x, out, derivative) };
                return;
            }
        }
        for &(i, j, m, c, k) in &self.entries {
            let t = Self::entry_value(lambda, l2, (m, c, k), derivative);
            if adjoint {
                out[j] += t.conj() * x[i];
            } else {
                out[i] += t * x[j];
            }
        }
    }

    /// `T(lambda) x` into `out.0` and `T(lambda)^H y` into `out.1` in one
    /// pass (`derivative`: `T'(lambda)`), each summed in the order of
    /// [`Pencil::apply`] and [`Pencil::apply_adjoint`].
    fn apply_both(
        &self,
        lambda: c64,
        (x, y): (&[c64], &[c64]),
        (ox, oy): (&mut [c64], &mut [c64]),
        derivative: bool,
    ) {
        ox.fill(c64::new(0.0, 0.0));
        oy.fill(c64::new(0.0, 0.0));
        let l2 = lambda * lambda;
        #[cfg(target_arch = "x86_64")]
        if has_avx() {
            // SAFETY: the CPU has AVX
            unsafe {
                kernels::apply_both_avx(&self.entries, lambda, l2, (x, y), (ox, oy), derivative)
            };
            return;
        }
        for &(i, j, m, c, k) in &self.entries {
            let t = Self::entry_value(lambda, l2, (m, c, k), derivative);
            ox[i] += t * x[j];
            oy[j] += t.conj() * y[i];
        }
    }

    /// Assemble `T(sigma)` into `lu` and factorise it; the pivot ratio.
    pub fn factor_at(&self, sigma: c64, lu: &mut BandLu) -> f64 {
        lu.clear();
        let s2 = sigma * sigma;
        for &(i, j, m, c, k) in &self.entries {
            lu.add(i, j, s2 * m + sigma * c + k);
        }
        lu.factor()
    }

    /// A band LU workspace of this pencil's shape.
    pub fn workspace(&self) -> BandLu {
        BandLu::new(self.dim, self.bands.0, self.bands.1)
    }

    /// The k x k projections `Y^H A X` of `M_a`, `C_a`, `K_a`.
    fn project(&self, y: &[Vec<c64>], x: &[Vec<c64>]) -> [Mat<c64>; 3] {
        let k = x.len();
        let zero = c64::new(0.0, 0.0);
        // each sum over the entries in their order, as the matrices' own
        // entries would take them
        let mut sums = vec![[zero; 3]; k * k];
        if has_avx() {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX
            unsafe {
                kernels::project_avx(&self.entries, y, x, &mut sums)
            };
        } else {
            for &(i, j, m, c, kk) in &self.entries {
                for a in 0..k {
                    let ya = y[a][i].conj();
                    for b in 0..k {
                        let p = ya * x[b][j];
                        let s = &mut sums[a * k + b];
                        s[0] += p * m;
                        s[1] += p * c;
                        s[2] += p * kk;
                    }
                }
            }
        }
        [0, 1, 2].map(|w| Mat::<c64>::from_fn(k, k, |a, b| sums[a * k + b][w]))
    }

    /// Backward error of the pair: `||T(lambda) x|| / (||x|| (|lambda|^2 |M| + |lambda| |C| + |K|))`.
    pub fn backward_error(&self, lambda: c64, x: &[c64]) -> f64 {
        let mut r = vec![c64::new(0.0, 0.0); self.dim];
        self.apply(lambda, x, &mut r, false);
        let a = lambda.norm();
        norm(&r)
            / (norm(x) * (a * a * self.norms[0] + a * self.norms[1] + self.norms[2]))
                .max(f64::MIN_POSITIVE)
    }
}

type Entry = (usize, usize, c64, c64, c64);

/// The entries with repeated positions added up (a half pencil folds each
/// partner column onto its own: the gyroscopic and cross terms land where
/// the plane's own terms are), row by row, columns ascending: each pass
/// over them then touches every position once.
fn merged(entries: Vec<Entry>, dim: usize, (kl, ku): (usize, usize)) -> Vec<Entry> {
    let width = kl + ku + 1;
    let zero = c64::new(0.0, 0.0);
    let mut slot = vec![usize::MAX; dim * width];
    let mut sums: Vec<Entry> = Vec::with_capacity(entries.len());
    for (i, j, m, c, k) in entries {
        let at = i * width + j + kl - i;
        if slot[at] == usize::MAX {
            slot[at] = sums.len();
            sums.push((i, j, zero, zero, zero));
        }
        let e = &mut sums[slot[at]];
        e.2 += m;
        e.3 += c;
        e.4 += k;
    }
    slot.into_iter()
        .filter(|&s| s != usize::MAX)
        .map(|s| sums[s])
        .collect()
}

type Layout = (Vec<Role>, Vec<usize>, Vec<(usize, Option<(usize, c64)>)>);

/// The roles of the full DOFs and states in a pencil of `family`, the band
/// order of its unknowns, and what each unknown expands to. States go
/// right after their support's DOF.
fn layout(
    sys: &LinearSystem,
    sparse: &SparseModel,
    family: Family,
    dampers: &[(usize, crate::damper::Impedance)],
) -> Layout {
    let n = sparse.n;
    let one = c64::new(1.0, 0.0);
    let half = match (&sys.harmonic, family) {
        (_, Family::All) => None,
        (super::unbalance::HarmonicSolver::Isotropic(h), _) => Some(h),
        _ => panic!("a half pencil needs an isotropic system"),
    };
    let Some(h) = half else {
        let roles = (0..n + 2 * dampers.len()).map(Role::Own).collect();
        let expand = (0..n + 2 * dampers.len()).map(|i| (i, None)).collect();
        let mut order = Vec::with_capacity(n + 2 * dampers.len());
        for &old in &sparse.ordering.order {
            order.push(old);
            if let Some(d) = dampers.iter().position(|(x, _)| old == *x || old == x + 1) {
                order.push(n + 2 * d + (old - dampers[d].0));
            }
        }
        return (roles, order, expand);
    };
    let factor = |t: c64| {
        if family == Family::Forward {
            t
        } else {
            t.conj()
        }
    };
    let mut roles = vec![Role::Own(usize::MAX); n + 2 * dampers.len()];
    let mut expand = Vec::with_capacity(h.u_dofs.len() + dampers.len());
    for (l, (&u, &p)) in h.u_dofs.iter().zip(&h.partners).enumerate() {
        roles[u] = Role::Own(l);
        roles[p] = Role::Partner(l, factor(h.factors[l]));
        expand.push((u, Some((p, factor(h.factors[l])))));
    }
    let mut order = Vec::with_capacity(expand.len() + dampers.len());
    for (l, &u) in h.u_dofs.iter().enumerate() {
        order.push(l);
        if let Some(d) = dampers.iter().position(|(x, _)| u == *x) {
            let s = expand.len();
            let t = factor(h.factors[l]);
            roles[n + 2 * d] = Role::Own(s);
            roles[n + 2 * d + 1] = Role::Partner(s, t);
            expand.push((n + 2 * d, Some((n + 2 * d + 1, t))));
            order.push(s);
        }
    }
    debug_assert!(roles.iter().all(|r| !matches!(r, Role::Own(usize::MAX))));
    let _ = one;
    (roles, order, expand)
}

fn norm(x: &[c64]) -> f64 {
    x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt()
}

fn dot(a: &[c64], b: &[c64]) -> c64 {
    a.iter().zip(b).map(|(x, y)| x.conj() * y).sum()
}

/// Orthonormalise the columns in place (modified Gram-Schmidt, twice);
/// `false` when one of them depends on the others.
fn orthonormalise(cols: &mut [Vec<c64>]) -> bool {
    for k in 0..cols.len() {
        let before = norm(&cols[k]);
        for _ in 0..2 {
            for j in 0..k {
                let (done, rest) = cols.split_at_mut(k);
                let p = dot(&done[j], &rest[0]);
                for (v, q) in rest[0].iter_mut().zip(&done[j]) {
                    *v -= p * q;
                }
            }
        }
        let after = norm(&cols[k]);
        if !(after > 1e-10 * before) {
            return false;
        }
        for v in &mut cols[k] {
            *v /= after;
        }
    }
    true
}

/// Orthonormalise `cols` (twice); whether the last one kept more than `drop`
/// of its norm (the others are assumed orthonormal already).
fn independent(cols: &mut [Vec<c64>], drop: f64) -> bool {
    let k = cols.len() - 1;
    let before = norm(&cols[k]);
    let (done, rest) = cols.split_at_mut(k);
    for _ in 0..2 {
        for q in done.iter() {
            let p = dot(q, &rest[0]);
            rest[0].iter_mut().zip(q).for_each(|(v, e)| *v -= p * e);
        }
    }
    let after = norm(&rest[0]);
    if after > 0.0 {
        rest[0].iter_mut().for_each(|v| *v /= after);
    }
    after > drop * before
}

/// A deterministic start vector for left iterations, different per column.
fn generic(dim: usize, column: usize) -> Vec<c64> {
    let mut seed = 0x9e37_79b9_7f4a_7c15u64 ^ (column as u64).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    (0..dim)
        .map(|_| {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let a = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let b = (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            c64::new(1.0 + a, b)
        })
        .collect()
}

/// An eigenpair of the full model.
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// Eigenvalue (1/s).
    pub lambda: c64,
    /// Right eigenvector in the pencil's band ordering, unit 2-norm.
    pub vector: Vec<c64>,
    /// The last correction of the eigenvalue, relative to |lambda|: with
    /// the iteration's cubic convergence, a bound on its error.
    pub last_correction: f64,
    /// Relative backward error ([`Pencil::backward_error`]).
    pub backward_error: f64,
    /// How far the estimate was from the refined eigenvalue, relative.
    pub estimate_shift: f64,
}

/// Why a refinement failed.
#[derive(Debug, Clone, PartialEq)]
pub enum RefineFailure {
    /// Two or more estimates of a cluster led to the same eigenvector.
    Dependent,
    /// The corrections did not fall to the tolerance.
    NotConverged {
        /// The last relative correction.
        last_correction: f64,
    },
}

/// Relative correction below which a refinement has converged.
pub const CONVERGED: f64 = 1e-12;
/// Largest accepted relative correction when the iteration stalls at the
/// round-off of a stiff model (its residual cannot fall below eps |K| |x|).
pub const ACCEPTED: f64 = 1e-9;
/// A relative backward error ([`Pencil::backward_error`]) at which a pair
/// is exact for the model perturbed at round-off (a few eps): further steps
/// only scatter the eigenvalue within its condition number times eps, as
/// the stiff low modes of a finely meshed shaft do (1e-11 to 1e-10), so a
/// correction up to [`ACCEPTED`] ends the iteration there.
pub const ROUND_OFF: f64 = 1e-15;
const MAX_ITERATIONS: usize = 8;

/// Roots nearest `sigma` of the k x k quadratic `lambda^2 A + lambda B + C`,
/// one per column, with their right vectors: for k = 1 the stable
/// quadratic formula; otherwise the companion form of `nu = 1 / (lambda - s)`
/// about a point `s` a little off `sigma` (so that `Q(s)` is regular even
/// when `sigma` is an eigenvalue to round-off, and `A` may be singular, as
/// it is for electromagnet states: their spurious roots go to `nu = 0`),
/// the k roots nearest `sigma`.
fn projected_roots(p: &[Mat<c64>; 3], sigma: c64) -> Option<Vec<(c64, Vec<c64>)>> {
    let k = p[0].nrows();
    if k == 1 {
        let (a, b, c) = (p[0][(0, 0)], p[1][(0, 0)], p[2][(0, 0)]);
        let one = c64::new(1.0, 0.0);
        let roots = if a.norm() == 0.0 {
            vec![-c / b]
        } else {
            let disc = (b * b - 4.0 * a * c).sqrt();
            let q = if (b.conj() * disc).re >= 0.0 {
                -(b + disc) * 0.5
            } else {
                -(b - disc) * 0.5
            };
            let mut r = vec![q / a];
            if q.norm() > 0.0 {
                r.push(c / q);
            }
            r
        };
        let best = roots
            .into_iter()
            .filter(|r| r.re.is_finite() && r.im.is_finite())
            .min_by(|x, y| (x - sigma).norm().total_cmp(&(y - sigma).norm()))?;
        return Some(vec![(best, vec![one])]);
    }
    let s = sigma + c64::new(0.6, 0.8) * (1e-3 * sigma.norm().max(1.0));
    // Q(s + tau) = tau^2 A + tau (B + 2 s A) + Q(s); with nu = 1 / tau and
    // Q(s)^-1: nu^2 I + nu A1 + A0 = 0
    let q_s = Mat::<c64>::from_fn(k, k, |i, j| {
        s * s * p[0][(i, j)] + s * p[1][(i, j)] + p[2][(i, j)]
    });
    let b1 = Mat::<c64>::from_fn(k, k, |i, j| p[1][(i, j)] + 2.0 * s * p[0][(i, j)]);
    use faer::linalg::solvers::Solve;
    let lu = q_s.partial_piv_lu();
    let a1 = lu.solve(&b1);
    let a0 = lu.solve(&p[0]);
    let mut comp = Mat::<c64>::zeros(2 * k, 2 * k);
    for i in 0..k {
        comp[(i, k + i)] = c64::new(1.0, 0.0);
        for j in 0..k {
            comp[(k + i, j)] = -a0[(i, j)];
            comp[(k + i, k + j)] = -a1[(i, j)];
        }
    }
    let eig = comp.eigen().ok()?;
    let (nu, u) = (eig.S(), eig.U());
    let mut roots: Vec<(c64, usize)> = (0..2 * k)
        .filter(|&c| nu[c].norm() > 0.0)
        .map(|c| (s + 1.0 / nu[c], c))
        .filter(|(l, _)| l.re.is_finite() && l.im.is_finite())
        .collect();
    if roots.len() < k {
        return None;
    }
    roots.sort_by(|x, y| {
        (x.0 - sigma)
            .norm()
            .total_cmp(&(y.0 - sigma).norm())
            .then(x.1.cmp(&y.1))
    });
    Some(
        roots
            .into_iter()
            .take(k)
            .map(|(l, c)| (l, (0..k).map(|i| u[(i, c)]).collect()))
            .collect(),
    )
}

/// Refine the estimates `mu` (one cluster: they share each shift) with
/// start vectors `x0` (band ordering) on the full model. For real
/// estimates (`real`, with real `x0`) the iteration stays real.
///
/// One step on every column of the right and the left vectors (column `c`
/// of each with the same shift): with no `shift`, inverse iteration
/// `T(sigma)^-1 T'(sigma) x` (and `T(sigma)^-H T'(sigma)^H y`) with the LU
/// just made; with the current eigenvalue estimates, the residual step
/// `x - T(sigma)^-1 T(lambda_c) x` that reuses it. Both sides come from one
/// pass over the entries.
fn inverse_steps(
    pencil: &Pencil,
    lu: &BandLu,
    (x, y): (&mut [Vec<c64>], &mut [Vec<c64>]),
    sigma: c64,
    shift: Option<&[c64]>,
    (tx, ty): (&mut [c64], &mut [c64]),
) {
    for (c, (xc, yc)) in x.iter_mut().zip(y.iter_mut()).enumerate() {
        let lambda = shift.map_or(sigma, |l| l[c]);
        pencil.apply_both(lambda, (xc, yc), (tx, ty), shift.is_none());
        lu.solve_pair(tx, ty);
        if shift.is_none() {
            xc.copy_from_slice(tx);
            yc.copy_from_slice(ty);
        } else {
            xc.iter_mut().zip(tx.iter()).for_each(|(v, d)| *v -= d);
            yc.iter_mut().zip(ty.iter()).for_each(|(v, d)| *v -= d);
        }
    }
}

/// Steps alternate: inverse iteration with a fresh LU of `T(sigma)` at the
/// current values, then a residual inverse iteration `x - T(sigma)^-1
/// T(lambda) x` with the same LU (Neumaier), whose change certifies a good
/// estimate without a second factorisation; each step ends with the
/// two-sided projection.
pub fn refine_cluster(
    pencil: &Pencil,
    lu: &mut BandLu,
    mu: &[c64],
    x0: &[Vec<c64>],
    real: bool,
) -> Result<Vec<Refined>, RefineFailure> {
    let k = mu.len();
    let dim = pencil.dim;
    let start = |c: usize| -> Vec<c64> {
        let mut v = generic(dim, c);
        if real {
            v.iter_mut().for_each(|z| z.im = 0.0);
        }
        v
    };
    let mut y: Vec<Vec<c64>> = (0..k).map(start).collect();
    // starts that are nearly parallel (a near-double eigenvalue's vectors
    // from a non-normal reduced matrix can be) would collapse under inverse
    // iteration: each that keeps under 1e-3 of its norm is replaced by a
    // generic vector, which the iteration pulls into the cluster's space
    let mut x: Vec<Vec<c64>> = Vec::with_capacity(k);
    for (c, v) in x0.iter().enumerate() {
        let mut cand = x.clone();
        cand.push(v.clone());
        if !independent(&mut cand, 1e-3) {
            cand = x.clone();
            cand.push(start(k + c));
            independent(&mut cand, 0.0);
        }
        x = cand;
    }
    let mut current: Vec<c64> = mu.to_vec();
    let (mut tmp, mut r) = (vec![c64::new(0.0, 0.0); dim], vec![c64::new(0.0, 0.0); dim]);
    let mut last = f64::INFINITY;
    let mut sigma = c64::new(0.0, 0.0);
    for it in 0..MAX_ITERATIONS {
        let fresh = it % 2 == 0;
        if fresh {
            sigma = current.iter().sum::<c64>() / k as f64;
            if !(pencil.factor_at(sigma, lu) > 1e-300) {
                // on an eigenvalue to round-off: a tiny move makes T(sigma) solvable
                sigma *= 1.0 + 1e-13;
                pencil.factor_at(sigma, lu);
            }
        }
        let shift = if fresh {
            None
        } else {
            Some(current.as_slice())
        };
        inverse_steps(
            pencil,
            lu,
            (&mut x, &mut y),
            sigma,
            shift,
            (&mut tmp, &mut r),
        );
        if !orthonormalise(&mut x) {
            return Err(RefineFailure::Dependent);
        }
        if !orthonormalise(&mut y) {
            y = (k..2 * k).map(start).collect();
            orthonormalise(&mut y);
        }
        let p = pencil.project(&y, &x);
        let Some(roots) = projected_roots(&p, sigma) else {
            return Err(RefineFailure::NotConverged {
                last_correction: last,
            });
        };
        let (next, vecs) = matched(roots, &current, &x);
        let change = (0..k)
            .map(|s| (next[s] - current[s]).norm() / next[s].norm().max(f64::MIN_POSITIVE))
            .fold(0.0, f64::max);
        current = next;
        let stalled = it >= 3 && change >= 0.5 * last;
        last = change;
        if it == 0 || change > ACCEPTED {
            x = vecs;
            continue;
        }
        let errors: Vec<f64> = (0..k)
            .map(|s| pencil.backward_error(current[s], &vecs[s]))
            .collect();
        let at_round_off = errors.iter().all(|&e| e <= ROUND_OFF);
        if change <= CONVERGED || stalled || at_round_off {
            let mut check = vecs.clone();
            if k > 1 && !orthonormalise(&mut check) {
                return Err(RefineFailure::Dependent);
            }
            return Ok((0..k)
                .map(|s| Refined {
                    lambda: current[s],
                    backward_error: errors[s],
                    vector: vecs[s].clone(),
                    last_correction: change,
                    estimate_shift: (current[s] - mu[s]).norm() / current[s].norm(),
                })
                .collect());
        }
        x = vecs;
    }
    Err(RefineFailure::NotConverged {
        last_correction: last,
    })
}

/// Each projected root matched to the nearest previous value (a cluster
/// keeps its order), with its vector `X z` normalised.
fn matched(
    roots: Vec<(c64, Vec<c64>)>,
    previous: &[c64],
    x: &[Vec<c64>],
) -> (Vec<c64>, Vec<Vec<c64>>) {
    let k = previous.len();
    let dim = x[0].len();
    let mut next = vec![c64::new(0.0, 0.0); k];
    let mut vecs = vec![Vec::new(); k];
    let mut used = vec![false; k];
    for (lam, z) in roots {
        let slot = (0..k)
            .filter(|&s| !used[s])
            .min_by(|&a, &b| {
                (previous[a] - lam)
                    .norm_sqr()
                    .total_cmp(&(previous[b] - lam).norm_sqr())
            })
            .expect("k roots for k slots");
        used[slot] = true;
        next[slot] = lam;
        let mut v = vec![c64::new(0.0, 0.0); dim];
        for (b, zb) in z.iter().enumerate() {
            for (vi, xi) in v.iter_mut().zip(&x[b]) {
                *vi += zb * xi;
            }
        }
        let nv = norm(&v);
        for vi in &mut v {
            *vi /= nv;
        }
        vecs[slot] = v;
    }
    (next, vecs)
}

/// The pencil's passes over its entries with AVX: each complex product as
/// `addsub([a.re, a.re] b, [a.im, a.im] [b.im, b.re])` (the products of
/// `a b` each rounded once and summed in its order, never fused; `conj`
/// by flipping a sign, exactly), two products a step, every sum in the
/// order of the plain loops: the same bits.
#[cfg(target_arch = "x86_64")]
mod kernels {
    use faer::c64;
    use std::arch::x86_64::*;

    type Entry = super::Entry;

    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn load(z: &c64) -> __m128d {
        // SAFETY: c64 is `repr(C)` (re, im), two f64
        unsafe { _mm_loadu_pd((z as *const c64).cast::<f64>()) }
    }

    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn store(z: &mut c64, v: __m128d) {
        // SAFETY: as in `load`
        unsafe { _mm_storeu_pd((z as *mut c64).cast::<f64>(), v) }
    }

    /// `[a b_lo, a' b_hi]` for `a4 = [a, a']` broadcast as `re4 = [a.re,
    /// a.re, a'.re, a'.re]`, `im4 = [a.im, a.im, a'.im, a'.im]`.
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn mul2(re4: __m256d, im4: __m256d, b: __m256d) -> __m256d {
        let swapped = _mm256_permute_pd(b, 0b0101);
        _mm256_addsub_pd(_mm256_mul_pd(re4, b), _mm256_mul_pd(im4, swapped))
    }

    /// `a b` for 128-bit `a`, `b`.
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn mul1(a: __m128d, b: __m128d) -> __m128d {
        let re = _mm_movedup_pd(a);
        let im = _mm_permute_pd(a, 0b11);
        let swapped = _mm_permute_pd(b, 0b01);
        _mm_addsub_pd(_mm_mul_pd(re, b), _mm_mul_pd(im, swapped))
    }

    /// [`super::Pencil::entry_value`]: `(l2 m + lambda c) + k`, or
    /// `(2 lambda) m + c` for the derivative (`two_lambda` = `lambda * 2.0`).
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn value(
        (l2_lambda_re, l2_lambda_im): (__m256d, __m256d),
        two_lambda: __m128d,
        (m, c, k): (&c64, &c64, &c64),
        derivative: bool,
    ) -> __m128d {
        unsafe {
            if derivative {
                _mm_add_pd(mul1(two_lambda, load(m)), load(c))
            } else {
                let mc = _mm256_set_m128d(load(c), load(m));
                let p = mul2(l2_lambda_re, l2_lambda_im, mc);
                let sum = _mm_add_pd(_mm256_castpd256_pd128(p), _mm256_extractf128_pd(p, 1));
                _mm_add_pd(sum, load(k))
            }
        }
    }

    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn broadcasts(lambda: c64, l2: c64) -> ((__m256d, __m256d), __m128d) {
        let two = lambda * 2.0;
        (
            (
                _mm256_setr_pd(l2.re, l2.re, lambda.re, lambda.re),
                _mm256_setr_pd(l2.im, l2.im, lambda.im, lambda.im),
            ),
            _mm_setr_pd(two.re, two.im),
        )
    }

    /// `out[i] += t x[j]` over the entries (`out` zeroed by the caller).
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn apply_avx(
        entries: &[Entry],
        lambda: c64,
        l2: c64,
        x: &[c64],
        out: &mut [c64],
        derivative: bool,
    ) {
        let (ll, two) = unsafe { broadcasts(lambda, l2) };
        for (i, j, m, c, k) in entries {
            unsafe {
                let t = value(ll, two, (m, c, k), derivative);
                let sum = _mm_add_pd(load(&out[*i]), mul1(t, load(&x[*j])));
                store(&mut out[*i], sum);
            }
        }
    }

    /// `ox[i] += t x[j]`, `oy[j] += conj(t) y[i]` over the entries (both
    /// zeroed by the caller).
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn apply_both_avx(
        entries: &[Entry],
        lambda: c64,
        l2: c64,
        (x, y): (&[c64], &[c64]),
        (ox, oy): (&mut [c64], &mut [c64]),
        derivative: bool,
    ) {
        let (ll, two) = unsafe { broadcasts(lambda, l2) };
        let flip_high = _mm256_setr_pd(0.0, 0.0, -0.0, -0.0);
        for (i, j, m, c, k) in entries {
            let (i, j) = (*i, *j);
            unsafe {
                let t = value(ll, two, (m, c, k), derivative);
                let tt = _mm256_set_m128d(t, t);
                let re4 = _mm256_movedup_pd(tt);
                // [t.im, t.im, -t.im, -t.im]: the second product is conj(t) y
                let im4 = _mm256_xor_pd(_mm256_permute_pd(tt, 0b1111), flip_high);
                let xy = _mm256_set_m128d(load(&y[i]), load(&x[j]));
                let p = mul2(re4, im4, xy);
                let sx = _mm_add_pd(load(&ox[i]), _mm256_castpd256_pd128(p));
                store(&mut ox[i], sx);
                let sy = _mm_add_pd(load(&oy[j]), _mm256_extractf128_pd(p, 1));
                store(&mut oy[j], sy);
            }
        }
    }

    /// `sums[a k + b] += [p m, p c, p kk]` with `p = conj(y[a][i]) x[b][j]`
    /// over the entries.
    #[target_feature(enable = "avx")]
    pub(super) unsafe fn project_avx(
        entries: &[Entry],
        y: &[Vec<c64>],
        x: &[Vec<c64>],
        sums: &mut [[c64; 3]],
    ) {
        let k = x.len();
        let flip_im = _mm_setr_pd(0.0, -0.0);
        if k == 1 {
            // one vector each side (a simple eigenvalue): the three sums in registers
            let (y0, x0) = (&y[0][..], &x[0][..]);
            let (mut s01, mut s2) = (_mm256_setzero_pd(), _mm_setzero_pd());
            for (i, j, m, c, kk) in entries {
                unsafe {
                    let p = mul1(_mm_xor_pd(load(&y0[*i]), flip_im), load(&x0[*j]));
                    let pp = _mm256_set_m128d(p, p);
                    let mc = _mm256_set_m128d(load(c), load(m));
                    s01 = _mm256_add_pd(
                        s01,
                        mul2(_mm256_movedup_pd(pp), _mm256_permute_pd(pp, 0b1111), mc),
                    );
                    s2 = _mm_add_pd(s2, mul1(p, load(kk)));
                }
            }
            unsafe {
                store(&mut sums[0][0], _mm256_castpd256_pd128(s01));
                store(&mut sums[0][1], _mm256_extractf128_pd(s01, 1));
                store(&mut sums[0][2], s2);
            }
            return;
        }
        for (i, j, m, c, kk) in entries {
            let (i, j) = (*i, *j);
            unsafe {
                let mc = _mm256_set_m128d(load(c), load(m));
                let kv = load(kk);
                for a in 0..k {
                    let ya = _mm_xor_pd(load(&y[a][i]), flip_im);
                    for b in 0..k {
                        let p = mul1(ya, load(&x[b][j]));
                        let pp = _mm256_set_m128d(p, p);
                        let pmc = mul2(_mm256_movedup_pd(pp), _mm256_permute_pd(pp, 0b1111), mc);
                        let s = &mut sums[a * k + b];
                        let s0 = _mm_add_pd(load(&s[0]), _mm256_castpd256_pd128(pmc));
                        let s1 = _mm_add_pd(load(&s[1]), _mm256_extractf128_pd(pmc, 1));
                        let s2 = _mm_add_pd(load(&s[2]), mul1(p, kv));
                        store(&mut s[0], s0);
                        store(&mut s[1], s1);
                        store(&mut s[2], s2);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::band::tests::{bits, rnd};
    use super::*;

    /// A pencil of random band entries (some mass entries zero, as the
    /// electromagnet states' are), in the identity ordering.
    fn random_pencil(dim: usize, band: usize, seed: &mut u64) -> Pencil {
        let mut entries = Vec::new();
        for i in 0..dim {
            for j in i.saturating_sub(band)..=(i + band).min(dim - 1) {
                let mut z = || c64::new(rnd(seed), rnd(seed));
                let m = if (i + j) % 5 == 0 {
                    c64::new(0.0, 0.0)
                } else {
                    z()
                };
                entries.push((i, j, m, z(), z()));
            }
        }
        Pencil {
            dim,
            dofs: dim,
            family: Family::All,
            ordering: Ordering::from_order((0..dim).collect()),
            bands: (band, band),
            entries,
            norms: [1.0; 3],
            expand: (0..dim).map(|i| (i, None)).collect(),
            full_len: dim,
            full_dofs: dim,
        }
    }

    // Truth: the written-out complex operations of T(lambda) x, T(lambda)^H y,
    // T'(lambda) and the projections Y^H {M, C, K} X, each sum in the
    // entries' order: the passes over the entries (AVX where the CPU has
    // it) give them to the bit.
    #[test]
    fn entry_passes_are_the_written_out_complex_operations_to_the_bit() {
        let mut seed = 17u64;
        for (dim, band, k) in [(31, 3, 1), (12, 2, 2), (20, 5, 3)] {
            let p = random_pencil(dim, band, &mut seed);
            let vec = |seed: &mut u64| -> Vec<c64> {
                (0..dim).map(|_| c64::new(rnd(seed), rnd(seed))).collect()
            };
            let lambda = c64::new(-3.0 * rnd(&mut seed), 500.0 * rnd(&mut seed));
            let l2 = lambda * lambda;
            let (x, y) = (vec(&mut seed), vec(&mut seed));
            for derivative in [false, true] {
                let value = |m: c64, c: c64, kk: c64| {
                    if derivative {
                        lambda * 2.0 * m + c
                    } else {
                        l2 * m + lambda * c + kk
                    }
                };
                let (mut ex, mut ey) =
                    (vec![c64::new(0.0, 0.0); dim], vec![c64::new(0.0, 0.0); dim]);
                for &(i, j, m, c, kk) in &p.entries {
                    let t = value(m, c, kk);
                    ex[i] += t * x[j];
                    ey[j] += t.conj() * y[i];
                }
                let (mut ox, mut oy) =
                    (vec![c64::new(1.0, 1.0); dim], vec![c64::new(1.0, 1.0); dim]);
                p.apply_both(lambda, (&x, &y), (&mut ox, &mut oy), derivative);
                assert_eq!(
                    bits(&ox),
                    bits(&ex),
                    "T x, dim {dim}, derivative {derivative}"
                );
                assert_eq!(
                    bits(&oy),
                    bits(&ey),
                    "T^H y, dim {dim}, derivative {derivative}"
                );
                let mut one = vec![c64::new(1.0, 1.0); dim];
                p.apply(lambda, &x, &mut one, derivative);
                assert_eq!(bits(&one), bits(&ex), "apply, dim {dim}");
            }
            let xs: Vec<Vec<c64>> = (0..k).map(|_| vec(&mut seed)).collect();
            let ys: Vec<Vec<c64>> = (0..k).map(|_| vec(&mut seed)).collect();
            let mut expected = [
                Mat::<c64>::zeros(k, k),
                Mat::<c64>::zeros(k, k),
                Mat::<c64>::zeros(k, k),
            ];
            for &(i, j, m, c, kk) in &p.entries {
                for a in 0..k {
                    let ya = ys[a][i].conj();
                    for b in 0..k {
                        let q = ya * xs[b][j];
                        expected[0][(a, b)] += q * m;
                        expected[1][(a, b)] += q * c;
                        expected[2][(a, b)] += q * kk;
                    }
                }
            }
            let got = p.project(&ys, &xs);
            for w in 0..3 {
                for a in 0..k {
                    for b in 0..k {
                        let (g, e) = (got[w][(a, b)], expected[w][(a, b)]);
                        assert_eq!(bits(&[g]), bits(&[e]), "projection {w}, k {k}");
                    }
                }
            }
        }
    }
}
