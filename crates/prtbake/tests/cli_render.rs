//! End-to-end tests of `prtbake render`: bake analytic scenes with the real CLI, render them, and
//! check the decoded pictures against closed forms and identities.

use prt_core::envmap::LatLongConvention;
use prt_core::sh::{legendre, zonal};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::Output;

use prt_test_support::cli::{ok, read_exr_rgba, read_png, uv_sphere_off, write_exr, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A probe with structure in every direction (smooth variation plus a bright patch), RenderMan
/// z-up convention, `w x h`.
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

struct Scene {
    dir: tempfile::TempDir,
}

impl Scene {
    fn new() -> Scene {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("sphere.off"), uv_sphere_off(32, 16)).unwrap();
        Scene { dir }
    }
    fn p(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    /// Bakes the sphere under `probe` into `out` (flattened USD or JSON by extension).
    fn bake(&self, probe: &Path, conv: &str, out: &str, extra: &[&str]) -> PathBuf {
        let o = self.p(out);
        ok(PRTBAKE
            .cmd()
            .args([
                "bake",
                s(&self.p("sphere.off")),
                "--probe",
                s(probe),
                "--convention",
                conv,
                "-q",
                "--bands",
                "3",
            ])
            .args(["--transfer", "unshadowed", "--albedo", "0.5", "-o", s(&o)])
            .args(extra)
            .output()
            .unwrap());
        o
    }
    fn render(
        &self,
        baked: &[&Path],
        probe: &Path,
        conv: &str,
        png: &str,
        exr: &str,
        extra: &[&str],
    ) -> Output {
        PRTBAKE
            .cmd()
            .arg("render")
            .args(baked.iter().map(|b| s(b)))
            .args([
                "--probe",
                s(probe),
                "--convention",
                conv,
                "-q",
                "-o",
                s(&self.p(png)),
                "--exr",
                s(&self.p(exr)),
            ])
            .args(extra)
            .output()
            .unwrap()
    }
}

fn max_rel_diff(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let scale = a.iter().flatten().fold(0.0f32, |m, x| m.max(x.abs())) as f64;
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |k| (x[k] - y[k]).abs() as f64))
        .fold(0.0, f64::max)
        / scale
}

