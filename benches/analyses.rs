//! Benchmarks on problems/lp_rotor.toml: the unbalance sweep and the
//! Campbell diagram, one thread (the figures in benches/README.md); the
//! harmonic solves and sweeps of ROSS's compressor and of lp_rotor at 776
//! DOFs (benches/lp_rotor_refine32.toml), with one and two threads.

use criterion::{criterion_group, criterion_main, Criterion};
use samd_opt::analysis::campbell::{campbell, CampbellSettings};
use samd_opt::analysis::unbalance::{response_at, sweep};
use samd_opt::analysis::LinearSystem;
use samd_opt::input::Problem;
use samd_opt::study::linear::{analyse_design, response_points};
use samd_opt::study::MODAL_CUTOFF_HZ;
use samd_opt::study::{DesignKind, Plan, Study};
use samd_opt::units::rpm_to_rad_s;
use std::hint::black_box;

fn setup() -> (Problem, samd_opt::study::Built, LinearSystem) {
    let path = samd_opt_benches::repo_file("problems/lp_rotor.toml");
    let p = Problem::from_file(&path).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::with_cutoff(
        b.model.clone(),
        vec![],
        Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ),
    )
    .unwrap();
    (p, b, sys)
}

fn benches(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let (p, b, sys) = setup();
    let (points, _) = response_points(&p, &b.input_nodes);
    let speeds = lp_sweep_speeds();
    let campbell_speeds: Vec<f64> = (0..=60).map(|k| rpm_to_rad_s(100.0 * k as f64)).collect();
    let mut g = c.benchmark_group("lp_rotor");
    g.sample_size(20);
    // baseline of the same run: one harmonic solve of the full complex
    // system (dense LU), against the forward-whirl banded half system
    let mut general = sys.clone();
    general.harmonic = samd_opt::analysis::unbalance::HarmonicSolver::General;
    g.bench_function("one_harmonic_solve_full_dense", |bch| {
        bch.iter(|| response_at(&general, &p.cases, black_box(300.0)).unwrap())
    });
    g.bench_function("one_harmonic_solve", |bch| {
        bch.iter(|| response_at(&sys, &p.cases, black_box(300.0)).unwrap())
    });
    g.bench_function("unbalance_sweep_1101_speeds_2_cases", |bch| {
        bch.iter(|| pool.install(|| sweep(&sys, &p.cases, &points, black_box(&speeds)).unwrap()))
    });
    // the same sweep on a thread whose vector registers' upper halves are
    // in use, as faer's matrix-product kernels left them before the
    // vendored fix (vendor/private-gemm-x86): the baseline of the fix
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        g.bench_function(
            "unbalance_sweep_1101_speeds_2_cases_dirty_vector_state",
            |bch| {
                bch.iter(|| {
                    pool.install(|| {
                        // SAFETY: AVX is present (checked above)
                        unsafe { dirty_upper_vector_state() };
                        sweep(&sys, &p.cases, &points, black_box(&speeds)).unwrap()
                    })
                })
            },
        );
    }
    let pool2 = threads(2);
    g.bench_function("unbalance_sweep_1101_speeds_2_cases_2_threads", |bch| {
        bch.iter(|| pool2.install(|| sweep(&sys, &p.cases, &points, black_box(&speeds)).unwrap()))
    });
    // the speeds in parallel: one and two threads in one run (issue 17)
    bench_campbell(&mut g, &pool, &sys, &campbell_speeds);
    bench_campbell(&mut g, &pool2, &sys, &campbell_speeds);
    // one simulated second, nonlinear bearings, gravity, hand dampers
    let hand = p.hand_dampers().unwrap();
    let n = b.model.dofs();
    let start = samd_opt::analysis::transient::InitialState {
        q: b.static_equilibrium.clone().unwrap().q,
        v: vec![0.0; n],
        f: vec![0.0; 2 * hand.len()],
    };
    let settings = samd_opt::analysis::transient::TransientSettings {
        duration_s: 1.0,
        ..Default::default()
    };
    g.sample_size(10);
    g.bench_function("transient_1s_at_1e-4_hertz_bearings_dampers", |bch| {
        bch.iter(|| {
            samd_opt::analysis::transient::simulate(
                &b.model,
                &hand,
                &p.cases[0],
                &samd_opt::analysis::transient::SpeedProfile::Constant(rpm_to_rad_s(2680.0)),
                black_box(&start),
                &settings,
            )
            .unwrap()
        })
    });
    g.finish();
    ross_compressor(c, &pool);
    lp_rotor_776(c, &pool);
    scheduling(c);
}

