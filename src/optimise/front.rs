//! Pareto fronts of objective against power, computed so that a branch of
//! optima cannot be missed between two budgets.
//!
//! A front is a family of local problems: minimise the objective with the
//! power within a budget (the epsilon-constraint, [`AtBudget`]). Where the
//! problem has more than one basin, the optimum can jump from one branch
//! to another between budgets (a fold), and a branch that appears between
//! two budgets is not reached by continuing the lower budget's optimum
//! upward. So every budget is solved from several spread starts (scouts
//! with a low iteration limit, resumed where they stopped feasible), then in
//! rounds, all in parallel and each job at most once: upward from the
//! lower budget's best design, downward from the higher budget's (moved
//! into the budget), and the least-power problem (minimise the power with
//! the objective at most a target, [`LeastPower`]) at each budget's
//! objective. The front is the lower envelope of every design found: at
//! each budget the best design whose power it allows, so it cannot rise
//! with the budget; each budget reports that design, or where one within
//! the solver's tolerance of it draws markedly less power (the budget not
//! active), the least-power one ([`Front::reported`]). A fold is where the
//! continuation of a budget's best does not reach the next budget's best;
//! it is then located by bisection on the budget, each side continued from
//! its own branch.
//!
//! Determinism: which jobs run depends only on the results of earlier
//! rounds, each job's result only on its start, and every choice breaks
//! ties by job order, so the front is the same with any thread count. The
//! caller runs each solve through a [`Runner`], which may keep it (the
//! study's store) or take a kept one; this module keeps nothing.

use super::name::Name;
use super::slp::{self, GiveUp, Linearised, Minimax, SlpResult, SlpSettings, Termination};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt;

/// A design problem as a front sees it: an objective (the largest of its
/// samples), constraints that do not depend on the budget, and a power.
pub trait Budgeted: Sync {
    /// The error of an evaluation.
    type Error: Send;
    /// Number of variables.
    fn dim(&self) -> usize;
    /// Lower and upper bounds of the variables.
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// Objective samples and every constraint but the budget, at `x`.
    #[allow(clippy::type_complexity)] // the SLP's own pair
    fn without_budget(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), Self::Error>;
    /// The power at `x` (W), with its gradient.
    fn power(&self, x: &[f64]) -> Linearised;
    /// A start at budget `budget_w` made from `x`: `x` itself if its power
    /// is within the budget, else a point that keeps what it can of `x`
    /// with its power inside.
    fn within_budget(&self, x: &[f64], budget_w: f64) -> Vec<f64>;
    /// Where the evaluations at the solves' ends are kept for the solves
    /// that start there ([`Ends`]; none by default: nowhere).
    fn ends(&self) -> Option<&Ends> {
        None
    }
    /// Where a solve's step LPs' outcomes are kept ([`slp::KeptSteps`];
    /// none by default: nowhere).
    fn kept_steps(&self) -> Option<&slp::KeptSteps> {
        None
    }
    /// Whether it keeps its own evaluations, so that an evaluation at a
    /// point seen before costs little (false by default): a front then
    /// keeps no ends for it ([`Ends`]), whose copies of every evaluation
    /// would cost more than they save.
    fn keeps_evaluations(&self) -> bool {
        false
    }
}

/// Samples and constraints, as [`Budgeted::without_budget`] gives them.
type Pair = (Vec<Linearised>, Vec<Linearised>);

/// A point's bits, its key among the [`Ends`].
fn point_key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// The evaluations ([`Budgeted::without_budget`]) at the points the solves
/// of a front ended at. Most of a front's solves start at another's end
/// (a continuation up, a least power, a resume, a polish, a fold's lower
/// branch; a continuation down where the design is within the budget
/// already), and a least-power solve reads its own end again: an
/// evaluation depends on its point alone (the same bits with any thread
/// count and in any order), so a kept one is the evaluation itself, and
/// only the work is saved, never a figure moved. With them, the front's
/// step LPs' outcomes ([`slp::KeptSteps`]), for its solves from one start
/// at different budgets.
#[derive(Default)]
pub struct Ends {
    ends: std::sync::Mutex<std::collections::HashMap<Vec<u64>, Pair>>,
    steps: slp::KeptSteps,
}

impl Ends {
    fn get(&self, key: &[u64]) -> Option<Pair> {
        self.ends.lock().ok()?.get(key).cloned()
    }

    fn keep(&self, key: Vec<u64>, pair: Pair) {
        if let Ok(mut m) = self.ends.lock() {
            m.insert(key, pair);
        }
    }
}

/// Where a [`Kept`] keeps the ends: its own (a front's problem, whose
/// solves keep theirs there), a front's (one solve's view of that
/// problem), or nowhere (a solve of a problem that keeps none).
enum Keeping<'a> {
    Own(Ends),
    Solve(&'a Ends),
    Off,
}

/// A problem whose solves' ends are kept ([`Ends`]), for one front's
/// solves; also one solve's view of it ([`Kept::solving`]).
pub struct Kept<'a, B: ?Sized> {
    /// The problem.
    pub problem: &'a B,
    keeping: Keeping<'a>,
    /// A solve's evaluations, for the one at its end.
    seen: std::sync::Mutex<Vec<(Vec<u64>, Pair)>>,
}

impl<'a, B: ?Sized> Kept<'a, B> {
    /// `problem` with no end kept yet.
    pub fn new(problem: &'a B) -> Self {
        Kept {
            problem,
            keeping: Keeping::Own(Ends::default()),
            seen: Default::default(),
        }
    }

