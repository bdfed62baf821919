//! The Pareto front's passes on a problem built here, whose two basins
//! and their optima are known independently of the solver.

use samd_opt::optimise::front::{self, Budgeted, Direct, FrontSettings, Pass};
use samd_opt::optimise::slp::{Linearised, SlpSettings};
use std::convert::Infallible;

/// Two basins in u (wells at u = -1 and u = +1, a barrier of height K
/// between them), power v. Branch A (u near -1) costs little power and
/// gains little from it: J = 1 - 0.1 v; branch B (u near +1) starts worse
/// and gains much: J = 2 - 1.5 v. They cross near v = 1 / 1.4.
struct TwoBasins;

const K: f64 = 1.0;

/// Relative accuracy of a solved optimum: ten times the SLP's stopping
/// tolerance (1e-6 of the merit), for the steps it stops short by.
const ACCURACY: f64 = 1e-5;

fn j(u: f64, v: f64) -> f64 {
    K * (u * u - 1.0).powi(2)
        + 0.5 * (1.0 - u) * (1.0 - 0.1 * v)
        + 0.5 * (1.0 + u) * (2.0 - 1.5 * v)
}

fn grad_j(u: f64, v: f64) -> [f64; 2] {
    [
        4.0 * K * u * (u * u - 1.0) - 0.5 * (1.0 - 0.1 * v) + 0.5 * (2.0 - 1.5 * v),
        -0.05 * (1.0 - u) - 0.75 * (1.0 + u),
    ]
}

impl Budgeted for TwoBasins {
    type Error = Infallible;
    fn dim(&self) -> usize {
        2
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-1.6, 0.0], vec![1.6, 1.0])
    }
    fn without_budget(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), Infallible> {
        let sample = Linearised {
            name: "J".into(),
            value: j(x[0], x[1]),
            grad: grad_j(x[0], x[1]).to_vec(),
        };
        Ok((vec![sample], Vec::new()))
    }
    fn power(&self, x: &[f64]) -> Linearised {
        Linearised {
            name: "power".into(),
            value: x[1],
            grad: vec![0.0, 1.0],
        }
    }
    fn within_budget(&self, x: &[f64], budget_w: f64) -> Vec<f64> {
        vec![x[0], x[1].min(budget_w)]
    }
}

/// The least of `f` on [a, b] by golden section (f unimodal there).
fn golden(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..200 {
        let (c, d) = (b - r * (b - a), a + r * (b - a));
        if f(c) < f(d) {
            b = d;
        } else {
            a = c;
        }
    }
    f(0.5 * (a + b))
}

/// Each branch's optimum at budget b: J falls with v on both wells, so
/// v = b, and u is the well's minimum (independent 1-D searches).
fn branch_a(b: f64) -> f64 {
    golden(|u| j(u, b), -1.6, -0.4)
}
fn branch_b(b: f64) -> f64 {
    golden(|u| j(u, b), 0.4, 1.6)
}

/// The budget where the branches cross, by bisection on the closed forms.
fn crossing() -> f64 {
    let (mut lo, mut hi) = (0.2, 1.0);
    for _ in 0..100 {
        let m = 0.5 * (lo + hi);
        if branch_b(m) < branch_a(m) {
            hi = m;
        } else {
            lo = m;
        }
    }
    0.5 * (lo + hi)
}

fn settings() -> FrontSettings {
    FrontSettings::new(SlpSettings {
        max_iterations: 200,
        ..Default::default()
    })
}

fn grid() -> Vec<f64> {
    (0..9).map(|k| 0.2 + 0.1 * k as f64).collect()
}

/// The front of the closed-form problem from a start in each well.
fn two_basin_front(b: &[f64], s: &FrontSettings) -> front::Front {
    front::front(
        &TwoBasins,
        b,
        &[vec![-1.2, 0.1], vec![1.2, 0.1]],
        &[],
        &Direct,
        s,
    )
    .unwrap()
}

