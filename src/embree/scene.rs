//! Embree scenes: triangle geometry from our own arrays, commit; the queries are in `query.rs`.

use super::device::{Device, EmbreeError};
use crate::ray::HitFilter;
use clustray_sys::embree as rtc;
use std::sync::Arc;

/// Embree's BVH build quality.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BuildQuality {
    /// Fast build, slower traversal.
    Low,
    /// Embree's default balance.
    Medium,
    /// Spatial splits; slowest build, fastest traversal.
    #[default]
    High,
    /// Refit only; valid for geometries, rejected by Embree for scenes.
    Refit,
}

impl BuildQuality {
    fn raw(self) -> rtc::RTCBuildQuality {
        match self {
            BuildQuality::Low => rtc::RTCBuildQuality_RTC_BUILD_QUALITY_LOW,
            BuildQuality::Medium => rtc::RTCBuildQuality_RTC_BUILD_QUALITY_MEDIUM,
            BuildQuality::High => rtc::RTCBuildQuality_RTC_BUILD_QUALITY_HIGH,
            BuildQuality::Refit => rtc::RTCBuildQuality_RTC_BUILD_QUALITY_REFIT,
        }
    }
}

/// Embree scene flags (`RTC_SCENE_FLAG_*`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct SceneFlags {
    /// Prefer a compact BVH over speed.
    pub compact: bool,
    /// Accept a more robust, slightly slower traversal (no missed edges between triangles).
    pub robust: bool,
    /// The scene will be updated often (faster builds).
    pub dynamic: bool,
}

impl SceneFlags {
    fn raw(self) -> rtc::RTCSceneFlags {
        let mut f = rtc::RTCSceneFlags_RTC_SCENE_FLAG_NONE;
        if self.compact {
            f |= rtc::RTCSceneFlags_RTC_SCENE_FLAG_COMPACT;
        }
        if self.robust {
            f |= rtc::RTCSceneFlags_RTC_SCENE_FLAG_ROBUST;
        }
        if self.dynamic {
            f |= rtc::RTCSceneFlags_RTC_SCENE_FLAG_DYNAMIC;
        }
        f
    }
}

/// Owns an `RTCScene` handle.
struct RawScene(rtc::RTCScene);

impl Drop for RawScene {
    fn drop(&mut self) {
        // SAFETY: the handle is valid and owned; the device outlives it (held alongside).
        unsafe { rtc::rtcReleaseScene(self.0) };
    }
}

// SAFETY: Embree scenes may be built on one thread and queried concurrently from many once
// committed; the builder is only mutated through `&mut self`.
unsafe impl Send for RawScene {}
// SAFETY: queries on a committed scene are thread-safe (Embree guarantees it); the builder
// exposes no `&self` mutation.
unsafe impl Sync for RawScene {}

/// A scene being assembled: attach geometry, then [`commit`](SceneBuilder::commit).
pub struct SceneBuilder {
    device: Device,
    raw: RawScene,
    filters: Vec<FilterBox>,
    children: Vec<Arc<Scene>>,
}

/// A hit filter behind a thin pointer (Embree's geometry user data), with the number added to
/// the geometry's primitive ids to make the filter's triangle index; boxed so its address
/// stays put while the scene that points to it lives.
struct FilterSlot(Arc<dyn HitFilter>, u32);
type FilterBox = Box<FilterSlot>;

/// Embree's intersection and occlusion filter: rejects the lanes whose hit the geometry's
/// [`HitFilter`] rejects, by clearing their `valid` entry. Embree then goes on traversing as
/// if that triangle were not hit there.
unsafe extern "C" fn filter_hits(args: *const rtc::RTCFilterFunctionNArguments) {
    // SAFETY: Embree passes a valid argument block for the duration of the call.
    let Some(args) = (unsafe { args.as_ref() }) else {
        return;
    };
    let n = args.N as usize;
    if args.geometryUserPtr.is_null() || args.valid.is_null() || args.hit.is_null() || n == 0 {
        return;
    }
    // SAFETY: the user pointer is the `FilterBox` set in `set_hit_filter`, kept alive by the
    // scene (`Scene::_filters`) as long as Embree can call this.
    let slot = unsafe { &*(args.geometryUserPtr as *const FilterSlot) };
    let (filter, offset) = (&slot.0, slot.1);
    // SAFETY: `valid` points to `N` ints (Embree's contract for filter functions).
    let valid = unsafe { std::slice::from_raw_parts_mut(args.valid, n) };
    // SAFETY: `hit` is an RTCHitN of width N: SoA arrays of N 4-byte values each, in the order
    // Ng_x, Ng_y, Ng_z, u, v, primID, geomID, instID (rtcore_ray.h's RTCHitN_* accessors).
    let lanes = unsafe { std::slice::from_raw_parts(args.hit as *const u32, 6 * n) };
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        for (i, ok) in valid.iter_mut().enumerate() {
            if *ok == 0 {
                continue;
            }
            let u = f32::from_bits(lanes[3 * n + i]);
            let v = f32::from_bits(lanes[4 * n + i]);
            if filter.rejects(lanes[5 * n + i].wrapping_add(offset), u, v) {
                *ok = 0;
            }
        }
    }));
}