    /// One solve's view of `problem`: evaluations at kept ends are taken
    /// from them, the others recorded, so that the solve's own end can be
    /// kept ([`Kept::keep_end`]).
    fn solving(problem: &'a B) -> Self
    where
        B: Budgeted,
    {
        Kept {
            problem,
            keeping: problem.ends().map_or(Keeping::Off, Keeping::Solve),
            seen: Default::default(),
        }
    }

    /// Keep the evaluation at `x`, the solve's end (a point it evaluated).
    fn keep_end(&self, x: &[f64])
    where
        B: Budgeted,
    {
        let Keeping::Solve(ends) = self.keeping else {
            return;
        };
        if self.problem.keeps_evaluations() {
            return;
        }
        let key = point_key(x);
        let seen = self.seen.lock().map(|mut s| std::mem::take(&mut *s));
        if let Some((k, pair)) = seen
            .ok()
            .and_then(|s| s.into_iter().rev().find(|(k, _)| *k == key))
        {
            ends.keep(k, pair);
        }
    }
}

impl<B: Budgeted + ?Sized> Budgeted for Kept<'_, B> {
    type Error = B::Error;
    fn dim(&self) -> usize {
        self.problem.dim()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.problem.bounds()
    }
    fn without_budget(&self, x: &[f64]) -> Result<Pair, Self::Error> {
        let Keeping::Solve(ends) = self.keeping else {
            return self.problem.without_budget(x);
        };
        if self.problem.keeps_evaluations() {
            return self.problem.without_budget(x);
        }
        let key = point_key(x);
        if let Some(pair) = ends.get(&key) {
            return Ok(pair);
        }
        let pair = self.problem.without_budget(x)?;
        if let Ok(mut seen) = self.seen.lock() {
            seen.push((key, pair.clone()));
        }
        Ok(pair)
    }
    fn power(&self, x: &[f64]) -> Linearised {
        self.problem.power(x)
    }
    fn within_budget(&self, x: &[f64], budget_w: f64) -> Vec<f64> {
        self.problem.within_budget(x, budget_w)
    }
    fn ends(&self) -> Option<&Ends> {
        match &self.keeping {
            Keeping::Own(ends) => Some(ends),
            _ => None,
        }
    }
    fn kept_steps(&self) -> Option<&slp::KeptSteps> {
        match &self.keeping {
            Keeping::Solve(ends) => Some(&ends.steps),
            _ => None,
        }
    }
    fn keeps_evaluations(&self) -> bool {
        self.problem.keeps_evaluations()
    }
}

/// The name of the power budget's constraint.
pub const BUDGET: &str = "total_power";

/// The epsilon-constraint problem: the objective, with the power within
/// `budget_w` as the last constraint.
pub struct AtBudget<'a, B: ?Sized> {
    /// The problem.
    pub problem: &'a B,
    /// The budget (W).
    pub budget_w: f64,
}

impl<B: Budgeted + ?Sized> Minimax for AtBudget<'_, B> {
    type Error = B::Error;
    fn dim(&self) -> usize {
        self.problem.dim()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.problem.bounds()
    }
    fn evaluate(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), B::Error> {
        let (samples, mut cons) = self.problem.without_budget(x)?;
        let p = self.problem.power(x);
        cons.push(Linearised {
            name: Name::text(BUDGET),
            value: p.value / self.budget_w - 1.0,
            grad: scaled(p.grad, self.budget_w),
        });
        Ok((samples, cons))
    }
    fn kept_steps(&self) -> Option<&slp::KeptSteps> {
        self.problem.kept_steps()
    }
}

/// The least-power problem: minimise the power (over `reference_w`, so
/// that the objective is near 1) with every objective sample at most
/// `target` and the other constraints as they are.
pub struct LeastPower<'a, B: ?Sized> {
    /// The problem.
    pub problem: &'a B,
    /// The largest objective allowed.
    pub target: f64,
    /// The power the objective is measured in (W).
    pub reference_w: f64,
}

impl<B: Budgeted + ?Sized> Minimax for LeastPower<'_, B> {
    type Error = B::Error;
    fn dim(&self) -> usize {
        self.problem.dim()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.problem.bounds()
    }
    fn evaluate(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), B::Error> {
        let (samples, mut cons) = self.problem.without_budget(x)?;
        cons.reserve(samples.len());
        for s in samples {
            cons.push(Linearised {
                name: Name {
                    target: true,
                    ..s.name
                },
                value: s.value / self.target - 1.0,
                grad: scaled(s.grad, self.target),
            });
        }
        let p = self.problem.power(x);
        let power = Linearised {
            name: Name::text("power"),
            value: p.value / self.reference_w,
            grad: scaled(p.grad, self.reference_w),
        };
        Ok((vec![power], cons))
    }
    fn kept_steps(&self) -> Option<&slp::KeptSteps> {
        self.problem.kept_steps()
    }
}

/// `grad`, each entry over `by`, in its own memory.
fn scaled(mut grad: Vec<f64>, by: f64) -> Vec<f64> {
    for g in &mut grad {
        *g /= by;
    }
    grad
}

/// The largest sample (the objective), `-inf` without samples.
fn objective_of(samples: &[Linearised]) -> f64 {
    samples
        .iter()
        .map(|s| s.value)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// One finished solve: the solver's result with the figures a front needs
/// of its point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Solve {
    /// The solver's result.
    pub result: SlpResult,
    /// The objective at the point (its largest sample).
    pub objective: f64,
    /// The power at the point (W).
    pub power_w: f64,
    /// Sum of the violations of the constraints other than the budget (and,
    /// for the least-power problem, the target).
    pub violation: f64,
}

impl Solve {
    /// Whether the point is a design at budget `budget_w`: every
    /// constraint holds within `tolerance` (normalised), the power too.
    pub fn feasible_at(&self, budget_w: f64, tolerance: f64) -> bool {
        self.violation <= tolerance
            && self.objective.is_finite()
            && self.power_w <= budget_w * (1.0 + tolerance)
    }
}

/// Solve the epsilon-constraint problem at `budget_w` from `x0`.
pub fn solve_at_budget<B: Budgeted + ?Sized>(
    problem: &B,
    budget_w: f64,
    x0: &[f64],
    settings: &SlpSettings,
) -> Result<Solve, B::Error> {
    let recording = Kept::solving(problem);
    let result = slp::solve(
        &AtBudget {
            problem: &recording,
            budget_w,
        },
        x0,
        settings,
    )?;
    recording.keep_end(&result.x);
    let p = problem.power(&result.x).value;
    let over = (p / budget_w - 1.0).max(0.0);
    Ok(Solve {
        objective: result.objective,
        power_w: p,
        violation: (result.violation - over).max(0.0),
        result,
    })
}

/// Solve the least-power problem for `target` from `x0`.
pub fn solve_least_power<B: Budgeted + ?Sized>(
    problem: &B,
    target: f64,
    x0: &[f64],
    settings: &SlpSettings,
) -> Result<Solve, B::Error> {
    let reference_w = problem.power(x0).value.max(f64::MIN_POSITIVE);
    let recording = Kept::solving(problem);
    let result = slp::solve(
        &LeastPower {
            problem: &recording,
            target,
            reference_w,
        },
        x0,
        settings,
    )?;
    recording.keep_end(&result.x);
    let (samples, cons) = recording.without_budget(&result.x)?;
    Ok(Solve {
        objective: objective_of(&samples),
        power_w: problem.power(&result.x).value,
        violation: cons.iter().map(|c| c.value.max(0.0)).sum(),
        result,
    })
}

