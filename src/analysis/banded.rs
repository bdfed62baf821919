//! Banded LU with partial pivoting (the scheme of LAPACK's gbtrf/gbtrs),
//! for the narrow systems of a shaft-line FE model: dense-stored for small
//! matrices, band-stored ([`Band`]) for the harmonic solves, whose cost and
//! memory then grow as `n (kl + ku)` and `n kl (kl + ku)`, not `n^2`.

use faer::c64;

/// A square complex matrix with `kl` sub- and `ku` super-diagonals in band
/// storage, with room for the `kl` super-diagonals that row interchanges
/// fill in: row `i` keeps columns `i - kl ..= i + kl + ku`, contiguous.
/// Each row also keeps the last column it may be nonzero in (its profile),
/// so that rows narrower than the band cost their own width only. Kept
/// between solves of the same size so that its memory is reused.
#[derive(Debug, Clone, Default)]
pub struct Band {
    n: usize,
    kl: usize,
    ku: usize,
    data: Vec<c64>,
    ends: Vec<usize>,
}

impl Band {
    /// Make this the zero `n x n` matrix of bandwidths `kl`, `ku`, keeping
    /// the allocation; `ends[i]`, if given, is the last column row `i` may
    /// be nonzero in (at most `i + ku`), else the band's edge.
    pub fn reset(&mut self, n: usize, kl: usize, ku: usize, ends: Option<&[usize]>) {
        self.n = n;
        self.kl = kl;
        self.ku = ku;
        self.data.clear();
        self.data.resize(n * (2 * kl + ku + 1), c64::new(0.0, 0.0));
        self.ends.clear();
        match ends {
            Some(e) => {
                debug_assert!(
                    e.len() == n && e.iter().enumerate().all(|(i, &j)| j >= i && j <= i + ku)
                );
                self.ends.extend_from_slice(e);
            }
            None => self
                .ends
                .extend((0..n).map(|i| (i + ku).min(n.saturating_sub(1)))),
        }
    }

    /// Order.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Row `i` from column `i - kl` on (`2 kl + ku + 1` entries, the first
    /// ones before column 0 unused), for filling the matrix.
    pub fn row_mut(&mut self, i: usize) -> &mut [c64] {
        let ld = 2 * self.kl + self.ku + 1;
        &mut self.data[i * ld..(i + 1) * ld]
    }

    /// Add `v` to entry `(i, j)`, which must lie within row `i`'s profile.
    pub fn add(&mut self, i: usize, j: usize, v: c64) {
        debug_assert!(j + self.kl >= i && j <= self.ends[i]);
        let ld = 2 * self.kl + self.ku + 1;
        self.data[i * ld + j + self.kl - i] += v;
    }

    /// Solve `A X = B` in place, destroying `A`; `b` is n x nrhs row-major.
    /// The operations of [`solve_in_place`] on the dense-stored matrix, in
    /// its order, less those on entries outside the rows' profiles (zeros
    /// that stay zero): the same bits. Returns the ratio of the smallest to
    /// the largest pivot magnitude (0 for a singular matrix, in which case
    /// `b` is garbage).
    pub fn solve_in_place(&mut self, b: &mut [c64], nrhs: usize) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if has_avx() {
            // SAFETY: the CPU has AVX
            return unsafe { self.solve_in_place_avx(b, nrhs) };
        }
        self.solve_in_place_body(b, nrhs)
    }

    /// [`Band::solve_in_place`] compiled for AVX: the same operations in
    /// the same order (separate multiplies and adds, never fused), so the
    /// same bits, in wider registers.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn solve_in_place_avx(&mut self, b: &mut [c64], nrhs: usize) -> f64 {
        self.solve_in_place_body(b, nrhs)
    }

    #[inline(always)]
    fn solve_in_place_body(&mut self, b: &mut [c64], nrhs: usize) -> f64 {
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        debug_assert_eq!(b.len(), n * nrhs);
        let ld = 2 * kl + ku + 1;
        let (a, ends) = (&mut self.data, &mut self.ends);
        // entry (i, j) is at i * ld + j + kl - i
        let at = |i: usize, j: usize| i * ld + j + kl - i;
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for k in 0..n {
            let last_row = (k + kl).min(n - 1);
            let Some((p, best)) = pivot(k, last_row, |i| a[at(i, k)].norm_sqr()) else {
                return 0.0;
            };
            if p != k {
                let last = ends[k].max(ends[p]);
                let (top, bottom) = a.split_at_mut(p * ld);
                top[at(k, k)..=at(k, last)]
                    .swap_with_slice(&mut bottom[k + kl - p..=last + kl - p]);
                ends.swap(k, p);
                let (top, bottom) = b.split_at_mut(p * nrhs);
                top[k * nrhs..(k + 1) * nrhs].swap_with_slice(&mut bottom[..nrhs]);
            }
            // squared magnitudes: `best` is the pivot's
            lo = lo.min(best);
            hi = hi.max(best);
            let inv = c64::new(1.0, 0.0) / a[at(k, k)];
            let end = ends[k];
            let cols = end - k;
            let (upper, lower) = a.split_at_mut((k + 1) * ld);
            let pivot_row = &upper[at(k, k + 1)..at(k, k + 1) + cols];
            let (b_upper, b_lower) = b.split_at_mut((k + 1) * nrhs);
            let b_pivot = &b_upper[k * nrhs..];
            // a zero right-hand side row changes no other (0 - l 0 = 0)
            let b_zero = b_pivot.iter().all(|v| *v == c64::new(0.0, 0.0));
            for i in k + 1..=last_row {
                let row = &mut lower[(i - k - 1) * ld..(i - k) * ld];
                let first = k + kl - i; // column k in row i
                let l = row[first] * inv;
                if l == c64::new(0.0, 0.0) {
                    continue;
                }
                for (x, &u) in row[first + 1..first + 1 + cols].iter_mut().zip(pivot_row) {
                    *x -= l * u;
                }
                ends[i] = ends[i].max(end);
                if !b_zero {
                    let bi = &mut b_lower[(i - k - 1) * nrhs..(i - k) * nrhs];
                    for (x, &u) in bi.iter_mut().zip(b_pivot) {
                        *x -= l * u;
                    }
                }
            }
        }
        for k in (0..n).rev() {
            let inv = c64::new(1.0, 0.0) / a[at(k, k)];
            let row = &a[at(k, k + 1)..at(k, k + 1) + ends[k] - k];
            let (upper, lower) = b.split_at_mut((k + 1) * nrhs);
            let bk = &mut upper[k * nrhs..];
            for (&u, bj) in row.iter().zip(lower.chunks_exact(nrhs)) {
                for (s, &v) in bk.iter_mut().zip(bj) {
                    *s -= u * v;
                }
            }
            for s in bk.iter_mut() {
                *s *= inv;
            }
        }
        if hi > 0.0 {
            (lo / hi).sqrt()
        } else {
            0.0
        }
    }
}

