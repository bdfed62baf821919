//! How the lp_rotor's forward critical speeds move with each modelling
//! choice the paper leaves unstated. Used for the README's validation
//! section: `cargo run --release --example paper_sensitivity`.
use samd_opt::analysis::campbell::*;
use samd_opt::analysis::*;
use samd_opt::input::Problem;
use samd_opt::units::rpm_to_rad_s;
/// Forward critical speeds (rpm); with `nog` the gyroscopic matrix is dropped and every crossing is listed.
fn crit(model: samd_opt::model::Model, nog: bool) -> Vec<f64> {
    let mut sys = LinearSystem::new(model, vec![]).unwrap();
    if nog {
        sys.basis.G.fill(0.0);
    }
    let speeds: Vec<f64> = (0..=70).map(|k| rpm_to_rad_s(k as f64 * 100.0)).collect();
    let c = campbell(&sys, &speeds, Default::default()).unwrap();
    critical_speeds(&sys, &c, 0.01)
        .unwrap()
        .iter()
        .filter(|c| c.whirl == modal::Whirl::Forward || nog)
        .map(|c| c.speed_rpm())
        .collect()
}
fn main() {
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    println!("samd-opt model {:?}", crit(b.model.clone(), false));
    println!("no gyro {:?}", crit(b.model.clone(), true));
    let mut m = b.model.clone();
    for s in &mut m.supports {
        s.mass_kg = 1e-6;
    }
    println!("massless supports {:?}", crit(m, false));
    let mut m = b.model.clone();
    for bb in &mut m.bearings {
        bb.linear_stiffness_n_per_m = 1e12;
    }
    println!("rigid bearings {:?}", crit(m, false));
    let mut m = b.model.clone();
    for d in &mut m.disks {
        d.diametral_inertia_kg_m2 *= 1e-6;
        d.polar_inertia_kg_m2 *= 1e-6;
    }
    println!("point-mass disks {:?}", crit(m, false));
    let mut m = b.model.clone();
    for e in &mut m.elements {
        e.section.shear_factor = f64::INFINITY;
    }
    println!("Euler-Bernoulli {:?}", crit(m, false));
}
