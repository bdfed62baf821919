//! A tolerance scenario's rotor from the nominal one's by exact low-rank
//! updates, not by rebuilding it.
//!
//! Every rotor-side tolerance changes the harmonic system `H` at a few
//! DOFs: a support's stiffness, damping and mass act at the support's DOFs
//! (`dk + i w dc - w^2 dm` per axis, like a damper's impedance), a
//! bearing's linear stiffness between its shaft node and its support
//! (`dk [[1, -1], [-1, 1]]` per axis). So the scenario's system is
//! `H + U D(w) U^T` with `U` the unit vectors of those update DOFs, and
//! by the push-through (Woodbury) identity its response to any load is
//! `x = x0 - W_U D (I + W_UU D)^-1 x0_U`, with `x0` the nominal response
//! and `W_U` the nominal responses to unit loads at the update DOFs: exact,
//! a dense solve of the update DOFs' size per speed. Eccentricity scales
//! each disk's unbalance force, so the nominal responses to each disk's
//! unbalance alone are added to the load columns with the factor - 1.
//!
//! The nominal rotor is solved once per run ([`RotorBasis::new`]) at the
//! grid speeds for its load columns, each toleranced disk alone, the unit
//! loads at the dampers and at the update DOFs. A scenario's grid is then
//! the update at each speed; off the grid (the peak refinements) the same
//! update is made on the nominal rotor reduced around the grid speed on
//! those solutions ([`ReducedHarmonic`]): that is the scenario's full
//! system projected on a basis that holds its exact solutions at the
//! three grid speeds, equal to them there to round-off.

use super::evaluator::{Evaluator, OffGrid, Rows, SpeedData};
use crate::analysis::banded;
use crate::analysis::harmonic::{self, HarmonicWorkspace};
use crate::analysis::reduced::ReducedHarmonic;
use crate::error::AnalysisError;
use crate::model::tolerance::{Parameter, Scenario, Tolerances};
use crate::model::{CaseKind, Model, Point, UnbalanceCase};
use faer::c64;
use rayon::prelude::*;
use std::sync::{Arc, OnceLock};

const ZERO: c64 = c64::new(0.0, 0.0);

/// The nominal rotor's responses that every scenario's update needs.
#[derive(Debug)]
pub struct RotorBasis {
    /// The nominal evaluator.
    pub nominal: Arc<Evaluator>,
    /// The tolerances the basis serves.
    tol: Tolerances,
    /// The update DOFs (x, and y for a two-axis rotor).
    dofs: Vec<usize>,
    /// The disks whose eccentricity scatters.
    disks: Vec<usize>,
    /// `phase[k * nc + c]`: load column c's factor on disk `disks[k]`'s
    /// unbalance alone (`exp(i phase)`, or 0 if the column does not load
    /// it), nc the nominal load columns; by disk, so that a disk's terms
    /// over a row's columns are one pass.
    phase: Vec<c64>,
    /// Load columns: the nominal ones, then each toleranced disk alone.
    cols: Vec<UnbalanceCase>,
    /// Unit loads: the dampers', then the update DOFs'.
    loads: Vec<usize>,
    /// Output DOFs: the evaluator's slots, then the update DOFs.
    outputs: Vec<usize>,
    /// `grid[speed][output][column]`, the columns as `cols` then `loads`.
    grid: Vec<Vec<Vec<c64>>>,
    /// The full solutions at the grid speeds, for the reduced models.
    solutions: Vec<Vec<c64>>,
    /// The extended rotor reduced around each grid speed, made when first needed.
    reduced: Vec<OnceLock<Option<ReducedHarmonic>>>,
}

/// What one scenario changes, in the basis's update DOFs.
#[derive(Debug, Clone, PartialEq)]
pub struct RotorChange {
    /// `[dK, dC, dM]`, each n x n row-major (n update DOFs): `D(w) = dK + i w
    /// dC - w^2 dM`.
    d: [Vec<c64>; 3],
    /// The entries of `D(w)` that can be nonzero, column by column.
    pattern: Pattern,
    /// Each toleranced disk's eccentricity factor minus 1.
    ecc: Vec<f64>,
}

