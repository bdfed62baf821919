//! Robust design under tolerances: the scenarios' models against models
//! built from changed problem files, the robust optimum against the
//! nominal one, and the Monte Carlo's determinism, zero-width limit and
//! convergence.

mod common;
use common::lp_rotor;
use faer::c64;
use samd_opt::analysis::LinearSystem;
use samd_opt::damper::DamperDesign;
use samd_opt::input::Problem;
use samd_opt::model::tolerance::{Distribution, Parameter, Scenario, Tolerance, Tolerances};
use samd_opt::model::Point;
use samd_opt::optimise::design::{self, variables_of, DesignProblem};
use samd_opt::optimise::evaluator::Evaluator;
use samd_opt::optimise::robust::{self, RobustSettings};
use samd_opt::optimise::DesignSpec;
use samd_opt::units::rpm_to_rad_s;
use std::sync::Arc;

/// lp_rotor's evaluator on a 10 rpm grid over the band, its spec and hand designs.
fn setup_of(p: &Problem) -> (Arc<Evaluator>, DesignSpec, Vec<DamperDesign>) {
    let built = samd_opt::study::build(p).unwrap();
    let sys = LinearSystem::with_cutoff(built.model.clone(), vec![], None).unwrap();
    let resp: Vec<Point> = built
        .model
        .disks
        .iter()
        .map(|d| Point::Rotor(d.node))
        .collect();
    let speeds: Vec<f64> = (0..=150)
        .map(|k| rpm_to_rad_s(2500.0 + 10.0 * k as f64))
        .collect();
    let sites: Vec<_> = p.dampers.iter().map(|d| d.site.clone()).collect();
    let ev = Evaluator::new(&sys, &sites, &p.cases, &resp, &speeds).unwrap();
    let spec = samd_opt::study::optimisation::design_spec(p, 1.0).unwrap();
    let hand = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    (Arc::new(ev), spec, hand)
}

fn one(parameter: Parameter, items: Vec<usize>, names: &[&str], pct: f64) -> Tolerance {
    Tolerance {
        parameter,
        items,
        item_names: names.iter().map(|s| s.to_string()).collect(),
        low: 1.0 - pct / 100.0,
        high: 1.0 + pct / 100.0,
        distribution: Distribution::Uniform,
    }
}

// Truth: an independent model built from the problem with the support
// stiffness, support mass and eccentricity changed in the input: the
// scenario's model must give the same band peaks (to 1e-9).
#[test]
fn a_scenario_is_the_rotor_with_its_parameters_changed() {
    let p = lp_rotor();
    let (ev, spec, hand) = setup_of(&p);
    let tol = Tolerances(vec![
        one(Parameter::SupportStiffness, vec![0], &["LPT"], 20.0),
        one(Parameter::SupportMass, vec![1], &["LPC"], 20.0),
        one(Parameter::Eccentricity, vec![0], &["LPT"], 20.0),
    ]);
    let s = samd_opt::model::tolerance::Scenario(vec![1.15, 0.9, 1.1]);
    let m = robust::member(&ev, &tol, s).unwrap();
    let mut q = p.clone();
    q.supports[0].stiffness_n_per_m *= 1.15;
    q.supports[1].mass_kg *= 0.9;
    q.disks[0].eccentricity_m *= 1.1;
    let (ev_q, _, _) = setup_of(&q);
    let direct = robust::member(
        &ev_q,
        &Tolerances::default(),
        samd_opt::model::tolerance::Scenario(vec![]),
    )
    .unwrap();
    for d in [None, Some(&hand[..])] {
        let a = robust::peak_m(&m, &spec, d).unwrap();
        let b = robust::peak_m(&direct, &spec, d).unwrap();
        assert!((a - b).abs() <= 1e-9 * b, "{a} vs {b}");
    }
    // and the change is not nothing
    let nominal = robust::peak_m(
        &robust::member(&ev, &tol, tol.nominal()).unwrap(),
        &spec,
        None,
    )
    .unwrap();
    let changed = robust::peak_m(&m, &spec, None).unwrap();
    assert!((changed / nominal - 1.0).abs() > 1e-3);
}

