//! One analysis of issue 17's parallel benches, `REPEATS` times on a pool
//! of `THREADS`, after its set-up: the driver for
//! `valgrind --tool=callgrind --separate-threads=yes` (instructions per
//! thread, and inside the analysis before, in and after its parallel
//! loop), and for per-thread CPU.
//! `cargo run --release --example par_callgrind -- WHAT THREADS REPEATS`,
//! WHAT one of lp_sweep, comp_sweep, lp_campbell, c776_campbell, c776_sweep;
//! or `leaves THREADS REPEATS`: the sequences rayon runs as one task (no
//! idle thread can take an item from them) in lp_rotor's sweep pieces and
//! Campbell speeds, with its adaptive splits and with one item a task.

use samd_opt::analysis::campbell::{campbell, CampbellSettings};
use samd_opt::analysis::unbalance::sweep;
use samd_opt::analysis::LinearSystem;
use samd_opt::input::Problem;
use samd_opt::study::linear::response_points;
use samd_opt::study::MODAL_CUTOFF_HZ;
use samd_opt::units::rpm_to_rad_s;
use std::time::Instant;

fn lp(
    path: &str,
) -> (
    Problem,
    LinearSystem,
    Vec<samd_opt::analysis::unbalance::ResponsePoint>,
) {
    let p = Problem::from_file(std::path::Path::new(path)).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let cutoff = Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ);
    let sys = LinearSystem::with_cutoff(b.model.clone(), vec![], cutoff).unwrap();
    let (points, _) = response_points(&p, &b.input_nodes);
    (p, sys, points)
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let what = a[1].as_str();
    let threads: usize = a[2].parse().unwrap();
    let repeats: usize = a[3].parse().unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let campbell_speeds: Vec<f64> = (0..=60).map(|k| rpm_to_rad_s(100.0 * k as f64)).collect();
    if what == "leaves" {
        return pool.install(|| leaves(repeats));
    }
    let op: Box<dyn Fn() -> usize + Sync> = match what {
        "lp_sweep" | "c776_sweep" | "lp_campbell" | "c776_campbell" => {
            let path = if what.starts_with("lp") {
                "problems/lp_rotor.toml"
            } else {
                "benches/lp_rotor_refine32.toml"
            };
            let (p, sys, points) = lp(path);
            let speeds: Vec<f64> = if what == "lp_sweep" {
                (0..=1100)
                    .map(|k| rpm_to_rad_s(500.0 + 5.0 * k as f64))
                    .collect()
            } else {
                p.analysis.response.speeds()
            };
            if what.ends_with("sweep") {
                Box::new(move || {
                    sweep(&sys, &p.cases, &points, &speeds)
                        .unwrap()
                        .amplitudes
                        .len()
                })
            } else {
                let cs = campbell_speeds.clone();
                Box::new(move || {
                    campbell(&sys, &cs, CampbellSettings::default())
                        .unwrap()
                        .branches
                        .len()
                })
            }
        }
        "comp_sweep" => {
            let text = std::fs::read_to_string("tests/ross/compressor_example.toml").unwrap();
            let (p, _) = samd_opt::input::ross::problem(&text, "compressor", "compressor").unwrap();
            let b = samd_opt::study::build(&p).unwrap();
            let cutoff = Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ);
            let sys = LinearSystem::with_cutoff(b.model.clone(), vec![], cutoff).unwrap();
            let grid = p.analysis.response.speeds();
            let (lo, hi) = (grid[0], grid[grid.len() - 1]);
            let speeds: Vec<f64> = (0..=1100)
                .map(|k| lo + (hi - lo) * k as f64 / 1100.0)
                .collect();
            let (points, _) = response_points(&p, &b.input_nodes);
            if let samd_opt::analysis::unbalance::HarmonicSolver::Banded(h) = &sys.harmonic {
                eprintln!("banded: {} unknowns, bands {:?}", h.order.len(), h.bands);
            }
            Box::new(move || {
                sweep(&sys, &p.cases, &points, &speeds)
                    .unwrap()
                    .amplitudes
                    .len()
            })
        }
        other => panic!("unknown {other}"),
    };
    let mut n = 0;
    let t0 = Instant::now();
    for _ in 0..repeats {
        n += pool.install(&op);
    }
    eprintln!(
        "{what}: {threads} threads, {:.3} ms a run ({n})",
        t0.elapsed().as_secs_f64() * 1e3 / repeats.max(1) as f64
    );
}

/// The items of each sequence rayon ran as one task (`fold`'s identity is
/// made once a task), over `repeats` loops: the largest and the count,
/// with rayon's adaptive splits and with `with_max_len(1)`.
fn leaves(repeats: usize) {
    use rayon::prelude::*;
    use samd_opt::analysis::harmonic::{self, HarmonicWorkspace};
    let (p, sys, _) = lp("problems/lp_rotor.toml");
    let (cols, _) = samd_opt::model::UnbalanceCase::columns(&p.cases, sys.model.disks.len());
    let speeds: Vec<f64> = (0..=1100)
        .map(|k| rpm_to_rad_s(500.0 + 5.0 * k as f64))
        .collect();
    let campbell_speeds: Vec<f64> = (0..=60).map(|k| rpm_to_rad_s(100.0 * k as f64)).collect();
    let len = harmonic::piece_len(speeds.len());
    let piece = |c: &[f64]| {
        let mut ws = HarmonicWorkspace::default();
        for &w in c {
            harmonic::solve(&sys, &cols, &[], w, &mut ws, "leaves").unwrap();
        }
    };
    let modes = |w: f64| {
        samd_opt::analysis::modal::modes_at(&sys, w).unwrap();
    };
    let report = |name: &str, sizes: Vec<Vec<usize>>| {
        let largest = sizes.iter().flatten().max().unwrap();
        let tasks = sizes.iter().map(|s| s.len()).sum::<usize>() as f64 / sizes.len() as f64;
        let items: usize = sizes[0].iter().sum();
        println!("{name}: {items} items, {tasks:.1} tasks a loop, largest task {largest} items ({:.0} % of the loop)", 100.0 * *largest as f64 / items as f64);
    };
    for one in [false, true] {
        let tag = if one {
            "one item a task"
        } else {
            "adaptive splits"
        };
        let sizes = (0..repeats)
            .map(|_| task_sizes(speeds.par_chunks(len), one, piece))
            .collect();
        report(
            &format!("lp_rotor sweep pieces of {len} speeds, {tag}"),
            sizes,
        );
        let sizes = (0..repeats)
            .map(|_| task_sizes(campbell_speeds.par_iter(), one, |&w| modes(w)))
            .collect();
        report(&format!("lp_rotor Campbell speeds, {tag}"), sizes);
    }
}

/// The items of each task rayon ran `f` over `items` in, in order: with
/// its adaptive splits, or with one item a task (`one`).
fn task_sizes<I: rayon::iter::IndexedParallelIterator>(
    items: I,
    one: bool,
    f: impl Fn(I::Item) + Sync + Send,
) -> Vec<usize> {
    use rayon::prelude::*;
    let count = |n: usize, x: I::Item| {
        f(x);
        n + 1
    };
    if one {
        items.with_max_len(1).fold(|| 0, count).collect()
    } else {
        items.fold(|| 0, count).collect()
    }
}
