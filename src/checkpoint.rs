//! Completed work kept in the output folder, so that a long job stopped
//! part-way (killed, Ctrl-C, a power cut) continues where it stopped.
//!
//! Each finished piece of work (one optimiser start, one Pareto budget, one
//! transient run, a stretch of a long transient) is one file under
//! `OUT/.checkpoint/`, written to a temporary file and renamed, so a file
//! that exists is whole. Records are TOML, because TOML keeps infinities
//! and every f64 exactly (shortest round-trip digits): a resumed run reads
//! back the very numbers it would have computed, and its final result is
//! bit-identical to an uninterrupted run's. Long float series (transient
//! histories) go in little-endian binary beside the record.
//!
//! The folder carries a stamp of the input and the command; `--resume` with
//! a different stamp is refused rather than mixing two problems' results.

use crate::error::AnalysisError;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The folder's name inside the output folder.
pub const FOLDER: &str = ".checkpoint";
const STAMP: &str = "stamp";

/// A stamp of the things a result depends on: FNV-1a (64 bit) over the
/// parts, each followed by a separator so that ("ab", "c") and ("a", "bc")
/// differ. Stable across Rust versions and machines, unlike std's hasher.
pub fn stamp_of(parts: &[&[u8]]) -> String {
    let joined: Vec<u8> = parts
        .iter()
        .flat_map(|p| p.iter().chain(&[0xff]))
        .copied()
        .collect();
    format!("{:016x}", fnv1a(&joined))
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Where completed work is kept, and whether the user asked to stop.
#[derive(Debug, Clone, Default)]
pub struct Checkpoints {
    dir: Option<PathBuf>,
    cancel: Option<Arc<AtomicBool>>,
}

fn io_error(path: &Path, e: std::io::Error) -> AnalysisError {
    AnalysisError::Checkpoint {
        path: path.display().to_string(),
        detail: e.to_string(),
    }
}

impl Checkpoints {
    /// Nothing kept, never cancelled: library use and tests.
    pub fn none() -> Self {
        Self::default()
    }

    /// Nothing kept, but stop when `cancel` is set.
    pub fn cancellable(cancel: Arc<AtomicBool>) -> Self {
        Checkpoints {
            dir: None,
            cancel: Some(cancel),
        }
    }

    /// Keep work in `out/.checkpoint`. A fresh run (`resume` false) clears
    /// what an earlier run left; a resumed one checks the stamp and reuses it.
    pub fn open(
        out: &Path,
        stamp: &str,
        resume: bool,
        cancel: Option<Arc<AtomicBool>>,
    ) -> Result<Self, AnalysisError> {
        let dir = out.join(FOLDER);
        let stamp_file = dir.join(STAMP);
        if resume {
            match std::fs::read_to_string(&stamp_file) {
                Ok(s) if s.trim() == stamp => {}
                Ok(_) => {
                    return Err(AnalysisError::Checkpoint {
                        path: dir.display().to_string(),
                        detail: "the kept work is for a different input or command; run without --resume to start over".into(),
                    })
                }
                Err(_) => {
                    return Err(AnalysisError::Checkpoint {
                        path: dir.display().to_string(),
                        detail: "no interrupted run to resume here; run without --resume".into(),
                    })
                }
            }
        } else {
            if dir.exists() {
                std::fs::remove_dir_all(&dir).map_err(|e| io_error(&dir, e))?;
            }
            std::fs::create_dir_all(&dir).map_err(|e| io_error(&dir, e))?;
            write_atomic(&stamp_file, stamp.as_bytes())?;
        }
        Ok(Checkpoints {
            dir: Some(dir),
            cancel,
        })
    }

    /// The folder, when work is kept.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// Whether the user asked to stop.
    pub fn cancelled(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|c| c.load(Ordering::Relaxed))
    }

    /// `Err(Interrupted)` once the user asked to stop.
    pub fn check(&self) -> Result<(), AnalysisError> {
        if self.cancelled() {
            return Err(AnalysisError::Interrupted {
                kept: self.kept(),
                dir: self.dir.as_ref().map(|d| d.display().to_string()),
            });
        }
        Ok(())
    }

    /// Pieces of work kept so far.
    pub fn kept(&self) -> usize {
        self.dir
            .as_ref()
            .and_then(|d| std::fs::read_dir(d).ok())
            .map_or(0, |r| {
                r.filter_map(Result::ok)
                    .filter(|e| e.path().extension().is_some_and(|x| x == "toml"))
                    .count()
            })
    }

    fn path(&self, key: &str, ext: &str) -> Option<PathBuf> {
        self.dir.as_ref().map(|d| d.join(format!("{key}.{ext}")))
    }

    /// A kept record, if there is a whole one.
    pub fn load<T: DeserializeOwned>(&self, key: &str) -> Option<T> {
        let text = std::fs::read_to_string(self.path(key, "toml")?).ok()?;
        toml::from_str(&text).ok()
    }

    /// Keep a record.
    pub fn save<T: Serialize>(&self, key: &str, value: &T) -> Result<(), AnalysisError> {
        let Some(path) = self.path(key, "toml") else {
            return Ok(());
        };
        let text = toml::to_string(value).map_err(|e| AnalysisError::Checkpoint {
            path: path.display().to_string(),
            detail: e.to_string(),
        })?;
        write_atomic(&path, text.as_bytes())
    }

    /// Kept float series, if whole.
    pub fn load_f64s(&self, key: &str) -> Option<Vec<f64>> {
        let bytes = std::fs::read(self.path(key, "bin")?).ok()?;
        if !bytes.len().is_multiple_of(8) {
            return None;
        }
        Some(
            bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                .collect(),
        )
    }

    /// Keep float series (save the record that refers to them after these).
    pub fn save_f64s(&self, key: &str, values: &[f64]) -> Result<(), AnalysisError> {
        let Some(path) = self.path(key, "bin") else {
            return Ok(());
        };
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        write_atomic(&path, &bytes)
    }

    /// The kept result of `key`, or compute it (unless cancelled) and keep it.
    pub fn cached<T: Serialize + DeserializeOwned>(
        &self,
        key: &str,
        compute: impl FnOnce() -> Result<T, AnalysisError>,
    ) -> Result<T, AnalysisError> {
        if let Some(v) = self.load(key) {
            return Ok(v);
        }
        self.check()?;
        let v = compute()?;
        self.save(key, &v)?;
        Ok(v)
    }

    /// The job is done and its results written: the kept work goes.
    pub fn finish(&self) -> Result<(), AnalysisError> {
        match &self.dir {
            Some(d) if d.exists() => std::fs::remove_dir_all(d).map_err(|e| io_error(d, e)),
            _ => Ok(()),
        }
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), AnalysisError> {
    crate::report::write_atomic(path, bytes).map_err(|e| io_error(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, serde::Deserialize)]
    struct R {
        x: Vec<f64>,
        worst: f64,
        name: String,
    }

    #[test]
    fn records_round_trip_every_float_exactly() {
        // truth: a record read back equals, bit for bit, what was saved,
        // infinities and subnormals included
        let dir = std::env::temp_dir().join(format!("samd-ckpt-{}", std::process::id()));
        let c = Checkpoints::open(&dir, "s1", false, None).unwrap();
        let r = R {
            x: vec![
                0.1 + 0.2,
                1.0 / 3.0,
                f64::MIN_POSITIVE / 7.0,
                -2.5e300,
                6.02214076e23,
            ],
            worst: f64::NEG_INFINITY,
            name: "a \"quoted\" name".into(),
        };
        c.save("r", &r).unwrap();
        let back: R = c.load("r").unwrap();
        assert_eq!(back.worst, f64::NEG_INFINITY);
        for (a, b) in r.x.iter().zip(&back.x) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        c.save_f64s("h", &r.x).unwrap();
        assert_eq!(c.load_f64s("h").unwrap(), r.x);
        // a resume with another stamp is refused; with the same one it reads
        assert!(Checkpoints::open(&dir, "s2", true, None).is_err());
        let again = Checkpoints::open(&dir, "s1", true, None).unwrap();
        assert_eq!(again.load::<R>("r").unwrap(), r);
        assert_eq!(again.kept(), 1);
        again.finish().unwrap();
        assert!(!dir.join(FOLDER).exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn stamps_are_fnv1a_and_separate_their_parts() {
        // truth: the published FNV-1a 64-bit test vectors
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
        assert_ne!(stamp_of(&[b"ab", b"c"]), stamp_of(&[b"a", b"bc"]));
    }
}
