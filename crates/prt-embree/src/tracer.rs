//! [`Tracer`] on Embree.
//!
//! Over 600 lines because of its unit tests (about 190 lines, next to the batch and packet code
//! they exercise); the tracer itself is about 450.

use crate::denormals::FlushDenormals;
use crate::device::{Device, EmbreeError};
use crate::kernel::Kernel;
use crate::scene::{BuildQuality, Scene, TriangleGeometry};
use embree3_sys as sys;
use prt_core::tracer::validation::validate_triangles;
use prt_core::tracer::watertight::is_traceable;
use prt_core::tracer::{BuildReport, Hit, Ray, Tracer, TracerError, Triangles};
use std::time::{Duration, Instant};

/// How [`EmbreeTracer`]'s batch calls reach Embree.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BatchMode {
    /// One `rtcIntersect1`/`rtcOccluded1` per ray. The default: measured fastest on both the
    /// bake-like occlusion rays (32 cosine rays per origin) and incoherent closest-hit rays
    /// (figures in docs/tracer-compare, from `examples/compare.rs`).
    #[default]
    Single,
    /// `rtcIntersect1M`/`rtcOccluded1M` over chunks of `STREAM_CHUNK` (64) rays, flagged coherent
    /// (the bake's batches share an origin): Embree repacks them into SIMD packets.
    Stream,
    /// `rtcOccluded8` packets (closest hits use the stream path).
    Packet8,
    /// `rtcOccluded16` packets (closest hits use the stream path).
    Packet16,
}

/// Rays per `rtc*1M` call: bounded so the ray structs live on the stack (64 x 80 bytes).
pub const STREAM_CHUNK: usize = 64;

/// The Embree backend: one robust scene of the valid input triangles, traced by a [`Kernel`]
/// (default: prt-core's watertight test in user-geometry callbacks).
pub struct EmbreeTracer {
    /// `None` when no triangle survived validation (Embree is not asked to build an empty scene).
    scene: Option<Scene>,
    /// Input triangle id of Embree primitive `k`.
    ids: Vec<u32>,
    report: BuildReport,
    build_time: Duration,
    mode: BatchMode,
    kernel: Kernel,
}

impl std::fmt::Debug for EmbreeTracer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EmbreeTracer")
            .field("report", &self.report)
            .field("mode", &self.mode)
            .field("kernel", &self.kernel)
            .finish_non_exhaustive()
    }
}

fn tracer_error(e: EmbreeError) -> TracerError {
    TracerError::Backend {
        backend: "embree",
        message: e.to_string(),
    }
}

/// The Embree ray of a traceable `ray`: `tnear = max(tmin, 0)`, all-ones mask.
///
/// Written as three 16-byte stores: Embree reads the ray back with 16-byte loads
/// (`org`+`tnear`, `dir`+`time`, `tfar`..`flags`), and a wide load from several narrower stores
/// cannot be store-forwarded (a stall of ~10+ cycles per load on x86). Field by field, that
/// cost a measurable share of `rtcOccluded1` throughput; with these stores the conversion is
/// within noise of copying pre-built rays (`examples/compare.rs`, "Tracer/raw").
#[inline(always)]
fn rtc_ray(ray: &Ray) -> sys::RTCRay {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_castsi128_ps, _mm_setr_epi32, _mm_setr_ps, _mm_store_ps};
        let (o, d) = (ray.origin, ray.dir);
        let mut r = std::mem::MaybeUninit::<sys::RTCRay>::uninit();
        let p = r.as_mut_ptr() as *mut f32;
        // SAFETY: RTCRay is 12 four-byte fields (48 bytes), 16-byte aligned by its type, so the
        // three aligned 16-byte stores at offsets 0, 16, 32 initialise all of it, in field order:
        // org_x, org_y, org_z, tnear | dir_x, dir_y, dir_z, time | tfar, mask, id, flags. Every
        // bit pattern is a valid f32/u32. SSE2 is part of the x86_64 baseline.
        unsafe {
            _mm_store_ps(p, _mm_setr_ps(o.x, o.y, o.z, ray.tmin.max(0.0)));
            _mm_store_ps(p.add(4), _mm_setr_ps(d.x, d.y, d.z, 0.0));
            _mm_store_ps(
                p.add(8),
                _mm_castsi128_ps(_mm_setr_epi32(ray.tmax.to_bits() as i32, -1, 0, 0)),
            );
            r.assume_init()
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    sys::RTCRay {
        org_x: ray.origin.x,
        org_y: ray.origin.y,
        org_z: ray.origin.z,
        tnear: ray.tmin.max(0.0),
        dir_x: ray.dir.x,
        dir_y: ray.dir.y,
        dir_z: ray.dir.z,
        time: 0.0,
        tfar: ray.tmax,
        mask: u32::MAX,
        id: 0,
        flags: 0,
    }
}

