//! The damper optimiser: exactness of the fast evaluation, gradients
//! against finite differences, and the optimum on lp_rotor.

mod common;
use common::lp_rotor;
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::LinearSystem;
use samd_opt::damper::DamperDesign;
use samd_opt::damper::FittedDamper;
use samd_opt::model::Point;
use samd_opt::optimise::design::{variables_of, DesignProblem, DesignVector};
use samd_opt::optimise::evaluator::{Evaluator, SearchScratch};
use samd_opt::optimise::name::{Bound, What};
use samd_opt::optimise::slp::Linearised;
use samd_opt::optimise::DesignSpec;
use samd_opt::units::rpm_to_rad_s;

/// A problem, its bare rotor, the optimiser's evaluator and the hand designs.
type Setup = (
    samd_opt::input::Problem,
    LinearSystem,
    Evaluator,
    Vec<DamperDesign>,
);

/// `count + 1` speeds from 2500 rpm on, `step_rpm` apart (rad/s).
fn rpm_grid(step_rpm: f64, count: usize) -> Vec<f64> {
    (0..=count)
        .map(|k| rpm_to_rad_s(2500.0 + step_rpm * k as f64))
        .collect()
}

/// The evaluator on `model` (lp_rotor's, perhaps changed) over `speeds`.
fn setup_on(p: samd_opt::input::Problem, model: samd_opt::model::Model, speeds: &[f64]) -> Setup {
    let resp: Vec<Point> = model.disks.iter().map(|d| Point::Rotor(d.node)).collect();
    let sys = LinearSystem::new(model, vec![]).unwrap();
    let sites: Vec<_> = p.dampers.iter().map(|d| d.site.clone()).collect();
    let ev = Evaluator::new(&sys, &sites, &p.cases, &resp, speeds).unwrap();
    let hand = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    (p, sys, ev, hand)
}

fn setup() -> Setup {
    let p = lp_rotor();
    let model = samd_opt::study::build(&p).unwrap().model;
    setup_on(p, model, &rpm_grid(5.0, 300))
}

/// The problem's dampers with `designs` fitted.
fn fit(p: &samd_opt::input::Problem, designs: &[DamperDesign]) -> Vec<FittedDamper> {
    samd_opt::study::fit(p, designs)
}

// Truth: the full FE harmonic solve with the dampers in the matrix. The
// push-through update on the precomputed rotor must equal it.
#[test]
fn fast_evaluation_equals_full_solve() {
    let (p, sys, ev, hand) = setup();
    let fitted = fit(&p, &hand);
    let full_sys = sys.with_dampers(fitted);
    let mut full_sys_general = full_sys.clone();
    full_sys_general.harmonic = samd_opt::analysis::unbalance::HarmonicSolver::General;
    for k in [0, 37, 64, 150, 300] {
        let s = &ev.grid[k];
        let fast = ev.response(s, &hand, false);
        let x = response_at(&full_sys_general, &p.cases, s.omega).unwrap();
        for (i, (pt, _)) in ev.points.iter().enumerate() {
            let dof = full_sys.model.x_dof(*pt);
            for c in 0..2 {
                let exact = samd_opt::analysis::orbit_major(x[(dof, c)], x[(dof + 1, c)]);
                let rel = (fast.amp[i][c] - exact).abs() / exact;
                assert!(rel < 1e-9, "speed {k} point {i} case {c}: {rel:e}");
            }
        }
    }
}

// Truth: central finite differences of every objective sample and every
// constraint in every variable, at the hand design and at a perturbed one.
// The samples sit at refined peaks, where the speed derivative vanishes, so
// the fixed-speed gradient is the total one.
#[test]
fn gradients_match_finite_differences() {
    let (p, _, ev, hand) = setup();
    for rules in [true, false] {
        let spec = spec_of(&p, 0.2, Some(0.15), rules);
        let prob = DesignProblem {
            ev: &ev,
            spec: &spec,
        };
        let mut x0 = variables_of(&hand);
        if !rules {
            for (i, v) in x0.iter_mut().enumerate() {
                *v += 0.05 * ((i % 3) as f64 - 1.0);
            }
        }
        let (s0, c0) = prob.linearise(&x0).unwrap();
        let h = 1e-5;
        for i in 0..x0.len() {
            let mut xp = x0.clone();
            let mut xm = x0.clone();
            xp[i] += h;
            xm[i] -= h;
            let (sp, cp) = prob.linearise(&xp).unwrap();
            let (sm, cm) = prob.linearise(&xm).unwrap();
            for (a, (ap, am)) in s0.iter().zip(sp.iter().zip(&sm)) {
                let fd = (ap.value - am.value) / (2.0 * h);
                assert!(
                    (fd - a.grad[i]).abs() <= 1e-4 * a.value.abs().max(1.0),
                    "{} d/dx{i}: fd {fd} vs {}",
                    a.name,
                    a.grad[i]
                );
            }
            for (a, (ap, am)) in c0.iter().zip(cp.iter().zip(&cm)) {
                let fd = (ap.value - am.value) / (2.0 * h);
                assert!(
                    (fd - a.grad[i]).abs() <= 1e-5 * (1.0 + a.value.abs()),
                    "{} d/dx{i}: fd {fd} vs {}",
                    a.name,
                    a.grad[i]
                );
            }
        }
    }
}

fn spec(p: &samd_opt::input::Problem, budget: f64, rules: bool) -> DesignSpec {
    spec_of(p, budget, None, rules)
}

/// The problem's damper limits and bounds at `budget`, with this support
/// budget and these rules.
fn spec_of(
    p: &samd_opt::input::Problem,
    budget: f64,
    support_power_budget_w: Option<f64>,
    pole_zero_rules: bool,
) -> DesignSpec {
    DesignSpec {
        support_power_budget_w,
        pole_zero_rules,
        ..samd_opt::study::optimisation::design_spec(p, budget).unwrap()
    }
}

fn hand_power(hand: &[DamperDesign]) -> f64 {
    hand.iter().map(|d| 2.0 * d.v_volt.powi(2) / d.r_ohm).sum()
}

