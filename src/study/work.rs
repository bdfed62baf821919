//! The executor's context of a long job, as argmin's executor owns its
//! loop: where finished work is kept ([`Store`]), whether the user asked to
//! stop ([`Cancel`]), and who is told the progress. The names under which
//! work is kept are typed ([`WorkKey`]); their text is the record's file
//! name, stable within one version of samd-opt (the stamp of a resumable
//! run holds the version).

use super::observe::Observer;
use super::DesignKind;
use crate::checkpoint::{Cancel, Store};
use crate::error::StudyError;
use crate::optimise::front::Job;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt;

/// A front of the Pareto sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Front {
    /// With the pole/zero rules.
    Rules,
    /// Without them.
    Free,
}

/// The speed profile of a transient check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProfileKind {
    /// Constant speed, at the k-th forward critical speed of the checks.
    Constant(usize),
    /// The same from a cage angle [`super::transient_run::CAGE_PERTURBATION_RAD`]
    /// further: the chaotic scatter of the k-th check's orbit.
    ConstantPerturbed(usize),
    /// A run-up.
    RunUp,
}

/// A transient run whose work is kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransientKey {
    /// The `transient` command's run.
    Command,
    /// The `transient` command's run again at half its step, its step check.
    CommandHalfStep,
    /// The `transient` command's run again from a perturbed cage angle, the
    /// chaotic scatter its step check allows.
    CommandPerturbed,
    /// A transient check of the study.
    Check {
        /// Of which design.
        design: DesignKind,
        /// Which profile.
        profile: ProfileKind,
    },
}

/// One piece of kept work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WorkKey {
    /// One start of the optimisation at the problem's budget.
    Start {
        /// Start number.
        index: usize,
    },
    /// One solve of a front.
    Front {
        /// The front.
        front: Front,
        /// The solve.
        job: Job,
    },
    /// One start of the run-up optimiser.
    RunUpStart {
        /// Start number.
        index: usize,
    },
    /// The full model's runs of one candidate of the run-up optimum (its
    /// end point, 0, or its start, 1), over the cage angles and cases.
    RunUpCandidate {
        /// Candidate number.
        index: usize,
    },
    /// The state of a transient run (its last snapshot).
    Transient(TransientKey),
    /// A stretch of a transient run's history.
    Segment {
        /// The run.
        run: TransientKey,
        /// Stretch number.
        index: usize,
    },
}

impl fmt::Display for Front {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Front::Rules => "rules",
            Front::Free => "free",
        })
    }
}

impl TransientKey {
    /// The key of the same run from a perturbed cage angle, the chaotic
    /// scatter its figures are read against.
    pub fn perturbed(self) -> TransientKey {
        match self {
            TransientKey::Check {
                design,
                profile: ProfileKind::Constant(k),
            } => TransientKey::Check {
                design,
                profile: ProfileKind::ConstantPerturbed(k),
            },
            TransientKey::Command => TransientKey::CommandPerturbed,
            other => unreachable!("{other} is not run perturbed"),
        }
    }
}

impl fmt::Display for TransientKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TransientKey::Command => f.write_str("transient"),
            TransientKey::CommandHalfStep => f.write_str("transient-half-step"),
            TransientKey::CommandPerturbed => f.write_str("transient-perturbed"),
            TransientKey::Check { design, profile } => write!(
                f,
                "transient-{design}-{}",
                match profile {
                    ProfileKind::Constant(0) => "constant".to_string(),
                    ProfileKind::Constant(k) => format!("constant{}", k + 1),
                    ProfileKind::ConstantPerturbed(0) => "constant-perturbed".to_string(),
                    ProfileKind::ConstantPerturbed(k) => format!("constant{}-perturbed", k + 1),
                    ProfileKind::RunUp => "run-up".to_string(),
                }
            ),
        }
    }
}

impl fmt::Display for WorkKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            WorkKey::Start { index } => write!(f, "optimum-start{index}"),
            WorkKey::Front { front, job } => write!(f, "pareto-{front}-{job}"),
            WorkKey::RunUpStart { index } => write!(f, "run-up-start{index}"),
            WorkKey::RunUpCandidate { index } => write!(f, "run-up-candidate{index}"),
            WorkKey::Transient(run) => write!(f, "{run}"),
            WorkKey::Segment { run, index } => write!(f, "{run}-seg{index}"),
        }
    }
}

/// What a long job runs with.
#[derive(Clone, Copy)]
pub struct Work<'a> {
    /// Where finished work is kept.
    pub store: &'a Store,
    /// Whether to stop.
    pub cancel: &'a Cancel,
    /// Who is told the progress.
    pub observer: &'a dyn Observer,
}

