//! Projection, reconstruction and layout tests against closed forms and brute-force oracles.
#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

use prt_core::envmap::{
    project_cube, project_latlong, reconstruct_latlong, CubeConvention, CubeFace, CubeTexel,
    LatLongConvention,
};
use prt_core::sh::project::{project_samples, project_samples_rgb};
use prt_core::sh::quadrature::ProductGrid;
use prt_core::sh::{eval_basis_f64, index, Evaluator64, ShError};
use std::f64::consts::PI;

// The LCG rather than `prt_test_support::Rng`: `sun_next_to_dim_sky_keeps_precision`'s 4e-14
// bound was measured on this input, and on SplitMix64's the OpenExrYUp error is 4.4e-14 (the
// bound is a measured margin, not a proven one).
use prt_test_support::Lcg;

fn unit(d: [f64; 3]) -> [f64; 3] {
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    d.map(|c| c / n)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Neumaier-compensated sum.
#[derive(Default, Clone, Copy)]
struct Neumaier {
    s: f64,
    c: f64,
}
impl Neumaier {
    fn add(&mut self, v: f64) {
        let t = self.s + v;
        self.c += if self.s.abs() >= v.abs() {
            (self.s - t) + v
        } else {
            (v - t) + self.s
        };
        self.s = t;
    }
    fn get(self) -> f64 {
        self.s + self.c
    }
}

/// Brute-force `O(W H n²)` lat-long projection with compensated sums: returns the coefficients
/// and, per coefficient, `Σ |term|` (the scale on which rounding is judged).
fn brute_latlong(
    bands: usize,
    img: &[[f32; 3]],
    w: usize,
    h: usize,
    conv: LatLongConvention,
) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    let nc = bands * bands;
    let ev = Evaluator64::new(bands).unwrap();
    let mut y = vec![0.0; nc];
    let mut acc = vec![[Neumaier::default(); 3]; nc];
    let mut mag = vec![[0.0; 3]; nc];
    for j in 0..h {
        let om = LatLongConvention::texel_solid_angle(w, h, j);
        for i in 0..w {
            ev.eval(conv.dir_of_texel(w, h, i, j), &mut y).unwrap();
            for q in 0..nc {
                for ch in 0..3 {
                    let t = om * img[j * w + i][ch] as f64 * y[q];
                    acc[q][ch].add(t);
                    mag[q][ch] += t.abs();
                }
            }
        }
    }
    (acc.iter().map(|a| a.map(|n| n.get())).collect(), mag)
}

fn random_image(w: usize, h: usize, seed: u64) -> Vec<[f32; 3]> {
    let mut r = Lcg(seed);
    (0..w * h)
        .map(|_| [r.f64() as f32, r.f64() as f32, r.f64() as f32])
        .collect()
}

#[test]
fn band_limited_function_round_trips_on_product_grid() {
    // f = Σ c y with random c in [-1, 1), sampled on the (L+1)x(2L+1) grid: projection with the
    // grid weights returns c. Only rounding remains, on the scale of max |f| (which grows ~n/2):
    // measured 2.5e-16, 2.5e-15, 6.0e-15, 1.4e-14 at 3, 9, 17, 25 bands, i.e. <= 1.0e-15 max|f|.
    // Asserted: < 1e-14 up to 17 bands, < 2e-15 max|f| at every band count.
    for bands in [1usize, 3, 9, 17, 25] {
        let mut r = Lcg(bands as u64);
        let c: Vec<f64> = (0..bands * bands).map(|_| 2.0 * r.f64() - 1.0).collect();
        let grid = ProductGrid::for_bands(bands).unwrap();
        let (dirs, w) = grid.points();
        let vals: Vec<f64> = dirs
            .iter()
            .map(|d| dot3(&eval_basis_f64(bands, *d), &c))
            .collect();
        let fmax = vals.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let got = project_samples(bands, &dirs, &w, &vals).unwrap();
        let worst = got
            .iter()
            .zip(&c)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 2e-15 * fmax,
            "bands {bands}: {worst:e} (max |f| {fmax})"
        );
        if bands <= 17 {
            assert!(worst < 1e-14, "bands {bands}: {worst:e}");
        }
        // RGB path: the same numbers per channel.
        let rgb: Vec<[f64; 3]> = vals.iter().map(|&v| [v, -v, 2.0 * v]).collect();
        let got3 = project_samples_rgb(bands, &dirs, &w, &rgb).unwrap();
        for k in 0..c.len() {
            let tol = 2e-15 * fmax;
            assert!((got3[k][0] - c[k]).abs() < tol && (got3[k][1] + c[k]).abs() < tol);
            assert!((got3[k][2] - 2.0 * c[k]).abs() < 2.0 * tol);
        }
    }
}