/// Which pass a solve belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pass {
    /// From a spread start (the caller's seeds).
    Spread,
    /// From the next lower budget's best design.
    Up,
    /// From the next higher budget's best design, moved into the budget.
    Down,
    /// From a design of another front that beats this front's best.
    Guide,
    /// The least-power problem at a budget's objective.
    LeastPower,
    /// A bisection step of a fold, continuing the lower budget's branch.
    FoldLower,
    /// A bisection step of a fold, continuing the higher budget's branch.
    FoldUpper,
    /// A spread solve stopped at the spread's iteration limit, continued
    /// from where it stopped.
    Resume,
    /// A budget's best design after the rounds, solved again to the
    /// front's tighter tolerance.
    Polish,
}

impl Pass {
    fn label(self) -> &'static str {
        match self {
            Pass::Spread => "spread",
            Pass::Up => "up",
            Pass::Down => "down",
            Pass::Guide => "guide",
            Pass::LeastPower => "least-power",
            Pass::FoldLower => "fold-lower",
            Pass::FoldUpper => "fold-upper",
            Pass::Resume => "resume",
            Pass::Polish => "polish",
        }
    }
}

/// One job of a front, by what it solves: stable across runs, so that a
/// kept solve is found again under the same name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Job {
    /// The pass.
    pub pass: Pass,
    /// The budget solved at (index), or for a fold the budget below it.
    pub budget: usize,
    /// The start: seed number (spread), number of the solve started from
    /// (up, down, guide, least power), bisection step (folds).
    pub start: usize,
}

impl fmt::Display for Job {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.pass {
            Pass::FoldLower | Pass::FoldUpper => write!(
                f,
                "{}-budget{}-step{}",
                self.pass.label(),
                self.budget,
                self.start
            ),
            Pass::Spread => write!(f, "spread-budget{}-start{}", self.budget, self.start),
            _ => write!(
                f,
                "{}-budget{}-from{}",
                self.pass.label(),
                self.budget,
                self.start
            ),
        }
    }
}

/// Who runs each solve of a front: it may keep the result, or return one
/// kept from an earlier run under the same job; it must return what
/// `solve` would.
pub trait Runner<E>: Sync {
    /// Its error (an evaluation's error among them).
    type Error: Send + From<E>;
    /// Run (or recall) `job`.
    fn run(
        &self,
        job: &Job,
        solve: &(dyn Fn() -> Result<Solve, E> + Sync),
    ) -> Result<Solve, Self::Error>;

    /// Whether `job` is worth solving ahead of its turn: not where the
    /// runner would recall it, nor once asked to stop.
    fn worth_ahead(&self, _job: &Job) -> bool {
        true
    }
}

/// A runner that runs every solve and keeps nothing.
pub struct Direct;

impl<E: Send> Runner<E> for Direct {
    type Error = E;
    fn run(&self, _job: &Job, solve: &(dyn Fn() -> Result<Solve, E> + Sync)) -> Result<Solve, E> {
        solve()
    }
}

/// Settings of a front.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontSettings {
    /// The solver's settings for every solve.
    pub slp: SlpSettings,
    /// Rounds of continuation after the spread, at most (each adds only
    /// the jobs that earlier rounds made new).
    pub rounds: usize,
    /// Two objectives closer than this (relative) are the same optimum;
    /// a continuation this much worse than a budget's best marks a fold.
    pub distinct: f64,
    /// Bisection of a fold stops when its bracket is this narrow
    /// (relative): 1e-3, a fold to 0.1 % in budget.
    pub fold_tolerance: f64,
    /// Iteration limit of the spread's solves (at most the solver's; 40):
    /// a spread solve is a scout. One stopped there feasible is resumed
    /// with the rest of the solver's iterations (every branch it reaches
    /// is kept); one still infeasible is given up, since every budget is
    /// also continued from its neighbours' best designs.
    pub spread_iterations: usize,
    /// When a scout still infeasible is given up before the spread's limit
    /// (none: at the limit). lp_rotor's front with the rules has no design
    /// below 0.136 W: its scouts there stall at violations of 0.35-1.05
    /// within 5-15 iterations and ran on to the limit; a solve that
    /// reaches a design has its violation fall by orders of magnitude in
    /// a few iterations (benches/README.md, issue 17 session 13).
    pub scout_give_up: Option<GiveUp>,
    /// The solver's tolerance of the polish: after the rounds, every
    /// budget's best design is solved again from itself to this tolerance
    /// (none: no polish). The rounds' solves stop where their predicted
    /// decrease falls below their tolerance ([`FrontSettings::round_tolerance`]),
    /// short of their optima; the polish takes each budget's best the rest
    /// of the way.
    pub polish_tolerance: Option<f64>,
    /// The polish's step LPs' tolerance ([`SlpSettings::step_tolerance`];
    /// none: the solver's).
    pub polish_step_tolerance: Option<f64>,
    /// The solver's tolerance of the spread's and the rounds' solves while
    /// feasible (none: the solver's; while infeasible always the solver's,
    /// [`SlpSettings::infeasible_tolerance`]): the polish takes each
    /// budget's best the rest of the way, so they need not reach their
    /// optima as closely. The folds' bisection keeps the solver's.
    pub round_tolerance: Option<f64>,
    /// The solver's penalty ([`SlpSettings::penalty`]) in the folds'
    /// bisection (100). Near a fold the upper branch meets the edge of its
    /// feasible set, where the budget's multiplier grows: a penalty of 10
    /// left its solve infeasible one bisection step above the fold that
    /// 100 finds (lp_rotor's front without the rules, on both grids).
    pub fold_penalty: f64,
}

impl FrontSettings {
    /// Whether `r` is a spread solve stopped at the spread's limit (not an
    /// optimum: resumed where feasible).
    pub fn stopped_scout(&self, r: &Record) -> bool {
        r.job.pass == Pass::Spread
            && r.solve.result.termination == Termination::IterationLimit
            && self.spread_iterations < self.slp.max_iterations
    }

    /// Whether `r` solves the epsilon-constraint problem at its budget to
    /// the end: a local optimum there (or the solver's best try).
    pub fn local_solve(&self, r: &Record) -> bool {
        matches!(
            r.job.pass,
            Pass::Spread | Pass::Up | Pass::Down | Pass::Guide | Pass::Resume
        ) && !self.stopped_scout(r)
    }

