//! The worst unbalance phase: the envelope against brute force over the
//! phases of every disk, and its relation to the fixed-phase cases.

mod common;
use common::{disk, ground, section, shaft};
use faer::c64;
use samd_opt::analysis::orbit_major;
use samd_opt::analysis::unbalance::{response_at, sweep, ResponsePoint};
use samd_opt::analysis::LinearSystem;
use samd_opt::model::{CaseKind, Link, Model, Point, UnbalanceCase};

/// A shaft on two ground springs with three disks; `anisotropic` makes one
/// spring stiffer in y and adds a cross-coupled seal.
fn three_disk_rotor(anisotropic: bool) -> Model {
    let mut m = shaft(0.9, 12, section(0.04, 0.0, common::RHO, 0.9));
    m.disks = vec![
        disk(3, 6.0, 0.03, 0.016, 20e-6),
        disk(6, 9.0, 0.05, 0.026, 10e-6),
        disk(10, 4.0, 0.02, 0.011, 30e-6),
    ];
    m.links.push(ground(1, 2e6, 60.0, 0.0));
    m.links.push(ground(11, 3e6, 40.0, 0.0));
    if anisotropic {
        m.links.push(Link {
            stiffness_n_per_m: [[0.0, 0.0], [0.0, 4e6]],
            ..Link::isotropic("stiff y", Point::Rotor(1), None, 0.0, 0.0)
        });
        common::add_seal(&mut m);
    }
    m
}

fn worst_case() -> UnbalanceCase {
    UnbalanceCase {
        name: "worst".into(),
        phases_rad: vec![0.0; 3],
        kind: CaseKind::WorstPhase,
    }
}

/// Each disk's response alone at `dof` (x) and `dof + 1` (y), from fixed-phase
/// solves only: `X(disk d at 90 deg) - X(all at 0) = (i - 1) X_d`.
fn single_disk(sys: &LinearSystem, omega: f64, dof: usize) -> Vec<(c64, c64)> {
    let nd = sys.model.disks.len();
    let mut cases = vec![UnbalanceCase::phased("zero", vec![0.0; nd])];
    for d in 0..nd {
        let mut ph = vec![0.0; nd];
        ph[d] = std::f64::consts::FRAC_PI_2;
        cases.push(UnbalanceCase::phased(format!("d{d}"), ph));
    }
    let x = response_at(sys, &cases, omega).unwrap();
    let k = c64::new(-1.0, 1.0);
    (0..nd)
        .map(|d| {
            (
                (x[(dof, d + 1)] - x[(dof, 0)]) / k,
                (x[(dof + 1, d + 1)] - x[(dof + 1, 0)]) / k,
            )
        })
        .collect()
}

/// The orbit's major semi-axis with disk d at phase `phi[d]`.
fn major_at(xy: &[(c64, c64)], phi: &[f64]) -> f64 {
    let (x, y) = xy.iter().zip(phi).fold(
        (c64::new(0.0, 0.0), c64::new(0.0, 0.0)),
        |(sx, sy), (&(x, y), &p)| {
            let e = c64::from_polar(1.0, p);
            (sx + e * x, sy + e * y)
        },
    );
    orbit_major(x, y)
}

/// Brute force over the phases of disks 1.. (disk 0 at 0: only relative
/// phases matter): a 60-point grid per disk, then cyclic golden-section
/// searches along each phase within a grid step until nothing improves.
fn brute_force(xy: &[(c64, c64)]) -> f64 {
    let n: usize = 60;
    let step = std::f64::consts::TAU / n as f64;
    let nd = xy.len();
    let mut best = (0.0, vec![0.0; nd]);
    let total = n.pow(nd as u32 - 1);
    for k in 0..total {
        let mut phi = vec![0.0; nd];
        let mut r = k;
        for p in phi.iter_mut().skip(1) {
            *p = (r % n) as f64 * step;
            r /= n;
        }
        let v = major_at(xy, &phi);
        if v > best.0 {
            best = (v, phi);
        }
    }
    let (mut v, mut phi) = best;
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..200 {
        let before = v;
        for d in 1..nd {
            let (mut a, mut b) = (phi[d] - step, phi[d] + step);
            let at = |t: f64, phi: &mut Vec<f64>| {
                phi[d] = t;
                major_at(xy, phi)
            };
            while b - a > 1e-13 {
                let (c, e) = (b - g * (b - a), a + g * (b - a));
                let mut p = phi.clone();
                if at(c, &mut p) >= at(e, &mut p) {
                    b = e;
                } else {
                    a = c;
                }
            }
            let t = 0.5 * (a + b);
            let mut p = phi.clone();
            let vt = at(t, &mut p);
            if vt > v {
                v = vt;
                phi = p;
            }
        }
        if v - before <= 1e-16 * v {
            break;
        }
    }
    v
}