#[test]
fn upward_continuation_misses_a_branch_the_front_finds() {
    // Truth: the closed-form problem's two wells, minimised in the test by
    // golden section; each well is a local optimum at every budget (the
    // barrier's curvature 8K outweighs the tilt), so continuing A upward
    // stays on A past the crossing, where B is better. Both branches are
    // checked at the solver's accuracy, so the rounds run to the solver's
    // tolerance (by default they stop short, and the polish takes only
    // each budget's best on: the polished test below).
    let s = FrontSettings {
        round_tolerance: None,
        ..settings()
    };
    let b = grid();
    let cross = crossing();
    assert!(
        cross > 0.6 && cross < 0.8,
        "the crossing lies inside the grid: {cross}"
    );
    let up = front::continuation(&TwoBasins, &b, &[-1.2, 0.1], true, &s.slp).unwrap();
    for (k, &bk) in b.iter().enumerate() {
        let r = up[k]
            .as_ref()
            .expect("branch A is feasible at every budget");
        assert!(
            (r.objective - branch_a(bk)).abs() <= ACCURACY * branch_a(bk),
            "upward continuation stays on branch A at {bk}: {} against {}",
            r.objective,
            branch_a(bk)
        );
    }
    assert!(
        branch_b(1.0) < 0.6 * branch_a(1.0),
        "the miss is large at the top"
    );

    let f = two_basin_front(&b, &s);
    for (k, &bk) in b.iter().enumerate() {
        let best = branch_a(bk).min(branch_b(bk));
        let got = f.objective_at(k).expect("a design at every budget");
        assert!(
            (got - best).abs() <= ACCURACY * best,
            "front at {bk}: {got} against {best}"
        );
        let branches = f.branches_at(k, &s);
        assert_eq!(branches.len(), 2, "both branches kept at {bk}");
        let js: Vec<f64> = branches
            .iter()
            .map(|&i| f.records[i].solve.objective)
            .collect();
        let mut want = [branch_a(bk), branch_b(bk)];
        want.sort_by(f64::total_cmp);
        for (g, w) in js.iter().zip(want) {
            assert!(
                (g - w).abs() <= ACCURACY * w,
                "branch at {bk}: {g} against {w}"
            );
        }
    }
    // the front cannot rise with the budget
    for k in 1..b.len() {
        assert!(f.objective_at(k).unwrap() <= f.objective_at(k - 1).unwrap() * (1.0 + 1e-9));
    }
    // Truth: the crossing of the two closed-form branches. The bisection
    // calls the upper branch the better only when it wins by `distinct`
    // (0.1 %), which moves the fold up by at most 0.1 % J / (dJ/db): about
    // 0.1 % in budget here.
    assert_eq!(
        f.folds.len(),
        1,
        "one fold: {:?}",
        f.folds.iter().map(|x| x.bracket_w).collect::<Vec<_>>()
    );
    let (lo, hi) = f.folds[0].bracket_w;
    assert!(
        hi / lo - 1.0 <= s.fold_tolerance,
        "bracket {lo}..{hi} within 0.1 %"
    );
    assert!(
        hi >= cross && lo <= cross * (1.0 + 2e-3),
        "fold {lo}..{hi} at the crossing {cross}"
    );
    assert!((f.folds[0].from.objective - branch_a(lo)).abs() <= ACCURACY * branch_a(lo));
    assert!((f.folds[0].to.objective - branch_b(hi)).abs() <= ACCURACY * branch_b(hi));
}

