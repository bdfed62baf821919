//! Progress: the study tells an [`Observer`] when each stage starts and how
//! far a long stage is; the binary shows it, the library prints nothing.

use std::sync::atomic::{AtomicUsize, Ordering};

/// Told when each stage of a study starts and ends and how far it is.
/// Stages can overlap (independent stages run side by side on the same
/// threads), so each one's end is told, not inferred from the next start.
pub trait Observer: Sync {
    /// A stage begins.
    fn stage(&self, name: &str);
    /// The stage `name` begun with [`Observer::stage`] has ended. An
    /// observer not told (the default) may take a stage's end as the next
    /// one's start.
    fn stage_done(&self, _name: &str) {}
    /// Within a stage, `done` of `total` items are finished.
    fn step(&self, _stage: &str, _done: usize, _total: usize) {}
}

/// A stage told to an observer, ended when dropped (also when it ends
/// early with an error).
pub struct Stage<'a> {
    observer: &'a dyn Observer,
    name: String,
}

impl<'a> Stage<'a> {
    /// Tell `observer` that stage `name` begins.
    pub fn begin(observer: &'a dyn Observer, name: impl Into<String>) -> Self {
        let name = name.into();
        observer.stage(&name);
        Stage { observer, name }
    }

    /// The stage's name, for its counts of items.
    pub fn name(&self) -> &str {
        &self.name
    }
}

impl Drop for Stage<'_> {
    fn drop(&mut self) {
        self.observer.stage_done(&self.name);
    }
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
