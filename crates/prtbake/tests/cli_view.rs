//! `prtbake view` and the glTF export end to end: the page is written whole from a USD, JSON or
//! glTF bake, and bad inputs (no transfer, an unsupported band count, a missing probe, a bad
//! output) are refused with the documented exit code, naming the file, writing nothing. (The
//! page's pixels are checked in a browser by tests/python/viewer.)

use prt_test_support::cli::{asset, ok, uv_sphere_off, Bin};
use std::path::{Path, PathBuf};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn probe() -> PathBuf {
    asset("probes/courtyard.exr")
}

/// Bakes a small sphere with `bands` bands into `dir/out`.
fn bake(dir: &Path, out: &str, bands: &str) -> PathBuf {
    let mesh = dir.join("sphere.off");
    std::fs::write(&mesh, uv_sphere_off(16, 8)).unwrap();
    let o = dir.join(out);
    ok(PRTBAKE
        .cmd()
        .args([
            "-q",
            "bake",
            s(&mesh),
            "--probe",
            s(&probe()),
            "--convention",
            "blender",
        ])
        .args(["--bands", bands, "--samples", "16", "-o", s(&o)])
        .output()
        .unwrap());
    o
}

fn view_args<'a>(baked: &'a Path, probe: &'a Path, out: &'a Path) -> Vec<&'a str> {
    vec![
        "view",
        s(baked),
        "--probe",
        s(probe),
        "--convention",
        "blender",
        "-o",
        s(out),
    ]
}

#[test]
fn view_writes_one_self_contained_page_from_usd_json_and_glb() {
    let d = tempfile::tempdir().unwrap();
    for (out, ext) in [
        ("b.usda", "usda"),
        ("b.json", "json"),
        ("b.glb", "glb"),
        ("b.gltf", "gltf"),
    ] {
        let baked = bake(d.path(), out, "3");
        let dir = d.path().join(format!("view_{ext}"));
        ok(PRTBAKE
            .cmd()
            .args(view_args(&baked, &probe(), &dir))
            .output()
            .unwrap());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        let html = std::fs::read_to_string(dir.join("index.html")).unwrap();
        // No request at view time: no URL, the data inline.
        assert!(!html.contains("http:") && !html.contains("https:") && !html.contains("src="));
        assert!(
            html.contains("\"glb\":\"Z2xURg"),
            "the GLB (magic glTF) inline"
        );
    }
}

#[test]
fn bad_inputs_are_refused_naming_the_file_and_nothing_is_written() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("view");
    // A USD layer without transfer.
    let plain = d.path().join("plain.usda");
    std::fs::write(
        &plain,
        "#usda 1.0\ndef Mesh \"M\"\n{\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n}\n",
    )
    .unwrap();
    PRTBAKE.fails_with(
        &view_args(&plain, &probe(), &out),
        4,
        "plain.usda: no Mesh prim carries primvars:prt:transfer",
    );
    // A glTF without prtbake's transfer.
    let gltf = d.path().join("plain.gltf");
    std::fs::write(&gltf, r#"{"asset":{"version":"2.0"},"meshes":[]}"#).unwrap();
    PRTBAKE.fails_with(
        &view_args(&gltf, &probe(), &out),
        4,
        "plain.gltf: no baked transfer",
    );
    // Five bands: more than the runtime's four.
    let five = bake(d.path(), "five.usda", "5");
    PRTBAKE.fails_with(&view_args(&five, &probe(), &out), 4, "five.usda: 5 bands");
    // A missing probe, a corrupt GLB.
    let three = bake(d.path(), "three.usda", "3");
    let missing = d.path().join("nope.exr");
    PRTBAKE.fails_with(&view_args(&three, &missing, &out), 3, "nope.exr");
    let bad = d.path().join("bad.glb");
    std::fs::write(&bad, b"glTF\x02\0\0\0\x10\0\0\0").unwrap();
    PRTBAKE.fails_with(
        &view_args(&bad, &probe(), &out),
        3,
        "bad.glb: truncated GLB",
    );
    assert!(!out.exists(), "a refused view writes nothing");
    // -o names a file, not a folder.
    PRTBAKE.fails_with(
        &view_args(&three, &probe(), &plain),
        5,
        "plain.usda: cannot write: -o must be a folder",
    );
    // The glTF export refuses a band count the runtime does not take, before the bake.
    let mesh = d.path().join("sphere.off");
    let glb = d.path().join("five.glb");
    PRTBAKE.fails_with(
        &[
            "bake",
            s(&mesh),
            "--probe",
            s(&probe()),
            "--bands",
            "5",
            "-o",
            s(&glb),
        ],
        2,
        "five.glb: 5 bands",
    );
    assert!(!glb.exists());
}
