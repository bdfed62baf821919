//! Structural figures of the parallel sweeps and the Monte Carlo, with 1
//! and 2 threads: wall and process CPU (user + system) per run, heap
//! allocations per run. On a shared machine the wall ratio is the load's;
//! the CPU per run and the allocations are the code's.
//! `tail` compares, on the lp_rotor sweep, rayon's adaptive splits
//! (`par_iter().map_init`, the sweep before) with the fixed pieces of
//! [`harmonic::piece_len`] (the sweep now): workspaces made, the longest
//! stretch of speeds one thread solved while the other solved none, and the tail, from the
//! moment the first thread ran out of work to the end.
//! `cargo run --release --example parallel_profile -- [sweeps|mc|tail] [REPEATS]`.

mod common;

use samd_opt::analysis::unbalance::sweep;
use samd_opt::analysis::LinearSystem;
use samd_opt::input::Problem;
use samd_opt::study::linear::response_points;
use samd_opt::study::MODAL_CUTOFF_HZ;
use samd_opt::units::rpm_to_rad_s;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Instant;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
/// Counting is a shared atomic on every allocation, which itself costs
/// with two threads: on only with `COUNT=1`.
static COUNT: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNT.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        System.alloc(l)
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        System.dealloc(p, l)
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNT.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        System.realloc(p, l, n)
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Process user + system CPU seconds (/proc/self/stat, clock ticks of 10 ms).
fn cpu_s() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap();
    let rest = &s[s.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .to_string()
}

