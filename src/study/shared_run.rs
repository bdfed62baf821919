//! A design's recorded run-up check and the run-up study's run of the
//! same design and case from cage angle 0 are one run: the study takes the
//! check's peaks, the check's factorisations are those of the design's
//! other cage angles and cases on the full model. So the check's run is
//! made once and its factorisations handed on: to the study's group of the
//! design's full-model cross table, or to the run-up optimiser's candidate
//! of that design (whose runs are that cross table). The candidate starts
//! beside the checks; where it asks first, it makes the check's run itself
//! (the check's way: recorded, to the profile's end) and the check takes
//! it; where it finds the run being made, it makes its own to the same end,
//! from the same inputs. Every path gives the bits of the one run, so the
//! figures never depend on which came first.

use super::transient_run::{integrate, Ran, TransientJob};
use super::work::Work;
use super::Built;
use crate::analysis::excursion::RunPeaks;
use crate::analysis::transient::{SharedFactors, TransientSettings};
use crate::checkpoint::Store;
use crate::error::StudyError;
use crate::input::Problem;
use crate::optimise::run_up::{RunUpModel, Windowed};
use std::sync::Mutex;

/// The designs' run-up checks, each made once for whoever asks first.
pub(super) struct RunUpChecks<'a> {
    problem: &'a Problem,
    built: &'a Built,
    entries: Mutex<Vec<Entry>>,
}

/// One design's run-up check.
struct Entry {
    job: TransientJob,
    state: State,
}

enum State {
    /// Offered, not begun: whoever asks first makes it.
    Free,
    /// Being made.
    Making,
    /// Made.
    Made {
        /// Its peaks, if the whole run's (not a check resumed from a kept
        /// snapshot).
        peaks: Option<RunPeaks>,
        /// The run, for the check, where the candidate made it.
        run: Option<Box<Ran>>,
        /// Its factorisations, until a group of runs takes them.
        factors: Option<SharedFactors>,
    },
}

/// What a run-up candidate has of its design's check, for its run of one
/// case from cage angle 0.
pub(super) enum Claim {
    /// Made: its peaks (`None`: not the whole run's) and its factorisations.
    Took(Option<RunPeaks>, Option<SharedFactors>),
    /// Not begun: the candidate makes it, as the check.
    Make(TransientJob),
    /// Being made: the candidate makes its own, to the profile's end.
    Own,
}

impl<'a> RunUpChecks<'a> {
    /// None yet, for the checks of `problem`.
    pub(super) fn new(problem: &'a Problem, built: &'a Built) -> Self {
        RunUpChecks {
            problem,
            built,
            entries: Mutex::new(Vec::new()),
        }
    }

    /// Offer the run-up check `job` to whoever asks first (a candidate may).
    pub(super) fn offer(&self, job: &TransientJob) {
        let mut entries = self.entries.lock().expect("not poisoned");
        if !entries.iter().any(|e| e.job.key == job.key) {
            entries.push(Entry {
                job: job.clone(),
                state: State::Free,
            });
        }
    }

    /// The run-up check `job`'s run: the candidate's where it made it,
    /// else made now (a duplicate where the candidate is making it).
    pub(super) fn check(&self, job: &TransientJob, work: &Work) -> Result<Ran, StudyError> {
        let mine = {
            let mut entries = self.entries.lock().expect("not poisoned");
            match entries.iter_mut().find(|e| e.job.key == job.key) {
                None => {
                    entries.push(Entry {
                        job: job.clone(),
                        state: State::Making,
                    });
                    true
                }
                Some(e) => match &mut e.state {
                    State::Free => {
                        e.state = State::Making;
                        true
                    }
                    State::Made { run, .. } => match run.take() {
                        Some(ran) => return Ok(*ran),
                        None => false,
                    },
                    State::Making => false,
                },
            }
        };
        let factors = SharedFactors::new();
        if !mine {
            // the same run made beside the candidate's: kept nowhere, so
            // that the two do not write one record at once
            let none = Store::none();
            let apart = Work {
                store: &none,
                ..*work
            };
            return integrate(self.problem, self.built, job, &apart, Some(&factors));
        }
        let ran = integrate(self.problem, self.built, job, work, Some(&factors));
        let made = ran.as_ref().ok().map(|(result, whole, _)| State::Made {
            peaks: whole.then(|| result.peaks.clone()),
            run: None,
            factors: Some(factors),
        });
        self.settle(job, made);
        ran
    }

    /// Candidate `w`'s claim on its design's check, the run of case `case`
    /// of `model` (the full model's profile) from cage angle 0, if a check
    /// is that run.
    pub(super) fn claim(&self, w: &Windowed, model: &RunUpModel) -> Option<(usize, Claim)> {
        let mut entries = self.entries.lock().expect("not poisoned");
        let (case, e) = entries.iter_mut().find_map(|e| {
            let case = self.same_run(&e.job, w, model)?;
            Some((case, e))
        })?;
        let claim = match &mut e.state {
            State::Free => {
                e.state = State::Making;
                Claim::Make(e.job.clone())
            }
            State::Making => Claim::Own,
            State::Made { peaks, factors, .. } => Claim::Took(peaks.clone(), factors.take()),
        };
        Some((case, claim))
    }

