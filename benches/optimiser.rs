//! Benchmarks of the damper optimiser on problems/lp_rotor.toml, one thread
//! (both Pareto fronts with one and two threads),
//! and on the same rotor at 776 DOFs (benches/lp_rotor_refine32.toml), one
//! and two threads (figures in benches/README.md).

use criterion::{criterion_group, criterion_main, Criterion};
use samd_opt::analysis::unbalance::response_at;
use samd_opt::analysis::LinearSystem;
use samd_opt::damper::FittedDamper;
use samd_opt::input::Problem;
use samd_opt::optimise::design::{optimise, variables_of, DesignProblem};
use samd_opt::study::optimisation::optimiser_setup;
use std::hint::black_box;

/// A problem file of the crate, its model, the bare rotor, the optimiser's
/// evaluator and constraints, and the hand designs.
fn load(
    file: &str,
) -> (
    Problem,
    samd_opt::study::Built,
    LinearSystem,
    samd_opt::optimise::evaluator::Evaluator,
    samd_opt::optimise::spec::DesignSpec,
    Vec<samd_opt::damper::DamperDesign>,
) {
    let p = Problem::from_file(&samd_opt_benches::repo_file(file)).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let base = LinearSystem::new(b.model.clone(), vec![]).unwrap();
    let (ev, spec) = optimiser_setup(&p, &b, &base).unwrap().unwrap();
    let hand = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    (p, b, base, ev, spec, hand)
}

fn benches(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (p, _, base, ev, spec, hand) = load("problems/lp_rotor.toml");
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
        bch.iter(|| pool.install(|| eight_starts(&ev, &spec, &hand, p.optimizer.max_iterations)))
    });
    // the same two benches with the old case set (static and couple, no
    // worst_phase), for the cost of the worst-phase case in the same run
    let mut p2 = p.clone();
    p2.cases.retain(|c| c.is_concrete());
    let b2 = samd_opt::study::build(&p2).unwrap();
    let (ev2, spec2) = optimiser_setup(&p2, &b2, &base).unwrap().unwrap();
    let prob2 = DesignProblem {
        ev: &ev2,
        spec: &spec2,
    };
    g.bench_function(
        "objective_and_constraints_with_refined_peaks_static_couple",
        |bch| bch.iter(|| prob2.linearise(black_box(&x)).unwrap()),
    );
    g.bench_function("optimisation_8_starts_static_couple", |bch| {
        bch.iter(|| pool.install(|| eight_starts(&ev2, &spec2, &hand, p.optimizer.max_iterations)))
    });
    peak_search_solves(&mut g, &ev);
    g.finish();
    fronts(c, &p, &ev, &spec, &hand);
    large(c, &pool);
}

/// Both Pareto fronts of lp_rotor (16 budgets each, with the rules, then
/// without them guided by the first), as `samd-opt pareto` runs them but
/// keeping nothing, with one and two threads.
fn fronts(
    c: &mut Criterion,
    p: &Problem,
    ev: &samd_opt::optimise::evaluator::Evaluator,
    spec: &samd_opt::optimise::spec::DesignSpec,
    hand: &[samd_opt::damper::DamperDesign],
) {
    use samd_opt::optimise::front::{Direct, FrontSettings};
    use samd_opt::optimise::pareto::{both_fronts, budgets, seeds};
    let o = &p.optimizer;
    let b = budgets(o.pareto_power_w.0, o.pareto_power_w.1, o.pareto_budgets);
    let seeds = seeds(spec, &[hand.to_vec()]);
    let settings = FrontSettings::new(samd_opt::optimise::design::front_slp_settings(
        o.max_iterations,
    ));
    let both = || {
        both_fronts(
            ev,
            spec,
            &b,
            &seeds,
            &Direct,
            &Direct,
            &settings,
            |_| Ok(()),
        )
        .unwrap()
    };
    let mut g = c.benchmark_group("pareto");
    g.sample_size(10);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        g.bench_function(format!("both_fronts_16_budgets_{threads}_threads"), |bch| {
            bch.iter(|| pool.install(both))
        });
    }
    g.finish();
}

/// One rotor solve of the peak searches, between grid speeds 150 and 151:
/// the banded FE solve (the search before issue 17, the same-run baseline)
/// and the rotor reduced on the three grid speeds around it.
fn peak_search_solves(
    g: &mut criterion::BenchmarkGroup<criterion::measurement::WallTime>,
    ev: &samd_opt::optimise::evaluator::Evaluator,
) {
    let w = 0.4 * ev.grid[150].omega + 0.6 * ev.grid[151].omega;
    let mut ws = samd_opt::analysis::harmonic::HarmonicWorkspace::default();
    g.bench_function("peak_search_solve_banded_fe", |bch| {
        bch.iter(|| ev.speed_data_with(black_box(w), &mut ws).unwrap())
    });
    g.bench_function("peak_search_solve_reduced", |bch| {
        bch.iter(|| ev.speed_data_near(150, black_box(w)).unwrap())
    });
}

/// The optimiser on lp_rotor at 776 DOFs: its precompute (one solve per
/// band speed), the parts of an evaluation that do not solve the rotor
/// (the band by the reduced evaluation) and those that do (the peak
/// refinements off the grid), and the whole optimisation.
fn large(c: &mut Criterion, pool: &rayon::ThreadPool) {
    let (p, b, base, ev, spec, hand) = load("benches/lp_rotor_refine32.toml");
    let x = variables_of(&hand);
    let prob = DesignProblem {
        ev: &ev,
        spec: &spec,
    };
    let pool2 = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let mut g = c.benchmark_group("optimiser_776");
    g.sample_size(10);
    g.bench_function("precompute_301_speeds", |bch| {
        bch.iter(|| pool.install(|| optimiser_setup(&p, &b, black_box(&base)).unwrap()))
    });
    g.bench_function("band_by_reduced_evaluation", |bch| {
        bch.iter(|| ev.grid_objective(black_box(&hand)))
    });
    g.bench_function("objective_and_constraints_with_refined_peaks", |bch| {
        bch.iter(|| prob.linearise(black_box(&x)).unwrap())
    });
    peak_search_solves(&mut g, &ev);
    for (threads, pl) in [(1, pool), (2, &pool2)] {
        g.bench_function(format!("optimisation_8_starts_{threads}_threads"), |bch| {
            bch.iter(|| pl.install(|| eight_starts(&ev, &spec, &hand, p.optimizer.max_iterations)))
        });
    }
    g.finish();
}

/// The optimisation of the problem files: the hand design and 7 Halton starts.
fn eight_starts(
    ev: &samd_opt::optimise::evaluator::Evaluator,
    spec: &samd_opt::optimise::spec::DesignSpec,
    hand: &[samd_opt::damper::DamperDesign],
    max_iterations: usize,
) -> samd_opt::optimise::design::Optimum {
    optimise(ev, spec, &[hand.to_vec()], 7, max_iterations).unwrap()
}

criterion_group!(group, benches);
criterion_main!(group);
