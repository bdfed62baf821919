//! A rotor's harmonic system reduced around a few speeds: its Galerkin
//! projection on the span of its exact solutions there.
//!
//! If the exact solution at a speed lies in the span of the basis, the
//! projected system gives it back, so the reduced model is exact at the
//! speeds its basis was solved at and a rational interpolant in between. It
//! has a few unknowns (speeds times right-hand sides) however many DOFs the
//! rotor has: what the optimiser's off-grid peak searches need, at a cost
//! that does not grow with the model.

use super::banded;
use super::harmonic::fill_rhs;
use super::unbalance::HarmonicSolver;
use super::LinearSystem;
use crate::error::AnalysisError;
use crate::model::UnbalanceCase;
use crate::units::rad_s_to_rpm;
use faer::c64;

/// A basis vector whose part outside the others' span is below this
/// fraction of its length adds nothing the others do not carry.
const DEPENDENT: f64 = 1e-10;

const ZERO: c64 = c64::new(0.0, 0.0);

/// The working memory of [`ReducedHarmonic::solve_some_in`].
#[derive(Debug, Clone, Default)]
pub struct ReducedScratch {
    /// The reduced system at the speed beside its right-hand sides, then
    /// its LU beside the solution.
    hr: Vec<c64>,
    /// The speed-dependent links' entries.
    links: Vec<(usize, usize, f64, f64)>,
    /// The values at the outputs.
    out: Vec<c64>,
}

/// The harmonic system `H(w) = P0 + w P1 + w^2 P2` (with the dampers and
/// the speed-dependent links) projected on an orthonormal basis `V`.
#[derive(Debug, Clone)]
pub struct ReducedHarmonic {
    /// Unknowns of the reduced system.
    m: usize,
    /// Unbalance cases among the right-hand sides.
    nc: usize,
    /// Right-hand sides.
    nrhs: usize,
    /// `V^H P_k V`, m x m row-major.
    a: [Vec<c64>; 3],
    /// `V^H` of the right-hand sides (m x nrhs): the unbalance at 1 rad/s
    /// (it grows as w^2), then the unit loads.
    rhs: Vec<c64>,
    /// The rows of `V` where dampers and speed-dependent links act, by unknown.
    rows: Vec<(usize, Vec<c64>)>,
    /// `V` at the outputs, times each output's forward-whirl factor.
    out: Vec<Vec<c64>>,
}

impl ReducedHarmonic {
    /// Project `sys` on its solutions `solutions` (each as
    /// [`super::harmonic::HarmonicWorkspace::solution`] gives it, for
    /// `cases` and `unit_loads`), keeping the amplitudes at the DOFs
    /// `outputs`. `None` for the dense solver, which has no stored
    /// coefficients to project.
    pub fn new(
        sys: &LinearSystem,
        cases: &[UnbalanceCase],
        unit_loads: &[usize],
        solutions: &[&[c64]],
        outputs: &[usize],
    ) -> Option<ReducedHarmonic> {
        #[cfg(target_arch = "x86_64")]
        if banded::has_avx() {
            // SAFETY: the CPU has AVX
            return unsafe { Self::new_avx(sys, cases, unit_loads, solutions, outputs) };
        }
        Self::new_body(false, sys, cases, unit_loads, solutions, outputs)
    }

