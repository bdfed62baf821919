//! The semi-active magnetic damper: the paper's hand design reproduced from
//! its inputs, and the damper inside the linear analyses.

mod common;
use common::lp_rotor;
use faer::c64;
use samd_opt::analysis::modal::state_matrix;
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::{orbit_major, LinearSystem};
use samd_opt::damper::FittedDamper;
use samd_opt::damper::{DamperDesign, Impedance, PaperProcedure, MU0_H_PER_M};
use samd_opt::model::Point;

fn hand() -> (samd_opt::input::Problem, Vec<FittedDamper>) {
    let p = lp_rotor();
    let h = p.hand_dampers().unwrap();
    (p, h)
}

fn by_name<'a>(h: &'a [FittedDamper], name: &str) -> &'a FittedDamper {
    h.iter().find(|d| d.site.name == name).unwrap()
}

// Truth: MODEL.md section 5 (the paper's section 4), to the printed precision.
#[test]
fn paper_hand_design_numbers() {
    let (p, h) = hand();
    let lpc = by_name(&h, "LPC");
    let lpt = by_name(&h, "LPT");
    let (pc, pt) = (
        lpc.design.properties(&lpc.site.geometry),
        lpt.design.properties(&lpt.site.geometry),
    );
    assert!((pc.l0_h - 2.5e-3).abs() < 1e-12 && (pt.l0_h - 3.7e-3).abs() < 1e-12);
    assert!((pc.w_rl_rad_s - 440.0).abs() < 1e-9, "{}", pc.w_rl_rad_s);
    assert!((pt.w_rl_rad_s - 500.0).abs() < 1e-9, "{}", pt.w_rl_rad_s);
    // c by the paper's arithmetic
    let c_lpc = samd_opt::damper::paper_damping(0.0043, 300e3, 0.287);
    let c_lpt = samd_opt::damper::paper_damping(0.003, 300e3, 0.19);
    assert_eq!(format!("{c_lpc:.3}"), "4.396");
    assert!((c_lpt - 3.7696).abs() < 1e-4, "{c_lpt}");
    // k_m = c w_RL: the paper rounds c to 4.396 first for the LPC
    assert!((4.396 * pc.w_rl_rad_s - 1934.24).abs() < 1e-9);
    assert!(
        (lpc.design.k_m_n_per_m - 1934.24).abs() / 1934.24 < 1e-4,
        "{}",
        lpc.design.k_m_n_per_m
    );
    assert!(
        (lpt.design.k_m_n_per_m - 1884.84).abs() < 0.01,
        "{}",
        lpt.design.k_m_n_per_m
    );
    // zeros: the LPT matches the paper's 365 (truncated); the LPC does not
    assert!((pt.w_z_rad_s - 365.6).abs() < 0.05, "{}", pt.w_z_rad_s);
    assert_eq!(pt.w_z_rad_s.floor(), 365.0);
    assert!(
        (pc.w_z_rad_s - 289.6).abs() < 0.1,
        "formula zero {}",
        pc.w_z_rad_s
    );
    let paper_lpc_zero = 258.0;
    assert!(
        (pc.w_z_rad_s - paper_lpc_zero).abs() > 30.0,
        "the paper's LPC zero is inconsistent with V = 0.2 V"
    );
    let at_220 = DamperDesign {
        v_volt: 0.220,
        ..lpc.design
    }
    .properties(&lpc.site.geometry);
    assert!(
        (at_220.w_z_rad_s - paper_lpc_zero).abs() < 0.5,
        "V = 0.220 V gives the paper's 258: {}",
        at_220.w_z_rad_s
    );
    let _ = p;
}

