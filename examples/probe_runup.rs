//! scratch: full vs reduced run-ups
use samd_opt::analysis::transient::{simulate, InitialState, SpeedProfile, TransientSettings};
use samd_opt::units::rpm_to_rad_s;
use samd_opt::Problem;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rate: f64 = args.get(1).map_or(500.0, |s| s.parse().unwrap());
    let hand = args.get(2).is_some_and(|s| s == "hand");
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::build(&p).unwrap();
    let n = b.model.dofs();
    let q0 = b.static_position();
    let dampers = if hand { p.hand_dampers().unwrap() } else { vec![] };
    let dur = 2500.0 / rate;
    let prof = SpeedProfile::Ramp { from: rpm_to_rad_s(2000.0), to: rpm_to_rad_s(4500.0), duration: dur };
    for (label, cut, refac, record) in [("full", None, None, true), ("full-refac", None, Some(1.0), false), ("red1000", Some(1000.0), Some(1.0), false), ("red200", Some(200.0), Some(1.0), false), ("red1000-every", Some(1000.0), None, false)] {
        let st = TransientSettings { duration_s: dur, reduction_cutoff_hz: cut, refactor_rad_s: refac, record, ..Default::default() };
        let start = InitialState { q: q0.clone(), v: vec![0.0; n], f: vec![0.0; 2 * dampers.len()] };
        let t0 = std::time::Instant::now();
        let r = simulate(&b.model, &dampers, &p.cases[1], &prof, &start, &st).unwrap();
        println!("{label:14}: disks {:?} um, supports {:?} um, fact {} newton/step {:.2} ({:.3} s)",
            r.peaks.disks.iter().map(|e| (e.distance_m * 1e8).round() / 100.0).collect::<Vec<_>>(),
            r.peaks.supports.iter().map(|e| (e.distance_m * 1e8).round() / 100.0).collect::<Vec<_>>(),
            r.factorisations, r.newton_iterations as f64 / r.steps as f64, t0.elapsed().as_secs_f64());
    }
}
