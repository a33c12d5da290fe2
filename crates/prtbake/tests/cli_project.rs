//! End-to-end tests of `prtbake project` / `demo`: real files in, exit codes and JSON out.

use prt_test_support::cli::{asset, json_stdout, write_exr, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

fn rgb(v: &serde_json::Value, i: usize) -> [f64; 3] {
    let c = &v["coefficients"][i]["rgb"];
    [0, 1, 2].map(|k| c[k].as_f64().unwrap())
}

#[test]
fn constant_probe_projects_to_dc_only() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("white.exr");
    write_exr(&p, 512, 256, |_, _| [1.0, 2.0, 0.5]);
    let v = json_stdout(
        &PRTBAKE
            .cmd()
            .arg("project")
            .arg(&p)
            .args(["--bands", "4", "--json"])
            .output()
            .unwrap(),
    );
    // Constant radiance L projects to c00 = L sqrt(4 pi): texel solid angles are exact, so the
    // only error is f64 rounding (1e-12). Other coefficients vanish up to the midpoint rule's
    // O(h^2) error of point-sampling the basis at texel centres: c_20 ~ 2.5e-5 L at 256 rows.
    let s = (4.0 * std::f64::consts::PI).sqrt();
    let c0 = rgb(&v, 0);
    for (k, want) in [1.0, 2.0, 0.5].iter().enumerate() {
        assert!((c0[k] - want * s).abs() < 1e-12, "{c0:?}");
    }
    for i in 1..16 {
        assert!(
            rgb(&v, i).iter().all(|c| c.abs() < 1e-4),
            "coefficient {i}: {:?}",
            rgb(&v, i)
        );
    }
    assert_eq!(v["bands"], 4);
    assert_eq!(v["coefficients"].as_array().unwrap().len(), 16);
    // With --irradiance the DC term is scaled by A_0 = pi.
    let v = json_stdout(
        &PRTBAKE
            .cmd()
            .arg("project")
            .arg(&p)
            .args(["--bands", "2", "--json", "--irradiance"])
            .output()
            .unwrap(),
    );
    assert!((rgb(&v, 0)[0] - std::f64::consts::PI * s).abs() < 1e-11);
}

#[test]
fn bright_texel_lands_in_the_documented_direction() {
    // A bright texel on the middle row at s = 1/2 and at s = 3/4 of a lat-long map, in each
    // convention (docs/probes.md, "Layouts"). Band 1 of a delta at d is proportional to
    // (y_1,-1, y_10, y_11) = 0.4886 (-d_y, d_z, -d_x), and y_1(d)/y_0 = sqrt(3).
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (256, 128);
    let cases = [
        ("openexr", w / 2, [0.0, 0.0, 1.0]),
        ("openexr", 3 * w / 4, [-1.0, 0.0, 0.0]),
        ("renderman", w / 2, [1.0, 0.0, 0.0]),
        ("renderman", 3 * w / 4, [0.0, 1.0, 0.0]),
        ("blender", w / 2, [1.0, 0.0, 0.0]),
        ("blender", 3 * w / 4, [0.0, -1.0, 0.0]),
    ];
    for (conv, col, want) in cases {
        let p = dir.path().join(format!("dot{col}.exr"));
        write_exr(&p, w, h, |x, y| {
            if x == col && y == h / 2 {
                [1000.0; 3]
            } else {
                [0.0; 3]
            }
        });
        let v = json_stdout(
            &PRTBAKE
                .cmd()
                .arg("project")
                .arg(&p)
                .args(["--bands", "2", "--json", "--convention", conv])
                .output()
                .unwrap(),
        );
        let c0 = rgb(&v, 0)[0];
        let d = [-rgb(&v, 3)[0], -rgb(&v, 1)[0], rgb(&v, 2)[0]];
        let k = 3.0f64.sqrt();
        for a in 0..3 {
            // The texel centre is half a texel (0.7 degrees) off the axis: 0.02 tolerance.
            assert!(
                (d[a] / (k * c0) - want[a]).abs() < 0.02,
                "{conv} column {col}: {d:?} vs {want:?}"
            );
        }
    }
}

