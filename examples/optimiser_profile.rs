//! The single-budget optimiser of lp_rotor (the hand design and the
//! problem's Halton starts, its iteration limit), one rayon thread,
//! `REPEATS` times: the driver for `valgrind --tool=callgrind` of the
//! optimisers' evaluations (the fronts' are the same code), shorter than
//! the fronts. Prints the optimum's objective and evaluations.
//! `cargo run --release --example optimiser_profile -- REPEATS`.

mod common;

fn main() {
    let repeats: usize = std::env::args().nth(1).map_or(1, |a| a.parse().unwrap());
    let (p, ev, spec, hand) = common::lp_rotor_optimiser();
    let o = &p.optimizer;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for _ in 0..repeats {
        let t = std::time::Instant::now();
        let opt = pool
            .install(|| {
                samd_opt::optimise::design::optimise(
                    &ev,
                    &spec,
                    std::slice::from_ref(&hand),
                    o.starts,
                    o.max_iterations,
                )
            })
            .unwrap();
        println!(
            "objective {:e} m, power {:e} W, {} evaluations, {:.3} s",
            opt.objective_m,
            opt.power_w,
            opt.evaluations,
            t.elapsed().as_secs_f64()
        );
    }
}
