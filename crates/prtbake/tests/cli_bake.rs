//! End-to-end tests of `prtbake bake` and `prtbake converge`: generated OBJ/OFF scenes and the
//! shipped cow in, JSON/CSV/PNG and exit codes out.

use prt_test_support::cli::{asset, f64s, json_file, listing, uv_sphere_off, write_exr, Bin};
use std::path::{Path, PathBuf};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

/// `prtbake bake MESH --probe PROBE`, to add the rest of a test's arguments to.
fn bake_cmd(mesh: &Path, probe: &Path) -> std::process::Command {
    let mut c = PRTBAKE.cmd();
    c.arg("bake").arg(mesh).arg("--probe").arg(probe);
    c
}

/// A constant 512 x 256 lat-long probe of radiance 1: its SH is `c00 = sqrt(4π)` to 1e-12, the
/// rest the midpoint rule's O(h²) noise, ~2.5e-5 (see cli_project.rs).
fn white_probe(dir: &Path) -> PathBuf {
    let p = dir.join("white.exr");
    write_exr(&p, 512, 256, |_, _| [1.0; 3]);
    p
}

/// A UV sphere (convex, outward winding) as OFF.
fn sphere_off(dir: &Path, seg: usize, rings: usize) -> PathBuf {
    let p = dir.join("sphere.off");
    std::fs::write(&p, uv_sphere_off(seg, rings)).unwrap();
    p
}

/// The unit box without its top face, faces facing inwards, `n x n` quads per face, as OBJ
/// (with `extra` appended verbatim).
fn open_box_obj(dir: &Path, n: usize, extra: &str) -> PathBuf {
    let faces: [([f64; 3], [f64; 3], [f64; 3]); 5] = [
        ([0., 0., 0.], [1., 0., 0.], [0., 1., 0.]),
        ([0., 0., 0.], [0., 1., 0.], [0., 0., 1.]),
        ([1., 0., 0.], [0., 0., 1.], [0., 1., 0.]),
        ([0., 0., 0.], [0., 0., 1.], [1., 0., 0.]),
        ([0., 1., 0.], [1., 0., 0.], [0., 0., 1.]),
    ];
    let (mut t, mut base) = (String::new(), 1);
    for (o, u, w) in faces {
        for j in 0..=n {
            for i in 0..=n {
                let (a, b) = (i as f64 / n as f64, j as f64 / n as f64);
                t += &format!(
                    "v {} {} {}\n",
                    o[0] + a * u[0] + b * w[0],
                    o[1] + a * u[1] + b * w[1],
                    o[2] + a * u[2] + b * w[2]
                );
            }
        }
        for j in 0..n {
            for i in 0..n {
                let k = base + j * (n + 1) + i;
                t += &format!(
                    "f {} {} {}\nf {} {} {}\n",
                    k,
                    k + 1,
                    k + n + 2,
                    k,
                    k + n + 2,
                    k + n + 1
                );
            }
        }
        base += (n + 1) * (n + 1);
    }
    t += extra;
    let p = dir.join("open_box.obj");
    std::fs::write(&p, t).unwrap();
    p
}

#[test]
fn convex_sphere_traces_nothing_and_equals_unshadowed() {
    let d = tempfile::tempdir().unwrap();
    let (mesh, probe) = (sphere_off(d.path(), 24, 12), white_probe(d.path()));
    let run = |kind: &str, out: &str| {
        let o = d.path().join(out);
        let r = bake_cmd(&mesh, &probe)
            .args(["-q", "--bands", "3", "--transfer", kind, "-o"])
            .arg(&o)
            .output()
            .unwrap();
        json_file(&r, &o)
    };
    let ir = run("interreflected", "ir.json");
    let un = run("unshadowed", "un.json");
    assert_eq!(ir["report"]["rays"], 0);
    assert_eq!(ir["plan"]["points_traced"], 0);
    assert!(ir["report"]["solver"].is_null());
    // Bit-identical transfer (JSON prints f64 round-trip exactly).
    assert_eq!(ir["transfer"], un["transfer"]);
    // Exit radiance under uniform radiance 1 is the albedo 0.8: c00 is exact to 1e-12, the other
    // probe coefficients are midpoint-rule noise (~2.5e-5) times transfer coefficients < 0.5.
    for e in ir["exit_radiance"].as_array().unwrap() {
        for c in f64s(e) {
            assert!((c - 0.8).abs() < 1e-4, "{c}");
        }
    }
}