#[test]
fn real_probe_text_and_json_output_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sh.json");
    let o = PRTBAKE
        .cmd()
        .arg("project")
        .arg(asset("probes/studio.exr"))
        .args([
            "--bands",
            "3",
            "--convention",
            "blender",
            "--window",
            "auto",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("per-band energy"), "{text}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(v["width"], 1024);
    // A studio probe is positive: its DC term is positive in every channel.
    assert!(rgb(&v, 0).iter().all(|&c| c > 0.0));
    // After automatic deringing the reconstruction is non-negative (as found by the window search).
    for k in 0..3 {
        assert!(v["window"]["min_after"][k].as_f64().unwrap() >= 0.0);
    }
}

#[test]
fn demo_writes_its_result() {
    let dir = tempfile::tempdir().unwrap();
    let o = PRTBAKE
        .cmd()
        .arg("demo")
        .arg("--out-dir")
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("probe_sh.json")).unwrap()).unwrap();
    assert_eq!(v["coefficients"].as_array().unwrap().len(), 9);
    // The preview of the baked cow: one 480x360 panel under the 22-pixel label bar, named in
    // the summary.
    let dec = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(dir.path().join("cow_preview.png")).unwrap(),
    ));
    let info = dec.read_info().unwrap();
    assert_eq!((info.info().width, info.info().height), (480, 382));
    assert!(String::from_utf8_lossy(&o.stdout).contains("cow_preview.png"));
}

#[test]
fn bad_inputs_give_clear_errors_and_exit_codes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let os = |s: &str| std::ffi::OsString::from(s);
    // Missing file.
    let missing = d.join("nope.exr");
    PRTBAKE.fails_with(&[&os("project"), missing.as_os_str()], 3, "no such file");
    // Truncated EXR: the first half of a real file.
    let real = std::fs::read(asset("probes/studio.exr")).unwrap();
    let trunc = d.join("trunc.exr");
    std::fs::write(&trunc, &real[..real.len() / 2]).unwrap();
    PRTBAKE.fails_with(&[&os("project"), trunc.as_os_str()], 3, "trunc.exr");
    // Garbage.
    let junk = d.join("junk.exr");
    std::fs::write(&junk, b"this is not an image").unwrap();
    // (With `--features oiio` OpenImageIO reads every probe and words its own messages.)
    let oiio = cfg!(feature = "oiio");
    PRTBAKE.fails_with(
        &[&os("project"), junk.as_os_str()],
        3,
        if oiio {
            "not an OpenEXR file"
        } else {
            "not a readable OpenEXR"
        },
    );
    // A Radiance header without pixels (read in every build).
    let hdr = d.join("probe.hdr");
    std::fs::write(&hdr, b"#?RADIANCE\n").unwrap();
    PRTBAKE.fails_with(&[&os("project"), hdr.as_os_str()], 3, "probe.hdr");
    // Unsupported extension in the default build.
    if !oiio {
        let tif = d.join("probe.tif");
        std::fs::write(&tif, b"II*\0").unwrap();
        PRTBAKE.fails_with(&[&os("project"), tif.as_os_str()], 3, "--features oiio");
    }
    // NaN texels are rejected by default, accepted with --bad-pixels zero.
    let nan = d.join("nan.exr");
    write_exr(&nan, 16, 8, |x, y| {
        if (x, y) == (3, 2) {
            [f32::NAN, 0.0, 0.0]
        } else {
            [1.0; 3]
        }
    });
    PRTBAKE.fails_with(&[&os("project"), nan.as_os_str()], 4, "texel (3, 2)");
    let o = PRTBAKE
        .cmd()
        .arg("project")
        .arg(&nan)
        .args(["--bad-pixels", "zero", "--json"])
        .output()
        .unwrap();
    assert_eq!(json_stdout(&o)["pixels"]["non_finite"], 1);
    // Output path that is a directory: error, directory untouched.
    let good = d.join("good.exr");
    write_exr(&good, 16, 8, |_, _| [1.0; 3]);
    PRTBAKE.fails_with(
        &[&os("project"), good.as_os_str(), &os("-o"), d.as_os_str()],
        5,
        "is a directory",
    );
    // Output into a missing folder.
    let nowhere = d.join("no/such/dir/out.json");
    PRTBAKE.fails_with(
        &[
            &os("project"),
            good.as_os_str(),
            &os("-o"),
            nowhere.as_os_str(),
        ],
        5,
        "does not exist",
    );
    // A lat-long image that is not a cube map.
    PRTBAKE.fails_with(
        &[
            &os("project"),
            good.as_os_str(),
            &os("--layout"),
            &os("cube"),
        ],
        4,
        "not a cube map",
    );
    // Band count out of range.
    PRTBAKE.fails_with(
        &[&os("project"), good.as_os_str(), &os("--bands"), &os("0")],
        2,
        "--bands",
    );
}