#[test]
fn the_front_is_the_same_with_one_and_two_threads() {
    // Truth: determinism; every choice of the front breaks ties by job
    // order, so the thread count cannot change a number.
    let s = settings();
    let b = grid();
    let seeds = [vec![-1.2, 0.1], vec![1.2, 0.1]];
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| front::front(&TwoBasins, &b, &seeds, &[], &Direct, &s).unwrap())
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn a_front_from_stopped_spread_solves_is_the_closed_form_front() {
    // Truth: the closed-form branches (minimised in the test by golden
    // section). Spread solves stopped after 2 iterations, far from either
    // well, must still give the front min(A, B) at every budget and keep
    // both branches: the stopped solves are resumed.
    let mut s = settings();
    s.spread_iterations = 2;
    let b = grid();
    let f = two_basin_front(&b, &s);
    assert!(
        f.records.iter().any(|r| r.job.pass == Pass::Resume),
        "some spread solves were stopped and resumed"
    );
    for (k, &bk) in b.iter().enumerate() {
        let best = branch_a(bk).min(branch_b(bk));
        let got = f.objective_at(k).expect("a design at every budget");
        assert!(
            (got - best).abs() <= ACCURACY * best,
            "front at {bk}: {got} against {best}"
        );
        assert_eq!(f.branches_at(k, &s).len(), 2, "both branches kept at {bk}");
    }
}

/// The closed-form front once polished ([`FrontSettings::polish_tolerance`],
/// 1e-5 of the solver's tolerance): a hundred times its stopping
/// tolerance (the stop is on the predicted decrease; at 0.2-1.0 the
/// polished optima are 1.03e-10 of the closed form at worst), as
/// [`ACCURACY`] is ten times the solver's.
const POLISHED: f64 = 1e-9;

#[test]
fn the_polished_front_is_the_closed_form_front_to_the_polish_tolerance() {
    // Truth: the closed-form branches (golden section), at every budget;
    // the polish takes each budget's best from the rounds' (stopped at
    // 30 times the solver's tolerance) to 1e-9, and both branches are
    // kept at every budget, the other to the rounds' accuracy.
    let s = settings();
    let near = |t: Option<f64>, want: f64| t.is_some_and(|t| (t / want - 1.0).abs() < 1e-12);
    assert!(near(s.polish_tolerance, 1e-11) && near(s.round_tolerance, 3e-5));
    let b = grid();
    let f = two_basin_front(&b, &s);
    // the branch that is not a budget's best is not polished: it stops at
    // the rounds' tolerance, accurate to twice it (3.2e-5 at worst, at 0.3:
    // the stopping test is on the merit's step, not on the objective)
    let rounds = 2.0 * s.round_tolerance.unwrap();
    for (k, &bk) in b.iter().enumerate() {
        let best = branch_a(bk).min(branch_b(bk));
        let got = f.objective_at(k).expect("a design at every budget");
        assert!(
            (got - best).abs() <= POLISHED * best,
            "polished front at {bk}: {got} against {best}"
        );
        let branches = f.branches_at(k, &s);
        assert_eq!(branches.len(), 2, "both branches kept at {bk}");
        let other = branch_a(bk).max(branch_b(bk));
        let j = f.records[branches[1]].solve.objective;
        assert!(
            (j - other).abs() <= rounds * other,
            "the other branch at {bk}: {j} against {other}"
        );
    }
}

/// An objective with an exact knee: `J = max(a - x, 0) + c - d x` (two
/// samples), power `x + y`. Below the knee (`b < a`) the budget is active:
/// `x = b`, `y = 0`. Above it the objective falls by `d = 1e-8` per watt,
/// a hundred times below the solver's tolerance (1e-6 of `J`), and `y`
/// draws power for nothing: the least objective alone is wherever a solve
/// stopped on the plateau, at any power up to the budget.
struct Knee;

const KNEE_W: f64 = 0.5;
const KNEE_C: f64 = 1.0;
const KNEE_TILT: f64 = 1e-8;

impl Budgeted for Knee {
    type Error = Infallible;
    fn dim(&self) -> usize {
        2
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![0.0, 0.0], vec![2.0, 1.0])
    }
    fn without_budget(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), Infallible> {
        let sample = |name: &str, value: f64, slope: f64| Linearised {
            name: name.into(),
            value,
            grad: vec![slope, 0.0],
        };
        let below = sample(
            "below",
            KNEE_W - x[0] + KNEE_C - KNEE_TILT * x[0],
            -1.0 - KNEE_TILT,
        );
        let above = sample("above", KNEE_C - KNEE_TILT * x[0], -KNEE_TILT);
        Ok((vec![below, above], Vec::new()))
    }
    fn power(&self, x: &[f64]) -> Linearised {
        Linearised {
            name: "power".into(),
            value: x[0] + x[1],
            grad: vec![1.0, 1.0],
        }
    }
    fn within_budget(&self, x: &[f64], budget_w: f64) -> Vec<f64> {
        let p = x[0] + x[1];
        let f = if p > budget_w { budget_w / p } else { 1.0 };
        vec![x[0] * f, x[1] * f]
    }
}