    /// [`ReducedHarmonic::new`] compiled for AVX, the row kernels
    /// ([`banded::add_scaled`], [`banded::sub_scaled`]) inlined: the same
    /// operations in the same order, never fused, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn new_avx(
        sys: &LinearSystem,
        cases: &[UnbalanceCase],
        unit_loads: &[usize],
        solutions: &[&[c64]],
        outputs: &[usize],
    ) -> Option<ReducedHarmonic> {
        Self::new_body(true, sys, cases, unit_loads, solutions, outputs)
    }

    #[inline(always)]
    fn new_body(
        avx: bool,
        sys: &LinearSystem,
        cases: &[UnbalanceCase],
        unit_loads: &[usize],
        solutions: &[&[c64]],
        outputs: &[usize],
    ) -> Option<ReducedHarmonic> {
        let h = &sys.harmonic;
        if matches!(h, HarmonicSolver::General) {
            return None;
        }
        let nrhs = cases.len() + unit_loads.len();
        let n = solutions.first().map_or(0, |s| s.len() / nrhs);
        let v = orthonormal_rows(avx, n, nrhs, solutions);
        let m = v.len() / n.max(1);
        let mut w = [vec![ZERO; n * m], vec![ZERO; n * m], vec![ZERO; n * m]];
        h.for_each_coefficient(|r, c, p| {
            for (wk, pk) in w.iter_mut().zip(p) {
                banded::add_scaled(avx, &mut wk[r * m..(r + 1) * m], pk, &v[c * m..(c + 1) * m]);
            }
        });
        let a = w.map(|wk| project(avx, &v, &wk, n, m, m));
        let mut f = Vec::new();
        fill_rhs(sys, cases, unit_loads, 1.0, &mut f, n);
        let rhs = project(avx, &v, &f, n, m, nrhs);
        let row = |k: usize| v[k * m..(k + 1) * m].to_vec();
        let mut acting: Vec<usize> = sys
            .damper_impedances(0.0)
            .iter()
            .flat_map(|&(x, _)| [x, x + 1])
            .chain(speed_delta_dofs(sys))
            .filter_map(|dof| h.equation(dof))
            .collect();
        acting.sort_unstable();
        acting.dedup();
        let out = outputs
            .iter()
            .map(|&dof| {
                let (k, factor) = h.unknown(dof);
                row(k).into_iter().map(|x| factor * x).collect()
            })
            .collect();
        Some(ReducedHarmonic {
            m,
            nc: cases.len(),
            nrhs,
            a,
            rhs,
            rows: acting.into_iter().map(|k| (k, row(k))).collect(),
            out,
        })
    }

    /// The amplitudes at the outputs at speed `omega` (rad/s):
    /// `out[o][col]`, the unbalance cases first, then the unit loads. A
    /// singular reduced system is an error naming `context`.
    pub fn solve(
        &self,
        sys: &LinearSystem,
        omega: f64,
        context: &str,
    ) -> Result<Vec<Vec<c64>>, AnalysisError> {
        let outputs: Vec<usize> = (0..self.out.len()).collect();
        let cols: Vec<usize> = (0..self.nrhs).collect();
        self.solve_some(sys, omega, context, &outputs, &cols)
    }

    /// [`ReducedHarmonic::solve`] for the outputs `outputs` and the
    /// right-hand sides `cols` only: `out[i][col]` for output `outputs[i]`,
    /// zero in the columns left out. The elimination of each right-hand
    /// side and each output's sum do not depend on the others, so every
    /// value is the full solve's to the bit (what a peak search of one
    /// curve needs, at a fraction of the cost).
    pub fn solve_some(
        &self,
        sys: &LinearSystem,
        omega: f64,
        context: &str,
        outputs: &[usize],
        cols: &[usize],
    ) -> Result<Vec<Vec<c64>>, AnalysisError> {
        let mut scratch = ReducedScratch::default();
        let values = self.solve_some_in(sys, omega, context, outputs, cols, &mut scratch)?;
        let nk = cols.len();
        Ok((0..outputs.len())
            .map(|i| {
                let mut row = vec![ZERO; self.nrhs];
                for (j, &col) in cols.iter().enumerate() {
                    row[col] = values[i * nk + j];
                }
                row
            })
            .collect())
    }

    /// [`ReducedHarmonic::solve_some`] in working memory kept across calls
    /// (a peak search's evaluations), without an allocation once it has
    /// grown: output `outputs[i]` in right-hand side `cols[j]` is entry
    /// `i * cols.len() + j` of the slice returned, the same bits.
    pub fn solve_some_in<'s>(
        &self,
        sys: &LinearSystem,
        omega: f64,
        context: &str,
        outputs: &[usize],
        cols: &[usize],
        scratch: &'s mut ReducedScratch,
    ) -> Result<&'s [c64], AnalysisError> {
        #[cfg(target_arch = "x86_64")]
        if banded::has_avx() {
            // SAFETY: the CPU has AVX
            return unsafe { self.solve_some_avx(sys, omega, context, outputs, cols, scratch) };
        }
        self.solve_some_body(false, sys, omega, context, outputs, cols, scratch)
    }

    /// [`ReducedHarmonic::solve_some_in`] compiled for AVX, the row kernel
    /// [`banded::add_scaled`] inlined: the same operations in the same
    /// order, never fused, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn solve_some_avx<'s>(
        &self,
        sys: &LinearSystem,
        omega: f64,
        context: &str,
        outputs: &[usize],
        cols: &[usize],
        scratch: &'s mut ReducedScratch,
    ) -> Result<&'s [c64], AnalysisError> {
        self.solve_some_body(true, sys, omega, context, outputs, cols, scratch)
    }

    #[allow(clippy::too_many_arguments)] // solve_some_in's, and the kernels' choice
    #[inline(always)]
    fn solve_some_body<'s>(
        &self,
        avx: bool,
        sys: &LinearSystem,
        omega: f64,
        context: &str,
        outputs: &[usize],
        cols: &[usize],
        scratch: &'s mut ReducedScratch,
    ) -> Result<&'s [c64], AnalysisError> {
        let (m, nrhs, nk) = (self.m, self.nrhs, cols.len());
        let w2 = omega * omega;
        let ReducedScratch { hr, links, out } = scratch;
        // the system and its right-hand sides as one augmented matrix, row
        // by row `[H_r | B_r]` ([`banded::solve_augmented_in_place`]);
        // `a0 + a1 w + a2 w^2` part by part (what the complex operations
        // do, in their order)
        let [a0, a1, a2] = &self.a;
        let ld = m + nk;
        // every entry is written below: sized, not zeroed, at each speed
        if hr.len() != m * ld {
            hr.clear();
            hr.resize(m * ld, ZERO);
        }
        for (r, out) in hr.chunks_exact_mut(ld.max(1)).enumerate() {
            let row = r * m..(r + 1) * m;
            let (h, b) = out.split_at_mut(m);
            polynomial_row(
                avx,
                h,
                &a0[row.clone()],
                &a1[row.clone()],
                &a2[row],
                omega,
                w2,
            );
            let rhs = &self.rhs[r * nrhs..(r + 1) * nrhs];
            for (b, &c) in b.iter_mut().zip(cols) {
                *b = if c < self.nc { rhs[c] * w2 } else { rhs[c] };
            }
        }
        let h = &sys.harmonic;
        let s = c64::new(0.0, omega);
        for (x, z) in sys.each_damper_impedance(omega) {
            let zz = z.at(s);
            for k in [x, x + 1].into_iter().filter_map(|d| h.equation(d)) {
                self.add_outer(avx, hr, ld, k, k, zz);
            }
        }
        sys.model.speed_delta_into(omega, links);
        for &(i, j, dk, dc) in links.iter() {
            if let (Some(ki), Some(kj)) = (h.equation(i), h.equation(j)) {
                self.add_outer(avx, hr, ld, ki, kj, c64::new(dk, omega * dc));
            }
        }
        let ratio = banded::solve_augmented_in_place(hr, m, nk);
        // the solution: each row's last `nk` entries; whether every part
        // is finite by a fold over them all (no exit a part)
        let finite = hr
            .chunks_exact(ld.max(1))
            .flat_map(|row| &row[m..])
            .fold(true, |ok, v| ok & v.re.is_finite() & v.im.is_finite());
        if !(ratio > 1e-15) || !finite {
            return Err(AnalysisError::Singular {
                context: context.into(),
                speed_rpm: rad_s_to_rpm(omega),
                pivot_ratio: ratio,
            });
        }
        out.clear();
        out.resize(outputs.len() * nk, ZERO);
        for (&o, out) in outputs.iter().zip(out.chunks_exact_mut(nk.max(1))) {
            // each sum from zero, term by term in `a`'s order, as
            // `Iterator::sum` adds: every column's at once, each pair of
            // columns held in a register over the solution's rows
            banded::add_products(avx, out, &self.out[o], hr, ld, m);
        }
        Ok(out)
    }

    /// `hr += v conj(V[ki])^T V[kj]` (rows `ld` apart): an entry of the
    /// full system, projected.
    #[inline(always)]
    fn add_outer(&self, avx: bool, hr: &mut [c64], ld: usize, ki: usize, kj: usize, v: c64) {
        let row = |k: usize| {
            &self
                .rows
                .iter()
                .find(|(r, _)| *r == k)
                .expect("the rows where dampers and links act are kept")
                .1
        };
        let (vi, vj) = (row(ki), row(kj));
        for (a, &x) in vi.iter().enumerate() {
            banded::add_scaled(avx, &mut hr[a * ld..a * ld + self.m], x.conj() * v, vj);
        }
    }
}

