//! The damper design's Pareto fronts: the front of [`super::front`] on the
//! design problem, and its results in designs: per budget the optimum and
//! every branch reached there, the least-power designs, and the folds.

use super::design::{
    corner_designs, local_optima, select, variables_of, DesignProblem, LocalOptimum, Optimum,
};
use super::evaluator::Evaluator;
use super::front::{self, FrontSettings, Kept, Pass, Runner, Solve};
use super::spec::DesignSpec;
use crate::damper::DamperDesign;
use crate::error::AnalysisError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One point of the Pareto front.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParetoPoint {
    /// Budget (W).
    pub power_budget_w: f64,
    /// The optimum there: the best design the budget allows of every
    /// design the front found, or where one within the solver's tolerance
    /// of it draws markedly less power, the least-power one
    /// ([`front::Front::reported`]), tie-broken. Its `local_optima` are the
    /// distinct optima solved at this budget: the best polished, the others
    /// solved to the rounds' tolerance ([`FrontSettings::round_tolerance`],
    /// 3e-5 of the merit), so within about that of their optima.
    pub optimum: Optimum,
}

/// A design of the least-power pass: the least power found for an
/// objective at most `target_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeastPowerPoint {
    /// The objective's limit (m): a budget's optimum.
    pub target_m: f64,
    /// The power found (W).
    pub power_w: f64,
    /// The objective there (m).
    pub objective_m: f64,
    /// Whether every constraint but the power holds (the target among them).
    pub feasible: bool,
    /// The designs.
    pub designs: Vec<DamperDesign>,
}

/// One side of a fold: the branch's optimum at the end of the bracket.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FoldSide {
    /// Objective (m).
    pub objective_m: f64,
    /// Total power (W).
    pub power_w: f64,
    /// The designs.
    pub designs: Vec<DamperDesign>,
}

impl From<&Solve> for FoldSide {
    fn from(s: &Solve) -> Self {
        FoldSide {
            objective_m: s.objective * 1e-6,
            power_w: s.power_w,
            designs: super::DesignVector(s.result.x.clone()).designs(),
        }
    }
}

/// A fold of the front: below `bracket_w.0` the optimum lies on the branch
/// continued from the lower budgets, from `bracket_w.1` on another one.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParetoFold {
    /// The bracket (W), at most 0.1 % wide.
    pub bracket_w: (f64, f64),
    /// The lower branch at the bracket's lower end.
    pub from: FoldSide,
    /// The upper branch at the bracket's upper end.
    pub to: FoldSide,
    /// The bisection's steps: budget (W), each branch's objective there (m)
    /// where it holds the constraints.
    pub steps: Vec<(f64, Option<f64>, Option<f64>)>,
}

impl ParetoFold {
    /// The budget of the fold (W): the bracket's upper end, the least
    /// budget known to reach the upper branch.
    pub fn budget_w(&self) -> f64 {
        self.bracket_w.1
    }
}

/// A front in designs.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ParetoFront {
    /// One point per budget, ascending.
    pub points: Vec<ParetoPoint>,
    /// The least-power designs, by budget whose optimum set the target.
    pub least_power: Vec<LeastPowerPoint>,
    /// The folds, ascending.
    pub folds: Vec<ParetoFold>,
}

/// Log-spaced budgets between `lo` and `hi` (W), ascending where `lo < hi`:
/// strictly where neighbours are at least `input::MIN_BUDGET_STEP` apart,
/// as the input checks of `optimizer.pareto_power_w`.
pub fn budgets(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| (lo.ln() + (hi.ln() - lo.ln()) * k as f64 / (n - 1).max(1) as f64).exp())
        .collect()
}

/// The spread starts of a front: `warm` designs (the hand design), then
/// the first two corner designs (strong damping at the smallest gap, a
/// soft wide damper); each is moved into every budget.
pub fn seeds(spec: &DesignSpec, warm: &[Vec<DamperDesign>]) -> Vec<Vec<f64>> {
    warm.iter()
        .cloned()
        .chain(corner_designs(spec).into_iter().take(2))
        .map(|d| variables_of(&d))
        .collect()
}