// Truth: the constraints themselves, recomputed from the optimum by the
// damper formulas and the full FE response (not by the optimiser's code).
#[test]
fn lp_rotor_optimum_satisfies_every_constraint() {
    use samd_opt::optimise::design::optimise;
    let (p, sys, ev, hand) = setup();
    let budget = hand_power(&hand);
    let s = spec(&p, budget, true);
    let o = optimise(&ev, &s, std::slice::from_ref(&hand), 5, 100).unwrap();
    assert!(o.feasible, "{o:?}");
    assert!(o.power_w <= budget * (1.0 + 1e-6));
    let fitted = fit(&p, &o.designs);
    let full = sys.with_dampers(fitted.clone());
    for (spec_d, d) in p.dampers.iter().zip(&o.designs) {
        let q = d.properties(&spec_d.site.geometry);
        let lim = spec_d.limits.unwrap();
        let tol = 1.0 + 1e-6;
        assert!(
            q.w_z_rad_s <= spec_d.rule_band_rad_s.0 * tol,
            "zero {}",
            q.w_z_rad_s
        );
        assert!(
            q.w_rl_rad_s * tol >= spec_d.rule_band_rad_s.1,
            "pole {}",
            q.w_rl_rad_s
        );
        assert!(d.k_m_n_per_m * tol >= (1.0 + lim.stability_margin) * -q.k_em_n_per_m);
        assert!(q.coil_resistance_ohm <= d.r_ohm * tol);
        assert!(q.current_density_a_per_m2 <= lim.current_density_max_a_per_m2 * tol);
        assert!(q.flux_density_t <= lim.flux_density_max_t * tol);
        assert!(d.v_volt <= lim.v_max_volt * tol && d.gap_m * tol >= lim.gap_min_m);
        for (var, (lo, hi)) in spec_d.bounds.unwrap().iter() {
            let v = d.get(var);
            assert!(v >= lo / tol && v <= hi * tol, "bound {var:?}: {v}");
        }
        // support orbit over the band, every 1 rpm, from the full model
        let sp = full.model.x_dof(Point::Support(spec_d.site.support));
        let mut worst: f64 = 0.0;
        for r in 0..=1500 {
            let x = response_at(&full, &p.cases, rpm_to_rad_s(2500.0 + r as f64)).unwrap();
            for c in 0..2 {
                worst = worst.max(samd_opt::analysis::orbit_major(x[(sp, c)], x[(sp + 1, c)]));
            }
        }
        assert!(
            worst <= lim.gap_ratio * d.gap_m * (1.0 + 1e-4),
            "orbit {worst} vs {}",
            lim.gap_ratio * d.gap_m
        );
    }
    // and it is stable: every eigenvalue in the left half-plane over the band
    for r in [2500.0, 2800.0, 3200.0, 3600.0, 4000.0] {
        let m = samd_opt::analysis::modal::modes_at(&full, rpm_to_rad_s(r)).unwrap();
        assert!(
            m.max_growth < samd_opt::analysis::modal::UNSTABLE_GROWTH,
            "{r} rpm: {}",
            m.max_growth
        );
    }
}

// Truth: the hand design is infeasible for the spec (its zeros sit above
// the band start and its support orbits exceed 0.3 G), so the comparison at
// its power is made where it is feasible: without the rules and the orbit
// limit relaxed, the optimum must not be worse than the hand design.
#[test]
fn lp_rotor_optimum_not_worse_than_hand_where_hand_is_feasible() {
    use samd_opt::optimise::design::optimise;
    let (mut p, _, ev, hand) = setup();
    let budget = hand_power(&hand);
    let strict = spec(&p, budget, true);
    let (_, cons) = DesignProblem {
        ev: &ev,
        spec: &strict,
    }
    .linearise(&variables_of(&hand))
    .unwrap();
    let violated: Vec<String> = cons
        .iter()
        .filter(|c| c.value > 0.0)
        .map(|c| c.name.to_string())
        .collect();
    assert!(
        violated.iter().any(|n| n.ends_with("zero_below_band"))
            && violated.iter().any(|n| n.ends_with("support_orbit")),
        "{violated:?}"
    );
    for d in &mut p.dampers {
        let mut l = d.limits.unwrap();
        l.gap_ratio = 10.0;
        d.limits = Some(l);
    }
    let relaxed = spec(&p, budget, false);
    let prob = DesignProblem {
        ev: &ev,
        spec: &relaxed,
    };
    let (samples, cons) = prob.linearise(&variables_of(&hand)).unwrap();
    assert!(
        cons.iter().all(|c| c.value <= 1e-9),
        "the hand design is feasible once relaxed"
    );
    let j_hand = samples.iter().map(|s| s.value).fold(0.0, f64::max);
    let o = optimise(&ev, &relaxed, std::slice::from_ref(&hand), 3, 100).unwrap();
    println!(
        "relaxed: hand {j_hand:.3} um, optimum {:.3} um",
        o.objective_m * 1e6
    );
    assert!(o.feasible && o.objective_m * 1e6 <= j_hand * (1.0 + 1e-9));
}

// Truth: dense scans. On 1-D slices through the optimum along every
// variable and the diagonal (each point put back on the power budget by
// scaling the voltages where it went over), no feasible point does
// better: the optimum is a local one (a global claim would need more than a
// local method with a few starts). With the pole/zero rules the optimum is
// a vertex of active constraints and no slice point is feasible, so the
// scans run without them, at the hand design's power and at 1 W.
#[test]
fn no_better_feasible_point_on_slices_around_the_optimum() {
    let (_, _, _, hand) = setup();
    for budget in [hand_power(&hand), 1.0] {
        scan_around_optimum(budget, false);
    }
}

