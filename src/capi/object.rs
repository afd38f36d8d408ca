//! Devices and scenes: reference-counted opaque handles.
//!
//! A handle is an `Arc` turned into a raw pointer: `*_new` hands out one reference, `*_retain`
//! adds one, `*_release` drops one and frees the object with the last. A scene holds a
//! reference to its device, so releasing the device first is fine.

use super::backend::BackendKind;
use super::error::{
    clustray_error, guard, Error, CLUSTRAY_ERROR_BACKEND, CLUSTRAY_ERROR_IO,
    CLUSTRAY_ERROR_SCENE_LOAD,
};
use super::types::clustray_backend;
use crate::backend::Backend;
use crate::scene::{
    load_obj, load_scene, Aabb, CameraDesc, LoadOptions, Material, Mesh, Scene, SceneError,
    SidecarError,
};
use glam::Vec3;
use std::ffi::{c_char, CStr};
use std::path::PathBuf;
use std::sync::Arc;

const DEVICE_MAGIC: u64 = u64::from_le_bytes(*b"cryDEVIC");
const SCENE_MAGIC: u64 = u64::from_le_bytes(*b"crySCENE");

/// A device: the backend choice and the worker threads every call on its scenes runs on.
/// Opaque to C; safe to share between threads.
pub struct clustray_device {
    magic: u64,
    pub(crate) backend: BackendKind,
    pub(crate) pool: rayon::ThreadPool,
}

impl Drop for clustray_device {
    fn drop(&mut self) {
        // Best-effort detection of use after release: a stale handle no longer checks out.
        // Volatile: a plain store to memory about to be freed may be optimised away.
        // SAFETY: `self.magic` is a valid, aligned u64 field of the live object being dropped.
        unsafe { std::ptr::write_volatile(&mut self.magic, 0) };
    }
}

/// A scene: a triangle mesh with materials, a camera and a sky, and the backend's acceleration
/// structure over it. Immutable after creation; opaque to C; safe to trace from many threads.
/// Scenes made by `clustray_scene_new_with_sky` share the geometry and the acceleration
/// structure of the scene they come from.
pub struct clustray_scene {
    magic: u64,
    pub(crate) device: Arc<clustray_device>,
    pub(crate) scene: Arc<Scene>,
    pub(crate) bounds: Aabb,
    pub(crate) backend: Arc<dyn Backend>,
    /// The sky renders use instead of `scene.sky`.
    pub(crate) sky: Option<crate::sky::Sky>,
    /// How renders estimate the caustics layer.
    pub(crate) caustics: crate::render::Caustics,
}

impl clustray_scene {
    /// A scene sharing this one's geometry, device and acceleration structure, with `sky`.
    pub(crate) fn with_sky(&self, sky: crate::sky::Sky) -> clustray_scene {
        self.derived(Some(sky), self.caustics)
    }

    /// A scene sharing this one's geometry, device, acceleration structure and sky, whose
    /// renders estimate caustics by `caustics`.
    pub(crate) fn with_caustics(&self, caustics: crate::render::Caustics) -> clustray_scene {
        self.derived(self.sky.clone(), caustics)
    }

    /// A scene sharing this one's geometry, device and acceleration structure.
    fn derived(
        &self,
        sky: Option<crate::sky::Sky>,
        caustics: crate::render::Caustics,
    ) -> clustray_scene {
        clustray_scene {
            magic: SCENE_MAGIC,
            device: Arc::clone(&self.device),
            scene: Arc::clone(&self.scene),
            bounds: self.bounds,
            backend: Arc::clone(&self.backend),
            sky,
            caustics,
        }
    }
}

impl Drop for clustray_scene {
    fn drop(&mut self) {
        // As for the device: volatile, so that the store is not optimised away.
        // SAFETY: `self.magic` is a valid, aligned u64 field of the live object being dropped.
        unsafe { std::ptr::write_volatile(&mut self.magic, 0) };
    }
}

/// Borrows a device handle, rejecting NULL and pointers that are not a live device.
///
/// # Safety
/// `p` is NULL or a pointer returned by `clustray_device_new` whose references have not all
/// been released.
pub(crate) unsafe fn device_ref<'a>(
    p: *const clustray_device,
    what: &str,
) -> Result<&'a clustray_device, Error> {
    if p.is_null() {
        return Err(Error::null(what));
    }
    // SAFETY: the caller guarantees a live device; the magic check catches a scene (or other
    // pointer) passed by mistake, and usually a released device.
    let d = unsafe { &*p };
    if d.magic != DEVICE_MAGIC {
        return Err(Error::invalid(format!(
            "{what} is not a live clustray_device (released, or another kind of handle)"
        )));
    }
    Ok(d)
}

