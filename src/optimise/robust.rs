//! Robust design under manufacturing tolerances: a design's worst case over
//! a scenario set, the robust optimum (the worst case minimised, the set
//! grown adaptively), and the Monte Carlo of a design's band peak.
//!
//! A scenario is one factor per tolerance coordinate. Rotor-side factors
//! (support stiffness, mass and damping, bearing stiffness, eccentricity)
//! make a rotor of their own, so a scenario carries its own exact
//! push-through [`Evaluator`]: rebuilt ([`member`]), or updated from the
//! nominal rotor's by a small dense solve per band speed
//! ([`members_pushed`], [`super::rotor_update`]); damper-side
//! factors (k_m, G, R as built) shift the optimiser's variables, the
//! logarithms, by `ln f`, so a scenario's gradient in the nominal design is
//! its evaluator's gradient at the shifted point, exactly.
//!
//! In every scenario the design must keep what the tolerances can break:
//! each support orbit within `gap_ratio G` (G as built), the electromagnet's
//! stability margin, the current and flux density. The design rules (coil
//! resistance, voltage, smallest gap, pole/zero rules) and the power
//! budget are on the nominal design: they say what is specified and
//! ordered, which the tolerances do not change.
//!
//! The robust problem is a minimax like the nominal one (the objective is
//! the largest of its samples), its samples and constraints the union of
//! every scenario's, so the SLP solves it unchanged.

use super::design::{self, DesignProblem, LocalOptimum, Optimum};
use super::evaluator::{Evaluator, PointKind, SearchScratch};
use super::front::{self, Budgeted, Solve};
use super::name::Bound;
use super::rotor_update::RotorBasis;
use super::slp::{Linearised, Minimax, SlpSettings, StepRows};
use super::spec::DesignSpec;
use crate::analysis::LinearSystem;
use crate::damper::{DamperDesign, Var};
use crate::error::AnalysisError;
use crate::model::tolerance::{Parameter, Scenario, Tolerances};
use crate::model::Point;
use faer::c64;
use rayon::prelude::*;
use serde::Serialize;
use std::sync::Arc;

/// Constraints every scenario keeps (by what they bound); the others only
/// the nominal scenario.
const IN_EVERY_SCENARIO: [Bound; 4] = [
    Bound::SupportOrbit,
    Bound::Stability,
    Bound::CurrentDensity,
    Bound::FluxDensity,
];

/// One scenario with its rotor precomputed.
#[derive(Debug, Clone)]
pub struct Member {
    /// The factors.
    pub scenario: Scenario,
    /// The rotor of the scenario (the nominal one's if only damper factors differ).
    pub ev: Arc<Evaluator>,
    /// The shift of the design variables the damper factors make.
    pub shift: Vec<f64>,
    /// Whether it is the nominal scenario (it keeps every constraint).
    pub nominal: bool,
}

/// Scenario `s` with its rotor `ev`.
fn scenario_member(
    nominal: &Evaluator,
    tol: &Tolerances,
    s: Scenario,
    ev: Arc<Evaluator>,
) -> Member {
    Member {
        shift: design_shift(tol, &s, nominal.sites.len()),
        nominal: s == tol.nominal(),
        scenario: s,
        ev,
    }
}

/// The rotor of scenario `s`: the nominal one if only damper factors
/// differ, else updated from the nominal one by `basis` (which must serve
/// `tol`).
fn member_of(
    nominal: &Arc<Evaluator>,
    basis: Option<&Arc<RotorBasis>>,
    tol: &Tolerances,
    s: Scenario,
) -> Member {
    let ev = match basis {
        Some(b) if !tol.rotor_is_nominal(&s) => Arc::new(b.evaluator(&s)),
        _ => nominal.clone(),
    };
    scenario_member(nominal, tol, s, ev)
}

/// The rotor of scenario `s` rebuilt: the nominal evaluator's grid, cases,
/// points and sites precomputed on the scenario's model (its own FE
/// assembly and solves). The same rotor as [`members_pushed`]'s by another
/// route; the default while the pushed rotor's off-grid solves cost more
/// (benches/README.md, 2026-12-15 session 5).
pub fn member(
    nominal: &Arc<Evaluator>,
    tol: &Tolerances,
    s: Scenario,
) -> Result<Member, AnalysisError> {
    let ev = if tol.rotor_is_nominal(&s) {
        nominal.clone()
    } else {
        let model = tol.apply(&nominal.sys.model, &s);
        // the evaluator solves harmonics only: no modal basis
        let sys = LinearSystem::harmonic_solves_only(model, Vec::new());
        let response: Vec<Point> = nominal
            .points
            .iter()
            .filter(|p| p.1 == PointKind::Response)
            .map(|p| p.0)
            .collect();
        let speeds: Vec<f64> = nominal.grid.iter().map(|g| g.omega).collect();
        Arc::new(Evaluator::new(
            &sys,
            &nominal.sites,
            &nominal.cases,
            &response,
            &speeds,
        )?)
    };
    Ok(scenario_member(nominal, tol, s, ev))
}