/// The row of the largest squared magnitude `norm_sqr(i)` among rows
/// `k..=last_row` of column k (the first of equals), and that magnitude;
/// `None` if it is zero or not finite (a singular matrix).
fn pivot(k: usize, last_row: usize, norm_sqr: impl Fn(usize) -> f64) -> Option<(usize, f64)> {
    let mut p = k;
    let mut best = norm_sqr(k);
    for i in k + 1..=last_row {
        let v = norm_sqr(i);
        if v > best {
            best = v;
            p = i;
        }
    }
    (best != 0.0 && best.is_finite()).then_some((p, best))
}

/// Whether this CPU runs [`sub_scaled`]'s AVX kernel.
pub(crate) fn has_avx() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `x[j] -= l * u[j]` over `x` (`u` at least as long), each product and
/// difference rounded as the complex operations round them: the same
/// result to the bit with AVX (`avx`, [`has_avx`]) or without.
#[inline(always)]
pub(crate) fn sub_scaled(avx: bool, x: &mut [c64], l: c64, u: &[c64]) {
    row_op(avx, x, l, u, RowOp::Sub);
}

/// `x[j] += l * u[j]` over `x` (`u` at least as long), rounded as
/// [`sub_scaled`] rounds: the same bits with AVX or without.
#[inline(always)]
pub(crate) fn add_scaled(avx: bool, x: &mut [c64], l: c64, u: &[c64]) {
    row_op(avx, x, l, u, RowOp::Add);
}

/// `x[j] += l * u[j] * e` over `x` (the complex product, then scaled by
/// the real `e`), rounded as [`sub_scaled`] rounds: the same bits with AVX
/// or without. The truth [`add_products_times`] is tested against.
#[cfg(test)]
#[inline(always)]
pub(crate) fn add_scaled_times(avx: bool, x: &mut [c64], l: c64, u: &[c64], e: f64) {
    row_op(avx, x, l, u, RowOp::AddTimes(e));
}

/// How a row kernel combines an entry `x` with the product `l u`.
#[derive(Debug, Clone, Copy)]
enum RowOp {
    /// `x - l u`.
    Sub,
    /// `x + l u`.
    Add,
    /// `x + (l u) e`, `e` real.
    AddTimes(f64),
}

impl RowOp {
    #[inline(always)]
    fn scalar(self, x: &mut c64, l: c64, u: c64) {
        match self {
            RowOp::Sub => *x -= l * u,
            RowOp::Add => *x += l * u,
            RowOp::AddTimes(e) => *x += l * u * e,
        }
    }
}

/// The row kernels: AVX (`avx`) for two entries or more, else entry by entry.
#[inline(always)]
fn row_op(avx: bool, x: &mut [c64], l: c64, u: &[c64], op: RowOp) {
    #[cfg(target_arch = "x86_64")]
    if avx && x.len() >= 2 {
        // SAFETY: `avx` says the CPU has AVX
        unsafe { row_op_avx(x, l, u, op) };
        return;
    }
    let _ = avx;
    for (x, &u) in x.iter_mut().zip(u) {
        op.scalar(x, l, u);
    }
}

/// [`row_op`] two entries a step: `l u = (l.re u.re - l.im u.im,
/// l.re u.im + l.im u.re)` is `addsub(l.re [u.re, u.im], l.im [u.im,
/// u.re])`, the same products and sums in the same order, each rounded
/// once (no fused multiply-add); then `* e` on both parts, if scaled, and
/// the difference or sum. Inlined, `op` is a constant and its match folds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn row_op_avx(x: &mut [c64], l: c64, u: &[c64], op: RowOp) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_addsub_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_permute_pd,
        _mm256_set1_pd, _mm256_storeu_pd, _mm256_sub_pd,
    };
    let n = x.len();
    assert!(u.len() >= n);
    let (re, im) = (_mm256_set1_pd(l.re), _mm256_set1_pd(l.im));
    let e = _mm256_set1_pd(match op {
        RowOp::AddTimes(e) => e,
        _ => 1.0,
    });
    let pairs = n / 2;
    // c64 is `repr(C)` (re, im): two of them are four contiguous f64
    let xp = x.as_mut_ptr().cast::<f64>();
    let up = u.as_ptr().cast::<f64>();
    for k in 0..pairs {
        // SAFETY: entries 2k and 2k + 1 are inside both slices
        unsafe {
            let uv = _mm256_loadu_pd(up.add(4 * k));
            let swapped = _mm256_permute_pd(uv, 0b0101);
            let prod = _mm256_addsub_pd(_mm256_mul_pd(re, uv), _mm256_mul_pd(im, swapped));
            let xv = _mm256_loadu_pd(xp.add(4 * k));
            let out = match op {
                RowOp::Sub => _mm256_sub_pd(xv, prod),
                RowOp::Add => _mm256_add_pd(xv, prod),
                RowOp::AddTimes(_) => _mm256_add_pd(xv, _mm256_mul_pd(prod, e)),
            };
            _mm256_storeu_pd(xp.add(4 * k), out);
        }
    }
    if n % 2 == 1 {
        op.scalar(&mut x[n - 1], l, u[n - 1]);
    }
}

