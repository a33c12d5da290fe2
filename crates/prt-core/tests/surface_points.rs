//! Transfer at surface points (the texels of a texture bake): the final gather of
//! `Bake::with_surface_points`.
//!
//! Oracles:
//! - A floor of two triangles under a square occluder (both single quads): the shadowed DC
//!   coefficient at a point is `Y00 (1 - F)`, `F` the exact point-to-polygon form factor of the
//!   occluder (Lambert's formula, `analytic_scenes::polygon_form_factor`). Tolerance: 5 reported
//!   sigmas (the replicate standard error), so the test checks the estimate and its error bar.
//! - Surface points placed at the vertices of an interreflecting scene agree with the bake
//!   points there within their combined reported error (both estimate the same transfer with
//!   independent samples, and the gather reads the same solved transfer).
//! - Determinism: the same output for 1 and 2 threads, bit for bit.

use glam::Vec3;
use prt_core::bake::analytic_scenes::polygon_form_factor;
use prt_core::bake::*;
use prt_core::tracer::ObvhsTracer;
use prt_test_support::mesh::{icosphere, plane};

const Y00: f64 = 0.282_094_791_773_878_14;

/// Floor `[-1, 1]²` at z = 0 (two triangles, facing +z) and the occluder square
/// `[-0.25, 0.25]² x [-0.25, 0.25]` (as seen from below) at height `h`, facing down.
fn floor_and_occluder(h: f32) -> BakeMesh {
    let positions = vec![
        [-1.0, -1.0, 0.0],
        [1.0, -1.0, 0.0],
        [1.0, 1.0, 0.0],
        [-1.0, 1.0, 0.0],
        [-0.25, -0.25, h],
        [0.25, -0.25, h],
        [0.25, 0.25, h],
        [-0.25, 0.25, h],
    ];
    let indices = vec![[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]];
    BakeMesh::from_parts(positions, indices, Normals::Computed, Albedo::grey(0.5)).unwrap()
}

fn point_on(mesh: &BakeMesh, sp: &SurfacePoint) -> [f64; 3] {
    let t = mesh.indices()[sp.triangle as usize];
    let mut p = [0.0; 3];
    for (&v, b) in t.iter().zip(sp.bary) {
        for (pa, va) in p.iter_mut().zip(mesh.positions()[v as usize]) {
            *pa += b * f64::from(va);
        }
    }
    p
}

