//! Atomic output: write a temporary file next to the target, fsync, then rename over it, so a
//! reader (or a crash, or Ctrl-C) never sees a half-written file and an existing file is replaced
//! only by a complete one.

use crate::IoError;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically. The target's folder must exist; a target that is a
/// directory is an error (and is left untouched).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    if path.is_dir() {
        return Err(IoError::output(path, "the path is a directory"));
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(IoError::output(path, format!("folder {} does not exist", dir.display())));
    }
    let mut tmp = tempfile::Builder::new()
        .prefix(".prtbake-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| IoError::output(path, e))?;
    tmp.write_all(bytes).map_err(|e| IoError::output(path, e))?;
    // Temporary files are created owner-only (0600); a pipeline's outputs must be readable by the
    // next step: keep the mode of the file being replaced, else rw-r--r--.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path).map(|m| m.permissions().mode() & 0o7777).unwrap_or(0o644);
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(mode))
            .map_err(|e| IoError::output(path, e))?;
    }
    tmp.as_file().sync_all().map_err(|e| IoError::output(path, e))?;
    // On failure the temporary file is removed when `tmp` drops.
    tmp.persist(path).map_err(|e| IoError::output(path, e.error))?;
    Ok(())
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
            assert_eq!(std::fs::metadata(&p).unwrap().permissions().mode() & 0o777, 0o644);
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o640)).unwrap();
        }
        write_atomic(&p, b"second").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            assert_eq!(std::fs::metadata(&p).unwrap().permissions().mode() & 0o777, 0o640);
        }
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let e = write_atomic(dir.path(), b"x").unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        let e = write_atomic(&dir.path().join("missing/out.json"), b"x").unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        // Only the one output is left: no temporaries.
        let n = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(n, 1);
    }
}