/// Compensated dot product, so that the sampled values carry no rounding of their own.
fn dot3(a: &[f64], b: &[f64]) -> f64 {
    let mut s = Neumaier::default();
    for (x, y) in a.iter().zip(b) {
        s.add(x * y);
    }
    s.get()
}

#[test]
fn separable_latlong_equals_brute_force() {
    // Same quadrature (centre sample x exact solid angle), different summation order and, for
    // OpenExrYUp, the exact frame change: agreement within 1e-12 absolute (coefficients O(1)).
    for conv in LatLongConvention::ALL {
        for (w, h, bands) in [
            (64usize, 32usize, 9usize),
            (37, 19, 13),
            (8, 3, 4),
            (1, 1, 2),
        ] {
            let img = random_image(w, h, (w * h) as u64);
            let sep = project_latlong(bands, &img, w, h, conv).unwrap();
            let (bf, _) = brute_latlong(bands, &img, w, h, conv);
            for k in 0..bands * bands {
                for ch in 0..3 {
                    let e = (sep[k][ch] - bf[k][ch]).abs();
                    assert!(e < 1e-12, "{conv:?} {w}x{h} bands {bands} k={k}: {e:e}");
                }
            }
        }
    }
}

#[test]
fn constant_map_projects_to_sqrt_4pi() {
    // Exact solid angles: Σ Ω = 4π to rounding, so c_00 = 4π y_00 = √(4π) within 1e-12.
    let c00 = (4.0 * PI).sqrt();
    for conv in LatLongConvention::ALL {
        for (w, h) in [(1usize, 1usize), (6, 3), (1024, 512)] {
            let c = project_latlong(3, &vec![[1.0f32; 3]; w * h], w, h, conv).unwrap();
            for ch in 0..3 {
                assert!((c[0][ch] - c00).abs() < 1e-12, "{conv:?} {w}x{h}");
            }
        }
    }
    for conv in CubeConvention::ALL {
        for n in [1usize, 7, 64] {
            let c = project_cube(4, &vec![[1.0f32; 3]; 6 * n * n], n, conv).unwrap();
            assert!((c[0][0] - c00).abs() < 1e-12, "{conv:?} N={n}");
            // The cube's sampling is octahedrally symmetric: no invariant at l = 1, 2, 3, so those
            // coefficients of a constant vanish to rounding.
            for q in 1..16 {
                assert!(c[q][1].abs() < 1e-13, "{conv:?} N={n} q={q}: {:e}", c[q][1]);
            }
        }
    }
}

/// Clamped-cosine factors A_l (Ramamoorthi & Hanrahan 2001): π, 2π/3, π/4, 0, -π/24.
const A: [f64; 5] = [PI, 2.0 * PI / 3.0, PI / 4.0, 0.0, -PI / 24.0];

/// Max error of the projection of max(d·a, 0) against c_lm = A_l y_lm(a).
fn clamped_cosine_error(c: &[[f64; 3]], a: [f64; 3]) -> f64 {
    let y = eval_basis_f64(5, a);
    let mut worst: f64 = 0.0;
    for l in 0..5 {
        for m in -(l as i64)..=l as i64 {
            let k = index(l, m);
            worst = worst.max((c[k][0] - A[l] * y[k]).abs());
        }
    }
    worst
}

#[test]
fn clamped_cosine_latlong_matches_closed_form() {
    // Midpoint rule with exact areas: error O(h²), h = π/H. Measured max coefficient error,
    // 5 bands: OpenExrYUp 5.0e-5 / 1.25e-5, RenderManZUp and BlenderZUp 1.10e-4 / 2.64e-5 at
    // 256x128 / 512x256 (about 0.18 h²). Asserted: < 2e-4 and < 5e-5, ratio > 3 (second order).
    let a = unit([0.3, -0.5, 0.8]);
    for conv in LatLongConvention::ALL {
        let mut errs = vec![];
        for (w, h) in [(256usize, 128usize), (512, 256)] {
            let img: Vec<[f32; 3]> = (0..w * h)
                .map(|k| {
                    let v = dot(conv.dir_of_texel(w, h, k % w, k / w), a).max(0.0) as f32;
                    [v; 3]
                })
                .collect();
            let c = project_latlong(5, &img, w, h, conv).unwrap();
            errs.push(clamped_cosine_error(&c, a));
        }
        eprintln!("clamped cosine {conv:?}: {:e} {:e}", errs[0], errs[1]);
        assert!(errs[0] < 2e-4 && errs[1] < 5e-5, "{conv:?}: {errs:?}");
        assert!(
            errs[0] / errs[1] > 3.0,
            "{conv:?}: not second order {errs:?}"
        );
    }
}

