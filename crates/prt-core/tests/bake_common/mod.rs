//! Helpers shared by the bake test files: the tracer they use, uniform light, one-call bakes.
#![allow(dead_code)] // each test file uses its own subset

use prt_core::bake::{Bake, BakeMesh, BakeOutput, BakeSettings};
use prt_core::tracer::{ObvhsTracer, Tracer};

/// The single place to switch backends.
pub fn tracer(mesh: &BakeMesh) -> Box<dyn Tracer> {
    Box::new(ObvhsTracer::build(mesh.triangles()).expect("BVH builds"))
}

pub const SQRT_4PI: f64 = 3.5449077018110318;

/// Uniform incident radiance 1: only `c_00 = sqrt(4π)` (since `y_00 = 1/sqrt(4π)`).
pub fn uniform_light(bands: usize) -> Vec<f64> {
    let mut l = vec![0.0; bands * bands];
    l[0] = SQRT_4PI;
    l
}

pub fn bake(mesh: &BakeMesh, settings: BakeSettings) -> BakeOutput {
    bake_with(tracer(mesh).as_ref(), mesh, settings)
}

pub fn bake_with(tr: &dyn Tracer, mesh: &BakeMesh, settings: BakeSettings) -> BakeOutput {
    let b = Bake::new(mesh, settings).expect("settings are valid");
    b.run(tr).expect("bake runs")
}