/// The rotor of scenario `s` with its grid updated from the nominal one
/// by `basis` ([`RotorBasis::grid`], which must serve `tol`) and its own
/// system, built as [`member`] builds it, solved in full only at the grid
/// speeds its peak refinements reduce around ([`Evaluator::with_grid`]):
/// the rebuilt rotor's off-grid solves, at the cost of a few of its grid
/// solves instead of every one. `basis` may be `None` only if `tol` leaves
/// every rotor nominal.
pub fn member_updated(
    nominal: &Arc<Evaluator>,
    basis: Option<&RotorBasis>,
    tol: &Tolerances,
    s: Scenario,
) -> Member {
    let ev = match basis {
        Some(b) if !tol.rotor_is_nominal(&s) => {
            let model = tol.apply(&nominal.sys.model, &s);
            let sys = LinearSystem::harmonic_solves_only(model, Vec::new());
            Arc::new(Evaluator::with_grid(&sys, nominal, b.grid(&s)))
        }
        _ => nominal.clone(),
    };
    scenario_member(nominal, tol, s, ev)
}

/// The basis every rotor-side scenario of `tol` is updated from, unless
/// `scenarios` leave the rotor nominal.
fn basis_for(
    nominal: &Arc<Evaluator>,
    tol: &Tolerances,
    scenarios: &[Scenario],
) -> Result<Option<Arc<RotorBasis>>, AnalysisError> {
    if scenarios.iter().all(|s| tol.rotor_is_nominal(s)) {
        return Ok(None);
    }
    Ok(basis_of(nominal, tol)?.map(Arc::new))
}

/// Every scenario's rotor, in parallel, in order, rebuilt ([`member`]).
pub fn members(
    nominal: &Arc<Evaluator>,
    tol: &Tolerances,
    scenarios: Vec<Scenario>,
) -> Result<Vec<Member>, AnalysisError> {
    scenarios
        .into_par_iter()
        .map(|s| member(nominal, tol, s))
        .collect()
}

/// The basis [`member_updated`] updates `tol`'s scenarios from, unless
/// its tolerances are all on the damper side.
pub fn basis_of(
    nominal: &Arc<Evaluator>,
    tol: &Tolerances,
) -> Result<Option<RotorBasis>, AnalysisError> {
    if tol.coordinates().all(|(t, _)| t.parameter.is_damper_side()) {
        return Ok(None);
    }
    Ok(Some(RotorBasis::new(nominal, tol)?))
}

/// Every scenario's rotor, in parallel, in order, from [`member_updated`]
/// on `basis`.
pub fn members_updated(
    nominal: &Arc<Evaluator>,
    basis: Option<&RotorBasis>,
    tol: &Tolerances,
    scenarios: Vec<Scenario>,
) -> Vec<Member> {
    scenarios
        .into_par_iter()
        .map(|s| member_updated(nominal, basis, tol, s))
        .collect()
}

/// Every scenario's rotor, in parallel, in order, updated from one basis
/// ([`RotorBasis`]).
pub fn members_pushed(
    nominal: &Arc<Evaluator>,
    tol: &Tolerances,
    scenarios: Vec<Scenario>,
) -> Result<Vec<Member>, AnalysisError> {
    let basis = basis_for(nominal, tol, &scenarios)?;
    Ok(scenarios
        .into_par_iter()
        .map(|s| member_of(nominal, basis.as_ref(), tol, s))
        .collect())
}

/// One scenario's samples (um) and kept constraints at nominal point `x`,
/// gradients in `x`.
#[allow(clippy::type_complexity)] // the SLP's own pair
fn scenario_terms(
    m: &Member,
    spec: &DesignSpec,
    x: &[f64],
) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
    scenario_terms_with(m, spec, x, true)
}

/// [`scenario_terms`], gradients only if `with_grad` (the values the same
/// to the bit either way, [`DesignProblem::values_without_budget`]).
#[allow(clippy::type_complexity)] // the SLP's own pair
fn scenario_terms_with(
    m: &Member,
    spec: &DesignSpec,
    x: &[f64],
    with_grad: bool,
) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
    let xs: Vec<f64> = x.iter().zip(&m.shift).map(|(a, b)| a + b).collect();
    let problem = DesignProblem { ev: &m.ev, spec };
    let (samples, cons) = match with_grad {
        true => problem.without_budget(&xs)?,
        false => problem.values_without_budget(&xs)?,
    };
    let cons = if m.nominal {
        cons
    } else {
        cons.into_iter()
            .filter(|c| {
                c.name
                    .bound()
                    .is_some_and(|b| IN_EVERY_SCENARIO.contains(&b))
            })
            .collect()
    };
    Ok((samples, cons))
}

