//! Band matrices in compact storage, for the full model's eigen-solutions:
//! an ordering that makes a rotor model narrow (reverse Cuthill-McKee), a
//! complex LU with partial pivoting that also solves with its conjugate
//! transpose, and a real symmetric LDL^T without pivoting whose negative
//! pivots count the eigenvalues below a shift (Sylvester's law of inertia).
//!
//! A shaft line couples each node to the next only, so its matrices have a
//! band of about eight; support masses, dampers' electromagnet states and
//! links between arbitrary points are placed by the ordering.

use super::banded::{has_avx, sub_scaled};
use faer::c64;

/// A symmetric permutation: `order[new] = old`, `position[old] = new`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ordering {
    /// Old index of each new position.
    pub order: Vec<usize>,
    /// New position of each old index.
    pub position: Vec<usize>,
}

impl Ordering {
    /// From `order[new] = old`.
    pub fn from_order(order: Vec<usize>) -> Self {
        let mut position = vec![0; order.len()];
        for (new, &old) in order.iter().enumerate() {
            position[old] = new;
        }
        Ordering { order, position }
    }

    /// Number of indices.
    pub fn len(&self) -> usize {
        self.order.len()
    }

    /// Whether it orders nothing.
    pub fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// The half bandwidth `max |position[i] - position[j]|` over the pairs.
    pub fn bandwidth(&self, pairs: impl Iterator<Item = (usize, usize)>) -> usize {
        pairs
            .map(|(i, j)| self.position[i].abs_diff(self.position[j]))
            .max()
            .unwrap_or(0)
    }
}

/// Reverse Cuthill-McKee ordering of the graph with adjacency lists `adj`
/// (symmetric, no self loops needed): each connected part from a
/// pseudo-peripheral start, neighbours by increasing degree, the whole
/// sequence reversed. Deterministic: ties go to the lower index.
pub fn reverse_cuthill_mckee(adj: &[Vec<usize>]) -> Ordering {
    let n = adj.len();
    let degree: Vec<usize> = adj.iter().map(Vec::len).collect();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    // BFS levels from `s` inside the unvisited part: (last level, depth)
    let bfs_last = |s: usize, seen: &[bool]| -> (Vec<usize>, usize) {
        let mut mark = seen.to_vec();
        mark[s] = true;
        let mut level = vec![s];
        let mut depth = 0;
        loop {
            let mut next = Vec::new();
            for &u in &level {
                for &v in &adj[u] {
                    if !mark[v] {
                        mark[v] = true;
                        next.push(v);
                    }
                }
            }
            if next.is_empty() {
                return (level, depth);
            }
            depth += 1;
            level = next;
        }
    };
    for root in 0..n {
        if seen[root] {
            continue;
        }
        // George-Liu: move to a node of the last BFS level while the depth grows
        let mut start = root;
        let (mut last, mut depth) = bfs_last(start, &seen);
        loop {
            let cand = *last
                .iter()
                .min_by_key(|&&v| (degree[v], v))
                .expect("a level is never empty");
            let (l2, d2) = bfs_last(cand, &seen);
            if d2 <= depth {
                break;
            }
            start = cand;
            last = l2;
            depth = d2;
        }
        let first = order.len();
        seen[start] = true;
        order.push(start);
        let mut head = first;
        while head < order.len() {
            let u = order[head];
            head += 1;
            let mut next: Vec<usize> = adj[u].iter().copied().filter(|&v| !seen[v]).collect();
            next.sort_by_key(|&v| (degree[v], v));
            next.dedup();
            for v in next {
                if !seen[v] {
                    seen[v] = true;
                    order.push(v);
                }
            }
        }
    }
    order.reverse();
    Ordering::from_order(order)
}

/// A complex n x n band matrix with `kl` sub- and `ku` super-diagonals,
/// factorised in place as `P A = L U` (LAPACK gbtrf's scheme, unblocked).
/// Row `i` is stored from column `i - kl` over `2 kl + ku + 1` entries: the
/// room pivoting needs above the band. The multipliers of `L` are also kept
/// column by column, contiguous, for the solves' column sweeps.
#[derive(Debug, Clone)]
pub struct BandLu {
    n: usize,
    kl: usize,
    ku: usize,
    width: usize,
    a: Vec<c64>,
    /// Column `k` of `L` below the diagonal: rows `k + 1 ..= k + kl` at
    /// `lower[k kl ..]`.
    lower: Vec<c64>,
    pivots: Vec<usize>,
    factored: bool,
}

