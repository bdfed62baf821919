//! Natural frequencies of uniform beams against closed-form solutions.

mod common;
use common::*;
use samd_opt::analysis::modal::modes_at;
use samd_opt::analysis::LinearSystem;
use std::f64::consts::PI;

fn frequencies(model: samd_opt::model::Model) -> Vec<f64> {
    let sys = LinearSystem::new(model, vec![]).unwrap();
    let r = modes_at(&sys, 0.0).unwrap();
    // planes are identical: take every other frequency of each degenerate pair
    r.modes
        .iter()
        .map(|m| m.frequency_rad_s)
        .filter(|w| *w > 1.0)
        .step_by(2)
        .collect()
}

/// Exact Timoshenko frequency (rad/s) of mode n of a simply supported beam:
/// the smaller root of det = 0 for w = W sin(kz), phi = Phi cos(kz).
fn timoshenko_ss(n: usize, l: f64, s: &samd_opt::model::BeamSection) -> f64 {
    let (a, i) = (s.area_m2(), s.inertia_m4());
    let kga = s.shear_factor * s.shear_modulus_pa * a;
    let k = n as f64 * PI / l;
    let (ra, ri, ei) = (RHO * a, RHO * i, E * i);
    // (kGA k^2 - rA w2)(EI k^2 + kGA - rI w2) - (kGA k)^2 = 0
    let qa = ra * ri;
    let qb = -(ra * (ei * k * k + kga) + ri * kga * k * k);
    let qc = kga * k * k * (ei * k * k + kga) - (kga * k).powi(2);
    let w2 = (-qb - (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
    w2.sqrt()
}

// Truth: the exact Timoshenko frequency equation of a simply supported thick
// beam (L/d = 8, where shear and rotary inertia lower the frequencies by
// several percent against Euler-Bernoulli).
#[test]
fn simply_supported_thick_beam_matches_timoshenko_theory() {
    let l = 0.4;
    let s = section(0.05, 0.0, RHO, 0.886);
    let mut m = shaft(l, 40, s);
    let n = m.rotor_nodes();
    m.links = vec![ground(0, 1e13, 0.0, 0.0), ground(n - 1, 1e13, 0.0, 0.0)];
    let f = frequencies(m);
    for mode in 1..=3 {
        let exact = timoshenko_ss(mode, l, &s);
        let eb = (mode as f64 * PI / l).powi(2) * (E * s.inertia_m4() / (RHO * s.area_m2())).sqrt();
        let err = (f[mode - 1] - exact).abs() / exact;
        #[rustfmt::skip]
        println!("mode {mode}: FE {:.3} Timoshenko {:.3} EB {:.3} rad/s, error {err:.2e}", f[mode - 1], exact, eb);
        assert!(err < 5e-3, "mode {mode}: {err}");
        assert!(
            exact < 0.99 * eb,
            "the test beam must be thick enough to tell the theories apart"
        );
    }
}

// Truth: the Euler-Bernoulli free-free beam, beta L = 4.7300, 7.8532, 10.9956,
// for a slender beam (L/d = 100) where shear and rotary inertia are negligible.
#[test]
fn free_free_slender_beam_matches_euler_bernoulli() {
    let l = 2.5;
    let s = section(0.025, 0.0, RHO, 0.886);
    let f = frequencies(shaft(l, 60, s));
    let c = (E * s.inertia_m4() / (RHO * s.area_m2())).sqrt();
    for (k, bl) in [4.730_040_7, 7.853_204_6, 10.995_607_8].iter().enumerate() {
        let exact = (bl / l).powi(2) * c;
        let err = (f[k] - exact).abs() / exact;
        println!(
            "mode {}: FE {:.4} EB {:.4} rad/s, error {:.2e}",
            k + 1,
            f[k],
            exact,
            err
        );
        assert!(err < 5e-3, "mode {}: {err}", k + 1);
    }
}
