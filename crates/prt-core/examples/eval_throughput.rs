//! Directions per second of the SH basis evaluation, for side-by-side comparison with
//! sphericart (tools/bench_sphericart.py runs both on the same batch and thread count).
//!
//! `cargo run --release -p prt-core --example eval_throughput -- --bands 9 --threads 2 [--n 1000000] [--f32] [--reps 5]`
//!
//! The batch is the spherical Fibonacci set of `n` unit directions
//! (`prt_core::sh::quadrature::spherical_fibonacci`, the formula of the Python script), evaluated with `Evaluator::eval_batch` in blocks of `--block` directions
//! (default 65536, as the Python script) into one reused buffer, which bounds memory at high band
//! counts; the best of `reps` runs over the whole batch is reported, as directions/s.

use prt_core::sh::quadrature::spherical_fibonacci;
use prt_core::sh::{Evaluator32, Evaluator64};
use std::time::Instant;

fn main() {
    let mut bands = 9usize;
    let mut threads = 1usize;
    let mut n = 1_000_000usize;
    let mut reps = 5usize;
    let mut f32_ = false;
    let mut block = 65536usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || {
            args.next()
                .and_then(|v| v.parse::<usize>().ok())
                .expect("numeric argument")
        };
        match a.as_str() {
            "--bands" => bands = val(),
            "--threads" => threads = val(),
            "--n" => n = val(),
            "--reps" => reps = val(),
            "--block" => block = val(),
            "--f32" => f32_ = true,
            _ => panic!("unknown argument {a}; see the doc comment"),
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let dirs = spherical_fibonacci(n);
    let best = pool.install(|| {
        if f32_ {
            let d32: Vec<[f32; 3]> = dirs
                .iter()
                .map(|d| [d[0] as f32, d[1] as f32, d[2] as f32])
                .collect();
            let ev = Evaluator32::new(bands).unwrap();
            let nc = bands * bands;
            let mut out = vec![0f32; block.min(n) * nc];
            time(reps, || {
                for ds in d32.chunks(block) {
                    ev.eval_batch(ds, &mut out[..ds.len() * nc]).unwrap();
                }
            })
        } else {
            let ev = Evaluator64::new(bands).unwrap();
            let nc = bands * bands;
            let mut out = vec![0f64; block.min(n) * nc];
            time(reps, || {
                for ds in dirs.chunks(block) {
                    ev.eval_batch(ds, &mut out[..ds.len() * nc]).unwrap();
                }
            })
        }
    });
    println!(
        "prtbake {} bands={bands} l_max={} threads={threads} n={n}: {:.3e} directions/s ({:.1} ns/direction)",
        if f32_ { "f32" } else { "f64" },
        bands - 1,
        n as f64 / best,
        best * 1e9 / n as f64
    );
}

fn time(reps: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm up: page in the output buffer
    (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}
