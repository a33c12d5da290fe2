//! End-to-end tests of texture bakes (`prtbake bake --texture-size`): USD scenes with UV sets
//! in, per-texel OpenEXR transfer wired into USD out.
//!
//! Oracles:
//! - A floor under a square occluder (a quad each, uniform sky of radiance 1): the shadowed DC
//!   coefficient at a texel is `ρ Y00 (1 - F)`, `F` the exact point-to-polygon form factor of
//!   the occluder at the texel centre's surface point (Lambert's formula). Tolerance: 5 times
//!   the texel's reported error (its noise; shadowed transfer has no discretisation part).
//! - The per-texel transfer looked up bilinearly at the vertices' UVs against the per-vertex
//!   bake of the same run: within 5 combined reported errors plus the bilinear interpolation
//!   error of a smooth field over half a texel (bounded below).

use prt_core::bake::analytic_scenes::polygon_form_factor;
use prt_io::texture::read_exr_channels;
use prt_test_support::cli::{ok, texture, texture_name, write_exr, Bin};
use std::path::{Path, PathBuf};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));
const Y00: f64 = 0.282_094_791_773_878_14;

fn white_probe(dir: &Path) -> PathBuf {
    let p = dir.join("white.exr");
    write_exr(&p, 512, 256, |_, _| [1.0; 3]);
    p
}

/// The floor `[-1, 1]²` at z = 0 as an `n x n` grid with planar UVs (`u = (x + 1)/2`, vertex
/// interpolation), and the occluder `[-0.25, 0.25]²` at height `h` facing down, its UVs a
/// faceVarying indexed chart covering `[0.25, 0.75]²`.
fn floor_usda(dir: &Path, n: usize, h: f64) -> PathBuf {
    let mut pts = Vec::new();
    let mut st = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
            pts.push(format!("({}, {}, 0)", 2.0 * u - 1.0, 2.0 * v - 1.0));
            st.push(format!("({u}, {v})"));
        }
    }
    let mut idx = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let k = j * (n + 1) + i;
            idx.push(format!("{}, {}, {}, {}", k, k + 1, k + n + 2, k + n + 1));
        }
    }
    let text = format!(
        r#"#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "World"
{{
    def Mesh "Floor"
    {{
        int[] faceVertexCounts = [{counts}]
        int[] faceVertexIndices = [{idx}]
        point3f[] points = [{pts}]
        texCoord2f[] primvars:st = [{st}] (
            interpolation = "vertex"
        )
    }}

    def Mesh "Occluder"
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 3, 2, 1]
        point3f[] points = [(-0.25, -0.25, {h}), (0.25, -0.25, {h}), (0.25, 0.25, {h}), (-0.25, 0.25, {h})]
        texCoord2f[] primvars:st = [(0.25, 0.25), (0.75, 0.25), (0.75, 0.75), (0.25, 0.75)] (
            interpolation = "faceVarying"
        )
        int[] primvars:st:indices = [0, 3, 2, 1]
    }}
}}
"#,
        counts = vec!["4"; n * n].join(", "),
        idx = idx.join(", "),
        pts = pts.join(", "),
        st = st.join(", "),
    );
    let p = dir.join("floor.usda");
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs `prtbake bake ASSET --probe PROBE FLAGS -o OUT` and asserts that it succeeded.
fn bake(asset: &Path, probe: &Path, flags: &[&str], out: &Path) -> std::process::Output {
    ok(PRTBAKE
        .cmd()
        .arg("bake")
        .arg(asset)
        .arg("--probe")
        .arg(probe)
        .args(flags)
        .arg("-o")
        .arg(out)
        .output()
        .unwrap())
}

fn channel<'a>(c: &'a prt_io::texture::ExrChannels, name: &str) -> &'a [f32] {
    &c.channels
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no channel {name}"))
        .1
}

