//! The obvhs packet path (`intersect_batch` / `occluded_batch`) against the single-ray path it
//! must equal bit for bit (same slab test, same visiting order per ray, same kernel: see
//! `tracer/obvhs/packet.rs`), with the brute-force tracer as the independent oracle, on the
//! bake's kind of batch (one origin, a hemisphere of directions), on watertightness ray sets and
//! on arbitrary mixed batches. Exact equality is what the code guarantees, so no tolerance.

use glam::Vec3;
use prt_core::tracer::ray_offset::{hit_point, spawn_ray_from_triangle};
use prt_core::tracer::validation::geometric_normal;
use prt_core::tracer::{BruteForceTracer, Hit, ObvhsTracer, Ray, Tracer};
use prt_test_support::mesh::{icosphere, icosphere_with, Mesh};
use prt_test_support::Rng;
use rayon::prelude::*;

/// A closed, bumpy icosphere (concave regions, so rays leaving the surface hit it again).
fn bumpy() -> Mesh {
    icosphere_with(4, Vec3::new(0.2, -0.1, 0.3), 1.0, &|u| {
        1.0 + 0.25 * (11.0 * u.x).sin() * (13.0 * u.y).sin() * (7.0 * u.z + 1.0).sin()
    })
}

/// `n` cosine-distributed rays leaving one random surface point of `m` (a bake point's batch).
fn point_batch(m: &Mesh, n: usize, rng: &mut Rng) -> Vec<Ray> {
    loop {
        let tri = m.triangle(rng.below(m.indices.len()));
        let (u, v) = rng.barycentric();
        let Some(nrm) = geometric_normal(&tri) else {
            continue;
        };
        return (0..n)
            .filter_map(|_| spawn_ray_from_triangle(&tri, u, v, rng.cosine(nrm)))
            .collect();
    }
}

/// Per-ray single-ray answers of `t`.
fn singles(t: &dyn Tracer, rays: &[Ray]) -> (Vec<Option<Hit>>, Vec<bool>) {
    (
        rays.iter().map(|r| t.intersect(r)).collect(),
        rays.iter().map(|r| t.occluded(r)).collect(),
    )
}

/// Batch answers of `t`.
fn batch(t: &dyn Tracer, rays: &[Ray]) -> (Vec<Option<Hit>>, Vec<bool>) {
    let mut h = vec![None; rays.len()];
    let mut o = vec![true; rays.len()];
    t.intersect_batch(rays, &mut h);
    t.occluded_batch(rays, &mut o);
    (h, o)
}

#[test]
fn point_batches_equal_single_rays_and_brute_force() {
    // Batch sizes around the 64-ray packet and the octant split: 1, a partial packet, exactly
    // one, one plus a ray, several packets per octant.
    let m = bumpy();
    let o = ObvhsTracer::build(m.tris()).unwrap();
    let b = BruteForceTracer::build(m.tris());
    let (mut rays_total, mut hits_total) = (0, 0);
    for (k, n) in [1usize, 13, 64, 65, 300].into_iter().enumerate() {
        let counts: Vec<(usize, usize)> = (0..40u64)
            .into_par_iter()
            .map(|p| {
                let mut rng = Rng::new(1000 * k as u64 + p);
                let rays = point_batch(&m, n, &mut rng);
                let (hb, ob) = batch(&o, &rays);
                let (hs, os) = singles(&o, &rays);
                let (hr, or) = singles(&b, &rays);
                for i in 0..rays.len() {
                    assert_eq!(hb[i], hs[i], "closest, batch vs single: {:?}", rays[i]);
                    assert_eq!(ob[i], os[i], "occluded, batch vs single: {:?}", rays[i]);
                    assert_eq!(hb[i], hr[i], "closest, batch vs brute force: {:?}", rays[i]);
                    assert_eq!(
                        ob[i], or[i],
                        "occluded, batch vs brute force: {:?}",
                        rays[i]
                    );
                }
                (rays.len(), hb.iter().flatten().count())
            })
            .collect();
        rays_total += counts.iter().map(|c| c.0).sum::<usize>();
        hits_total += counts.iter().map(|c| c.1).sum::<usize>();
    }
    // Both outcomes are exercised: the bumps occlude a good share, most rays escape.
    assert!(rays_total > 15_000, "{rays_total} rays");
    assert!(
        hits_total > rays_total / 20 && hits_total < rays_total / 2,
        "{hits_total} of {rays_total} hit"
    );
}

