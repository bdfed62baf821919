//! The eigenvalues the commands give are the full model's: heavily damped,
//! cross-coupled and anisotropic rotors with a damper's electromagnet
//! states, on the commands' path (`LinearSystem::with_cutoff` with the
//! study's range), against the full first-order eigenproblem built and
//! solved densely here, independently of the program's solver.

mod common;
use common::*;
use faer::c64;
use samd_opt::analysis::basis::BasisMethod;
use samd_opt::analysis::campbell::{campbell, CampbellSettings};
use samd_opt::analysis::modal::{modes_at, ModalResult};
use samd_opt::analysis::LinearSystem;
use samd_opt::damper::FittedDamper;
use samd_opt::model::{CoefficientTable, Link, Model, Point, SupportMass};
use samd_opt::study::MODAL_CUTOFF_HZ;

const RANGE: f64 = 2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ;

/// A 0.8 m shaft on two bearings with damping near critical for its first
/// modes, between the rotor and two support masses on springs. `isotropic`:
/// both bearings the same in both planes (cross-coupling only skew);
/// otherwise one is anisotropic and cross-coupled (`kxy != -kyx`).
fn heavily_damped(isotropic: bool) -> Model {
    let s = section(0.05, 0.0, RHO, 0.886);
    let mut m = shaft(0.8, 40, s);
    m.disks = vec![
        disk(20, 25.0, 0.30, 0.15, 0.0),
        disk(32, 10.0, 0.12, 0.06, 0.0),
    ];
    m.supports = vec![
        SupportMass {
            name: "a".into(),
            mass_kg: 5.0,
        },
        SupportMass {
            name: "b".into(),
            mass_kg: 5.0,
        },
    ];
    // about 2 sqrt(k m) = 4.4e4 N s/m is critical for the rotor's share of mass
    let (k, c) = if isotropic {
        ([[2e7, 4e6], [-4e6, 2e7]], [[3e4, 0.0], [0.0, 3e4]])
    } else {
        ([[2e7, 4e6], [-1e6, 3e7]], [[2.5e4, 2e3], [2e3, 3.5e4]])
    };
    let bearing = |node: usize, support: usize| Link {
        name: format!("bearing {node}"),
        a: Point::Rotor(node),
        b: Some(Point::Support(support)),
        stiffness_n_per_m: k,
        damping_ns_per_m: c,
        rotational_stiffness_n_m_per_rad: 0.0,
        table: None,
    };
    m.links = vec![
        bearing(4, 0),
        Link {
            stiffness_n_per_m: [[2.5e7, 0.0], [0.0, 2.5e7]],
            damping_ns_per_m: [[3e4, 0.0], [0.0, 3e4]],
            ..bearing(36, 1)
        },
        Link::isotropic("support a", Point::Support(0), None, 5e6, 2e3),
        Link::isotropic("support b", Point::Support(1), None, 5e6, 2e3),
    ];
    m
}

/// A damper on support b, voltage on at every speed, with an
/// electromagnet stiffness large enough to move the modes.
fn damper() -> FittedDamper {
    let hand = lp_rotor().hand_dampers().unwrap();
    let mut d = hand[0].clone();
    d.site.support = 1;
    d.site.window_rad_s = (0.0, f64::INFINITY);
    d.design.v_volt *= 5.0;
    d.design.k_m_n_per_m = 2e4;
    d
}

/// Every eigenvalue of the first-order form with state `[w q, q', f]`
/// (`w` a frequency scale that keeps the matrix balanced), from a dense
/// LU of M and a dense eigen-solution, written here from the equations of
/// motion: `M q'' + (C + W G + dC) q' + (K + dK) q = -(k_m u + f)` at each
/// damper DOF `u`, `f' = w_RL (k_EM u - f)`.
fn first_order_eigenvalues(sys: &LinearSystem, spin: f64) -> Vec<c64> {
    let eig = first_order_matrix(sys, spin).eigenvalues().unwrap();
    eig.into_iter().filter(|l| l.im >= 0.0).collect()
}

