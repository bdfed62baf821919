//! The optimiser's executor: it builds the design problem from the input
//! (evaluator on the band grid, named bounds and limits), runs the Pareto
//! fronts with every solve kept, then the optimisation at the problem's
//! budget from the hand design, the corner designs and the fronts'
//! designs, and explains each fold of a front from the linear analyses of
//! the designs on its two sides.

use super::observe::{Counter, Observer, Stage};
use super::work::{Front, Work, WorkKey};
use super::Built;
use crate::analysis::campbell::{campbell, critical_speeds, CampbellSettings, CriticalSpeed};
use crate::analysis::modal::Whirl;
use crate::analysis::LinearSystem;
use crate::damper::{DamperDesign, Impedance};
use crate::error::{AnalysisError, StudyError};
use crate::input::Problem;
use crate::model::Point;
use crate::optimise::design::{self, variables_of, DesignProblem, Optimum};
use crate::optimise::evaluator::Evaluator;
use crate::optimise::front::{FrontSettings, Job, Runner, Solve};
use crate::optimise::pareto::{self, budgets, FoldSide, ParetoFold, ParetoFront};
use crate::optimise::{DamperBounds, DesignSpec, LeastPowerPoint, ParetoPoint};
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
    /// The least-power pass of the front with the rules.
    pub least_power: Vec<LeastPowerPoint>,
    /// The least-power pass of the front without them.
    pub least_power_without_rules: Vec<LeastPowerPoint>,
    /// The folds of both fronts, each explained.
    pub folds: Vec<FoldReport>,
    /// Wall time of the optimisation at the budget (s); not in summary.json.
    #[serde(skip)]
    pub seconds: f64,
    /// Wall time of the fronts (s); not in summary.json.
    #[serde(skip)]
    pub pareto_seconds: f64,
}

impl Optimisation {
    /// Whether `point` is the front's point at the problem's budget (the
    /// front with the problem's own constraints).
    pub fn at_problem_budget(&self, point: &ParetoPoint) -> bool {
        let c = self.spec.power_budget_w;
        (c - point.power_budget_w).abs() <= 1e-9 * c
    }

