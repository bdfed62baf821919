//! Runs that share their factorisations ([`SharedFactors`]) against the
//! same runs made alone: the truth is the run alone, to the bit, since a
//! shared factorisation must be the one the run would have made itself.

use samd_opt::analysis::transient::{
    InitialState, Integrator, SharedFactors, Status, TransientResult,
};
use samd_opt::damper::FittedDamper;
use samd_opt::input::Problem;
use samd_opt::optimise::run_up::RunUpModel;
use samd_opt::study::run_up::Setup;

fn lp_rotor() -> (Problem, Setup) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
    let p = Problem::from_file(&path).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let input = p.run_up.clone().unwrap();
    let s = Setup::new(&p, &b, &input);
    (p, s)
}

/// One run-up of `m` with `dampers` in `case` from `cage_start_rad`, its
/// factorisations shared through `factors` if given.
fn run(
    m: &RunUpModel,
    dampers: &[FittedDamper],
    case: usize,
    cage_start_rad: f64,
    factors: Option<&SharedFactors>,
) -> TransientResult {
    let n = m.start_q.len();
    let start = InitialState {
        q: m.start_q.clone(),
        v: vec![0.0; n],
        f: vec![0.0; 2 * dampers.len()],
    };
    let settings = samd_opt::TransientSettings {
        cage_start_rad,
        ..m.settings
    };
    let it = Integrator::new(
        &m.model,
        dampers,
        &m.cases[case],
        &m.profile,
        &start,
        &settings,
    )
    .unwrap();
    let mut it = match factors {
        Some(f) => it.sharing(f),
        None => it,
    };
    while it.step().unwrap() == Status::Running {}
    it.finish()
}

/// Every number of a result, as bits (the history is not recorded).
fn bits(r: &TransientResult) -> Vec<u64> {
    let p = &r.peaks;
    let mut v: Vec<u64> = p
        .disks
        .iter()
        .chain(&p.supports)
        .flat_map(|e| [e.distance_m, e.time_s, e.speed_rad_s].map(f64::to_bits))
        .collect();
    v.extend(
        r.last
            .q
            .iter()
            .chain(&r.last.v)
            .chain(&r.last.f)
            .map(|x| x.to_bits()),
    );
    v.extend([
        r.newton_iterations as u64,
        r.factorisations as u64,
        r.steps_taken as u64,
        p.stopped as u64,
    ]);
    v
}

// Truth: each run alone. The hand dampers switch on and off inside the
// profile (their windows), so the damper stiffnesses of the Jacobian
// change as well as the speed. Several cage angles and both cases share
// one store per model; each must give its lone run's bits, and the store
// must hold no more factorisations than one run makes (every other run
// found all of its own there).
#[test]
fn shared_runs_give_the_bits_of_runs_alone_and_make_each_factorisation_once() {
    let (p, s) = lp_rotor();
    let hand = p.hand_dampers().unwrap();
    assert!(
        hand.iter().all(|d| d.site.window_rad_s.0 > 0.0),
        "windowed dampers: kd changes within the run"
    );
    let pitch = s.cage_starts_rad[1];
    for m in [&s.reduced, &s.full] {
        let factors = SharedFactors::new();
        let mut made = None;
        for (case, angle) in [(0, 0.0), (1, 0.0), (0, 3.0 * pitch), (1, 5.0 * pitch)] {
            let shared = run(m, &hand, case, angle, Some(&factors));
            let alone = run(m, &hand, case, angle, None);
            assert_eq!(bits(&shared), bits(&alone), "case {case}, cage {angle}");
            assert!(alone.factorisations > 10, "a run-up refactorises");
            let kept = *made.get_or_insert(factors.len());
            assert!(kept > 10 && kept <= alone.factorisations);
            assert_eq!(factors.len(), kept, "the runs after the first make none");
        }
    }
}

// Truth: each run alone. A store filled by one design serves a run of
// another (other windows: another sequence of damper stiffnesses; other
// k_m: another stiffness matrix) and a run at another time step (another
// scheme constant): each must still make its own factorisations where it
// differs, and give its lone run's bits.
#[test]
fn a_run_whose_factorisations_differ_from_the_store_s_makes_its_own() {
    let (p, s) = lp_rotor();
    let hand = p.hand_dampers().unwrap();
    let m = &s.reduced;
    let factors = SharedFactors::new();
    run(m, &hand, 0, 0.0, Some(&factors));
    let first = factors.len();
    let mut windows = hand.clone();
    for d in &mut windows {
        d.site.window_rad_s.0 *= 1.1;
    }
    let mut stiffer = hand.clone();
    for d in &mut stiffer {
        d.design.k_m_n_per_m *= 1.2;
    }
    let half_step = m.at_step(0.5 * m.settings.dt_s);
    for (what, model, dampers) in [
        ("windows", m, &windows),
        ("k_m", m, &stiffer),
        ("time step", &half_step, &hand),
    ] {
        let before = factors.len();
        let shared = run(model, dampers, 1, 0.0, Some(&factors));
        let alone = run(model, dampers, 1, 0.0, None);
        assert_eq!(bits(&shared), bits(&alone), "{what}");
        assert!(factors.len() > before, "{what}: some of its own");
    }
    assert!(factors.len() > first);
}

// Truth: each run alone. A store with a cap on its bytes keeps no more
// than the cap: with none it keeps nothing, with a third of what one run
// makes it keeps some, fewer than uncapped, and the runs past the cap make
// their own. Either way every run gives its lone run's bits.
#[test]
fn a_capped_store_keeps_no_more_than_its_cap_and_gives_the_same_bits() {
    let (p, s) = lp_rotor();
    let hand = p.hand_dampers().unwrap();
    let m = &s.reduced;
    let uncapped = SharedFactors::new();
    let alone = run(m, &hand, 0, 0.0, None);
    assert_eq!(bits(&run(m, &hand, 0, 0.0, Some(&uncapped))), bits(&alone));
    let (all, all_bytes) = (uncapped.len(), uncapped.bytes());
    assert!(all > 10 && all_bytes > 0);
    for cap in [0, all_bytes / 3] {
        let factors = SharedFactors::with_cap_bytes(cap);
        for (case, angle) in [(0, 0.0), (1, 0.0), (0, s.cage_starts_rad[1])] {
            let shared = run(m, &hand, case, angle, Some(&factors));
            let alone = run(m, &hand, case, angle, None);
            assert_eq!(bits(&shared), bits(&alone), "cap {cap}, case {case}");
            assert!(factors.bytes() <= cap, "cap {cap}");
        }
        assert!(factors.len() < all, "cap {cap}");
        assert_eq!(factors.is_empty(), cap == 0, "cap {cap}");
    }
}