#[test]
fn convex_sphere_under_constant_light_is_rho_l_and_the_png_is_the_exr_tone_mapped() {
    // Unshadowed transfer (ρ/π) A_l y_lm(n) under constant radiance L gives ρ L at every point
    // (A_0 = π, y_00 = 1/√4π). Tolerance 1e-5 relative. The largest term is the lat-long
    // projection of the constant probe: its rows are integrated exactly in solid angle but the
    // basis is sampled at row centres (midpoint rule), so c_20 is not exactly 0 but O(1/H²) of
    // c_00: 4.7e-4 of ρL at 64x32, about 2e-6 at the 1024x512 used here. The transfer is
    // stored as f32 text (6e-8), the rest is f64. Background: L (bilinear of a constant).
    let sc = Scene::new();
    let (l, rho) = (2.0f32, 0.5f64);
    let probe = sc.p("const.exr");
    write_exr(&probe, 1024, 512, |_, _| [l; 3]);
    let usd = sc.bake(&probe, "renderman", "sphere.usda", &[]);
    let json = sc.bake(&probe, "renderman", "sphere.json", &[]);
    ok(sc.render(
        &[&usd],
        &probe,
        "renderman",
        "a.png",
        "a.exr",
        &[
            "--width",
            "40",
            "--height",
            "30",
            "--aa",
            "1",
            "--no-labels",
            "--exposure",
            "-1",
        ],
    ));
    let (w, h, rgb, alpha) = read_exr_rgba(&sc.p("a.exr"));
    assert_eq!((w, h), (40, 30));
    let want = rho * l as f64;
    let mut on = 0;
    for (c, a) in rgb.iter().zip(&alpha) {
        match *a {
            1.0 => {
                on += 1;
                assert!(
                    c.iter().all(|&x| (x as f64 - want).abs() < 1e-5 * want),
                    "object {c:?}, want {want}"
                );
            }
            0.0 => assert!(
                c.iter().all(|&x| (x - l).abs() < 1e-6 * l),
                "background {c:?}"
            ),
            other => panic!("coverage {other} with --aa 1"),
        }
    }
    // Auto framing fits the bounding box's corners, so the sphere covers about a fifth of the
    // frame (240 of 1200 pixels when this was written); at least 150.
    assert!(on > 150, "{on} object pixels");
    // PNG = the EXR through the documented tone map: k = KEY / L̄ · 2^EV, KEY = 0.6, L̄ = L
    // (grey), v = 1 - exp(-k x), sRGB curve; within one 8-bit step (rounding).
    let (pw, ph, png) = read_png(&sc.p("a.png"));
    assert_eq!((pw, ph), (40, 30));
    let k = 0.6 / l as f64 * 0.5;
    let srgb = |v: f64| -> f64 {
        let e = if v <= 0.003_130_8 {
            12.92 * v
        } else {
            1.055 * v.powf(1.0 / 2.4) - 0.055
        };
        e * 255.0
    };
    for (i, c) in rgb.iter().enumerate() {
        for ch in 0..3 {
            let e = srgb(1.0 - (-k * c[ch] as f64).exp());
            assert!(
                (png[3 * i + ch] as f64 - e).abs() <= 1.0,
                "pixel {i}: {} vs {e}",
                png[3 * i + ch]
            );
        }
    }
    // The JSON route (asset re-read from its recorded path) draws the same picture (f64 transfer
    // instead of f32: 1e-6).
    ok(sc.render(
        &[&json],
        &probe,
        "renderman",
        "b.png",
        "b.exr",
        &[
            "--width",
            "40",
            "--height",
            "30",
            "--aa",
            "1",
            "--no-labels",
        ],
    ));
    let (_, _, rgb_j, alpha_j) = read_exr_rgba(&sc.p("b.exr"));
    assert_eq!(alpha, alpha_j);
    assert!(
        max_rel_diff(&rgb, &rgb_j) < 1e-6,
        "{}",
        max_rel_diff(&rgb, &rgb_j)
    );
    // Two inputs with labels: panels side by side under a 22-pixel label bar.
    ok(sc.render(
        &[&usd, &json],
        &probe,
        "renderman",
        "c.png",
        "c.exr",
        &["--width", "40", "--height", "30"],
    ));
    let (pw, ph, _) = read_png(&sc.p("c.png"));
    assert_eq!((pw, ph), (80, 52));
    let (w, h, _, _) = read_exr_rgba(&sc.p("c.exr"));
    assert_eq!((w, h), (80, 30));
}

