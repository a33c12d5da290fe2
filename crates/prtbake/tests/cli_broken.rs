//! The broken-input corpus (tests/fixtures/broken, manifest in its README.md, rebuilt by
//! tools/gen_broken_corpus): every row run through `project` and/or `bake` must exit with the
//! documented code, name the file and the fault on stderr, never panic, write nothing into the
//! output folder (no temporary file either) and leave an existing output byte-identical.

use std::path::Path;
use std::process::Output;

use prt_test_support::cli::{broken, listing, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

/// Rows of the markdown table whose header starts with `first`, as trimmed cells.
fn table(readme: &str, first: &str) -> Vec<Vec<String>> {
    let mut rows = Vec::new();
    let mut inside = false;
    for l in readme.lines() {
        if l.starts_with(&format!("| {first} |")) {
            inside = true;
            continue;
        }
        if inside {
            if !l.starts_with('|') {
                break;
            }
            if l.starts_with("|---") {
                continue;
            }
            rows.push(
                l.trim_matches('|')
                    .split(" | ")
                    .map(|c| c.trim().to_string())
                    .collect(),
            );
        }
    }
    rows
}

const PREVIOUS: &[u8] = b"previous output, must survive a failed run\n";

/// Runs `args` (with `OUT` standing for the output path, `REPORT` for a report path) with an
/// output that does not exist (it must not appear) or over an existing output (it must stay
/// byte-identical). Alternated over the corpus rows: each run of an OIIO-linked binary costs a
/// good part of a second.
fn run_one(args: &[&str], ext: &str, existing: bool, check: &dyn Fn(&Output, &str)) {
    {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join(format!("out.{ext}"));
        let report = d.path().join("report.json");
        if existing {
            std::fs::write(&out, PREVIOUS).unwrap();
        }
        let before = listing(d.path());
        let mut c = PRTBAKE.cmd();
        for a in args {
            match *a {
                "OUT" => c.arg(&out),
                "REPORT" => c.arg(&report),
                a => c.arg(a),
            };
        }
        let o = c.output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        check(&o, &err);
        assert_eq!(
            listing(d.path()),
            before,
            "{args:?}: files appeared in the output folder; stderr: {err}"
        );
        if existing {
            assert_eq!(
                std::fs::read(&out).unwrap(),
                PREVIOUS,
                "{args:?}: the existing output changed"
            );
        }
    }
}

#[test]
fn every_corpus_file_fails_cleanly() {
    let dir = broken("");
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let rows = table(&readme, "file");
    assert!(rows.len() >= 25, "manifest has {} rows", rows.len());
    let p = |n: &str| dir.join(n).to_string_lossy().into_owned();
    let (good_mesh, good_probe) = (p("good.off"), p("good.exr"));
    let oiio = cfg!(feature = "oiio");
    let mut runs = 0;
    for r in &rows {
        let [file, kind, fault, code, msg, msg_oiio] = r.as_slice() else {
            panic!("bad manifest row {r:?}")
        };
        let path = p(file);
        let code: i32 = code.parse().unwrap();
        let frag = if oiio && kind == "probe" {
            msg_oiio
        } else {
            msg
        };
        let check = |o: &Output, err: &str| {
            assert_eq!(
                o.status.code(),
                Some(code),
                "{file} ({fault}): stderr: {err}"
            );
            assert!(!err.contains("panicked"), "{file}: {err}");
            if code != 0 {
                assert!(
                    err.contains(file.as_str()),
                    "{file}: stderr does not name the file: {err}"
                );
                assert!(
                    err.contains(frag.as_str()),
                    "{file}: expected '{frag}' in: {err}"
                );
            }
        };
        let bake = |asset: &str, probe: &str| {
            vec![
                "bake",
                asset,
                "--probe",
                probe,
                "--bands",
                "2",
                "--samples",
                "16",
                "-o",
                "OUT",
                "--report",
                "REPORT",
            ]
            .into_iter()
            .map(str::to_string)
            .collect::<Vec<_>>()
        };
        let mut cmds: Vec<(Vec<String>, &str)> = Vec::new();
        match kind.as_str() {
            "probe" => {
                cmds.push((
                    ["project", &path, "--bands", "2", "-o", "OUT"]
                        .map(str::to_string)
                        .to_vec(),
                    "json",
                ));
                cmds.push((bake(&good_mesh, &path), "usda"));
            }
            "asset" => cmds.push((bake(&path, &good_probe), "usda")),
            "good" => continue,
            k => panic!("{file}: unknown kind {k}"),
        }
        for (args, ext) in cmds {
            let a: Vec<&str> = args.iter().map(String::as_str).collect();
            run_one(&a, ext, runs % 2 == 1, &check);
            runs += 1;
        }
    }
    assert!(runs >= 35, "{runs} runs");
    // The valid counterparts succeed: the failures above are the files' faults.
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("ok.usda");
    let o = PRTBAKE
        .cmd()
        .args([
            "bake",
            &good_mesh,
            "--probe",
            &good_probe,
            "--bands",
            "2",
            "--samples",
            "16",
            "-q",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.is_file());
}

#[test]
fn output_faults_fail_cleanly() {
    let dir = broken("");
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    let rows = table(&readme, "fault");
    let find = |key: &str| -> (i32, String) {
        let r = rows
            .iter()
            .find(|r| r[0].contains(key))
            .unwrap_or_else(|| panic!("no output row with '{key}'"));
        (r[1].parse().unwrap(), r[2].clone())
    };
    let p = |n: &str| dir.join(n).to_string_lossy().into_owned();
    let (mesh, probe) = (p("good.off"), p("good.exr"));
    let run = |out: &Path| {
        let b = PRTBAKE
            .cmd()
            .args([
                "bake",
                &mesh,
                "--probe",
                &probe,
                "--bands",
                "2",
                "--samples",
                "16",
                "-o",
            ])
            .arg(out)
            .output()
            .unwrap();
        let pr = PRTBAKE
            .cmd()
            .args(["project", &probe, "-o"])
            .arg(out.with_extension("json"))
            .output()
            .unwrap();
        [b, pr]
    };
    let expect = |o: &Output, code: i32, frag: &str, what: &str| {
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{what}: {err}");
        assert!(
            err.contains(frag) && !err.contains("panicked"),
            "{what}: expected '{frag}' in {err}"
        );
    };
    // Under a regular file: fails for root too.
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("file.txt"), b"x").unwrap();
    let (code, frag) = find("regular file");
    for o in run(&d.path().join("file.txt/x.usda")) {
        expect(&o, code, &frag, "under a file");
    }
    assert_eq!(listing(d.path()), ["file.txt"]);
    // An existing directory.
    let (code, frag) = find("existing directory");
    let sub = d.path().join("sub.usda");
    std::fs::create_dir(&sub).unwrap();
    std::fs::create_dir(d.path().join("sub.json")).unwrap();
    for o in run(&sub) {
        expect(&o, code, &frag, "a directory");
    }
    assert!(listing(&sub).is_empty());
    // A folder without write permission (root bypasses permissions: skipped when writing works).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let (code, frag) = find("permission");
        let ro = d.path().join("ro");
        std::fs::create_dir(&ro).unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o500)).unwrap();
        let probe_write = std::fs::write(ro.join("probe"), b"x").is_ok();
        if probe_write {
            eprintln!("running as root: permission case skipped");
            let _ = std::fs::remove_file(ro.join("probe"));
        } else {
            for o in run(&ro.join("x.usda")) {
                expect(&o, code, &frag, "read-only folder");
            }
            assert!(listing(&ro).is_empty());
        }
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o700)).unwrap();
    }
}
