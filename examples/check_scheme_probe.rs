//! `run`'s constant-speed transient checks against the scheme and the
//! step: the error study of issue 17's checks (benches/README.md, session
//! 17). For the baseline and the hand design at each of lp_rotor's check
//! speeds, the check's own job (its case, speed and duration, from
//! [`CheckPlan::jobs_of`]) with the scheme and step given, from `CAGES`
//! cage start angles over one ball pitch (a run through the clearance is
//! chaotic: one run's settled orbit scatters by several %), and the two
//! regular bearing-model runs of the check's mechanisms (the linear-bearing
//! one has the harmonic solution for its truth).
//!
//! `cargo run --release --example check_scheme_probe -- SCHEME DT_S CAGES`
//! SCHEME: wilson (theta 1.4) or alpha:RHO (generalised-alpha).

use rayon::prelude::*;
use samd_opt::analysis::transient::{Scheme, SpeedProfile, TransientSettings};
use samd_opt::input::Problem;
use samd_opt::study::mechanisms::{
    mechanism_duration_s, mechanism_run, BearingModel, MECHANISM_CUTOFF_HZ,
};
use samd_opt::study::transient_run::{judge_steady, run, CheckPlan, TransientJob, STEADY_CHANGE};
use samd_opt::study::work::{TransientKey, Work};
use samd_opt::study::{linear, DesignKind, Silent};
use samd_opt::units::rad_s_to_rpm;
use samd_opt::{Cancel, Store};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let scheme = match a[0].as_str() {
        "wilson" => Scheme::WilsonTheta(1.4),
        x => Scheme::GeneralisedAlpha(x.trim_start_matches("alpha:").parse().unwrap()),
    };
    let dt_s: f64 = a[1].parse().unwrap();
    let cages: usize = a[2].parse().unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
    let p = Problem::from_toml(&std::fs::read_to_string(path).unwrap(), "lp_rotor.toml").unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let base = samd_opt::study::base_system(&b).unwrap();
    let (points, disks) = linear::response_points(&p, &b.input_nodes);
    let design = |kind, dampers| {
        linear::analyse_design(&p, &base, kind, dampers, &points, &disks, true).unwrap()
    };
    let designs = [
        design(DesignKind::Baseline, vec![]),
        design(DesignKind::Hand, p.hand_dampers().unwrap()),
    ];
    let plan = CheckPlan::new(&p, &designs[0]);
    let checks: Vec<TransientJob> = designs
        .iter()
        .flat_map(|d| plan.jobs_of(d))
        .filter(|(_, tau)| tau.is_some())
        .map(|(mut job, _)| {
            job.settings.scheme = scheme;
            job.settings.dt_s = dt_s;
            job.key = TransientKey::Command;
            job
        })
        .collect();
    let (store, cancel) = (Store::none(), Cancel::never());
    let work = Work {
        store: &store,
        cancel: &cancel,
        observer: &Silent,
    };
    let pitch = 2.0 * std::f64::consts::PI / 8.0;
    let runs: Vec<(usize, usize)> = (0..checks.len())
        .flat_map(|j| (0..cages).map(move |k| (j, k)))
        .collect();
    let t0 = std::time::Instant::now();
    // (largest 1x orbit (um), largest excursion (um), envelope change) per run
    let figures: Vec<(f64, f64, f64)> = runs
        .par_iter()
        .map(|&(j, k)| {
            let mut job = checks[j].clone();
            job.settings.cage_start_rad = pitch * k as f64 / cages as f64;
            let r = run(&p, &b, &job, &work).unwrap();
            assert!(r.completed());
            let SpeedProfile::Constant(w) = job.profile else {
                unreachable!()
            };
            let ndisks = b.model.disks.len();
            let steady = judge_steady(&r, w, 1.0, 0.0, ndisks, job.settings.dt_s);
            let largest = |f: &dyn Fn(&samd_opt::study::transient_run::DiskFigures) -> f64| {
                r.disks.values().map(f).fold(0.0, f64::max)
            };
            (
                largest(&|d| d.one_x_major_um.unwrap()),
                largest(&|d| d.max_amplitude_um),
                steady.envelope_change,
            )
        })
        .collect();
    let seconds = t0.elapsed().as_secs_f64();
    let regular: Vec<(f64, f64)> = checks
        .par_iter()
        .map(|job| {
            let SpeedProfile::Constant(w) = job.profile else {
                unreachable!()
            };
            let go = |model| {
                let settings = TransientSettings {
                    reduction_cutoff_hz: Some(MECHANISM_CUTOFF_HZ),
                    ..job.settings
                };
                let d = mechanism_duration_s(job.settings.duration_s);
                let m = mechanism_run(&p, &b, &job.dampers, job.case, w, d, model, settings);
                m.unwrap().amplitude_m * 1e6
            };
            (
                go(BearingModel::LinearBearings),
                go(BearingModel::HertzNoClearance),
            )
        })
        .collect();
    println!(
        "{scheme:?} dt {dt_s:e}, {cages} cage angles, {seconds:.1} s wall for the checks' runs"
    );
    println!("design rpm duration_s | 1x mean min max (um) | excursion mean | linear-bearing | no-clearance | envelope change mean max, runs above STEADY_CHANGE");
    for (j, job) in checks.iter().enumerate() {
        let f = &figures[j * cages..(j + 1) * cages];
        let mean =
            |g: &dyn Fn(&(f64, f64, f64)) -> f64| f.iter().map(g).sum::<f64>() / cages as f64;
        let unsteady = f.iter().filter(|x| x.2 >= STEADY_CHANGE).count();
        let most = f.iter().map(|x| x.2).fold(0.0, f64::max);
        let (lo, hi) = f.iter().fold((f64::INFINITY, 0.0f64), |(l, h), x| {
            (l.min(x.0), h.max(x.0))
        });
        let SpeedProfile::Constant(w) = job.profile else {
            unreachable!()
        };
        println!(
            "{:?} {:.1} {:.3} | {:.3} {:.3} {:.3} | {:.3} | {:.4} | {:.4} | {:.4} {:.4} {unsteady}",
            job.design,
            rad_s_to_rpm(w),
            job.settings.duration_s,
            mean(&|x| x.0),
            lo,
            hi,
            mean(&|x| x.1),
            regular[j].0,
            regular[j].1,
            mean(&|x| x.2),
            most
        );
    }
}
