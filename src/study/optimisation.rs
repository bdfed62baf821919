//! The optimiser's executor: it builds the design problem from the input
//! (evaluator on the band grid, named bounds and limits), runs the starts
//! of each optimisation in parallel with every finished start kept, and
//! sequences the Pareto fronts budget by budget.

use super::observe::Observer;
use super::work::{Front, Work, WorkKey};
use super::Built;
use crate::analysis::LinearSystem;
use crate::damper::DamperDesign;
use crate::error::StudyError;
use crate::input::Problem;
use crate::model::Point;
use crate::optimise::design::{
    self, budget_starts, budgets, variables_of, DesignProblem, Optimum, ParetoPoint,
};
use crate::optimise::evaluator::Evaluator;
use crate::optimise::{DamperBounds, DesignSpec};
use rayon::prelude::*;
use serde::Serialize;

/// A normalised constraint value above this is violated.
pub const VIOLATED: f64 = 1e-6;

/// The optimiser's results.
#[derive(Debug, Clone, Serialize)]
pub struct Optimisation {
    /// The constraints it ran with.
    pub spec: DesignSpec,
    /// The optimum at the problem's budget.
    pub optimum: Optimum,
    /// The hand design's constraint values (value > 0 is violated), if there is one.
    pub hand_constraints: Vec<(String, f64)>,
    /// The hand design's objective by the optimiser's evaluation (m).
    pub hand_objective_m: Option<f64>,
    /// Front with the problem's constraints.
    pub pareto: Vec<ParetoPoint>,
    /// Front without the pole/zero rules.
    pub pareto_without_rules: Vec<ParetoPoint>,
    /// Wall time of the optimisation at the budget (s); not in summary.json.
    #[serde(skip)]
    pub seconds: f64,
    /// Wall time of the fronts (s); not in summary.json.
    #[serde(skip)]
    pub pareto_seconds: f64,
}

impl Optimisation {
    /// The constraints the hand design violates, each named once (a
    /// constraint sampled at several peaks appears once).
    pub fn hand_violations(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for (n, v) in &self.hand_constraints {
            if *v > VIOLATED && !out.contains(&n.as_str()) {
                out.push(n);
            }
        }
        out
    }
}

/// The optimiser's constraints from the problem's damper specs at `budget`;
/// `None` if a damper lacks limits or bounds.
pub fn design_spec(problem: &Problem, budget: f64) -> Option<DesignSpec> {
    let dampers = problem
        .dampers
        .iter()
        .map(|d| {
            Some(DamperBounds {
                limits: d.limits?,
                bounds: d.bounds?,
                rule_band_rad_s: d.rule_band_rad_s,
            })
        })
        .collect::<Option<Vec<_>>>()?;
    Some(DesignSpec {
        dampers,
        power_budget_w: budget,
        support_power_budget_w: problem.optimizer.support_power_budget_w,
        pole_zero_rules: problem.optimizer.pole_zero_rules,
    })
}

/// The optimiser's setting-up: evaluator on the band grid and the constraints.
pub fn optimiser_setup(
    problem: &Problem,
    built: &Built,
    base: &LinearSystem,
) -> Result<Option<(Evaluator, DesignSpec)>, crate::error::AnalysisError> {
    let o = &problem.optimizer;
    let hand_power = problem.hand_dampers().map(|h| {
        h.iter()
            .map(|d| 2.0 * d.design.properties(&d.site.geometry).power_w)
            .sum::<f64>()
    });
    let Some(budget) = o.power_budget_w.or(hand_power) else {
        return Ok(None);
    };
    let Some(spec) = design_spec(problem, budget) else {
        return Ok(None);
    };
    if problem.dampers.is_empty() {
        return Ok(None);
    }
    let response: Vec<Point> = match &o.response_nodes {
        Some(nodes) => nodes
            .iter()
            .map(|&n| Point::Rotor(built.input_nodes[n]))
            .collect(),
        None => built
            .model
            .disks
            .iter()
            .map(|d| Point::Rotor(d.node))
            .collect(),
    };
    let step = problem.analysis.response.step_rad_s;
    let (lo, hi) = problem.band_rad_s;
    let n = ((hi - lo) / step).ceil().max(1.0) as usize;
    let speeds: Vec<f64> = (0..=n)
        .map(|k| lo + (hi - lo) * k as f64 / n as f64)
        .collect();
    let sites: Vec<_> = problem.dampers.iter().map(|d| d.site.clone()).collect();
    Ok(Some((
        Evaluator::new(base, &sites, &problem.cases, &response, &speeds)?,
        spec,
    )))
}

/// Optimise from `warm` and `halton` spread starts, in parallel, each
/// finished start kept (`budget`: of which Pareto point, if one).
fn optimise_kept(
    work: &Work,
    problem: &DesignProblem,
    warm: &[Vec<DamperDesign>],
    halton: usize,
    max_iterations: usize,
    budget: Option<(Front, usize)>,
) -> Result<Optimum, StudyError> {
    let settings = design::slp_settings(max_iterations);
    let runs = design::starts(problem, warm, halton)
        .par_iter()
        .enumerate()
        .map(|(index, x0)| {
            work.cached(&WorkKey::Start { budget, index }, || {
                Ok(design::solve_start(problem, x0, &settings)?)
            })
        })
        .collect::<Result<Vec<_>, StudyError>>()?;
    Ok(design::select(problem, &runs)?)
}

