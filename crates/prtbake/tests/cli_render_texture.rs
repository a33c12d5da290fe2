//! End-to-end tests of `prtbake render` shading from per-texel transfer (texture bakes,
//! `--transfer-source`): a UV sphere baked with `--texture-size`, rendered from its textures and
//! from its primvars.
//!
//! The sphere: 32 segments x 16 rings, radius 1, poles on ±z, as a USD mesh whose faceVarying
//! `st` is the lat-long map with a seam: the seam meridian φ = 0 (+x) has points shared by the
//! faces on both sides, with `u = U0` on one side and `u = U1` on the other. The chart fills
//! `[U0, U1] x [V0, V1]`, 4.2 texels inside the 128x64 texture's edges, so a lookup at the
//! chart's border blends in the texel outside it (weight 0.3): the gutter's texels (default 2),
//! filled from the chart, are what keeps that blend from darkening the seam.

use prt_core::envmap::LatLongConvention;
use prt_test_support::cli::{ok, read_exr_rgba, texture, texture_name, write_exr, Bin};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

const SEG: usize = 32;
const RINGS: usize = 16;
const U0: f64 = 4.2 / 128.0;
const U1: f64 = 123.8 / 128.0;
const V0: f64 = 4.2 / 64.0;
const V1: f64 = 59.8 / 64.0;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The sphere (module docs) as usda, Z up.
fn seam_sphere(dir: &Path) -> PathBuf {
    let mut pts = vec![[0.0, 0.0, 1.0]];
    for r in 1..RINGS {
        let th = PI * r as f64 / RINGS as f64;
        for k in 0..SEG {
            let ph = 2.0 * PI * k as f64 / SEG as f64;
            pts.push([th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()]);
        }
    }
    pts.push([0.0, 0.0, -1.0]);
    let south = pts.len() - 1;
    let id = |r: usize, k: usize| 1 + (r - 1) * SEG + k % SEG;
    // UV of segment column k (0..=SEG: k = SEG is the seam's far side) and ring r.
    let uv = |k: f64, r: f64| {
        [
            U0 + (U1 - U0) * k / SEG as f64,
            V1 - (V1 - V0) * r / RINGS as f64,
        ]
    };
    let (mut counts, mut idx, mut st) = (Vec::new(), Vec::new(), Vec::new());
    let mut face = |vs: &[usize], uvs: &[[f64; 2]]| {
        counts.push(vs.len());
        idx.extend_from_slice(vs);
        st.extend_from_slice(uvs);
    };
    for k in 0..SEG {
        let kf = k as f64;
        face(
            &[0, id(1, k), id(1, k + 1)],
            &[uv(kf + 0.5, 0.0), uv(kf, 1.0), uv(kf + 1.0, 1.0)],
        );
        face(
            &[id(RINGS - 1, k), south, id(RINGS - 1, k + 1)],
            &[
                uv(kf, (RINGS - 1) as f64),
                uv(kf + 0.5, RINGS as f64),
                uv(kf + 1.0, (RINGS - 1) as f64),
            ],
        );
    }
    for r in 1..RINGS - 1 {
        for k in 0..SEG {
            let (kf, rf) = (k as f64, r as f64);
            face(
                &[id(r, k), id(r + 1, k), id(r + 1, k + 1), id(r, k + 1)],
                &[
                    uv(kf, rf),
                    uv(kf, rf + 1.0),
                    uv(kf + 1.0, rf + 1.0),
                    uv(kf + 1.0, rf),
                ],
            );
        }
    }
    let list = |v: &[usize]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let text = format!(
        r#"#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Z"
)

def Xform "World"
{{
    def Mesh "Sphere"
    {{
        int[] faceVertexCounts = [{counts}]
        int[] faceVertexIndices = [{idx}]
        point3f[] points = [{pts}]
        texCoord2f[] primvars:st = [{st}] (
            interpolation = "faceVarying"
        )
    }}
}}
"#,
        counts = list(&counts),
        idx = list(&idx),
        pts = pts
            .iter()
            .map(|p| format!("({}, {}, {})", p[0], p[1], p[2]))
            .collect::<Vec<_>>()
            .join(", "),
        st = st
            .iter()
            .map(|p| format!("({}, {})", p[0], p[1]))
            .collect::<Vec<_>>()
            .join(", "),
    );
    let p = dir.join("sphere.usda");
    std::fs::write(&p, text).unwrap();
    p
}

