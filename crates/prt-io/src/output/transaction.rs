//! Every output of a run as one transaction: the previous state of the folder, or the complete
//! new one, never a mix.
//!
//! Protocol:
//! 1. [`Transaction::stage`] writes each new file to a temporary file beside its target (fsynced,
//!    listed in the interrupt registry). A target that already holds exactly these bytes is left
//!    untouched. Nothing visible changes: any failure or signal here leaves the folder as it
//!    was (the temporary files are removed).
//! 2. [`Transaction::commit`] renames the staged files into place in staging order; callers stage
//!    the file that names the others (the USD layer) last, so its rename is the commit point.
//!    Files that replace an existing file keep a hard link (else a copy) of the old one until the
//!    commit point, and every failure before it undoes what was renamed: the old files come
//!    back, the new names go. The registry stays locked for the whole commit, so a signal waits
//!    until the commit is complete (then the process exits with the new state in place).
//! 3. After the commit point, the previous run's files that the new state no longer names
//!    ([`Transaction::remove_after_commit`]) are removed. A removal that fails is reported in
//!    [`Committed::left`]: the commit stands, the file is an unreferenced leftover.
//!
//! Texture files are named by their content ([`crate::texture::transfer_files`]), so a new bake
//! never renames over a file the previous layer names: what step 2 replaces in place is only the
//! layer, the report and files of fixed names whose bytes changed.

use super::registry::{self, Guard};
use super::same_file::same_file;
use super::{check_target, target_dir};
use crate::IoError;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use tempfile::TempPath;