/// `h = a0 + a1 w + a2 w^2` entry by entry, each part `(x + y w) + z w^2`
/// rounded as the complex operations round it (no fused multiply-add):
/// with AVX (`avx`) two entries a step, the same operations on each lane,
/// so the same bits. The reduced solve's assembly at each speed (written
/// entry by entry through an iterator it was a third of the solve's own
/// instructions), and the half system's band rows
/// ([`super::harmonic`]).
#[inline(always)]
pub(super) fn polynomial_row(
    avx: bool,
    h: &mut [c64],
    a0: &[c64],
    a1: &[c64],
    a2: &[c64],
    w: f64,
    w2: f64,
) {
    let n = h.len();
    assert!(a0.len() >= n && a1.len() >= n && a2.len() >= n);
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if avx {
        use std::arch::x86_64::{
            _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd, _mm256_storeu_pd,
        };
        // c64 is `repr(C)` (re, im): two of them are four contiguous f64
        let (hp, p0, p1, p2) = (
            h.as_mut_ptr().cast::<f64>(),
            a0.as_ptr().cast::<f64>(),
            a1.as_ptr().cast::<f64>(),
            a2.as_ptr().cast::<f64>(),
        );
        // SAFETY: `avx` says the CPU has AVX; entries 2k and 2k + 1 are
        // inside every slice (the assertion above)
        unsafe {
            let (wv, w2v) = (_mm256_set1_pd(w), _mm256_set1_pd(w2));
            for k in 0..n / 2 {
                let x = _mm256_loadu_pd(p0.add(4 * k));
                let y = _mm256_mul_pd(_mm256_loadu_pd(p1.add(4 * k)), wv);
                let z = _mm256_mul_pd(_mm256_loadu_pd(p2.add(4 * k)), w2v);
                _mm256_storeu_pd(hp.add(4 * k), _mm256_add_pd(_mm256_add_pd(x, y), z));
            }
        }
        done = n / 2 * 2;
    }
    let _ = avx;
    for j in done..n {
        let (x, y, z) = (a0[j], a1[j], a2[j]);
        h[j] = c64::new(x.re + y.re * w + z.re * w2, x.im + y.im * w + z.im * w2);
    }
}

