//! A bake's outputs as one transaction (issue: a failed, interrupted or repeated bake never
//! damages what is on disk): fault injection at every file operation of a texture bake, outputs
//! that are inputs, texture names that collided, a merge to JSON of texture shards, a rebake
//! over the same output.
#![cfg(unix)]

use prt_test_support::cli::{ok, write_exr, Bin};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

/// Two quads with UVs, `/World/A_B` and `/World/A/B` (whose texture names collided when `/`
/// became `_`), the second above the first so that their transfer differs.
const SCENE: &str = r#"#usda 1.0
(
    defaultPrim = "World"
    upAxis = "Z"
)

def Xform "World"
{
    def Mesh "A_B"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "vertex"
        )
    }

    def Xform "A"
    {
        def Mesh "B"
        {
            int[] faceVertexCounts = [4]
            int[] faceVertexIndices = [0, 3, 2, 1]
            point3f[] points = [(-0.3, -0.3, 0.5), (0.3, -0.3, 0.5), (0.3, 0.3, 0.5), (-0.3, 0.3, 0.5)]
            texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
                interpolation = "vertex"
            )
        }
    }
}
"#;

/// Every file of `dir` with its bytes; of the layer and the report, the bytes that do not depend
/// on the clock (the layer's `prtbake:seconds` and `prtbake:report` lines, the report's plan),
/// so that two runs of one bake compare equal.
fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let bytes = if p.is_dir() {
                Vec::new()
            } else {
                timeless(&name, std::fs::read(&p).unwrap())
            };
            (name, bytes)
        })
        .collect()
}

fn timeless(name: &str, bytes: Vec<u8>) -> Vec<u8> {
    match name {
        "out.usda" => String::from_utf8(bytes)
            .unwrap()
            .lines()
            .filter(|l| !l.contains("\"prtbake:seconds\"") && !l.contains("\"prtbake:report\""))
            .collect::<Vec<_>>()
            .join("\n")
            .into_bytes(),
        "report.json" => {
            let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            v["plan"].to_string().into_bytes()
        }
        _ => bytes,
    }
}

/// A folder with the scene and a white probe.
fn setup() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("scene.usda");
    std::fs::write(&scene, SCENE).unwrap();
    let probe = d.path().join("white.exr");
    write_exr(&probe, 64, 32, |_, _| [1.0; 3]);
    (d, scene, probe)
}

/// `prtbake --json bake scene --probe white.exr FLAGS -o out.usda --report report.json` in `dir`
/// (relative paths, so that copies of the folder bake the same bytes), with `env`.
fn bake(dir: &Path, flags: &[&str], env: Option<&str>) -> std::process::Output {
    let mut c = PRTBAKE.cmd();
    c.current_dir(dir)
        .args(["--json", "bake", "scene.usda", "--probe", "white.exr"])
        .args(["--samples", "16", "--texture-size", "8"])
        .args(flags)
        .args(["-o", "out.usda", "--report", "report.json"]);
    if let Some(v) = env {
        c.env("PRTBAKE_FAULT_INJECT", v);
    }
    c.output().unwrap()
}

/// A fresh copy of the folder `dir`.
fn copy(dir: &Path) -> tempfile::TempDir {
    let d = tempfile::tempdir().unwrap();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, d.path().join(p.file_name().unwrap())).unwrap();
    }
    d
}