/// An inactive ray for stream slots of untraceable rays: `tnear > tfar` is skipped by Embree,
/// and `tfar` stays finite (so an occlusion test reads "not hit").
const INACTIVE: sys::RTCRay = sys::RTCRay {
    org_x: 0.0,
    org_y: 0.0,
    org_z: 0.0,
    tnear: 1.0,
    dir_x: 0.0,
    dir_y: 0.0,
    dir_z: 1.0,
    time: 0.0,
    tfar: 0.0,
    mask: 0,
    id: 0,
    flags: 0,
};

fn empty_hit() -> sys::RTCHit {
    sys::RTCHit {
        geomID: sys::RTC_INVALID_GEOMETRY_ID,
        primID: sys::RTC_INVALID_GEOMETRY_ID,
        instID: [sys::RTC_INVALID_GEOMETRY_ID; sys::RTC_MAX_INSTANCE_LEVEL_COUNT as usize],
        ..Default::default()
    }
}

impl EmbreeTracer {
    /// Validates the triangles (prt-core's rule) and builds a robust Embree scene of medium
    /// quality with the watertight kernel on a new default device.
    pub fn build(tris: Triangles) -> Result<Self, TracerError> {
        Self::build_kernel(tris, Kernel::default())
    }

    /// As [`EmbreeTracer::build`] with the given kernel.
    pub fn build_kernel(tris: Triangles, kernel: Kernel) -> Result<Self, TracerError> {
        let device = Device::new().map_err(tracer_error)?;
        Self::build_with(&device, tris, BuildQuality::Medium, kernel)
    }

    /// As [`EmbreeTracer::build`] on `device` with the given build quality and kernel.
    pub fn build_with(
        device: &Device,
        tris: Triangles,
        quality: BuildQuality,
        kernel: Kernel,
    ) -> Result<Self, TracerError> {
        let start = Instant::now();
        let _mode = FlushDenormals::enter();
        let (valid, report) = validate_triangles(&tris);
        if valid.is_empty() {
            return Ok(EmbreeTracer {
                scene: None,
                ids: Vec::new(),
                report,
                build_time: start.elapsed(),
                mode: BatchMode::default(),
                kernel,
            });
        }
        // Compact the vertices to those valid triangles use: unreferenced (possibly non-finite)
        // vertices never reach Embree.
        let mut remap = vec![u32::MAX; tris.positions.len()];
        let mut positions = Vec::new();
        let indices: Vec<[u32; 3]> = valid
            .iter()
            .map(|&t| {
                tris.indices[t as usize].map(|v| {
                    let r = &mut remap[v as usize];
                    if *r == u32::MAX {
                        *r = positions.len() as u32;
                        positions.push(tris.positions[v as usize]);
                    }
                    *r
                })
            })
            .collect();
        let geom = TriangleGeometry::new(device, &positions, indices, quality, kernel)
            .map_err(tracer_error)?;
        let scene = Scene::build(device, vec![geom], quality).map_err(tracer_error)?;
        Ok(EmbreeTracer {
            scene: Some(scene),
            ids: valid,
            report,
            build_time: start.elapsed(),
            mode: BatchMode::default(),
            kernel,
        })
    }