    /// Why the front's point at the problem's budget and the optimiser's
    /// optimum there report different powers (more than 1e-5 apart, relative,
    /// both feasible: ten times the tolerance to which either meets the
    /// budget), in an engineer's words; `None` where they agree. The front
    /// reports, of the designs within the solver's tolerance of its best peak,
    /// the least power ([`crate::optimise::front::Front::reported`]); the
    /// optimiser reports where its own search stopped. Where the budget does
    /// not bind the peak is flat in the power, and the two are one optimum at
    /// two powers.
    pub fn budget_point_note(&self, point: &ParetoPoint) -> Option<String> {
        let (p, q) = (&point.optimum, &self.optimum);
        if !self.at_problem_budget(point) || !p.feasible || !q.feasible {
            return None;
        }
        let (pp, pq) = (p.power_w, q.power_w);
        if (pp - pq).abs() <= 1e-5 * pp.max(pq) {
            return None;
        }
        let tolerance = crate::optimise::slp::SlpSettings::default().tolerance;
        let (jp, jq) = (
            crate::units::m_to_um(p.objective_m),
            crate::units::m_to_um(q.objective_m),
        );
        let apart = (jp - jq).abs() / jp.min(jq);
        let figures = format!(
            "The optimiser at this budget reports {pq:.6} W for a peak of {jq:.6} um; the front's point {pp:.6} W for {jp:.6} um."
        );
        let cheaper = if pp < pq {
            "front's point"
        } else {
            "optimiser's design"
        };
        Some(if apart <= tolerance {
            format!(
                "{figures} The two peaks agree to {apart:.1e} (relative), within the solver's tolerance of {tolerance:.0e}: here the budget does not bind, more power no longer lowers the peak, and designs drawing anywhere from {:.6} to {:.6} W give the same peak. The front reports the least power among the designs within that tolerance of its best peak; the optimiser reports the design where its own search stopped. Both are the optimum to the solver's precision; the {cheaper} draws {:.6} W less.",
                pp.min(pq),
                pp.max(pq),
                (pp - pq).abs()
            )
        } else {
            let better = if jp < jq {
                "front's point"
            } else {
                "optimiser's design"
            };
            format!(
                "{figures} The peaks are {apart:.1e} apart (relative), more than the solver's tolerance of {tolerance:.0e}: two different local optima (the optimiser also runs starts of its own), not one optimum at two powers; the {better} has the lower peak."
            )
        })
    }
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

/// One damper on one side of a fold.
#[derive(Debug, Clone, Serialize)]
pub struct FoldDamper {
    /// Damper name.
    pub name: String,
    /// Gap G (m).
    pub gap_m: f64,
    /// Mechanical stiffness k_m (N/m).
    pub k_m_n_per_m: f64,
    /// Electromagnetic stiffness k_EM (N/m).
    pub k_em_n_per_m: f64,
    /// Largest support orbit over the band (m), peaks refined.
    pub support_orbit_m: f64,
    /// Its limit, gap_ratio G (m).
    pub orbit_limit_m: f64,
    /// Exact c_eq at each forward critical speed of this side's design, in
    /// their order (N s/m).
    pub c_eq_ns_per_m: Vec<f64>,
    /// The support's own viscous damping, which the baseline has (N s/m).
    pub baseline_damping_ns_per_m: f64,
}

/// The linear facts of the design on one side of a fold (steady state,
/// linear model).
#[derive(Debug, Clone, Serialize)]
pub struct FoldBranch {
    /// The branch's optimum there.
    pub side: FoldSide,
    /// Critical speeds with the dampers fitted, and their damping ratios.
    pub critical_speeds: Vec<CriticalSpeed>,
    /// Each damper.
    pub dampers: Vec<FoldDamper>,
}

/// A fold of a front with the linear analyses of its two sides.
#[derive(Debug, Clone, Serialize)]
pub struct FoldReport {
    /// Which front.
    pub front: Front,
    /// The fold.
    pub fold: ParetoFold,
    /// The baseline's critical speeds, for comparison.
    pub baseline_critical_speeds: Vec<CriticalSpeed>,
    /// The lower branch at the fold.
    pub from: FoldBranch,
    /// The upper branch at the fold.
    pub to: FoldBranch,
}

/// Critical speeds of `sys` over the problem's Campbell grid.
fn criticals(problem: &Problem, sys: &LinearSystem) -> Result<Vec<CriticalSpeed>, AnalysisError> {
    let settings = CampbellSettings {
        branches: problem.analysis.branches,
    };
    let c = campbell(sys, &problem.analysis.campbell.speeds(), settings)?;
    critical_speeds(sys, &c, 0.01)
}

/// One side of a fold analysed: critical speeds, support orbits, c_eq.
fn fold_branch(
    problem: &Problem,
    base: &LinearSystem,
    ev: &Evaluator,
    spec: &DesignSpec,
    side: &FoldSide,
) -> Result<FoldBranch, AnalysisError> {
    let fitted = super::fit(problem, &side.designs);
    let crit = criticals(problem, &base.with_dampers(fitted.clone()))?;
    let forward: Vec<f64> = crit
        .iter()
        .filter(|c| c.whirl == Whirl::Forward)
        .map(|c| c.speed_rad_s)
        .collect();
    let at = spec.with_budget(side.power_w.max(f64::MIN_POSITIVE));
    let prob = DesignProblem { ev, spec: &at };
    let x = variables_of(&side.designs);
    let orbits = prob.support_orbits_m(&x)?;
    let dampers = fitted
        .iter()
        .enumerate()
        .map(|(d, f)| {
            let p = f.design.properties(&f.site.geometry);
            let z = Impedance::of(&f.design, &f.site.geometry);
            Ok(FoldDamper {
                name: f.site.name.clone(),
                gap_m: f.design.gap_m,
                k_m_n_per_m: f.design.k_m_n_per_m,
                k_em_n_per_m: p.k_em_n_per_m,
                support_orbit_m: orbits[d],
                orbit_limit_m: spec.dampers[d].limits.gap_ratio * f.design.gap_m,
                c_eq_ns_per_m: forward.iter().map(|&w| z.c_eq_ns_per_m(w)).collect(),
                baseline_damping_ns_per_m: problem.supports[f.site.support].damping_ns_per_m,
            })
        })
        .collect::<Result<_, AnalysisError>>()?;
    Ok(FoldBranch {
        side: side.clone(),
        critical_speeds: crit,
        dampers,
    })
}

/// The folds of one front, each explained by its two sides (analysed in
/// parallel, beside the baseline's critical speeds unless `baseline`
/// gives them), and the baseline's critical speeds (none without folds).
#[allow(clippy::too_many_arguments)] // the model, the front, and what is known
fn fold_reports(
    problem: &Problem,
    base: &LinearSystem,
    ev: &Evaluator,
    spec: &DesignSpec,
    front: Front,
    folds: &[ParetoFold],
    baseline: Option<Vec<CriticalSpeed>>,
) -> Result<(Vec<FoldReport>, Option<Vec<CriticalSpeed>>), AnalysisError> {
    if folds.is_empty() {
        return Ok((Vec::new(), baseline));
    }
    let (baseline, sides) = rayon::join(
        || baseline.map_or_else(|| criticals(problem, base), Ok),
        || {
            folds
                .par_iter()
                .map(|fold| {
                    let (from, to) = rayon::join(
                        || fold_branch(problem, base, ev, spec, &fold.from),
                        || fold_branch(problem, base, ev, spec, &fold.to),
                    );
                    Ok((from?, to?))
                })
                .collect::<Result<Vec<_>, AnalysisError>>()
        },
    );
    let baseline = baseline?;
    let reports = folds
        .iter()
        .zip(sides?)
        .map(|(fold, (from, to))| FoldReport {
            front,
            fold: fold.clone(),
            baseline_critical_speeds: baseline.clone(),
            from,
            to,
        })
        .collect();
    Ok((reports, Some(baseline)))
}

/// Optimise from `warm` and `halton` spread starts, in parallel, each
/// finished start kept.
fn optimise_kept(
    work: &Work,
    problem: &DesignProblem,
    warm: &[Vec<DamperDesign>],
    halton: usize,
    max_iterations: usize,
) -> Result<Optimum, StudyError> {
    let settings = design::slp_settings(max_iterations);
    let runs = design::starts(problem, warm, halton)
        .par_iter()
        .enumerate()
        .map(|(index, x0)| {
            work.cached(&WorkKey::Start { index }, || {
                Ok(design::solve_start(problem, x0, &settings)?)
            })
        })
        .collect::<Result<Vec<_>, StudyError>>()?;
    Ok(design::select(problem, &runs.iter().collect::<Vec<_>>())?)
}

/// The study's runner of a front's solves: each kept under its job's name,
/// a kept one taken as it is; the progress told per solve.
struct Kept<'a> {
    work: &'a Work<'a>,
    front: Front,
    counter: &'a Counter<'a>,
}

