//! Outputs: every file a run writes reaches the disk whole or not at all.
//!
//! - [`Transaction`] (`transaction.rs`): the outputs of one run (a USD layer and the files it
//!   names, a report) staged to temporary files and committed together, the layer last; a
//!   failure or a signal before the commit point leaves the folder as it was.
//! - [`write_atomic`]: one file as a transaction of one (temporary file beside the target,
//!   fsync, rename), so a reader, a crash or Ctrl-C never sees a half-written file.
//! - `registry.rs`: the temporary files in existence, which the interrupt handler removes
//!   ([`abort_in_flight`]).
//! - [`same_file`] (`same_file.rs`): whether two paths are one file, to refuse an output that is
//!   an input of the run, or two outputs that are one file ([`check_distinct`]).

mod registry;
mod same_file;
mod transaction;

pub use registry::{abort_in_flight, in_flight, Aborted};
pub use same_file::{check_distinct, same_file, Role};
pub use transaction::{Committed, Hook, Step, Transaction};

use crate::IoError;
use std::path::Path;

/// The folder an output goes to (`.` for a bare file name).
pub fn target_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Checks that [`write_atomic`] can place a file at `path`: it is not a directory and its folder
/// exists. Commands call it before any work, so a bad output fails at once, not after a bake.
pub fn check_target(path: &Path) -> Result<(), IoError> {
    if path.is_dir() {
        return Err(IoError::output(path, "the path is a directory"));
    }
    let dir = target_dir(path);
    if !dir.is_dir() {
        return Err(IoError::output(
            path,
            format!("folder {} does not exist", dir.display()),
        ));
    }
    Ok(())
}

/// Writes `bytes` to `path` atomically. The target's folder must exist; a target that is a
/// directory is an error (and is left untouched).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let mut t = Transaction::new();
    t.stage(path, bytes)?;
    t.commit().map(drop)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_whole_file_and_rejects_directories() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.json");
        write_atomic(&p, b"first").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            // New outputs are world-readable, replaced ones keep their mode.
            assert_eq!(
                std::fs::metadata(&p).unwrap().permissions().mode() & 0o777,
                0o644
            );
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o640)).unwrap();
        }
        write_atomic(&p, b"second").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            assert_eq!(
                std::fs::metadata(&p).unwrap().permissions().mode() & 0o777,
                0o640
            );
        }
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let e = write_atomic(dir.path(), b"x").unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        let e = write_atomic(&dir.path().join("missing/out.json"), b"x").unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        // Only the one output is left: no temporaries, nothing registered.
        let n = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(n, 1);
        // (Other tests run in parallel and share the registry: only this folder's count.)
        assert!(in_flight().iter().all(|f| !f.starts_with(dir.path())));
    }
}
