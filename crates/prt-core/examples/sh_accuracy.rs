//! Accuracy figures of the SH evaluation (the numbers quoted in the tests and the report).
//!
//! `cargo run --release -p prt-core --example sh_accuracy [-- --dirs 20]`
//!
//! Uses only the stable public API, so it also runs against older versions of eval.rs (to
//! measure before/after). Prints, for `l` up to 2000, the worst over random directions (uniform
//! on the sphere, fixed seed) of the Unsöld error `|Σ_m y_lm² / ((2l+1)/4π) - 1|` at l = 200,
//! 1000, 2000 and over all l, the addition-theorem error, the same 1e-6 rad from the poles, and
//! the f32-vs-f64 error for l <= 32.

use prt_core::sh::legendre::legendre_all;
use prt_core::sh::{Evaluator32, Evaluator64};
use prt_test_support::compensated_sum as sum_comp;
use prt_test_support::Rng;
use std::f64::consts::PI;

fn s2(l: usize) -> f64 {
    (2 * l + 1) as f64 / (4.0 * PI)
}

/// Per-l Unsöld errors and addition-theorem errors for a pair of directions.
fn errors(
    ev: &Evaluator64,
    a: [f64; 3],
    b: [f64; 3],
    ya: &mut [f64],
    yb: &mut [f64],
) -> (Vec<f64>, Vec<f64>) {
    let n = ev.bands();
    ev.eval(a, ya).unwrap();
    ev.eval(b, yb).unwrap();
    let unit = |d: [f64; 3]| {
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        [d[0] / r, d[1] / r, d[2] / r]
    };
    let (ua, ub) = (unit(a), unit(b));
    let p = legendre_all(
        n,
        sum_comp([ua[0] * ub[0], ua[1] * ub[1], ua[2] * ub[2]]).clamp(-1.0, 1.0),
    );
    let un = (0..n)
        .map(|l| (sum_comp((l * l..(l + 1) * (l + 1)).map(|i| ya[i] * ya[i])) / s2(l) - 1.0).abs())
        .collect();
    let ad = (0..n)
        .map(|l| (sum_comp((l * l..(l + 1) * (l + 1)).map(|i| ya[i] * yb[i])) / s2(l) - p[l]).abs())
        .collect();
    (un, ad)
}

fn main() {
    let mut ndir = 20usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if a == "--dirs" {
            ndir = args.next().and_then(|v| v.parse().ok()).expect("--dirs N");
        }
    }
    let n = 2001;
    let ev = Evaluator64::new(n).unwrap();
    let (mut ya, mut yb) = (vec![0.0; n * n], vec![0.0; n * n]);
    let mut rng = Rng::new(0x9E37_79B9_7F4A_7C15);
    let (mut wu, mut wa) = (vec![0.0f64; n], vec![0.0f64; n]);
    for _ in 0..ndir {
        let (a, b) = (rng.unit_f64().to_array(), rng.unit_f64().to_array());
        let (u, ad) = errors(&ev, a, b, &mut ya, &mut yb);
        for l in 0..n {
            wu[l] = wu[l].max(u[l]);
            wa[l] = wa[l].max(ad[l]);
        }
    }
    let all = |v: &[f64]| v.iter().cloned().fold(0.0, f64::max);
    println!("generic directions ({ndir} pairs), worst:");
    println!(
        "  Unsold    l=200 {:.2e}  l=1000 {:.2e}  l=2000 {:.2e}  all l<=2000 {:.2e}",
        wu[200],
        wu[1000],
        wu[2000],
        all(&wu)
    );
    println!(
        "  addition  l=200 {:.2e}  l=1000 {:.2e}  l=2000 {:.2e}  all l<=2000 {:.2e}",
        wa[200],
        wa[1000],
        wa[2000],
        all(&wa)
    );
    let (mut pu, mut pa) = (0.0f64, 0.0f64);
    for k in 0..6 {
        let (theta, phi) = (1e-6 / (1 + k) as f64, 0.7 + k as f64);
        let sz = if k % 2 == 0 { 1.0 } else { -1.0 };
        let a = [
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            sz * theta.cos(),
        ];
        let t2 = theta * 0.5;
        let b = [
            t2.sin() * (phi + 2.0).cos(),
            t2.sin() * (phi + 2.0).sin(),
            sz * t2.cos(),
        ];
        let (u, ad) = errors(&ev, a, b, &mut ya, &mut yb);
        pu = pu.max(all(&u));
        pa = pa.max(all(&ad));
    }
    println!("within 1e-6 rad of the poles, all l<=2000: Unsold {pu:.2e}  addition {pa:.2e}");
    // f32 against f64 at the same f32 direction, l <= 32, uniform plus polar-cap directions.
    let e32 = Evaluator32::new(33).unwrap();
    let e64 = Evaluator64::new(33).unwrap();
    let (mut y32, mut y64) = (vec![0f32; 33 * 33], vec![0f64; 33 * 33]);
    let mut wf = 0.0f64;
    for k in 0..20000 {
        let d = if k % 4 == 0 {
            let (theta, phi) = (
                1e-4 * 5000f64.powf(rng.f64()),
                std::f64::consts::TAU * rng.f64(),
            );
            let sz = if k % 8 == 0 { 1.0 } else { -1.0 };
            [
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                sz * theta.cos(),
            ]
        } else {
            rng.unit_f64().to_array()
        };
        let d32 = [d[0] as f32, d[1] as f32, d[2] as f32];
        e32.eval(d32, &mut y32).unwrap();
        e64.eval([d32[0] as f64, d32[1] as f64, d32[2] as f64], &mut y64)
            .unwrap();
        for l in 0..33 {
            for i in l * l..(l + 1) * (l + 1) {
                wf = wf.max((y32[i] as f64 - y64[i]).abs() / s2(l).sqrt());
            }
        }
    }
    println!("f32 vs f64, l<=32, 20000 directions (1/4 within 0.5 rad of a pole): {wf:.2e} of the band scale");
}