#[test]
fn clamped_cosine_cube_matches_closed_form() {
    // Midpoint rule on the cube: measured 3.9e-4 (N = 32) and 9.9e-5 (N = 64), second order.
    let a = unit([-0.2, 0.7, 0.4]);
    let mut errs = vec![];
    for n in [32usize, 64] {
        let conv = CubeConvention::Oiio3x2;
        let mut img = vec![[0.0f32; 3]; 6 * n * n];
        for k in 0..6 * n * n {
            let t = conv.texel_of_index(n, k);
            img[k] = [dot(conv.dir_of_texel(n, t), a).max(0.0) as f32; 3];
        }
        errs.push(clamped_cosine_error(
            &project_cube(5, &img, n, conv).unwrap(),
            a,
        ));
    }
    eprintln!("clamped cosine cube: {:e} {:e}", errs[0], errs[1]);
    assert!(errs[0] < 1e-3 && errs[1] < 2.5e-4, "{errs:?}");
    assert!(errs[0] / errs[1] > 3.0, "not second order {errs:?}");
}

#[test]
fn single_bright_texel_points_at_its_direction() {
    // One non-zero texel: c = Ω v y(d_centre), so the l = 1 dipole (-c_11, -c_1-1, c_10) points
    // exactly (1e-14) at the texel centre, and that centre is within a texel of the target.
    let targets = [
        unit([0.3, -0.5, 0.8]),
        unit([-0.9, 0.1, -0.2]),
        [0.0, 0.0, 1.0],
        unit([0.0, 1.0, 1e-3]),
    ];
    let (w, h) = (64usize, 32usize);
    for conv in LatLongConvention::ALL {
        for a in targets {
            let (x, y) = conv.texel_of_dir(w, h, a).unwrap();
            let mut img = vec![[0.0f32; 3]; w * h];
            img[y * w + x] = [1.0, 2.0, 3.0];
            let c = project_latlong(2, &img, w, h, conv).unwrap();
            let d = unit([-c[3][0], -c[1][0], c[2][0]]);
            let centre = conv.dir_of_texel(w, h, x, y);
            assert!(
                (0..3).all(|k| (d[k] - centre[k]).abs() < 1e-14),
                "{conv:?} {a:?}"
            );
            assert!(
                dot(centre, a) > (PI / h as f64 * 1.5).cos(),
                "{conv:?} {a:?}"
            );
            // Channels scale with the texel value; total = Ω v √(4π)... c_00 = Ω v y_00.
            let om = LatLongConvention::texel_solid_angle(w, h, y);
            assert!((c[0][2] - 3.0 * om * 0.5 / PI.sqrt()).abs() < 1e-16);
        }
    }
    let n = 16;
    for conv in CubeConvention::ALL {
        for a in targets {
            let t = conv.texel_of_dir(n, a).unwrap();
            let mut img = vec![[0.0f32; 3]; 6 * n * n];
            img[conv.index_of_texel(n, t)] = [1.0; 3];
            let c = project_cube(2, &img, n, conv).unwrap();
            let d = unit([-c[3][0], -c[1][0], c[2][0]]);
            let centre = conv.dir_of_texel(n, t);
            assert!(
                (0..3).all(|k| (d[k] - centre[k]).abs() < 1e-14),
                "{conv:?} {a:?}"
            );
            assert!(dot(centre, a) > (2.0 / n as f64).cos(), "{conv:?} {a:?}");
        }
    }
}

#[test]
fn cube_conventions_agree_on_the_same_content() {
    // The same cube content stored three ways projects to bit-identical coefficients.
    let n = 12;
    let mut r = Lcg(7);
    let content: Vec<[f32; 3]> = (0..6 * n * n).map(|_| [r.f64() as f32; 3]).collect();
    let mut results = vec![];
    for conv in CubeConvention::ALL {
        let mut img = vec![[0.0f32; 3]; 6 * n * n];
        for f in 0..6 {
            for y in 0..n {
                for x in 0..n {
                    let t = CubeTexel {
                        face: CubeFace::ALL[f],
                        x,
                        y,
                    };
                    img[conv.index_of_texel(n, t)] = content[(f * n + y) * n + x];
                }
            }
        }
        results.push(project_cube(5, &img, n, conv).unwrap());
    }
    assert_eq!(results[0], results[1]);
    assert_eq!(results[0], results[2]);
}

