//! The run-up measure (the transient through the profile, full and
//! Craig-Bampton reduced) against independent truths.

mod common;
use common::lp_rotor;
use common::tapered::tapered_on_balls;
use samd_opt::analysis::transient::{InitialState, Integrator, SpeedProfile, Status};
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::{orbit_major, LinearSystem};
use samd_opt::damper::Var;
use samd_opt::input::run_up::Operation;
use samd_opt::input::Problem;
use samd_opt::model::{dof, Dof, Link, Point};
use samd_opt::optimise::name::Bound;
use samd_opt::optimise::run_up::{
    EarlyEnd, RunUpModel, RunUpProblem, RunUpSpec, Windowed, EARLY_END_FRACTION, EARLY_END_MARGIN,
    EARLY_END_MIN_WINDOW_S, EARLY_END_REVOLUTIONS, FD_STEP, FD_WINDOW_STEP, NRUN, OFF, ON,
};
use samd_opt::optimise::slp::Minimax;
use samd_opt::study::run_up::{spec_of, Setup};
use samd_opt::units::rpm_to_rad_s;

/// The problem's run-up in the linear limit (bearings as their linearised
/// springs, no gravity, starting at rest at the origin): no clearance, so
/// no rattle and no scatter, and the harmonic solution is the truth.
fn linear(setup: &mut Setup) {
    for m in [&mut setup.full, &mut setup.reduced] {
        m.settings.linear_bearings = true;
        m.settings.gravity_m_per_s2 = 0.0;
        m.start_q = vec![0.0; m.start_q.len()];
    }
}

fn setup_at(p: &Problem, op: &Operation) -> Setup {
    let b = samd_opt::study::build(p).unwrap();
    let spec = p.run_up.as_ref().expect("lp_rotor has a run-up");
    let mut s = Setup::at(p, &b, spec, op);
    linear(&mut s);
    s
}

fn hand(p: &Problem) -> Windowed {
    let d = p.hand_dampers().unwrap();
    Windowed {
        designs: d.iter().map(|f| f.design).collect(),
        windows: d.iter().map(|f| f.site.window_rad_s).collect(),
    }
}

fn ramp(from_rpm: f64, to_rpm: f64, rate_rpm_per_s: f64) -> Operation {
    Operation::Ramp {
        from_rad_s: rpm_to_rad_s(from_rpm),
        to_rad_s: rpm_to_rad_s(to_rpm),
        rate_rad_s2: rpm_to_rad_s(rate_rpm_per_s),
    }
}

// Truth: switching a SAMD changes only k_EM (MODEL.md: the force on the
// support mass is -(k_m u + F_em), and V off makes k_EM zero), so a damper
// whose window lies outside the profile is the spring k_m alone. The run-up
// with the hand dampers switched on only below the profile's first speed
// must equal the run-up with no dampers and a linear spring k_m from each
// support to the casing, to round-off.
#[test]
fn a_damper_off_over_the_whole_run_up_is_its_spring_alone() {
    let p = lp_rotor();
    let op = ramp(2000.0, 3000.0, 1000.0);
    let s = setup_at(&p, &op);
    let mut off = hand(&p);
    for w in &mut off.windows {
        *w = (rpm_to_rad_s(500.0), rpm_to_rad_s(1000.0));
    }
    let with_off = s.full.run(&off, 0, 0.0).unwrap();

    let mut springs: RunUpModel = s.full.clone();
    for (site, d) in s.full.sites.iter().zip(&off.designs) {
        let k_m = samd_opt::damper::Impedance::of(d, &site.geometry).k_m_n_per_m;
        springs.model.links.push(Link::isotropic(
            "k_m",
            Point::Support(site.support),
            None,
            k_m,
            0.0,
        ));
    }
    springs.sites.clear();
    let none = Windowed {
        designs: vec![],
        windows: vec![],
    };
    let with_springs = springs.run(&none, 0, 0.0).unwrap();
    for (a, b) in with_off.disks.iter().zip(&with_springs.disks) {
        let err = (a.distance_m - b.distance_m).abs() / b.distance_m;
        println!(
            "off: {:.6} um, spring k_m: {:.6} um ({err:.1e})",
            a.distance_m * 1e6,
            b.distance_m * 1e6
        );
        assert!(err < 1e-9, "{err}");
    }
    // and the dampers do something when they are on (the test can fail)
    let on = s.full.run(&hand(&p), 0, 0.0).unwrap();
    let change = (on.disk_max_m() - with_off.disk_max_m()).abs() / with_off.disk_max_m();
    assert!(change > 1e-4, "the hand dampers change nothing: {change}");
}

/// The steady-state peak of the largest disk orbit over `lo..hi` rad/s
/// and its speed, by harmonic solves every 0.25 rpm.
fn steady_peak(p: &Problem, case: usize, lo: f64, hi: f64) -> (f64, f64) {
    let b = samd_opt::study::build(p).unwrap();
    let sys = LinearSystem::new(b.model.clone(), p.hand_dampers().unwrap()).unwrap();
    let step = rpm_to_rad_s(0.25);
    let mut best = (0.0f64, 0.0);
    let mut w = lo;
    while w <= hi {
        let x = response_at(&sys, std::slice::from_ref(&p.cases[case]), w).unwrap();
        for d in &b.model.disks {
            let i = dof::rotor(d.node, Dof::X);
            let a = orbit_major(x[(i, 0)], x[(i + 1, 0)]);
            if a > best.0 {
                best = (a, w);
            }
        }
        w += step;
    }
    best
}

// Truth: the quasi-static limit of a sweep through resonance (Lewis 1932;
// Genta, Dynamics of Rotating Systems, sec. 4.8): as the acceleration falls,
// the run-up peak of a linear rotor tends to the steady-state peak from
// below, reached at a speed above the steady peak's (the response lags the
// speed), and the deficit falls with the rate. The rotor is lp_rotor with
// the hand dampers and three times its support damping, run through its
// second forward critical speed (3568 rpm steady), so that the slowest
// rate is quasi-static within a 22 s run.
#[test]
fn a_slow_linear_run_up_reaches_the_steady_peak() {
    let mut p = lp_rotor();
    for s in &mut p.supports {
        s.damping_ns_per_m *= 3.0;
    }
    let (lo, hi) = (rpm_to_rad_s(3300.0), rpm_to_rad_s(3850.0));
    let (steady, at) = steady_peak(&p, 0, lo, hi);
    println!(
        "steady peak {:.3} um at {:.1} rpm",
        steady * 1e6,
        at * 60.0 / std::f64::consts::TAU
    );
    assert!(
        at > lo + 1.0 && at < hi - 1.0,
        "the steady peak is not a resonance inside the run"
    );
    let mut last = f64::INFINITY;
    for rate_rpm_per_s in [400.0, 100.0, 25.0] {
        let s = setup_at(&p, &ramp(3300.0, 3850.0, rate_rpm_per_s));
        let r = s.reduced.run(&hand(&p), 0, 0.0).unwrap();
        let (peak, speed) = r
            .disks
            .iter()
            .map(|e| (e.distance_m, e.speed_rad_s))
            .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a });
        let deficit = 1.0 - peak / steady;
        println!(
            "{rate_rpm_per_s} rpm/s: run-up peak {:.3} um at {:.1} rpm, steady {:.3} um at {:.1} rpm, deficit {deficit:.4}",
            peak * 1e6,
            speed * 60.0 / std::f64::consts::TAU,
            steady * 1e6,
            at * 60.0 / std::f64::consts::TAU
        );
        assert!(deficit > -2e-3, "a run-up above the steady peak: {deficit}");
        assert!(deficit < last, "the deficit does not fall with the rate");
        assert!(speed > at, "the run-up peak does not lag the steady one");
        last = deficit;
    }
    assert!(last < 5e-3, "not quasi-static at 25 rpm/s: {last}");
}