#[test]
fn light_rotations_full_turn_and_quarter_turn_about_up() {
    let sc = Scene::new();
    let (w, h) = (64, 32); // width divisible by 4: a quarter turn is a shift by 16 texels
    let probe = sc.p("probe.exr");
    write_exr(&probe, w, h, structured(w, h));
    let usd = sc.bake(&probe, "renderman", "sphere.usda", &[]);
    let args = [
        "--width",
        "48",
        "--height",
        "36",
        "--aa",
        "2",
        "--no-labels",
        "--camera",
        "20,25",
    ];
    ok(sc.render(&[&usd], &probe, "renderman", "r0.png", "r0.exr", &args));
    let (_, _, base, _) = read_exr_rgba(&sc.p("r0.exr"));
    // 360 degrees about any axis: the identity (cos 2πm, sin 2πm exact to 1e-15; f32 image).
    for rot in [["z:360"], ["x:360"]] {
        let mut a = args.to_vec();
        a.extend(["--rotate-light", rot[0]]);
        ok(sc.render(&[&usd], &probe, "renderman", "r1.png", "r1.exr", &a));
        let (_, _, full, _) = read_exr_rgba(&sc.p("r1.exr"));
        assert!(
            max_rel_diff(&base, &full) < 1e-6,
            "{rot:?}: {}",
            max_rel_diff(&base, &full)
        );
    }
    // 90 degrees about +z (the up axis of an OFF asset and of the RenderMan map): the light
    // moves with R, g(ω) = f(Rᵀω), i.e. φ -> φ + 90°; with s = φ/2π + ½ that is the image
    // shifted right by W/4 texels: g[x] = f[x - W/4]. The lat-long projection of the shifted
    // image is exactly the rotated projection (texel centres map onto texel centres), so the
    // two renders agree to f32 rounding (object and background; 1e-5 of the image's maximum).
    let shifted = sc.p("shifted.exr");
    let f = structured(w, h);
    write_exr(&shifted, w, h, |x, y| f((x + w - w / 4) % w, y));
    let mut a = args.to_vec();
    a.extend(["--rotate-light", "z:90"]);
    ok(sc.render(&[&usd], &probe, "renderman", "q1.png", "q1.exr", &a));
    ok(sc.render(&[&usd], &shifted, "renderman", "q2.png", "q2.exr", &args));
    let (_, _, rotated, _) = read_exr_rgba(&sc.p("q1.exr"));
    let (_, _, moved, _) = read_exr_rgba(&sc.p("q2.exr"));
    assert!(
        max_rel_diff(&rotated, &moved) < 1e-5,
        "{}",
        max_rel_diff(&rotated, &moved)
    );
    // And it is a real change of the picture (the probe is not rotation-invariant).
    assert!(
        max_rel_diff(&base, &rotated) > 1e-2,
        "{}",
        max_rel_diff(&base, &rotated)
    );
    // up:90 is z:90 for this Z-up asset.
    let mut a = args.to_vec();
    a.extend(["--rotate-light", "up:45", "--rotate-light", "up:45"]);
    ok(sc.render(&[&usd], &probe, "renderman", "q3.png", "q3.exr", &a));
    let (_, _, twice, _) = read_exr_rgba(&sc.p("q3.exr"));
    assert!(
        max_rel_diff(&rotated, &twice) < 1e-5,
        "{}",
        max_rel_diff(&rotated, &twice)
    );
}

