//! Tracer throughput: BVH build time, closest-hit and occlusion rays per second on a displaced
//! icosphere (81,920 triangles, concave bumps so that rays leaving the surface do hit it).
//!
//! Three ray sets of 2^17 rays each:
//! - `surface`: bake-like rays leaving random surface points (offset origins, cosine-distributed
//!   about the geometric normal, outward side), one ray per point;
//! - `points`: the bake's batches: [`PER_POINT`] such rays per surface point (one origin), traced
//!   one at a time (`closest`, `occluded`) and as one batch per point (`*_batch`: obvhs's packet
//!   traversal, the bake's path; the other sets' batches of 64 mix origins and go ray by ray);
//! - `random`: random origins in the bounding box, uniform directions.
//!
//! Run: `cargo bench -p prt-core --bench tracer`. Throughput is single-threaded; `*_par` runs the
//! same set on the rayon pool. On Linux it also prints per-core figures from the thread's CPU
//! time, which stay meaningful on a shared, loaded machine.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use glam::Vec3;
use prt_core::tracer::ray_offset::{hit_point, spawn_ray};
use prt_core::tracer::validation::geometric_normal;
use prt_core::tracer::{ObvhsTracer, Ray, Tracer};
use prt_test_support::mesh::{icosphere_with, Mesh};
use prt_test_support::Rng;
use rayon::prelude::*;

const RAYS: usize = 1 << 17;
/// Rays per surface point in the `points` set (a bake's batch: samples / replicates).
const PER_POINT: usize = 64;

fn scene() -> Mesh {
    icosphere_with(6, Vec3::ZERO, 1.0, &|u| {
        1.0 + 0.25 * (11.0 * u.x).sin() * (13.0 * u.y).sin() * (7.0 * u.z + 1.0).sin()
    })
}

fn surface_rays(m: &Mesh, n: usize) -> Vec<Ray> {
    let mut rng = Rng::new(1);
    (0..n)
        .map(|_| {
            let tri = m.triangle(rng.below(m.indices.len()));
            let (u, v) = rng.barycentric();
            let nrm = geometric_normal(&tri).unwrap();
            spawn_ray(hit_point(&tri, u, v), nrm, rng.cosine(nrm))
        })
        .collect()
}

fn point_rays(m: &Mesh, n: usize) -> Vec<Ray> {
    let mut rng = Rng::new(3);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let tri = m.triangle(rng.below(m.indices.len()));
        let (u, v) = rng.barycentric();
        let nrm = geometric_normal(&tri).unwrap();
        let o = spawn_ray(hit_point(&tri, u, v), nrm, nrm).origin;
        out.extend((0..PER_POINT).map(|_| Ray::new(o, rng.cosine(nrm))));
    }
    out.truncate(n);
    out
}

/// Occlusion of `rays` in batches of [`PER_POINT`] (hit count).
fn occluded_batches(tr: &dyn Tracer, rays: &[Ray]) -> usize {
    let mut out = [false; PER_POINT];
    rays.chunks(PER_POINT)
        .map(|c| {
            let o = &mut out[..c.len()];
            tr.occluded_batch(c, o);
            o.iter().filter(|x| **x).count()
        })
        .sum()
}

/// Closest hits of `rays` in batches of [`PER_POINT`] (hit count).
fn closest_batches(tr: &dyn Tracer, rays: &[Ray]) -> usize {
    let mut out = [None; PER_POINT];
    rays.chunks(PER_POINT)
        .map(|c| {
            let o = &mut out[..c.len()];
            tr.intersect_batch(c, o);
            o.iter().flatten().count()
        })
        .sum()
}

fn random_rays(n: usize) -> Vec<Ray> {
    let mut rng = Rng::new(2);
    (0..n)
        .map(|_| {
            let o = Vec3::new(
                rng.range(-1.2, 1.2) as f32,
                rng.range(-1.2, 1.2) as f32,
                rng.range(-1.2, 1.2) as f32,
            );
            Ray::new(o, rng.unit())
        })
        .collect()
}

