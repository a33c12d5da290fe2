//! Tracer tests: analytic hits, id mapping through the BVH, occlusion, ray intervals, degenerate
//! input, watertightness and self-intersection. The big ray counts run on rayon.

use glam::Vec3;
use prt_core::tracer::ray_offset::{hit_point, spawn_ray, spawn_ray_from_triangle};
use prt_core::tracer::validation::geometric_normal;
use prt_core::tracer::{BruteForceTracer, BuildReport, Hit, ObvhsTracer, Ray, Tracer, Triangles};
use prt_test_support::mesh::{closest_hit_f64, icosphere, plane, Mesh};
use prt_test_support::Rng;
use rayon::prelude::*;

fn obvhs(m: &Mesh) -> ObvhsTracer {
    ObvhsTracer::build(m.tris()).expect("build")
}

/// Runs `f(i, rng)` for `i in 0..n` on rayon with a per-chunk deterministic RNG; sums the results.
fn par_count(n: usize, seed: u64, f: impl Fn(usize, &mut Rng) -> usize + Sync) -> usize {
    const CHUNK: usize = 4096;
    (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut rng = Rng::new(seed ^ (c as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            (c * CHUNK..((c + 1) * CHUNK).min(n))
                .map(|i| f(i, &mut rng))
                .sum::<usize>()
        })
        .sum()
}

#[test]
fn unit_triangle_hits_match_analytic_values() {
    // Triangle p0 = 0, p1 = x, p2 = y in the plane z = 0, seen from random points above and below
    // along random directions. Analytic: t = -o.z / d.z, (u, v) = hit (x, y).
    let m = Mesh {
        positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        indices: vec![[0, 1, 2]],
    };
    let tr = obvhs(&m);
    let mut rng = Rng::new(1);
    let mut hits = 0;
    for _ in 0..20_000 {
        let (u, v) = rng.barycentric();
        let target = Vec3::new(u, v, 0.0);
        let o = target + rng.unit() * rng.range(0.1, 10.0) as f32;
        if o.z.abs() < 1e-3 {
            continue;
        }
        let d = (target - o) * rng.range(0.1, 10.0) as f32;
        let h = tr.intersect(&Ray::new(o, d));
        // Analytic in f64 from the f32 ray actually traced.
        let (o64, d64) = (o.as_dvec3(), d.as_dvec3());
        let t = -o64.z / d64.z;
        let p = o64 + t * d64;
        let inside = p.x >= 0.0 && p.y >= 0.0 && p.x + p.y <= 1.0;
        let margin = p.x.min(p.y).min(1.0 - p.x - p.y);
        if margin.abs() < 1e-5 {
            continue; // too close to an edge for the f32 inside/outside decision to be pinned
        }
        assert_eq!(h.is_some(), inside, "o {o} d {d}");
        if let Some(h) = h {
            hits += 1;
            // f32 kernel on O(1) inputs: a few ulps relative on t, a few ulps absolute on (u, v),
            // amplified by 1/|cos| at grazing angles (bounded here by |o.z| >= 1e-3 over <= 10).
            assert!((h.t as f64 - t).abs() <= 2e-5 * t, "t {} vs {t}", h.t);
            assert!((h.u as f64 - p.x).abs() <= 2e-5 && (h.v as f64 - p.y).abs() <= 2e-5);
        }
    }
    assert!(hits > 10_000);
}

#[test]
fn cube_hits_match_analytic_values() {
    // Axis-aligned cube [-1, 1]^3: from inside at o, along d, the exit is at
    // t = min_i (sign(d_i) - o_i) / d_i on the face of that axis.
    let mut m = Mesh::default();
    for axis in 0..3 {
        for s in [-1.0f32, 1.0] {
            let mut c = Vec3::ZERO;
            c[axis] = s;
            let mut n = Vec3::ZERO;
            n[axis] = s;
            m.append(&plane(c, n, 1.0, 1));
        }
    }
    let tr = obvhs(&m);
    assert_eq!(tr.build_report().triangles, 12);
    let mut rng = Rng::new(2);
    for _ in 0..50_000 {
        let o = Vec3::new(
            rng.range(-0.9, 0.9) as f32,
            rng.range(-0.9, 0.9) as f32,
            rng.range(-0.9, 0.9) as f32,
        );
        let d = rng.unit() * rng.range(0.5, 2.0) as f32;
        let h = tr.intersect(&Ray::new(o, d)).expect("inside a closed cube");
        let (o64, d64) = (o.as_dvec3(), d.as_dvec3());
        let (mut t, mut axis) = (f64::INFINITY, 0);
        for i in 0..3 {
            let ti = (d64[i].signum() - o64[i]) / d64[i];
            if ti < t {
                (t, axis) = (ti, i);
            }
        }
        assert!((h.t as f64 - t).abs() <= 1e-5 * t, "t {} vs {t}", h.t);
        // The hit triangle lies on that face (unless the exit is within 1e-5 of an edge).
        let p = o64 + t * d64;
        let tri = m.triangle(h.tri as usize);
        let near_edge = (0..3)
            .filter(|&i| i != axis)
            .any(|i| 1.0 - p[i].abs() < 1e-5);
        if !near_edge {
            assert!(
                tri.iter().all(|v| v[axis] as f64 == d64[axis].signum()),
                "wrong face"
            );
        }
        // The barycentric point is the ray point.
        let q = hit_point(&tri, h.u, h.v).as_dvec3();
        assert!((q - p).abs().max_element() <= 1e-5, "{q} vs {p}");
    }
}

/// A random soup of triangles of varied size and an icosphere, in shuffled order.
fn random_mesh(seed: u64, n: usize) -> Mesh {
    let mut rng = Rng::new(seed);
    let mut m = icosphere(3, Vec3::new(0.5, -0.2, 0.1), 1.5);
    for _ in 0..n {
        let c = Vec3::new(
            rng.range(-4.0, 4.0) as f32,
            rng.range(-4.0, 4.0) as f32,
            rng.range(-4.0, 4.0) as f32,
        );
        let s = rng.range(0.01, 1.0) as f32;
        let base = m.positions.len() as u32;
        for _ in 0..3 {
            m.positions.push((c + rng.unit() * s).to_array());
        }
        m.indices.push([base, base + 1, base + 2]);
    }
    // Fisher-Yates on the triangle order.
    for i in (1..m.indices.len()).rev() {
        let j = rng.below(i + 1);
        m.indices.swap(i, j);
    }
    m
}

fn random_ray(rng: &mut Rng) -> Ray {
    let o = Vec3::new(
        rng.range(-5.0, 5.0) as f32,
        rng.range(-5.0, 5.0) as f32,
        rng.range(-5.0, 5.0) as f32,
    );
    let mut r = Ray::new(o, rng.unit() * rng.range(0.2, 3.0) as f32);
    if rng.f64() < 0.5 {
        r.tmin = rng.range(0.0, 1.0) as f32;
        r.tmax = r.tmin + rng.range(0.0, 6.0) as f32;
    }
    r
}

#[test]
fn bvh_hits_map_to_input_ids_like_brute_force() {
    let m = random_mesh(3, 2000);
    let bvh = obvhs(&m);
    let brute = BruteForceTracer::build(m.tris());
    assert_eq!(bvh.build_report(), brute.build_report());
    let mut rng = Rng::new(4);
    let rays: Vec<Ray> = (0..20_000).map(|_| random_ray(&mut rng)).collect();
    let (mut hits, mut checked_f64) = (0, 0);
    let results: Vec<(Option<Hit>, Option<Hit>, bool)> = rays
        .par_iter()
        .map(|r| (bvh.intersect(r), brute.intersect(r), bvh.occluded(r)))
        .collect();
    for (r, (a, b, occ)) in rays.iter().zip(&results) {
        // Same kernel, same tie-break: the BVH must find exactly the brute-force hit.
        assert_eq!(a, b, "ray {r:?}");
        assert_eq!(
            *occ,
            a.is_some(),
            "occlusion disagrees with intersect for {r:?}"
        );
        if a.is_some() {
            hits += 1;
        }
    }
    // Independent f64 oracle (Moeller-Trumbore) where the answer is well-conditioned: the hit is
    // 1e-4 inside its triangle and no other hit within 1e-4 relative. Then the id must agree and
    // t within 1e-5 relative (f32 kernel error is a few ulps, ~1e-6).
    for (r, (a, _, _)) in rays.iter().zip(&results).take(4000) {
        let (o, d) = (r.origin, r.dir);
        let reference = closest_hit_f64(&m, o, d, r.tmin as f64, r.tmax as f64);
        if let Some((k, t, _, _, margin)) = reference {
            if margin < 1e-4 {
                continue;
            }
            let a = a.expect("f64 oracle hits, obvhs must too");
            if a.tri as usize != k {
                // Allowed only for a near tie in t.
                assert!(
                    ((a.t as f64) - t).abs() <= 1e-4 * t,
                    "id {} vs {k}, t {} vs {t}",
                    a.tri,
                    a.t
                );
                continue;
            }
            // The f32 kernel's error is relative to the vertex magnitudes seen from the origin,
            // not to t: allow 1e-5 t plus 1e-6 of the farthest vertex distance (in units of t).
            let far = m
                .triangle(k)
                .iter()
                .map(|v| (*v - o).length())
                .fold(0.0f32, f32::max);
            let tol = 1e-5 * t + 1e-6 * (far / d.length()) as f64;
            assert!(((a.t as f64) - t).abs() <= tol, "t {} vs {t}", a.t);
            checked_f64 += 1;
        } else if let Some(a) = a {
            // obvhs hits, f64 says miss: only at an edge (margin tiny), t within the interval.
            let p = hit_point(&m.triangle(a.tri as usize), a.u, a.v);
            let e = a.u.min(a.v).min(1.0 - a.u - a.v);
            assert!(
                e <= 1e-4
                    || (a.t - r.tmin).abs() <= 1e-4 * a.t
                    || (a.t - r.tmax).abs() <= 1e-4 * a.t,
                "spurious hit at {p}"
            );
        }
    }
    assert!(
        hits > 7_000 && checked_f64 > 1200,
        "hits {hits}, f64-checked {checked_f64}"
    );
}

#[test]
fn ids_survive_reordering_the_input() {
    // The same triangles in two orders: hits must name the same geometric triangle.
    let m = random_mesh(5, 5000);
    let mut rng = Rng::new(6);
    let mut perm: Vec<usize> = (0..m.indices.len()).collect();
    for i in (1..perm.len()).rev() {
        perm.swap(i, rng.below(i + 1));
    }
    let mut m2 = m.clone();
    m2.indices = perm.iter().map(|&k| m.indices[k]).collect();
    let (a, b) = (obvhs(&m), obvhs(&m2));
    let mut hits = 0;
    for _ in 0..50_000 {
        let r = random_ray(&mut rng);
        match (a.intersect(&r), b.intersect(&r)) {
            (Some(x), Some(y)) => {
                hits += 1;
                assert_eq!(x.t, y.t);
                // Ties at equal t may legitimately resolve differently after reordering.
                if x.tri as usize != perm[y.tri as usize] {
                    let p = m.triangle(x.tri as usize);
                    let q = m.triangle(perm[y.tri as usize]);
                    assert!(
                        p.iter().any(|v| q.contains(v)),
                        "different triangles at one t"
                    );
                }
            }
            (x, y) => assert_eq!(x.is_some(), y.is_some()),
        }
    }
    assert!(hits > 20_000);
}

#[test]
fn ray_interval_is_closed_and_respected() {
    // Planes z = 1..=8 (quads), ray from z = 0 along +z with |d| = 1 and 0.5: hits at t = k / |d|.
    let mut m = Mesh::default();
    for k in 1..=8 {
        m.append(&plane(Vec3::new(0.0, 0.0, k as f32), Vec3::Z, 1.0, 1));
    }
    let tr = obvhs(&m);
    let o = Vec3::new(0.3, 0.2, 0.0);
    // Powers of two keep t = k / scale exact.
    for scale in [1.0f32, 0.5, 1.0 / 1024.0] {
        let d = Vec3::Z * scale;
        let z_of = |h: Hit| hit_point(&m.triangle(h.tri as usize), h.u, h.v).z;
        let mut r = Ray::new(o, d);
        assert_eq!(z_of(tr.intersect(&r).unwrap()), 1.0);
        // tmin past plane 1 and 2 (exactly on plane 3: closed interval, included).
        r.tmin = 3.0 / scale;
        let h = tr.intersect(&r).unwrap();
        assert_eq!((z_of(h), h.t), (3.0, 3.0 / scale));
        // Open just above: plane 4.
        r.tmin = 3.0001 / scale;
        assert_eq!(z_of(tr.intersect(&r).unwrap()), 4.0);
        // tmax exactly on plane 4: included; just below: nothing in [3.0001, 3.9999].
        r.tmax = 4.0 / scale;
        assert!(tr.occluded(&r));
        assert_eq!(tr.intersect(&r).map(|h| h.t), Some(4.0 / scale));
        r.tmax = 3.9999 / scale;
        assert!(!tr.occluded(&r));
        assert_eq!(tr.intersect(&r), None);
        // Negative tmin counts as 0: a plane behind the origin is not hit.
        let mut back = Ray::new(Vec3::new(0.3, 0.2, 4.5), d);
        back.tmin = -10.0 / scale;
        assert_eq!(z_of(tr.intersect(&back).unwrap()), 5.0);
        // Empty and NaN intervals miss.
        let mut e = Ray::new(o, d);
        (e.tmin, e.tmax) = (2.0, 1.0);
        assert!(tr.intersect(&e).is_none() && !tr.occluded(&e));
        e.tmax = f32::NAN;
        assert!(tr.intersect(&e).is_none() && !tr.occluded(&e));
    }
}

#[test]
fn batches_agree_with_single_rays() {
    let m = random_mesh(7, 2000);
    let tr = obvhs(&m);
    // Usable as a shared trait object across threads (the bake's view of it).
    let tr: &(dyn Tracer + Send + Sync) = &tr;
    let mut rng = Rng::new(8);
    let rays: Vec<Ray> = (0..5000).map(|_| random_ray(&mut rng)).collect();
    let mut hits = vec![None; rays.len()];
    let mut occ = vec![false; rays.len()];
    tr.intersect_batch(&rays, &mut hits);
    tr.occluded_batch(&rays, &mut occ);
    for (i, r) in rays.iter().enumerate() {
        assert_eq!(hits[i], tr.intersect(r));
        assert_eq!(occ[i], hits[i].is_some());
    }
}

#[test]
fn degenerate_and_invalid_triangles_are_dropped_and_never_hit() {
    // A valid quad at z = 0 plus bad triangles at z = 1 spanning the same area, seen from below:
    // every ray through the quad must report the quad, never a bad triangle.
    let mut m = plane(Vec3::ZERO, Vec3::Z, 1.0, 1);
    let base = m.positions.len() as u32;
    m.positions.extend([
        [-1.0, -1.0, 1.0],
        [1.0, -1.0, 1.0],
        [1.0, 1.0, 1.0],
        [-1.0, 1.0, 1.0],
        [0.0, 0.0, 1.0],
        [f32::NAN, 0.0, 1.0],
        [f32::INFINITY, 0.0, 1.0],
        [0.0, -0.99999994, 1.0], // one f32 step above the edge y = -1: relative height 3e-8
    ]);
    let b = |k: u32| base + k;
    m.indices.extend([
        [b(0), b(2), b(4)],      // collinear (diagonal through the centre): zero area
        [b(0), b(1), b(1)],      // repeated vertex
        [b(3), b(3), b(3)],      // a point
        [b(0), b(1), b(7)],      // sliver below the 2^-23 criterion
        [b(0), b(1), b(5)],      // NaN vertex
        [b(0), b(6), b(3)],      // inf vertex
        [b(0), b(1), 1_000_000], // out-of-range index
    ]);
    let expected = BuildReport {
        triangles: 2,
        dropped_degenerate: 4,
        dropped_invalid: 3,
    };
    let tr = obvhs(&m);
    assert_eq!(tr.build_report(), expected);
    assert_eq!(BruteForceTracer::build(m.tris()).build_report(), expected);
    let mut rng = Rng::new(9);
    for _ in 0..100_000 {
        // From above z = 1, aimed through the bad triangles' region (including their exact
        // vertices and the sliver) down to the quad.
        let target = match rng.below(4) {
            0 => Vec3::new(0.0, 0.0, 1.0),
            1 => Vec3::new(rng.range(-1.0, 1.0) as f32, -1.0, 1.0),
            2 => Vec3::new(
                rng.range(-1.0, 1.0) as f32,
                (-1.0 + rng.range(0.0, 1e-7)) as f32,
                1.0,
            ),
            _ => Vec3::new(
                rng.range(-1.0, 1.0) as f32,
                rng.range(-1.0, 1.0) as f32,
                1.0,
            ),
        };
        let o = Vec3::new(
            rng.range(-0.2, 0.2) as f32,
            rng.range(-0.2, 0.2) as f32,
            2.0,
        );
        let h = tr.intersect(&Ray::new(o, target - o));
        if let Some(h) = h {
            assert!(h.tri < 2, "hit dropped triangle {}", h.tri);
            assert!((h.t - 2.0).abs() < 1e-5, "t {}", h.t);
        }
        // Segment ending before z = 0: passes only the bad triangles, so nothing is hit.
        let mut short = Ray::new(o, target - o);
        short.tmax = 1.5;
        assert!(!tr.occluded(&short) && tr.intersect(&short).is_none());
    }
    // Untraceable rays: no panic, no hit.
    for r in [
        Ray::new(Vec3::NAN, Vec3::Z),
        Ray::new(Vec3::ZERO, Vec3::ZERO),
        Ray::new(Vec3::ZERO, Vec3::new(0.0, f32::INFINITY, 1.0)),
    ] {
        assert!(tr.intersect(&r).is_none() && !tr.occluded(&r));
    }
}

#[test]
fn closed_icosphere_is_watertight_from_inside() {
    // Rays from the centre aimed exactly at every vertex and at edge points (1/4, 1/2, 3/4), for
    // three placements: ~1.23e6 rays, 0 may escape. The targets lie on the surface, so also
    // t = 1 (dir = target - centre) within 1e-4 (f32 rounding of the targets and the kernel).
    let placements = [
        (Vec3::ZERO, 1.0f32),
        (Vec3::new(0.3, -0.2, 0.1), 1.0),
        (Vec3::new(1.0e3, -2.0e3, 5.0e2), 10.0),
    ];
    let mut total = 0;
    for (c, radius) in placements {
        let m = icosphere(6, c, radius);
        let tr = obvhs(&m);
        assert_eq!(tr.build_report().triangles, 81_920);
        let mut targets: Vec<Vec3> = m.positions.iter().map(|p| Vec3::from_array(*p)).collect();
        for [a, b] in m.edges() {
            let (a, b) = (m.vertex(a), m.vertex(b));
            targets.extend([(a + b) * 0.5, a * 0.75 + b * 0.25, a * 0.25 + b * 0.75]);
        }
        let escapes: usize = targets
            .par_iter()
            .map(|&p| {
                let r = Ray::new(c, p - c);
                match tr.intersect(&r) {
                    None => 1,
                    Some(h) => {
                        assert!((h.t - 1.0).abs() < 1e-4, "t {} for target {p}", h.t);
                        usize::from(!tr.occluded(&r))
                    }
                }
            })
            .sum();
        assert_eq!(
            escapes,
            0,
            "centre {c}: {escapes} escapes of {}",
            targets.len()
        );
        total += targets.len();
        // Off-centre origins (within half the radius) aimed at the same targets: other angles
        // through the same vertices and edges.
        let off = par_count(200_000, 60, |_, rng| {
            let o = c + rng.unit() * (0.5 * radius * rng.f32());
            let r = Ray::new(o, targets[rng.below(targets.len())] - o);
            usize::from(tr.intersect(&r).is_none() || !tr.occluded(&r))
        });
        assert_eq!(off, 0, "centre {c}: {off} off-centre escapes");
    }
    assert!(total >= 1_000_000);
}

/// Counts rays from random surface points of `m` that hit `m` again. Points come from random
/// triangles at uniform barycentrics (evaluated like a real hit point), origins are offset by
/// `spawn_ray`, directions cosine-distributed about the side's geometric normal. (Occlusion
/// queries only: their agreement with closest hits is tested on random rays above.)
fn self_hits(
    m: &Mesh,
    tr: &ObvhsTracer,
    n: usize,
    seed: u64,
    both_sides: bool,
    near: Option<Vec3>,
) -> usize {
    par_count(n, seed, |i, rng| {
        let k = rng.below(m.indices.len());
        let tri = m.triangle(k);
        let (mut u, mut v) = rng.barycentric();
        if let Some(c) = near {
            // 1% of points within ~0.03 of `c` (the coordinate origin), where the offset switches
            // from ulps to the fixed 1/65536.
            if i % 100 == 0 {
                let p = c + Vec3::new(
                    rng.range(-0.03, 0.03) as f32,
                    rng.range(-0.03, 0.03) as f32,
                    0.0,
                );
                let (t, b) = (tri[1] - tri[0], tri[2] - tri[0]);
                // Barycentrics of p's projection (the triangles here are large).
                let d = p - tri[0];
                let (tt, tb, bb) = (t.dot(t), t.dot(b), b.dot(b));
                let det = tt * bb - tb * tb;
                let (uu, vv) = (
                    (bb * t.dot(d) - tb * b.dot(d)) / det,
                    (tt * b.dot(d) - tb * t.dot(d)) / det,
                );
                if uu >= 0.0 && vv >= 0.0 && uu + vv <= 1.0 {
                    (u, v) = (uu, vv);
                }
            }
        }
        let p = hit_point(&tri, u, v);
        let mut n = geometric_normal(&tri).unwrap();
        if both_sides && rng.f64() < 0.5 {
            n = -n;
        }
        let r = spawn_ray(p, n, rng.cosine(n));
        usize::from(tr.occluded(&r))
    })
}

#[test]
fn no_self_intersection_on_planes_far_from_the_origin() {
    // A tilted square (two triangles, side 20, and a 32x32 grid) at distance 0, 1e3, 1e5 from the
    // origin: 10^6 rays leaving each (either side) must hit nothing. A fixed epsilon fails at
    // 1e5, where the f32 spacing is 2^-7.
    let n = Vec3::new(0.3, -0.5, 0.8).normalize();
    let dir = Vec3::new(1.0, 2.0, -0.5).normalize();
    for offset in [0.0f32, 1e3, 1e5] {
        let c = dir * offset;
        for cells in [1u32, 32] {
            let m = plane(c, n, 10.0, cells);
            let tr = obvhs(&m);
            let near = (offset == 0.0).then_some(Vec3::ZERO);
            let hits = self_hits(
                &m,
                &tr,
                1_000_000,
                10 + offset as u64 + cells as u64,
                true,
                near,
            );
            assert_eq!(
                hits, 0,
                "offset {offset}, {cells}x{cells} grid: {hits} self-hits"
            );
        }
    }
    // The test has teeth: a fixed offset of 1e-4 along the normal re-hits the plane at 1e5
    // (about half of 1e5 rays here; the f32 spacing there is 78x that offset).
    let m = plane(dir * 1e5, n, 10.0, 1);
    let tr = obvhs(&m);
    let fixed = par_count(100_000, 40, |_, rng| {
        let tri = m.triangle(rng.below(2));
        let (u, v) = rng.barycentric();
        let n = geometric_normal(&tri).unwrap();
        let r = Ray::new(hit_point(&tri, u, v) + 1e-4 * n, rng.cosine(n));
        usize::from(tr.occluded(&r))
    });
    assert!(fixed > 10_000, "fixed epsilon: {fixed} self-hits");
}

#[test]
fn no_self_intersection_on_huge_triangles_with_the_scaled_offset() {
    // Two triangles of half-size 1e3 / 1e4 (a ground plane) through the origin, points near the
    // origin (|p| < 0.03) and anywhere on them. Waechter & Binder's offset scales with |p| only and
    // fails here (the contrast below); `spawn_ray_from_triangle` scales with the triangle.
    let n = Vec3::new(0.3, -0.5, 0.8).normalize();
    for h in [1e3, 1e4] {
        let m = plane(Vec3::ZERO, n, h, 1);
        let tr = obvhs(&m);
        let sample = |rng: &mut Rng, near: bool| -> ([Vec3; 3], f32, f32) {
            // Which triangle holds the point: barycentrics in the square's (0,0)-(1,1) diagonal.
            let (x, y) = if near {
                (
                    rng.range(-0.03, 0.03) / (2.0 * h) + 0.5,
                    rng.range(-0.03, 0.03) / (2.0 * h) + 0.5,
                )
            } else {
                (rng.f64(), rng.f64())
            };
            // plane(): vertex k = (i, j) at (-h + 2h i, -h + 2h j); triangles [0,1,3] and [0,3,2].
            if x >= y {
                (m.triangle(0), (x - y) as f32, y as f32)
            } else {
                (m.triangle(1), x as f32, (y - x) as f32)
            }
        };
        let hits = par_count(500_000, 50, |i, rng| {
            let (tri, u, v) = sample(rng, i % 2 == 0);
            let mut nn = geometric_normal(&tri).unwrap();
            if rng.f64() < 0.5 {
                nn = -nn;
            }
            let r = spawn_ray_from_triangle(&tri, u, v, rng.cosine(nn)).unwrap();
            usize::from(tr.occluded(&r))
        });
        assert_eq!(hits, 0, "half-size {h}: {hits} self-hits");
        let plain = par_count(100_000, 51, |i, rng| {
            let (tri, u, v) = sample(rng, i % 2 == 0);
            let nn = geometric_normal(&tri).unwrap();
            usize::from(tr.occluded(&spawn_ray(hit_point(&tri, u, v), nn, rng.cosine(nn))))
        });
        assert!(
            plain > 1000,
            "half-size {h}: W&B alone gave only {plain} self-hits"
        );
    }
}

#[test]
fn no_self_intersection_leaving_a_sphere() {
    // Outward rays from a convex icosphere cannot hit it; inward rays must not re-hit their own
    // triangle. 10^6 rays each, at the origin and far from it.
    for (c, radius) in [(Vec3::ZERO, 1.0f32), (Vec3::new(-3e4, 1e4, 2e4), 50.0)] {
        let m = icosphere(4, c, radius);
        let tr = obvhs(&m);
        let out = self_hits(&m, &tr, 1_000_000, 20, false, None);
        assert_eq!(out, 0, "centre {c}: {out} outward rays hit the sphere");
        let own = par_count(1_000_000, 21, |_, rng| {
            let k = rng.below(m.indices.len());
            let tri = m.triangle(k);
            let (u, v) = rng.barycentric();
            let n = -geometric_normal(&tri).unwrap();
            let r = spawn_ray(hit_point(&tri, u, v), n, rng.cosine(n));
            match tr.intersect(&r) {
                Some(h) => usize::from(h.tri as usize == k),
                None => 1, // a closed sphere seen from inside: a miss is a leak
            }
        });
        assert_eq!(
            own, 0,
            "centre {c}: {own} inward rays re-hit their triangle or escaped"
        );
    }
}

#[test]
fn empty_scene_misses_everything() {
    let tr = ObvhsTracer::build(Triangles {
        positions: &[],
        indices: &[],
    })
    .unwrap();
    assert_eq!(tr.build_report(), BuildReport::default());
    let mut rng = Rng::new(30);
    for _ in 0..1000 {
        let r = random_ray(&mut rng);
        assert!(tr.intersect(&r).is_none() && !tr.occluded(&r));
    }
}
