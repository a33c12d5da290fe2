//! The two ray/triangle kernels an Embree scene can run, and the callbacks behind them.
//!
//! - [`Kernel::Watertight`] (default): the triangles are an Embree *user geometry*. Embree builds
//!   and traverses its BVH over our per-triangle bounds; its intersect/occluded callbacks run
//!   prt-core's watertight test ([`prt_core::tracer::watertight`], Woop, Benthin & Wald 2013), the
//!   kernel obvhs and the brute-force reference run. Watertight through edges *and* vertices, and
//!   bit-identical hits to obvhs (same kernel, same f32 inputs). Embree traverses user geometry
//!   with its non-robust box test, so the boxes are grown by `box_margin` (`2^-16` of the
//!   scene's size; without it 3% of vertex-aimed rays were lost, `2^-24` already lost none).
//!   That covers rays starting within about the scene's size of its bounding box (every bake
//!   ray); for origins much farther away the box test's error grows with the distance and
//!   watertightness is not guaranteed (obvhs pads its boxes the same way, with the same limit).
//! - [`Kernel::Embree`]: Embree's own triangles. In robust mode (`RTC_SCENE_FLAG_ROBUST`) that is
//!   the modified Pluecker test of `triangle_intersector_pluecker.h`: its edge functions
//!   `dot(cross(e, v_a + v_b), D)` are computed from the same two vertices by both triangles of an
//!   edge (watertight along edges), but rounded in 3D with an acceptance slack of only
//!   `ulp * |U + V + W|`. Around a vertex the radial edge functions are pure rounding noise
//!   (~`ulp * |e| |v| |D|`, ~20x the slack on a unit icosphere of 1280 triangles), and their signs
//!   can go round the fan so that every triangle sees one negative: the ray passes through the
//!   vertex and hits nothing. Measured: 169 of 5 x 10^5 rays aimed exactly at icosphere vertices
//!   (3.4e-4), independent of the BVH (build quality, a scene of the vertex's fan alone, or each
//!   fan triangle alone all miss the same rays); quads `[a, b, c, c]` and coherent streams lose the
//!   same 169, unit-length directions 106. Faster, and kept selectable.
//!
//! Equal-`t` ties go to the smaller triangle id in both kernels, as in prt-core: the watertight
//! callback compares ids itself; Embree's triangles get an intersection filter that rejects a
//! candidate at the committed hit's `t` with a larger id (Embree calls filters for every candidate
//! with `t <= tfar`, ties included, in a leaf and across leaves). The filter needs the committed
//! hit's `t`, which Embree overwrites with the candidate's while the filter runs, so the filter
//! keeps it in the hit's `Ng_x` (the tracer reports no normal; raw-API users of such a scene
//! read `t` there, not a normal component).

use embree3_sys as sys;
use glam::Vec3;
use prt_core::tracer::watertight::WatertightRay;
use prt_core::tracer::Ray;
use std::ffi::c_void;

/// Which ray/triangle test an Embree scene runs (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Kernel {
    /// prt-core's watertight test in user-geometry callbacks, Embree's BVH: never leaks.
    #[default]
    Watertight,
    /// Embree's robust triangles (Pluecker): faster; loses ~3e-4 of rays aimed exactly at a
    /// vertex.
    Embree,
}

/// The triangles a user geometry traces, in primitive order (primID = index).
pub(crate) struct UserTriangles {
    pub tris: Vec<[Vec3; 3]>,
    /// How far every primitive's box is grown: [`box_margin`] of the triangles.
    pub margin: f32,
}

/// Growth of the user primitives' boxes: `2^-16 S`, `S` = the largest vertex coordinate
/// magnitude plus the extent of the triangles' bounding box.
///
/// Embree 3 traverses user geometry with its *non-robust* node test (`BVH4VirtualIntersector1`
/// is `BVHNIntersector1<4, BVH_AN1, false, ...>` even with `RTC_SCENE_FLAG_ROBUST`):
/// `t = lower * rdir - org * rdir` with an FMA and `rdir` from `rcp` plus a Newton step. Its error
/// along the ray is a few ulp of `|org|` plus a few ulp of the distance to the box, and with exact
/// boxes it culls boxes whose boundary the ray touches: rays aimed at a vertex or an edge lie on
/// the boundary of every box around it (measured: 3% of vertex-aimed icosphere rays lost). For
/// rays starting within `S` of the scene's box (origin and distance both `<= ~2S`: every bake ray,
/// which starts on the surface) the error is below ~`16 ulp(S) = 2^-19 S`, so a `2^-16 S` margin
/// (8x that) keeps every box the kernel can hit. The margin only costs callbacks (boxes grow by
/// ~1e-5 of the scene); hits are decided by the watertight test alone.
pub(crate) fn box_margin(tris: &[[Vec3; 3]]) -> f32 {
    let (lo, hi) = tris
        .iter()
        .flatten()
        .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), p| {
            (l.min(*p), h.max(*p))
        });
    if tris.is_empty() {
        return 0.0;
    }
    let s = lo.abs().max(hi.abs()).max_element() + (hi - lo).max_element();
    s * (1.0 / 65536.0)
}

