//! One Monte Carlo of lp_rotor for a profiler: `SAMPLES` samples (default
//! 100) of the three designs `run` takes (baseline, hand twice here), one
//! thread, each sample's rotor rebuilt or pushed through (`MODE=pushed`).
//! `valgrind --tool=callgrind --toggle-collect='*monte_carlo_by*'
//! target/release/examples/monte_carlo_profile` counts the Monte Carlo alone.

mod common;

use std::sync::Arc;

fn main() {
    let (p, ev, spec, hand) = common::lp_rotor_optimiser();
    let ev = Arc::new(ev);
    let designs = vec![None, Some(hand.clone()), Some(hand)];
    let n = std::env::var("SAMPLES").map_or(100, |v| v.parse().unwrap());
    let pushed = std::env::var("MODE").is_ok_and(|m| m == "pushed");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let t = std::time::Instant::now();
    let draws = pool.install(|| {
        if pushed {
            samd_opt::optimise::robust::monte_carlo_pushed(
                &ev,
                &p.tolerances,
                &spec,
                &designs,
                n,
                1,
            )
        } else if std::env::var("MODE").is_ok_and(|m| m == "updated") {
            samd_opt::optimise::robust::monte_carlo_updated(
                &ev,
                &p.tolerances,
                &spec,
                &designs,
                n,
                1,
            )
        } else {
            samd_opt::optimise::robust::monte_carlo(&ev, &p.tolerances, &spec, &designs, n, 1)
        }
        .unwrap()
    });
    let sum: f64 = draws.iter().flat_map(|s| s.peak_m.iter()).sum();
    println!(
        "{n} samples ({}): {:.1} ms, sum of peaks {sum:.17e}",
        std::env::var("MODE").unwrap_or("rebuilt".into()),
        t.elapsed().as_secs_f64() * 1e3
    );
}