fn scan_around_optimum(budget: f64, rules: bool) {
    use samd_opt::optimise::design::optimise;
    let (p, _, ev, hand) = setup();
    let s = spec(&p, budget, rules);
    let o = optimise(&ev, &s, std::slice::from_ref(&hand), 5, 200).unwrap();
    assert!(o.feasible);
    let prob = DesignProblem { ev: &ev, spec: &s };
    let x0 = variables_of(&o.designs);
    let j0 = o.objective_m * 1e6;
    let (lo, hi) = samd_opt::optimise::slp::Minimax::bounds(&prob);
    let n = x0.len();
    let mut directions: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    directions.push(vec![1.0; n]);
    let mut points: Vec<Vec<f64>> = Vec::new();
    for dir in &directions {
        for k in -20..=20 {
            let t = 0.005 * k as f64;
            let mut x: Vec<f64> = x0.iter().zip(dir).map(|(v, d)| v + t * d).collect();
            // back onto the budget if over it: P ~ V^2, so ln V shifts by half the log ratio
            let pw: f64 = x.chunks(5).map(|v| 2.0 * (2.0 * v[2] - v[0]).exp()).sum();
            if pw > budget {
                for v in x.chunks_mut(5) {
                    v[2] += 0.5 * (budget / pw).ln();
                }
            }
            points.push(x);
        }
    }
    let mut feasible = 0;
    for x in &points {
        if x.iter()
            .zip(lo.iter().zip(&hi))
            .any(|(v, (l, h))| v < l || v > h)
        {
            continue;
        }
        let (samples, cons) = prob.linearise(x).unwrap();
        // feasible as the optimiser accepts it (SlpSettings::feasibility):
        // with the worst_phase case the optimum is a vertex where the
        // couple and worst_phase orbits of a support (equal to 1e-4) are
        // both active, so a strict test finds every slice point outside
        if cons
            .iter()
            .all(|c| c.value <= samd_opt::optimise::slp::SlpSettings::default().feasibility)
        {
            feasible += 1;
            let j = samples.iter().map(|s| s.value).fold(0.0, f64::max);
            assert!(
                j >= j0 * (1.0 - 1e-6),
                "better feasible point {x:?}: {j} < {j0}"
            );
        }
    }
    println!("budget {budget} W, rules {rules}: {feasible} feasible points of {} scanned; optimum {j0:.3} um ({:?})", points.len(), o.termination);
    assert!(
        feasible >= 10,
        "the scan must find feasible points to compare: {feasible}"
    );
}

/// lp_rotor made anisotropic and cross-coupled: a spring to the ground at
/// the LPT disk with kxx != kyy and cross terms, so the fast evaluation
/// keeps both axes (no forward-whirl half system).
fn anisotropic_setup() -> Setup {
    let p = lp_rotor();
    let mut model = samd_opt::study::build(&p).unwrap().model;
    common::add_seal(&mut model);
    let out = setup_on(p, model, &rpm_grid(25.0, 60));
    assert!(matches!(
        out.1.harmonic,
        samd_opt::analysis::unbalance::HarmonicSolver::Banded(_)
    ));
    assert_eq!(out.2.axes, 2);
    out
}

/// lp_rotor with a cross-coupled seal at its first disk whose coefficients
/// follow a table over the band (a kink at 3200 rpm), on a 25 rpm grid.
fn speed_dependent_setup() -> Setup {
    let p = lp_rotor();
    let mut model = samd_opt::study::build(&p).unwrap().model;
    let speeds = [2000.0, 3200.0, 4500.0].map(rpm_to_rad_s);
    let k = [1.0e3, 4.0e3, 2.0e3].map(|v| [[v, 0.5 * v], [-0.5 * v, 2.0 * v]]);
    let c = [20.0, 40.0, 30.0].map(|v| [[v, 0.0], [0.0, 0.5 * v]]);
    let table = samd_opt::model::CoefficientTable::new(&speeds, &k, &c);
    let node = Point::Rotor(model.disks[0].node);
    model
        .links
        .push(samd_opt::model::Link::tabulated("seal", node, None, table));
    setup_on(p, model, &rpm_grid(25.0, 60))
}

// Truth: the full FE harmonic solve with the dampers in the matrix, for a
// rotor that is not isotropic: the two-axis push-through equals it.
#[test]
fn fast_evaluation_equals_full_solve_on_an_anisotropic_rotor() {
    let (p, sys, ev, hand) = anisotropic_setup();
    let fitted = fit(&p, &hand);
    let full = sys.with_dampers(fitted);
    let mut worst = 0.0f64;
    for k in [0, 11, 23, 40, 60] {
        let s = &ev.grid[k];
        let fast = ev.response(s, &hand, false);
        let mut buf = vec![0.0; ev.points.len() * p.cases.len()];
        ev.amplitudes_into(
            s,
            &hand,
            &samd_opt::optimise::evaluator::impedances(&ev.sites, &hand),
            &mut buf,
        );
        let x = response_at(&full, &p.cases, s.omega).unwrap();
        // a worst-phase case has no one solution: its truth is the sweep's
        // envelope, itself checked against brute force (tests/worst_phase.rs)
        let pts = response_points(&ev);
        let env = samd_opt::analysis::unbalance::sweep(&full, &p.cases, &pts, &[s.omega]).unwrap();
        for (i, (pt, _)) in ev.points.iter().enumerate() {
            let dof = full.model.x_dof(*pt);
            for c in 0..p.cases.len() {
                let exact = if p.cases[c].is_concrete() {
                    samd_opt::analysis::orbit_major(x[(dof, c)], x[(dof + 1, c)])
                } else {
                    env.major_m(c, 0, i)
                };
                let rel = (fast.amp[i][c] - exact).abs() / exact;
                worst = worst.max(rel);
                assert!(rel < 1e-9, "speed {k} point {i} case {c}: {rel:e}");
                assert_eq!(buf[i * p.cases.len() + c], fast.amp[i][c]);
            }
        }
    }
    println!("two-axis fast evaluation against the full solve: {worst:.2e}");
}