/// The first-order matrix of [`first_order_eigenvalues`].
fn first_order_matrix(sys: &LinearSystem, spin: f64) -> faer::Mat<f64> {
    use faer::linalg::solvers::Solve;
    let n = sys.dofs();
    let mm = &sys.matrices;
    let mut k = mm.K.clone();
    let mut c = faer::Mat::<f64>::from_fn(n, n, |i, j| mm.C[(i, j)] + spin * mm.G[(i, j)]);
    for (i, j, dk, dc) in sys.model.speed_delta(spin) {
        k[(i, j)] += dk;
        c[(i, j)] += dc;
    }
    let dampers = sys.damper_impedances(spin);
    let nf = 2 * dampers.len();
    let mut e = faer::Mat::<f64>::zeros(n, nf);
    for (d, (x, z)) in dampers.iter().enumerate() {
        for a in 0..2 {
            k[(x + a, x + a)] += z.k_m_n_per_m;
            e[(x + a, 2 * d + a)] = 1.0;
        }
    }
    let lu = mm.M.partial_piv_lu();
    let (mk, mc, me) = (lu.solve(&k), lu.solve(&c), lu.solve(&e));
    // a scale near the top of the spectrum balances the matrix: its
    // round-off is eps w |lambda| rather than eps w_max^2 / w
    let w = (0..n)
        .map(|i| mm.K[(i, i)].abs() / mm.M[(i, i)])
        .fold(0.0f64, f64::max)
        .sqrt()
        / 4.0;
    let dim = 2 * n + nf;
    let mut a = faer::Mat::<f64>::zeros(dim, dim);
    for i in 0..n {
        a[(i, n + i)] = w;
        for j in 0..n {
            a[(n + i, j)] = -mk[(i, j)] / w;
            a[(n + i, n + j)] = -mc[(i, j)];
        }
        for f in 0..nf {
            a[(n + i, 2 * n + f)] = -me[(i, f)];
        }
    }
    for (d, (x, z)) in dampers.iter().enumerate() {
        for ax in 0..2 {
            let r = 2 * n + 2 * d + ax;
            a[(r, x + ax)] = z.w_rl_rad_s * z.k_em_n_per_m / w;
            a[(r, r)] = -z.w_rl_rad_s;
        }
    }
    a
}

/// `sigma`-shifted inverse iteration on `a` (or its adjoint): a unit vector
/// `v` and the residual `|(a - sigma) v|`, an upper bound on the smallest
/// singular value of `a - sigma` (computed to about eps |a|).
fn inverse_iteration(a: &faer::Mat<c64>, sigma: c64, adjoint: bool) -> (Vec<c64>, f64) {
    use faer::linalg::solvers::Solve;
    let n = a.nrows();
    let shifted = faer::Mat::<c64>::from_fn(n, n, |i, j| {
        let v = if adjoint { a[(j, i)].conj() } else { a[(i, j)] };
        let s = if adjoint { sigma.conj() } else { sigma };
        if i == j {
            v - s
        } else {
            v
        }
    });
    let lu = shifted.partial_piv_lu();
    let unit = |x: &faer::Mat<c64>| {
        let norm = (0..n).map(|i| x[(i, 0)].norm_sqr()).sum::<f64>().sqrt();
        (
            faer::Mat::<c64>::from_fn(n, 1, |i, _| x[(i, 0)] / norm),
            norm,
        )
    };
    let (mut x, _) = unit(&faer::Mat::<c64>::from_fn(n, 1, |i, _| {
        c64::new(1.0 + (0.37 * i as f64).sin(), (0.11 * i as f64).cos())
    }));
    let mut residual = f64::INFINITY;
    for _ in 0..4 {
        let (v, growth) = unit(&lu.solve(&x));
        residual = 1.0 / growth;
        x = v;
    }
    ((0..n).map(|i| x[(i, 0)]).collect(), residual)
}

