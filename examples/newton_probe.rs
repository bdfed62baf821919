//! The Newton iteration's stop against a converged reference (issue 17,
//! benches/README.md session 19): one run of lp_rotor (hand dampers) with
//! each variant of the stop and the tolerance, in lockstep with the same run
//! at the tolerance 100 times tighter (the correction stop), and how far each
//! variant's state is from the reference's after 10, 100, 1 000, 10 000 steps
//! and at the end, relative to the largest displacement.
//!
//! `cargo run --release --example newton_probe -- MODE [STEPS]`
//! MODE: `full` (the run-up study's full model, case 0, cage 0), `reduced`
//! (its reduced model), `check` (the baseline's constant-speed check at
//! lp_rotor's first check speed, couple case, the checks' scheme and step),
//! `check2` (the same at its second check speed).

use samd_opt::analysis::transient::{InitialState, Integrator, NewtonStop, Status};
use samd_opt::input::Problem;
use samd_opt::study::run_up::Setup;
use samd_opt::study::transient_run::CheckPlan;
use samd_opt::study::{linear, DesignKind};
use samd_opt::TransientSettings;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    if a.is_empty() {
        eprintln!("usage: newton_probe full|reduced|check|check2 [STEPS]");
        std::process::exit(2);
    }
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
    let p = Problem::from_file(&path).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let hand = p.hand_dampers().unwrap();
    let (model, case, profile, settings, dampers) = match a[0].as_str() {
        "check" | "check2" => {
            let base = samd_opt::study::base_system(&b).unwrap();
            let (points, disks) = linear::response_points(&p, &b.input_nodes);
            let d = linear::analyse_design(
                &p,
                &base,
                DesignKind::Baseline,
                vec![],
                &points,
                &disks,
                true,
            )
            .unwrap();
            let plan = CheckPlan::new(&p, &d);
            let jobs: Vec<_> = plan
                .jobs_of(&d)
                .into_iter()
                .filter(|(_, t)| t.is_some())
                .collect();
            let job = jobs[if a[0] == "check" { 0 } else { 1 }].0.clone();
            (
                b.model.clone(),
                p.cases[job.case].clone(),
                job.profile.clone(),
                job.settings,
                job.dampers,
            )
        }
        m => {
            let input = p.run_up.clone().unwrap();
            let setup = Setup::new(&p, &b, &input);
            let rm = if m == "full" {
                &setup.full
            } else {
                &setup.reduced
            };
            (
                rm.model.clone(),
                rm.cases[0].clone(),
                rm.profile.clone(),
                rm.settings,
                hand.clone(),
            )
        }
    };
    let limit: usize = a.get(1).map_or(usize::MAX, |x| x.parse().unwrap());
    // a fourth argument: the run-up's refactorisation step (rad/s), `every` for each step
    let settings = match a.get(3).map(String::as_str) {
        None => settings,
        Some("every") => TransientSettings {
            refactor_rad_s: None,
            ..settings
        },
        Some(x) => TransientSettings {
            refactor_rad_s: Some(x.parse().unwrap()),
            ..settings
        },
    };
    let n = b.model.dofs();
    let start = InitialState {
        q: b.static_position(),
        v: vec![0.0; n],
        f: vec![0.0; 2 * dampers.len()],
    };
    let make = |stop: NewtonStop, tol: f64| {
        let s = TransientSettings {
            newton_stop: stop,
            tolerance: tol,
            record: false,
            ..settings
        };
        Integrator::new(&model, &dampers, &case, &profile, &start, &s).unwrap()
    };
    if a.get(2).map(String::as_str) == Some("count") {
        let mut it = make(NewtonStop::Correction, settings.tolerance);
        while it.step().unwrap() == Status::Running {}
        let r = it.finish();
        println!(
            "refactor {:?}: steps {}, Newton {} ({:.3} a step), factorisations {}, peak {:.6} um",
            settings.refactor_rad_s,
            r.steps_taken,
            r.newton_iterations,
            r.newton_iterations as f64 / r.steps_taken as f64,
            r.factorisations,
            r.peaks.disk_max_m() * 1e6
        );
        return;
    }
    if a.get(2).map(String::as_str) == Some("predict") {
        return predict(
            &b.model,
            make(NewtonStop::Correction, settings.tolerance),
            &settings,
            limit,
        );
    }
    let tol = settings.tolerance;
    let reference = make(NewtonStop::Correction, tol * 1e-2);
    // `grid G1 G2 ...` as the third argument on: the refactorisation steps
    // (rad/s) against main's, the stop the run's own
    let grids: Vec<f64> = match a.get(2).map(String::as_str) {
        Some("grid") => a[3..].iter().map(|x| x.parse().unwrap()).collect(),
        _ => Vec::new(),
    };
    let mut reference = match grids.is_empty() {
        true => reference,
        false => make(settings.newton_stop, tol * 1e-2),
    };
    let mut variants: Vec<(String, Integrator)> = if grids.is_empty() {
        vec![
            (
                "correction 1e-6 (main)".into(),
                make(NewtonStop::Correction, tol),
            ),
            (
                "contraction 1e-6".into(),
                make(NewtonStop::Contraction, tol),
            ),
            (
                "contraction 1e-7".into(),
                make(NewtonStop::Contraction, tol * 0.1),
            ),
        ]
    } else {
        std::iter::once(settings.refactor_rad_s)
            .chain(grids.iter().map(|&g| Some(g)))
            .map(|g| {
                let s = TransientSettings {
                    refactor_rad_s: g,
                    record: false,
                    ..settings
                };
                let it = Integrator::new(&model, &dampers, &case, &profile, &start, &s).unwrap();
                (
                    format!("refactor {g:?} rad/s, {:?}", settings.newton_stop),
                    it,
                )
            })
            .collect()
    };
    let horizons = [10usize, 100, 1000, 10_000, usize::MAX];
    let mut worst = vec![[0.0f64; 5]; variants.len()];
    let mut steps = 0;
    loop {
        let r = reference.step().unwrap();
        steps += 1;
        let qr = &reference.state().q;
        let scale = qr.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        for (k, (_, it)) in variants.iter_mut().enumerate() {
            if it.step().unwrap() != Status::Running && r == Status::Running {
                println!("variant {k} ended at {steps}");
            }
            let d = it
                .state()
                .q
                .iter()
                .zip(qr)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
                / scale;
            for (h, &at) in horizons.iter().enumerate() {
                if steps <= at {
                    worst[k][h] = worst[k][h].max(d);
                }
            }
        }
        if r != Status::Running || steps >= limit {
            break;
        }
    }
    let show = |name: &str, it: Integrator| {
        let r = it.finish();
        println!(
            "{name}: steps {}, Newton {} ({:.3} a step), factorisations {}, peak {:.6} um",
            r.steps_taken,
            r.newton_iterations,
            r.newton_iterations as f64 / r.steps_taken as f64,
            r.factorisations,
            r.peaks.disk_max_m() * 1e6
        );
    };
    show("reference (correction 1e-8)", reference);
    for (k, (name, it)) in variants.into_iter().enumerate() {
        show(&name, it);
        println!(
            "  largest |q - q_ref| / |q_ref|max within 10, 100, 1e3, 1e4 steps, all: {:.2e} {:.2e} {:.2e} {:.2e} {:.2e}",
            worst[k][0], worst[k][1], worst[k][2], worst[k][3], worst[k][4]
        );
    }
}