impl BandLu {
    /// A zero matrix of this shape.
    pub fn new(n: usize, kl: usize, ku: usize) -> Self {
        let width = 2 * kl + ku + 1;
        BandLu {
            n,
            kl,
            ku,
            width,
            a: vec![c64::new(0.0, 0.0); n * width],
            lower: vec![c64::new(0.0, 0.0); n * kl],
            pivots: vec![0; n],
            factored: false,
        }
    }

    /// Set every entry to zero (keeps the storage).
    pub fn clear(&mut self) {
        self.a.fill(c64::new(0.0, 0.0));
        self.factored = false;
    }

    /// Order.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Add `v` to entry `(i, j)`, which must lie inside the band.
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: c64) {
        debug_assert!(!self.factored);
        debug_assert!(
            j + self.kl >= i && i + self.ku >= j,
            "({i}, {j}) outside the band"
        );
        self.a[i * self.width + j + self.kl - i] += v;
    }

    #[inline]
    fn at(&self, i: usize, j: usize) -> c64 {
        self.a[i * self.width + j + self.kl - i]
    }

    /// Row `k` of `U` right of the diagonal, up to the band's last column.
    #[inline]
    fn upper_row(&self, k: usize) -> &[c64] {
        let last = (k + self.kl + self.ku).min(self.n - 1);
        let from = k * self.width + self.kl + 1;
        &self.a[from..from + (last - k)]
    }

    /// Column `k` of `L` below the diagonal, down to the band's last row.
    #[inline]
    fn lower_column(&self, k: usize) -> &[c64] {
        let last = (k + self.kl).min(self.n - 1);
        &self.lower[k * self.kl..k * self.kl + (last - k)]
    }

    /// Factorise. Returns the ratio of the smallest to the largest pivot
    /// magnitude: 0 when the matrix is singular (then nothing may be solved).
    pub fn factor(&mut self) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if has_avx() {
            // SAFETY: the CPU has AVX
            return unsafe { self.factor_avx() };
        }
        self.factor_body(false)
    }

    /// [`BandLu::factor`] compiled for AVX, its row updates two entries a
    /// step ([`sub_scaled`]): the same operations in the same order, so the
    /// same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn factor_avx(&mut self) -> f64 {
        self.factor_body(true)
    }

    #[inline(always)]
    fn factor_body(&mut self, avx: bool) -> f64 {
        let (n, kl, ku, w) = (self.n, self.kl, self.ku, self.width);
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for k in 0..n {
            let last_row = (k + kl).min(n - 1);
            let last_col = (k + kl + ku).min(n - 1);
            let mut p = k;
            let mut best = self.at(k, k).norm_sqr();
            for i in k + 1..=last_row {
                let v = self.at(i, k).norm_sqr();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            self.pivots[k] = p;
            if best == 0.0 || !best.is_finite() {
                self.factored = true;
                return 0.0;
            }
            if p != k {
                for j in k..=last_col {
                    self.a.swap(k * w + j + kl - k, p * w + j + kl - p);
                }
            }
            let piv = self.at(k, k);
            // squared magnitudes: no hypot per pivot
            lo = lo.min(piv.norm_sqr());
            hi = hi.max(piv.norm_sqr());
            let inv = c64::new(1.0, 0.0) / piv;
            let (upper, lower) = self.a.split_at_mut((k + 1) * w);
            let row_k = &upper[k * w + kl..k * w + kl + (last_col - k) + 1];
            for i in k + 1..=last_row {
                let row_i = &mut lower[(i - k - 1) * w..(i - k) * w];
                let off = kl - (i - k); // column k in row i
                let l = row_i[off] * inv;
                row_i[off] = l;
                self.lower[k * kl + (i - k - 1)] = l;
                if l == c64::new(0.0, 0.0) {
                    continue;
                }
                sub_scaled(
                    avx,
                    &mut row_i[off + 1..off + 1 + (last_col - k)],
                    l,
                    &row_k[1..],
                );
            }
        }
        self.factored = true;
        if hi > 0.0 {
            lo.sqrt() / hi.sqrt()
        } else {
            0.0
        }
    }

    /// Solve `A x = b` in place (after [`BandLu::factor`]); the bits of
    /// [`BandLu::solve_pair`]'s `x`, without AVX (the refinement solves in pairs).
    pub fn solve(&self, b: &mut [c64]) {
        self.solve_body(false, b)
    }

    /// The forward sweep `b[i] -= L[i, k] b[k]` column by column, then the
    /// back substitution `b[k] = (b[k] - sum_j U[k, j] b[j]) / U[k, k]`,
    /// its terms subtracted in ascending `j`.
    #[inline(always)]
    fn solve_body(&self, avx: bool, b: &mut [c64]) {
        debug_assert!(self.factored);
        for k in 0..self.n {
            self.forward_step(avx, b, k);
        }
        for k in (0..self.n).rev() {
            self.back_step(avx, b, k);
        }
    }

    /// Step `k` of [`BandLu::solve`]'s forward sweep.
    #[inline(always)]
    fn forward_step(&self, avx: bool, b: &mut [c64], k: usize) {
        let p = self.pivots[k];
        if p != k {
            b.swap(k, p);
        }
        let (head, tail) = b.split_at_mut(k + 1);
        let column = self.lower_column(k);
        // `l u` with `l = b[k]`: the same two products as `L b[k]`, the
        // same sum (addition commutes to the bit)
        sub_scaled_each(avx, &mut tail[..column.len()], head[k], column, false);
    }

    /// Row `k` of [`BandLu::solve`]'s back substitution.
    #[inline(always)]
    fn back_step(&self, avx: bool, b: &mut [c64], k: usize) {
        let row = self.upper_row(k);
        let s = sub_products(avx, b[k], row, &b[k + 1..k + 1 + row.len()], false);
        b[k] = s / self.at(k, k);
    }

    /// Step `k` of [`BandLu::solve_adjoint`]'s forward sweep (`U^H`).
    #[inline(always)]
    fn adjoint_forward_step(&self, avx: bool, b: &mut [c64], k: usize) {
        let z = b[k] / self.at(k, k).conj();
        b[k] = z;
        let row = self.upper_row(k);
        sub_scaled_each(avx, &mut b[k + 1..k + 1 + row.len()], z, row, true);
    }

    /// Step `k` of [`BandLu::solve_adjoint`]'s back sweep (`L^H`, then the
    /// row interchange).
    #[inline(always)]
    fn adjoint_back_step(&self, avx: bool, b: &mut [c64], k: usize) {
        let column = self.lower_column(k);
        b[k] = sub_products(avx, b[k], column, &b[k + 1..k + 1 + column.len()], true);
        let p = self.pivots[k];
        if p != k {
            b.swap(k, p);
        }
    }

    /// [`BandLu::solve`] on `x` and [`BandLu::solve_adjoint`] on `y` at
    /// once, each sweep's steps on the two vectors interleaved: the same
    /// operations on each (the same bits), two dependency chains for the
    /// processor to overlap instead of one.
    pub fn solve_pair(&self, x: &mut [c64], y: &mut [c64]) {
        #[cfg(target_arch = "x86_64")]
        if has_avx() {
            // SAFETY: the CPU has AVX
            return unsafe { self.solve_pair_avx(x, y) };
        }
        self.solve_pair_body(false, x, y)
    }

    /// [`BandLu::solve_pair`] compiled for AVX (the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn solve_pair_avx(&self, x: &mut [c64], y: &mut [c64]) {
        self.solve_pair_body(true, x, y)
    }

    #[inline(always)]
    fn solve_pair_body(&self, avx: bool, x: &mut [c64], y: &mut [c64]) {
        debug_assert!(self.factored);
        for k in 0..self.n {
            self.forward_step(avx, x, k);
            self.adjoint_forward_step(avx, y, k);
        }
        for k in (0..self.n).rev() {
            self.back_step(avx, x, k);
            self.adjoint_back_step(avx, y, k);
        }
    }

    /// Solve `A^H y = b` in place (after [`BandLu::factor`]): with
    /// `U = E_{n-1} P_{n-1} ... E_0 P_0 A`, `y = P_0 E_0^H ... P_{n-1} E_{n-1}^H U^-H b`;
    /// the bits of [`BandLu::solve_pair`]'s `y`, without AVX.
    pub fn solve_adjoint(&self, b: &mut [c64]) {
        self.solve_adjoint_body(false, b)
    }

    #[inline(always)]
    fn solve_adjoint_body(&self, avx: bool, b: &mut [c64]) {
        debug_assert!(self.factored);
        for k in 0..self.n {
            self.adjoint_forward_step(avx, b, k);
        }
        for k in (0..self.n).rev() {
            self.adjoint_back_step(avx, b, k);
        }
    }
}