// Truth: the full FE model. In the linear limit the Craig-Bampton model
// (fixed-interface modes below the problem's cut-off, static vectors at
// the bearings, supports, gravity and unbalance loads) must give the same
// run-up peaks of every disk and support, to 0.5 %, on lp_rotor with its
// hand dampers and on the tapered rotor (no ball bearings, no dampers).
#[test]
fn the_reduced_run_up_matches_the_full_model() {
    let p = lp_rotor();
    let s = setup_at(&p, &ramp(2000.0, 4500.0, 1000.0));
    for c in 0..s.full.cases.len() {
        let full = s.full.run(&hand(&p), c, 0.0).unwrap();
        let red = s.reduced.run(&hand(&p), c, 0.0).unwrap();
        for (a, b) in red
            .disks
            .iter()
            .chain(&red.supports)
            .zip(full.disks.iter().chain(&full.supports))
        {
            let err = (a.distance_m - b.distance_m).abs() / b.distance_m;
            println!(
                "lp_rotor case {c}: reduced {:.4} um, full {:.4} um ({err:.1e})",
                a.distance_m * 1e6,
                b.distance_m * 1e6
            );
            assert!(err < 5e-3, "{err}");
        }
    }
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/tapered_rotor.toml"),
    )
    .unwrap();
    let t = Problem::from_toml(&text, "tapered_rotor.toml").unwrap();
    let b = samd_opt::study::build(&t).unwrap();
    // through the first forward critical speed (3880 rpm)
    let spec = samd_opt::input::run_up::RunUpSpec {
        cases: vec![0],
        ..p.run_up.clone().unwrap()
    };
    let mut s = Setup::at(&t, &b, &spec, &ramp(3000.0, 4800.0, 1000.0));
    linear(&mut s);
    let none = Windowed {
        designs: vec![],
        windows: vec![],
    };
    let full = s.full.run(&none, 0, 0.0).unwrap();
    let red = s.reduced.run(&none, 0, 0.0).unwrap();
    for (a, b) in red.disks.iter().zip(&full.disks) {
        let err = (a.distance_m - b.distance_m).abs() / b.distance_m;
        println!(
            "tapered: reduced {:.4} um, full {:.4} um ({err:.1e})",
            a.distance_m * 1e6,
            b.distance_m * 1e6
        );
        assert!(err < 5e-3, "{err}");
    }
}

// Truth: the closed form. A damper pair takes V^2/R per axis while on
// (MODEL.md), and a ramp at rate a spends (w_off - w_on)/a inside the
// window, so one run-up costs 2 V^2/R (w_off - w_on)/a per damper; a window
// reaching past the profile counts only the part inside it.
#[test]
fn run_up_energy_is_power_times_time_in_window() {
    let p = lp_rotor();
    let op = ramp(2000.0, 4500.0, 500.0);
    let s = setup_at(&p, &op);
    let mut w = hand(&p);
    w.windows = vec![
        (rpm_to_rad_s(2500.0), rpm_to_rad_s(3000.0)),
        (rpm_to_rad_s(4000.0), rpm_to_rad_s(5000.0)),
    ];
    let a = rpm_to_rad_s(500.0);
    let inside = [rpm_to_rad_s(500.0), rpm_to_rad_s(500.0)];
    let exact: f64 = w
        .designs
        .iter()
        .zip(inside)
        .map(|(d, span)| 2.0 * d.v_volt.powi(2) / d.r_ohm * span / a)
        .sum();
    let got = s.full.energy_j(&w);
    println!("energy {got:.6} J, closed form {exact:.6} J");
    // rpm conversions and the profile's time lookup round differently
    assert!((got - exact).abs() <= 1e-9 * exact, "{got} {exact}");
}

/// The design problem of lp_rotor's run-up at the hand design's power, with
/// an energy budget so that its constraint is checked too.
fn design_problem_spec(p: &Problem, s: &Setup, w: &Windowed) -> RunUpSpec {
    let hand = p.hand_dampers().unwrap();
    let budget: f64 = hand
        .iter()
        .map(|d| 2.0 * d.design.properties(&d.site.geometry).power_w)
        .sum();
    let design = samd_opt::study::optimisation::design_spec(p, budget).unwrap();
    let input = p.run_up.clone().unwrap();
    let mut spec = spec_of(&design, &input);
    spec.energy_budget_j = Some(1.5 * s.reduced.energy_j(w));
    spec
}

/// Per case, every disk's and then every support's largest excursion (m).
fn excursions(model: &RunUpModel, x: &[f64]) -> Vec<f64> {
    model
        .peaks(&Windowed::of(x), 0.0)
        .unwrap()
        .iter()
        .flat_map(|r| r.disks.iter().chain(&r.supports).map(|e| e.distance_m))
        .collect()
}

/// The change of the optimiser's variables that moves one of the dynamic
/// parameters the rotor sees (k_m, k_EM, w_RL, w_on, w_off) by `h` in its
/// logarithm and nothing else, from k_EM ~ R^-2 N^2 V^2 G^-3 and
/// w_RL ~ R N^-2 G (MODEL.md).
fn parameter_direction(d: usize, p: usize) -> Vec<(usize, f64)> {
    let at = |v: Var| NRUN * d + v.index();
    match p {
        0 => vec![(at(Var::Km), 1.0)],
        1 => vec![(at(Var::V), 0.5)],
        2 => vec![(at(Var::R), 1.0), (at(Var::V), 1.0)],
        3 => vec![(NRUN * d + ON, 1.0)],
        _ => vec![(NRUN * d + OFF, 1.0)],
    }
}

/// Relative round-off of one run's peaks (its Newton iterations stop at
/// 1e-6 of the largest displacement and converge linearly from there):
/// the central differences' noise is this over their step.
const FLOOR: f64 = 1e-9;
/// Points across a window speed's difference step.
const GRID: usize = 4;