/// The DOFs of the speed-dependent links' entries (the same at every speed).
fn speed_delta_dofs(sys: &LinearSystem) -> Vec<usize> {
    let w0 = sys
        .model
        .links
        .iter()
        .find_map(|l| l.table.as_ref().map(|t| t.speeds_rad_s[0]))
        .unwrap_or(0.0);
    sys.model
        .speed_delta(w0)
        .into_iter()
        .flat_map(|(i, j, _, _)| [i, j])
        .collect()
}

/// An orthonormal basis of the columns of `solutions` (each n x nrhs
/// row-major), by modified Gram-Schmidt done twice, dependent columns left
/// out; returned row-major, n x m.
#[inline(always)]
fn orthonormal_rows(avx: bool, n: usize, nrhs: usize, solutions: &[&[c64]]) -> Vec<c64> {
    let mut basis: Vec<Vec<c64>> = Vec::new();
    for s in solutions {
        for col in 0..nrhs {
            let mut x: Vec<c64> = (0..n).map(|r| s[r * nrhs + col]).collect();
            let before = norm(&x);
            for _ in 0..2 {
                for q in &basis {
                    let d = conj_dot(avx, q, &x);
                    banded::sub_scaled(avx, &mut x, d, q);
                }
            }
            let after = norm(&x);
            if after > DEPENDENT * before && after > 0.0 {
                basis.push(x.into_iter().map(|v| v / after).collect());
            }
        }
    }
    // row by row, each row the basis vectors' entries
    let mut v = Vec::with_capacity(n * basis.len());
    for r in 0..n {
        v.extend(basis.iter().map(|q| q[r]));
    }
    v
}

