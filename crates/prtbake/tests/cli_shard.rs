//! Farm bakes: `prtbake bake --shard I/N` + `prtbake merge` against the single-process bake.
//!
//! The oracle is the single-process bake itself: the merged output must be *byte*-identical
//! (JSON), or identical but for the two wall-clock entries of the USD layer's customLayerData
//! (`prtbake:seconds`, and the timings inside `prtbake:report`), for N = 1, 3 and 4 shards on a
//! mesh of 121 points (neither 3 nor 4 divides it), for every kind of bake whose data flows
//! differently through the shards: shadowed, interreflected grey, shadowed glossy (glossy
//! computed shard-side) and interreflected RGB glossy (RGB solve, glossy computed by the merge).
//! No tolerance: the per-point work is seeded by the point, never by the shard.

use std::path::{Path, PathBuf};
use std::process::Output;

use prt_test_support::cli::{asset, succeeded, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

fn probe() -> PathBuf {
    asset("probes/courtyard.exr")
}

/// An 11 x 11 bumpy height field over [-1, 1]² (121 points, 200 triangles, facing +z): its
/// valleys see the hills, so shadows and interreflections are non-trivial.
fn terrain(dir: &Path, name: &str, bump: f64) -> PathBuf {
    const G: usize = 11;
    let mut t = format!("OFF\n{} {} 0\n", G * G, 2 * (G - 1) * (G - 1));
    for j in 0..G {
        for i in 0..G {
            let (x, y) = (
                2.0 * i as f64 / (G - 1) as f64 - 1.0,
                2.0 * j as f64 / (G - 1) as f64 - 1.0,
            );
            let z = bump * (3.0 * x).sin() * (2.5 * y).cos() + 0.2 * x * y;
            t += &format!("{x} {y} {z}\n");
        }
    }
    for j in 0..G - 1 {
        for i in 0..G - 1 {
            let v = |di: usize, dj: usize| (j + dj) * G + i + di;
            t += &format!(
                "3 {} {} {}\n3 {} {} {}\n",
                v(0, 0),
                v(1, 0),
                v(1, 1),
                v(0, 0),
                v(1, 1),
                v(0, 1)
            );
        }
    }
    let p = dir.join(name);
    std::fs::write(&p, t).unwrap();
    p
}

/// The same height field as a USD stage: `/World/Terrain` under a default prim, Z up.
fn terrain_usda(dir: &Path) -> PathBuf {
    let off = std::fs::read_to_string(terrain(dir, "t.off", 0.35)).unwrap();
    let mut lines = off.lines().skip(2);
    let pts: Vec<String> = lines
        .by_ref()
        .take(121)
        .map(|l| format!("({})", l.replace(' ', ", ")))
        .collect();
    let idx: Vec<String> = lines.map(|l| l[2..].replace(' ', ", ")).collect();
    let t = format!(
        "#usda 1.0\n(\n    defaultPrim = \"World\"\n    upAxis = \"Z\"\n)\n\ndef Xform \"World\"\n{{\n    def Mesh \"Terrain\"\n    {{\n        \
         int[] faceVertexCounts = [{}]\n        int[] faceVertexIndices = [{}]\n        point3f[] points = [{}]\n    }}\n}}\n",
        vec!["3"; idx.len()].join(", "),
        idx.join(", "),
        pts.join(", ")
    );
    let p = dir.join("terrain.usda");
    std::fs::write(&p, t).unwrap();
    p
}

fn bake(asset: &Path, flags: &[&str], extra: &[&str], out: &Path) -> Output {
    PRTBAKE
        .cmd()
        .arg("bake")
        .arg(asset)
        .arg("--probe")
        .arg(probe())
        .args(flags)
        .args(extra)
        .arg("-q")
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

/// Bakes `asset` in `n` shards into `dir/<tag>_<i>.prtshard`.
fn shards(asset: &Path, flags: &[&str], dir: &Path, tag: &str, n: usize) -> Vec<PathBuf> {
    (0..n)
        .map(|i| {
            let p = dir.join(format!("{tag}_{i}.prtshard"));
            succeeded(
                bake(asset, flags, &["--shard", &format!("{i}/{n}")], &p),
                "shard bake",
            );
            p
        })
        .collect()
}

fn merge(shards: &[PathBuf], out: &Path) -> Output {
    PRTBAKE
        .cmd()
        .arg("merge")
        .args(shards)
        .arg("-q")
        .arg("-o")
        .arg(out)
        .output()
        .unwrap()
}

/// The USD layer without its wall-clock entries.
fn usd_without_timings(p: &Path) -> String {
    let t = std::fs::read_to_string(p).unwrap();
    let kept: Vec<&str> = t
        .lines()
        .filter(|l| !l.contains("\"prtbake:seconds\"") && !l.contains("\"prtbake:report\""))
        .collect();
    assert_eq!(
        t.lines().count(),
        kept.len() + 2,
        "{}: expected one seconds and one report entry",
        p.display()
    );
    kept.join("\n")
}

#[test]
fn merged_shards_equal_the_single_process_bake() {
    let d = tempfile::tempdir().unwrap();
    let asset = terrain(d.path(), "terrain.off", 0.35);
    let base = ["--bands", "3", "--samples", "24", "--seed", "5"];
    // Shard-side data only (shadowed), the solve (interreflected), glossy computed shard-side
    // (shadowed glossy), and RGB transfer with glossy computed by the merge from the solved
    // transfer (interreflected RGB glossy).
    let cases: [(&str, &[&str]); 4] = [
        ("shadowed", &["--transfer", "shadowed"]),
        (
            "inter",
            &["--transfer", "interreflected", "--albedo", "0.9"],
        ),
        ("glossy", &["--transfer", "shadowed", "--glossy"]),
        (
            "rgbglossy",
            &[
                "--transfer",
                "interreflected",
                "--albedo",
                "0.9,0.5,0.2",
                "--glossy",
            ],
        ),
    ];
    for (tag, kind) in cases {
        let flags: Vec<&str> = base.iter().chain(kind).copied().collect();
        let single_json = d.path().join(format!("{tag}.json"));
        succeeded(bake(&asset, &flags, &[], &single_json), "single bake");
        let want_json = std::fs::read(&single_json).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&want_json).unwrap();
        assert_eq!(v["points"], 121);
        assert_eq!(v["channels"], if tag == "rgbglossy" { 3 } else { 1 });
        if tag == "inter" || tag == "rgbglossy" {
            assert!(
                v["report"]["solver"]["iterations"].as_u64().unwrap() > 0,
                "{tag}: the solve must run"
            );
        }
        if tag.ends_with("glossy") {
            assert!(
                v["transfer_matrix"].is_array(),
                "{tag}: glossy matrices expected"
            );
        }
        for n in [1, 3, 4] {
            let parts = shards(&asset, &flags, d.path(), &format!("{tag}{n}"), n);
            // Any order of the shard files.
            let mut order = parts.clone();
            order.reverse();
            let mj = d.path().join(format!("{tag}_{n}_merged.json"));
            succeeded(merge(&order, &mj), "merge json");
            assert!(
                std::fs::read(&mj).unwrap() == want_json,
                "{tag}, {n} shards: merged JSON differs from the single-process bake"
            );
            // USD once per kind of data flow that differs in the layer (glossy primvars or not).
            if n == 3 && (tag == "inter" || tag == "rgbglossy") {
                let single_usd = d.path().join(format!("{tag}.usda"));
                succeeded(bake(&asset, &flags, &[], &single_usd), "single bake usd");
                let want_usd = usd_without_timings(&single_usd);
                assert!(
                    want_usd.contains("primvars:prt:transfer"),
                    "{tag}: transfer primvar"
                );
                assert_eq!(
                    want_usd.contains("primvars:prt:transferMatrix"),
                    tag == "rgbglossy",
                    "{tag}: glossy primvar"
                );
                let mu = d.path().join(format!("{tag}_{n}_merged.usda"));
                succeeded(merge(&parts, &mu), "merge usd");
                assert_eq!(
                    usd_without_timings(&mu),
                    want_usd,
                    "{tag}, {n} shards: merged USD differs"
                );
            }
        }
    }
}

/// A USD asset baked to an override layer (`--prim`, sublayer path relative to the output).
#[test]
fn usd_asset_override_layer_merges_identically() {
    let d = tempfile::tempdir().unwrap();
    let asset = terrain_usda(d.path());
    let flags = [
        "--prim",
        "/World/Terrain",
        "--bands",
        "3",
        "--samples",
        "16",
        "--albedo",
        "0.8,0.7,0.6",
    ];
    let single = d.path().join("single.usda");
    succeeded(bake(&asset, &flags, &[], &single), "single bake");
    let want = usd_without_timings(&single);
    assert!(
        want.contains("subLayers") && want.contains("primvars:prt:transfer"),
        "{want:.400}"
    );
    let parts = shards(&asset, &flags, d.path(), "u", 3);
    let merged = d.path().join("merged.usda");
    succeeded(merge(&parts, &merged), "merge");
    assert_eq!(usd_without_timings(&merged), want);
}

/// Relative paths: shards baked in the asset's folder, merged from another folder, give what
/// the single bake in the asset's folder gives (same `asset`/`probe` strings in the output).
#[test]
fn relative_paths_resolve_against_the_shards_folder() {
    let d = tempfile::tempdir().unwrap();
    terrain(d.path(), "terrain.off", 0.35);
    std::fs::copy(probe(), d.path().join("sky.exr")).unwrap();
    let run = |args: &[&str], cwd: &Path| {
        succeeded(
            PRTBAKE
                .cmd()
                .args(args)
                .args(["-q", "--bands", "2", "--samples", "16"])
                .current_dir(cwd)
                .output()
                .unwrap(),
            "bake",
        )
    };
    run(
        &[
            "bake",
            "terrain.off",
            "--probe",
            "sky.exr",
            "-o",
            "single.json",
        ],
        d.path(),
    );
    run(
        &[
            "bake",
            "terrain.off",
            "--probe",
            "sky.exr",
            "--shard",
            "0/2",
            "-o",
            "s0.prtshard",
        ],
        d.path(),
    );
    run(
        &[
            "bake",
            "terrain.off",
            "--probe",
            "sky.exr",
            "--shard",
            "1/2",
            "-o",
            "s1.prtshard",
        ],
        d.path(),
    );
    let elsewhere = tempfile::tempdir().unwrap();
    let mut o = PRTBAKE.cmd();
    o.arg("merge")
        .arg(d.path().join("s0.prtshard"))
        .arg(d.path().join("s1.prtshard"))
        .args(["-q", "-o", "merged.json"]);
    succeeded(o.current_dir(elsewhere.path()).output().unwrap(), "merge");
    let want = std::fs::read(d.path().join("single.json")).unwrap();
    assert!(std::fs::read(elsewhere.path().join("merged.json")).unwrap() == want);
    assert!(String::from_utf8_lossy(&want).contains("\"asset\":\"terrain.off\""));
}

fn assert_refused(o: &Output, code: i32, names: &[&str], out: &Path) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{err}");
    for n in names {
        assert!(err.contains(n), "stderr should name {n}: {err}");
    }
    assert!(
        !out.exists(),
        "{} written by a refused merge",
        out.display()
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn merge_refuses_incomplete_foreign_and_corrupt_shards() {
    let d = tempfile::tempdir().unwrap();
    let asset = terrain(d.path(), "terrain.off", 0.35);
    let flags = [
        "--bands",
        "2",
        "--samples",
        "16",
        "--transfer",
        "interreflected",
    ];
    let s = shards(&asset, &flags, d.path(), "a", 3);
    let out = d.path().join("out.json");
    let name = |p: &PathBuf| p.file_name().unwrap().to_string_lossy().into_owned();

    // Missing shard 1/3.
    assert_refused(
        &merge(&[s[0].clone(), s[2].clone()], &out),
        4,
        &["1/3", "missing", &name(&s[0])],
        &out,
    );
    // Duplicate: the same shard under two names.
    let dup = d.path().join("copy_of_a_2.prtshard");
    std::fs::copy(&s[2], &dup).unwrap();
    assert_refused(
        &merge(
            &[s[0].clone(), s[1].clone(), s[2].clone(), dup.clone()],
            &out,
        ),
        4,
        &["duplicate", &name(&dup), &name(&s[2])],
        &out,
    );
    // Other settings (seed), and another split (4 shards).
    let other_seed = shards(
        &asset,
        &[&flags[..], &["--seed", "9"]].concat(),
        d.path(),
        "seed",
        3,
    );
    // The message names the argument that differs and both values.
    assert_refused(
        &merge(&[s[0].clone(), other_seed[1].clone(), s[2].clone()], &out),
        4,
        &[
            "different bake",
            &name(&other_seed[1]),
            "argument --seed (9 here",
        ],
        &out,
    );
    // The byte comparison of the other test has teeth: another seed gives another output.
    let (m1, m2) = (d.path().join("m1.json"), d.path().join("m2.json"));
    succeeded(merge(&s, &m1), "merge");
    succeeded(merge(&other_seed, &m2), "merge");
    assert!(std::fs::read(&m1).unwrap() != std::fs::read(&m2).unwrap());
    let four = d.path().join("four_2.prtshard");
    succeeded(
        bake(&asset, &flags, &["--shard", "2/4"], &four),
        "shard bake",
    );
    assert_refused(
        &merge(&[s[0].clone(), s[1].clone(), four.clone()], &out),
        4,
        &["shard count", &name(&four)],
        &out,
    );
    // Another mesh of the same point count elsewhere (its path is part of the bake).
    let sub = d.path().join("sub");
    std::fs::create_dir(&sub).unwrap();
    let moved = terrain(&sub, "terrain.off", 0.3);
    let other_mesh = d.path().join("mesh_2.prtshard");
    succeeded(
        bake(&moved, &flags, &["--shard", "2/3"], &other_mesh),
        "shard bake",
    );
    assert_refused(
        &merge(&[s[0].clone(), s[1].clone(), other_mesh.clone()], &out),
        4,
        &["different bake", &name(&other_mesh)],
        &out,
    );

    // Corrupt files: one flipped payload byte, truncation, not a shard at all: exit 3.
    let mut bytes = std::fs::read(&s[1]).unwrap();
    let flipped = d.path().join("flipped.prtshard");
    let k = bytes.len() - 100;
    bytes[k] ^= 0x10;
    std::fs::write(&flipped, &bytes).unwrap();
    assert_refused(
        &merge(&[s[0].clone(), flipped.clone(), s[2].clone()], &out),
        3,
        &["flipped.prtshard", "checksum"],
        &out,
    );
    let cut = d.path().join("cut.prtshard");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert_refused(
        &merge(&[s[0].clone(), cut.clone(), s[2].clone()], &out),
        3,
        &["cut.prtshard"],
        &out,
    );
    let junk = d.path().join("junk.prtshard");
    std::fs::write(&junk, b"{\"not\": \"a shard\"}").unwrap();
    assert_refused(
        &merge(&[s[0].clone(), junk.clone(), s[2].clone()], &out),
        3,
        &["junk.prtshard", "PRTSHARD"],
        &out,
    );
    assert_refused(
        &merge(
            &[s[0].clone(), d.path().join("nope.prtshard"), s[2].clone()],
            &out,
        ),
        3,
        &["nope.prtshard"],
        &out,
    );

    // The asset changed between the shards and the merge: refused, naming the asset.
    let mut t = std::fs::read_to_string(&asset).unwrap();
    t = t.replacen("\n-1 -1 ", "\n-1.5 -1 ", 1);
    std::fs::write(&asset, &t).unwrap();
    assert_refused(&merge(&s, &out), 4, &["terrain.off", "changed"], &out);
    // Same arguments, same path, other content: the shards' fingerprints disagree.
    let changed = d.path().join("changed_2.prtshard");
    succeeded(
        bake(&asset, &flags, &["--shard", "2/3"], &changed),
        "shard bake",
    );
    assert_refused(
        &merge(&[s[0].clone(), s[1].clone(), changed.clone()], &out),
        4,
        &["different bake", "fingerprints", &name(&changed)],
        &out,
    );
}

/// A USD quad whose material's diffuseColor is the texture `albedo.png` (one texel).
fn textured_quad(dir: &Path, rgb: [u8; 3]) -> PathBuf {
    let png = dir.join("albedo.png");
    let f = std::fs::File::create(&png).unwrap();
    let mut e = png::Encoder::new(f, 1, 1);
    e.set_color(png::ColorType::Rgb);
    e.write_header().unwrap().write_image_data(&rgb).unwrap();
    let usda = dir.join("quad.usda");
    std::fs::write(
        &usda,
        r#"#usda 1.0
(
    defaultPrim = "World"
)

def Xform "World"
{
    def Mesh "Quad"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "vertex"
        )
        rel material:binding = </World/Looks/Mat>
    }

    def Scope "Looks"
    {
        def Material "Mat"
        {
            token outputs:surface.connect = </World/Looks/Mat/Surface.outputs:surface>

            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor.connect = </World/Looks/Mat/Tex.outputs:rgb>
                token outputs:surface
            }

            def Shader "Tex"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./albedo.png@
                float2 inputs:st.connect = </World/Looks/Mat/St.outputs:result>
                float3 outputs:rgb
            }

            def Shader "St"
            {
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname = "st"
                float2 outputs:result
            }
        }
    }
}
"#,
    )
    .unwrap();
    usda
}