#[test]
fn a_fault_at_any_step_leaves_the_previous_bake_or_the_complete_new_one() {
    let (fresh_dir, _, _) = setup();
    // The previous state: a 3-band bake in place (and, separately, a folder with no bake yet).
    let fresh = snapshot(fresh_dir.path());
    let d = copy(fresh_dir.path());
    ok(bake(d.path(), &["--bands", "3"], None));
    let previous = snapshot(d.path());
    // The complete new state: the 2-band rebake without faults.
    let e = copy(d.path());
    let o = ok(bake(e.path(), &["--bands", "2"], None));
    let new_state = snapshot(e.path());
    let log = String::from_utf8_lossy(&o.stderr);
    // Every 3-band texture went: none of them has the 2-band bytes.
    let removed = log.matches("\"event\":\"removed\"").count();
    assert!(removed >= 4, "{log}");
    assert!(previous
        .keys()
        .filter(|k| k.ends_with(".exr") && k.starts_with("out."))
        .all(|k| !new_state.contains_key(k)));
    assert!(new_state.keys().all(|k| !k.starts_with(".prtbake-")));
    let starts = [
        (d.path(), &previous, "a previous bake"),
        (fresh_dir.path(), &fresh, "no bake"),
    ];
    // The run's files: the layer, the report, the shader definition, the MaterialX library, two
    // files per prim.
    let outputs = new_state.len() - fresh.len();
    assert_eq!(outputs, 8, "{:?}", new_state.keys());
    for (dir, start, from) in starts {
        let mut completed = 0;
        // Signals that came before the commit (the previous state stays) and during it.
        let (mut before_commit, mut during_commit) = (0, 0);
        for step in 0.. {
            for fault in ["error", "signal"] {
                let t = copy(dir);
                let o = bake(
                    t.path(),
                    &["--bands", "2"],
                    Some(&format!("{step}:{fault}")),
                );
                let after = snapshot(t.path());
                let code = o.status.code();
                let what = format!("{fault} at step {step} over {from}: exit {code:?}");
                let err = String::from_utf8_lossy(&o.stderr);
                if code == Some(0) {
                    // Past the last step (no fault happened), or a fault after the commit point.
                    if after != new_state {
                        // Only an injected error removing an earlier file may leave that file.
                        assert_eq!(fault, "error", "{what}");
                        assert!(err.contains("could not be removed"), "{what}: {err}");
                        let extra: Vec<_> = after
                            .keys()
                            .filter(|k| !new_state.contains_key(*k))
                            .collect();
                        assert_eq!(extra.len(), 1, "{what}: {extra:?}");
                        assert!(after
                            .iter()
                            .filter(|(k, _)| new_state.contains_key(*k))
                            .all(|(k, v)| &new_state[k] == v));
                    }
                    if !err.contains("fault injected") && fault == "error" {
                        completed += 1;
                    }
                    continue;
                }
                assert!(!err.contains("panicked"), "{what}: {err}");
                if fault == "error" {
                    assert_eq!(code, Some(5), "{what}: {err}");
                    assert_eq!(&after, start, "{what}");
                } else {
                    assert_eq!(code, Some(130), "{what}: {err}");
                    // Before the commit: the previous state; during it (the signal waits): the new.
                    assert!(
                        &after == start || after == new_state,
                        "{what}: {:?}",
                        after.keys()
                    );
                    if &after == start {
                        before_commit += 1;
                    } else {
                        during_commit += 1;
                    }
                }
            }
            if completed > 0 {
                // Each output is written, then renamed (over a previous bake the unchanged shader
                // definition is not renamed, and the old textures are removed).
                assert!(step >= 2 * outputs - 1, "{from}: only {step} steps");
                assert_eq!(before_commit, outputs, "{from}: a signal at each write");
                assert!(during_commit >= outputs - 1, "{from}: {during_commit}");
                break;
            }
            assert!(step < 200, "the bake never completed without a fault");
        }
    }
}

#[test]
fn an_output_that_is_an_input_or_another_output_is_refused() {
    let (d, scene, probe) = setup();
    let layer = d.path().join("over.usda");
    std::fs::write(
        &layer,
        "#usda 1.0\n(\n    subLayers = [\n        @./scene.usda@\n    ]\n)\n",
    )
    .unwrap();
    std::fs::create_dir(d.path().join("x")).unwrap();
    let before = snapshot(d.path());
    let run = |asset: &Path, out: &Path, report: Option<&Path>| {
        let mut c = PRTBAKE.cmd();
        c.arg("bake").arg(asset).arg("--probe").arg(&probe);
        c.args(["--samples", "16", "--bands", "2", "-o"]).arg(out);
        if let Some(r) = report {
            c.arg("--report").arg(r);
        }
        c.output().unwrap()
    };
    let refused = |o: std::process::Output, says: &str| {
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(says), "{err}");
    };
    refused(run(&scene, &scene, None), "is the input asset");
    // The same file by another spelling, and a layer the input composes.
    refused(
        run(&scene, &d.path().join("./x/../scene.usda"), None),
        "is the input asset",
    );
    refused(
        run(&layer, &scene, None),
        "is a file the input asset composes or reads",
    );
    let out = d.path().join("out.usda");
    refused(run(&scene, &out, Some(&out)), "are one file");
    refused(run(&scene, &out, Some(&scene)), "is the input asset");
    refused(run(&scene, &out, Some(&probe)), "is the probe");
    assert_eq!(
        snapshot(d.path()),
        before,
        "nothing written, the inputs unchanged"
    );
}