// Truth: central finite differences of every amplitude in every design
// parameter of both dampers, on the anisotropic rotor.
#[test]
fn two_axis_gradients_match_finite_differences() {
    let (_, _, ev, hand) = anisotropic_setup();
    let mut worst = 0.0f64;
    for k in [5, 30, 55] {
        let s = &ev.grid[k];
        let r = ev.response(s, &hand, true);
        for d in 0..hand.len() {
            for i in 0..5 {
                let perturbed = |f: f64| {
                    let mut ds = hand.clone();
                    let v = match i {
                        0 => &mut ds[d].r_ohm,
                        1 => &mut ds[d].n_turns,
                        2 => &mut ds[d].v_volt,
                        3 => &mut ds[d].gap_m,
                        _ => &mut ds[d].k_m_n_per_m,
                    };
                    *v *= f;
                    ds
                };
                let base = [
                    hand[d].r_ohm,
                    hand[d].n_turns,
                    hand[d].v_volt,
                    hand[d].gap_m,
                    hand[d].k_m_n_per_m,
                ][i];
                let h = 1e-6;
                let (up, down) = (
                    ev.response(s, &perturbed(1.0 + h), false),
                    ev.response(s, &perturbed(1.0 - h), false),
                );
                for p in 0..r.amp.len() {
                    for c in 0..r.amp[p].len() {
                        let fd = (up.amp[p][c] - down.amp[p][c]) / (2.0 * h * base);
                        let scale = r.amp[p][c] / base;
                        let err = (r.grad[p][c][5 * d + i] - fd).abs() / scale.max(fd.abs());
                        worst = worst.max(err);
                        assert!(err < 1e-5, "speed {k} damper {d} param {i} point {p} case {c}: {} vs fd {fd} ({err:e})", r.grad[p][c][5 * d + i]);
                    }
                }
            }
        }
    }
    println!("two-axis gradients against central differences: {worst:.2e}");
}

// Truth: central finite differences of the worst-phase objective samples
// and support-orbit constraints in every variable, on the anisotropic
// rotor (the worst phases found by a search at each point and speed; the
// gradient from the envelope theorem at the maximising phases) and on the
// isotropic one (the sum of the single-disk moduli).
#[test]
fn worst_phase_gradients_match_finite_differences() {
    for anisotropic in [true, false] {
        let mut p = lp_rotor();
        p.cases.retain(|c| !c.is_concrete());
        assert_eq!(p.cases.len(), 1);
        let mut model = samd_opt::study::build(&p).unwrap().model;
        if anisotropic {
            common::add_seal(&mut model);
        }
        let (p, _, ev, hand) = setup_on(p, model, &rpm_grid(25.0, 60));
        assert_eq!(ev.axes, if anisotropic { 2 } else { 1 });
        let spec = spec_of(&p, 0.2, Some(0.15), true);
        let prob = DesignProblem {
            ev: &ev,
            spec: &spec,
        };
        let mut x0 = variables_of(&hand);
        for (i, v) in x0.iter_mut().enumerate() {
            *v += 0.03 * ((i % 3) as f64 - 1.0);
        }
        let (s0, c0) = prob.linearise(&x0).unwrap();
        let orbits: Vec<_> = c0
            .iter()
            .filter(|c| c.name.bound() == Some(Bound::SupportOrbit))
            .collect();
        assert!(!s0.is_empty() && !orbits.is_empty());
        assert!(s0
            .iter()
            .all(|a| a.name.to_string().starts_with("worst_phase")));
        let h = 1e-5;
        let mut worst = 0.0f64;
        for i in 0..x0.len() {
            let (mut xp, mut xm) = (x0.clone(), x0.clone());
            xp[i] += h;
            xm[i] -= h;
            let (sp, cp) = prob.linearise(&xp).unwrap();
            let (sm, cm) = prob.linearise(&xm).unwrap();
            let pairs = s0
                .iter()
                .zip(sp.iter().zip(&sm))
                .chain(c0.iter().zip(cp.iter().zip(&cm)))
                .filter(|(a, _)| {
                    // the power and the orbits: a sample's name has its speed, which moves
                    matches!(a.name.what, What::Text(_))
                        || a.name.bound() == Some(Bound::SupportOrbit)
                });
            for (a, (ap, am)) in pairs {
                assert_eq!((&a.name, &a.name), (&ap.name, &am.name));
                let fd = (ap.value - am.value) / (2.0 * h);
                let err = (fd - a.grad[i]).abs() / (1.0 + a.value.abs());
                worst = worst.max(err);
                assert!(
                    err <= 1e-5,
                    "anisotropic {anisotropic}: {} d/dx{i}: fd {fd} vs {}",
                    a.name,
                    a.grad[i]
                );
            }
        }
        println!("anisotropic {anisotropic}: worst-phase gradients against central differences {worst:.1e}");
    }
}

// Truth: the full FE solve of the optimum. On the anisotropic rotor the
// optimiser runs on the two-axis evaluation; its optimum is feasible and
// its objective is what the full solve with those dampers gives over the
// band (within the gap between the grid and the refined peaks).
#[test]
fn optimiser_runs_on_an_anisotropic_rotor() {
    let (p, sys, ev, hand) = anisotropic_setup();
    let spec = spec_of(&p, 0.136, None, false);
    let o = samd_opt::optimise::design::optimise(&ev, &spec, std::slice::from_ref(&hand), 3, 100)
        .unwrap();
    assert!(o.feasible, "{o:?}");
    let fitted = fit(&p, &o.designs);
    let full = sys.with_dampers(fitted);
    let mut grid_max = 0.0f64;
    for s in &ev.grid {
        let x = response_at(&full, &p.cases, s.omega).unwrap();
        for (pt, kind) in &ev.points {
            if *kind == samd_opt::optimise::evaluator::PointKind::Response {
                let dof = full.model.x_dof(*pt);
                for c in 0..p.cases.len() {
                    grid_max = grid_max.max(samd_opt::analysis::orbit_major(
                        x[(dof, c)],
                        x[(dof + 1, c)],
                    ));
                }
            }
        }
    }
    println!(
        "anisotropic optimum {:.3} um (full solve on the grid {:.3} um), {:?}",
        o.objective_m * 1e6,
        grid_max * 1e6,
        o.termination
    );
    assert!(grid_max <= o.objective_m * (1.0 + 1e-6) && grid_max >= 0.97 * o.objective_m);
}

/// The evaluator on lp_rotor refined to 776 DOFs (anisotropic if asked),
/// on a coarse band grid.
fn large_setup(anisotropic: bool) -> Setup {
    let p = lp_rotor().with_refine(32);
    let mut model = samd_opt::study::build(&p).unwrap().model;
    assert_eq!(model.dofs(), 776);
    if anisotropic {
        common::add_seal(&mut model);
    }
    setup_on(p, model, &rpm_grid(50.0, 30))
}

