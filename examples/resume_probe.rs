//! Trajectories of the resumed scouts of lp_rotor's fronts: for each
//! (front, budget, seed) given, the spread solve, then its resume, with
//! every evaluation's objective and violation logged.
//! `cargo run --release --example resume_probe -- free:9:2 rules:12:0`.

mod common;

use samd_opt::optimise::design::DesignProblem;
use samd_opt::optimise::front::{AtBudget, Budgeted, FrontSettings};
use samd_opt::optimise::pareto::{budgets, seeds};
use samd_opt::optimise::slp::{self, Linearised, Minimax, SlpSettings};
use std::cell::RefCell;

struct Logged<'a, P> {
    p: &'a P,
    log: RefCell<Vec<(f64, f64)>>,
}

impl<P: Minimax> Minimax for Logged<'_, P> {
    type Error = P::Error;
    fn dim(&self) -> usize {
        self.p.dim()
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.p.bounds()
    }
    fn evaluate(&self, x: &[f64]) -> Result<(Vec<Linearised>, Vec<Linearised>), P::Error> {
        let r = self.p.evaluate(x)?;
        self.log
            .borrow_mut()
            .push((slp::objective(&r.0), slp::violation(&r.1)));
        Ok(r)
    }
}

fn main() {
    let (p, ev, spec, hand) = common::lp_rotor_optimiser();
    let o = &p.optimizer;
    let bw = budgets(o.pareto_power_w.0, o.pareto_power_w.1, o.pareto_budgets);
    let seeds = seeds(&spec, std::slice::from_ref(&hand));
    let fs = FrontSettings::new(samd_opt::optimise::design::front_slp_settings(
        o.max_iterations,
    ));
    let free = spec.without_rules();
    for arg in std::env::args().skip(1) {
        let v: Vec<&str> = arg.split(':').collect();
        let sp = if v[0] == "free" { &free } else { &spec };
        let (k, i): (usize, usize) = (v[1].parse().unwrap(), v[2].parse().unwrap());
        let problem = DesignProblem { ev: &ev, spec: sp };
        let at = AtBudget {
            problem: &problem,
            budget_w: bw[k],
        };
        let spread = SlpSettings {
            restoration_iterations: 0,
            max_iterations: fs.spread_iterations,
            ..fs.slp
        };
        let x0 = problem.within_budget(&seeds[i], bw[k]);
        let r0 = slp::solve(&at, &x0, &spread).unwrap();
        let resume = SlpSettings {
            max_iterations: fs.slp.max_iterations - fs.spread_iterations,
            ..fs.slp
        };
        let lg = Logged {
            p: &at,
            log: RefCell::new(vec![]),
        };
        let r = slp::solve(&lg, &r0.x, &resume).unwrap();
        println!(
            "{arg}: scout {:.6} it {} -> resume {:.6} it {} {:?}",
            r0.objective, r0.iterations, r.objective, r.iterations, r.termination
        );
        let scale = r0.objective.abs();
        let mu = 100.0 * scale;
        let mut best = f64::INFINITY;
        for (e, (obj, viol)) in lg.log.borrow().iter().enumerate() {
            let phi = obj + mu * viol;
            let acc = phi < best;
            if acc {
                best = phi;
            }
            println!("  {e} {obj:.6} {viol:.2e} {}", if acc { "*" } else { "" });
        }
    }
}
