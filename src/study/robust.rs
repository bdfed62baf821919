//! The robust design's executor: the robust optimum (when the problem
//! asks for it), each design's worst case over the scenario set and the
//! worst-case search's scenarios, and the Monte Carlo of every design's
//! band peak under the tolerance distributions.

use super::observe::Stage;
use super::work::Work;
use super::{DesignKind, DesignResult};
use crate::damper::DamperDesign;
use crate::error::StudyError;
use crate::input::Problem;
use crate::model::tolerance::Tolerances;
use crate::optimise::evaluator::Evaluator;
use crate::optimise::robust::{
    self, Distribution, Member, RobustOptimum, RobustSettings, Round, Sample,
};
use crate::optimise::DesignSpec;
use serde::Serialize;
use std::sync::Arc;

/// A scenario of the set that decides the robust optimum.
#[derive(Debug, Clone, Serialize)]
pub struct BindingScenario {
    /// Its index in the set (0 is the nominal rotor).
    pub index: usize,
    /// Each coordinate's factor, `parameter:item` -> factor.
    pub factors: Vec<(String, f64)>,
}

/// The Monte Carlo of every design.
#[derive(Debug, Clone, Serialize)]
pub struct MonteCarlo {
    /// Samples drawn.
    pub samples: usize,
    /// Their seed.
    pub seed: u64,
    /// The yield's limit on the band peak (m), if the problem gives one.
    pub limit_m: Option<f64>,
    /// Whether the rotor but its dampers is passive (every scenario is:
    /// the tolerances scale springs, masses and dampers), so that the
    /// samples' `k_m + k_EM > 0` proves their stability.
    pub passive_rotor: bool,
    /// Each design's distribution, in study order.
    pub designs: Vec<(DesignKind, Distribution)>,
    /// The samples, for the CSV and the chart; not in summary.json.
    #[serde(skip)]
    pub draws: Vec<Sample>,
}

/// The robust study.
#[derive(Debug, Clone, Serialize)]
pub struct RobustStudy {
    /// The tolerances.
    pub tolerances: Tolerances,
    /// `parameter:item` of each coordinate.
    pub coordinates: Vec<String>,
    /// The robust optimum, if the problem asked for it.
    pub optimum: Option<RobustOptimum>,
    /// Scenarios in the final set (1 without a robust optimisation).
    pub scenario_count: usize,
    /// The set's scenarios that decide the robust optimum.
    pub binding: Vec<BindingScenario>,
    /// The rounds of the set's growth.
    pub rounds: Vec<Round>,
    /// Scenarios of the worst-case search's check.
    pub check_scenarios: usize,
    /// Each design's worst band peak over the set and the check (m).
    pub worst_case_m: Vec<(DesignKind, f64)>,
    /// The Monte Carlo.
    pub monte_carlo: MonteCarlo,
    /// Wall time of the robust optimisation (s); not in summary.json.
    #[serde(skip)]
    pub seconds: f64,
    /// Wall time of the Monte Carlo (s); not in summary.json.
    #[serde(skip)]
    pub monte_carlo_seconds: f64,
}

fn settings(problem: &Problem) -> RobustSettings {
    let r = &problem.robust;
    RobustSettings {
        check_samples: r.check_samples,
        seed: r.seed,
        tolerance: r.tolerance,
        max_rounds: r.max_rounds,
        max_iterations: problem.optimizer.max_iterations,
    }
}

/// The robust optimum from the nominal optimum and the hand design, if the
/// problem asks for one.
pub fn optimise(
    problem: &Problem,
    ev: &Arc<Evaluator>,
    spec: &DesignSpec,
    nominal: &[DamperDesign],
    work: &Work,
) -> Result<Option<RobustOptimum>, StudyError> {
    if !problem.robust.robust || problem.tolerances.is_empty() {
        return Ok(None);
    }
    let _stage = Stage::begin(
        work.observer,
        format!(
            "robust optimiser: worst case over {} tolerances, check of {} scenarios",
            problem.tolerances.dim(),
            problem.robust.check_samples
        ),
    );
    let mut warm = vec![nominal.to_vec()];
    warm.extend(
        problem
            .dampers
            .iter()
            .map(|d| d.hand)
            .collect::<Option<Vec<_>>>(),
    );
    Ok(Some(robust::robust_optimise(
        ev,
        &problem.tolerances,
        spec,
        &warm,
        &settings(problem),
    )?))
}

