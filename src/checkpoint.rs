//! Completed work kept in the output folder, so that a long job stopped
//! part-way (killed, Ctrl-C, a power cut) continues where it stopped.
//!
//! Each finished piece of work (one optimiser start, one Pareto budget, one
//! transient run, a stretch of a long transient) is one file under
//! `OUT/.checkpoint/`, renamed into place once written, and closed by a
//! seal (its length and a hash of its bytes) that every read checks. The
//! files are not flushed to disk ([`crate::files::replace_unflushed`]): a
//! killed run leaves each whole (the rename is atomic), a system crash may
//! leave one torn, and a torn one fails its seal and is refused, so its
//! work is only done again; a complete run deletes the folder before the
//! disk has seen most of it. Records are TOML, because TOML keeps
//! infinities and every f64 exactly (shortest round-trip digits): a resumed
//! run reads back the very numbers it would have computed, and its final
//! result is bit-identical to an uninterrupted run's. Long float series
//! (transient histories) go in little-endian binary beside the record.
//!
//! The folder carries a stamp of the input and the command; `--resume` with
//! a different stamp is refused rather than mixing two problems' results.
//!
//! Two separate things: the [`Store`] of records, and the [`Cancel`] token
//! the user sets with Ctrl-C. Only the executors of long jobs (the study)
//! take them; the numerical kernels know neither.

use crate::error::StoreError;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The folder's name inside the output folder.
pub const FOLDER: &str = ".checkpoint";
const STAMP: &str = "stamp";
/// How every kept file ends: `\n# seal `, the body's length and its
/// [`seal_hash`] in 16 hex digits each, and a newline (a comment, for the
/// TOML records).
const SEAL_START: &[u8] = b"\n# seal ";
const SEAL_LEN: usize = SEAL_START.len() + 16 + 1 + 16 + 1;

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

/// A 64-bit hash of `bytes` eight at a time (a kept history is megabytes):
/// each step (an xor, a multiply by an odd constant, a shift-xor) is a
/// bijection of the state, so a change in the bytes changes the hash
/// unless a later word cancels it exactly, a chance of about 2^-64 for the
/// zeros, stale blocks and truncations a crash leaves.
fn seal_hash(bytes: &[u8]) -> u64 {
    let mix = |h: u64, w: u64| {
        let h = (h ^ w).wrapping_mul(0x9e37_79b9_7f4a_7c15);
        h ^ (h >> 32)
    };
    let words = bytes.chunks_exact(8);
    let mut last = [0u8; 8];
    last[..words.remainder().len()].copy_from_slice(words.remainder());
    let h = words.fold(0xcbf2_9ce4_8422_2325 ^ bytes.len() as u64, |h, w| {
        mix(h, u64::from_le_bytes(w.try_into().expect("8 bytes")))
    });
    mix(h, u64::from_le_bytes(last))
}

/// `body` with its seal after it.
fn sealed(mut body: Vec<u8>) -> Vec<u8> {
    let seal = format!("{:016x} {:016x}\n", body.len(), seal_hash(&body));
    body.extend_from_slice(SEAL_START);
    body.extend_from_slice(seal.as_bytes());
    body
}