/// `sum_i conj(q_i) x_i` over the shorter slice, as `Iterator::sum` of
/// the products gives it: from zero, one term at a time in order, each
/// product `conj(q) x = (q.re x.re - (-q.im) x.im, q.re x.im + (-q.im)
/// x.re)` rounded as the complex operations round it. With AVX (`avx`)
/// the products two at a time (the sum still term by term): the same
/// bits. The Gram-Schmidt's dot products, half of a reduced model's own
/// instructions entry by entry.
#[inline(always)]
fn conj_dot(avx: bool, q: &[c64], x: &[c64]) -> c64 {
    let n = q.len().min(x.len());
    let mut acc = ZERO;
    let mut i = 0;
    #[cfg(target_arch = "x86_64")]
    if avx {
        // SAFETY: `avx` says the CPU has AVX
        acc = unsafe { conj_dot_avx(&q[..n], &x[..n]) };
        i = n - n % 2;
    }
    let _ = avx;
    for (a, b) in q[i..n].iter().zip(&x[i..n]) {
        acc += a.conj() * b;
    }
    acc
}

/// [`conj_dot`]'s pairs of terms (slices of one length).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn conj_dot_avx(q: &[c64], x: &[c64]) -> c64 {
    use std::arch::x86_64::{
        _mm256_addsub_pd, _mm256_castpd256_pd128, _mm256_extractf128_pd, _mm256_loadu_pd,
        _mm256_movedup_pd, _mm256_mul_pd, _mm256_permute_pd, _mm256_set1_pd, _mm256_xor_pd,
        _mm_add_pd, _mm_setzero_pd, _mm_storeu_pd,
    };
    assert_eq!(q.len(), x.len());
    let (qp, xp) = (q.as_ptr().cast::<f64>(), x.as_ptr().cast::<f64>());
    let sign = _mm256_set1_pd(-0.0);
    let mut acc = _mm_setzero_pd();
    for k in 0..q.len() / 2 {
        // SAFETY: entries 2k and 2k + 1 of both slices
        unsafe {
            let a = _mm256_loadu_pd(qp.add(4 * k));
            let b = _mm256_loadu_pd(xp.add(4 * k));
            // `conj(a) b`: a.re [b.re, b.im], then -a.im [b.im, b.re]
            let re = _mm256_mul_pd(_mm256_movedup_pd(a), b);
            let minus_im = _mm256_xor_pd(_mm256_permute_pd(a, 0b1111), sign);
            let prod = _mm256_addsub_pd(re, _mm256_mul_pd(minus_im, _mm256_permute_pd(b, 0b0101)));
            acc = _mm_add_pd(acc, _mm256_castpd256_pd128(prod));
            acc = _mm_add_pd(acc, _mm256_extractf128_pd(prod, 1));
        }
    }
    let mut out = [0.0; 2];
    // SAFETY: two f64
    unsafe { _mm_storeu_pd(out.as_mut_ptr(), acc) };
    c64::new(out[0], out[1])
}

