//! Ctrl-C (SIGINT) and SIGTERM (Slurm) during a long bake: exit 130 with a message, no output,
//! no temporary file, an existing output unchanged.
#![cfg(unix)]

use prt_test_support::cli::{asset, broken, listing, Bin};
use std::io::BufRead;
use std::process::{Command, Stdio};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

#[test]
fn interrupted_bake_leaves_nothing_behind() {
    for signal in ["INT", "TERM"] {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("cow_prt.usda");
        let previous = b"#usda 1.0\n# an earlier bake, must survive\n";
        std::fs::write(&out, previous).unwrap();
        // A bake of minutes (2904 points x 2^17 samples, interreflected), interrupted as soon as
        // its plan is logged: the signal arrives while the bake runs, whatever the machine speed.
        let mut child = PRTBAKE
            .cmd()
            .args(["--json", "bake"])
            .arg(asset("meshes/cow.off"))
            .arg("--probe")
            .arg(broken("good.exr"))
            .args(["--bands", "3", "--samples", "131072", "-o"])
            .arg(&out)
            .arg("--report")
            .arg(d.path().join("report.json"))
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut lines = std::io::BufReader::new(child.stderr.take().unwrap()).lines();
        let mut seen = Vec::new();
        for l in lines.by_ref() {
            let l = l.unwrap();
            let started = l.contains("\"event\":\"plan\"");
            seen.push(l);
            if started {
                break;
            }
        }
        assert!(
            seen.last().is_some_and(|l| l.contains("\"plan\"")),
            "the bake did not start: {seen:?}"
        );
        let st = Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(child.id().to_string())
            .status()
            .unwrap();
        assert!(st.success());
        let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
        let status = child.wait().unwrap();
        assert_eq!(status.code(), Some(130), "SIG{signal}: {rest:?}");
        let last: serde_json::Value =
            serde_json::from_str(rest.last().expect("an interrupted line")).unwrap();
        assert_eq!(last["event"], "interrupted");
        assert_eq!(last["exit_code"], 130);
        // Only the earlier output, byte-identical: no report, no temporary file.
        assert_eq!(listing(d.path()), ["cow_prt.usda"], "SIG{signal}");
        assert_eq!(std::fs::read(&out).unwrap(), previous);
    }
}