#[test]
fn sun_next_to_dim_sky_keeps_precision() {
    // A 1e9 sun in one pixel of a sky in [0.05, 1). f64 accumulation stays within 4e-14 of
    // Σ|terms| of the compensated brute-force oracle (the recursive-summation bound (W+H)ε = 2e-14,
    // plus for OpenExrYUp the rounding of its frame change, a Gauss-Legendre re-projection with
    // n² terms per coefficient; measured 3.4e-15 RenderManZUp, 2.5e-14 OpenExrYUp; f32 accumulation
    // would be ~1e-7 of it), and the sky is recovered from (sun + sky) - sun to 2e-9 absolute
    // (sky coefficients are O(1), the sun's up to ~7e5, so ε|c_sun| ~ 1.6e-10 per rounding;
    // measured 4.3e-10 / 6.6e-10; f32 accumulation would give ~1e-2).
    let (w, h, bands) = (128usize, 64usize, 5usize);
    for conv in [
        LatLongConvention::RenderManZUp,
        LatLongConvention::OpenExrYUp,
    ] {
        let mut r = Lcg(11);
        let sky: Vec<[f32; 3]> = (0..w * h)
            .map(|_| [(0.05 + 0.95 * r.f64()) as f32; 3])
            .collect();
        let (sx, sy) = conv.texel_of_dir(w, h, unit([0.5, 0.3, 0.6])).unwrap();
        // both = sky + sun exactly: the sky image is dark under the sun.
        let mut sky = sky;
        sky[sy * w + sx] = [0.0; 3];
        let mut both = sky.clone();
        both[sy * w + sx] = [1e9; 3];
        let mut sun = vec![[0.0f32; 3]; w * h];
        sun[sy * w + sx] = [1e9; 3];
        let c_both = project_latlong(bands, &both, w, h, conv).unwrap();
        let (oracle, mag) = brute_latlong(bands, &both, w, h, conv);
        let mut worst_rel: f64 = 0.0;
        for k in 0..bands * bands {
            worst_rel = worst_rel.max((c_both[k][0] - oracle[k][0]).abs() / mag[k][0]);
        }
        eprintln!("sun {conv:?}: worst |c - oracle| / Σ|t| = {worst_rel:e}");
        assert!(worst_rel < 4e-14, "{conv:?}: {worst_rel:e}");
        let c_sky = project_latlong(bands, &sky, w, h, conv).unwrap();
        let c_sun = project_latlong(bands, &sun, w, h, conv).unwrap();
        let mut worst_rec: f64 = 0.0;
        for k in 0..bands * bands {
            let rec = c_both[k][0] - c_sun[k][0];
            worst_rec = worst_rec.max((rec - c_sky[k][0]).abs());
            assert!(
                (rec - c_sky[k][0]).abs() < 2e-9,
                "{conv:?} k={k}: {:e}",
                rec - c_sky[k][0]
            );
        }
        eprintln!("sun {conv:?}: sky recovered to {worst_rec:e}");
    }
    // Cube map: the same recovery test.
    let n = 48;
    let conv = CubeConvention::OpenGl;
    let mut r = Lcg(13);
    let sky: Vec<[f32; 3]> = (0..6 * n * n)
        .map(|_| [(0.05 + 0.95 * r.f64()) as f32; 3])
        .collect();
    let k_sun = conv.index_of_texel(n, conv.texel_of_dir(n, unit([0.5, 0.3, 0.6])).unwrap());
    let mut sky = sky;
    sky[k_sun] = [0.0; 3];
    let mut both = sky.clone();
    both[k_sun] = [1e9; 3];
    let mut sun = vec![[0.0f32; 3]; 6 * n * n];
    sun[k_sun] = [1e9; 3];
    let (cb, cs, ck) = (
        project_cube(bands, &both, n, conv).unwrap(),
        project_cube(bands, &sun, n, conv).unwrap(),
        project_cube(bands, &sky, n, conv).unwrap(),
    );
    for k in 0..bands * bands {
        assert!((cb[k][1] - cs[k][1] - ck[k][1]).abs() < 2e-9, "cube k={k}");
    }
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let (w, h) = (96usize, 48usize);
    let img = random_image(w, h, 3);
    let n = 24;
    let cube = random_image(6 * n, n, 5);
    let mut r = Lcg(17);
    let dirs: Vec<[f64; 3]> = (0..200_000)
        .map(|_| [r.f64() - 0.5, r.f64() - 0.5, r.f64() - 0.5])
        .collect();
    let wts = vec![4.0 * PI / dirs.len() as f64; dirs.len()];
    let vals: Vec<f64> = dirs.iter().map(|d| d[0] * d[0] + d[2]).collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            (
                project_latlong(9, &img, w, h, LatLongConvention::OpenExrYUp).unwrap(),
                project_cube(9, &cube, n, CubeConvention::Oiio6x1).unwrap(),
                project_samples(9, &dirs, &wts, &vals).unwrap(),
                reconstruct_latlong(
                    &project_latlong(9, &img, w, h, LatLongConvention::BlenderZUp).unwrap(),
                    w,
                    h,
                    LatLongConvention::BlenderZUp,
                )
                .unwrap(),
            )
        })
    };
    let one = run(1);
    for t in [2, 3, 5] {
        assert!(run(t) == one, "{t} threads differ from 1");
    }
}