    /// The defaults around the solver's settings; the step LPs on their
    /// attainable rows ([`slp::StepRows::Attainable`]: on lp_rotor's fronts
    /// 0.5 of the LPs' instructions, every feasible optimum within 3.1e-9
    /// but the rules front's 2.93 W twin, at equal power the same;
    /// benches/README.md, issue 17 session 18).
    pub fn new(slp: SlpSettings) -> Self {
        FrontSettings {
            slp: SlpSettings {
                step_rows: slp::StepRows::Attainable,
                ..slp
            },
            rounds: 64,
            distinct: 1e-3,
            fold_tolerance: 1e-3,
            // on lp_rotor's fronts (benches/README.md, issue 17 session 5)
            spread_iterations: slp.max_iterations.min(40),
            // above 0.1, less than 1 % down in 5 iterations (session 13)
            scout_give_up: Some(GiveUp {
                violation: 0.1,
                window: 5,
                decrease: 0.01,
            }),
            // lp_rotor's fronts (benches/README.md, issue 17 session 14):
            // rounds to 3e-5 and a polish to 1e-11 on LPs to 1e-10 take
            // 0.77 of the LPs, every optimum as good to 2.5e-11 at equal
            // power; rounds to 1e-4 lose 4e-5 where the polish starts in
            // another basin
            polish_tolerance: Some(slp.tolerance * 1e-5),
            polish_step_tolerance: Some(1e-10),
            round_tolerance: Some(slp.tolerance * 30.0),
            fold_penalty: 100.0,
        }
    }
}

/// One solve of a front, with its job.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// What was solved.
    pub job: Job,
    /// The solve.
    pub solve: Solve,
    /// For the least-power pass: the target (the objective's limit).
    pub target: Option<f64>,
}

/// A fold: between `bracket_w.0` and `bracket_w.1` the front's optimum
/// leaves the branch continued from below for another.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fold {
    /// The grid budget below the fold (index).
    pub lower: usize,
    /// The bracket (W): below `.0` the lower branch is the better, at
    /// `.1` the upper one; `.1 / .0 - 1` is at most the tolerance.
    pub bracket_w: (f64, f64),
    /// The lower branch's optimum at the bracket's lower end.
    pub from: Solve,
    /// The upper branch's optimum at the bracket's upper end.
    pub to: Solve,
    /// Every bisection step: its budget (W), then each branch's solve there.
    pub steps: Vec<(f64, Solve, Solve)>,
}

/// A computed front.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Front {
    /// Budgets (W), ascending.
    pub budgets_w: Vec<f64>,
    /// Every solve of the spread and the rounds, in job order.
    pub records: Vec<Record>,
    /// Per budget, the record of the best design it allows (the lower
    /// envelope), if any design is feasible there.
    pub best: Vec<Option<usize>>,
    /// Per budget, the record reported: `best`, or where a design within
    /// the solver's tolerance of its objective draws markedly less power,
    /// the least-power one ([`reported`]); monotone in objective and power.
    pub reported: Vec<Option<usize>>,
    /// Folds, by budget.
    pub folds: Vec<Fold>,
}

impl Front {
    /// The records feasible at budget `k`, best first (ties by job order).
    pub fn feasible_at(&self, k: usize, tolerance: f64) -> Vec<usize> {
        let b = self.budgets_w[k];
        let mut v: Vec<usize> = (0..self.records.len())
            .filter(|&i| self.records[i].solve.feasible_at(b, tolerance))
            .collect();
        v.sort_by(|&i, &j| {
            let (a, c) = (&self.records[i].solve, &self.records[j].solve);
            a.objective.total_cmp(&c.objective).then(i.cmp(&j))
        });
        v
    }

    /// The best objective at budget `k`, if any design is feasible there.
    pub fn objective_at(&self, k: usize) -> Option<f64> {
        self.best[k].map(|i| self.records[i].solve.objective)
    }

    /// The distinct local optima solved at budget `k` (passes that solve
    /// the epsilon-constraint problem there), best first: two optima
    /// within `distinct` of each other are one.
    pub fn branches_at(&self, k: usize, s: &FrontSettings) -> Vec<usize> {
        let b = self.budgets_w[k];
        let mut out: Vec<usize> = Vec::new();
        for i in self.feasible_at(k, s.slp.feasibility) {
            let r = &self.records[i];
            let at_k = r.job.budget == k && s.local_solve(r);
            let new = out.iter().all(|&j| {
                let o = self.records[j].solve.objective;
                (r.solve.objective - o).abs() > s.distinct * o.abs()
            });
            if at_k && new && r.solve.power_w <= b * (1.0 + s.slp.feasibility) {
                out.push(i);
            }
        }
        out
    }
}

/// The state of a front between rounds.
struct Rounds<'a, B: ?Sized> {
    problem: &'a B,
    budgets_w: &'a [f64],
    settings: &'a FrontSettings,
    records: Vec<Record>,
    best: Vec<Option<usize>>,
    /// Per budget, the design its continuations and least power start
    /// from: the best, unless the best beats it by less than `distinct`
    /// (so that improvements at the solver's noise start no new jobs).
    anchor: Vec<Option<usize>>,
    done: std::collections::HashSet<Job>,
}

impl<B: Budgeted + ?Sized> Rounds<'_, B> {
    /// Add finished jobs, recompute the envelope and move the anchors.
    fn add(&mut self, records: Vec<Record>) {
        self.records.extend(records);
        let s = self.settings;
        self.best = (0..self.budgets_w.len())
            .map(|k| envelope(&self.records, self.budgets_w[k], s))
            .collect();
        for k in 0..self.budgets_w.len() {
            let objective = |i: usize| self.records[i].solve.objective;
            let moved = match (self.anchor[k], self.best[k]) {
                (None, b) => b,
                (Some(a), Some(b))
                    if objective(b) < objective(a) - s.distinct * objective(a).abs() =>
                {
                    Some(b)
                }
                (a, _) => a,
            };
            self.anchor[k] = moved;
        }
    }

    /// The next round's jobs: each budget continued from its neighbours'
    /// best designs and each best's least power, unless done already;
    /// with `guides`, a budget whose guide beats its best.
    fn jobs(&self, guides: &[Option<(f64, Vec<f64>)>]) -> Vec<(Job, Vec<f64>, Option<f64>)> {
        let n = self.budgets_w.len();
        let mut out = Vec::new();
        let mut push = |job: Job, x: Vec<f64>, target: Option<f64>| {
            if !self.done.contains(&job) && !out.iter().any(|(j, _, _)| *j == job) {
                out.push((job, x, target));
            }
        };
        for k in 0..n {
            let b = self.budgets_w[k];
            if let Some(i) = (k > 0).then(|| self.anchor[k - 1]).flatten() {
                let job = Job {
                    pass: Pass::Up,
                    budget: k,
                    start: i,
                };
                push(job, self.records[i].solve.result.x.clone(), None);
            }
            if let Some(i) = self.anchor.get(k + 1).copied().flatten() {
                let job = Job {
                    pass: Pass::Down,
                    budget: k,
                    start: i,
                };
                let x = self
                    .problem
                    .within_budget(&self.records[i].solve.result.x, b);
                push(job, x, None);
            }
            if let Some(i) =
                self.anchor[k].filter(|&i| self.records[i].job.pass != Pass::LeastPower)
            {
                let job = Job {
                    pass: Pass::LeastPower,
                    budget: k,
                    start: i,
                };
                let r = &self.records[i].solve;
                push(job, r.result.x.clone(), Some(r.objective));
            }
            for i in self.truncated(k) {
                let job = Job {
                    pass: Pass::Resume,
                    budget: k,
                    start: i,
                };
                push(job, self.records[i].solve.result.x.clone(), None);
            }
            if let Some((j, x)) = guides.get(k).and_then(Option::as_ref) {
                let beaten = self.anchor[k].is_none_or(|i| {
                    let o = self.records[i].solve.objective;
                    *j < o * (1.0 - self.settings.distinct)
                });
                if beaten {
                    let job = Job {
                        pass: Pass::Guide,
                        budget: k,
                        start: 0,
                    };
                    push(job, self.problem.within_budget(x, b), None);
                }
            }
        }
        out
    }
}

