//! Global `--json` (one JSON object per stderr line; `project`'s coefficients as JSON on stdout)
//! and `--quiet` (errors only), and every subcommand's `--help` (examples, exit codes).

use prt_test_support::cli::{broken, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

/// Every stderr line as a JSON object with string `level`, `event` and `message`.
fn json_lines(stderr: &[u8]) -> Vec<serde_json::Value> {
    let text = String::from_utf8_lossy(stderr);
    text.lines()
        .map(|l| {
            let v: serde_json::Value =
                serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"));
            for k in ["level", "event", "message"] {
                assert!(v[k].is_string(), "no string '{k}' in {l}");
            }
            v
        })
        .collect()
}

#[test]
fn bake_json_logs_plan_progress_report_wrote() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("o.json");
    let o = PRTBAKE
        .cmd()
        .args(["--json", "bake"])
        .arg(broken("good.off"))
        .arg("--probe")
        .arg(broken("good.exr"))
        .args(["--bands", "2", "--samples", "16", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lines = json_lines(&o.stderr);
    let events: Vec<&str> = lines.iter().map(|v| v["event"].as_str().unwrap()).collect();
    for e in ["plan", "progress", "report", "wrote"] {
        assert!(events.contains(&e), "no '{e}' event in {events:?}");
    }
    let plan = lines.iter().find(|v| v["event"] == "plan").unwrap();
    assert_eq!(plan["plan"]["bands"], 2, "{plan}");
    for p in lines.iter().filter(|v| v["event"] == "progress") {
        assert!(
            p["done"].as_u64().unwrap() <= p["total"].as_u64().unwrap() && p["phase"].is_string(),
            "{p}"
        );
    }
    let wrote = lines.iter().find(|v| v["event"] == "wrote").unwrap();
    assert_eq!(wrote["file"], out.display().to_string());
    // Nothing on stdout for bake: the result is the file.
    assert!(o.stdout.is_empty());
}

#[test]
fn json_error_line_carries_exit_code_and_file() {
    let d = tempfile::tempdir().unwrap();
    let nan = broken("nan_vertex.obj");
    for quiet in [false, true] {
        let mut c = PRTBAKE.cmd();
        c.arg("--json");
        if quiet {
            c.arg("--quiet");
        }
        let o = c
            .arg("bake")
            .arg(&nan)
            .arg("--probe")
            .arg(broken("good.exr"))
            .arg("-o")
            .arg(d.path().join("o.usda"))
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(4));
        let lines = json_lines(&o.stderr);
        let last = lines.last().unwrap();
        assert_eq!(
            (last["level"].as_str(), last["event"].as_str()),
            (Some("error"), Some("error")),
            "{last}"
        );
        assert_eq!(last["exit_code"], 4);
        assert_eq!(last["file"], nan.display().to_string());
        assert!(
            last["message"].as_str().unwrap().contains("non-finite"),
            "{last}"
        );
        if quiet {
            assert_eq!(lines.len(), 1, "--quiet keeps the error line only");
        }
    }
    // A usage error (clap) is a JSON line with exit code 2 as well.
    let o = PRTBAKE
        .cmd()
        .args(["--json", "bake", "--no-such-flag"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let lines = json_lines(&o.stderr);
    assert_eq!(lines.last().unwrap()["exit_code"], 2);
}

#[test]
fn project_json_keeps_coefficients_on_stdout() {
    // The flag moved to the global level; `project P --bands 3 --json` keeps its meaning.
    let o = PRTBAKE
        .cmd()
        .arg("project")
        .arg(broken("good.exr"))
        .args(["--bands", "3", "--json"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = v["coefficients"].as_array().unwrap();
    assert_eq!(c.len(), 9);
    // A white probe of radiance 1: L_00 = sqrt(4 pi) (= integral of y_00), up to the lat-long
    // quadrature of an 8x4 image, which integrates constants exactly (solid angles sum to 4 pi).
    let l00 = c[0]["rgb"][0].as_f64().unwrap();
    assert!(
        (l00 - (4.0 * std::f64::consts::PI).sqrt()).abs() < 1e-9,
        "{l00}"
    );
    json_lines(&o.stderr);
}

#[test]
fn quiet_success_prints_nothing_on_stderr() {
    let d = tempfile::tempdir().unwrap();
    let o = PRTBAKE
        .cmd()
        .args(["bake", "-q"])
        .arg(broken("good.off"))
        .arg("--probe")
        .arg(broken("good.exr"))
        .args(["--bands", "2", "--samples", "16", "-o"])
        .arg(d.path().join("o.usda"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(
        o.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn every_subcommand_help_has_examples_and_exit_codes() {
    for sub in [
        &["project"][..],
        &["bake"],
        &["plot"],
        &["plot", "kernel"],
        &["plot", "basis"],
        &["converge"],
        &["bench-bake"],
        &["demo"],
    ] {
        let o = PRTBAKE.cmd().args(sub).arg("--help").output().unwrap();
        assert_eq!(o.status.code(), Some(0));
        let h = String::from_utf8_lossy(&o.stdout);
        assert!(h.contains("Example"), "{sub:?} --help has no example");
        assert!(
            h.contains("Exit codes: 0 ok") && h.contains("130 interrupted"),
            "{sub:?} --help has no exit codes"
        );
        assert!(
            h.contains("--json") && h.contains("--quiet"),
            "{sub:?} --help lacks the global flags"
        );
    }
}
