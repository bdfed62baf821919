// scratch: not committed
use samd_opt::input::Problem;
use samd_opt::optimise::design::*;
use samd_opt::optimise::front::*;
use samd_opt::optimise::pareto::*;
use samd_opt::study::optimisation::optimiser_setup;
use std::time::Instant;

fn main() {
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let base = samd_opt::study::base_system(&b).unwrap();
    let (ev, spec) = optimiser_setup(&p, &b, &base).unwrap().unwrap();
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    let args: Vec<f64> = std::env::args().skip(1).map(|s| s.parse().unwrap()).collect();
    let budgets_w = if args.len() == 3 { budgets(args[0], args[1], args[2] as usize) } else { budgets(1e-3, 10.0, 16) };
    let seeds = seeds(&spec, &[hand]);
    let settings = FrontSettings::new(slp_settings(200));
    let problem = DesignProblem { ev: &ev, spec: &spec };
    for rules in [true, false] {
        let sp = if rules { spec.clone() } else { spec.without_rules() };
        let problem = DesignProblem { ev: &ev, spec: &sp };
        let t = Instant::now();
        let f = front(&problem, &budgets_w, &seeds, &[], &Direct, &settings).unwrap();
        let dt = t.elapsed().as_secs_f64();
        let mut by: std::collections::BTreeMap<String, (usize, usize, usize)> = Default::default();
        for r in &f.records {
            let e = by.entry(format!("{:?}", r.job.pass)).or_default();
            e.0 += 1; e.1 += r.solve.result.evaluations; e.2 += r.solve.result.iterations;
        }
        for fo in &f.folds { for (_, l, u) in &fo.steps { let e = by.entry("Fold".into()).or_default(); e.0 += 2; e.1 += l.result.evaluations + u.result.evaluations; } }
        println!("rules {rules}: {dt:.2}s {:?}", by);
        for k in 0..budgets_w.len() {
            let br = f.branches_at(k, &settings);
            println!("  b {:.4e} best {:?} branches {:?}", budgets_w[k], f.best[k].map(|i| (f.records[i].solve.objective, f.records[i].solve.power_w, f.records[i].job)), br.iter().map(|&i| (f.records[i].solve.objective * 1.0).round()).collect::<Vec<_>>());
        }
        for fo in &f.folds {
            println!("  fold {:?}: {:.3} -> {:.3} steps {}", fo.bracket_w, fo.from.objective, fo.to.objective, fo.steps.len());
        }
    }
    let _ = problem;
}
