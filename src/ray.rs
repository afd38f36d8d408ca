//! Ray and hit records shared by every backend.
//!
//! The layouts are exactly Embree 3's `RTCRay` (48 bytes), `RTCHit` (32 bytes) and `RTCRayHit`
//! (80 bytes, 16-byte aligned), so on Embree 3 a slice of [`RayHit`] is handed to `rtcIntersect1M`
//! without a copy, and the pure-Rust BVH reads and writes the very same records. Embree 4's
//! `RTCRay` is the same; its `RTCHit` adds an instance primitive id (48 bytes with padding), so
//! there the safe layer copies hits through Embree's own record (`embree/query.rs`) and the 80
//! bytes per record, the C ABI's and the ray files' layouts stay the same on both. The
//! compile-time checks at the bottom of this file fail the build if the layouts ever drift apart.

use glam::Vec3;

/// Geometry/primitive id meaning "no hit" (Embree's `RTC_INVALID_GEOMETRY_ID`).
pub const INVALID_ID: u32 = u32::MAX;

/// A ray: origin, direction and the parametric interval `[tnear, tfar]`.
///
/// After an occlusion query `tfar` is `-inf` when the ray is blocked (Embree's convention).
#[repr(C, align(16))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin x.
    pub org_x: f32,
    /// Origin y.
    pub org_y: f32,
    /// Origin z.
    pub org_z: f32,
    /// Start of the valid interval.
    pub tnear: f32,
    /// Direction x (need not be normalised).
    pub dir_x: f32,
    /// Direction y.
    pub dir_y: f32,
    /// Direction z.
    pub dir_z: f32,
    /// Motion-blur time (unused, 0).
    pub time: f32,
    /// End of the valid interval; shortened to the hit distance by closest-hit queries.
    pub tfar: f32,
    /// Ray mask; all ones so every geometry is visible.
    pub mask: u32,
    /// Caller's id: clustray stores the index of the ray's payload here, because streams may be
    /// traced in any order.
    pub id: u32,
    /// Embree ray flags (0).
    pub flags: u32,
}

/// Closest-hit result.
#[repr(C, align(16))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Unnormalised geometric normal x (Embree's `Ng`, `cross(e1, e2)` orientation).
    pub ng_x: f32,
    /// Geometric normal y.
    pub ng_y: f32,
    /// Geometric normal z.
    pub ng_z: f32,
    /// Barycentric u (weight of vertex 1).
    pub u: f32,
    /// Barycentric v (weight of vertex 2).
    pub v: f32,
    /// Triangle index within the geometry.
    pub prim_id: u32,
    /// Geometry id, [`INVALID_ID`] on a miss.
    pub geom_id: u32,
    /// Instance id (unused, [`INVALID_ID`]).
    pub inst_id: u32,
}

/// A ray together with its hit record, laid out like `RTCRayHit`.
#[repr(C, align(16))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayHit {
    /// The ray.
    pub ray: Ray,
    /// Its hit.
    pub hit: Hit,
}

impl Default for Ray {
    /// An empty ray: zero origin, +z, interval `[0, 0]` (no backend finds anything on it).
    fn default() -> Self {
        Ray::new(Vec3::ZERO, Vec3::Z, 0.0, 0.0, 0)
    }
}

impl Ray {
    /// A ray from `org` along `dir` over `[tnear, tfar]`, with the mask set to all ones.
    #[inline]
    pub fn new(org: Vec3, dir: Vec3, tnear: f32, tfar: f32, id: u32) -> Self {
        Ray {
            org_x: org.x,
            org_y: org.y,
            org_z: org.z,
            tnear,
            dir_x: dir.x,
            dir_y: dir.y,
            dir_z: dir.z,
            time: 0.0,
            tfar,
            mask: u32::MAX,
            id,
            flags: 0,
        }
    }

    /// Origin as a vector.
    #[inline]
    pub fn org(&self) -> Vec3 {
        Vec3::new(self.org_x, self.org_y, self.org_z)
    }

    /// Direction as a vector.
    #[inline]
    pub fn dir(&self) -> Vec3 {
        Vec3::new(self.dir_x, self.dir_y, self.dir_z)
    }

    /// True after an occlusion query found a blocker (`tfar == -inf`).
    #[inline]
    pub fn is_occluded(&self) -> bool {
        self.tfar == f32::NEG_INFINITY
    }
}

impl Hit {
    /// A hit record meaning "nothing hit yet".
    pub const NONE: Hit = Hit {
        ng_x: 0.0,
        ng_y: 0.0,
        ng_z: 0.0,
        u: 0.0,
        v: 0.0,
        prim_id: INVALID_ID,
        geom_id: INVALID_ID,
        inst_id: INVALID_ID,
    };

    /// Geometric normal as a vector (unnormalised).
    #[inline]
    pub fn ng(&self) -> Vec3 {
        Vec3::new(self.ng_x, self.ng_y, self.ng_z)
    }
}

impl RayHit {
    /// A ray with an empty hit record, ready for a closest-hit query.
    #[inline]
    pub fn new(ray: Ray) -> Self {
        RayHit {
            ray,
            hit: Hit::NONE,
        }
    }

    /// True if the closest-hit query found a surface.
    #[inline]
    pub fn is_hit(&self) -> bool {
        self.hit.geom_id != INVALID_ID
    }
}

// Layout must match Embree's records byte for byte: the Embree backend casts slices.
const _: () = {
    use clustray_sys::embree as rtc;
    use std::mem::{align_of, offset_of, size_of};
    assert!(size_of::<Ray>() == size_of::<rtc::RTCRay>());
    assert!(align_of::<Ray>() == align_of::<rtc::RTCRay>());
    assert!(size_of::<RayHit>() == 80);
    assert!(offset_of!(Ray, tnear) == offset_of!(rtc::RTCRay, tnear));
    assert!(offset_of!(Ray, time) == offset_of!(rtc::RTCRay, time));
    assert!(offset_of!(Ray, tfar) == offset_of!(rtc::RTCRay, tfar));
    assert!(offset_of!(Ray, mask) == offset_of!(rtc::RTCRay, mask));
    assert!(offset_of!(Ray, id) == offset_of!(rtc::RTCRay, id));
    assert!(offset_of!(Ray, flags) == offset_of!(rtc::RTCRay, flags));
};

// Embree 3 takes `RayHit` slices as they are (streams, single rays).
#[cfg(embree3)]
const _: () = {
    use clustray_sys::embree as rtc;
    use std::mem::{align_of, offset_of, size_of};
    assert!(size_of::<Hit>() == size_of::<rtc::RTCHit>());
    assert!(size_of::<RayHit>() == size_of::<rtc::RTCRayHit>());
    assert!(align_of::<RayHit>() == align_of::<rtc::RTCRayHit>());
    assert!(offset_of!(Hit, prim_id) == offset_of!(rtc::RTCHit, primID));
    assert!(offset_of!(Hit, geom_id) == offset_of!(rtc::RTCHit, geomID));
    assert!(offset_of!(Hit, inst_id) == offset_of!(rtc::RTCHit, instID));
    assert!(offset_of!(RayHit, hit) == offset_of!(rtc::RTCRayHit, hit));
};

/// A test both backends apply to every candidate hit before accepting it (alpha cut-outs):
/// a rejected hit is as if the triangle were not there at that point, so the ray goes on
/// from where it is, with no new ray and no offset.
pub trait HitFilter: Send + Sync + std::fmt::Debug {
    /// True if the hit at barycentrics `(u, v)` of mesh triangle `prim` is to be ignored.
    fn rejects(&self, prim: u32, u: f32, v: f32) -> bool;
}