#[test]
fn glossy_convex_sphere_under_constant_light_at_the_centre_is_the_lobe_closed_form() {
    // The camera (az 0, el 0, Z up) looks along -x at the sphere's vertex (1, 0, 0), whose
    // area-weighted normal is +x by symmetry; the odd-sized image's centre pixel is that ray,
    // so n = v = r there. Under constant L the glossy term is then
    // L Σ_l G_l h_l √((2l+1)/4π) P_l(1) with the hemisphere cap h and the normalised Phong
    // factors G (closed forms, prt_core::sh::zonal), which tends to L as bands grow (the whole
    // lobe inside the hemisphere). Tolerance 2e-5 relative: the probe's projection (midpoint
    // rule in θ, ~2e-6 at 1024x512, see the diffuse test; 4.8e-4 at 64x32), f32 matrices
    // (n⁴ = 81 entries), and the hit a few f32 ulps from the vertex (neighbours 11° away).
    let sc = Scene::new();
    let l = 1.5f32;
    let probe = sc.p("const.exr");
    write_exr(&probe, 1024, 512, |_, _| [l; 3]);
    let usd = sc.bake(&probe, "renderman", "g.usda", &["--glossy"]);
    let s_exp = 12.0;
    let args = [
        "--width",
        "41",
        "--height",
        "41",
        "--aa",
        "1",
        "--no-labels",
        "--camera",
        "0,0",
        "--shading",
        "glossy",
        "--glossy-exponent",
        "12",
    ];
    ok(sc.render(&[&usd], &probe, "renderman", "g.png", "g.exr", &args));
    let (w, _, rgb, alpha) = read_exr_rgba(&sc.p("g.exr"));
    let c = 20 * w + 20;
    assert_eq!(alpha[c], 1.0);
    let bands = 3;
    let cap = zonal::cap_zh(bands, PI / 2.0).unwrap();
    let g = zonal::zh_to_band_factors(&zonal::normalized_phong_zh(bands, s_exp).unwrap());
    let p = legendre::legendre_all(bands, 1.0);
    let want: f64 = (0..bands)
        .map(|k| l as f64 * g[k] * cap[k] * ((2 * k + 1) as f64 / (4.0 * PI)).sqrt() * p[k])
        .sum();
    for v in rgb[c] {
        assert!((v as f64 - want).abs() < 2e-5 * want, "{v} vs {want}");
    }
    // Every other object pixel sees the lobe partly below its hemisphere: at most the centre's
    // value, at least 0 minus ringing (band-limited cap), within 1e-4.
    for (px, _) in rgb.iter().zip(&alpha).filter(|(_, a)| **a == 1.0) {
        assert!(px[0] as f64 <= want * (1.0 + 1e-4), "{px:?} > {want}");
    }
    // --shading glossy needs matrices: a bake without them is a data error (exit 4).
    let plain = sc.bake(&probe, "renderman", "plain.usda", &[]);
    let r = sc.render(&[&plain], &probe, "renderman", "x.png", "x.exr", &args);
    assert_eq!(
        r.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(
        String::from_utf8_lossy(&r.stderr).contains("plain.usda")
            && String::from_utf8_lossy(&r.stderr).contains("transferMatrix")
    );
    assert!(!sc.p("x.png").exists() && !sc.p("x.exr").exists());
}

#[test]
fn error_heat_map_has_a_colour_bar_and_the_bakes_values() {
    // A shadowed bake of a sphere with a box inside its view (so points are traced and have a
    // non-zero standard error): the EXR holds the interpolated error, within the per-point
    // range of the JSON's transfer_error; the PNG adds a 120-pixel colour bar.
    let sc = Scene::new();
    let probe = sc.p("probe.exr");
    write_exr(&probe, 32, 16, structured(32, 16));
    // Two spheres side by side shadow each other.
    let one = uv_sphere_off(16, 8);
    let mut lines = one.lines();
    lines.next();
    let counts: Vec<usize> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let body: Vec<&str> = lines.collect();
    let (nv, nf) = (counts[0], counts[1]);
    let mut t = format!("OFF\n{} {} 0\n", 2 * nv, 2 * nf);
    for dx in [0.0, 2.2] {
        for v in &body[..nv] {
            let c: Vec<f64> = v.split_whitespace().map(|x| x.parse().unwrap()).collect();
            t += &format!("{} {} {}\n", c[0] + dx, c[1], c[2]);
        }
    }
    for off in [0, nv] {
        for f in &body[nv..nv + nf] {
            let c: Vec<usize> = f.split_whitespace().map(|x| x.parse().unwrap()).collect();
            t += &format!("3 {} {} {}\n", c[1] + off, c[2] + off, c[3] + off);
        }
    }
    std::fs::write(sc.p("two.off"), t).unwrap();
    let json = sc.p("two.json");
    ok(PRTBAKE
        .cmd()
        .args([
            "bake",
            s(&sc.p("two.off")),
            "--probe",
            s(&probe),
            "--convention",
            "renderman",
            "-q",
            "--bands",
            "3",
            "--samples",
            "32",
        ])
        .args(["--transfer", "shadowed", "-o", s(&json)])
        .output()
        .unwrap());
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let errs: Vec<f64> = v["transfer_error"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let max = errs.iter().cloned().fold(0.0, f64::max);
    assert!(max > 0.0);
    ok(sc.render(
        &[&json],
        &probe,
        "renderman",
        "e.png",
        "e.exr",
        &[
            "--width", "60", "--height", "80", "--aa", "1", "--show", "error", "--camera", "90,30",
        ],
    ));
    let (pw, ph, png) = read_png(&sc.p("e.png"));
    assert_eq!((pw, ph), (60 + 120, 80 + 22));
    let (_, _, rgb, alpha) = read_exr_rgba(&sc.p("e.exr"));
    let on: Vec<f32> = rgb
        .iter()
        .zip(&alpha)
        .filter(|(_, a)| **a == 1.0)
        .map(|(c, _)| c[0])
        .collect();
    assert!(on.len() > 100);
    // Barycentric averages of per-point values stay within their range (f32: 1e-6).
    assert!(
        on.iter()
            .all(|&e| e >= 0.0 && e as f64 <= max * (1.0 + 1e-6)),
        "max {max}"
    );
    assert!(on.iter().any(|&e| e > 0.0));
    // The colour bar's top is viridis yellow (253, 231, 37), its bottom viridis purple.
    let at = |x: usize, y: usize| &png[3 * (y * pw + x)..3 * (y * pw + x) + 3];
    assert_eq!(at(60 + 20, 22 + 24), &[253, 231, 37]);
    let low = at(60 + 20, 22 + 80 - 13);
    assert!(low[2] > low[1] && low[0] < 80, "{low:?}");
}

#[test]
fn override_layer_over_a_usd_asset_renders_like_the_flattened_stage() {
    let sc = Scene::new();
    let probe = sc.p("probe.exr");
    write_exr(&probe, 32, 16, structured(32, 16));
    // The sphere as a USD asset (Z up).
    let off = uv_sphere_off(16, 8);
    let mut lines = off.lines().skip(1);
    let c: Vec<usize> = lines
        .next()
        .unwrap()
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    let body: Vec<&str> = lines.collect();
    let pts: Vec<String> = body[..c[0]]
        .iter()
        .map(|v| format!("({})", v.split_whitespace().collect::<Vec<_>>().join(", ")))
        .collect();
    let idx: Vec<String> = body[c[0]..]
        .iter()
        .flat_map(|f| {
            f.split_whitespace()
                .skip(1)
                .map(str::to_string)
                .collect::<Vec<_>>()
        })
        .collect();
    let usda = format!(
        "#usda 1.0\n(\n    defaultPrim = \"World\"\n    upAxis = \"Z\"\n)\ndef Xform \"World\"\n{{\n    def Mesh \"Ball\"\n    {{\n        int[] faceVertexCounts = [{}]\n        int[] faceVertexIndices = [{}]\n        point3f[] points = [{}]\n    }}\n}}\n",
        vec!["3"; c[1]].join(", "),
        idx.join(", "),
        pts.join(", ")
    );
    std::fs::create_dir(sc.p("asset")).unwrap();
    std::fs::write(sc.p("asset/ball.usda"), usda).unwrap();
    let bake = |out: &str, extra: &[&str]| {
        ok(PRTBAKE
            .cmd()
            .args([
                "bake",
                s(&sc.p("asset/ball.usda")),
                "--probe",
                s(&probe),
                "--convention",
                "renderman",
                "-q",
                "--bands",
                "3",
            ])
            .args(["--transfer", "unshadowed", "-o", s(&sc.p(out))])
            .args(extra)
            .output()
            .unwrap());
        sc.p(out)
    };
    let over = bake("over.usda", &[]);
    let flat = bake("flat.usda", &["--flatten"]);
    assert!(std::fs::read_to_string(&over)
        .unwrap()
        .contains("subLayers"));
    let args = [
        "--width",
        "32",
        "--height",
        "24",
        "--aa",
        "1",
        "--no-labels",
    ];
    ok(sc.render(&[&over], &probe, "renderman", "o.png", "o.exr", &args));
    ok(sc.render(&[&flat], &probe, "renderman", "f.png", "f.exr", &args));
    let (_, _, a, aa) = read_exr_rgba(&sc.p("o.exr"));
    let (_, _, b, ab) = read_exr_rgba(&sc.p("f.exr"));
    assert_eq!(aa, ab);
    assert_eq!(a, b, "override layer and flattened stage differ");
    // The override layer without its sublayer: exit 3 naming the layer and the sublayer.
    std::fs::remove_file(sc.p("asset/ball.usda")).unwrap();
    let r = sc.render(&[&over], &probe, "renderman", "m.png", "m.exr", &args);
    assert_eq!(
        r.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&r.stderr)
    );
    let e = String::from_utf8_lossy(&r.stderr);
    assert!(e.contains("over.usda") && e.contains("ball.usda"), "{e}");
    assert!(!sc.p("m.png").exists() && !sc.p("m.exr").exists());
}

#[test]
fn bad_inputs_exit_3_or_4_naming_the_file_and_write_nothing() {
    let sc = Scene::new();
    let probe = sc.p("const.exr");
    write_exr(&probe, 16, 8, |_, _| [1.0; 3]);
    let usd = sc.bake(&probe, "renderman", "good.usda", &[]);
    let json = sc.bake(&probe, "renderman", "good.json", &[]);
    let check = |baked: &Path, probe: &Path, code: i32, needle: &str| {
        let r = sc.render(
            &[baked],
            probe,
            "renderman",
            "out.png",
            "out.exr",
            &["--width", "8", "--height", "8"],
        );
        let e = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(code), "{}: {e}", baked.display());
        assert!(e.contains(needle), "expected '{needle}' in: {e}");
        assert!(
            !sc.p("out.png").exists() && !sc.p("out.exr").exists(),
            "partial output left"
        );
    };
    // Missing files.
    check(&sc.p("nope.usda"), &probe, 3, "nope.usda: no such file");
    check(&usd, &sc.p("nope.exr"), 3, "nope.exr");
    // A USD stage without prt primvars.
    std::fs::write(sc.p("plain.usda"), "#usda 1.0\ndef Mesh \"M\"\n{\n    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n    point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]\n}\n").unwrap();
    check(
        &sc.p("plain.usda"),
        &probe,
        4,
        "plain.usda: no Mesh prim carries primvars:prt:transfer",
    );
    // Mismatched bands: customData says 4 bands, elementSize 9 means 3.
    let text = std::fs::read_to_string(&usd).unwrap();
    std::fs::write(
        sc.p("bands.usda"),
        text.replacen("int bands = 3", "int bands = 4", 1),
    )
    .unwrap();
    check(
        &sc.p("bands.usda"),
        &probe,
        4,
        "bands.usda: /Root/Mesh: primvars:prt:transfer: customData bands = 4",
    );
    // The JSON claiming more bands than its transfer holds.
    let j = std::fs::read_to_string(&json).unwrap();
    std::fs::write(
        sc.p("bands.json"),
        j.replacen("\"bands\":3", "\"bands\":4", 1),
    )
    .unwrap();
    check(&sc.p("bands.json"), &probe, 4, "bands.json: transfer has");
    // The JSON's asset gone.
    let v: serde_json::Value = serde_json::from_str(&j).unwrap();
    let asset = v["asset"].as_str().unwrap().to_string();
    std::fs::write(
        sc.p("moved.json"),
        j.replace(&asset, "/nonexistent/sphere.off"),
    )
    .unwrap();
    check(
        &sc.p("moved.json"),
        &probe,
        3,
        "moved.json: the recorded asset /nonexistent/sphere.off does not exist",
    );
    // Corrupt files.
    std::fs::write(sc.p("junk.json"), "{not json").unwrap();
    check(&sc.p("junk.json"), &probe, 3, "junk.json");
    std::fs::write(sc.p("junk.exr"), "not an exr").unwrap();
    check(&usd, &sc.p("junk.exr"), 3, "junk.exr");
    // Usage errors are 2, and an output folder that does not exist is 5.
    let render = |out: &str, extra: &[&str]| {
        let mut args = vec!["render", s(&usd), "--probe", s(&probe), "-o"];
        let out = sc.p(out);
        args.push(s(&out));
        args.extend_from_slice(extra);
        PRTBAKE.code(&args)
    };
    assert_eq!(render("x.jpg", &[]), Some(2));
    assert_eq!(render("no/x.png", &[]), Some(5));
    assert_eq!(render("x.png", &["--rotate-light", "q:9"]), Some(2));
    assert!(!sc.p("x.png").exists());
}

