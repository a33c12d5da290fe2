//! Embree against obvhs and against closed forms: analytic bakes, watertightness, degenerate
//! triangles, equal-t ties, ids and barycentrics on a random mesh; both kernels.

use glam::Vec3;
use prt_core::bake::analytic_scenes::{self, polygon_form_factor};
use prt_core::bake::{Bake, BakeMesh, BakeOutput, BakeSettings, SampleCount, TransferKind};
use prt_core::tracer::{Hit, ObvhsTracer, Ray, Tracer, Triangles};
use prt_embree::{BatchMode, BuildQuality, EmbreeTracer, Kernel};
use prt_test_support::Rng;
use rayon::prelude::*;

const SQRT_4PI: f64 = 3.5449077018110318;

fn bake_both(mesh: &BakeMesh, s: BakeSettings) -> (BakeOutput, BakeOutput) {
    let b = Bake::new(mesh, s).unwrap();
    let o = ObvhsTracer::build(mesh.triangles()).unwrap();
    let e = EmbreeTracer::build(mesh.triangles()).unwrap();
    (b.run(&o).unwrap(), b.run(&e).unwrap())
}

/// Per point: the L2 norm of the transfer difference and the point's reported standard error
/// (norm over coefficients, as `BakeReport::stderr`).
fn point_differences(a: &BakeOutput, b: &BakeOutput) -> Vec<(f64, f64)> {
    let nc = a.coefficients();
    (0..a.points.len())
        .map(|p| {
            let d = a
                .transfer_of(p, 0)
                .iter()
                .zip(b.transfer_of(p, 0))
                .map(|(x, y)| (x - y).powi(2));
            let s = a.stderr[p * nc..(p + 1) * nc]
                .iter()
                .map(|x| x * x)
                .sum::<f64>();
            (d.sum::<f64>().sqrt(), s.sqrt())
        })
        .collect()
}

#[test]
fn well_bottom_agrees_with_obvhs_and_the_form_factor() {
    // r = 1, h = 2, 64-gon rim: the bottom centre sees the opening with the polygon's Lambert
    // form factor (~ sin^2 atan(1/2) = 0.2). 193 points x 1024 samples ~ 0.2 M rays per tracer.
    let (r, h, segs) = (1.0, 2.0, 64);
    let mesh = analytic_scenes::well(r, h, segs, 1, 1.0);
    let s = BakeSettings {
        bands: 3,
        kind: TransferKind::Shadowed,
        samples: SampleCount::Fixed(1024),
        ..Default::default()
    };
    let (o, e) = bake_both(&mesh, s);
    let rim: Vec<[f64; 3]> = (0..segs)
        .map(|s| {
            let a = 2.0 * std::f64::consts::PI * s as f64 / segs as f64;
            [r * a.cos(), r * a.sin(), h]
        })
        .collect();
    let fpoly = polygon_form_factor([0.0; 3], [0.0, 0.0, 1.0], &rim);
    let vis = e.transfer_of(0, 0)[0] * SQRT_4PI;
    let sigma = e.stderr[0] * SQRT_4PI;
    assert!(
        sigma > 0.0 && (vis - fpoly).abs() <= 3.0 * sigma,
        "{vis} vs {fpoly} (sigma {sigma})"
    );
    // Identical samples: the tracers may only differ on rays grazing an edge, so the difference
    // must sit far inside the sampling error (here: within 1/4 of each point's sigma).
    for (p, (d, s)) in point_differences(&o, &e).into_iter().enumerate() {
        assert!(
            d <= 0.25 * s || d < 1e-12,
            "point {p}: |obvhs - embree| {d:e} vs sigma {s:e}"
        );
    }
    assert_eq!(o.report.rays, e.report.rays);
}

