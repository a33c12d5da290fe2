//! `prtbake bake --tracer embree` (built with `--features embree`): the same bake as obvhs.
#![cfg(feature = "embree")]

use prt_test_support::cli::{asset, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

fn bake(tracer: &str, out: &std::path::Path) -> serde_json::Value {
    let st = PRTBAKE
        .cmd()
        .args([
            "bake",
            "--quiet",
            "--samples",
            "64",
            "--bands",
            "3",
            "--tracer",
            tracer,
            "--convention",
            "blender",
        ])
        .arg(asset("meshes/cow.off"))
        .arg("--probe")
        .arg(asset("probes/courtyard.exr"))
        .arg("-o")
        .arg(out)
        .status()
        .unwrap();
    assert!(st.success(), "prtbake bake --tracer {tracer}: {st}");
    serde_json::from_slice(&std::fs::read(out).unwrap()).unwrap()
}

/// Per point: |obvhs - other| (L2 over the coefficients) and the bake's standard error.
fn differences(o: &serde_json::Value, e: &serde_json::Value) -> Vec<(f64, f64)> {
    assert_eq!(o["report"]["rays"], e["report"]["rays"]);
    let (to, te) = (
        o["transfer"].as_array().unwrap(),
        e["transfer"].as_array().unwrap(),
    );
    let se = e["transfer_error"].as_array().unwrap();
    assert_eq!(to.len(), te.len());
    let nc = to.len() / se.len();
    (0..se.len())
        .map(|p| {
            let d: f64 = (0..nc)
                .map(|k| {
                    (to[p * nc + k].as_f64().unwrap() - te[p * nc + k].as_f64().unwrap()).powi(2)
                })
                .sum::<f64>()
                .sqrt();
            (d, se[p].as_f64().unwrap())
        })
        .collect()
}

#[test]
fn embree_watertight_bake_is_bit_identical_to_obvhs() {
    // `--tracer embree` runs prt-core's watertight test inside Embree's BVH: the same hits as
    // obvhs bit for bit, so the same transfer (interreflected, 3 bands, 64 samples, the CC0 cow).
    let dir = tempfile::tempdir().unwrap();
    let o = bake("obvhs", &dir.path().join("o.json"));
    let e = bake("embree", &dir.path().join("e.json"));
    assert_eq!(e["report"]["tracer"], "embree");
    assert_eq!(o["transfer"], e["transfer"]);
    assert_eq!(o["transfer_error"], e["transfer_error"]);
}

#[test]
fn embree_triangles_bake_matches_obvhs_within_its_error_estimate() {
    // Identical samples (same seed): Embree's own triangles can only differ from obvhs on rays
    // grazing an edge or a vertex, so every point's transfer differs by far less than its own
    // standard error.
    let dir = tempfile::tempdir().unwrap();
    let o = bake("obvhs", &dir.path().join("o.json"));
    let e = bake("embree-triangles", &dir.path().join("e.json"));
    assert_eq!(e["report"]["tracer"], "embree-triangles");
    for (p, (d, s)) in differences(&o, &e).into_iter().enumerate() {
        // Plus 1e-6: bounced light is interpolated at the hit's barycentrics, which the two f32
        // kernels round differently (~1e-6), also at points whose direct part is exact (stderr 0).
        assert!(
            d <= 0.25 * s + 1e-6,
            "point {p}: |obvhs - embree| {d:e} vs stderr {s:e}"
        );
    }
}