/// The predictors' errors against the converged stage displacement
/// `u = af q + (1 - af) q1` of generalised-alpha, over every coordinate and over the ball
/// bearings' contact displacements (shaft less support), in units of the step's
/// tolerance: the constant-acceleration predictor (the scheme's), the same
/// with the jerk from the last two accelerations, the quadratic extrapolation
/// of the last three stage displacements.
fn predict(
    model: &samd_opt::model::Model,
    mut it: Integrator,
    s: &TransientSettings,
    limit: usize,
) {
    use samd_opt::analysis::transient::Scheme;
    use samd_opt::model::{dof, Axis, Dof};
    let Scheme::GeneralisedAlpha(rho) = s.scheme else {
        panic!("generalised-alpha only")
    };
    let af = rho / (rho + 1.0);
    let (dt, tau) = (s.dt_s, (1.0 - af) * s.dt_s);
    let map = model.dof_map();
    let pairs: Vec<(usize, Option<usize>)> = model
        .bearings
        .iter()
        .filter(|b| b.ball.is_some())
        .flat_map(|b| {
            let (sx, ox) = (
                dof::rotor(b.node, Dof::X),
                b.support.map(|j| map.support(j, Axis::X)),
            );
            [(sx, ox), (sx + 1, ox.map(|x| x + 1))]
        })
        .collect();
    let contact = |x: &[f64]| -> Vec<f64> {
        pairs
            .iter()
            .map(|&(a, b)| x[a] - b.map_or(0.0, |b| x[b]))
            .collect()
    };
    let mut us: Vec<Vec<f64>> = Vec::new();
    let mut a_prev: Option<Vec<f64>> = None;
    // per predictor: sums of log10(error / tolerance) (all, contact), count
    let mut sums = [[0.0f64; 2]; 3];
    let mut within = [[0usize; 2]; 3];
    let mut count = 0usize;
    for step in 0..limit {
        let st = it.state().clone();
        let n = st.q.len();
        let p0: Vec<f64> = (0..n)
            .map(|i| st.q[i] + tau * st.v[i] + 0.5 * tau * tau * st.a[i])
            .collect();
        let scale = p0.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-9);
        let tol = s.tolerance * scale;
        if it.step().unwrap() != Status::Running {
            break;
        }
        let q1 = &it.state().q;
        let u: Vec<f64> = (0..n).map(|i| af * st.q[i] + (1.0 - af) * q1[i]).collect();
        let p1 = a_prev.as_ref().map(|ap| {
            (0..n)
                .map(|i| p0[i] + tau * tau * tau / 6.0 * (st.a[i] - ap[i]) / dt)
                .collect::<Vec<f64>>()
        });
        let p2 = (us.len() >= 3).then(|| {
            let k = us.len();
            (0..n)
                .map(|i| 3.0 * us[k - 1][i] - 3.0 * us[k - 2][i] + us[k - 3][i])
                .collect::<Vec<f64>>()
        });
        if step > 10 {
            if let (Some(p1), Some(p2)) = (&p1, &p2) {
                count += 1;
                let uc = contact(&u);
                for (k, p) in [&p0, p1, p2].into_iter().enumerate() {
                    let all = p
                        .iter()
                        .zip(&u)
                        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                    let pc = contact(p);
                    let con = pc
                        .iter()
                        .zip(&uc)
                        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                    for (j, e) in [all, con].into_iter().enumerate() {
                        sums[k][j] += (e / tol).max(1e-30).log10();
                        within[k][j] += (e <= 10.0 * tol) as usize;
                    }
                }
            }
        }
        a_prev = Some(st.a.clone());
        us.push(u);
        if us.len() > 3 {
            us.remove(0);
        }
    }
    let r = it.finish();
    println!(
        "{} steps, {} Newton iterations ({:.3} a step)",
        r.steps_taken,
        r.newton_iterations,
        r.newton_iterations as f64 / r.steps_taken as f64
    );
    for (k, name) in [
        "constant acceleration",
        "with the jerk",
        "quadratic extrapolation",
    ]
    .iter()
    .enumerate()
    {
        println!(
            "{name}: geometric mean error / tolerance, all {:.3e}, contact {:.3e}; steps within 10 tolerances: all {}, contact {} of {count}",
            10f64.powf(sums[k][0] / count as f64),
            10f64.powf(sums[k][1] / count as f64),
            within[k][0],
            within[k][1]
        );
    }
}