/// `o[j] -= g[a] y_a[j]` for every `a` in turn and every `j <
/// o.len()`, `y_a` row `a` of `ys` (`ld` apart) from entry `at` on: what
/// [`sub_scaled`] of `g[a]` and `y_a` over `o` for each `a` in turn
/// gives, to the bit (each entry's products and differences the same, in
/// the same order, rounded once), with AVX (`avx`) two entries a step held
/// in a register over every `a` instead of a row operation per term. The
/// grid update's slot rows, whose rows of 3-6 entries made the kernels'
/// set-up most of their cost.
#[inline(always)]
pub(crate) fn sub_products(avx: bool, o: &mut [c64], g: &[c64], ys: &[c64], ld: usize, at: usize) {
    products(avx, o, g, ys, ld, at, RowOp::Sub);
}

/// `o[j] += g[a] y_a[j]` for every `a` in turn, as [`sub_products`]: what
/// [`add_scaled`] of each term in turn gives, to the bit. The reduced
/// solve's outputs, each a sum over the solution's rows of 4-6 entries.
#[inline(always)]
pub(crate) fn add_products(avx: bool, o: &mut [c64], g: &[c64], ys: &[c64], ld: usize, at: usize) {
    products(avx, o, g, ys, ld, at, RowOp::Add);
}

/// [`sub_products`] and [`add_products`], `op` the one or the other.
#[inline(always)]
fn products(avx: bool, o: &mut [c64], g: &[c64], ys: &[c64], ld: usize, at: usize, op: RowOp) {
    let cols = o.len();
    assert!(g.is_empty() || ys.len() >= (g.len() - 1) * ld + at + cols);
    let mut j = 0;
    #[cfg(target_arch = "x86_64")]
    if avx {
        // SAFETY: `avx` says the CPU has AVX; the assertion bounds the rows
        unsafe { products_avx(o, g, ys, ld, at, op) };
        j = cols - cols % 2;
    }
    let _ = avx;
    for j in j..cols {
        for (a, &l) in g.iter().enumerate() {
            op.scalar(&mut o[j], l, ys[a * ld + at + j]);
        }
    }
}

/// [`products`]' pairs of entries, each product as [`row_op_avx`] makes
/// it. The caller asserts that every `y_a` holds `o.len()` entries.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn products_avx(o: &mut [c64], g: &[c64], ys: &[c64], ld: usize, at: usize, op: RowOp) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_addsub_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_permute_pd,
        _mm256_set1_pd, _mm256_storeu_pd, _mm256_sub_pd,
    };
    let pairs = o.len() / 2;
    let (op_, yp) = (o.as_mut_ptr().cast::<f64>(), ys.as_ptr().cast::<f64>());
    for k in 0..pairs {
        // SAFETY: entries 2k and 2k + 1 of `o` and of each `y_a` are
        // inside their slices (the caller's assertion)
        unsafe {
            let mut s = _mm256_loadu_pd(op_.add(4 * k));
            for (a, l) in g.iter().enumerate() {
                let u = _mm256_loadu_pd(yp.add(2 * (a * ld + at) + 4 * k));
                let prod = _mm256_addsub_pd(
                    _mm256_mul_pd(_mm256_set1_pd(l.re), u),
                    _mm256_mul_pd(_mm256_set1_pd(l.im), _mm256_permute_pd(u, 0b0101)),
                );
                s = match op {
                    RowOp::Sub => _mm256_sub_pd(s, prod),
                    RowOp::Add => _mm256_add_pd(s, prod),
                    RowOp::AddTimes(e) => _mm256_add_pd(s, _mm256_mul_pd(prod, _mm256_set1_pd(e))),
                };
            }
            _mm256_storeu_pd(op_.add(4 * k), s);
        }
    }
}

/// `o[j] = x[j] + (l[a] u_a[j]) e[a]` summed over every `a` in turn,
/// for every `j < o.len()`, `u_a` the `a`-th run of `o.len()` entries of
/// `us`: what copying `x` into `o`, then [`add_scaled_times`] of `l[a]`,
/// `u_a` and `e[a]` over `o` for each `a` in turn gives, to the bit (each
/// entry's products, scalings and sums the same, in the same order, each
/// rounded once), with AVX (`avx`) two entries a step held in a register
/// over every `a`, started from `x` (no copy into `o` first). The grid
/// update's eccentricity terms, rows of 4 entries and 2 disks, where a row
/// operation per term was mostly its set-up.
#[inline(always)]
pub(crate) fn add_products_times(
    avx: bool,
    o: &mut [c64],
    x: &[c64],
    l: &[c64],
    e: &[f64],
    us: &[c64],
) {
    let cols = o.len();
    debug_assert_eq!(l.len(), e.len(), "one scale a term");
    let terms = l.len().min(e.len());
    assert!(us.len() >= terms * cols && x.len() >= cols);
    let mut j = 0;
    #[cfg(target_arch = "x86_64")]
    if avx {
        // SAFETY: `avx` says the CPU has AVX; the assertion bounds the runs
        unsafe { add_products_times_avx(o, x, &l[..terms], &e[..terms], us) };
        j = cols - cols % 2;
    }
    let _ = avx;
    for j in j..cols {
        o[j] = x[j];
        for a in 0..terms {
            RowOp::AddTimes(e[a]).scalar(&mut o[j], l[a], us[a * cols + j]);
        }
    }
}

