//! The nonlinear transient solver against independent truths.

mod common;
use common::lp_rotor;
use faer::c64;
use samd_opt::analysis::spectrum::orbit_figures;
use samd_opt::analysis::transient::{
    simulate, InitialState, Limit, Outcome, Quantity, Scheme, SpeedProfile, TransientSettings,
};
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::{orbit_major, LinearSystem};
use samd_opt::checkpoint::{Cancel, Store};
use samd_opt::damper::FittedDamper;
use samd_opt::damper::Impedance;
use samd_opt::model::Point;
use samd_opt::model::{dof, Axis, Dof};
use samd_opt::study::observe::Silent;
use samd_opt::study::transient_run::{run, run_checked, TransientJob};
use samd_opt::study::work::{TransientKey, Work};
use samd_opt::study::DesignKind;
use samd_opt::units::rpm_to_rad_s;

/// Disk `i`'s (at `node`) 1x orbit major semi-axis in the history from step
/// `k0`, and the harmonic one of the amplitudes `x` (first case), at `w`.
fn one_x_against_harmonic(
    h: &samd_opt::analysis::transient::History,
    k0: usize,
    i: usize,
    node: usize,
    x: &faer::Mat<c64>,
    w: f64,
) -> (f64, f64) {
    let fig = orbit_figures(
        &h.t[k0..],
        &h.series(Quantity::Disk(i), Axis::X).unwrap()[k0..],
        &h.series(Quantity::Disk(i), Axis::Y).unwrap()[k0..],
        w,
    );
    let dx = dof::rotor(node, Dof::X);
    (fig.one_x_major_m, orbit_major(x[(dx, 0)], x[(dx + 1, 0)]))
}