/// The nonzero entries of an n x n row-major matrix by columns: column
/// `b`'s rows `rows[starts[b]..starts[b + 1]]`, ascending.
#[derive(Debug, Clone, PartialEq)]
struct Pattern {
    starts: Vec<usize>,
    rows: Vec<usize>,
}

impl Pattern {
    /// The entries where any of `mats` (n x n, row-major) is nonzero.
    fn of(n: usize, mats: &[Vec<c64>]) -> Self {
        let mut starts = vec![0];
        let mut rows = Vec::new();
        for b in 0..n {
            rows.extend((0..n).filter(|&a| mats.iter().any(|m| m[a * n + b] != ZERO)));
            starts.push(rows.len());
        }
        Pattern { starts, rows }
    }

    /// `v D` appended to `out` (`out[b] = sum_a v[a] D[a][b]`), `dd` the
    /// pattern's entries of `D` in its order: each sum from zero over the
    /// pattern's rows in ascending order. For finite `v` that is the dense
    /// sum to the bit: a skipped term `v[a] * 0` is a zero (of either
    /// sign), the sum from `+0` is never `-0` (`+0 + -0` and an exact
    /// cancellation round to `+0`), and `s + (+-0)` is `s` for every `s`
    /// that is not `-0`.
    #[inline(always)]
    fn times(&self, v: &[c64], dd: &[c64], out: &mut [c64]) {
        for (w, o) in self.starts.windows(2).zip(out) {
            let mut acc = ZERO;
            for (&a, &d) in self.rows[w[0]..w[1]].iter().zip(&dd[w[0]..w[1]]) {
                acc += v[a] * d;
            }
            *o = acc;
        }
    }

    /// [`Pattern::times`] of every row `rows(r)` (r < count) into `out`
    /// (`out[r * n + b]`): with AVX (`avx`) two rows a step, one in each
    /// half of the registers, each half the one-row loop's products and
    /// sums in its order (`acc + d v` with `d v = (d.re v.re - d.im v.im,
    /// d.im v.re + d.re v.im)`, each rounded once, never fused), so the
    /// same bits; an odd last row by the one-row loop. The update's `W_U D`
    /// rows, a quarter of its instructions one row and one entry at a time.
    #[inline(always)]
    fn times_rows<'v>(
        &self,
        avx: bool,
        count: usize,
        rows: impl Fn(usize) -> &'v [c64],
        dd: &[c64],
        out: &mut [c64],
    ) {
        let n = self.starts.len() - 1;
        let mut r = 0;
        #[cfg(target_arch = "x86_64")]
        if avx {
            while r + 1 < count {
                let (o0, o1) = out[r * n..(r + 2) * n].split_at_mut(n);
                // SAFETY: `avx` says the CPU has AVX
                unsafe { self.times_two_avx(rows(r), rows(r + 1), dd, o0, o1) };
                r += 2;
            }
        }
        let _ = avx;
        for r in r..count {
            self.times(rows(r), dd, &mut out[r * n..(r + 1) * n]);
        }
    }

    /// [`Pattern::times`] of `v0` into `o0` and of `v1` into `o1` at once.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    #[inline]
    unsafe fn times_two_avx(
        &self,
        v0: &[c64],
        v1: &[c64],
        dd: &[c64],
        o0: &mut [c64],
        o1: &mut [c64],
    ) {
        use std::arch::x86_64::{
            _mm256_add_pd, _mm256_addsub_pd, _mm256_castpd128_pd256, _mm256_castpd256_pd128,
            _mm256_extractf128_pd, _mm256_insertf128_pd, _mm256_movedup_pd, _mm256_mul_pd,
            _mm256_permute_pd, _mm256_setzero_pd, _mm_loadu_pd, _mm_storeu_pd,
        };
        for (w, (o0, o1)) in self.starts.windows(2).zip(o0.iter_mut().zip(o1.iter_mut())) {
            let mut acc = _mm256_setzero_pd();
            for (&a, dd) in self.rows[w[0]..w[1]].iter().zip(&dd[w[0]..w[1]]) {
                let (x0, x1) = (&v0[a], &v1[a]);
                // SAFETY: each pointer is one c64, `repr(C)` (re, im)
                unsafe {
                    let lo = _mm_loadu_pd((x0 as *const c64).cast::<f64>());
                    let hi = _mm_loadu_pd((x1 as *const c64).cast::<f64>());
                    let v = _mm256_insertf128_pd(_mm256_castpd128_pd256(lo), hi, 1);
                    let dl = _mm_loadu_pd((dd as *const c64).cast::<f64>());
                    let d = _mm256_insertf128_pd(_mm256_castpd128_pd256(dl), dl, 1);
                    // `d v`: d [v.re, v.re] then, swapped, d [v.im, v.im]
                    let prod = _mm256_addsub_pd(
                        _mm256_mul_pd(d, _mm256_movedup_pd(v)),
                        _mm256_mul_pd(_mm256_permute_pd(d, 0b0101), _mm256_permute_pd(v, 0b1111)),
                    );
                    acc = _mm256_add_pd(acc, prod);
                }
            }
            // SAFETY: each pointer is one c64
            unsafe {
                _mm_storeu_pd((o0 as *mut c64).cast(), _mm256_castpd256_pd128(acc));
                _mm_storeu_pd((o1 as *mut c64).cast(), _mm256_extractf128_pd(acc, 1));
            }
        }
    }
}