#[test]
fn open_sphere_interreflection_agrees() {
    // Inside a unit sphere with a one-ring opening, albedo 0.9, uniform sky 1: the wall radiance
    // is rho f / (1 - rho (1 - f)) for the mesh's escape fraction f. 16 x 16 mesh, 2048 samples:
    // ~0.5 M rays per tracer. The two bakes see the same samples, so their exit radiances agree
    // far within the sampling error; Embree's matches the closed form to within 3 sigma of the
    // mean escape fraction propagated through dB/df (plus 1e-3 for the mesh's f vs the cap's).
    let rho = 0.9;
    let (mesh, f_cap) = analytic_scenes::open_sphere(16, 16, 1, rho);
    let s = BakeSettings {
        bands: 1,
        samples: SampleCount::Fixed(2048),
        ..Default::default()
    };
    let (o, e) = bake_both(&mesh, s);
    let light = [SQRT_4PI];
    let np = e.points.len();
    let mean =
        |b: &BakeOutput| (0..np).map(|p| b.exit_radiance(p, &light)[0]).sum::<f64>() / np as f64;
    let (bo, be) = (mean(&o), mean(&e));
    let sig = e.report.stderr.rms * SQRT_4PI;
    assert!(
        (bo - be).abs() <= 0.25 * sig,
        "obvhs {bo} embree {be} sigma {sig}"
    );
    for (p, (d, s)) in point_differences(&o, &e).into_iter().enumerate() {
        assert!(
            d <= 0.25 * s || d < 1e-12,
            "point {p}: {d:e} vs sigma {s:e}"
        );
    }
    let b = |f: f64| rho * f / (1.0 - rho * (1.0 - f));
    let dbdf = rho * (1.0 - rho) / (1.0 - rho * (1.0 - f_cap)).powi(2);
    let tol = 3.0 * dbdf * sig / (np as f64).sqrt() + dbdf * 1e-3 + 1e-3;
    assert!(
        (be - b(f_cap)).abs() <= tol,
        "embree {be} vs closed form {} (tol {tol})",
        b(f_cap)
    );
}

/// A closed unit icosphere (`k` 4-1 subdivisions, every edge shared by exactly two triangles
/// through the same vertex indices): the test-support one.
fn icosphere(k: u32) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let m = prt_test_support::mesh::icosphere(k, Vec3::ZERO, 1.0);
    (m.positions, m.indices)
}

#[test]
fn closed_icosphere_does_not_leak() {
    // 10^6 rays from points inside a closed icosphere (1280 triangles), aimed exactly at its
    // vertices (half) and at points on its edges (half): each ray crosses the surface where 2 or
    // more triangles meet, the case a non-watertight test loses. The bar: 0 escapes, for
    // obvhs and for Embree's default (watertight) kernel in every query and batch mode.
    let (p, i) = icosphere(3);
    let mut edges: Vec<(u32, u32)> = i
        .iter()
        .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
        .filter(|(a, b)| a < b)
        .collect();
    edges.sort_unstable();
    let n = 1_000_000usize;
    let rays: Vec<Ray> = (0..n)
        .into_par_iter()
        .map(|k| {
            let mut g = Rng::new((k as u64).wrapping_mul(0x1234_5678_9abc));
            let o = Vec3::new(
                g.f64() as f32 - 0.5,
                g.f64() as f32 - 0.5,
                g.f64() as f32 - 0.5,
            ) * 0.8;
            let target = if k % 2 == 0 {
                Vec3::from(p[(g.f64() * p.len() as f64) as usize])
            } else {
                let (a, b) = edges[(g.f64() * edges.len() as f64) as usize];
                let s = g.f64() as f32;
                Vec3::from(p[a as usize]) * (1.0 - s) + Vec3::from(p[b as usize]) * s
            };
            Ray::new(o, target - o)
        })
        .collect();
    let tris = Triangles {
        positions: &p,
        indices: &i,
    };
    let mut e = EmbreeTracer::build(tris).unwrap();
    assert_eq!(e.kernel(), Kernel::Watertight);
    let ob = ObvhsTracer::build(tris).unwrap();
    // Escapes among the vertex-aimed (even k) and edge-aimed (odd k) rays.
    let count = |f: &(dyn Fn(&Ray) -> bool + Sync)| -> (usize, usize) {
        let v = rays.par_iter().step_by(2).filter(|r| f(r)).count();
        let e = rays.par_iter().skip(1).step_by(2).filter(|r| f(r)).count();
        (v, e)
    };
    assert_eq!(
        count(&|r| ob.intersect(r).is_none()),
        (0, 0),
        "obvhs escapes out of {n}"
    );
    assert_eq!(
        count(&|r| e.intersect(r).is_none()),
        (0, 0),
        "embree intersect escapes out of {n}"
    );
    assert_eq!(
        count(&|r| !e.occluded(r)),
        (0, 0),
        "embree occluded escapes out of {n}"
    );
    // Batches: every mode, each ray of the 10^6 (escapes counted over both halves).
    for mode in [
        BatchMode::Single,
        BatchMode::Stream,
        BatchMode::Packet8,
        BatchMode::Packet16,
    ] {
        e.set_batch_mode(mode);
        let occ: usize = rays
            .par_chunks(256)
            .map(|c| {
                let mut o = vec![false; c.len()];
                e.occluded_batch(c, &mut o);
                o.iter().filter(|x| !**x).count()
            })
            .sum();
        assert_eq!(occ, 0, "{mode:?}: occluded_batch escapes out of {n}");
    }
    for mode in [BatchMode::Single, BatchMode::Stream] {
        e.set_batch_mode(mode);
        let hit: usize = rays
            .par_chunks(256)
            .map(|c| {
                let mut o = vec![None; c.len()];
                e.intersect_batch(c, &mut o);
                o.iter().filter(|x| x.is_none()).count()
            })
            .sum();
        assert_eq!(hit, 0, "{mode:?}: intersect_batch escapes out of {n}");
    }
    // Embree's own triangles (Kernel::Embree, selectable for speed) are watertight through edges
    // but not through vertices: 169 of the 5 x 10^5 vertex rays escape with 3.13.5 (its Pluecker
    // edge functions round to noise around a vertex, see prt_embree::kernel). Pinned loosely so
    // a regression (or an Embree that fixes it) shows.
    let t = EmbreeTracer::build_kernel(tris, Kernel::Embree).unwrap();
    let tv = count(&|r| t.intersect(r).is_none());
    let to = count(&|r| !t.occluded(r));
    eprintln!("Kernel::Embree escapes (vertex rays, edge rays): intersect {tv:?}, occluded {to:?}");
    assert_eq!((tv.1, to.1), (0, 0), "Kernel::Embree escapes through edges");
    assert!(
        tv.0 as f64 <= 1e-3 * (n / 2) as f64 && to.0 == tv.0,
        "Kernel::Embree vertex escapes {tv:?} {to:?}"
    );
}

