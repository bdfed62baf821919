//! The band-stored harmonic solves against faer's dense LU of the same
//! systems, and the sweeps' independence of the thread count.

mod common;
use common::lp_rotor;
use faer::c64;
use faer::linalg::solvers::Solve;
use faer::Mat;
use samd_opt::analysis::harmonic::BandedSystem;
use samd_opt::analysis::unbalance::{
    dynamic_stiffness, response_at, sweep, unbalance_forces, HarmonicSolver,
};
use samd_opt::analysis::LinearSystem;
use samd_opt::input::{ross, Problem};
use samd_opt::model::Model;
use samd_opt::study::linear::response_points;
use samd_opt::units::rpm_to_rad_s;

fn ross_problem(name: &str) -> Problem {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/ross/{name}"));
    let text = std::fs::read_to_string(&path).unwrap();
    ross::problem(&text, name, name).unwrap().0
}

/// lp_rotor's model (refined `refine` times) made anisotropic and
/// cross-coupled: a seal at the LPT disk with kxx != kyy and skew terms.
fn anisotropic(refine: usize) -> (Problem, Model) {
    let p = lp_rotor().with_refine(refine);
    let mut model = samd_opt::study::build(&p).unwrap().model;
    common::add_seal(&mut model);
    (p, model)
}

/// How the responses of `sys` by its own solver compare with faer's dense
/// LU of the full system over `speeds`, per case.
struct Agreement {
    /// Largest backward error `|F - H x| / (|H| |x| + |F|)` (infinity
    /// norms) of the solver's x, with H and F assembled densely by
    /// `dynamic_stiffness` and `unbalance_forces`.
    backward: f64,
    /// Largest `|x - x_dense| / |x_dense|`.
    forward: f64,
    /// Largest ratio of that difference to its first-order perturbation
    /// bound `kappa(H) (backward error of x + backward error of x_dense)`.
    of_bound: f64,
    /// Largest condition number `kappa(H)` (infinity norm).
    kappa: f64,
}

fn inf_norm(m: &Mat<c64>) -> f64 {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)].norm()).sum::<f64>())
        .fold(0.0, f64::max)
}

fn backward_error(h: &Mat<c64>, f: &Mat<c64>, x: &Mat<c64>, c: usize) -> f64 {
    let n = h.nrows();
    let col_norm = |m: &Mat<c64>| (0..n).map(|i| m[(i, c)].norm()).fold(0.0, f64::max);
    let residual = (0..n)
        .map(|i| {
            let hx: c64 = (0..n).map(|j| h[(i, j)] * x[(j, c)]).sum();
            (f[(i, c)] - hx).norm()
        })
        .fold(0.0, f64::max);
    residual / (inf_norm(h) * col_norm(x) + col_norm(f))
}

fn against_dense(sys: &LinearSystem, p: &Problem, speeds: &[f64]) -> Agreement {
    let mut dense = sys.clone();
    dense.harmonic = HarmonicSolver::General;
    let mut a = Agreement {
        backward: 0.0,
        forward: 0.0,
        of_bound: 0.0,
        kappa: 0.0,
    };
    for &w in speeds {
        let h = dynamic_stiffness(sys, w);
        let f = unbalance_forces(sys, &p.cases, w);
        let (x, y) = (
            response_at(sys, &p.cases, w).unwrap(),
            response_at(&dense, &p.cases, w).unwrap(),
        );
        let inverse = h
            .partial_piv_lu()
            .solve(Mat::<c64>::identity(h.nrows(), h.nrows()));
        let kappa = inf_norm(&h) * inf_norm(&inverse);
        a.kappa = a.kappa.max(kappa);
        for c in 0..p.cases.len() {
            let (bx, by) = (backward_error(&h, &f, &x, c), backward_error(&h, &f, &y, c));
            let scale = (0..y.nrows()).map(|i| y[(i, c)].norm()).fold(0.0, f64::max);
            let diff = (0..y.nrows())
                .map(|i| (x[(i, c)] - y[(i, c)]).norm())
                .fold(0.0, f64::max);
            a.backward = a.backward.max(bx);
            a.forward = a.forward.max(diff / scale);
            a.of_bound = a.of_bound.max(diff / scale / (kappa * (bx + by)));
        }
    }
    a
}

/// Both solutions of a backward-stable solve: the band solve's residual is
/// at round-off, and it differs from the dense LU's by no more than the
/// condition number lets two such solutions differ.
fn assert_round_off(name: &str, a: &Agreement) {
    println!(
        "{name}: backward error {:.1e}, against dense LU {:.1e} ({:.1e} of the perturbation bound, condition number up to {:.1e})",
        a.backward, a.forward, a.of_bound, a.kappa
    );
    assert!(
        a.backward < 1e-14,
        "{name}: backward error {:e}",
        a.backward
    );
    assert!(
        a.of_bound < 1.0,
        "{name}: {:e} beyond the bound ({})",
        a.forward,
        a.of_bound
    );
}

/// The banded full system of `sys`, whatever its own solver.
fn banded(sys: &LinearSystem) -> LinearSystem {
    let mut s = sys.clone();
    s.harmonic = HarmonicSolver::Banded(Box::new(BandedSystem::new(&s.model, &s.matrices)));
    s
}

