//! Embree device and its error channel.

use clustray_sys::embree as rtc;
use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// An error reported by Embree: its error code name and message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("Embree error {code}: {message}")]
pub struct EmbreeError {
    /// Embree's error code, by name (`RTC_ERROR_INVALID_ARGUMENT`, ...).
    pub code: &'static str,
    /// Embree's message, or a description of what clustray was doing.
    pub message: String,
}

/// Name of an `RTCError` code.
pub(crate) fn error_name(code: rtc::RTCError) -> &'static str {
    match code {
        rtc::RTCError_RTC_ERROR_NONE => "RTC_ERROR_NONE",
        rtc::RTCError_RTC_ERROR_UNKNOWN => "RTC_ERROR_UNKNOWN",
        rtc::RTCError_RTC_ERROR_INVALID_ARGUMENT => "RTC_ERROR_INVALID_ARGUMENT",
        rtc::RTCError_RTC_ERROR_INVALID_OPERATION => "RTC_ERROR_INVALID_OPERATION",
        rtc::RTCError_RTC_ERROR_OUT_OF_MEMORY => "RTC_ERROR_OUT_OF_MEMORY",
        rtc::RTCError_RTC_ERROR_UNSUPPORTED_CPU => "RTC_ERROR_UNSUPPORTED_CPU",
        rtc::RTCError_RTC_ERROR_CANCELLED => "RTC_ERROR_CANCELLED",
        _ => "RTC_ERROR_(unrecognised)",
    }
}

/// Errors recorded by the callback, drained by [`Device::take_error`].
#[derive(Default)]
pub(crate) struct ErrorSink {
    pending: AtomicBool,
    first: Mutex<Option<EmbreeError>>,
}

impl ErrorSink {
    fn record(&self, err: EmbreeError) {
        let mut first = self.first.lock().unwrap_or_else(|p| p.into_inner());
        if first.is_none() {
            *first = Some(err);
        }
        self.pending.store(true, Ordering::Release);
    }
}

/// Called by Embree on any thread when an API call fails.
unsafe extern "C" fn error_callback(user: *mut c_void, code: rtc::RTCError, msg: *const c_char) {
    // Never unwind into C: catch everything.
    let _ = std::panic::catch_unwind(|| {
        if user.is_null() {
            return;
        }
        // SAFETY: `user` is the `ErrorSink` owned by the `DeviceInner` that registered this
        // callback; it lives until after `rtcReleaseDevice`, which is the last Embree call.
        let sink = unsafe { &*(user as *const ErrorSink) };
        let message = if msg.is_null() {
            String::new()
        } else {
            // SAFETY: Embree passes a NUL-terminated string valid for the call.
            unsafe { CStr::from_ptr(msg) }
                .to_string_lossy()
                .into_owned()
        };
        sink.record(EmbreeError {
            code: error_name(code),
            message,
        });
    });
}

pub(crate) struct DeviceInner {
    pub(crate) raw: rtc::RTCDevice,
    sink: Box<ErrorSink>,
}

// SAFETY: an RTCDevice may be used from any thread (Embree's API is thread-safe for device and
// scene creation and for queries); the error sink is synchronised by a mutex and an atomic.
unsafe impl Send for DeviceInner {}
// SAFETY: as above; shared references only call thread-safe Embree functions.
unsafe impl Sync for DeviceInner {}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        // SAFETY: `raw` is a valid device owned by this struct; scenes hold an `Arc` to it, so
        // none outlives this release.
        unsafe { rtc::rtcReleaseDevice(self.raw) };
    }
}

/// An Embree device: the factory for scenes, and the channel its errors come back through.
///
/// Cheap to clone (reference counted); safe to share between threads.
#[derive(Clone)]
pub struct Device {
    pub(crate) inner: Arc<DeviceInner>,
}

impl Device {
    /// Creates a device with Embree's default configuration.
    pub fn new() -> Result<Device, EmbreeError> {
        Device::with_config("")
    }

