//! Benchmarks of the damper optimiser on problems/lp_rotor.toml, one thread
//! (figures in benches/README.md).

use criterion::{criterion_group, criterion_main, Criterion};
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::LinearSystem;
use samd_opt::damper::FittedDamper;
use samd_opt::input::Problem;
use samd_opt::optimise::design::{optimise, variables_of, DesignProblem};
use samd_opt::study::optimisation::optimiser_setup;
use std::hint::black_box;

fn benches(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let path = samd_opt_benches::repo_file("problems/lp_rotor.toml");
    let p = Problem::from_file(&path).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let base = LinearSystem::new(b.model.clone(), vec![]).unwrap();
    let (ev, spec) = optimiser_setup(&p, &b, &base).unwrap().unwrap();
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    let x = variables_of(&hand);
    let prob = DesignProblem {
        ev: &ev,
        spec: &spec,
    };
    let fitted: Vec<FittedDamper> = p
        .dampers
        .iter()
        .zip(&hand)
        .map(|(d, h)| FittedDamper {
            site: d.site.clone(),
            design: *h,
        })
        .collect();
    let full = base.with_dampers(fitted);
    let speeds: Vec<f64> = ev.grid.iter().map(|s| s.omega).collect();
    let mut g = c.benchmark_group("optimiser");
    g.sample_size(20);
    // baseline of the same run: the band (301 speeds, 2 cases) by full FE harmonic solves
    g.bench_function("band_by_full_fe_solves", |bch| {
        bch.iter(|| {
            speeds
                .iter()
                .map(|&w| response_at(&full, &p.cases, black_box(w)).unwrap()[(0, 0)].re)
                .sum::<f64>()
        })
    });
    g.bench_function("band_by_reduced_evaluation", |bch| {
        bch.iter(|| ev.grid_objective(black_box(&hand)))
    });
    // the objective over the band and its gradient at the worst speed
    g.bench_function("objective_plus_gradient", |bch| {
        bch.iter(|| {
            let (j, (k, pt, c)) = ev.grid_objective(black_box(&hand));
            (j, ev.response(&ev.grid[k], &hand, true).grad[pt][c][0])
        })
    });
    g.bench_function("objective_and_constraints_with_refined_peaks", |bch| {
        bch.iter(|| prob.linearise(black_box(&x)).unwrap())
    });
    g.bench_function("optimisation_8_starts", |bch| {
        bch.iter(|| {
            pool.install(|| {
                optimise(
                    &ev,
                    &spec,
                    std::slice::from_ref(&hand),
                    7,
                    p.optimizer.max_iterations,
                )
                .unwrap()
            })
        })
    });
    g.finish();
}

criterion_group!(group, benches);
criterion_main!(group);