fn bake(asset: &Path, probe: &Path, out: &Path, extra: &[&str]) {
    ok(PRTBAKE
        .cmd()
        .args(["bake", s(asset), "--probe", s(probe), "-q", "--bands", "3"])
        .args(["--albedo", "0.5", "-o", s(out)])
        .args(extra)
        .output()
        .unwrap());
}

/// Renders `baked` into `name.exr` (and `.png`), returns the stderr log.
fn render(dir: &Path, baked: &Path, probe: &Path, name: &str, extra: &[&str]) -> String {
    let o = ok(PRTBAKE
        .cmd()
        .args(["render", s(baked), "--probe", s(probe), "--no-labels"])
        .arg("-o")
        .arg(dir.join(format!("{name}.png")))
        .arg("--exr")
        .arg(dir.join(format!("{name}.exr")))
        .args(extra)
        .output()
        .unwrap());
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The seam column of a `w x h` render looking at +x (`--camera 0,0`, `w` odd: the seam
/// meridian projects onto column `w / 2`), against the columns `d` pixels to either side: the
/// mean radiance over the rows at latitudes within ±45° (away from the poles), as
/// `(seam, sides)`.
fn seam_and_sides(rgb: &[[f32; 3]], alpha: &[f32], w: usize, h: usize, d: usize) -> (f64, f64) {
    let c = w / 2;
    let rows: Vec<usize> = (0..h)
        .filter(|&y| alpha[y * w + c] == 1.0)
        .collect::<Vec<_>>();
    let (top, bottom) = (rows[0], *rows.last().unwrap());
    let (mid, half) = (
        0.5 * (top + bottom) as f64,
        0.5 * (bottom - top) as f64 * 0.5f64.sqrt(),
    );
    let band: Vec<usize> = rows
        .into_iter()
        .filter(|&y| (y as f64 - mid).abs() <= half)
        .collect();
    assert!(band.len() > 40, "{} rows in the band", band.len());
    let mean = |x: usize| {
        band.iter()
            .map(|&y| {
                assert_eq!(alpha[y * w + x], 1.0);
                rgb[y * w + x].iter().map(|&v| f64::from(v)).sum::<f64>() / 3.0
            })
            .sum::<f64>()
            / band.len() as f64
    };
    (mean(c), 0.5 * (mean(c - d) + mean(c + d)))
}

#[test]
fn a_uv_seam_across_the_view_shows_no_dark_line_thanks_to_the_gutter() {
    // Constant white sky (L = 1), shadowed transfer of a convex sphere, albedo 0.5: the exit
    // radiance is ρL = 0.5 everywhere, so the seam column must equal its neighbours. Two
    // tolerances, both required: 2% of the neighbours, and the bake's noise, the mean reported
    // error of the chart's texels in the seam's columns as radiance (σ √4π L, an upper bound of
    // the DC coefficient's share; 0.013 = 2.6% here when written) without the 1/√N of averaging
    // the band's rows (a conservative bound; measured: 0.0005, 0.1%). A dark line is far
    // outside both: without the gutter the blend reads 30% of a black texel at the seam (the
    // chart ends 0.2 texel into texel 4: x = 3.7 in texel coordinates), so the seam column is
    // 30% darker (measured 0.349 against 0.499); asserted: more than 10% and more than 5
    // times the noise.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let probe = d.join("white.exr");
    write_exr(&probe, 256, 128, |_, _| [1.0; 3]);
    let asset = seam_sphere(d);
    let view = [
        "--camera", "0,0", "--width", "201", "--height", "151", "--aa", "1",
    ];
    let mut ratios = Vec::new();
    for gutter in ["2", "0"] {
        let out = d.join(format!("g{gutter}.usda"));
        bake(
            &asset,
            &probe,
            &out,
            &[
                "--transfer",
                "shadowed",
                "--texture-size",
                "128x64",
                "--gutter",
                gutter,
            ],
        );
        let log = render(d, &out, &probe, &format!("g{gutter}"), &view);
        assert!(
            log.contains("/World/Sphere: diffuse transfer per texel from")
                && log.contains("(128x64, primvars:st, bilinear)"),
            "{log}"
        );
        let (w, h, rgb, alpha) = read_exr_rgba(&d.join(format!("g{gutter}.exr")));
        assert_eq!((w, h), (201, 151));
        let (seam, sides) = seam_and_sides(&rgb, &alpha, w, h, 6);
        // The bake's noise at the seam: the reported error of the chart's texels in the seam's
        // columns (4 and 123), as radiance under L = 1 (σ √4π bounds the DC's share).
        let full = prt_io::texture::read_exr_channels(&texture(
            d,
            &format!("g{gutter}.World.Sphere.transfer"),
        ))
        .unwrap();
        let (err, mask) = (full.get("error").unwrap(), full.get("mask").unwrap());
        let seam_texels: Vec<f64> = (0..64)
            .flat_map(|j| [j * 128 + 4, j * 128 + 123])
            .filter(|&k| mask[k] == 1.0)
            .map(|k| f64::from(err[k]) * (4.0 * PI).sqrt())
            .collect();
        let noise = seam_texels.iter().sum::<f64>() / seam_texels.len() as f64;
        if gutter == "2" {
            // --show error reads the same texels' error channel: every object pixel is a
            // bilinear blend of texel errors, so within their range (f32 rounding aside).
            render(
                d,
                &out,
                &probe,
                "err",
                &[&view[..], &["--show", "error"]].concat(),
            );
            let (_, _, e, ea) = read_exr_rgba(&d.join("err.exr"));
            let (lo, hi) = (0..64 * 128)
                .filter(|&k| mask[k] == 1.0)
                .map(|k| f64::from(err[k]))
                .fold((f64::INFINITY, 0.0f64), |(l, h), x| (l.min(x), h.max(x)));
            let on: Vec<f64> = e
                .iter()
                .zip(&ea)
                .filter(|(_, a)| **a == 1.0)
                .map(|(c, _)| f64::from(c[0]))
                .collect();
            assert!(on.len() > 1000, "{}", on.len());
            assert!(
                on.iter()
                    .all(|&x| x >= lo * (1.0 - 1e-6) && x <= hi * (1.0 + 1e-6)),
                "error pixels outside the texels' [{lo}, {hi}]"
            );
        }
        println!("gutter {gutter}: seam {seam:.5}, sides {sides:.5}, mean texel noise {noise:.2e}");
        assert!((sides - 0.5).abs() < 0.01, "sides {sides}, want ρL = 0.5");
        assert!(noise > 0.0 && noise < 0.05, "noise {noise}");
        ratios.push((seam, sides, noise));
    }
    let (seam, sides, noise) = ratios[0];
    assert!(
        (seam - sides).abs() < 0.02 * sides && (seam - sides).abs() < noise,
        "gutter 2: seam {seam} vs sides {sides} (noise {noise})"
    );
    let (seam, sides, noise) = ratios[1];
    assert!(
        seam < 0.9 * sides && sides - seam > 5.0 * noise,
        "gutter 0: the seam must be measurably darker: seam {seam} vs sides {sides} (noise {noise})"
    );
}

/// A probe with structure in every direction (smooth variation plus a bright patch), z up.
fn structured(w: usize, h: usize) -> impl Fn(usize, usize) -> [f32; 3] + Sync {
    move |x, y| {
        let d = LatLongConvention::RenderManZUp.dir_of_texel(w, h, x, y);
        let hot = if (x * 8 / w, y * 4 / h) == (1, 1) {
            20.0
        } else {
            0.0
        };
        [
            (1.0 + 0.5 * d[0] + hot) as f32,
            (1.2 + 0.4 * d[1] - 0.3 * d[2]) as f32,
            (0.8 + 0.6 * d[2] * d[2] + 0.5 * hot) as f32,
        ]
    }
}

#[test]
fn texture_and_primvar_renders_of_one_bake_agree_and_the_source_is_chosen() {
    // One unshadowed bake of the sphere writes per-vertex primvars and per-texel textures of
    // the same transfer. Rendered from each under a structured probe, the pictures differ by
    // interpolation only: linear over the 32x16 faces for the primvars, bilinear over
    // 128x64 texels for the textures, of a band-limited (l <= 2) exit radiance. The linear
    // interpolation error over a face of angular size h = π/16 is about f'' h²/8 with
    // f'' ~ l(l+1) = 6 times the l = 2 part: under 2% of the radiance. Bound: mean relative
    // difference over the object's pixels below 1%, the largest below 5% (measured when
    // written: mean 0.27%, largest 1.35%). Unshadowed transfer of a convex shape is noise-free,
    // so the difference is interpolation alone.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let probe = d.join("sky.exr");
    write_exr(&probe, 256, 128, structured(256, 128));
    let asset = seam_sphere(d);
    let out = d.join("tex.usda");
    bake(
        &asset,
        &probe,
        &out,
        &[
            "--transfer",
            "unshadowed",
            "--texture-size",
            "128x64",
            "--convention",
            "renderman",
            // The flattened route (the seam test reads an override layer).
            "--flatten",
        ],
    );
    let view = [
        "--camera",
        "30,20",
        "--width",
        "120",
        "--height",
        "90",
        "--convention",
        "renderman",
    ];
    let with = |src: &'static str| [&view[..], &["--transfer-source", src]].concat();
    let log_t = render(d, &out, &probe, "t", &with("texture"));
    let log_p = render(d, &out, &probe, "p", &with("primvars"));
    render(d, &out, &probe, "a", &view);
    assert!(log_t.contains("diffuse transfer per texel"), "{log_t}");
    assert!(
        log_p.contains("/World/Sphere: diffuse transfer per vertex from primvars:prt:transfer"),
        "{log_p}"
    );
    let (_, _, t, at) = read_exr_rgba(&d.join("t.exr"));
    let (_, _, p, ap) = read_exr_rgba(&d.join("p.exr"));
    let (_, _, a, _) = read_exr_rgba(&d.join("a.exr"));
    assert_eq!(a, t, "auto uses the texture where the layer binds one");
    assert_eq!(at, ap);
    let (mut sum, mut worst, mut n) = (0.0f64, 0.0f64, 0usize);
    for ((x, y), c) in t.iter().zip(&p).zip(&at) {
        if *c < 1.0 {
            continue;
        }
        for k in 0..3 {
            let r = (f64::from(x[k]) - f64::from(y[k])).abs() / f64::from(y[k]).abs().max(1e-3);
            sum += r;
            worst = worst.max(r);
            n += 1;
        }
    }
    let mean = sum / n as f64;
    println!("texture vs primvars: mean relative difference {mean:.2e}, largest {worst:.2e} over {n} values");
    assert!(n > 3 * 1000, "{n}");
    assert!(mean < 0.01 && worst < 0.05, "mean {mean}, largest {worst}");
    assert!(mean > 0.0, "two different sources");

    // --transfer-source texture needs textures: a per-vertex bake and a JSON have none.
    let plain = d.join("plain.usda");
    bake(&asset, &probe, &plain, &["--transfer", "unshadowed"]);
    let args = |b: &Path| {
        vec![
            "render".to_string(),
            s(b).into(),
            "--probe".into(),
            s(&probe).into(),
            "--transfer-source".into(),
            "texture".into(),
            "-o".into(),
            s(&d.join("x.png")).into(),
        ]
    };
    PRTBAKE.fails_with(
        &args(&plain),
        4,
        "/World/Sphere: --transfer-source texture, but the prim has no per-texel transfer bound (material:binding:prtbake)",
    );
    let json = d.join("plain.json");
    std::fs::write(&json, "{}").unwrap();
    PRTBAKE.fails_with(&args(&json), 4, "a bake JSON has no per-texel transfer");
    // A textured layer whose EXR went missing: an input error naming the file and the prim.
    let missing = texture_name(d, "tex.World.Sphere.transfer");
    std::fs::remove_file(d.join(&missing)).unwrap();
    let o = PRTBAKE.cmd().args(args(&out)).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&missing) && err.contains("the per-texel transfer of /World/Sphere"),
        "{err}"
    );
    assert!(!o.status.success() && !err.contains("panicked"), "{err}");
}