// Truth: the algebra of MODEL.md section 4 and the paper's section 3.2:
// the power identity, N^2 A from L0, and the procedure run forward gives R back.
#[test]
fn power_identity_and_procedure() {
    let (p, h) = hand();
    for d in &h {
        let q = d.design.properties(&d.site.geometry);
        let identity = 0.5
            * d.design.gap_m.powi(2)
            * q.w_rl_rad_s
            * d.design.k_m_n_per_m
            * (1.0 - q.w_z_rad_s / q.w_rl_rad_s);
        assert!((q.power_w - identity).abs() < 1e-12 * q.power_w);
        let n2a = d.design.n_turns.powi(2) * d.site.geometry.pole_area_m2;
        assert!((n2a - 2.0 * d.design.gap_m * q.l0_h / MU0_H_PER_M).abs() < 1e-12 * n2a);
        let sup = &p.supports[d.site.support];
        let zeta = p
            .dampers
            .iter()
            .find(|x| x.site.name == d.site.name)
            .unwrap()
            .hand_damping_ratio
            .unwrap();
        let back = PaperProcedure {
            damping_ratio: zeta,
            support_mass_kg: sup.mass_kg,
            support_stiffness_n_per_m: sup.stiffness_n_per_m,
            pole_rad_s: q.w_rl_rad_s,
            zero_rad_s: q.w_z_rad_s,
            gap_m: d.design.gap_m,
            voltage_v: d.design.v_volt,
        }
        .solve();
        assert!(
            (back.r_ohm - d.design.r_ohm).abs() < 1e-9,
            "{} vs {}",
            back.r_ohm,
            d.design.r_ohm
        );
        assert!((back.l0_h - q.l0_h).abs() < 1e-12);
    }
    // MODEL.md: c_eq of the LPC design at 2684 rpm is about 1.07 N s/m, not 4.40
    let lpc = by_name(&h, "LPC");
    let c = Impedance::of(&lpc.design, &lpc.site.geometry)
        .c_eq_ns_per_m(2684.0 * std::f64::consts::PI / 30.0);
    assert!((c - 1.07).abs() < 0.01, "{c}");
}

// Truth: the first-order model with one electromagnet state per axis has, in
// steady state, exactly the response of the harmonic model with Z(i w):
// solve (i w I - A) z = b F in the state space and compare.
#[test]
fn state_space_damper_equals_harmonic_impedance() {
    let (p, h) = hand();
    let b = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::new(b.model, h).unwrap();
    let cases = &p.cases[..1];
    let w = 2700.0 * std::f64::consts::PI / 30.0; // inside the window: voltage on
    let x = response_at(&sys, cases, w).unwrap();
    let a = state_matrix(&sys, w);
    let m = sys.basis.len();
    let dim = a.nrows();
    let f = samd_opt::analysis::unbalance::unbalance_forces(&sys, cases, w);
    let mut lhs = faer::Mat::<c64>::from_fn(dim, dim, |i, j| c64::new(-a[(i, j)], 0.0));
    for i in 0..dim {
        lhs[(i, i)] += c64::new(0.0, w);
    }
    // modal force phi^T F enters the eta'' rows
    let mut rhs = faer::Mat::<c64>::zeros(dim, 1);
    for k in 0..m {
        rhs[(m + k, 0)] = (0..sys.dofs())
            .map(|i| f[(i, 0)] * sys.basis.phi[(i, k)])
            .sum();
    }
    use faer::linalg::solvers::Solve;
    let z = lhs.partial_piv_lu().solve(&rhs);
    let scale = |k: usize| sys.basis.omega2[k].max(1.0).sqrt();
    for node in [2usize, 10, 4, 8] {
        let i = sys.model.x_dof(Point::Rotor(node));
        let q = |dof: usize| -> c64 {
            (0..m)
                .map(|k| z[(k, 0)] / scale(k) * sys.basis.phi[(dof, k)])
                .sum()
        };
        let (hx, hy) = (x[(i, 0)], x[(i + 1, 0)]);
        let (sx, sy) = (q(i), q(i + 1));
        let err = ((hx - sx).norm() + (hy - sy).norm()) / (hx.norm() + hy.norm());
        assert!(err < 1e-7, "node {node}: {err}");
    }
}

// Truth: with V -> 0 the damper is the spring k_m alone: the response tends
// to that of the undamped rotor with k_m added at the supports.
#[test]
fn zero_voltage_is_a_spring() {
    let (p, h) = hand();
    let b = samd_opt::study::build(&p).unwrap();
    let w = 3000.0 * std::f64::consts::PI / 30.0;
    let small: Vec<FittedDamper> = h
        .iter()
        .map(|d| FittedDamper {
            design: DamperDesign {
                v_volt: 1e-7,
                ..d.design
            },
            ..d.clone()
        })
        .collect();
    let with = LinearSystem::new(b.model.clone(), small).unwrap();
    let mut springs = b.model.clone();
    for d in &h {
        springs.links.push(samd_opt::model::Link::isotropic(
            "k_m",
            Point::Support(d.site.support),
            None,
            d.design.k_m_n_per_m,
            0.0,
        ));
    }
    let without = LinearSystem::new(springs, vec![]).unwrap();
    let (x1, x2) = (
        response_at(&with, &p.cases, w).unwrap(),
        response_at(&without, &p.cases, w).unwrap(),
    );
    let i = with.model.x_dof(Point::Rotor(2));
    let (a, b2) = (
        orbit_major(x1[(i, 0)], x1[(i + 1, 0)]),
        orbit_major(x2[(i, 0)], x2[(i + 1, 0)]),
    );
    assert!((a - b2).abs() < 1e-9 * b2, "{a} vs {b2}");
}