/// The working memory of [`RotorBasis::update_with`], row-major.
#[derive(Debug, Default)]
struct UpdateScratch {
    /// `D(w)`.
    dd: Vec<c64>,
    /// `W_U D` per output.
    g: Vec<c64>,
    /// `[I + W_UU D | X_U]`, then the LU beside the update DOFs'
    /// displacements per column.
    m: Vec<c64>,
}

/// A scenario's rotor: the basis and its change, for the evaluator's
/// off-grid speeds.
#[derive(Debug)]
pub struct Updated {
    basis: Arc<RotorBasis>,
    change: RotorChange,
}

impl OffGrid for Updated {
    fn speed_data(&self, omega: f64) -> Result<SpeedData, AnalysisError> {
        let mut ws = HarmonicWorkspace::default();
        let values = self.basis.solve(omega, &mut ws)?.0;
        Ok(self.basis.update(omega, &values, &self.change))
    }
    fn speed_data_near(&self, i: usize, omega: f64) -> Result<SpeedData, AnalysisError> {
        let b = &self.basis;
        let reduced = b.reduced[i].get_or_init(|| {
            let around = i.saturating_sub(1)..=(i + 1).min(b.grid.len() - 1);
            let solutions: Vec<&[c64]> = b.solutions[around].iter().map(|s| &s[..]).collect();
            ReducedHarmonic::new(&b.nominal.sys, &b.cols, &b.loads, &solutions, &b.outputs)
        });
        match reduced {
            Some(r) => {
                let values = r.solve(&b.nominal.sys, omega, "refining a peak of a scenario")?;
                Ok(b.update(omega, &values, &self.change))
            }
            None => self.speed_data(omega),
        }
    }
}

/// The update DOFs of `tol` on `model` with `axes` axes per point, sorted.
fn update_dofs(tol: &Tolerances, model: &Model, axes: usize) -> Vec<usize> {
    let mut points = Vec::new();
    for (t, item) in tol.coordinates() {
        match t.parameter {
            Parameter::SupportStiffness | Parameter::SupportDamping | Parameter::SupportMass => {
                points.push(Point::Support(item))
            }
            Parameter::BearingStiffness => {
                let b = &model.bearings[item];
                points.push(Point::Rotor(b.node));
                points.extend(b.support.map(Point::Support));
            }
            _ => {}
        }
    }
    let mut dofs: Vec<usize> = points
        .iter()
        .flat_map(|&p| {
            let x = model.x_dof(p);
            (0..axes).map(move |a| x + a)
        })
        .collect();
    dofs.sort_unstable();
    dofs.dedup();
    dofs
}