/// `x[j] -= l u[j]` over `x` (`u` as long; `conj`: `l conj(u[j])`), as
/// the complex operations round it: for the solves' `L[j, k] b[k]` and
/// `conj(U[k, j]) z`, `l = b[k]` or `z` gives the same two products in
/// each part (the sum commutes to the bit). With AVX one entry a step in
/// 128-bit registers: each entry's load meets the store that wrote it
/// whole (a sweep's steps overlap by all but one entry; pairs would
/// straddle the last step's stores, which then cannot forward).
#[inline(always)]
fn sub_scaled_each(avx: bool, x: &mut [c64], l: c64, u: &[c64], conj: bool) {
    #[cfg(target_arch = "x86_64")]
    if avx {
        // SAFETY: `avx` says the CPU has AVX
        unsafe { sub_scaled_each_avx(x, l, u, conj) };
        return;
    }
    let _ = avx;
    for (x, &u) in x.iter_mut().zip(u) {
        if conj {
            *x -= u.conj() * l;
        } else {
            *x -= u * l;
        }
    }
}

/// [`sub_scaled_each`] with AVX: `l u = addsub([l.re, l.re] u, [l.im,
/// l.im] [u.im, u.re])`, each product rounded once (never fused), in the
/// order of `l u`; `conj(u)` by flipping `u.im`'s sign, exactly.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn sub_scaled_each_avx(x: &mut [c64], l: c64, u: &[c64], conj: bool) {
    use std::arch::x86_64::{
        _mm_addsub_pd, _mm_loadu_pd, _mm_mul_pd, _mm_permute_pd, _mm_set1_pd, _mm_setr_pd,
        _mm_storeu_pd, _mm_sub_pd, _mm_xor_pd,
    };
    let n = x.len();
    assert!(u.len() >= n);
    let (re, im) = (_mm_set1_pd(l.re), _mm_set1_pd(l.im));
    let flip = if conj {
        _mm_setr_pd(0.0, -0.0)
    } else {
        _mm_setr_pd(0.0, 0.0)
    };
    let xp = x.as_mut_ptr().cast::<f64>();
    let up = u.as_ptr().cast::<f64>();
    for k in 0..n {
        // SAFETY: entry k is inside both slices
        unsafe {
            let uv = _mm_xor_pd(_mm_loadu_pd(up.add(2 * k)), flip);
            let swapped = _mm_permute_pd(uv, 0b01);
            let prod = _mm_addsub_pd(_mm_mul_pd(re, uv), _mm_mul_pd(im, swapped));
            let xv = _mm_loadu_pd(xp.add(2 * k));
            _mm_storeu_pd(xp.add(2 * k), _mm_sub_pd(xv, prod));
        }
    }
}