/// Borrows a scene handle, rejecting NULL and pointers that are not a live scene.
///
/// # Safety
/// `p` is NULL or a pointer returned by a `clustray_scene_new_*` function whose references
/// have not all been released.
pub(crate) unsafe fn scene_ref<'a>(
    p: *const clustray_scene,
    what: &str,
) -> Result<&'a clustray_scene, Error> {
    if p.is_null() {
        return Err(Error::null(what));
    }
    // SAFETY: as in `device_ref`.
    let s = unsafe { &*p };
    if s.magic != SCENE_MAGIC {
        return Err(Error::invalid(format!(
            "{what} is not a live clustray_scene (released, or another kind of handle)"
        )));
    }
    Ok(s)
}

/// Checks the out-parameter `out` (named `name` in the error) and sets it to NULL, so that every
/// error return leaves NULL behind.
///
/// # Safety
/// `out` is NULL or points to writable storage for one pointer.
pub(crate) unsafe fn clear_out<T>(out: *mut *mut T, name: &'static str) -> Result<(), Error> {
    if out.is_null() {
        return Err(Error::null(name));
    }
    // SAFETY: non-NULL, and writable by the caller's contract.
    unsafe { *out = std::ptr::null_mut() };
    Ok(())
}

/// Writes a new reference into an out-parameter.
///
/// # Safety
/// `out` is non-NULL (checked by [`clear_out`]) and points to writable storage for one pointer
/// (the documented contract of every `*_new`).
pub(crate) unsafe fn hand_out<T>(out: *mut *mut T, object: T) {
    // SAFETY: the caller's contract above.
    unsafe { *out = Arc::into_raw(Arc::new(object)) as *mut T };
}

/// Creates a device.
///
/// `backend` is `CLUSTRAY_BACKEND_EMBREE` or `CLUSTRAY_BACKEND_BVH`; `threads` is the number of
/// worker threads every call on the device's scenes uses (0 = one per core, at most 4096).
/// On success `*out_device` holds a new reference; release it with `clustray_device_release`.
/// On failure `*out_device` is set to NULL (when `out_device` is not NULL).
///
/// Errors: `NULL_ARGUMENT` (`out_device`), `INVALID_ARGUMENT` (unknown backend, too many
/// threads), `UNSUPPORTED` (backend not in this build), `BACKEND` (Embree failed to start).
///
/// # Safety
/// `out_device` is NULL or points to writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn clustray_device_new(
    backend: clustray_backend,
    threads: u32,
    out_device: *mut *mut clustray_device,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract for `out_device`.
        unsafe { clear_out(out_device, "out_device") }?;
        // 0 = one per core; then the rule every front end applies.
        let count = if threads == 0 {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        } else {
            threads as usize
        };
        crate::render::check_threads(count)
            .map_err(|e| Error::invalid(e.message_with("threads =")))?;
        let backend = BackendKind::new(backend, threads as usize)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads as usize)
            .thread_name(|i| format!("clustray-{i}"))
            .build()
            .map_err(|e| {
                Error::new(
                    CLUSTRAY_ERROR_BACKEND,
                    format!("cannot start worker threads: {e}"),
                )
            })?;
        // SAFETY: `out_device` passed `clear_out` above; the caller's contract.
        unsafe {
            hand_out(
                out_device,
                clustray_device {
                    magic: DEVICE_MAGIC,
                    backend,
                    pool,
                },
            )
        };
        Ok(())
    })
}

/// Adds a reference to a device.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (not a live device).
///
/// # Safety
/// `device` is NULL or a live device handle.
#[no_mangle]
pub unsafe extern "C" fn clustray_device_retain(device: *mut clustray_device) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract.
        unsafe { device_ref(device, "device") }?;
        // SAFETY: `device` came from `Arc::into_raw` and holds at least one reference.
        unsafe { Arc::increment_strong_count(device as *const clustray_device) };
        Ok(())
    })
}

/// Drops a reference to a device; the last one frees it (after its scenes are released).
/// The handle must not be used again by the code that owned this reference.
///
/// Errors: `NULL_ARGUMENT` (nothing is done), `INVALID_ARGUMENT` (not a live device).
///
/// # Safety
/// `device` is NULL or a live device handle, and this reference is not used afterwards.
#[no_mangle]
pub unsafe extern "C" fn clustray_device_release(device: *mut clustray_device) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract.
        unsafe { device_ref(device, "device") }?;
        // SAFETY: `device` came from `Arc::into_raw`; this gives back exactly one reference.
        drop(unsafe { Arc::from_raw(device as *const clustray_device) });
        Ok(())
    })
}