impl<B: ?Sized> Rounds<'_, B> {
    /// The polish's jobs: every budget's best design, solved again at the
    /// budget from itself.
    fn polish_jobs(&self) -> Vec<(Job, Vec<f64>, Option<f64>)> {
        (0..self.budgets_w.len())
            .filter_map(|k| {
                let i = self.best[k]?;
                let job = Job {
                    pass: Pass::Polish,
                    budget: k,
                    start: i,
                };
                Some((job, self.records[i].solve.result.x.clone(), None))
            })
            .collect()
    }

    /// The spread solves at budget `k` stopped feasible at the spread's
    /// limit.
    fn truncated(&self, k: usize) -> Vec<usize> {
        let s = self.settings;
        (0..self.records.len())
            .filter(|&i| {
                let r = &self.records[i];
                r.job.budget == k
                    && s.stopped_scout(r)
                    && r.solve.feasible_at(self.budgets_w[k], s.slp.feasibility)
            })
            .collect()
    }
}

/// The best design budget `budget_w` allows among `records`: the least
/// objective, ties to the earlier job. A budget allows every design a
/// smaller one does, so the envelope cannot rise with the budget (a
/// tie-break towards less power among near-equal objectives could: the
/// report's choice, [`reported`], guards against it and is not fed back).
fn envelope(records: &[Record], budget_w: f64, s: &FrontSettings) -> Option<usize> {
    (0..records.len())
        .filter(|&i| records[i].solve.feasible_at(budget_w, s.slp.feasibility))
        .min_by(|&i, &j| {
            let (a, c) = (&records[i].solve, &records[j].solve);
            a.objective.total_cmp(&c.objective).then(i.cmp(&j))
        })
}

/// The design reported at each budget, in ascending order: the envelope's
/// best, unless a design the budget allows within the solver's tolerance
/// of its objective (relative) draws less power by more than `distinct`
/// (relative): then the least-power such design, ties to the lower
/// objective, then the earlier job; and the previous budget's pick while
/// it stays within that tolerance. Where the budget is not active the
/// objective is flat in the power to about the tolerance, and the least
/// objective alone reports whichever power the polish's path ended at
/// (lp_rotor's front with the rules: 5.1 W at the 10-W budget for a peak
/// 1e-7 better than 3.4 W's). Where the budget is active, a design a few
/// parts in a million cheaper is the same point to the tolerance, and the
/// polished best is kept. Made after the rounds, for the report: the
/// envelope, the anchors and every job are as before.
///
/// Monotone in both (budgets ascending, so a design allowed at `k - 1` is
/// allowed at `k`): a pick that is not kept lies above the limit
/// `J*(k) (1 + tol)`, which the next pick does not; the cheapest is taken
/// from the designs drawing at least the previous pick's power; and the
/// best is not below it either, since a best allowed at `k - 1` would make
/// `J*(k) = J*(k - 1)`, the same limit, and the previous pick kept.
///
/// The budgets are walked in ascending order whatever order they are
/// given in (ties in the given order), so the argument holds by
/// construction; `samd-opt`'s budgets are ascending already
/// ([`super::pareto::budgets`] of a range the input checks), and for them
/// the walk is the given order.
fn reported(records: &[Record], budgets_w: &[f64], s: &FrontSettings) -> Vec<Option<usize>> {
    let mut order: Vec<usize> = (0..budgets_w.len()).collect();
    order.sort_by(|&i, &j| budgets_w[i].total_cmp(&budgets_w[j]));
    let mut out: Vec<Option<usize>> = vec![None; budgets_w.len()];
    let mut last: Option<usize> = None;
    for k in order {
        let b = budgets_w[k];
        let Some(best) = envelope(records, b, s) else {
            continue;
        };
        let limit = records[best].solve.objective;
        let limit = limit + s.slp.tolerance * limit.abs();
        let pick = match last.filter(|&i| records[i].solve.objective <= limit) {
            Some(i) => i,
            None => {
                let floor = last.map_or(f64::NEG_INFINITY, |i| records[i].solve.power_w);
                let cheapest = (0..records.len())
                    .filter(|&i| {
                        let r = &records[i].solve;
                        r.feasible_at(b, s.slp.feasibility)
                            && r.objective <= limit
                            && r.power_w >= floor
                    })
                    .min_by(|&i, &j| {
                        let (a, c) = (&records[i].solve, &records[j].solve);
                        a.power_w
                            .total_cmp(&c.power_w)
                            .then(a.objective.total_cmp(&c.objective))
                            .then(i.cmp(&j))
                    });
                let saves = |i: usize| {
                    records[i].solve.power_w < records[best].solve.power_w * (1.0 - s.distinct)
                };
                cheapest.filter(|&i| saves(i)).unwrap_or(best)
            }
        };
        out[k] = Some(pick);
        last = Some(pick);
    }
    out
}

