//! The glTF writer against its reader: what `to_glb` / `to_gltf` write reads back equal (the
//! f32 values are copied, so exactly), and the reader refuses what the export never writes.
//! (The Khronos validator and an independent parser check the files in tests/python/viewer.)

use prt_io::gltf::{self, GltfAsset, GltfMesh};
use prt_io::IoError;

fn asset(channels: usize, bands: usize, vertices: usize) -> GltfAsset {
    let nc = bands * bands;
    let mesh = |name: &str, uv: bool| GltfMesh {
        name: name.into(),
        positions: (0..vertices)
            .map(|i| [i as f32, (i * i) as f32 * 0.5, -1.0])
            .collect(),
        normals: (0..vertices).map(|_| [0.0, 0.6, 0.8]).collect(),
        uv: uv.then(|| {
            (0..vertices)
                .map(|i| [i as f32 * 0.25, 1.0 - i as f32 * 0.125])
                .collect()
        }),
        triangles: (0..vertices as u32 - 2)
            .map(|i| [0, i + 1, i + 2])
            .collect(),
        transfer: (0..vertices * channels * nc)
            .map(|k| (k as f32).sin())
            .collect(),
        error: Some((0..vertices).map(|i| 1e-3 * i as f32).collect()),
        interpolation: "faceVarying".into(),
    };
    GltfAsset {
        meshes: vec![mesh("/World/A", true), mesh("/World/B", false)],
        bands,
        channels,
        kind: "shadowed".into(),
        up_axis: "Z".into(),
        basis: "real orthonormal SH, Condon-Shortley phase, index l(l+1)+m".into(),
        frame: "asset space".into(),
        probe: "sky.exr".into(),
        probe_sh: (0..nc).map(|i| [i as f64, 0.5, -0.25]).collect(),
        generator: "0.1.0".into(),
    }
}

#[test]
fn glb_and_gltf_read_back_equal_for_every_band_count_and_channel_count() {
    let d = tempfile::tempdir().unwrap();
    for channels in [1, 3] {
        for bands in 1..=4 {
            // 70000 vertices on one case: u32 indices.
            let n = if (channels, bands) == (3, 4) {
                70_000
            } else {
                7
            };
            let a = asset(channels, bands, n);
            let glb = d.path().join("a.glb");
            std::fs::write(&glb, gltf::to_glb(&a).unwrap()).unwrap();
            assert_eq!(gltf::read_gltf(&glb).unwrap(), a, "glb {channels} {bands}");
            let text = d.path().join("a.gltf");
            std::fs::write(&text, gltf::to_gltf(&a).unwrap()).unwrap();
            assert_eq!(
                gltf::read_gltf(&text).unwrap(),
                a,
                "gltf {channels} {bands}"
            );
        }
    }
}

#[test]
fn unsupported_band_counts_and_foreign_files_are_refused() {
    assert!(gltf::to_glb(&asset(1, 5, 4))
        .unwrap_err()
        .contains("5 bands"));
    assert!(gltf::check_bands(0).is_err() && gltf::check_bands(4).is_ok());
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("plain.gltf");
    std::fs::write(&p, r#"{"asset":{"version":"2.0"}}"#).unwrap();
    let e = gltf::read_gltf(&p).unwrap_err();
    assert!(
        matches!(e, IoError::Data { .. }) && e.to_string().contains("no baked transfer"),
        "{e}"
    );
    std::fs::write(&p, "not json").unwrap();
    assert!(matches!(
        gltf::read_gltf(&p).unwrap_err(),
        IoError::Input { .. }
    ));
    // A GLB cut short: an input error, never a panic.
    let glb = gltf::to_glb(&asset(1, 2, 5)).unwrap();
    for cut in [3, 12, 20, 40, glb.len() - 4] {
        std::fs::write(&p, &glb[..cut]).unwrap();
        assert!(gltf::read_gltf(&p).is_err(), "cut at {cut}");
    }
}

#[test]
fn attribute_names_follow_the_contract() {
    assert_eq!(gltf::attribute_name(0, 0, 1), "_PRT_T0");
    assert_eq!(gltf::attribute_name(3, 2, 3), "_PRT_T3_B");
    // 3 bands grey: 9 coefficients in three VEC4s; RGB 4 bands: four per channel.
    assert_eq!(asset(1, 3, 4).vec4s(), 3);
    assert_eq!(asset(3, 4, 4).vec4s(), 4);
}
