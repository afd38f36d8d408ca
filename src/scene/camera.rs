//! Pinhole camera description.

use glam::Vec3;

/// A pinhole camera: where it is, what it looks at, and its vertical field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraDesc {
    /// Eye position.
    pub position: Vec3,
    /// Point looked at.
    pub target: Vec3,
    /// Up vector.
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fov_y_deg: f32,
}

impl CameraDesc {
    /// A camera looking along -z at the box from in front, far enough to see all of it.
    pub fn framing(bounds: &super::Aabb) -> CameraDesc {
        let fov: f32 = 40.0;
        if bounds.is_empty() {
            return CameraDesc {
                position: Vec3::new(0.0, 0.0, 5.0),
                target: Vec3::ZERO,
                up: Vec3::Y,
                fov_y_deg: fov,
            };
        }
        let c = bounds.center();
        let radius = (bounds.extent().length() * 0.5).max(1e-3);
        let dist = radius / (fov.to_radians() * 0.5).tan() * 1.1;
        CameraDesc {
            position: c + Vec3::new(0.0, 0.0, bounds.extent().z * 0.5 + dist),
            target: c,
            up: Vec3::Y,
            fov_y_deg: fov,
        }
    }
}