    /// The ray/triangle kernel.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Wall time of the build (validation, buffers, BVH).
    pub fn build_time(&self) -> Duration {
        self.build_time
    }

    /// How batch calls are traced.
    pub fn batch_mode(&self) -> BatchMode {
        self.mode
    }

    /// Sets how batch calls are traced (results do not depend on it).
    pub fn set_batch_mode(&mut self, mode: BatchMode) {
        self.mode = mode;
    }

    /// The committed scene handle, for raw-API harnesses (null for an empty scene). Valid while
    /// `self` lives; Embree queries on it are thread-safe. Both kernels answer raw
    /// `rtcIntersect*`/`rtcOccluded*` calls with any context; a hit's `Ng` is the unnormalised
    /// geometric normal, except that [`Kernel::Embree`]'s tie filter keeps the hit's `t` in `Ng_x`.
    pub fn raw_scene(&self) -> sys::RTCScene {
        self.scene
            .as_ref()
            .map_or(std::ptr::null_mut(), |s| s.raw())
    }

    #[inline]
    fn hit_of(&self, rh: &sys::RTCRayHit) -> Option<Hit> {
        (rh.hit.geomID != sys::RTC_INVALID_GEOMETRY_ID).then(|| Hit {
            tri: self.ids[rh.hit.primID as usize],
            t: rh.ray.tfar,
            u: rh.hit.u,
            v: rh.hit.v,
        })
    }

    /// One `rtcIntersect1`: the per-ray work of the single-ray paths (inside a [`FlushDenormals`]
    /// scope).
    #[inline(always)]
    fn intersect1(
        &self,
        scene: &Scene,
        ctx: &mut sys::RTCIntersectContext,
        ray: &Ray,
    ) -> Option<Hit> {
        if !is_traceable(ray) {
            return None;
        }
        let mut rh = sys::RTCRayHit {
            ray: rtc_ray(ray),
            hit: empty_hit(),
        };
        // SAFETY: the scene is committed and alive (`scene` borrows it); `ctx` and `rh` are live,
        // initialised values (RTCRayHit carries its 16-byte alignment).
        unsafe { sys::rtcIntersect1(scene.raw(), ctx, &mut rh) };
        self.hit_of(&rh)
    }

    fn intersect_stream(&self, scene: &Scene, rays: &[Ray], out: &mut [Option<Hit>]) {
        let mut ctx = sys::rtc_intersect_context();
        ctx.flags = sys::RTCIntersectContextFlags::RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        let mut buf = [sys::RTCRayHit {
            ray: INACTIVE,
            hit: empty_hit(),
        }; STREAM_CHUNK];
        for (rc, oc) in rays.chunks(STREAM_CHUNK).zip(out.chunks_mut(STREAM_CHUNK)) {
            for (b, r) in buf.iter_mut().zip(rc) {
                b.ray = if is_traceable(r) {
                    rtc_ray(r)
                } else {
                    INACTIVE
                };
                b.hit = empty_hit();
            }
            // SAFETY: the scene is committed and alive (`scene` borrows it); `buf` holds `rc.len()`
            // initialised, 16-byte-aligned RTCRayHit values at stride 80 = size_of::<RTCRayHit>().
            unsafe {
                sys::rtcIntersect1M(
                    scene.raw(),
                    &mut ctx,
                    buf.as_mut_ptr(),
                    rc.len() as u32,
                    std::mem::size_of::<sys::RTCRayHit>(),
                )
            };
            for (o, b) in oc.iter_mut().zip(&buf) {
                *o = self.hit_of(b);
            }
        }
    }