/// [`add_products_times`]' pairs of entries, each term as [`row_op_avx`]
/// makes it. The caller asserts that `us` holds `l.len()` runs of
/// `o.len()` entries, `x` at least `o.len()` and `e` as many as `l`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn add_products_times_avx(o: &mut [c64], x: &[c64], l: &[c64], e: &[f64], us: &[c64]) {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_addsub_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_permute_pd,
        _mm256_set1_pd, _mm256_storeu_pd,
    };
    let cols = o.len();
    let (op, xp, up) = (
        o.as_mut_ptr().cast::<f64>(),
        x.as_ptr().cast::<f64>(),
        us.as_ptr().cast::<f64>(),
    );
    for k in 0..cols / 2 {
        // SAFETY: entries 2k and 2k + 1 of `o`, `x` and of each run of
        // `us` are inside their slices (the caller's assertion)
        unsafe {
            let mut s = _mm256_loadu_pd(xp.add(4 * k));
            for (a, (l, &e)) in l.iter().zip(e).enumerate() {
                let u = _mm256_loadu_pd(up.add(2 * a * cols + 4 * k));
                let prod = _mm256_addsub_pd(
                    _mm256_mul_pd(_mm256_set1_pd(l.re), u),
                    _mm256_mul_pd(_mm256_set1_pd(l.im), _mm256_permute_pd(u, 0b0101)),
                );
                s = _mm256_add_pd(s, _mm256_mul_pd(prod, _mm256_set1_pd(e)));
            }
            _mm256_storeu_pd(op.add(4 * k), s);
        }
    }
}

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
    #[cfg(target_arch = "x86_64")]
    if has_avx() {
        // SAFETY: the CPU has AVX
        return unsafe { solve_in_place_avx(a, n, kl, ku, b, nrhs) };
    }
    solve_in_place_body(false, a, n, kl, ku, b, nrhs)
}

/// [`solve_in_place`] compiled for AVX, [`sub_scaled`]'s kernel inlined:
/// the same operations in the same order (separate multiplies and adds,
/// never fused), so the same bits, without a call per row operation (the
/// reduced rotors' 12-unknown solves spent most of their time there).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn solve_in_place_avx(
    a: &mut [c64],
    n: usize,
    kl: usize,
    ku: usize,
    b: &mut [c64],
    nrhs: usize,
) -> f64 {
    solve_in_place_body(true, a, n, kl, ku, b, nrhs)
}

#[inline(always)]
fn solve_in_place_body(
    avx: bool,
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
        let Some((p, best)) = pivot(k, last_row, |i| a[i * n + k].norm_sqr()) else {
            return 0.0;
        };
        if p != k {
            for j in k..=last_col {
                a.swap(k * n + j, p * n + j);
            }
            for r in 0..nrhs {
                b.swap(k * nrhs + r, p * nrhs + r);
            }
        }
        // squared magnitudes (`best` is the pivot's): no `hypot` per pivot
        lo = lo.min(best);
        hi = hi.max(best);
        let inv = c64::new(1.0, 0.0) / a[k * n + k];
        // row slices, not indices: the same operations in the same order
        // (bit-identical), without a bounds check per entry
        let (top, bottom) = a.split_at_mut((k + 1) * n);
        let pivot_row = &top[k * n + k + 1..=k * n + last_col];
        let (b_top, b_bottom) = b.split_at_mut((k + 1) * nrhs);
        let b_pivot = &b_top[k * nrhs..];
        for i in 0..last_row - k {
            let row = &mut bottom[i * n..(i + 1) * n];
            let l = row[k] * inv;
            if l == c64::new(0.0, 0.0) {
                continue;
            }
            sub_scaled(avx, &mut row[k + 1..=last_col], l, pivot_row);
            sub_scaled(avx, &mut b_bottom[i * nrhs..(i + 1) * nrhs], l, b_pivot);
        }
    }
    for k in (0..n).rev() {
        let last_col = (k + width).min(n - 1);
        let inv = c64::new(1.0, 0.0) / a[k * n + k];
        let row = &a[k * n + k + 1..=k * n + last_col];
        let (upper, lower) = b.split_at_mut((k + 1) * nrhs);
        let bk = &mut upper[k * nrhs..];
        // each right-hand side's sum runs over j ascending, as one by one
        for (&u, bj) in row.iter().zip(lower.chunks_exact(nrhs.max(1))) {
            sub_scaled(avx, bk, u, bj);
        }
        for s in bk.iter_mut() {
            *s *= inv;
        }
    }
    if hi > 0.0 {
        (lo / hi).sqrt()
    } else {
        0.0
    }
}

/// [`solve_in_place`] of a full matrix (`kl = ku = n - 1`) stored with its
/// right-hand sides as one augmented matrix: `a` is n x (n + nrhs)
/// row-major, `[A | B]`, and on return its last `nrhs` columns hold `X`.
/// Each row of the elimination is one row operation over the matrix's
/// part and the right-hand sides' together, each entry's `x - l u` the
/// same, in the same order, as the separate solve's: the same bits, one
/// kernel call a row instead of two (the reduced rotors' 12-unknown
/// solves). Returns the pivot ratio as [`solve_in_place`] does. The
/// first `n` columns are left as scratch (their values differ between the
/// AVX and the plain path): read only the last `nrhs`.
pub fn solve_augmented_in_place(a: &mut [c64], n: usize, nrhs: usize) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if has_avx() {
        // SAFETY: the CPU has AVX
        return unsafe { solve_augmented_avx(a, n, nrhs) };
    }
    solve_augmented_body(false, a, n, nrhs)
}