/// Run `f` `repeats` times on pools of 1 and 2 threads, alternating, and
/// print the median wall, the CPU and the allocations per run.
fn measure<T: Send>(name: &str, repeats: usize, f: &(dyn Fn() -> T + Sync)) {
    let pools: Vec<rayon::ThreadPool> = [1, 2]
        .map(|n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .into();
    for p in &pools {
        p.install(|| drop(f()));
    }
    let mut wall = [vec![], vec![]];
    let mut cpu = [0.0; 2];
    let mut allocs = [0usize; 2];
    for _ in 0..repeats {
        for (k, p) in pools.iter().enumerate() {
            let (a0, c0, t0) = (ALLOCS.load(Ordering::Relaxed), cpu_s(), Instant::now());
            let r = p.install(f);
            wall[k].push(t0.elapsed().as_secs_f64());
            cpu[k] += cpu_s() - c0;
            allocs[k] += ALLOCS.load(Ordering::Relaxed) - a0;
            drop(r);
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (w1, w2) = (med(&mut wall[0]), med(&mut wall[1]));
    let r = repeats as f64;
    println!(
        "{name}: wall 1t {:.2} ms, 2t {:.2} ms (ratio {:.2}); CPU per run 1t {:.2} ms, 2t {:.2} ms; allocations per run 1t {}, 2t {}; load {}",
        w1 * 1e3,
        w2 * 1e3,
        w1 / w2,
        cpu[0] / r * 1e3,
        cpu[1] / r * 1e3,
        allocs[0] / repeats,
        allocs[1] / repeats,
        load()
    );
}

fn sweeps(repeats: usize) {
    let cutoff = Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ);
    let lp = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let refined =
        Problem::from_file(std::path::Path::new("benches/lp_rotor_refine32.toml")).unwrap();
    let text = std::fs::read_to_string("tests/ross/compressor_example.toml").unwrap();
    let (comp, _) = samd_opt::input::ross::problem(&text, "compressor", "compressor").unwrap();
    let lp_speeds: Vec<f64> = (0..=1100)
        .map(|k| rpm_to_rad_s(500.0 + 5.0 * k as f64))
        .collect();
    let grid = comp.analysis.response.speeds();
    let (lo, hi) = (grid[0], grid[grid.len() - 1]);
    let comp_speeds: Vec<f64> = (0..=1100)
        .map(|k| lo + (hi - lo) * k as f64 / 1100.0)
        .collect();
    let refined_speeds = refined.analysis.response.speeds();
    for (name, p, speeds, dampers) in [
        ("lp_rotor 56 DOFs, no dampers", &lp, &lp_speeds, false),
        ("lp_rotor 56 DOFs, hand dampers", &lp, &lp_speeds, true),
        ("ROSS compressor 224 DOFs", &comp, &comp_speeds, false),
        ("lp_rotor 776 DOFs", &refined, &refined_speeds, false),
    ] {
        let b = samd_opt::study::build(p).unwrap();
        let d = if dampers {
            p.hand_dampers().unwrap()
        } else {
            vec![]
        };
        let sys = LinearSystem::with_cutoff(b.model.clone(), d, cutoff).unwrap();
        let (points, _) = response_points(p, &b.input_nodes);
        measure(
            &format!("sweep {name}, {} speeds", speeds.len()),
            repeats,
            &|| sweep(&sys, &p.cases, &points, speeds).unwrap(),
        );
    }
}

fn monte_carlo(repeats: usize) {
    let (p, ev, spec, hand) = common::lp_rotor_optimiser();
    let ev = Arc::new(ev);
    let designs = vec![None, Some(hand.clone()), Some(hand)];
    let n = std::env::var("SAMPLES").map_or(400, |v| v.parse().unwrap());
    measure(
        &format!("Monte Carlo {n} samples, 3 designs (baseline, hand twice)"),
        repeats,
        &|| {
            samd_opt::optimise::robust::monte_carlo(
                samd_opt::optimise::robust::Route::Rebuilt,
                &ev,
                &p.tolerances,
                &spec,
                &designs,
                n,
                1,
            )
            .unwrap()
        },
    );
}

/// One solve's thread and start and end (s from the loop's start).
type Span = (usize, f64, f64);

fn tail(repeats: usize) {
    use rayon::prelude::*;
    use samd_opt::analysis::harmonic::{self, HarmonicWorkspace};
    use std::sync::Mutex;
    let cutoff = Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ);
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let sys = LinearSystem::with_cutoff(b.model.clone(), vec![], cutoff).unwrap();
    let (cols, _) = samd_opt::model::UnbalanceCase::columns(&p.cases, sys.model.disks.len());
    let speeds: Vec<f64> = (0..=1100)
        .map(|k| rpm_to_rad_s(500.0 + 5.0 * k as f64))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let solve = |ws: &mut HarmonicWorkspace, w: f64, t0: Instant, log: &Mutex<Vec<Span>>| {
        let a = t0.elapsed().as_secs_f64();
        harmonic::solve(&sys, &cols, &[], w, ws, "profile").unwrap();
        let e = t0.elapsed().as_secs_f64();
        let me = rayon::current_thread_index().unwrap();
        log.lock().unwrap().push((me, a, e));
    };
    for adaptive in [true, false] {
        let (mut inits, mut longest, mut tails, mut walls) = (0, 0, vec![], vec![]);
        for _ in 0..repeats {
            let log = Mutex::new(Vec::with_capacity(speeds.len()));
            let made = AtomicUsize::new(0);
            let t0 = Instant::now();
            pool.install(|| {
                if adaptive {
                    speeds.par_iter().for_each_init(
                        || {
                            made.fetch_add(1, Ordering::Relaxed);
                            HarmonicWorkspace::default()
                        },
                        |ws, &w| solve(ws, w, t0, &log),
                    );
                } else {
                    speeds
                        .par_chunks(harmonic::piece_len(speeds.len()))
                        .for_each(|c| {
                            made.fetch_add(1, Ordering::Relaxed);
                            let mut ws = HarmonicWorkspace::default();
                            for &w in c {
                                solve(&mut ws, w, t0, &log);
                            }
                        });
                }
            });
            walls.push(t0.elapsed().as_secs_f64());
            inits += made.load(Ordering::Relaxed);
            let mut log = log.into_inner().unwrap();
            log.sort_by(|a, b| a.1.total_cmp(&b.1));
            let ends: Vec<f64> = (0..2)
                .map(|t| {
                    log.iter()
                        .filter(|s| s.0 == t)
                        .map(|s| s.2)
                        .fold(0.0, f64::max)
                })
                .collect();
            tails.push(ends[0].max(ends[1]) - ends[0].min(ends[1]));
            // the longest run of consecutive solves (in time) on one thread
            let (mut run, mut last) = (0, usize::MAX);
            for s in &log {
                run = if s.0 == last { run + 1 } else { 1 };
                last = s.0;
                longest = longest.max(run);
            }
        }
        let med = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        println!(
            "{}: workspaces per sweep {:.1}, longest stretch solved by one thread alone {} speeds, median tail {:.2} ms of median wall {:.2} ms (2 threads, {} sweeps, load {})",
            if adaptive { "rayon's adaptive splits (before)" } else { "fixed pieces (now)" },
            inits as f64 / repeats as f64,
            longest,
            med(&mut tails) * 1e3,
            med(&mut walls) * 1e3,
            repeats,
            load()
        );
    }
}

fn main() {
    COUNT.store(std::env::var("COUNT").is_ok(), Ordering::Relaxed);
    let what = std::env::args().nth(1).unwrap_or_else(|| "sweeps".into());
    let repeats: usize = std::env::args().nth(2).map_or(20, |a| a.parse().unwrap());
    match what.as_str() {
        "sweeps" => sweeps(repeats),
        "mc" => monte_carlo(repeats),
        "tail" => tail(repeats),
        other => panic!("unknown {other}: sweeps or mc"),
    }
}
