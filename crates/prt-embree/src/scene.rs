//! RAII scenes and triangle geometries (either kernel, see [`crate::kernel`]).

use crate::device::{Device, EmbreeError};
use crate::kernel::{self, Kernel, UserTriangles};
use embree3_sys as sys;
use glam::Vec3;
use std::ffi::c_void;

/// Embree's BVH build quality (`RTCBuildQuality`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BuildQuality {
    Low,
    /// Embree's default: binned SAH.
    #[default]
    Medium,
    /// SAH with spatial splits: slower build, faster traversal.
    High,
}

impl BuildQuality {
    fn raw(self) -> sys::RTCBuildQuality {
        match self {
            BuildQuality::Low => sys::RTCBuildQuality::RTC_BUILD_QUALITY_LOW,
            BuildQuality::Medium => sys::RTCBuildQuality::RTC_BUILD_QUALITY_MEDIUM,
            BuildQuality::High => sys::RTCBuildQuality::RTC_BUILD_QUALITY_HIGH,
        }
    }
}

/// A committed triangle geometry over buffers it owns (shared with Embree, not copied by it),
/// traced by one of the two [`Kernel`]s.
///
/// [`Kernel::Embree`]: an `RTC_GEOMETRY_TYPE_TRIANGLE` over a shared vertex and index buffer, with
/// the equal-`t` tie filter. The vertex buffer has one extra vertex of padding: Embree loads
/// vertices with 16-byte SIMD reads, so the last `float3` must be followed by 4 readable bytes.
/// [`Kernel::Watertight`]: an `RTC_GEOMETRY_TYPE_USER` of one primitive per triangle over the
/// triangles' corner positions, traced by prt-core's watertight test in callbacks.
pub struct TriangleGeometry {
    raw: sys::RTCGeometry,
    /// Keeps the device (and its error callback's slot) alive as long as the geometry.
    _device: Device,
    kernel: Kernel,
    /// Embree kernel: `3 (n + 1)` floats, the vertices and one padding vertex. Never resized
    /// after the buffer was shared (Embree keeps the pointer). Empty for the watertight kernel.
    vertices: Vec<f32>,
    /// Embree kernel: the index buffer (empty for the watertight kernel).
    indices: Vec<[u32; 3]>,
    /// Watertight kernel: the callbacks' data, boxed so its address (Embree's user pointer)
    /// stays put when the geometry moves.
    user: Option<Box<UserTriangles>>,
}

// SAFETY: the geometry is committed before anyone can share it and never modified after; Embree
// objects are reference counted with atomic counts; the buffers are plain owned memory.
unsafe impl Send for TriangleGeometry {}
// SAFETY: `&TriangleGeometry` exposes no mutation (Embree and the callbacks only read the
// committed buffers).
unsafe impl Sync for TriangleGeometry {}

impl std::fmt::Debug for TriangleGeometry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TriangleGeometry")
            .field("kernel", &self.kernel)
            .field("triangles", &self.len())
            .finish()
    }
}

impl Drop for TriangleGeometry {
    fn drop(&mut self) {
        // SAFETY: our one reference from rtcNewGeometry. A scene the geometry is attached to is
        // released before its geometries drop (Scene's field order), so Embree no longer reads
        // the buffers (or calls the callbacks on the user data) freed right after this.
        unsafe { sys::rtcReleaseGeometry(self.raw) };
    }
}