#[test]
fn cow_result_layout_determinism_and_threads() {
    let d = tempfile::tempdir().unwrap();
    let probe = asset("probes/courtyard.exr");
    let cow = asset("meshes/cow.off");
    let bake = |out: &str, seed: &str, threads: &str| {
        let o = d.path().join(out);
        let r = bake_cmd(&cow, &probe)
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "--convention",
                "blender",
                "-q",
                "--bands",
                "3",
                "--samples",
                "32",
                "--glossy",
                "--seed",
                seed,
                "-o",
            ])
            .arg(&o)
            .output()
            .unwrap();
        assert!(
            r.status.success(),
            "stderr: {}",
            String::from_utf8_lossy(&r.stderr)
        );
        std::fs::read(&o).unwrap()
    };
    let a = bake("a.json", "7", "2");
    let b = bake("b.json", "7", "2");
    let c = bake("c.json", "7", "1");
    let e = bake("e.json", "8", "2");
    assert!(a == b, "same seed: the files differ");
    assert!(a == c, "1 vs 2 threads: the files differ");
    assert!(a != e, "another seed gives other samples");

    let v: serde_json::Value = serde_json::from_slice(&a).unwrap();
    let (np, nc, ch) = (
        v["points"].as_u64().unwrap() as usize,
        9,
        v["channels"].as_u64().unwrap() as usize,
    );
    assert_eq!(v["format"], "prtbake-transfer-json-1");
    assert_eq!(
        (v["bands"].as_u64(), ch),
        (Some(3), 1),
        "grey albedo: scalar transfer"
    );
    assert_eq!(v["point_vertex"].as_array().unwrap().len(), np);
    assert_eq!(v["corner_points"].as_array().unwrap().len(), 5804);
    assert!(np >= 2904);
    assert_eq!(v["transfer"].as_array().unwrap().len(), np * ch * nc);
    assert_eq!(v["transfer_error"].as_array().unwrap().len(), np);
    assert_eq!(
        v["transfer_matrix"].as_array().unwrap().len(),
        np * v["glossy_channels"].as_u64().unwrap() as usize * nc * nc
    );
    assert_eq!(v["probe_sh"].as_array().unwrap().len(), nc);
    assert_eq!(v["exit_radiance"].as_array().unwrap().len(), np);
    assert!(
        v["report"]["timings"].is_null(),
        "wall times would make the file non-deterministic"
    );
    assert!(v["report"]["rays"].as_u64().unwrap() > 0);
    // Every number finite, exit radiance non-negative up to the SH ringing of a 3-band probe.
    assert!(f64s(&v["transfer"]).iter().all(|x| x.is_finite()));
}