#[test]
fn shadowed_transfer_at_surface_points_is_the_form_factor_complement() {
    let h = 0.3;
    let mesh = floor_and_occluder(h);
    let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
    // Points over the floor's two triangles, inside the shadow and out of it.
    // (Triangle 0 at these: the floor's centre, (0.1, -0.1), (0.2, -0.1), (0.3, -0.3),
    // (-0.2, -0.6), its centroid, near the far corner; triangle 1 mirrors them.)
    let bary = [
        [0.5, 0.0, 0.5],
        [0.45, 0.1, 0.45],
        [0.4, 0.15, 0.45],
        [0.35, 0.3, 0.35],
        [0.6, 0.2, 0.2],
        [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
        [0.05, 0.05, 0.9],
    ];
    let points: Vec<SurfacePoint> = (0..2u32)
        .flat_map(|t| {
            bary.iter().map(move |&b| SurfacePoint {
                triangle: t,
                bary: b,
                albedo: None,
            })
        })
        .collect();
    let settings = BakeSettings {
        bands: 3,
        kind: TransferKind::Shadowed,
        samples: SampleCount::Fixed(4096),
        ..Default::default()
    };
    let bake = Bake::new(&mesh, settings)
        .unwrap()
        .with_surface_points(points.clone())
        .unwrap();
    let out = bake.run(&tracer).unwrap();
    let s = out.surface.as_ref().unwrap();
    assert_eq!(s.channels(), 1);
    assert_eq!(s.summary.points, points.len());
    let quad = [
        [-0.25, -0.25, h as f64],
        [0.25, -0.25, h as f64],
        [0.25, 0.25, h as f64],
        [-0.25, 0.25, h as f64],
    ];
    let mut shadowed = 0;
    for (i, sp) in points.iter().enumerate() {
        let p = point_on(&mesh, sp);
        let f = polygon_form_factor(p, [0.0, 0.0, 1.0], &quad).abs();
        let want = 0.5 * Y00 * (1.0 - f);
        let got = f64::from(s.transfer_of(i, 0)[0]);
        let sigma = f64::from(s.noise[i * 9]);
        assert!(
            (got - want).abs() <= 5.0 * sigma + 1e-6,
            "point {i} at {p:?}: T0 {got} vs {want} (F = {f}), sigma {sigma}"
        );
        assert!(sigma > 0.0 || f == 0.0, "point {i}: no error bar");
        shadowed += usize::from(f > 0.05);
    }
    assert!(shadowed >= 6, "the points sample the shadow");
}

#[test]
fn surface_points_at_vertices_agree_with_the_bake_points() {
    let mut m = icosphere(2, Vec3::new(0.0, 0.55, 0.0), 0.5);
    m.append(&plane(Vec3::ZERO, Vec3::Y, 2.0, 8));
    let mesh =
        BakeMesh::from_parts(m.positions, m.indices, Normals::Computed, Albedo::grey(0.8)).unwrap();
    let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
    // One surface point at each corner of some triangles (bary (1, 0, 0) is the corner's
    // vertex, whose bake point carries the same normal and albedo).
    let points: Vec<SurfacePoint> = (0..mesh.indices().len() as u32)
        .step_by(7)
        .map(|t| SurfacePoint {
            triangle: t,
            bary: [1.0, 0.0, 0.0],
            albedo: None,
        })
        .collect();
    let settings = BakeSettings {
        bands: 3,
        kind: TransferKind::Interreflected,
        samples: SampleCount::Fixed(1024),
        ..Default::default()
    };
    let bake = Bake::new(&mesh, settings)
        .unwrap()
        .with_surface_points(points.clone())
        .unwrap();
    let out = bake.run(&tracer).unwrap();
    let s = out.surface.as_ref().unwrap();
    let mut worst: f64 = 0.0;
    for (i, sp) in points.iter().enumerate() {
        let v = mesh.indices()[sp.triangle as usize][0] as usize;
        let p = out
            .points
            .vertex
            .iter()
            .position(|&x| x as usize == v)
            .unwrap();
        for c in 0..9 {
            let a = f64::from(s.transfer_of(i, 0)[c]);
            let b = out.transfer_of(p, 0)[c];
            let sa = f64::from(s.noise[i * 9 + c]).hypot(f64::from(s.bias[i * 9 + c]));
            let sb = out.noise[p * 9 + c].hypot(out.bias[p * 9 + c]);
            // 5 combined sigmas, plus a floor for the ray-origin offset difference
            // (the surface point's origin moves 1e-4 of the way into its triangle).
            let tol = 5.0 * sa.hypot(sb) + 2e-4;
            worst = worst.max((a - b).abs() / tol);
            assert!(
                (a - b).abs() <= tol,
                "surface point {i} (vertex {v}), coefficient {c}: {a} vs bake point {b}, tol {tol}"
            );
        }
    }
    assert!(worst > 0.0);
}

#[test]
fn surface_points_are_identical_for_any_thread_count() {
    let mesh = floor_and_occluder(0.3);
    let points: Vec<SurfacePoint> = (0..40)
        .map(|i| {
            let a = (i as f64 + 0.5) / 40.0;
            SurfacePoint {
                triangle: (i % 2) as u32,
                bary: [a * 0.5, 0.5 - a * 0.5, 0.5],
                albedo: Some([0.3; 3]),
            }
        })
        .collect();
    let settings = BakeSettings {
        bands: 3,
        kind: TransferKind::Interreflected,
        samples: SampleCount::Fixed(64),
        ..Default::default()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
            let bake = Bake::new(&mesh, settings.clone())
                .unwrap()
                .with_surface_points(points.clone())
                .unwrap();
            bake.run(&tracer).unwrap().surface.unwrap()
        })
    };
    let (a, b) = (run(1), run(2));
    assert_eq!(a.transfer, b.transfer);
    assert_eq!(a.noise, b.noise);
    assert_eq!(a.bias, b.bias);
    assert_eq!(a.channels(), 1);
}