impl SceneBuilder {
    /// A new empty scene on `device` with the given build quality and flags.
    pub fn new(
        device: &Device,
        quality: BuildQuality,
        flags: SceneFlags,
    ) -> Result<SceneBuilder, EmbreeError> {
        // SAFETY: valid device handle.
        let raw = unsafe { rtc::rtcNewScene(device.inner.raw) };
        device.check("rtcNewScene")?;
        if raw.is_null() {
            return Err(EmbreeError {
                code: "RTC_ERROR_UNKNOWN",
                message: "rtcNewScene returned null".into(),
            });
        }
        let raw = RawScene(raw);
        // SAFETY: valid scene handle; invalid values are reported through the error callback.
        unsafe {
            rtc::rtcSetSceneBuildQuality(raw.0, quality.raw());
            rtc::rtcSetSceneFlags(raw.0, flags.raw());
        }
        device.check("rtcSetSceneBuildQuality/rtcSetSceneFlags")?;
        Ok(SceneBuilder {
            device: device.clone(),
            raw,
            filters: Vec::new(),
            children: Vec::new(),
        })
    }

    /// Attaches a triangle mesh, copying `positions` and `indices` into Embree-allocated buffers
    /// (which Embree pads for its 16-byte vertex loads). Returns the geometry id.
    ///
    /// Indices are not validated here; callers pass meshes that the scene loader checked.
    pub fn attach_triangles(
        &mut self,
        positions: &[[f32; 3]],
        indices: &[[u32; 3]],
    ) -> Result<u32, EmbreeError> {
        let dev = self.device.inner.raw;
        // SAFETY: valid device; the new geometry is released below after attaching (the scene
        // keeps its own reference).
        let geom =
            unsafe { rtc::rtcNewGeometry(dev, rtc::RTCGeometryType_RTC_GEOMETRY_TYPE_TRIANGLE) };
        self.device.check("rtcNewGeometry")?;
        let result = (|| {
            // SAFETY: `geom` is a valid triangle geometry; Embree allocates `count * stride`
            // bytes (plus padding) and returns a pointer to them, or null on error.
            let vptr = unsafe {
                rtc::rtcSetNewGeometryBuffer(
                    geom,
                    rtc::RTCBufferType_RTC_BUFFER_TYPE_VERTEX,
                    0,
                    rtc::RTCFormat_RTC_FORMAT_FLOAT3,
                    12,
                    positions.len(),
                )
            } as *mut [f32; 3];
            self.device.check("rtcSetNewGeometryBuffer(vertex)")?;
            // SAFETY: as above, for the index buffer.
            let iptr = unsafe {
                rtc::rtcSetNewGeometryBuffer(
                    geom,
                    rtc::RTCBufferType_RTC_BUFFER_TYPE_INDEX,
                    0,
                    rtc::RTCFormat_RTC_FORMAT_UINT3,
                    12,
                    indices.len(),
                )
            } as *mut [u32; 3];
            self.device.check("rtcSetNewGeometryBuffer(index)")?;
            if (vptr.is_null() && !positions.is_empty()) || (iptr.is_null() && !indices.is_empty())
            {
                return Err(EmbreeError {
                    code: "RTC_ERROR_OUT_OF_MEMORY",
                    message: "rtcSetNewGeometryBuffer returned null".into(),
                });
            }
            if !positions.is_empty() {
                // SAFETY: Embree allocated room for exactly `positions.len()` float3 elements
                // (stride 12) and the regions cannot overlap our slice.
                unsafe { std::ptr::copy_nonoverlapping(positions.as_ptr(), vptr, positions.len()) };
            }
            if !indices.is_empty() {
                // SAFETY: as above for `indices.len()` uint3 elements.
                unsafe { std::ptr::copy_nonoverlapping(indices.as_ptr(), iptr, indices.len()) };
            }
            // SAFETY: valid geometry and scene handles.
            let id = unsafe {
                rtc::rtcCommitGeometry(geom);
                rtc::rtcAttachGeometry(self.raw.0, geom)
            };
            self.device.check("rtcCommitGeometry/rtcAttachGeometry")?;
            Ok(id)
        })();
        // SAFETY: drop our reference; the scene holds its own if attaching succeeded.
        unsafe { rtc::rtcReleaseGeometry(geom) };
        result
    }

    /// Makes Embree ask `filter` about every candidate hit on geometry `geom_id` (closest-hit
    /// and occlusion queries alike, all query kinds): a rejected hit is skipped and the
    /// traversal goes on.
    pub fn set_hit_filter(
        &mut self,
        geom_id: u32,
        filter: Arc<dyn HitFilter>,
    ) -> Result<(), EmbreeError> {
        self.set_hit_filter_offset(geom_id, filter, 0)
    }