#[test]
fn shadowed_texels_match_the_polygon_form_factor() {
    let dir = tempfile::tempdir().unwrap();
    let probe = white_probe(dir.path());
    let asset = floor_usda(dir.path(), 1, 0.3);
    let out = dir.path().join("out.usda");
    bake(
        &asset,
        &probe,
        &[
            "--transfer",
            "shadowed",
            "--bands",
            "3",
            "--samples",
            "1024",
            "--texture-size",
            "16",
        ],
        &out,
    );
    let full = read_exr_channels(&texture(dir.path(), "out.World.Floor.transfer")).unwrap();
    assert_eq!((full.width, full.height), (16, 16));
    let (t0, err, mask) = (
        channel(&full, "transfer.0"),
        channel(&full, "error"),
        channel(&full, "mask"),
    );
    let h = 0.3;
    let quad = [
        [-0.25, -0.25, h],
        [0.25, -0.25, h],
        [0.25, 0.25, h],
        [-0.25, 0.25, h],
    ];
    let (mut worst, mut shadowed) = (0.0f64, 0);
    for j in 0..16 {
        for i in 0..16 {
            let k = j * 16 + i;
            assert_eq!(mask[k], 1.0, "the floor's chart covers every texel");
            // Texel centre (u, v) and the floor point it maps to.
            let (u, v) = ((i as f64 + 0.5) / 16.0, 1.0 - (j as f64 + 0.5) / 16.0);
            let p = [2.0 * u - 1.0, 2.0 * v - 1.0, 0.0];
            let f = polygon_form_factor(p, [0.0, 0.0, 1.0], &quad).abs();
            let want = 0.8 * Y00 * (1.0 - f);
            let (got, e) = (f64::from(t0[k]), f64::from(err[k]));
            assert!(e > 0.0 && e < 0.01, "texel ({i}, {j}): error {e}");
            assert!(
                (got - want).abs() <= 5.0 * e,
                "texel ({i}, {j}) at {p:?}: T0 {got} vs {want} (F {f}), error {e}"
            );
            worst = worst.max((got - want).abs() / e);
            shadowed += usize::from(f > 0.1);
        }
    }
    assert!(shadowed >= 16, "the texels sample the shadow: {shadowed}");
    assert!(worst > 0.0);

    // The occluder's chart covers the middle half of its texture: outside it, the gutter
    // fills 2 texels from the chart's border, and nothing beyond.
    let occ = read_exr_channels(&texture(dir.path(), "out.World.Occluder.transfer")).unwrap();
    let (m, t) = (channel(&occ, "mask"), channel(&occ, "transfer.0"));
    let at = |i: usize, j: usize| j * 16 + i;
    assert_eq!(m[at(8, 8)], 1.0);
    assert_eq!(m[at(2, 8)], 0.0);
    assert!(t[at(8, 8)] > 0.0, "the occluder's underside sees the sky");
    assert!(
        t[at(3, 8)] > 0.0 && m[at(3, 8)] == 0.0,
        "gutter texel filled"
    );
    assert_eq!(t[at(1, 8)], 0.0, "beyond the gutter");
    assert_eq!(m.iter().filter(|&&x| x == 1.0).count(), 64);

    // USD shading reads the coefficients from plain RGB files: 9 coefficients, three files.
    let text = std::fs::read_to_string(&out).unwrap();
    for k in 0..3 {
        let f = texture_name(dir.path(), &format!("out.World.Floor.{k}"));
        assert!(text.contains(&format!("@./{f}@")), "{f} referenced");
        let c = read_exr_channels(&dir.path().join(&f)).unwrap();
        let names: Vec<&str> = c.channels.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["B", "G", "R"], "{f}");
    }
    let f0 = read_exr_channels(&texture(dir.path(), "out.World.Floor.0")).unwrap();
    assert_eq!(channel(&f0, "R"), t0);
    assert_eq!(
        channel(&f0, "B"),
        channel(&full, "transfer.2"),
        "the third coefficient in blue"
    );
}