// Truth: the first-order matrix A built here from the equations of motion
// (lp_rotor at 152 DOFs, hand dampers, 628 rad/s). Its dense eigenvalues
// are uncertain by eps |A| kappa / |lambda| (|A|_F 5e8 against |lambda|
// 300 and kappa 2e4 for the lowest modes: 1e-5), so they cannot check
// the refined eigenvalues to their stated 1e-11, and they differ from
// them by up to 1e-8. The residual can: each refined eigenvalue is an
// eigenvalue of A perturbed by at most 2 eps |A| (smallest singular value
// of A - lambda I), where faer's dense ones need up to 25 eps; and the two
// agree within the dense value's own error bound.
#[test]
fn refined_eigenvalues_are_the_first_order_matrix_s_to_round_off() {
    let sys = lp_rotor_refined(6, None);
    let spin = 628.0;
    let a = first_order_matrix(&sys, spin);
    let n = a.nrows();
    let norm_a = (0..n)
        .flat_map(|i| (0..n).map(move |j| (i, j)))
        .map(|(i, j)| a[(i, j)].powi(2))
        .sum::<f64>()
        .sqrt();
    let dense = a.eigenvalues().unwrap();
    let ac = faer::Mat::<c64>::from_fn(n, n, |i, j| c64::new(a[(i, j)], 0.0));
    let ours = modes_at(&sys, spin).unwrap();
    let (mut worst_ours, mut worst_dense) = (0.0f64, 0.0f64);
    for m in ours.modes.iter().take(12) {
        let l = m.eigenvalue;
        let d = dense
            .iter()
            .copied()
            .min_by(|x, y| (x - l).norm().total_cmp(&(y - l).norm()))
            .unwrap();
        let (x, dense_residual) = inverse_iteration(&ac, d, false);
        let (y, _) = inverse_iteration(&ac, d, true);
        let yx: c64 = x.iter().zip(&y).map(|(x, y)| y.conj() * x).sum();
        let dense_bound = f64::EPSILON * norm_a / yx.norm() / d.norm();
        let (_, residual) = inverse_iteration(&ac, l, false);
        worst_ours = worst_ours.max(residual / norm_a);
        worst_dense = worst_dense.max(dense_residual / norm_a);
        assert!(
            residual <= 2.0 * f64::EPSILON * norm_a,
            "{l}: residual {:.2e} |A|",
            residual / norm_a
        );
        assert!(
            (l - d).norm() <= dense_bound * d.norm(),
            "{l} against the dense {d}: {:.2e} beyond the dense bound {dense_bound:.2e}",
            (l - d).norm() / d.norm()
        );
    }
    // the dense solution is the less accurate one
    assert!(
        worst_dense > 10.0 * worst_ours,
        "{worst_dense:.2e} vs {worst_ours:.2e}"
    );
}

/// samd-opt's eigenvalues at `spin` against the dense truth: every one of
/// them within `tol` (relative to |lambda|) of a true one, its log
/// decrement within `tol` too (its damping ratio above zeta = 0.5), and
/// every true one inside 0.98 of the range found. Returns the worst
/// deviations (eigenvalue, log decrement).
fn compare(sys: &LinearSystem, spin: f64, tol: f64) -> (f64, f64) {
    let ours: ModalResult = modes_at(sys, spin).unwrap();
    let truth = first_order_eigenvalues(sys, spin);
    let mut found: Vec<c64> = ours.modes.iter().map(|m| m.eigenvalue).collect();
    found.extend(ours.real_eigenvalues.iter().map(|&r| c64::new(r, 0.0)));
    let nearest = |l: c64, set: &[c64]| {
        set.iter()
            .copied()
            .min_by(|a, b| (a - l).norm().total_cmp(&(b - l).norm()))
            .unwrap()
    };
    let (mut worst, mut worst_ld) = (0.0f64, 0.0f64);
    for &l in &found {
        let t = nearest(l, &truth);
        let dev = (l - t).norm() / t.norm();
        worst = worst.max(dev);
        assert!(
            dev < tol,
            "at {spin} rad/s: {l} vs the truth's {t} ({dev:.2e})"
        );
        // near the split into two real eigenvalues a pair's imaginary part is
        // ill-conditioned (a Jordan point: a perturbation d moves it by
        // sqrt(d)), in any solver: above zeta = 0.5 the damping ratio is compared
        let zeta = -t.re / t.norm();
        if t.im > 1e-9 * t.norm() && zeta <= 0.5 {
            let (ld, ldt) = (-l.re / l.im, -t.re / t.im);
            let d = (ld / ldt - 1.0).abs();
            worst_ld = worst_ld.max(d);
            assert!(d < tol, "log decrement at {spin} rad/s, {t}: {d:.2e}");
        } else if t.im > 1e-9 * t.norm() {
            let d = ((-l.re / l.norm()) / zeta - 1.0).abs();
            assert!(d < tol, "damping ratio at {spin} rad/s, {t}: {d:.2e}");
        }
    }
    for &t in truth.iter().filter(|t| t.norm() < 0.98 * RANGE) {
        let l = nearest(t, &found);
        assert!(
            (l - t).norm() < tol * t.norm(),
            "at {spin} rad/s the true eigenvalue {t} is missing (nearest {l})"
        );
    }
    (worst, worst_ld)
}

