//! The transient stages' schedule. A design's transient checks and its
//! runs of the run-up study need only its own linear analyses and the
//! baseline's, none of the optimisers' other results: so each design's
//! are made as soon as the design is known, beside the optimisers still
//! running (the baseline's and the hand design's beside the fronts and
//! every optimiser, the steady optimum's beside the robust and the run-up
//! optimisers), and rayon's work stealing gives them the cores the
//! optimisers' serial parts leave idle. What only a later result can give
//! waits for the end: the runs a run-up candidate makes (its design's
//! full-model cross table), a check's run the study takes (cage angle 0),
//! and the designs found last. Every run is made once, from the same
//! inputs as alone, and the tables are assembled in the designs' order:
//! the same results, bit for bit, with any threads.

use super::observe::Stage;
use super::run_up::{self, Made, Prepared, RunUpOptimum, RunUpStudy};
use super::shared_run::RunUpChecks;
use super::transient_run::{CheckPart, CheckPlan};
use super::work::Work;
use super::{Built, DesignResult, Plan, TransientReport};
use crate::analysis::LinearSystem;
use crate::error::StudyError;
use crate::input::run_up::RunUpSpec as InputRunUp;
use crate::input::Problem;
use crate::optimise::run_up::Windowed;
use std::sync::OnceLock;

/// The transient stages of a study: what they run with, and where the
/// run-up optimiser starts once the steady optimum is known.
pub(super) struct Transients<'a> {
    problem: &'a Problem,
    built: &'a Built,
    base: &'a LinearSystem,
    /// The checks' plan, if the plan runs them.
    checks: Option<CheckPlan>,
    /// The run-up study's set-up, if the plan runs it.
    run_up: Option<(&'a InputRunUp, Prepared)>,
    /// The run-up optimiser's start (`None`: it does not run), once known.
    warm: OnceLock<Option<Windowed>>,
    /// The designs' run-up checks, each the run-up study's run too.
    shared: RunUpChecks<'a>,
}

/// The transient work of some designs, made ahead of the end.
#[derive(Default)]
pub(super) struct Ahead {
    /// The designs up to the last of the part's.
    designs: usize,
    checks: Option<CheckPart>,
    runs: Made,
}

impl<'a> Transients<'a> {
    /// The transient stages of `plan` for `problem`, from the baseline's
    /// analyses (`designs[0]`).
    pub(super) fn new(
        (problem, built, base): (&'a Problem, &'a Built, &'a LinearSystem),
        plan: Plan,
        designs: &[DesignResult],
    ) -> Self {
        let run_up = match (&problem.run_up, plan.runs_up(problem)) {
            (Some(input), true) => Some((input, Prepared::new(problem, built, input))),
            _ => None,
        };
        Transients {
            problem,
            built,
            base,
            checks: plan
                .transients()
                .then(|| CheckPlan::new(problem, &designs[0])),
            run_up,
            warm: OnceLock::new(),
            shared: RunUpChecks::new(problem, built),
        }
    }

    /// Where the run-up optimiser starts (`None`: it does not run), one of
    /// `designs`: its candidate there may make that design's run-up check.
    pub(super) fn set_warm(&self, warm: Option<Windowed>, designs: &[DesignResult]) {
        // the first design of those bits: its checks are the others'
        let checked = warm
            .as_ref()
            .and_then(|w| designs.iter().find(|d| run_up::windowed(&d.dampers) == *w));
        if let (Some(plan), Some(d)) = (&self.checks, checked) {
            let jobs = plan.jobs_of(d);
            let run_up = jobs.iter().rev().find(|(_, tau)| tau.is_none());
            if let Some((job, _)) = run_up {
                self.shared.offer(job);
            }
        }
        let _ = self.warm.set(warm);
    }

    /// The run-up checks, for the run-up optimiser's candidates.
    pub(super) fn shared(&self) -> &RunUpChecks<'a> {
        &self.shared
    }

    fn system(&self) -> (&'a Problem, &'a Built, &'a LinearSystem) {
        (self.problem, self.built, self.base)
    }

    /// The transient work of `designs[from..]` (`who`, for the stages'
    /// names) that nothing found later gives, made now, beside `beside`:
    /// the checks, then the run-up study's runs (a check's run is the
    /// study's where it is the same run).
    pub(super) fn ahead(
        &self,
        designs: &[DesignResult],
        from: usize,
        (who, beside): (&str, &str),
        work: &Work,
    ) -> Result<Ahead, StudyError> {
        if from >= designs.len() {
            return Ok(Ahead::default());
        }
        let checks = match &self.checks {
            Some(plan) => {
                let _stage = Stage::begin(work.observer, format!(
                    "transient checks of {who} beside {beside}: at the forward critical speeds (each also from a cage 1 mrad further) and over the run-up, Hertz bearings"
                ));
                Some(plan.part(self.system(), (designs, from), &self.shared, work)?)
            }
            None => None,
        };
        let runs = match &self.run_up {
            Some((_, prep)) => {
                let stage = Stage::begin(
                    work.observer,
                    format!("run-up: {who} on the full and the reduced model, beside {beside}"),
                );
                let ran: Option<Vec<&TransientReport>> =
                    checks.as_ref().map(|c| c.reports().collect());
                let known = (&self.warm, ran.as_deref());
                let shared = Some(&self.shared);
                run_up::runs_ahead(prep, designs, from, known, shared, stage.name(), work)?
            }
            None => Made::default(),
        };
        Ok(Ahead {
            designs: designs.len(),
            checks,
            runs,
        })
    }

    /// Every design's checks and run-up study, in the designs' order: the
    /// work not made ahead in `parts` made now.
    pub(super) fn finish(
        &self,
        designs: &[DesignResult],
        optimum: Option<RunUpOptimum>,
        parts: Vec<Ahead>,
        work: &Work,
    ) -> Result<(Vec<TransientReport>, Option<RunUpStudy>), StudyError> {
        let from = parts.iter().map(|p| p.designs).max().unwrap_or(0);
        let (mut ran, mut made) = (Vec::new(), Vec::new());
        for p in parts {
            ran.extend(p.checks);
            made.push(p.runs);
        }
        let transients = match &self.checks {
            Some(plan) => {
                let stage = Stage::begin(
                    work.observer,
                    format!(
                        "transient checks: {} designs, those not checked beside the optimisers now",
                        designs.len()
                    ),
                );
                ran.push(plan.part(self.system(), (designs, from), &self.shared, work)?);
                drop(stage);
                plan.assemble(designs, &ran)
            }
            None => Vec::new(),
        };
        let run_up = match &self.run_up {
            Some((input, prep)) => {
                let _stage = Stage::begin(
                    work.observer,
                    "run-up: every design on the full and the reduced model, the runs not made beside the optimisers",
                );
                let setup = (self.problem, prep, *input);
                Some(run_up::study(
                    setup,
                    designs,
                    optimum,
                    (&transients, Some(&self.shared)),
                    &made,
                    work,
                )?)
            }
            None => None,
        };
        Ok((transients, run_up))
    }
}