/// Adds a reference to a scene.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (not a live scene).
///
/// # Safety
/// `scene` is NULL or a live scene handle.
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_retain(scene: *mut clustray_scene) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract.
        unsafe { scene_ref(scene, "scene") }?;
        // SAFETY: `scene` came from `Arc::into_raw` and holds at least one reference.
        unsafe { Arc::increment_strong_count(scene as *const clustray_scene) };
        Ok(())
    })
}

/// Drops a reference to a scene; the last one frees it and its acceleration structure.
///
/// Errors: `NULL_ARGUMENT` (nothing is done), `INVALID_ARGUMENT` (not a live scene).
///
/// # Safety
/// `scene` is NULL or a live scene handle, and this reference is not used afterwards (in
/// particular, no other thread is still tracing with it).
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_release(scene: *mut clustray_scene) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract.
        unsafe { scene_ref(scene, "scene") }?;
        // SAFETY: `scene` came from `Arc::into_raw`; this gives back exactly one reference.
        drop(unsafe { Arc::from_raw(scene as *const clustray_scene) });
        Ok(())
    })
}

/// Maps a loader error to a status code; the message names the file.
fn scene_error(e: SceneError) -> Error {
    let code = match &e {
        SceneError::Io { .. } | SceneError::Sidecar(SidecarError::Io { .. }) => CLUSTRAY_ERROR_IO,
        _ => CLUSTRAY_ERROR_SCENE_LOAD,
    };
    Error::new(code, e.to_string())
}

/// Builds the backend over `scene` on `device`'s threads and hands out a scene handle.
///
/// # Safety
/// `device_ptr` is the live device `device` borrows from, and `out_scene` passed [`clear_out`]
/// and points to writable storage for one pointer.
unsafe fn finish_scene(
    device: &clustray_device,
    device_ptr: *mut clustray_device,
    scene: Scene,
    out_scene: *mut *mut clustray_scene,
) -> Result<(), Error> {
    let backend: Arc<dyn Backend> = device.pool.install(|| device.backend.build(&scene))?.into();
    let bounds = scene.mesh.bounds();
    // SAFETY: `device_ptr` is the live device just borrowed; the new reference is owned by the
    // scene and given back when the scene is freed.
    let device_arc = unsafe {
        Arc::increment_strong_count(device_ptr as *const clustray_device);
        Arc::from_raw(device_ptr as *const clustray_device)
    };
    // SAFETY: the caller's contract for `out_scene`.
    unsafe {
        hand_out(
            out_scene,
            clustray_scene {
                magic: SCENE_MAGIC,
                device: device_arc,
                scene: Arc::new(scene),
                bounds,
                backend,
                sky: None,
                caustics: crate::render::Caustics::Paths,
            },
        )
    };
    Ok(())
}

/// Loads a Wavefront OBJ (with its MTL materials and the optional `.toml` sidecar beside it,
/// which sets the default camera) and builds the device's acceleration structure over it.
/// The file is read as OBJ whatever its name; [`clustray_scene_new_from_file`] also reads
/// glTF.
///
/// `path` is a NUL-terminated file name (bytes passed to the OS as they are). On success
/// `*out_scene` holds a new reference; on failure it is set to NULL.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (not a live device), `IO` (the file cannot be
/// read; the message names it), `SCENE_LOAD` (malformed OBJ or sidecar, no triangles),
/// `BACKEND`.
///
/// # Safety
/// `device` is NULL or a live device; `path` is NULL or a NUL-terminated string; `out_scene`
/// is NULL or points to writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_new_from_obj(
    device: *mut clustray_device,
    path: *const c_char,
    out_scene: *mut *mut clustray_scene,
) -> clustray_error {
    // SAFETY: the caller's contract, passed on.
    unsafe { scene_from_path(device, path, out_scene, load_obj) }
}

/// Loads a scene file of any format clustray reads, as `clustray render` does: glTF 2.0
/// (`.gltf`, `.glb`; its first camera is the default camera) or else Wavefront OBJ, with the
/// optional `.toml` sidecar beside it, and builds the device's acceleration structure over it.
///
/// Arguments, results and errors as [`clustray_scene_new_from_obj`]'s (`SCENE_LOAD` also for
/// malformed glTF, or a glTF that requires an extension clustray does not read).
///
/// # Safety
/// As [`clustray_scene_new_from_obj`].
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_new_from_file(
    device: *mut clustray_device,
    path: *const c_char,
    out_scene: *mut *mut clustray_scene,
) -> clustray_error {
    // SAFETY: the caller's contract, passed on.
    unsafe { scene_from_path(device, path, out_scene, load_scene) }
}

