//! Accuracy of the SH basis evaluation (crates/prt-core/src/sh/eval/) against independent
//! oracles: mpmath reference values (tools/gen_sh_reference.py), Unsöld's theorem, the addition
//! theorem, exact pole zeros, f32 against f64, and batch/single/thread-count consistency.
//!
//! Errors are measured relative to the band scale `s_l = √((2l+1)/4π)` (the RMS of `y_lm` over
//! the sphere times √(2l+1), the natural size of band `l`), so values near a zero do not make a
//! relative test meaningless.

use prt_core::sh::legendre::legendre_all;
use prt_core::sh::{Evaluator32, Evaluator64, ShError};
use prt_test_support::Rng;
use std::f64::consts::PI;

fn band_scale(l: usize) -> f64 {
    ((2 * l + 1) as f64 / (4.0 * PI)).sqrt()
}

/// Neumaier-compensated sum, so the oracle side adds no error of its own at 4001 terms.
use prt_test_support::compensated_sum as sum_comp;

fn eval64(bands: usize, d: [f64; 3]) -> Vec<f64> {
    let ev = Evaluator64::new(bands).unwrap();
    let mut out = vec![0.0; bands * bands];
    ev.eval(d, &mut out).unwrap();
    out
}

/// Max over l of |Σ_m y_lm² / s_l² - 1|, and of the same for the addition theorem against
/// P_l(a·b) (Bonnet's recurrence, whose own error is ~√l ulp).
fn unsold_max(y: &[f64], bands: usize) -> f64 {
    (0..bands)
        .map(|l| {
            let s = sum_comp((l * l..(l + 1) * (l + 1)).map(|i| y[i] * y[i]));
            (s / (band_scale(l) * band_scale(l)) - 1.0).abs()
        })
        .fold(0.0, f64::max)
}

fn addition_max(ya: &[f64], yb: &[f64], a: [f64; 3], b: [f64; 3], bands: usize) -> f64 {
    let dot = sum_comp([a[0] * b[0], a[1] * b[1], a[2] * b[2]]);
    let p = legendre_all(bands, dot.clamp(-1.0, 1.0));
    (0..bands)
        .map(|l| {
            let s = sum_comp((l * l..(l + 1) * (l + 1)).map(|i| ya[i] * yb[i]));
            (s / (band_scale(l) * band_scale(l)) - p[l]).abs()
        })
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------------------------
// mpmath reference data

struct Block {
    dir: [f64; 3],
    lmax: usize,
    vals: Vec<f64>, // index l(l+1)+m
}

struct Point {
    dir: [f64; 3],
    l: usize,
    m: i64,
    val: f64,
}

fn reference() -> (Vec<Block>, Vec<Point>) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/fixtures/sh/sh_reference.txt"
    );
    let text = std::fs::read_to_string(path).expect("reference data (tools/gen_sh_reference.py)");
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let (mut blocks, mut points) = (Vec::new(), Vec::new());
    let f = |s: &str| s.parse::<f64>().unwrap();
    while let Some(line) = lines.next() {
        let t: Vec<&str> = line.split_whitespace().collect();
        let dir = [f(t[1]), f(t[2]), f(t[3])];
        match t[0] {
            "block" => {
                let lmax: usize = t[4].parse().unwrap();
                let mut vals = Vec::with_capacity((lmax + 1) * (lmax + 1));
                for l in 0..=lmax {
                    let row: Vec<f64> = lines.next().unwrap().split_whitespace().map(f).collect();
                    assert_eq!(row.len(), 2 * l + 1);
                    vals.extend(row);
                }
                blocks.push(Block { dir, lmax, vals });
            }
            "point" => points.push(Point {
                dir,
                l: t[4].parse().unwrap(),
                m: t[5].parse().unwrap(),
                val: f(t[6]),
            }),
            other => panic!("unknown record {other}"),
        }
    }
    (blocks, points)
}