// Truth: faer's dense LU of the full 776-DOF FE system with the dampers in
// the matrix, at grid speeds and at speeds between them (where the
// optimiser's peak refinement solves the rotor), for the isotropic rotor
// (half system) and the anisotropic one (both axes, banded). Both are
// backward-stable solves, so they agree to round-off times the condition
// number: up to 6e10 at this mesh (rotations and translations of 2 mm
// elements near the critical speeds; tests/harmonic.rs measures it),
// against 2.4e8 on the coarse mesh and its 1e-9 above: 250 times that
// would be 2.5e-7, the test holds 1e-7.
#[test]
fn fast_evaluation_equals_full_solve_on_a_776_dof_mesh() {
    for anisotropic in [false, true] {
        let (p, sys, ev, hand) = large_setup(anisotropic);
        let off_grid = [2612.3, 2684.0, 3767.0].map(rpm_to_rad_s);
        let data: Vec<_> = [0, 9, 17, 30]
            .iter()
            .map(|&k| ev.grid[k].clone())
            .chain(off_grid.iter().map(|&w| ev.speed_data(w).unwrap()))
            .collect();
        let worst = error_against_dense(&p, &sys, &ev, &hand, &data);
        println!("776 DOFs, anisotropic {anisotropic}: fast evaluation against the dense FE solve {worst:.2e}");
        assert!(worst < 1e-7, "anisotropic {anisotropic}: {worst:e}");
    }
}

/// The largest relative difference between the amplitudes of `data` (the
/// evaluator's, with `hand`) and the dense FE solve with the dampers in the
/// matrix at the same speeds.
fn error_against_dense(
    p: &samd_opt::input::Problem,
    sys: &LinearSystem,
    ev: &Evaluator,
    hand: &[DamperDesign],
    data: &[samd_opt::optimise::evaluator::SpeedData],
) -> f64 {
    let mut dense = sys.with_dampers(fit(p, hand));
    dense.harmonic = samd_opt::analysis::unbalance::HarmonicSolver::General;
    let mut worst = 0.0f64;
    for s in data {
        let fast = ev.response(s, hand, false);
        let x = response_at(&dense, &p.cases, s.omega).unwrap();
        // a worst-phase case is the envelope of the dense solve's per-disk
        // columns (the sweep's, checked against brute force in
        // tests/worst_phase.rs)
        let pts = response_points(ev);
        let env = samd_opt::analysis::unbalance::sweep(&dense, &p.cases, &pts, &[s.omega]).unwrap();
        for (k, (pt, _)) in ev.points.iter().enumerate() {
            let dof = dense.model.x_dof(*pt);
            for c in 0..p.cases.len() {
                let exact = if p.cases[c].is_concrete() {
                    samd_opt::analysis::orbit_major(x[(dof, c)], x[(dof + 1, c)])
                } else {
                    env.major_m(c, 0, k)
                };
                worst = worst.max((fast.amp[k][c] - exact).abs() / exact);
            }
        }
    }
    worst
}

/// [`error_against_dense`] of the reduced rotor around grid speed `i`, at
/// speeds across the interval `[w_{i-1}, w_{i+1}]`.
fn reduced_error(
    p: &samd_opt::input::Problem,
    sys: &LinearSystem,
    ev: &Evaluator,
    hand: &[DamperDesign],
    i: usize,
) -> f64 {
    let (lo, hi) = (ev.grid[i - 1].omega, ev.grid[i + 1].omega);
    let data: Vec<_> = [0.0, 0.13, 0.31, 0.5, 0.62, 0.77, 0.95, 1.0]
        .iter()
        .map(|t| ev.speed_data_near(i, lo + t * (hi - lo)).unwrap())
        .collect();
    error_against_dense(p, sys, ev, hand, &data)
}

// Truth: faer's dense LU of the full FE system with the dampers in the
// matrix, at speeds across grid intervals (where the optimiser's peak
// searches go), against the rotor reduced on its exact solutions at the
// interval's three grid speeds: isotropic and anisotropic, at 56 and 776
// DOFs, grids of 5 to 50 rpm. The reduced model must be as good as the
// banded solve of the full rotor: the same bounds as the tests above
// (round-off times the condition number, 1e-9 at 56 DOFs, 1e-7 at 776),
// here at speeds between the grid's, where it only interpolates.
#[test]
fn reduced_rotor_between_grid_speeds_equals_full_solve() {
    let (p, sys, ev, hand) = setup();
    for i in [1, 24, 60, 150, 299] {
        let e = reduced_error(&p, &sys, &ev, &hand, i);
        assert!(e < 1e-9, "lp_rotor, around grid speed {i}: {e:e}");
    }
    let (p, sys, ev, hand) = anisotropic_setup();
    for i in [1, 5, 20, 40, 59] {
        let e = reduced_error(&p, &sys, &ev, &hand, i);
        assert!(
            e < 1e-9,
            "anisotropic lp_rotor, around grid speed {i}: {e:e}"
        );
    }
    let (p, sys, ev, hand) = speed_dependent_setup();
    for i in [1, 20, 33, 59] {
        let e = reduced_error(&p, &sys, &ev, &hand, i);
        assert!(
            e < 1e-9,
            "speed-dependent seal, around grid speed {i}: {e:e}"
        );
    }
    for anisotropic in [false, true] {
        let (p, sys, ev, hand) = large_setup(anisotropic);
        for i in [1, 5, 17, 29] {
            let e = reduced_error(&p, &sys, &ev, &hand, i);
            assert!(
                e < 1e-7,
                "776 DOFs, anisotropic {anisotropic}, around {i}: {e:e}"
            );
        }
    }
}

/// The evaluator's points as the sweep takes them.
fn response_points(ev: &Evaluator) -> Vec<samd_opt::analysis::unbalance::ResponsePoint> {
    ev.points
        .iter()
        .map(|(pt, _)| samd_opt::analysis::unbalance::ResponsePoint {
            name: String::new(),
            point: *pt,
        })
        .collect()
}