/// A design's measure in one scenario: its band peak (m) and its largest
/// kept constraint value (normalised, > 0 violated).
pub fn measure(m: &Member, spec: &DesignSpec, x: &[f64]) -> Result<(f64, f64), AnalysisError> {
    // values only: no gradients taken
    let (samples, cons) = scenario_terms_with(m, spec, x, false)?;
    Ok((
        samples.iter().map(|s| s.value).fold(0.0, f64::max) * 1e-6,
        cons.iter()
            .map(|c| c.value)
            .fold(f64::NEG_INFINITY, f64::max),
    ))
}

/// The band peak without dampers (m): the largest response-point orbit
/// over the grid and the cases, each local maximum of at least half the
/// largest refined by a golden-section search between its grid neighbours.
/// A case's orbit is the optimiser's: a worst-phase case's from all of
/// its load columns (one per disk), at the relative phases that make it
/// largest.
pub fn baseline_peak_m(ev: &Evaluator) -> Result<f64, AnalysisError> {
    let ax = ev.axes;
    let ranges = &ev.columns.1;
    let ncols = ev.columns.0.len();
    // a point's orbit in case `c` from its x values `x[col]` and, if two
    // axes, its y values `y[col]` in the case's columns
    let orbit = |x: &[c64], y: &[c64], c: usize| -> f64 {
        if ax == 1 {
            // forward whirl: the worst phases add the moduli
            return x.iter().map(|x| x.norm()).sum();
        }
        if ev.cases[c].is_concrete() {
            let (x, y) = (x[0], y[0]);
            let i = c64::new(0.0, 1.0);
            return ((x + i * y) * 0.5).norm() + ((x - i * y) * 0.5).norm();
        }
        let xy: Vec<(c64, c64)> = x.iter().copied().zip(y.iter().copied()).collect();
        crate::analysis::worst_phase::worst_phase(&xy).major_m
    };
    let responses: Vec<usize> = (0..ev.points.len())
        .filter(|&p| ev.points[p].1 == PointKind::Response)
        .collect();
    // every response point's slots: the searches' shared solves hold them all
    let all_slots: Vec<usize> = responses
        .iter()
        .flat_map(|&p| ax * p..ax * (p + 1))
        .collect();
    let n = ev.grid.len();
    let mut best: f64 = 0.0;
    let mut shared = SharedSolves::default();
    for (r, &p) in responses.iter().enumerate() {
        let slots: Vec<usize> = (ax * p..ax * (p + 1)).collect();
        for (c, cols) in ranges.iter().enumerate() {
            // on the grid, read in place
            let a: Vec<f64> = ev
                .grid
                .iter()
                .map(|s| {
                    let y = slots.get(1).map_or(&[][..], |&k| &s.x0[k][cols.clone()]);
                    orbit(&s.x0[slots[0]][cols.clone()], y, c)
                })
                .collect();
            let max = a.iter().cloned().fold(0.0, f64::max);
            for i in 0..n {
                let left = i == 0 || a[i] >= a[i - 1];
                let right = i + 1 == n || a[i] >= a[i + 1];
                if !(left && right && a[i] >= 0.5 * max) {
                    continue;
                }
                best = best.max(a[i]);
                let (lo, hi) = (
                    ev.grid[i.saturating_sub(1)].omega,
                    ev.grid[(i + 1).min(n - 1)].omega,
                );
                // the curve's slots in its case's columns, from the solve
                // shared by every search around `i` that tries `w`
                let f = |w: f64| -> Result<f64, AnalysisError> {
                    let v = shared.at(ev, i, w, &all_slots, ncols)?;
                    let row = |k: usize| &v[k * ncols..(k + 1) * ncols][cols.clone()];
                    let y = if ax == 2 { row(ax * r + 1) } else { &[][..] };
                    Ok(orbit(row(ax * r), y, c))
                };
                best = best.max(golden_section_max(f, lo, hi)?);
            }
        }
    }
    Ok(best)
}