#[test]
fn texels_looked_up_at_the_vertices_match_the_per_vertex_bake() {
    let dir = tempfile::tempdir().unwrap();
    let probe = white_probe(dir.path());
    let asset = floor_usda(dir.path(), 8, 0.6);
    let out = dir.path().join("out.usda");
    bake(
        &asset,
        &probe,
        &[
            "--transfer",
            "interreflected",
            "--bands",
            "3",
            "--samples",
            "1024",
            "--texture-size",
            "32",
            "--flatten",
        ],
        &out,
    );
    let baked = prt_io::usd::prt_read::read_baked_usd(&out).unwrap();
    let k = baked
        .scene
        .meshes
        .iter()
        .position(|m| m.path == "/World/Floor")
        .unwrap();
    let pv = &baked.primvars[k].as_ref().unwrap().primvars;
    let err = pv.error.as_ref().unwrap();
    let full = read_exr_channels(&texture(dir.path(), "out.World.Floor.transfer")).unwrap();
    let planes: Vec<&[f32]> = (0..9)
        .map(|i| channel(&full, &format!("transfer.{i}")))
        .chain([channel(&full, "error")])
        .collect();
    let (w, h) = (full.width as u32, full.height as u32);
    let n = 8;
    let mut worst = 0.0f64;
    for j in 0..=n {
        for i in 0..=n {
            let vtx = j * (n + 1) + i;
            let uv = [i as f64 / n as f64, j as f64 / n as f64];
            // Interleave the planes for the lookup.
            let texel: Vec<f32> = (0..(w * h) as usize)
                .flat_map(|t| planes.iter().map(move |p| p[t]))
                .collect();
            let look = prt_core::texture::bilinear(w, h, &texel, 10, uv).unwrap();
            for c in 0..9 {
                let a = look[c];
                let b = f64::from(pv.transfer.of(vtx, 0)[c]);
                // Errors are L2 norms over the coefficients: a bound for each one. The
                // bilinear lookup of a smooth field over half a texel (1/32 of the floor's
                // 2 m) adds ~f'' h²/8: 2e-3 covers the penumbra's curvature here.
                let tol = 5.0 * look[9].hypot(f64::from(err[vtx])) + 2e-3;
                worst = worst.max((a - b).abs() / tol);
                assert!(
                    (a - b).abs() <= tol,
                    "vertex ({i}, {j}), coefficient {c}: texels {a} vs vertex {b}, tol {tol}"
                );
            }
        }
    }
    assert!(worst > 0.0);
}

#[test]
fn texture_bakes_refuse_a_missing_uv_set_and_bad_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let probe = white_probe(dir.path());
    let asset = floor_usda(dir.path(), 1, 0.3);
    let out = dir.path().join("out.usda");
    let args = |size: &str, uv: &str| {
        vec![
            "bake".to_string(),
            asset.to_str().unwrap().to_string(),
            "--probe".into(),
            probe.to_str().unwrap().into(),
            "--samples".into(),
            "16".into(),
            "--texture-size".into(),
            size.into(),
            "--uv".into(),
            uv.into(),
            "-o".into(),
            out.to_str().unwrap().into(),
        ]
    };
    PRTBAKE.fails_with(
        &args("16", "uv7"),
        4,
        "prim /World/Floor has no UV set primvars:uv7",
    );
    for bad in ["0", "100000", "64x0"] {
        PRTBAKE.fails_with(&args(bad, "st"), 2, "texture size");
    }
    assert!(!out.exists(), "nothing written");
    let json = dir.path().join("out.json");
    let mut a = args("16", "st");
    *a.last_mut().unwrap() = json.to_str().unwrap().into();
    PRTBAKE.fails_with(&a, 2, "-o must be .usda, .usdc or .usd");
}

/// A 2 x 2 checker (8-bit RGB PNG): colour A at the top-left and bottom-right texels, B at
/// the others.
const CHECKER_A: [u8; 3] = [230, 40, 20];
const CHECKER_B: [u8; 3] = [30, 200, 90];

fn write_checker(path: &Path) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(f, 2, 2);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let data: Vec<u8> = [CHECKER_A, CHECKER_B, CHECKER_B, CHECKER_A].concat();
    enc.write_header().unwrap().write_image_data(&data).unwrap();
}