fn damper_tolerances() -> Tolerances {
    Tolerances(vec![
        one(Parameter::DamperKm, vec![0, 1], &["LPC", "LPT"], 5.0),
        one(Parameter::DamperGap, vec![0, 1], &["LPC", "LPT"], 5.0),
    ])
}

// Truth: a counter-based draw per sample makes the Monte Carlo the same
// with one thread and with two (two rayon pools), bit for bit: each
// sample's rotor rebuilt, and each updated from the nominal basis (whose
// grid solves are themselves split over the threads).
#[test]
fn monte_carlo_is_the_same_with_any_thread_count() {
    let p = lp_rotor();
    let (ev, spec, hand) = setup_of(&p);
    let tol = with_support_stiffness(10.0);
    let designs = vec![None, Some(hand)];
    let run = |threads: usize, pushed: bool| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                if pushed {
                    robust::monte_carlo(robust::Route::Pushed, &ev, &tol, &spec, &designs, 12, 5)
                        .unwrap()
                } else {
                    robust::monte_carlo(robust::Route::Rebuilt, &ev, &tol, &spec, &designs, 24, 5)
                        .unwrap()
                }
            })
    };
    let (a, b) = (run(1, false), run(2, false));
    assert_eq!(a, b);
    assert!(a[0].peak_m[0] != a[1].peak_m[0]);
    let (a, b) = (run(1, true), run(2, true));
    assert_eq!(a, b);
    assert!(a[0].peak_m[0] != a[1].peak_m[0]);
    // each sample's grid updated, its own system solved where refined
    let updated = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                robust::monte_carlo(robust::Route::Updated, &ev, &tol, &spec, &designs, 24, 5)
                    .unwrap()
            })
    };
    let (a, b) = (updated(1), updated(2));
    assert_eq!(a, b);
    assert!(a[0].peak_m[0] != a[1].peak_m[0]);
}

// Truth: with every range of zero width each sample is the nominal rotor
// and designs, so every figure equals the nominal evaluation exactly; and
// the rotor rebuilt with factors 1 (not the nominal's precompute) agrees
// with it to round-off.
#[test]
fn zero_width_tolerances_give_the_nominal_result() {
    let p = lp_rotor();
    let (ev, spec, hand) = setup_of(&p);
    let mut tol = with_support_stiffness(0.0);
    tol.0.push(one(
        Parameter::Eccentricity,
        vec![0, 1],
        &["LPT", "LPC"],
        0.0,
    ));
    for t in &mut tol.0 {
        (t.low, t.high) = (1.0, 1.0);
    }
    let designs = vec![None, Some(hand.clone())];
    let mc =
        robust::monte_carlo(robust::Route::Rebuilt, &ev, &tol, &spec, &designs, 16, 3).unwrap();
    let (samples, _) = DesignProblem {
        ev: &ev,
        spec: &spec,
    }
    .linearise(&variables_of(&hand))
    .unwrap();
    let nominal = samples.iter().map(|s| s.value).fold(0.0, f64::max) * 1e-6;
    let base = robust::baseline_peak_m(&ev).unwrap();
    for s in &mc {
        assert_eq!(s.peak_m[1], nominal);
        assert_eq!(s.peak_m[0], base);
    }
    // the rebuilt rotor: one factor off 1 by nothing but the path
    let rebuilt_tol = Tolerances(vec![one(Parameter::SupportMass, vec![0], &["LPT"], 1.0)]);
    let m = robust::member(
        &ev,
        &rebuilt_tol,
        samd_opt::model::tolerance::Scenario(vec![1.0 + f64::EPSILON]),
    )
    .unwrap();
    let j = robust::peak_m(&m, &spec, Some(&hand)).unwrap();
    assert!((j - nominal).abs() <= 1e-9 * nominal, "{j} vs {nominal}");
}

