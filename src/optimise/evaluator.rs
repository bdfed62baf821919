//! Fast, exact evaluation of damper designs.
//!
//! A damper touches the rotor only at its support DOF (per axis), so at each
//! speed the rotor's forward-whirl system `H` is solved once for the
//! unbalance forces and for unit loads at the supports. A design then costs a
//! tiny update by the push-through identity
//! `(H + E D E^T)^-1 F = X0 - W D (I + W_ss D)^-1 X0_s`,
//! with `X0 = H^-1 F`, `W = H^-1 E`, `D = diag(Z_d(i w))`: exact, not a
//! reduction by truncation.
//!
//! An isotropic rotor keeps one complex amplitude per point (the x-z plane
//! of the forward whirl, banded solve) and one unit load per damper. Any
//! other rotor (anisotropic, cross-coupled or speed-dependent bearings)
//! keeps both axes: two amplitudes per point, a unit load per damper and
//! axis, the full two-axis banded solve, and the orbit's major semi-axis as the
//! amplitude; the identity is the same.

use crate::analysis::harmonic::{self, HarmonicWorkspace};
use crate::analysis::reduced::{ReducedHarmonic, ReducedScratch};
use crate::analysis::unbalance::HarmonicSolver;
use crate::analysis::{banded, LinearSystem};
use crate::damper::{
    impedance_gradient, switched_off_gradient, DamperDesign, DamperSite, Impedance, Var,
};
use crate::error::AnalysisError;
use crate::model::{Point, UnbalanceCase};
use faer::c64;
use std::sync::{Arc, OnceLock};

/// Load columns [`Evaluator::amplitudes_into`]'s closed form takes on the
/// stack (more take the general loop, the same values).
const MAX_CLOSED_COLUMNS: usize = 16;

/// The context of a peak search's singular reduced rotor.
const PEAK: &str = "refining a peak for the optimiser";

/// Rotor data at one speed, per slot: a point's x amplitude (isotropic:
/// the forward whirl, one slot per point), or its x and y amplitudes (two
/// slots per point, `axes` = 2).
#[derive(Debug, Clone)]
pub struct SpeedData {
    /// Speed (rad/s).
    pub omega: f64,
    /// `X0[slot][c]`: undamped response for load column c.
    pub x0: Rows,
    /// `W[slot][k]`: response to a unit force at damper DOF k (damper
    /// `k / axes`, axis `k % axes`).
    pub w: Rows,
}

/// Rows of one length stored flat, row after row: a speed's slots in one
/// allocation, not one each (a tolerance scenario's grid made thousands a
/// sample), or a part of one allocation shared by every speed of a grid
/// ([`Rows::shared`]: a scenario's grid of 301 speeds made 602 allocations
/// and frees a sample, a tenth of its update). `rows[i]` is row i,
/// `rows[i][j]` its entry j.
#[derive(Clone, Default)]
pub struct Rows {
    rows: usize,
    cols: usize,
    data: Store,
}

/// Where [`Rows`] keep their entries.
#[derive(Clone)]
enum Store {
    /// Their own.
    Own(Vec<c64>),
    /// Entries `start..end` of `buf` (`rows * cols` of them).
    Shared {
        buf: Arc<Vec<c64>>,
        start: usize,
        end: usize,
    },
}

impl Default for Store {
    fn default() -> Self {
        Store::Own(Vec::new())
    }
}

impl Rows {
    /// No rows yet, each `cols` long, room for `rows` of them.
    pub fn with_capacity(rows: usize, cols: usize) -> Self {
        Rows {
            rows: 0,
            cols,
            data: Store::Own(Vec::with_capacity(rows * cols)),
        }
    }

    /// `rows` rows of `cols` zeros.
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Rows {
            rows,
            cols,
            data: Store::Own(vec![c64::new(0.0, 0.0); rows * cols]),
        }
    }

    /// `rows` rows of `cols` entries, `buf`'s from `start` on (read in
    /// place, not copied; written, they are copied first).
    pub(crate) fn shared(buf: &Arc<Vec<c64>>, start: usize, rows: usize, cols: usize) -> Self {
        assert!(start + rows * cols <= buf.len(), "rows past the buffer");
        Rows {
            rows,
            cols,
            data: Store::Shared {
                buf: buf.clone(),
                start,
                end: start + rows * cols,
            },
        }
    }

    /// Every row's entries, row after row.
    #[inline]
    pub(crate) fn flat(&self) -> &[c64] {
        match &self.data {
            Store::Own(v) => v,
            Store::Shared { buf, start, end } => &buf[*start..*end],
        }
    }

    /// Every row's entries, row after row, to write in place (shared
    /// ones copied into the rows' own memory first).
    pub(crate) fn flat_mut(&mut self) -> &mut [c64] {
        if let Store::Shared { .. } = self.data {
            self.data = Store::Own(self.flat().to_vec());
        }
        match &mut self.data {
            Store::Own(v) => v,
            Store::Shared { .. } => unreachable!("made its own above"),
        }
    }

    /// Append `row` (of the rows' length).
    pub fn push(&mut self, row: &[c64]) {
        assert_eq!(row.len(), self.cols, "a row of another length");
        self.flat_mut();
        if let Store::Own(v) = &mut self.data {
            v.extend_from_slice(row);
        }
        self.rows += 1;
    }

    /// The number of rows.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// The rows in order.
    pub fn iter(&self) -> RowIter<'_> {
        RowIter {
            data: self.flat(),
            cols: self.cols,
            left: self.rows,
        }
    }
}

/// Equal rows: the same shape and entries, wherever they are kept.
impl PartialEq for Rows {
    fn eq(&self, other: &Self) -> bool {
        (self.rows, self.cols) == (other.rows, other.cols) && self.flat() == other.flat()
    }
}

impl std::fmt::Debug for Rows {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

impl std::ops::Index<usize> for Rows {
    type Output = [c64];
    /// Row `i` (past the last row, a panic, as for a `Vec` of rows, unless
    /// the rows are empty).
    #[inline]
    fn index(&self, i: usize) -> &[c64] {
        &self.flat()[i * self.cols..(i + 1) * self.cols]
    }
}

impl std::ops::IndexMut<usize> for Rows {
    #[inline]
    fn index_mut(&mut self, i: usize) -> &mut [c64] {
        let cols = self.cols;
        &mut self.flat_mut()[i * cols..(i + 1) * cols]
    }
}

/// The rows of [`Rows`] in order.
#[derive(Debug, Clone)]
pub struct RowIter<'a> {
    /// The rows not yet given.
    data: &'a [c64],
    cols: usize,
    left: usize,
}

impl<'a> Iterator for RowIter<'a> {
    type Item = &'a [c64];
    #[inline]
    fn next(&mut self) -> Option<&'a [c64]> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        let (row, rest) = self.data.split_at(self.cols);
        self.data = rest;
        Some(row)
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        (self.left, Some(self.left))
    }
}

impl ExactSizeIterator for RowIter<'_> {}

impl<'a> IntoIterator for &'a Rows {
    type Item = &'a [c64];
    type IntoIter = RowIter<'a>;
    fn into_iter(self) -> RowIter<'a> {
        self.iter()
    }
}

/// What the evaluator reports at a point of interest.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointKind {
    /// A response node (a disk): enters the objective.
    Response,
    /// The support mass of damper `d`: enters its orbit constraint.
    Support(usize),
}

