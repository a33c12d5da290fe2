//! Throughput of the SH basis evaluation: directions per second at 3, 5, 9, 17 and 33 bands, f32
//! and f64, on a batch of 10^6 unit directions (spherical Fibonacci set).
//!
//! `cargo bench -p prt-core --bench sh_eval` (threads: rayon's default, `RAYON_NUM_THREADS`).
//! `PRT_BENCH_DIRS=100000` shrinks the batch. The batch is evaluated with `eval_batch` in blocks of
//! 2^16 directions into one reused buffer, so memory stays below ~600 MB at 33 bands (a single
//! 10^6 x 1089 f64 output would be 8.7 GB). For the side-by-side comparison with sphericart see
//! tools/bench_sphericart.py.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use prt_core::sh::quadrature::spherical_fibonacci;
use prt_core::sh::{Evaluator32, Evaluator64};

const BLOCK: usize = 1 << 16;

fn bench(c: &mut Criterion) {
    let n: usize = std::env::var("PRT_BENCH_DIRS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1_000_000);
    let d64 = spherical_fibonacci(n);
    let d32: Vec<[f32; 3]> = d64
        .iter()
        .map(|d| [d[0] as f32, d[1] as f32, d[2] as f32])
        .collect();
    let mut g = c.benchmark_group("sh_eval");
    g.sample_size(10);
    g.throughput(Throughput::Elements(n as u64));
    for bands in [3usize, 5, 9, 17, 33] {
        let nc = bands * bands;
        let ev = Evaluator64::new(bands).unwrap();
        let mut out = vec![0f64; BLOCK.min(n) * nc];
        g.bench_with_input(BenchmarkId::new("f64", bands), &bands, |b, _| {
            b.iter(|| {
                for ds in d64.chunks(BLOCK) {
                    ev.eval_batch(ds, &mut out[..ds.len() * nc]).unwrap();
                }
            })
        });
        let ev = Evaluator32::new(bands).unwrap();
        let mut out = vec![0f32; BLOCK.min(n) * nc];
        g.bench_with_input(BenchmarkId::new("f32", bands), &bands, |b, _| {
            b.iter(|| {
                for ds in d32.chunks(BLOCK) {
                    ev.eval_batch(ds, &mut out[..ds.len() * nc]).unwrap();
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