#[test]
fn watertight_kernel_hits_are_bit_identical_to_obvhs() {
    // Rays from outside a closed icosphere (2 subdivisions of the one above, 5120 triangles),
    // half aimed at its vertices, half uniform through its bounding box: the hit/miss
    // agreement on a watertight mesh (< 1e-4). The watertight kernel runs obvhs's test on the
    // same f32 inputs with the same tie rule, so the bar here is exact: every Hit (id, t, u, v)
    // equal, in both batch modes, and occlusion equal to hit/miss.
    let (p, i) = icosphere(4);
    let tris = Triangles {
        positions: &p,
        indices: &i,
    };
    let o = ObvhsTracer::build(tris).unwrap();
    let mut e = EmbreeTracer::build(tris).unwrap();
    let mut g = Rng::new(11);
    let n = 200_000;
    let rays: Vec<Ray> = (0..n)
        .map(|k| {
            let s = |g: &mut Rng| g.f64() as f32 * 2.0 - 1.0;
            let dir = Vec3::new(s(&mut g), s(&mut g), s(&mut g)).normalize_or(Vec3::Z);
            let org = -3.0 * dir + 0.5 * Vec3::new(s(&mut g), s(&mut g), s(&mut g));
            let target = if k % 2 == 0 {
                Vec3::from(p[(g.f64() * p.len() as f64) as usize])
            } else {
                Vec3::new(s(&mut g), s(&mut g), s(&mut g))
            };
            Ray::new(org, target - org)
        })
        .collect();
    let ho: Vec<Option<Hit>> = rays.par_iter().map(|r| o.intersect(r)).collect();
    let hits = ho.iter().filter(|h| h.is_some()).count();
    assert!(
        hits > n / 2 && hits < n,
        "{hits} of {n} hit: both cases present"
    );
    for mode in [BatchMode::Single, BatchMode::Stream] {
        e.set_batch_mode(mode);
        let mut he = vec![None; n];
        rays.par_chunks(64)
            .zip(he.par_chunks_mut(64))
            .for_each(|(r, h)| e.intersect_batch(r, h));
        let diff = ho.iter().zip(&he).filter(|(a, b)| a != b).count();
        assert_eq!(diff, 0, "{mode:?}: {diff} hits differ from obvhs");
        let mut oc = vec![false; n];
        rays.par_chunks(64)
            .zip(oc.par_chunks_mut(64))
            .for_each(|(r, c)| e.occluded_batch(r, c));
        let diff = oc
            .iter()
            .zip(&ho)
            .filter(|(c, h)| **c != h.is_some())
            .count();
        assert_eq!(
            diff, 0,
            "{mode:?}: {diff} occlusion answers differ from obvhs hit/miss"
        );
    }
    // Embree's triangles: a different f32 kernel, so hit/miss may differ within rounding of an
    // edge or vertex. Rays aimed exactly at a silhouette vertex touch the mesh at that point only,
    // and there hit/miss is rounding (~1% of the vertex rays differ), so the bar (< 1e-4)
    // applies to the generic half (odd k).
    let t = EmbreeTracer::build_kernel(tris, Kernel::Embree).unwrap();
    let diff = rays
        .iter()
        .zip(&ho)
        .skip(1)
        .step_by(2)
        .filter(|(r, h)| t.intersect(r).is_some() != h.is_some())
        .count();
    assert!(
        (diff as f64) < 1e-4 * (n / 2) as f64,
        "Kernel::Embree: {diff} hit/miss differences of {}",
        n / 2
    );
}

