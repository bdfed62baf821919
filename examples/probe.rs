use samd_opt::analysis::*;
use samd_opt::input::Problem;
fn main() {
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    for refine in [1, 2, 4, 8] {
        let b = p.with_refine(refine).build().unwrap();
        let sys = LinearSystem::new(b.model.clone(), vec![]).unwrap();
        let sysr = LinearSystem::with_cutoff(b.model.clone(), vec![], Some(2.0*std::f64::consts::PI*3000.0)).unwrap();
        let t = std::time::Instant::now(); let mr = modal::modes_at(&sysr, 300.0).unwrap(); println!("reduced {} modes {:?} f {:?}", sysr.basis.len(), t.elapsed(), mr.modes.iter().take(6).map(|m| m.frequency_rad_s).collect::<Vec<_>>()); let mf = modal::modes_at(&sys, 300.0).unwrap(); println!("full f {:?}", mf.modes.iter().take(6).map(|m| m.frequency_rad_s).collect::<Vec<_>>());
        let t = std::time::Instant::now();
        let m = modal::modes_at(&sys, 0.0).unwrap();
        let f: Vec<String> = m.modes.iter().take(10).map(|m| format!("{:.2}", m.frequency_rad_s / (2.0 * std::f64::consts::PI))).collect();
        println!("refine {refine} dofs {} t {:?} f_hz {:?}", sys.dofs(), t.elapsed(), f);
        if refine == 2 {
            println!("{:?}", b.bearing_stiffness);
            let speeds: Vec<f64> = (0..=60).map(|k| rpm_to_rad_s(k as f64 * 100.0)).collect();
            let t = std::time::Instant::now();
            let c = campbell::campbell(&sys, &speeds, Default::default()).unwrap();
            println!("campbell {:?}", t.elapsed());
            let cs = campbell::critical_speeds(&sys, &c, 0.01).unwrap();
            for x in &cs { println!("{:?}", x); }
            let hand = p.hand_dampers().unwrap();
            let sysd = sys.with_dampers(hand);
            let c = campbell::campbell(&sysd, &speeds, Default::default()).unwrap();
            let cs = campbell::critical_speeds(&sysd, &c, 0.01).unwrap();
            for x in &cs { println!("damped {:?}", x); }
        }
    }
}
