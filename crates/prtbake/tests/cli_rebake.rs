//! Rebakes of a baked asset (issue 24, defect 7): what an earlier bake authored (primvars,
//! materials, texture readers, bindings) is replaced or blocked by the new layer, never mixed
//! with it. The oracle of "the new bake only" is a fresh bake of the original asset (or a
//! flattened one, which copies nothing prtbake authored) with the same settings and seed: the
//! same meshes give the same values, so the comparisons are exact.

use prt_io::usd::prior_bake::read_prior_bake;
use prt_io::usd::prt_read::read_baked_usd;
use prt_test_support::cli::{asset, ok, Bin};
use std::path::{Path, PathBuf};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

/// A floor with UVs and a card above it (so that transfer is shadowed).
const SCENE: &str = r#"#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "World"
{
    def Mesh "Floor"
    {
        int[] faceVertexCounts = [4, 4, 4, 4]
        int[] faceVertexIndices = [0, 1, 4, 3, 1, 2, 5, 4, 3, 4, 7, 6, 4, 5, 8, 7]
        point3f[] points = [(-1, -1, 0), (0, -1, 0), (1, -1, 0), (-1, 0, 0), (0, 0, 0), (1, 0, 0), (-1, 1, 0), (0, 1, 0), (1, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (0.5, 0), (1, 0), (0, 0.5), (0.5, 0.5), (1, 0.5), (0, 1), (0.5, 1), (1, 1)] (
            interpolation = "vertex"
        )
    }

    def Mesh "Card"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 3, 2, 1]
        point3f[] points = [(-0.3, -0.3, 0.4), (0.3, -0.3, 0.4), (0.3, 0.3, 0.4), (-0.3, 0.3, 0.4)]
        texCoord2f[] primvars:st = [(0.1, 0.1), (0.9, 0.1), (0.9, 0.9), (0.1, 0.9)] (
            interpolation = "vertex"
        )
    }
}
"#;

fn scene(dir: &Path) -> PathBuf {
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let p = dir.join("src/scene.usda");
    std::fs::write(&p, SCENE).unwrap();
    p
}

/// `prtbake --json bake ASSET ... -o OUT FLAGS`; returns the JSON log lines.
fn bake(input: &Path, out: &Path, flags: &[&str]) -> Vec<serde_json::Value> {
    let o = ok(PRTBAKE
        .cmd()
        .args(["--json", "bake"])
        .arg(input)
        .arg("--probe")
        .arg(asset("probes/studio.exr"))
        .args(["--samples", "16", "-o"])
        .arg(out)
        .args(flags)
        .output()
        .unwrap());
    String::from_utf8_lossy(&o.stderr)
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// The `replaced` event's prims: (prim path, opinion names).
fn replaced(log: &[serde_json::Value]) -> Vec<(String, Vec<String>)> {
    let ev: Vec<_> = log.iter().filter(|l| l["event"] == "replaced").collect();
    assert_eq!(ev.len(), 1, "{log:?}");
    let prims = ev[0]["replaced"]["prims"].as_array().unwrap();
    prims
        .iter()
        .map(|p| {
            let names = p["names"].as_array().unwrap();
            assert_eq!(p["count"].as_u64().unwrap() as usize, names.len());
            let names = names.iter().map(|n| n.as_str().unwrap().to_string());
            (p["prim"].as_str().unwrap().to_string(), names.collect())
        })
        .collect()
}

/// The issue's reproduction: `--bands 4 --glossy --flatten`, then that output rebaked at 3
/// bands: the rebake reads back as the 3-band bake alone (no stale 4-band matrix, which the
/// reader would refuse: elementSize 256 is not 3⁴), equal to the same bake written flattened,
/// and renders; the log and the report say what was replaced.
#[test]
fn rebake_of_a_flattened_glossy_bake_reads_as_the_new_bake_only() {
    let d = tempfile::tempdir().unwrap();
    let src = scene(d.path());
    for ext in ["usda", "usdc"] {
        let first = d.path().join(format!("first.{ext}"));
        bake(&src, &first, &["--bands", "4", "--glossy", "--flatten"]);
        let second = d.path().join(format!("second.{ext}"));
        let report = d.path().join(format!("report_{ext}.json"));
        let log = bake(
            &first,
            &second,
            &["--bands", "3", "--report", report.to_str().unwrap()],
        );
        let flat = d.path().join(format!("flat.{ext}"));
        bake(&first, &flat, &["--bands", "3", "--flatten"]);

        let got = read_baked_usd(&second).unwrap();
        let want = read_baked_usd(&flat).unwrap();
        assert_eq!(got.bands(), 3);
        assert_eq!(got.primvars, want.primvars);
        assert!(got
            .primvars
            .iter()
            .flatten()
            .all(|p| p.primvars.matrix.is_none()));

        let names = replaced(&log);
        for prim in ["/World/Floor", "/World/Card"] {
            let (_, n) = names.iter().find(|(p, _)| p == prim).expect(prim);
            let mut n = n.clone();
            n.sort();
            assert_eq!(
                n,
                [
                    // The first bake's mtlx material binding and 4-band vector primvars too.
                    "material:binding:prtbake",
                    "primvars:prt:transfer",
                    "primvars:prt:transferError",
                    "primvars:prt:transferMatrix",
                    "primvars:prt_transferV0",
                    "primvars:prt_transferV1",
                    "primvars:prt_transferV2",
                    "primvars:prt_transferV3"
                ],
                "{prim}"
            );
        }
        let rep: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&report).unwrap()).unwrap();
        // Per mesh its 8 names above, and the first bake's mtlx material: the material (prim
        // and output), MtlxSurface (prim, id, emission) and MtlxTransfer (prim, 4 info
        // attributes, 16 lights); plus the scope.
        let per_prim = 8 + 2 + 3 + (1 + 4 + 16);
        assert_eq!(
            rep["replaced"]["count"],
            2 * per_prim + 1,
            "{}",
            rep["replaced"]
        );

        let png = d.path().join(format!("render_{ext}.png"));
        ok(PRTBAKE
            .cmd()
            .arg("render")
            .arg(&second)
            .arg("--probe")
            .arg(asset("probes/studio.exr"))
            .args(["--width", "32", "--height", "24", "-o"])
            .arg(&png)
            .output()
            .unwrap());
    }
}