#[test]
fn equal_t_ties_go_to_the_smaller_id() {
    // Coincident triangles (the same three vertices in the same order, so every kernel computes
    // the same t for both) and a third one sharing their diagonal: prt-core's rule, the smaller
    // input id wins, whichever order the BVH visits them in (500 such groups, so they land in
    // different leaf layouts; three build qualities). All hits are at t = 1 exactly (dyadic
    // inputs, axis-aligned rays), so these are true ties. The watertight kernel (our arithmetic)
    // returns t = 1 exactly; Embree's own kernel rounds t in an ISA-dependent way (see below),
    // but the coincident copies get the same t from the same instructions, so which id wins is
    // asserted exactly for both kernels.
    let mut p: Vec<[f32; 3]> = Vec::new();
    let mut idx: Vec<[u32; 3]> = Vec::new();
    let mut expect = Vec::new();
    let mut g = Rng::new(3);
    for k in 0..500u32 {
        let (x, y) = ((k % 25) as f32 * 2.0, (k / 25) as f32 * 2.0);
        let b = p.len() as u32;
        p.extend([
            [x, y, 0.0],
            [x + 1.0, y, 0.0],
            [x + 1.0, y + 1.0, 0.0],
            [x, y + 1.0, 0.0],
        ]);
        let (t0, t1) = ([b, b + 1, b + 2], [b, b + 2, b + 3]);
        // ids: t0 twice (coincident), then t1 sharing t0's diagonal.
        let first = idx.len() as u32;
        idx.extend([t0, t0, t1]);
        let q = Vec3::new(
            x + 0.25 + 0.5 * g.f64() as f32,
            y + 0.1 * g.f64() as f32,
            1.0,
        );
        expect.push((Ray::new(q, -Vec3::Z), first)); // inside t0 only: the smaller copy
        let d = Vec3::new(x + 0.5, y + 0.5, 1.0); // on the diagonal: t0's copies and t1
        expect.push((Ray::new(d, -Vec3::Z), first));
        let d = Vec3::new(x + 0.5, y + 0.5, -1.0);
        expect.push((Ray::new(d, Vec3::Z), first));
    }
    let tris = Triangles {
        positions: &p,
        indices: &idx,
    };
    let o = ObvhsTracer::build(tris).unwrap();
    for kernel in [Kernel::Watertight, Kernel::Embree] {
        for quality in [BuildQuality::Low, BuildQuality::Medium, BuildQuality::High] {
            let dev = prt_embree::Device::new().unwrap();
            let mut e = EmbreeTracer::build_with(&dev, tris, quality, kernel).unwrap();
            for mode in [BatchMode::Single, BatchMode::Stream] {
                e.set_batch_mode(mode);
                let rays: Vec<Ray> = expect.iter().map(|(r, _)| *r).collect();
                let mut h = vec![None; rays.len()];
                e.intersect_batch(&rays, &mut h);
                for ((r, id), h) in expect.iter().zip(&h) {
                    let h = h
                        .unwrap_or_else(|| panic!("{kernel:?} {quality:?} {mode:?}: {r:?} missed"));
                    assert_eq!(h.tri, *id, "{kernel:?} {quality:?} {mode:?}: {r:?}");
                    match kernel {
                        // Our own f32 arithmetic (prt-core's watertight test): t = 1 exactly.
                        Kernel::Watertight => assert_eq!(h.t, 1.0, "{kernel:?}: {r:?}"),
                        // Embree's Pluecker test divides by the determinant through its `rcp`:
                        // a hardware reciprocal estimate (12 or 14 bits, by ISA) refined by one
                        // Newton step (fused or not, by ISA), then a product. That is accurate to
                        // ~2^-22 relative, i.e. about two f32 ulps, and which value comes out
                        // depends on the code path Embree dispatches to on this CPU (0.99999994
                        // on AMD EPYC, 1.0 elsewhere). Bound: 4 ulps of 1 (4 f32::EPSILON).
                        Kernel::Embree => assert!(
                            (h.t - 1.0).abs() <= 4.0 * f32::EPSILON,
                            "{kernel:?}: t {} not within 4 ulps of 1: {r:?}",
                            h.t
                        ),
                    }
                    assert_eq!(o.intersect(r).map(|h| h.tri), Some(*id), "obvhs: {r:?}");
                }
            }
        }
    }
}