/// The undamped values a baseline's peak searches tried, shared between
/// them: the golden-section searches around one grid speed open at the
/// same two speeds, and those of one mode (two disks, the static or couple
/// case beside the worst-phase one) go on trying the same speeds until
/// their brackets are smaller than the distance between their peaks
/// (lp_rotor: 3 295 speeds for 5 294 evaluations over 20 samples). Each
/// speed is solved once for every response slot and load column
/// ([`Evaluator::x0_near`]): each value that solve's for one curve's slots
/// and columns to the bit, since neither the elimination of a right-hand
/// side nor an output's sum depends on the others.
#[derive(Default)]
struct SharedSolves {
    /// `(grid speed, speed's bits)` -> the offset of its values.
    at: std::collections::BTreeMap<(usize, u64), usize>,
    /// The values, `slots.len() * ncols` a speed: slot `slots[k]` in
    /// column `j` at `k * ncols + j`.
    values: Vec<c64>,
    scratch: SearchScratch,
}

impl SharedSolves {
    /// The values of `slots` in every load column (`ncols`) at `omega`
    /// between grid speeds `i - 1` and `i + 1`.
    fn at(
        &mut self,
        ev: &Evaluator,
        i: usize,
        omega: f64,
        slots: &[usize],
        ncols: usize,
    ) -> Result<&[c64], AnalysisError> {
        let len = slots.len() * ncols;
        let start = match self.at.get(&(i, omega.to_bits())) {
            Some(&start) => start,
            None => {
                let v = ev.x0_near(i, omega, slots, 0..ncols, &mut self.scratch)?;
                let start = self.values.len();
                self.values.extend_from_slice(v);
                self.at.insert((i, omega.to_bits()), start);
                start
            }
        };
        Ok(&self.values[start..start + len])
    }
}

/// The largest value of `f` on `[lo, hi]` a golden-section search finds
/// (to 1e-9 of the interval's upper end).
fn golden_section_max(
    mut f: impl FnMut(f64) -> Result<f64, AnalysisError>,
    mut lo: f64,
    mut hi: f64,
) -> Result<f64, AnalysisError> {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut f1, mut f2) = (f(x1)?, f(x2)?);
    while hi - lo > 1e-9 * hi.max(1.0) {
        if f1 > f2 {
            (hi, x2, f2) = (x2, x1, f1);
            x1 = hi - g * (hi - lo);
            f1 = f(x1)?;
        } else {
            (lo, x1, f1) = (x1, x2, f2);
            x2 = lo + g * (hi - lo);
            f2 = f(x2)?;
        }
    }
    Ok(f1.max(f2))
}

/// A design's band peak in a scenario (m): the optimiser's refined peak
/// for dampers, [`baseline_peak_m`] without (`designs` `None`).
pub fn peak_m(
    m: &Member,
    spec: &DesignSpec,
    designs: Option<&[DamperDesign]>,
) -> Result<f64, AnalysisError> {
    match designs {
        None => baseline_peak_m(&m.ev),
        Some(d) => Ok(measure(m, spec, &design::variables_of(d))?.0),
    }
}

/// The robust problem: the union of every scenario's samples and kept
/// constraints; bounds and power of the nominal design.
pub struct RobustProblem<'a> {
    /// The scenario set; the first is the nominal scenario.
    pub members: &'a [Member],
    /// The constraints.
    pub spec: &'a DesignSpec,
}

impl RobustProblem<'_> {
    fn nominal(&self) -> DesignProblem<'_> {
        DesignProblem {
            ev: &self.members[0].ev,
            spec: self.spec,
        }
    }
}

impl Budgeted for RobustProblem<'_> {
    type Error = AnalysisError;
    fn dim(&self) -> usize {
        Budgeted::dim(&self.nominal())
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        Budgeted::bounds(&self.nominal())
    }
    fn without_budget(
        &self,
        x: &[f64],
    ) -> Result<(Vec<Linearised>, Vec<Linearised>), AnalysisError> {
        let parts = self
            .members
            .par_iter()
            .map(|m| scenario_terms(m, self.spec, x))
            .collect::<Result<Vec<_>, _>>()?;
        let (mut samples, mut cons) = (
            Vec::with_capacity(parts.iter().map(|p| p.0.len()).sum()),
            // and the budget's row the problems on this one add
            Vec::with_capacity(parts.iter().map(|p| p.1.len()).sum::<usize>() + 1),
        );
        for (k, (s, c)) in parts.into_iter().enumerate() {
            let tag = |mut l: Linearised| {
                l.name.scenario = Some(k);
                l
            };
            samples.extend(s.into_iter().map(tag));
            cons.extend(c.into_iter().map(tag));
        }
        Ok((samples, cons))
    }
    fn power(&self, x: &[f64]) -> Linearised {
        self.nominal().power(x)
    }
    fn within_budget(&self, x: &[f64], budget_w: f64) -> Vec<f64> {
        self.nominal().within_budget(x, budget_w)
    }
}