/// The body of the `clustray_scene_new_from_*` functions, loading with `load`.
///
/// # Safety
/// As [`clustray_scene_new_from_obj`].
unsafe fn scene_from_path(
    device: *mut clustray_device,
    path: *const c_char,
    out_scene: *mut *mut clustray_scene,
    load: fn(&std::path::Path, &LoadOptions) -> Result<Scene, SceneError>,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract for `out_scene`.
        unsafe { clear_out(out_scene, "out_scene") }?;
        // SAFETY: the caller's contract.
        let dev = unsafe { device_ref(device, "device") }?;
        if path.is_null() {
            return Err(Error::null("path"));
        }
        // SAFETY: non-NULL and NUL-terminated by the caller's contract.
        let bytes = unsafe { CStr::from_ptr(path) }.to_bytes();
        let path = path_from_bytes(bytes)?;
        let scene = load(&path, &LoadOptions::default()).map_err(scene_error)?;
        // SAFETY: `dev` is borrowed from `device`; `out_scene` passed `clear_out`.
        unsafe { finish_scene(dev, device, scene, out_scene) }
    })
}

#[cfg(unix)]
pub(crate) fn path_from_bytes(bytes: &[u8]) -> Result<PathBuf, Error> {
    use std::os::unix::ffi::OsStrExt;
    if bytes.is_empty() {
        return Err(Error::invalid("path is empty"));
    }
    Ok(PathBuf::from(std::ffi::OsStr::from_bytes(bytes)))
}

#[cfg(not(unix))]
pub(crate) fn path_from_bytes(bytes: &[u8]) -> Result<PathBuf, Error> {
    match std::str::from_utf8(bytes) {
        Ok("") => Err(Error::invalid("path is empty")),
        Ok(s) => Ok(PathBuf::from(s)),
        Err(_) => Err(Error::invalid("path is not valid UTF-8")),
    }
}

/// Builds a [`Scene`] from caller arrays (already turned into slices), validating them.
pub(crate) fn scene_from_arrays(positions: &[f32], indices: &[u32]) -> Result<Scene, Error> {
    let nverts = positions.len() / 3;
    if let Some(i) = positions.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid(format!(
            "positions[{i}] = {} is not finite (vertex {})",
            positions[i],
            i / 3
        )));
    }
    if let Some(i) = indices.iter().position(|&x| x as usize >= nverts) {
        return Err(Error::invalid(format!(
            "indices[{i}] = {} (triangle {}) is out of range: there are {nverts} vertices",
            indices[i],
            i / 3
        )));
    }
    // Rendering reads the mesh at random, hit by hit: huge pages, as the OBJ loader's mesh.
    let ntris = indices.len() / 3;
    let mut mesh = Mesh {
        positions: crate::memory::huge_vec(nverts),
        normals: None,
        uvs: None,
        indices: crate::memory::huge_vec(ntris),
        material_ids: crate::memory::huge_vec(ntris),
        instancing: Default::default(),
    };
    mesh.positions
        .extend(positions.chunks_exact(3).map(|p| [p[0], p[1], p[2]]));
    mesh.indices
        .extend(indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]));
    mesh.material_ids.resize(ntris, 0);
    let camera = CameraDesc::framing(&mesh.bounds());
    Ok(Scene {
        mesh,
        materials: vec![Material::default_grey()],
        camera,
        sky: crate::sky::Sky::constant(Vec3::ONE),
        punctual_lights: Vec::new(),
        warnings: Vec::new(),
    })
}

