//! The commit protocol of `prt_io::output::Transaction`: a failure at any step before the commit
//! point leaves the folder byte-identical to its state before, every step after it leaves the
//! complete new state; nothing temporary is left either way.

use prt_io::output::{in_flight, Step, Transaction};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Every file of `dir` (names and bytes), sub-folders as `/`.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                (name + "/", Vec::new())
            } else {
                (name, std::fs::read(&p).unwrap())
            }
        })
        .collect()
}

/// No temporary file of `dir` is listed (tests run in parallel and share the registry).
fn none_in_flight(dir: &Path) -> bool {
    in_flight().iter().all(|p| !p.starts_with(dir))
}

/// A previous run's state: a layer naming two textures, a report.
fn previous(dir: &Path) {
    std::fs::write(
        dir.join("out.usda"),
        "old layer: out.A.0.1111.exr out.B.0.2222.exr",
    )
    .unwrap();
    std::fs::write(dir.join("out.A.0.1111.exr"), "old A").unwrap();
    std::fs::write(dir.join("out.B.0.2222.exr"), "old B").unwrap();
    std::fs::write(dir.join("report.json"), "old report").unwrap();
    std::fs::write(dir.join("Shared.usda"), "shared, same bytes").unwrap();
}

/// Stages the new run (one texture kept by content, one new, the shared file unchanged, the
/// report, the layer last) and asks for the previous run's files to go.
fn stage_new(dir: &Path, t: &mut Transaction) -> Result<(), prt_io::IoError> {
    t.stage(&dir.join("out.A.0.1111.exr"), b"old A")?;
    t.stage(&dir.join("out.B.0.3333.exr"), b"new B")?;
    t.stage(&dir.join("Shared.usda"), b"shared, same bytes")?;
    t.stage(&dir.join("report.json"), b"new report")?;
    t.stage(
        &dir.join("out.usda"),
        b"new layer: out.A.0.1111.exr out.B.0.3333.exr",
    )?;
    for old in ["out.A.0.1111.exr", "out.B.0.2222.exr"] {
        t.remove_after_commit(dir.join(old));
    }
    Ok(())
}

/// The steps a hook sees, and a fault at step `fail` (an injected I/O error).
fn hooked(fail: Option<usize>, seen: Arc<Mutex<Vec<String>>>) -> Transaction {
    Transaction::new().with_hook(Box::new(move |s| {
        let mut v = seen.lock().unwrap();
        let name = |p: &Path| p.file_name().unwrap().to_string_lossy().into_owned();
        v.push(match s {
            Step::Write(p) => format!("write {}", name(p)),
            Step::Rename(p) => format!("rename {}", name(p)),
            Step::Remove(p) => format!("remove {}", name(p)),
            Step::Done => "done".into(),
        });
        if Some(v.len() - 1) == fail {
            return Err(std::io::Error::other("injected fault"));
        }
        Ok(())
    }))
}

#[test]
fn every_failure_before_the_commit_point_leaves_the_previous_state() {
    let d = tempfile::tempdir().unwrap();
    previous(d.path());
    let before = snapshot(d.path());
    // The complete new state, from a run without faults.
    let seen = Arc::new(Mutex::new(Vec::new()));
    let new_state = {
        let e = tempfile::tempdir().unwrap();
        previous(e.path());
        let mut t = hooked(None, seen.clone());
        stage_new(e.path(), &mut t).unwrap();
        let c = t.commit().unwrap();
        // Unchanged bytes are not rewritten; the old texture the new layer does not name goes.
        assert_eq!(c.unchanged.len(), 2, "{c:?}");
        assert_eq!(c.written.len(), 3, "{c:?}");
        assert_eq!(c.removed, vec![e.path().join("out.B.0.2222.exr")]);
        snapshot(e.path())
    };
    let steps = seen.lock().unwrap().clone();
    // 5 writes, 3 renames (the unchanged files are not renamed), 1 removal, done.
    assert_eq!(steps.len(), 10, "{steps:?}");
    assert_eq!(steps[7], "rename out.usda");
    assert!(
        new_state.contains_key("out.B.0.3333.exr") && !new_state.contains_key("out.B.0.2222.exr")
    );
    for (fail, step) in steps.iter().enumerate() {
        let e = tempfile::tempdir().unwrap();
        previous(e.path());
        let mut t = hooked(Some(fail), Arc::new(Mutex::new(Vec::new())));
        let res = stage_new(e.path(), &mut t).and_then(|()| t.commit().map(drop));
        let after = snapshot(e.path());
        if fail <= 7 {
            // Up to and including the layer's rename: an error, and the previous state.
            assert!(res.is_err(), "fault at {step}");
            assert_eq!(after, before, "fault at {step}");
        } else if step.starts_with("remove") {
            // Past the commit point: the new state, with the old file left over.
            assert!(res.is_ok());
            let mut expect = new_state.clone();
            expect.insert("out.B.0.2222.exr".into(), b"old B".to_vec());
            assert_eq!(after, expect);
        } else {
            assert_eq!(after, new_state, "fault at {step}");
        }
        assert!(none_in_flight(e.path()));
    }
}

#[test]
fn a_folder_in_the_way_of_one_file_restores_every_replaced_file() {
    let d = tempfile::tempdir().unwrap();
    previous(d.path());
    std::fs::create_dir(d.path().join("out.B.0.3333.exr")).unwrap();
    let before = snapshot(d.path());
    let mut t = Transaction::new();
    // The report is renamed first, then the folder in the way fails the texture.
    t.stage(&d.path().join("report.json"), b"new report")
        .unwrap();
    let blocked: PathBuf = d.path().join("out.B.0.3333.exr");
    let e = t.stage(&blocked, b"new B").unwrap_err();
    assert!(e.to_string().contains("is a directory"), "{e}");
    drop(t);
    assert_eq!(snapshot(d.path()), before);
    // Between staging and commit (a folder created meanwhile): undone at the commit.
    std::fs::remove_dir(&blocked).unwrap();
    let mut before = snapshot(d.path());
    let mut t = Transaction::new();
    t.stage(&d.path().join("report.json"), b"new report")
        .unwrap();
    t.stage(&blocked, b"new B").unwrap();
    t.stage(&d.path().join("out.usda"), b"new layer").unwrap();
    std::fs::create_dir(&blocked).unwrap();
    before.insert("out.B.0.3333.exr/".into(), Vec::new());
    // The report was renamed before the folder failed the texture: it is back, as is the rest.
    assert!(t.commit().is_err());
    assert_eq!(snapshot(d.path()), before);
    assert!(none_in_flight(d.path()));
}

#[test]
fn two_outputs_that_are_one_file_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let mut t = Transaction::new();
    t.stage(&d.path().join("a.json"), b"1").unwrap();
    let sub = d.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let e = t.stage(&sub.join("../a.json"), b"2").unwrap_err();
    assert!(e.to_string().contains("one file"), "{e}");
    drop(t);
    // Nothing was committed.
    assert_eq!(snapshot(d.path()).len(), 1);
}