/// How the robust optimisation is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobustSettings {
    /// Scenarios of the sampled check.
    pub check_samples: usize,
    /// Seed of the check.
    pub seed: u64,
    /// A check scenario joins the set if its peak exceeds the set's worst
    /// by more than this fraction (or it violates a kept constraint).
    pub tolerance: f64,
    /// Most rounds.
    pub max_rounds: usize,
    /// SLP iterations per start.
    pub max_iterations: usize,
}

/// One round of the scenario set's growth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Round {
    /// Scenarios in the set.
    pub scenarios: usize,
    /// The robust optimum's worst peak over the set (m).
    pub set_worst_m: f64,
    /// Its worst peak over the check's scenarios (m).
    pub check_worst_m: f64,
    /// Its largest kept constraint over the check (normalised).
    pub check_worst_constraint: f64,
    /// Whether the check added a scenario.
    pub added: bool,
}

/// The robust optimum and how it was found.
#[derive(Debug, Clone, Serialize)]
pub struct RobustOptimum {
    /// The optimum (objective: the worst case over the final set).
    pub optimum: Optimum,
    /// Its violated constraints (`s<scenario>:<constraint>`, normalised
    /// value > 0), empty if it is feasible.
    pub violated: Vec<(String, f64)>,
    /// The final scenario set, nominal first.
    pub scenarios: Vec<Scenario>,
    /// Indices into `scenarios` of those whose peak is within 1e-3 of the
    /// worst at the optimum, or whose constraints are active.
    pub binding: Vec<usize>,
    /// The rounds.
    pub rounds: Vec<Round>,
    /// The check's scenarios (fixed over the rounds).
    #[serde(skip)]
    pub check: Vec<Member>,
    /// The final set's members.
    #[serde(skip)]
    pub members: Vec<Member>,
    /// The basis the members were updated from (`None` if the tolerances
    /// are all on the damper side): the Monte Carlo's too, not made again.
    #[serde(skip)]
    pub basis: Option<Arc<RotorBasis>>,
}

/// The corner at which each coordinate is at the end where the peak of
/// `x` is larger, one coordinate at a time (the linearised worst corner).
fn sensitivity_corner(
    nominal: &Arc<Evaluator>,
    basis: Option<&RotorBasis>,
    tol: &Tolerances,
    spec: &DesignSpec,
    x: &[f64],
) -> Result<Scenario, AnalysisError> {
    let ends = tol.ends();
    let probes: Vec<Scenario> = (0..tol.dim())
        .flat_map(|k| [tol.axis(k, ends[k].0), tol.axis(k, ends[k].1)])
        .collect();
    let peaks = members_updated(nominal, basis, tol, probes)
        .par_iter()
        .map(|m| Ok(measure(m, spec, x)?.0))
        .collect::<Result<Vec<f64>, AnalysisError>>()?;
    let high: Vec<bool> = (0..tol.dim())
        .map(|k| peaks[2 * k + 1] > peaks[2 * k])
        .collect();
    Ok(tol.corner(&high))
}

/// The best feasible solve (ties to the earlier), else the least violated,
/// as an [`Optimum`] of the robust problem.
fn select(
    problem: &RobustProblem,
    solves: &[Solve],
    evaluations: usize,
) -> Result<(Optimum, Vec<(String, f64)>), AnalysisError> {
    let budget = problem.spec.power_budget_w;
    let tol = SlpSettings::default().feasibility;
    let over = |s: &Solve| s.violation + (s.power_w / budget - 1.0).max(0.0);
    let best = (0..solves.len())
        .filter(|&i| solves[i].feasible_at(budget, tol))
        .min_by(|&a, &b| solves[a].objective.total_cmp(&solves[b].objective))
        .or_else(|| {
            (0..solves.len()).min_by(|&a, &b| over(&solves[a]).total_cmp(&over(&solves[b])))
        })
        .ok_or_else(|| AnalysisError::NonFinite {
            context: "selecting the robust optimum".into(),
            hint: "no start was run".into(),
        })?;
    let r = &solves[best];
    let (samples, cons) = front::AtBudget {
        problem,
        budget_w: budget,
    }
    .evaluate(&r.result.x)?;
    let refs: Vec<&Solve> = solves.iter().collect();
    let local_optima: Vec<LocalOptimum> = design::local_optima(&refs, budget, tol);
    let violated = cons
        .iter()
        .filter(|c| c.value > 1e-6)
        .map(|c| (c.name.to_string(), c.value))
        .collect();
    let optimum = design::optimum_at(
        &r.result.x,
        (&samples, &cons),
        r,
        solves.len(),
        local_optima,
        evaluations,
        r.feasible_at(budget, tol),
    );
    Ok((optimum, violated))
}