/// `s - u[0] v[0] - u[1] v[1] - ...` (with `conj`, `conj(u[j])`), the
/// differences taken in ascending `j`, each product and difference rounded
/// as the complex operations round them; with AVX one entry a step in
/// 128-bit registers (each `v[j]` loaded whole from the store that wrote
/// it, one row of the substitution before).
#[inline(always)]
fn sub_products(avx: bool, s: c64, u: &[c64], v: &[c64], conj: bool) -> c64 {
    #[cfg(target_arch = "x86_64")]
    if avx {
        // SAFETY: `avx` says the CPU has AVX
        return unsafe { sub_products_avx(s, u, v, conj) };
    }
    let _ = avx;
    let mut s = s;
    for (&a, &b) in u.iter().zip(v) {
        s -= if conj { a.conj() } else { a } * b;
    }
    s
}

/// [`sub_products`] with AVX: `a b = addsub([a.re, a.re] b, [a.im, a.im]
/// [b.im, b.re])` (the products of `a b`, each rounded once, summed in its
/// order; `conj(a)` flips `a.im`'s sign, exactly).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn sub_products_avx(s: c64, u: &[c64], v: &[c64], conj: bool) -> c64 {
    use std::arch::x86_64::{
        _mm_addsub_pd, _mm_loadu_pd, _mm_movedup_pd, _mm_mul_pd, _mm_permute_pd, _mm_setr_pd,
        _mm_storeu_pd, _mm_sub_pd, _mm_xor_pd,
    };
    let n = u.len();
    assert!(v.len() >= n);
    let flip = if conj {
        _mm_setr_pd(-0.0, -0.0)
    } else {
        _mm_setr_pd(0.0, 0.0)
    };
    let up = u.as_ptr().cast::<f64>();
    let vp = v.as_ptr().cast::<f64>();
    let mut out = [s.re, s.im];
    // SAFETY: `out` holds two f64
    let mut acc = unsafe { _mm_loadu_pd(out.as_ptr()) };
    for k in 0..n {
        // SAFETY: entry k is inside both slices
        unsafe {
            let a = _mm_loadu_pd(up.add(2 * k));
            let b = _mm_loadu_pd(vp.add(2 * k));
            let re = _mm_movedup_pd(a);
            let im = _mm_xor_pd(_mm_permute_pd(a, 0b11), flip);
            let swapped = _mm_permute_pd(b, 0b01);
            let prod = _mm_addsub_pd(_mm_mul_pd(re, b), _mm_mul_pd(im, swapped));
            acc = _mm_sub_pd(acc, prod);
        }
    }
    // SAFETY: `out` holds two f64
    unsafe { _mm_storeu_pd(out.as_mut_ptr(), acc) };
    c64::new(out[0], out[1])
}