impl RotorBasis {
    /// Solve the nominal rotor of `nominal` at its grid speeds for what
    /// the scenarios of `tol` update.
    pub fn new(nominal: &Arc<Evaluator>, tol: &Tolerances) -> Result<Self, AnalysisError> {
        let model = &nominal.sys.model;
        let dofs = update_dofs(tol, model, nominal.axes);
        let mut disks: Vec<usize> = tol
            .coordinates()
            .filter(|(t, _)| t.parameter == Parameter::Eccentricity)
            .map(|(_, i)| i)
            .collect();
        disks.sort_unstable();
        disks.dedup();
        let mut cols = nominal.columns.0.clone();
        let phase = disks
            .iter()
            .flat_map(|&d| {
                cols.iter().map(move |c| {
                    c.disk_phase_rad(d)
                        .map_or(ZERO, |p| c64::from_polar(1.0, p))
                })
            })
            .collect();
        cols.extend(disks.iter().map(|&d| UnbalanceCase {
            name: format!("disk {d} alone"),
            phases_rad: vec![0.0; model.disks.len()],
            kind: CaseKind::Disk(d),
        }));
        let mut loads = nominal.unit_load_dofs();
        loads.extend(&dofs);
        let mut outputs = nominal.slot_dof_list();
        outputs.extend(&dofs);
        let mut basis = RotorBasis {
            nominal: nominal.clone(),
            tol: tol.clone(),
            dofs,
            disks,
            phase,
            cols,
            loads,
            outputs,
            grid: Vec::new(),
            solutions: Vec::new(),
            reduced: nominal.grid.iter().map(|_| OnceLock::new()).collect(),
        };
        let solved: Vec<(Vec<Vec<c64>>, Vec<c64>)> = nominal
            .grid
            .par_iter()
            .map_init(HarmonicWorkspace::default, |ws, s| basis.solve(s.omega, ws))
            .collect::<Result<_, AnalysisError>>()?;
        (basis.grid, basis.solutions) = solved.into_iter().unzip();
        Ok(basis)
    }

    /// The nominal rotor's values at the outputs at `omega`, and its full
    /// solution.
    fn solve(
        &self,
        omega: f64,
        ws: &mut HarmonicWorkspace,
    ) -> Result<(Vec<Vec<c64>>, Vec<c64>), AnalysisError> {
        let sys = &self.nominal.sys;
        harmonic::solve(
            sys,
            &self.cols,
            &self.loads,
            omega,
            ws,
            "precomputing the rotor for the tolerance scenarios",
        )?;
        let n = self.cols.len() + self.loads.len();
        let values = self
            .outputs
            .iter()
            .map(|&r| (0..n).map(|k| ws.value(&sys.harmonic, r, k)).collect())
            .collect();
        Ok((values, ws.solution().to_vec()))
    }