// Truth: the baseline's band peak in a scenario is the unbalance
// response's: the full FE sweep of the undamped rotor, refined by Brent's
// method on the true response, its largest disk orbit over every case,
// worst phase included (its relative phases taken at each speed). On
// lp_rotor the worst-phase peak stands above the couple case's by far more
// than the tolerance, so a baseline that read one disk's column of the
// worst-phase case instead of its worst phases fails.
#[test]
fn the_baseline_band_peak_is_the_fe_sweep_s_over_every_case() {
    use samd_opt::analysis::unbalance;
    let p = lp_rotor();
    let (ev, _, _) = setup_of(&p);
    let built = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::with_cutoff(built.model.clone(), vec![], None).unwrap();
    let points = common::disk_points(&built.model);
    let speeds: Vec<f64> = (0..=300)
        .map(|k| rpm_to_rad_s(2500.0 + 5.0 * k as f64))
        .collect();
    let sweep = unbalance::sweep(&sys, &p.cases, &points, &speeds).unwrap();
    let all: Vec<usize> = (0..points.len()).collect();
    let per_case: Vec<f64> = (0..p.cases.len())
        .map(|c| {
            unbalance::peak(
                &sys,
                &p.cases,
                &sweep,
                c,
                &all,
                rpm_to_rad_s(2500.0),
                rpm_to_rad_s(4000.0),
            )
            .unwrap()
            .amplitude_m
        })
        .collect();
    let truth = per_case.iter().cloned().fold(0.0, f64::max);
    let worst_phase = p.cases.iter().position(|c| !c.is_concrete()).unwrap();
    let concrete = (0..p.cases.len())
        .filter(|&c| c != worst_phase)
        .map(|c| per_case[c])
        .fold(0.0, f64::max);
    let tol = 1e-6;
    assert!(
        per_case[worst_phase] > concrete * (1.0 + 20.0 * tol),
        "the worst phase must govern: {per_case:?}"
    );
    let base = robust::baseline_peak_m(&ev).unwrap();
    assert!(
        (base - truth).abs() <= tol * truth,
        "{base} vs the FE sweep's {truth} ({per_case:?})"
    );
}

// Truth: the sample median's standard error falls as 1/sqrt(N)
// (asymptotic normality of sample quantiles: sd = sqrt(p (1 - p) / N) /
// f(q)). Over 12 seeds the spread of the p50 estimate at N = 40 must be
// about twice that at N = 160 (ratio 2; accepted 1.3..3.2 for the
// estimate's own scatter with 12 seeds).
#[test]
fn percentiles_converge_as_one_over_root_n() {
    let p = lp_rotor();
    let (ev, spec, hand) = setup_of(&p);
    let tol = damper_tolerances();
    let designs = vec![Some(hand)];
    let spread = |n: usize| {
        let p50: Vec<f64> = (0..12)
            .map(|seed| {
                let mc = robust::monte_carlo(
                    robust::Route::Rebuilt,
                    &ev,
                    &tol,
                    &spec,
                    &designs,
                    n,
                    100 + seed,
                )
                .unwrap();
                robust::distribution(&mc, 0, None).p50_m
            })
            .collect();
        let m = p50.iter().sum::<f64>() / p50.len() as f64;
        (p50.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (p50.len() - 1) as f64).sqrt()
    };
    let (s40, s160) = (spread(40), spread(160));
    let ratio = s40 / s160;
    assert!(
        (1.3..3.2).contains(&ratio),
        "spread {s40:e} at 40, {s160:e} at 160: ratio {ratio}"
    );
}