/// The body of a kept file if its seal holds: its length and hash are
/// the body's. Anything else (empty, cut short, bytes changed, no seal)
/// is refused.
fn unsealed(bytes: &[u8]) -> Option<&[u8]> {
    let split = bytes.len().checked_sub(SEAL_LEN)?;
    let (body, seal) = bytes.split_at(split);
    let fields = std::str::from_utf8(seal.strip_prefix(SEAL_START)?.strip_suffix(b"\n")?).ok()?;
    let (len, hash) = fields.split_once(' ')?;
    let len = usize::from_str_radix(len, 16).ok()?;
    let hash = u64::from_str_radix(hash, 16).ok()?;
    (len == body.len() && hash == seal_hash(body)).then_some(body)
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Whether the user asked to stop: set from outside (the Ctrl-C handler),
/// polled by the executors between pieces of work. A token derived from
/// another ([`Cancel::derived`]) is set when its parent is or when its own
/// flag is: side-by-side jobs stop each other on an error with it.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Vec<Arc<AtomicBool>>);

impl Cancel {
    /// Never set: library use and tests.
    pub fn never() -> Self {
        Cancel(Vec::new())
    }

    /// Set when `flag` is.
    pub fn from_flag(flag: Arc<AtomicBool>) -> Self {
        Cancel(vec![flag])
    }

    /// A token set when this one is or when the returned flag is.
    pub fn derived(&self) -> (Cancel, Arc<AtomicBool>) {
        let own = Arc::new(AtomicBool::new(false));
        let mut flags = self.0.clone();
        flags.push(own.clone());
        (Cancel(flags), own)
    }

    /// Whether the user asked to stop (or a derived token's own flag is set).
    pub fn is_set(&self) -> bool {
        self.0.iter().any(|c| c.load(Ordering::Relaxed))
    }
}

/// Where completed work is kept (nowhere, for library use and short jobs).
#[derive(Debug, Clone, Default)]
pub struct Store {
    dir: Option<PathBuf>,
}

fn io_error(path: &Path, e: impl Display) -> StoreError {
    StoreError {
        path: path.display().to_string(),
        detail: e.to_string(),
    }
}

impl Store {
    /// Nothing kept.
    pub fn none() -> Self {
        Self::default()
    }

    /// Keep work in `out/.checkpoint`. A fresh run (`resume` false) clears
    /// what an earlier run left; a resumed one checks the stamp and reuses it.
    pub fn open(out: &Path, stamp: &str, resume: bool) -> Result<Self, StoreError> {
        let dir = out.join(FOLDER);
        let stamp_file = dir.join(STAMP);
        if resume {
            let refuse = |detail: &str| StoreError {
                path: dir.display().to_string(),
                detail: detail.into(),
            };
            match read_sealed(&stamp_file) {
                Some(s) if s == stamp.as_bytes() => {}
                Some(_) => return Err(refuse("the kept work is for a different input or command; run without --resume to start over")),
                None if stamp_file.exists() => return Err(refuse("the kept work's stamp is damaged or was kept by an earlier samd-opt build (unsealed); run without --resume to start over")),
                None => return Err(refuse("no interrupted run to resume here; run without --resume")),
            }
        } else {
            if dir.exists() {
                std::fs::remove_dir_all(&dir).map_err(|e| io_error(&dir, e))?;
            }
            std::fs::create_dir_all(&dir).map_err(|e| io_error(&dir, e))?;
            write(&stamp_file, stamp.as_bytes().to_vec())?;
        }
        Ok(Store { dir: Some(dir) })
    }

    /// The folder, when work is kept.
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// Pieces of work kept so far (records, not the float series beside them).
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

    fn path(&self, key: &impl Display, ext: &str) -> Option<PathBuf> {
        self.dir.as_ref().map(|d| d.join(format!("{key}.{ext}")))
    }

    /// A kept record, if there is a whole one.
    pub fn load<T: DeserializeOwned>(&self, key: &impl Display) -> Option<T> {
        let bytes = read_sealed(&self.path(key, "toml")?)?;
        toml::from_str(std::str::from_utf8(&bytes).ok()?).ok()
    }

    /// Whether a whole record of `key` is kept, without parsing it.
    pub fn keeps(&self, key: &impl Display) -> bool {
        self.path(key, "toml")
            .is_some_and(|p| read_sealed(&p).is_some())
    }

    /// Keep a record.
    pub fn save<T: Serialize>(&self, key: &impl Display, value: &T) -> Result<(), StoreError> {
        let Some(path) = self.path(key, "toml") else {
            return Ok(());
        };
        let text = toml::to_string(value).map_err(|e| io_error(&path, e))?;
        write(&path, text.into_bytes())
    }

    /// Kept float series, if whole.
    pub fn load_f64s(&self, key: &impl Display) -> Option<Vec<f64>> {
        let bytes = read_sealed(&self.path(key, "bin")?)?;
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
    pub fn save_f64s(&self, key: &impl Display, values: &[f64]) -> Result<(), StoreError> {
        let Some(path) = self.path(key, "bin") else {
            return Ok(());
        };
        let mut bytes = Vec::with_capacity(8 * values.len() + SEAL_LEN);
        for v in values {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        write(&path, bytes)
    }

    /// The job is done and its results written: the kept work goes.
    pub fn finish(&self) -> Result<(), StoreError> {
        match &self.dir {
            Some(d) if d.exists() => std::fs::remove_dir_all(d).map_err(|e| io_error(d, e)),
            _ => Ok(()),
        }
    }
}

fn write(path: &Path, body: Vec<u8>) -> Result<(), StoreError> {
    crate::files::replace_unflushed(path, &sealed(body)).map_err(|e| io_error(path, e))
}

/// The body of the kept file at `path`, if it is there and its seal holds.
fn read_sealed(path: &Path) -> Option<Vec<u8>> {
    let mut bytes = std::fs::read(path).ok()?;
    let len = unsealed(&bytes)?.len();
    bytes.truncate(len);
    Some(bytes)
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
        // Truth: a record read back equals, bit for bit, what was saved,
        // infinities and subnormals included
        let dir = std::env::temp_dir().join(format!("samd-ckpt-{}", std::process::id()));
        let c = Store::open(&dir, "s1", false).unwrap();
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
        c.save(&"r", &r).unwrap();
        let back: R = c.load(&"r").unwrap();
        assert_eq!(back.worst, f64::NEG_INFINITY);
        for (a, b) in r.x.iter().zip(&back.x) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        c.save_f64s(&"h", &r.x).unwrap();
        assert_eq!(c.load_f64s(&"h").unwrap(), r.x);
        // a resume with another stamp is refused; with the same one it reads
        assert!(Store::open(&dir, "s2", true).is_err());
        let again = Store::open(&dir, "s1", true).unwrap();
        assert_eq!(again.load::<R>(&"r").unwrap(), r);
        assert_eq!(again.kept(), 1);
        again.finish().unwrap();
        assert!(!dir.join(FOLDER).exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    // Truth: what a crash can leave of a file written but not flushed to
    // disk (any prefix of it, an empty one included; the right length with
    // a byte changed, a block zeroed or another file's bytes in it; a
    // file of an earlier version without the seal) is never read back:
    // every such file is refused, and only the whole one is read.
    #[test]
    fn a_torn_or_changed_kept_file_is_refused() {
        let dir = std::env::temp_dir().join(format!("samd-torn-{}", std::process::id()));
        let c = Store::open(&dir, "s1", false).unwrap();
        let r = R {
            x: vec![1.5, -2.0e-300, 7.0],
            worst: 0.25,
            name: "torn".into(),
        };
        let series: Vec<f64> = (0..300).map(|i| f64::from(i) * 0.1).collect();
        c.save(&"r", &r).unwrap();
        c.save_f64s(&"h", &series).unwrap();
        let record = dir.join(FOLDER).join("r.toml");
        let history = dir.join(FOLDER).join("h.bin");
        let whole_record = std::fs::read(&record).unwrap();
        let whole_history = std::fs::read(&history).unwrap();
        let is_refused = |path: &Path, bytes: &[u8]| {
            std::fs::write(path, bytes).unwrap();
            if path == record {
                c.load::<R>(&"r").is_none() && !c.keeps(&"r")
            } else {
                c.load_f64s(&"h").is_none()
            }
        };
        for (path, whole) in [(&record, &whole_record), (&history, &whole_history)] {
            for cut in 0..whole.len() {
                assert!(is_refused(path, &whole[..cut]), "{path:?} cut at {cut}");
            }
            for at in (0..whole.len()).step_by(7) {
                let mut changed = whole.clone();
                changed[at] ^= 0x10;
                assert!(is_refused(path, &changed), "{path:?} byte {at} changed");
            }
            let mut zeroed = whole.clone();
            zeroed[..whole.len().min(512)].fill(0);
            assert!(is_refused(path, &zeroed), "{path:?} zeroed");
        }
        // another file's bytes in this one's blocks, and a file from before
        // the seals (the bare body)
        let mut mixed = whole_record.clone();
        let n = mixed.len().min(whole_history.len()) / 2;
        mixed[..n].copy_from_slice(&whole_history[..n]);
        assert!(is_refused(&record, &mixed));
        let body = toml::to_string(&r).unwrap();
        assert!(toml::from_str::<R>(&body).is_ok());
        assert!(is_refused(&record, body.as_bytes()));
        // the whole files are read back
        std::fs::write(&record, &whole_record).unwrap();
        std::fs::write(&history, &whole_history).unwrap();
        assert_eq!(c.load::<R>(&"r").unwrap(), r);
        assert!(c.keeps(&"r"));
        assert_eq!(c.load_f64s(&"h").unwrap(), series);
        // a torn stamp is no interrupted run
        std::fs::write(dir.join(FOLDER).join(STAMP), b"s1").unwrap();
        assert!(Store::open(&dir, "s1", true).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn stamps_are_fnv1a_and_separate_their_parts() {
        // Truth: the published FNV-1a 64-bit test vectors
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
        assert_ne!(stamp_of(&[b"ab", b"c"]), stamp_of(&[b"a", b"bc"]));
    }
}
