//! The robust optimiser of lp_rotor for a profiler, one thread: warm from
//! the paper's hand design alone (`run` also warms from the nominal
//! optimum), the problem's robust settings. Prints the wall time and the
//! optimum's objective and variables' bits (to compare builds to the bit).
//! `valgrind --tool=callgrind --toggle-collect='samd_opt::optimise::robust::robust_optimise'
//! target/release/examples/robust_profile` counts the robust optimiser alone.

mod common;

use samd_opt::optimise::design::variables_of;
use samd_opt::optimise::robust::{self, RobustSettings};
use std::sync::Arc;

fn main() {
    let (p, ev, spec, hand) = common::lp_rotor_optimiser();
    let ev = Arc::new(ev);
    let r = &p.robust;
    let settings = RobustSettings {
        check_samples: r.check_samples,
        seed: r.seed,
        tolerance: r.tolerance,
        max_rounds: r.max_rounds,
        max_iterations: p.optimizer.max_iterations,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let t = std::time::Instant::now();
    let o = pool.install(|| {
        robust::robust_optimise(&ev, &p.tolerances, &spec, &[hand], &settings).unwrap()
    });
    let bits: Vec<String> = variables_of(&o.optimum.designs)
        .iter()
        .map(|v| format!("{:016x}", v.to_bits()))
        .collect();
    println!(
        "robust optimiser: {:.1} ms, {} rounds, objective {:.17e} m, x {}",
        t.elapsed().as_secs_f64() * 1e3,
        o.rounds.len(),
        o.optimum.objective_m,
        bits.join(" ")
    );
}