/// A real symmetric band matrix (lower half, `k` sub-diagonals) factorised
/// as `L D L^T` without pivoting: what the shifted stiffness `K - s M` of a
/// shaft line needs for solves (`s` below the spectrum: positive definite)
/// and for counting eigenvalues below `s` (the negative entries of `D`).
#[derive(Debug, Clone)]
pub struct SymmetricBandLdl {
    n: usize,
    k: usize,
    a: Vec<f64>,
    d: Vec<f64>,
}

impl SymmetricBandLdl {
    /// A zero matrix with `k` sub-diagonals.
    pub fn new(n: usize, k: usize) -> Self {
        SymmetricBandLdl {
            n,
            k,
            a: vec![0.0; n * (k + 1)],
            d: vec![0.0; n],
        }
    }

    /// Add `v` to entries `(i, j)` and `(j, i)` (once on the diagonal).
    #[inline]
    pub fn add(&mut self, i: usize, j: usize, v: f64) {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        debug_assert!(r - c <= self.k, "({i}, {j}) outside the band");
        self.a[r * (self.k + 1) + c + self.k - r] += v;
    }

    /// Factorise. Returns the number of negative pivots, or `None` when a
    /// pivot is zero or not finite relative to the diagonal it came from
    /// (the shift sits on an eigenvalue: move it).
    pub fn factor(&mut self) -> Option<usize> {
        let (n, k, w) = (self.n, self.k, self.k + 1);
        let mut negative = 0;
        for j in 0..n {
            // row j of L times D times row j of L, over the band
            let first = j.saturating_sub(k);
            let diag_in = self.a[j * w + k];
            let mut dj = diag_in;
            for p in first..j {
                let l = self.a[j * w + p + k - j];
                dj -= l * l * self.d[p];
            }
            if !dj.is_finite() || dj.abs() <= 1e-14 * diag_in.abs().max(f64::MIN_POSITIVE) {
                return None;
            }
            self.d[j] = dj;
            if dj < 0.0 {
                negative += 1;
            }
            // store L[j][p] = a[j][p] / d[p] in place, for columns p < j
            for i in j + 1..=(j + k).min(n - 1) {
                let first_i = i.saturating_sub(k).max(first);
                let mut s = self.a[i * w + j + k - i];
                for p in first_i..j {
                    s -= self.a[i * w + p + k - i] * self.a[j * w + p + k - j] * self.d[p];
                }
                self.a[i * w + j + k - i] = s / dj;
            }
        }
        Some(negative)
    }