#[test]
fn above_a_knee_the_front_reports_the_knees_least_power() {
    // Truth: the closed form of `Knee`: the least objective at budget b is
    // J*(b) = max(a - b, 0) + c - d b, and the least power of a design
    // within the solver's tolerance of it is min(a, b) (to that tolerance:
    // 1e-6 of J moves x by 1e-6 W at the knee). Every budget above the
    // knee must report the knee's power, not the budget's, and the front
    // must stay monotone in objective and power.
    let s = settings();
    let b = grid();
    assert!(b[0] < KNEE_W && b[b.len() - 1] > 1.5 * KNEE_W);
    let f = front::front(
        &Knee,
        &b,
        &[vec![1.5, 0.5], vec![0.1, 0.0]],
        &[],
        &Direct,
        &s,
    )
    .unwrap();
    let tol = s.slp.tolerance;
    let mut last: Option<(f64, f64)> = None;
    for (k, &bk) in b.iter().enumerate() {
        let want_j = (KNEE_W - bk).max(0.0) + KNEE_C - KNEE_TILT * bk;
        let want_p = KNEE_W.min(bk);
        let r = &f.records[f.reported[k].expect("a design at every budget")].solve;
        assert!(r.feasible_at(bk, s.slp.feasibility), "{bk}: {r:?}");
        assert!(
            (r.objective / want_j - 1.0).abs() <= tol + POLISHED,
            "objective at {bk}: {} against {want_j}",
            r.objective
        );
        assert!(
            (r.power_w / want_p - 1.0).abs() <= ACCURACY,
            "power at {bk}: {} against {want_p}",
            r.power_w
        );
        if let Some((j, p)) = last {
            assert!(r.objective <= j && r.power_w >= p, "monotone at {bk}");
        }
        last = Some((r.objective, r.power_w));
    }
    // the envelope itself is the polished least objective, at full power
    // above the knee: the case the report's choice is for
    let top = &f.records[f.best[b.len() - 1].unwrap()].solve;
    assert!(top.power_w > 1.5 * KNEE_W, "{top:?}");
}

/// Minimise `-(u + v / 2)` with the power `u^2 + v^2` within the budget:
/// the optimum is on the circle, `-sqrt(5 b) / 2` at `sqrt(b / 5) (2, 1)`.
struct OnACircle;

impl Budgeted for OnACircle {
    type Error = Infallible;
    fn dim(&self) -> usize {
        2
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-2.0; 2], vec![2.0; 2])
    }
    fn without_budget(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), Infallible> {
        let sample = Linearised {
            name: "J".into(),
            value: -(x[0] + 0.5 * x[1]),
            grad: vec![-1.0, -0.5],
        };
        Ok((vec![sample], Vec::new()))
    }
    fn power(&self, x: &[f64]) -> Linearised {
        Linearised {
            name: "power".into(),
            value: x[0] * x[0] + x[1] * x[1],
            grad: vec![2.0 * x[0], 2.0 * x[1]],
        }
    }
    fn within_budget(&self, x: &[f64], _budget_w: f64) -> Vec<f64> {
        x.to_vec()
    }
}