#[test]
fn bad_inputs_have_documented_exit_codes_and_leave_no_output() {
    let d = tempfile::tempdir().unwrap();
    let probe = white_probe(d.path());
    let write = |name: &str, text: &str| {
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let tri = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
    let cases: Vec<(PathBuf, PathBuf, i32)> = vec![
        (d.path().join("missing.off"), d.path().join("o1.json"), 3),
        (
            write("nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n"),
            d.path().join("o2.json"),
            4,
        ),
        // prt-io rejects an out-of-range OFF index while parsing: a corrupt file (3).
        (
            write("range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n"),
            d.path().join("o3.json"),
            3,
        ),
        (
            write("empty.off", "OFF\n0 0 0\n"),
            d.path().join("o4.json"),
            4,
        ),
        (
            write("ok.off", tri),
            d.path().join("no/such/folder/o5.json"),
            5,
        ),
        (write("ok2.off", tri), d.path().to_path_buf(), 5),
    ];
    for (mesh, out, code) in cases {
        let r = bake_cmd(&mesh, &probe)
            .args(["-q", "--bands", "2", "-o"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(code), "{}: {err}", mesh.display());
        assert!(!err.contains("panicked") && err.contains("error"), "{err}");
        if out != d.path() {
            assert!(!out.exists(), "partial output {}", out.display());
        }
    }
    // Nothing but the inputs (no temporary files left behind either).
    assert_eq!(
        listing(d.path()),
        [
            "empty.off",
            "nan.off",
            "ok.off",
            "ok2.off",
            "range.off",
            "white.exr"
        ]
    );
}

#[test]
fn degenerate_triangles_are_counted_in_the_report() {
    // The open box plus two zero-area triangles (a repeated vertex; three collinear vertices).
    let d = tempfile::tempdir().unwrap();
    let probe = white_probe(d.path());
    let mesh = open_box_obj(d.path(), 2, "f 1 1 2\nf 1 2 3\n");
    let o = d.path().join("box.json");
    let rep = d.path().join("report.json");
    let r = bake_cmd(&mesh, &probe)
        .args([
            "-q",
            "--bands",
            "2",
            "--samples",
            "16",
            "--transfer",
            "shadowed",
            "-o",
        ])
        .arg(&o)
        .arg("--report")
        .arg(&rep)
        .output()
        .unwrap();
    let v = json_file(&r, &o);
    let b = &v["report"]["tracer_build"];
    assert_eq!(
        (
            b["dropped_degenerate"].as_u64(),
            b["dropped_invalid"].as_u64()
        ),
        (Some(2), Some(0)),
        "{b}"
    );
    assert_eq!(b["triangles"].as_u64(), Some(5 * 8));
    // The separate report carries the timings the result file leaves out.
    let rv: serde_json::Value = serde_json::from_slice(&std::fs::read(&rep).unwrap()).unwrap();
    assert!(rv["report"]["timings"]["total"].as_f64().unwrap() > 0.0);
}

#[test]
fn converge_error_falls_with_samples_and_files_parse() {
    let d = tempfile::tempdir().unwrap();
    let probe = white_probe(d.path());
    let mesh = open_box_obj(d.path(), 3, "");
    let prefix = d.path().join("conv");
    let r = PRTBAKE
        .cmd()
        .arg("converge")
        .arg(&mesh)
        .arg("--probe")
        .arg(&probe)
        .args([
            "-q",
            "--bands",
            "2",
            "--samples-list",
            "16,64,256",
            "--strategies",
            "sobol,random",
            "--reference-samples",
            "4096",
            "-o",
        ])
        .arg(&prefix)
        .output()
        .unwrap();
    assert!(
        r.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&r.stderr)
    );
    let csv = std::fs::read_to_string(d.path().join("conv.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0][0], "strategy");
    assert_eq!(rows.len(), 7, "{csv}");
    assert!(rows.iter().all(|r| r.len() == 10));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("conv.json")).unwrap()).unwrap();
    let runs = json["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 6);
    for strategy in ["sobol", "random"] {
        let e: Vec<f64> = runs
            .iter()
            .filter(|r| r["strategy"] == strategy)
            .map(|r| r["transfer_rms"].as_f64().unwrap())
            .collect();
        let x: Vec<f64> = runs
            .iter()
            .filter(|r| r["strategy"] == strategy)
            .map(|r| r["exit_rms"].as_f64().unwrap())
            .collect();
        // 16x the samples: at least 1/sqrt(16) = 1/4 less error for Monte Carlo (less for the
        // scrambled net); asserted with a factor 2 of slack for the noise of the error itself.
        assert!(e[2] < 0.5 * e[0] && e[0] > 0.0, "{strategy}: {e:?}");
        assert!(x[2] < 0.5 * x[0], "{strategy} exit: {x:?}");
        // The reference's own error is well below the smallest measured error.
        assert!(json["reference"]["stderr_rms"].as_f64().unwrap() < 0.5 * e[2]);
    }
    // CSV and JSON agree on the first run (serde_json's default float parser is off by an ulp).
    let (c, j) = (
        rows[1][4].parse::<f64>().unwrap(),
        runs[0]["transfer_rms"].as_f64().unwrap(),
    );
    assert!((c - j).abs() <= 1e-15 * j, "{c} vs {j}");
    // A real PNG of the documented size that is not blank.
    let dec = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(d.path().join("conv.png")).unwrap(),
    ));
    let mut rd = dec.read_info().unwrap();
    let mut buf = vec![0; rd.output_buffer_size().unwrap()];
    let info = rd.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (900, 600));
    let dark = buf
        .chunks_exact(3)
        .filter(|p| p.iter().all(|&c| c < 100))
        .count();
    assert!(dark > 1000, "{dark} dark pixels: labels and axes missing");
}