#[test]
fn reconstruct_latlong_matches_direct_evaluation() {
    // Separable reconstruction vs evaluating Σ c y(d) at each pixel centre in f64: the output is
    // f32, so within 2^-23 relative to the largest value.
    let bands = 8;
    let mut r = Lcg(23);
    let c: Vec<[f64; 3]> = (0..bands * bands)
        .map(|_| [2.0 * r.f64() - 1.0, r.f64(), -r.f64()])
        .collect();
    let (w, h) = (40usize, 20usize);
    for conv in LatLongConvention::ALL {
        let img = reconstruct_latlong(&c, w, h, conv).unwrap();
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for j in 0..h {
            for i in 0..w {
                let y = eval_basis_f64(bands, conv.dir_of_texel(w, h, i, j));
                for ch in 0..3 {
                    let e: f64 = y.iter().zip(&c).map(|(a, b)| a * b[ch]).sum();
                    worst = worst.max((img[j * w + i][ch] as f64 - e).abs());
                    scale = scale.max(e.abs());
                }
            }
        }
        assert!(
            worst <= scale * 2f64.powi(-23),
            "{conv:?}: {worst:e} of {scale}"
        );
    }
}

#[test]
fn bad_inputs_are_errors_naming_the_culprit() {
    let img = vec![[0.5f32; 3]; 8 * 4];
    let conv = LatLongConvention::RenderManZUp;
    assert!(matches!(
        project_latlong(0, &img, 8, 4, conv),
        Err(ShError::BadBands(0))
    ));
    assert!(matches!(
        project_latlong(3, &img, 8, 5, conv),
        Err(ShError::BadLength { .. })
    ));
    assert!(project_latlong(3, &[], 0, 0, conv).is_err());
    let mut bad = img.clone();
    bad[3 * 8 + 5][1] = f32::NAN;
    bad[3 * 8 + 6][0] = f32::INFINITY;
    match project_latlong(3, &bad, 8, 4, conv) {
        Err(ShError::NonFinite { at, .. }) => {
            assert!(at.contains("x=5, y=3") && at.contains("channel 1"), "{at}")
        }
        other => panic!("{other:?}"),
    }
    let mut cube = vec![[1.0f32; 3]; 6 * 4 * 4];
    assert!(project_cube(3, &cube[1..], 4, CubeConvention::OpenGl).is_err());
    assert!(project_cube(3, &[], 0, CubeConvention::OpenGl).is_err());
    cube[CubeConvention::OpenGl.index_of_texel(
        4,
        CubeTexel {
            face: CubeFace::NegY,
            x: 2,
            y: 1,
        },
    )][2] = f32::NAN;
    match project_cube(3, &cube, 4, CubeConvention::OpenGl) {
        Err(ShError::NonFinite { at, .. }) => assert!(at.contains("ny (x=2, y=1)"), "{at}"),
        other => panic!("{other:?}"),
    }
    let dirs = [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0]];
    assert!(matches!(
        project_samples(2, &dirs, &[1.0, 1.0], &[1.0, 1.0]),
        Err(ShError::BadDirectionAt { index: 1, .. })
    ));
    assert!(project_samples(2, &dirs[..1], &[1.0, 1.0], &[1.0]).is_err());
    assert!(matches!(
        project_samples(2, &dirs[..1], &[f64::NAN], &[1.0]),
        Err(ShError::NonFinite { .. })
    ));
    assert!(project_samples_rgb(2, &dirs[..1], &[1.0], &[[1.0, f64::NAN, 0.0]]).is_err());
    assert!(reconstruct_latlong(&[[0.0; 3]; 5], 4, 2, conv).is_err());
    assert!(reconstruct_latlong(&[[0.0; 3]; 4], 0, 2, conv).is_err());
    assert!(reconstruct_latlong(&[[f64::NAN; 3]; 4], 4, 2, conv).is_err());
}