/// Precomputed rotor data over a set of speeds.
#[derive(Debug, Clone)]
pub struct Evaluator {
    /// The system without dampers (their sites are kept for windows).
    pub sys: LinearSystem,
    /// Damper sites, in design order.
    pub sites: Vec<DamperSite>,
    /// Unbalance cases.
    pub cases: Vec<UnbalanceCase>,
    /// The load columns the rotor is solved for (a worst-phase case holds
    /// one per disk), and each case's columns among them.
    pub columns: (Vec<UnbalanceCase>, Vec<std::ops::Range<usize>>),
    /// Points of interest: response nodes, then each damper's support.
    pub points: Vec<(Point, PointKind)>,
    /// Index of each damper's support among the points.
    pub support_points: Vec<usize>,
    /// Data at the grid speeds.
    pub grid: Vec<SpeedData>,
    /// Axes kept per point and per damper: 1 (isotropic rotor, forward
    /// whirl) or 2 (any other rotor).
    pub axes: usize,
    /// The rotor's full solution at each grid speed (in its solver's
    /// order): solved with the grid ([`Evaluator::new`]), or when a
    /// reduced model first needs it ([`Evaluator::with_grid`]).
    solutions: Vec<OnceLock<Vec<c64>>>,
    /// The rotor reduced around each grid speed, made when first needed.
    reduced: Vec<OnceLock<Option<ReducedHarmonic>>>,
    /// Around each grid speed, the reduced rotor's full solution at the
    /// speeds its peak searches open with ([`OPENING`], [`Opening`]).
    opening: Vec<[OnceLock<Opening>; OPENING_SPEEDS]>,
    /// A rotor updated from another's (a tolerance scenario's): how it is
    /// solved off the grid, in place of `sys`, `solutions` and `reduced`.
    off_grid: Option<Arc<dyn OffGrid>>,
    /// The designs evaluated on this rotor and their refined peaks
    /// ([`super::design::DesignProblem`]'s evaluations, kept).
    pub(crate) evaluated: super::design::Evaluated,
}

/// The speeds a peak search opens with do not depend on the design or the
/// curve, only on the interval: Brent's search tries a golden-section
/// point of it, then another; the third is one of two golden-section
/// points (which of the first two was the better decides), since with one
/// value repeated its parabola is degenerate. Only the fourth is read from
/// the curve's values. `OPENING[k]` are the slots of the `k`-th speed
/// tried among [`OPENING_SPEEDS`].
const OPENING: [std::ops::Range<usize>; 3] = [0..1, 1..2, 2..4];

/// Slots of [`OPENING`].
const OPENING_SPEEDS: usize = 4;

/// The speed's bits (the first search to try that opening speed set it)
/// and the reduced rotor's solution there for every output and right-hand
/// side (`None` where that solve failed: each search then solves its own).
type Opening = (u64, Option<Vec<Vec<c64>>>);

/// A peak search's working memory, kept across its evaluations
/// ([`Evaluator::amplitude_in_search`], [`Evaluator::x0_near`]): the reduced
/// rotor's solve, the curve's speed data, and what each speed tried gave.
/// It knows its curve but not its evaluator: a search started with
/// [`SearchScratch::restart`] takes nothing from the searches before it,
/// so one scratch may serve every search of a thread, whatever rotor.
#[derive(Debug, Default)]
pub struct SearchScratch {
    /// The search's grid speed, point and case.
    curve: Option<(usize, usize, usize)>,
    reduced: ReducedScratch,
    /// The curve's outputs (the supports, then its point).
    outputs: Vec<usize>,
    /// The curve's right-hand sides (its case's load columns, then the unit loads).
    cols: Vec<usize>,
    /// A baseline search's load columns.
    wanted: Vec<usize>,
    /// A baseline search's values solved in full (a rotor without a reduced model).
    values: Vec<c64>,
    /// The last speed's data: the curve's values, zeros elsewhere.
    data: Option<SpeedData>,
    /// Every point's amplitudes, where the rotor is solved in full.
    buf: Vec<f64>,
    /// Each speed tried, in order, and where its data are.
    tried: Vec<(f64, Tried)>,
    /// The curve's values at the speeds tried, `outputs.len() * cols.len()` each.
    log: Vec<c64>,
}

impl SearchScratch {
    /// How many speeds the search has tried.
    pub fn tried(&self) -> usize {
        self.tried.len()
    }

    /// Forget the search before: the next speed tried opens a search, as
    /// with a fresh scratch (its memory kept, not its values).
    pub fn restart(&mut self) {
        self.curve = None;
    }
}

/// Where a tried speed's data are.
#[derive(Debug)]
enum Tried {
    /// The curve's values from this offset of the log on.
    Curve(usize),
    /// Solved in full.
    Full(SpeedData),
}

/// How an updated rotor ([`Evaluator::updated`]) is solved off its grid.
pub trait OffGrid: std::fmt::Debug + Send + Sync {
    /// Its speed data at `omega`, solved in full.
    fn speed_data(&self, omega: f64) -> Result<SpeedData, AnalysisError>;
    /// Its speed data at `omega` between grid speeds `i - 1` and `i + 1`.
    fn speed_data_near(&self, i: usize, omega: f64) -> Result<SpeedData, AnalysisError>;
}

/// Amplitudes and their gradients with respect to each damper's
/// variables at one speed.
#[derive(Debug, Clone)]
pub struct Response {
    /// `amp[p][c]` (m).
    pub amp: Vec<Vec<f64>>,
    /// `grad[p][c][Var::COUNT d + v.index()]` (m per SI unit of the variable).
    pub grad: Vec<Vec<Vec<f64>>>,
}

/// The orbit's major semi-axis from its x and y amplitudes, and its
/// derivatives with respect to them: `d major = Re(gx dx + gy dy)`.
fn major_and_gradient(x: c64, y: c64) -> (f64, c64, c64) {
    let i = c64::new(0.0, 1.0);
    let (f, b) = ((x + i * y) * 0.5, (x - i * y) * 0.5);
    let (nf, nb) = (f.norm(), b.norm());
    // d|f| = Re(conj(f) df) / |f|, df = (dx + i dy) / 2
    let uf = if nf > 0.0 {
        f.conj() / nf
    } else {
        c64::new(0.0, 0.0)
    };
    let ub = if nb > 0.0 {
        b.conj() / nb
    } else {
        c64::new(0.0, 0.0)
    };
    (nf + nb, (uf + ub) * 0.5, (uf - ub) * (i * 0.5))
}

/// `|v|` without `hypot`'s guards against overflow and underflow: an
/// amplitude (m) squares to far inside f64's range, and `hypot` was 9 % of
/// a Pareto front's time. Within an ulp or two of `v.norm()`.
fn modulus(v: c64) -> f64 {
    v.norm_sqr().sqrt()
}

/// Damper `design`'s impedance at `sw = i w` on `site` and its gradient
/// in the damper's variables: switched off outside its window (its
/// gradient then `switched_off_gradient`'s).
fn impedance_and_gradient(
    site: &DamperSite,
    design: &DamperDesign,
    sw: c64,
) -> (c64, crate::damper::PerVar<c64>) {
    let on = site.is_on(sw.im);
    let eff = if on { *design } else { design.switched_off() };
    let z = Impedance::of(&eff, &site.geometry).at(sw);
    let g = match on {
        true => impedance_gradient(&eff, &site.geometry, sw),
        false => switched_off_gradient(),
    };
    (z, g)
}

/// Each damper's impedance with the voltage on and off, for [`Evaluator::amplitudes_into`].
pub fn impedances(sites: &[DamperSite], designs: &[DamperDesign]) -> Vec<(Impedance, Impedance)> {
    sites
        .iter()
        .zip(designs)
        .map(|(s, d)| {
            (
                Impedance::of(d, &s.geometry),
                Impedance::of(&d.switched_off(), &s.geometry),
            )
        })
        .collect()
}

