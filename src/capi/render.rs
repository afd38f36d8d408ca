//! Rendering a scene with the wavefront path tracer into caller buffers.

use super::error::{
    clustray_error, guard, Error, CLUSTRAY_ERROR_BUFFER_TOO_SMALL, CLUSTRAY_ERROR_CANCELLED,
};
use super::object::{clustray_scene, scene_ref};
use super::trace::{cluster_params, option_name, order_from, slice_out};
use super::types::{clustray_camera, clustray_render_options, CLUSTRAY_ORDER_AUTO};
use crate::render::{render, Control, Layer, RenderSettings};
use crate::scene::CameraDesc;
use glam::Vec3;
use std::mem::MaybeUninit;

/// The default render options.
pub(crate) const DEFAULT_RENDER_OPTIONS: clustray_render_options = clustray_render_options {
    width: 256,
    height: 256,
    spp: 16,
    max_depth: 8,
    order: CLUSTRAY_ORDER_AUTO,
    cluster_angle_deg: 0.0,
    cluster_cells: 0,
    max_cluster: 0,
    seed: 0,
    use_camera: 0,
    camera: clustray_camera {
        position: [0.0, 0.0, 5.0],
        target: [0.0, 0.0, 0.0],
        up: [0.0, 1.0, 0.0],
        fov_y_deg: 40.0,
    },
    progress: None,
    progress_user: std::ptr::null_mut(),
    cancel: std::ptr::null(),
};

/// A validated camera from the C struct: [`CameraDesc::check`], the rule every front end
/// applies, its fields named as the struct's (`camera.fov_y_deg` for the field of view).
fn camera_from(c: &clustray_camera) -> Result<CameraDesc, Error> {
    let desc = CameraDesc {
        position: Vec3::from(c.position),
        target: Vec3::from(c.target),
        up: Vec3::from(c.up),
        fov_y_deg: c.fov_y_deg,
    };
    desc.check().map_err(|e| {
        let field = if e.setting == "camera.fov" {
            "camera.fov_y_deg"
        } else {
            e.setting
        };
        Error::invalid(e.message_with(field))
    })?;
    Ok(desc)
}

/// Renders `scene` with `o` into `rgba` (and `layers`, `aovs`), all possibly uninitialised.
pub(crate) fn render_into(
    scene: &clustray_scene,
    o: &clustray_render_options,
    rgba: &mut [MaybeUninit<f32>],
    layers: Option<&mut [MaybeUninit<f32>]>,
    aovs: Option<&mut [MaybeUninit<f32>]>,
) -> Result<(), Error> {
    let settings = RenderSettings {
        width: o.width,
        height: o.height,
        spp: o.spp,
        max_depth: o.max_depth,
        order: order_from(o.order)?,
        cluster: cluster_params(
            &scene.device.backend,
            o.cluster_angle_deg,
            o.cluster_cells,
            o.max_cluster,
        )?,
        seed: o.seed,
        ..RenderSettings::default()
    };
    settings
        .validate()
        .map_err(|e| Error::invalid(e.message_with(option_name(e.setting))))?;
    let camera = match o.use_camera {
        0 => None,
        1 => Some(camera_from(&o.camera)?),
        other => {
            return Err(Error::invalid(format!(
                "use_camera = {other} must be 0 (the scene's camera) or 1"
            )))
        }
    };
    let pixels = o.width as usize * o.height as usize;
    let need = pixels * 4;
    if rgba.len() < need {
        return Err(Error::new(
            CLUSTRAY_ERROR_BUFFER_TOO_SMALL,
            format!(
                "rgba_len = {} floats is too small for {}x{} RGBA: need {need}",
                rgba.len(),
                o.width,
                o.height
            ),
        ));
    }
    if let Some(a) = &aovs {
        if a.len() < 3 * need {
            return Err(Error::new(
                CLUSTRAY_ERROR_BUFFER_TOO_SMALL,
                format!(
                    "aovs_len = {} floats is too small for 3 AOVs of {}x{}: need {}",
                    a.len(),
                    o.width,
                    o.height,
                    3 * need
                ),
            ));
        }
    }
    if let Some(l) = &layers {
        if l.len() < 4 * need {
            return Err(Error::new(
                CLUSTRAY_ERROR_BUFFER_TOO_SMALL,
                format!(
                    "layers_len = {} floats is too small for 4 layers of {}x{} RGBA: need {}",
                    l.len(),
                    o.width,
                    o.height,
                    4 * need
                ),
            ));
        }
    }
    let settings = RenderSettings {
        camera,
        sky: scene.sky.clone(),
        caustics: scene.caustics,
        ..settings
    };
    let cancel_flag = o.cancel;
    // SAFETY: the host's contract (`clustray_render_options::cancel`): NULL or an `int32_t` that
    // lives for the whole call and is only written atomically; `AtomicI32` has the same size and
    // alignment as `i32`.
    let cancel_atomic = unsafe { cancel_flag.cast::<std::sync::atomic::AtomicI32>().as_ref() };
    let cancel_test =
        move || cancel_atomic.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed) != 0);
    let (callback, user) = (o.progress, o.progress_user as usize);
    let mut progress = move |f: f64| {
        if let Some(cb) = callback {
            // SAFETY: the host gave this function for this purpose, with `user` as its
            // argument; it is called on one thread at a time (the render's calling thread).
            unsafe { cb(f as f32, user as *mut std::ffi::c_void) };
        }
    };
    let result = scene.device.pool.install(|| {
        render(
            &scene.scene,
            scene.backend.as_ref(),
            &settings,
            &mut Control {
                progress: Some(&mut progress),
                cancel: Some(&cancel_test),
            },
        )
    });
    let (film, _stats) = match result {
        Ok(r) => r,
        Err(crate::Error::Cancelled) => {
            return Err(Error::new(
                CLUSTRAY_ERROR_CANCELLED,
                "the render was cancelled by the host's cancel flag",
            ))
        }
        Err(e) => return Err(Error::invalid(e.to_string())),
    };
    let write = |out: &mut [MaybeUninit<f32>], px: &[Vec3]| {
        for (o, p) in out.chunks_exact_mut(4).zip(px) {
            o[0].write(p.x);
            o[1].write(p.y);
            o[2].write(p.z);
            o[3].write(1.0);
        }
    };
    write(&mut rgba[..need], &film.beauty_mean());
    if let Some(l) = layers {
        for (k, layer) in [
            Layer::Direct,
            Layer::Specular,
            Layer::Indirect,
            Layer::Caustics,
        ]
        .into_iter()
        .enumerate()
        {
            write(&mut l[k * need..(k + 1) * need], &film.layer_mean(layer));
        }
    }
    if let Some(a) = aovs {
        write(&mut a[..need], &film.albedo_mean());
        write(&mut a[need..2 * need], &film.normal_mean());
        let depth: Vec<Vec3> = film.depth_mean().into_iter().map(Vec3::splat).collect();
        write(&mut a[2 * need..3 * need], &depth);
    }
    Ok(())
}