    /// Solve `A x = b` in place (after a successful [`SymmetricBandLdl::factor`]).
    pub fn solve(&self, b: &mut [f64]) {
        let (n, k, w) = (self.n, self.k, self.k + 1);
        for i in 0..n {
            let mut s = b[i];
            for p in i.saturating_sub(k)..i {
                s -= self.a[i * w + p + k - i] * b[p];
            }
            b[i] = s;
        }
        for i in 0..n {
            b[i] /= self.d[i];
        }
        for i in (0..n).rev() {
            let bi = b[i];
            for p in i.saturating_sub(k)..i {
                b[p] -= self.a[i * w + p + k - i] * bi;
            }
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use faer::linalg::solvers::Solve;

    /// A seeded uniform number in [-0.5, 0.5) (the analysis tests' generator).
    pub(in crate::analysis) fn rnd(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    /// A random band matrix (seeded) with a small diagonal that forces row
    /// swaps, band-stored and dense.
    fn random_band(n: usize, kl: usize, ku: usize, seed: &mut u64) -> (BandLu, faer::Mat<c64>) {
        let mut band = BandLu::new(n, kl, ku);
        let mut dense = faer::Mat::<c64>::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(kl)..=(i + ku).min(n - 1) {
                let mut v = c64::new(rnd(seed), rnd(seed));
                if i == j {
                    v *= 1e-3;
                }
                band.add(i, j, v);
                dense[(i, j)] = v;
            }
        }
        (band, dense)
    }

    // Truth: faer's dense LU on the same band matrix (random, seeded, with a
    // small diagonal that forces row swaps), for A x = b and A^H y = b.
    #[test]
    fn band_lu_matches_dense_lu_and_its_adjoint() {
        let (n, kl, ku) = (23, 3, 2);
        let mut seed = 7u64;
        let (mut band, dense) = random_band(n, kl, ku, &mut seed);
        let rhs: Vec<c64> = (0..n).map(|i| c64::new(i as f64 + 1.0, -0.5)).collect();
        let b = faer::Mat::<c64>::from_fn(n, 1, |i, _| rhs[i]);
        let x = dense.partial_piv_lu().solve(&b);
        let y = dense.adjoint().to_owned().partial_piv_lu().solve(&b);
        assert!(band.factor() > 0.0);
        let (mut bx, mut by) = (rhs.clone(), rhs.clone());
        band.solve(&mut bx);
        band.solve_adjoint(&mut by);
        for i in 0..n {
            assert!((bx[i] - x[(i, 0)]).norm() < 1e-10 * x[(i, 0)].norm().max(1.0));
            assert!((by[i] - y[(i, 0)]).norm() < 1e-10 * y[(i, 0)].norm().max(1.0));
        }
    }

    /// The bits of complex values, for comparisons to the bit.
    pub(in crate::analysis) fn bits(v: &[c64]) -> Vec<(u64, u64)> {
        v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
    }

    // Truth: the written-out complex operations (the path without AVX, the
    // loops as LAPACK's gbtrf/gbtrs state them): the AVX kernels give the
    // same factors, pivot ratio and solutions to the bit, with row swaps,
    // odd and even row lengths, and no sub-diagonals.
    #[test]
    fn band_lu_avx_gives_the_written_out_bits() {
        if !super::has_avx() {
            return;
        }
        for (n, kl, ku, seed) in [
            (23, 3, 2, 7u64),
            (40, 8, 8, 11),
            (17, 1, 5, 3),
            (9, 0, 3, 5),
        ] {
            let mut seed = seed;
            let (band, _) = random_band(n, kl, ku, &mut seed);
            let (mut plain, mut wide) = (band.clone(), band.clone());
            let r_plain = plain.factor_body(false);
            // SAFETY: the CPU has AVX (checked above)
            let r_wide = unsafe { wide.factor_avx() };
            assert_eq!(r_plain.to_bits(), r_wide.to_bits());
            assert_eq!(plain.pivots, wide.pivots);
            assert_eq!(bits(&plain.a), bits(&wide.a), "factors, n {n}");
            assert_eq!(bits(&plain.lower), bits(&wide.lower));
            let rhs: Vec<c64> = (0..n)
                .map(|_| c64::new(rnd(&mut seed), rnd(&mut seed)))
                .collect();
            let other: Vec<c64> = (0..n)
                .map(|_| c64::new(rnd(&mut seed), rnd(&mut seed)))
                .collect();
            let (mut x_one, mut y_one) = (rhs.clone(), other.clone());
            plain.solve(&mut x_one);
            plain.solve_adjoint(&mut y_one);
            let (mut x_pair, mut y_pair) = (rhs, other);
            // SAFETY: as above
            unsafe { wide.solve_pair_avx(&mut x_pair, &mut y_pair) };
            assert_eq!(bits(&x_pair), bits(&x_one), "paired solve, n {n}");
            assert_eq!(bits(&y_pair), bits(&y_one), "paired adjoint solve, n {n}");
        }
    }

    // Truth: a symmetric tridiagonal (-1, 2, -1) matrix of order n has the
    // eigenvalues 2 - 2 cos(k pi / (n + 1)); the number of negative pivots of
    // A - s I is the number below s, and the solve matches faer's dense one.
    // At s = 1 the second pivot is exactly zero (1 - 1/1): no count, not a
    // wrong one.
    #[test]
    fn ldl_counts_eigenvalues_below_the_shift_and_solves() {
        let n = 30;
        let eig: Vec<f64> = (1..=n)
            .map(|k| 2.0 - 2.0 * (k as f64 * std::f64::consts::PI / (n as f64 + 1.0)).cos())
            .collect();
        let mut broken = SymmetricBandLdl::new(n, 1);
        for i in 0..n {
            broken.add(i, i, 1.0);
            if i + 1 < n {
                broken.add(i + 1, i, -1.0);
            }
        }
        assert_eq!(broken.factor(), None);
        for s in [0.1, 1.3, 2.5, 3.9] {
            let mut a = SymmetricBandLdl::new(n, 1);
            for i in 0..n {
                a.add(i, i, 2.0 - s);
                if i + 1 < n {
                    a.add(i + 1, i, -1.0);
                }
            }
            let below = eig.iter().filter(|&&e| e < s).count();
            assert_eq!(a.factor(), Some(below), "shift {s}");
            let mut dense = faer::Mat::<f64>::zeros(n, n);
            for i in 0..n {
                dense[(i, i)] = 2.0 - s;
                if i + 1 < n {
                    dense[(i + 1, i)] = -1.0;
                    dense[(i, i + 1)] = -1.0;
                }
            }
            let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| (i as f64).sin());
            let x = dense.partial_piv_lu().solve(&rhs);
            let mut b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
            a.solve(&mut b);
            for i in 0..n {
                assert!((b[i] - x[(i, 0)]).abs() < 1e-9 * x[(i, 0)].abs().max(1.0));
            }
        }
    }

    // Truth: a path graph numbered at random is a band of width one after
    // RCM; every index appears once.
    #[test]
    fn rcm_finds_the_path() {
        let n = 40;
        let mut label: Vec<usize> = (0..n).collect();
        let mut seed = 3u64;
        for i in (1..n).rev() {
            let j = ((rnd(&mut seed) + 0.5) * (i + 1) as f64) as usize % (i + 1);
            label.swap(i, j);
        }
        let mut adj = vec![Vec::new(); n];
        for k in 0..n - 1 {
            adj[label[k]].push(label[k + 1]);
            adj[label[k + 1]].push(label[k]);
        }
        let o = reverse_cuthill_mckee(&adj);
        let mut sorted = o.order.clone();
        sorted.sort();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>());
        let pairs = (0..n - 1).map(|k| (label[k], label[k + 1]));
        assert_eq!(o.bandwidth(pairs), 1);
    }
}
