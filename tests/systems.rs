//! The linear system's constructors that skip or defer the modal bases
//! (issue 17, session 7): a harmonic-only system solves the same unbalance
//! responses, and fails a modal analysis instead of giving wrong modes; a
//! system given its bases afterwards is the one `with_cutoff` builds.

mod common;
use common::lp_rotor;
use faer::c64;
use faer::linalg::solvers::Solve;
use samd_opt::analysis::modal::modes_at;
use samd_opt::analysis::unbalance::{dynamic_stiffness, sweep, unbalance_forces};
use samd_opt::analysis::LinearSystem;
use samd_opt::error::AnalysisError;
use samd_opt::study::linear::response_points;
use samd_opt::units::rpm_to_rad_s;

// Truth: the unbalance response solves `H(w) x = F(w)`, with H and F
// assembled densely here and solved by faer's dense LU, an independent
// solve of the same equations: the harmonic-only system's sweep (hand
// dampers fitted) agrees with it to round-off at speeds across the band,
// and is the full system's sweep to the bit (the same matrices and solver).
#[test]
fn harmonic_only_sweep_solves_the_dense_system() {
    let p = lp_rotor();
    let built = samd_opt::study::build(&p).unwrap();
    let hand = p.hand_dampers().unwrap();
    let only = LinearSystem::harmonic_only(built.model.clone(), hand.clone());
    let full = LinearSystem::new(built.model.clone(), hand).unwrap();
    let (points, _) = response_points(&p, &built.input_nodes);
    let speeds: Vec<f64> = [800.0, 2817.0, 3600.0, 5450.0]
        .iter()
        .map(|&r| rpm_to_rad_s(r))
        .collect();
    let a = sweep(&only, &p.cases, &points, &speeds).unwrap();
    let b = sweep(&full, &p.cases, &points, &speeds).unwrap();
    assert_eq!(a.amplitudes, b.amplitudes, "not the full system's sweep");
    // without the sparse model (a tolerance scenario's system): the same
    let solves = LinearSystem::harmonic_solves_only(built.model.clone(), only.dampers.clone());
    let c = sweep(&solves, &p.cases, &points, &speeds).unwrap();
    assert_eq!(
        c.amplitudes, b.amplitudes,
        "solves-only: not the full system's sweep"
    );
    let (mut worst, mut checked) = (0.0f64, 0);
    for (s, &w) in speeds.iter().enumerate() {
        let x = dynamic_stiffness(&only, w)
            .partial_piv_lu()
            .solve(unbalance_forces(&only, &p.cases, w));
        // a worst-phase case is an envelope: no one solve gives it
        for c in (0..p.cases.len()).filter(|&c| p.cases[c].is_concrete()) {
            for (k, pt) in points.iter().enumerate() {
                let dof = only.model.x_dof(pt.point);
                let (ex, ey) = (x[(dof, c)], x[(dof + 1, c)]);
                let (gx, gy) = a.amplitudes[c][s][k];
                let scale = ex.norm().max(ey.norm()).max(1e-30);
                worst = worst.max(((gx - ex).norm() + (gy - ey).norm()) / scale);
                checked += 1;
            }
        }
    }
    assert!(checked > 0);
    assert!(worst < 1e-8, "relative difference {worst:.2e}");
}

// Truth: a system without a modal basis cannot know its modes; asked for
// them it must say so (no basis), not return an empty or wrong spectrum.
#[test]
fn harmonic_only_refuses_a_modal_analysis() {
    let p = lp_rotor();
    let built = samd_opt::study::build(&p).unwrap();
    // with and without the sparse model
    for only in [
        LinearSystem::harmonic_only(built.model.clone(), vec![]),
        LinearSystem::harmonic_solves_only(built.model, vec![]),
    ] {
        match modes_at(&only, 0.0) {
            Err(AnalysisError::EigenNotConverged { detail, .. }) => {
                assert!(detail.contains("no basis"), "{detail}")
            }
            other => panic!("expected a refusal, got {other:?}"),
        }
    }
}

// Truth: the modes at rest of lp_rotor's hollow shaft on its supports are
// those of `with_cutoff` (built in one go) when the bases are added to a
// harmonic-only system afterwards: the same eigenvalues to the bit, and
// each a root of det T(lambda) checked by the dense residual
// `|T(lambda) x| / |x|` small against `|lambda|^2 |M|`.
#[test]
fn bases_added_later_give_the_same_modes() {
    let p = lp_rotor().with_refine(4);
    let built = samd_opt::study::build(&p).unwrap();
    let cutoff = Some(2.0 * std::f64::consts::PI * 3000.0);
    let at_once = LinearSystem::with_cutoff(built.model.clone(), vec![], cutoff).unwrap();
    let later = LinearSystem::harmonic_only(built.model.clone(), vec![])
        .with_modal_bases(cutoff)
        .unwrap();
    // made without the sparse model, its bases make it first
    let later_solves = LinearSystem::harmonic_solves_only(built.model.clone(), vec![])
        .with_modal_bases(cutoff)
        .unwrap();
    let (a, b) = (
        modes_at(&at_once, 0.0).unwrap(),
        modes_at(&later, 0.0).unwrap(),
    );
    let values = |r: &samd_opt::analysis::modal::ModalResult| -> Vec<c64> {
        r.modes.iter().map(|m| m.eigenvalue).collect()
    };
    assert_eq!(values(&a), values(&b));
    assert_eq!(values(&a), values(&modes_at(&later_solves, 0.0).unwrap()));
    assert!(!a.modes.is_empty());
    let m = &later.matrices;
    let n = later.dofs();
    let mnorm = (0..n).map(|i| m.M[(i, i)].abs()).fold(0.0, f64::max);
    for mode in &b.modes {
        let l = mode.eigenvalue;
        let x = &mode.shape;
        let mut r2 = 0.0;
        for i in 0..n {
            let mut r = c64::new(0.0, 0.0);
            for (j, xj) in x.iter().enumerate() {
                r += (l * l * m.M[(i, j)] + l * m.C[(i, j)] + m.K[(i, j)]) * xj;
            }
            r2 += r.norm_sqr();
        }
        let rel = r2.sqrt() / (l.norm_sqr() * mnorm);
        assert!(rel < 1e-6, "residual {rel:.2e} at {l}");
    }
}
