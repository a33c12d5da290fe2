//! The reported error point by point, where light arrives through a keyhole: the inside of a
//! sphere with a small polar opening (0.36% of its area, albedo 0.995, 1 band, uniform white
//! light), where at 256 samples about one sample per point leaves through the opening. A
//! per-point replicate estimate reports almost no noise where no sample left, though the error
//! there is the largest: the pooled estimate (`bake/estimate/pooling.rs`) must not.
//!
//! Oracles (closed forms on the sphere; `analytic_scenes`):
//! - Diffuse, interreflected: inside a sphere the form factor from any point to a wall area `dA`
//!   is `dA / 4πR²`, so with `f_x` the form factor from `x` to the rim polygon and `f` its mean
//!   over the wall, `B(x) = ρ f_x + ρ (1 - f) B̄` with `B̄ = ρ f / (1 - ρ (1 - f))`; exact for
//!   the mesh's vertices, which lie on the sphere (gather refinement off: the oracle is the
//!   mesh's own discrete system).
//! - Glossy, shadowed: `M00 = Ω_x / 4π`, `Ω_x` the solid angle of the rim polygon from `x`.
//!
//! Asserted: twice the reported 1σ error covers the measured error at ≥ 90% of the points (a
//! Gaussian estimate covers 95%; the replicate estimate alone covered 62% of the vertices), and
//! the reported RMS is within 1.5x of the measured RMS either way.

use glam::DVec3;
use prt_core::bake::analytic_scenes::{open_sphere, open_sphere_escape, polygon_form_factor};
use prt_core::bake::*;
use prt_core::tracer::ObvhsTracer;

const SQRT_4PI: f64 = 3.544_907_701_811_032;
const RHO: f64 = 0.995;
const SAMPLES: usize = 256;

/// The cavity: 100 x 52 segments with the first 2 rings open (the opening's area fraction is
/// `(1 - cos(2π/52))/2 = 0.365%`, about one escaping sample in 256 per point).
fn cavity() -> BakeMesh {
    open_sphere(100, 52, 2, RHO).0
}