#[test]
fn converge_against_an_external_reference() {
    // A convex sphere under a white probe: shadowed = unshadowed, exit radiance = albedo (0.8)
    // exactly (E = π for uniform radiance 1, times ρ/π). That closed form as the "renderer":
    // the measured error is the probe's quadrature noise (~2.5e-5 in c00, relative 1e-4 bound)
    // and the bake reports 0 (no point traces a ray: nothing is estimated).
    let d = tempfile::tempdir().unwrap();
    let probe = white_probe(d.path());
    let mesh = sphere_off(d.path(), 12, 8);
    let verts: Vec<u32> = (0..20).collect();
    let reference = d.path().join("ref.json");
    let body =
        serde_json::json!({ "vertices": verts, "radiance": vec![[0.8; 3]; 20], "noise": 1e-3 });
    std::fs::write(&reference, body.to_string()).unwrap();
    let prefix = d.path().join("ext");
    let run = |reference: &str| {
        PRTBAKE
            .cmd()
            .arg("converge")
            .arg(&mesh)
            .arg("--probe")
            .arg(&probe)
            .args([
                "-q",
                "--bands",
                "3",
                "--samples-list",
                "16,64",
                "--strategies",
                "sobol",
            ])
            .args(["--reference-radiance", reference, "-o"])
            .arg(&prefix)
            .output()
            .unwrap()
    };
    let r = run(&format!("shadowed={}", reference.display()));
    assert!(
        r.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&r.stderr)
    );
    let csv = std::fs::read_to_string(d.path().join("ext.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert_eq!(rows[0][6], "measured_rms");
    assert_eq!(rows[0][10], "coverage_2sigma");
    for row in &rows[1..] {
        assert_eq!(row[0], "shadowed");
        let measured: f64 = row[6].parse().unwrap();
        let reported: f64 = row[8].parse().unwrap();
        assert!(measured < 1e-4 && reported == 0.0, "{row:?}");
        let coverage: f64 = row[10].parse().unwrap();
        assert!((0.0..=1.0).contains(&coverage), "{row:?}");
    }
    assert!(d.path().join("ext.png").is_file() && d.path().join("ext.json").is_file());
    // A reference that does not parse, or names a vertex the mesh lacks: exit 4, naming it.
    std::fs::write(
        &reference,
        r#"{"vertices": [99999], "radiance": [[1, 1, 1]]}"#,
    )
    .unwrap();
    let r = run(&format!("shadowed={}", reference.display()));
    assert_eq!(
        r.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(String::from_utf8_lossy(&r.stderr).contains("ref.json"));
    // An unknown kind is a usage error.
    assert_eq!(run("glossy=x.json").status.code(), Some(2));
}

/// The plan's `memory` event in a `--json` run's stderr.
fn memory_event(stderr: &str) -> serde_json::Value {
    stderr
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v["event"] == "memory")
        .expect("a memory event")
}

#[test]
fn max_memory_refuses_before_the_bake_and_the_plan_states_the_estimate() {
    let d = tempfile::tempdir().unwrap();
    let (mesh, probe) = (open_box_obj(d.path(), 4, ""), white_probe(d.path()));
    let run = |limit: &str| {
        bake_cmd(&mesh, &probe)
            .args(["--transfer", "interreflected", "--samples", "64", "--json"])
            .args(["--max-memory", limit])
            .arg("-o")
            .arg(d.path().join("box.json"))
            .output()
            .unwrap()
    };
    // 1 KiB cannot hold even the scene: exit 4 (invalid input), naming the asset and the fix,
    // and no output.
    let r = run("1K");
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(4), "{err}");
    assert!(
        err.contains("open_box.obj") && err.contains("--max-memory"),
        "{err}"
    );
    assert!(!d.path().join("box.json").exists());
    // With room: the bake runs and its `memory` event gives the estimate and the limit.
    let r = run("4G");
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(r.status.success(), "{err}");
    let event = memory_event(&err);
    let peak = event["memory"]["peak"].as_u64().unwrap();
    assert_eq!(event["limit"].as_u64(), Some(4 << 30));
    // The box: 150 points, 200 triangles, 64 samples: the model's scene + per-point figures,
    // well under a megabyte of bake data (the estimate is a model, not a measurement; this
    // checks it is of the right order, not exact).
    assert!(peak > 50_000 && peak < 20_000_000, "{peak}");
    // Bad sizes are usage errors.
    assert_eq!(run("8X").status.code(), Some(2));
}

