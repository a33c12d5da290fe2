//! Ray tracing for the bake: the [`Tracer`] trait every backend implements (obvhs here, Embree in
//! `prt-embree`), the triangle validation they share and the offset ray origins rays leave a
//! surface from.
//!
//! Conventions:
//! - Geometry is f32 (as both backends store it); the SH math stays f64.
//! - Triangle ids in a [`Hit`] index the *input* index array, whatever the backend reorders.
//! - Barycentrics `(u, v)`: the hit point is `(1-u-v) p0 + u p1 + v p2` for triangle `[i0, i1, i2]`.
//! - A ray covers `t` in `[tmin, tmax]` along `dir` (not necessarily unit length); a negative
//!   `tmin` counts as 0. Rays with a non-finite origin or direction, a zero direction, a NaN bound
//!   or an empty interval miss everything.
//! - Hits on shared edges and vertices are never lost (watertight test, [`watertight`]); when two
//!   triangles are hit at the same `t` the smaller id is reported.
//! - Degenerate and invalid triangles are dropped at build time by the same rule in every backend
//!   ([`validation`]) and counted in the [`BuildReport`].
//! - Rays leaving a surface should start at an offset origin:
//!   [`ray_offset::spawn_ray_from_triangle`] (scaled to the triangle, robust for any triangle
//!   size) or [`ray_offset::spawn_ray`] (Waechter & Binder, scaled to `|p|` only).
//!
//! Modules: [`validation`] (which triangles a build keeps, geometric normals), [`ray_offset`]
//! (hit points, origin offsets, spawned rays), [`watertight`] (the ray/triangle kernel),
//! [`obvhs`] (the CWBVH backend, with packet traversal for batches from one origin), [`brute`]
//! (the reference: every triangle, behind exact box culling only).

use glam::Vec3;

pub mod brute;
pub mod obvhs;
pub mod ray_offset;
pub mod validation;
pub mod watertight;

pub use self::brute::BruteForceTracer;
pub use self::obvhs::ObvhsTracer;

/// A ray segment `origin + t dir`, `t ∈ [tmin, tmax]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub dir: Vec3,
    pub tmin: f32,
    pub tmax: f32,
}

impl Ray {
    /// A ray from `origin` along `dir` with `tmin = 0`, `tmax = +inf`.
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Ray {
            origin,
            dir,
            tmin: 0.0,
            tmax: f32::INFINITY,
        }
    }
}

/// The closest hit of a ray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Index of the triangle in the input index array.
    pub tri: u32,
    /// Ray parameter of the hit.
    pub t: f32,
    /// Barycentric weight of the triangle's second vertex.
    pub u: f32,
    /// Barycentric weight of the triangle's third vertex.
    pub v: f32,
}

/// Input triangles: shared vertex positions and index triples.
#[derive(Debug, Clone, Copy)]
pub struct Triangles<'a> {
    pub positions: &'a [[f32; 3]],
    pub indices: &'a [[u32; 3]],
}

/// What a tracer build kept and dropped. Dropped triangles are never hit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BuildReport {
    /// Triangles in the acceleration structure.
    pub triangles: usize,
    /// Zero-area (including repeated-vertex) triangles dropped.
    pub dropped_degenerate: usize,
    /// Triangles with a non-finite vertex or an out-of-range index dropped.
    pub dropped_invalid: usize,
}

/// Errors building a tracer.
#[derive(Debug, thiserror::Error)]
pub enum TracerError {
    #[error("tracer {backend}: {message}")]
    Backend {
        backend: &'static str,
        message: String,
    },
}

/// A ray-tracing backend. Built once from triangles, then queried from many threads.
pub trait Tracer: Send + Sync {
    /// Backend name as the CLI spells it (`obvhs`, `embree`).
    fn name(&self) -> &'static str;

    /// What the build kept and dropped.
    fn build_report(&self) -> BuildReport;

    /// Closest hit along the ray, if any.
    fn intersect(&self, ray: &Ray) -> Option<Hit>;

    /// True if anything is hit in `[tmin, tmax]`.
    fn occluded(&self, ray: &Ray) -> bool;

    /// Closest hits of a batch (`out.len() == rays.len()`). Backends override this where packets
    /// or streams pay; an override must give every ray the answer [`Tracer::intersect`] gives it.
    /// The bake passes one point's rays per call (one origin, a hemisphere of directions).
    fn intersect_batch(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        intersect_each(self, rays, out);
    }

    /// Occlusion of a batch (`out.len() == rays.len()`).
    fn occluded_batch(&self, rays: &[Ray], out: &mut [bool]) {
        occluded_each(self, rays, out);
    }
}

/// [`Tracer::intersect_batch`] ray by ray (the trait's default, and a backend's path for batches
/// it does not group).
pub fn intersect_each<T: Tracer + ?Sized>(t: &T, rays: &[Ray], out: &mut [Option<Hit>]) {
    assert_eq!(
        rays.len(),
        out.len(),
        "intersect_batch: rays and out differ in length"
    );
    for (r, o) in rays.iter().zip(out.iter_mut()) {
        *o = t.intersect(r);
    }
}

/// [`Tracer::occluded_batch`] ray by ray (see [`intersect_each`]).
pub fn occluded_each<T: Tracer + ?Sized>(t: &T, rays: &[Ray], out: &mut [bool]) {
    assert_eq!(
        rays.len(),
        out.len(),
        "occluded_batch: rays and out differ in length"
    );
    for (r, o) in rays.iter().zip(out.iter_mut()) {
        *o = t.occluded(r);
    }
}