    fn occluded_stream(&self, scene: &Scene, rays: &[Ray], out: &mut [bool]) {
        let mut ctx = sys::rtc_intersect_context();
        ctx.flags = sys::RTCIntersectContextFlags::RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        let mut buf = [INACTIVE; STREAM_CHUNK];
        for (rc, oc) in rays.chunks(STREAM_CHUNK).zip(out.chunks_mut(STREAM_CHUNK)) {
            for (b, r) in buf.iter_mut().zip(rc) {
                *b = if is_traceable(r) {
                    rtc_ray(r)
                } else {
                    INACTIVE
                };
            }
            // SAFETY: as in intersect_stream, with RTCRay (48 bytes, 16-byte aligned).
            unsafe {
                sys::rtcOccluded1M(
                    scene.raw(),
                    &mut ctx,
                    buf.as_mut_ptr(),
                    rc.len() as u32,
                    std::mem::size_of::<sys::RTCRay>(),
                )
            };
            for (o, b) in oc.iter_mut().zip(&buf) {
                *o = b.tfar == f32::NEG_INFINITY;
            }
        }
    }
}

/// One `rtcOccluded1`: the per-ray work of the single-ray paths (inside a [`FlushDenormals`]
/// scope).
#[inline(always)]
fn occluded1(scene: &Scene, ctx: &mut sys::RTCIntersectContext, ray: &Ray) -> bool {
    if !is_traceable(ray) {
        return false;
    }
    let mut r = rtc_ray(ray);
    // SAFETY: as in `intersect1`, with an RTCRay.
    unsafe { sys::rtcOccluded1(scene.raw(), ctx, &mut r) };
    // Embree marks an occluded ray by tfar = -inf.
    r.tfar == f32::NEG_INFINITY
}

/// A packet's valid mask, aligned for the widest packet.
#[repr(C, align(64))]
struct ValidMask([i32; 16]);

/// The batch's ray indices grouped by direction octant (stable within one), so that a packet's
/// rays share their octant (as obvhs's packets do): Embree's packet traversal then orders every
/// lane's children alike.
fn octant_order(rays: &[Ray]) -> Vec<u32> {
    let oct = |r: &Ray| {
        let d = r.dir + glam::Vec3::ZERO;
        (u8::from(d.x < 0.0) << 2) | (u8::from(d.y < 0.0) << 1) | u8::from(d.z < 0.0)
    };
    let mut order: Vec<u32> = (0..rays.len() as u32).collect();
    order.sort_by_key(|&i| oct(&rays[i as usize]));
    order
}

/// `rtcOccludedN` over a batch, packet by packet in octant order ([`octant_order`]): `$n` lanes of
/// `$ty`, lanes beyond the batch or holding untraceable rays masked off in `valid`.
macro_rules! occluded_packets {
    ($name:ident, $ty:ty, $n:expr, $call:path) => {
        fn $name(scene: &Scene, rays: &[Ray], out: &mut [bool]) {
            let mut ctx = sys::rtc_intersect_context();
            ctx.flags = sys::RTCIntersectContextFlags::RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
            for ic in octant_order(rays).chunks($n) {
                let mut p = <$ty>::default();
                // Embree reads the mask with aligned SIMD loads: 32 bytes for 8 lanes, 64 for 16.
                let mut valid = ValidMask([0i32; 16]);
                let valid = &mut valid.0[..$n];
                for (k, r) in ic.iter().map(|&i| &rays[i as usize]).enumerate() {
                    if !is_traceable(r) {
                        continue;
                    }
                    valid[k] = -1;
                    let q = rtc_ray(r);
                    p.org_x[k] = q.org_x;
                    p.org_y[k] = q.org_y;
                    p.org_z[k] = q.org_z;
                    p.tnear[k] = q.tnear;
                    p.dir_x[k] = q.dir_x;
                    p.dir_y[k] = q.dir_y;
                    p.dir_z[k] = q.dir_z;
                    p.tfar[k] = q.tfar;
                    p.mask[k] = u32::MAX;
                }
                // SAFETY: the scene is committed and alive; `valid` has $n ints, 64-byte aligned,
                // and `p` is a packet of $n lanes with the alignment its type carries (32 or 64).
                unsafe { $call(valid.as_ptr(), scene.raw(), &mut ctx, &mut p) };
                for (k, &i) in ic.iter().enumerate() {
                    out[i as usize] = valid[k] != 0 && p.tfar[k] == f32::NEG_INFINITY;
                }
            }
        }
    };
}
occluded_packets!(occluded8, sys::RTCRay8, 8, sys::rtcOccluded8);
occluded_packets!(occluded16, sys::RTCRay16, 16, sys::rtcOccluded16);