/// `--format threejs|unity`: the engine layouts of the same coefficients (three.js: the odd-m
/// coefficients 1, 3, 5, 7 negated, exactly; Unity: `SHAr.w = p0 - p6` etc., checked by the
/// `ShadeSH9` identity at the pole, where only `SHA.z`, `SHA.w` and `SHB.z` count:
/// `ShadeSH9(+z) = E(+z)/π = L00 y00 + (2/3) L10 y10(+z) + (1/4) L20 y20(+z)`); other band
/// counts are a usage error before the probe is read.
#[test]
fn engine_formats() {
    let p = asset("probes/courtyard.exr");
    let run = |fmt: &str| {
        json_stdout(
            &PRTBAKE
                .cmd()
                .arg("project")
                .arg(&p)
                .args([
                    "--bands",
                    "3",
                    "--convention",
                    "blender",
                    "--json",
                    "--format",
                    fmt,
                ])
                .output()
                .unwrap(),
        )
    };
    let v = run("threejs");
    let three = &v["engine"]["threejs"]["SphericalHarmonics3.coefficients"];
    for i in 0..9 {
        let sign = if [1, 3, 5, 7].contains(&i) { -1.0 } else { 1.0 };
        for (k, c) in rgb(&v, i).iter().enumerate() {
            assert_eq!(three[i][k].as_f64().unwrap(), sign * c, "coefficient {i}");
        }
    }
    let v = run("unity");
    let u = &v["engine"]["unity"];
    let pi = std::f64::consts::PI;
    let (y00, y10, y20) = (
        0.5 / pi.sqrt(),
        (3.0 / (4.0 * pi)).sqrt(),
        (5.0 / pi).sqrt() / 2.0,
    );
    for (k, name) in ["r", "g", "b"].iter().enumerate() {
        let a = &u[format!("unity_SHA{name}")];
        let b = &u[format!("unity_SHB{name}")];
        let at_pole = a[2].as_f64().unwrap() + a[3].as_f64().unwrap() + b[2].as_f64().unwrap();
        let (l00, l10, l20) = (rgb(&v, 0)[k], rgb(&v, 2)[k], rgb(&v, 6)[k]);
        let want = l00 * y00 + 2.0 / 3.0 * l10 * y10 + 0.25 * l20 * y20;
        assert!(
            (at_pole - want).abs() < 1e-12 * want.abs().max(1.0),
            "{at_pole} vs {want}"
        );
    }
    let o = PRTBAKE
        .cmd()
        .arg("project")
        .arg("/nonexistent.exr")
        .args(["--bands", "4", "--format", "unity"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("3 bands") && err.contains("--bands 4"),
        "{err}"
    );
}
