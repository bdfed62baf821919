//! Benchmarks of the run-up measure on problems/lp_rotor.toml: one run
//! through the file's profile (2000 to 4500 rpm at 500 rpm/s, 5 s at
//! 1e-4 s, Hertz bearings, gravity, the hand dampers), on the full FE model
//! (the baseline of the run) and on the Craig-Bampton model the run-up
//! optimiser uses; and one evaluation of the run-up design problem (the
//! objective and every constraint with its differences), one thread.

use criterion::{criterion_group, criterion_main, Criterion};
use samd_opt::input::Problem;
use samd_opt::optimise::run_up::{RunUpProblem, Windowed};
use samd_opt::optimise::slp::Minimax;
use samd_opt::study::run_up::{spec_of, Setup};
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let path = samd_opt_benches::repo_file("problems/lp_rotor.toml");
    let p = Problem::from_file(&path).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let input = p.run_up.clone().unwrap();
    let setup = Setup::new(&p, &b, &input);
    let hand = p.hand_dampers().unwrap();
    let w = Windowed {
        designs: hand.iter().map(|d| d.design).collect(),
        windows: hand.iter().map(|d| d.site.window_rad_s).collect(),
    };
    let mut g = c.benchmark_group("lp_rotor_run_up");
    g.sample_size(10);
    g.bench_function("run_up_5s_full_model_one_case", |bch| {
        bch.iter(|| pool.install(|| setup.full.run(black_box(&w), 0, 0.0).unwrap()))
    });
    g.bench_function("run_up_5s_reduced_model_one_case", |bch| {
        bch.iter(|| pool.install(|| setup.reduced.run(black_box(&w), 0, 0.0).unwrap()))
    });
    // the hand design's power, as the study's budget when the file gives none
    let budget: f64 = hand
        .iter()
        .map(|d| 2.0 * d.design.properties(&d.site.geometry).power_w)
        .sum();
    let design = samd_opt::study::optimisation::design_spec(&p, budget).unwrap();
    let spec = spec_of(&design, &input);
    let problem = RunUpProblem {
        model: &setup.reduced,
        spec: &spec,
    };
    let x = w.variables();
    g.bench_function(
        "run_up_problem_evaluation_2_cases_with_differences",
        |bch| bch.iter(|| pool.install(|| problem.evaluate(black_box(&x)).unwrap())),
    );
    g.finish();
}

criterion_group!(group, benches);
criterion_main!(group);
