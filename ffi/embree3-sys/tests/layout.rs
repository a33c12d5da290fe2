//! Layout of the ray structs as `rtcore_ray.h` declares them (3.13.5, one instance level):
//! sizes from the field lists, alignments from `RTC_ALIGN`. A mismatch means the bindings were
//! generated from a header with another configuration, and every ray call would read garbage.
#![warn(clippy::undocumented_unsafe_blocks)]

use embree3_sys::*;
use std::mem::{align_of, offset_of, size_of};

#[test]
fn single_ray_structs() {
    // RTCRay: 12 four-byte fields.
    assert_eq!((size_of::<RTCRay>(), align_of::<RTCRay>()), (48, 16));
    assert_eq!(offset_of!(RTCRay, tnear), 12);
    assert_eq!(offset_of!(RTCRay, tfar), 32);
    assert_eq!(offset_of!(RTCRay, mask), 36);
    // RTCHit: Ng (3), u, v, primID, geomID, instID[1] = 32 bytes.
    assert_eq!((size_of::<RTCHit>(), align_of::<RTCHit>()), (32, 16));
    assert_eq!(offset_of!(RTCHit, u), 12);
    assert_eq!(offset_of!(RTCHit, primID), 20);
    assert_eq!(offset_of!(RTCHit, geomID), 24);
    // RTCRayHit: 16-byte aligned, hit right after the ray.
    assert_eq!((size_of::<RTCRayHit>(), align_of::<RTCRayHit>()), (80, 16));
    assert_eq!(offset_of!(RTCRayHit, hit), 48);
}

#[test]
fn packet_structs() {
    // SoA packets: 12 fields x N lanes (ray), 8 + N-wide instID (hit).
    assert_eq!((size_of::<RTCRay4>(), align_of::<RTCRay4>()), (12 * 16, 16));
    assert_eq!((size_of::<RTCRay8>(), align_of::<RTCRay8>()), (12 * 32, 32));
    assert_eq!(
        (size_of::<RTCRay16>(), align_of::<RTCRay16>()),
        (12 * 64, 64)
    );
    assert_eq!((size_of::<RTCHit8>(), align_of::<RTCHit8>()), (8 * 32, 32));
    assert_eq!(
        (size_of::<RTCHit16>(), align_of::<RTCHit16>()),
        (8 * 64, 64)
    );
    assert_eq!(align_of::<RTCRayHit8>(), 32);
    assert_eq!(align_of::<RTCRayHit16>(), 64);
}

#[test]
fn intersect_context_matches_the_inline_helper() {
    // RTC_MAX_INSTANCE_LEVEL_COUNT = 1 and no min-width in Debian's build: flags, filter,
    // instID[1] -> 4 + pad 4 + 8 + 4 + pad 4.
    assert_eq!(RTC_MAX_INSTANCE_LEVEL_COUNT, 1);
    assert_eq!(size_of::<RTCIntersectContext>(), 24);
    let c = rtc_intersect_context();
    assert_eq!(
        c.flags,
        RTCIntersectContextFlags::RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT
    );
    assert!(c.filter.is_none());
    assert_eq!(c.instID, [RTC_INVALID_GEOMETRY_ID]);
    assert_eq!(RTC_INVALID_GEOMETRY_ID, !0u32);
    let mut d = RTCIntersectContext {
        flags: RTCIntersectContextFlags::RTC_INTERSECT_CONTEXT_FLAG_COHERENT,
        ..Default::default()
    };
    // SAFETY: `d` is a live, writable RTCIntersectContext.
    unsafe { rtcInitIntersectContext(&mut d) };
    assert_eq!((d.flags, d.instID), (c.flags, c.instID));
}

#[test]
fn links_and_reports_the_header_version() {
    // rtcGetDeviceProperty(VERSION) on a real device: the library we link is the one the header
    // describes (major.minor), and enums the header does not list stay representable.
    // SAFETY: a null config string is documented as "default configuration"; the device is
    // released before returning and not used after.
    unsafe {
        let dev = rtcNewDevice(std::ptr::null());
        assert!(
            !dev.is_null(),
            "rtcNewDevice failed: {:?}",
            rtcGetDeviceError(std::ptr::null_mut())
        );
        let v = rtcGetDeviceProperty(dev, RTCDeviceProperty::RTC_DEVICE_PROPERTY_VERSION);
        assert_eq!(
            v / 100,
            (RTC_VERSION / 100) as isize,
            "library {v} vs header {RTC_VERSION}"
        );
        rtcReleaseDevice(dev);
    }
    let unknown = RTCError(1234);
    assert_ne!(unknown, RTCError::RTC_ERROR_NONE);
}