// Truth: the full FE solve with the dampers in the matrix (banded, not the
// evaluator's push-through, its reduced rotor or its Brent search), scanned
// on 401 speeds across four grid intervals around each objective sample and
// refined by the parabola through the scan's best speed and its neighbours
// (0.05 rpm apart, against peaks some 50 rpm wide: the parabola's error is
// below 1e-12). Each sample is a refined peak and must equal its curve's
// true maximum there to the evaluator's exactness (1e-9, the tests above).
#[test]
fn refined_peaks_equal_a_fine_scan_of_the_full_solve() {
    let (p, sys, ev, hand) = setup();
    let spec = spec(&p, 0.2, true);
    let prob = DesignProblem {
        ev: &ev,
        spec: &spec,
    };
    let mut perturbed = variables_of(&hand);
    for (i, v) in perturbed.iter_mut().enumerate() {
        *v += 0.05 * ((i % 3) as f64 - 1.0);
    }
    for x in [variables_of(&hand), perturbed] {
        let designs = DesignVector(x.clone()).designs();
        let full = sys.with_dampers(fit(&p, &designs));
        let (samples, _) = prob.linearise(&x).unwrap();
        assert!(samples.len() >= 2, "{samples:?}");
        for s in &samples {
            // "{case}:{point}@{speed}rpm"
            let name = s.name.to_string();
            let (case, rest) = name.split_once(':').unwrap();
            let (point, rpm) = rest.split_once('@').unwrap();
            let c = p.cases.iter().position(|k| k.name == case).unwrap();
            if !p.cases[c].is_concrete() {
                // a worst-phase case's peaks: tests/worst_phase.rs
                continue;
            }
            let dof = full
                .model
                .x_dof(ev.points[point.parse::<usize>().unwrap()].0);
            let rpm: f64 = rpm.trim_end_matches("rpm").parse().unwrap();
            let j = ev
                .grid
                .iter()
                .enumerate()
                .min_by(|a, b| {
                    let d = |w: f64| (w - rpm_to_rad_s(rpm)).abs();
                    d(a.1.omega).total_cmp(&d(b.1.omega))
                })
                .unwrap()
                .0;
            let (lo, hi) = (ev.grid[j.max(2) - 2].omega, ev.grid[(j + 2).min(300)].omega);
            let amp = |w: f64| {
                let x = response_at(&full, &p.cases, w).unwrap();
                samd_opt::analysis::orbit_major(x[(dof, c)], x[(dof + 1, c)]) * 1e6
            };
            let h = (hi - lo) / 400.0;
            let k = (0..=400)
                .map(|k| (k, amp(lo + h * k as f64)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap()
                .0;
            assert!(0 < k && k < 400, "{}: the peak is inside the scan", s.name);
            let w = lo + h * k as f64;
            let (am, a0, ap) = (amp(w - h), amp(w), amp(w + h));
            let (b, q) = ((ap - am) / 2.0, (ap + am - 2.0 * a0) / 2.0);
            let exact = a0 - b * b / (4.0 * q);
            let rel = (s.value - exact).abs() / exact;
            println!("{}: {} um, scan {exact} um, {rel:.1e}", s.name, s.value);
            assert!(
                rel < 1e-9,
                "{}: {} um against {exact} um ({rel:e})",
                s.name,
                s.value
            );
        }
    }
}

// Truth: the rotor reduced around a grid speed, solved for every output and
// right-hand side (bounded against faer's dense LU of the full FE system by
// `reduced_rotor_between_grid_speeds_equals_full_solve`), then pushed
// through for the design. A peak search's curve solves the reduced rotor
// for its own point, the supports, its case's load columns and the unit
// loads only: the elimination of each right-hand side and each output's sum
// do not depend on the others, so the amplitude must be the same to the
// bit, at every point and case, isotropic (the curve's own solve) and
// anisotropic (the full solve); so must the response, gradients and all,
// at that point and case, from the curve's speed data (its values there,
// zeros elsewhere: each load column and point is pushed through alone).
// The same at a search's opening speeds, whose reduced solution is solved
// once (every output and right-hand side) and shared by every curve.
#[test]
fn peak_search_amplitude_equals_the_full_reduced_solve_to_the_bit() {
    for (name, (_, _, ev, hand)) in [("isotropic", setup()), ("anisotropic", anisotropic_setup())] {
        let imp = samd_opt::optimise::evaluator::impedances(&ev.sites, &hand);
        let nc = ev.cases.len();
        let mut full = vec![0.0; ev.points.len() * nc];
        for i in [1, 20, 40] {
            let (lo, hi) = (ev.grid[i - 1].omega, ev.grid[i + 1].omega);
            for t in [0.0, 0.38, 0.5, 0.91] {
                let w = lo + t * (hi - lo);
                let s = ev.speed_data_near(i, w).unwrap();
                ev.amplitudes_into(&s, &hand, &imp, &mut full);
                let r = ev.response(&s, &hand, true);
                let bits = |g: &[f64]| g.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                for p in 0..ev.points.len() {
                    for c in 0..nc {
                        // the speed tried at each rank of a search: its
                        // opening speeds (solved once for every curve and
                        // kept: the first t of each rank takes the slots,
                        // the others solve their own), then a later one
                        // (the curve's own solve)
                        let mut scratch = SearchScratch::default();
                        for nth in 0..5 {
                            let a = ev
                                .amplitude_in_search(i, w, &hand, &imp, p, c, &mut scratch)
                                .unwrap();
                            assert_eq!(scratch.tried(), nth + 1);
                            assert_eq!(
                                a.to_bits(),
                                full[p * nc + c].to_bits(),
                                "{name}, grid speed {i}, t {t}, point {p}, case {c}, rank {nth}: {a:e} against {:e}",
                                full[p * nc + c]
                            );
                            // the sample taken from the curve's own data
                            let data = ev.tried_data(&mut scratch, w).cloned().unwrap();
                            let rc = ev.response(&data, &hand, true);
                            assert_eq!(rc.amp[p][c].to_bits(), r.amp[p][c].to_bits());
                            assert_eq!(bits(&rc.grad[p][c]), bits(&r.grad[p][c]));
                        }
                    }
                }
            }
        }
    }
}

// Truth: the amplitudes do not depend on whether their gradients are
// taken (the gradient is computed after the amplitude, from it), so a
// design's values alone (what a scenario's measure reads) must be the
// linearisation's to the bit: the same samples and constraints, by name,
// every value the same bits, with no gradients of the refined peaks.
#[test]
fn values_without_budget_are_the_linearisation_s_values_to_the_bit() {
    use samd_opt::optimise::front::Budgeted;
    let (p, _, ev, hand) = setup();
    let spec = spec(&p, 0.2, true);
    let problem = DesignProblem {
        ev: &ev,
        spec: &spec,
    };
    // a copy of the rotor keeps none of its evaluations: the values are
    // searched for, not the gradients' evaluation read again
    let copy = ev.clone();
    let values = DesignProblem {
        ev: &copy,
        spec: &spec,
    };
    for scale in [1.0, 0.5, 2.0] {
        let x: Vec<f64> = variables_of(&hand)
            .iter()
            .map(|v| v + f64::ln(scale))
            .collect();
        let (samples, cons) = problem.without_budget(&x).unwrap();
        let (vs, vc) = values.values_without_budget(&x).unwrap();
        assert!(!samples.is_empty() && !cons.is_empty());
        for (a, b, all_peaks) in [(&samples, &vs, true), (&cons, &vc, false)] {
            assert_eq!(a.len(), b.len());
            for (a, b) in a.iter().zip(b.iter()) {
                assert_eq!(a.name, b.name);
                assert_eq!(a.value.to_bits(), b.value.to_bits(), "{}", a.name);
                // the refined peaks' gradients are not taken
                let peak = all_peaks || a.name.bound() == Some(Bound::SupportOrbit);
                assert!(
                    !a.grad.is_empty() && (b.grad.is_empty() || !peak),
                    "{}",
                    a.name
                );
            }
        }
    }
}

/// Every name, value and gradient entry of two evaluations, to the bit.
fn assert_same_evaluation(
    a: &(Vec<Linearised>, Vec<Linearised>),
    b: &(Vec<Linearised>, Vec<Linearised>),
) {
    for (a, b) in [(&a.0, &b.0), (&a.1, &b.1)] {
        assert_eq!(a.len(), b.len());
        for (a, b) in a.iter().zip(b) {
            assert_eq!(a.name, b.name);
            assert_eq!(a.value.to_bits(), b.value.to_bits(), "{}", a.name);
            let bits = |g: &[f64]| g.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a.grad), bits(&b.grad), "{}", a.name);
        }
    }
}