#[test]
fn prims_whose_names_collided_get_their_own_textures() {
    let (d, _, _) = setup();
    ok(bake(d.path(), &["--bands", "2"], None));
    let names: Vec<String> = snapshot(d.path())
        .into_keys()
        .filter(|k| k.contains(".transfer."))
        .collect();
    let a_b: Vec<_> = names
        .iter()
        .filter(|n| n.starts_with("out.World.A_B.transfer."))
        .collect();
    let ab: Vec<_> = names
        .iter()
        .filter(|n| n.starts_with("out.World.A.B.transfer."))
        .collect();
    assert_eq!((a_b.len(), ab.len()), (1, 1), "{names:?}");
    // Each prim's material names its own file, and the two differ (the lower quad is shadowed).
    let layer = std::fs::read_to_string(d.path().join("out.usda")).unwrap();
    assert!(
        layer.contains(&format!("@./{}@", a_b[0])) && layer.contains(&format!("@./{}@", ab[0]))
    );
    let bytes = |n: &str| std::fs::read(d.path().join(n)).unwrap();
    assert_ne!(bytes(a_b[0]), bytes(ab[0]));
}

#[test]
fn a_rebake_with_the_same_result_rewrites_nothing() {
    let (d, _, _) = setup();
    ok(bake(d.path(), &["--bands", "2"], None));
    let first = snapshot(d.path());
    let mtimes = |dir: &Path| -> Vec<std::time::SystemTime> {
        let mut v: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                (
                    e.as_ref().unwrap().file_name(),
                    e.unwrap().metadata().unwrap().modified().unwrap(),
                )
            })
            .filter(|(n, _)| {
                n.to_string_lossy().ends_with(".exr") && n.to_string_lossy().starts_with("out.")
            })
            .collect();
        v.sort();
        v.into_iter().map(|x| x.1).collect()
    };
    let before = mtimes(d.path());
    std::thread::sleep(std::time::Duration::from_millis(20));
    let o = ok(bake(d.path(), &["--bands", "2"], None));
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(!log.contains("\"event\":\"removed\""), "{log}");
    // The same files with the same bytes (but for the clock's); the textures were not rewritten.
    assert_eq!(snapshot(d.path()), first);
    assert_eq!(mtimes(d.path()), before);
}

#[test]
fn merging_texture_shards_to_json_is_refused_like_the_bake() {
    let (d, _, _) = setup();
    let run = |args: &[&str]| {
        PRTBAKE
            .cmd()
            .current_dir(d.path())
            .args(args)
            .output()
            .unwrap()
    };
    let base = [
        "bake",
        "scene.usda",
        "--probe",
        "white.exr",
        "--samples",
        "16",
        "--bands",
        "2",
        "--texture-size",
        "8",
    ];
    let o = run(&[&base[..], &["-o", "out.json"]].concat());
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    ok(run(
        &[&base[..], &["--shard", "0/1", "-o", "s.prtshard"]].concat()
    ));
    let o = run(&["merge", "s.prtshard", "-o", "m.json"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--texture-size") && err.contains("-o must be"),
        "{err}"
    );
    assert!(!d.path().join("m.json").exists());
    // A report over a shard of the merge is refused too.
    let o = run(&[
        "merge",
        "s.prtshard",
        "-o",
        "m.usda",
        "--report",
        "s.prtshard",
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