impl Evaluator {
    /// The objective alone: the largest response-point amplitude over the
    /// grid and the cases (m), and where it is `(grid index, point, case)`.
    pub fn grid_objective(&self, designs: &[DamperDesign]) -> (f64, (usize, usize, usize)) {
        let imp = impedances(&self.sites, designs);
        let nc = self.cases.len();
        let mut buf = vec![0.0; self.points.len() * nc];
        let mut best = (0.0, (0, 0, 0));
        for (k, s) in self.grid.iter().enumerate() {
            self.amplitudes_into(s, designs, &imp, &mut buf);
            for (p, (_, kind)) in self.points.iter().enumerate() {
                if *kind == PointKind::Response {
                    for c in 0..nc {
                        if buf[p * nc + c] > best.0 {
                            best = (buf[p * nc + c], (k, p, c));
                        }
                    }
                }
            }
        }
        best
    }

    /// Precompute at `speeds` (rad/s). `response` are the objective's points.
    pub fn new(
        base: &LinearSystem,
        sites: &[DamperSite],
        cases: &[UnbalanceCase],
        response: &[Point],
        speeds: &[f64],
    ) -> Result<Self, AnalysisError> {
        let sys = base.with_dampers(Vec::new());
        let axes = match sys.harmonic {
            HarmonicSolver::Isotropic(_) => 1,
            HarmonicSolver::General | HarmonicSolver::Banded(_) => 2,
        };
        let mut points: Vec<(Point, PointKind)> =
            response.iter().map(|&p| (p, PointKind::Response)).collect();
        let mut support_points = Vec::new();
        for (d, s) in sites.iter().enumerate() {
            support_points.push(points.len());
            points.push((Point::Support(s.support), PointKind::Support(d)));
        }
        let columns = UnbalanceCase::columns(cases, sys.model.disks.len());
        let mut ev = Evaluator {
            sys,
            sites: sites.to_vec(),
            cases: cases.to_vec(),
            columns,
            points,
            support_points,
            grid: Vec::new(),
            axes,
            solutions: Vec::new(),
            reduced: speeds.iter().map(|_| OnceLock::new()).collect(),
            opening: speeds.iter().map(|_| Default::default()).collect(),
            off_grid: None,
            evaluated: Default::default(),
        };
        use rayon::prelude::*;
        let solved: Vec<(SpeedData, Vec<c64>)> = speeds
            .par_iter()
            .map_init(HarmonicWorkspace::default, |ws, &w| {
                let data = ev.speed_data_with(w, ws)?;
                Ok((data, ws.solution().to_vec()))
            })
            .collect::<Result<_, AnalysisError>>()?;
        let (grid, solutions): (Vec<SpeedData>, Vec<Vec<c64>>) = solved.into_iter().unzip();
        ev.grid = grid;
        ev.solutions = solutions.into_iter().map(OnceLock::from).collect();
        Ok(ev)
    }

    /// The rotor of `base` (the system of another rotor than `nominal`'s,
    /// with `nominal`'s sites, cases and points) with its grid data `grid`
    /// at `nominal`'s speeds given: a tolerance scenario's grid updated from
    /// the nominal rotor ([`super::rotor_update::RotorBasis::grid`]). Only
    /// the grid speeds its peak refinements reduce around are solved in
    /// full, when first needed, as [`Evaluator::new`] solves them; its
    /// off-grid data are then those of `Evaluator::new` on `base` to the
    /// bit wherever the three grid solutions are.
    pub fn with_grid(base: &LinearSystem, nominal: &Evaluator, grid: Vec<SpeedData>) -> Self {
        Evaluator {
            sys: base.with_dampers(Vec::new()),
            sites: nominal.sites.clone(),
            cases: nominal.cases.clone(),
            columns: nominal.columns.clone(),
            points: nominal.points.clone(),
            support_points: nominal.support_points.clone(),
            axes: nominal.axes,
            solutions: grid.iter().map(|_| OnceLock::new()).collect(),
            reduced: grid.iter().map(|_| OnceLock::new()).collect(),
            opening: grid.iter().map(|_| Default::default()).collect(),
            grid,
            off_grid: None,
            evaluated: Default::default(),
        }
    }

    /// The full solution at grid speed `i`, solved if not yet.
    fn solution(&self, i: usize) -> Result<&[c64], AnalysisError> {
        if let Some(s) = self.solutions[i].get() {
            return Ok(s);
        }
        let mut ws = HarmonicWorkspace::default();
        harmonic::solve(
            &self.sys,
            &self.columns.0,
            &self.unit_loads(),
            self.grid[i].omega,
            &mut ws,
            "precomputing the rotor for the optimiser",
        )?;
        // another thread may have set the same solution meanwhile
        let _ = self.solutions[i].set(ws.solution().to_vec());
        Ok(self.solutions[i].get().expect("set"))
    }

    /// The rotor `nominal` with another grid, `grid` (the same speeds),
    /// solved off the grid by `off_grid`: a tolerance scenario's rotor
    /// updated from the nominal one ([`super::rotor_update`]). Its `sys` is
    /// the nominal one's, which it never solves.
    pub fn updated(nominal: &Evaluator, grid: Vec<SpeedData>, off_grid: Arc<dyn OffGrid>) -> Self {
        Evaluator {
            sys: nominal.sys.clone(),
            sites: nominal.sites.clone(),
            cases: nominal.cases.clone(),
            columns: nominal.columns.clone(),
            points: nominal.points.clone(),
            support_points: nominal.support_points.clone(),
            grid,
            axes: nominal.axes,
            solutions: Vec::new(),
            reduced: Vec::new(),
            opening: Vec::new(),
            off_grid: Some(off_grid),
            evaluated: Default::default(),
        }
    }

    /// The DOFs of the unit loads, in the order of [`SpeedData::w`].
    pub fn unit_load_dofs(&self) -> Vec<usize> {
        self.unit_loads()
    }

    /// The DOFs of the slots, in the order of [`SpeedData::x0`].
    pub fn slot_dof_list(&self) -> Vec<usize> {
        self.slot_dofs()
    }

    /// One unit load per damper and axis: damper `k / axes` on axis `k % axes`.
    fn unit_loads(&self) -> Vec<usize> {
        let model = &self.sys.model;
        self.sites
            .iter()
            .flat_map(|s| {
                let x = model.x_dof(Point::Support(s.support));
                (0..self.axes).map(move |a| x + a)
            })
            .collect()
    }

    /// The DOFs of the slots, in slot order.
    fn slot_dofs(&self) -> Vec<usize> {
        let model = &self.sys.model;
        self.points
            .iter()
            .flat_map(|(p, _)| {
                let x = model.x_dof(*p);
                (0..self.axes).map(move |a| x + a)
            })
            .collect()
    }

    /// Solve the rotor at one speed for the unbalance and the unit support loads.
    pub fn speed_data(&self, omega: f64) -> Result<SpeedData, AnalysisError> {
        self.speed_data_with(omega, &mut HarmonicWorkspace::default())
    }

    /// [`Evaluator::speed_data`] in a workspace kept across calls: the
    /// banded solve of the rotor's half system (isotropic) or full system
    /// (any other), so its cost grows as the number of DOFs, not its square.
    pub fn speed_data_with(
        &self,
        omega: f64,
        ws: &mut HarmonicWorkspace,
    ) -> Result<SpeedData, AnalysisError> {
        if let Some(u) = &self.off_grid {
            return u.speed_data(omega);
        }
        let loads = self.unit_loads();
        let cols = &self.columns.0;
        harmonic::solve(
            &self.sys,
            cols,
            &loads,
            omega,
            ws,
            "precomputing the rotor for the optimiser",
        )?;
        let h = &self.sys.harmonic;
        let values: Vec<Vec<c64>> = self
            .slot_dofs()
            .iter()
            .map(|&r| {
                (0..cols.len() + loads.len())
                    .map(|k| ws.value(h, r, k))
                    .collect()
            })
            .collect();
        Ok(self.split(omega, values))
    }