// Truth: the full first-order eigenproblem, built from the equations of
// motion and solved densely in this test. A rotor with bearing damping near
// critical (log decrements of order 1, an overdamped pair), anisotropic and
// cross-coupled bearings, gyroscopic disks and a damper with its
// electromagnet states, on the commands' path: every eigenvalue and log
// decrement to 1e-6 (the demand; about 1e-10 is found), and none
// missing. The truncated basis alone (what the commands gave before) is
// off by more than the tolerance here (2e-5 to 2e-4 on the anisotropic rotor).
#[test]
fn heavily_damped_rotor_has_the_full_models_eigenvalues() {
    for isotropic in [false, true] {
        let sys = LinearSystem::with_cutoff(heavily_damped(isotropic), vec![damper()], Some(RANGE))
            .unwrap();
        for spin in [0.0, 400.0, 1500.0] {
            let (dev, ld) = compare(&sys, spin, 1e-6);
            let r = modes_at(&sys, spin).unwrap();
            let acc = r.accuracy.clone();
            let lds: Vec<String> = r
                .modes
                .iter()
                .take(6)
                .map(|m| format!("{:.2}", m.log_decrement()))
                .collect();
            println!(
                "log decrements {} ..., {} real eigenvalues; basis {} modes",
                lds.join(", "),
                r.real_eigenvalues.len(),
                sys.basis.modes
            );
            println!(
                "isotropic {isotropic}, {spin} rad/s: eigenvalues {dev:.1e}, log decrements {ld:.1e} from the truth; the estimates were {:.1e} off; stated error bound {:.1e}",
                acc.max_estimate_shift, acc.max_relative_error
            );
            assert!(
                acc.max_estimate_shift > 2e-6,
                "a test that would pass truncated"
            );
            assert!(acc.verified && acc.max_relative_error < 1e-9);
        }
    }
}

// Truth: the same dense first-order solution. The Lanczos path that large
// models take (block shift-invert Lanczos, Sturm-checked) gives the same
// eigenvalues as the dense path, both against the truth.
#[test]
fn lanczos_basis_gives_the_full_models_eigenvalues() {
    let sys = LinearSystem::with_basis_method(
        heavily_damped(false),
        vec![damper()],
        Some(RANGE),
        Some(BasisMethod::Lanczos),
    )
    .unwrap();
    assert_eq!(sys.bases.method, BasisMethod::Lanczos);
    for spin in [0.0, 900.0] {
        let (dev, ld) = compare(&sys, spin, 1e-6);
        println!("Lanczos basis, {spin} rad/s: {dev:.1e}, log decrements {ld:.1e}");
    }
}