// Truth: the definitions. The nominal optimum minimises the nominal peak,
// so the robust optimum is not better there (to the SLP's 1e-3); the
// robust optimum minimises the worst case over its set with every kept
// constraint in every scenario, so over the set and the check, and over
// Monte Carlo samples, its worst case is not above the nominal optimum's
// worst case (1 % for the check's finite sampling).
#[test]
fn robust_optimum_against_the_nominal_one() {
    let p = lp_rotor();
    let (ev, spec, hand) = setup_of(&p);
    let tol = Tolerances(vec![
        one(
            Parameter::SupportStiffness,
            vec![0, 1],
            &["LPT", "LPC"],
            10.0,
        ),
        one(Parameter::DamperKm, vec![0, 1], &["LPC", "LPT"], 5.0),
        one(Parameter::DamperGap, vec![0, 1], &["LPC", "LPT"], 5.0),
    ]);
    let nominal = design::optimise(&ev, &spec, std::slice::from_ref(&hand), 4, 200).unwrap();
    assert!(nominal.feasible);
    let settings = RobustSettings {
        check_samples: 24,
        seed: 9,
        tolerance: 0.01,
        max_rounds: 4,
        max_iterations: 200,
    };
    let r = robust::robust_optimise(
        &ev,
        &tol,
        &spec,
        &[nominal.designs.clone(), hand],
        &settings,
    )
    .unwrap();
    assert!(r.optimum.feasible, "{:?}", r.rounds);
    let x = variables_of(&r.optimum.designs);
    let at_nominal = robust::measure(&r.members[0], &spec, &x).unwrap().0;
    assert!(
        at_nominal >= nominal.objective_m * (1.0 - 1e-3),
        "{at_nominal} < {}",
        nominal.objective_m
    );
    for m in &r.members {
        let (_, worst_constraint) = robust::measure(m, &spec, &x).unwrap();
        assert!(
            worst_constraint <= 1e-5,
            "{worst_constraint} in {:?}",
            m.scenario
        );
    }
    let all: Vec<&robust::Member> = r.members.iter().chain(&r.check).collect();
    let ds = vec![
        Some(nominal.designs.clone()),
        Some(r.optimum.designs.clone()),
    ];
    let worst = robust::worst_case_m(&all, &spec, &ds).unwrap();
    assert!(
        worst[1] <= worst[0] * 1.01,
        "robust {} nominal {}",
        worst[1],
        worst[0]
    );
    let mc = robust::monte_carlo(robust::Route::Rebuilt, &ev, &tol, &spec, &ds, 48, 2).unwrap();
    let mc_max = robust::distribution(&mc, 1, None).max_m;
    assert!(
        mc_max <= worst[0] * 1.01,
        "robust MC max {mc_max} vs nominal worst {}",
        worst[0]
    );
}

/// The dampers' tolerances and both supports' stiffness within `pct`.
fn with_support_stiffness(pct: f64) -> Tolerances {
    let mut tol = damper_tolerances();
    tol.0.push(one(
        Parameter::SupportStiffness,
        vec![0, 1],
        &["LPT", "LPC"],
        pct,
    ));
    tol
}

/// lp_rotor's evaluator as [`setup_of`] builds it, on `model` (the
/// problem's, changed) instead of the problem's own.
/// lp_rotor with its first support's spring 1.4 times stiffer vertically:
/// not isotropic, so the evaluator keeps both axes.
fn anisotropic_evaluator(p: &Problem) -> Arc<Evaluator> {
    let mut model = samd_opt::study::build(p).unwrap().model;
    let link = model
        .links
        .iter_mut()
        .find(|l| l.a == Point::Support(0) && l.b.is_none())
        .unwrap();
    link.stiffness_n_per_m[1][1] *= 1.4;
    let ev = evaluator_on(p, model);
    assert_eq!(ev.axes, 2);
    ev
}

fn evaluator_on(p: &Problem, model: samd_opt::model::Model) -> Arc<Evaluator> {
    let sys = LinearSystem::with_cutoff(model.clone(), vec![], None).unwrap();
    let resp: Vec<Point> = model.disks.iter().map(|d| Point::Rotor(d.node)).collect();
    let speeds: Vec<f64> = (0..=150)
        .map(|k| rpm_to_rad_s(2500.0 + 10.0 * k as f64))
        .collect();
    let sites: Vec<_> = p.dampers.iter().map(|d| d.site.clone()).collect();
    Arc::new(Evaluator::new(&sys, &sites, &p.cases, &resp, &speeds).unwrap())
}