#[test]
fn degenerate_triangles_are_never_hit() {
    // Real triangles interleaved with zero-area ones (repeated vertex, collinear, a point) and
    // invalid ones (NaN vertex, out-of-range index), all in the plane z = 0. Rays aimed straight
    // at the degenerate triangles' points must never report their ids.
    let mut p: Vec<[f32; 3]> = Vec::new();
    let mut i: Vec<[u32; 3]> = Vec::new();
    let mut targets = Vec::new();
    let mut real = Vec::new();
    for k in 0..50u32 {
        let x = k as f32 * 3.0;
        let b = p.len() as u32;
        p.extend([
            [x, 0.0, 0.0],
            [x + 1.0, 0.0, 0.0],
            [x, 1.0, 0.0],
            [x + 0.5, 0.5, 0.0],
            [f32::NAN, 0.0, 0.0],
        ]);
        real.push(i.len() as u32);
        i.push([b, b + 1, b + 2]);
        i.push([b, b + 1, b + 1]); // repeated vertex
        i.push([b + 1, b + 3, b + 2]); // collinear: (x+1,0), (x+.5,.5), (x,1)
        i.push([b + 3, b + 3, b + 3]); // a point
        i.push([b, b + 4, b + 2]); // NaN vertex
        i.push([b, b + 1, 1_000_000]); // index out of range
        targets.extend([
            [x + 0.5, 0.0],
            [x + 0.75, 0.25],
            [x + 0.5, 0.5],
            [x + 0.25, 0.75],
            [x + 2.0, 0.5],
        ]);
    }
    let e = EmbreeTracer::build(Triangles {
        positions: &p,
        indices: &i,
    })
    .unwrap();
    let rep = e.build_report();
    assert_eq!(
        (rep.triangles, rep.dropped_degenerate, rep.dropped_invalid),
        (50, 150, 100)
    );
    let mut hits = 0;
    for t in &targets {
        for dz in [1.0f32, -1.0] {
            let r = Ray::new(Vec3::new(t[0], t[1], dz), Vec3::new(0.0, 0.0, -dz));
            if let Some(h) = e.intersect(&r) {
                hits += 1;
                assert!(
                    real.contains(&h.tri),
                    "hit degenerate/invalid triangle {}",
                    h.tri
                );
            }
        }
    }
    // The first four targets lie on the real triangle's edges (the collinear triangle sits on its
    // hypotenuse), exactly representable, so both directions hit it; (x + 2, .5) lies on nothing.
    assert_eq!(hits, 4 * 2 * 50);
    // Only degenerate triangles: nothing is ever hit.
    let only: Vec<[u32; 3]> = i
        .iter()
        .enumerate()
        .filter(|(k, _)| !real.contains(&(*k as u32)))
        .map(|(_, t)| *t)
        .collect();
    let e = EmbreeTracer::build(Triangles {
        positions: &p,
        indices: &only,
    })
    .unwrap();
    assert_eq!(e.build_report().triangles, 0);
    for t in &targets {
        let r = Ray::new(Vec3::new(t[0], t[1], 1.0), -Vec3::Z);
        assert!(e.intersect(&r).is_none() && !e.occluded(&r));
    }
}

