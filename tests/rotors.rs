//! Rotors with closed-form answers: the Jeffcott rotor and the overhung disk.

mod common;
use common::*;
use samd_opt::analysis::campbell::{campbell, critical_speeds, CampbellSettings};
use samd_opt::analysis::modal::{modes_at, Whirl};
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::{orbit_major, LinearSystem};
use samd_opt::model::UnbalanceCase;
use samd_opt::units::{rad_s_to_rpm, rpm_to_rad_s};

const L: f64 = 0.6;
const M_DISK: f64 = 5.0;

/// Jeffcott: disk at mid-span of a nearly massless shaft on pin supports of
/// stiffness `k_support`. Returns the model and the closed-form stiffness at
/// the disk (bending, shear and support flexibilities in series).
fn jeffcott(k_support: f64, c_disk: f64) -> (samd_opt::model::Model, f64) {
    let s = section(0.02, 0.0, RHO * 1e-4, 0.886);
    let mut m = shaft(L, 8, s);
    let n = m.rotor_nodes();
    m.disks = vec![disk(4, M_DISK, 0.01, 0.005, 20e-6)];
    m.links = vec![
        ground(0, k_support, 0.0, 0.0),
        ground(n - 1, k_support, 0.0, 0.0),
    ];
    if c_disk > 0.0 {
        m.links.push(ground(4, 0.0, c_disk, 0.0));
    }
    let flex = L.powi(3) / (48.0 * E * s.inertia_m4())
        + L / (4.0 * s.shear_factor * s.shear_modulus_pa * s.area_m2())
        + 1.0 / (2.0 * k_support);
    (m, 1.0 / flex)
}

// Truth: the Jeffcott critical speed sqrt(k/m) with k the series stiffness of
// shaft bending, shear and the two supports, for rigid and flexible supports.
#[test]
fn jeffcott_critical_speed_matches_closed_form() {
    for k_support in [1e12, 2e5] {
        let (m, k) = jeffcott(k_support, 0.0);
        let sys = LinearSystem::new(m, vec![]).unwrap();
        let exact = (k / M_DISK).sqrt();
        let speeds: Vec<f64> = (0..=40).map(|i| 1.5 * exact * i as f64 / 40.0).collect();
        let c = campbell(&sys, &speeds, CampbellSettings { branches: 4 }).unwrap();
        let crit = critical_speeds(&sys, &c, 1e-4).unwrap();
        let fw = crit
            .iter()
            .find(|c| c.whirl == Whirl::Forward)
            .expect("a forward critical speed");
        let err = (fw.speed_rad_s - exact).abs() / exact;
        println!(
            "k_support {k_support:e}: critical {:.3} rpm, closed form {:.3} rpm, error {err:.2e}",
            fw.speed_rpm(),
            rad_s_to_rpm(exact)
        );
        // the shaft keeps 1e-4 of steel's density: 1e-5 of the disk mass
        assert!(err < 1e-4, "{err}");
    }
}

// Truth: the damped Jeffcott unbalance response
// r = m e W^2 / |k - m W^2 + i c W| at speeds below, at and above resonance.
#[test]
fn jeffcott_unbalance_response_matches_closed_form() {
    let c_disk = 40.0;
    let (m, k) = jeffcott(1e12, c_disk);
    let sys = LinearSystem::new(m, vec![]).unwrap();
    let case = UnbalanceCase::phased("u", vec![0.3]);
    let wn = (k / M_DISK).sqrt();
    for ratio in [0.5, 0.98, 1.0, 1.5, 3.0] {
        let w = ratio * wn;
        let x = response_at(&sys, std::slice::from_ref(&case), w).unwrap();
        let r = orbit_major(x[(16, 0)], x[(17, 0)]);
        let exact =
            M_DISK * 20e-6 * w * w / ((k - M_DISK * w * w).powi(2) + (c_disk * w).powi(2)).sqrt();
        let err = (r - exact).abs() / exact;
        println!("W/wn {ratio}: {:.4} um vs {:.4} um", r * 1e6, exact * 1e6);
        assert!(err < 1e-3, "{ratio}: {err}");
    }
}

/// Overhung rigid disk on a light cantilever (EB, clamped): whirl
/// frequency from the 2-DOF closed form
/// det [[k11 - m w^2, k12], [k12, k22 - Id w^2 +- Ip W w]] = 0.
fn overhung_closed_form(
    ei: f64,
    l: f64,
    m: f64,
    ip: f64,
    id: f64,
    spin: f64,
    forward: bool,
) -> f64 {
    let (k11, k12, k22) = (12.0 * ei / l.powi(3), -6.0 * ei / l.powi(2), 4.0 * ei / l);
    let sign = if forward { -1.0 } else { 1.0 };
    let det = |w: f64| (k11 - m * w * w) * (k22 - id * w * w - sign * ip * spin * w) - k12 * k12;
    lowest_root(det, 1e-3, 1e5, 200_000)
}

// Truth: the gyroscopic split of an overhung disk: forward whirl stiffens,
// backward softens, by the amounts of the 2-DOF closed form.
#[test]
fn overhung_disk_gyroscopic_split() {
    let l = 0.3;
    let s = section(0.02, 0.0, RHO * 1e-4, f64::INFINITY);
    let mut m = shaft(l, 10, s);
    let n = m.rotor_nodes();
    let (md, ip, id) = (3.0, 0.02, 0.01);
    m.disks = vec![disk(n - 1, md, ip, id, 0.0)];
    m.links = vec![ground(0, 1e13, 0.0, 1e13)];
    let sys = LinearSystem::new(m, vec![]).unwrap();
    let ei = E * s.inertia_m4();
    let rest = overhung_closed_form(ei, l, md, ip, id, 0.0, true);
    for spin_rpm in [3000.0, 9000.0] {
        let spin = rpm_to_rad_s(spin_rpm);
        let r = modes_at(&sys, spin).unwrap();
        let fw = r
            .modes
            .iter()
            .find(|m| m.whirl == Whirl::Forward)
            .unwrap()
            .frequency_rad_s;
        let bw = r
            .modes
            .iter()
            .find(|m| m.whirl == Whirl::Backward)
            .unwrap()
            .frequency_rad_s;
        let (fw0, bw0) = (
            overhung_closed_form(ei, l, md, ip, id, spin, true),
            overhung_closed_form(ei, l, md, ip, id, spin, false),
        );
        println!("{spin_rpm} rpm: forward {fw:.3} ({fw0:.3}), backward {bw:.3} ({bw0:.3}), rest {rest:.3} rad/s");
        assert!(
            fw > rest && bw < rest,
            "forward must stiffen and backward soften"
        );
        assert!((fw - fw0).abs() / fw0 < 1e-3 && (bw - bw0).abs() / bw0 < 1e-3);
        // the split itself is large, so matching it is not a small-effect test
        assert!((fw0 - bw0) / rest > 0.05);
    }
}