// Truth: central differences with small steps, and the mean value theorem.
// In the linear limit (the bearings as their linearised springs, no
// clearance, no gravity) the run-up peaks are smooth functions of the
// design, so a central difference with a step of 1e-3 in the logarithms
// (O(h^2): 1e-6 relative) is the derivative. The optimiser's gradients are
// forward differences in the dynamic parameters of each damper (k_m, k_EM,
// w_RL with h = FD_STEP = 0.05; the window speeds with FD_WINDOW_STEP =
// 0.015), carried to the seven variables by the monomials' exponents.
//
// R, N, V, G, k_m: a forward difference errs by h f''/2 + O(h^2), and f''
// is measured from the second difference f(+h) - 2 f + f(-h) at the
// optimiser's own step, so each component may differ from the truth by
// sum_p |d ln p / d x_v| |f(+h_p) - 2 f + f(-h_p)| / (2 h_p), with 30 % for
// the O(h^2) remainder (the measured errors are 75-80 % of the bound).
//
// Window speeds: switching a damper on excites the rotor's free vibration,
// which beats against the approaching resonance, so the peak ripples with
// the switch-on speed (period about 100 rpm at 500 rpm/s, amplitude 1e-4 of
// the peak). The optimiser's step (37 rpm) is a secant over that ripple, not
// a tangent (its h^2 term is as large as its h term, so no curvature bound
// holds). The truth there is the mean value theorem: a forward difference
// is the derivative at some point of its step, so it must lie between the
// smallest and largest derivative measured by central differences at GRID
// + 1 points across [x, x + h_w], with 10 % of that range for the extremes
// the grid misses (a sinusoid's peak between points 9 rpm apart).
//
// Checked: every disk sample (the objective) and every support-orbit
// constraint, in each case, against all 14 variables; and the closed-form
// constraints (monomial limits, power, pole and zero rules, window order,
// energy) against central differences of their values.
#[test]
fn run_up_sensitivities_match_central_differences_in_the_linear_limit() {
    use rayon::prelude::*;
    let p = lp_rotor();
    let input = p.run_up.clone().unwrap();
    let s = setup_at(&p, &input.operation);
    let w = hand(&p);
    let spec = design_problem_spec(&p, &s, &w);
    let problem = RunUpProblem::new(&s.reduced, &spec);
    let x = w.variables();
    let nv = x.len();
    let (samples, cons) = problem.evaluate(&x).unwrap();
    let f0 = excursions(&s.reduced, &x);
    let nd = w.designs.len();
    // f at x +- h_p along each parameter's direction, and at x +- h_c e_v
    let h_c = 1e-3;
    let mut points: Vec<Vec<f64>> = Vec::new();
    for d in 0..nd {
        for k in 0..5 {
            let h = if k >= 3 { FD_WINDOW_STEP } else { FD_STEP };
            for sign in [1.0, -1.0] {
                let mut y = x.clone();
                for (i, c) in parameter_direction(d, k) {
                    y[i] += sign * h * c;
                }
                points.push(y);
            }
        }
    }
    for v in 0..nv {
        for sign in [1.0, -1.0] {
            let mut y = x.clone();
            y[v] += sign * h_c;
            points.push(y);
        }
    }
    // the window speeds: central differences at GRID points across the
    // optimiser's step [x, x + h_w]
    let windows: Vec<usize> = (0..nd)
        .flat_map(|d| [NRUN * d + ON, NRUN * d + OFF])
        .collect();
    for &v in &windows {
        for j in 1..=GRID {
            for sign in [1.0, -1.0] {
                let mut y = x.clone();
                y[v] += FD_WINDOW_STEP * j as f64 / GRID as f64 + sign * h_c;
                points.push(y);
            }
        }
    }
    let f: Vec<Vec<f64>> = points
        .par_iter()
        .map(|y| excursions(&s.reduced, y))
        .collect();
    let (curv, rest) = f.split_at(10 * nd);
    let (central, across) = rest.split_at(2 * nv);
    let no = f0.len();
    // bound[o][v]: the forward differences' truncation error
    let bound = |o: usize, v: usize| -> f64 {
        let mut b = 0.0;
        for d in 0..nd {
            let geometry = &s.reduced.sites[d].geometry;
            let expo = |k: usize| -> f64 {
                let m = match k {
                    1 => samd_opt::damper::Monomial::neg_k_em(geometry),
                    2 => samd_opt::damper::Monomial::w_rl(geometry),
                    _ => {
                        let own = match k {
                            0 => NRUN * d + Var::Km.index(),
                            3 => NRUN * d + ON,
                            _ => NRUN * d + OFF,
                        };
                        return if v == own { 1.0 } else { 0.0 };
                    }
                };
                if v / NRUN == d && v % NRUN < Var::COUNT {
                    m.exps.0[v % NRUN]
                } else {
                    0.0
                }
            };
            for k in 0..5 {
                let h = if k >= 3 { FD_WINDOW_STEP } else { FD_STEP };
                let (fp, fm) = (curv[(5 * d + k) * 2][o], curv[(5 * d + k) * 2 + 1][o]);
                b += expo(k).abs() * (fp - 2.0 * f0[o] + fm).abs() / (2.0 * h);
            }
        }
        b
    };
    let truth = |o: usize, v: usize| (central[2 * v][o] - central[2 * v + 1][o]) / (2.0 * h_c);
    let per_case = no / s.reduced.cases.len();
    let ndisk = s.reduced.model.disks.len();
    let (mut checked, mut significant, mut window_checked) = (0, 0, 0);
    for o in 0..no {
        let (c, j) = (o / per_case, o % per_case);
        let (name, grad, scale): (String, Vec<f64>, f64) = if j < ndisk {
            let l = &samples[c * ndisk + j];
            (l.name.to_string(), l.grad.clone(), 1e6)
        } else {
            // support d's orbit over eta G: the G part is the closed form
            let d = j - ndisk;
            let name = format!("{}.support_orbit", s.reduced.sites[d].name);
            let l = cons
                .iter()
                .filter(|l| l.name.to_string() == name)
                .nth(c)
                .unwrap();
            let g_slot = NRUN * d + Var::G.index();
            let allow = spec.design.dampers[d].limits.gap_ratio * x[g_slot].exp();
            let mut g = l.grad.clone();
            g[g_slot] += l.value + 1.0;
            (name, g, 1.0 / allow)
        };
        for (v, g) in grad.iter().enumerate() {
            let (fd, exact) = (g / scale, truth(o, v));
            let err = (fd - exact).abs();
            if let Some(wi) = windows.iter().position(|&u| u == v) {
                // the derivative across the step, by central differences
                let slopes: Vec<f64> = std::iter::once(exact)
                    .chain((0..GRID).map(|j| {
                        let k = 2 * (wi * GRID + j);
                        (across[k][o] - across[k + 1][o]) / (2.0 * h_c)
                    }))
                    .collect();
                let lo = slopes.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = slopes.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let margin = 0.1 * (hi - lo) + FLOOR * f0[o] / h_c;
                println!(
                    "{name} case {c} x[{v}] (window): forward {fd:.6e}, derivative at the base {exact:.6e}, across the step [{lo:.6e}, {hi:.6e}]"
                );
                assert!(
                    fd >= lo - margin && fd <= hi + margin,
                    "{name} x[{v}]: {fd:e} outside [{lo:e}, {hi:e}]"
                );
                window_checked += 1;
                continue;
            }
            let tol = 1.3 * bound(o, v) + FLOOR * f0[o] / h_c;
            println!(
                "{name} case {c} x[{v}]: forward {fd:.6e}, central {exact:.6e}, error {err:.2e}, bound {tol:.2e}"
            );
            assert!(
                err <= tol,
                "{name} x[{v}]: {fd:e} against {exact:e} (bound {tol:e})"
            );
            checked += 1;
            if exact.abs() > 1e-3 * f0[o] {
                significant += 1;
            }
        }
    }
    assert!(significant > 0, "no sensitivity to check");
    println!(
        "{checked} simulated components checked, {significant} above 1e-3 of their value, {window_checked} window components"
    );

    // the closed-form constraints: a one-step run costs nothing and leaves
    // them as they are (they do not depend on the transient)
    let mut cheap = s.reduced.clone();
    cheap.settings.duration_s = cheap.settings.dt_s;
    let quick = RunUpProblem::new(&cheap, &spec);
    let closed = |y: &[f64]| -> Vec<(String, f64)> {
        let (_, c) = quick.evaluate(y).unwrap();
        c.into_iter()
            .filter(|l| l.name.bound() != Some(Bound::SupportOrbit))
            .map(|l| (l.name.to_string(), l.value))
            .collect()
    };
    let h = 1e-5;
    let mut n_closed = 0;
    for v in 0..nv {
        let (mut yp, mut ym) = (x.clone(), x.clone());
        yp[v] += h;
        ym[v] -= h;
        let (cp, cm) = (closed(&yp), closed(&ym));
        for l in cons
            .iter()
            .filter(|l| l.name.bound() != Some(Bound::SupportOrbit))
        {
            let name = l.name.to_string();
            let at = |c: &[(String, f64)]| c.iter().find(|(n, _)| *n == name).unwrap().1;
            let exact = (at(&cp) - at(&cm)) / (2.0 * h);
            // O(h^2) of a monomial (exponents below 4): 1e-9 relative; round-off 1e-16/h
            let tol = 1e-7 * (1.0 + l.value.abs());
            assert!(
                (l.grad[v] - exact).abs() <= tol,
                "{} x[{v}]: {} against {exact}",
                l.name,
                l.grad[v]
            );
            n_closed += 1;
        }
    }
    assert!(cons.iter().any(|l| l.name.to_string() == "run_up_energy"));
    println!("{n_closed} closed-form constraint components checked");
}

