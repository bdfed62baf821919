// scratch: not committed
use samd_opt::analysis::LinearSystem;
use samd_opt::damper::DamperDesign;
use samd_opt::input::Problem;
use samd_opt::optimise::design::*;
use samd_opt::study::optimisation::optimiser_setup;
use std::time::Instant;

fn scaled(w: &[DamperDesign], b: f64) -> Vec<DamperDesign> {
    let p: f64 = w.iter().map(|d| 2.0 * d.v_volt.powi(2) / d.r_ohm).sum();
    let f = if p > b { (b / p).sqrt() * 0.999 } else { 1.0 };
    w.iter().map(|d| DamperDesign { v_volt: d.v_volt * f, ..*d }).collect()
}

fn main() {
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let base = samd_opt::study::base_system(&b).unwrap();
    let (ev, spec) = optimiser_setup(&p, &b, &base).unwrap().unwrap();
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    let low = vec![
        DamperDesign { r_ohm: 20.0, n_turns: 1167.872, v_volt: 4.139560, gap_m: 0.3e-3, k_m_n_per_m: 5e4 },
        DamperDesign { r_ohm: 20.0, n_turns: 979.4632, v_volt: 4.139560, gap_m: 0.3e-3, k_m_n_per_m: 5e4 },
    ];
    let settings = slp_settings(200);
    let args: Vec<String> = std::env::args().collect();
    let budgets: Vec<f64> = args[1..].iter().map(|s| s.parse().unwrap()).collect();
    for &bud in &budgets {
        let s = spec.with_budget(bud);
        let prob = DesignProblem { ev: &ev, spec: &s };
        let mut list: Vec<(String, Vec<DamperDesign>)> = vec![("hand".into(), hand.clone()), ("low".into(), low.clone())];
        if std::env::var("CORNERS").is_ok() { list.extend(corners(bud, &spec)); }
        for (name, w) in list.iter() {
            let x0 = variables_of(&scaled(w, bud));
            let t = Instant::now();
            let r = solve_start(&prob, &x0, &settings).unwrap();
            let dt = t.elapsed().as_secs_f64();
            eprintln!("speed calls {}", samd_opt::optimise::evaluator::SPEED_CALLS.swap(0, std::sync::atomic::Ordering::Relaxed));
            let d = designs_of_x(&r.x);
            println!("b {bud:.4} from {name}: J {:.2} viol {:.1e} {:?} it {} ev {} {:.3}s P {:.4} G {:.3} {:.3} km {:.0} {:.0}",
              r.objective, r.violation, r.termination, r.iterations, r.evaluations, dt, total_power_w(&d),
              d[0].gap_m*1e3, d[1].gap_m*1e3, d[0].k_m_n_per_m, d[1].k_m_n_per_m);
        }
    }
}
fn designs_of_x(x: &[f64]) -> Vec<DamperDesign> { DesignVector(x.to_vec()).designs() }
#[allow(dead_code)]
pub fn corners(b: f64, spec: &samd_opt::optimise::DesignSpec) -> Vec<(String, Vec<DamperDesign>)> {
    let mut out = vec![];
    for mask in 0..16u32 {
        let ds: Vec<DamperDesign> = spec.dampers.iter().map(|d| {
            let pick = |i: u32, (lo, hi): (f64, f64)| if mask & (1 << i) != 0 { hi } else { lo };
            let bo = &d.bounds;
            let r = pick(0, bo[samd_opt::damper::Var::R]);
            DamperDesign { r_ohm: r, n_turns: pick(1, bo[samd_opt::damper::Var::N]), v_volt: 24.0,
                gap_m: pick(2, bo[samd_opt::damper::Var::G]), k_m_n_per_m: pick(3, bo[samd_opt::damper::Var::Km]) }
        }).collect();
        out.push((format!("R{}N{}G{}K{}", mask&1, (mask>>1)&1, (mask>>2)&1, (mask>>3)&1), scaled(&ds, b)));
    }
    out
}