    /// What scenario `s` changes.
    pub fn change(&self, s: &Scenario) -> RotorChange {
        let model = &self.nominal.sys.model;
        let n = self.dofs.len();
        let mut d = [vec![ZERO; n * n], vec![ZERO; n * n], vec![ZERO; n * n]];
        let at = |dof: usize| self.dofs.binary_search(&dof).ok();
        // the half system of an isotropic rotor carries y as a factor on x
        let y_factor = |x: usize| self.nominal.sys.harmonic.unknown(x + 1).1;
        let axes = self.nominal.axes;
        let mut add = |kind: usize, a: usize, b: usize, m: [[f64; 2]; 2]| {
            for i in 0..axes {
                for j in 0..axes {
                    let (Some(r), Some(c)) = (at(a + i), at(b + j)) else {
                        continue;
                    };
                    d[kind][r * n + c] += if axes == 2 {
                        c64::new(m[i][j], 0.0)
                    } else {
                        y_factor(b) * m[0][1] + m[0][0]
                    };
                }
            }
        };
        let mut ecc = vec![0.0; self.disks.len()];
        for ((t, item), &f) in self.tol.coordinates().zip(&s.0) {
            let g = f - 1.0;
            let diag = |v: f64| [[v, 0.0], [0.0, v]];
            let scaled = |m: [[f64; 2]; 2]| m.map(|r| r.map(|v| v * g));
            let sx = model.x_dof(Point::Support(item));
            // a tabulated link's scaled reference cancels in its speed delta
            let link = model
                .links
                .iter()
                .find(|l| l.a == Point::Support(item) && l.b.is_none() && l.table.is_none());
            match t.parameter {
                Parameter::SupportStiffness => {
                    if let Some(l) = link {
                        add(0, sx, sx, scaled(l.stiffness_n_per_m));
                    }
                }
                Parameter::SupportDamping => {
                    if let Some(l) = link {
                        add(1, sx, sx, scaled(l.damping_ns_per_m));
                    }
                }
                Parameter::SupportMass => add(2, sx, sx, diag(g * model.supports[item].mass_kg)),
                Parameter::BearingStiffness => {
                    let b = &model.bearings[item];
                    let k = diag(g * b.linear_stiffness_n_per_m);
                    let r = model.x_dof(Point::Rotor(b.node));
                    add(0, r, r, k);
                    if let Some(j) = b.support {
                        let sj = model.x_dof(Point::Support(j));
                        let minus = k.map(|row| row.map(|v| -v));
                        add(0, sj, sj, k);
                        add(0, r, sj, minus);
                        add(0, sj, r, minus);
                    }
                }
                Parameter::Eccentricity => {
                    let k = self.disks.binary_search(&item).expect("listed");
                    ecc[k] += g;
                }
                _ => {}
            }
        }
        let pattern = Pattern::of(n, &d);
        RotorChange { d, pattern, ecc }
    }

    /// The scenario's speed data at `omega` from the nominal values
    /// `values[output][column]` there.
    fn update(&self, omega: f64, values: &[Vec<c64>], ch: &RotorChange) -> SpeedData {
        let (slots, nc, nk) = self.shape();
        let (mut x0, mut w) = (Rows::zeros(slots, nc), Rows::zeros(slots, nk));
        let sc = &mut UpdateScratch::default();
        self.update_with(omega, values, ch, sc, (x0.flat_mut(), w.flat_mut()));
        SpeedData { omega, x0, w }
    }

    /// The speed data's slots, load columns and unit loads.
    fn shape(&self) -> (usize, usize, usize) {
        let n = self.dofs.len();
        (
            self.outputs.len() - n,
            self.nominal.columns.0.len(),
            self.loads.len() - n,
        )
    }

    /// [`RotorBasis::update`] in scratch memory kept across the speeds of
    /// a grid, into `out` (the slots' rows of `x0` and of `w`, each row
    /// after row): the same operations in the same order, so the same
    /// bits.
    fn update_with(
        &self,
        omega: f64,
        values: &[Vec<c64>],
        ch: &RotorChange,
        sc: &mut UpdateScratch,
        out: (&mut [c64], &mut [c64]),
    ) {
        #[cfg(target_arch = "x86_64")]
        if banded::has_avx() {
            // SAFETY: the CPU has AVX
            return unsafe { self.update_with_avx(omega, values, ch, sc, out) };
        }
        self.update_with_body(false, omega, values, ch, sc, out)
    }