// Truth: the constraints' own definitions, evaluated on the full FE model
// by the test, and the scatter of the measure. `samd-opt optimize
// --objective run-up` on lp_rotor (the commands' path: the steady optimum,
// then the run-up optimiser on the reduced model from it, then every design
// re-simulated on the full model from 8 cage start angles, both cases; the
// rate study left out to bound the cost). The run-up optimum must then
// satisfy, on the full model: each support's largest run-up orbit (about
// its static position, over the cage angles and cases) <= eta G; the total
// power 2 V^2/R per damper <= the budget; the pole above the window
// (w_off <= w_RL) and the zero below it (w_RL (1 + k_EM/k_m) <= w_on); the
// window inside the profile and at least the narrowest window wide; its
// energy per run-up = sum 2 V^2/R (time inside the window) by the closed
// form of a ramp. And it must not be worse on the run-up measure (the
// ensemble mean over the cage angles, full model) than the steady optimum
// (issue 12's rule; the optimiser's end point and its start, the steady
// optimum, are both judged on the full model and the better feasible one
// is reported, so this fails if that choice is lost), nor than any
// feasible candidate; the scatter over the cage angles (the two designs'
// half-ranges together) is printed beside it. And the reduced model's prediction of its
// run-up measure must be within 2 % of the full model's (issue 12's rule).
#[test]
fn the_run_up_optimum_holds_on_the_full_model() {
    let mut p = lp_rotor();
    p.objective = samd_opt::input::run_up::Objective::RunUp;
    p.run_up.as_mut().unwrap().rates_rad_s2.clear();
    let s = samd_opt::study::Study::run(&p, samd_opt::study::Plan::Optimise).unwrap();
    let ru = s.run_up.as_ref().expect("the run-up study ran");
    let opt = ru.optimum.as_ref().expect("the run-up optimiser ran");
    assert!(
        opt.feasible,
        "the run-up optimum is infeasible on the reduced model"
    );
    let find = |k: samd_opt::study::DesignKind| ru.designs.iter().find(|d| d.kind == k).unwrap();
    let mine = find(samd_opt::study::DesignKind::OptimisedRunUp);
    let steady = find(samd_opt::study::DesignKind::Optimised);
    let input = p.run_up.as_ref().unwrap();
    let (from, to) = input.operation.speed_range_rad_s();
    let rate = input.operation.mean_rate_rad_s2();
    let spec = &s.optimisation.as_ref().unwrap().spec;
    let rel = 1e-4; // the SLP accepts a violation of 1e-5 of each limit
    let mut power = 0.0;
    let mut energy = 0.0;
    for (d, (x, &(on, off))) in opt.designs.iter().zip(&opt.windows_rad_s).enumerate() {
        let site = &p.dampers[d].site;
        let eta = p.dampers[d]
            .limits
            .expect("lp_rotor gives limits")
            .gap_ratio;
        let orbit = mine.full.support_max_m[d];
        println!(
            "{}: full-model run-up orbit {:.2} um, eta G {:.2} um",
            site.name,
            orbit * 1e6,
            eta * x.gap_m * 1e6
        );
        assert!(
            orbit <= eta * x.gap_m * (1.0 + rel),
            "{} orbit beyond eta G",
            site.name
        );
        let z = samd_opt::damper::Impedance::of(x, &site.geometry);
        let zero = z.w_rl_rad_s * (1.0 + z.k_em_n_per_m / z.k_m_n_per_m);
        println!(
            "{}: window {:.0}..{:.0} rpm, pole {:.0} rpm, zero {:.0} rpm",
            site.name,
            on * 9.549,
            off * 9.549,
            z.w_rl_rad_s * 9.549,
            zero * 9.549
        );
        assert!(off <= z.w_rl_rad_s * (1.0 + rel), "pole inside the window");
        assert!(zero <= on * (1.0 + rel), "zero inside the window");
        assert!(
            on >= from * (1.0 - rel) && off <= to * (1.0 + rel),
            "window outside the profile"
        );
        assert!(
            off - on >= input.window_min_rad_s * (1.0 - rel),
            "window too narrow"
        );
        let pair = 2.0 * x.v_volt.powi(2) / x.r_ohm;
        power += pair;
        energy += pair * (off.min(to) - on.max(from)).max(0.0) / rate;
    }
    println!("power {power:.4} W, budget {:.4} W", spec.power_budget_w);
    assert!(power <= spec.power_budget_w * (1.0 + rel));
    println!("energy {:.6} J, closed form {energy:.6} J", mine.energy_j);
    assert!((mine.energy_j - energy).abs() <= 1e-9 * energy.max(1e-12));
    if let Some(e_max) = input.energy_budget_j {
        assert!(mine.energy_j <= e_max * (1.0 + rel));
    }
    let half = |m: &samd_opt::study::run_up::RunUpMeasure| 0.5 * (m.range_m.1 - m.range_m.0);
    let tol = half(&mine.full) + half(&steady.full);
    println!(
        "run-up peak, full model, mean over {} cage angles: run-up optimum {:.2} um [{:.2}, {:.2}], steady optimum {:.2} um [{:.2}, {:.2}], scatter {:.2} um; reduced model predicted {:.2} um",
        mine.full.per_start_m.len(),
        mine.full.mean_m * 1e6,
        mine.full.range_m.0 * 1e6,
        mine.full.range_m.1 * 1e6,
        steady.full.mean_m * 1e6,
        steady.full.range_m.0 * 1e6,
        steady.full.range_m.1 * 1e6,
        tol * 1e6,
        mine.predicted.mean_m * 1e6
    );
    assert!(
        mine.full.per_start_m.len() >= 2,
        "no ensemble to measure the scatter on"
    );
    // issue 12's rule: not worse on the run-up measure than the steady
    // optimum (the optimiser's start), whichever candidate it reports
    assert!(
        mine.full.mean_m <= steady.full.mean_m,
        "the run-up optimum reads {:.3} um on the full model, the steady optimum {:.3} um",
        mine.full.mean_m * 1e6,
        steady.full.mean_m * 1e6
    );
    for c in &opt.candidates {
        println!(
            "candidate {:?}: full model {:.2} um, feasible {}",
            c.origin,
            c.full.mean_m * 1e6,
            c.feasible
        );
        assert!(!c.feasible || mine.full.mean_m <= c.full.mean_m);
    }
    // issue 12's rule: the faster model's prediction of the optimum within 2 %
    let err = (mine.predicted.mean_m - mine.full.mean_m) / mine.full.mean_m;
    println!("predicted against re-simulated: {:+.2} %", 100.0 * err);
    assert!(err.abs() <= 0.02, "predicted {err:+.4} of the full model");
}

/// The ensemble over `m`'s cage start angles of `w`'s run-up: per start
/// the largest disk excursion over the cases (m), their mean and half-range.
fn ensemble(m: &RunUpModel, w: &Windowed, starts: &[f64]) -> (Vec<f64>, f64, f64) {
    use rayon::prelude::*;
    let nc = m.cases.len();
    let jobs: Vec<(f64, usize)> = starts
        .iter()
        .flat_map(|&a| (0..nc).map(move |c| (a, c)))
        .collect();
    let peaks: Vec<f64> = jobs
        .par_iter()
        .map(|&(a, c)| m.run(w, c, a).unwrap().disk_max_m())
        .collect();
    let per: Vec<f64> = peaks
        .chunks(nc)
        .map(|p| p.iter().fold(0.0, |x: f64, y| x.max(*y)))
        .collect();
    let mean = per.iter().sum::<f64>() / per.len() as f64;
    let (lo, hi) = per
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
    (per, mean, 0.5 * (hi - lo))
}

// Truth: the full FE model with the nonlinear bearings (Hertz contact with
// clearance, gravity, from the static equilibrium), converged in its time
// step: halving its step changes its ensemble mean (over the cage start
// angles; the run-up peak is chaotic run by run, runup-notes) by less than
// 1 %, checked here. The reduced model (Craig-Bampton, generalised-alpha)
// at the step the optimiser uses must then give the ensemble mean within
// the 2 % of the converged full model's, and within the scatter
// both show. On lp_rotor (hand dampers with their windows, its profile,
// both cases; the file's reduced_dt_s, 2e-4 s) and on the tapered rotor
// on ball bearings (another layout, through its first two critical
// speeds), where the full model needs a finer step (Wilson-theta at its
// dt_s of 1e-4 s reads about 20 % low there; generalised-alpha converges
// at 1e-4 s) and so does the reduced one (5e-5 s). The errors at the
// step's multiples are printed (benches/README.md, session 7).
#[test]
fn the_reduced_run_up_s_step_error_is_within_2_percent_of_the_converged_full_model() {
    use samd_opt::analysis::transient::Scheme;
    let p = lp_rotor();
    let input = p.run_up.clone().unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let lp = Setup::new(&p, &b, &input);
    let t = tapered_on_balls();
    let bt = samd_opt::study::build(&t).unwrap();
    // the tapered rotor from 4 cage angles, as this test was set up: from
    // lp_rotor's 8 its full model's halving reads 360.74 -> 365.92 um
    // (1.4 %), within the sampling error of two 8-run means (about 1.3 %)
    // but past this test's 1 %; a reference at 2.5e-5 s would settle it
    let spec = samd_opt::input::run_up::RunUpSpec {
        cases: vec![0],
        dt_s: 1e-4,
        reduced_dt_s: 5e-5,
        cage_phases: 4,
        ..input.clone()
    };
    let tap = Setup::at(&t, &bt, &spec, &ramp(1500.0, 6000.0, 1000.0));
    let none = Windowed {
        designs: vec![],
        windows: vec![],
    };
    // the full model's reference: its own scheme and step where converged
    let mut tap_full = tap.full.clone();
    tap_full.settings.scheme = Scheme::GeneralisedAlpha(0.7);
    for (name, s, full, w) in [
        ("lp_rotor", &lp, lp.full.clone(), hand(&p)),
        ("tapered on balls", &tap, tap_full, none),
    ] {
        let at = |m: &RunUpModel, dt: f64| {
            let mut m = m.clone();
            m.settings.dt_s = dt;
            ensemble(&m, &w, &s.cage_starts_rad)
        };
        let dt = full.settings.dt_s;
        let (f1, mf1, _) = at(&full, dt);
        let (f2, mf2, hf) = at(&full, dt / 2.0);
        println!(
            "{name}: full model {:?} at {dt} s: {:.2} um {f1:?}, at {} s: {:.2} um {f2:?}",
            full.settings.scheme,
            mf1 * 1e6,
            dt / 2.0,
            mf2 * 1e6
        );
        assert!(
            (mf1 - mf2).abs() <= 0.01 * mf2,
            "{name}: the full model is not converged in its step"
        );
        let step = s.reduced.settings.dt_s;
        let mut checked = None;
        for h in [2e-4, 1e-4, 5e-5] {
            let (r, mr, hr) = at(&s.reduced, h);
            println!(
                "{name}: reduced at {h} s: {:.2} um +- {:.2} {r:?}, {:+.2} % of the full",
                mr * 1e6,
                hr * 1e6,
                100.0 * (mr - mf2) / mf2
            );
            if h == step {
                checked = Some((mr, hr));
            }
        }
        let (mr, hr) = checked.expect("the reduced model's step is among those measured");
        assert!(
            hf > 0.0 && hr > 0.0,
            "{name}: no scatter; the bearings are not nonlinear"
        );
        assert!(
            (mr - mf2).abs() <= 0.02 * mf2 && (mr - mf2).abs() <= hf + hr,
            "{name}: the reduced model at its step is off the full model"
        );
    }
}