/// Creates a scene from caller-owned arrays, which are **copied**: the caller may free or
/// change them as soon as this returns.
///
/// `positions` holds `nverts` vertices as `x, y, z` floats (`3 * nverts` floats, all finite);
/// `indices` holds `ntris` triangles as three vertex indices each (`3 * ntris` values, each
/// below `nverts`). `ntris` must be at least 1. The scene gets one grey Lambertian material,
/// a white environment (radiance 1, so `clustray_render` gives an ambient-occlusion-like
/// image), and a camera framing the mesh from +z. On success `*out_scene` holds a new
/// reference; on failure it is set to NULL.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (no triangle, sizes overflow, non-finite
/// position, index out of range; the message names the element), `BACKEND`.
///
/// # Safety
/// `device` is NULL or a live device; `positions` is NULL or points to `3 * nverts` readable
/// floats; `indices` is NULL or points to `3 * ntris` readable `uint32_t`; `out_scene` is NULL
/// or points to writable storage for one pointer.
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_new_from_arrays(
    device: *mut clustray_device,
    positions: *const f32,
    nverts: usize,
    indices: *const u32,
    ntris: usize,
    out_scene: *mut *mut clustray_scene,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract for `out_scene`.
        unsafe { clear_out(out_scene, "out_scene") }?;
        // SAFETY: the caller's contract.
        let dev = unsafe { device_ref(device, "device") }?;
        if positions.is_null() {
            return Err(Error::null("positions"));
        }
        if indices.is_null() {
            return Err(Error::null("indices"));
        }
        if ntris == 0 {
            return Err(Error::invalid(
                "ntris = 0: a scene needs at least one triangle",
            ));
        }
        let too_big = |what: &str, n: usize| {
            Error::invalid(format!("{what} = {n} is too large (at most 2^32 - 1)"))
        };
        if nverts > u32::MAX as usize {
            return Err(too_big("nverts", nverts));
        }
        if ntris > u32::MAX as usize {
            return Err(too_big("ntris", ntris));
        }
        let nfloats = nverts
            .checked_mul(3)
            .ok_or_else(|| too_big("nverts", nverts))?;
        let nidx = ntris
            .checked_mul(3)
            .ok_or_else(|| too_big("ntris", ntris))?;
        // SAFETY: non-NULL; the caller guarantees `3 * nverts` readable floats (f32 has no
        // invalid bit patterns), not mutated during the call.
        let pos = unsafe { std::slice::from_raw_parts(positions, nfloats) };
        // SAFETY: as above for `3 * ntris` indices.
        let idx = unsafe { std::slice::from_raw_parts(indices, nidx) };
        let scene = scene_from_arrays(pos, idx)?;
        // SAFETY: `dev` is borrowed from `device`; `out_scene` passed `clear_out`.
        unsafe { finish_scene(dev, device, scene, out_scene) }
    })
}

/// Number of triangles of a scene, written to `*out_count`.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (not a live scene).
///
/// # Safety
/// `scene` is NULL or a live scene; `out_count` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_triangle_count(
    scene: *const clustray_scene,
    out_count: *mut usize,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract.
        let s = unsafe { scene_ref(scene, "scene") }?;
        if out_count.is_null() {
            return Err(Error::null("out_count"));
        }
        // SAFETY: non-NULL and writable by the caller's contract.
        unsafe { *out_count = s.scene.mesh.triangle_count() };
        Ok(())
    })
}

/// The scene's default camera (from the OBJ's sidecar, or framing the mesh), written to
/// `*out_camera`: a starting point for `clustray_render_options.camera`.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (not a live scene).
///
/// # Safety
/// `scene` is NULL or a live scene; `out_camera` is NULL or writable.
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_camera(
    scene: *const clustray_scene,
    out_camera: *mut super::types::clustray_camera,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract.
        let s = unsafe { scene_ref(scene, "scene") }?;
        if out_camera.is_null() {
            return Err(Error::null("out_camera"));
        }
        let c = &s.scene.camera;
        // SAFETY: non-NULL and writable by the caller's contract.
        unsafe {
            *out_camera = super::types::clustray_camera {
                position: c.position.to_array(),
                target: c.target.to_array(),
                up: c.up.to_array(),
                fov_y_deg: c.fov_y_deg,
            }
        };
        Ok(())
    })
}

/// The axis-aligned bounds of the scene's triangles, written to `out_min[0..3]` and
/// `out_max[0..3]`.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (not a live scene).
///
/// # Safety
/// `scene` is NULL or a live scene; `out_min` and `out_max` are NULL or point to three
/// writable floats each.
#[no_mangle]
pub unsafe extern "C" fn clustray_scene_bounds(
    scene: *const clustray_scene,
    out_min: *mut f32,
    out_max: *mut f32,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract.
        let s = unsafe { scene_ref(scene, "scene") }?;
        if out_min.is_null() {
            return Err(Error::null("out_min"));
        }
        if out_max.is_null() {
            return Err(Error::null("out_max"));
        }
        // SAFETY: non-NULL; three writable floats each by the caller's contract.
        unsafe {
            std::ptr::copy_nonoverlapping(s.bounds.min.to_array().as_ptr(), out_min, 3);
            std::ptr::copy_nonoverlapping(s.bounds.max.to_array().as_ptr(), out_max, 3);
        }
        Ok(())
    })
}
