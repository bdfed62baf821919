#![allow(clippy::needless_range_loop)]
//! The paper's rotor: mesh convergence, the comparison with the paper's
//! critical speeds, the static equilibrium, and determinism.

mod common;
use common::lp_rotor;
use samd_opt::analysis::campbell::{campbell, critical_speeds, CampbellSettings};
use samd_opt::analysis::modal::{modes_at, Whirl};
use samd_opt::analysis::LinearSystem;
use samd_opt::units::rpm_to_rad_s;

fn rest_frequencies(refine: usize) -> Vec<f64> {
    let b = samd_opt::study::build(&lp_rotor().with_refine(refine)).unwrap();
    let sys = LinearSystem::new(b.model, vec![]).unwrap();
    modes_at(&sys, 0.0)
        .unwrap()
        .modes
        .iter()
        .map(|m| m.frequency_rad_s)
        .collect()
}

// Truth: convergence under mesh refinement. The first four frequency pairs
// of the file's mesh (refine 2) lie within 0.05 % of a mesh four times finer,
// and the change shrinks as the mesh is refined.
#[test]
fn default_mesh_is_converged() {
    let f: Vec<Vec<f64>> = [1, 2, 4, 8].iter().map(|&r| rest_frequencies(r)).collect();
    for k in 0..8 {
        let d_2 = (f[1][k] - f[3][k]).abs() / f[3][k];
        let d_1 = (f[0][k] - f[3][k]).abs() / f[3][k];
        println!(
            "mode {}: {:.4} {:.4} {:.4} {:.4} Hz",
            k + 1,
            f[0][k] / std::f64::consts::TAU,
            f[1][k] / std::f64::consts::TAU,
            f[2][k] / std::f64::consts::TAU,
            f[3][k] / std::f64::consts::TAU
        );
        assert!(
            d_2 < 5e-4,
            "mode {}: refine 2 is {d_2:.2e} from refine 8",
            k + 1
        );
        assert!(
            d_2 <= d_1 + 1e-9,
            "mode {}: refinement must not move away",
            k + 1
        );
    }
    // isotropic rotor at rest: the pairs are degenerate
    for k in 0..4 {
        assert!((f[1][2 * k] - f[1][2 * k + 1]).abs() < 1e-6 * f[1][2 * k]);
    }
}

// Truth: force balance. The bearings carry the whole rotor weight, split by
// the lever rule of the disks and shaft about the two bearings.
#[test]
fn static_equilibrium_carries_the_weight() {
    let p = lp_rotor();
    let b = samd_opt::study::build(&p).unwrap();
    let weight = b.model.rotor_mass_kg() * 9.81;
    let loads: Vec<f64> = b
        .bearing_stiffness
        .iter()
        .map(|s| s.static_load_n)
        .collect();
    assert!(
        (loads.iter().sum::<f64>() - weight).abs() < 1e-6 * weight,
        "{loads:?} vs {weight}"
    );
    // symmetric rotor: equal shares
    assert!((loads[0] - loads[1]).abs() < 1e-6 * weight);
    // one ball at the bottom carries it: F = C_b delta^1.5, k = 1.5 C_b delta^0.5
    let delta = (loads[0] / 3.527e9f64).powf(2.0 / 3.0);
    let k = 1.5 * 3.527e9 * delta.sqrt();
    assert!((b.bearing_stiffness[0].vertical_n_per_m - k).abs() < 1e-6 * k);
}

// Truth: force balance again, on a stiff, fine mesh (refine 20, E doubled:
// stiffness entries near 1e13 N/m), where the residual of K q cannot fall
// below its round-off: Newton must stop there, not report a failure (the
// fuzzer found it).
#[test]
fn static_equilibrium_on_a_stiff_fine_mesh() {
    let mut p = lp_rotor().with_refine(20);
    for e in &mut p.elements {
        e.section.youngs_modulus_pa *= 2.0;
    }
    let b = samd_opt::study::build(&p).unwrap();
    let weight = b.model.rotor_mass_kg() * 9.81;
    let total: f64 = b.bearing_stiffness.iter().map(|s| s.static_load_n).sum();
    assert!(
        (total - weight).abs() < 1e-6 * weight,
        "{total} vs {weight}"
    );
}

// The paper reports the first two critical speeds at about 2684 and 3767 rpm.
// Its bearing and support modelling is not fully stated, so the test pins the
// agreement we have and explains it (README, Validation): it fails if a change
// moves either forward critical speed more than 7 % from the paper's.
#[test]
fn critical_speeds_beside_the_paper() {
    let p = lp_rotor();
    let b = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::new(b.model, vec![]).unwrap();
    let speeds: Vec<f64> = (0..=60).map(|k| rpm_to_rad_s(100.0 * k as f64)).collect();
    let c = campbell(&sys, &speeds, CampbellSettings::default()).unwrap();
    let crit = critical_speeds(&sys, &c, 0.01).unwrap();
    let fw: Vec<f64> = crit
        .iter()
        .filter(|c| c.whirl == Whirl::Forward)
        .map(|c| c.speed_rpm())
        .collect();
    for (ours, paper) in fw.iter().zip([2684.0, 3767.0]) {
        let d = 100.0 * (ours - paper) / paper;
        println!("forward critical speed {ours:.2} rpm, paper {paper} rpm, difference {d:+.2} %");
        assert!(d.abs() < 7.0);
    }
    assert!(
        fw.len() >= 2 && fw[0] > 2500.0 && fw[1] < 4000.0,
        "both in the band, as the paper says: {fw:?}"
    );
}

// Truth: determinism. A parallel Campbell sweep gives bit-identical numbers
// with one thread and with several.
#[test]
fn same_numbers_with_any_thread_count() {
    let p = lp_rotor();
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let s = samd_opt::study::Study::run(&p, samd_opt::study::Plan::Full).unwrap();
                samd_opt::report::summary::to_json(&samd_opt::report::summary(&s))
            })
    };
    assert_eq!(run(1), run(3));
}