impl Work<'_> {
    /// The error that says the job stopped, and what it kept.
    pub fn interrupted(&self) -> StudyError {
        StudyError::Interrupted {
            kept: self.store.kept(),
            dir: self.store.dir().map(|d| d.display().to_string()),
        }
    }

    /// `Err(Interrupted)` once the user asked to stop.
    pub fn check(&self) -> Result<(), StudyError> {
        if self.cancel.is_set() {
            return Err(self.interrupted());
        }
        Ok(())
    }

    /// `a` and `b` side by side (`rayon::join`), each under a token derived
    /// from this one's that an error of either sets: the other stops at
    /// its next check instead of running to its end (a transient run
    /// checks every few hundred steps), and the error reported is the real
    /// one, not the other's "interrupted" (the left's where both are real,
    /// as one thread would meet them). A panic on either side stops the
    /// other too, then goes on unwinding once both have returned (rayon's
    /// join waits for both).
    pub fn join<A: Send, B: Send>(
        &self,
        a: impl FnOnce(&Work) -> Result<A, StudyError> + Send,
        b: impl FnOnce(&Work) -> Result<B, StudyError> + Send,
    ) -> Result<(A, B), StudyError> {
        let (cancel, stop) = self.cancel.derived();
        let work = Work {
            cancel: &cancel,
            ..*self
        };
        let failed = |_: &StudyError| stop.store(true, std::sync::atomic::Ordering::Relaxed);
        let ab = rayon::join(
            || {
                let _guard = StopOnPanic(&stop);
                a(&work).inspect_err(failed)
            },
            || {
                let _guard = StopOnPanic(&stop);
                b(&work).inspect_err(failed)
            },
        );
        match ab {
            (Ok(a), Ok(b)) => Ok((a, b)),
            (Err(left), Err(real)) if is_interrupted(&left) && !is_interrupted(&real) => Err(real),
            (Err(e), _) | (_, Err(e)) => Err(e),
        }
    }

    /// The kept result of `key`, or compute it (unless asked to stop) and keep it.
    pub fn cached<T: Serialize + DeserializeOwned>(
        &self,
        key: &WorkKey,
        compute: impl FnOnce() -> Result<T, StudyError>,
    ) -> Result<T, StudyError> {
        if let Some(v) = self.store.load(key) {
            return Ok(v);
        }
        self.check()?;
        let v = compute()?;
        self.store.save(key, &v)?;
        Ok(v)
    }
}

/// Sets its flag if dropped while its thread unwinds: a side of
/// [`Work::join`] that panics stops its sibling as an error would.
struct StopOnPanic<'a>(&'a std::sync::atomic::AtomicBool);

impl Drop for StopOnPanic<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            self.0.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