impl Tracer for EmbreeTracer {
    fn name(&self) -> &'static str {
        // The CLI's `--tracer` value, so that reports say which kernel ran.
        match self.kernel {
            Kernel::Watertight => "embree",
            Kernel::Embree => "embree-triangles",
        }
    }

    fn build_report(&self) -> BuildReport {
        self.report
    }

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let scene = self.scene.as_ref()?;
        let _mode = FlushDenormals::enter();
        self.intersect1(scene, &mut sys::rtc_intersect_context(), ray)
    }

    fn occluded(&self, ray: &Ray) -> bool {
        let Some(scene) = self.scene.as_ref() else {
            return false;
        };
        let _mode = FlushDenormals::enter();
        occluded1(scene, &mut sys::rtc_intersect_context(), ray)
    }

    fn intersect_batch(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        assert_eq!(
            rays.len(),
            out.len(),
            "intersect_batch: rays and out differ in length"
        );
        let Some(scene) = self.scene.as_ref() else {
            out.fill(None);
            return;
        };
        let _mode = FlushDenormals::enter();
        match self.mode {
            BatchMode::Single => {
                // One context and one FTZ/DAZ scope per batch, not per ray.
                let mut ctx = sys::rtc_intersect_context();
                for (r, o) in rays.iter().zip(out.iter_mut()) {
                    *o = self.intersect1(scene, &mut ctx, r);
                }
            }
            _ => self.intersect_stream(scene, rays, out),
        }
    }

    fn occluded_batch(&self, rays: &[Ray], out: &mut [bool]) {
        assert_eq!(
            rays.len(),
            out.len(),
            "occluded_batch: rays and out differ in length"
        );
        let Some(scene) = self.scene.as_ref() else {
            out.fill(false);
            return;
        };
        let _mode = FlushDenormals::enter();
        match self.mode {
            BatchMode::Single => {
                let mut ctx = sys::rtc_intersect_context();
                for (r, o) in rays.iter().zip(out.iter_mut()) {
                    *o = occluded1(scene, &mut ctx, r);
                }
            }
            BatchMode::Stream => self.occluded_stream(scene, rays, out),
            BatchMode::Packet8 => occluded8(scene, rays, out),
            BatchMode::Packet16 => occluded16(scene, rays, out),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn quad() -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
        (
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            vec![[0, 1, 2], [0, 2, 3]],
        )
    }

    #[test]
    fn single_triangle_ids_barycentrics_and_bounds() {
        let (p, i) = quad();
        let t = EmbreeTracer::build(Triangles {
            positions: &p,
            indices: &i[1..],
        })
        .unwrap();
        // (0.25, 0.75) in triangle [0, 2, 3]: weights of vertices 2 and 3 are u = 0.25, v = 0.5.
        let r = Ray::new(Vec3::new(0.25, 0.75, 2.0), -Vec3::Z);
        let h = t.intersect(&r).unwrap();
        assert_eq!((h.tri, h.t, h.u, h.v), (0, 2.0, 0.25, 0.5));
        assert!(t.occluded(&r));
        // Closed interval: tmax exactly at the hit still hits; just short misses.
        for (tmax, hit) in [(2.0, true), (2.0f32.next_down(), false)] {
            let r = Ray { tmax, ..r };
            assert_eq!(t.intersect(&r).is_some(), hit, "tmax {tmax}");
            assert_eq!(t.occluded(&r), hit, "tmax {tmax}");
        }
        // Negative tmin counts as 0; NaN/inf inputs and empty intervals miss.
        let behind = Ray {
            origin: Vec3::new(0.25, 0.75, -1.0),
            tmin: -5.0,
            ..r
        };
        assert!(t.intersect(&behind).is_none() && !t.occluded(&behind));
        for bad in [
            Ray {
                origin: Vec3::new(f32::NAN, 0.75, 2.0),
                ..r
            },
            Ray {
                dir: Vec3::new(0.0, f32::INFINITY, -1.0),
                ..r
            },
            Ray {
                dir: Vec3::ZERO,
                ..r
            },
            Ray {
                tmin: 3.0,
                tmax: 2.5,
                ..r
            },
            Ray {
                tmax: f32::NAN,
                ..r
            },
        ] {
            assert!(t.intersect(&bad).is_none() && !t.occluded(&bad), "{bad:?}");
            let mut o = [true; 1];
            let mut h = [Some(Hit {
                tri: 9,
                t: 0.0,
                u: 0.0,
                v: 0.0,
            })];
            for m in [BatchMode::Stream, BatchMode::Packet8, BatchMode::Packet16] {
                let mut tt = EmbreeTracer::build(Triangles {
                    positions: &p,
                    indices: &i,
                })
                .unwrap();
                tt.set_batch_mode(m);
                tt.occluded_batch(&[bad], &mut o);
                tt.intersect_batch(&[bad], &mut h);
                assert!(!o[0] && h[0].is_none(), "{m:?} {bad:?}");
            }
        }
    }

    #[test]
    fn ids_map_back_through_dropped_triangles() {
        // Triangle 0 degenerate, 1 has a NaN vertex, 2 is the real one.
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [f32::NAN, 0.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let i = vec![[0, 1, 1], [0, 2, 3], [0, 1, 3]];
        let t = EmbreeTracer::build(Triangles {
            positions: &p,
            indices: &i,
        })
        .unwrap();
        assert_eq!(
            t.build_report(),
            BuildReport {
                triangles: 1,
                dropped_degenerate: 1,
                dropped_invalid: 1
            }
        );
        let h = t
            .intersect(&Ray::new(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z))
            .unwrap();
        assert_eq!(h.tri, 2);
        let empty = EmbreeTracer::build(Triangles {
            positions: &p,
            indices: &i[..2],
        })
        .unwrap();
        assert!(empty
            .intersect(&Ray::new(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z))
            .is_none());
    }

    #[test]
    fn rtc_ray_fills_every_field() {
        let r = Ray {
            origin: Vec3::new(1.0, -2.0, 3.5),
            dir: Vec3::new(-0.0, 0.25, -7.0),
            tmin: -1.0,
            tmax: 9.5,
        };
        let q = rtc_ray(&r);
        assert_eq!(
            (
                q.org_x,
                q.org_y,
                q.org_z,
                q.tnear,
                q.dir_x.to_bits(),
                q.dir_y,
                q.dir_z,
                q.time
            ),
            (1.0, -2.0, 3.5, 0.0, (-0.0f32).to_bits(), 0.25, -7.0, 0.0)
        );
        assert_eq!((q.tfar, q.mask, q.id, q.flags), (9.5, u32::MAX, 0, 0));
        let q = rtc_ray(&Ray {
            tmin: 0.5,
            tmax: f32::INFINITY,
            ..r
        });
        assert_eq!((q.tnear, q.tfar), (0.5, f32::INFINITY));
    }

    #[test]
    fn queries_leave_the_callers_mxcsr_unchanged() {
        use crate::denormals::{mxcsr, MXCSR_DAZ, MXCSR_FTZ};
        std::thread::spawn(|| {
            let before = mxcsr();
            assert_eq!(
                before & (MXCSR_FTZ | MXCSR_DAZ),
                0,
                "a fresh thread starts IEEE"
            );
            let (p, i) = quad();
            let t = EmbreeTracer::build(Triangles {
                positions: &p,
                indices: &i,
            })
            .unwrap();
            let r = Ray::new(Vec3::new(0.25, 0.75, 2.0), -Vec3::Z);
            assert!(t.intersect(&r).is_some() && t.occluded(&r));
            let (mut h, mut o) = ([None; 2], [false; 2]);
            t.intersect_batch(&[r, r], &mut h);
            t.occluded_batch(&[r, r], &mut o);
            assert_eq!(mxcsr(), before);
        })
        .join()
        .unwrap();
    }

    #[test]
    fn is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<EmbreeTracer>();
        check::<Scene>();
        check::<Device>();
    }
}
