//! The results folder: what it holds (manifest.json: the command, what it
//! ran, the files it wrote), whether a command may write into it (never
//! over a richer run, never over another command's kind of results), and
//! the removal of files an earlier run wrote that this one did not, so
//! that no stale file stays beside new ones.

use crate::files::write_atomic;
use crate::study::Plan;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The file that says what a results folder holds.
pub const MANIFEST: &str = "manifest.json";

/// What a results folder holds, ordered by richness for the study's plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Holds {
    /// `campbell`.
    Campbell,
    /// `response`.
    Response,
    /// `optimize`.
    Optimise,
    /// `pareto`.
    Pareto,
    /// `run`.
    Full,
    /// `transient`: one nonlinear run, not a study.
    Transient,
}

impl Holds {
    /// What a study of `plan` writes.
    pub fn of(plan: Plan) -> Holds {
        match plan {
            Plan::Campbell => Holds::Campbell,
            Plan::Linear => Holds::Response,
            Plan::Optimise => Holds::Optimise,
            Plan::Pareto => Holds::Pareto,
            Plan::Full => Holds::Full,
        }
    }

    /// The command that writes it.
    pub fn command(self) -> &'static str {
        match self {
            Holds::Campbell => "campbell",
            Holds::Response => "response",
            Holds::Optimise => "optimize",
            Holds::Pareto => "pareto",
            Holds::Full => "run",
            Holds::Transient => "transient",
        }
    }

    /// Whether results of `self` may replace those of `old`: the same
    /// kind, or a study at least as rich.
    pub fn may_replace(self, old: Holds) -> bool {
        match (self, old) {
            (Holds::Transient, o) | (o, Holds::Transient) => self == o,
            _ => self >= old,
        }
    }
}

/// manifest.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// What the folder holds.
    pub holds: Holds,
    /// The command that wrote it, as `samd-opt <command>`.
    pub command: String,
    /// The files it wrote, by name, sorted.
    pub files: Vec<String>,
}

/// A folder that cannot take a command's results.
#[derive(Debug, Error)]
pub enum OutputError {
    /// It holds a richer run, or another command's results.
    #[error("{dir} holds the results of `samd-opt {old}`; `samd-opt {new}` would replace them with {what}: give another --out, or remove {dir} first")]
    Occupied {
        /// The folder.
        dir: String,
        /// The command whose results it holds.
        old: &'static str,
        /// The command asked for.
        new: &'static str,
        /// What would be lost.
        what: &'static str,
    },
    /// Reading or removing files failed.
    #[error("{dir}: {source}")]
    Io {
        /// The folder.
        dir: String,
        /// Why.
        source: std::io::Error,
    },
}

/// What the folder holds now, if samd-opt wrote it: its manifest, or, for
/// results of a version without manifests, what its summary.json or
/// transient.json says (the file list then by samd-opt's file names).
pub fn prior(dir: &Path) -> Option<Manifest> {
    if let Ok(text) = std::fs::read_to_string(dir.join(MANIFEST)) {
        if let Ok(m) = serde_json::from_str::<Manifest>(&text) {
            return Some(m);
        }
    }
    let legacy = |holds: Holds| Manifest {
        holds,
        command: holds.command().into(),
        files: legacy_files(dir),
    };
    if let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) {
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        let plan: Plan = serde_json::from_value(v["plan"]["asked"].clone()).ok()?;
        return Some(legacy(Holds::of(plan)));
    }
    dir.join("transient.json")
        .exists()
        .then(|| legacy(Holds::Transient))
}

/// Files of a folder without a manifest that samd-opt writes, by name.
fn legacy_files(dir: &Path) -> Vec<String> {
    let ours = |n: &str| {
        let ext = n.rsplit('.').next().unwrap_or("");
        let stem_ok = [
            "campbell",
            "response_",
            "transient",
            "pareto",
            "modes",
            "damper_",
            "support_orbits",
            "run_up",
        ]
        .iter()
        .any(|p| n.starts_with(p));
        (stem_ok && ["csv", "svg", "png", "json"].contains(&ext))
            || ["summary.json", "report.html", "timings.json"].contains(&n)
    };
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .map(|e| e.file_name().to_string_lossy().to_string())
        .filter(|n| ours(n))
        .collect();
    v.sort();
    v
}

/// Whether `holds` may be written into `dir`; the folder's present
/// manifest if it may.
pub fn admit(dir: &Path, holds: Holds) -> Result<Option<Manifest>, OutputError> {
    let Some(m) = prior(dir) else {
        return Ok(None);
    };
    if holds.may_replace(m.holds) {
        return Ok(Some(m));
    }
    Err(OutputError::Occupied {
        dir: dir.display().to_string(),
        old: m.holds.command(),
        new: holds.command(),
        what: if m.holds == Holds::Transient || holds == Holds::Transient {
            "another kind of results"
        } else {
            "fewer results"
        },
    })
}

/// Write the manifest of `written` (paths in `dir`), then remove what
/// `before` listed and this run did not write.
pub fn settle(
    dir: &Path,
    holds: Holds,
    before: Option<&Manifest>,
    written: &[PathBuf],
) -> Result<(), OutputError> {
    let io = |source| OutputError::Io {
        dir: dir.display().to_string(),
        source,
    };
    let mut files: Vec<String> = written
        .iter()
        .filter_map(|p| p.file_name())
        .map(|n| n.to_string_lossy().to_string())
        .collect();
    files.sort();
    files.dedup();
    let m = Manifest {
        holds,
        command: holds.command().into(),
        files,
    };
    let text = serde_json::to_string_pretty(&m).expect("plain data") + "\n";
    write_atomic(&dir.join(MANIFEST), text.as_bytes()).map_err(io)?;
    for old in before.map(|b| b.files.as_slice()).unwrap_or_default() {
        // names only: a manifest never reaches outside its folder
        let plain = Path::new(old)
            .file_name()
            .is_some_and(|n| n == old.as_str());
        if plain && old != MANIFEST && !m.files.contains(old) {
            match std::fs::remove_file(dir.join(old)) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(e)),
                _ => {}
            }
        }
    }
    Ok(())
}