    /// Make the claimed check `job` with `factors`, for the check to take:
    /// its peaks, if the whole run's.
    pub(super) fn make(
        &self,
        job: &TransientJob,
        factors: &SharedFactors,
        work: &Work,
    ) -> Result<Option<RunPeaks>, StudyError> {
        match integrate(self.problem, self.built, job, work, Some(factors)) {
            Ok(ran) => {
                let peaks = ran.1.then(|| ran.0.peaks.clone());
                let made = State::Made {
                    peaks: peaks.clone(),
                    run: Some(Box::new(ran)),
                    factors: None,
                };
                self.settle(job, Some(made));
                Ok(peaks)
            }
            Err(e) => {
                self.settle(job, None);
                Err(e)
            }
        }
    }

    /// The factorisations of the run-up check of the design `w`, once made,
    /// for the first group of runs to ask.
    pub(super) fn take_factors(&self, w: &Windowed) -> Option<SharedFactors> {
        let mut entries = self.entries.lock().expect("not poisoned");
        entries.iter_mut().find_map(|e| match &mut e.state {
            State::Made { factors, .. } if super::run_up::windowed(&e.job.dampers) == *w => {
                factors.take()
            }
            _ => None,
        })
    }

    /// `job`'s state once made (`None`: it failed, free again).
    fn settle(&self, job: &TransientJob, made: Option<State>) {
        let mut entries = self.entries.lock().expect("not poisoned");
        if let Some(e) = entries.iter_mut().find(|e| e.job.key == job.key) {
            e.state = made.unwrap_or(State::Free);
        }
    }

    /// The case of `model` whose run of `w` from cage angle 0 is `job`'s,
    /// input for input (its recording apart), if one is.
    fn same_run(&self, job: &TransientJob, w: &Windowed, model: &RunUpModel) -> Option<usize> {
        let settings = TransientSettings {
            cage_start_rad: 0.0,
            record: job.settings.record,
            ..model.settings
        };
        let same = !job.from_rest
            && job.settings == settings
            && job.profile == model.profile
            && job.dampers == w.fitted(&model.sites)
            && self.built.static_position() == model.start_q;
        let case = &self.problem.cases[job.case];
        model.cases.iter().position(|c| c == case).filter(|_| same)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checkpoint::Cancel;
    use crate::study::run_up::{windowed, Setup};
    use crate::study::transient_run::CheckPlan;

    fn lp_rotor() -> Problem {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/lp_rotor.toml");
        Problem::from_file(std::path::Path::new(path)).unwrap()
    }

    /// Every float of `a` and `b` the same bits (their debug text: the
    /// shortest text that reads back to each float's bits).
    fn same_bits<T: std::fmt::Debug>(a: &T, b: &T) -> bool {
        format!("{a:?}") == format!("{b:?}")
    }

    // Truth: the check's run made alone (as the checks made it before they
    // were shared), and the run-up model's own run of that case from cage
    // angle 0 to the profile's end (the study's and the candidate's way).
    // Whoever makes the shared run, each side gets those bits.
    #[test]
    fn a_design_s_run_up_check_has_its_bits_whoever_makes_it() {
        let p = lp_rotor();
        let b = crate::study::build(&p).unwrap();
        let (points, disks) = crate::study::linear::response_points(&p, &b.input_nodes);
        let hand = p.hand_dampers();
        let (_, _, designs) =
            crate::study::first_designs(&p, &b, (&points, &disks), true, hand).unwrap();
        let plan = CheckPlan::new(&p, &designs[0]);
        let (job, _) = plan.jobs_of(&designs[1]).pop().unwrap();
        let setup = Setup::new(&p, &b, p.run_up.as_ref().unwrap());
        let w = windowed(&designs[1].dampers);
        let (store, cancel) = (Store::none(), Cancel::never());
        let work = Work {
            store: &store,
            cancel: &cancel,
            observer: &crate::study::Silent,
        };
        let alone = integrate(&p, &b, &job, &work, None).unwrap();
        assert!(alone.1, "a run made whole has the whole run's peaks");

        // the candidate first: it makes the check's run, the check takes it
        let shared = RunUpChecks::new(&p, &b);
        shared.offer(&job);
        let Some((case, Claim::Make(made_job))) = shared.claim(&w, &setup.full) else {
            panic!("a check offered and not begun is the candidate's to make");
        };
        assert_eq!(setup.full.cases[case], p.cases[job.case]);
        assert!(matches!(
            shared.claim(&w, &setup.full),
            Some((_, Claim::Own))
        ));
        let factors = SharedFactors::new();
        let peaks = shared.make(&made_job, &factors, &work).unwrap().unwrap();
        assert!(same_bits(&peaks, &alone.0.peaks));
        let taken = shared.check(&job, &work).unwrap();
        assert!(same_bits(&taken.0.history, &alone.0.history));

        // the check first: the candidate takes its peaks and factorisations
        let shared = RunUpChecks::new(&p, &b);
        let ran = shared.check(&job, &work).unwrap();
        assert!(same_bits(&ran.0.history, &alone.0.history));
        let Some((_, Claim::Took(Some(peaks), Some(factors)))) = shared.claim(&w, &setup.full)
        else {
            panic!("a check made is the candidate's to take");
        };
        assert!(same_bits(&peaks, &alone.0.peaks));
        assert!(!factors.is_empty());
        assert!(shared.take_factors(&w).is_none(), "taken once");

        // being made: the candidate's own run to the profile's end
        let own = setup
            .full
            .run_sharing_ending(&w, case, 0.0, &SharedFactors::new(), None)
            .unwrap();
        assert!(same_bits(&own, &alone.0.peaks));
        // another design's runs are not the check's
        assert!(shared
            .claim(&windowed(&designs[0].dampers), &setup.full)
            .is_none());
    }
}