/// Run `jobs` in parallel through `runner`, in order.
fn run_jobs<B: Budgeted + ?Sized, R: Runner<B::Error>>(
    problem: &B,
    budgets_w: &[f64],
    jobs: &[(Job, Vec<f64>, Option<f64>)],
    runner: &R,
    fs: &FrontSettings,
) -> Result<Vec<Record>, R::Error> {
    let limit = |max_iterations| SlpSettings {
        max_iterations,
        tolerance: fs.round_tolerance.unwrap_or(fs.slp.tolerance),
        // a loose solve stops short of its optimum, not of feasibility
        infeasible_tolerance: fs
            .slp
            .infeasible_tolerance
            .or(fs.round_tolerance.map(|_| fs.slp.tolerance)),
        ..fs.slp
    };
    let spread = SlpSettings {
        // a scout still infeasible at its limit is given up: restoring
        // its feasibility first made none of lp_rotor's scouts feasible
        restoration_iterations: 0,
        give_up: fs.scout_give_up,
        ..limit(fs.spread_iterations.min(fs.slp.max_iterations))
    };
    // a resumed solve has what its spread solve left of the solver's limit
    let resume = limit(fs.slp.max_iterations - spread.max_iterations);
    let polish = SlpSettings {
        tolerance: fs.polish_tolerance.unwrap_or(fs.slp.tolerance),
        step_tolerance: fs.polish_step_tolerance.or(fs.slp.step_tolerance),
        ..fs.slp
    };
    let rounds = limit(fs.slp.max_iterations);
    jobs.par_iter()
        .map(|(job, x0, target)| {
            let s = match job.pass {
                Pass::Spread => &spread,
                Pass::Resume => &resume,
                Pass::Polish => &polish,
                _ => &rounds,
            };
            let solve = runner.run(job, &|| match target {
                Some(t) => solve_least_power(problem, *t, x0, s),
                None => solve_at_budget(problem, budgets_w[job.budget], x0, s),
            })?;
            Ok(Record {
                job: *job,
                solve,
                target: *target,
            })
        })
        .collect()
}

/// The front of `problem` over `budgets_w` (ascending): every budget from
/// each of `seeds` moved into it ([`spread`]), then its rounds
/// ([`rounds_after_spread`]) and its folds ([`locate_folds`]).
pub fn front<B: Budgeted + ?Sized, R: Runner<B::Error>>(
    problem: &B,
    budgets_w: &[f64],
    seeds: &[Vec<f64>],
    guides: &[Option<(f64, Vec<f64>)>],
    runner: &R,
    settings: &FrontSettings,
) -> Result<Front, R::Error> {
    let spread = spread(problem, budgets_w, seeds, runner, settings)?;
    let rounds = rounds_after_spread(problem, budgets_w, spread, guides, runner, settings)?;
    let folds = locate_folds(problem, &rounds, runner, settings)?;
    Ok(Front {
        folds,
        ..rounds.front
    })
}

/// The spread of a front: every budget from each of `seeds` moved into
/// it, in parallel. It does not depend on any other front, so a caller may
/// run it beside one.
pub fn spread<B: Budgeted + ?Sized, R: Runner<B::Error>>(
    problem: &B,
    budgets_w: &[f64],
    seeds: &[Vec<f64>],
    runner: &R,
    settings: &FrontSettings,
) -> Result<Vec<Record>, R::Error> {
    let mut jobs: Vec<(Job, Vec<f64>, Option<f64>)> = Vec::new();
    for (k, &b) in budgets_w.iter().enumerate() {
        for (i, x) in seeds.iter().enumerate() {
            let job = Job {
                pass: Pass::Spread,
                budget: k,
                start: i,
            };
            jobs.push((job, problem.within_budget(x, b), None));
        }
    }
    run_jobs(problem, budgets_w, &jobs, runner, settings)
}

/// A front before its folds are located: every record, each budget's
/// best, and the designs the rounds continued from (where a fold is
/// looked for).
pub struct Rounded {
    /// The front, its folds not yet located (empty).
    pub front: Front,
    anchors: Vec<Option<usize>>,
}

/// The front from its `spread` ([`spread`]'s records) but its folds:
/// rounds of continuation, resumption and least power, then the polish.
/// `guides[k]`, if given, is a design known at budget `k` with its
/// objective (another front's): a budget it beats is solved from it too.
/// Its records and bests are the front's: the folds do not change them.
pub fn rounds_after_spread<B: Budgeted + ?Sized, R: Runner<B::Error>>(
    problem: &B,
    budgets_w: &[f64],
    spread: Vec<Record>,
    guides: &[Option<(f64, Vec<f64>)>],
    runner: &R,
    settings: &FrontSettings,
) -> Result<Rounded, R::Error> {
    let mut st = Rounds {
        problem,
        budgets_w,
        settings,
        records: Vec::new(),
        best: vec![None; budgets_w.len()],
        anchor: vec![None; budgets_w.len()],
        done: Default::default(),
    };
    st.done.extend(spread.iter().map(|r| r.job));
    st.add(spread);
    let mut jobs = st.jobs(guides);
    for _ in 0..settings.rounds {
        if jobs.is_empty() {
            break;
        }
        let records = run_jobs(problem, budgets_w, &jobs, runner, settings)?;
        st.done.extend(jobs.iter().map(|j| j.0));
        st.add(records);
        jobs = st.jobs(guides);
    }
    if settings.polish_tolerance.is_some() {
        let jobs = st.polish_jobs();
        let records = run_jobs(problem, budgets_w, &jobs, runner, settings)?;
        st.add(records);
    }
    Ok(Rounded {
        front: Front {
            budgets_w: budgets_w.to_vec(),
            reported: reported(&st.records, budgets_w, settings),
            records: st.records,
            best: st.best,
            folds: Vec::new(),
        },
        anchors: st.anchor,
    })
}

/// The folds of the front of `rounds` ([`Front::folds`]).
pub fn locate_folds<B: Budgeted + ?Sized, R: Runner<B::Error>>(
    problem: &B,
    rounds: &Rounded,
    runner: &R,
    settings: &FrontSettings,
) -> Result<Vec<Fold>, R::Error> {
    folds(problem, &rounds.front, &rounds.anchors, runner, settings)
}

/// Whether the record of `job`, or the design of record `start` itself
/// if it was solved at `k` already, reaches `target`'s objective at budget `k`.
fn reaches(
    front: &Front,
    pass: Pass,
    k: usize,
    start: usize,
    target: usize,
    s: &FrontSettings,
) -> bool {
    let goal = front.records[target].solve.objective;
    let ok = |r: &Record| {
        r.solve.feasible_at(front.budgets_w[k], s.slp.feasibility)
            && r.solve.objective <= goal + s.distinct * goal.abs()
    };
    let job = Job {
        pass,
        budget: k,
        start,
    };
    let own = &front.records[start];
    (own.job.budget == k && ok(own)) || front.records.iter().any(|r| r.job == job && ok(r))
}