/// Fills `*opts` with the default render options (256x256, 16 spp, max depth 8, automatic
/// order, the default cluster shape, seed 0, the scene's camera, no progress callback, no
/// cancel flag).
///
/// Errors: `NULL_ARGUMENT`.
///
/// # Safety
/// `opts` is NULL or points to a writable `clustray_render_options`.
#[no_mangle]
pub unsafe extern "C" fn clustray_render_options_init(
    opts: *mut clustray_render_options,
) -> clustray_error {
    guard(|| {
        if opts.is_null() {
            return Err(Error::null("opts"));
        }
        // SAFETY: non-NULL and writable by the caller's contract.
        unsafe { *opts = DEFAULT_RENDER_OPTIONS };
        Ok(())
    })
}

/// Renders `scene` with clustray's wavefront path tracer (Monte Carlo, next-event estimation,
/// the scene's materials and emitters; scenes from arrays are lit by a white environment).
///
/// Writes the mean linear radiance of each pixel as `R, G, B, 1` floats into `rgba`, rows top
/// to bottom, `width * height * 4` floats (`rgba_len` is the buffer's length in floats and
/// must be at least that). `layers` is NULL or receives the four light layers one after the
/// other (direct, specular, indirect, caustics), each `width * height * 4` floats laid out like
/// `rgba`, so `layers_len >= 16 * width * height`; the layers sum to the beauty image. `aovs` is
/// NULL or receives the first-hit AOVs the same way, `aovs_len >= 12 * width * height`: the
/// albedo (`R, G, B, 1`), the shading normal (`X, Y, Z, 1`, a mean of unit normals) and the
/// distance to the first hit (`D, D, D, 1`, 0 where the camera ray hits nothing).
/// `opts` is NULL (defaults) or filled by `clustray_render_options_init`. The image depends on
/// the seed only, not on the order or the thread count. Blocks until done; runs on the
/// device's threads; concurrent calls on one scene are allowed.
///
/// Errors: `NULL_ARGUMENT`, `INVALID_ARGUMENT` (bad option, the message names it),
/// `BUFFER_TOO_SMALL`, `CANCELLED` (the options' cancel flag was set). On error the buffers
/// are left unchanged.
///
/// # Safety
/// `scene` is NULL or a live scene; `opts` is NULL or readable (its `cancel`, when not NULL,
/// stays valid for the call); `rgba` points to `rgba_len` writable floats; `layers` and `aovs`
/// are NULL or point to `layers_len` / `aovs_len` writable floats; the buffers do not overlap.
#[no_mangle]
pub unsafe extern "C" fn clustray_render(
    scene: *const clustray_scene,
    opts: *const clustray_render_options,
    rgba: *mut f32,
    rgba_len: usize,
    layers: *mut f32,
    layers_len: usize,
    aovs: *mut f32,
    aovs_len: usize,
) -> clustray_error {
    guard(|| {
        // SAFETY: the caller's contract.
        let s = unsafe { scene_ref(scene, "scene") }?;
        // SAFETY: NULL or readable.
        let o = unsafe { opts.as_ref() }.unwrap_or(&DEFAULT_RENDER_OPTIONS);
        if rgba.is_null() {
            return Err(Error::null("rgba"));
        }
        // SAFETY: non-NULL; `rgba_len` writable floats by the caller's contract.
        let rgba = unsafe { slice_out(rgba, rgba_len, "rgba") }?;
        let layers = if layers.is_null() {
            None
        } else {
            // SAFETY: non-NULL; `layers_len` writable floats, not overlapping `rgba`.
            Some(unsafe { slice_out(layers, layers_len, "layers") }?)
        };
        let aovs = if aovs.is_null() {
            None
        } else {
            // SAFETY: non-NULL; `aovs_len` writable floats, not overlapping the others.
            Some(unsafe { slice_out(aovs, aovs_len, "aovs") }?)
        };
        render_into(s, o, rgba, layers, aovs)
    })
}