// Truth: the full complex dynamic stiffness assembled densely
// (`dynamic_stiffness`) and faer's dense partial-pivoting LU of it, on the
// rotors the band solve is for: ROSS's compressor (14 bearings and seals
// interpolated at the speed), a ROSS rotor with speed-tabulated bearings,
// one with a support on a support (the DOF order keeps it in the band),
// lp_rotor made anisotropic and cross-coupled (with and without the hand
// dampers, coarse and at 776 DOFs). The band solution's residual in the
// dense system is at round-off (backward error below 1e-14), and it
// differs from faer's by less than the first-order perturbation bound
// `kappa (eta_band + eta_dense)` of two backward-stable solutions.
#[test]
fn banded_general_solve_equals_dense_lu() {
    let mut cases: Vec<(String, LinearSystem, Problem, Vec<f64>)> = Vec::new();
    for name in [
        "compressor_example.toml",
        "speed_bearings.toml",
        "linked_supports.json",
    ] {
        let p = ross_problem(name);
        let model = samd_opt::study::build(&p).unwrap().model;
        let sys = LinearSystem::new(model, vec![]).unwrap();
        let speeds: Vec<f64> = (0..6).map(|k| 50.0 + 190.0 * k as f64).collect();
        cases.push((name.into(), sys, p, speeds));
    }
    for refine in [2, 32] {
        let (p, model) = anisotropic(refine);
        let speeds: Vec<f64> = [800.0, 2684.0, 3000.0, 3767.0, 5000.0]
            .map(rpm_to_rad_s)
            .to_vec();
        let sys = LinearSystem::with_cutoff(model, vec![], Some(1.0)).unwrap();
        let hand = sys.with_dampers(p.hand_dampers().unwrap());
        cases.push((
            format!("anisotropic lp_rotor, refine {refine}"),
            sys,
            p.clone(),
            speeds.clone(),
        ));
        cases.push((
            format!("anisotropic lp_rotor with dampers, refine {refine}"),
            hand,
            p,
            speeds,
        ));
    }
    for (name, sys, p, speeds) in &cases {
        assert!(matches!(sys.harmonic, HarmonicSolver::Banded(_)), "{name}");
        assert_round_off(name, &against_dense(sys, p, speeds));
    }
}

// Truth: as above (residual in the densely assembled system, and faer's
// dense LU within the perturbation bound), for isotropic rotors solved
// both ways the band code offers: the forward-whirl half system (their own
// solver) and the full two-axis banded system (forced). lp_rotor at 56 and
// 776 DOFs with the hand dampers, and lp_rotor saved by ROSS and read back.
#[test]
fn half_and_full_band_solves_of_isotropic_rotors_equal_dense_lu() {
    let mut systems = Vec::new();
    for refine in [2, 32] {
        let p = lp_rotor().with_refine(refine);
        let b = samd_opt::study::build(&p).unwrap();
        let sys = LinearSystem::with_cutoff(b.model, p.hand_dampers().unwrap(), Some(1.0)).unwrap();
        systems.push((format!("lp_rotor refine {refine}"), sys, p));
    }
    let p = ross_problem("lp_rotor_exported.toml");
    let sys = LinearSystem::new(samd_opt::study::build(&p).unwrap().model, vec![]).unwrap();
    systems.push(("lp_rotor through ROSS".into(), sys, p));
    for (name, sys, p) in &systems {
        assert!(
            matches!(sys.harmonic, HarmonicSolver::Isotropic(_)),
            "{name}"
        );
        let speeds: Vec<f64> = [700.0, 2684.0, 3767.0, 5500.0].map(rpm_to_rad_s).to_vec();
        assert_round_off(
            &format!("{name}, half system"),
            &against_dense(sys, p, &speeds),
        );
        assert_round_off(
            &format!("{name}, full band"),
            &against_dense(&banded(sys), p, &speeds),
        );
    }
}

/// `f` run in a rayon pool of `threads` threads.
fn with_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

// Truth: each speed of a sweep is solved alone, so the sweep is the same
// to the last bit with one thread, two and three (pieces of other lengths
// and bounds, each in its own workspace) and with one thread per speed
// (the single solves of `response_at`), for the half system, the full
// banded system (ROSS compressor) and a 776-DOF rotor.
#[test]
fn sweeps_are_bit_identical_with_one_and_two_threads() {
    let lp = lp_rotor();
    let p32 = lp.with_refine(32);
    let compressor = ross_problem("compressor_example.toml");
    for (name, p) in [
        ("lp_rotor", lp),
        ("lp_rotor refine 32", p32),
        ("compressor", compressor),
    ] {
        let b = samd_opt::study::build(&p).unwrap();
        let dampers = p.hand_dampers().unwrap_or_default();
        let sys = LinearSystem::with_cutoff(b.model.clone(), dampers, Some(1.0)).unwrap();
        let (points, _) = response_points(&p, &b.input_nodes);
        let speeds: Vec<f64> = (0..=200)
            .map(|k| rpm_to_rad_s(500.0 + 27.5 * k as f64))
            .collect();
        let one = with_threads(1, || sweep(&sys, &p.cases, &points, &speeds).unwrap());
        let two = with_threads(2, || sweep(&sys, &p.cases, &points, &speeds).unwrap());
        let three = with_threads(3, || sweep(&sys, &p.cases, &points, &speeds).unwrap());
        assert!(one == two && one == three, "{name}: the sweeps differ");
        for s in [0, 77, 200] {
            let x = response_at(&sys, &p.cases, speeds[s]).unwrap();
            for (k, pt) in points.iter().enumerate() {
                let d = sys.model.x_dof(pt.point);
                // a worst-phase case is an envelope: no one solve gives it
                for c in (0..p.cases.len()).filter(|&c| p.cases[c].is_concrete()) {
                    let bits = |v: c64| (v.re.to_bits(), v.im.to_bits());
                    assert_eq!(bits(one.amplitudes[c][s][k].0), bits(x[(d, c)]), "{name}");
                    assert_eq!(
                        bits(one.amplitudes[c][s][k].1),
                        bits(x[(d + 1, c)]),
                        "{name}"
                    );
                }
            }
        }
    }
}