// Truth: outside its window the damper's voltage is off, so its impedance is k_m.
#[test]
fn window_switches_the_voltage() {
    let (_, h) = hand();
    let d = &h[0];
    let off = d
        .site
        .impedance_at_speed(&d.design, 0.5 * d.site.window_rad_s.0);
    let on = d.site.impedance_at_speed(
        &d.design,
        0.5 * (d.site.window_rad_s.0 + d.site.window_rad_s.1),
    );
    assert_eq!(off.k_em_n_per_m, 0.0);
    assert!(on.k_em_n_per_m < 0.0);
    assert_eq!(
        off.at(c64::new(0.0, 300.0)),
        c64::new(d.design.k_m_n_per_m, 0.0)
    );
}

// Truth: the forward-whirl half system of an isotropic rotor gives the same
// response as the full complex system (the full solve is the reference).
#[test]
fn isotropic_half_system_equals_full_solve() {
    let (p, h) = hand();
    let b = samd_opt::study::build(&p).unwrap();
    let mut sys = LinearSystem::new(b.model, h).unwrap();
    assert!(matches!(
        sys.harmonic,
        samd_opt::analysis::unbalance::HarmonicSolver::Isotropic { .. }
    ));
    for rpm in [800.0, 2700.0, 3560.0, 5000.0] {
        let w = rpm * std::f64::consts::PI / 30.0;
        let fast = response_at(&sys, &p.cases, w).unwrap();
        sys.harmonic = samd_opt::analysis::unbalance::HarmonicSolver::General;
        let full = response_at(&sys, &p.cases, w).unwrap();
        sys.harmonic =
            samd_opt::analysis::unbalance::HarmonicSolver::for_system(&sys.model, &sys.matrices);
        let scale = (0..full.nrows())
            .map(|i| full[(i, 0)].norm())
            .fold(0.0, f64::max);
        // both are LU solves of systems with condition numbers near 1e8 close
        // to resonance: they agree to eps * cond, not to eps
        for c in 0..2 {
            for i in 0..full.nrows() {
                assert!(
                    (fast[(i, c)] - full[(i, c)]).norm() < 1e-8 * scale,
                    "{rpm} rpm dof {i}: {} vs {}",
                    fast[(i, c)],
                    full[(i, c)]
                );
            }
        }
    }
}

// Truth: a support mass alone on its spring, dashpot and damper has the
// receptance 1 / (k - m w^2 + i c w + Z(i w)); the rotor node it hangs from
// is clamped so the support is a single DOF per axis.
#[test]
fn single_dof_support_with_damper() {
    use samd_opt::analysis::unbalance::{dynamic_stiffness, solve_checked};
    use samd_opt::model::{BearingSite, Link, SupportMass};
    let (_, h) = hand();
    let mut m = common::shaft(0.1, 1, common::section(0.02, 0.0, common::RHO, 0.886));
    m.supports = vec![SupportMass {
        name: "s".into(),
        mass_kg: 0.287,
    }];
    // the "bearing" is the support spring: from a clamped rotor node to the support mass
    m.bearings = vec![BearingSite {
        name: "b".into(),
        node: 0,
        support: Some(0),
        ball: None,
        linear_stiffness_n_per_m: 3e5,
        linear_damping_ns_per_m: 0.0,
    }];
    m.links = vec![
        common::ground(0, 1e14, 0.0, 1e14),
        common::ground(1, 1e14, 0.0, 1e14),
        Link::isotropic("c", Point::Support(0), None, 0.0, 10.0),
    ];
    let damper = FittedDamper {
        site: samd_opt::damper::DamperSite {
            support: 0,
            ..h[0].site.clone()
        },
        design: h[0].design,
    };
    let sys = LinearSystem::new(m, vec![damper.clone()]).unwrap();
    let x = sys.model.x_dof(Point::Support(0));
    for rpm in [2600.0, 3000.0, 3900.0] {
        let w = rpm * std::f64::consts::PI / 30.0;
        let mut f = faer::Mat::<c64>::zeros(sys.dofs(), 1);
        f[(x, 0)] = c64::new(1.0, 0.0);
        let r = solve_checked(&dynamic_stiffness(&sys, w), &f, "test", w).unwrap()[(x, 0)];
        let z = Impedance::of(&damper.design, &damper.site.geometry).at(c64::new(0.0, w));
        let exact = c64::new(1.0, 0.0) / (c64::new(3e5 - 0.287 * w * w, 10.0 * w) + z);
        assert!(
            (r - exact).norm() < 1e-6 * exact.norm(),
            "{rpm}: {r} vs {exact}"
        );
    }
}