#[test]
fn batches_are_watertight_through_vertices_and_edges() {
    // From inside a closed icosphere, one batch per origin aimed exactly at every vertex and at
    // edge points (1/4, 1/2, 3/4): 0 may escape either query, and every answer equals the
    // single ray's (hit t, id and barycentrics included).
    let placements = [
        (Vec3::ZERO, 1.0f32),
        (Vec3::new(0.3, -0.2, 0.1), 1.0),
        (Vec3::new(1.0e3, -2.0e3, 5.0e2), 10.0),
    ];
    let mut total = 0;
    for (c, radius) in placements {
        let m = icosphere(5, c, radius);
        let tr = ObvhsTracer::build(m.tris()).unwrap();
        let mut targets: Vec<Vec3> = m.positions.iter().map(|p| Vec3::from_array(*p)).collect();
        for [a, b] in m.edges() {
            let (a, b) = (m.vertex(a), m.vertex(b));
            targets.extend([(a + b) * 0.5, a * 0.75 + b * 0.25, a * 0.25 + b * 0.75]);
        }
        // The centre and off-centre origins (within half the radius), 1024 targets per batch.
        let escapes: usize = targets
            .par_chunks(1024)
            .enumerate()
            .map(|(k, chunk)| {
                let mut rng = Rng::new(k as u64);
                let o = if k % 2 == 0 {
                    c
                } else {
                    c + rng.unit() * (0.5 * radius * rng.f32())
                };
                let rays: Vec<Ray> = chunk.iter().map(|&p| Ray::new(o, p - o)).collect();
                let (hb, ob) = batch(&tr, &rays);
                let (hs, os) = singles(&tr, &rays);
                assert_eq!(hb, hs, "closest, batch vs single (origin {o})");
                assert_eq!(ob, os, "occluded, batch vs single (origin {o})");
                hb.iter().filter(|h| h.is_none()).count() + ob.iter().filter(|x| !**x).count()
            })
            .sum();
        assert_eq!(escapes, 0, "centre {c}: {escapes} escapes");
        total += targets.len();
    }
    assert!(total > 300_000, "{total} rays");
}

#[test]
fn answers_do_not_depend_on_grouping() {
    // Many points' batches concatenated, then traced whole, reversed, and in chunks of every size
    // from 1 to 97 (and mixed with rays from elsewhere, intervals and untraceable rays): every
    // ray gets the answer it gets alone.
    let m = bumpy();
    let tr = ObvhsTracer::build(m.tris()).unwrap();
    let mut rng = Rng::new(77);
    let mut rays: Vec<Ray> = (0..20)
        .flat_map(|_| point_batch(&m, 50, &mut rng))
        .collect();
    for _ in 0..500 {
        let o = rng.unit() * rng.range(0.0, 3.0) as f32;
        let mut r = Ray::new(o, rng.unit() * rng.range(0.1, 4.0) as f32);
        if rng.f64() < 0.5 {
            r.tmin = rng.range(0.0, 1.0) as f32;
            r.tmax = r.tmin + rng.range(0.0, 3.0) as f32;
        }
        rays.push(r);
    }
    let bad = [
        Ray::new(Vec3::ZERO, Vec3::ZERO),
        Ray::new(Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 1.0)),
        Ray::new(Vec3::splat(f32::INFINITY), Vec3::Z),
        Ray::new(Vec3::new(0.0, 0.0, 3.0), Vec3::new(-0.0, -0.0, -1.0)),
    ];
    for (k, b) in bad.into_iter().enumerate() {
        rays.insert(37 * k, b);
    }
    let (hs, os) = singles(&tr, &rays);
    assert!(hs[3 * 37].is_some(), "the -0.0 ray hits the sphere");
    assert_eq!((hs[0], os[0]), (None, false));
    let (hb, ob) = batch(&tr, &rays);
    assert_eq!((&hb, &ob), (&hs, &os), "whole batch");
    let rev: Vec<Ray> = rays.iter().rev().copied().collect();
    let (mut hr, mut or) = batch(&tr, &rev);
    hr.reverse();
    or.reverse();
    assert_eq!((&hr, &or), (&hs, &os), "reversed batch");
    for size in 1..=97 {
        let mut h = vec![None; rays.len()];
        let mut o = vec![false; rays.len()];
        for ((r, hc), oc) in rays
            .chunks(size)
            .zip(h.chunks_mut(size))
            .zip(o.chunks_mut(size))
        {
            tr.intersect_batch(r, hc);
            tr.occluded_batch(r, oc);
        }
        assert_eq!((&h, &o), (&hs, &os), "chunks of {size}");
    }
    // Sanity of the set: hits and misses, and the hits lie on their triangles.
    let hits = hs.iter().flatten().count();
    assert!(hits > 300 && hits < rays.len() - 100, "{hits} hits");
    for (r, h) in rays.iter().zip(&hs) {
        if let Some(h) = h {
            let p = hit_point(&m.triangle(h.tri as usize), h.u, h.v);
            let q = r.origin + r.dir * h.t;
            assert!((p - q).length() <= 1e-4, "hit point {p} vs ray point {q}");
        }
    }
}