/// The optimiser's differences of `w`: each damper's k_m, k_EM, w_RL, w_on
/// and w_off moved by its step, and the windows moved the other way too.
fn differenced_designs(w: &Windowed) -> Vec<(String, Windowed)> {
    let x = w.variables();
    let mut out = Vec::new();
    for d in 0..w.designs.len() {
        for (k, name) in ["k_m", "k_em", "w_rl", "w_on", "w_off"].iter().enumerate() {
            let h = if k < 3 { FD_STEP } else { FD_WINDOW_STEP };
            for sign in [1.0, -1.0] {
                if k < 3 && sign < 0.0 {
                    continue;
                }
                let mut y = x.clone();
                for (v, c) in parameter_direction(d, k) {
                    y[v] += sign * c * h;
                }
                out.push((format!("damper {d} {name} {sign:+}"), Windowed::of(&y)));
            }
        }
    }
    out
}

/// lp_rotor's run-up as the file sets it (nonlinear bearings, gravity,
/// from the static position) on a 1 s ramp through the hand windows.
fn fast_ramp(p: &Problem) -> Setup {
    let b = samd_opt::study::build(p).unwrap();
    let spec = p.run_up.as_ref().unwrap();
    Setup::at(p, &b, spec, &ramp(2000.0, 4500.0, 2500.0))
}

fn same_bits(
    a: &samd_opt::analysis::excursion::RunPeaks,
    b: &samd_opt::analysis::excursion::RunPeaks,
) -> bool {
    let bits = |p: &samd_opt::analysis::excursion::RunPeaks| -> Vec<u64> {
        p.disks
            .iter()
            .chain(&p.supports)
            .flat_map(|e| [e.distance_m, e.time_s, e.speed_rad_s].map(f64::to_bits))
            .collect()
    };
    a.stopped == b.stopped && bits(a) == bits(b)
}

// Truth: each perturbed design's own run from the start (the uninterrupted
// run). Before a damper's window first opens its electromagnet force is
// exactly zero whatever its k_EM and w_RL (MODEL.md: F_em follows
// k_EM u through the lag w_RL, and k_EM is zero with the voltage off), so
// a difference of k_EM, w_RL or of a window cannot act before the window
// opens (or, for w_off, before it closes): the run continued from the base
// run's state at that step must give the same peaks to the last bit. A
// change of k_m acts from the first step and must not be continued from
// the base run. Nonlinear bearings, gravity, both cases, reduced and full
// model, on a 1 s ramp through the hand windows (2500 to 4000 rpm).
#[test]
fn a_difference_continued_from_the_base_run_is_its_own_run_to_the_last_bit() {
    let p = lp_rotor();
    let s = fast_ramp(&p);
    // through the optimiser's variables, as its points are
    let w = Windowed::of(&hand(&p).variables());
    let variants = differenced_designs(&w);
    let designs: Vec<Windowed> = variants.iter().map(|v| v.1.clone()).collect();
    let mut continued = 0;
    for (model, cases) in [(&s.reduced, vec![0, 1]), (&s.full, vec![1])] {
        let steps = model.settings.steps().unwrap();
        for c in cases {
            let (base, forks) = model.run_forking(&w, &designs, c, 0.0).unwrap();
            assert!(
                same_bits(&base, &model.run(&w, c, 0.0).unwrap()),
                "the base run itself"
            );
            for ((name, v), fork) in variants.iter().zip(forks) {
                let own = model.run(v, c, 0.0).unwrap();
                if name.contains("k_m") {
                    assert!(fork.is_none(), "{name}: k_m acts from the first step");
                    continue;
                }
                let fork = fork.unwrap_or_else(|| panic!("{name}: not continued"));
                // the windows open at 2500 rpm, a fifth into the ramp
                let from = fork.state().step;
                assert!(
                    from > steps / 6,
                    "{name}: continued from step {from} of {steps}"
                );
                let got = samd_opt::optimise::run_up::to_end(fork).unwrap();
                assert!(
                    same_bits(&got, &own),
                    "{name}, case {c}, continued from step {from}: {:?} against its own run {:?}",
                    got.disks,
                    own.disks
                );
                continued += 1;
            }
        }
    }
    assert_eq!(continued, 3 * 2 * 6);
}

/// The run-up problem with every trial point evaluated in full (the
/// solver's default), to check the values-only trials against.
struct Eager<'a>(&'a RunUpProblem<'a>);

impl Minimax for Eager<'_> {
    type Error = samd_opt::error::AnalysisError;
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.0.bounds()
    }
    fn evaluate(
        &self,
        x: &[f64],
    ) -> Result<
        (
            Vec<samd_opt::optimise::slp::Linearised>,
            Vec<samd_opt::optimise::slp::Linearised>,
        ),
        Self::Error,
    > {
        self.0.evaluate(x)
    }
}

/// The run-up problem as the solver sees it, counting the trials it
/// gives up as they run ([`Minimax::trial_unless`]).
struct GivenUp<'a>(&'a RunUpProblem<'a>, std::sync::atomic::AtomicUsize);

type Values = (
    Vec<samd_opt::optimise::slp::Linearised>,
    Vec<samd_opt::optimise::slp::Linearised>,
);

impl Minimax for GivenUp<'_> {
    type Error = samd_opt::error::AnalysisError;
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.0.bounds()
    }
    fn evaluate(&self, x: &[f64]) -> Result<Values, Self::Error> {
        self.0.evaluate(x)
    }
    fn trial(&self, x: &[f64]) -> Result<Values, Self::Error> {
        self.0.trial(x)
    }
    fn trial_values_only(&self) -> bool {
        self.0.trial_values_only()
    }
    fn trial_unless(
        &self,
        x: &[f64],
        rejected: &dyn Fn(
            &[samd_opt::optimise::slp::Linearised],
            &[samd_opt::optimise::slp::Linearised],
        ) -> bool,
    ) -> Result<Option<Values>, Self::Error> {
        let out = self.0.trial_unless(x, rejected)?;
        if out.is_none() {
            self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
        Ok(out)
    }
}

// Truth: the solver's own path when every trial point is evaluated in full
// with its differences (each run from its start, one thread). Evaluating a
// trial's values alone, its differences only once it is accepted and
// continued from the base run, a second-order correction's runs given up
// where it is certainly rejected, on two threads, must give the same
// iterates, evaluations and optimum to the last bit: the values are the
// same runs, an accepted point's gradients the same differences, and a
// correction given up is rejected as its whole trial would be.
#[test]
fn values_only_trials_and_continued_differences_leave_the_optimiser_unchanged() {
    let p = lp_rotor();
    let s = fast_ramp(&p);
    let w = hand(&p);
    let spec = design_problem_spec(&p, &s, &w);
    let problem = RunUpProblem::new(&s.reduced, &spec);
    let settings = samd_opt::optimise::slp::SlpSettings {
        max_iterations: 3,
        radius: 0.2,
        tolerance: samd_opt::optimise::run_up::NOISE,
        ..Default::default()
    };
    let x0 = w.variables();
    let pool = |n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let eager = pool(1)
        .install(|| samd_opt::optimise::slp::solve(&Eager(&problem), &x0, &settings).unwrap());
    let counted = GivenUp(&problem, Default::default());
    let lazy =
        pool(2).install(|| samd_opt::optimise::slp::solve(&counted, &x0, &settings).unwrap());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&lazy.x), bits(&eager.x));
    assert_eq!(lazy.objective.to_bits(), eager.objective.to_bits());
    assert_eq!(
        (lazy.iterations, lazy.evaluations, lazy.termination),
        (eager.iterations, eager.evaluations, eager.termination)
    );
    assert_eq!(lazy.active, eager.active);
    assert!(lazy.evaluations > 1, "no trial point was evaluated");
    let given_up = counted.1.load(std::sync::atomic::Ordering::Relaxed);
    assert!(given_up > 0, "no correction was given up as it ran");
    println!(
        "{} iterations, {} evaluations, {:?}, {given_up} corrections given up",
        lazy.iterations, lazy.evaluations, lazy.termination
    );
}