/// Minimise the worst case over the tolerances: from the nominal and the
/// linearised worst corner of `warm[0]`, solve the robust problem from
/// the warm designs and the corner designs (then from the last optimum), check it on
/// `check_samples` scenarios of the tolerance box (uniform points and
/// corners, fixed over the rounds), and add the check's worst scenario
/// while it is worse than the set's worst by more than the tolerance or
/// breaks a kept constraint.
pub fn robust_optimise(
    nominal: &Arc<Evaluator>,
    tol: &Tolerances,
    spec: &DesignSpec,
    warm: &[Vec<DamperDesign>],
    settings: &RobustSettings,
) -> Result<RobustOptimum, AnalysisError> {
    // the worst case over the scenarios is a nonsmooth minimax whose
    // optimum moved by 1.9e-6 without the step LPs' iterative refinement
    // (the fronts' and the optimiser's optima by at most 1.2e-7): kept on
    let slp = SlpSettings {
        step_refinement: true,
        // three quarters of the scenarios' rows are out of the trust
        // region's reach: the step LPs on the rest take a fraction of the
        // work, the same optimum (benches/README.md, issue 17 session 18)
        step_rows: StepRows::Attainable,
        ..design::slp_settings(settings.max_iterations)
    };
    let feasibility = slp.feasibility;
    let x_warm: Vec<Vec<f64>> = warm.iter().map(|d| design::variables_of(d)).collect();
    let basis = basis_of(nominal, tol)?.map(Arc::new);
    let mut first = vec![tol.nominal()];
    if let Some(x) = x_warm.first() {
        let c = sensitivity_corner(nominal, basis.as_deref(), tol, spec, x)?;
        if !first.contains(&c) {
            first.push(c);
        }
    }
    let mut set = members_updated(nominal, basis.as_deref(), tol, first);
    let check = members_updated(
        nominal,
        basis.as_deref(),
        tol,
        (0..settings.check_samples as u64)
            .map(|i| tol.search_point(settings.seed, i))
            .collect(),
    );
    let mut rounds = Vec::new();
    // the corners reach the wide-gap designs a scenario's support orbit may need
    let mut starts = x_warm.clone();
    starts.extend(
        design::corner_designs(spec)
            .iter()
            .map(|d| design::variables_of(d)),
    );
    let mut evaluations = 0;
    loop {
        let problem = RobustProblem {
            members: &set,
            spec,
        };
        let budget = spec.power_budget_w;
        let solves = starts
            .par_iter()
            .map(|x0| {
                let x0 = problem.within_budget(x0, budget);
                front::solve_at_budget(&problem, budget, &x0, &slp)
            })
            .collect::<Result<Vec<_>, _>>()?;
        evaluations += solves.iter().map(|s| s.result.evaluations).sum::<usize>();
        let (optimum, violated) = select(&problem, &solves, evaluations)?;
        let x = design::variables_of(&optimum.designs);
        let set_measures = set
            .par_iter()
            .map(|m| measure(m, spec, &x))
            .collect::<Result<Vec<_>, AnalysisError>>()?;
        let set_worst = set_measures.iter().map(|c| c.0).fold(0.0, f64::max);
        let checked = check
            .par_iter()
            .map(|m| measure(m, spec, &x))
            .collect::<Result<Vec<_>, AnalysisError>>()?;
        // the check's worst: by how much it exceeds the set's worst, or a constraint
        let excess =
            |&(j, v): &(f64, f64)| (j / set_worst - 1.0 - settings.tolerance).max(v - feasibility);
        let worst = (0..checked.len()).max_by(|&a, &b| {
            excess(&checked[a])
                .total_cmp(&excess(&checked[b]))
                .then(b.cmp(&a))
        });
        let add = worst.filter(|&k| {
            excess(&checked[k]) > 0.0 && !set.iter().any(|m| m.scenario == check[k].scenario)
        });
        rounds.push(Round {
            scenarios: set.len(),
            set_worst_m: set_worst,
            check_worst_m: checked.iter().map(|c| c.0).fold(0.0, f64::max),
            check_worst_constraint: checked
                .iter()
                .map(|c| c.1)
                .fold(f64::NEG_INFINITY, f64::max),
            added: add.is_some(),
        });
        match add {
            Some(k) if rounds.len() < settings.max_rounds => {
                set.push(check[k].clone());
                starts = vec![x];
            }
            _ => {
                let binding = binding(&set_measures, set_worst);
                return Ok(RobustOptimum {
                    optimum,
                    violated,
                    scenarios: set.iter().map(|m| m.scenario.clone()).collect(),
                    binding,
                    rounds,
                    check,
                    members: set,
                    basis,
                });
            }
        }
    }
}