/// The largest difference between two speed data sets' values, relative
/// to the largest value of each load column (the unbalance columns and
/// the unit loads) over the slots.
fn speed_data_error(
    a: &samd_opt::optimise::evaluator::SpeedData,
    b: &samd_opt::optimise::evaluator::SpeedData,
) -> f64 {
    let col_err = |x: &dyn Fn(usize) -> Vec<(f64, f64)>, n: usize| {
        (0..n)
            .map(|c| {
                let v = x(c);
                let scale = v.iter().map(|p| p.1).fold(0.0, f64::max);
                v.iter().map(|p| p.0).fold(0.0, f64::max) / scale
            })
            .fold(0.0, f64::max)
    };
    let x0 = |c: usize| {
        a.x0.iter()
            .zip(&b.x0)
            .map(|(p, q)| ((p[c] - q[c]).norm(), q[c].norm()))
            .collect()
    };
    let w = |c: usize| {
        a.w.iter()
            .zip(&b.w)
            .map(|(p, q)| ((p[c] - q[c]).norm(), q[c].norm()))
            .collect()
    };
    col_err(&x0, b.x0[0].len()).max(col_err(&w, b.w[0].len()))
}

/// The largest error of `ev`'s grid data against the rebuilt rotor
/// `rebuilt`'s ([`speed_data_error`]), and the rebuilt rotor's round-off:
/// its own two routes (the full solve and its reduced model at the grid
/// speed) differ by it.
fn grid_error(ev: &Evaluator, rebuilt: &Evaluator) -> (f64, f64) {
    let (mut e, mut floor) = (0.0f64, 0.0f64);
    for (k, (a, b)) in ev.grid.iter().zip(&rebuilt.grid).enumerate() {
        e = e.max(speed_data_error(a, b));
        floor = floor.max(speed_data_error(
            &rebuilt.speed_data_near(k, b.omega).unwrap(),
            b,
        ));
    }
    (e, floor)
}

/// The push-through rotor against the rebuilt one's full FE solve at every
/// grid speed and at three speeds off the grid, to the rebuilt rotor's own
/// round-off (the largest difference of its two routes, the full solve and
/// its reduced model, at the grid speeds; 1e-10 at least); returns the
/// largest error of the off-grid update of the reduced nominal rotor and
/// the largest round-off floor.
fn check_update(ev: &Arc<Evaluator>, tol: &Tolerances, scenarios: &[Scenario]) -> (f64, f64) {
    let pushed = robust::members_pushed(ev, tol, scenarios.to_vec()).unwrap();
    let (mut off, mut floors) = (0.0f64, 0.0f64);
    for (m, s) in pushed.iter().zip(scenarios) {
        let r = robust::member(ev, tol, s.clone()).unwrap();
        assert!(!Arc::ptr_eq(&m.ev, ev), "{s:?} left the rotor nominal");
        let (mut e, floor) = grid_error(&m.ev, &r.ev);
        for k in [20, 75, 140] {
            let w = 0.5 * (ev.grid[k].omega + ev.grid[k + 1].omega);
            let full = r.ev.speed_data(w).unwrap();
            e = e.max(speed_data_error(&m.ev.speed_data(w).unwrap(), &full));
            off = off.max(speed_data_error(
                &m.ev.speed_data_near(k, w).unwrap(),
                &full,
            ));
        }
        assert!(
            e <= 1e-10f64.max(4.0 * floor),
            "{s:?}: {e:e}, floor {floor:e}"
        );
        floors = floors.max(floor);
    }
    (off, floors)
}

fn lp_rotor_tolerances(p: &Problem) -> Tolerances {
    p.tolerances.clone()
}

