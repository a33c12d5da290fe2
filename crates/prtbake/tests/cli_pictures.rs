//! End-to-end tests of the pictures: `prtbake project --reconstruct/--png/--reconstruct-all` and
//! `prtbake plot kernel|basis`. Real files in, decoded images out.

use prt_core::envmap::LatLongConvention;
use std::path::{Path, PathBuf};

use prt_test_support::cli::{listing, ok, read_png, write_exr, Bin};

const PRTBAKE: Bin = Bin::new(env!("CARGO_BIN_EXE_prtbake"));

fn conv_of(name: &str) -> LatLongConvention {
    match name {
        "openexr" => LatLongConvention::OpenExrYUp,
        "renderman" => LatLongConvention::RenderManZUp,
        "blender" => LatLongConvention::BlenderZUp,
        _ => unreachable!(),
    }
}

/// Writes a `w x h` lat-long RGB EXR whose texel `(x, y)` is `f(direction of its centre)`.
fn write_probe(
    path: &Path,
    w: usize,
    h: usize,
    conv: LatLongConvention,
    f: impl Fn([f64; 3]) -> [f64; 3] + Sync,
) {
    write_exr(path, w, h, |x, y| {
        f(conv.dir_of_texel(w, h, x, y)).map(|c| c as f32)
    });
}

fn read_exr(path: &Path) -> prt_io::probe::Image {
    prt_io::probe::exr::read_exr(path).unwrap()
}

/// A fixed 4-band RGB expansion, non-negative everywhere (asserted on the texels written).
fn band_limited(d: [f64; 3]) -> [f64; 3] {
    let y = prt_core::sh::eval_basis_f64(4, d);
    let mut v = [0.0; 3];
    for (k, yk) in y.iter().enumerate() {
        for (ch, vc) in v.iter_mut().enumerate() {
            // DC 12, 14, 10; the rest a fixed pattern of size <= 0.9.
            let c = if k == 0 {
                [12.0, 14.0, 10.0][ch]
            } else {
                0.9 * (((7 * k + 3 * ch) % 11) as f64 / 5.0 - 1.0)
            };
            *vc += c * yk;
        }
    }
    v
}

