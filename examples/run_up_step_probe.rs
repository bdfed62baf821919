//! The run-up ensemble peak (the mean over the cage start angles of the
//! largest disk excursion over the cases) against the time step, the
//! scheme and the reduction's cut-off: the error study of issue 12's
//! reduced model (benches/README.md, session 7).
//!
//! `cargo run --release --example run_up_step_probe -- ROTOR DESIGN MODEL SCHEME DT_S [CUTOFF_HZ]`
//! ROTOR: lp (lp_rotor's profile, both cases) or tapered (tapered_rotor on
//! lp_rotor's ball bearings, 1500 to 6000 rpm at 1000 rpm/s, one case);
//! DESIGN: hand or none; MODEL: full or reduced; SCHEME: wilson,
//! newmark or alpha:RHO (generalised-alpha).

#[path = "../tests/common/tapered.rs"]
mod tapered;

use rayon::prelude::*;
use samd_opt::analysis::transient::Scheme;
use samd_opt::input::run_up::Operation;
use samd_opt::input::Problem;
use samd_opt::optimise::run_up::Windowed;
use samd_opt::study::run_up::Setup;
use samd_opt::units::rpm_to_rad_s;
use tapered::tapered_on_balls;

fn repo(path: &str) -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path)).unwrap()
}

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let lp = Problem::from_toml(&repo("problems/lp_rotor.toml"), "lp_rotor.toml").unwrap();
    let input = lp.run_up.clone().unwrap();
    let (p, spec, op) = match a[0].as_str() {
        "lp" => (lp.clone(), input.clone(), input.operation.clone()),
        _ => (
            tapered_on_balls(),
            samd_opt::input::run_up::RunUpSpec {
                cases: vec![0],
                ..input.clone()
            },
            Operation::Ramp {
                from_rad_s: rpm_to_rad_s(1500.0),
                to_rad_s: rpm_to_rad_s(6000.0),
                rate_rad_s2: rpm_to_rad_s(1000.0),
            },
        ),
    };
    let b = samd_opt::study::build(&p).unwrap();
    let s = Setup::at(&p, &b, &spec, &op);
    let w = match a[1].as_str() {
        "hand" => {
            let d = p.hand_dampers().unwrap();
            Windowed {
                designs: d.iter().map(|f| f.design).collect(),
                windows: d.iter().map(|f| f.site.window_rad_s).collect(),
            }
        }
        _ => Windowed {
            designs: vec![],
            windows: vec![],
        },
    };
    let mut m = if a[2] == "full" {
        s.full.clone()
    } else {
        s.reduced.clone()
    };
    m.settings.scheme = match a[3].as_str() {
        "wilson" => Scheme::WilsonTheta(1.4),
        "newmark" => Scheme::NewmarkAverage,
        x => Scheme::GeneralisedAlpha(x.trim_start_matches("alpha:").parse().unwrap()),
    };
    m.settings.dt_s = a[4].parse().unwrap();
    if let Some(hz) = a.get(5) {
        m.settings.reduction_cutoff_hz = Some(hz.parse().unwrap());
    }
    let nc = m.cases.len();
    let jobs: Vec<(usize, usize)> = (0..s.cage_starts_rad.len())
        .flat_map(|k| (0..nc).map(move |c| (k, c)))
        .collect();
    let t0 = std::time::Instant::now();
    let peaks: Vec<f64> = jobs
        .par_iter()
        .map(|&(k, c)| m.run(&w, c, s.cage_starts_rad[k]).unwrap().disk_max_m())
        .collect();
    let wall = t0.elapsed().as_secs_f64();
    let per_start: Vec<f64> = (0..s.cage_starts_rad.len())
        .map(|k| {
            peaks[k * nc..(k + 1) * nc]
                .iter()
                .fold(0.0, |x: f64, y| x.max(*y))
        })
        .collect();
    let mean = per_start.iter().sum::<f64>() / per_start.len() as f64;
    println!(
        "{} {} {} {} dt {} cutoff {:?}: mean {:.3} um, per start {:?}, {:.2} s wall",
        a[0],
        a[1],
        a[2],
        a[3],
        a[4],
        m.settings.reduction_cutoff_hz,
        mean * 1e6,
        per_start
            .iter()
            .map(|x| (x * 1e7).round() / 10.0)
            .collect::<Vec<_>>(),
        wall
    );
}