/// [`solve_augmented_in_place`] with AVX, by pointers into the rows: the
/// same operations on every entry in the same order as
/// [`solve_augmented_body`] (the pivot, `1 / a_kk`, `l = a_ik (1 /
/// a_kk)`, the rows passed over where `l` is zero, `x - l u` two entries
/// a step as [`row_op_avx`] rounds it, the back substitution's sums as
/// [`products_avx`] makes them, each entry scaled as `*=` scales it),
/// so the same bits. What it saves is bookkeeping: the slices' bounds,
/// the chunks' lengths (an integer division a pivot) and a pivot's
/// reciprocal made twice (the diagonal keeps it from the elimination to
/// the back substitution: row `k` is final once its pivot is taken). On
/// rows of 4-18 entries that bookkeeping was two thirds of the solve.
/// The last `nrhs` columns are the body's to the bit, a singular matrix's
/// partial values too; the matrix's part is left with the reciprocals on
/// its diagonal.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn solve_augmented_avx(a: &mut [c64], n: usize, nrhs: usize) -> f64 {
    let ld = n + nrhs;
    assert_eq!(a.len(), n * ld, "an n x (n + nrhs) augmented matrix");
    let p = a.as_mut_ptr();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for k in 0..n {
        // SAFETY (this loop): every entry read or written is in row k..n,
        // column k..ld, inside the asserted length
        let d = unsafe { p.add(k * ld + k) };
        // [`pivot`]'s choice: the first of the largest moduli squared
        let (mut piv, mut best) = (k, unsafe { (*d).norm_sqr() });
        for i in k + 1..n {
            let v = unsafe { (*p.add(i * ld + k)).norm_sqr() };
            if v > best {
                best = v;
                piv = i;
            }
        }
        if !(best != 0.0 && best.is_finite()) {
            return 0.0;
        }
        if piv != k {
            // columns k.. of both rows: the matrix's part and the right-hand sides
            unsafe { std::ptr::swap_nonoverlapping(d, p.add(piv * ld + k), ld - k) };
        }
        lo = lo.min(best);
        hi = hi.max(best);
        let inv = c64::new(1.0, 0.0) / unsafe { *d };
        unsafe { *d = inv };
        let (u, len) = (unsafe { d.add(1) }.cast_const(), ld - k - 1);
        for i in k + 1..n {
            let row = unsafe { p.add(i * ld + k) };
            let l = unsafe { *row } * inv;
            if l == c64::new(0.0, 0.0) {
                continue;
            }
            unsafe { sub_scaled_raw(row.add(1), l, u, len) };
        }
    }
    for k in (0..n).rev() {
        // SAFETY: row k's entries from k on and rows k + 1..n's last
        // `nrhs`, inside the asserted length. The last row has no rows
        // below it: its `ys` would lie past the end, so it is made by
        // `wrapping_add` (never read there: no terms)
        unsafe {
            let inv = *p.add(k * ld + k);
            let (g, o) = (p.add(k * ld + k + 1).cast_const(), p.add(k * ld + n));
            let ys = p.wrapping_add((k + 1) * ld + n).cast_const();
            sub_products_raw(o, nrhs, g, n - k - 1, ys, ld);
            scale_raw(o, nrhs, inv);
        }
    }
    if hi > 0.0 {
        (lo / hi).sqrt()
    } else {
        0.0
    }
}

/// `x[j] -= l u[j]` for `j < len`: [`row_op_avx`]'s pairs and its scalar
/// last entry, by pointers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn sub_scaled_raw(x: *mut c64, l: c64, u: *const c64, len: usize) {
    use std::arch::x86_64::{
        _mm256_addsub_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_permute_pd, _mm256_set1_pd,
        _mm256_storeu_pd, _mm256_sub_pd,
    };
    let (re, im) = (_mm256_set1_pd(l.re), _mm256_set1_pd(l.im));
    let (xp, up) = (x.cast::<f64>(), u.cast::<f64>());
    // SAFETY: the caller's `len` entries of `x` and `u`
    unsafe {
        for k in 0..len / 2 {
            let uv = _mm256_loadu_pd(up.add(4 * k));
            let swapped = _mm256_permute_pd(uv, 0b0101);
            let prod = _mm256_addsub_pd(_mm256_mul_pd(re, uv), _mm256_mul_pd(im, swapped));
            let xv = _mm256_loadu_pd(xp.add(4 * k));
            _mm256_storeu_pd(xp.add(4 * k), _mm256_sub_pd(xv, prod));
        }
        if len % 2 == 1 {
            RowOp::Sub.scalar(&mut *x.add(len - 1), l, *u.add(len - 1));
        }
    }
}

/// `o[j] -= g[a] y_a[j]` for every `a < terms` in turn and every `j <
/// cols`, `y_a` at `ys + a ld`: [`sub_products`]' operations, by pointers.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn sub_products_raw(
    o: *mut c64,
    cols: usize,
    g: *const c64,
    terms: usize,
    ys: *const c64,
    ld: usize,
) {
    use std::arch::x86_64::{
        _mm256_addsub_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_permute_pd, _mm256_set1_pd,
        _mm256_storeu_pd, _mm256_sub_pd,
    };
    let (op, yp) = (o.cast::<f64>(), ys.cast::<f64>());
    // SAFETY: the caller's `cols` entries of `o` and of each `y_a`, `terms` of `g`
    unsafe {
        for k in 0..cols / 2 {
            let mut s = _mm256_loadu_pd(op.add(4 * k));
            for a in 0..terms {
                let l = *g.add(a);
                let u = _mm256_loadu_pd(yp.add(2 * a * ld + 4 * k));
                let prod = _mm256_addsub_pd(
                    _mm256_mul_pd(_mm256_set1_pd(l.re), u),
                    _mm256_mul_pd(_mm256_set1_pd(l.im), _mm256_permute_pd(u, 0b0101)),
                );
                s = _mm256_sub_pd(s, prod);
            }
            _mm256_storeu_pd(op.add(4 * k), s);
        }
        if cols % 2 == 1 {
            let j = cols - 1;
            for a in 0..terms {
                RowOp::Sub.scalar(&mut *o.add(j), *g.add(a), *ys.add(a * ld + j));
            }
        }
    }
}

/// `o[j] *= v` for `j < cols`, two entries a step: `(o.re v.re - o.im
/// v.im, o.im v.re + o.re v.im)`, the products with their operands in
/// `MulAssign`'s order and its sums, so its bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn scale_raw(o: *mut c64, cols: usize, v: c64) {
    use std::arch::x86_64::{
        _mm256_addsub_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_permute_pd, _mm256_set1_pd,
        _mm256_storeu_pd,
    };
    let (re, im) = (_mm256_set1_pd(v.re), _mm256_set1_pd(v.im));
    let op = o.cast::<f64>();
    // SAFETY: the caller's `cols` entries of `o`
    unsafe {
        for k in 0..cols / 2 {
            let s = _mm256_loadu_pd(op.add(4 * k));
            // [o.re v.re, o.im v.re] and [o.im v.im, o.re v.im]
            let prod = _mm256_addsub_pd(
                _mm256_mul_pd(s, re),
                _mm256_mul_pd(_mm256_permute_pd(s, 0b0101), im),
            );
            _mm256_storeu_pd(op.add(4 * k), prod);
        }
        if cols % 2 == 1 {
            *o.add(cols - 1) *= v;
        }
    }
}