/// Each rotor-side coordinate of `tol` alone at both ends of its range,
/// then six random scenarios.
fn rotor_side_scenarios(tol: &Tolerances) -> Vec<Scenario> {
    let ends = tol.ends();
    let mut scenarios = Vec::new();
    for (k, ((t, _), e)) in tol.coordinates().zip(&ends).enumerate() {
        if !t.parameter.is_damper_side() {
            scenarios.push(tol.axis(k, e.0));
            scenarios.push(tol.axis(k, e.1));
        }
    }
    scenarios.extend((0..6).map(|i| tol.sample(11, i)));
    scenarios
}

// Truth: the scenario's rotor rebuilt (its model changed, assembled and
// solved in full at each speed) is the same linear system as the nominal
// one updated by the push-through identity: every response at every
// grid speed and at speeds off the grid (the unbalance columns and the
// unit loads at the dampers, relative to each column's largest value)
// agrees to the round-off of the rebuilt rotor's own solves (its full
// solve against its reduced model at the grid speeds: 1e-11 far from the
// criticals, up to 8e-10 near them; the bound is 4 times that), for each
// rotor-side tolerance kind alone at both ends of its range and for
// random scenarios of lp_rotor's file. The update of the reduced nominal
// rotor off the grid (the peak refinement's) meets the same bound: the
// reduced model's interpolation error is below the round-off here.
#[test]
fn a_pushed_through_scenario_is_the_rebuilt_rotor() {
    let p = lp_rotor();
    let (ev, _, _) = setup_of(&p);
    let tol = lp_rotor_tolerances(&p);
    let scenarios = rotor_side_scenarios(&tol);
    let (off, floor) = check_update(&ev, &tol, &scenarios);
    assert!(off <= 4.0 * floor, "off-grid {off:e}, floor {floor:e}");
}

// Truth: as above, on a rotor that is not isotropic (one support spring
// stiffer vertically, so both axes are kept and the update acts on 2x2
// blocks per point).
#[test]
fn a_pushed_through_scenario_of_an_anisotropic_rotor_is_the_rebuilt_rotor() {
    let p = lp_rotor();
    let ev = anisotropic_evaluator(&p);
    let tol = lp_rotor_tolerances(&p);
    let scenarios: Vec<Scenario> = (0..4).map(|i| tol.sample(12, i)).collect();
    let (off, floor) = check_update(&ev, &tol, &scenarios);
    assert!(off <= 4.0 * floor, "off-grid {off:e}, floor {floor:e}");
}

// Truth: the Monte Carlo with every sample's rotor rebuilt (its own FE
// assembly and solves) is the same computation by another route: each
// sample's band peak, so every percentile, agrees with the push-through
// Monte Carlo to the solves' round-off (bounded by 1e-8 relative; the
// figures are the refined peaks, whose off-grid solves go through two
// different reduced models, each exact at the grid speeds).
#[test]
fn monte_carlo_percentiles_match_the_rebuilt_rotors() {
    let p = lp_rotor();
    let (ev, spec, hand) = setup_of(&p);
    let tol = lp_rotor_tolerances(&p);
    let designs = vec![None, Some(hand)];
    let a = robust::monte_carlo(robust::Route::Pushed, &ev, &tol, &spec, &designs, 40, 7).unwrap();
    let b = robust::monte_carlo(robust::Route::Rebuilt, &ev, &tol, &spec, &designs, 40, 7).unwrap();
    let mut worst = 0.0f64;
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.scenario, y.scenario);
        assert_eq!((&x.holds, &x.static_stable), (&y.holds, &y.static_stable));
        for (u, v) in x.peak_m.iter().zip(&y.peak_m) {
            worst = worst.max((u - v).abs() / v);
        }
    }
    for d in 0..designs.len() {
        let (u, v) = (
            robust::distribution(&a, d, Some(1e-3)),
            robust::distribution(&b, d, Some(1e-3)),
        );
        for (s, t) in [
            (u.p50_m, v.p50_m),
            (u.p90_m, v.p90_m),
            (u.p99_m, v.p99_m),
            (u.max_m, v.max_m),
        ] {
            assert!((s - t).abs() <= 1e-8 * t, "design {d}: {s} vs {t}");
        }
    }
    eprintln!("largest relative difference of a sample's peak: {worst:e}");
    assert!(worst <= 1e-8, "{worst:e}");
}