fn settings(transfer: TransferKind, glossy: bool) -> BakeSettings {
    BakeSettings {
        bands: 1,
        kind: transfer,
        glossy,
        samples: SampleCount::Fixed(SAMPLES),
        refine: RefineSettings {
            enabled: false,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The rim polygon (the highest ring), counter-clockwise about +z.
fn rim(mesh: &BakeMesh) -> (Vec<[f64; 3]>, f32) {
    let pos = mesh.positions();
    let rim_z = pos.iter().map(|p| p[2]).fold(f32::MIN, f32::max);
    let mut rim: Vec<[f64; 3]> = pos
        .iter()
        .filter(|p| p[2] == rim_z)
        .map(|p| p.map(f64::from))
        .collect();
    rim.sort_by(|a, b| a[1].atan2(a[0]).total_cmp(&b[1].atan2(b[0])));
    (rim, rim_z)
}

/// Coverage at 2σ and the reported-to-measured RMS ratio of `(measured, reported)` pairs.
fn coverage(pairs: &[(f64, f64)]) -> (f64, f64) {
    let covered = pairs.iter().filter(|(m, r)| *m <= 2.0 * r).count();
    let rms = |f: fn(&(f64, f64)) -> f64| {
        (pairs.iter().map(|p| f(p).powi(2)).sum::<f64>() / pairs.len() as f64).sqrt()
    };
    (
        covered as f64 / pairs.len() as f64,
        rms(|p| p.1) / rms(|p| p.0),
    )
}

fn assert_honest(what: &str, pairs: &[(f64, f64)]) {
    let (cov, ratio) = coverage(pairs);
    println!(
        "{what}: {} points, coverage at 2σ {:.1}%, reported/measured RMS {ratio:.2}",
        pairs.len(),
        100.0 * cov
    );
    assert!(cov >= 0.90, "{what}: coverage {cov}");
    assert!((1.0 / 1.5..=1.5).contains(&ratio), "{what}: ratio {ratio}");
}

/// The wall's exact radiance at a point of escape fraction `fx`, given the mean `fbar`.
fn wall_radiance(fx: f64, fbar: f64) -> f64 {
    let wall = RHO * fbar / (1.0 - RHO * (1.0 - fbar));
    RHO * fx + RHO * (1.0 - fbar) * wall
}

#[test]
fn vertices_report_their_error_where_light_leaves_through_a_keyhole() {
    let mesh = cavity();
    let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
    let out = Bake::new(&mesh, settings(TransferKind::Interreflected, false))
        .and_then(|b| b.run(&tracer))
        .unwrap();
    let (f, area) = open_sphere_escape(&mesh, &out.points);
    let fbar = f.iter().zip(&area).map(|(a, w)| a * w).sum::<f64>() / area.iter().sum::<f64>();
    let light = [[SQRT_4PI; 3]];
    let pairs: Vec<(f64, f64)> = (0..out.points.len())
        .map(|p| {
            let got = out.exit_radiance_rgb(p, &light)[0];
            let measured = (got - wall_radiance(f[p], fbar)).abs();
            (measured, out.exit_radiance_error(p, &light)[0])
        })
        .collect();
    assert_honest("vertices, interreflected", &pairs);
}

#[test]
fn texels_report_their_error_where_light_leaves_through_a_keyhole() {
    let mesh = cavity();
    let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
    let (rim, rim_z) = rim(&mesh);
    // Surface points at the vertices of every triangle off the rim (corners: their position is
    // on the sphere, where the oracle is exact), one corner per triangle.
    let idx = mesh.indices();
    let pos = mesh.positions();
    let points: Vec<SurfacePoint> = (0..idx.len())
        .filter(|&t| idx[t].iter().all(|&v| pos[v as usize][2] < rim_z))
        .map(|t| {
            let mut bary = [0.0; 3];
            bary[t % 3] = 1.0;
            SurfacePoint {
                triangle: t as u32,
                bary,
                albedo: None,
            }
        })
        .collect();
    let out = Bake::new(&mesh, settings(TransferKind::Interreflected, false))
        .and_then(|b| b.with_surface_points(points.clone()))
        .and_then(|b| b.run(&tracer))
        .unwrap();
    let (f, area) = open_sphere_escape(&mesh, &out.points);
    let fbar = f.iter().zip(&area).map(|(a, w)| a * w).sum::<f64>() / area.iter().sum::<f64>();
    let s = out.surface.as_ref().unwrap();
    let pairs: Vec<(f64, f64)> = points
        .iter()
        .enumerate()
        .map(|(i, sp)| {
            let v = idx[sp.triangle as usize][sp.bary.iter().position(|&b| b == 1.0).unwrap()];
            let x = pos[v as usize].map(f64::from);
            let n = (-DVec3::from_array(x)).normalize().to_array();
            let fx = polygon_form_factor(x, n, &rim).abs();
            let got = f64::from(s.transfer_of(i, 0)[0]) * SQRT_4PI;
            let measured = (got - wall_radiance(fx, fbar)).abs();
            (measured, s.transfer_error(i) * SQRT_4PI)
        })
        .collect();
    assert_honest("texels, interreflected", &pairs);
}

/// Solid angle of the convex polygon `verts` seen from `p` (a fan of triangles, each by Van
/// Oosterom and Strackee 1983: `tan(Ω/2) = |a·(b×c)| / (abc + (a·b)c + (a·c)b + (b·c)a)`).
fn polygon_solid_angle(p: [f64; 3], verts: &[[f64; 3]]) -> f64 {
    let p = DVec3::from_array(p);
    let v: Vec<DVec3> = verts.iter().map(|&q| DVec3::from_array(q) - p).collect();
    (1..v.len() - 1)
        .map(|i| {
            let (a, b, c) = (v[0], v[i], v[i + 1]);
            let (la, lb, lc) = (a.length(), b.length(), c.length());
            let num = a.dot(b.cross(c)).abs();
            let den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
            2.0 * num.atan2(den)
        })
        .sum()
}

#[test]
fn glossy_matrices_report_their_error_where_light_leaves_through_a_keyhole() {
    let mesh = cavity();
    let tracer = ObvhsTracer::build(mesh.triangles()).unwrap();
    let out = Bake::new(&mesh, settings(TransferKind::Shadowed, true))
        .and_then(|b| b.run(&tracer))
        .unwrap();
    let (rim, rim_z) = rim(&mesh);
    let (g, se) = (
        out.glossy.as_ref().unwrap(),
        out.glossy_stderr.as_ref().unwrap(),
    );
    let pos = mesh.positions();
    let pairs: Vec<(f64, f64)> = (0..out.points.len())
        .filter(|&p| pos[out.points.vertex[p] as usize][2] < rim_z)
        .map(|p| {
            let x = pos[out.points.vertex[p] as usize].map(f64::from);
            let exact = polygon_solid_angle(x, &rim) / (4.0 * std::f64::consts::PI);
            ((g.point(p)[0] - exact).abs(), se.point(p)[0])
        })
        .collect();
    assert_honest("vertices, shadowed glossy", &pairs);
}