/// An RGB texture bake rebaked grey: the prtbake opinions the composed rebake shows (primvars,
/// the material network with its readers and inputs, the binding) are exactly those of a fresh
/// grey bake of the asset; the RGB bake had more texture readers, which the log lists.
#[test]
fn grey_texture_rebake_of_an_rgb_texture_bake_shows_only_the_new_network() {
    let d = tempfile::tempdir().unwrap();
    let src = scene(d.path());
    let common = [
        "--bands",
        "3",
        "--transfer",
        "interreflected",
        "--texture-size",
        "16",
    ];
    let with = |albedo: &'static str| [&common[..], &["--albedo", albedo]].concat();
    for ext in ["usda", "usdc"] {
        let first = d.path().join(format!("first.{ext}"));
        bake(&src, &first, &with("0.8,0.4,0.2"));
        let second = d.path().join(format!("second.{ext}"));
        let log = bake(&first, &second, &with("0.5"));
        let fresh = d.path().join(format!("fresh.{ext}"));
        bake(&src, &fresh, &with("0.5"));

        let earlier = read_prior_bake(&first).unwrap();
        let got = read_prior_bake(&second).unwrap();
        let want = read_prior_bake(&fresh).unwrap();
        let readers = |p: &prt_io::usd::prior_bake::PriorBake| {
            p.prims
                .iter()
                .filter(|q| q.path.contains("/PrtTransfer_Floor/Tex"))
                .count()
        };
        assert!(readers(&earlier) > readers(&want) && readers(&want) > 0);
        // Asset values differ only in the output's name; the flags say they have values.
        assert_eq!(got.prims, want.prims);
        let names = replaced(&log);
        let gone = format!(
            "/World/PrtBakeMaterials/PrtTransfer_Floor/Tex{}",
            readers(&earlier) - 1
        );
        assert!(
            names.iter().any(|(p, n)| *p == gone && n[0] == "(prim)"),
            "{names:?}"
        );

        let b = read_baked_usd(&second).unwrap();
        let f = read_baked_usd(&fresh).unwrap();
        assert_eq!(b.primvars, f.primvars);
        for (t, w) in b.textures.iter().zip(&f.textures) {
            let (t, w) = (t.as_ref().unwrap(), w.as_ref().unwrap());
            assert!(t.full.starts_with(d.path()) && t.full.is_file());
            assert!(
                t.full.to_string_lossy().contains("second"),
                "{}",
                t.full.display()
            );
            assert_eq!(
                (t.width, t.height, &t.triangle_uvs),
                (w.width, w.height, &w.triangle_uvs)
            );
        }
    }
}

/// Override on override: a 4-band glossy texture bake (an override layer), rebaked per vertex
/// at 3 bands over it: composes to exactly a fresh 3-band bake of the asset (no matrix, no
/// material, no prtbake binding).
#[test]
fn override_on_override_rebake_composes_to_the_second_bake_only() {
    let d = tempfile::tempdir().unwrap();
    let src = scene(d.path());
    for ext in ["usda", "usdc"] {
        let first = d.path().join(format!("first.{ext}"));
        bake(
            &src,
            &first,
            &["--bands", "4", "--glossy", "--texture-size", "16"],
        );
        let second = d.path().join(format!("second.{ext}"));
        bake(&first, &second, &["--bands", "3"]);
        let fresh = d.path().join(format!("fresh.{ext}"));
        bake(&src, &fresh, &["--bands", "3"]);

        assert_eq!(
            read_prior_bake(&second).unwrap().prims,
            read_prior_bake(&fresh).unwrap().prims
        );
        let got = read_baked_usd(&second).unwrap();
        let want = read_baked_usd(&fresh).unwrap();
        assert_eq!(got.primvars, want.primvars);
        assert_eq!(got.bands(), 3);
        assert!(
            got.textures.iter().all(Option::is_none),
            "{:?}",
            got.textures
        );
        assert!(got.texture_notes.is_empty(), "{:?}", got.texture_notes);
    }
}