/// The designs as the Monte Carlo takes them: `None` for the baseline.
fn design_list(designs: &[DesignResult]) -> Vec<(DesignKind, Option<Vec<DamperDesign>>)> {
    designs
        .iter()
        .filter(|d| d.kind != DesignKind::OptimisedRunUp)
        .map(|d| {
            (
                d.kind,
                (d.kind != DesignKind::Baseline)
                    .then(|| d.dampers.iter().map(|f| f.design).collect()),
            )
        })
        .collect()
}

/// Every design's worst case and Monte Carlo; `optimum` the robust one.
pub fn verify(
    problem: &Problem,
    ev: &Arc<Evaluator>,
    spec: &DesignSpec,
    optimum: Option<RobustOptimum>,
    designs: &[DesignResult],
    work: &Work,
    seconds: f64,
) -> Result<RobustStudy, StudyError> {
    let tol = &problem.tolerances;
    let list = design_list(designs);
    let stage = Stage::begin(
        work.observer,
        format!("worst case of {} designs over the tolerances", list.len()),
    );
    let ds: Vec<Option<Vec<DamperDesign>>> = list.iter().map(|d| d.1.clone()).collect();
    // one basis for the check's scenarios and the Monte Carlo's samples
    let (set, check, basis): (Vec<Member>, Vec<Member>, _) = match &optimum {
        Some(o) => (o.members.clone(), o.check.clone(), o.basis.clone()),
        None => {
            let basis = robust::basis_of(ev, tol)?.map(Arc::new);
            (
                vec![robust::member_updated(ev, None, tol, tol.nominal())],
                robust::members_updated(
                    ev,
                    basis.as_deref(),
                    tol,
                    (0..problem.robust.check_samples as u64)
                        .map(|i| tol.search_point(problem.robust.seed, i))
                        .collect(),
                ),
                basis,
            )
        }
    };
    let all: Vec<&Member> = set.iter().chain(&check).collect();
    // the robust optimum's worst case over these scenarios is its last
    // round's, measured there: not measured again
    let known = optimum.as_ref().and_then(|o| {
        let m = o.worst_over_set_and_check_m()?;
        Some((o.optimum.designs.clone(), m))
    });
    let is_known =
        |d: &Option<Vec<DamperDesign>>| matches!((d, &known), (Some(d), Some((k, _))) if d == k);
    let unknown: Vec<Option<Vec<DamperDesign>>> =
        ds.iter().filter(|d| !is_known(d)).cloned().collect();
    let mut measured = robust::worst_case_m(&all, spec, &unknown)?.into_iter();
    let worst: Vec<f64> = ds
        .iter()
        .map(|d| match (&known, is_known(d)) {
            (Some((_, m)), true) => *m,
            _ => measured.next().expect("one a design not known"),
        })
        .collect();
    drop(stage);
    // nothing of the robust study is kept: an interrupt stops it here
    // rather than after the Monte Carlo (the run-up optimiser beside it
    // waits for this branch)
    work.check()?;
    let r = &problem.robust;
    let _stage = Stage::begin(
        work.observer,
        format!(
            "Monte Carlo: {} samples of the tolerances, {} designs",
            r.samples,
            list.len()
        ),
    );
    let t = std::time::Instant::now();
    let draws =
        robust::monte_carlo_updated(basis.as_deref(), ev, tol, spec, &ds, r.samples, r.seed)?;
    let monte_carlo_seconds = t.elapsed().as_secs_f64();
    let names = tol.coordinate_names();
    let binding = optimum.as_ref().map_or_else(Vec::new, |o| {
        o.binding
            .iter()
            .map(|&k| BindingScenario {
                index: k,
                factors: names
                    .iter()
                    .cloned()
                    .zip(o.scenarios[k].0.iter().copied())
                    .collect(),
            })
            .collect()
    });
    Ok(RobustStudy {
        tolerances: tol.clone(),
        coordinates: names,
        scenario_count: set.len(),
        rounds: optimum.as_ref().map_or_else(Vec::new, |o| o.rounds.clone()),
        binding,
        optimum,
        check_scenarios: check.len(),
        worst_case_m: list.iter().map(|d| d.0).zip(worst).collect(),
        monte_carlo: MonteCarlo {
            samples: r.samples,
            seed: r.seed,
            limit_m: r.limit_m,
            passive_rotor: ev.sys.model.is_passive(),
            designs: list
                .iter()
                .enumerate()
                .map(|(k, d)| (d.0, robust::distribution(&draws, k, r.limit_m)))
                .collect(),
            draws,
        },
        seconds,
        monte_carlo_seconds,
    })
}
