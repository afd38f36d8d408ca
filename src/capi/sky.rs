//! Lighting a scene from outside: a constant background or an environment map, and a sun.

use super::error::{clustray_error, guard, Error, CLUSTRAY_ERROR_IO};
use super::object::{clear_out, clustray_scene, hand_out, path_from_bytes, scene_ref};
use super::types::{clustray_caustics, clustray_sky};
use crate::sky::{BackgroundSpec, EnvMapSpec, Sky, SkyError, SkySpec, SunSpec};
use glam::Vec3;
use std::ffi::CStr;

/// The default sky: black, no map, no sun.
pub(crate) const DEFAULT_SKY: clustray_sky = clustray_sky {
    environment: [0.0; 3],
    envmap: std::ptr::null(),
    envmap_rotate_deg: 0.0,
    envmap_scale: 1.0,
    sun_direction: [0.0; 3],
    sun_irradiance: [0.0; 3],
    sun_angle_deg: 0.0,
};

/// Builds the sky a C description asks for, loading its map.
///
/// # Safety
/// `s.envmap` is NULL or a NUL-terminated string.
unsafe fn sky_from(s: &clustray_sky) -> Result<Sky, Error> {
    let background = if s.envmap.is_null() {
        BackgroundSpec::Constant(Vec3::from(s.environment))
    } else {
        // SAFETY: non-NULL and NUL-terminated by the caller's contract.
        let bytes = unsafe { CStr::from_ptr(s.envmap) }.to_bytes();
        // The rules every front end applies, checked before the map is read.
        EnvMapSpec::check_rotate(s.envmap_rotate_deg)
            .map_err(|e| Error::invalid(e.message_with("sky.envmap_rotate_deg =")))?;
        EnvMapSpec::check_scale(s.envmap_scale)
            .map_err(|e| Error::invalid(e.message_with("sky.envmap_scale =")))?;
        BackgroundSpec::Map(EnvMapSpec {
            file: path_from_bytes(bytes)?,
            rotate_deg: s.envmap_rotate_deg,
            scale: s.envmap_scale,
        })
    };
    let irradiance = Vec3::from(s.sun_irradiance);
    let sun = (irradiance != Vec3::ZERO).then(|| SunSpec {
        direction: Vec3::from(s.sun_direction),
        irradiance,
        angle_deg: s.sun_angle_deg,
    });
    SkySpec { background, sun }.build().map_err(|e| match e {
        SkyError::Load { .. } | SkyError::Image { .. } => {
            Error::new(CLUSTRAY_ERROR_IO, format!("sky.envmap: {e}"))
        }
        SkyError::Invalid { .. } => Error::invalid(format!("sky: {e}")),
    })
}

/// Fills `*sky` with the default sky: black, no environment map (its scale 1 once one is
/// set), no sun.
///
/// Errors: `NULL_ARGUMENT`.
///
/// # Safety
/// `sky` is NULL or points to a writable `clustray_sky`.
#[no_mangle]
pub unsafe extern "C" fn clustray_sky_init(sky: *mut clustray_sky) -> clustray_error {
    guard(|| {
        if sky.is_null() {
            return Err(Error::null("sky"));
        }
        // SAFETY: non-NULL and writable by the caller's contract.
        unsafe { *sky = DEFAULT_SKY };
        Ok(())
    })
}

/// Makes a scene lit by `sky` instead of `scene`'s own sky (an OBJ's sidecar sky, or the
/// white environment of `clustray_scene_new_from_arrays`). The new scene shares `scene`'s
/// geometry, materials, camera and acceleration structure — nothing is copied or rebuilt — and
/// holds its own reference to them, so either may be released first. The environment map is
/// read here, once. On success `*out_scene` holds a new reference; on failure it is set to
/// NULL.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (not a live scene; a negative or non-finite
/// radiance, a zero sun direction, a sun diameter outside [0, 180), a bad map scale — the
/// message names the field), `IO` (the environment map cannot be read or decoded; the message
/// names the file).
///
/// # Safety
/// `scene` is NULL or a live scene; `sky` is NULL or readable, its `envmap` NULL or a
/// NUL-terminated string; `out_scene` is NULL or points to writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_new_with_sky(
    scene: *const clustray_scene,
    sky: *const clustray_sky,
    out_scene: *mut *mut clustray_scene,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract for `out_scene`.
        unsafe { clear_out(out_scene, "out_scene") }?;
        // SAFETY: the caller's contract.
        let s = unsafe { scene_ref(scene, "scene") }?;
        if sky.is_null() {
            return Err(Error::null("sky"));
        }
        // SAFETY: non-NULL and readable by the caller's contract; its `envmap` likewise.
        let built = unsafe { sky_from(&*sky) }?;
        // SAFETY: `out_scene` passed `clear_out` above; the caller's contract.
        unsafe { hand_out(out_scene, s.with_sky(built)) };
        Ok(())
    })
}

/// The caustics mode of a C description: its zero fields are the defaults, anything else must
/// be a valid value (checked by the one rule of [`crate::render::Caustics::validate`]).
fn caustics_from(c: &clustray_caustics) -> Result<crate::render::Caustics, Error> {
    use crate::render::{Caustics, PhotonParams};
    let caustics =
        match c.photons {
            0 if c.photons_per_pass == 0 && c.photon_radius == 0.0 => Caustics::Paths,
            0 => return Err(Error::invalid(
                "caustics.photons_per_pass and caustics.photon_radius need caustics.photons = 1",
            )),
            1 => Caustics::Photons(PhotonParams {
                per_pass: (c.photons_per_pass != 0).then_some(c.photons_per_pass),
                radius: (c.photon_radius != 0.0).then_some(c.photon_radius),
            }),
            other => {
                return Err(Error::invalid(format!(
                    "caustics.photons = {other} must be 0 (path tracing) or 1 (photons)"
                )))
            }
        };
    caustics.validate().map_err(|e| {
        let field = match e.setting {
            "photons" => "caustics.photons_per_pass =",
            _ => "caustics.photon_radius =",
        };
        Error::invalid(e.message_with(field))
    })?;
    Ok(caustics)
}

/// Makes a scene whose renders estimate the caustics layer as `caustics` says (photon maps
/// traced through the same ordered ray streams as the camera paths, or path tracing alone).
/// The new scene shares `scene`'s geometry, materials, camera, sky and acceleration structure
/// and holds its own reference to them, so either may be released first. On success
/// `*out_scene` holds a new reference; on failure it is set to NULL.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (not a live scene; `photons` not 0 or 1; a
/// negative or non-finite radius; photon knobs without `photons = 1` — the message names the
/// field).
///
/// # Safety
/// `scene` is NULL or a live scene; `caustics` is NULL or readable; `out_scene` is NULL or
/// points to writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_new_with_caustics(
    scene: *const clustray_scene,
    caustics: *const clustray_caustics,
    out_scene: *mut *mut clustray_scene,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract for `out_scene`.
        unsafe { clear_out(out_scene, "out_scene") }?;
        // SAFETY: the caller's contract.
        let s = unsafe { scene_ref(scene, "scene") }?;
        if caustics.is_null() {
            return Err(Error::null("caustics"));
        }
        // SAFETY: non-NULL and readable by the caller's contract.
        let mode = caustics_from(unsafe { &*caustics })?;
        // SAFETY: `out_scene` passed `clear_out` above; the caller's contract.
        unsafe { hand_out(out_scene, s.with_caustics(mode)) };
        Ok(())
    })
}