fn max_err_vs_block(y: &[f64], b: &Block, lmax: usize) -> f64 {
    (0..=lmax)
        .flat_map(|l| (l * l..(l + 1) * (l + 1)).map(move |i| (l, i)))
        .map(|(l, i)| (y[i] - b.vals[i]).abs() / band_scale(l))
        .fold(0.0, f64::max)
}

#[test]
fn matches_mpmath_reference_to_l200() {
    // Target 1e-12 of the band scale for l <= 200 (issue 2). Measured: ~2e-14 (the f64 rounding
    // of the input direction, amplified ~l times, is all that is left).
    let (blocks, _) = reference();
    assert_eq!(blocks.len(), 5);
    for b in &blocks {
        let n = b.lmax + 1;
        // The dispatcher (compensated path above 64 bands, plain recurrence below) ...
        let err = max_err_vs_block(&eval64(n, b.dir), b, b.lmax);
        assert!(
            err < 1e-12,
            "dir {:?} lmax {}: error {err:e}",
            b.dir,
            b.lmax
        );
        // ... the plain recurrence at every band count ...
        let ev = Evaluator64::new(n).unwrap();
        let mut y = vec![0.0; n * n];
        ev.eval_recurrence_unchecked(unit(b.dir), &mut y);
        let err = max_err_vs_block(&y, b, b.lmax);
        assert!(
            err < 1e-12,
            "plain recurrence, dir {:?}: error {err:e}",
            b.dir
        );
        // ... and every small band count, including the unrolled polynomials.
        // A few ulps of the band scale (4.4e-16 is 2 ulps of 1).
        for n in 1..=6 {
            let err = max_err_vs_block(&eval64(n, b.dir), b, n - 1);
            assert!(err < 4e-15, "bands {n} dir {:?}: error {err:e}", b.dir);
        }
    }
}

/// The direction as the evaluator normalises it (the reference directions are unit to ~1 ulp).
fn unit(d: [f64; 3]) -> [f64; 3] {
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    [d[0] / n, d[1] / n, d[2] / n]
}

