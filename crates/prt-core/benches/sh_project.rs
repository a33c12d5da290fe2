//! Projection throughput (texels per second): a 1024x512 lat-long and a 6x256² cube map at 3 and
//! 9 bands, on rayon's global pool (set RAYON_NUM_THREADS to pin the thread count).
//!
//! `cargo bench -p prt-core --bench sh_project`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use prt_core::envmap::{
    project_cube, project_latlong, reconstruct_latlong, CubeConvention, LatLongConvention,
};
use std::hint::black_box;
use std::time::Duration;

fn image(len: usize) -> Vec<[f32; 3]> {
    let mut s = prt_test_support::Lcg(0x9E37_79B9_7F4A_7C15);
    (0..len)
        .map(|_| {
            let v = (s.next_u64() >> 40) as f32 / (1u32 << 24) as f32;
            [v, 0.5 * v, 2.0 * v]
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let (w, h) = (1024usize, 512usize);
    let ll = image(w * h);
    let n = 256usize;
    let cube = image(6 * n * n);

    let mut g = c.benchmark_group("project_latlong_1024x512");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .throughput(Throughput::Elements((w * h) as u64));
    for bands in [3usize, 9] {
        for conv in [
            LatLongConvention::RenderManZUp,
            LatLongConvention::OpenExrYUp,
        ] {
            g.bench_with_input(
                BenchmarkId::new(format!("{conv:?}"), bands),
                &bands,
                |b, &bands| b.iter(|| project_latlong(bands, black_box(&ll), w, h, conv).unwrap()),
            );
        }
    }
    g.finish();

    let mut g = c.benchmark_group("reconstruct_latlong_1024x512");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .throughput(Throughput::Elements((w * h) as u64));
    for bands in [3usize, 9] {
        let coeffs = project_latlong(bands, &ll, w, h, LatLongConvention::RenderManZUp).unwrap();
        g.bench_with_input(BenchmarkId::new("RenderManZUp", bands), &bands, |b, _| {
            b.iter(|| {
                reconstruct_latlong(black_box(&coeffs), w, h, LatLongConvention::RenderManZUp)
                    .unwrap()
            })
        });
    }
    g.finish();

    let mut g = c.benchmark_group("project_cube_6x256x256");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(4))
        .throughput(Throughput::Elements((6 * n * n) as u64));
    for bands in [3usize, 9] {
        g.bench_with_input(BenchmarkId::new("OpenGl", bands), &bands, |b, &bands| {
            b.iter(|| project_cube(bands, black_box(&cube), n, CubeConvention::OpenGl).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