// Truth: the harmonic solution. With the bearings as linear springs and no
// gravity, started on the harmonic orbit (displacements, velocities and
// electromagnet forces), the transient must stay on it: the 1x orbit of
// each disk, and the damper force against Z(i w) u, within 0.5 %.
#[test]
fn linear_limit_matches_the_harmonic_response() {
    let p = lp_rotor();
    let b = samd_opt::study::build(&p).unwrap();
    let hand = p.hand_dampers().unwrap();
    let sys = LinearSystem::new(b.model.clone(), hand.clone()).unwrap();
    let w = rpm_to_rad_s(3000.0);
    let case = &p.cases[1];
    let x = response_at(&sys, std::slice::from_ref(case), w).unwrap();
    let n = sys.dofs();
    let q: Vec<f64> = (0..n).map(|i| x[(i, 0)].re).collect();
    let v: Vec<f64> = (0..n).map(|i| (c64::new(0.0, w) * x[(i, 0)]).re).collect();
    let mut f = Vec::new();
    for d in &hand {
        let z = d.site.impedance_at_speed(&d.design, w);
        let xs = sys.model.x_dof(Point::Support(d.site.support));
        for a in 0..2 {
            // F_em = k_EM u / (1 + i w / w_RL)
            f.push(
                (c64::new(z.k_em_n_per_m, 0.0) * x[(xs + a, 0)] / c64::new(1.0, w / z.w_rl_rad_s))
                    .re,
            );
        }
    }
    let settings = TransientSettings {
        duration_s: 0.1,
        gravity_m_per_s2: 0.0,
        linear_bearings: true,
        ..Default::default()
    };
    let r = simulate(
        &b.model,
        &hand,
        case,
        &SpeedProfile::Constant(w),
        &InitialState { q, v, f },
        &settings,
    )
    .unwrap();
    let h = &r.history;
    let k0 = h.t.len() / 2;
    for (i, d) in b.model.disks.iter().enumerate() {
        let (one_x, exact) = one_x_against_harmonic(h, k0, i, d.node, &x, w);
        let err = (one_x - exact).abs() / exact;
        println!(
            "disk {}: transient {:.4} um, harmonic {:.4} um, error {err:.2e}",
            d.name,
            one_x * 1e6,
            exact * 1e6
        );
        assert!(err < 5e-3, "{err}");
    }
    // damper force amplitude against |Z(i w)| |u|
    for (j, d) in hand.iter().enumerate() {
        let fx = h.series(Quantity::Damper(j), Axis::X).unwrap();
        let amp = fx[k0..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let xs = sys.model.x_dof(Point::Support(d.site.support));
        let exact =
            (Impedance::of(&d.design, &d.site.geometry).at(c64::new(0.0, w)) * x[(xs, 0)]).norm();
        let err = (amp - exact).abs() / exact;
        println!("damper {j}: transient {amp:.5} N, Z(iw) u {exact:.5} N, error {err:.2e}");
        assert!(err < 5e-3, "{err}");
    }
}

fn energy(m: &faer::Mat<f64>, k: &faer::Mat<f64>, q: &[f64], v: &[f64]) -> f64 {
    let n = q.len();
    let mut e = 0.0;
    for i in 0..n {
        for j in 0..n {
            e += 0.5 * (v[i] * m[(i, j)] * v[j] + q[i] * k[(i, j)] * q[j]);
        }
    }
    e
}

// Truth: an undamped, non-rotating system conserves energy; the schemes'
// error shrinks at least as their order (2) predicts when the step is halved,
// and the average-acceleration Newmark scheme conserves it to round-off, as
// does generalised-alpha at spectral radius 1 (Chung and Hulbert 1993: then
// alpha_m = alpha_f = 1/2, the trapezoidal rule again).
#[test]
fn energy_error_shrinks_with_the_step() {
    let s = common::section(0.02, 0.0, common::RHO, 0.886);
    let mut m = common::shaft(0.6, 6, s);
    let nn = m.rotor_nodes();
    m.disks = vec![common::disk(3, 5.0, 0.01, 0.005, 0.0)];
    m.links = vec![
        common::ground(0, 2e6, 0.0, 0.0),
        common::ground(nn - 1, 2e6, 0.0, 0.0),
    ];
    let sys = LinearSystem::new(m.clone(), vec![]).unwrap();
    let n = sys.dofs();
    // start from the first mode shape: the schemes' asymptotic regime
    // (w dt from 0.1 down); content at high frequencies is damped by
    // Wilson-theta on purpose and would swamp the order
    let q0: Vec<f64> = (0..n).map(|i| 1e-4 * sys.basis.phi[(i, 0)]).collect();
    let e0 = energy(&sys.matrices.M, &sys.matrices.K, &q0, &vec![0.0; n]);
    let case = samd_opt::model::UnbalanceCase::phased("none", vec![0.0]);
    let run = |dt: f64, scheme: Scheme| {
        let st = TransientSettings {
            dt_s: dt,
            duration_s: 0.08,
            gravity_m_per_s2: 0.0,
            linear_bearings: true,
            scheme,
            ..Default::default()
        };
        let r = simulate(
            &m,
            &[],
            &case,
            &SpeedProfile::Constant(0.0),
            &InitialState {
                q: q0.clone(),
                v: vec![0.0; n],
                f: vec![],
            },
            &st,
        )
        .unwrap();
        (energy(&sys.matrices.M, &sys.matrices.K, &r.last.q, &r.last.v) - e0).abs() / e0
    };
    let errs: Vec<f64> = [4e-4, 2e-4, 1e-4]
        .iter()
        .map(|&dt| run(dt, Scheme::WilsonTheta(1.4)))
        .collect();
    println!("Wilson-theta energy errors {errs:?}");
    assert!(
        errs[1] < errs[0] / 3.0 && errs[2] < errs[1] / 3.0,
        "{errs:?}"
    );
    let newmark = run(2e-4, Scheme::NewmarkAverage);
    println!("Newmark average acceleration energy error {newmark:e}");
    assert!(newmark < 1e-8);
    let alpha: Vec<f64> = [4e-4, 2e-4, 1e-4]
        .iter()
        .map(|&dt| run(dt, Scheme::GeneralisedAlpha(0.7)))
        .collect();
    println!("generalised-alpha (rho 0.7) energy errors {alpha:?}");
    assert!(
        alpha[1] < alpha[0] / 3.5 && alpha[2] < alpha[1] / 3.5,
        "{alpha:?}"
    );
    let trapezoidal = run(2e-4, Scheme::GeneralisedAlpha(1.0));
    println!("generalised-alpha (rho 1) energy error {trapezoidal:e}");
    assert!(trapezoidal < 1e-8);
}

// Truth: the static solver. Started at rest at the centre (inside the
// clearance) with heavy support damping and no unbalance, the rotor falls
// onto its bearings and settles at the static equilibrium.
#[test]
fn transient_settles_at_the_static_equilibrium() {
    let p = lp_rotor();
    let mut b = samd_opt::study::build(&p).unwrap();
    for l in &mut b.model.links {
        l.damping_ns_per_m = [[3000.0, 0.0], [0.0, 3000.0]];
    }
    let n = b.model.dofs();
    let case = samd_opt::model::UnbalanceCase::phased("none", vec![0.0, 0.0]);
    let mut model = b.model.clone();
    for d in &mut model.disks {
        d.eccentricity_m = 0.0;
    }
    let st = TransientSettings {
        duration_s: 0.4,
        ..Default::default()
    };
    let r = simulate(
        &model,
        &[],
        &case,
        &SpeedProfile::Constant(0.0),
        &InitialState {
            q: vec![0.0; n],
            v: vec![0.0; n],
            f: vec![],
        },
        &st,
    )
    .unwrap();
    let q_static = &b.static_equilibrium.as_ref().unwrap().q;
    for d in &model.disks {
        let y = dof::rotor(d.node, Dof::Y);
        let (a, e) = (r.last.q[y], q_static[y]);
        println!(
            "disk {} y: transient {:.4} um, static {:.4} um",
            d.name,
            a * 1e6,
            e * 1e6
        );
        assert!((a - e).abs() < 1e-3 * e.abs(), "{a} vs {e}");
    }
}

// Truth: the physical limits of the state. A damper whose air gap is
// smaller than its support's static sag (the support's share of the weight
// over its stiffness, about 60 um on lp_rotor) must stop the run at once,
// and a gap just above the static sag lets the unbalance at the critical
// speed carry the support into it a few revolutions later: the run stops
// there, at the first instant the support's orbit radius (recomputed here
// from the kept history) reaches the gap, with the history kept up to that
// instant. A ball bearing pushed 1 mm into its races, far beyond the Hertz
// law's range (1 % of the ball diameter), stops at once too. The stops are
// verdicts, not errors.
#[test]
fn air_gap_and_bearing_limits_stop_the_run_and_keep_the_history() {
    let p = lp_rotor();
    let b = samd_opt::study::build(&p).unwrap();
    let n = b.model.dofs();
    let q0 = b.static_equilibrium.as_ref().unwrap().q.clone();
    let settings = TransientSettings {
        duration_s: 0.3,
        ..Default::default()
    };
    let start = InitialState {
        q: q0.clone(),
        v: vec![0.0; n],
        f: vec![0.0; 2 * p.dampers.len()],
    };
    let passive = |gap_m: f64| -> Vec<FittedDamper> {
        let mut hand = p.hand_dampers().unwrap();
        for d in &mut hand {
            // passive (no voltage), so only the gap changes
            d.design.gap_m = gap_m;
            d.design.v_volt = 0.0;
        }
        hand
    };
    let sag_m = (0..p.dampers.len())
        .map(|j| {
            let y = b
                .model
                .dof_map()
                .support(p.dampers[j].site.support, Axis::Y);
            q0[y].abs()
        })
        .fold(0.0, f64::max);
    let at_once = SpeedProfile::Constant(rpm_to_rad_s(1000.0));
    let r = simulate(
        &b.model,
        &passive(0.5 * sag_m),
        &p.cases[0],
        &at_once,
        &start,
        &settings,
    )
    .unwrap();
    let Outcome::Stopped(stop) = &r.outcome else {
        panic!("{:?}", r.outcome)
    };
    assert!(
        matches!(stop.limit, Limit::AirGap { .. }) && stop.time_s == 0.0,
        "{stop:?}"
    );
    assert_eq!((r.history.len(), r.steps_taken), (1, 0));

    // a gap a little above the sag: reached within the run, at the critical speed
    let gap = 1.05 * sag_m;
    let crit = SpeedProfile::Constant(rpm_to_rad_s(2820.0));
    let hand = passive(gap);
    let r = simulate(&b.model, &hand, &p.cases[0], &crit, &start, &settings).unwrap();
    let Outcome::Stopped(stop) = &r.outcome else {
        panic!("{:?}", r.outcome)
    };
    let Limit::AirGap {
        damper,
        orbit_m,
        gap_m,
    } = &stop.limit
    else {
        panic!("{stop:?}")
    };
    let h = &r.history;
    assert!(stop.time_s > 0.0 && r.steps_taken < r.steps);
    assert_eq!(
        h.len(),
        r.steps_taken + 1,
        "every step up to the stop is kept"
    );
    assert_eq!(h.t[h.len() - 1], stop.time_s);
    let j = hand.iter().position(|d| &d.site.name == damper).unwrap();
    let support = hand[j].site.support;
    let (sx, sy) = (
        h.series(Quantity::Support(support), Axis::X).unwrap(),
        h.series(Quantity::Support(support), Axis::Y).unwrap(),
    );
    let radius: Vec<f64> = sx.iter().zip(sy).map(|(x, y)| x.hypot(*y)).collect();
    assert_eq!((*gap_m, radius[h.len() - 1]), (gap, *orbit_m));
    assert!(radius[h.len() - 1] >= gap && radius[..h.len() - 1].iter().all(|r| *r < gap));

    let bearing = &b.model.bearings[0];
    let mut q = q0;
    q[dof::rotor(bearing.node, Dof::X)] += 1e-3;
    let start = InitialState {
        q,
        v: vec![0.0; n],
        f: vec![],
    };
    let r = simulate(&b.model, &[], &p.cases[0], &at_once, &start, &settings).unwrap();
    let Outcome::Stopped(stop) = &r.outcome else {
        panic!("{:?}", r.outcome)
    };
    let (what, _) = stop.limit.describe();
    assert!(
        what.contains("Hertz law") && what.contains(&bearing.name),
        "{what}"
    );
}

// A rotor on two fluid-film-like bearings whose stiffness and damping
// change strongly with speed (no cross-coupling, well damped, stable).
const SPEED_TABLE_ROTOR: &str = r#"
name = "speed_table_rotor"
[[materials]]
name = "steel"
youngs_modulus_gpa = 211.0
density_kg_per_m3 = 7810.0
shear_modulus_gpa = 81.2
[shaft]
material = "steel"
outer_diameter_mm = 50.0
shear_factor = 0.886
node_z_mm = [0.0, 150.0, 300.0, 450.0, 600.0, 750.0, 900.0]
[mesh]
refine = 1
[[disks]]
name = "wheel"
node = 4
mass_kg = 20.0
polar_inertia_kg_m2 = 0.2
diametral_inertia_kg_m2 = 0.1
eccentricity_um = 20.0
[[bearings]]
name = "left"
node = 2
type = "linear"
[bearings.coefficients]
speeds_rpm = [0.0, 3000.0, 6000.0, 9000.0]
kxx_n_per_m = [4.0e6, 8.0e6, 1.6e7, 2.2e7]
kyy_n_per_m = [5.0e6, 1.0e7, 1.9e7, 2.6e7]
cxx_ns_per_m = [6000.0, 5000.0, 4000.0, 3500.0]
cyy_ns_per_m = [7000.0, 5800.0, 4600.0, 4000.0]
[[bearings]]
name = "right"
node = 6
type = "linear"
[bearings.coefficients]
speeds_rpm = [0.0, 3000.0, 6000.0, 9000.0]
kxx_n_per_m = [4.0e6, 8.0e6, 1.6e7, 2.2e7]
kyy_n_per_m = [5.0e6, 1.0e7, 1.9e7, 2.6e7]
cxx_ns_per_m = [6000.0, 5000.0, 4000.0, 3500.0]
cyy_ns_per_m = [7000.0, 5800.0, 4600.0, 4000.0]
[operating]
band_rpm = [3000.0, 7000.0]
"#;

// Truth: the harmonic response with the coefficients of the speed. The
// rotor above runs up from 2000 to 6000 rpm and holds there: once the
// start has died away, its 1x orbit is the harmonic one with the 6000 rpm
// coefficients, and far from the one with the table's first ones (so the
// test fails if the run-up does not follow the table).
#[test]
fn a_run_up_follows_speed_dependent_coefficients() {
    let p =
        samd_opt::input::Problem::from_toml(SPEED_TABLE_ROTOR, "speed_table_rotor.toml").unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let n = b.model.dofs();
    let w = rpm_to_rad_s(6000.0);
    let profile = SpeedProfile::Table(vec![(0.0, rpm_to_rad_s(2000.0)), (0.2, w), (1.2, w)]);
    let settings = TransientSettings {
        duration_s: 1.2,
        gravity_m_per_s2: 0.0,
        ..Default::default()
    };
    let start = InitialState {
        q: vec![0.0; n],
        v: vec![0.0; n],
        f: vec![],
    };
    let r = simulate(&b.model, &[], &p.cases[0], &profile, &start, &settings).unwrap();
    let h = &r.history;
    let k0 = h.t.len() - (0.2 / settings.dt_s) as usize;
    let at_speed = LinearSystem::new(b.model.clone(), vec![]).unwrap();
    let first = LinearSystem::new(b.model.at_speed(0.0), vec![]).unwrap();
    let x = response_at(&at_speed, &p.cases, w).unwrap();
    let x_first = response_at(&first, &p.cases, w).unwrap();
    for (i, d) in b.model.disks.iter().enumerate() {
        let (one_x, exact) = one_x_against_harmonic(h, k0, i, d.node, &x, w);
        let dx = dof::rotor(d.node, Dof::X);
        let wrong = orbit_major(x_first[(dx, 0)], x_first[(dx + 1, 0)]);
        let err = (one_x - exact).abs() / exact;
        println!(
            "disk {}: transient {:.4} um, harmonic at speed {:.4} um ({err:.2e}), with the first coefficients {:.4} um",
            d.name,
            one_x * 1e6,
            exact * 1e6,
            wrong * 1e6
        );
        assert!(err < 5e-3, "{err}");
        assert!(
            (wrong - exact).abs() / exact > 5e-2,
            "the coefficients barely matter here"
        );
    }
}

/// lp_rotor's first forward critical speed without dampers (2820 rpm,
/// summary.json `critical_speeds`), where `run` makes its first check.
const FIRST_CRITICAL_RPM: f64 = 2820.35;
/// Its second one (3558 rpm).
const SECOND_CRITICAL_RPM: f64 = 3558.04;

// Truth: the harmonic solution, which the linear-bearing run of a check's
// mechanisms must reach once settled; at lp_rotor's second forward
// critical speed (no dampers, couple case) the resonance is sharp enough
// that a step's period error shows (second order: 0.1 % at 2.5e-5 s).
// `run`'s constant-speed checks moved from Wilson-theta 1.4 at 1e-4 s (the
// paper's) to `CHECK_SCHEME` at `CHECK_DT_S`, fewer steps, on the evidence
// that it is at least as exact: here its error must be no larger than
// Wilson-theta's at 1e-4 s (benches/README.md session 17: 1.4 % against
// 1.8 %).
#[test]
fn the_checks_scheme_and_step_are_at_least_as_exact_as_wilson_theta_at_1e_4_s() {
    use samd_opt::study::mechanisms::{mechanism_duration_s, mechanism_run, BearingModel};
    use samd_opt::study::transient_run::{CHECK_DT_S, CHECK_SCHEME};
    let (p, b, case) = lp_couple();
    let w = rpm_to_rad_s(SECOND_CRITICAL_RPM);
    let (check_s, _, _) =
        samd_opt::study::transient_run::steady_plan(&p, &b, &[], case, w).unwrap();
    let harmonic = harmonic_disk_orbit_m(&p, &b, &[], case, w);
    let error = |scheme, dt_s| {
        let settings = TransientSettings {
            gravity_m_per_s2: p.analysis.gravity_m_per_s2,
            reduction_cutoff_hz: Some(samd_opt::study::mechanisms::MECHANISM_CUTOFF_HZ),
            dt_s,
            scheme,
            ..Default::default()
        };
        let duration = mechanism_duration_s(check_s);
        let r = mechanism_run(
            &p,
            &b,
            &[],
            case,
            w,
            duration,
            BearingModel::LinearBearings,
            settings,
        )
        .unwrap();
        assert!(r.steady, "{scheme:?} at {dt_s} s settles");
        (r.amplitude_m - harmonic).abs() / harmonic
    };
    let (check, wilson) = (
        error(CHECK_SCHEME, CHECK_DT_S),
        error(Scheme::WilsonTheta(1.4), 1e-4),
    );
    println!("against the harmonic {:.3} um: the checks' {check:.2e} in {:.0} % of Wilson-theta's steps, Wilson-theta at 1e-4 s {wilson:.2e}", harmonic * 1e6, 100.0 * 1e-4 / CHECK_DT_S);
    const { assert!(CHECK_DT_S >= 1e-4, "no more steps than before") };
    assert!(check <= wilson, "{check} against {wilson}");
}

/// The largest disk orbit major semi-axis of the harmonic (linear) steady
/// state at `w` in `case` with `dampers` (m).
fn harmonic_disk_orbit_m(
    p: &samd_opt::input::Problem,
    b: &samd_opt::study::Built,
    dampers: &[FittedDamper],
    case: usize,
    w: f64,
) -> f64 {
    let sys = LinearSystem::new(b.model.clone(), dampers.to_vec()).unwrap();
    let x = response_at(&sys, &p.cases[case..=case], w).unwrap();
    b.model
        .disks
        .iter()
        .map(|d| {
            let i = dof::rotor(d.node, Dof::X);
            orbit_major(x[(i, 0)], x[(i + 1, 0)])
        })
        .fold(0.0, f64::max)
}

/// lp_rotor, its build, and the couple case (the one `run`'s checks use).
fn lp_couple() -> (samd_opt::input::Problem, samd_opt::study::Built, usize) {
    let p = lp_rotor();
    let b = samd_opt::study::build(&p).unwrap();
    let case = p.cases.iter().position(|c| c.name == "couple").unwrap();
    (p, b, case)
}

// Truth: the harmonic solution. Step 1 of the decomposition (linear
// bearings, gravity, from the static equilibrium, for twice as long as
// `run`'s check, on the reduced model) must give the harmonic largest-disk
// orbit within the 0.5 % of `linear_limit_matches_the_harmonic_response`:
// without dampers at both forward critical speeds, with the hand ones at
// the second (at the first their linear orbit reaches the LPC air gap, a
// verdict, not a steady state). At the second the resonance is sharp
// enough that the step's period error shows: 1.8 % at dt 1e-4, 0.5 % at
// 5e-5, 0.1 % at 2.5e-5 (second order); it is tested at 2.5e-5.
#[test]
fn the_linear_bearing_step_equals_the_harmonic_response() {
    use samd_opt::study::mechanisms::{mechanism_duration_s, mechanism_run, BearingModel};
    let (p, b, case) = lp_couple();
    for (dampers, rpm, dt_s) in [
        (vec![], FIRST_CRITICAL_RPM, 1e-4),
        (vec![], SECOND_CRITICAL_RPM, 2.5e-5),
        (p.hand_dampers().unwrap(), SECOND_CRITICAL_RPM, 2.5e-5),
    ] {
        let w = rpm_to_rad_s(rpm);
        let (check_s, tau, _) =
            samd_opt::study::transient_run::steady_plan(&p, &b, &dampers, case, w).unwrap();
        let duration = mechanism_duration_s(check_s);
        let exact = harmonic_disk_orbit_m(&p, &b, &dampers, case, w);
        let settings = TransientSettings {
            gravity_m_per_s2: p.analysis.gravity_m_per_s2,
            reduction_cutoff_hz: Some(samd_opt::study::mechanisms::MECHANISM_CUTOFF_HZ),
            dt_s,
            ..Default::default()
        };
        let t0 = std::time::Instant::now();
        let r = mechanism_run(
            &p,
            &b,
            &dampers,
            case,
            w,
            duration,
            BearingModel::LinearBearings,
            settings,
        )
        .unwrap();
        let err = (r.amplitude_m - exact).abs() / exact;
        println!(
            "{} dampers, {rpm} rpm: {duration:.2} s ({:.1} tau), linear bearings {:.2} um, harmonic {:.2} um ({err:.2e}), steady {} ({:.1e}), {:?}, {:.2} s wall",
            dampers.len(),
            duration / tau,
            r.amplitude_m * 1e6,
            exact * 1e6,
            r.steady,
            r.envelope_change,
            r.outcome,
            t0.elapsed().as_secs_f64()
        );
        assert!(r.steady);
        assert!(err < 5e-3, "{err}");
    }
}

/// The largest disk's 1x orbit major semi-axis over the last 0.2 s of `r` at `w` (m).
fn largest_one_x(r: &samd_opt::analysis::transient::TransientResult, disks: usize, w: f64) -> f64 {
    let h = &r.history;
    let k0 = h.len() - (0.2 / (h.t[1] - h.t[0])).round() as usize;
    (0..disks)
        .map(|i| {
            orbit_figures(
                &h.t[k0..],
                &h.series(Quantity::Disk(i), Axis::X).unwrap()[k0..],
                &h.series(Quantity::Disk(i), Axis::Y).unwrap()[k0..],
                w,
            )
            .one_x_major_m
        })
        .fold(0.0, f64::max)
}

// Truth: the same physics by two paths. Step 2 of the decomposition (the
// clearance overridden to zero in the settings, its static start from the
// statics on a zero-clearance copy of the model) against lp_rotor built
// from its problem file with `clearance_um = 0` and run as the checks run
// (its own clearance, its own static equilibrium): on the full model they
// must agree to rounding (1e-9), and the reduced model the decomposition
// uses must agree within 0.5 % (the bound of the reduced run-up test),
// without dampers at both forward critical speeds.
#[test]
fn zero_clearance_by_the_settings_equals_a_bearing_without_clearance() {
    use samd_opt::study::mechanisms::{mechanism_run, BearingModel, MECHANISM_CUTOFF_HZ};
    let (p, b, case) = lp_couple();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
    let text = std::fs::read_to_string(path).unwrap();
    assert_eq!(text.matches("clearance_um = 20.0").count(), 2);
    let p0 = samd_opt::input::Problem::from_toml(
        &text.replace("clearance_um = 20.0", "clearance_um = 0.0"),
        "lp_rotor_no_clearance.toml",
    )
    .unwrap();
    let b0 = samd_opt::study::build(&p0).unwrap();
    assert!(b0
        .model
        .bearings
        .iter()
        .all(|s| s.ball.unwrap().clearance_m == 0.0));
    let n = b.model.dofs();
    for rpm in [FIRST_CRITICAL_RPM, SECOND_CRITICAL_RPM] {
        let w = rpm_to_rad_s(rpm);
        let (duration_s, _, _) =
            samd_opt::study::transient_run::steady_plan(&p, &b, &[], case, w).unwrap();
        let settings = TransientSettings {
            gravity_m_per_s2: p.analysis.gravity_m_per_s2,
            duration_s,
            ..Default::default()
        };
        let start = InitialState {
            q: b0.static_position(),
            v: vec![0.0; n],
            f: vec![],
        };
        let own = simulate(
            &b0.model,
            &[],
            &p0.cases[case],
            &SpeedProfile::Constant(w),
            &start,
            &settings,
        )
        .unwrap();
        let own = largest_one_x(&own, b.model.disks.len(), w);
        let step = |cutoff: Option<f64>| {
            let s = TransientSettings {
                reduction_cutoff_hz: cutoff,
                ..settings
            };
            mechanism_run(
                &p,
                &b,
                &[],
                case,
                w,
                duration_s,
                BearingModel::HertzNoClearance,
                s,
            )
            .unwrap()
            .amplitude_m
        };
        let (full, reduced) = (step(None), step(Some(MECHANISM_CUTOFF_HZ)));
        let (e_full, e_red) = ((full - own).abs() / own, (reduced - own).abs() / own);
        println!(
            "{rpm} rpm: clearance 0 in the file {:.4} um, step 2 full {:.4} um ({e_full:.1e}), reduced {:.4} um ({e_red:.1e})",
            own * 1e6,
            full * 1e6,
            reduced * 1e6
        );
        assert!(e_full < 1e-9, "{e_full}");
        assert!(e_red < 5e-3, "{e_red}");
    }
}

// Truth: convergence under refinement. Step 2 (Hertz contact without
// clearance, lp_rotor without dampers at its first forward critical
// speed, reduced model) at dt 2e-4, 1e-4, 5e-5, 2.5e-5: the change of the
// steady amplitude at each halving must fall, by at least half each time
// (the scheme is second order: a quarter in the limit).
#[test]
fn the_zero_clearance_step_converges_under_step_halving() {
    use samd_opt::study::mechanisms::{mechanism_run, BearingModel, MECHANISM_CUTOFF_HZ};
    let (p, b, case) = lp_couple();
    let w = rpm_to_rad_s(FIRST_CRITICAL_RPM);
    let (duration_s, _, _) =
        samd_opt::study::transient_run::steady_plan(&p, &b, &[], case, w).unwrap();
    let amps: Vec<f64> = [2e-4, 1e-4, 5e-5, 2.5e-5]
        .iter()
        .map(|&dt_s| {
            let settings = TransientSettings {
                gravity_m_per_s2: p.analysis.gravity_m_per_s2,
                reduction_cutoff_hz: Some(MECHANISM_CUTOFF_HZ),
                dt_s,
                ..Default::default()
            };
            mechanism_run(
                &p,
                &b,
                &[],
                case,
                w,
                duration_s,
                BearingModel::HertzNoClearance,
                settings,
            )
            .unwrap()
            .amplitude_m
        })
        .collect();
    let changes: Vec<f64> = amps.windows(2).map(|a| (a[1] - a[0]).abs()).collect();
    println!(
        "amplitudes {:?} um, changes {:?} um",
        amps.iter().map(|a| a * 1e6).collect::<Vec<_>>(),
        changes.iter().map(|a| a * 1e6).collect::<Vec<_>>()
    );
    for c in changes.windows(2) {
        assert!(c[1] < 0.5 * c[0], "no convergence: {changes:?}");
    }
}

/// A store that keeps nothing and a token never set: work for the
/// transient runs of a test, told to no one.
struct Quiet {
    store: Store,
    cancel: Cancel,
}

impl Quiet {
    fn new() -> Self {
        Quiet {
            store: Store::none(),
            cancel: Cancel::never(),
        }
    }

    fn work(&self) -> Work<'_> {
        Work {
            store: &self.store,
            cancel: &self.cancel,
            observer: &Silent,
        }
    }
}