#[test]
fn a_solve_along_a_curved_budget_reaches_the_closed_form_with_either_penalty() {
    // Truth: the closed-form optimum on the circle. From the far side the
    // solve follows the curved budget; the penalty only has to exceed the
    // budget's multiplier (sqrt(5 b) / 4 = 0.56 here, 0.56 times the
    // start's objective), so 10 and 100 reach the same optimum.
    let b: f64 = 1.0;
    let want = -(5.0 * b).sqrt() / 2.0;
    let x0 = [-0.6, -0.8];
    for penalty in [100.0, 10.0] {
        let slp = SlpSettings {
            max_iterations: 200,
            penalty,
            ..Default::default()
        };
        let r = front::solve_at_budget(&OnACircle, b, &x0, &slp).unwrap();
        assert!(r.feasible_at(b, slp.feasibility), "{r:?}");
        assert!(
            (r.objective - want).abs() <= ACCURACY * want.abs(),
            "penalty {penalty}: {} against {want}",
            r.objective
        );
    }
}

mod common;
use samd_opt::damper::DamperDesign;
use samd_opt::optimise::design::{self, corner_designs, variables_of, DesignProblem};
use samd_opt::optimise::evaluator::Evaluator;
use samd_opt::optimise::front::{solve_least_power, Solve};
use samd_opt::optimise::pareto::{self, budgets, ParetoFront};
use samd_opt::optimise::DesignSpec;

/// Peak disk orbit (um) that separates lp_rotor's two branches with the
/// rules: the high one near 750 um, the low one near 120-130 um.
const BRANCHES_SPLIT_UM: f64 = 400.0;

fn lp_setup() -> (Evaluator, DesignSpec, Vec<DamperDesign>) {
    let p = common::lp_rotor();
    let built = samd_opt::study::build(&p).unwrap();
    let base = samd_opt::study::base_system(&built).unwrap();
    let (ev, spec) = samd_opt::study::optimisation::optimiser_setup(&p, &built, &base)
        .unwrap()
        .unwrap();
    let hand = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    (ev, spec, hand)
}

/// The single-budget optimum as `optimize` runs it without a front: the
/// hand design, the corner designs and Halton points up to 8 starts.
fn single_budget_um(ev: &Evaluator, spec: &DesignSpec, hand: &[DamperDesign], b: f64) -> f64 {
    let s = spec.with_budget(b);
    let mut warm = vec![hand.to_vec()];
    warm.extend(corner_designs(&s));
    let halton = 8usize.saturating_sub(warm.len());
    let o = design::optimise(ev, &s, &warm, halton, 200).unwrap();
    assert!(o.feasible, "a design at {b} W");
    o.objective_m * 1e6
}

fn lp_front(ev: &Evaluator, spec: &DesignSpec, hand: &[DamperDesign], b: &[f64]) -> ParetoFront {
    let seeds = pareto::seeds(spec, &[hand.to_vec()]);
    let settings = FrontSettings::new(design::front_slp_settings(200));
    pareto::pareto_front(ev, spec, b, &seeds, &[], &Direct, &settings).unwrap()
}