// Truth: a brute-force search over the phase of every disk (3 disks: two
// relative phases), on single-disk responses recovered from fixed-phase
// solves, maximising the orbit's major semi-axis directly (no reduction to
// one angle). The worst-phase sweep equals it to 1e-9 relative at every
// point and speed, on an isotropic and an anisotropic, cross-coupled rotor.
#[test]
fn worst_phase_equals_brute_force_over_every_disk_phase() {
    for anisotropic in [false, true] {
        let model = three_disk_rotor(anisotropic);
        let sys = LinearSystem::new(model, vec![]).unwrap();
        assert_eq!(
            matches!(
                sys.harmonic,
                samd_opt::analysis::unbalance::HarmonicSolver::Isotropic(_)
            ),
            !anisotropic
        );
        let points: Vec<ResponsePoint> = [1, 3, 6, 8, 10]
            .iter()
            .map(|&n| ResponsePoint {
                name: format!("node{n}"),
                point: Point::Rotor(n),
            })
            .collect();
        let speeds = [150.0, 420.0, 700.0, 1100.0, 1900.0];
        let sw = sweep(&sys, &[worst_case()], &points, &speeds).unwrap();
        let mut worst = 0.0f64;
        for (s, &w) in speeds.iter().enumerate() {
            for (p, pt) in points.iter().enumerate() {
                let xy = single_disk(&sys, w, sys.model.x_dof(pt.point));
                let truth = brute_force(&xy);
                let got = sw.major_m(0, s, p);
                let rel = (got - truth).abs() / truth;
                worst = worst.max(rel);
                assert!(
                    rel < 1e-9,
                    "anisotropic {anisotropic}, {w} rad/s, {}: {got:e} vs brute force {truth:e} ({rel:e})",
                    pt.name
                );
            }
        }
        println!("anisotropic {anisotropic}: worst phase against brute force {worst:.1e}");
    }
}

// Truth: the fixed-phase cases are two of the phases the worst-phase case
// maximises over, so at every speed of lp_rotor's band and at every disk
// and support its orbit is at least theirs (to round-off).
#[test]
fn worst_phase_bounds_static_and_couple_on_lp_rotor() {
    let p = common::lp_rotor();
    let built = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::new(built.model, vec![]).unwrap();
    let wc = p.cases.iter().position(|c| !c.is_concrete()).unwrap();
    let mut points = common::disk_points(&sys.model);
    for j in 0..sys.model.supports.len() {
        points.push(ResponsePoint {
            name: format!("support {j}"),
            point: Point::Support(j),
        });
    }
    let speeds: Vec<f64> = (0..=150)
        .map(|k| samd_opt::units::rpm_to_rad_s(2500.0 + 10.0 * k as f64))
        .collect();
    let sw = sweep(&sys, &p.cases, &points, &speeds).unwrap();
    for (s, speed) in speeds.iter().enumerate() {
        for (q, point) in points.iter().enumerate() {
            let w = sw.major_m(wc, s, q);
            for c in (0..p.cases.len()).filter(|&c| c != wc) {
                let a = sw.major_m(c, s, q);
                assert!(
                    w >= a * (1.0 - 1e-12),
                    "{} at {speed} rad/s: worst phase {w:e} below {} {a:e}",
                    point.name,
                    p.cases[c].name
                );
            }
        }
    }
}
