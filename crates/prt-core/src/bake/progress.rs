//! Progress of a running bake, reported from the worker threads as points complete.

use std::sync::atomic::{AtomicUsize, Ordering};

/// Progress of a running bake, passed to the callback of
/// [`Bake::run_with_progress`](crate::bake::Bake::run_with_progress).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progress {
    /// `"direct"` or `"glossy"`.
    pub phase: &'static str,
    /// Points of the phase finished.
    pub done: usize,
    /// Points of the phase.
    pub total: usize,
}

/// Counts one finished point of `phase` and tells `progress`.
pub(crate) fn tick(
    progress: &(dyn Fn(Progress) + Sync),
    done: &AtomicUsize,
    phase: &'static str,
    total: usize,
) {
    let done = done.fetch_add(1, Ordering::Relaxed) + 1;
    progress(Progress { phase, done, total });
}
