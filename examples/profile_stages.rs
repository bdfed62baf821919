//! Where the time goes in `response` and `optimize` on lp_rotor with its
//! mesh refined (argument: the refinement, default 32: 776 DOFs), stage by
//! stage as `Study::run` takes them, wall clock on all threads:
//! `cargo run --release --example profile_stages 32` (benches/README.md).
use samd_opt::analysis::campbell::{campbell, critical_speeds, CampbellSettings};
use samd_opt::analysis::modal::modes_at;
use samd_opt::analysis::unbalance::{peak, sweep};
use samd_opt::analysis::LinearSystem;
use samd_opt::checkpoint::Checkpoints;
use samd_opt::input::Problem;
use samd_opt::optimise::design::{optimise, variables_of, DesignProblem};
use samd_opt::study::{optimiser_setup, response_points, MODAL_CUTOFF_HZ};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let refine: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(32);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
    let p = Problem::from_file(&path).unwrap().with_refine(refine);
    let t = Instant::now();
    let b = p.build().unwrap();
    println!("dofs {}", b.model.dofs());
    println!(
        "build (model + static equilibrium): {:.4} s",
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let m = b.model.assemble(samd_opt::model::BearingTreatment::Linear);
    println!("  assembly: {:.4} s", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let _ = samd_opt::analysis::unbalance::HarmonicSolver::for_system(&b.model, &m);
    println!(
        "  harmonic solver set-up: {:.4} s",
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let base = LinearSystem::with_cutoff(
        b.model.clone(),
        vec![],
        Some(2.0 * std::f64::consts::PI * MODAL_CUTOFF_HZ),
    )
    .unwrap();
    println!(
        "LinearSystem::with_cutoff (assembly, modal basis, harmonic set-up): {:.4} s",
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let _ = modes_at(&base, 0.0).unwrap();
    println!("modes at rest: {:.4} s", t.elapsed().as_secs_f64());
    let (points, disk_points) = response_points(&p, &b);
    let analyse = |label: &str, d: Vec<samd_opt::analysis::FittedDamper>| {
        let sys = base.with_dampers(d);
        let t = Instant::now();
        let c = campbell(
            &sys,
            &p.analysis.campbell.speeds(),
            CampbellSettings {
                branches: p.analysis.branches,
            },
        )
        .unwrap();
        let _ = critical_speeds(&sys, &c, 0.01).unwrap();
        println!(
            "{label}: Campbell + critical speeds: {:.4} s",
            t.elapsed().as_secs_f64()
        );
        let t = Instant::now();
        let rs = p.analysis.response.speeds();
        let sw = sweep(&sys, &p.cases, &points, &rs).unwrap();
        println!(
            "{label}: sweep {} speeds: {:.4} s",
            rs.len(),
            t.elapsed().as_secs_f64()
        );
        let t = Instant::now();
        for k in 0..p.cases.len() {
            let (lo, hi) = (rs[0], *rs.last().unwrap());
            peak(&sys, &p.cases, &sw, k, &disk_points, lo, hi).unwrap();
            let (lo, hi) = p.band_rad_s;
            peak(&sys, &p.cases, &sw, k, &disk_points, lo, hi).unwrap();
        }
        println!(
            "{label}: peak refinement: {:.4} s",
            t.elapsed().as_secs_f64()
        );
    };
    analyse("baseline", vec![]);
    analyse("hand", p.hand_dampers().unwrap());
    let t = Instant::now();
    let (ev, spec) = optimiser_setup(&p, &b, &base).unwrap().unwrap();
    println!(
        "optimiser precompute ({} speeds): {:.4} s",
        ev.grid.len(),
        t.elapsed().as_secs_f64()
    );
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    let prob = DesignProblem {
        ev: &ev,
        spec: &spec,
    };
    let t = Instant::now();
    for _ in 0..20 {
        prob.linearise(&variables_of(&hand)).unwrap();
    }
    println!(
        "one evaluation (samples, constraints, refined peaks): {:.3} ms",
        t.elapsed().as_secs_f64() / 20.0 * 1e3
    );
    let t = Instant::now();
    let o = optimise(
        &ev,
        &spec,
        &[hand],
        p.optimizer.starts - 1,
        p.optimizer.max_iterations,
        &Checkpoints::none(),
        "",
    )
    .unwrap();
    println!(
        "optimisation ({} starts): {:.4} s, objective {:?}",
        p.optimizer.starts,
        t.elapsed().as_secs_f64(),
        o.objective_m
    );
    let fitted = p
        .dampers
        .iter()
        .zip(&o.designs)
        .map(|(d, x)| samd_opt::analysis::FittedDamper {
            site: d.site.clone(),
            design: *x,
        })
        .collect();
    analyse("optimized", fitted);
}