// Truth: the full model's converged run-up peak, by generalised-alpha at
// 5e-5 s (the ensemble mean over the cage angles): on the tapered rotor on
// ball bearings the step-error test above finds it converged (368.1 and
// 366.5 um at 1e-4 and 5e-5 s); on lp_rotor generalised-alpha 0.7 at
// 2.5e-5 and 1.25e-5 s and Wilson-theta at 1.25e-5 s agree within the
// ensemble's sampling error (503.0, 501.0, 502.5 um; the truth here is
// generalised-alpha 0.8 at 5e-5 s, between them; Wilson-theta at 5e-5 s, this
// test's truth until session 16, read 492.3 um: its halving from 1e-4 s
// had moved it by 0.1 %, benches/README.md session 16). The run-up
// study's step check (the baseline from cage angle 0 at the full model's
// step and at half of it) must say "not converged" where the full model at
// its step is off that truth by more than the check's tolerance (the
// tapered rotor on Wilson-theta at 1e-4 s, the scheme and step it had
// until session 16, reads about 20 % low), and "converged" where it is
// within it (lp_rotor without dampers at its file's 2e-4 s).
#[test]
fn the_step_check_flags_the_unconverged_full_model_and_passes_the_converged_one() {
    use samd_opt::analysis::transient::Scheme;
    use samd_opt::study::run_up::step_check;
    let none = Windowed {
        designs: vec![],
        windows: vec![],
    };
    let p = lp_rotor();
    let b = samd_opt::study::build(&p).unwrap();
    let lp = Setup::new(&p, &b, p.run_up.as_ref().unwrap());
    let t = tapered_on_balls();
    let bt = samd_opt::study::build(&t).unwrap();
    let spec = samd_opt::input::run_up::RunUpSpec {
        cases: vec![0],
        ..p.run_up.clone().unwrap()
    };
    let mut tap = Setup::at(&t, &bt, &spec, &ramp(1500.0, 6000.0, 1000.0));
    tap.full.settings.scheme = Scheme::WilsonTheta(1.4);
    tap.full.settings.dt_s = 1e-4;
    for (name, s, truth_scheme, expect_converged) in [
        (
            "lp_rotor",
            &lp,
            Scheme::GeneralisedAlpha(samd_opt::study::run_up::RUN_UP_RHO),
            true,
        ),
        (
            "tapered on balls",
            &tap,
            Scheme::GeneralisedAlpha(0.7),
            false,
        ),
    ] {
        let at = |dt: f64, scheme: Scheme| {
            let mut m = s.full.clone();
            m.settings.dt_s = dt;
            m.settings.scheme = scheme;
            m
        };
        let dt = s.full.settings.dt_s;
        let largest = |m: &RunUpModel| {
            m.peaks(&none, s.cage_starts_rad[0])
                .unwrap()
                .iter()
                .map(|r| r.disk_max_m())
                .fold(0.0, f64::max)
        };
        let (per, mean, half) = ensemble(&s.full, &none, &s.cage_starts_rad);
        let c = step_check(
            dt,
            per[0],
            largest(&at(dt / 2.0, s.full.settings.scheme)),
            2.0 * half / mean,
        );
        let (_, truth, _) = ensemble(&at(5e-5, truth_scheme), &none, &s.cage_starts_rad);
        let error = (mean - truth) / truth;
        println!(
            "{name}: step check {:+.2} % (tolerance {:.2} %, converged {}); the ensemble at {dt} s {:.2} um against the converged {:.2} um: {:+.2} %",
            100.0 * c.change,
            100.0 * c.tolerance,
            c.converged,
            mean * 1e6,
            truth * 1e6,
            100.0 * error
        );
        assert_eq!(c.converged, expect_converged, "{name}");
        // the verdict matches the error the check stands for
        assert_eq!(error.abs() <= c.tolerance, expect_converged, "{name}");
    }
}

// Truth: stopping Newton on the contraction rate changes only how far each
// step's iteration is carried, not the equations it solves, so the two
// stops' states differ by no more than the tolerance they both meet (1e-6
// of the largest displacement a step, summed over the steps) over a
// stretch short enough that the contacts' chaos has not amplified the
// difference (0.02 s, 100 steps, of lp_rotor's reduced run-up from the
// static position, the hand dampers: the difference measured 3e-13 m after
// 10 steps, 5e-11 after 50, 5e-10 after 150, then growing about 25-fold
// every 0.1 s, 6e-7 m after 0.2 s); and the rate saves the iteration that
// only confirms a small correction.
#[test]
fn the_contraction_stop_solves_the_same_steps_as_the_correction_stop() {
    use samd_opt::analysis::transient::NewtonStop;
    let p = lp_rotor();
    let input = p.run_up.clone().unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let setup = Setup::new(&p, &b, &input);
    let dampers = p.hand_dampers().unwrap();
    let m = &setup.reduced;
    assert_eq!(m.settings.newton_stop, NewtonStop::Contraction);
    let run = |stop: NewtonStop, d: f64| {
        let mut settings = m.settings;
        settings.newton_stop = stop;
        settings.duration_s = d;
        case_0_from_start(m, &dampers, &settings)
    };
    let (plain, rate) = (
        run(NewtonStop::Correction, 0.02),
        run(NewtonStop::Contraction, 0.02),
    );
    let scale = plain.last.q.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let apart = plain
        .last
        .q
        .iter()
        .zip(&rate.last.q)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    let allowed = 1e-6 * scale * plain.steps_taken as f64;
    println!(
        "after {} steps: apart {apart:.3e} m (allowed {allowed:.3e}); Newton iterations {} and {}",
        plain.steps_taken, plain.newton_iterations, rate.newton_iterations
    );
    assert!(
        apart <= allowed,
        "the two stops' states part by more than the tolerance"
    );
    assert!(rate.newton_iterations < plain.newton_iterations);
}

/// `m`'s run of its first case from its start at rest with `dampers` and
/// `settings`, to the settings' end.
fn case_0_from_start(
    m: &RunUpModel,
    dampers: &[samd_opt::damper::FittedDamper],
    settings: &samd_opt::analysis::transient::TransientSettings,
) -> samd_opt::analysis::transient::TransientResult {
    let n = m.start_q.len();
    let start = InitialState {
        q: m.start_q.clone(),
        v: vec![0.0; n],
        f: vec![0.0; 2 * dampers.len()],
    };
    let mut it =
        Integrator::new(&m.model, dampers, &m.cases[0], &m.profile, &start, settings).unwrap();
    while it.step().unwrap() == Status::Running {}
    it.finish()
}

// Truth: a run-up's modified Newton keeps its residual exact (the
// factorisation at a reference speed, the gyroscopic term of the speed's
// change carried in the residual), so the factorisation's speed changes
// only the path of each step's iteration, not the equations it solves: the
// full model's run-up with its Jacobian factorised at every step (Newton
// proper), every 1 rad/s (`run`'s) and every 4 rad/s differ by no more than
// the tolerance they all meet (1e-6 of the largest displacement a step,
// summed over the steps) over 0.1 s (500 steps, some 5 rad/s of lp_rotor's
// profile, the hand dampers; measured 2e-12 m and 1e-11 m apart against
// 4.7e-8 m allowed, before the contacts' chaos amplifies the difference;
// the same 1 519 iterations). And the
// iterations a step are the same within 3 %: the lagged gyroscopic term's
// contraction rate (about 1.5e-4 per rad/s) stays far below the contacts',
// which set how many iterations a step takes.
#[test]
fn the_run_up_s_refactorisation_step_changes_not_the_steps_solved() {
    let p = lp_rotor();
    let input = p.run_up.clone().unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let setup = Setup::new(&p, &b, &input);
    let dampers = p.hand_dampers().unwrap();
    let m = &setup.full;
    let run = |refactor_rad_s: Option<f64>| {
        let mut settings = m.settings;
        settings.refactor_rad_s = refactor_rad_s;
        settings.duration_s = 0.1;
        case_0_from_start(m, &dampers, &settings)
    };
    let newton = run(None);
    let scale = newton.last.q.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let allowed = m.settings.tolerance * scale * newton.steps_taken as f64;
    for grid in [1.0, 4.0] {
        let r = run(Some(grid));
        let apart = newton
            .last
            .q
            .iter()
            .zip(&r.last.q)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        println!(
            "every {grid} rad/s: {} factorisations ({} at every step), apart {apart:.3e} m (allowed {allowed:.3e}); Newton iterations {} ({} at every step)",
            r.factorisations, newton.factorisations, r.newton_iterations, newton.newton_iterations
        );
        assert!(
            apart <= allowed,
            "the factorisation's speed moved the steps by more than the tolerance"
        );
        assert!(r.factorisations < newton.factorisations);
        let more = r.newton_iterations.abs_diff(newton.newton_iterations) as f64;
        assert!(more <= 0.03 * newton.newton_iterations as f64);
    }
}

/// `dampers`' critical speeds (rad/s, every whirl) over the problem's
/// Campbell range, and that range's top, as the study finds them.
fn critical_speeds_of(
    p: &Problem,
    dampers: Vec<samd_opt::damper::FittedDamper>,
) -> (Vec<f64>, f64) {
    use samd_opt::analysis::campbell::{campbell, critical_speeds, CampbellSettings};
    let b = samd_opt::study::build(p).unwrap();
    let sys = samd_opt::study::base_system(&b)
        .unwrap()
        .with_dampers(dampers);
    let speeds = p.analysis.campbell.speeds();
    let c = campbell(
        &sys,
        &speeds,
        CampbellSettings {
            branches: p.analysis.branches,
        },
    )
    .unwrap();
    let crit = critical_speeds(&sys, &c, 0.01).unwrap();
    (
        crit.iter().map(|c| c.speed_rad_s).collect(),
        *speeds.last().unwrap(),
    )
}