/// The same-run baseline of the loops' scheduling (issue 17, session 16),
/// two threads: the sweep's pieces (lp_rotor, 56 DOFs, and ROSS's
/// compressor) and the Campbell diagram's speeds (lp_rotor at 56 and 776
/// DOFs, at the diagram's basis level) under rayon's adaptive splits, as
/// before, and one a task, as `sweep` and `campbell` now run them. The
/// loops alone: no orbits, no tracking.
fn scheduling(c: &mut Criterion) {
    use rayon::prelude::*;
    use samd_opt::analysis::harmonic::{self, HarmonicWorkspace};
    use samd_opt::analysis::modal::modes_from_level;
    let pool2 = threads(2);
    let cutoff = Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ);
    let load = |path: &str| {
        let p = Problem::from_file(&samd_opt_benches::repo_file(path)).unwrap();
        let b = samd_opt::study::build(&p).unwrap();
        let sys = LinearSystem::with_cutoff(b.model.clone(), vec![], cutoff).unwrap();
        (p, sys)
    };
    let (lp, lp_sys) = load("problems/lp_rotor.toml");
    let (_, sys776) = load("benches/lp_rotor_refine32.toml");
    let text = std::fs::read_to_string(samd_opt_benches::repo_file(
        "tests/ross/compressor_example.toml",
    ))
    .unwrap();
    let (comp, _) = samd_opt::input::ross::problem(&text, "compressor", "compressor").unwrap();
    let comp_sys =
        LinearSystem::with_cutoff(samd_opt::study::build(&comp).unwrap().model, vec![], cutoff)
            .unwrap();
    let lp_speeds = lp_sweep_speeds();
    let comp_speeds = response_range_1101(&comp);
    let campbell_speeds: Vec<f64> = (0..=60).map(|k| rpm_to_rad_s(100.0 * k as f64)).collect();
    let mut g = c.benchmark_group("scheduling");
    g.sample_size(20);
    for (name, sys, cases, speeds) in [
        ("lp_rotor", &lp_sys, &lp.cases, &lp_speeds),
        ("ross_compressor", &comp_sys, &comp.cases, &comp_speeds),
    ] {
        let (cols, _) = samd_opt::model::UnbalanceCase::columns(cases, sys.model.disks.len());
        let piece = |c: &[f64]| {
            let mut ws = HarmonicWorkspace::default();
            for &w in c {
                harmonic::solve(sys, &cols, &[], w, &mut ws, "bench").unwrap();
            }
            ws.solution()[0]
        };
        for one in [false, true] {
            let tag = if one { "one_a_task" } else { "adaptive_splits" };
            g.bench_function(format!("{name}_sweep_pieces_{tag}_2_threads"), |bch| {
                bch.iter(|| {
                    pool2.install(|| {
                        let c = black_box(speeds).par_chunks(harmonic::piece_len(speeds.len()));
                        if one {
                            c.with_max_len(1).map(piece).collect::<Vec<_>>()
                        } else {
                            c.map(piece).collect::<Vec<_>>()
                        }
                    })
                })
            });
        }
    }
    g.sample_size(10);
    for (name, sys) in [("lp_rotor", &lp_sys), ("lp_rotor_776", &sys776)] {
        let level = campbell(sys, &campbell_speeds, CampbellSettings::default())
            .unwrap()
            .accuracy
            .basis_level;
        let modes = |&w: &f64| modes_from_level(sys, level, w).unwrap().modes.len();
        for one in [false, true] {
            let tag = if one { "one_a_task" } else { "adaptive_splits" };
            g.bench_function(format!("{name}_campbell_speeds_{tag}_2_threads"), |bch| {
                bch.iter(|| {
                    pool2.install(|| {
                        let c = black_box(&campbell_speeds).par_iter();
                        if one {
                            c.with_max_len(1).map(modes).collect::<Vec<_>>()
                        } else {
                            c.map(modes).collect::<Vec<_>>()
                        }
                    })
                })
            });
        }
    }
    g.finish();
}

/// An all-ones YMM register: the upper halves in use until a `vzeroupper`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn dirty_upper_vector_state() {
    std::arch::asm!("vpcmpeqd ymm0, ymm0, ymm0", out("ymm0") _);
}

/// lp_rotor's 1101 sweep speeds: 500 to 6000 rpm in steps of 5.
fn lp_sweep_speeds() -> Vec<f64> {
    (0..=1100)
        .map(|k| rpm_to_rad_s(500.0 + 5.0 * k as f64))
        .collect()
}