    /// [`RotorBasis::update_with`] compiled for AVX, the row kernels
    /// ([`banded::add_scaled_times`], [`banded::sub_products`]) inlined: the
    /// same operations in the same order, never fused, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn update_with_avx(
        &self,
        omega: f64,
        values: &[Vec<c64>],
        ch: &RotorChange,
        sc: &mut UpdateScratch,
        out: (&mut [c64], &mut [c64]),
    ) {
        self.update_with_body(true, omega, values, ch, sc, out)
    }

    #[inline(always)]
    fn update_with_body(
        &self,
        avx: bool,
        omega: f64,
        values: &[Vec<c64>],
        ch: &RotorChange,
        sc: &mut UpdateScratch,
        (xs, ws): (&mut [c64], &mut [c64]),
    ) {
        let (nc, ne) = (self.nominal.columns.0.len(), self.disks.len());
        let n = self.dofs.len();
        // the unit loads: the dampers', then the update DOFs'
        let nk = self.loads.len() - n;
        let slots = values.len() - n;
        let ext = nc + ne;
        let cols = nc + nk;
        let ld = n + cols;
        let rows = values.len();
        // `G` and `[M | Y]` are written entry by entry below: sized, not
        // zeroed, at each speed
        if sc.g.len() != rows * n {
            sc.g.clear();
            sc.g.resize(rows * n, ZERO);
        }
        if sc.m.len() != n * ld {
            sc.m.clear();
            sc.m.resize(n * ld, ZERO);
        }
        // eccentricity: each load column plus its disks' parts scaled (each
        // entry's terms `a p e` in the order of the disks, as one entry at
        // a time; every disk's term of an entry held in a register,
        // [`banded::add_products_times`]), then the dampers' loads: the
        // slot rows written straight into the speed data, the update rows
        // as `Y` beside `M`
        assert!(xs.len() == slots * nc && ws.len() == slots * nk);
        for (r, v) in values.iter().enumerate() {
            let (x, u) = if r < slots {
                (&mut xs[r * nc..(r + 1) * nc], &mut ws[r * nk..(r + 1) * nk])
            } else {
                sc.m[(r - slots) * ld + n..(r - slots + 1) * ld].split_at_mut(nc)
            };
            banded::add_products_times(avx, x, &v[..nc], &v[nc..ext], &ch.ecc, &self.phase);
            u.copy_from_slice(&v[ext..ext + nk]);
        }
        let (w, w2) = (c64::new(0.0, omega), omega * omega);
        // `D(w)`'s entries that can be nonzero (most are zero: a bearing
        // couples its node and support axis by axis), by a plain loop:
        // `extend` over a `flat_map` grew the vector entry by entry, 6 % of
        // the update
        let p = &ch.pattern;
        sc.dd.clear();
        sc.dd.reserve(p.rows.len());
        for b in 0..n {
            for &a in &p.rows[p.starts[b]..p.starts[b + 1]] {
                let e = a * n + b;
                sc.dd.push(ch.d[0][e] + w * ch.d[1][e] - w2 * ch.d[2][e]);
            }
        }
        // G = W_U D for every output row (`g[row * n + b]`), W_U the
        // output's responses to the update DOFs' unit loads (finite: the
        // solves check); M = I + G at the update rows
        let w_u = |r: usize| &values[r][ext + nk..ext + nk + n];
        p.times_rows(avx, rows, w_u, &sc.dd, &mut sc.g);
        // `[M | Y]` as one augmented matrix, the update rows' load columns
        // beside M: the separate solve's bits with one row operation a row
        // instead of two ([`banded::solve_augmented_in_place`])
        for i in 0..n {
            let g = &sc.g[(slots + i) * n..(slots + i + 1) * n];
            for (j, (m, &v)) in sc.m[i * ld..i * ld + n].iter_mut().zip(g).enumerate() {
                *m = v + if i == j { c64::new(1.0, 0.0) } else { ZERO };
            }
        }
        banded::solve_augmented_in_place(&mut sc.m, n, cols);
        // each slot's rows `x - G y` in place in the speed data, every
        // entry's terms in the order of the update DOFs, `y` the augmented
        // rows' last `cols` entries (the load columns, then the dampers')
        for r in 0..slots {
            let g = &sc.g[r * n..(r + 1) * n];
            banded::sub_products(avx, &mut xs[r * nc..(r + 1) * nc], g, &sc.m, ld, n);
            banded::sub_products(avx, &mut ws[r * nk..(r + 1) * nk], g, &sc.m, ld, n + nc);
        }
    }

    /// Scenario `s`'s data at the nominal grid speeds: the nominal one's
    /// updated.
    pub fn grid(&self, s: &Scenario) -> Vec<SpeedData> {
        self.grid_of(&self.change(s))
    }

    /// The grid's speed data, every speed's rows in one allocation for
    /// `x0` and one for `w`, shared by the speeds ([`Rows::shared`]).
    fn grid_of(&self, change: &RotorChange) -> Vec<SpeedData> {
        let (slots, nc, nk) = self.shape();
        let speeds = self.nominal.grid.len().min(self.grid.len());
        let (mut xs, mut ws) = (
            Vec::with_capacity(speeds * slots * nc),
            Vec::with_capacity(speeds * slots * nk),
        );
        // each speed written in the scratch, then appended: zeroing the
        // whole grid first cost more than the copies
        let mut sc = UpdateScratch::default();
        let (mut x, mut w) = (vec![ZERO; slots * nc], vec![ZERO; slots * nk]);
        for (g, v) in self.nominal.grid.iter().zip(&self.grid) {
            self.update_with(g.omega, v, change, &mut sc, (&mut x, &mut w));
            xs.extend_from_slice(&x);
            ws.extend_from_slice(&w);
        }
        let (xs, ws) = (Arc::new(xs), Arc::new(ws));
        (self.nominal.grid.iter().take(speeds).enumerate())
            .map(|(k, g)| SpeedData {
                omega: g.omega,
                x0: Rows::shared(&xs, k * slots * nc, slots, nc),
                w: Rows::shared(&ws, k * slots * nk, slots, nk),
            })
            .collect()
    }

    /// The evaluator of scenario `s`: the nominal one's grid updated.
    pub fn evaluator(self: &Arc<Self>, s: &Scenario) -> Evaluator {
        let change = self.change(s);
        let grid = self.grid_of(&change);
        Evaluator::updated(
            &self.nominal,
            grid,
            Arc::new(Updated {
                basis: self.clone(),
                change,
            }),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The dense product `v D` as the update made it before the pattern:
    /// each sum from zero over every row in order.
    fn dense_times(n: usize, v: &[c64], d: &[c64]) -> Vec<c64> {
        (0..n)
            .map(|b| {
                let mut acc = ZERO;
                for (a, &u) in v.iter().enumerate() {
                    acc += u * d[a * n + b];
                }
                acc
            })
            .collect()
    }

    /// The entries of `d` (n x n, row-major) on `pattern`, in its order.
    fn entries(pattern: &Pattern, n: usize, d: &[c64]) -> Vec<c64> {
        (0..n)
            .flat_map(|b| {
                pattern.rows[pattern.starts[b]..pattern.starts[b + 1]]
                    .iter()
                    .map(move |&a| d[a * n + b])
            })
            .collect()
    }

    fn bits(v: &[c64]) -> Vec<(u64, u64)> {
        v.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect()
    }

    /// Truth: IEEE arithmetic, the dense loop (every term, zeros too).
    /// Skipping the zero entries of `D` gives the same bits, signs of zero
    /// included, over factors with signed zeros, exact cancellations
    /// (products that sum to zero) and a column with no nonzero entry.
    #[test]
    fn the_pattern_s_product_is_the_dense_one_to_the_bit() {
        let n = 5;
        let c = c64::new;
        let values = [1.5, -2.25, 0.0, -0.0, 3.0e-300, -7.0e10, 1.0, -1.0];
        let mut d = vec![ZERO; n * n];
        // column 0: one entry; column 1: none; column 2: entries that
        // cancel against each other for some v; column 3: -0 entries kept
        // zero; column 4: full
        d[2 * n] = c(2.0, -1.0);
        d[2] = c(1.0, 1.0);
        d[n + 2] = c(-1.0, -1.0);
        d[3 * n + 3] = c(-0.0, -0.0);
        d[3] = c(-0.0, 0.0);
        for a in 0..n {
            d[a * n + 4] = c(0.5 * a as f64 - 1.0, -0.25);
        }
        let pattern = Pattern::of(n, &[d.clone()]);
        assert_eq!(pattern.starts, vec![0, 1, 1, 3, 3, 8]);
        let dd = entries(&pattern, n, &d);
        let mut checked = 0;
        for i in 0..values.len() {
            for j in 0..values.len() {
                for k in 0..values.len() {
                    let v: Vec<c64> = (0..n)
                        .map(|a| {
                            let r = values[(i + a * j) % values.len()];
                            let m = values[(k + a) % values.len()];
                            c(r, m)
                        })
                        .collect();
                    let mut got = vec![ZERO; n];
                    pattern.times(&v, &dd, &mut got);
                    assert_eq!(bits(&got), bits(&dense_times(n, &v, &d)), "v = {v:?}");
                    checked += 1;
                }
            }
        }
        // with v[0] = v[1] column 2's two terms cancel exactly
        let v = vec![c(1.0, 2.0), c(1.0, 2.0), ZERO, c(-0.0, -0.0), c(3.0, -0.0)];
        let mut got = vec![ZERO; n];
        pattern.times(&v, &dd, &mut got);
        assert_eq!(got[2], ZERO);
        assert_eq!(bits(&got), bits(&dense_times(n, &v, &d)));
        assert_eq!(checked, 512);
    }

    /// A deterministic spread of parts: signed zeros, tiny, huge and
    /// ordinary magnitudes of both signs.
    fn part(k: usize) -> f64 {
        const P: [f64; 10] = [
            0.0, -0.0, 1.5, -2.75, 3.0e-300, -4.0e150, 1.0e-8, -7.0e10, 1.0, 0.3,
        ];
        P[(k * 7 + k / 10) % P.len()]
    }

    /// Truth: IEEE arithmetic, the one-row loop ([`Pattern::times`],
    /// checked above against the dense sum). The two-rows-a-step AVX
    /// kernel gives every row's bits, for even and odd numbers of rows,
    /// with AVX and without.
    #[test]
    fn two_rows_a_step_are_the_one_row_loop_s_bits() {
        let n = 5;
        let c = c64::new;
        let mut d = vec![ZERO; n * n];
        for (e, a, b) in [
            (0, 2, 0),
            (1, 0, 2),
            (2, 1, 2),
            (3, 4, 2),
            (4, 3, 3),
            (5, 0, 4),
        ] {
            d[a * n + b] = c(part(e + 3), part(2 * e + 1));
        }
        for a in 0..n {
            d[a * n + 4] = c(part(a + 11), -0.25);
        }
        let pattern = Pattern::of(n, &[d.clone()]);
        let dd = entries(&pattern, n, &d);
        for count in [1, 2, 3, 6, 7] {
            let rows: Vec<Vec<c64>> = (0..count)
                .map(|r| {
                    (0..n)
                        .map(|a| c(part(r * n + a), part(3 * r + a + 5)))
                        .collect()
                })
                .collect();
            let mut want = vec![ZERO; count * n];
            for (r, v) in rows.iter().enumerate() {
                pattern.times(v, &dd, &mut want[r * n..(r + 1) * n]);
            }
            for avx in [false, banded::has_avx()] {
                let mut got = vec![c(9.0, 9.0); count * n];
                pattern.times_rows(avx, count, |r| &rows[r], &dd, &mut got);
                assert_eq!(bits(&got), bits(&want), "{count} rows, avx {avx}");
            }
        }
    }
}