/// The front of `spec`'s problem over `budgets_w` from `seeds`, each
/// solve through `runner`; `guides` (another front's points at the same
/// budgets, e.g. the front with the rules for the one without) are solved
/// from where they beat this front.
pub fn pareto_front<R: Runner<AnalysisError>>(
    ev: &Evaluator,
    spec: &DesignSpec,
    budgets_w: &[f64],
    seeds: &[Vec<f64>],
    guides: &[ParetoPoint],
    runner: &R,
    settings: &FrontSettings,
) -> Result<ParetoFront, R::Error> {
    let problem = DesignProblem { ev, spec };
    let problem = Kept::new(&problem);
    let spread = spread(&problem, budgets_w, seeds, runner, settings)?;
    pareto_front_after_spread(&problem, budgets_w, spread, guides, runner, settings)
}

/// Both fronts of `spec`'s problem: with its pole/zero rules, and without
/// them guided by the first (the rules only remove designs, so each
/// optimum with them is a design without them), and `beside` of the
/// first, run as soon as it is complete. The second front's spread needs
/// no guides and runs beside the first front, and its rounds need the
/// first front's points only, not its folds: the first front's folds and
/// `beside` run beside them. The fronts' last rounds and bisections have
/// fewer jobs than cores, so each fills the other's idle cores; every
/// result is the same as one front after the other (each solve depends
/// only on its start).
#[allow(clippy::too_many_arguments)] // two fronts' runners beside the front's data
pub fn both_fronts<R, F, T, W>(
    ev: &Evaluator,
    spec: &DesignSpec,
    budgets_w: &[f64],
    seeds: &[Vec<f64>],
    rules_runner: &R,
    free_runner: &F,
    settings: &FrontSettings,
    beside: W,
) -> Result<(ParetoFront, ParetoFront, T), R::Error>
where
    R: Runner<AnalysisError>,
    F: Runner<AnalysisError, Error = R::Error>,
    W: FnOnce(&ParetoFront) -> Result<T, R::Error> + Send,
    T: Send,
{
    let free = spec.without_rules();
    let (problem, free) = (
        DesignProblem { ev, spec },
        DesignProblem { ev, spec: &free },
    );
    let (problem, free) = (Kept::new(&problem), Kept::new(&free));
    let (rules, free_spread) = rayon::join(
        || {
            let spread = spread(&problem, budgets_w, seeds, rules_runner, settings)?;
            front::rounds_after_spread(&problem, budgets_w, spread, &[], rules_runner, settings)
        },
        || spread(&free, budgets_w, seeds, free_runner, settings),
    );
    let rules = rules?;
    let (points, least_power) = points_of(ev, spec, &rules.front, settings)?;
    let guides = points.clone();
    let (rules, free) = rayon::join(
        || -> Result<_, R::Error> {
            let folds = front::locate_folds(&problem, &rules, rules_runner, settings)?;
            let front = ParetoFront {
                points,
                least_power,
                folds: folds_of(&folds, settings),
            };
            let extra = beside(&front)?;
            Ok((front, extra))
        },
        || {
            pareto_front_after_spread(
                &free,
                budgets_w,
                free_spread?,
                &guides,
                free_runner,
                settings,
            )
        },
    );
    let (rules, extra) = rules?;
    Ok((rules, free?, extra))
}

/// The spread of the front of a design problem ([`front::spread`]): it
/// needs no guides, so it may run beside the front that guides it.
pub fn spread<R: Runner<AnalysisError>>(
    problem: &Kept<DesignProblem>,
    budgets_w: &[f64],
    seeds: &[Vec<f64>],
    runner: &R,
    settings: &FrontSettings,
) -> Result<Vec<front::Record>, R::Error> {
    front::spread(problem, budgets_w, seeds, runner, settings)
}