#[test]
fn lp_rotor_front_across_the_fold_is_the_envelope_and_folds_where_single_optima_jump() {
    let (ev, spec, hand) = lp_setup();
    let b = budgets(2.9, 3.2, 9);
    let f = lp_front(&ev, &spec, &hand, &b);
    let j: Vec<f64> = f
        .points
        .iter()
        .map(|p| p.optimum.objective_m * 1e6)
        .collect();
    // Truth: a budget allows every design a smaller one does, so the best
    // objective cannot rise with it.
    for k in 1..j.len() {
        assert!(j[k] <= j[k - 1] * (1.0 + 1e-6), "monotone: {j:?}");
    }
    // Truth: the lower envelope of three passes run here, independently of
    // the front's own bookkeeping: upward continuation from the front's
    // design at the lowest budget, downward from its design at the highest,
    // and at each budget the least power for the front's objective there.
    let problem = DesignProblem {
        ev: &ev,
        spec: &spec,
    };
    let slp = design::slp_settings(200);
    let x = |k: usize| variables_of(&f.points[k].optimum.designs);
    let up = front::continuation(&problem, &b, &x(0), true, &slp).unwrap();
    let down = front::continuation(&problem, &b, &x(b.len() - 1), false, &slp).unwrap();
    let least: Vec<Solve> = (0..b.len())
        .map(|k| solve_least_power(&problem, j[k], &x(k), &slp).unwrap())
        .collect();
    let all: Vec<&Solve> = up.iter().chain(&down).flatten().chain(&least).collect();
    for (k, &bk) in b.iter().enumerate() {
        let env = all
            .iter()
            .filter(|s| s.feasible_at(bk, slp.feasibility))
            .map(|s| s.objective)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (j[k] - env).abs() <= 1e-3 * env,
            "front {} against the envelope {env} at {bk} W",
            j[k]
        );
    }
    // the fold is crossed: high branch at the bottom, low at the top
    assert!(
        j[0] > BRANCHES_SPLIT_UM && j[b.len() - 1] < BRANCHES_SPLIT_UM,
        "{j:?}"
    );
    assert_eq!(f.folds.len(), 1, "one fold: {:?}", f.folds);
    let fold = &f.folds[0];
    assert!(fold.from.objective_m * 1e6 > BRANCHES_SPLIT_UM);
    assert!(fold.to.objective_m * 1e6 < BRANCHES_SPLIT_UM);
    // Truth: bisection on the budget with single-budget optima (the
    // `optimize` starts, no front), run here; it must bracket the same jump.
    let (mut lo, mut hi) = (b[0], b[b.len() - 1]);
    while hi / lo - 1.0 > 1e-3 {
        let m = (lo * hi).sqrt();
        if single_budget_um(&ev, &spec, &hand, m) < BRANCHES_SPLIT_UM {
            hi = m;
        } else {
            lo = m;
        }
    }
    let (flo, fhi) = fold.bracket_w;
    assert!(
        fhi >= lo * (1.0 - 2e-3) && flo <= hi * (1.0 + 2e-3),
        "the front's fold {flo}..{fhi} W against bisection's {lo}..{hi} W"
    );
}

#[test]
fn lp_rotor_single_budget_optima_beside_the_fold_are_the_fronts_branches() {
    // Truth: the front's branch on either side of its fold (high below,
    // low above); `optimize`'s starts at one budget must reach the same.
    let (ev, spec, hand) = lp_setup();
    let b = budgets(2.9, 3.2, 9);
    let f = lp_front(&ev, &spec, &hand, &b);
    let fold = &f.folds[0];
    let below = fold.bracket_w.0 * 0.995;
    let above = fold.bracket_w.1 * 1.005;
    let at = |w: f64| {
        let k = b.iter().rposition(|&x| x <= w).unwrap();
        f.points[k].optimum.objective_m * 1e6
    };
    let jb = single_budget_um(&ev, &spec, &hand, below);
    let ja = single_budget_um(&ev, &spec, &hand, above);
    assert!(
        jb > BRANCHES_SPLIT_UM && at(below) > BRANCHES_SPLIT_UM,
        "below: {jb}"
    );
    assert!(ja < BRANCHES_SPLIT_UM, "above: {ja}");
    assert!(
        (jb - fold.from.objective_m * 1e6).abs() <= 0.01 * jb,
        "below {jb} against {}",
        fold.from.objective_m * 1e6
    );
    assert!(
        (ja - fold.to.objective_m * 1e6).abs() <= 0.02 * ja,
        "above {ja} against {}",
        fold.to.objective_m * 1e6
    );
}

#[test]
fn lp_rotor_both_fronts_are_the_same_with_one_and_two_threads() {
    // Truth: determinism; the second front's spread runs beside the first
    // front, and every choice breaks ties by job order, so the thread
    // count cannot change a number of either front.
    let (ev, spec, hand) = lp_setup();
    let b = budgets(0.5, 5.0, 4);
    let seeds = pareto::seeds(&spec, &[hand]);
    let settings = FrontSettings::new(design::front_slp_settings(200));
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                pareto::both_fronts(&ev, &spec, &b, &seeds, &Direct, &Direct, &settings, |_| {
                    Ok(())
                })
                .unwrap()
            })
    };
    assert_eq!(run(1), run(2));
}