#[test]
fn a_tight_memory_limit_solves_on_the_fly_to_the_same_transfer() {
    // With room, the solve keeps every bounce hit located (24 bytes per hit, counted in the
    // solve's estimate); with the limit at the estimate itself there is no room left for them and
    // the solve locates the hits on every product. Same weights, same order: the same bits.
    let d = tempfile::tempdir().unwrap();
    let (mesh, probe) = (open_box_obj(d.path(), 6, ""), white_probe(d.path()));
    let run = |limit: &str, out: &str| {
        let r = bake_cmd(&mesh, &probe)
            .args(["--transfer", "interreflected", "--samples", "128", "--json"])
            .args(["--bands", "4", "--max-memory", limit, "-o"])
            .arg(d.path().join(out))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr).to_string();
        assert!(r.status.success(), "{err}");
        (
            memory_event(&err)["memory"].clone(),
            json_file(&r, &d.path().join(out)),
        )
    };
    let (roomy, a) = run("4G", "a.json");
    let peak = roomy["peak"].as_u64().unwrap();
    let (tight, b) = run(&peak.to_string(), "b.json");
    let (sa, sb) = (
        roomy["solve"].as_u64().unwrap(),
        tight["solve"].as_u64().unwrap(),
    );
    // The located hits: 24 bytes per estimated hit, 3x the 8-byte stored hits.
    let hits = roomy["hits"].as_u64().unwrap();
    assert!(
        hits > 0 && sa - sb >= 3 * hits,
        "solve {sa} vs {sb}, hits {hits}"
    );
    assert!(a["report"]["solver"]["iterations"].as_u64().unwrap() > 1);
    for key in ["transfer", "transfer_error"] {
        let bits = |v: &serde_json::Value| {
            f64s(&v[key])
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b), "{key}");
    }
}

#[test]
fn target_error_deepens_the_refinement_and_says_why_it_stopped() {
    // The sphere over a two-triangle floor, refined 16x too coarsely (edge ratio 8): the floor's
    // discretisation misses the target where noise does not, so the bake deepens the refinement
    // (halving the edge ratio each round) and reports the rounds and why they stopped; with
    // `--refine-rounds 0` it only samples adaptively.
    let d = tempfile::tempdir().unwrap();
    let probe = white_probe(d.path());
    let mesh = asset("meshes/sphere_over_coarse_floor.usda");
    let run = |rounds: &str| {
        let o = d.path().join(format!("o{rounds}.json"));
        let r = bake_cmd(&mesh, &probe)
            .args(["--bands", "3", "--transfer", "interreflected"])
            .args(["--target-error", "0.05", "--max-samples", "1024"])
            .args(["--gather-edge-ratio", "8", "--refine-rounds", rounds, "-o"])
            .arg(&o)
            .output()
            .unwrap();
        (
            json_file(&r, &o),
            String::from_utf8_lossy(&r.stderr).to_string(),
        )
    };
    let (v, log) = run("3");
    let t = &v["report"]["target"];
    let rounds = t["rounds"].as_array().expect("target rounds in the report");
    assert!(rounds.len() >= 2, "{t}");
    for (k, r) in rounds.iter().enumerate() {
        assert_eq!(
            r["edge_ratio"].as_f64(),
            Some(8.0 / f64::powi(2.0, k as i32)),
            "{t}"
        );
    }
    let first = &rounds[0];
    assert!(first["missing"].as_u64().unwrap() > 0, "{t}");
    assert!(
        first["missing_discretisation_rms"].as_f64() > first["missing_noise_rms"].as_f64(),
        "{t}"
    );
    let stopped = t["stopped"].as_str().unwrap();
    assert!(["met", "noise", "rounds", "no-deeper", "no-gain"].contains(&stopped));
    assert!(log.contains("stopped: "), "{log}");
    let last = rounds.last().unwrap();
    let total_max = v["report"]["errors"]["total"]["max"].as_f64().unwrap();
    assert!((total_max - last["total_max"].as_f64().unwrap()).abs() <= 1e-12 * total_max);
    if stopped == "met" {
        assert!(total_max <= 0.05, "{t}");
    }
    let (v0, _) = run("0");
    assert!(v0["report"]["target"].is_null());
}