/// CPU time of this thread in seconds (Linux `schedstat`), to quote per-core figures that hold on
/// a loaded machine; `None` elsewhere.
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    Some(s.split_whitespace().next()?.parse::<u64>().ok()? as f64 * 1e-9)
}

/// Best-of-5 per-core throughput (Mrays/s) by thread CPU time.
fn cpu_mrays(rays: &[Ray], f: impl Fn(&Ray) -> bool) -> Option<f64> {
    cpu_mrays_all(rays, |rays| rays.iter().filter(|r| f(r)).count())
}

/// Best-of-5 per-core throughput (Mrays/s) of `f` over the whole set, by thread CPU time.
fn cpu_mrays_all(rays: &[Ray], f: impl Fn(&[Ray]) -> usize) -> Option<f64> {
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t0 = thread_cpu_seconds()?;
        black_box(f(rays));
        best = best.min(thread_cpu_seconds()? - t0);
    }
    Some(rays.len() as f64 / best * 1e-6)
}

fn bench(c: &mut Criterion) {
    let m = scene();
    let mut g = c.benchmark_group("build");
    g.sample_size(10);
    g.bench_function("obvhs_81920_tris", |b| {
        b.iter_batched(
            || (),
            |_| ObvhsTracer::build(m.tris()).unwrap(),
            BatchSize::PerIteration,
        )
    });
    g.finish();

    let tr = ObvhsTracer::build(m.tris()).unwrap();
    if let Some(t0) = thread_cpu_seconds() {
        let _ = black_box(ObvhsTracer::build(m.tris()));
        eprintln!(
            "build: {:.1} ms CPU",
            (thread_cpu_seconds().unwrap_or(t0) - t0) * 1e3
        );
    }
    let sets = [
        ("surface", surface_rays(&m, RAYS)),
        ("points", point_rays(&m, RAYS)),
        ("random", random_rays(RAYS)),
    ];
    for (name, rays) in &sets {
        let hits = rays.iter().filter(|r| tr.occluded(r)).count();
        eprintln!(
            "{name}: {:.1}% of rays hit",
            100.0 * hits as f64 / rays.len() as f64
        );
        if let (Some(ch), Some(oc)) = (
            cpu_mrays(rays, |r| tr.intersect(r).is_some()),
            cpu_mrays(rays, |r| tr.occluded(r)),
        ) {
            eprintln!(
                "{name}: per core by CPU time: closest {ch:.2} Mrays/s, occluded {oc:.2} Mrays/s"
            );
        }
        if let (Some(ch), Some(oc)) = (
            cpu_mrays_all(rays, |r| closest_batches(&tr, r)),
            cpu_mrays_all(rays, |r| occluded_batches(&tr, r)),
        ) {
            eprintln!(
                "{name}: per core by CPU time, batches of {PER_POINT}: closest {ch:.2} Mrays/s, occluded {oc:.2} Mrays/s"
            );
        }
        let mut g = c.benchmark_group(format!("rays_{name}"));
        g.throughput(Throughput::Elements(rays.len() as u64));
        g.sample_size(10);
        g.bench_function("closest", |b| {
            b.iter(|| {
                rays.iter()
                    .filter(|r| black_box(tr.intersect(r)).is_some())
                    .count()
            })
        });
        g.bench_function("occluded", |b| {
            b.iter(|| rays.iter().filter(|r| tr.occluded(r)).count())
        });
        g.bench_function("closest_batch", |b| b.iter(|| closest_batches(&tr, rays)));
        g.bench_function("occluded_batch", |b| b.iter(|| occluded_batches(&tr, rays)));
        g.bench_function("closest_par", |b| {
            b.iter(|| {
                rays.par_iter()
                    .filter(|r| black_box(tr.intersect(r)).is_some())
                    .count()
            })
        });
        g.bench_function("occluded_par", |b| {
            b.iter(|| rays.par_iter().filter(|r| tr.occluded(r)).count())
        });
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
