//! scratch: one reduced run-up, timed
use samd_opt::analysis::transient::{SpeedProfile, TransientSettings};
use samd_opt::optimise::run_up::{RunUpModel, Windowed};
use samd_opt::units::rpm_to_rad_s;
use samd_opt::Problem;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cut: f64 = args.get(1).map_or(1000.0, |s| s.parse().unwrap());
    let reps: usize = args.get(2).map_or(3, |s| s.parse().unwrap());
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::build(&p).unwrap();
    let (from, to, rate) = (
        rpm_to_rad_s(2000.0),
        rpm_to_rad_s(4500.0),
        rpm_to_rad_s(500.0),
    );
    let dur = (to - from) / rate;
    let red = if cut > 0.0 { Some(cut) } else { None };
    let settings = TransientSettings {
        duration_s: dur,
        reduction_cutoff_hz: red,
        refactor_rad_s: Some(1.0),
        record: false,
        ..Default::default()
    };
    let model = RunUpModel {
        model: b.model.clone(),
        sites: p.dampers.iter().map(|d| d.site.clone()).collect(),
        cases: p.cases.clone(),
        profile: SpeedProfile::Ramp {
            from,
            to,
            duration: dur,
        },
        duration_s: dur,
        start_q: b.static_position(),
        settings,
    };
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    let w = Windowed {
        designs: hand,
        windows: vec![p.band_rad_s; 2],
    };
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        let r = model.run(&w, 1, 0.0).unwrap();
        println!(
            "{:.3} s: {:.2} um",
            t0.elapsed().as_secs_f64(),
            r.disk_max_m() * 1e6
        );
    }
}
