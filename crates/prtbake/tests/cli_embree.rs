//! `prtbake bake --tracer embree` (built with `--features embree`): the same bake as obvhs.
#![cfg(feature = "embree")]

use std::path::PathBuf;
use std::process::Command;

fn asset(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

fn bake(tracer: &str, out: &std::path::Path) -> serde_json::Value {
    let st = Command::new(env!("CARGO_BIN_EXE_prtbake"))
        .args(["bake", "--quiet", "--samples", "64", "--bands", "3", "--tracer", tracer, "--convention", "blender"])
        .arg(asset("tests/assets/meshes/cow.off"))
        .arg("--probe")
        .arg(asset("tests/assets/probes/courtyard.exr"))
        .arg("-o")
        .arg(out)
        .status()
        .unwrap();
    assert!(st.success(), "prtbake bake --tracer {tracer}: {st}");
    serde_json::from_slice(&std::fs::read(out).unwrap()).unwrap()
}

#[test]
fn embree_bake_matches_obvhs_within_its_error_estimate() {
    // Identical samples (same seed): the two tracers can only differ on rays grazing an edge, so
    // every point's transfer differs by far less than its own standard error (interreflected,
    // 3 bands, 64 samples on the CC0 cow).
    let dir = tempfile::tempdir().unwrap();
    let o = bake("obvhs", &dir.path().join("o.json"));
    let e = bake("embree", &dir.path().join("e.json"));
    assert_eq!(e["report"]["tracer"], "embree");
    assert_eq!(o["report"]["rays"], e["report"]["rays"]);
    let (to, te) = (o["transfer"].as_array().unwrap(), e["transfer"].as_array().unwrap());
    let se = e["transfer_error"].as_array().unwrap();
    assert_eq!(to.len(), te.len());
    let nc = to.len() / se.len();
    for p in 0..se.len() {
        let d: f64 = (0..nc)
            .map(|k| (to[p * nc + k].as_f64().unwrap() - te[p * nc + k].as_f64().unwrap()).powi(2))
            .sum::<f64>()
            .sqrt();
        let s = se[p].as_f64().unwrap();
        // Plus 1e-6: bounced light is interpolated at the hit's barycentrics, which the two f32
        // kernels round differently (~1e-6), also at points whose direct part is exact (stderr 0).
        assert!(d <= 0.25 * s + 1e-6, "point {p}: |obvhs - embree| {d:e} vs stderr {s:e}");
    }
}