/// 1101 speeds over the response range of `p`, ends included.
fn response_range_1101(p: &Problem) -> Vec<f64> {
    let grid = p.analysis.response.speeds();
    let (lo, hi) = (grid[0], grid[grid.len() - 1]);
    (0..=1100)
        .map(|k| lo + (hi - lo) * k as f64 / 1100.0)
        .collect()
}

fn threads(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

/// lp_rotor at 776 DOFs: one solve of the half system against the dense
/// LU of the full system, one of the anisotropic rotor (a seal with cross
/// terms at the LPT disk), and the sweep with one and two threads.
fn lp_rotor_776(c: &mut Criterion, pool: &rayon::ThreadPool) {
    let path = samd_opt_benches::repo_file("benches/lp_rotor_refine32.toml");
    let p = Problem::from_file(&path).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let cutoff = Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ);
    let sys = LinearSystem::with_cutoff(b.model.clone(), vec![], cutoff).unwrap();
    let (points, _) = response_points(&p, &b.input_nodes);
    let speeds = p.analysis.response.speeds();
    let mut general = sys.clone();
    general.harmonic = samd_opt::analysis::unbalance::HarmonicSolver::General;
    let mut aniso = b.model.clone();
    aniso.links.push(samd_opt::model::Link {
        stiffness_n_per_m: [[1.0e3, 1.0e3], [-1.0e3, 3.0e3]],
        damping_ns_per_m: [[30.0, 0.0], [0.0, 10.0]],
        ..samd_opt::model::Link::isotropic(
            "seal",
            samd_opt::model::Point::Rotor(aniso.disks[0].node),
            None,
            0.0,
            0.0,
        )
    });
    let aniso = LinearSystem::with_cutoff(aniso, vec![], cutoff).unwrap();
    let mut g = c.benchmark_group("lp_rotor_776");
    g.sample_size(10);
    g.bench_function("one_harmonic_solve_full_dense", |bch| {
        bch.iter(|| response_at(&general, &p.cases, black_box(300.0)).unwrap())
    });
    g.sample_size(20);
    g.bench_function("one_harmonic_solve", |bch| {
        bch.iter(|| response_at(&sys, &p.cases, black_box(300.0)).unwrap())
    });
    g.bench_function("one_harmonic_solve_anisotropic", |bch| {
        bch.iter(|| response_at(&aniso, &p.cases, black_box(300.0)).unwrap())
    });
    let pool2 = threads(2);
    g.bench_function("unbalance_sweep_1101_speeds_2_cases", |bch| {
        bch.iter(|| pool.install(|| sweep(&sys, &p.cases, &points, black_box(&speeds)).unwrap()))
    });
    g.bench_function("unbalance_sweep_1101_speeds_2_cases_2_threads", |bch| {
        bch.iter(|| pool2.install(|| sweep(&sys, &p.cases, &points, black_box(&speeds)).unwrap()))
    });
    // the Lanczos estimate basis and the refinement on the banded full
    // model: the commands' path for large models
    let campbell_speeds: Vec<f64> = (0..=60).map(|k| rpm_to_rad_s(100.0 * k as f64)).collect();
    g.sample_size(10);
    bench_campbell(&mut g, pool, &sys, &campbell_speeds);
    bench_campbell(&mut g, &pool2, &sys, &campbell_speeds);
    // the hand design's diagram: the dampers' electromagnet states
    let hand = sys.with_dampers(p.hand_dampers().unwrap());
    g.bench_function("campbell_61_speeds_hand_dampers", |bch| {
        bch.iter(|| {
            pool.install(|| {
                campbell(
                    &hand,
                    black_box(&campbell_speeds),
                    CampbellSettings::default(),
                )
                .unwrap()
            })
        })
    });
    // what `samd-opt response` computes (the report aside), with 1 and 2
    // threads: the study as it runs, and the order it had before (at-rest
    // modes, then the baseline, then the hand design, one after another)
    for (n, pool) in [(1, threads(1)), (2, pool2)] {
        g.bench_function(format!("response_study_{n}_threads"), |bch| {
            bch.iter(|| pool.install(|| Study::run(black_box(&p), Plan::Linear).unwrap()))
        });
        g.bench_function(
            format!("response_study_design_after_design_{n}_threads"),
            |bch| bch.iter(|| pool.install(|| design_after_design(black_box(&p)))),
        );
    }
    g.finish();
}

