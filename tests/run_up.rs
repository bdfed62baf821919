//! The run-up measure (the transient through the profile, full and
//! Craig-Bampton reduced) against independent truths.

mod common;
use common::lp_rotor;
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::{orbit_major, LinearSystem};
use samd_opt::input::run_up::Operation;
use samd_opt::input::Problem;
use samd_opt::model::{dof, Dof, Link, Point};
use samd_opt::optimise::run_up::{RunUpModel, Windowed};
use samd_opt::study::run_up::Setup;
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