/// [`baseline_job`] at the constant speed `w`, as long as `run`'s check
/// there (five time constants of the nearest forward mode).
fn settled_job(
    p: &samd_opt::input::Problem,
    b: &samd_opt::study::Built,
    case: usize,
    w: f64,
) -> TransientJob {
    let (duration, _, _) = samd_opt::study::transient_run::steady_plan(p, b, &[], case, w).unwrap();
    baseline_job(p, case, SpeedProfile::Constant(w), duration)
}

/// A transient of `p` without dampers in `case`, Wilson-theta at 1e-4 s
/// from the static equilibrium: the `transient` command's defaults.
fn baseline_job(
    p: &samd_opt::input::Problem,
    case: usize,
    profile: SpeedProfile,
    duration_s: f64,
) -> TransientJob {
    TransientJob {
        design: DesignKind::Baseline,
        dampers: vec![],
        case,
        profile,
        settings: TransientSettings {
            duration_s,
            gravity_m_per_s2: p.analysis.gravity_m_per_s2,
            ..Default::default()
        },
        from_rest: false,
        key: TransientKey::Command,
    }
}

// Truth: each rotor's run-up peak (the largest excursion of a disk from
// its static position, the first case, cage angle 0) from
// generalised-alpha (rho 0.7) at a quarter of the command's default step,
// 2.5e-5 s: a scheme other than the command's Wilson-theta, at a step
// where the two schemes' ensembles agree (lp_rotor's profile: 449.2 and
// 448.6 um over three cage angles). The `transient` command's step check
// (the run again at half the step) must say "not converged" where the
// figure at its 1e-4 s step is off that truth by more than the check's
// tolerance (the tapered rotor on ball bearings: 14 % low on
// Wilson-theta), and "converged" where it is within it (lp_rotor's own
// run-up profile without dampers: 2.9 % low). A single run through the
// clearance is chaotic (cage angles alone move lp_rotor's by 1-3 %), hence
// the tolerance (5 %, or twice what a perturbed cage angle moves the run
// by); and a halving tells only an error in its asymptotic
// range: lp_rotor run up at 1200-1500 rpm/s reads 6-7 % low at 1e-4 s
// while the halving moves it by 2 %, which the check cannot see.
#[test]
fn the_transient_step_check_flags_an_unconverged_run_and_passes_a_converged_one() {
    let quiet = Quiet::new();
    let work = quiet.work();
    let ramp = |from: f64, to: f64, rate_rpm_per_s: f64| SpeedProfile::Ramp {
        from: rpm_to_rad_s(from),
        to: rpm_to_rad_s(to),
        duration: (to - from) / rate_rpm_per_s,
    };
    for (name, p, profile, expect_converged) in [
        ("lp_rotor", lp_rotor(), ramp(2000.0, 4500.0, 500.0), true),
        (
            "tapered on balls",
            common::tapered::tapered_on_balls(),
            ramp(1500.0, 6000.0, 1000.0),
            false,
        ),
    ] {
        let b = samd_opt::study::build(&p).unwrap();
        let SpeedProfile::Ramp { duration, .. } = profile else {
            unreachable!()
        };
        let job = baseline_job(&p, 0, profile, duration);
        let r = run_checked(&p, &b, &job, &work).unwrap();
        let c = r.step_check.as_ref().unwrap();
        let truth_job = TransientJob {
            settings: TransientSettings {
                dt_s: 2.5e-5,
                scheme: Scheme::GeneralisedAlpha(0.7),
                ..job.settings
            },
            ..job.clone()
        };
        let largest = |r: &samd_opt::study::TransientReport| {
            1e-6 * r
                .disks
                .values()
                .map(|d| d.max_amplitude_um)
                .fold(0.0, f64::max)
        };
        let truth = largest(&run(&p, &b, &truth_job, &work).unwrap());
        let error = (c.check.peak_m - truth) / truth;
        println!(
            "{name}: step check {:+.2} % (scatter {:.2} %, tolerance {:.1} %, converged {}); {:.2} um at {} s against {:.2} um converged: {:+.2} %",
            100.0 * c.check.change,
            100.0 * c.scatter,
            100.0 * c.check.tolerance,
            c.check.converged,
            c.check.peak_m * 1e6,
            c.check.dt_s,
            truth * 1e6,
            100.0 * error
        );
        assert_eq!(
            c.check.peak_m,
            largest(&r),
            "{name}: the figure checked is the run's own"
        );
        assert_eq!(c.check.converged, expect_converged, "{name}");
        // the verdict matches the error the check stands for
        assert_eq!(error.abs() <= c.check.tolerance, expect_converged, "{name}");
    }
}