/// The response study's analyses in the order of the code before the
/// designs ran side by side (the bench's same-run baseline).
fn design_after_design(p: &Problem) -> usize {
    let built = samd_opt::study::build(p).unwrap();
    let base = samd_opt::study::base_system(&built).unwrap();
    let rest = samd_opt::analysis::modal::modes_at(&base, 0.0).unwrap();
    let (points, disks) = response_points(p, &built.input_nodes);
    let mut n = rest.modes.len();
    for (kind, dampers) in [
        (DesignKind::Baseline, vec![]),
        (DesignKind::Hand, p.hand_dampers().unwrap()),
    ] {
        let d = analyse_design(p, &base, kind, dampers, &points, &disks, true).unwrap();
        n += d.critical_speeds.len();
    }
    n
}

/// ROSS's compressor example (91 elements, 14 bearings and seals with
/// speed tables, 224 DOFs): the cost of speed-dependent coefficients, and
/// the Campbell diagram with exact eigenvalues.
fn ross_compressor(c: &mut Criterion, pool: &rayon::ThreadPool) {
    let path = samd_opt_benches::repo_file("tests/ross/compressor_example.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let (p, _) = samd_opt::input::ross::problem(&text, "compressor", "compressor").unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let cutoff = Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ);
    let sys = LinearSystem::with_cutoff(b.model.clone(), vec![], cutoff).unwrap();
    let w = 800.0;
    // baseline of the same run: the same rotor with its coefficients frozen at w
    let frozen = LinearSystem::with_cutoff(b.model.at_speed(w), vec![], cutoff).unwrap();
    let mut g = c.benchmark_group("ross_compressor");
    g.sample_size(20);
    g.bench_function("one_harmonic_solve_coefficients_frozen", |bch| {
        bch.iter(|| response_at(&frozen, &p.cases, black_box(w)).unwrap())
    });
    g.bench_function("one_harmonic_solve_coefficients_over_speed", |bch| {
        bch.iter(|| response_at(&sys, &p.cases, black_box(w)).unwrap())
    });
    // 1101 speeds over the response range; baseline of the same run: the
    // dense LU of the full system at every speed
    let sweep_speeds = response_range_1101(&p);
    let points: Vec<samd_opt::analysis::unbalance::ResponsePoint> =
        response_points(&p, &b.input_nodes).0;
    let mut dense = sys.clone();
    dense.harmonic = samd_opt::analysis::unbalance::HarmonicSolver::General;
    g.sample_size(10);
    g.bench_function("unbalance_sweep_1101_speeds_full_dense", |bch| {
        bch.iter(|| {
            pool.install(|| sweep(&dense, &p.cases, &points, black_box(&sweep_speeds)).unwrap())
        })
    });
    g.bench_function("unbalance_sweep_1101_speeds", |bch| {
        bch.iter(|| {
            pool.install(|| sweep(&sys, &p.cases, &points, black_box(&sweep_speeds)).unwrap())
        })
    });
    let pool2 = threads(2);
    g.bench_function("unbalance_sweep_1101_speeds_2_threads", |bch| {
        bch.iter(|| {
            pool2.install(|| sweep(&sys, &p.cases, &points, black_box(&sweep_speeds)).unwrap())
        })
    });
    g.sample_size(20);
    // inside the bearings' and seals' tables, as the ROSS 2.3 comparison
    // (benches/README.md) runs them
    let (a, z) = (418.879_020_478_639_06, 1_151.917_306_316_257_5);
    let speeds: Vec<f64> = (0..=60).map(|k| a + (z - a) * k as f64 / 60.0).collect();
    bench_campbell(&mut g, pool, &sys, &speeds);
    g.finish();
}

/// The 61-speed Campbell diagram on `pool`, under one name in every group
/// (with `_2_threads` when the pool has two).
fn bench_campbell(
    g: &mut criterion::BenchmarkGroup<criterion::measurement::WallTime>,
    pool: &rayon::ThreadPool,
    sys: &LinearSystem,
    speeds: &[f64],
) {
    let name = match pool.current_num_threads() {
        1 => "campbell_61_speeds".to_string(),
        n => format!("campbell_61_speeds_{n}_threads"),
    };
    g.bench_function(name, |bch| {
        bch.iter(|| {
            pool.install(|| campbell(sys, black_box(speeds), CampbellSettings::default()).unwrap())
        })
    });
}

criterion_group!(group, benches);
criterion_main!(group);