#[test]
fn bad_surface_points_are_refused() {
    let mesh = floor_and_occluder(0.3);
    let bad = |p: SurfacePoint| {
        Bake::new(&mesh, BakeSettings::default())
            .unwrap()
            .with_surface_points(vec![p])
            .is_err()
    };
    assert!(bad(SurfacePoint {
        triangle: 4,
        bary: [1.0, 0.0, 0.0],
        albedo: None
    }));
    assert!(bad(SurfacePoint {
        triangle: 0,
        bary: [0.5, 0.6, -0.1],
        albedo: None
    }));
    assert!(bad(SurfacePoint {
        triangle: 0,
        bary: [f64::NAN, 0.5, 0.5],
        albedo: None
    }));
    assert!(bad(SurfacePoint {
        triangle: 0,
        bary: [0.2, 0.3, 0.5],
        albedo: Some([0.5, 2.0, 0.5])
    }));
    // A colour albedo on a grey bake (one transfer channel).
    assert!(bad(SurfacePoint {
        triangle: 0,
        bary: [0.2, 0.3, 0.5],
        albedo: Some([0.5, 0.4, 0.5])
    }));
}

#[test]
fn glossy_matrices_at_surface_points_see_the_occluder_solid_angle() {
    // Shadowed glossy M_00 = ∫_H V y00² dω = (2π - Ω) / 4π, Ω the solid angle of the occluder:
    // for a rectangle of half-sides a, b at height h above the point under its centre,
    // Ω = 4 asin(a b / sqrt((a² + h²)(b² + h²))). Far from it, M is the unshadowed matrix.
    let h = 0.3;
    let mesh = floor_and_occluder(h as f32);
    let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
    let points = vec![
        SurfacePoint {
            triangle: 0,
            bary: [0.5, 0.0, 0.5], // the floor's centre, under the occluder's
            albedo: None,
        },
        SurfacePoint {
            triangle: 1,
            bary: [0.05, 0.05, 0.9], // near the corner (-1, 1)
            albedo: None,
        },
    ];
    let settings = BakeSettings {
        bands: 2,
        kind: TransferKind::Shadowed,
        glossy: true,
        samples: SampleCount::Fixed(4096),
        ..Default::default()
    };
    let bake = Bake::new(&mesh, settings)
        .unwrap()
        .with_surface_points(points)
        .unwrap();
    let out = bake.run(&tracer).unwrap();
    let s = out.surface.as_ref().unwrap();
    assert_eq!(s.glossy_channels, 1);
    let g = s.glossy.as_ref().unwrap();
    assert_eq!(g.len(), 2 * 16);
    let a: f64 = 0.25;
    let omega = 4.0 * (a * a / (a * a + h * h)).asin();
    let want = (2.0 * std::f64::consts::PI - omega) / (4.0 * std::f64::consts::PI);
    // 4096 uniform samples: the plain Monte Carlo sigma would be ~3.5e-3; scrambled Sobol is
    // well below it. 1e-2 bounds both.
    assert!(
        (f64::from(g[0]) - want).abs() < 1e-2,
        "M00 {} vs {want}",
        g[0]
    );
    // Unoccluded hemisphere about +z, 2 bands: M00 = 1/2, M11 = M33 = 1/2 (y1±1 ∝ x, y:
    // symmetric halves), M22 = 1/2, M02 = ∫_H y00 y10 = sqrt(3)/4.
    let m = &g[16..32];
    let (far, corner) = (f64::from(m[0]), 0.5);
    assert!((far - corner).abs() < 1e-2, "M00 far {far}");
    assert!(
        (f64::from(m[2]) - 3f64.sqrt() / 4.0).abs() < 1e-2,
        "M02 {}",
        m[2]
    );
}
