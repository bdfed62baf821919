//! The executor of a transient run: it steps the [`Integrator`], keeps a
//! snapshot every [`SNAPSHOT_STEPS`] steps and at the end (the state, and
//! the history recorded since the last one beside it), looks at the cancel
//! token every [`CANCEL_CHECK_STEPS`] steps, and continues from a kept
//! snapshot: the resumed run takes the same steps from the same numbers,
//! so its result is bit-identical to an uninterrupted run's.

use super::work::{TransientKey, Work, WorkKey};
use crate::analysis::transient::{
    History, Integrator, IntegratorState, Status, Stop, TransientResult,
};
use crate::checkpoint::Store;
use crate::error::StudyError;
use serde::{Deserialize, Serialize};

/// Steps between kept snapshots of a run.
pub const SNAPSHOT_STEPS: usize = 5000;
/// Steps between looks at whether the user asked to stop.
pub const CANCEL_CHECK_STEPS: usize = 250;

/// The integrator's state after `step` steps; the history recorded up to
/// then is in `segments` float files beside it.
#[derive(Debug, Serialize, Deserialize)]
struct Snapshot {
    step: usize,
    segments: usize,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    f: Vec<f64>,
    newton_iterations: usize,
    factorisations: usize,
    /// The speed and damper stiffnesses of the factorisation in use.
    #[serde(default)]
    factorised_at: Option<FactorisedAt>,
    /// Where the run stopped, if it reached a limit.
    stop: Option<Stop>,
}

/// A factorisation's speed (rad/s) and damper stiffnesses (N/m), as the
/// store keeps it (a table: its format has no tuples).
#[derive(Debug, Serialize, Deserialize)]
struct FactorisedAt {
    speed_rad_s: f64,
    kd: Vec<f64>,
}

/// What of a run is kept so far.
struct Kept {
    run: TransientKey,
    segments: usize,
    /// History instants already in segments.
    saved: usize,
}

impl Kept {
    /// Keep the history recorded since the last snapshot, then the state.
    fn snapshot(&mut self, store: &Store, it: &Integrator) -> Result<(), StudyError> {
        if store.dir().is_none() {
            return Ok(());
        }
        let hist = it.history();
        let key = WorkKey::Segment {
            run: self.run,
            index: self.segments,
        };
        store.save_f64s(&key, &hist.rows_from(self.saved))?;
        self.segments += 1;
        self.saved = hist.len();
        let s = it.state();
        let stop = match it.outcome() {
            Some(crate::analysis::transient::Outcome::Stopped(stop)) => Some(stop.clone()),
            _ => None,
        };
        let snap = Snapshot {
            step: s.step,
            segments: self.segments,
            q: s.q.clone(),
            v: s.v.clone(),
            a: s.a.clone(),
            f: s.f.clone(),
            newton_iterations: s.newton_iterations,
            factorisations: s.factorisations,
            factorised_at: s
                .factorised_at
                .clone()
                .map(|(speed_rad_s, kd)| FactorisedAt { speed_rad_s, kd }),
            stop,
        };
        Ok(store.save(&WorkKey::Transient(self.run), &snap)?)
    }
}

/// A kept snapshot and its history, if whole and of this run's shape.
fn load(store: &Store, run: TransientKey, it: &Integrator) -> Option<(Snapshot, History)> {
    let snap: Snapshot = store.load(&WorkKey::Transient(run))?;
    let mut hist = it.empty_history();
    for s in 0..snap.segments {
        let rows = store.load_f64s(&WorkKey::Segment { run, index: s })?;
        if !hist.push_rows(&rows) {
            return None;
        }
    }
    Some((snap, hist))
}

/// Run `it` to its end under `work`, keeping its work under `run`; and
/// whether the result's peaks ([`TransientResult::peaks`]) are the whole
/// run's: a run continued from a kept snapshot tracks them from there on
/// only (its history and state are the whole run's, bit for bit).
pub fn run_kept(
    work: &Work,
    run: TransientKey,
    mut it: Integrator,
) -> Result<(TransientResult, bool), StudyError> {
    let mut kept = Kept {
        run,
        segments: 0,
        saved: 0,
    };
    let mut whole_peaks = true;
    if let Some((snap, history)) = load(work.store, run, &it) {
        let state = IntegratorState {
            step: snap.step,
            q: snap.q,
            v: snap.v,
            a: snap.a,
            f: snap.f,
            newton_iterations: snap.newton_iterations,
            factorisations: snap.factorisations,
            factorised_at: snap.factorised_at.map(|f| (f.speed_rad_s, f.kd)),
        };
        let step = state.step;
        if it.resume(state, history, snap.stop) {
            whole_peaks = step == 0;
            // the kept segments stay; new ones follow them
            kept.segments = snap.segments;
            kept.saved = it.history().len();
        }
    }
    loop {
        let before = it.state().step;
        if it.outcome().is_none()
            && before.is_multiple_of(CANCEL_CHECK_STEPS)
            && work.cancel.is_set()
        {
            kept.snapshot(work.store, &it)?;
            return Err(work.interrupted());
        }
        match it.step()? {
            Status::Running => {
                let step = it.state().step;
                if step.is_multiple_of(SNAPSHOT_STEPS) {
                    kept.snapshot(work.store, &it)?;
                }
                // the transient command's runs tell their progress; the
                // study's checks are counted run by run instead
                if step.is_multiple_of(CANCEL_CHECK_STEPS) {
                    match run {
                        TransientKey::Command => {
                            work.observer.step("transient, steps", step, it.steps())
                        }
                        TransientKey::CommandHalfStep => {
                            work.observer
                                .step("its half-step check, steps", step, it.steps())
                        }
                        TransientKey::CommandPerturbed | TransientKey::Check { .. } => {}
                    }
                }
            }
            Status::Done(_) => {
                if it.state().step > before {
                    kept.snapshot(work.store, &it)?;
                }
                break;
            }
        }
    }
    Ok((it.finish(), whole_peaks))
}