/// The set's scenarios that decide the optimum: peak within 1e-3 of the
/// worst, or a kept constraint active, from each one's measure `m` at it.
fn binding(m: &[(f64, f64)], worst: f64) -> Vec<usize> {
    (0..m.len())
        .filter(|&k| m[k].0 >= worst * (1.0 - 1e-3) || m[k].1 > -1e-4)
        .collect()
}

impl RobustOptimum {
    /// The optimum's worst band peak (m) over the final set and the
    /// check, if the last round measured it there: the largest of that
    /// round's set and check worsts, each [`measure`]'s, so what
    /// [`worst_case_m`] gives for the optimum's designs over those
    /// scenarios, to the bit (a maximum does not depend on the order).
    pub fn worst_over_set_and_check_m(&self) -> Option<f64> {
        self.rounds
            .last()
            .map(|r| r.set_worst_m.max(r.check_worst_m))
    }
}

/// Each design's worst band peak (m) over `scenarios`.
pub fn worst_case_m(
    scenarios: &[&Member],
    spec: &DesignSpec,
    designs: &[Option<Vec<DamperDesign>>],
) -> Result<Vec<f64>, AnalysisError> {
    let per: Vec<Vec<f64>> = scenarios
        .par_iter()
        .map(|m| {
            designs
                .iter()
                .map(|d| peak_m(m, spec, d.as_deref()))
                .collect::<Result<Vec<_>, _>>()
        })
        .collect::<Result<_, _>>()?;
    Ok((0..designs.len())
        .map(|d| per.iter().map(|p| p[d]).fold(0.0, f64::max))
        .collect())
}

/// One Monte Carlo sample: its factors and each design's figures in it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Sample index (its stream of the seed).
    pub index: u64,
    /// The factors.
    pub scenario: Scenario,
    /// Each design's band peak (m).
    pub peak_m: Vec<f64>,
    /// Whether each design keeps its support orbits, stability margin,
    /// current and flux density in the sample (the baseline: true).
    pub holds: Vec<bool>,
    /// Whether each damper of each design, as built, has a positive static
    /// stiffness `k_m + k_EM` (the baseline: true).
    pub static_stable: Vec<bool>,
}

/// How the Monte Carlo makes each sample's rotor.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// Rebuilt: its own FE assembly and solves at every grid speed ([`member`]).
    Rebuilt,
    /// Its grid updated from one nominal basis, its own system solved
    /// only where its peaks are refined ([`member_updated`]): the rebuilt
    /// rotor's peaks to the bit, what `run` uses.
    Updated,
    /// Updated from one nominal basis on and off the grid ([`RotorBasis`]).
    Pushed,
}

/// `samples` draws of the tolerance distributions for `seed`, each design
/// evaluated in each, in parallel: sample `i` depends on `(seed, i)` only,
/// so the samples are the same with any thread count. Each sample's rotor
/// is made by `route`.
pub fn monte_carlo(
    route: Route,
    nominal: &Arc<Evaluator>,
    tol: &Tolerances,
    spec: &DesignSpec,
    designs: &[Option<Vec<DamperDesign>>],
    samples: usize,
    seed: u64,
) -> Result<Vec<Sample>, AnalysisError> {
    let run = |make: &(dyn Fn(Scenario) -> Result<Member, AnalysisError> + Sync)| {
        monte_carlo_by(make, tol, spec, designs, samples, seed)
    };
    match route {
        Route::Rebuilt => run(&|s| member(nominal, tol, s)),
        Route::Updated => {
            let basis = basis_of(nominal, tol)?;
            monte_carlo_updated(basis.as_ref(), nominal, tol, spec, designs, samples, seed)
        }
        Route::Pushed => {
            let basis = basis_of(nominal, tol)?.map(Arc::new);
            run(&|s| Ok(member_of(nominal, basis.as_ref(), tol, s)))
        }
    }
}

/// [`monte_carlo`] by [`Route::Updated`] on `basis`, made by the caller
/// ([`basis_of`]; `run` takes the robust optimiser's): the same samples.
pub fn monte_carlo_updated(
    basis: Option<&RotorBasis>,
    nominal: &Arc<Evaluator>,
    tol: &Tolerances,
    spec: &DesignSpec,
    designs: &[Option<Vec<DamperDesign>>],
    samples: usize,
    seed: u64,
) -> Result<Vec<Sample>, AnalysisError> {
    let make = |s| Ok(member_updated(nominal, basis, tol, s));
    monte_carlo_by(&make, tol, spec, designs, samples, seed)
}