// Truth: the dense first-order solution at the reported onset speed: the
// largest growth rate Re / |lambda| of the true eigenvalues in the range is
// zero there (to 1e-7), negative just below, positive just above. The
// destabilising cross-coupling grows with speed (a seal's table).
#[test]
fn instability_onset_is_the_root_of_the_growth_rate() {
    let mut model = heavily_damped(true);
    let q = |w: f64| [[0.0, 3e3 * w], [-3e3 * w, 0.0]];
    let zero = [[0.0; 2]; 2];
    model.links.push(Link::tabulated(
        "seal",
        Point::Rotor(20),
        None,
        CoefficientTable::new(&[0.0, 1000.0], &[q(0.0), q(1000.0)], &[zero, zero]),
    ));
    let sys = LinearSystem::with_cutoff(model, vec![], Some(RANGE)).unwrap();
    let speeds: Vec<f64> = (0..=20).map(|k| 100.0 * k as f64).collect();
    let c = campbell(&sys, &speeds, CampbellSettings::default()).unwrap();
    let onset = c.onset_rad_s.expect("the seal destabilises the rotor");
    let growth = |w: f64| {
        first_order_eigenvalues(&sys, w)
            .into_iter()
            .filter(|l| l.norm() < RANGE)
            .map(|l| l.re / l.norm())
            .fold(f64::NEG_INFINITY, f64::max)
    };
    println!(
        "onset {onset:.6} rad/s; growth there {:.2e}, 0.1 % below {:.2e}, above {:.2e}",
        growth(onset),
        growth(0.999 * onset),
        growth(1.001 * onset)
    );
    assert!(
        speeds.iter().all(|&s| (s - onset).abs() > 1.0),
        "not a grid point"
    );
    assert!(growth(onset).abs() < 1e-7);
    assert!(growth(0.999 * onset) < 0.0 && growth(1.001 * onset) > 0.0);
}

/// lp_rotor with every element split in `refine`, with the hand dampers,
/// on the commands' path (the basis found as `method` says, `None`: by size).
fn lp_rotor_refined(refine: usize, method: Option<BasisMethod>) -> LinearSystem {
    let mut p = lp_rotor();
    p.refine = refine;
    let b = samd_opt::study::build(&p).unwrap();
    LinearSystem::with_basis_method(b.model, p.hand_dampers().unwrap(), Some(RANGE), method)
        .unwrap()
}

// Truth: determinism. The Campbell diagram's speeds run in parallel; the
// diagram (every eigenvalue, shape, branch and the accuracy) is the same
// with one and with two threads, on the heavily damped anisotropic rotor
// and on lp_rotor at 296 DOFs.
#[test]
fn campbell_is_identical_with_one_and_two_threads() {
    let systems = [
        LinearSystem::with_cutoff(heavily_damped(false), vec![damper()], Some(RANGE)).unwrap(),
        lp_rotor_refined(12, None),
    ];
    let speeds: Vec<f64> = (0..=12).map(|k| 50.0 * k as f64).collect();
    for sys in &systems {
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| campbell(sys, &speeds, CampbellSettings::default()).unwrap())
        };
        assert_eq!(run(1), run(2));
    }
}

// Truth: gyroscopic splitting. At rest a symmetric rotor's eigenvalues are
// double (forward and backward whirl at one frequency); with speed the
// backward one falls below the forward one, so of each pair at rest the
// branch numbered first is the backward whirl, whichever of the two
// round-off made lower at rest.
#[test]
fn at_rest_the_lower_numbered_branch_of_a_pair_is_the_backward_one() {
    let sys = lp_rotor_refined(2, None);
    let speeds: Vec<f64> = (0..=10).map(|k| 30.0 * k as f64).collect();
    let c = campbell(&sys, &speeds, CampbellSettings::default()).unwrap();
    let mut pairs = 0;
    for w in c.branches.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let (fa, fb) = (a.frequency_rad_s[0], b.frequency_rad_s[0]);
        if (fa - fb).abs() > 1e-9 * fa {
            continue;
        }
        pairs += 1;
        assert_eq!(a.whirl[1], samd_opt::analysis::modal::Whirl::Backward);
        assert_eq!(b.whirl[1], samd_opt::analysis::modal::Whirl::Forward);
        assert!(a.frequency_rad_s[1] < b.frequency_rad_s[1]);
    }
    assert!(pairs >= 4, "{pairs} double eigenvalues at rest");
}