// Field indices of `rtcore_ray.h`'s SoA `RTCRayHitN` (each field is `N` 4-byte lanes): the ray's
// 12 fields, then the hit's.
const ORG_X: usize = 0;
const TNEAR: usize = 3;
const DIR_X: usize = 4;
const TFAR: usize = 8;
const NG_X: usize = 12;
const U: usize = 15;
const V: usize = 16;
const PRIM_ID: usize = 17;
const GEOM_ID: usize = 18;
const INST_ID: usize = 19;

/// Lane `i` of field `f` in an `RTCRayN`/`RTCRayHitN`/`RTCHitN` of `n` lanes starting at `base`.
///
/// # Safety
/// `base` must point to such a struct of `n` lanes holding field `f`, and `i < n`.
#[inline(always)]
unsafe fn lane(base: *mut f32, n: usize, f: usize, i: usize) -> *mut f32 {
    // SAFETY: the caller guarantees the offset lies inside the struct.
    unsafe { base.add(f * n + i) }
}

/// The prt-core ray of lane `i` (origin, direction, `[tnear, tfar]`).
///
/// # Safety
/// As [`lane`], for a struct holding at least the 12 ray fields.
#[inline(always)]
unsafe fn ray_of(base: *mut f32, n: usize, i: usize) -> Ray {
    // SAFETY: fields 0..=8 of lane i lie inside the struct (caller's guarantee).
    unsafe {
        let g = |f: usize| *lane(base, n, f, i);
        Ray {
            origin: Vec3::new(g(ORG_X), g(ORG_X + 1), g(ORG_X + 2)),
            dir: Vec3::new(g(DIR_X), g(DIR_X + 1), g(DIR_X + 2)),
            tmin: g(TNEAR),
            tmax: g(TFAR),
        }
    }
}

/// Bit patterns of a ray's origin and direction: the key of [`PREPARED`].
type RayKey = [u32; 6];

thread_local! {
    /// The last ray this thread prepared for the watertight test, by origin and direction bits.
    /// One query calls the callbacks for many primitives with the same ray, and the preparation
    /// (axis choice, three divisions) would otherwise be repeated for each.
    static PREPARED: std::cell::Cell<Option<(RayKey, WatertightRay)>> = const { std::cell::Cell::new(None) };
}

/// `WatertightRay::new(ray)`, from the per-thread cache when the origin and direction are the
/// last ones seen (bit for bit, so the result is the same as computing it).
#[inline(always)]
fn prepare(ray: &Ray) -> Option<WatertightRay> {
    let (o, d) = (ray.origin, ray.dir);
    let key = [o.x, o.y, o.z, d.x, d.y, d.z].map(f32::to_bits);
    PREPARED.with(|c| {
        if let Some((k, mut w)) = c.get() {
            if k == key {
                // The preparation depends on origin and direction only; the interval is the
                // lane's current one. (An empty or NaN interval fails the kernel's t test.)
                w.tmin = ray.tmin.max(0.0);
                w.tmax = ray.tmax;
                return Some(w);
            }
        }
        let w = WatertightRay::new(ray)?;
        c.set(Some((key, w)));
        Some(w)
    })
}

/// Bounds of one triangle: the f32 min/max of its vertices grown by [`box_margin`], so Embree's
/// non-robust box test never culls a box the kernel would hit.
pub(crate) unsafe extern "C" fn bounds(args: *const sys::RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments; geometryUserPtr is the UserTriangles the geometry
    // owns (set at creation, alive while the geometry is), primID < the primitive count we set
    // = tris.len(), bounds_o points to one writable RTCBounds.
    unsafe {
        let a = &*args;
        let data = &*(a.geometryUserPtr as *const UserTriangles);
        let [p0, p1, p2] = data.tris[a.primID as usize];
        let m = Vec3::splat(data.margin);
        let (lo, hi) = (p0.min(p1).min(p2) - m, p0.max(p1).max(p2) + m);
        *a.bounds_o = sys::RTCBounds {
            lower_x: lo.x,
            lower_y: lo.y,
            lower_z: lo.z,
            align0: 0.0,
            upper_x: hi.x,
            upper_y: hi.y,
            upper_z: hi.z,
            align1: 0.0,
        };
    }
}

