//! The plain-data types of the C ABI: enumerations as integer typedefs with named constants
//! (so an out-of-range value from C is an `INVALID_ARGUMENT`, never undefined behaviour), rays,
//! hits and option structs.

use std::ffi::{c_char, c_void};

/// Tracing backend of a device.
pub type clustray_backend = u32;
/// Embree 3 (the default).
pub const CLUSTRAY_BACKEND_EMBREE: clustray_backend = 0;
/// clustray's pure-Rust BVH with cluster traversal.
pub const CLUSTRAY_BACKEND_BVH: clustray_backend = 1;

/// The order in which a batch of rays is traced. Results never depend on it; only speed does.
pub type clustray_order = u32;
/// Clustered where it pays (scenes of at least 2M triangles with at least 256K rays in a
/// batch or depth), the caller's (or pixel) order otherwise: the default.
pub const CLUSTRAY_ORDER_AUTO: clustray_order = 0;
/// The caller's order (for renders: pixel order, in batches of tiles).
pub const CLUSTRAY_ORDER_GENERATION: clustray_order = 1;
/// A deterministic shuffle (the incoherent baseline).
pub const CLUSTRAY_ORDER_RANDOM: clustray_order = 2;
/// Clustered by (direction cell, origin cell), as in the paper.
pub const CLUSTRAY_ORDER_CLUSTERED: clustray_order = 3;

/// A render's progress callback: `fraction` of the samples done (0 to 1, never decreasing),
/// and the `progress_user` pointer of the options. It must return normally: a C++ exception (or
/// `longjmp`) leaving it unwinds through the library's frames, which is undefined behaviour, so
/// a C++ host catches everything inside its callback (and may set the cancel flag there).
pub type clustray_progress_fn = Option<unsafe extern "C" fn(fraction: f32, user: *mut c_void)>;

/// Primitive id of a hit record that hit nothing (`UINT32_MAX`).
pub const CLUSTRAY_INVALID_ID: u32 = u32::MAX;

/// `cluster_cells` value that asks for an origin grid derived from the batch size (what 0
/// gives on an Embree device; on a BVH device 0 gives its default of 8 cells per axis).
pub const CLUSTRAY_CLUSTER_CELLS_DERIVED: u32 = u32::MAX;

/// Version of the binary interface; the shared library's SONAME is `libclustray.so.<this>`.
/// 1: `CLUSTRAY_ORDER_AUTO` is 0 (clustered became 3), `clustray_render_options` gained the
/// progress callback and cancel flag, `clustray_render` the AOV buffer.
pub const CLUSTRAY_ABI_VERSION: u32 = 1;

/// A ray: points `origin + t * direction` for `t` in `[tnear, tfar]`.
///
/// The direction need not be normalised (`t` is then in units of its length). `tfar` may be
/// `INFINITY`. A ray whose origin or direction has a NaN or infinite component, whose
/// direction is zero, whose `tnear` or `tfar` is NaN, or whose `tnear > tfar` is *invalid*:
/// it is not traced and reports a miss (closest hit) or "not occluded" (occlusion). A negative
/// `tnear` is treated as 0.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct clustray_ray {
    /// Origin x, y, z.
    pub origin: [f32; 3],
    /// Start of the interval.
    pub tnear: f32,
    /// Direction x, y, z.
    pub direction: [f32; 3],
    /// End of the interval.
    pub tfar: f32,
}

/// The closest hit of one ray.
///
/// On a miss: `t = INFINITY`, `primitive = CLUSTRAY_INVALID_ID`, `u = v = 0`, `normal = 0`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct clustray_hit {
    /// Distance along the ray, in units of the ray direction's length.
    pub t: f32,
    /// Index of the triangle hit (the OBJ's faces after triangulation, or the caller's index
    /// array), or `CLUSTRAY_INVALID_ID`. In a glTF scene whose meshes are instanced (a mesh
    /// several nodes use), the stored triangle of the mesh: which placement was hit is not
    /// reported (this struct has no field for it; adding one changes the ABI).
    pub primitive: u32,
    /// Barycentric weight of the triangle's second vertex.
    pub u: f32,
    /// Barycentric weight of the triangle's third vertex.
    pub v: f32,
    /// Unnormalised geometric normal, `cross(v1 - v0, v2 - v0)` (Embree's `Ng`), in scene
    /// space (an instance's placed by its transform).
    pub normal: [f32; 3],
}

/// Options of `clustray_trace` and `clustray_occluded`; initialise with
/// `clustray_trace_options_init` (or zero it: all-zero options are the defaults), then change
/// what you need. Passing NULL uses the defaults.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct clustray_trace_options {
    /// Trace order (default `CLUSTRAY_ORDER_AUTO`).
    pub order: clustray_order,
    /// Direction-cell width epsilon in degrees, in (0, 90]; 0 (the default) means 45.
    pub cluster_angle_deg: f32,
    /// Origin grid cells per axis, at most 1024, or `CLUSTRAY_CLUSTER_CELLS_DERIVED` (from the
    /// batch size); 0 (the default) means 8.
    pub cluster_cells: u32,
    /// Largest cluster, larger ones are split; 0 (the default) means 4096.
    pub max_cluster: u32,
    /// Varies the random order between batches (default 0).
    pub seed: u64,
}