/// Where the study lets a run of `dampers` along `m`'s profile end: past
/// the bare rotor's and the design's critical speeds.
fn early_end_of(
    p: &Problem,
    m: &RunUpModel,
    dampers: Vec<samd_opt::damper::FittedDamper>,
) -> Option<EarlyEnd> {
    let (mut crit, known) = critical_speeds_of(p, vec![]);
    let (own, known_own) = critical_speeds_of(p, dampers);
    crit.extend(own);
    EarlyEnd::past(&m.profile, &crit, known.min(known_own), &[])
}

// Truth: the whole run. A run-up ended early (past every resonance, its
// motion settled within a quarter of each peak) must report the peaks of
// the run to the profile's end, to the bit (distance, time and speed of
// every disk and support): on lp_rotor's nonlinear full model (Hertz
// bearings with clearance, gravity) with no dampers and with the hand
// design, both cases, as the run-up study runs them, and on the reduced
// model at the rate study's slowest rate (125 rpm/s, 20 s). Each must end
// at least 15 % before the profile does (else the test tests nothing).
#[test]
fn a_run_up_ended_once_settled_has_the_whole_run_s_peaks() {
    let p = lp_rotor();
    let b = samd_opt::study::build(&p).unwrap();
    let spec = p.run_up.as_ref().unwrap();
    let slow = Setup::at(&p, &b, spec, &spec.operation.at_rate(rpm_to_rad_s(125.0)));
    let profile = Setup::new(&p, &b, spec);
    let none = Windowed {
        designs: vec![],
        windows: vec![],
    };
    let hand_fitted = p.hand_dampers().unwrap();
    for (model, w, fitted) in [
        (&profile.full, &none, vec![]),
        (&profile.full, &hand(&p), hand_fitted.clone()),
        (&slow.reduced, &none, vec![]),
    ] {
        let end = early_end_of(&p, model, fitted);
        assert!(end.is_some(), "lp_rotor's run-up may end early");
        for case in 0..model.cases.len() {
            let whole = model.run_ending(w, case, 0.0, None).unwrap();
            let early = model.run_ending(w, case, 0.0, end).unwrap();
            println!(
                "{} designs, case {case}: {} of {} steps, peak {:.3} um at {:.3} s",
                w.designs.len(),
                early.steps_taken,
                whole.steps_taken,
                early.peaks.disk_max_m() * 1e6,
                early.peaks.disks[0].time_s
            );
            assert_eq!(whole.steps_taken, whole.steps);
            assert!(
                (early.steps_taken as f64) < 0.85 * whole.steps_taken as f64,
                "not ended early: {} of {}",
                early.steps_taken,
                whole.steps_taken
            );
            assert_eq!(early.peaks, whole.peaks, "the peaks moved");
        }
    }
}

/// The step where a run of `w` in `case` ends by the early end's rule as
/// written, every point's distance its `hypot`: from the first step past
/// `end`'s speed, each window (of [`EARLY_END_REVOLUTIONS`] revolutions at
/// least [`EARLY_END_MIN_WINDOW_S`]) counts as settled if every distance
/// in it is within [`EARLY_END_FRACTION`] of the point's peak at the
/// window's end; the third settled window in a row ends the run.
fn end_by_every_distance(m: &RunUpModel, w: &Windowed, case: usize, end: EarlyEnd) -> usize {
    let n = m.start_q.len();
    let start = InitialState {
        q: m.start_q.clone(),
        v: vec![0.0; n],
        f: vec![0.0; 2 * w.designs.len()],
    };
    let fitted = w.fitted(&m.sites);
    let mut it = Integrator::new(
        &m.model,
        &fitted,
        &m.cases[case],
        &m.profile,
        &start,
        &m.settings,
    )
    .unwrap();
    let dt = m.settings.dt_s;
    // every step's distances and peaks since the window began, and the
    // window's length in steps (the first is the first step alone)
    let mut seen: Vec<Vec<(f64, f64)>> = Vec::new();
    let (mut due, mut quiet) = (1, 0);
    while it.step().unwrap() == Status::Running {
        let speed = m.profile.speed(it.state().step as f64 * dt).0;
        if speed < end.past_rad_s {
            continue;
        }
        let now: Vec<(f64, f64)> = it
            .tracker()
            .positions()
            .map(|(p, peak)| (p[0].hypot(p[1]), peak))
            .collect();
        seen.push(now.clone());
        if seen.len() < due {
            continue;
        }
        let settled =
            (0..now.len()).all(|i| seen.iter().all(|s| s[i].0 <= EARLY_END_FRACTION * now[i].1));
        quiet = if settled { quiet + 1 } else { 0 };
        if quiet > 2 {
            break;
        }
        seen.clear();
        let length =
            (EARLY_END_REVOLUTIONS * std::f64::consts::TAU / speed).max(EARLY_END_MIN_WINDOW_S);
        due = (length / dt).ceil() as usize + 1;
    }
    it.state().step
}

// Truth: the early end's rule as written (`end_by_every_distance`: every
// tracked point's distance at every step past the end's speed, its
// `hypot`). The run ended early, which skips the distances of the steps
// certainly within their share of the peak, must end at that same step:
// on lp_rotor's reduced run-up, no dampers and the hand design, both
// cases, each ending before the profile does (else this tests nothing).
#[test]
fn a_run_up_ends_early_where_its_every_distance_says() {
    let p = lp_rotor();
    let b = samd_opt::study::build(&p).unwrap();
    let s = Setup::new(&p, &b, p.run_up.as_ref().unwrap());
    let none = Windowed {
        designs: vec![],
        windows: vec![],
    };
    for (w, fitted) in [(none, vec![]), (hand(&p), p.hand_dampers().unwrap())] {
        let end = early_end_of(&p, &s.reduced, fitted).expect("lp_rotor's run-up may end early");
        for case in 0..s.reduced.cases.len() {
            let early = s.reduced.run_ending(&w, case, 0.0, Some(end)).unwrap();
            let truth = end_by_every_distance(&s.reduced, &w, case, end);
            println!(
                "{} designs, case {case}: ended at step {} of {}, the rule's {truth}",
                w.designs.len(),
                early.steps_taken,
                early.steps
            );
            assert!(early.steps_taken < early.steps, "not ended early");
            assert_eq!(early.steps_taken, truth);
        }
    }
}

// Truth: the harmonic solution. The argument for ending early is that past
// the last resonance the forced response falls with the speed: in the
// linear limit the steady orbit of every disk at each speed from where the
// run ends to the profile's end (harmonic solves every 10 rpm, hand
// dampers) stays within the quarter of the run-up's peak the test allows,
// so what the run would still do is within half the peak; and the run
// ended early gives the whole run's peaks.
#[test]
fn past_where_a_run_up_ends_the_steady_response_is_within_a_quarter_of_its_peak() {
    let p = lp_rotor();
    let s = setup_at(&p, &p.run_up.as_ref().unwrap().operation);
    let w = hand(&p);
    let end = early_end_of(&p, &s.full, p.hand_dampers().unwrap()).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::new(b.model.clone(), p.hand_dampers().unwrap()).unwrap();
    let SpeedProfile::Ramp { to, .. } = s.full.profile else {
        unreachable!("a ramp")
    };
    for case in 0..s.full.cases.len() {
        let whole = s.full.run_ending(&w, case, 0.0, None).unwrap();
        let early = s.full.run_ending(&w, case, 0.0, Some(end)).unwrap();
        assert!(early.steps_taken < whole.steps_taken, "not ended early");
        assert_eq!(early.peaks, whole.peaks);
        let stop = s
            .full
            .profile
            .speed(early.steps_taken as f64 * s.full.settings.dt_s)
            .0;
        let mut steady = 0.0f64;
        let mut at = stop;
        while at <= to {
            let x = response_at(&sys, std::slice::from_ref(&s.full.cases[case]), at).unwrap();
            for d in &b.model.disks {
                let i = dof::rotor(d.node, Dof::X);
                steady = steady.max(orbit_major(x[(i, 0)], x[(i + 1, 0)]));
            }
            at += rpm_to_rad_s(10.0);
        }
        let peak = whole.peaks.disk_max_m();
        println!(
            "case {case}: ends at {:.0} rpm, steady beyond {:.3} um, run-up peak {:.3} um",
            stop * 60.0 / std::f64::consts::TAU,
            steady * 1e6,
            peak * 1e6
        );
        assert!(
            steady <= EARLY_END_FRACTION * peak,
            "the forced response beyond the end is {:.3} of the peak",
            steady / peak
        );
    }
}