// Truth: lp_rotor's settled orbit at its first forward critical speed
// (couple case, no dampers, Hertz bearings with clearance, five time
// constants of the mode: `run`'s check) is chaotic: by generalised-alpha
// at 2.5e-5 s, a step where the step error is far below the scatter, the
// largest 1x orbit from three cage angles spans a range. A run at the
// command's 1e-4 s inside that range (widened by the check's 5 %) has no
// step error the scatter does not hide, and the check must not call it
// unconverged: its tolerance takes the perturbed run's scatter.
#[test]
fn the_transient_step_check_does_not_take_a_chaotic_orbit_s_scatter_for_a_step_error() {
    let quiet = Quiet::new();
    let work = quiet.work();
    let (p, b, case) = lp_couple();
    let w = rpm_to_rad_s(2820.3);
    let job = settled_job(&p, &b, case, w);
    let r = run_checked(&p, &b, &job, &work).unwrap();
    let c = r.step_check.as_ref().unwrap();
    let fine: Vec<f64> = [0.0, 0.3, 0.6]
        .iter()
        .map(|&cage| {
            let j = TransientJob {
                settings: TransientSettings {
                    dt_s: 2.5e-5,
                    scheme: Scheme::GeneralisedAlpha(0.7),
                    cage_start_rad: cage,
                    ..job.settings
                },
                ..job.clone()
            };
            let r = run(&p, &b, &j, &work).unwrap();
            1e-6 * r
                .disks
                .values()
                .map(|d| d.one_x_major_um.unwrap())
                .fold(0.0, f64::max)
        })
        .collect();
    let (lo, hi) = (
        fine.iter().copied().fold(f64::INFINITY, f64::min),
        fine.iter().copied().fold(0.0, f64::max),
    );
    println!(
        "1x orbit {:.2} um at 1e-4 s, {:.2} um at 5e-5 s ({:+.2} %), perturbed scatter {:.2} %, tolerance {:.1} %; converged runs {:.2?} um",
        c.check.peak_m * 1e6,
        c.check.half_step_peak_m * 1e6,
        100.0 * c.check.change,
        100.0 * c.scatter,
        100.0 * c.check.tolerance,
        fine.iter().map(|x| x * 1e6).collect::<Vec<_>>()
    );
    let tol = samd_opt::study::run_up::STEP_TOLERANCE;
    assert!(
        c.check.peak_m >= lo * (1.0 - tol) && c.check.peak_m <= hi * (1.0 + tol),
        "the run at 1e-4 s lies inside the converged runs' range"
    );
    assert!(
        c.check.converged,
        "the check takes the scatter for what it is"
    );
}

