//! Bake accuracy on analytic scenes (closed-form oracles), through the brute-force tracer.

use prt_core::bake::scenes::{self, polygon_form_factor};
use prt_core::bake::transfer::{clamped_cosine_band, unshadowed};
use prt_core::bake::*;
use prt_core::sh::{eval_basis_f64, Evaluator64};
use prt_core::tracer::Tracer;
use std::f64::consts::PI;

/// Uniform incident radiance 1: only `c_00 = sqrt(4π)` (since `y_00 = 1/sqrt(4π)`).
fn uniform_light(bands: usize) -> Vec<f64> {
    let mut l = vec![0.0; bands * bands];
    l[0] = (4.0 * PI).sqrt();
    l
}

fn bake(mesh: &BakeMesh, settings: BakeSettings) -> BakeOutput {
    let tracer = BruteForceTracer::new(mesh.triangles());
    let b = Bake::new(mesh, settings).expect("settings are valid");
    b.run(&tracer).expect("bake runs")
}

/// Exact escape fraction of every point of `scenes::open_sphere`: the form factor to the rim
/// polygon (Lambert), or `(1 + n_z)/2` on the rim itself (everything above the rim plane).
fn open_sphere_oracle(mesh: &BakeMesh, pts: &BakePoints) -> (Vec<f64>, Vec<f64>) {
    let pos = mesh.positions();
    let rim_z = pos.iter().map(|p| p[2]).fold(f32::MIN, f32::max);
    let mut rim: Vec<[f64; 3]> = pos.iter().filter(|p| p[2] == rim_z).map(|p| p.map(|x| x as f64)).collect();
    rim.sort_by(|a, b| a[1].atan2(a[0]).partial_cmp(&b[1].atan2(b[0])).unwrap());
    // Vertex areas: a third of the adjacent triangle areas (the hit distribution over points).
    let mut area = vec![0.0; pos.len()];
    for t in mesh.indices() {
        let [a, b, c] = t.map(|i| glam::DVec3::from_array(pos[i as usize].map(|x| x as f64)));
        let ar = (b - a).cross(c - a).length() / 2.0;
        for &i in t {
            area[i as usize] += ar / 3.0;
        }
    }
    let mut f = Vec::new();
    let mut w = Vec::new();
    for p in 0..pts.len() {
        let v = pts.vertex[p] as usize;
        let n = pts.normal[p].unwrap().to_array();
        let x = pos[v].map(|x| x as f64);
        f.push(if pos[v][2] == rim_z { (1.0 + n[2]) / 2.0 } else { polygon_form_factor(x, n, &rim).abs() });
        w.push(area[v]);
    }
    (f, w)
}

#[test]
fn open_sphere_probe() {
    let t0 = std::time::Instant::now();
    let segs: usize = std::env::var("SEGS").map(|s| s.parse().unwrap()).unwrap_or(16);
    let rings: usize = std::env::var("RINGS").map(|s| s.parse().unwrap()).unwrap_or(16);
    let n: usize = std::env::var("N").map(|s| s.parse().unwrap()).unwrap_or(16384);
    let seed: u64 = std::env::var("SEED").map(|s| s.parse().unwrap()).unwrap_or(0);
    let rho = 0.99;
    let (mesh, f) = scenes::open_sphere(segs, rings, 1, rho);
    let settings = BakeSettings { bands: 1, samples: SampleCount::Fixed(n), seed, ..Default::default() };
    let out = bake(&mesh, settings);
    println!("{}", out.report);
    let b = |f: f64| rho * f / (1.0 - rho * (1.0 - f));
    let l = uniform_light(1);
    let (fi, wi) = open_sphere_oracle(&mesh, &out.points);
    let wsum: f64 = wi.iter().sum();
    let fbar = fi.iter().zip(&wi).map(|(a, b)| a * b).sum::<f64>() / wsum;
    let bbar = b(fbar);
    let vals: Vec<f64> = (0..out.points.len()).map(|p| out.exit_radiance(p, &l)[0]).collect();
    let mean = vals.iter().zip(&wi).map(|(a, b)| a * b).sum::<f64>() / wsum;
    let maxdev = (0..vals.len()).map(|p| (vals[p] - (rho * fi[p] + rho * (1.0 - fi[p]) * bbar)).abs()).fold(0.0, f64::max);
    let sig = (out.stderr.iter().map(|x| x * x).sum::<f64>()).sqrt() / out.points.len() as f64 * (4.0 * PI).sqrt() / rho;
    println!("f_cap {f} b_cap {} fbar {fbar} bbar {bbar} mean {mean} err {} maxdev {maxdev} sigma_vbar {sig} sigma_B {} time {:?}", b(f), mean - bbar, sig * rho * (1.0 - rho) / (1.0 - rho + rho * fbar).powi(2), t0.elapsed());
}