/// [`pareto_front`] from the front's `spread` ([`spread`], of the same
/// `problem`, whose solves' ends it goes on from).
pub fn pareto_front_after_spread<R: Runner<AnalysisError>>(
    problem: &Kept<DesignProblem>,
    budgets_w: &[f64],
    spread: Vec<front::Record>,
    guides: &[ParetoPoint],
    runner: &R,
    settings: &FrontSettings,
) -> Result<ParetoFront, R::Error> {
    let DesignProblem { ev, spec } = *problem.problem;
    let guides: Vec<Option<(f64, Vec<f64>)>> = guides
        .iter()
        .map(|p| {
            let o = &p.optimum;
            o.feasible
                .then(|| (o.objective_m * 1e6, variables_of(&o.designs)))
        })
        .collect();
    let rounds = front::rounds_after_spread(problem, budgets_w, spread, &guides, runner, settings)?;
    // the points need the records only: beside the folds' bisection
    let (points, folds) = rayon::join(
        || points_of(ev, spec, &rounds.front, settings),
        || front::locate_folds(problem, &rounds, runner, settings),
    );
    let (points, least_power) = points?;
    Ok(ParetoFront {
        points,
        least_power,
        folds: folds_of(&folds?, settings),
    })
}

/// A front's points and least-power designs, from its records.
fn points_of(
    ev: &Evaluator,
    spec: &DesignSpec,
    f: &front::Front,
    settings: &FrontSettings,
) -> Result<(Vec<ParetoPoint>, Vec<LeastPowerPoint>), AnalysisError> {
    let budgets_w = &f.budgets_w;
    let points = (0..budgets_w.len())
        .into_par_iter()
        .map(|k| point(ev, spec, f, k, settings))
        .collect::<Result<Vec<_>, AnalysisError>>()?;
    let least_power = f
        .records
        .iter()
        .filter(|r| r.job.pass == Pass::LeastPower)
        .map(|r| LeastPowerPoint {
            target_m: r.target.unwrap_or(f64::NAN) * 1e-6,
            power_w: r.solve.power_w,
            objective_m: r.solve.objective * 1e-6,
            feasible: r.solve.violation <= settings.slp.feasibility
                && r.solve.objective <= r.target.unwrap_or(0.0) * (1.0 + 1e-6),
            designs: super::DesignVector(r.solve.result.x.clone()).designs(),
        })
        .collect();
    Ok((points, least_power))
}

/// A front's folds in designs.
fn folds_of(folds: &[front::Fold], settings: &FrontSettings) -> Vec<ParetoFold> {
    let tol = settings.slp.feasibility;
    folds
        .iter()
        .map(|fold| ParetoFold {
            bracket_w: fold.bracket_w,
            from: FoldSide::from(&fold.from),
            to: FoldSide::from(&fold.to),
            steps: fold
                .steps
                .iter()
                .map(|(b, lower, upper)| {
                    let j = |s: &Solve| s.feasible_at(*b, tol).then_some(s.objective * 1e-6);
                    (*b, j(lower), j(upper))
                })
                .collect(),
        })
        .collect()
}

/// The point at budget `k`: the envelope's best design, tie-broken, with
/// the distinct optima of the solves at this budget.
fn point(
    ev: &Evaluator,
    spec: &DesignSpec,
    f: &front::Front,
    k: usize,
    s: &FrontSettings,
) -> Result<ParetoPoint, AnalysisError> {
    let b = f.budgets_w[k];
    let spec_b = spec.with_budget(b);
    let problem = DesignProblem { ev, spec: &spec_b };
    let local: Vec<&Solve> = f
        .records
        .iter()
        .filter(|r| r.job.budget == k && s.local_solve(r))
        .map(|r| &r.solve)
        .collect();
    // the reported design (the envelope's best to the solver's tolerance
    // at the least power); without one, the least violation of the solves
    let mut optimum = match f.reported[k] {
        Some(i) => select(&problem, &[&f.records[i].solve])?,
        None => select(&problem, &local)?,
    };
    let found: Vec<LocalOptimum> = local_optima(&local, b, s.slp.feasibility);
    optimum.starts = local.len();
    optimum.starts_at_best = found
        .iter()
        .filter(|br| {
            (br.objective_m - optimum.objective_m).abs() <= s.distinct * optimum.objective_m
        })
        .map(|br| br.starts)
        .sum();
    optimum.local_optima = found;
    optimum.evaluations = local.iter().map(|l| l.result.evaluations).sum();
    Ok(ParetoPoint {
        power_budget_w: b,
        optimum,
    })
}