// Truth: the scenario's rotor rebuilt (its model changed, assembled and
// solved in full at every grid speed). The updated rotor's grid (the
// push-through update of the nominal one) agrees with the rebuilt one's
// to the rebuilt rotor's own round-off (as above); off the grid both
// solve the same reduced model of the same system on the same full
// solutions at the three grid speeds, so they agree to the bit; and so
// does every Monte Carlo sample's band peak, with its constraints held
// and its static stability the same, for each rotor-side tolerance kind
// alone at both ends of its range and for random scenarios of lp_rotor's
// file.
#[test]
fn an_updated_scenario_is_the_rebuilt_rotor() {
    let p = lp_rotor();
    let (ev, spec, hand) = setup_of(&p);
    let tol = lp_rotor_tolerances(&p);
    let scenarios = rotor_side_scenarios(&tol);
    let basis = robust::basis_of(&ev, &tol).unwrap();
    let updated = robust::members_updated(&ev, basis.as_ref(), &tol, scenarios.clone());
    for (m, s) in updated.iter().zip(&scenarios) {
        let r = robust::member(&ev, &tol, s.clone()).unwrap();
        assert!(!Arc::ptr_eq(&m.ev, &ev), "{s:?} left the rotor nominal");
        let (e, floor) = grid_error(&m.ev, &r.ev);
        assert!(
            e <= 1e-10f64.max(4.0 * floor),
            "{s:?}: {e:e}, floor {floor:e}"
        );
        for k in [0, 20, 75, 149] {
            let w = 0.5 * (ev.grid[k].omega + ev.grid[k + 1].omega);
            let (a, b) = (
                m.ev.speed_data_near(k, w).unwrap(),
                r.ev.speed_data_near(k, w).unwrap(),
            );
            assert_eq!((&a.x0, &a.w), (&b.x0, &b.w), "{s:?} at grid {k}");
        }
    }
    let designs = vec![None, Some(hand)];
    let a = robust::monte_carlo(robust::Route::Updated, &ev, &tol, &spec, &designs, 40, 7).unwrap();
    let b = robust::monte_carlo(robust::Route::Rebuilt, &ev, &tol, &spec, &designs, 40, 7).unwrap();
    assert_eq!(a, b);
}

