//! Progress: the study tells an [`Observer`] when each stage starts and how
//! far a long stage is; the binary shows it, the library prints nothing.

use std::sync::atomic::{AtomicUsize, Ordering};

/// Told when each stage of a study starts and how far it is.
pub trait Observer: Sync {
    /// A stage begins.
    fn stage(&self, name: &str);
    /// Within a stage, `done` of `total` items are finished.
    fn step(&self, _stage: &str, _done: usize, _total: usize) {}
}

/// An observer that ignores everything.
pub struct Silent;

impl Observer for Silent {
    fn stage(&self, _: &str) {}
}

/// Counts finished items of a stage whose items run in parallel, and
/// tells the observer after each, however the item ended.
pub struct Counter<'a> {
    done: AtomicUsize,
    observer: &'a dyn Observer,
    stage: &'a str,
    total: usize,
}

impl<'a> Counter<'a> {
    /// A count of `total` items of `stage`.
    pub fn new(observer: &'a dyn Observer, stage: &'a str, total: usize) -> Self {
        Counter {
            done: AtomicUsize::new(0),
            observer,
            stage,
            total,
        }
    }

    /// A guard that counts one item as finished when it is dropped.
    pub fn item(&self) -> Item<'_, 'a> {
        Item(self)
    }
}

/// One item of a [`Counter`], counted when dropped.
pub struct Item<'c, 'a>(&'c Counter<'a>);

impl Drop for Item<'_, '_> {
    fn drop(&mut self) {
        let c = self.0;
        let n = c.done.fetch_add(1, Ordering::Relaxed) + 1;
        c.observer.step(c.stage, n, c.total);
    }
}