/// The grid budgets below a possible fold: `k` where the best designs of
/// `k` and `k + 1` differ and the continuation of one of them does not
/// reach the other's optimum (upward from `k`, or downward from `k + 1`).
fn fold_candidates(front: &Front, anchors: &[Option<usize>], s: &FrontSettings) -> Vec<usize> {
    (0..front.budgets_w.len().saturating_sub(1))
        .filter(|&k| {
            let (Some(lo), Some(hi)) = (anchors[k], anchors[k + 1]) else {
                return false;
            };
            lo != hi
                && !(reaches(front, Pass::Up, k + 1, lo, hi, s)
                    && reaches(front, Pass::Down, k, hi, lo, s))
        })
        .collect()
}

/// Locate each fold by bisection on the budget (folds in parallel; at each
/// step both branches are solved, in parallel): the upper branch, moved
/// into the step's budget, must beat the lower one by `distinct` for the
/// fold to lie below the step.
fn folds<B: Budgeted + ?Sized, R: Runner<B::Error>>(
    problem: &B,
    front: &Front,
    anchors: &[Option<usize>],
    runner: &R,
    s: &FrontSettings,
) -> Result<Vec<Fold>, R::Error> {
    let slp = SlpSettings {
        penalty: s.fold_penalty,
        ..s.slp
    };
    let found: Vec<Option<Fold>> = fold_candidates(front, anchors, s)
        .par_iter()
        .map(|&k| {
            let lo = anchors[k].expect("a fold has designs on both sides");
            let hi = anchors[k + 1].expect("a fold has designs on both sides");
            let mut fold = Fold {
                lower: k,
                bracket_w: (front.budgets_w[k], front.budgets_w[k + 1]),
                from: front.records[lo].solve.clone(),
                to: front.records[hi].solve.clone(),
                steps: Vec::new(),
            };
            let tol = s.slp.feasibility;
            // the upper branch's solve at the next step's budget should the
            // lower branch win this one, solved ahead ([`Ahead`])
            let mut ahead: Option<Ahead<B::Error>> = None;
            while fold.bracket_w.1 / fold.bracket_w.0 - 1.0 > s.fold_tolerance {
                let m = (fold.bracket_w.0 * fold.bracket_w.1).sqrt();
                let step = fold.steps.len();
                let job = |pass| Job {
                    pass,
                    budget: k,
                    start: step,
                };
                let x_up = problem.within_budget(&fold.to.result.x, m);
                let upper_here = || solve_at_budget(problem, m, &x_up, &slp);
                let lower = || {
                    runner.run(&job(Pass::FoldLower), &|| {
                        solve_at_budget(problem, m, &fold.from.result.x, &slp)
                    })
                };
                let (lower, upper) = match ahead.take().filter(|a| a.budget_w == m) {
                    Some(a) => {
                        let upper = runner.run(&job(Pass::FoldUpper), &a.or(&upper_here));
                        (lower(), upper)
                    }
                    None => {
                        let (upper, (lower, next)) = rayon::join_context(
                            |_| runner.run(&job(Pass::FoldUpper), &upper_here),
                            |c| {
                                let lower = lower();
                                // only on a thread of its own (never with
                                // one thread): the upper solve takes 25-30
                                // SLP iterations, the lower 3
                                let next_upper = Job {
                                    start: step + 1,
                                    ..job(Pass::FoldUpper)
                                };
                                let wanted = c.migrated()
                                    && lower.is_ok()
                                    && runner.worth_ahead(&next_upper);
                                let next =
                                    wanted.then(|| Ahead::of(problem, &fold, &slp, s)).flatten();
                                (lower, next)
                            },
                        );
                        ahead = next;
                        (lower, upper)
                    }
                };
                let (lower, upper) = (lower?, upper?);
                let lower_j = if lower.feasible_at(m, tol) {
                    lower.objective.min(fold.from.objective)
                } else {
                    fold.from.objective
                };
                let upper_wins =
                    upper.feasible_at(m, tol) && upper.objective < lower_j * (1.0 - s.distinct);
                if upper_wins {
                    fold.bracket_w.1 = m;
                    fold.to = upper.clone();
                    // started from the former upper design: not this step's
                    ahead = None;
                } else {
                    fold.bracket_w.0 = m;
                    if lower.feasible_at(m, tol) && lower.objective <= fold.from.objective {
                        fold.from = lower.clone();
                    }
                }
                fold.steps.push((m, lower, upper));
            }
            // the upper branch never beat the lower one: one branch, no fold
            let won = fold.steps.iter().any(|(m, l, u)| {
                let lj = if l.feasible_at(*m, tol) {
                    l.objective
                } else {
                    f64::INFINITY
                };
                u.feasible_at(*m, tol)
                    && u.objective < lj.min(fold.from.objective) * (1.0 - s.distinct)
            }) || fold.bracket_w.1 < front.budgets_w[k + 1];
            Ok(won.then_some(fold))
        })
        .collect::<Result<_, R::Error>>()?;
    Ok(found.into_iter().flatten().collect())
}

/// The upper branch's solve of a fold's next bisection step, should the
/// lower branch win the step in hand, solved beside it. The bisection waits
/// on the upper solves (25-30 SLP iterations, the lower 3 on lp_rotor); if
/// the lower branch wins, the bracket becomes `(m, b)` and the upper branch
/// is unchanged, so the next step's upper solve, at `sqrt(m b)` from the
/// same design, is known before the step ends. It is the solve the step
/// would run (the same budget's bits and start), so every step and figure
/// is as without it; where the upper branch wins it is dropped.
struct Ahead<E> {
    budget_w: f64,
    solve: std::sync::Mutex<Option<Result<Solve, E>>>,
}

impl<E: Send> Ahead<E> {
    /// The upper solve at the step after the one at the midpoint of
    /// `fold`'s bracket, should the lower branch win there; none if the
    /// bisection would stop there.
    fn of<B: Budgeted<Error = E> + ?Sized>(
        problem: &B,
        fold: &Fold,
        slp: &SlpSettings,
        s: &FrontSettings,
    ) -> Option<Self> {
        let (a, b) = fold.bracket_w;
        let m = (a * b).sqrt();
        if b / m - 1.0 <= s.fold_tolerance {
            return None;
        }
        let next = (m * b).sqrt();
        let x = problem.within_budget(&fold.to.result.x, next);
        Some(Ahead {
            budget_w: next,
            solve: std::sync::Mutex::new(Some(solve_at_budget(problem, next, &x, slp))),
        })
    }

    /// The solve, for a runner: taken once, then `again` if asked twice.
    fn or<'a>(
        &'a self,
        again: &'a (dyn Fn() -> Result<Solve, E> + Sync),
    ) -> impl Fn() -> Result<Solve, E> + Sync + 'a {
        move || {
            let kept = self.solve.lock().map(|mut s| s.take()).unwrap_or(None);
            kept.unwrap_or_else(again)
        }
    }
}

