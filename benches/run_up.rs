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
    let problem = RunUpProblem::new(&setup.reduced, &spec);
    let x = w.variables();
    g.bench_function(
        "run_up_problem_evaluation_2_cases_with_differences",
        |bch| bch.iter(|| pool.install(|| problem.evaluate(black_box(&x)).unwrap())),
    );
    // the same runs each from its start, as the evaluation ran them before
    // its differences continued the base run (issue 12, session 5)
    let points = every_point(&x);
    g.bench_function("run_up_problem_runs_each_from_its_start_2_cases", |bch| {
        bch.iter(|| {
            pool.install(|| {
                for y in &points {
                    for c in 0..2 {
                        black_box(setup.reduced.run(&Windowed::of(y), c, 0.0).unwrap());
                    }
                }
            })
        })
    });
    // a trial point the solver may reject: its values alone (the base runs)
    g.bench_function("run_up_problem_trial_values_only_2_cases", |bch| {
        bch.iter(|| pool.install(|| problem.trial(black_box(&x)).unwrap()))
    });
    g.finish();
}

/// The base point and each damper's five differences (k_m, k_EM, w_RL,
/// w_on, w_off), as the run-up problem moves the variables.
fn every_point(x: &[f64]) -> Vec<Vec<f64>> {
    use samd_opt::damper::Var;
    use samd_opt::optimise::run_up::{FD_STEP, FD_WINDOW_STEP, NRUN, OFF, ON};
    let mut out = vec![x.to_vec()];
    for d in 0..x.len() / NRUN {
        let at = |v: Var| NRUN * d + v.index();
        let moves: [Vec<(usize, f64)>; 5] = [
            vec![(at(Var::Km), FD_STEP)],
            vec![(at(Var::V), 0.5 * FD_STEP)],
            vec![(at(Var::R), FD_STEP), (at(Var::V), FD_STEP)],
            vec![(NRUN * d + ON, FD_WINDOW_STEP)],
            vec![(NRUN * d + OFF, FD_WINDOW_STEP)],
        ];
        for m in moves {
            let mut y = x.to_vec();
            for (i, h) in m {
                y[i] += h;
            }
            out.push(y);
        }
    }
    out
}

criterion_group!(group, benches);
criterion_main!(group);