#[test]
fn a_merge_names_the_albedo_texture_that_changed() {
    let d = tempfile::tempdir().unwrap();
    let asset = textured_quad(d.path(), [200, 100, 50]);
    let flags = ["--bands", "2", "--samples", "16"];
    let s = shards(&asset, &flags, d.path(), "t", 2);
    let out = d.path().join("out.json");
    succeeded(merge(&s, &out), "merge");
    std::fs::remove_file(&out).unwrap();
    // Another colour in the texture, the asset file unchanged: the texture is named, not the
    // scene file.
    textured_quad(d.path(), [10, 100, 50]);
    let o = merge(&s, &out);
    assert_refused(&o, 4, &["albedo.png", "changed since the shards"], &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("the asset changed"), "{err}");
}

#[test]
fn shard_flag_is_checked() {
    let d = tempfile::tempdir().unwrap();
    let asset = terrain(d.path(), "terrain.off", 0.35);
    let flags = ["--bands", "2", "--samples", "8"];
    for bad in ["3/3", "1", "a/b", "0/0", "-1/2"] {
        let out = d.path().join("x.prtshard");
        let o = bake(&asset, &flags, &["--shard", bad], &out);
        assert_eq!(
            o.status.code(),
            Some(2),
            "--shard {bad}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!out.exists());
    }
    // A shard goes to .prtshard, a merge to .usda/.json only.
    let o = bake(
        &asset,
        &flags,
        &["--shard", "0/2"],
        &d.path().join("x.json"),
    );
    assert_eq!(o.status.code(), Some(2));
    let s = shards(&asset, &flags, d.path(), "b", 1);
    assert_eq!(
        merge(&s, &d.path().join("x.prtshard")).status.code(),
        Some(2)
    );
    assert_eq!(
        merge(&s, &d.path().join("no_such_dir/x.json"))
            .status
            .code(),
        Some(5)
    );
}