    /// Creates a device with an Embree configuration string (e.g. `"threads=1,verbose=1"`).
    ///
    /// A configuration Embree rejects (unknown CPU, bad string) comes back as an error with
    /// Embree's error code.
    pub fn with_config(config: &str) -> Result<Device, EmbreeError> {
        let cfg = CString::new(config).map_err(|_| EmbreeError {
            code: "RTC_ERROR_INVALID_ARGUMENT",
            message: format!("device configuration {config:?} contains a NUL byte"),
        })?;
        // SAFETY: `cfg` is a valid NUL-terminated string for the duration of the call.
        let raw = unsafe { rtc::rtcNewDevice(cfg.as_ptr()) };
        if raw.is_null() {
            // SAFETY: a null device asks for the calling thread's last device-creation error.
            let code = unsafe { rtc::rtcGetDeviceError(std::ptr::null_mut()) };
            return Err(EmbreeError {
                code: error_name(code),
                message: format!("rtcNewDevice(\"{config}\") failed"),
            });
        }
        let sink = Box::<ErrorSink>::default();
        let user = &*sink as *const ErrorSink as *mut c_void;
        // SAFETY: `raw` is a valid device; `user` points into the boxed sink, which is kept
        // alive (and never moved) by `DeviceInner` for as long as the device exists.
        unsafe { rtc::rtcSetDeviceErrorFunction(raw, Some(error_callback), user) };
        let device = Device {
            inner: Arc::new(DeviceInner { raw, sink }),
        };
        device.check("rtcNewDevice")?;
        Ok(device)
    }

    /// Takes the first error recorded since the last call, if any.
    pub fn take_error(&self) -> Option<EmbreeError> {
        let sink = &self.inner.sink;
        if !sink.pending.swap(false, Ordering::AcqRel) {
            return None;
        }
        sink.first.lock().unwrap_or_else(|p| p.into_inner()).take()
    }

    /// `Err` with the recorded error if any Embree call since the last check failed.
    pub(crate) fn check(&self, what: &str) -> Result<(), EmbreeError> {
        match self.take_error() {
            None => Ok(()),
            Some(mut e) => {
                if e.message.is_empty() {
                    e.message = format!("{what} failed");
                } else {
                    e.message = format!("{what}: {}", e.message);
                }
                Err(e)
            }
        }
    }

    /// Whether this Embree build supports ray streams (`rtcIntersect1M`) natively (never on
    /// Embree 4, which has no stream API).
    pub fn supports_streams(&self) -> bool {
        #[cfg(embree3)]
        // SAFETY: valid device, read-only property query.
        unsafe {
            rtc::rtcGetDeviceProperty(
                self.inner.raw,
                rtc::RTCDeviceProperty_RTC_DEVICE_PROPERTY_RAY_STREAM_SUPPORTED,
            ) != 0
        }
        #[cfg(embree4)]
        false
    }

    /// Embree's version string, e.g. `"3.13.5"`.
    pub fn version(&self) -> String {
        // SAFETY: valid device, read-only property queries.
        let (maj, min, pat) = unsafe {
            (
                rtc::rtcGetDeviceProperty(
                    self.inner.raw,
                    rtc::RTCDeviceProperty_RTC_DEVICE_PROPERTY_VERSION_MAJOR,
                ),
                rtc::rtcGetDeviceProperty(
                    self.inner.raw,
                    rtc::RTCDeviceProperty_RTC_DEVICE_PROPERTY_VERSION_MINOR,
                ),
                rtc::rtcGetDeviceProperty(
                    self.inner.raw,
                    rtc::RTCDeviceProperty_RTC_DEVICE_PROPERTY_VERSION_PATCH,
                ),
            )
        };
        format!("{maj}.{min}.{pat}")
    }
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Device").finish_non_exhaustive()
    }
}