/// Continuation alone, one way: each budget of `budgets_w` solved from the
/// previous one's optimum (ascending with `upward`, descending without),
/// the first from `x0`. `None` where the solve found no feasible design
/// (the next budget is then started from the last feasible optimum).
pub fn continuation<B: Budgeted + ?Sized>(
    problem: &B,
    budgets_w: &[f64],
    x0: &[f64],
    upward: bool,
    s: &SlpSettings,
) -> Result<Vec<Option<Solve>>, B::Error> {
    let n = budgets_w.len();
    let mut out: Vec<Option<Solve>> = vec![None; n];
    let mut x = x0.to_vec();
    let order: Vec<usize> = if upward {
        (0..n).collect()
    } else {
        (0..n).rev().collect()
    };
    for k in order {
        let b = budgets_w[k];
        let r = solve_at_budget(problem, b, &problem.within_budget(&x, b), s)?;
        if r.feasible_at(b, s.feasibility) && r.result.termination != Termination::Infeasible {
            x = r.result.x.clone();
            out[k] = Some(r);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(k: usize, power_w: f64, objective: f64) -> Record {
        Record {
            job: Job {
                pass: Pass::Up,
                budget: 0,
                start: k,
            },
            solve: Solve {
                result: SlpResult {
                    x: vec![power_w],
                    objective,
                    violation: 0.0,
                    iterations: 1,
                    evaluations: 1,
                    termination: Termination::Converged,
                    active: Vec::new(),
                },
                objective,
                power_w,
                violation: 0.0,
            },
            target: None,
        }
    }

    /// min (x - 1)^2 + (y + 0.5)^2 + 1 s.t. x + y <= 2, the power
    /// e^x + e^y; it counts its evaluations.
    struct Bowl(std::sync::atomic::AtomicUsize);

    impl Budgeted for Bowl {
        type Error = ();
        fn dim(&self) -> usize {
            2
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-3.0; 2], vec![3.0; 2])
        }
        fn without_budget(&self, x: &[f64]) -> Result<Pair, ()> {
            self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let lin = |name: &str, value, grad| Linearised {
                name: name.into(),
                value,
                grad,
            };
            let f = (x[0] - 1.0).powi(2) + (x[1] + 0.5).powi(2) + 1.0;
            let grad = vec![2.0 * (x[0] - 1.0), 2.0 * (x[1] + 0.5)];
            Ok((
                vec![lin("f", f, grad)],
                vec![lin("sum", x[0] + x[1] - 2.0, vec![1.0, 1.0])],
            ))
        }
        fn power(&self, x: &[f64]) -> Linearised {
            Linearised {
                name: BUDGET.into(),
                value: x[0].exp() + x[1].exp(),
                grad: vec![x[0].exp(), x[1].exp()],
            }
        }
        fn within_budget(&self, x: &[f64], _budget_w: f64) -> Vec<f64> {
            x.to_vec()
        }
    }

    // Truth: an evaluation depends on its point alone, so one kept at a
    // solve's end is the one the next solve would make there: the
    // continuation from a budget's optimum to another budget and the
    // least power from there are the solves without the kept ends to the
    // bit, and each skips the evaluation at its start (the least power
    // also the one at its own end, which it read last).
    #[test]
    fn solves_from_kept_ends_are_the_same_solves_without_their_first_evaluation() {
        let counted = |p: &Bowl| p.0.load(std::sync::atomic::Ordering::Relaxed);
        let s = SlpSettings::default();
        let x0 = [-2.0, 2.5];
        type SolveFrom<'a> = &'a dyn Fn(&[f64], Option<f64>, f64) -> Solve;
        let chain = |p: SolveFrom<'_>| {
            let a = p(&x0, None, 1.0);
            let b = p(&a.result.x, None, 2.0);
            let c = p(&b.result.x, Some(b.objective * 1.01), 2.0);
            (a, b, c)
        };
        let plain = Bowl(Default::default());
        let run = |x: &[f64], target: Option<f64>, budget: f64| match target {
            Some(t) => solve_least_power(&plain, t, x, &s).unwrap(),
            None => solve_at_budget(&plain, budget, x, &s).unwrap(),
        };
        let without = chain(&run);
        let bowl = Bowl(Default::default());
        let kept = Kept::new(&bowl);
        let run = |x: &[f64], target: Option<f64>, budget: f64| match target {
            Some(t) => solve_least_power(&kept, t, x, &s).unwrap(),
            None => solve_at_budget(&kept, budget, x, &s).unwrap(),
        };
        let with = chain(&run);
        assert_eq!(without, with);
        assert!(with.1.result.iterations > 0 && with.2.result.iterations > 0);
        assert_eq!(counted(&bowl) + 3, counted(&plain));
    }

    // Truth: the definition, walked by hand. Four designs: 1 W at 10, 2 W
    // at 5, 3 W at 4 and 5 W at 4 (1 - 1e-7), a plateau from 3 W flat to
    // a tenth of the solver's tolerance. Ascending budgets 1, 2, 4, 6 W
    // report 1, 2, 3 and 3 W (at 6 W the 3-W design is within the
    // tolerance of the best and the previous pick). Given in any other
    // order the budgets report the same designs, each one the budget
    // allows; walked in the given order, descending, the 3-W pick of 6 and
    // 4 W would be kept at 2 W, where it draws more than the budget.
    #[test]
    fn each_budget_reports_its_ascending_walk_s_design_in_any_order() {
        let records = vec![
            record(0, 1.0, 10.0),
            record(1, 2.0, 5.0),
            record(2, 3.0, 4.0),
            record(3, 5.0, 4.0 * (1.0 - 1e-7)),
        ];
        let s = FrontSettings::new(SlpSettings::default());
        let ascending = [1.0, 2.0, 4.0, 6.0];
        let picks = reported(&records, &ascending, &s);
        assert_eq!(picks, vec![Some(0), Some(1), Some(2), Some(2)]);
        for order in [[3, 2, 1, 0], [2, 0, 3, 1], [1, 3, 0, 2]] {
            let budgets: Vec<f64> = order.iter().map(|&k| ascending[k]).collect();
            let got = reported(&records, &budgets, &s);
            for (i, &k) in order.iter().enumerate() {
                assert_eq!(got[i], picks[k], "budget {} W in {order:?}", budgets[i]);
                let r = &records[got[i].unwrap()].solve;
                assert!(r.feasible_at(budgets[i], s.slp.feasibility));
            }
        }
        // a budget without a design reports none, and the walk goes on
        let got = reported(&records, &[6.0, 0.5, 2.0], &s);
        assert_eq!(got, vec![Some(2), None, Some(1)]);
    }
}
