//! The Embree device and its errors.

use embree3_sys as sys;
use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::{Arc, Mutex};

/// An error Embree reported: the `RTCError` code and the callback's message, if any.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("embree: {what}: {} ({}){}", code_name(*code), code.0, message.as_deref().map(|m| format!(": {m}")).unwrap_or_default())]
pub struct EmbreeError {
    /// `RTCError` value (kept raw: the library may report codes the header does not list).
    pub code: sys::RTCError,
    /// What we were doing.
    pub what: String,
    /// The message Embree passed to the device error callback.
    pub message: Option<String>,
}

fn code_name(c: sys::RTCError) -> &'static str {
    match c {
        sys::RTCError::RTC_ERROR_NONE => "RTC_ERROR_NONE",
        sys::RTCError::RTC_ERROR_UNKNOWN => "RTC_ERROR_UNKNOWN",
        sys::RTCError::RTC_ERROR_INVALID_ARGUMENT => "RTC_ERROR_INVALID_ARGUMENT",
        sys::RTCError::RTC_ERROR_INVALID_OPERATION => "RTC_ERROR_INVALID_OPERATION",
        sys::RTCError::RTC_ERROR_OUT_OF_MEMORY => "RTC_ERROR_OUT_OF_MEMORY",
        sys::RTCError::RTC_ERROR_UNSUPPORTED_CPU => "RTC_ERROR_UNSUPPORTED_CPU",
        sys::RTCError::RTC_ERROR_CANCELLED => "RTC_ERROR_CANCELLED",
        _ => "unknown RTCError",
    }
}

/// Where the error callback leaves the first error since the last check.
#[derive(Default)]
struct ErrorSlot(Mutex<Option<(sys::RTCError, String)>>);

pub(crate) struct DeviceInner {
    pub(crate) raw: sys::RTCDevice,
    /// Boxed so its address (the callback's user pointer) is stable; lives as long as `raw`.
    errors: Box<ErrorSlot>,
}

// SAFETY: an RTCDevice is a thread-safe, reference-counted object (Embree API: devices may be used
// from any thread, and error state is kept per thread); `ErrorSlot` is a Mutex.
unsafe impl Send for DeviceInner {}
// SAFETY: as above; `&DeviceInner` only reads the handle or locks the Mutex.
unsafe impl Sync for DeviceInner {}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        // SAFETY: `raw` came from rtcNewDevice and this is the only release of our reference.
        // Scenes hold an `Arc<DeviceInner>`, so none outlives this (the callback's user pointer,
        // `errors`, is freed only after the release).
        unsafe { sys::rtcReleaseDevice(self.raw) };
    }
}

/// An Embree device (`RTCDevice`). Cheap to clone (shared handle).
#[derive(Clone)]
pub struct Device {
    pub(crate) inner: Arc<DeviceInner>,
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Device")
            .field("raw", &self.inner.raw)
            .finish()
    }
}

/// Device error callback: keeps the first message until [`Device::check`] takes it.
unsafe extern "C" fn on_error(user: *mut c_void, code: sys::RTCError, msg: *const c_char) {
    // SAFETY: `user` is the `ErrorSlot` registered with this device, alive as long as the device
    // (see DeviceInner). `msg` is null or a NUL-terminated string valid during the call.
    let (slot, text) = unsafe {
        let slot = &*(user as *const ErrorSlot);
        let text = if msg.is_null() {
            String::new()
        } else {
            CStr::from_ptr(msg).to_string_lossy().into_owned()
        };
        (slot, text)
    };
    // Never unwind into C: a poisoned lock is still usable.
    let mut g = slot.0.lock().unwrap_or_else(|p| p.into_inner());
    if g.is_none() {
        *g = Some((code, text));
    }
}

impl Device {
    /// A device with Embree's default configuration.
    pub fn new() -> Result<Self, EmbreeError> {
        Self::with_config("")
    }

    /// A device with an Embree configuration string (e.g. `"threads=2,verbose=1"`).
    pub fn with_config(config: &str) -> Result<Self, EmbreeError> {
        let c = CString::new(config).map_err(|_| EmbreeError {
            code: sys::RTCError::RTC_ERROR_INVALID_ARGUMENT,
            what: "device config contains NUL".into(),
            message: None,
        })?;
        // SAFETY: `c` is a NUL-terminated string alive for the call.
        let raw = unsafe { sys::rtcNewDevice(c.as_ptr()) };
        if raw.is_null() {
            // SAFETY: with a null device, rtcGetDeviceError reports the thread's last
            // device-creation error.
            let code = unsafe { sys::rtcGetDeviceError(std::ptr::null_mut()) };
            return Err(EmbreeError {
                code,
                what: "rtcNewDevice".into(),
                message: None,
            });
        }
        let errors = Box::<ErrorSlot>::default();
        // SAFETY: `raw` is a live device; the user pointer is the boxed slot, which DeviceInner
        // keeps alive until after rtcReleaseDevice; `on_error` has the RTCErrorFunction ABI.
        unsafe {
            sys::rtcSetDeviceErrorFunction(
                raw,
                Some(on_error),
                &*errors as *const ErrorSlot as *mut c_void,
            )
        };
        let d = Device {
            inner: Arc::new(DeviceInner { raw, errors }),
        };
        d.check("rtcNewDevice")?;
        Ok(d)
    }

    /// Turns the pending Embree error (if any) into `Err`: `rtcGetDeviceError` (which also clears
    /// it) and the callback's message.
    pub fn check(&self, what: &str) -> Result<(), EmbreeError> {
        // SAFETY: `raw` is a live device.
        let code = unsafe { sys::rtcGetDeviceError(self.inner.raw) };
        let msg = self
            .inner
            .errors
            .0
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .take();
        match (code, msg) {
            (sys::RTCError::RTC_ERROR_NONE, None) => Ok(()),
            (sys::RTCError::RTC_ERROR_NONE, Some((c, m))) | (c, Some((_, m))) => Err(EmbreeError {
                code: c,
                what: what.into(),
                message: Some(m),
            }),
            (c, None) => Err(EmbreeError {
                code: c,
                what: what.into(),
                message: None,
            }),
        }
    }

    /// `RTC_DEVICE_PROPERTY_VERSION`, e.g. 31305 for 3.13.5.
    pub fn version(&self) -> u32 {
        // SAFETY: `raw` is a live device; reading a property has no other effect.
        unsafe {
            sys::rtcGetDeviceProperty(
                self.inner.raw,
                sys::RTCDeviceProperty::RTC_DEVICE_PROPERTY_VERSION,
            ) as u32
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_config_is_an_error_not_a_crash() {
        let e = Device::with_config("threads=two,nonsense==").unwrap_err();
        assert_ne!(e.code, sys::RTCError::RTC_ERROR_NONE, "{e}");
        let d = Device::new().unwrap();
        assert_eq!(d.version() / 100, 313);
        d.check("idle").unwrap();
    }
}