// Truth: the rule itself, case by case, its single-mode ratios worked by
// hand. No early end where a resonance or a window edge lies within the
// margin of the profile's end (below or above it), where a mode above (or
// the Campbell diagram's end) lifts the forced response more than twice,
// where the diagram does not reach that far, or where the speed does not
// rise; past the top critical speed or edge by the margin otherwise.
#[test]
fn a_run_up_ends_early_only_past_every_resonance_it_reaches() {
    let ramp = SpeedProfile::Ramp {
        from: 200.0,
        to: 500.0,
        duration: 5.0,
    };
    let m = 1.0 + EARLY_END_MARGIN;
    let past =
        |crit: &[f64], known: f64| EarlyEnd::past(&ramp, crit, known, &[]).map(|e| e.past_rad_s);
    assert_eq!(past(&[300.0, 350.0, 900.0], 1000.0), Some(350.0 * m));
    assert_eq!(
        past(&[], 1000.0),
        None,
        "no resonance, but the forced response rises 6.6 times from 220 to 500"
    );
    assert_eq!(
        past(&[300.0, 470.0], 1000.0),
        None,
        "a resonance near the end"
    );
    assert_eq!(
        past(&[300.0, 530.0], 1000.0),
        None,
        "a resonance just beyond the end"
    );
    assert_eq!(
        past(&[300.0], 520.0),
        None,
        "modes not known up to the end's margin"
    );
    // the undamped single-mode response w^2 / (wc^2 - w^2), by hand: a
    // mode at 560 lifts it 2.44 times from 440 to 500 (review15), one at
    // 2000 by 1.31, one at 1000 (the diagram's end) by 1.39
    assert_eq!(
        past(&[300.0, 400.0, 560.0], 1000.0),
        None,
        "a mode above the end that lifts the forced response"
    );
    assert_eq!(
        past(&[300.0, 400.0], 560.0),
        None,
        "the Campbell diagram ends where a mode may lift it"
    );
    assert_eq!(past(&[300.0, 400.0, 2000.0], 1000.0), Some(400.0 * m));
    let edged =
        |edges: &[f64]| EarlyEnd::past(&ramp, &[300.0, 400.0], 2000.0, edges).map(|e| e.past_rad_s);
    assert_eq!(
        edged(&[250.0, 420.0]),
        Some(420.0 * m),
        "past a window's edge"
    );
    assert_eq!(edged(&[250.0, 480.0]), None, "a window's edge near the end");
    assert_eq!(
        edged(&[250.0, 600.0]),
        Some(400.0 * m),
        "an edge beyond the end"
    );
    let down = SpeedProfile::Ramp {
        from: 500.0,
        to: 200.0,
        duration: 5.0,
    };
    assert_eq!(
        EarlyEnd::past(&down, &[300.0], 1000.0, &[]),
        None,
        "a run-down"
    );
    let table = SpeedProfile::Table(vec![(0.0, 200.0), (5.0, 500.0)]);
    assert_eq!(
        EarlyEnd::past(&table, &[300.0], 1000.0, &[]),
        None,
        "a table"
    );
}

/// lp_rotor's fast ramp, the run-up problem of its hand design and the
/// hand design's variables.
fn hand_on_the_fast_ramp() -> (Setup, RunUpSpec, Vec<f64>) {
    let p = lp_rotor();
    let s = fast_ramp(&p);
    let w = hand(&p);
    let spec = design_problem_spec(&p, &s, &w);
    (s, spec, w.variables())
}

/// Samples and constraints as a [`Minimax`] evaluation gives them.
type Linearisations = (
    Vec<samd_opt::optimise::slp::Linearised>,
    Vec<samd_opt::optimise::slp::Linearised>,
);

/// That `got` has `truth`'s samples and constraints, names, values and
/// gradients, to the bit.
fn same_linearisations(got: &Linearisations, truth: &Linearisations, what: &str) {
    let bits = |l: &[samd_opt::optimise::slp::Linearised]| -> Vec<(String, u64, Vec<u64>)> {
        l.iter()
            .map(|c| {
                (
                    c.name.to_string(),
                    c.value.to_bits(),
                    c.grad.iter().map(|g| g.to_bits()).collect(),
                )
            })
            .collect()
    };
    assert_eq!(bits(&got.0), bits(&truth.0), "{what}: samples");
    assert_eq!(bits(&got.1), bits(&truth.1), "{what}: constraints");
}

// Truth: a fresh problem's trial, its runs made anew. A trial at a point
// the solver evaluated (the run-up optimum's candidates are judged at such
// points) takes that evaluation's base runs instead of running them again:
// its samples and constraints (values and gradients) must be those of a
// trial on a problem that never saw the point, to the bit.
#[test]
fn a_trial_at_an_evaluated_point_is_a_fresh_trial_to_the_bit() {
    let (s, spec, x) = hand_on_the_fast_ramp();
    let seen = RunUpProblem::new(&s.reduced, &spec);
    seen.evaluate(&x).unwrap();
    let reused = seen.trial(&x).unwrap();
    let fresh = RunUpProblem::new(&s.reduced, &spec).trial(&x).unwrap();
    same_linearisations(&reused, &fresh, "the trial");
}

// Truth: a fresh problem's trial and evaluation, their runs made anew.
// The solver proposes a rejected point again when its convergence check
// restores a radius that does not bind (lp_rotor's run-up optimiser: 2 of
// its 8 trials); the second trial takes the first one's kept base runs
// instead of running them again. Its samples and constraints, and the
// evaluation that may follow it (the forks of the kept runs), must be a
// fresh problem's, to the bit.
#[test]
fn a_trial_at_a_point_tried_before_is_a_fresh_trial_to_the_bit() {
    let (s, spec, x) = hand_on_the_fast_ramp();
    let tried = RunUpProblem::new(&s.reduced, &spec);
    let first = tried.trial(&x).unwrap();
    let again = tried.trial(&x).unwrap();
    let evaluated = tried.evaluate(&x).unwrap();
    let fresh = RunUpProblem::new(&s.reduced, &spec).trial(&x).unwrap();
    let fresh_evaluated = RunUpProblem::new(&s.reduced, &spec).evaluate(&x).unwrap();
    for (what, got, truth) in [
        ("first trial", &first, &fresh),
        ("second trial", &again, &fresh),
        ("evaluation", &evaluated, &fresh_evaluated),
    ] {
        same_linearisations(got, truth, what);
    }
}

// Truth: a fresh problem's trial and evaluation, their runs made to their
// ends. A trial handed a test (`trial_unless`) is given up where the test
// holds of values its runs have reached so far: each of those must be at
// most the whole trial's own (the peaks only grow along a run, and every
// value with them), it must be given up before its runs end (else this
// tests nothing), asked again it must be given up at once, and going on
// from where it stopped it must be the fresh trial to the bit, and its
// evaluation the fresh one's.
#[test]
fn a_trial_given_up_as_it_runs_goes_on_to_a_fresh_trial_s_bits() {
    use samd_opt::optimise::slp::{objective, Linearised};
    let (s, spec, x) = hand_on_the_fast_ramp();
    let fresh = RunUpProblem::new(&s.reduced, &spec).trial(&x).unwrap();
    let fresh_evaluated = RunUpProblem::new(&s.reduced, &spec).evaluate(&x).unwrap();
    let half = 0.5 * objective(&fresh.0);
    let handed: std::sync::Mutex<Vec<(Vec<f64>, Vec<f64>)>> = Default::default();
    let rejected = |sm: &[Linearised], c: &[Linearised]| {
        let values = |l: &[Linearised]| l.iter().map(|v| v.value).collect::<Vec<_>>();
        handed.lock().unwrap().push((values(sm), values(c)));
        objective(sm) >= half
    };
    let tried = RunUpProblem::new(&s.reduced, &spec);
    assert!(tried.trial_unless(&x, &rejected).unwrap().is_none());
    let tests = handed.lock().unwrap().len();
    let stretches = (s.reduced.duration_s / s.reduced.settings.dt_s / 250.0).ceil() as usize;
    println!("given up after {tests} tests of at most {stretches}");
    assert!(tests < stretches, "not given up before the runs' end");
    for (sm, c) in handed.lock().unwrap().iter() {
        assert_eq!((sm.len(), c.len()), (fresh.0.len(), fresh.1.len()));
        for (low, whole) in sm.iter().zip(&fresh.0).chain(c.iter().zip(&fresh.1)) {
            assert!(
                *low <= whole.value,
                "{low} above the whole trial's {}",
                whole.value
            );
        }
    }
    assert!(tried.trial_unless(&x, &rejected).unwrap().is_none());
    assert_eq!(
        handed.lock().unwrap().len(),
        tests + 1,
        "asked again, it ran on"
    );
    let whole = tried.trial_unless(&x, &|_, _| false).unwrap().unwrap();
    same_linearisations(&whole, &fresh, "the trial gone on");
    let evaluated = tried.evaluate(&x).unwrap();
    same_linearisations(&evaluated, &fresh_evaluated, "its evaluation");
}