// Truth: the evaluation made afresh: on a copy of the rotor (which keeps no
// evaluations) on a thread of its own (whose searches' memory is new). An
// evaluation depends on its point alone, so one kept by its rotor (read
// again at the same point, with gradients or its values only) and one made
// with a thread's memory that served other designs and another rotor's
// searches before (lp_rotor's, and with a seal, whose two axes are
// solved in full) must be the fresh one to the bit: names, values, every
// gradient entry.
#[test]
fn kept_evaluations_and_reused_search_memory_are_fresh_evaluations_to_the_bit() {
    use samd_opt::optimise::front::Budgeted;
    let (p, _, ev, hand) = setup();
    let (pa, _, eva, hand_a) = anisotropic_setup();
    let (spec, spec_a) = (spec(&p, 0.2, true), spec(&pa, 0.2, true));
    let on = |ev: &Evaluator, spec: &DesignSpec, x: &[f64], grad: bool| {
        let problem = DesignProblem { ev, spec };
        match grad {
            true => problem.without_budget(x).unwrap(),
            false => problem.values_without_budget(x).unwrap(),
        }
    };
    let fresh = |ev: &Evaluator, spec: &DesignSpec, x: &[f64], grad: bool| {
        let copy = ev.clone();
        std::thread::scope(|t| t.spawn(|| on(&copy, spec, x, grad)).join().unwrap())
    };
    let moved = |hand: &[DamperDesign], scale: f64| -> Vec<f64> {
        variables_of(hand)
            .iter()
            .enumerate()
            .map(|(k, v)| v + f64::ln(scale) * (k % 3) as f64)
            .collect()
    };
    let (x1, x2, xa) = (moved(&hand, 1.0), moved(&hand, 0.7), moved(&hand_a, 1.3));
    // the same point again, values after gradients, and gradients after
    // values at a point first evaluated without them
    let order = [
        (false, &x1, true),
        (false, &x2, true),
        (true, &xa, true),
        (false, &x1, false),
        (false, &x2, true),
        (true, &xa, false),
        (false, &x1, true),
        (true, &xa, true),
    ];
    for (aniso, x, grad) in order {
        let (ev, spec) = if aniso { (&eva, &spec_a) } else { (&ev, &spec) };
        let got = on(ev, spec, x, grad);
        assert!(!got.0.is_empty() && !got.1.is_empty());
        assert_same_evaluation(&got, &fresh(ev, spec, x, grad));
    }
}