/// One front of objective against power budget (epsilon-constraint).
/// Budgets are taken in ascending order and each is started from the
/// previous budget's optimum, from `seeds[k]` and from `warm` scaled into
/// the budget (see [`design::budget_starts`]); each budget is kept.
struct FrontRun<'a> {
    ev: &'a Evaluator,
    spec: &'a DesignSpec,
    budgets: &'a [f64],
    warm: &'a [Vec<DamperDesign>],
    max_iterations: usize,
}

impl FrontRun<'_> {
    fn run(
        &self,
        work: &Work,
        front: Front,
        seeds: &[Option<Vec<DamperDesign>>],
        done: &dyn Fn(usize),
    ) -> Result<Vec<ParetoPoint>, StudyError> {
        let mut out: Vec<ParetoPoint> = Vec::new();
        for (k, &b) in self.budgets.iter().enumerate() {
            done(k);
            let s = self.spec.with_budget(b);
            let starts = budget_starts(
                out.last(),
                seeds.get(k).and_then(Option::as_ref),
                self.warm,
                b,
            );
            let point = work.cached(&WorkKey::Budget { front, index: k }, || {
                let problem = DesignProblem {
                    ev: self.ev,
                    spec: &s,
                };
                Ok(ParetoPoint {
                    power_budget_w: b,
                    optimum: optimise_kept(
                        work,
                        &problem,
                        &starts,
                        1,
                        self.max_iterations,
                        Some((front, k)),
                    )?,
                })
            })?;
            out.push(point);
        }
        Ok(out)
    }
}

/// The optimum at the problem's budget, the hand design's standing, and
/// (with `pareto`) both fronts.
pub fn run_optimisation(
    problem: &Problem,
    ev: &Evaluator,
    spec: DesignSpec,
    pareto: bool,
    work: &Work,
) -> Result<Optimisation, StudyError> {
    let o = &problem.optimizer;
    let hand: Option<Vec<DamperDesign>> = problem.dampers.iter().map(|d| d.hand).collect();
    let warm: Vec<Vec<DamperDesign>> = hand.clone().into_iter().collect();
    let halton = o.starts.saturating_sub(warm.len());
    let t = std::time::Instant::now();
    let problem_at_budget = DesignProblem { ev, spec: &spec };
    let optimum = optimise_kept(
        work,
        &problem_at_budget,
        &warm,
        halton,
        o.max_iterations,
        None,
    )?;
    let seconds = t.elapsed().as_secs_f64();
    let (hand_constraints, hand_objective_m) = match &hand {
        Some(h) => {
            let (samples, cons) = problem_at_budget.linearise(&variables_of(h))?;
            (
                cons.into_iter().map(|c| (c.name, c.value)).collect(),
                Some(samples.iter().map(|s| s.value).fold(0.0, f64::max) * 1e-6),
            )
        }
        None => (Vec::new(), None),
    };
    let t = std::time::Instant::now();
    let (front, free) = if pareto {
        fronts(problem, ev, &spec, &warm, &optimum, work)?
    } else {
        (Vec::new(), Vec::new())
    };
    Ok(Optimisation {
        spec,
        optimum,
        hand_constraints,
        hand_objective_m,
        pareto: front,
        pareto_without_rules: free,
        seconds,
        pareto_seconds: t.elapsed().as_secs_f64(),
    })
}

/// The fronts with and without the pole/zero rules.
fn fronts(
    problem: &Problem,
    ev: &Evaluator,
    spec: &DesignSpec,
    warm: &[Vec<DamperDesign>],
    optimum: &Optimum,
    work: &Work,
) -> Result<(Vec<ParetoPoint>, Vec<ParetoPoint>), StudyError> {
    let o = &problem.optimizer;
    let obs: &dyn Observer = work.observer;
    obs.stage(&format!("Pareto fronts: 2 x {} budgets", o.pareto_budgets));
    let b = budgets(o.pareto_power_w.0, o.pareto_power_w.1, o.pareto_budgets);
    let mut starts = warm.to_vec();
    if optimum.feasible {
        starts.push(optimum.designs.clone());
    }
    let total = 2 * b.len();
    let rules = FrontRun {
        ev,
        spec,
        budgets: &b,
        warm: &starts,
        max_iterations: o.max_iterations,
    };
    let front = rules.run(work, Front::Rules, &[], &|k| {
        obs.step("Pareto fronts, budgets", k, total)
    })?;
    // the rules only remove designs: each rules optimum seeds the free front
    let seeds: Vec<Option<Vec<DamperDesign>>> = front
        .iter()
        .map(|p| p.optimum.feasible.then(|| p.optimum.designs.clone()))
        .collect();
    let spec_free = spec.without_rules();
    let half = b.len();
    let free = FrontRun {
        spec: &spec_free,
        ..rules
    }
    .run(work, Front::Free, &seeds, &|k| {
        obs.step("Pareto fronts, budgets", half + k, total)
    })?;
    Ok((front, free))
}