#[test]
fn flat_shaded_cube_rgb_facevarying_gives_each_face_its_irradiance() {
    // A cube with one normal per face (OBJ `vn` per corner): the bake splits its vertices, so
    // USD gets faceVarying primvars and JSON split points. Probe L(ω) = a + b ω_z (band-limited
    // to l = 1), albedo ρ per channel, unshadowed: exit radiance ρ (a + 2b/3 n_z) (irradiance
    // of a linear function: π a + (2π/3) b n_z), i.e. ρ(a + 2b/3) on the top face and ρ a on
    // the sides. A wrong corner-to-element map would blend faces. Tolerance 1e-5 relative
    // (midpoint-rule projection of the 1024x512 probe, f32 transfer).
    let sc = Scene::new();
    let (a, b) = (1.0f64, 0.6f64);
    let (w, h) = (1024, 512);
    let probe = sc.p("lin.exr");
    write_exr(&probe, w, h, |x, y| {
        let d = LatLongConvention::RenderManZUp.dir_of_texel(w, h, x, y);
        [(a + b * d[2]) as f32; 3]
    });
    let mut obj = String::new();
    for z in [-1, 1] {
        for y in [-1, 1] {
            for x in [-1, 1] {
                obj += &format!("v {x} {y} {z}\n");
            }
        }
    }
    obj += "vn 1 0 0\nvn -1 0 0\nvn 0 1 0\nvn 0 -1 0\nvn 0 0 1\nvn 0 0 -1\n";
    // Vertex index 1 + x + 2y + 4z for x, y, z in {0, 1}; counter-clockwise seen from outside.
    for (n, quad) in [
        (1, [2, 4, 8, 6]),
        (2, [1, 5, 7, 3]),
        (3, [3, 7, 8, 4]),
        (4, [1, 2, 6, 5]),
        (5, [5, 6, 8, 7]),
        (6, [1, 3, 4, 2]),
    ] {
        obj += &format!(
            "f {}//{n} {}//{n} {}//{n}\nf {}//{n} {}//{n} {}//{n}\n",
            quad[0], quad[1], quad[2], quad[0], quad[2], quad[3]
        );
    }
    std::fs::write(sc.p("cube.obj"), obj).unwrap();
    let rho = [0.2, 0.5, 0.8];
    for out in ["cube.usda", "cube.json"] {
        ok(PRTBAKE
            .cmd()
            .args([
                "bake",
                s(&sc.p("cube.obj")),
                "--probe",
                s(&probe),
                "--convention",
                "renderman",
                "-q",
                "--bands",
                "2",
            ])
            .args([
                "--transfer",
                "unshadowed",
                "--albedo",
                "0.2,0.5,0.8",
                "-o",
                s(&sc.p(out)),
            ])
            .output()
            .unwrap());
    }
    let usda = std::fs::read_to_string(sc.p("cube.usda")).unwrap();
    assert!(
        usda.contains("float3[] primvars:prt:transfer")
            && usda.contains("interpolation = \"faceVarying\"")
    );
    for baked in ["cube.usda", "cube.json"] {
        ok(sc.render(
            &[&sc.p(baked)],
            &probe,
            "renderman",
            "c.png",
            "c.exr",
            &[
                "--width", "40", "--height", "30", "--aa", "1", "--camera", "30,35",
            ],
        ));
        let (_, _, rgb, alpha) = read_exr_rgba(&sc.p("c.exr"));
        let (mut top, mut side) = (0, 0);
        for (c, _) in rgb.iter().zip(&alpha).filter(|(_, a)| **a == 1.0) {
            let is = |v: f64| (0..3).all(|k| (c[k] as f64 - rho[k] * v).abs() < 1e-5 * rho[k] * v);
            if is(a + 2.0 * b / 3.0) {
                top += 1;
            } else if is(a) {
                side += 1;
            } else {
                panic!("{baked}: pixel {c:?} is neither face value");
            }
        }
        assert!(
            top > 50 && side > 50,
            "{baked}: {top} top, {side} side pixels"
        );
    }
}