// Truth: `Evaluator::response`, the full push-through of every point and
// load column (checked against the full FE solve and finite differences
// above). A peak refinement's values-only amplitude solves the dampers'
// system for one case's load columns and pushes one point through: each
// right-hand side's elimination and each slot's push-through are their own,
// so the amplitude must be the response's to the bit, at every point and
// case, isotropic (one slot a point), anisotropic (two: concrete and
// worst-phase cases) and with speed-dependent links, on the grid, between
// grid speeds and on a peak search's curve data (zeros elsewhere), for the
// hand design and a design moved off it.
#[test]
fn amplitude_at_is_the_response_s_amplitude_to_the_bit() {
    let mut checked = 0;
    for (name, (_, _, ev, hand)) in [
        ("isotropic", setup()),
        ("anisotropic", anisotropic_setup()),
        ("speed-dependent", speed_dependent_setup()),
    ] {
        let moved = moved_off(&hand);
        for designs in [&hand, &moved] {
            let imp = samd_opt::optimise::evaluator::impedances(&ev.sites, designs);
            for i in [1, 20, 40] {
                let (lo, hi, data) = at_and_beside(&ev, i);
                for s in &data {
                    let r = ev.response(s, designs, false);
                    let rg = ev.response(s, designs, true);
                    for p in 0..ev.points.len() {
                        for c in 0..ev.cases.len() {
                            let a = ev.amplitude_at(s, designs, p, c);
                            assert_eq!(
                                a.to_bits(),
                                r.amp[p][c].to_bits(),
                                "{name}, speed {}, point {p}, case {c}: {a:e} against {:e}",
                                s.omega,
                                r.amp[p][c]
                            );
                            assert_eq!(a.to_bits(), rg.amp[p][c].to_bits());
                            checked += 1;
                        }
                    }
                }
                // a curve's own data: its point, supports and case alone
                let w = lo + 0.91 * (hi - lo);
                for p in 0..ev.points.len() {
                    for c in 0..ev.cases.len() {
                        let mut scratch = SearchScratch::default();
                        for _ in 0..5 {
                            ev.amplitude_in_search(i, w, designs, &imp, p, c, &mut scratch)
                                .unwrap();
                        }
                        let d = ev.tried_data(&mut scratch, w).cloned().unwrap();
                        let a = ev.amplitude_at(&d, designs, p, c);
                        let r = ev.response(&d, designs, false);
                        assert_eq!(a.to_bits(), r.amp[p][c].to_bits(), "{name}, curve data");
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 100);
}

/// `hand` with its variables moved by -0.1, 0 and +0.1 in turn.
fn moved_off(hand: &[DamperDesign]) -> Vec<DamperDesign> {
    let moved: Vec<f64> = variables_of(hand)
        .iter()
        .enumerate()
        .map(|(k, v)| v + 0.1 * ((k % 3) as f64 - 1.0))
        .collect();
    DesignVector(moved).designs()
}

/// The grid speeds either side of grid speed `i` (rad/s), and the speed
/// data at `i` and at 0.38 of the way between its neighbours.
fn at_and_beside(
    ev: &Evaluator,
    i: usize,
) -> (f64, f64, Vec<samd_opt::optimise::evaluator::SpeedData>) {
    let (lo, hi) = (ev.grid[i - 1].omega, ev.grid[i + 1].omega);
    let data = vec![
        ev.grid[i].clone(),
        ev.speed_data_near(i, lo + 0.38 * (hi - lo)).unwrap(),
    ];
    (lo, hi, data)
}

// Truth: `Evaluator::response` with gradients, every point and case made
// (checked against the full FE solve and finite differences above). A
// refined peak's sample with its gradient solves the dampers' system for
// one case's load columns and the unit loads' columns, pushes one point
// through and sums its gradient over the same terms in the same order, so
// amplitude and gradient must be the response's to the bit, at every point
// and case, isotropic, anisotropic (concrete and worst-phase cases on two
// axes), with speed-dependent links and with semi-active windows that
// switch a damper off at some of the speeds, on the grid, between grid
// speeds and on a peak search's curve data, for the hand design and a
// design moved off it.
#[test]
fn amplitude_and_gradient_at_are_the_response_s_to_the_bit() {
    let bits = |g: &[f64]| g.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    let mut checked = 0;
    // (switched off, on): sites at the speeds checked
    let mut switched = [0usize; 2];
    for (name, (_, _, ev, hand)) in [
        ("isotropic", setup()),
        ("anisotropic", anisotropic_setup()),
        ("speed-dependent", speed_dependent_setup()),
        ("windowed", windowed_setup()),
    ] {
        let moved = moved_off(&hand);
        for designs in [&hand, &moved] {
            let imp = samd_opt::optimise::evaluator::impedances(&ev.sites, designs);
            for i in [1, 20, 40] {
                let (lo, hi, data) = at_and_beside(&ev, i);
                // a curve's own data: its point, supports and case alone
                let w = lo + 0.91 * (hi - lo);
                let mut curves = Vec::new();
                for p in 0..ev.points.len() {
                    for c in 0..ev.cases.len() {
                        let mut scratch = SearchScratch::default();
                        for _ in 0..5 {
                            ev.amplitude_in_search(i, w, designs, &imp, p, c, &mut scratch)
                                .unwrap();
                        }
                        curves.push((p, c, ev.tried_data(&mut scratch, w).cloned().unwrap()));
                    }
                }
                for s in &data {
                    for site in &ev.sites {
                        switched[usize::from(site.is_on(s.omega))] += 1;
                    }
                    let r = ev.response(s, designs, true);
                    for p in 0..ev.points.len() {
                        for c in 0..ev.cases.len() {
                            let (a, g) = ev.amplitude_and_gradient_at(s, designs, p, c);
                            assert_eq!(
                                a.to_bits(),
                                r.amp[p][c].to_bits(),
                                "{name}, speed {}, point {p}, case {c}",
                                s.omega
                            );
                            assert_eq!(
                                bits(&g),
                                bits(&r.grad[p][c]),
                                "{name}, point {p}, case {c}"
                            );
                            assert!(g.iter().any(|&v| v != 0.0));
                            checked += 1;
                        }
                    }
                }
                for (p, c, d) in &curves {
                    let (a, g) = ev.amplitude_and_gradient_at(d, designs, *p, *c);
                    let r = ev.response(d, designs, true);
                    assert_eq!(a.to_bits(), r.amp[*p][*c].to_bits(), "{name}, curve data");
                    assert_eq!(bits(&g), bits(&r.grad[*p][*c]), "{name}, curve data");
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 100);
    // review15: the windows must switch a damper off at some speeds checked
    // (its gradient is then `switched_off_gradient`'s) and leave it on at others
    assert!(switched[0] >= 4 && switched[1] >= 4, "{switched:?}");
}

/// lp_rotor on a 5 rpm grid over the band with narrowed semi-active
/// windows: LPC on from 2650 rpm, LPT up to 2606 rpm, so at the grid speeds
/// near 2505 and 2600 rpm LPC is switched off and near 2700 rpm LPT is.
fn windowed_setup() -> Setup {
    let mut p = lp_rotor();
    p.dampers[0].site.window_rad_s.0 = rpm_to_rad_s(2650.0);
    p.dampers[1].site.window_rad_s.1 = rpm_to_rad_s(2606.0);
    let model = samd_opt::study::build(&p).unwrap().model;
    setup_on(p, model, &rpm_grid(5.0, 300))
}