#[test]
fn high_bands_keep_full_relative_precision() {
    // l = 2000 at sin θ = 0.37: the columns m ≈ 700-740 start near 1e-319 (below the normal
    // range) and must come back to O(1) with full precision: the sectoral rescaling. m = 1000
    // (~1e-69) and m = 1200 lie deep in the evanescent region, where only the rescaling keeps
    // any digits at all. Tolerance: 1e-11 of the value itself (|value| < band scale) for the
    // O(1) values; the input's rounding moves these by ~l·1e-16 relative.
    let (_, points) = reference();
    let mut by_dir: Vec<([f64; 3], usize, Vec<&Point>)> = Vec::new();
    for p in &points {
        match by_dir.iter_mut().find(|(d, l, _)| *d == p.dir && *l == p.l) {
            Some((_, _, v)) => v.push(p),
            None => by_dir.push((p.dir, p.l, vec![p])),
        }
    }
    assert_eq!(by_dir.len(), 2);
    for (dir, l, pts) in by_dir {
        let y = eval64(l + 1, dir);
        for p in pts {
            let got = y[prt_core::sh::index(p.l, p.m)];
            let rel = (got - p.val).abs() / p.val.abs();
            let tol = if p.val.abs() > 1e-3 * band_scale(l) {
                1e-11
            } else {
                1e-9
            };
            assert!(
                rel < tol,
                "l={} m={}: {got:e} vs {:e} (rel {rel:e})",
                p.l,
                p.m,
                p.val
            );
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Identities

#[test]
fn unsold_and_addition_every_l_to_2000_generic() {
    // Target 1e-13 for every l <= 2000 (issue 2). Before the compensation (sh/eval/high.rs)
    // the worst of 20 random directions reached 1e-13 at l = 200 and 1e-12 at l = 2000, growing
    // linearly in l: the rounded unit vector lies ~1e-16 off the sphere, and the recurrence
    // (which treats ρ and z as independent) turns that into a systematic l·1e-16·κ error.
    // Measured now: ~3e-14 worst case.
    let bands = 2001;
    let ev = Evaluator64::new(bands).unwrap();
    let mut rng = Rng::new(0x9E37_79B9_7F4A_7C15);
    let (mut ya, mut yb) = (vec![0.0; bands * bands], vec![0.0; bands * bands]);
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..4 {
        let (a, b) = (rng.unit_f64().to_array(), rng.unit_f64().to_array());
        ev.eval(a, &mut ya).unwrap();
        ev.eval(b, &mut yb).unwrap();
        worst.0 = worst
            .0
            .max(unsold_max(&ya, bands))
            .max(unsold_max(&yb, bands));
        worst.1 = worst.1.max(addition_max(&ya, &yb, a, b, bands));
    }
    assert!(worst.0 < 1e-13, "Unsöld error {:e}", worst.0);
    assert!(worst.1 < 1e-13, "addition theorem error {:e}", worst.1);
}

#[test]
fn unsold_and_addition_near_the_poles() {
    // Within 1e-6 rad of either pole the input's rounding (an ulp of z ≈ 1 is 1e-16, an angle
    // of ~1e-10 at ρ = 1e-6) is amplified ~l² by the basis: the target is 1e-9 (issue 2).
    let bands = 2001;
    let ev = Evaluator64::new(bands).unwrap();
    let (mut ya, mut yb) = (vec![0.0; bands * bands], vec![0.0; bands * bands]);
    let mut worst = (0.0f64, 0.0f64);
    for (k, &theta) in [1e-6f64, 3e-7, 1e-9].iter().enumerate() {
        for &south in &[false, true] {
            let phi = 0.7 + k as f64;
            let sz = if south { -1.0 } else { 1.0 };
            let a = unit([
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                sz * theta.cos(),
            ]);
            let t2 = 0.5 * theta;
            let b = unit([
                t2.sin() * (phi + 2.0).cos(),
                t2.sin() * (phi + 2.0).sin(),
                sz * t2.cos(),
            ]);
            ev.eval(a, &mut ya).unwrap();
            ev.eval(b, &mut yb).unwrap();
            worst.0 = worst.0.max(unsold_max(&ya, bands));
            worst.1 = worst.1.max(addition_max(&ya, &yb, a, b, bands));
        }
    }
    assert!(worst.0 < 1e-9, "Unsöld error near the poles {:e}", worst.0);
    assert!(
        worst.1 < 1e-9,
        "addition theorem error near the poles {:e}",
        worst.1
    );
}

#[test]
fn exact_zeros_at_the_poles() {
    for &bands in &[1usize, 2, 3, 4, 5, 9, 64, 65, 300] {
        for &d in &[
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [0.0, 0.0, 7.5],
            [-0.0, 0.0, -1e-300],
        ] {
            let y = eval64(bands, d);
            let north = d[2] > 0.0;
            for l in 0..bands {
                let base = l * (l + 1);
                for m in 1..=l {
                    assert_eq!(y[base + m], 0.0, "bands {bands} l {l} m {m}");
                    assert_eq!(y[base - m], 0.0, "bands {bands} l {l} m -{m}");
                }
                // y_l0 at the poles is ±s_l (P_l(±1) = (±1)^l). At z = ±1 the recurrence's two
                // characteristic roots coincide, so the rounding of its coefficients accumulates
                // ∝ l²: measured 2.3e-13 at l = 299 (~2.6e-18 l²); bound 1e-17 l² + 4e-16.
                let expect = if north || l % 2 == 0 {
                    band_scale(l)
                } else {
                    -band_scale(l)
                };
                let tol = (1e-17 * (l * l) as f64 + 4e-16) * band_scale(l);
                assert!(
                    (y[base] - expect).abs() < tol,
                    "bands {bands} l {l}: {} vs {expect}",
                    y[base]
                );
            }
        }
    }
    let y = Evaluator32::new(9).unwrap();
    let mut out = vec![1.0f32; 81];
    y.eval([0.0, 0.0, -2.0], &mut out).unwrap();
    for l in 0..9usize {
        for m in 1..=l {
            assert_eq!(out[l * (l + 1) + m], 0.0);
            assert_eq!(out[l * (l + 1) - m], 0.0);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Paths and precisions agree

#[test]
fn unrolled_and_compensated_paths_equal_the_recurrence() {
    // The hand-unrolled polynomials (bands <= UNROLLED_MAX_BANDS) and the compensated path (bands >
    // 64) compute the same function as the plain recurrence and differ by rounding only. The
    // polynomials read z where the recurrence reads 1-|z| = ρ²/(1+|z|); on a rounded unit vector
    // (ρ²+z² = 1 ± 1e-16) those differ by ~|∂y/∂z|·1e-16, up to ~10 ulps of the band scale for
    // y_40 (measured 2.5e-15): bound 4e-15, as against mpmath. The compensation moves values by
    // ~l·1e-16 at l < 200.
    let mut rng = Rng::new(7);
    for _ in 0..2000 {
        let d = rng.unit_f64().to_array();
        for bands in 1..=prt_core::sh::UNROLLED_MAX_BANDS {
            let ev = Evaluator64::new(bands).unwrap();
            let (mut a, mut b) = (vec![0.0; bands * bands], vec![0.0; bands * bands]);
            ev.eval_unit_unchecked(d, &mut a);
            ev.eval_recurrence_unchecked(d, &mut b);
            for l in 0..bands {
                for i in l * l..(l + 1) * (l + 1) {
                    assert!(
                        (a[i] - b[i]).abs() <= 4e-15 * band_scale(l),
                        "bands {bands} i {i}: {} vs {}",
                        a[i],
                        b[i]
                    );
                }
            }
        }
    }
    let bands = 200;
    let ev = Evaluator64::new(bands).unwrap();
    let (mut a, mut b) = (vec![0.0; bands * bands], vec![0.0; bands * bands]);
    for _ in 0..20 {
        let d = rng.unit_f64().to_array();
        ev.eval_unit_unchecked(d, &mut a);
        ev.eval_recurrence_unchecked(d, &mut b);
        for l in 0..bands {
            for i in l * l..(l + 1) * (l + 1) {
                assert!(
                    (a[i] - b[i]).abs() <= 1e-13 * band_scale(l),
                    "i {i}: {} vs {}",
                    a[i],
                    b[i]
                );
            }
        }
    }
}

#[test]
fn f32_matches_f64_to_l32() {
    // Target 1e-5 of the band scale for l <= 32 (issue 2). Uniform directions plus a sweep of
    // polar angles from 1e-4 to 0.5 rad off both poles, where f32 arithmetic alone would reach
    // 1.5e-5 (see POLAR_Z_F32 in sh/eval). Measured: ~3e-6.
    let mut rng = Rng::new(99);
    let mut dirs: Vec<[f64; 3]> = (0..1500).map(|_| rng.unit_f64().to_array()).collect();
    for k in 0..400 {
        let theta = 1e-4 * 5000f64.powf(k as f64 / 400.0);
        let phi = 0.37 * k as f64;
        let sz = if k % 2 == 0 { 1.0 } else { -1.0 };
        dirs.push([
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            sz * theta.cos(),
        ]);
    }
    let mut worst = 0.0f64;
    for &bands in &[1usize, 2, 3, 4, 5, 9, 17, 33] {
        let e32 = Evaluator32::new(bands).unwrap();
        let mut y32 = vec![0.0f32; bands * bands];
        let mut batch = vec![0.0f32; bands * bands * dirs.len()];
        let d32: Vec<[f32; 3]> = dirs
            .iter()
            .map(|d| [d[0] as f32, d[1] as f32, d[2] as f32])
            .collect();
        e32.eval_batch(&d32, &mut batch).unwrap();
        for (d, yb) in d32.iter().zip(batch.chunks_exact(bands * bands)) {
            // Compare at the same (f32-representable) direction.
            let y64 = eval64(bands, [d[0] as f64, d[1] as f64, d[2] as f64]);
            e32.eval(*d, &mut y32).unwrap();
            assert_eq!(&y32[..], yb);
            for l in 0..bands {
                for i in l * l..(l + 1) * (l + 1) {
                    worst = worst.max((y32[i] as f64 - y64[i]).abs() / band_scale(l));
                }
            }
        }
    }
    assert!(worst < 1e-5, "f32 error {worst:e}");
}

#[test]
fn batch_equals_single_bit_for_bit_and_any_thread_count() {
    let mut rng = Rng::new(3);
    // Non-unit lengths (the batch normalises), 2 full chunks plus a ragged tail.
    let dirs: Vec<[f64; 3]> = (0..1300)
        .map(|i| {
            let d = rng.unit_f64().to_array();
            let s = 0.1 + (i % 7) as f64;
            [d[0] * s, d[1] * s, d[2] * s]
        })
        .collect();
    for &bands in &[1usize, 2, 3, 4, 5, 9, 33, 64, 65, 90] {
        let ev = Evaluator64::new(bands).unwrap();
        let nc = bands * bands;
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut out = vec![0.0; dirs.len() * nc];
            pool.install(|| ev.eval_batch(&dirs, &mut out)).unwrap();
            out
        };
        let one = run(1);
        assert!(
            one.iter()
                .zip(run(3))
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "bands {bands}"
        );
        let mut single = vec![0.0; nc];
        for (d, o) in dirs.iter().zip(one.chunks_exact(nc)) {
            ev.eval(*d, &mut single).unwrap();
            assert!(
                single
                    .iter()
                    .zip(o)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "bands {bands} dir {d:?}"
            );
        }
    }
    // f32 too.
    let dirs32: Vec<[f32; 3]> = dirs
        .iter()
        .map(|d| [d[0] as f32, d[1] as f32, d[2] as f32])
        .collect();
    for &bands in &[3usize, 4, 9, 33] {
        let ev = Evaluator32::new(bands).unwrap();
        let nc = bands * bands;
        let mut out = vec![0.0f32; dirs32.len() * nc];
        ev.eval_batch(&dirs32, &mut out).unwrap();
        let mut single = vec![0.0f32; nc];
        for (d, o) in dirs32.iter().zip(out.chunks_exact(nc)) {
            ev.eval(*d, &mut single).unwrap();
            assert!(
                single
                    .iter()
                    .zip(o)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "f32 bands {bands}"
            );
        }
    }
}

#[test]
fn bad_input_is_an_error_with_its_index() {
    let ev = Evaluator64::new(5).unwrap();
    let mut dirs = vec![[0.3, 0.1, -0.9]; 2000];
    dirs[1234] = [0.0, f64::NAN, 1.0];
    let mut out = vec![0.0; 2000 * 25];
    assert!(matches!(
        ev.eval_batch(&dirs, &mut out),
        Err(ShError::BadDirectionAt { index: 1234, .. })
    ));
    dirs[1234] = [0.0, 0.0, 0.0];
    dirs[7] = [f64::INFINITY, 0.0, 0.0];
    let r = ev.eval_batch(&dirs[..100], &mut out[..2500]);
    assert!(
        matches!(r, Err(ShError::BadDirectionAt { index: 7, .. })),
        "{r:?}"
    );
    assert!(matches!(
        ev.eval_batch(&dirs, &mut out[..10]),
        Err(ShError::BadLength { .. })
    ));
    assert!(matches!(Evaluator64::new(0), Err(ShError::BadBands(0))));
    // Every finite non-zero input gives finite output, at every path.
    for &bands in &[3usize, 9, 70] {
        for d in [
            [1e-300, -1e-300, 1e-300],
            [1e300, 1e300, -1e300],
            [5e-324, 0.0, 0.0],
            [0.0, 1e-320, 1.0],
        ] {
            assert!(
                eval64(bands, d).iter().all(|v| v.is_finite()),
                "bands {bands} {d:?}"
            );
        }
    }
}