/// The closed cube `[-1, 1]^3`, each face an `n x n` grid of quads split into two triangles
/// along alternating diagonals: every vertex a dyadic point for `n` a power of two.
fn grid_cube(n: u32) -> Mesh {
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    let h = 2.0 / n as f32;
    for axis in 0..3 {
        for side in [-1.0f32, 1.0] {
            let base = positions.len() as u32;
            for i in 0..=n {
                for j in 0..=n {
                    let mut p = [0.0f32; 3];
                    p[axis] = side;
                    p[(axis + 1) % 3] = -1.0 + h * i as f32;
                    p[(axis + 2) % 3] = -1.0 + h * j as f32;
                    positions.push(p);
                }
            }
            let v = |i: u32, j: u32| base + i * (n + 1) + j;
            for i in 0..n {
                for j in 0..n {
                    let (a, b, c, d) = (v(i, j), v(i + 1, j), v(i + 1, j + 1), v(i, j + 1));
                    if (i + j) % 2 == 0 {
                        indices.extend([[a, b, c], [a, c, d]]);
                    } else {
                        indices.extend([[a, b, d], [b, c, d]]);
                    }
                }
            }
        }
    }
    Mesh { positions, indices }
}

#[test]
fn exact_vertex_and_edge_hits_in_every_shear_class() {
    // From dyadic origins inside a dyadic grid cube, one batch aimed exactly at every vertex and
    // edge midpoint: directions in all six faces' axis permutations (the lane kernel's classes)
    // and edge functions that come out exactly 0 (the lanes' scalar fallback). 0 escapes, and
    // batch = single = brute force bit for bit.
    let m = grid_cube(8);
    let tr = ObvhsTracer::build(m.tris()).unwrap();
    let brute = BruteForceTracer::build(m.tris());
    let mut targets: Vec<Vec3> = m.positions.iter().map(|p| Vec3::from_array(*p)).collect();
    for [a, b] in m.edges() {
        targets.push((m.vertex(a) + m.vertex(b)) * 0.5);
    }
    for o in [
        Vec3::ZERO,
        Vec3::new(0.25, -0.5, 0.125),
        Vec3::new(-0.75, 0.5, 0.5),
    ] {
        let rays: Vec<Ray> = targets.iter().map(|&p| Ray::new(o, p - o)).collect();
        let (hb, ob) = batch(&tr, &rays);
        let (hs, os) = singles(&tr, &rays);
        let (hr, or) = singles(&brute, &rays);
        assert_eq!(hb, hs, "closest, batch vs single (origin {o})");
        assert_eq!(ob, os, "occluded, batch vs single (origin {o})");
        assert_eq!(hb, hr, "closest, batch vs brute force (origin {o})");
        assert_eq!(ob, or, "occluded, batch vs brute force (origin {o})");
        assert!(ob.iter().all(|&x| x), "occlusion escapes from {o}");
        for (h, r) in hb.iter().zip(&rays) {
            // The hit is the target itself: t = 1 up to the kernel's rounding.
            let h = h.unwrap_or_else(|| panic!("closest-hit escape: {r:?}"));
            assert!((h.t - 1.0).abs() <= 1e-5, "{r:?}: t = {}", h.t);
        }
    }
}
