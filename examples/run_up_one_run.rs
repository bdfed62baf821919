//! One reduced run of lp_rotor's run-up profile as the optimiser evaluates
//! it (hand dampers, case 0, cage angle 0), as the bench
//! `run_up_5s_reduced_model_one_case` times it: for instruction counts
//! (`valgrind --tool=callgrind`) and the run's work (steps, Newton
//! iterations, factorisations). `REPEATS` (default 1) runs; a second
//! argument `full` runs the full FE model instead, as
//! `run_up_5s_full_model_one_case` does. A third argument `group` runs
//! instead, each repeat, the design's group of the run-up study (every
//! cage angle, both cases) with one store of factorisations
//! ([`SharedFactors`]); `alone`, the same runs each on its own; a fourth,
//! how many of the cage angles (default all).

use samd_opt::analysis::transient::{InitialState, Integrator, SharedFactors, Status};
use samd_opt::input::Problem;
use samd_opt::study::run_up::Setup;

fn main() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
    let p = Problem::from_file(&path).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let input = p.run_up.clone().unwrap();
    let setup = Setup::new(&p, &b, &input);
    let hand = p.hand_dampers().unwrap();
    let repeats: usize = std::env::args().nth(1).map_or(1, |a| a.parse().unwrap());
    let m = match std::env::args().nth(2).as_deref() {
        Some("full") => &setup.full,
        _ => &setup.reduced,
    };
    let group = std::env::args().nth(3);
    let angles: usize = std::env::args()
        .nth(4)
        .map_or(setup.cage_starts_rad.len(), |a| a.parse().unwrap());
    let runs: Vec<(usize, f64)> = match group {
        Some(_) => setup.cage_starts_rad[..angles]
            .iter()
            .flat_map(|&a| (0..m.cases.len()).map(move |c| (c, a)))
            .collect(),
        None => vec![(0, 0.0)],
    };
    let t0 = std::time::Instant::now();
    for _ in 0..repeats {
        let factors = SharedFactors::new();
        for &(case, cage_start_rad) in &runs {
            let n = m.start_q.len();
            let start = InitialState {
                q: m.start_q.clone(),
                v: vec![0.0; n],
                f: vec![0.0; 2 * hand.len()],
            };
            let settings = samd_opt::TransientSettings {
                cage_start_rad,
                ..m.settings
            };
            let it = Integrator::new(
                &m.model,
                &hand,
                &m.cases[case],
                &m.profile,
                &start,
                &settings,
            )
            .unwrap();
            let mut it = match group.as_deref() {
                Some("group") => it.sharing(&factors),
                _ => it,
            };
            while it.step().unwrap() == Status::Running {}
            let r = it.finish();
            println!(
                "steps {}, Newton iterations {} ({:.3} a step), factorisations {}, peak {:.9} um",
                r.steps_taken,
                r.newton_iterations,
                r.newton_iterations as f64 / r.steps_taken as f64,
                r.factorisations,
                r.peaks.disk_max_m() * 1e6
            );
        }
        if group.is_some() {
            println!("{} factorisations kept", factors.len());
        }
    }
    println!(
        "{:.1} ms a repeat",
        t0.elapsed().as_secs_f64() * 1e3 / repeats as f64
    );
}
