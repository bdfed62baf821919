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

/// A solid cone of length `l` from diameter `d0` to `d1`, Euler-Bernoulli.
fn cone(l: f64, d0: f64, d1: f64) -> samd_opt::model::BeamSection {
    samd_opt::model::BeamSection {
        length_m: l,
        outer_diameter_m: d0,
        inner_diameter_m: 0.0,
        youngs_modulus_pa: E,
        shear_modulus_pa: E / 2.6,
        density_kg_per_m3: RHO,
        shear_factor: f64::INFINITY,
        taper: Some(samd_opt::model::beam::Taper {
            outer_diameter_m: d1,
            inner_diameter_m: 0.0,
        }),
    }
}

/// A tapered (conical, solid) cantilever of `n` tapered elements, Euler-
/// Bernoulli, clamped at z = 0: tip deflection under a unit tip load (m/N).
fn tapered_tip_deflection(n: usize, l: f64, d0: f64, d1: f64) -> f64 {
    use samd_opt::model::{BearingTreatment, Model, ShaftElement};
    let whole = cone(l, d0, d1);
    let model = Model {
        node_z_m: (0..=n).map(|i| l * i as f64 / n as f64).collect(),
        elements: (0..n)
            .map(|i| {
                ShaftElement::new(
                    i,
                    whole.part(i as f64 / n as f64, (i + 1) as f64 / n as f64),
                )
            })
            .collect(),
        ..Default::default()
    };
    let k = model.assemble(BearingTreatment::Linear).K;
    // clamp node 0: drop its DOFs; load the tip in x
    let m = 4 * n;
    let kr = nalgebra::DMatrix::<f64>::from_fn(m, m, |i, j| k[(i + 4, j + 4)]);
    let mut f = nalgebra::DVector::<f64>::zeros(m);
    f[m - 4] = 1.0;
    kr.lu().solve(&f).unwrap()[m - 4]
}

// Truth: the deflection of a conical cantilever by the unit-load integral
// delta = int_0^L (L - z)^2 / (E I(z)) dz (Simpson, 20000 intervals), which
// the tapered elements must converge to, and a cone's mass, rho pi L /12
// (d0^2 + d0 d1 + d1^2).
#[test]
fn tapered_elements_converge_to_the_conical_cantilever() {
    let (l, d0, d1) = (0.8, 0.06, 0.03);
    let i_of = |z: f64| {
        let d = d0 + (d1 - d0) * z / l;
        PI * d.powi(4) / 64.0
    };
    let steps = 20000;
    let h = l / steps as f64;
    let g = |z: f64| (l - z).powi(2) / (E * i_of(z));
    let exact = h / 3.0
        * (g(0.0)
            + g(l)
            + (1..steps)
                .map(|k| if k % 2 == 1 { 4.0 } else { 2.0 } * g(k as f64 * h))
                .sum::<f64>());
    let errors: Vec<f64> = [2, 4, 8, 16]
        .iter()
        .map(|&n| (tapered_tip_deflection(n, l, d0, d1) / exact - 1.0).abs())
        .collect();
    println!("tip deflection error at 2, 4, 8, 16 elements: {errors:?}");
    assert!(errors[3] < 1e-4, "{errors:?}");
    // refinement pays: the error falls at least 8x per halving
    for w in errors.windows(2) {
        assert!(w[1] < w[0] / 8.0, "{errors:?}");
    }
    let s = cone(l, d0, d1);
    let cone = RHO * PI * l / 12.0 * (d0 * d0 + d0 * d1 + d1 * d1);
    assert!((s.mass_kg() / cone - 1.0).abs() < 1e-14);
    let rigid: f64 = {
        let m = samd_opt::model::beam::mass(&s);
        let t = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        (0..8)
            .map(|i| (0..8).map(|j| t[i] * m[(i, j)] * t[j]).sum::<f64>())
            .sum()
    };
    assert!(
        (rigid / cone - 1.0).abs() < 1e-12,
        "rigid-body mass {rigid} vs {cone}"
    );
}