impl TriangleGeometry {
    /// A triangle geometry over `positions` and `indices` (every index `< positions.len()`;
    /// checked), traced by `kernel`. Committed, ready to attach.
    pub fn new(
        device: &Device,
        positions: &[[f32; 3]],
        indices: Vec<[u32; 3]>,
        quality: BuildQuality,
        kernel: Kernel,
    ) -> Result<Self, EmbreeError> {
        let bad = |what: String| EmbreeError {
            code: sys::RTCError::RTC_ERROR_INVALID_ARGUMENT,
            what,
            message: None,
        };
        let nv = positions.len();
        if nv >= u32::MAX as usize || indices.len() >= u32::MAX as usize {
            return Err(bad(format!(
                "{nv} vertices / {} triangles exceed u32",
                indices.len()
            )));
        }
        if let Some(t) = indices.iter().find(|t| t.iter().any(|&i| i as usize >= nv)) {
            return Err(bad(format!("triangle {t:?} indexes past {nv} vertices")));
        }
        let ty = match kernel {
            Kernel::Embree => sys::RTCGeometryType::RTC_GEOMETRY_TYPE_TRIANGLE,
            Kernel::Watertight => sys::RTCGeometryType::RTC_GEOMETRY_TYPE_USER,
        };
        // SAFETY: `device.raw` is live; TRIANGLE and USER are valid geometry types.
        let raw = unsafe { sys::rtcNewGeometry(device.inner.raw, ty) };
        if raw.is_null() {
            device.check("rtcNewGeometry")?;
            return Err(bad("rtcNewGeometry returned null".into()));
        }
        let mut g = TriangleGeometry {
            raw,
            _device: device.clone(),
            kernel,
            vertices: Vec::new(),
            indices: Vec::new(),
            user: None,
        };
        match kernel {
            Kernel::Embree => {
                g.vertices.reserve_exact(3 * (nv + 1));
                g.vertices.extend(positions.iter().flatten());
                g.vertices.extend([0.0f32; 3]); // padding vertex
                g.indices = indices;
                // SAFETY: the pointers are to buffers `g` owns and never reallocates; the counts
                // passed (nv vertices of stride 12, indices.len() triples of stride 12) lie within
                // them, with the padding vertex beyond the last one Embree is told about. Both are
                // 4-byte aligned. The filter only touches the lanes Embree hands it.
                unsafe {
                    sys::rtcSetSharedGeometryBuffer(
                        g.raw,
                        sys::RTCBufferType::RTC_BUFFER_TYPE_VERTEX,
                        0,
                        sys::RTCFormat::RTC_FORMAT_FLOAT3,
                        g.vertices.as_ptr() as *const c_void,
                        0,
                        12,
                        nv,
                    );
                    sys::rtcSetSharedGeometryBuffer(
                        g.raw,
                        sys::RTCBufferType::RTC_BUFFER_TYPE_INDEX,
                        0,
                        sys::RTCFormat::RTC_FORMAT_UINT3,
                        g.indices.as_ptr() as *const c_void,
                        0,
                        12,
                        g.indices.len(),
                    );
                    sys::rtcSetGeometryIntersectFilterFunction(g.raw, Some(kernel::tie_filter));
                }
            }
            Kernel::Watertight => {
                let tris: Vec<[Vec3; 3]> = indices
                    .iter()
                    .map(|t| t.map(|i| Vec3::from(positions[i as usize])))
                    .collect();
                let margin = kernel::box_margin(&tris);
                let user = Box::new(UserTriangles { tris, margin });
                // SAFETY: `user` is boxed and owned by `g` until after rtcReleaseGeometry (field
                // order is irrelevant: Drop::drop releases first), so the user pointer stays valid
                // for every callback; the primitive count is its length; the callbacks match the
                // argument types Embree passes.
                unsafe {
                    sys::rtcSetGeometryUserPrimitiveCount(g.raw, user.tris.len() as u32);
                    sys::rtcSetGeometryUserData(g.raw, kernel::user_ptr(&user));
                    sys::rtcSetGeometryBoundsFunction(
                        g.raw,
                        Some(kernel::bounds),
                        std::ptr::null_mut(),
                    );
                    sys::rtcSetGeometryIntersectFunction(g.raw, Some(kernel::intersect));
                    sys::rtcSetGeometryOccludedFunction(g.raw, Some(kernel::occluded));
                }
                g.user = Some(user);
            }
        }
        // SAFETY: `g.raw` is live and fully set up above.
        unsafe {
            sys::rtcSetGeometryBuildQuality(g.raw, quality.raw());
            // All-ones mask: rays carry 0xFFFFFFFF too (masks are compiled into Debian's build).
            sys::rtcSetGeometryMask(g.raw, u32::MAX);
            sys::rtcCommitGeometry(g.raw);
        }
        device.check("triangle geometry")?;
        Ok(g)
    }

    /// The kernel tracing this geometry.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// Triangle count.
    pub fn len(&self) -> usize {
        self.user
            .as_ref()
            .map_or(self.indices.len(), |u| u.tris.len())
    }

    /// True if there are no triangles.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A committed scene (`RTCScene`, `RTC_SCENE_FLAG_ROBUST`), owning its geometries.
pub struct Scene {
    // Field order matters: `raw` is released in Drop::drop, before the geometries (and their
    // buffers) drop.
    raw: sys::RTCScene,
    device: Device,
    geometries: Vec<TriangleGeometry>,
}

// SAFETY: a committed scene is immutable and Embree documents rtcIntersect*/rtcOccluded* on it as
// safe from any number of threads concurrently; Scene offers no mutation after commit.
unsafe impl Send for Scene {}
// SAFETY: as above.
unsafe impl Sync for Scene {}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("geometries", &self.geometries)
            .finish()
    }
}

impl Drop for Scene {
    fn drop(&mut self) {
        // SAFETY: our one reference from rtcNewScene; no query can be running (we hold `&mut`).
        unsafe { sys::rtcReleaseScene(self.raw) };
    }
}

impl Scene {
    /// Attaches `geometries` (geometry id = position in the vector) and commits (builds the BVH)
    /// with `RTC_SCENE_FLAG_ROBUST`: Embree's watertight triangle test and conservative bounds.
    pub fn build(
        device: &Device,
        geometries: Vec<TriangleGeometry>,
        quality: BuildQuality,
    ) -> Result<Self, EmbreeError> {
        // SAFETY: `device.raw` is live.
        let raw = unsafe { sys::rtcNewScene(device.inner.raw) };
        if raw.is_null() {
            device.check("rtcNewScene")?;
        }
        let s = Scene {
            raw,
            device: device.clone(),
            geometries: Vec::new(),
        };
        // SAFETY: `s.raw` is a live scene of this device.
        unsafe {
            sys::rtcSetSceneFlags(s.raw, sys::RTCSceneFlags::RTC_SCENE_FLAG_ROBUST);
            sys::rtcSetSceneBuildQuality(s.raw, quality.raw());
        }
        device.check("scene flags")?;
        let mut s = s;
        for (k, g) in geometries.into_iter().enumerate() {
            // SAFETY: both handles are live and of the same device; the geometry is committed.
            let id = unsafe { sys::rtcAttachGeometry(s.raw, g.raw) };
            device.check("rtcAttachGeometry")?;
            debug_assert_eq!(id as usize, k);
            s.geometries.push(g);
        }
        // SAFETY: `s.raw` is live, every attached geometry is committed and its buffers alive.
        unsafe { sys::rtcCommitScene(s.raw) };
        device.check("rtcCommitScene")?;
        Ok(s)
    }

    /// The raw handle, for the queries (valid while `self` lives).
    pub(crate) fn raw(&self) -> sys::RTCScene {
        self.raw
    }

    /// The device.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The geometries, by geometry id.
    pub fn geometries(&self) -> &[TriangleGeometry] {
        &self.geometries
    }
}
