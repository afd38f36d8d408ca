//! The C ABI: clustray as a shared library (`libclustray.so`) for C and C++ hosts.
//!
//! # Model
//! Shaped like Embree's API: a **device** (backend choice and worker threads) makes **scenes**
//! (a triangle mesh from an OBJ file or from caller arrays, with its acceleration structure);
//! a scene answers **queries** on caller arrays of rays — closest hit (`clustray_trace`) and
//! occlusion (`clustray_occluded`) — and **renders** images (`clustray_render`), lit by the
//! scene's emitters and its sky (`clustray_scene_new_with_sky` relights a scene). Queries order
//! each batch (clustered, random or as given), trace it cluster by cluster on the device's
//! threads, and return results in the caller's order.
//!
//! - Handles are opaque and reference counted (`*_new`, `*_retain`, `*_release`); a scene
//!   keeps its device (and a relit scene the geometry it shares) alive. Scenes are immutable, so any number of host threads may query
//!   or render one scene at once; each call blocks its caller until done.
//! - Every function returns a `clustray_error` code (`CLUSTRAY_OK` = 0). The only state kept
//!   outside handles is a **thread-local last-error message**, read with
//!   `clustray_last_error_message()`: set by every call on that thread (empty after success)
//!   and valid until that thread's next call.
//! - No panic crosses the boundary: every exported function catches it and returns
//!   `CLUSTRAY_ERROR_PANIC`. NULL pointers are `CLUSTRAY_ERROR_NULL_ARGUMENT`, bad values and
//!   sizes `CLUSTRAY_ERROR_INVALID_ARGUMENT` / `CLUSTRAY_ERROR_BUFFER_TOO_SMALL`; passing a
//!   released handle is undefined behaviour (a magic number catches most such mistakes).
//! - Enumerations are `uint32_t`/`int32_t` typedefs with `#define`d values, so any integer
//!   from C is safe to pass and an unknown value is reported, never undefined.
//!
//! The header `include/clustray.h` is generated from this module by cbindgen (see
//! `cbindgen.toml`; `tests/capi_header.rs` fails when the committed header is out of date).
//! This module, `embree`, `openexr` and `clustray-sys` are the only places with `unsafe`.
#![allow(unsafe_code)]
#![allow(non_camel_case_types)]

mod backend;
pub mod error;
pub mod object;
pub mod record;
pub mod render;
pub mod sky;
pub mod trace;
pub mod types;

pub use error::*;
pub use object::{
    clustray_device, clustray_device_new, clustray_device_release, clustray_device_retain,
    clustray_scene, clustray_scene_bounds, clustray_scene_camera, clustray_scene_new_from_arrays,
    clustray_scene_new_from_file, clustray_scene_new_from_obj, clustray_scene_release,
    clustray_scene_retain, clustray_scene_triangle_count,
};
pub use record::{
    clustray_ray_kind, clustray_record_rays, CLUSTRAY_RAYS_BOUNCE, CLUSTRAY_RAYS_CAMERA,
    CLUSTRAY_RAYS_PHOTON, CLUSTRAY_RAYS_SHADOW, CLUSTRAY_RAYS_UNLABELLED,
};
pub use render::{clustray_render, clustray_render_options_init};
pub use sky::{clustray_scene_new_with_caustics, clustray_scene_new_with_sky, clustray_sky_init};
pub use trace::{clustray_occluded, clustray_trace, clustray_trace_options_init};
pub use types::*;

use std::ffi::c_char;

/// The calling thread's last error message: empty after a successful call, else a sentence
/// naming what was wrong (the file, the parameter, the value). Never NULL. The string is owned
/// by clustray and valid until the same thread's next `clustray_*` call (other than this one).
#[no_mangle]
pub extern "C" fn clustray_last_error_message() -> *const c_char {
    // Reading a thread-local pointer cannot panic; the guard is not needed (and would clear
    // the very message asked for).
    error::last_error_ptr()
}

/// The name of a status code (`"CLUSTRAY_ERROR_IO"`); `"CLUSTRAY_ERROR_UNKNOWN"` for a value
/// that is not one. A static string; never NULL.
#[no_mangle]
pub extern "C" fn clustray_error_name(code: clustray_error) -> *const c_char {
    error::error_name(code)
        .unwrap_or(c"CLUSTRAY_ERROR_UNKNOWN")
        .as_ptr()
}

/// clustray's version, e.g. `"0.1.0"`. A static string; never NULL.
#[no_mangle]
pub extern "C" fn clustray_version() -> *const c_char {
    const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), "\0");
    VERSION.as_ptr() as *const c_char
}

/// The version of the Embree this library is linked with, e.g. `"3.13.5"` (Debian 12) or
/// `"4.3.3"` (Debian 13): Embree 4 has no ray-stream API, so the Embree backend submits
/// clusters differently there (the images are the same). A static string; never NULL.
#[no_mangle]
pub extern "C" fn clustray_embree_version() -> *const c_char {
    clustray_sys::embree::RTC_VERSION_STRING.as_ptr() as *const c_char
}
