//! Benchmarks of the robust design on problems/lp_rotor.toml with its
//! tolerances, two threads: the Monte Carlo of 2000 samples (the four
//! designs of `run`, also with one thread: the parallel efficiency; each
//! sample's rotor rebuilt, updated as `run` makes it, or pushed through),
//! one sample's rotor and peaks (rebuilt against updated), and
//! the robust optimisation against the nominal one in the same run
//! (figures in benches/README.md).

use criterion::{criterion_group, criterion_main, Criterion};
use samd_opt::input::Problem;
use samd_opt::optimise::design::optimise;
use samd_opt::optimise::robust::{self, RobustSettings};
use samd_opt::study::optimisation::optimiser_setup;
use std::hint::black_box;
use std::sync::Arc;

fn benches(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let p = Problem::from_file(&samd_opt_benches::repo_file("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let base = samd_opt::study::base_system(&b).unwrap();
    let (ev, spec) = optimiser_setup(&p, &b, &base).unwrap().unwrap();
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    let nominal =
        pool.install(|| optimise(&ev, &spec, std::slice::from_ref(&hand), 4, 200).unwrap());
    let ev = Arc::new(ev);
    let tol = &p.tolerances;
    let settings = RobustSettings {
        check_samples: p.robust.check_samples,
        seed: p.robust.seed,
        tolerance: p.robust.tolerance,
        max_rounds: p.robust.max_rounds,
        max_iterations: p.optimizer.max_iterations,
    };
    let warm = vec![nominal.designs.clone(), hand.clone()];
    let r = pool.install(|| robust::robust_optimise(&ev, tol, &spec, &warm, &settings).unwrap());
    let designs = vec![
        None,
        Some(hand.clone()),
        Some(nominal.designs.clone()),
        Some(r.optimum.designs.clone()),
    ];
    let mut g = c.benchmark_group("robust");
    g.sample_size(10);
    // the parallel efficiency: the same Monte Carlo with one thread, in the
    // same run; each sample's rotor rebuilt, or its grid updated from the
    // nominal one, its own system solved only where its peaks are refined
    // (what `run` does)
    let pool1 = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for (name, route, pool) in [
        (
            "monte_carlo_2000_four_designs_1_thread",
            robust::Route::Rebuilt,
            &pool1,
        ),
        (
            "monte_carlo_2000_four_designs_2_threads",
            robust::Route::Rebuilt,
            &pool,
        ),
        (
            "monte_carlo_2000_four_designs_1_thread_updated",
            robust::Route::Updated,
            &pool1,
        ),
        (
            "monte_carlo_2000_four_designs_2_threads_updated",
            robust::Route::Updated,
            &pool,
        ),
    ] {
        g.bench_function(name, |bch| {
            bch.iter(|| {
                pool.install(|| {
                    black_box(
                        robust::monte_carlo(route, &ev, tol, &spec, &designs, 2000, 1).unwrap(),
                    )
                })
            })
        });
    }
    // one sample, one thread: its rotor and the four designs' band peaks,
    // rebuilt and updated (the basis made once, outside)
    let basis = robust::basis_of(&ev, tol).unwrap();
    let sample = tol.sample(1, 3);
    g.bench_function("monte_carlo_one_sample_four_designs_rebuilt", |bch| {
        bch.iter(|| {
            pool1.install(|| {
                let m = robust::member(&ev, tol, sample.clone()).unwrap();
                black_box(robust::worst_case_m(&[&m], &spec, &designs).unwrap())
            })
        })
    });
    g.bench_function("monte_carlo_one_sample_four_designs_updated", |bch| {
        bch.iter(|| {
            pool1.install(|| {
                let m = robust::member_updated(&ev, basis.as_ref(), tol, sample.clone());
                black_box(robust::worst_case_m(&[&m], &spec, &designs).unwrap())
            })
        })
    });
    // each sample's rotor updated from the nominal one (push-through)
    g.bench_function("monte_carlo_2000_four_designs_2_threads_pushed", |bch| {
        bch.iter(|| {
            pool.install(|| {
                black_box(
                    robust::monte_carlo(robust::Route::Pushed, &ev, tol, &spec, &designs, 2000, 1)
                        .unwrap(),
                )
            })
        })
    });
    // the nominal optimisation as `optimize` runs it (hand and 4 corners
    // warm, Halton starts to 8), then the robust one from its optimum
    g.bench_function("nominal_optimisation_2_threads", |bch| {
        bch.iter(|| {
            pool.install(|| {
                black_box(optimise(&ev, &spec, std::slice::from_ref(&hand), 7, 200).unwrap())
            })
        })
    });
    g.bench_function("robust_optimisation_2_threads", |bch| {
        bch.iter(|| {
            pool.install(|| {
                black_box(robust::robust_optimise(&ev, tol, &spec, &warm, &settings).unwrap())
            })
        })
    });
    g.finish();
}

criterion_group!(robust_benches, benches);
criterion_main!(robust_benches);
