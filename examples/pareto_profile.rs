//! Profile of both Pareto fronts of lp_rotor: every solve logged (pass,
//! budget, iterations, seconds, objective), totals per pass, the fronts
//! printed. `cargo run --release --example pareto_profile -- THREADS`.

mod common;

use samd_opt::optimise::design::{variables_of, DesignProblem};
use samd_opt::optimise::front::{FrontSettings, Job, Runner, Solve};
use samd_opt::optimise::pareto::{both_fronts, budgets, seeds};
use std::sync::Mutex;
use std::time::Instant;

/// One solve: its job, SLP iterations, seconds, objective and termination.
type Entry = (Job, usize, f64, f64, String);

struct Log(Mutex<Vec<Entry>>, Instant, Mutex<Vec<(f64, f64)>>);

impl<E: Send> Runner<E> for Log {
    type Error = E;
    fn run(&self, job: &Job, solve: &(dyn Fn() -> Result<Solve, E> + Sync)) -> Result<Solve, E> {
        let t = Instant::now();
        let s = solve()?;
        let dt = t.elapsed().as_secs_f64();
        let start = t.duration_since(self.1).as_secs_f64();
        self.2.lock().unwrap().push((start, start + dt));
        if std::env::var_os("TRACE").is_some() {
            eprintln!(
                "trace {start:.4} {:.4} {job} it {}",
                start + dt,
                s.result.iterations
            );
        }
        self.0.lock().unwrap().push((
            *job,
            s.result.iterations,
            dt,
            s.objective,
            format!(
                "{:?} power {:.9e} violation {:.3e}",
                s.result.termination, s.power_w, s.violation
            ),
        ));
        Ok(s)
    }
}

fn main() {
    let threads: usize = std::env::args().nth(1).map_or(2, |a| a.parse().unwrap());
    let verbose = std::env::args().nth(2).is_some();
    let (p, ev, spec, hand) = common::lp_rotor_optimiser();
    let o = &p.optimizer;
    let bw = budgets(o.pareto_power_w.0, o.pareto_power_w.1, o.pareto_budgets);
    let seeds = seeds(&spec, std::slice::from_ref(&hand));
    let mut settings = FrontSettings::new(samd_opt::optimise::design::front_slp_settings(
        o.max_iterations,
    ));
    if let Ok(v) = std::env::var("SPREAD") {
        settings.spread_iterations = v.parse().unwrap();
    }
    let env = |k: &str| std::env::var(k).ok().map(|v| v.parse::<f64>().unwrap());
    if let Some(t) = env("ROUND_TOL") {
        settings.round_tolerance = Some(t);
    }
    if let Some(t) = env("POLISH_TOL") {
        settings.polish_tolerance = Some(t);
    }
    if let Some(t) = env("POLISH_LP_TOL") {
        settings.polish_step_tolerance = Some(t);
    }
    if std::env::var_os("NO_GIVE_UP").is_some() {
        settings.scout_give_up = None;
    }
    eprintln!(
        "spread {}, give up {:?}",
        settings.spread_iterations, settings.scout_give_up
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let t = Instant::now();
    let log = || Log(Mutex::new(vec![]), t, Mutex::new(vec![]));
    let (l1, l2) = (log(), log());
    let (rules, free, ()) = pool
        .install(|| both_fronts(&ev, &spec, &bw, &seeds, &l1, &l2, &settings, |_| Ok(())).unwrap());
    println!(
        "both fronts: {:.3} s wall, {threads} threads",
        t.elapsed().as_secs_f64()
    );
    if std::env::var_os("TIMELINE").is_some() {
        // the solves running at each moment: how busy the threads were
        let mut ev: Vec<(f64, i32)> = Vec::new();
        for l in [&l1, &l2] {
            for &(a, b) in l.2.lock().unwrap().iter() {
                ev.extend([(a, 1), (b, -1)]);
            }
        }
        ev.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut running, mut last) = (0i32, 0.0);
        let mut busy = [0.0; 8];
        for (t, d) in ev {
            busy[(running as usize).min(7)] += t - last;
            running += d;
            last = t;
        }
        println!("seconds with 0, 1, 2, 3+ solves running: {:?}", &busy[..4]);
        let ends = |l: &Log| l.2.lock().unwrap().iter().map(|x| x.1).fold(0.0, f64::max);
        println!(
            "last solve ends: rules {:.3} s, free {:.3} s",
            ends(&l1),
            ends(&l2)
        );
    }
    for (name, log) in [("rules", &l1), ("free", &l2)] {
        let v = log.0.lock().unwrap();
        let mut by: std::collections::BTreeMap<String, (usize, usize, f64, f64)> =
            Default::default();
        for (j, it, dt, _, _) in v.iter() {
            let e = by.entry(format!("{:?}", j.pass)).or_default();
            e.0 += 1;
            e.1 += it;
            e.2 += dt;
            e.3 = e.3.max(*dt);
        }
        for (k, (n, it, dt, mx)) in by {
            println!("{name} {k}: {n} solves, {it} iterations, {dt:.2} s, longest {mx:.2}");
        }
        if verbose {
            for (j, it, dt, obj, term) in v.iter() {
                println!("  {j} it {it} {dt:.3}s obj {obj:.6} {term}");
            }
        }
    }
    for (name, f, spec) in [
        ("rules", &rules, &spec),
        ("free", &free, &spec.without_rules()),
    ] {
        for pt in &f.points {
            // where no design is feasible, how far the reported one is:
            // its constraints' violations, the budget's among them
            let over = if pt.optimum.feasible {
                String::new()
            } else {
                let s = spec.with_budget(pt.power_budget_w);
                let problem = DesignProblem { ev: &ev, spec: &s };
                let (_, cons) = problem
                    .linearise(&variables_of(&pt.optimum.designs))
                    .unwrap();
                let v: f64 = cons.iter().map(|c| c.value.max(0.0)).sum();
                format!(" violation {v:.9e}")
            };
            // with SLOPE: the front's local slope d ln J / d ln P there,
            // from the point solved again at the budget times 1 -+ 1e-4
            // (the polish's settings): compares optima at equal power
            let slope = if pt.optimum.feasible && std::env::var_os("SLOPE").is_some() {
                let problem = DesignProblem { ev: &ev, spec };
                let x = variables_of(&pt.optimum.designs);
                let polish = samd_opt::optimise::slp::SlpSettings {
                    tolerance: settings.polish_tolerance.unwrap_or(settings.slp.tolerance),
                    step_tolerance: settings.polish_step_tolerance,
                    ..settings.slp
                };
                let at = |f: f64| {
                    let b = pt.optimum.power_w * f;
                    let s = samd_opt::optimise::front::solve_at_budget(&problem, b, &x, &polish)
                        .unwrap();
                    (s.objective, s.power_w)
                };
                let ((j0, p0), (j1, p1)) = (at(1.0 - 1e-4), at(1.0 + 1e-4));
                format!(" slope {:.6e}", (j1 / j0).ln() / (p1 / p0).ln())
            } else {
                String::new()
            };
            println!(
                "{name} {:.6e} {:.12e} {:.12e} {}{over}{slope}",
                pt.power_budget_w, pt.optimum.objective_m, pt.optimum.power_w, pt.optimum.feasible
            );
        }
        for fo in &f.folds {
            println!("{name} fold {:?}", fo.bracket_w);
        }
    }
}
