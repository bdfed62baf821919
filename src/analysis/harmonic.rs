//! The harmonic solves of [`super::unbalance`] and the optimiser's
//! precompute, in band storage.
//!
//! A shaft line couples each node to its neighbours only, so with the DOFs
//! ordered along the shaft (each support right after the lowest rotor node
//! it hangs from) the dynamic stiffness is banded: a few diagonals, however
//! long the shaft. It is assembled and factorised in band storage, in a
//! workspace that each thread keeps across speeds, so a solve costs
//! `O(n kl (kl + ku))` and allocates nothing once the workspace has grown:
//! the forward-whirl half system of an isotropic rotor as much as the full
//! two-axis system of an anisotropic, cross-coupled or speed-dependent one.

use super::banded::Band;
use super::reduced::polynomial_row;
use super::unbalance::{dynamic_stiffness, solve_checked, HalfSystem, HarmonicSolver};
use super::LinearSystem;
use crate::error::AnalysisError;
use crate::model::{dof, Dof, Model, Point, SystemMatrices, UnbalanceCase};
use crate::units::rad_s_to_rpm;
use faer::{c64, Mat};

/// The points in solve order: each rotor node, then the supports that hang
/// from it (by a bearing or a link, directly or through other supports), by
/// the lowest such node; supports tied to no rotor node come last.
pub fn point_order(model: &Model) -> Vec<Point> {
    let ns = model.supports.len();
    let mut attach = vec![usize::MAX; ns];
    let mut pairs: Vec<(Point, Point)> = model
        .bearings
        .iter()
        .filter_map(|b| b.support.map(|s| (Point::Rotor(b.node), Point::Support(s))))
        .collect();
    pairs.extend(model.links.iter().filter_map(|l| l.b.map(|b| (l.a, b))));
    // a support on a support takes the lowest node of the chain: repeat
    // until nothing changes (at most one pass per support)
    for _ in 0..=ns {
        let mut changed = false;
        for &(p, q) in &pairs {
            for (s, other) in [(p, q), (q, p)] {
                let Point::Support(j) = s else { continue };
                let node = match other {
                    Point::Rotor(i) => i,
                    Point::Support(k) => attach[k],
                };
                if node < attach[j] {
                    attach[j] = node;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    let mut order = Vec::with_capacity(model.rotor_nodes() + ns);
    for i in 0..model.rotor_nodes() {
        order.push(Point::Rotor(i));
        order.extend((0..ns).filter(|&j| attach[j] == i).map(Point::Support));
    }
    order.extend(
        (0..ns)
            .filter(|&j| attach[j] >= model.rotor_nodes())
            .map(Point::Support),
    );
    order
}

/// The columns of each row's nonzeros in the dense matrices `mats` (one
/// pass over each, column by column as they are stored), and the largest
/// magnitude in each.
fn row_patterns(mats: &[&Mat<f64>]) -> (Vec<Vec<usize>>, Vec<f64>) {
    #[cfg(target_arch = "x86_64")]
    if super::banded::has_avx() {
        // SAFETY: the CPU has AVX
        return unsafe { row_patterns_avx(mats) };
    }
    row_patterns_body(mats)
}

/// [`row_patterns`] compiled for AVX: four magnitudes and four flags an
/// instruction (a tolerance scenario's half system made it 2 % of a Monte
/// Carlo sample at 20 instructions an entry).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn row_patterns_avx(mats: &[&Mat<f64>]) -> (Vec<Vec<usize>>, Vec<f64>) {
    row_patterns_body(mats)
}

/// Room for a row's nonzeros: a shaft's row has a dozen or so, so one
/// allocation a row rather than one a doubling.
const ROW_ROOM: usize = 16;

#[inline(always)]
fn row_patterns_body(mats: &[&Mat<f64>]) -> (Vec<Vec<usize>>, Vec<f64>) {
    let n = mats.first().map_or(0, |m| m.nrows());
    let mut rows: Vec<Vec<usize>> = (0..n).map(|_| Vec::with_capacity(ROW_ROOM)).collect();
    let mut largest = vec![0.0f64; mats.len()];
    let mut nonzero = vec![false; n];
    for j in 0..n {
        nonzero.fill(false);
        // each matrix's column as a slice: no index checks an entry; the
        // flags and the magnitudes in loops of their own, so that each
        // vectorises
        for (a, big) in mats.iter().zip(largest.iter_mut()) {
            let col = a.col_as_slice(j);
            for (nz, &v) in nonzero.iter_mut().zip(col) {
                *nz |= v != 0.0;
            }
            *big = big.max(largest_magnitude(col));
        }
        for (row, _) in rows.iter_mut().zip(&nonzero).filter(|(_, nz)| **nz) {
            row.push(j);
        }
    }
    (rows, largest)
}

/// The largest `|v|` over `col`, from 0, NaNs passed over: `f64::max`'s
/// fold in four running maxima. A maximum of numbers does not depend on
/// their order and `f64::max` drops a NaN wherever it meets one, so it is
/// the fold's in order to the bit (`abs` makes every zero `+0`).
#[inline(always)]
fn largest_magnitude(col: &[f64]) -> f64 {
    let mut m = [0.0f64; 4];
    let mut quads = col.chunks_exact(4);
    for q in &mut quads {
        for (mk, &v) in m.iter_mut().zip(q) {
            *mk = mk.max(v.abs());
        }
    }
    for &v in quads.remainder() {
        m[0] = m[0].max(v.abs());
    }
    m[0].max(m[1]).max(m[2].max(m[3]))
}

/// Lower and upper bandwidth of an n x n matrix with nonzeros at `entries`
/// (and on the diagonal), and the first and last column of each row.
fn profile(
    n: usize,
    entries: impl Iterator<Item = (usize, usize)>,
) -> ((usize, usize), Vec<usize>, Vec<usize>) {
    let (mut kl, mut ku) = (0, 0);
    let mut starts: Vec<usize> = (0..n).collect();
    let mut ends: Vec<usize> = (0..n).collect();
    for (a, b) in entries {
        if a > b {
            kl = kl.max(a - b);
        } else {
            ku = ku.max(b - a);
        }
        starts[a] = starts[a].min(b);
        ends[a] = ends[a].max(b);
    }
    ((kl, ku), starts, ends)
}

/// The full complex system `K - w^2 M + i w (C + w G)` (both axes of every
/// point), DOFs in [`point_order`], in band storage.
#[derive(Debug, Clone, PartialEq)]
pub struct BandedSystem {
    /// DOF of each unknown, in solve order.
    pub order: Vec<usize>,
    /// Unknown of each DOF.
    pub pos: Vec<usize>,
    /// Lower and upper bandwidth, speed-dependent links and dampers included.
    pub bands: (usize, usize),
    /// First column of each row's nonzeros.
    pub starts: Vec<usize>,
    /// Last column of each row's nonzeros (its profile).
    pub ends: Vec<usize>,
    /// K, C, G and M of the band rows: row `a`, column `b` at
    /// `a (kl + ku + 1) + b + kl - a`.
    kcgm: [Vec<f64>; 4],
}

impl BandedSystem {
    /// Order the DOFs of `model` and keep the bands of its matrices `m`.
    pub fn new(model: &Model, m: &SystemMatrices) -> Self {
        let mut order = Vec::with_capacity(model.dofs());
        for p in point_order(model) {
            let x = model.x_dof(p);
            let count = match p {
                Point::Rotor(_) => dof::PER_NODE,
                Point::Support(_) => dof::PER_SUPPORT,
            };
            order.extend(x..x + count);
        }
        let n = order.len();
        let mut pos = vec![usize::MAX; n];
        for (k, &d) in order.iter().enumerate() {
            pos[d] = k;
        }
        // the speed-dependent links' entries are there at every speed, with
        // any values: their pattern at the first speed is theirs at all
        let w0 = model
            .links
            .iter()
            .find_map(|l| l.table.as_ref().map(|t| t.speeds_rad_s[0]))
            .unwrap_or(0.0);
        let delta = model.speed_delta(w0);
        let mats = [&m.K, &m.C, &m.G, &m.M];
        let (rows, _) = row_patterns(&mats);
        let (bands, starts, ends) = profile(
            n,
            (0..n)
                .flat_map(|i| rows[i].iter().map(move |&j| (i, j)))
                .chain(delta.iter().map(|&(i, j, _, _)| (i, j)))
                .map(|(i, j)| (pos[i], pos[j])),
        );
        let (kl, ku) = bands;
        let w = kl + ku + 1;
        let kcgm = mats.map(|a| {
            let mut v = vec![0.0; n * w];
            for r in 0..n {
                for c in starts[r]..=ends[r] {
                    v[r * w + c + kl - r] = a[(order[r], order[c])];
                }
            }
            v
        });
        BandedSystem {
            order,
            pos,
            bands,
            starts,
            ends,
            kcgm,
        }
    }

    /// `H(omega)` with the dampers and the speed-dependent links, in `a`
    /// (`delta` holds the links' entries: kept so as not to allocate).
    fn assemble(
        &self,
        sys: &LinearSystem,
        omega: f64,
        a: &mut Band,
        delta: &mut Vec<(usize, usize, f64, f64)>,
    ) {
        let (kl, ku) = self.bands;
        let n = self.order.len();
        let w = kl + ku + 1;
        a.reset(n, kl, ku, Some(&self.ends));
        let [k, c, g, m] = &self.kcgm;
        for r in 0..n {
            let row = a.row_mut(r);
            for col in self.starts[r]..=self.ends[r] {
                let e = r * w + col + kl - r;
                // the expression of `dynamic_stiffness`, entry by entry
                row[col + kl - r] =
                    c64::new(k[e] - omega * omega * m[e], omega * (c[e] + omega * g[e]));
            }
        }
        let s = c64::new(0.0, omega);
        for (x, z) in sys.each_damper_impedance(omega) {
            let zz = z.at(s);
            a.add(self.pos[x], self.pos[x], zz);
            a.add(self.pos[x + 1], self.pos[x + 1], zz);
        }
        sys.model.speed_delta_into(omega, delta);
        for &(i, j, dk, dc) in delta.iter() {
            a.add(self.pos[i], self.pos[j], c64::new(dk, omega * dc));
        }
    }
}

impl HalfSystem {
    /// `H_r(omega) = P0 + omega P1 + omega^2 P2` with the dampers, in `a`.
    fn assemble(&self, sys: &LinearSystem, omega: f64, a: &mut Band) {
        #[cfg(target_arch = "x86_64")]
        if super::banded::has_avx() {
            // SAFETY: the CPU has AVX
            unsafe { self.assemble_avx(sys, omega, a) };
            return;
        }
        self.assemble_body(false, sys, omega, a);
    }

    /// [`HalfSystem::assemble`] compiled for AVX, the row kernel
    /// ([`polynomial_row`]) inlined: the same operations on each entry,
    /// never fused, so the same bits.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn assemble_avx(&self, sys: &LinearSystem, omega: f64, a: &mut Band) {
        self.assemble_body(true, sys, omega, a);
    }

    #[inline(always)]
    fn assemble_body(&self, avx: bool, sys: &LinearSystem, omega: f64, a: &mut Band) {
        self.fill_rows(avx, omega, a);
        let s = c64::new(0.0, omega);
        for (x, z) in sys.each_damper_impedance(omega) {
            let d = self.pos[x];
            debug_assert_eq!(self.u_dofs[d], x, "support x DOFs are in the x-z plane");
            a.add(d, d, z.at(s));
        }
    }

    /// `P0 + omega P1 + omega^2 P2` in `a`, without the dampers.
    #[inline(always)]
    fn fill_rows(&self, avx: bool, omega: f64, a: &mut Band) {
        let (kl, ku) = self.bands;
        let n = self.u_dofs.len();
        let w = kl + ku + 1;
        a.reset(n, kl, ku, Some(&self.ends));
        let w2 = omega * omega;
        for r in 0..n {
            // the row's profile, contiguous in the band row and in each
            // `P_k`: `(P0 + P1 w) + P2 w^2` entry by entry, as the complex
            // expression rounds it, two entries a step
            let (first, last) = (self.starts[r], self.ends[r]);
            let e = r * w + first + kl - r;
            let len = last - first + 1;
            let row = &mut a.row_mut(r)[first + kl - r..first + kl - r + len];
            let [p0, p1, p2] = &self.p;
            polynomial_row(
                avx,
                row,
                &p0[e..e + len],
                &p1[e..e + len],
                &p2[e..e + len],
                omega,
                w2,
            );
        }
    }

    /// The forward-whirl half system of `model`, or `None` if the rotor is
    /// not isotropic: its y-z equations must hold for the forward solution,
    /// `A[a', b] + A[a', b'] t_b = t_a (A[a, b] + A[a, b'] t_b)` for A in M,
    /// C, G, K, with `b'` the y-z partner of `b` and `t_b` its factor.
    pub fn new(model: &Model, m: &SystemMatrices) -> Option<HalfSystem> {
        let n = model.dofs();
        let (mut u_dofs, mut partners, mut factors) = (Vec::new(), Vec::new(), Vec::new());
        let (minus_i, plus_i) = (c64::new(0.0, -1.0), c64::new(0.0, 1.0));
        for p in point_order(model) {
            let x = model.x_dof(p);
            match p {
                Point::Rotor(i) => {
                    u_dofs.extend([dof::rotor(i, Dof::X), dof::rotor(i, Dof::ThetaY)]);
                    partners.extend([dof::rotor(i, Dof::Y), dof::rotor(i, Dof::ThetaX)]);
                    factors.extend([minus_i, plus_i]);
                }
                Point::Support(_) => {
                    u_dofs.push(x);
                    partners.push(x + 1);
                    factors.push(minus_i);
                }
            }
        }
        let mut pos = vec![usize::MAX; n];
        for (k, (&u, &p)) in u_dofs.iter().zip(&partners).enumerate() {
            pos[u] = k;
            pos[p] = k;
        }
        if pos.contains(&usize::MAX) {
            return None;
        }
        let mats = [&m.M, &m.C, &m.G, &m.K];
        let (rows, largest) = row_patterns(&mats);
        for (a_mat, scale) in mats.iter().zip(largest) {
            if !forward_whirl_holds(a_mat, scale, &rows, &u_dofs, &partners, &factors, &pos) {
                return None;
            }
        }
        let nr = u_dofs.len();
        let reduced = |a_mat: &Mat<f64>, a: usize, b: usize| {
            c64::new(a_mat[(u_dofs[a], u_dofs[b])], 0.0)
                + factors[b] * a_mat[(u_dofs[a], partners[b])]
        };
        let i = c64::new(0.0, 1.0);
        let coefficients = |a: usize, b: usize| {
            [
                reduced(&m.K, a, b),
                i * reduced(&m.C, a, b),
                i * reduced(&m.G, a, b) - reduced(&m.M, a, b),
            ]
        };
        let zero = c64::new(0.0, 0.0);
        // H_r[a, b] can be nonzero only where row u_a of the matrices has b's
        // own or its partner's column
        let pos_ref = &pos;
        let (bands, starts, ends) = profile(
            nr,
            (0..nr)
                .flat_map(|a| rows[u_dofs[a]].iter().map(move |&j| (a, pos_ref[j])))
                .filter(|&(a, b)| coefficients(a, b).iter().any(|v| *v != zero)),
        );
        let (kl, ku) = bands;
        let w = kl + ku + 1;
        let mut p = [vec![zero; nr * w], vec![zero; nr * w], vec![zero; nr * w]];
        for a in 0..nr {
            for b in starts[a]..=ends[a] {
                let e = a * w + b + kl - a;
                [p[0][e], p[1][e], p[2][e]] = coefficients(a, b);
            }
        }
        Some(HalfSystem {
            u_dofs,
            partners,
            factors,
            p,
            bands,
            pos,
            starts,
            ends,
        })
    }
}

/// The forward-whirl condition on one matrix (largest entry `scale`,
/// nonzero columns by row `rows`), checked where it can fail: only pairs
/// with a nonzero among their four entries (both sides vanish elsewhere).
fn forward_whirl_holds(
    a_mat: &Mat<f64>,
    scale: f64,
    rows: &[Vec<usize>],
    u_dofs: &[usize],
    partners: &[usize],
    factors: &[c64],
    pos: &[usize],
) -> bool {
    for (ia, &a) in u_dofs.iter().enumerate() {
        let ap = partners[ia];
        for &j in rows[a].iter().chain(&rows[ap]) {
            let ib = pos[j];
            let (b, bp, ta, tb) = (u_dofs[ib], partners[ib], factors[ia], factors[ib]);
            let lhs = c64::new(a_mat[(ap, b)], 0.0) + tb * a_mat[(ap, bp)];
            let rhs = ta * (c64::new(a_mat[(a, b)], 0.0) + tb * a_mat[(a, bp)]);
            let d = lhs - rhs;
            // an isotropic rotor's sides are equal to the bit (the factors
            // are +-i: exact): a zero difference holds without its `hypot`
            if (d.re != 0.0 || d.im != 0.0) && d.norm() > 1e-12 * scale {
                return false;
            }
        }
    }
    true
}

/// Pieces per thread of a parallel loop over speeds.
const PIECES_PER_THREAD: usize = 8;

/// Fewest speeds in a piece: below this a piece costs more to hand out and
/// to give a workspace than its solves.
const MIN_PIECE: usize = 8;

/// The length of the contiguous pieces a parallel loop over `n` speeds is
/// cut into, each solved in order in one workspace: a fixed partition of
/// [`PIECES_PER_THREAD`] pieces per thread of the current pool. A thread
/// cannot share the speeds of a piece it has started, so the pieces are
/// short enough that one thread stopped by the machine (other processes)
/// holds back the loop's end by little, and long enough that a piece's
/// workspace and hand-out cost nothing beside its solves. rayon's adaptive
/// splits left about a fifth of the speeds in each piece with two threads
/// (benches/README.md, issue 17 session 6); over the pieces they would
/// still run a quarter of them as one sequence, so each piece is a task
/// of its own (`with_max_len(1)`).
pub fn piece_len(n: usize) -> usize {
    n.div_ceil(PIECES_PER_THREAD * rayon::current_num_threads())
        .max(MIN_PIECE)
}

/// What a thread keeps between harmonic solves: the factorised matrix and
/// the solution, grown once and reused at every speed.
#[derive(Debug, Clone, Default)]
pub struct HarmonicWorkspace {
    a: Band,
    x: Vec<c64>,
    nrhs: usize,
    delta: Vec<(usize, usize, f64, f64)>,
}

impl HarmonicWorkspace {
    /// Column `col` of the last solution at `dof` (m or rad): the unbalance
    /// cases first, then the unit loads, as given to [`solve`].
    pub fn value(&self, solver: &HarmonicSolver, dof: usize, col: usize) -> c64 {
        let (k, factor) = solver.unknown(dof);
        factor * self.x[k * self.nrhs + col]
    }

    /// The last solution in solve order, unknown by unknown (`nrhs` values each).
    pub fn solution(&self) -> &[c64] {
        &self.x
    }
}

impl HarmonicSolver {
    /// The unknown that carries `dof` and the factor from it to `dof`'s
    /// amplitude (1, or the forward-whirl factor of a y-z partner).
    pub fn unknown(&self, dof: usize) -> (usize, c64) {
        let one = c64::new(1.0, 0.0);
        match self {
            HarmonicSolver::General => (dof, one),
            HarmonicSolver::Banded(b) => (b.pos[dof], one),
            HarmonicSolver::Isotropic(h) => {
                let k = h.pos[dof];
                (
                    k,
                    if h.u_dofs[k] == dof {
                        one
                    } else {
                        h.factors[k]
                    },
                )
            }
        }
    }

    /// The unknown whose equation a force at `dof` enters; `None` for the y
    /// rows of the half system (the forward whirl carries them).
    pub(crate) fn equation(&self, dof: usize) -> Option<usize> {
        let (k, factor) = self.unknown(dof);
        (factor == c64::new(1.0, 0.0)).then_some(k)
    }

    /// Every stored entry `(row, column)` of the coefficients `[P0, P1, P2]`
    /// of `H(w) = P0 + w P1 + w^2 P2`, in solve order, without the dampers
    /// and the speed-dependent links; nothing for the dense solver.
    pub(crate) fn for_each_coefficient(&self, mut f: impl FnMut(usize, usize, [c64; 3])) {
        let i = c64::new(0.0, 1.0);
        match self {
            HarmonicSolver::General => {}
            HarmonicSolver::Banded(b) => {
                let (kl, ku) = b.bands;
                let w = kl + ku + 1;
                let [k, c, g, m] = &b.kcgm;
                for r in 0..b.order.len() {
                    for col in b.starts[r]..=b.ends[r] {
                        let e = r * w + col + kl - r;
                        let p1 = i * c[e];
                        f(r, col, [c64::new(k[e], 0.0), p1, i * g[e] - m[e]]);
                    }
                }
            }
            HarmonicSolver::Isotropic(h) => {
                let (kl, ku) = h.bands;
                let w = kl + ku + 1;
                for r in 0..h.u_dofs.len() {
                    for col in h.starts[r]..=h.ends[r] {
                        let e = r * w + col + kl - r;
                        f(r, col, [h.p[0][e], h.p[1][e], h.p[2][e]]);
                    }
                }
            }
        }
    }
}

/// The right-hand sides of [`solve`] into `x` (unknowns x `nrhs`, zeroed
/// first): the unbalance forces of `cases` at `omega`, summed in the order
/// of `unbalance_forces`, then a unit force at each DOF of `unit_loads`.
pub(crate) fn fill_rhs(
    sys: &LinearSystem,
    cases: &[UnbalanceCase],
    unit_loads: &[usize],
    omega: f64,
    x: &mut Vec<c64>,
    unknowns: usize,
) {
    let nc = cases.len();
    let nrhs = nc + unit_loads.len();
    let h = &sys.harmonic;
    x.clear();
    x.resize(unknowns * nrhs, c64::new(0.0, 0.0));
    for (c, case) in cases.iter().enumerate() {
        for (d, disk) in sys.model.disks.iter().enumerate() {
            let Some(phase) = case.disk_phase_rad(d) else {
                continue;
            };
            let amp = disk.mass_kg * disk.eccentricity_m * omega * omega;
            let ph = c64::from_polar(amp, phase);
            if let Some(k) = h.equation(dof::rotor(disk.node, Dof::X)) {
                x[k * nrhs + c] += ph;
            }
            if let Some(k) = h.equation(dof::rotor(disk.node, Dof::Y)) {
                x[k * nrhs + c] += c64::new(0.0, -1.0) * ph;
            }
        }
    }
    for (u, &load) in unit_loads.iter().enumerate() {
        let k = h
            .equation(load)
            .expect("unit loads of the half system are on x DOFs");
        x[k * nrhs + nc + u] = c64::new(1.0, 0.0);
    }
}

/// Solve `sys` at speed `omega` (rad/s) for the unbalance forces of `cases`
/// and a unit force at each DOF of `unit_loads` (for the half system of an
/// isotropic rotor, x DOFs only: the forward-whirl load), into `ws`; read
/// the solution with [`HarmonicWorkspace::value`]. A singular or non-finite
/// system is an error naming `context`.
pub fn solve(
    sys: &LinearSystem,
    cases: &[UnbalanceCase],
    unit_loads: &[usize],
    omega: f64,
    ws: &mut HarmonicWorkspace,
    context: &str,
) -> Result<(), AnalysisError> {
    let nrhs = cases.len() + unit_loads.len();
    ws.nrhs = nrhs;
    match &sys.harmonic {
        HarmonicSolver::General => {
            let n = sys.dofs();
            fill_rhs(sys, cases, unit_loads, omega, &mut ws.x, n);
            let rhs = Mat::<c64>::from_fn(n, nrhs, |i, j| ws.x[i * nrhs + j]);
            let x = solve_checked(&dynamic_stiffness(sys, omega), &rhs, context, omega)?;
            ws.x.clear();
            ws.x.extend((0..n * nrhs).map(|k| x[(k / nrhs, k % nrhs)]));
            return Ok(());
        }
        HarmonicSolver::Banded(b) => b.assemble(sys, omega, &mut ws.a, &mut ws.delta),
        HarmonicSolver::Isotropic(h) => h.assemble(sys, omega, &mut ws.a),
    }
    fill_rhs(sys, cases, unit_loads, omega, &mut ws.x, ws.a.n());
    let ratio = ws.a.solve_in_place(&mut ws.x, nrhs);
    if !(ratio > 1e-15) || ws.x.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
        return Err(AnalysisError::Singular {
            context: context.into(),
            speed_rpm: rad_s_to_rpm(omega),
            pivot_ratio: ratio,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Truth: IEEE arithmetic, the entrywise expression the assembly used
    /// before, `p0 + p1 w + p2 w^2` as complex operations round it: every
    /// entry of every row's profile to the bit (odd and even profiles,
    /// signed zeros, tiny and huge parts), with AVX and without, and the
    /// entries outside the profiles zero.
    #[test]
    fn the_half_system_s_rows_are_the_entrywise_polynomial_to_the_bit() {
        let (n, kl, ku) = (6, 2, 3);
        let w = kl + ku + 1;
        let starts = vec![0, 0, 1, 1, 2, 5];
        let ends = vec![3, 1, 5, 4, 5, 5];
        let parts = [1.5, -0.0, 0.0, 3.0e-300, -7.0e10, 2.5e7, -1.25, 1.0e300];
        let mut k = 0;
        let mut next = || {
            k += 1;
            c64::new(parts[k % parts.len()], parts[(3 * k + 1) % parts.len()])
        };
        let p = [0, 1, 2].map(|_| (0..n * w).map(|_| next()).collect::<Vec<_>>());
        let h = HalfSystem {
            u_dofs: (0..n).collect(),
            partners: (n..2 * n).collect(),
            factors: vec![c64::new(0.0, -1.0); n],
            p,
            bands: (kl, ku),
            pos: (0..2 * n).map(|d| d % n).collect(),
            starts: starts.clone(),
            ends: ends.clone(),
        };
        let ld = 2 * kl + ku + 1;
        for omega in [0.0, 1.0, 314.159, -2.0e-3] {
            for avx in [false, super::super::banded::has_avx()] {
                let mut a = Band::default();
                h.fill_rows(avx, omega, &mut a);
                for r in 0..n {
                    let row = a.row_mut(r).to_vec();
                    for (j, got) in row.iter().enumerate().take(ld) {
                        let col = (j + r).checked_sub(kl);
                        let want = match col {
                            Some(c) if c >= starts[r] && c <= ends[r] => {
                                let e = r * w + c + kl - r;
                                h.p[0][e] + h.p[1][e] * omega + h.p[2][e] * (omega * omega)
                            }
                            _ => c64::new(0.0, 0.0),
                        };
                        assert_eq!(
                            (got.re.to_bits(), got.im.to_bits()),
                            (want.re.to_bits(), want.im.to_bits()),
                            "row {r}, band entry {j}, omega {omega}, avx {avx}"
                        );
                    }
                }
            }
        }
    }

    /// Truth: the definition, entry by entry: row `i` lists column `j`
    /// where any matrix is nonzero there (a `-0` is zero, a NaN is not),
    /// ascending, and each matrix's largest magnitude over all its
    /// entries, `f64::max`'s fold in order (a NaN passed over), to the
    /// bit: orders below, at and past the four-entry runs, with an
    /// infinity and a NaN among the entries in some.
    #[test]
    fn row_patterns_by_column_slices_are_the_entrywise_ones() {
        for (n, odd) in [(1, false), (3, true), (7, false), (8, true), (13, true)] {
            let entry = |s: usize, i: usize, j: usize| match (i * 5 + j * 3 + s) % 4 {
                _ if odd && (i, j, s) == (n - 1, 0, 1) => f64::NAN,
                _ if odd && (i, j, s) == (0, n - 1, 2) => f64::NEG_INFINITY,
                0 => 0.0,
                1 => -0.0,
                2 => (i as f64 - j as f64) * (s + 1) as f64,
                _ => -1.5e-3 * (i + 2 * j + s) as f64,
            };
            let mats: Vec<Mat<f64>> = (0..3)
                .map(|s| Mat::from_fn(n, n, |i, j| entry(s, i, j)))
                .collect();
            let refs: Vec<&Mat<f64>> = mats.iter().collect();
            for avx in [false, true] {
                let (rows, largest) = match avx {
                    false => row_patterns_body(&refs),
                    true => row_patterns(&refs),
                };
                for (i, row) in rows.iter().enumerate() {
                    let want: Vec<usize> = (0..n)
                        .filter(|&j| (0..3).any(|s| entry(s, i, j) != 0.0))
                        .collect();
                    assert_eq!(row, &want, "order {n}, row {i}");
                }
                for (s, &big) in largest.iter().enumerate() {
                    let want = (0..n * n)
                        .map(|e| entry(s, e / n, e % n).abs())
                        .fold(0.0, f64::max);
                    assert_eq!(big.to_bits(), want.to_bits(), "order {n}, matrix {s}");
                }
                if n > 1 {
                    assert!(rows.iter().any(|r| r.len() < n), "some zeros skipped");
                }
            }
        }
    }
}