impl Runner<AnalysisError> for Kept<'_> {
    type Error = StudyError;
    fn run(
        &self,
        job: &Job,
        solve: &(dyn Fn() -> Result<Solve, AnalysisError> + Sync),
    ) -> Result<Solve, StudyError> {
        let _item = self.counter.item();
        let key = WorkKey::Front {
            front: self.front,
            job: *job,
        };
        self.work.cached(&key, || Ok(solve()?))
    }

    fn worth_ahead(&self, job: &Job) -> bool {
        let key = WorkKey::Front {
            front: self.front,
            job: *job,
        };
        !self.work.store.keeps(&key) && !self.work.cancel.is_set()
    }
}

/// The starts of the optimisation at the problem's budget: the hand
/// design, the corner designs, and with fronts the designs of the budgets
/// on either side of it and every least-power design (each moved into the
/// budget); the rest of `optimizer.starts` as Halton points.
fn budget_starts(
    spec: &DesignSpec,
    hand: &[Vec<DamperDesign>],
    fronts: &[&ParetoFront],
) -> Vec<Vec<DamperDesign>> {
    let mut warm: Vec<Vec<DamperDesign>> = hand.to_vec();
    warm.extend(design::corner_designs(spec));
    let b = spec.power_budget_w;
    for f in fronts {
        let below = f.points.iter().rposition(|p| p.power_budget_w <= b);
        let above = f.points.iter().position(|p| p.power_budget_w > b);
        for k in [below, above].into_iter().flatten() {
            for br in &f.points[k].optimum.local_optima {
                warm.push(br.designs.clone());
            }
        }
        // the least-power designs between the neighbouring budgets: the
        // others are another budget's, and each is a start of ~0.1 s
        let lo = below.map_or(0.0, |k| f.points[k].power_budget_w);
        let hi = above.map_or(f64::INFINITY, |k| f.points[k].power_budget_w);
        warm.extend(
            f.least_power
                .iter()
                .filter(|l| l.feasible && l.power_w >= lo * 0.999 && l.power_w <= hi * 1.001)
                .map(|l| l.designs.clone()),
        );
    }
    warm
}

