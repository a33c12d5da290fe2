//! Atomic output: write a temporary file next to the target, fsync, then rename over it, so a
//! reader (or a crash, or Ctrl-C) never sees a half-written file and an existing file is replaced
//! only by a complete one.
//!
//! Interrupts: every temporary file is listed in a process-wide registry while it exists.
//! [`abort_in_flight`] (called by the CLI's SIGINT/SIGTERM handler) removes them and blocks any
//! further rename, so an interrupted run leaves neither a temporary file nor a partial output.
//! An output whose rename had already begun is complete (rename is atomic).

use crate::IoError;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files of the writes in progress; `None` once [`abort_in_flight`] ran.
static IN_FLIGHT: Mutex<Option<Vec<PathBuf>>> = Mutex::new(Some(Vec::new()));

fn registry() -> std::sync::MutexGuard<'static, Option<Vec<PathBuf>>> {
    IN_FLIGHT.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes every temporary file of a write in progress and makes later writes fail. The
/// returned guard keeps the registry locked: hold it until the process exits so that no rename
/// completes after this call. Returns the number of files removed with the guard.
pub fn abort_in_flight() -> (usize, impl Drop) {
    let mut reg = registry();
    let files = reg.take().unwrap_or_default();
    for f in &files {
        let _ = std::fs::remove_file(f);
    }
    (files.len(), reg)
}

/// The temporary files currently registered (for tests and diagnostics).
pub fn in_flight() -> Vec<PathBuf> {
    registry().clone().unwrap_or_default()
}

/// Deregisters a temporary file when dropped (a write that failed or finished).
struct Registered(PathBuf);

impl Drop for Registered {
    fn drop(&mut self) {
        if let Some(v) = registry().as_mut() {
            v.retain(|p| p != &self.0);
        }
    }
}

/// The folder an output goes to (`.` for a bare file name).
fn target_dir(path: &Path) -> &Path {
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
    check_target(path)?;
    let dir = target_dir(path);
    let mut tmp = tempfile::Builder::new()
        .prefix(".prtbake-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| IoError::output(path, e))?;
    let registered = {
        let mut reg = registry();
        let Some(v) = reg.as_mut() else {
            return Err(IoError::output(path, "interrupted"));
        };
        v.push(tmp.path().to_path_buf());
        Registered(tmp.path().to_path_buf())
    };
    tmp.write_all(bytes).map_err(|e| IoError::output(path, e))?;
    // Temporary files are created owner-only (0600); a pipeline's outputs must be readable by the
    // next step: keep the mode of the file being replaced, else rw-r--r--.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path)
            .map(|m| m.permissions().mode() & 0o7777)
            .unwrap_or(0o644);
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(mode))
            .map_err(|e| IoError::output(path, e))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| IoError::output(path, e))?;
    // On failure the temporary file is removed when `tmp` drops.
    // Rename under the registry's lock: an interrupt either removed the temporary file before
    // (and the rename fails) or waits until the complete file is in place.
    let reg = registry();
    if reg.is_none() {
        return Err(IoError::output(path, "interrupted"));
    }
    let res = tmp
        .persist(path)
        .map(drop)
        .map_err(|e| IoError::output(path, e.error));
    drop(reg);
    drop(registered);
    res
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
        assert!(in_flight().is_empty());
    }
}