/// [`solve_augmented_in_place`] by slices and the row kernels (AVX if
/// `avx`): without AVX the solve, and the truth the AVX kernel's tests
/// compare with.
#[inline(always)]
fn solve_augmented_body(avx: bool, a: &mut [c64], n: usize, nrhs: usize) -> f64 {
    let ld = n + nrhs;
    debug_assert_eq!(a.len(), n * ld);
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for k in 0..n {
        let Some((p, best)) = pivot(k, n - 1, |i| a[i * ld + k].norm_sqr()) else {
            return 0.0;
        };
        if p != k {
            // columns k.. of both rows: the matrix's part and the right-hand sides
            let (top, bottom) = a.split_at_mut(p * ld);
            top[k * ld + k..(k + 1) * ld].swap_with_slice(&mut bottom[k..ld]);
        }
        lo = lo.min(best);
        hi = hi.max(best);
        let inv = c64::new(1.0, 0.0) / a[k * ld + k];
        let (top, bottom) = a.split_at_mut((k + 1) * ld);
        let pivot_row = &top[k * ld + k + 1..(k + 1) * ld];
        for row in bottom.chunks_exact_mut(ld) {
            let l = row[k] * inv;
            if l == c64::new(0.0, 0.0) {
                continue;
            }
            sub_scaled(avx, &mut row[k + 1..], l, pivot_row);
        }
    }
    for k in (0..n).rev() {
        let inv = c64::new(1.0, 0.0) / a[k * ld + k];
        let (upper, lower) = a.split_at_mut((k + 1) * ld);
        let (row, bk) = upper[k * ld + k + 1..].split_at_mut(n - k - 1);
        // each right-hand side's sum runs over j ascending, as one by one
        sub_products(avx, bk, row, lower, ld, n);
        for s in bk.iter_mut() {
            *s *= inv;
        }
    }
    if hi > 0.0 {
        (lo / hi).sqrt()
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::Solve;

    /// Lower and upper bandwidth of the nonzero pattern `nz(i, j)` of an n x n matrix.
    fn bandwidths(n: usize, nz: impl Fn(usize, usize) -> bool) -> (usize, usize) {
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

    /// Seeded uniform numbers on [-0.5, 0.5) (a linear congruential generator).
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        }
    }

    fn bits(v: &[c64]) -> Vec<(u64, u64)> {
        v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
    }

    /// Truth: IEEE arithmetic, the complex product written out (`l u =
    /// (l.re u.re - l.im u.im, l.re u.im + l.im u.re)`, each operation
    /// rounded once, no fused multiply-add), then scaled part by part and
    /// added entry by entry. The row kernels with and without AVX give
    /// those bits, signs of zero included, at every length from 0 to 9
    /// (pairs and an odd last entry), over signed zeros, tiny, huge and
    /// cancelling entries.
    #[test]
    fn row_kernels_are_the_written_out_complex_operations_to_the_bit() {
        let values = [1.5, -2.25, 0.0, -0.0, 3.0e-300, -7.0e10, 1.0, -1.0, 0.1];
        let pick = |k: usize| values[k % values.len()];
        let product = |l: c64, u: c64| c64 {
            re: l.re * u.re - l.im * u.im,
            im: l.re * u.im + l.im * u.re,
        };
        let mut checked = 0;
        for n in 0..10 {
            for seed in 0..40 {
                let l = c64::new(pick(seed), pick(seed / 3 + 1));
                let e = pick(seed / 2 + 5);
                let u: Vec<c64> = (0..n + 1)
                    .map(|j| c64::new(pick(seed + 2 * j), pick(seed * 7 + j)))
                    .collect();
                let x: Vec<c64> = (0..n)
                    .map(|j| c64::new(pick(seed * 5 + j + 3), pick(seed + 3 * j)))
                    .collect();
                let sub: Vec<c64> = x.iter().zip(&u).map(|(&x, &u)| x - product(l, u)).collect();
                let add: Vec<c64> = x.iter().zip(&u).map(|(&x, &u)| x + product(l, u)).collect();
                let times: Vec<c64> = x
                    .iter()
                    .zip(&u)
                    .map(|(&x, &u)| {
                        let p = product(l, u);
                        c64::new(x.re + p.re * e, x.im + p.im * e)
                    })
                    .collect();
                for avx in [false, has_avx()] {
                    let mut y = x.clone();
                    sub_scaled(avx, &mut y, l, &u);
                    assert_eq!(bits(&y), bits(&sub), "sub, n {n}, seed {seed}, avx {avx}");
                    let mut y = x.clone();
                    add_scaled(avx, &mut y, l, &u);
                    assert_eq!(bits(&y), bits(&add), "add, n {n}, seed {seed}, avx {avx}");
                    let mut y = x.clone();
                    add_scaled_times(avx, &mut y, l, &u, e);
                    assert_eq!(
                        bits(&y),
                        bits(&times),
                        "times, n {n}, seed {seed}, avx {avx}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked >= 400);
    }

    /// The products tests' entry parts: signed zeros, tiny and huge
    /// magnitudes and plain values in a fixed order, so that each kernel
    /// meets every kind in every lane.
    fn hard_part(k: usize) -> f64 {
        const P: [f64; 10] = [
            0.0, -0.0, 1.5, -2.75, 3.0e-300, -4.0e150, 1.0e-8, -7.0e10, 1.0, 0.3,
        ];
        P[(k * 7 + k / 10) % P.len()]
    }

    /// Truth: IEEE arithmetic, the row kernel applied once per term
    /// ([`sub_scaled`] and [`add_scaled`] without AVX, the written-out
    /// complex operations).
    /// Holding each pair of entries in a register over every term gives
    /// the same bits, for even and odd row lengths, signed zeros, tiny and
    /// huge parts, with AVX and without; no term leaves `o` as it was.
    #[test]
    fn products_held_in_registers_are_the_row_kernel_s_bits() {
        let part = hard_part;
        let c = c64::new;
        for (terms, cols) in [(0, 3), (1, 1), (2, 2), (4, 6), (4, 7), (3, 9), (11, 4)] {
            let (ld, at) = (terms + cols + 1, terms);
            let ys: Vec<c64> = (0..terms.max(1) * ld)
                .map(|k| c(part(k), part(5 * k + 2)))
                .collect();
            let g: Vec<c64> = (0..terms).map(|a| c(part(a + 4), part(a + 9))).collect();
            let x: Vec<c64> = (0..cols).map(|j| c(part(j + 6), part(2 * j))).collect();
            let (mut want, mut want_add) = (x.clone(), x.clone());
            for (a, &l) in g.iter().enumerate() {
                sub_scaled(false, &mut want, l, &ys[a * ld + at..]);
                add_scaled(false, &mut want_add, l, &ys[a * ld + at..]);
            }
            for avx in [false, has_avx()] {
                let mut got = x.clone();
                sub_products(avx, &mut got, &g, &ys, ld, at);
                assert_eq!(bits(&got), bits(&want), "{terms} terms, {cols} columns");
                let mut got = x.clone();
                add_products(avx, &mut got, &g, &ys, ld, at);
                assert_eq!(
                    bits(&got),
                    bits(&want_add),
                    "add, {terms} terms, {cols} columns"
                );
            }
        }
    }

    /// Truth: IEEE arithmetic, the row kernel applied once per term
    /// ([`add_scaled_times`] without AVX, the written-out complex
    /// operations scaled part by part). Holding each pair of entries in a
    /// register over every term gives the same bits, for even and odd row
    /// lengths, signed zeros, tiny and huge parts and scales, with AVX and
    /// without, started from the source row whatever the output held; no
    /// term gives the source.
    #[test]
    fn scaled_products_held_in_registers_are_the_row_kernel_s_bits() {
        let part = hard_part;
        let c = c64::new;
        for (terms, cols) in [(0, 3), (1, 1), (2, 2), (2, 4), (2, 5), (3, 9), (11, 4)] {
            let us: Vec<c64> = (0..terms * cols)
                .map(|k| c(part(k + 1), part(3 * k + 2)))
                .collect();
            let l: Vec<c64> = (0..terms).map(|a| c(part(a + 4), part(a + 9))).collect();
            let e: Vec<f64> = (0..terms).map(|a| part(2 * a + 3) - 0.5).collect();
            let x: Vec<c64> = (0..cols).map(|j| c(part(j + 6), part(2 * j))).collect();
            let mut want = x.clone();
            for a in 0..terms {
                add_scaled_times(false, &mut want, l[a], &us[a * cols..], e[a]);
            }
            for avx in [false, has_avx()] {
                // started from `x`, written over whatever `o` held
                let mut got = vec![c(9.0, -9.0); cols];
                add_products_times(avx, &mut got, &x, &l, &e, &us);
                assert_eq!(bits(&got), bits(&want), "{terms} terms, {cols} columns");
            }
        }
    }

    // Truth: faer's dense LU on the same banded system (random, seeded),
    // including a matrix whose leading entries force row swaps.
    #[test]
    fn matches_dense_lu() {
        let n = 17;
        let (kl, ku) = (3, 2);
        let mut rnd = uniform(12345);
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

    // Truth: the dense-stored solve (itself checked against faer above) on
    // the same full matrices and right-hand sides, kept apart: the
    // augmented solve makes the same operations on every entry in the same
    // order, so the same bits (solution and pivot ratio), with and without
    // AVX; and faer's dense LU to round-off. Orders 1 to 13, 0 to 5
    // right-hand sides (rows of odd and even length), small diagonals that
    // force interchanges, exact zeros below the diagonal (rows the
    // elimination passes over), zero right-hand side rows, and a singular
    // matrix (ratio 0 both).
    #[test]
    fn augmented_solve_gives_the_separate_solve_s_bits() {
        let mut rnd = uniform(24681357);
        let mut checked = 0;
        for n in 1..=13 {
            for nrhs in 0..=5 {
                let mut a = vec![c64::new(0.0, 0.0); n * n];
                for i in 0..n {
                    for j in 0..n {
                        // every fifth entry below the diagonal an exact zero
                        if i <= j || (i * 7 + j) % 5 != 0 {
                            a[i * n + j] = c64::new(rnd(), rnd());
                        }
                    }
                    a[i * n + i] *= 1e-3;
                }
                let b: Vec<c64> = (0..n * nrhs)
                    .map(|k| match k / nrhs.max(1) % 4 {
                        1 => c64::new(0.0, 0.0),
                        _ => c64::new(rnd(), rnd()),
                    })
                    .collect();
                let (mut ad, mut bd) = (a.clone(), b.clone());
                let w = n.max(1) - 1;
                let rd = solve_in_place(&mut ad, n, w, w, &mut bd, nrhs);
                for avx in [false, has_avx()] {
                    let mut aug = Vec::with_capacity(n * (n + nrhs));
                    for i in 0..n {
                        aug.extend_from_slice(&a[i * n..(i + 1) * n]);
                        aug.extend_from_slice(&b[i * nrhs..(i + 1) * nrhs]);
                    }
                    let ra = if avx {
                        #[cfg(target_arch = "x86_64")]
                        // SAFETY: `has_avx` said the CPU has AVX
                        let r = unsafe { solve_augmented_avx(&mut aug, n, nrhs) };
                        #[cfg(not(target_arch = "x86_64"))]
                        let r = solve_augmented_body(false, &mut aug, n, nrhs);
                        r
                    } else {
                        solve_augmented_body(false, &mut aug, n, nrhs)
                    };
                    assert_eq!(ra.to_bits(), rd.to_bits(), "ratio, n {n}, nrhs {nrhs}");
                    let x: Vec<c64> = (0..n)
                        .flat_map(|i| aug[i * (n + nrhs) + n..(i + 1) * (n + nrhs)].to_vec())
                        .collect();
                    assert_eq!(bits(&x), bits(&bd), "n {n}, nrhs {nrhs}, avx {avx}");
                    checked += 1;
                }
                if nrhs > 0 {
                    let full = faer::Mat::<c64>::from_fn(n, n, |i, j| a[i * n + j]);
                    let rhs = faer::Mat::<c64>::from_fn(n, nrhs, |i, r| b[i * nrhs + r]);
                    let x = full.partial_piv_lu().solve(&rhs);
                    for k in 0..n * nrhs {
                        let e = x[(k / nrhs, k % nrhs)];
                        assert!((bd[k] - e).norm() < 1e-8 * e.norm().max(1.0), "n {n}");
                    }
                }
            }
        }
        assert!(checked >= 13 * 6);
        // a zero column: singular, ratio 0, and the right-hand sides'
        // partial values the plain body's to the bit (the grid update
        // reads them whatever the ratio)
        for nrhs in [1, 2, 5] {
            let n = 4;
            let aug: Vec<c64> = (0..n * (n + nrhs))
                .map(|k| match k % (n + nrhs) {
                    2 => c64::new(0.0, 0.0),
                    _ => c64::new(rnd(), rnd()),
                })
                .collect();
            let mut plain = aug.clone();
            assert_eq!(solve_augmented_body(false, &mut plain, n, nrhs), 0.0);
            let mut fast = aug.clone();
            assert_eq!(solve_augmented_in_place(&mut fast, n, nrhs), 0.0);
            let last = |v: &[c64]| -> Vec<c64> {
                (0..n)
                    .flat_map(|i| v[i * (n + nrhs) + n..(i + 1) * (n + nrhs)].to_vec())
                    .collect()
            };
            assert_eq!(bits(&last(&fast)), bits(&last(&plain)), "nrhs {nrhs}");
        }
    }

    // Truth: the plain body by slices and the row kernels without AVX
    // (itself the separate solve's bits, above) on the orders and widths
    // the reduced rotors and the grid update solve and past them (1 to
    // 24 unknowns, 0 to 9 right-hand sides: odd and even rows and columns),
    // with interchanges, exact zeros below the diagonal, signed zeros, and
    // tiny and huge entries: the AVX kernel by pointers gives the same
    // solution and pivot ratio to the bit.
    #[test]
    fn the_augmented_kernel_by_pointers_is_the_plain_body_s_bits() {
        if !has_avx() {
            return;
        }
        let mut rnd = uniform(97531);
        let special = [0.0, -0.0, 1e-300, -3e200, 1.0];
        let mut checked = 0;
        for n in 1..=24 {
            for nrhs in 0..=9 {
                let ld = n + nrhs;
                let aug: Vec<c64> = (0..n * ld)
                    .map(|k| {
                        let (i, j) = (k / ld, k % ld);
                        match (i * 11 + j * 3 + n) % 7 {
                            0 if i > j => c64::new(0.0, 0.0),
                            1 => c64::new(special[(i + j) % 5], rnd()),
                            _ if i == j => c64::new(rnd() * 1e-3, rnd() * 1e-3),
                            _ => c64::new(rnd(), rnd()),
                        }
                    })
                    .collect();
                let mut plain = aug.clone();
                let rp = solve_augmented_body(false, &mut plain, n, nrhs);
                let mut fast = aug;
                let rf = solve_augmented_in_place(&mut fast, n, nrhs);
                assert_eq!(rf.to_bits(), rp.to_bits(), "ratio, n {n}, nrhs {nrhs}");
                for i in 0..n {
                    let row = i * ld + n..(i + 1) * ld;
                    assert_eq!(
                        bits(&fast[row.clone()]),
                        bits(&plain[row]),
                        "n {n}, nrhs {nrhs}, row {i}"
                    );
                }
                checked += 1;
            }
        }
        assert_eq!(checked, 24 * 10);
    }

    // Truth: the dense-stored solve (itself checked against faer above) on
    // the same matrices. Band storage with row profiles must do the same
    // operations on every entry that can be nonzero, so the same bits; and
    // faer's dense LU to round-off. Rows of different widths, small
    // diagonals that force interchanges, several right-hand sides.
    #[test]
    fn band_storage_gives_the_dense_stored_bits() {
        let n = 23;
        let (kl, ku) = (3, 4);
        let mut rnd = uniform(987654321);
        // row i reaches column i + ku only on every third row
        let ends: Vec<usize> = (0..n)
            .map(|i| (i + if i % 3 == 0 { ku } else { 2 }).min(n - 1))
            .collect();
        let mut dense = vec![c64::new(0.0, 0.0); n * n];
        for i in 0..n {
            for j in i.saturating_sub(kl)..=ends[i] {
                dense[i * n + j] = c64::new(rnd(), rnd());
            }
            dense[i * n + i] *= 1e-3;
        }
        let nrhs = 3;
        let rhs: Vec<c64> = (0..n * nrhs)
            .map(|k| {
                // leading zero rows, as the unbalance forces have
                if k / nrhs < 5 {
                    c64::new(0.0, 0.0)
                } else {
                    c64::new(rnd(), rnd())
                }
            })
            .collect();
        let mut band = Band::default();
        band.reset(n, kl, ku, Some(&ends));
        for i in 0..n {
            for j in i.saturating_sub(kl)..=ends[i] {
                band.add(i, j, dense[i * n + j]);
            }
        }
        let full = faer::Mat::<c64>::from_fn(n, n, |i, j| dense[i * n + j]);
        let b = faer::Mat::<c64>::from_fn(n, nrhs, |i, r| rhs[i * nrhs + r]);
        let x = full.partial_piv_lu().solve(&b);
        let (mut xb, mut xd) = (rhs.clone(), rhs.clone());
        let rb = band.solve_in_place(&mut xb, nrhs);
        let rd = solve_in_place(&mut dense, n, kl, ku, &mut xd, nrhs);
        assert!(rb > 0.0 && (rb - rd).abs() <= 1e-12 * rd);
        for k in 0..n * nrhs {
            assert_eq!(xb[k].re.to_bits(), xd[k].re.to_bits(), "entry {k}");
            assert_eq!(xb[k].im.to_bits(), xd[k].im.to_bits(), "entry {k}");
            let e = x[(k / nrhs, k % nrhs)];
            assert!((xb[k] - e).norm() < 1e-9 * e.norm().max(1.0));
        }
    }
}