fn max_abs_diff(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(p, q)| (0..3).map(move |k| (p[k] as f64 - q[k] as f64).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn band_limited_probe_is_reconstructed_to_the_midpoint_rule_error() {
    // The probe is a 4-band expansion sampled at texel centres. Projecting it (midpoint rule:
    // centre sample times exact texel solid angle) and reconstructing at the same centres gives
    // it back up to the quadrature error, O(h²) in the texel size h = π/H. Measured max error
    // (texel values ~1.5 to 5.5; y-up openexr / z-up renderman and blender):
    //   128x64 3.17e-3 / 2.44e-3 (1.3 h² / 1.0 h²), 256x128 7.9e-4 / 6.1e-4, 512x256 2.0e-4 / 1.5e-4,
    // a ratio of 4.000 per halving of h. Projecting onto 6 bands adds bands 4 and 5, whose
    // coefficients are pure quadrature error: 2.07e-3 / 1.61e-3 at 256x128.
    // Bounds: 1.3x the openexr figures, and the ratio within [3.9, 4.1].
    let dir = tempfile::tempdir().unwrap();
    for conv in ["openexr", "renderman", "blender"] {
        let mut errs = Vec::new();
        for (w, h, bands, bound) in [
            (128, 64, "4", 4.1e-3),
            (256, 128, "4", 1.03e-3),
            (256, 128, "6", 2.7e-3),
            (512, 256, "4", 2.6e-4),
        ] {
            let p = dir.path().join(format!("bl_{conv}_{w}.exr"));
            write_probe(&p, w, h, conv_of(conv), band_limited);
            let input = read_exr(&p);
            let lo = input
                .pixels
                .iter()
                .flat_map(|c| c.iter())
                .fold(f32::INFINITY, |m, &v| m.min(v));
            assert!(
                lo > 1.0,
                "the test probe must be positive (the reader zeroes negatives): {lo}"
            );
            let out = dir.path().join(format!("rec_{conv}_{w}_{bands}.exr"));
            ok(PRTBAKE
                .cmd()
                .arg("project")
                .arg(&p)
                .args(["--bands", bands, "--convention", conv, "--reconstruct"])
                .arg(&out)
                .output()
                .unwrap());
            let rec = read_exr(&out);
            assert_eq!((rec.width, rec.height), (w, h));
            let e = max_abs_diff(&rec.pixels, &input.pixels);
            eprintln!("{conv} {w}x{h} bands {bands}: max error {e:.3e}");
            assert!(
                e < bound,
                "{conv} {w}x{h} bands {bands}: max error {e:.3e} >= {bound:.1e}"
            );
            errs.push(e);
        }
        for ratio in [errs[0] / errs[1], errs[1] / errs[3]] {
            assert!(
                (3.9..=4.1).contains(&ratio),
                "{conv}: error ratio {ratio} for half the texel size, not O(h^2)"
            );
        }
    }
}

/// Texel `(x, y)` of the largest luminance.
fn argmax(px: &[[f32; 3]], w: usize) -> (usize, usize) {
    let lum = |p: &[f32; 3]| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2];
    let i = (0..px.len())
        .max_by(|&a, &b| lum(&px[a]).total_cmp(&lum(&px[b])))
        .unwrap();
    (i % w, i / w)
}

#[test]
fn reconstruction_keeps_size_and_orientation() {
    // A blurred bright spot, a Gaussian of 0.25 rad about the centre of texel (x0, y0) at a
    // generic position, on a dim floor. Its reconstruction with 8 bands is a zonal lobe about
    // the same direction (windowed or not), so the brightest texel of the EXR must be the spot
    // texel itself, in every convention; the PNG has the input's size and is brighter there
    // than at the opposite side of the map.
    let dir = tempfile::tempdir().unwrap();
    let (w, h, x0, y0) = (96usize, 48usize, 29usize, 17usize);
    for conv in ["openexr", "renderman", "blender"] {
        let c = conv_of(conv);
        let spot = c.dir_of_texel(w, h, x0, y0);
        let p = dir.path().join(format!("spot_{conv}.exr"));
        write_probe(&p, w, h, c, |d| {
            let cos = (d[0] * spot[0] + d[1] * spot[1] + d[2] * spot[2]).clamp(-1.0, 1.0);
            let a = cos.acos() / 0.25;
            let v = 0.05 + 20.0 * (-a * a).exp();
            [v, 0.8 * v, 0.6 * v]
        });
        assert_eq!(argmax(&read_exr(&p).pixels, w), (x0, y0));
        for window in ["none", "hann", "auto"] {
            let (exr, png) = (
                dir.path().join(format!("r_{conv}_{window}.exr")),
                dir.path().join(format!("r_{conv}_{window}.png")),
            );
            ok(PRTBAKE
                .cmd()
                .arg("project")
                .arg(&p)
                .args([
                    "--bands",
                    "8",
                    "--convention",
                    conv,
                    "--window",
                    window,
                    "--reconstruct",
                ])
                .arg(&exr)
                .arg("--png")
                .arg(&png)
                .output()
                .unwrap());
            let rec = read_exr(&exr);
            assert_eq!((rec.width, rec.height), (w, h));
            assert_eq!(argmax(&rec.pixels, w), (x0, y0), "{conv} window {window}");
            let (pw, ph, px) = read_png(&png);
            assert_eq!((pw, ph), (w, h));
            let at =
                |x: usize, y: usize| px[3 * (y * w + x)] as u32 + px[3 * (y * w + x) + 1] as u32;
            assert!(
                at(x0, y0) > at((x0 + w / 2) % w, h - 1 - y0) + 100,
                "{conv} {window}: spot not bright in the PNG"
            );
        }
    }
}

/// Pure magenta texels (the ringing colour: green 0, red = blue > 0) in the rectangle.
fn magenta(px: &[u8], width: usize, x0: usize, x1: usize, y0: usize, y1: usize) -> usize {
    let mut n = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            let p = &px[3 * (y * width + x)..3 * (y * width + x) + 3];
            if p[1] == 0 && p[0] == p[2] && p[0] > 0 {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn strip_has_seven_panels_and_shows_ringing_in_magenta() {
    // A small sharp spot (0.08 rad) rings at every band count from 2 on; the automatic window
    // removes every negative value (it makes each reconstruction non-negative).
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sharp.exr");
    let c = LatLongConvention::RenderManZUp;
    let spot = c.dir_of_texel(128, 64, 40, 20);
    write_probe(&p, 128, 64, c, |d| {
        let cos = (d[0] * spot[0] + d[1] * spot[1] + d[2] * spot[2]).clamp(-1.0, 1.0);
        let a = cos.acos() / 0.08;
        [0.02 + 50.0 * (-a * a).exp(); 3]
    });
    let pw = 64;
    // Layout: 7 panels of pw x pw/2 with 6-pixel gaps, a 22-pixel label row and a 20-pixel caption.
    let (sw, sh) = (7 * (pw + 6) + 6, 22 + pw / 2 + 20);
    let panel_x = |k: usize| 6 + k * (pw + 6);
    let mut counts = Vec::new();
    for window in ["none", "auto"] {
        let out = dir.path().join(format!("strip_{window}.png"));
        let o = ok(PRTBAKE
            .cmd()
            .arg("project")
            .arg(&p)
            .args([
                "--convention",
                "renderman",
                "--panel-width",
                &pw.to_string(),
                "--window",
                window,
                "--reconstruct-all",
            ])
            .arg(&out)
            .output()
            .unwrap());
        assert!(String::from_utf8_lossy(&o.stdout).contains("wrote"));
        let (w, h, px) = read_png(&out);
        assert_eq!((w, h), (sw, sh));
        counts.push(
            (0..7)
                .map(|k| magenta(&px, w, panel_x(k), panel_x(k) + pw, 22, 22 + pw / 2))
                .collect::<Vec<_>>(),
        );
    }
    // The original and the 1-band panel (a constant, positive) never ring; 2..6 bands do
    // without a window (a 0.08 rad spot is far from band-limited), and not at all with `auto`.
    let (none, auto) = (&counts[0], &counts[1]);
    assert_eq!((none[0], none[1]), (0, 0), "{none:?}");
    assert!(none[2..].iter().all(|&n| n > 20), "{none:?}");
    assert!(auto.iter().all(|&n| n == 0), "{auto:?}");
}

#[test]
fn plots_write_decodable_pngs() {
    let dir = tempfile::tempdir().unwrap();
    let k = dir.path().join("kernel.png");
    ok(PRTBAKE
        .cmd()
        .args(["plot", "kernel", "--bands", "3,5,9", "-o"])
        .arg(&k)
        .output()
        .unwrap());
    let (w, h, px) = read_png(&k);
    assert_eq!((w, h), (1300, 600));
    // Not blank: the curves put plenty of non-white pixels on the canvas.
    let ink = px
        .chunks_exact(3)
        .filter(|p| p.iter().any(|&c| c < 128))
        .count();
    assert!(ink > 5000, "{ink} dark pixels");

    let b = dir.path().join("basis.png");
    ok(PRTBAKE
        .cmd()
        .args(["plot", "basis", "--bands", "3", "--panel", "64", "-o"])
        .arg(&b)
        .output()
        .unwrap());
    let (w, h, px) = read_png(&b);
    // 2n-1 columns by n rows of panels, each with an 18-pixel label row, under a 54-pixel title.
    assert_eq!((w, h), (5 * 64, 54 + 3 * (64 + 18)));
    // Panel (l=1, m=0), y_10 = 0.4886 z: green (positive) on top, red at the bottom.
    let (x0, y0) = (2 * 64, 54 + (64 + 18) + 18);
    let col = |x: usize, y: usize| {
        let p = &px[3 * ((y0 + y) * w + x0 + x)..3 * ((y0 + y) * w + x0 + x) + 3];
        [p[0], p[1], p[2]]
    };
    let (top, bottom) = (col(32, 16), col(32, 48));
    assert!(top[1] > top[0] + 40, "top of y_10 should be green: {top:?}");
    assert!(
        bottom[0] > bottom[1] + 40,
        "bottom of y_10 should be red: {bottom:?}"
    );
}

#[test]
fn bad_picture_arguments_error_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let probe = d.join("p.exr");
    write_probe(&probe, 32, 16, LatLongConvention::OpenExrYUp, |_| [1.0; 3]);
    let cube = d.join("cube.exr");
    write_probe(&cube, 48, 32, LatLongConvention::OpenExrYUp, |_| [1.0; 3]);
    let os = |s: &str| PathBuf::from(s).into_os_string();
    let out = d.join("o.png");
    let (p, o) = (probe.as_os_str(), out.as_os_str());
    PRTBAKE.fails_with(
        &[
            &os("plot"),
            &os("kernel"),
            &os("--bands"),
            &os("0"),
            &os("-o"),
            o,
        ],
        2,
        "band counts",
    );
    PRTBAKE.fails_with(
        &[
            &os("plot"),
            &os("kernel"),
            &os("--bands"),
            &os("3,x"),
            &os("-o"),
            o,
        ],
        2,
        "invalid value",
    );
    PRTBAKE.fails_with(
        &[
            &os("plot"),
            &os("basis"),
            &os("--bands"),
            &os("9"),
            &os("-o"),
            o,
        ],
        2,
        "1..=8",
    );
    PRTBAKE.fails_with(
        &[
            &os("plot"),
            &os("basis"),
            &os("--panel"),
            &os("8"),
            &os("-o"),
            o,
        ],
        2,
        "32..=512",
    );
    PRTBAKE.fails_with(&[&os("plot"), &os("kernel")], 2, "--output");
    PRTBAKE.fails_with(
        &[
            &os("project"),
            cube.as_os_str(),
            &os("--layout"),
            &os("cube"),
            &os("--png"),
            o,
        ],
        2,
        "--layout latlong",
    );
    PRTBAKE.fails_with(
        &[
            &os("project"),
            p,
            &os("--irradiance"),
            &os("--reconstruct-all"),
            o,
        ],
        2,
        "--irradiance",
    );
    PRTBAKE.fails_with(
        &[
            &os("project"),
            p,
            &os("--panel-width"),
            &os("7"),
            &os("--reconstruct-all"),
            o,
        ],
        2,
        "--panel-width",
    );
    assert!(!out.exists(), "no output after usage errors");
    // Unwritable outputs: exit 5, nothing left behind.
    let missing = d.join("missing/r.exr");
    PRTBAKE.fails_with(
        &[&os("project"), p, &os("--reconstruct"), missing.as_os_str()],
        5,
        "does not exist",
    );
    PRTBAKE.fails_with(
        &[&os("plot"), &os("kernel"), &os("-o"), d.as_os_str()],
        5,
        "is a directory",
    );
    PRTBAKE.fails_with(
        &[&os("project"), p, &os("--reconstruct-all"), d.as_os_str()],
        5,
        "is a directory",
    );
    let left = listing(d);
    assert_eq!(left.len(), 2, "only the two inputs remain: {left:?}");
}

#[test]
fn irradiance_reconstruction_of_a_constant_probe() {
    // Constant radiance L = (1, 0.5, 0.25) has irradiance π L everywhere (Ramamoorthi-Hanrahan
    // A_0 = π). The other coefficients are midpoint-rule error, O(h²): measured max relative
    // deviation 5.0e-4 at 64x32, bound 1e-3. The PNG is exposed for the irradiance's own mean
    // luminance π L̄ (not the probe's L̄), so texel channel k is srgb(1 - exp(-0.6 L_k / L̄)),
    // within 1 code value.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("const.exr");
    write_probe(&p, 64, 32, LatLongConvention::OpenExrYUp, |_| {
        [1.0, 0.5, 0.25]
    });
    let (exr, png) = (dir.path().join("e.exr"), dir.path().join("e.png"));
    ok(PRTBAKE
        .cmd()
        .arg("project")
        .arg(&p)
        .args(["--bands", "3", "--irradiance", "--reconstruct"])
        .arg(&exr)
        .arg("--png")
        .arg(&png)
        .output()
        .unwrap());
    let e = read_exr(&exr);
    let want = [1.0, 0.5, 0.25].map(|v| std::f64::consts::PI * v);
    let dev = e
        .pixels
        .iter()
        .flat_map(|c| (0..3).map(move |k| (c[k] as f64 / want[k] - 1.0).abs()))
        .fold(0.0, f64::max);
    eprintln!("irradiance: max relative deviation {dev:.2e}");
    assert!(dev < 1e-3, "{dev:.2e}");
    let (w, h, px) = read_png(&png);
    assert_eq!((w, h), (64, 32));
    // Mean luminance of L: 0.2126 + 0.7152 * 0.5 + 0.0722 * 0.25 = 0.58825.
    let lbar = 0.2126 + 0.7152 * 0.5 + 0.0722 * 0.25;
    let expect = [1.0, 0.5, 0.25].map(|v: f64| {
        let lin = 1.0 - (-0.6 * v / lbar).exp();
        let s = if lin <= 0.0031308 {
            12.92 * lin
        } else {
            1.055 * lin.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0 + 0.5).floor() as i32
    });
    for p in px.chunks_exact(3) {
        for k in 0..3 {
            assert!((p[k] as i32 - expect[k]).abs() <= 1, "{p:?} vs {expect:?}");
        }
    }
}