fn is_interrupted(e: &StudyError) -> bool {
    matches!(e, StudyError::Interrupted { .. })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimise::front::Pass;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;

    /// `f` on work under `cancel` (no store, silent), inside a pool of
    /// `threads` threads.
    fn in_pool(threads: usize, cancel: &Cancel, f: impl FnOnce(&Work) + Send) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let store = Store::none();
        let work = Work {
            store: &store,
            cancel,
            observer: &super::super::Silent,
        };
        pool.install(|| f(&work));
    }

    /// Work of a minute that checks its token every millisecond.
    fn long(work: &Work) -> Result<(), StudyError> {
        let t = std::time::Instant::now();
        while t.elapsed() < std::time::Duration::from_secs(60) {
            work.check()?;
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
        Ok(())
    }

    // Truth: an error stops its sibling at the sibling's next check, long
    // before the sibling's own end (a minute), on either side of the
    // join and through a nested one, and the error reported is the one
    // raised, not the sibling's "interrupted"; Ctrl-C still interrupts both.
    #[test]
    fn an_error_stops_the_side_by_side_work_and_is_the_one_reported() {
        use crate::error::AnalysisError;
        use std::time::{Duration, Instant};
        let real = || StudyError::Analysis(AnalysisError::MassNotPositive);
        let failing = |_: &Work| -> Result<(), StudyError> {
            std::thread::sleep(Duration::from_millis(20));
            Err(real())
        };
        let flag = Arc::new(AtomicBool::new(false));
        let cancel = Cancel::from_flag(flag.clone());
        in_pool(3, &cancel, |work| {
            let t = Instant::now();
            assert_eq!(work.join(failing, long).unwrap_err(), real());
            assert_eq!(work.join(long, failing).unwrap_err(), real());
            let nested = work.join(long, |w| w.join(long, failing).map(|_| ()));
            assert_eq!(nested.unwrap_err(), real());
            assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
            assert!(!cancel.is_set(), "the parent's token stays clear");
            flag.store(true, Ordering::Relaxed);
            let stopped = work.join(long, long).unwrap_err();
            assert!(is_interrupted(&stopped), "{stopped}");
        });
    }

    // Truth: a panic on one side stops the other at its next check (long
    // before its own minute), on either side, and the panic still reaches
    // the caller.
    #[test]
    fn a_panic_stops_the_side_by_side_work_and_still_unwinds() {
        use std::panic::{catch_unwind, AssertUnwindSafe};
        use std::time::{Duration, Instant};
        let panicking = |_: &Work| -> Result<(), StudyError> {
            std::thread::sleep(Duration::from_millis(20));
            panic!("a bug on one side")
        };
        let cancel = Cancel::from_flag(Arc::new(AtomicBool::new(false)));
        in_pool(2, &cancel, |work| {
            let t = Instant::now();
            let left = catch_unwind(AssertUnwindSafe(|| work.join(panicking, long)));
            let right = catch_unwind(AssertUnwindSafe(|| work.join(long, panicking)));
            assert!(
                left.is_err() && right.is_err(),
                "the panic reaches the caller"
            );
            assert!(t.elapsed() < Duration::from_secs(20), "{:?}", t.elapsed());
            assert!(!cancel.is_set(), "the parent's token stays clear");
        });
    }

    // Truth: a kept record that a crash tore (here cut in half) is not
    // trusted: the work is done again, its result is the computed one, and
    // the record kept afterwards is whole; a whole record is read back and
    // nothing is computed.
    #[test]
    fn a_torn_record_is_computed_again_not_trusted() {
        let dir = std::env::temp_dir().join(format!("samd-work-torn-{}", std::process::id()));
        let store = Store::open(&dir, "s", false).unwrap();
        let cancel = Cancel::never();
        let work = Work {
            store: &store,
            cancel: &cancel,
            observer: &super::super::Silent,
        };
        #[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
        struct Piece {
            x: Vec<f64>,
        }
        let key = WorkKey::Start { index: 0 };
        let kept = Piece { x: vec![0.5, 0.25] };
        work.cached(&key, || Ok(kept.clone())).unwrap();
        let path = store.dir().unwrap().join(format!("{key}.toml"));
        let whole = std::fs::read(&path).unwrap();
        std::fs::write(&path, &whole[..whole.len() / 2]).unwrap();
        let computed = Piece { x: vec![3.0, -1.0] };
        let again = work.cached(&key, || Ok(computed.clone())).unwrap();
        assert_eq!(again, computed);
        let read = work
            .cached(&key, || -> Result<Piece, StudyError> {
                panic!("a whole record is computed again")
            })
            .unwrap();
        assert_eq!(read, computed);
        let _ = std::fs::remove_dir_all(&dir);
    }

    // Truth: the record names the resume test and earlier runs of this
    // version wait for and read, written out by hand.
    #[test]
    fn record_names() {
        let run = TransientKey::Check {
            design: DesignKind::Hand,
            profile: ProfileKind::RunUp,
        };
        for (key, name) in [
            (WorkKey::Start { index: 3 }, "optimum-start3"),
            (
                WorkKey::Front {
                    front: Front::Free,
                    job: Job {
                        pass: Pass::Spread,
                        budget: 2,
                        start: 0,
                    },
                },
                "pareto-free-spread-budget2-start0",
            ),
            (
                WorkKey::Front {
                    front: Front::Rules,
                    job: Job {
                        pass: Pass::Down,
                        budget: 4,
                        start: 17,
                    },
                },
                "pareto-rules-down-budget4-from17",
            ),
            (
                WorkKey::Front {
                    front: Front::Rules,
                    job: Job {
                        pass: Pass::FoldUpper,
                        budget: 13,
                        start: 2,
                    },
                },
                "pareto-rules-fold-upper-budget13-step2",
            ),
            (WorkKey::RunUpCandidate { index: 1 }, "run-up-candidate1"),
            (WorkKey::Transient(run), "transient-hand-run-up"),
            (
                WorkKey::Transient(
                    TransientKey::Check {
                        design: DesignKind::Optimised,
                        profile: ProfileKind::Constant(1),
                    }
                    .perturbed(),
                ),
                "transient-optimized-constant2-perturbed",
            ),
            (
                WorkKey::Segment {
                    run: TransientKey::Command,
                    index: 3,
                },
                "transient-seg3",
            ),
            (
                WorkKey::Segment {
                    run: TransientKey::CommandHalfStep,
                    index: 2,
                },
                "transient-half-step-seg2",
            ),
        ] {
            assert_eq!(key.to_string(), name);
        }
    }
}