    /// The rotor at `omega` between grid speeds `i - 1` and `i + 1`, from
    /// its model reduced on the exact solutions at those three speeds: equal
    /// to [`Evaluator::speed_data`] at them to round-off, and between them
    /// at a cost that does not grow with the number of DOFs. The dense
    /// solver has no reduced model: it solves in full.
    pub fn speed_data_near(&self, i: usize, omega: f64) -> Result<SpeedData, AnalysisError> {
        if let Some(u) = &self.off_grid {
            return u.speed_data_near(i, omega);
        }
        match self.reduced_near(i)? {
            Some(r) => {
                let values = r.solve(&self.sys, omega, PEAK)?;
                Ok(self.split(omega, values))
            }
            None => self.speed_data(omega),
        }
    }

    /// The rotor reduced around grid speed `i` (built on first use).
    fn reduced_near(&self, i: usize) -> Result<Option<&ReducedHarmonic>, AnalysisError> {
        if let Some(r) = self.reduced[i].get() {
            return Ok(r.as_ref());
        }
        let around = i.saturating_sub(1)..=(i + 1).min(self.grid.len() - 1);
        // the dense solver has no reduced model: no solutions to solve for it
        let solutions: Vec<&[c64]> = if matches!(self.sys.harmonic, HarmonicSolver::General) {
            Vec::new()
        } else {
            around.map(|k| self.solution(k)).collect::<Result<_, _>>()?
        };
        Ok(self.reduced[i]
            .get_or_init(|| {
                ReducedHarmonic::new(
                    &self.sys,
                    &self.columns.0,
                    &self.unit_loads(),
                    &solutions,
                    &self.slot_dofs(),
                )
            })
            .as_ref())
    }

    /// [`Evaluator::reduced_near`], unless the rotor is solved off its grid
    /// by an update (`off_grid`), which has no reduced rotor of its own.
    fn own_reduced_near(&self, i: usize) -> Result<Option<&ReducedHarmonic>, AnalysisError> {
        match self.off_grid {
            None => self.reduced_near(i),
            Some(_) => Ok(None),
        }
    }

