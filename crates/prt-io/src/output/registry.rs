//! The process-wide registry of temporary files that exist while outputs are written, and the
//! interrupt that empties it.
//!
//! Every temporary file of a write in progress is listed here while it exists. [`abort_in_flight`]
//! (called by the CLI's SIGINT/SIGTERM handler) removes them and blocks any further write or
//! commit. A commit ([`super::Transaction::commit`]) runs with the registry locked, so an
//! interrupt either comes before it (and nothing of the run is left) or waits until every file of
//! the commit is in place.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// What the registry holds: `None` once [`abort_in_flight`] ran.
pub(super) struct State {
    /// Temporary files of writes not yet committed.
    pub(super) files: Vec<PathBuf>,
    /// Commits completed by this process (the interrupt handler says whether outputs were
    /// already complete).
    pub(super) commits: usize,
}

static IN_FLIGHT: Mutex<Option<State>> = Mutex::new(Some(State {
    files: Vec::new(),
    commits: 0,
}));

pub(super) type Guard = MutexGuard<'static, Option<State>>;

pub(super) fn lock() -> Guard {
    IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner())
}

/// What [`abort_in_flight`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Aborted {
    /// Temporary files removed.
    pub removed: usize,
    /// Commits that had completed before the interrupt (their outputs are whole and stay).
    pub commits: usize,
}

/// Removes every temporary file of a write in progress and makes later writes and commits fail.
/// Waits for a commit in progress to finish. The returned guard keeps the registry locked: hold
/// it until the process exits so that nothing is renamed after this call.
pub fn abort_in_flight() -> (Aborted, impl Drop) {
    let mut reg = lock();
    let state = reg.take();
    let (files, commits) = state.map(|s| (s.files, s.commits)).unwrap_or_default();
    for f in &files {
        let _ = std::fs::remove_file(f);
    }
    let aborted = Aborted {
        removed: files.len(),
        commits,
    };
    (aborted, reg)
}

/// The temporary files currently registered (for tests and diagnostics).
pub fn in_flight() -> Vec<PathBuf> {
    lock().as_ref().map(|s| s.files.clone()).unwrap_or_default()
}

/// Lists `path`; false once interrupted.
pub(super) fn register(path: &Path) -> bool {
    match lock().as_mut() {
        Some(s) => {
            s.files.push(path.to_path_buf());
            true
        }
        None => false,
    }
}

/// Unlists `path` (under a lock the caller already holds, or taking it).
pub(super) fn deregister_in(reg: &mut Guard, path: &Path) {
    if let Some(s) = reg.as_mut() {
        s.files.retain(|p| p != path);
    }
}