    /// [`SceneBuilder::set_hit_filter`] for a geometry whose primitive `i` is the filter's
    /// triangle `i + offset` (a prototype's range of a larger mesh).
    pub fn set_hit_filter_offset(
        &mut self,
        geom_id: u32,
        filter: Arc<dyn HitFilter>,
        offset: u32,
    ) -> Result<(), EmbreeError> {
        // SAFETY: valid scene; an unknown id gives null and an error through the callback.
        let geom = unsafe { rtc::rtcGetGeometry(self.raw.0, geom_id) };
        self.device.check("rtcGetGeometry")?;
        if geom.is_null() {
            return Err(EmbreeError {
                code: "RTC_ERROR_INVALID_ARGUMENT",
                message: format!("no geometry {geom_id} to filter"),
            });
        }
        let boxed: FilterBox = Box::new(FilterSlot(filter, offset));
        let ptr = &*boxed as *const FilterSlot as *mut std::ffi::c_void;
        self.filters.push(boxed);
        // SAFETY: `geom` is a valid geometry of this scene; `ptr` stays valid while the scene
        // lives (the box moves into `Scene::filters`, which is dropped after the handle);
        // `filter_hits` matches `RTCFilterFunctionN`. The geometry is committed again so the
        // change takes effect at the scene's commit.
        unsafe {
            rtc::rtcSetGeometryUserData(geom, ptr);
            rtc::rtcSetGeometryIntersectFilterFunction(geom, Some(filter_hits));
            rtc::rtcSetGeometryOccludedFilterFunction(geom, Some(filter_hits));
            rtc::rtcCommitGeometry(geom);
        }
        self.device.check("rtcSetGeometry*FilterFunction")
    }

    /// Attaches an instance of the committed scene `child`, placed by the affine map
    /// `to_world` (12 floats, column major: the three axes, then the translation). Returns the
    /// instance's geometry id; hits on it report that id in `inst_id`, the child's geometry and
    /// primitive ids in `geom_id`/`prim_id`.
    pub fn attach_instance(
        &mut self,
        child: &Arc<Scene>,
        to_world: &[f32; 12],
    ) -> Result<u32, EmbreeError> {
        let dev = self.device.inner.raw;
        // SAFETY: valid device; the geometry is released below after attaching.
        let geom =
            unsafe { rtc::rtcNewGeometry(dev, rtc::RTCGeometryType_RTC_GEOMETRY_TYPE_INSTANCE) };
        self.device.check("rtcNewGeometry(instance)")?;
        if geom.is_null() {
            return Err(EmbreeError {
                code: "RTC_ERROR_UNKNOWN",
                message: "rtcNewGeometry(instance) returned null".into(),
            });
        }
        // SAFETY: `geom` is a valid instance geometry; `child` is a committed scene kept alive
        // by `self.children` (then `Scene::_children`) as long as this scene; `to_world` points
        // to the 12 floats the column-major 3x4 format reads.
        let id = unsafe {
            rtc::rtcSetGeometryInstancedScene(geom, child.raw());
            rtc::rtcSetGeometryTransform(
                geom,
                0,
                rtc::RTCFormat_RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR,
                to_world.as_ptr() as *const std::ffi::c_void,
            );
            rtc::rtcCommitGeometry(geom);
            rtc::rtcAttachGeometry(self.raw.0, geom)
        };
        // SAFETY: drop our reference; the scene holds its own if attaching succeeded.
        unsafe { rtc::rtcReleaseGeometry(geom) };
        self.device
            .check("rtcSetGeometryInstancedScene/rtcAttachGeometry")?;
        self.children.push(child.clone());
        Ok(id)
    }

    /// Sets the build quality of the scene's acceleration structure after creation.
    pub fn set_build_quality(&mut self, quality: BuildQuality) -> Result<(), EmbreeError> {
        // SAFETY: valid scene; bad values are reported through the error callback.
        unsafe { rtc::rtcSetSceneBuildQuality(self.raw.0, quality.raw()) };
        self.device.check("rtcSetSceneBuildQuality")
    }

    /// Builds the acceleration structure and returns the queryable scene.
    pub fn commit(self) -> Result<Scene, EmbreeError> {
        // SAFETY: valid scene handle.
        unsafe { rtc::rtcCommitScene(self.raw.0) };
        self.device.check("rtcCommitScene")?;
        Ok(Scene {
            raw: self.raw,
            _filters: self.filters,
            _children: self.children,
            device: self.device,
        })
    }
}

/// A committed Embree scene. Queries take `&self` and are safe from many threads at once.
pub struct Scene {
    // Field order: the scene is released before its filters and the device.
    raw: RawScene,
    /// Hit filters the scene's geometry points to (only kept alive here).
    _filters: Vec<FilterBox>,
    /// Scenes this one's instances place (only kept alive here).
    _children: Vec<Arc<Scene>>,
    device: Device,
}

impl Scene {
    /// The device this scene was created on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The raw handle, for the queries in `query.rs`.
    pub(super) fn raw(&self) -> rtc::RTCScene {
        self.raw.0
    }

    /// `Err` if any Embree call on this scene's device failed since the last check
    /// (queries report invalid arguments through the callback, not a return value).
    pub fn check(&self) -> Result<(), EmbreeError> {
        self.device.check("query")
    }
}