/// The baseline's band peak as each golden-section search found it on
/// its own: the reduced rotor solved for the curve's slots (one per axis)
/// and its case's load columns alone at every speed the search tries.
/// One axis: forward whirl, the worst phases' moduli added; two axes: a
/// concrete case's orbit is its forward and backward circles' radii
/// added, the worst phase's the worst ellipse's major semi-axis.
fn baseline_peak_searched_alone(ev: &Evaluator) -> f64 {
    use samd_opt::optimise::evaluator::{PointKind, SearchScratch};
    let ax = ev.axes;
    let n = ev.grid.len();
    let mut scratch = SearchScratch::default();
    let mut best: f64 = 0.0;
    let orbit = |v: &[c64], c: usize| -> f64 {
        if ax == 1 {
            return v.iter().map(|x| x.norm()).sum();
        }
        let (x, y) = v.split_at(v.len() / 2);
        if ev.cases[c].is_concrete() {
            let i = c64::new(0.0, 1.0);
            return ((x[0] + i * y[0]) * 0.5).norm() + ((x[0] - i * y[0]) * 0.5).norm();
        }
        let xy: Vec<(c64, c64)> = x.iter().copied().zip(y.iter().copied()).collect();
        samd_opt::analysis::worst_phase::worst_phase(&xy).major_m
    };
    for p in (0..ev.points.len()).filter(|&p| ev.points[p].1 == PointKind::Response) {
        let slots: Vec<usize> = (ax * p..ax * (p + 1)).collect();
        for (c, cols) in ev.columns.1.iter().enumerate() {
            let a: Vec<f64> = ev
                .grid
                .iter()
                .map(|s| {
                    let v: Vec<c64> = slots
                        .iter()
                        .flat_map(|&k| s.x0[k][cols.clone()].iter().copied())
                        .collect();
                    orbit(&v, c)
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
                let mut f = |w: f64| -> f64 {
                    let v = ev
                        .x0_near(i, w, &slots, cols.clone(), &mut scratch)
                        .unwrap();
                    orbit(v, c)
                };
                let (mut lo, mut hi) = (
                    ev.grid[i.saturating_sub(1)].omega,
                    ev.grid[(i + 1).min(n - 1)].omega,
                );
                let g = 0.5 * (5f64.sqrt() - 1.0);
                let (mut x1, mut x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
                let (mut f1, mut f2) = (f(x1), f(x2));
                while hi - lo > 1e-9 * hi.max(1.0) {
                    if f1 > f2 {
                        (hi, x2, f2) = (x2, x1, f1);
                        x1 = hi - g * (hi - lo);
                        f1 = f(x1);
                    } else {
                        (lo, x1, f1) = (x1, x2, f2);
                        x2 = lo + g * (hi - lo);
                        f2 = f(x2);
                    }
                }
                best = best.max(f1.max(f2));
            }
        }
    }
    best
}

/// The baseline's band peak from the shared solves against each search
/// alone, to the bit, on `ev`'s rotor and on `scenarios` of the problem's
/// tolerances (their grids updated from `ev`'s).
fn shared_solves_are_each_search_s_own(p: &Problem, ev: &Arc<Evaluator>, scenarios: u64) {
    let tol = &p.tolerances;
    let basis = robust::basis_of(ev, tol).unwrap();
    let mut rotors = vec![ev.clone()];
    for i in 0..scenarios {
        rotors.push(robust::member_updated(ev, basis.as_ref(), tol, tol.sample(7, i)).ev);
    }
    for e in &rotors {
        let shared = robust::baseline_peak_m(e).unwrap();
        let alone = baseline_peak_searched_alone(e);
        assert!(shared > 0.0);
        assert_eq!(shared.to_bits(), alone.to_bits(), "{shared} vs {alone}");
    }
}

// Truth: each golden-section search solved on its own, as the baseline
// searched before its searches shared their solves: at every speed tried,
// the reduced rotor solved for that curve's slot and its case's columns
// alone (`Evaluator::x0_near`, checked against the FE sweep by
// `the_baseline_band_peak_is_the_fe_sweep_s_over_every_case`). Solving
// each speed once for every response slot and load column changes no
// value: the band peak is the same to the bit, on the nominal rotor and on
// four scenarios' rotors (their grids updated, their own reduced rotors
// off the grid), whose searches around one grid speed try the same speeds.
#[test]
fn the_baseline_s_shared_solves_give_each_search_s_own_peak_to_the_bit() {
    let p = lp_rotor();
    let (ev, _, _) = setup_of(&p);
    shared_solves_are_each_search_s_own(&p, &ev, 4);
}

// Truth: as above, on a rotor that is not isotropic (one support spring
// stiffer vertically): both axes are kept, each response point has two
// slots, and the shared solve's rows must be read as the point's x and y
// (review15: the two-axis indexing of `baseline_peak_m` had no test).
// Each search alone, its own two slots solved at every speed it tries,
// gives the same band peak to the bit, nominal and on two scenarios.
#[test]
fn the_two_axis_baseline_s_shared_solves_give_each_search_s_own_peak_to_the_bit() {
    let p = lp_rotor();
    let ev = anisotropic_evaluator(&p);
    shared_solves_are_each_search_s_own(&p, &ev, 2);
}
