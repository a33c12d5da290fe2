//! `output::abort_in_flight` (what the CLI's SIGINT/SIGTERM handler calls) removes the temporary
//! file of a write in progress, and that write then fails without creating its target. Its own
//! test binary: the abort is process-wide and final.

use prt_io::output::{abort_in_flight, in_flight, write_atomic};

#[test]
fn abort_removes_the_temporary_of_a_write_in_progress() {
    let d = tempfile::tempdir().unwrap();
    let target = d.path().join("big.bin");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let writer = {
        let (target, stop) = (target.clone(), stop.clone());
        std::thread::spawn(move || {
            // Writes until one fails (the abort). Each write of 64 MiB (with its fsync) takes tens
            // of milliseconds, against the microseconds between `in_flight` and the abort below,
            // so the abort finds the write still registered.
            let buf = vec![7u8; 64 << 20];
            loop {
                let r = write_atomic(&target, &buf);
                if r.is_err() || stop.load(std::sync::atomic::Ordering::SeqCst) {
                    return r;
                }
                std::fs::remove_file(&target).unwrap();
            }
        })
    };
    let tmp = loop {
        if let Some(p) = in_flight().first().cloned() {
            break p;
        }
        std::thread::yield_now();
    };
    let (aborted, lock) = abort_in_flight();
    assert!(aborted.removed >= 1);
    // The registered temporary (it may have been renamed just before the abort took the lock, in
    // which case the target is complete; then the next write fails).
    assert!(!tmp.exists(), "{} left behind", tmp.display());
    drop(lock);
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let r = writer.join().unwrap();
    let e = r
        .expect_err("a write after the abort must fail")
        .to_string();
    assert!(e.contains("interrupted"), "{e}");
    // No temporary left; the target either absent or a complete earlier write.
    for f in std::fs::read_dir(d.path()).unwrap() {
        let f = f.unwrap();
        assert_eq!(f.file_name(), "big.bin", "unexpected {:?}", f.file_name());
        assert_eq!(f.metadata().unwrap().len(), 64 << 20);
    }
    assert!(in_flight().is_empty());
    assert!(write_atomic(&d.path().join("later.txt"), b"x").is_err());
    assert!(!d.path().join("later.txt").exists());
}
