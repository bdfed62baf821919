//! Band matrices in compact storage, for the full model's eigen-solutions:
//! an ordering that makes a rotor model narrow (reverse Cuthill-McKee), a
//! complex LU with partial pivoting that also solves with its conjugate
//! transpose, and a real symmetric LDL^T without pivoting whose negative
//! pivots count the eigenvalues below a shift (Sylvester's law of inertia).
//!
//! A shaft line couples each node to the next only, so its matrices have a
//! band of about eight; support masses, dampers' electromagnet states and
//! links between arbitrary points are placed by the ordering.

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
/// room pivoting needs above the band.
#[derive(Debug, Clone)]
pub struct BandLu {
    n: usize,
    kl: usize,
    ku: usize,
    width: usize,
    a: Vec<c64>,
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

    /// Factorise. Returns the ratio of the smallest to the largest pivot
    /// magnitude: 0 when the matrix is singular (then nothing may be solved).
    pub fn factor(&mut self) -> f64 {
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
                if l == c64::new(0.0, 0.0) {
                    continue;
                }
                for (dst, &u) in row_i[off + 1..off + 1 + (last_col - k)]
                    .iter_mut()
                    .zip(&row_k[1..])
                {
                    *dst -= l * u;
                }
            }
        }
        self.factored = true;
        if hi > 0.0 {
            lo.sqrt() / hi.sqrt()
        } else {
            0.0
        }
    }

    /// Solve `A x = b` in place (after [`BandLu::factor`]).
    pub fn solve(&self, b: &mut [c64]) {
        debug_assert!(self.factored);
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        for k in 0..n {
            let p = self.pivots[k];
            if p != k {
                b.swap(k, p);
            }
            let bk = b[k];
            for i in k + 1..=(k + kl).min(n - 1) {
                b[i] -= self.at(i, k) * bk;
            }
        }
        for k in (0..n).rev() {
            let mut s = b[k];
            for j in k + 1..=(k + kl + ku).min(n - 1) {
                s -= self.at(k, j) * b[j];
            }
            b[k] = s / self.at(k, k);
        }
    }

    /// Solve `A^H y = b` in place (after [`BandLu::factor`]): with
    /// `U = E_{n-1} P_{n-1} ... E_0 P_0 A`, `y = P_0 E_0^H ... P_{n-1} E_{n-1}^H U^-H b`.
    pub fn solve_adjoint(&self, b: &mut [c64]) {
        debug_assert!(self.factored);
        let (n, kl, ku) = (self.n, self.kl, self.ku);
        for k in 0..n {
            let z = b[k] / self.at(k, k).conj();
            b[k] = z;
            for j in k + 1..=(k + kl + ku).min(n - 1) {
                b[j] -= self.at(k, j).conj() * z;
            }
        }
        for k in (0..n).rev() {
            let mut s = b[k];
            for i in k + 1..=(k + kl).min(n - 1) {
                s -= self.at(i, k).conj() * b[i];
            }
            b[k] = s;
            let p = self.pivots[k];
            if p != k {
                b.swap(k, p);
            }
        }
    }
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
mod tests {
    use super::*;
    use faer::linalg::solvers::Solve;

    fn rnd(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    }

    // Truth: faer's dense LU on the same band matrix (random, seeded, with a
    // small diagonal that forces row swaps), for A x = b and A^H y = b.
    #[test]
    fn band_lu_matches_dense_lu_and_its_adjoint() {
        let (n, kl, ku) = (23, 3, 2);
        let mut seed = 7u64;
        let mut band = BandLu::new(n, kl, ku);
        let mut dense = faer::Mat::<c64>::zeros(n, n);
        for i in 0..n {
            for j in i.saturating_sub(kl)..=(i + ku).min(n - 1) {
                let mut v = c64::new(rnd(&mut seed), rnd(&mut seed));
                if i == j {
                    v *= 1e-3;
                }
                band.add(i, j, v);
                dense[(i, j)] = v;
            }
        }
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