/// The floor quad with planar st, bound to a UsdPreviewSurface whose diffuseColor reads the
/// checker (raw: no colour decoding, so the albedo is the 8-bit value / 255).
fn checker_floor_usda(dir: &Path) -> PathBuf {
    write_checker(&dir.join("checker.png"));
    let text = r#"#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "World"
{
    def Mesh "Floor" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (
            interpolation = "vertex"
        )
        color3f[] primvars:displayColor = [(0.5, 0.5, 0.5)]
        rel material:binding = </World/Looks/Checker>
    }

    def Scope "Looks"
    {
        def Material "Checker"
        {
            token outputs:surface.connect = </World/Looks/Checker/Surface.outputs:surface>
            def Shader "Surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor.connect = </World/Looks/Checker/Tex.outputs:rgb>
                token outputs:surface
            }
            def Shader "Tex"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./checker.png@
                token inputs:sourceColorSpace = "raw"
                token inputs:wrapS = "clamp"
                token inputs:wrapT = "clamp"
                float2 inputs:st.connect = </World/Looks/Checker/UV.outputs:result>
                float3 outputs:rgb
            }
            def Shader "UV"
            {
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname = "st"
                float2 outputs:result
            }
        }
    }
}
"#;
    let p = dir.join("checker.usda");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_checker_texture_albedo_scales_the_transfer_per_texel() {
    let dir = tempfile::tempdir().unwrap();
    let probe = white_probe(dir.path());
    let asset = checker_floor_usda(dir.path());
    let out = dir.path().join("out.usda");
    let o = bake(
        &asset,
        &probe,
        &[
            "--transfer",
            "unshadowed",
            "--bands",
            "2",
            "--texture-size",
            "16",
        ],
        &out,
    );
    let log = String::from_utf8_lossy(&o.stderr);
    assert!(
        log.contains("albedo: /World/Floor: material /World/Looks/Checker"),
        "the plan names the albedo's source: {log}"
    );
    let full = read_exr_channels(&texture(dir.path(), "out.World.Floor.transfer")).unwrap();
    let rgb: Vec<&[f32]> = ["R", "G", "B"]
        .iter()
        .map(|c| channel(&full, &format!("transfer.0.{c}")))
        .collect();
    // Oracle: unshadowed DC transfer of a floor facing +z is ρ Y00 (exact, traced nowhere),
    // ρ the checker sampled bilinearly (texel centres of the 2 x 2 image at u, v = 1/4, 3/4;
    // clamped to the edge outside them) at the texel centre. f32 output: 1e-6 relative.
    let colour = |c: [u8; 3]| c.map(|x| f64::from(x) / 255.0);
    let (a, b) = (colour(CHECKER_A), colour(CHECKER_B));
    // Image rows top to bottom: A B / B A, so (u, v) near (0, 1) and (1, 0) is A.
    let image = |i: usize, j: usize| if i == j { a } else { b };
    let weight = |x: f64| ((x - 0.25) / 0.5).clamp(0.0, 1.0);
    let (mut pure, mut blended) = (0, 0);
    for j in 0..16 {
        for i in 0..16 {
            let (u, v) = ((i as f64 + 0.5) / 16.0, 1.0 - (j as f64 + 0.5) / 16.0);
            let (wx, wy) = (weight(u), weight(1.0 - v));
            let mut want = [0.0; 3];
            for (k, w) in want.iter_mut().enumerate() {
                let top = (1.0 - wx) * image(0, 0)[k] + wx * image(1, 0)[k];
                let bottom = (1.0 - wx) * image(0, 1)[k] + wx * image(1, 1)[k];
                *w = Y00 * ((1.0 - wy) * top + wy * bottom);
            }
            for k in 0..3 {
                let got = f64::from(rgb[k][j * 16 + i]);
                assert!(
                    (got - want[k]).abs() <= 1e-6 * want[k].max(1e-3),
                    "texel ({i}, {j}) channel {k}: {got} vs {want:?}"
                );
            }
            if wx == 0.0 || wx == 1.0 {
                pure += usize::from(wy == 0.0 || wy == 1.0);
            } else {
                blended += 1;
            }
        }
    }
    assert_eq!(
        pure, 64,
        "four corner blocks of 4 x 4 texels take one colour each"
    );
    assert!(blended > 100);
    // `--albedo` overrides the material: grey transfer, one channel per coefficient.
    let o2 = dir.path().join("grey.usda");
    bake(
        &asset,
        &probe,
        &[
            "--transfer",
            "unshadowed",
            "--bands",
            "2",
            "--texture-size",
            "16",
            "--albedo",
            "0.25",
        ],
        &o2,
    );
    let g = read_exr_channels(&texture(dir.path(), "grey.World.Floor.transfer")).unwrap();
    let t0 = channel(&g, "transfer.0");
    assert!(t0.iter().all(|&x| (f64::from(x) - 0.25 * Y00).abs() < 1e-7));
}