    /// The undamped values of the slots `slots` in the load columns `cols`
    /// (one case's) at `omega` between grid speeds `i - 1` and `i + 1`:
    /// [`Evaluator::speed_data_near`]'s, to the bit, with the reduced rotor
    /// solved for those columns and slots only (a baseline peak search's
    /// curve), in `scratch`; entry `k * cols.len() + j` is slot `slots[k]`
    /// in column `cols.start + j`.
    pub fn x0_near<'s>(
        &self,
        i: usize,
        omega: f64,
        slots: &[usize],
        cols: std::ops::Range<usize>,
        scratch: &'s mut SearchScratch,
    ) -> Result<&'s [c64], AnalysisError> {
        let reduced = self.own_reduced_near(i)?;
        let SearchScratch {
            reduced: rs,
            wanted,
            values,
            ..
        } = scratch;
        wanted.clear();
        wanted.extend(cols.clone());
        match reduced {
            Some(r) => r.solve_some_in(&self.sys, omega, PEAK, slots, wanted, rs),
            None => {
                let s = self.speed_data_near(i, omega)?;
                values.clear();
                for &k in slots {
                    values.extend_from_slice(&s.x0[k][cols.clone()]);
                }
                Ok(values)
            }
        }
    }

    /// The amplitude (m) of point `point` in case `case` for `designs` at
    /// `omega` between grid speeds `i - 1` and `i + 1`, the next speed a
    /// peak search around `i` tries (`scratch` keeps the speeds it tried
    /// and their data, [`SearchScratch::tried`]): what
    /// [`Evaluator::amplitudes_into`] gives there from
    /// [`Evaluator::speed_data_near`], to the bit, with the reduced rotor
    /// solved only for that point, the supports, the case's load columns
    /// and the unit loads (one peak search's curve). The speed data holds
    /// those values and zeros elsewhere: [`Evaluator::response`] of it is
    /// the full data's, to the bit, at that point and case (each load
    /// column and each point is pushed through on its own), and only there.
    ///
    /// A search's opening speeds ([`OPENING`]) are the same for every
    /// design and every curve around `i`: there the reduced rotor is
    /// solved once for all of them (every output and right-hand side, each
    /// value the partial solve's to the bit,
    /// [`ReducedHarmonic::solve_some`]), and each search takes its curve's
    /// values from it. Any other speed at that rank, and every later one,
    /// is solved for the curve.
    #[allow(clippy::too_many_arguments)] // one curve's data, each its own quantity
    pub fn amplitude_in_search(
        &self,
        i: usize,
        omega: f64,
        designs: &[DamperDesign],
        impedances: &[(Impedance, Impedance)],
        point: usize,
        case: usize,
        scratch: &mut SearchScratch,
    ) -> Result<f64, AnalysisError> {
        let ncols = self.columns.0.len();
        // another curve (or interval) starts a search of its own: its
        // outputs (the supports, then its point) and right-hand sides (its
        // case's load columns, then the unit loads) are the same at every
        // speed it tries
        if scratch.curve != Some((i, point, case)) {
            scratch.curve = Some((i, point, case));
            scratch.tried.clear();
            scratch.log.clear();
            self.clear_data(&mut scratch.data);
            scratch.outputs.clear();
            scratch.outputs.extend(&self.support_points);
            scratch.outputs.push(point);
            scratch.cols.clear();
            scratch.cols.extend(
                self.columns.1[case]
                    .clone()
                    .chain(ncols..ncols + self.sites.len()),
            );
        }
        let nth = scratch.tried.len();
        let nc = self.cases.len();
        let closed_form = self.sites.len() <= 2 && self.axes == 1;
        let reduced = self.own_reduced_near(i)?;
        let (Some(r), true) = (reduced, closed_form) else {
            let s = self.speed_data_near(i, omega)?;
            let buf = &mut scratch.buf;
            buf.resize(self.points.len() * nc, 0.0);
            self.amplitudes_into(&s, designs, impedances, buf);
            let amplitude = buf[point * nc + case];
            scratch.tried.push((omega, Tried::Full(s)));
            return Ok(amplitude);
        };
        let SearchScratch {
            reduced: rs,
            outputs,
            cols,
            data,
            tried,
            log,
            ..
        } = scratch;
        // the curve's entries alone are written (by `tried_data`, the best
        // speed's), the same at every speed: zeros elsewhere, as in data
        // made fresh
        data.get_or_insert_with(|| self.zero_data());
        let at = log.len();
        match self.opening_solution(i, nth, omega, r) {
            Some(full) => {
                for &o in outputs.iter() {
                    log.extend(cols.iter().map(|&c| full[o][c]));
                }
            }
            None => {
                log.extend_from_slice(r.solve_some_in(&self.sys, omega, PEAK, outputs, cols, rs)?)
            }
        };
        tried.push((omega, Tried::Curve(at)));
        Ok(self.curve_amplitude(omega, impedances, point, cols.len(), &log[at..]))
    }

    /// [`Evaluator::amplitude_in_search`]'s amplitude from the curve's
    /// values at `omega` (output `k` in right-hand side `j` at `k * nk +
    /// j`, its outputs the supports, then the point; its case's load
    /// columns, then the unit loads): the speed data's they would be
    /// written into read in place, so the same operations on the same
    /// values as [`Evaluator::closed_form`], [`Evaluator::support_solution_of`]
    /// and [`Evaluator::pushed_through`] there, the same bits. A support
    /// that is the point reads the point's values (written over its own).
    fn curve_amplitude(
        &self,
        omega: f64,
        impedances: &[(Impedance, Impedance)],
        point: usize,
        nk: usize,
        values: &[c64],
    ) -> f64 {
        let nd = self.sites.len();
        let ncase = nk - nd;
        let row = |k: usize| &values[k * nk..(k + 1) * nk];
        let sp = &self.support_points;
        let support = |d: usize| row(if sp[d] == point { nd } else { d });
        let (z, inv) = self.closed_form_at(omega, |a, b| support(a)[ncase + b], impedances);
        let at = row(nd);
        let mut amplitude = 0.0;
        for j in 0..ncase {
            let mut y = [c64::new(0.0, 0.0); 2];
            for (a, y) in y.iter_mut().enumerate().take(nd) {
                for b in 0..nd {
                    *y += inv[a][b] * support(b)[j];
                }
            }
            let mut v = at[j];
            for d in 0..nd {
                v -= at[ncase + d] * z[d] * y[d];
            }
            amplitude += modulus(v);
        }
        amplitude
    }

    /// `data` made zeros at every slot, as [`Evaluator::zero_data`] makes
    /// them, in its own memory where it has this rotor's shape, else none.
    fn clear_data(&self, data: &mut Option<SpeedData>) {
        let (np, nc, nd) = (self.points.len(), self.columns.0.len(), self.sites.len());
        match data {
            Some(s) if (s.x0.rows, s.x0.cols, s.w.rows, s.w.cols) == (np, nc, np, nd) => {
                s.x0.flat_mut().fill(c64::new(0.0, 0.0));
                s.w.flat_mut().fill(c64::new(0.0, 0.0));
            }
            _ => *data = None,
        }
    }

    /// Speed data of zeros at every slot.
    fn zero_data(&self) -> SpeedData {
        SpeedData {
            omega: 0.0,
            x0: Rows::zeros(self.points.len(), self.columns.0.len()),
            w: Rows::zeros(self.points.len(), self.sites.len()),
        }
    }

    /// Write a curve's `values` (output `outputs[k]` in column `cols[j]`
    /// at `k * cols.len() + j`; the load columns, then the unit loads from
    /// `ncols` on) into `s`.
    fn place(s: &mut SpeedData, outputs: &[usize], cols: &[usize], ncols: usize, values: &[c64]) {
        for (&o, v) in outputs.iter().zip(values.chunks_exact(cols.len().max(1))) {
            for (&c, &x) in cols.iter().zip(v) {
                if c < ncols {
                    s.x0[o][c] = x;
                } else {
                    s.w[o][c - ncols] = x;
                }
            }
        }
    }

    /// The speed data a search ([`Evaluator::amplitude_in_search`]) made
    /// at `omega` (the last of its tries there), if it tried it: in the
    /// search's own memory, the curve's values there written over the last
    /// speed's (the same slots at every speed of a curve, zeros elsewhere).
    pub fn tried_data<'s>(
        &self,
        scratch: &'s mut SearchScratch,
        omega: f64,
    ) -> Option<&'s SpeedData> {
        let (_, tried) = scratch
            .tried
            .iter()
            .rev()
            .find(|(w, _)| w.to_bits() == omega.to_bits())?;
        match tried {
            Tried::Full(s) => Some(s),
            &Tried::Curve(at) => {
                let s = scratch.data.as_mut()?;
                s.omega = omega;
                let (outputs, cols) = (&scratch.outputs, &scratch.cols);
                let values = &scratch.log[at..at + outputs.len() * cols.len()];
                Self::place(s, outputs, cols, self.columns.0.len(), values);
                Some(s)
            }
        }
    }

    /// The reduced rotor `r`'s full solution at `omega` if it is an
    /// opening speed of rank `nth` of the searches around grid speed `i`
    /// (solved by the first search there), else `None`.
    fn opening_solution(
        &self,
        i: usize,
        nth: usize,
        omega: f64,
        r: &ReducedHarmonic,
    ) -> Option<&Vec<Vec<c64>>> {
        let slots = self.opening.get(i)?;
        // the first search to try a speed at this rank takes a free slot
        // for it; another speed at that rank (none, with Brent's search)
        // finds the slots taken and is solved by its search
        let full = OPENING.get(nth)?.clone().find_map(|k| {
            let (bits, full) =
                slots[k].get_or_init(|| (omega.to_bits(), r.solve(&self.sys, omega, PEAK).ok()));
            (*bits == omega.to_bits()).then_some(full)
        })?;
        full.as_ref()
    }

    /// Slot values (the load columns, then the unit loads) as speed data.
    fn split(&self, omega: f64, values: Vec<Vec<c64>>) -> SpeedData {
        let nc = self.columns.0.len();
        let nk = values.first().map_or(0, |v| v.len() - nc);
        let mut x0 = Rows::with_capacity(values.len(), nc);
        let mut w = Rows::with_capacity(values.len(), nk);
        for v in &values {
            x0.push(&v[..nc]);
            w.push(&v[nc..]);
        }
        SpeedData { omega, x0, w }
    }

    /// Amplitudes `out[p * n_cases + c]` (m) for `designs` at one speed,
    /// without gradients and without allocating: the grid sweep of every
    /// evaluation. One or two dampers are solved in closed form.
    pub fn amplitudes_into(
        &self,
        s: &SpeedData,
        designs: &[DamperDesign],
        impedances: &[(Impedance, Impedance)],
        out: &mut [f64],
    ) {
        let (nc, nd) = (self.cases.len(), self.sites.len());
        if nd > 2 || self.axes > 1 {
            let r = self.response(s, designs, false);
            for (p, row) in r.amp.iter().enumerate() {
                out[p * nc..(p + 1) * nc].copy_from_slice(row);
            }
            return;
        }
        // the rows' entries found once for the closed form, the supports
        // and the points (not at each read)
        let (x0, w) = ((s.x0.flat(), s.x0.cols), (s.w.flat(), s.w.cols));
        let (z, inv) = self.closed_form(s.omega, w, impedances);
        let ranges = &self.columns.1;
        let ncols = self.columns.0.len();
        let xs = self.support_rows(x0);
        if nd > 0 && ncols > 0 && ncols <= MAX_CLOSED_COLUMNS {
            // each load column's damper displacements once, by damper
            let mut ys = [[c64::new(0.0, 0.0); MAX_CLOSED_COLUMNS]; 2];
            for col in 0..ncols {
                let y = self.support_solution_of(&xs, &inv, col);
                for d in 0..nd {
                    ys[d][col] = y[d];
                }
            }
            #[cfg(target_arch = "x86_64")]
            if banded::has_avx() {
                // SAFETY: the CPU has AVX
                unsafe { self.closed_amplitudes_avx((x0.0, w.0), &z, &ys, out) };
                return;
            }
            self.closed_amplitudes_body(false, (x0.0, w.0), &z, &ys, out);
            return;
        }
        for p in 0..s.x0.len() {
            out[p * nc..(p + 1) * nc].fill(0.0);
        }
        // a forward whirl has b = 0: a worst-phase case sums its columns' moduli
        for (c, r) in ranges.iter().enumerate() {
            for col in r.clone() {
                let y = self.support_solution_of(&xs, &inv, col);
                for (p, (x0, w)) in s.x0.iter().zip(&s.w).enumerate() {
                    out[p * nc + c] += modulus(self.pushed_through(x0, w, &z, &y, col));
                }
            }
        }
    }

    /// [`Evaluator::closed_amplitudes_body`] compiled for AVX, the row
    /// kernel inlined (the same operations, never fused: the same bits).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn closed_amplitudes_avx(
        &self,
        s: (&[c64], &[c64]),
        z: &[c64; 2],
        ys: &[[c64; MAX_CLOSED_COLUMNS]; 2],
        out: &mut [f64],
    ) {
        self.closed_amplitudes_body(true, s, z, ys, out);
    }

    /// [`Evaluator::amplitudes_into`]'s closed form from the dampers'
    /// displacements `ys[d][col]`: each point's row `X0 - (W_d Z_d) y_d`,
    /// damper after damper, over every load column at once
    /// ([`banded::sub_scaled`]: each entry's `x - (w z) y` as
    /// [`Evaluator::pushed_through`] makes it), then each case's moduli
    /// summed from zero in its columns' order.
    #[inline(always)]
    fn closed_amplitudes_body(
        &self,
        avx: bool,
        (x0, w): (&[c64], &[c64]),
        z: &[c64; 2],
        ys: &[[c64; MAX_CLOSED_COLUMNS]; 2],
        out: &mut [f64],
    ) {
        let (nc, nd, ncols) = (self.cases.len(), self.sites.len(), self.columns.0.len());
        let mut v = [c64::new(0.0, 0.0); MAX_CLOSED_COLUMNS];
        let v = &mut v[..ncols];
        let rows = x0.chunks_exact(ncols).zip(w.chunks_exact(nd));
        for ((x0, w), o) in rows.zip(out.chunks_exact_mut(nc.max(1))) {
            v.copy_from_slice(x0);
            for d in 0..nd {
                banded::sub_scaled(avx, v, w[d] * z[d], &ys[d][..ncols]);
            }
            // a forward whirl has b = 0: a worst-phase case sums its
            // columns' moduli
            for (r, o) in self.columns.1.iter().zip(o.iter_mut()) {
                let mut sum = 0.0;
                for &x in &v[r.clone()] {
                    sum += modulus(x);
                }
                *o = sum;
            }
        }
    }

    /// One or two dampers' impedances at `omega` and the inverse of `M = I
    /// + W_ss D`, in closed form, from the speed data's `w` rows (flat,
    /// `nk` a row).
    fn closed_form(
        &self,
        omega: f64,
        (w, nk): (&[c64], usize),
        impedances: &[(Impedance, Impedance)],
    ) -> ([c64; 2], [[c64; 2]; 2]) {
        let sp = &self.support_points;
        self.closed_form_at(omega, |a, b| w[sp[a] * nk + b], impedances)
    }

    /// [`Evaluator::closed_form`] at `omega` from `W_ss`'s entries
    /// `wss(a, b)` (support `a`'s response to damper `b`'s unit load).
    #[inline(always)]
    fn closed_form_at(
        &self,
        omega: f64,
        wss: impl Fn(usize, usize) -> c64,
        impedances: &[(Impedance, Impedance)],
    ) -> ([c64; 2], [[c64; 2]; 2]) {
        let nd = self.sites.len();
        let sw = c64::new(0.0, omega);
        let one = c64::new(1.0, 0.0);
        let mut z = [c64::new(0.0, 0.0); 2];
        for d in 0..nd {
            let (on, off) = &impedances[d];
            z[d] = if self.sites[d].is_on(omega) {
                on.at(sw)
            } else {
                off.at(sw)
            };
        }
        let inv: [[c64; 2]; 2] = if nd == 1 {
            [
                [one / (one + wss(0, 0) * z[0]), c64::new(0.0, 0.0)],
                [c64::new(0.0, 0.0); 2],
            ]
        } else {
            let (a, b) = (one + wss(0, 0) * z[0], wss(0, 1) * z[1]);
            let (c, d) = (wss(1, 0) * z[0], one + wss(1, 1) * z[1]);
            let det = one / (a * d - b * c);
            [[d * det, -b * det], [-c * det, a * det]]
        };
        (z, inv)
    }

    /// The dampers' supports' rows of the speed data's `x0` (flat, `nc` a
    /// row; one or two dampers), read once for every load column.
    fn support_rows<'s>(&self, (x0, nc): (&'s [c64], usize)) -> [&'s [c64]; 2] {
        let sp = &self.support_points;
        let row = |d: usize| sp.get(d).map_or(&[][..], |&p| &x0[p * nc..(p + 1) * nc]);
        [row(0), row(1)]
    }

    /// `M^-1 X0_s` of load column `col` from the supports' rows `xs`: the
    /// dampers' displacements.
    #[inline]
    fn support_solution_of(&self, xs: &[&[c64]; 2], inv: &[[c64; 2]; 2], col: usize) -> [c64; 2] {
        let nd = self.sites.len();
        let mut y = [c64::new(0.0, 0.0); 2];
        for i in 0..nd {
            for j in 0..nd {
                y[i] += inv[i][j] * xs[j][col];
            }
        }
        y
    }

    /// A point's response `X0 - W D y` in load column `col`.
    fn pushed_through(&self, x0: &[c64], w: &[c64], z: &[c64; 2], y: &[c64; 2], col: usize) -> c64 {
        let mut v = x0[col];
        for d in 0..self.sites.len() {
            v -= w[d] * z[d] * y[d];
        }
        v
    }

    /// Amplitudes (and gradients if `with_grad`) for `designs` at one speed.
    pub fn response(&self, s: &SpeedData, designs: &[DamperDesign], with_grad: bool) -> Response {
        let (np, nc, nd, ax) = (
            self.points.len(),
            self.columns.0.len(),
            self.sites.len(),
            self.axes,
        );
        // damper DOFs: damper k / ax on axis k % ax, the damper's Z on each
        let nk = nd * ax;
        let sw = c64::new(0.0, s.omega);
        let mut z = Vec::with_capacity(nd);
        let mut dz = Vec::with_capacity(nd);
        for (site, design) in self.sites.iter().zip(designs) {
            let (zd, g) = impedance_and_gradient(site, design, sw);
            z.push(zd);
            dz.push(g);
        }
        let zk = |k: usize| z[k / ax];
        // the slot of damper DOF k's own support
        let support_slot = |k: usize| self.support_points[k / ax] * ax + k % ax;
        // M = I + W_ss D, small and dense: an LU with partial pivoting
        // (banded::solve_in_place at full bandwidth)
        let wss = |i: usize, j: usize| s.w[support_slot(i)][j];
        let mut m = vec![c64::new(0.0, 0.0); nk * nk];
        self.damper_matrix_into(s, &z, &mut m);
        // right-hand sides: X0_s (nc columns) and W_ss columns (nk, for the gradient)
        let ncols = nc + nk;
        let mut rhs = vec![c64::new(0.0, 0.0); nk * ncols];
        for i in 0..nk {
            for c in 0..nc {
                rhs[i * ncols + c] = s.x0[support_slot(i)][c];
            }
            for j in 0..nk {
                rhs[i * ncols + nc + j] = wss(i, j);
            }
        }
        banded::solve_in_place(
            &mut m,
            nk,
            nk.saturating_sub(1),
            nk.saturating_sub(1),
            &mut rhs,
            ncols,
        );
        let y = |k: usize, c: usize| rhs[k * ncols + c];
        let u = |i: usize, k: usize| rhs[i * ncols + nc + k];
        let slots = np * ax;
        let mut x = vec![vec![c64::new(0.0, 0.0); nc]; slots];
        for (q, xq) in x.iter_mut().enumerate() {
            for (c, v) in xq.iter_mut().enumerate() {
                *v = s.x0[q][c];
                for k in 0..nk {
                    *v -= s.w[q][k] * zk(k) * y(k, c);
                }
            }
        }
        let (amp, dadx) = self.amplitudes_of(&x);
        let mut grad = Vec::new();
        if with_grad {
            let case_of: Vec<usize> = (0..self.columns.1.len())
                .flat_map(|c| self.columns.1[c].clone().map(move |_| c))
                .collect();
            grad = vec![vec![vec![0.0; Var::COUNT * nd]; self.cases.len()]; np];
            for k in 0..nk {
                let d = k / ax;
                for q in 0..slots {
                    // v_k = W[:, k] - W D u_k: dX / dZ_k = -v_k y_k
                    let mut vk = s.w[q][k];
                    for j in 0..nk {
                        vk -= s.w[q][j] * zk(j) * u(j, k);
                    }
                    for c in 0..nc {
                        let base = dadx[q][c] * (-vk * y(k, c));
                        for v in Var::ALL {
                            grad[q / ax][case_of[c]][Var::COUNT * d + v.index()] +=
                                (base * dz[d][v]).re;
                        }
                    }
                }
            }
        }
        Response { amp, grad }
    }

    /// `M = I + W_ss D` (damper DOF `k` of damper `k / axes`, whose
    /// impedance is `z[k / axes]`) into `m`, row-major.
    fn damper_matrix_into(&self, s: &SpeedData, z: &[c64], m: &mut [c64]) {
        let (ax, nk) = (self.axes, z.len() * self.axes);
        let support_slot = |k: usize| self.support_points[k / ax] * ax + k % ax;
        for i in 0..nk {
            for j in 0..nk {
                m[i * nk + j] = s.w[support_slot(i)][j] * z[j / ax]
                    + if i == j {
                        c64::new(1.0, 0.0)
                    } else {
                        c64::new(0.0, 0.0)
                    };
            }
        }
    }

    /// The point's slots in the case's columns `r` (at most
    /// [`MAX_CLOSED_COLUMNS`]), as `response` pushes them through: `X0 - W Z
    /// y` with `y(k, j)` the dampers' solve for support slot `k`, column `j`.
    fn point_slots(
        &self,
        s: &SpeedData,
        point: usize,
        r: std::ops::Range<usize>,
        z: &[c64],
        y: impl Fn(usize, usize) -> c64,
    ) -> [[c64; MAX_CLOSED_COLUMNS]; 2] {
        let ax = self.axes;
        let nk = z.len() * ax;
        let mut x = [[c64::new(0.0, 0.0); MAX_CLOSED_COLUMNS]; 2];
        for (a, xa) in x.iter_mut().enumerate().take(ax) {
            let q = point * ax + a;
            for (j, v) in xa.iter_mut().enumerate().take(r.len()) {
                *v = s.x0[q][r.start + j];
                for k in 0..nk {
                    *v -= s.w[q][k] * z[k / ax] * y(k, j);
                }
            }
        }
        x
    }

    /// `self.response(s, designs, false).amp[point][case]`, to the bit,
    /// without allocating: the same impedances, the same `M = I + W_ss D`
    /// solved by the same elimination for the case's load columns alone
    /// (each right-hand side's elimination is its own), the point's slots
    /// pushed through in those columns alone, and its amplitude as
    /// [`Evaluator::amplitudes_of`] takes it. A peak refinement compares
    /// its grid and refined amplitudes so, and a values-only one reads no
    /// more.
    pub fn amplitude_at(
        &self,
        s: &SpeedData,
        designs: &[DamperDesign],
        point: usize,
        case: usize,
    ) -> f64 {
        const MAX_K: usize = 4;
        let (nd, ax) = (self.sites.len(), self.axes);
        let nk = nd * ax;
        let r = self.columns.1[case].clone();
        let ncase = r.len();
        if nk > MAX_K || ncase > MAX_CLOSED_COLUMNS {
            return self.response(s, designs, false).amp[point][case];
        }
        let zero = c64::new(0.0, 0.0);
        let sw = c64::new(0.0, s.omega);
        let mut z = [zero; MAX_K];
        for ((site, design), z) in self.sites.iter().zip(designs).zip(&mut z) {
            let eff = if site.is_on(s.omega) {
                *design
            } else {
                design.switched_off()
            };
            *z = crate::damper::Impedance::of(&eff, &site.geometry).at(sw);
        }
        let support_slot = |k: usize| self.support_points[k / ax] * ax + k % ax;
        let mut m = [zero; MAX_K * MAX_K];
        self.damper_matrix_into(s, &z[..nd], &mut m[..nk * nk]);
        let mut y = [zero; MAX_K * MAX_CLOSED_COLUMNS];
        for i in 0..nk {
            y[i * ncase..(i + 1) * ncase].copy_from_slice(&s.x0[support_slot(i)][r.clone()]);
        }
        banded::solve_in_place(
            &mut m[..nk * nk],
            nk,
            nk.saturating_sub(1),
            nk.saturating_sub(1),
            &mut y[..nk * ncase],
            ncase,
        );
        let x = self.point_slots(s, point, r.clone(), &z[..nd], |k, j| y[k * ncase + j]);
        if ax == 1 {
            let mut amp = 0.0;
            for &v in &x[0][..ncase] {
                amp += modulus(v);
            }
            amp
        } else if self.cases[case].is_concrete() {
            major_and_gradient(x[0][0], x[1][0]).0
        } else {
            let mut xy = [(zero, zero); MAX_CLOSED_COLUMNS];
            for (j, p) in xy.iter_mut().enumerate().take(ncase) {
                *p = (x[0][j], x[1][j]);
            }
            crate::analysis::worst_phase::worst_phase(&xy[..ncase]).major_m
        }
    }

    /// `self.response(s, designs, true)`'s amplitude and gradient at
    /// `point` and `case` (`(amp[point][case], grad[point][case])`), to
    /// the bit, the others not made: the same impedances and their
    /// gradients, `M = I + W_ss D` solved by the same elimination for the
    /// case's load columns and the `W_ss` columns alone, the point's slots
    /// pushed through in those columns, its amplitude and its derivatives
    /// as [`Evaluator::amplitudes_of`] takes them, and each gradient entry
    /// summed over the same terms in the same order (damper DOF, then the
    /// point's slots, then the case's columns). A refined peak's sample
    /// with its gradient reads no more.
    pub fn amplitude_and_gradient_at(
        &self,
        s: &SpeedData,
        designs: &[DamperDesign],
        point: usize,
        case: usize,
    ) -> (f64, Vec<f64>) {
        const MAX_K: usize = 4;
        let (nd, ax) = (self.sites.len(), self.axes);
        let nk = nd * ax;
        let r = self.columns.1[case].clone();
        let ncase = r.len();
        if nk > MAX_K || ncase > MAX_CLOSED_COLUMNS {
            let mut full = self.response(s, designs, true);
            return (
                full.amp[point][case],
                std::mem::take(&mut full.grad[point][case]),
            );
        }
        let zero = c64::new(0.0, 0.0);
        let sw = c64::new(0.0, s.omega);
        let mut z = [zero; MAX_K];
        let mut dz = Vec::with_capacity(nd);
        for ((site, design), z) in self.sites.iter().zip(designs).zip(&mut z) {
            let (zd, g) = impedance_and_gradient(site, design, sw);
            *z = zd;
            dz.push(g);
        }
        let zk = |k: usize| z[k / ax];
        let support_slot = |k: usize| self.support_points[k / ax] * ax + k % ax;
        let mut m = [zero; MAX_K * MAX_K];
        self.damper_matrix_into(s, &z[..nd], &mut m[..nk * nk]);
        // right-hand sides: the case's columns of X0_s, then W_ss's (for the gradient)
        let ncols = ncase + nk;
        let mut rhs = [zero; MAX_K * (MAX_CLOSED_COLUMNS + MAX_K)];
        for i in 0..nk {
            let row = &mut rhs[i * ncols..(i + 1) * ncols];
            row[..ncase].copy_from_slice(&s.x0[support_slot(i)][r.clone()]);
            row[ncase..].copy_from_slice(&s.w[support_slot(i)][..nk]);
        }
        banded::solve_in_place(
            &mut m[..nk * nk],
            nk,
            nk.saturating_sub(1),
            nk.saturating_sub(1),
            &mut rhs[..nk * ncols],
            ncols,
        );
        let y = |k: usize, j: usize| rhs[k * ncols + j];
        let u = |i: usize, k: usize| rhs[i * ncols + ncase + k];
        let x = self.point_slots(s, point, r.clone(), &z[..nd], y);
        let mut dadx = [[zero; MAX_CLOSED_COLUMNS]; 2];
        let amp = if ax == 1 {
            let mut amp = 0.0;
            for (v, d) in x[0][..ncase].iter().zip(&mut dadx[0]) {
                let a = modulus(*v);
                amp += a;
                if a > 0.0 {
                    *d = v.conj() / a;
                }
            }
            amp
        } else if self.cases[case].is_concrete() {
            let (a, gx, gy) = major_and_gradient(x[0][0], x[1][0]);
            dadx[0][0] = gx;
            dadx[1][0] = gy;
            a
        } else {
            let xy: Vec<(c64, c64)> = (0..ncase).map(|j| (x[0][j], x[1][j])).collect();
            let w = crate::analysis::worst_phase::worst_phase(&xy);
            for (j, (gx, gy)) in w.gradients(&xy).into_iter().enumerate() {
                dadx[0][j] = gx;
                dadx[1][j] = gy;
            }
            w.major_m
        };
        let mut grad = vec![0.0; Var::COUNT * nd];
        for k in 0..nk {
            let d = k / ax;
            for (a, dadx) in dadx.iter().enumerate().take(ax) {
                // v_k = W[:, k] - W D u_k: dX / dZ_k = -v_k y_k
                let q = point * ax + a;
                let mut vk = s.w[q][k];
                for j in 0..nk {
                    vk -= s.w[q][j] * zk(j) * u(j, k);
                }
                for (j, &dj) in dadx.iter().enumerate().take(ncase) {
                    let base = dj * (-vk * y(k, j));
                    for v in Var::ALL {
                        grad[Var::COUNT * d + v.index()] += (base * dz[d][v]).re;
                    }
                }
            }
        }
        (amp, grad)
    }

    /// Each case's amplitude per point from the load columns' slot values
    /// `x[slot][column]`, and its derivative with respect to each
    /// `dadx[slot][column]` (`d amp = Re(dadx dx)`). A worst-phase case
    /// takes its maximum over the phases (module
    /// [`crate::analysis::worst_phase`]) and the derivative at the
    /// maximising phases (envelope theorem).
    fn amplitudes_of(&self, x: &[Vec<c64>]) -> (Vec<Vec<f64>>, Vec<Vec<c64>>) {
        let (cols, ranges) = &self.columns;
        let (np, ax) = (self.points.len(), self.axes);
        let zero = c64::new(0.0, 0.0);
        let mut amp = vec![vec![0.0; ranges.len()]; np];
        let mut dadx = vec![vec![zero; cols.len()]; np * ax];
        for p in 0..np {
            for (c, r) in ranges.iter().enumerate() {
                if ax == 1 {
                    // forward whirl: the major is |X|, and b = 0 makes the
                    // worst phases add the moduli
                    for col in r.clone() {
                        let a = modulus(x[p][col]);
                        amp[p][c] += a;
                        if a > 0.0 {
                            dadx[p][col] = x[p][col].conj() / a;
                        }
                    }
                } else if self.cases[c].is_concrete() {
                    let col = r.start;
                    let (a, gx, gy) = major_and_gradient(x[2 * p][col], x[2 * p + 1][col]);
                    amp[p][c] = a;
                    dadx[2 * p][col] = gx;
                    dadx[2 * p + 1][col] = gy;
                } else {
                    let xy: Vec<(c64, c64)> = r
                        .clone()
                        .map(|col| (x[2 * p][col], x[2 * p + 1][col]))
                        .collect();
                    let w = crate::analysis::worst_phase::worst_phase(&xy);
                    amp[p][c] = w.major_m;
                    for (col, (gx, gy)) in r.clone().zip(w.gradients(&xy)) {
                        dadx[2 * p][col] = gx;
                        dadx[2 * p + 1][col] = gy;
                    }
                }
            }
        }
        (amp, dadx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Truth: the nested `Vec` of rows the speed data held before, built
    /// entry by entry. The flat rows give every row, entry and length, in
    /// order, through indexing, iteration and writes, with rows of no entries
    /// (no dampers) and no rows.
    #[test]
    fn flat_rows_are_the_nested_rows() {
        for (rows, cols) in [(4, 3), (3, 1), (2, 0), (0, 2)] {
            let nested: Vec<Vec<c64>> = (0..rows)
                .map(|i| {
                    (0..cols)
                        .map(|j| c64::new(i as f64, -(j as f64) - 0.5))
                        .collect()
                })
                .collect();
            let mut flat = Rows::with_capacity(rows, cols);
            for r in &nested {
                flat.push(r);
            }
            assert_eq!(flat.len(), nested.len());
            assert_eq!(flat.is_empty(), nested.is_empty());
            assert_eq!(flat.iter().len(), rows);
            assert_eq!(format!("{flat:?}"), format!("{nested:?}"));
            for (i, (a, b)) in flat.iter().zip(&nested).enumerate() {
                assert_eq!(a, &b[..]);
                assert_eq!(&flat[i], &b[..]);
            }
            let mut zeros = Rows::zeros(rows, cols);
            for (i, r) in nested.iter().enumerate() {
                for (j, &v) in r.iter().enumerate() {
                    zeros[i][j] = v;
                }
            }
            assert_eq!(zeros, flat);
        }
    }

    /// Truth: the rows' own copies (pushed row by row, checked against the
    /// nested rows above). Rows read in place from a buffer shared by a
    /// grid's speeds give every row, entry, length and debug form of
    /// their part of it, compare equal to the own rows, and a write to one
    /// of them changes it alone: the buffer and the other speeds' rows
    /// keep their entries.
    #[test]
    fn shared_rows_are_their_part_of_the_buffer() {
        let (rows, cols, speeds) = (3, 2, 4);
        let entry = |k: usize| c64::new(k as f64, -0.5 * k as f64);
        let buf = Arc::new((0..speeds * rows * cols).map(entry).collect::<Vec<_>>());
        for k in 0..speeds {
            let start = k * rows * cols;
            let shared = Rows::shared(&buf, start, rows, cols);
            let mut own = Rows::with_capacity(rows, cols);
            for r in 0..rows {
                let row: Vec<c64> = (0..cols).map(|j| entry(start + r * cols + j)).collect();
                own.push(&row);
            }
            assert_eq!(shared, own);
            assert_eq!(shared.len(), rows);
            assert_eq!(shared.flat(), own.flat());
            assert_eq!(format!("{shared:?}"), format!("{own:?}"));
            for (r, (a, b)) in shared.iter().zip(own.iter()).enumerate() {
                assert_eq!(a, b);
                assert_eq!(&shared[r], b);
            }
            let mut written = shared.clone();
            written[1][0] = c64::new(-7.0, 7.0);
            assert_eq!(written[1][0], c64::new(-7.0, 7.0));
            assert_ne!(written, shared);
            assert_eq!(shared, own, "the shared rows untouched");
            let mut pushed = shared.clone();
            pushed.push(&[entry(99), entry(100)]);
            assert_eq!(
                (pushed.len(), &pushed[rows][..]),
                (rows + 1, &[entry(99), entry(100)][..])
            );
        }
        let all: Vec<c64> = (0..speeds * rows * cols).map(entry).collect();
        assert_eq!(*buf, all, "the buffer keeps its entries");
    }
}