fn norm(x: &[c64]) -> f64 {
    x.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt()
}

/// `V^H X` for `V` n x m and `X` n x cols, both row-major: m x cols.
#[inline(always)]
fn project(avx: bool, v: &[c64], x: &[c64], n: usize, m: usize, cols: usize) -> Vec<c64> {
    let mut out = vec![ZERO; m * cols];
    for r in 0..n {
        let (vr, xr) = (&v[r * m..(r + 1) * m], &x[r * cols..(r + 1) * cols]);
        for (a, &va) in vr.iter().enumerate() {
            banded::add_scaled(avx, &mut out[a * cols..(a + 1) * cols], va.conj(), xr);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(v: &[c64]) -> Vec<(u64, u64)> {
        v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
    }

    /// Truth: IEEE arithmetic, `Iterator::sum` of the complex products
    /// `conj(q) x` (what the Gram-Schmidt summed before). The products two
    /// at a time with AVX, and without, give the same bits, for odd and
    /// even lengths, signed zeros, tiny and huge parts, and slices of
    /// unequal length (the shorter one's terms).
    #[test]
    fn the_conjugate_dot_product_is_the_iterator_sum_to_the_bit() {
        let parts = [
            1.5, -2.25, 0.0, -0.0, 3.0e-300, -7.0e10, 1.0e-17, -1.0, 4.0e150,
        ];
        let entry = |k: usize, s: usize| {
            c64::new(
                parts[(k + s) % parts.len()],
                parts[(5 * k + s + 2) % parts.len()],
            )
        };
        for (nq, nx) in [(0, 0), (1, 1), (2, 2), (7, 7), (28, 28), (5, 9), (12, 3)] {
            for s in 0..parts.len() {
                let q: Vec<c64> = (0..nq).map(|k| entry(k, s)).collect();
                let x: Vec<c64> = (0..nx).map(|k| entry(k + 3, 2 * s + 1)).collect();
                let want: c64 = q.iter().zip(&x).map(|(a, b)| a.conj() * b).sum();
                for avx in [false, banded::has_avx()] {
                    let got = conj_dot(avx, &q, &x);
                    assert_eq!(bits(&[got]), bits(&[want]), "{nq}, {nx}, {s}, avx {avx}");
                }
            }
        }
    }

    /// Truth: IEEE arithmetic, each part `(x + y w) + z w^2` as the solve
    /// assembled it entry by entry before. The row kernel, with AVX and
    /// without, gives the same bits (signed zeros, tiny and huge parts
    /// included) for rows of odd and even length.
    #[test]
    fn the_polynomial_row_is_the_entrywise_sum_to_the_bit() {
        let parts = [1.5, -2.25, 0.0, -0.0, 3.0e-300, -7.0e10, 1.0e-17, -1.0];
        let entry = |k: usize, s: usize| {
            c64::new(
                parts[(k + s) % parts.len()],
                parts[(3 * k + s + 1) % parts.len()],
            )
        };
        for n in [0, 1, 2, 5, 18] {
            let a: [Vec<c64>; 3] = [0, 1, 2].map(|s| (0..n).map(|k| entry(k, s)).collect());
            for (w, w2) in [(0.0, 0.0), (314.159, 314.159 * 314.159), (-0.0, 1.0e-300)] {
                let expected: Vec<c64> = (0..n)
                    .map(|j| {
                        let (x, y, z) = (a[0][j], a[1][j], a[2][j]);
                        c64::new(x.re + y.re * w + z.re * w2, x.im + y.im * w + z.im * w2)
                    })
                    .collect();
                for avx in [false, banded::has_avx()] {
                    let mut h = vec![ZERO; n];
                    polynomial_row(avx, &mut h, &a[0], &a[1], &a[2], w, w2);
                    assert_eq!(bits(&h), bits(&expected), "n = {n}, w = {w}, avx {avx}");
                }
            }
        }
    }
}