// Truth: sensitivity to the initial state is what parts a chaotic run from
// a regular one. Without clearance (balls preloaded by gravity: a smooth,
// stiff contact whose settled orbit at lp_rotor's first forward critical
// speed is periodic and attracts every nearby start) starting the cage 1
// mrad further, as `run`'s checks do for their scatter, must leave the
// settled 1x orbit where it was (within 0.1 %: the perturbation changes
// the run, not the physics); with the file's 20 um clearance (the balls
// rattle) the same perturbation must move it by far more (ten times).
#[test]
fn a_perturbed_cage_moves_only_a_chaotic_settled_orbit() {
    let quiet = Quiet::new();
    let work = quiet.work();
    let (p, b, case) = lp_couple();
    let w = rpm_to_rad_s(FIRST_CRITICAL_RPM);
    let largest = |r: &samd_opt::study::TransientReport| {
        r.disks
            .values()
            .map(|d| d.one_x_major_um.unwrap())
            .fold(0.0, f64::max)
    };
    let scatter = |clearance: Option<f64>| {
        let mut job = settled_job(&p, &b, case, w);
        job.settings.bearing_clearance_m = clearance;
        let a = largest(&run(&p, &b, &job, &work).unwrap());
        let z = largest(&run(&p, &b, &job.perturbed(), &work).unwrap());
        (z - a).abs() / a
    };
    let (regular, chaotic) = (scatter(Some(0.0)), scatter(None));
    println!("1 mrad of cage: {regular:.2e} without clearance, {chaotic:.2e} with it");
    assert!(regular < 1e-3, "{regular}");
    assert!(chaotic > 10.0 * regular, "{chaotic} against {regular}");
}
