//! Unbalance distributions: what drives the synchronous response.

use serde::Serialize;
use std::ops::Range;

/// What an unbalance case prescribes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CaseKind {
    /// Every disk at its phase in `phases_rad`.
    Phases,
    /// Every disk at its eccentricity, at the relative phases that make
    /// each point's orbit largest at each speed (module
    /// [`crate::analysis::worst_phase`]): an envelope, not one distribution.
    WorstPhase,
    /// Disk `d` alone at phase 0: a column of a worst-phase case, never
    /// written in a problem file.
    Disk(usize),
}

/// An unbalance distribution: one phase per disk (same order as the model's disks).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct UnbalanceCase {
    /// Name, e.g. "static" or "couple".
    pub name: String,
    /// Phase of each disk's mass centre (rad); zeros for a worst-phase case.
    pub phases_rad: Vec<f64>,
    /// What the case prescribes.
    pub kind: CaseKind,
}

impl UnbalanceCase {
    /// Every disk at the given phases.
    pub fn phased(name: impl Into<String>, phases_rad: Vec<f64>) -> Self {
        UnbalanceCase {
            name: name.into(),
            phases_rad,
            kind: CaseKind::Phases,
        }
    }

    /// The phase of disk `d`'s unbalance force, or `None` if the case does
    /// not load that disk.
    pub fn disk_phase_rad(&self, d: usize) -> Option<f64> {
        match self.kind {
            CaseKind::Disk(k) => (k == d).then_some(0.0),
            CaseKind::Phases | CaseKind::WorstPhase => {
                Some(self.phases_rad.get(d).copied().unwrap_or(0.0))
            }
        }
    }

    /// Whether the case is one distribution of phases (a transient can run it).
    pub fn is_concrete(&self) -> bool {
        self.kind != CaseKind::WorstPhase
    }

    /// The load cases a harmonic solve needs for `cases` on a rotor with
    /// `disks` disks, and the columns of each case among them: a concrete
    /// case is its own column, a worst-phase case one column per disk.
    pub fn columns(
        cases: &[UnbalanceCase],
        disks: usize,
    ) -> (Vec<UnbalanceCase>, Vec<Range<usize>>) {
        let mut cols = Vec::new();
        let mut ranges = Vec::with_capacity(cases.len());
        for c in cases {
            let start = cols.len();
            if c.kind == CaseKind::WorstPhase {
                cols.extend((0..disks).map(|d| UnbalanceCase {
                    name: format!("{} (disk {d})", c.name),
                    phases_rad: vec![0.0; disks],
                    kind: CaseKind::Disk(d),
                }));
            } else {
                cols.push(c.clone());
            }
            ranges.push(start..cols.len());
        }
        (cols, ranges)
    }
}
