// scratch: not committed
use samd_opt::analysis::campbell::*;
use samd_opt::damper::{DamperDesign, Impedance};
use samd_opt::input::Problem;
use samd_opt::optimise::design::*;
use samd_opt::study::optimisation::optimiser_setup;
use samd_opt::units::*;

fn scaled(w: &[DamperDesign], b: f64) -> Vec<DamperDesign> {
    let p: f64 = w.iter().map(|d| 2.0 * d.v_volt.powi(2) / d.r_ohm).sum();
    let f = if p > b { (b / p).sqrt() * 0.999 } else { 1.0 };
    w.iter().map(|d| DamperDesign { v_volt: d.v_volt * f, ..*d }).collect()
}
fn main() {
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let base = samd_opt::study::base_system(&b).unwrap();
    let (ev, spec) = optimiser_setup(&p, &b, &base).unwrap().unwrap();
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    let low = vec![
        DamperDesign { r_ohm: 20.0, n_turns: 1167.872, v_volt: 4.139560, gap_m: 0.3e-3, k_m_n_per_m: 5e4 },
        DamperDesign { r_ohm: 20.0, n_turns: 979.4632, v_volt: 4.139560, gap_m: 0.3e-3, k_m_n_per_m: 5e4 },
    ];
    let bud: f64 = std::env::args().nth(1).unwrap().parse().unwrap();
    let s = spec.with_budget(bud);
    let prob = DesignProblem { ev: &ev, spec: &s };
    let settings = slp_settings(200);
    let speeds = p.analysis.campbell.speeds();
    let show = |name: &str, ds: &[DamperDesign]| {
        let fitted = samd_opt::study::fit(&p, ds);
        let sys = base.with_dampers(fitted.clone());
        let c = campbell(&sys, &speeds, CampbellSettings { branches: p.analysis.branches }).unwrap();
        let crit = critical_speeds(&sys, &c, 0.01).unwrap();
        let x = variables_of(ds);
        let (samples, _) = prob.linearise(&x).unwrap();
        let j = samples.iter().map(|s| s.value).fold(0.0, f64::max);
        println!("{name}: J {j:.2} um P {:.4} W", total_power_w(ds));
        for cs in &crit {
            println!("   crit {:.1} rpm {:?} zeta {:.4}", cs.speed_rpm(), cs.whirl, cs.damping_ratio);
        }
        for (d, (site, des)) in p.dampers.iter().zip(ds).enumerate() {
            let z = Impedance::of(des, &site.site.geometry);
            let pr = des.properties(&site.site.geometry);
            let orbit = if ds.is_empty() { 0.0 } else { prob.support_orbit_m(&x, d).unwrap() };
            let ceq: Vec<String> = crit.iter().filter(|c| c.whirl == samd_opt::analysis::modal::Whirl::Forward).map(|c| format!("{:.2}", z.c_eq_ns_per_m(c.speed_rad_s))).collect();
            println!("   {}: R {:.2} N {:.0} V {:.3} G {:.3}mm km {:.0} kEM {:.0} wz {:.1} wRL {:.1} orbit {:.1} um (0.3G {:.1}) c_eq@fwd crit {:?} c_nom {:.2}",
              site.site.name, des.r_ohm, des.n_turns, des.v_volt, des.gap_m*1e3, des.k_m_n_per_m, pr.k_em_n_per_m, pr.w_z_rad_s, pr.w_rl_rad_s, orbit*1e6, 0.3*des.gap_m*1e6, ceq, pr.c_nominal_ns_per_m);
        }
    };
    // baseline
    {
        let c = campbell(&base, &speeds, CampbellSettings { branches: p.analysis.branches }).unwrap();
        for cs in critical_speeds(&base, &c, 0.01).unwrap() { println!("baseline crit {:.1} {:?} zeta {:.4}", cs.speed_rpm(), cs.whirl, cs.damping_ratio); }
    }
    for (name, w) in [("high(hand)", &hand), ("low", &low)] {
        let r = solve_start(&prob, &variables_of(&scaled(w, bud)), &settings).unwrap();
        println!("{name}: {:?}", r.termination);
        show(name, &DesignVector(r.x.clone()).designs());
    }
}