#[test]
fn random_mesh_hits_match_obvhs() {
    // 4000 random triangles in the unit cube, 2 x 10^5 random rays. Kernel::Watertight runs
    // obvhs's own test (exact equality asserted below); Kernel::Embree is another f32 kernel
    // that rounds differently, so: hit/miss may differ only for rays within rounding of
    // an edge (fraction < 1e-4), ids agree wherever both hit except where two surfaces cross within
    // rounding (fraction < 1e-4), hit distances agree to 1e-5 (scene size 1, plus 1e-5 relative)
    // and (u, v) to 1e-3, and to 1e-5 on all but 1e-3 of the rays (f32 kernels on coordinates of size 1:
    // ~1e-6 each, more for grazing rays).
    let mut g = Rng::new(7);
    let mut p = Vec::new();
    let mut i = Vec::new();
    for k in 0..4000u32 {
        let c = Vec3::new(g.f64() as f32, g.f64() as f32, g.f64() as f32);
        for _ in 0..3 {
            p.push(
                (c + 0.1
                    * Vec3::new(
                        g.f64() as f32 - 0.5,
                        g.f64() as f32 - 0.5,
                        g.f64() as f32 - 0.5,
                    ))
                .to_array(),
            );
        }
        i.push([3 * k, 3 * k + 1, 3 * k + 2]);
    }
    let tris = Triangles {
        positions: &p,
        indices: &i,
    };
    let o = ObvhsTracer::build(tris).unwrap();
    let n = 200_000;
    let rays: Vec<Ray> = (0..n)
        .map(|_| {
            let a = Vec3::new(g.f64() as f32, g.f64() as f32, g.f64() as f32) * 1.4 - 0.2;
            let b = Vec3::new(g.f64() as f32, g.f64() as f32, g.f64() as f32);
            Ray::new(a, b - a)
        })
        .collect();
    let ho: Vec<Option<Hit>> = rays.par_iter().map(|r| o.intersect(r)).collect();
    for (kernel, mode) in [Kernel::Watertight, Kernel::Embree]
        .into_iter()
        .flat_map(|k| [(k, BatchMode::Single), (k, BatchMode::Stream)])
    {
        let mut e = EmbreeTracer::build_kernel(tris, kernel).unwrap();
        e.set_batch_mode(mode);
        let mut he = vec![None; n];
        rays.par_chunks(64)
            .zip(he.par_chunks_mut(64))
            .for_each(|(r, h)| e.intersect_batch(r, h));
        let (mut hitmiss, mut loose) = (0, 0);
        for (k, (a, b)) in ho.iter().zip(&he).enumerate() {
            match (a, b) {
                (Some(a), Some(b)) => {
                    // Distance along the ray, relative to the scene's size 1 plus the distance.
                    let len = rays[k].dir.length();
                    let dd = (a.t - b.t).abs() * len;
                    assert!(
                        dd <= 1e-5 * (1.0 + a.t * len),
                        "ray {k}: t {} vs {}",
                        a.t,
                        b.t
                    );
                    if a.tri == b.tri {
                        // Embree divides by the determinant in its own order: grazing rays lose
                        // digits, so a loose bound everywhere and a tight one nearly everywhere.
                        let du = (a.u - b.u).abs().max((a.v - b.v).abs());
                        assert!(du <= 1e-3, "ray {k}: {a:?} vs {b:?}");
                        loose += (du > 1e-5) as usize;
                    }
                }
                (None, None) => {}
                _ => hitmiss += 1,
            }
        }
        let ids = ho
            .iter()
            .zip(&he)
            .filter(|(a, b)| matches!((a, b), (Some(a), Some(b)) if a.tri != b.tri))
            .count();
        assert!(
            hitmiss as f64 <= 1e-4 * n as f64,
            "{kernel:?} {mode:?}: {hitmiss} hit/miss differences"
        );
        assert!(
            loose as f64 <= 1e-3 * n as f64,
            "{kernel:?} {mode:?}: {loose} barycentrics differ by > 1e-5"
        );
        assert!(
            ids as f64 <= 1e-4 * n as f64,
            "{kernel:?} {mode:?}: {ids} id differences"
        );
        if kernel == Kernel::Watertight {
            // The same kernel as obvhs on the same inputs: exactly obvhs's answers.
            assert_eq!(
                (hitmiss, ids, loose),
                (0, 0, 0),
                "{mode:?}: watertight kernel differs from obvhs"
            );
            assert!(
                ho.iter().zip(&he).all(|(a, b)| a == b),
                "{mode:?}: a hit differs from obvhs"
            );
        }
        // Occlusion agrees with the closest-hit answer of the same tracer, in every batch mode.
        for om in [
            BatchMode::Single,
            BatchMode::Stream,
            BatchMode::Packet8,
            BatchMode::Packet16,
        ] {
            e.set_batch_mode(om);
            let mut oc = vec![false; n];
            rays.par_chunks(64)
                .zip(oc.par_chunks_mut(64))
                .for_each(|(r, c)| e.occluded_batch(r, c));
            let diff = oc
                .iter()
                .zip(&he)
                .filter(|(c, h)| **c != h.is_some())
                .count();
            assert!(
                diff as f64 <= 1e-4 * n as f64,
                "{kernel:?} {om:?}: {diff} occlusion vs hit differences"
            );
        }
    }
}