/// Closest-hit callback: the watertight test against the lane's current `[tnear, tfar]`; a hit
/// at `t < tfar`, or at `t == tfar` with a smaller id than the committed one, is committed.
pub(crate) unsafe extern "C" fn intersect(args: *const sys::RTCIntersectFunctionNArguments) {
    // SAFETY: Embree passes valid arguments: `valid` and `rayhit` hold N lanes (an RTCRayHitN),
    // geometryUserPtr is our UserTriangles (as in `bounds`), primID indexes it, and `context`
    // is the query's live context. We write only lanes marked valid, as Embree documents.
    unsafe {
        let a = &*args;
        let data = &*(a.geometryUserPtr as *const UserTriangles);
        let tri = &data.tris[a.primID as usize];
        let n = a.N as usize;
        let base = a.rayhit as *mut f32;
        for i in 0..n {
            if *a.valid.add(i) == 0 {
                continue;
            }
            let ray = ray_of(base, n, i);
            let Some(w) = prepare(&ray) else { continue };
            let Some((t, u, v)) = w.intersect(tri, ray.tmax) else {
                continue;
            };
            let geom = lane(base, n, GEOM_ID, i) as *mut u32;
            let prim = lane(base, n, PRIM_ID, i) as *mut u32;
            if t == ray.tmax && *geom != sys::RTC_INVALID_GEOMETRY_ID && *prim < a.primID {
                continue; // tie: the committed, smaller id stays
            }
            *lane(base, n, TFAR, i) = t;
            let ng = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
            *lane(base, n, NG_X, i) = ng.x;
            *lane(base, n, NG_X + 1, i) = ng.y;
            *lane(base, n, NG_X + 2, i) = ng.z;
            *lane(base, n, U, i) = u;
            *lane(base, n, V, i) = v;
            *prim = a.primID;
            *geom = a.geomID;
            *(lane(base, n, INST_ID, i) as *mut u32) = (*a.context).instID[0];
        }
    }
}

/// Occlusion callback: any watertight hit in `[tnear, tfar]` marks the lane occluded
/// (`tfar = -inf`, Embree's convention).
pub(crate) unsafe extern "C" fn occluded(args: *const sys::RTCOccludedFunctionNArguments) {
    // SAFETY: as in `intersect`, with `ray` an RTCRayN of N lanes.
    unsafe {
        let a = &*args;
        let data = &*(a.geometryUserPtr as *const UserTriangles);
        let tri = &data.tris[a.primID as usize];
        let n = a.N as usize;
        let base = a.ray as *mut f32;
        for i in 0..n {
            if *a.valid.add(i) == 0 {
                continue;
            }
            let ray = ray_of(base, n, i);
            if prepare(&ray).is_some_and(|w| w.intersect(tri, ray.tmax).is_some()) {
                *lane(base, n, TFAR, i) = f32::NEG_INFINITY;
            }
        }
    }
}

/// Intersection filter of Embree's triangles: equal-`t` ties to the smaller primitive id.
///
/// While it runs, the lane's `tfar` is the candidate's `t` and the ray's hit fields hold the
/// committed hit, whose `t` this filter stored in `Ng_x` when it accepted it.
pub(crate) unsafe extern "C" fn tie_filter(args: *const sys::RTCFilterFunctionNArguments) {
    // SAFETY: Embree passes valid arguments: `valid` has N lanes, `hit` is the candidates'
    // RTCHitN of N lanes, and for intersection queries `ray` is the query's RTCRayHitN of N
    // lanes (ray fields, then the committed hit). We only read and write valid lanes.
    unsafe {
        let a = &*args;
        let n = a.N as usize;
        let rh = a.ray as *mut f32;
        let cand = a.hit as *mut f32;
        for i in 0..n {
            if *a.valid.add(i) == 0 {
                continue;
            }
            let t = *lane(rh, n, TFAR, i);
            let committed =
                *(lane(rh, n, GEOM_ID, i) as *const u32) != sys::RTC_INVALID_GEOMETRY_ID;
            // RTCHitN field indices are the RTCRayHitN ones minus the ray's 12.
            let cand_prim = *(lane(cand, n, PRIM_ID - NG_X, i) as *const u32);
            if committed
                && *lane(rh, n, NG_X, i) == t
                && *(lane(rh, n, PRIM_ID, i) as *const u32) < cand_prim
            {
                *a.valid.add(i) = 0;
                continue;
            }
            *lane(cand, n, 0, i) = t;
        }
    }
}

/// Type-erased user pointer of `data` for `rtcSetGeometryUserData`.
pub(crate) fn user_ptr(data: &UserTriangles) -> *mut c_void {
    data as *const UserTriangles as *mut c_void
}
