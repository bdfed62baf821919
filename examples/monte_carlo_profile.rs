//! One Monte Carlo of lp_rotor for a profiler: `SAMPLES` samples (default
//! 100) of three designs (the baseline, the hand design twice), one
//! thread, each sample's rotor by `MODE` = `rebuilt` (default), `updated`
//! (what `run` does) or `pushed`. With `OPTIMUM=1` the third design is
//! the single-budget optimum instead (three distinct designs, as `run`'s
//! baseline, hand and optimised: the hand design's second measure is
//! otherwise its rotor's kept evaluation). Prints the wall time and the
//! sum of every peak (to compare the routes' results to the bit).
//! `valgrind --tool=callgrind --toggle-collect='*robust::monte_carlo*'
//! target/release/examples/monte_carlo_profile` counts the Monte Carlo alone.

mod common;

use samd_opt::optimise::robust::{self, Route};
use std::sync::Arc;

fn main() {
    let (p, ev, spec, hand) = common::lp_rotor_optimiser();
    let ev = Arc::new(ev);
    let third = match std::env::var("OPTIMUM").as_deref() {
        Ok("1") => {
            let o = &p.optimizer;
            let warm = std::slice::from_ref(&hand);
            samd_opt::optimise::design::optimise(&ev, &spec, warm, o.starts, o.max_iterations)
                .unwrap()
                .designs
        }
        _ => hand.clone(),
    };
    let designs = vec![None, Some(hand), Some(third)];
    let n = std::env::var("SAMPLES").map_or(100, |v| v.parse().unwrap());
    let mode = std::env::var("MODE").unwrap_or_else(|_| "rebuilt".into());
    let route = match mode.as_str() {
        "updated" => Route::Updated,
        "pushed" => Route::Pushed,
        _ => Route::Rebuilt,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let t = std::time::Instant::now();
    let draws = pool
        .install(|| robust::monte_carlo(route, &ev, &p.tolerances, &spec, &designs, n, 1).unwrap());
    let sum: f64 = draws.iter().flat_map(|s| s.peak_m.iter()).sum();
    println!(
        "{n} samples ({mode}): {:.1} ms, sum of peaks {sum:.17e}",
        t.elapsed().as_secs_f64() * 1e3
    );
}