/// One file operation of a transaction, as its hook sees it before doing it.
#[derive(Debug, Clone, Copy)]
pub enum Step<'a> {
    /// A staged file's bytes go to its temporary file (before the commit).
    Write(&'a Path),
    /// The commit renames a staged file into place.
    Rename(&'a Path),
    /// After the commit point: a previous run's file is removed.
    Remove(&'a Path),
    /// The commit is over and the interrupt registry unlocked.
    Done,
}

/// Called before every [`Step`]; an error fails that step as an I/O error would (fault
/// injection in the tests of the protocol).
pub type Hook = Box<dyn FnMut(Step<'_>) -> std::io::Result<()> + Send>;

/// A set of outputs written as one (module docs).
#[derive(Default)]
pub struct Transaction {
    staged: Vec<Staged>,
    obsolete: Vec<PathBuf>,
    hook: Option<Hook>,
}

/// A file of the transaction.
struct Staged {
    target: PathBuf,
    /// The new bytes, not yet in place; `None` when the target already holds them (or, during
    /// the commit, once renamed).
    tmp: Option<TempPath>,
}

impl Drop for Staged {
    fn drop(&mut self) {
        // Not committed: unlist it (the TempPath removes the file).
        if let Some(t) = &self.tmp {
            registry::deregister_in(&mut registry::lock(), t);
        }
    }
}

/// What a commit did.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Committed {
    /// Files renamed into place, in order.
    pub written: Vec<PathBuf>,
    /// Files that already held their bytes (untouched).
    pub unchanged: Vec<PathBuf>,
    /// Previous files removed after the commit point.
    pub removed: Vec<PathBuf>,
    /// Previous files that could not be removed, with the reason (the commit stands).
    pub left: Vec<(PathBuf, String)>,
}

/// How a placed file is undone before the commit point.
enum Undo {
    /// The target did not exist: remove it.
    Created(PathBuf),
    /// The target existed: its old bytes are at the backup.
    Replaced(PathBuf, TempPath),
}

impl Transaction {
    pub fn new() -> Self {
        Self::default()
    }

    /// Calls `hook` before every step (fault injection).
    pub fn with_hook(mut self, hook: Hook) -> Self {
        self.hook = Some(hook);
        self
    }

    fn call(&mut self, step: Step<'_>, path: &Path) -> Result<(), IoError> {
        match self.hook.as_mut() {
            Some(h) => h(step).map_err(|e| IoError::output(path, e)),
            None => Ok(()),
        }
    }

    /// The targets staged so far, in commit order.
    pub fn targets(&self) -> impl Iterator<Item = &Path> {
        self.staged.iter().map(|s| s.target.as_path())
    }

    /// Writes `bytes` for `target` to a temporary file beside it (step 1 of the module docs).
    /// Errors: the target is a folder or its folder is missing, another staged output is the same
    /// file, the write fails (disk full), or the run was interrupted.
    pub fn stage(&mut self, target: &Path, bytes: &[u8]) -> Result<(), IoError> {
        check_target(target)?;
        if let Some(s) = self.staged.iter().find(|s| same_file(&s.target, target)) {
            return Err(IoError::output(
                target,
                format!(
                    "two outputs of this run are one file ({})",
                    s.target.display()
                ),
            ));
        }
        self.call(Step::Write(target), target)?;
        let tmp = if holds(target, bytes) {
            None
        } else {
            Some(write_temporary(target, bytes)?)
        };
        self.staged.push(Staged {
            target: target.to_path_buf(),
            tmp,
        });
        Ok(())
    }

    /// Removes `path` once the commit point has passed, unless the new state names it.
    pub fn remove_after_commit(&mut self, path: PathBuf) {
        self.obsolete.push(path);
    }

    /// Renames every staged file into place, the last one being the commit point, then removes
    /// the previous run's files (module docs). On error nothing of the transaction is left and
    /// every replaced file is back.
    pub fn commit(mut self) -> Result<Committed, IoError> {
        let mut staged = std::mem::take(&mut self.staged);
        let mut reg = registry::lock();
        let mut done = Committed::default();
        let placed = match reg.as_ref() {
            None => Err(IoError::output(
                staged.last().map_or(Path::new("."), |s| s.target.as_path()),
                "interrupted",
            )),
            Some(_) => self.place_all(&mut staged, &mut reg, &mut done),
        };
        // Whatever was not placed is unlisted here, under the lock this thread holds.
        for s in &mut staged {
            if let Some(t) = s.tmp.take() {
                registry::deregister_in(&mut reg, &t);
            }
        }
        if let Err(e) = placed {
            drop(reg);
            return Err(e);
        }
        self.remove_obsolete(&mut done);
        if let Some(s) = reg.as_mut() {
            s.commits += 1;
        }
        drop(reg);
        let _ = self.call(Step::Done, Path::new("."));
        Ok(done)
    }

    /// Step 2: places every staged file; on failure undoes the ones placed.
    fn place_all(
        &mut self,
        staged: &mut [Staged],
        reg: &mut Guard,
        done: &mut Committed,
    ) -> Result<(), IoError> {
        let mut undo = Vec::new();
        for s in staged.iter_mut() {
            let Some(tmp) = s.tmp.take() else {
                done.unchanged.push(s.target.clone());
                continue;
            };
            registry::deregister_in(reg, &tmp);
            match self.place(&s.target, tmp) {
                Ok(u) => {
                    undo.push(u);
                    done.written.push(s.target.clone());
                }
                Err(e) => {
                    rollback(undo);
                    return Err(e);
                }
            }
        }
        // Past the commit point: the backups go when `undo` drops.
        Ok(())
    }

    /// Renames `tmp` to `target`, keeping the old file's bytes for an undo.
    fn place(&mut self, target: &Path, tmp: TempPath) -> Result<Undo, IoError> {
        self.call(Step::Rename(target), target)?;
        let backup = match std::fs::symlink_metadata(target) {
            Ok(m) if m.is_dir() => return Err(IoError::output(target, "the path is a directory")),
            Ok(_) => Some(backup(target).map_err(|e| IoError::output(target, e))?),
            Err(_) => None,
        };
        tmp.persist(target)
            .map_err(|e| IoError::output(target, e.error))?;
        Ok(match backup {
            Some(b) => Undo::Replaced(target.to_path_buf(), b),
            None => Undo::Created(target.to_path_buf()),
        })
    }

    /// Step 3: removes the previous files the new state does not name.
    fn remove_obsolete(&mut self, done: &mut Committed) {
        for p in std::mem::take(&mut self.obsolete) {
            let kept = done
                .written
                .iter()
                .chain(&done.unchanged)
                .any(|t| same_file(t, &p));
            if kept || !p.exists() {
                continue;
            }
            let res = self
                .call(Step::Remove(&p), &p)
                .and_then(|()| std::fs::remove_file(&p).map_err(|e| IoError::output(&p, e)));
            match res {
                Ok(()) => done.removed.push(p),
                Err(e) => done.left.push((p, e.to_string())),
            }
        }
    }
}

/// Undoes placed files, newest first.
fn rollback(undo: Vec<Undo>) {
    for u in undo.into_iter().rev() {
        match u {
            Undo::Created(t) => {
                let _ = std::fs::remove_file(&t);
            }
            Undo::Replaced(t, b) => {
                let _ = b.persist(&t);
            }
        }
    }
}

/// A second name for `target`'s current bytes beside it: a hard link, else a copy.
fn backup(target: &Path) -> std::io::Result<TempPath> {
    let mut b = tempfile::Builder::new();
    b.prefix(".prtbake-").suffix(".bak");
    let dir = target_dir(target);
    match b.make_in(dir, |p| std::fs::hard_link(target, p)) {
        Ok(f) => Ok(f.into_temp_path()),
        Err(_) => b
            .make_in(dir, |p| std::fs::copy(target, p).map(drop))
            .map(|f| f.into_temp_path()),
    }
}

/// True when `target` is a file holding exactly `bytes`.
fn holds(target: &Path, bytes: &[u8]) -> bool {
    let Ok(m) = std::fs::metadata(target) else {
        return false;
    };
    if !m.is_file() || m.len() != bytes.len() as u64 {
        return false;
    }
    let Ok(mut f) = std::fs::File::open(target) else {
        return false;
    };
    let mut buf = vec![0u8; 1 << 16];
    let mut at = 0;
    loop {
        match f.read(&mut buf) {
            Ok(0) => return at == bytes.len(),
            Ok(n) if at + n <= bytes.len() && buf[..n] == bytes[at..at + n] => at += n,
            _ => return false,
        }
    }
}

/// Writes `bytes` to a new registered temporary file beside `target`, fsynced, with the mode of
/// the file it will replace (else rw-r--r--: temporary files are created owner-only, and a
/// pipeline's outputs must be readable by the next step).
fn write_temporary(target: &Path, bytes: &[u8]) -> Result<TempPath, IoError> {
    let err = |e: std::io::Error| IoError::output(target, e);
    let mut tmp = tempfile::Builder::new()
        .prefix(".prtbake-")
        .suffix(".tmp")
        .tempfile_in(target_dir(target))
        .map_err(err)?;
    if !registry::register(tmp.path()) {
        return Err(IoError::output(target, "interrupted"));
    }
    // From here the file is listed: unlist it whatever happens next.
    let written = (|| {
        tmp.write_all(bytes)?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(target)
                .map(|m| m.permissions().mode() & 0o7777)
                .unwrap_or(0o644);
            tmp.as_file()
                .set_permissions(std::fs::Permissions::from_mode(mode))?;
        }
        tmp.as_file().sync_all()
    })();
    let path = tmp.into_temp_path();
    match written {
        Ok(()) => Ok(path),
        Err(e) => {
            registry::deregister_in(&mut registry::lock(), &path);
            Err(err(e))
        }
    }
}