/// A pinhole camera.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct clustray_camera {
    /// Eye position.
    pub position: [f32; 3],
    /// Point looked at (must differ from `position`).
    pub target: [f32; 3],
    /// Up vector.
    pub up: [f32; 3],
    /// Vertical field of view in degrees, in (0, 180).
    pub fov_y_deg: f32,
}

/// Options of `clustray_render`; initialise with `clustray_render_options_init`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct clustray_render_options {
    /// Image width in pixels, 1..=65536 (default 256).
    pub width: u32,
    /// Image height in pixels, 1..=65536 (default 256).
    pub height: u32,
    /// Samples per pixel, 1..=1048576 (default 16).
    pub spp: u32,
    /// Maximum scattering events per path, at most 1024 (default 8; 0 = emitters only).
    pub max_depth: u32,
    /// Ray order of every depth (default `CLUSTRAY_ORDER_AUTO`).
    pub order: clustray_order,
    /// Direction-cell width epsilon in degrees, in (0, 90]; 0 (the default) means 45.
    pub cluster_angle_deg: f32,
    /// Origin grid cells per axis, at most 1024, or `CLUSTRAY_CLUSTER_CELLS_DERIVED`; 0 (the
    /// default) means 8.
    pub cluster_cells: u32,
    /// Largest cluster; 0 (the default) means 4096.
    pub max_cluster: u32,
    /// Random seed (default 0). The image depends on it, never on order or thread count.
    pub seed: u32,
    /// 0: the scene's camera (the OBJ's `.toml` sidecar, else one framing the scene);
    /// 1: `camera` below (default 0).
    pub use_camera: u32,
    /// The camera used when `use_camera` is 1.
    pub camera: clustray_camera,
    /// NULL (the default) or called with the fraction done, on one of the device's threads,
    /// never two calls at once, after every depth of every pass (every few thousand pixels in
    /// pixel order). It must not call back into clustray with this scene.
    pub progress: clustray_progress_fn,
    /// Passed to `progress`.
    pub progress_user: *mut c_void,
    /// NULL (the default) or a flag the host may set to non-zero from any thread (with an
    /// atomic store: `std::atomic<int32_t>` / `_Atomic int32_t`) to stop the render: it then
    /// returns `CLUSTRAY_ERROR_CANCELLED` within one depth of one pass, having written nothing.
    pub cancel: *const i32,
}

/// The light from outside a scene (`clustray_scene_new_with_sky`): a constant background or an
/// equirectangular environment map, and an optional sun. Initialise with `clustray_sky_init`;
/// all-zero is the default, a black sky with no sun.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct clustray_sky {
    /// Constant background radiance, linear RGB, finite and non-negative; used when `envmap`
    /// is NULL (default black).
    pub environment: [f32; 3],
    /// NULL (the default) or the path of an equirectangular `.exr` or `.hdr` environment map
    /// (NUL-terminated; +y up, the map's centre towards -z), importance-sampled. It is read
    /// once, by `clustray_scene_new_with_sky`.
    pub envmap: *const c_char,
    /// Rotation of the map about +y, degrees (default 0).
    pub envmap_rotate_deg: f32,
    /// Scale of the map's radiance, finite and non-negative (default 1; 0 makes the map black,
    /// as `--envmap-scale 0` and the sidecar's `envmap.scale = 0` do).
    pub envmap_scale: f32,
    /// Direction towards the sun (need not be unit length; must be non-zero when the sun is on).
    pub sun_direction: [f32; 3],
    /// Irradiance the sun gives a surface facing it, linear RGB, finite and non-negative, as
    /// Mitsuba's `directional` emitter; all zero (the default) means no sun.
    pub sun_irradiance: [f32; 3],
    /// Apparent diameter of the sun in degrees, in [0, 180); 0 (the default) is a delta light.
    pub sun_angle_deg: f32,
}

/// How renders of a scene made by `clustray_scene_new_with_caustics` estimate the caustics
/// layer (`--caustics`, `--photons`, `--photon-radius` of the command line). All-zero is the
/// default: path tracing alone.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default)]
pub struct clustray_caustics {
    /// 0: path tracing alone; 1: photons (a progressive photon map per sample of a pixel,
    /// traced from the emissive triangles and the sky).
    pub photons: u32,
    /// Photons emitted per photon pass; 0 (the default): one per four pixels, at least 4096.
    pub photons_per_pass: u32,
    /// The first pass's lookup radius in scene units, positive and finite; 0 (the default):
    /// 1/64 of the scene's bounding box diagonal.
    pub photon_radius: f32,
}