fn monte_carlo_by(
    make: &(dyn Fn(Scenario) -> Result<Member, AnalysisError> + Sync),
    tol: &Tolerances,
    spec: &DesignSpec,
    designs: &[Option<Vec<DamperDesign>>],
    samples: usize,
    seed: u64,
) -> Result<Vec<Sample>, AnalysisError> {
    (0..samples as u64)
        .into_par_iter()
        .map(|index| {
            let m = make(tol.sample(seed, index))?;
            let mut out = Sample {
                index,
                scenario: m.scenario.clone(),
                peak_m: Vec::new(),
                holds: Vec::new(),
                static_stable: Vec::new(),
            };
            for d in designs {
                match d {
                    None => {
                        out.peak_m.push(baseline_peak_m(&m.ev)?);
                        out.holds.push(true);
                        out.static_stable.push(true);
                    }
                    Some(d) => {
                        let (j, v) = measure(&m, spec, &design::variables_of(d))?;
                        out.peak_m.push(j);
                        out.holds.push(v <= SlpSettings::default().feasibility);
                        let built = built_designs(tol, d, &m.scenario);
                        out.static_stable.push(
                            built
                                .iter()
                                .zip(&m.ev.sites)
                                .all(|(b, s)| b.properties(&s.geometry).k_eq_n_per_m > 0.0),
                        );
                    }
                }
            }
            Ok(out)
        })
        .collect()
}

/// Percentiles and yield of one design's samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Distribution {
    /// Median band peak (m).
    pub p50_m: f64,
    /// 90th percentile (m).
    pub p90_m: f64,
    /// 99th percentile (m).
    pub p99_m: f64,
    /// Largest (m).
    pub max_m: f64,
    /// Fraction of samples with the peak at most the limit, if one is given.
    pub yield_fraction: Option<f64>,
    /// Fraction of samples in which the design keeps its kept constraints.
    pub holds_fraction: f64,
    /// Fraction of samples with every damper statically stable.
    pub static_stable_fraction: f64,
}

/// The `p`-quantile of sorted values by the nearest rank: the
/// `ceil(p n)`-th smallest.
pub fn quantile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    let k = ((p * n as f64).ceil() as usize).clamp(1, n);
    sorted[k - 1]
}

/// Design `d`'s distribution over `samples`.
pub fn distribution(samples: &[Sample], d: usize, limit_m: Option<f64>) -> Distribution {
    let mut v: Vec<f64> = samples.iter().map(|s| s.peak_m[d]).collect();
    v.sort_by(f64::total_cmp);
    let n = samples.len().max(1) as f64;
    let frac = |f: &dyn Fn(&Sample) -> bool| samples.iter().filter(|s| f(s)).count() as f64 / n;
    Distribution {
        p50_m: quantile(&v, 0.5),
        p90_m: quantile(&v, 0.9),
        p99_m: quantile(&v, 0.99),
        max_m: v.last().copied().unwrap_or(0.0),
        yield_fraction: limit_m.map(|l| frac(&|s| s.peak_m[d] <= l)),
        holds_fraction: frac(&|s| s.holds[d]),
        static_stable_fraction: frac(&|s| s.static_stable[d]),
    }
}

/// The damper variable a damper-side parameter scatters.
fn damper_var(p: Parameter) -> Option<Var> {
    match p {
        Parameter::DamperKm => Some(Var::Km),
        Parameter::DamperGap => Some(Var::G),
        Parameter::DamperResistance => Some(Var::R),
        _ => None,
    }
}

/// The shift of the optimiser's variables (the logarithms of each
/// damper's `[R, N, V, G, k_m]`, `Var::COUNT` per damper) that scenario `s`
/// makes: `ln f` on each scattered damper variable.
pub fn design_shift(tol: &Tolerances, s: &Scenario, dampers: usize) -> Vec<f64> {
    let vars = Var::COUNT;
    let mut shift = vec![0.0; vars * dampers];
    for ((t, item), &f) in tol.coordinates().zip(&s.0) {
        if let Some(v) = damper_var(t.parameter) {
            if item < dampers {
                shift[vars * item + v.index()] += f.ln();
            }
        }
    }
    shift
}

/// The designs as built in scenario `s`.
pub fn built_designs(
    tol: &Tolerances,
    designs: &[DamperDesign],
    s: &Scenario,
) -> Vec<DamperDesign> {
    let shift = design_shift(tol, s, designs.len());
    designs
        .iter()
        .enumerate()
        .map(|(d, x)| {
            let mut log = x.to_log();
            for v in Var::ALL {
                log[v] += shift[Var::COUNT * d + v.index()];
            }
            DamperDesign::from_log(&log)
        })
        .collect()
}