/// The optimum at the problem's budget, the hand design's standing, and
/// (with `pareto`) both fronts, which run first so that their designs
/// start the optimisation too.
pub fn run_optimisation(
    problem: &Problem,
    base: &LinearSystem,
    ev: &Evaluator,
    spec: DesignSpec,
    pareto: bool,
    work: &Work,
) -> Result<Optimisation, StudyError> {
    let o = &problem.optimizer;
    let hand: Option<Vec<DamperDesign>> = problem.dampers.iter().map(|d| d.hand).collect();
    let warm: Vec<Vec<DamperDesign>> = hand.clone().into_iter().collect();
    let t = std::time::Instant::now();
    let stage = pareto.then(|| {
        Stage::begin(
            work.observer,
            format!(
                "Pareto fronts with and without the pole/zero rules: {} budgets each",
                o.pareto_budgets
            ),
        )
    });
    let (front, free, folds) = if pareto {
        fronts(problem, base, ev, &spec, &warm, work)?
    } else {
        Default::default()
    };
    drop(stage);
    let pareto_seconds = t.elapsed().as_secs_f64();
    let t = std::time::Instant::now();
    let cold = warm.len() + design::corner_designs(&spec).len();
    let starts = budget_starts(&spec, &warm, &[&front, &free][..2 * usize::from(pareto)]);
    let problem_at_budget = DesignProblem { ev, spec: &spec };
    let _stage = Stage::begin(
        work.observer,
        format!(
            "optimiser: {} starts",
            starts.len() + o.starts.saturating_sub(cold)
        ),
    );
    let optimum = optimise_kept(
        work,
        &problem_at_budget,
        &starts,
        o.starts.saturating_sub(cold),
        o.max_iterations,
    )?;
    let seconds = t.elapsed().as_secs_f64();
    let (hand_constraints, hand_objective_m) = match &hand {
        Some(h) => {
            let (samples, cons) = problem_at_budget.linearise(&variables_of(h))?;
            (
                cons.into_iter()
                    .map(|c| (c.name.to_string(), c.value))
                    .collect(),
                Some(samples.iter().map(|s| s.value).fold(0.0, f64::max) * 1e-6),
            )
        }
        None => (Vec::new(), None),
    };
    Ok(Optimisation {
        spec,
        optimum,
        hand_constraints,
        hand_objective_m,
        pareto: front.points,
        pareto_without_rules: free.points,
        least_power: front.least_power,
        least_power_without_rules: free.least_power,
        folds,
        seconds,
        pareto_seconds,
    })
}

/// The fronts with and without the pole/zero rules
/// ([`pareto::both_fronts`]) and every fold explained: the folds of
/// the front with the rules beside the other front's rounds.
fn fronts(
    problem: &Problem,
    base: &LinearSystem,
    ev: &Evaluator,
    spec: &DesignSpec,
    warm: &[Vec<DamperDesign>],
    work: &Work,
) -> Result<(ParetoFront, ParetoFront, Vec<FoldReport>), StudyError> {
    let o = &problem.optimizer;
    let obs: &dyn Observer = work.observer;
    let b = budgets(o.pareto_power_w.0, o.pareto_power_w.1, o.pareto_budgets);
    let seeds = pareto::seeds(spec, warm);
    let settings = FrontSettings::new(design::front_slp_settings(o.max_iterations));
    // a count of solves for the progress: the spread and about three per
    // budget after it (the count is a guide, the front decides)
    let expected = b.len() * (seeds.len() + 3);
    let counter = Counter::new(obs, "solves", 2 * expected);
    let runner = |front: Front| Kept {
        work,
        front,
        counter: &counter,
    };
    let rules_folds = |rules: &ParetoFront| -> Result<_, StudyError> {
        Ok(fold_reports(
            problem,
            base,
            ev,
            spec,
            Front::Rules,
            &rules.folds,
            None,
        )?)
    };
    let (rules, free, (mut folds, baseline)) = pareto::both_fronts(
        ev,
        spec,
        &b,
        &seeds,
        &runner(Front::Rules),
        &runner(Front::Free),
        &settings,
        rules_folds,
    )?;
    let free_spec = spec.without_rules();
    let (free_folds, _) = fold_reports(
        problem,
        base,
        ev,
        &free_spec,
        Front::Free,
        &free.folds,
        baseline,
    )?;
    folds.extend(free_folds);
    Ok((rules, free, folds))
}
