//! scratch: run-up optimisation on lp_rotor
use samd_opt::analysis::transient::{SpeedProfile, TransientSettings};
use samd_opt::optimise::run_up::{RunUpModel, RunUpProblem, RunUpSpec, Windowed};
use samd_opt::optimise::slp::{self, Minimax, SlpSettings};
use samd_opt::units::{rad_s_to_rpm, rpm_to_rad_s};
use samd_opt::Problem;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let budget: f64 = args.get(1).map_or(0.136, |s| s.parse().unwrap());
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::build(&p).unwrap();
    let base = samd_opt::study::base_system(&b).unwrap();
    let (ev, spec) = samd_opt::study::optimisation::optimiser_setup(&p, &b, &base)
        .unwrap()
        .unwrap();
    let spec = spec.with_budget(budget);
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    let steady = samd_opt::optimise::design::optimise(&ev, &spec, &[hand.clone()], 7, 200).unwrap();
    println!(
        "steady optimum {:.2} um at {:.3} W",
        steady.objective_m * 1e6,
        steady.power_w
    );
    let (from, to, rate) = (
        rpm_to_rad_s(2000.0),
        rpm_to_rad_s(4500.0),
        rpm_to_rad_s(500.0),
    );
    let dur = (to - from) / rate;
    let settings = TransientSettings {
        duration_s: dur,
        reduction_cutoff_hz: Some(1000.0),
        refactor_rad_s: Some(1.0),
        record: false,
        ..Default::default()
    };
    let model = RunUpModel {
        model: b.model.clone(),
        sites: p.dampers.iter().map(|d| d.site.clone()).collect(),
        cases: p.cases.clone(),
        profile: SpeedProfile::Ramp {
            from,
            to,
            duration: dur,
        },
        duration_s: dur,
        start_q: b.static_position(),
        settings,
    };
    let rspec = RunUpSpec {
        design: spec.clone(),
        window_range_rad_s: (from, to),
        window_min_rad_s: rpm_to_rad_s(100.0),
        energy_budget_j: None,
    };
    let prob = RunUpProblem {
        model: &model,
        spec: &rspec,
    };
    let band = p.band_rad_s;
    for (label, designs) in [("steady", steady.designs.clone()), ("hand", hand.clone())] {
        let w = Windowed {
            designs: designs.clone(),
            windows: vec![band; designs.len()],
        };
        let x0 = w.variables();
        let t0 = std::time::Instant::now();
        let (s, c) = prob.evaluate(&x0).unwrap();
        let j = s.iter().map(|s| s.value).fold(0.0, f64::max);
        let viol: Vec<_> = c
            .iter()
            .filter(|c| c.value > 1e-6)
            .map(|c| format!("{} {:.3}", c.name, c.value))
            .collect();
        println!(
            "{label} start: J {:.2} um, one evaluation {:.2} s, violated {:?}",
            j,
            t0.elapsed().as_secs_f64(),
            viol
        );
        let st = SlpSettings {
            max_iterations: 15,
            tolerance: 1e-2,
            ..Default::default()
        };
        let t0 = std::time::Instant::now();
        let r = slp::solve(&prob, &x0, &st).unwrap();
        let w = Windowed::of(&r.x);
        println!("{label}: {:?} J {:.2} um, viol {:.2e}, {} it, {} evals, {:.1} s; windows {:?} rpm; designs {:?}; active {:?}", r.termination, r.objective, r.violation, r.iterations, r.evaluations, t0.elapsed().as_secs_f64(),
          w.windows.iter().map(|w| (rad_s_to_rpm(w.0).round(), rad_s_to_rpm(w.1).round())).collect::<Vec<_>>(), w.designs, r.active);
    }
}