#[test]
fn glossy_texture_bakes_write_every_matrix_entry_per_texel() {
    let dir = tempfile::tempdir().unwrap();
    let probe = white_probe(dir.path());
    let asset = floor_usda(dir.path(), 1, 0.3);
    let out = dir.path().join("out.usda");
    bake(
        &asset,
        &probe,
        &[
            "--transfer",
            "shadowed",
            "--glossy",
            "--bands",
            "2",
            "--samples",
            "1024",
            "--texture-size",
            "8",
        ],
        &out,
    );
    let text = std::fs::read_to_string(&out).unwrap();
    let glossy = texture_name(dir.path(), "out.World.Floor.glossy");
    assert!(text.contains(&format!("asset inputs:glossy = @./{glossy}@")));
    let g = read_exr_channels(&texture(dir.path(), "out.World.Floor.glossy")).unwrap();
    assert_eq!(g.channels.len(), 17, "n⁴ entries for 2 bands and the noise");
    let err = channel(&g, "error");
    // The noise of 1024 samples per texel: positive, well below the entries' scale (M00 ≈ 1/2).
    assert!(err.iter().all(|&e| e > 0.0 && e < 0.05), "{err:?}");
    // The corner texel (0, 0) at (-0.875, 0.875) barely sees the card: M00 = (2π - Ω)/4π with
    // Ω < 0.02 sr, so within 1e-2 of the unoccluded 1/2 (4096 uniform samples per texel).
    let m00 = f64::from(channel(&g, "glossy.0.0")[0]);
    assert!((m00 - 0.5).abs() < 1e-2, "M00 {m00}");
    // Under the card's centre, texels (3..5, 3..5) lose its solid angle.
    let centre = f64::from(channel(&g, "glossy.0.0")[3 * 8 + 3]);
    assert!(centre < 0.45, "M00 under the card {centre}");
}

#[test]
fn sharded_texture_bakes_merge_to_the_same_files() {
    let dir = tempfile::tempdir().unwrap();
    let probe = white_probe(dir.path());
    let asset = floor_usda(dir.path(), 2, 0.3);
    let flags = |extra: &[&str]| {
        let mut v: Vec<String> = [
            "bake",
            asset.to_str().unwrap(),
            "--probe",
            probe.to_str().unwrap(),
            "--transfer",
            "interreflected",
            "--bands",
            "2",
            "--samples",
            "64",
            "--texture-size",
            "16x8",
            "-q",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let (one, farm) = (dir.path().join("one"), dir.path().join("farm"));
    std::fs::create_dir_all(&one).unwrap();
    std::fs::create_dir_all(&farm).unwrap();
    let single = one.join("out.usda");
    ok(PRTBAKE
        .cmd()
        .args(flags(&["-o", single.to_str().unwrap()]))
        .output()
        .unwrap());
    let mut parts = Vec::new();
    for i in 0..2 {
        let p = farm.join(format!("s{i}.prtshard"));
        let shard = format!("{i}/2");
        ok(PRTBAKE
            .cmd()
            .args(flags(&["--shard", &shard, "-o", p.to_str().unwrap()]))
            .output()
            .unwrap());
        parts.push(p);
    }
    let merged = farm.join("out.usda");
    ok(PRTBAKE
        .cmd()
        .arg("merge")
        .args(&parts)
        .args(["-q", "-o", merged.to_str().unwrap()])
        .output()
        .unwrap());
    // The texture files (the merge gathers the texels from the solved transfer) are the single
    // process's, byte for byte.
    let mut files = 0;
    for e in std::fs::read_dir(&one).unwrap() {
        let name = e.unwrap().file_name();
        if name.to_string_lossy().ends_with(".exr") {
            let a = std::fs::read(one.join(&name)).unwrap();
            let b = std::fs::read(farm.join(&name)).unwrap();
            assert!(a == b, "{name:?} differs between the merge and one process");
            files += 1;
        }
    }
    assert_eq!(
        files,
        2 * 2,
        "per prim: the full file and one RGBA file (4 coefficients)"
    );
}
