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

/// `v` as the front ends write a triple: `x,y,z`.
fn triple(v: Vec3) -> String {
    format!("{},{},{}", v.x, v.y, v.z)
}

impl CameraDesc {
    /// The one rule every front end applies to a camera (the command line's flags and
    /// sidecar, the C ABI, the library's `render`): finite position, target and up, a view
    /// direction (target not the position), an up vector that is not zero nor along the view,
    /// and a vertical field of view in (0, 180) degrees. The error names the field
    /// (`camera.position`, `camera.target`, `camera.up`, `camera.fov`); a front end spells it
    /// its own way with [`SettingError::message_with`](crate::error::SettingError::message_with).
    pub fn check(&self) -> Result<(), crate::error::SettingError> {
        use crate::error::SettingError;
        for (name, v) in [
            ("camera.position", self.position),
            ("camera.target", self.target),
            ("camera.up", self.up),
        ] {
            if !v.is_finite() {
                return Err(SettingError::new(name, triple(v), "must be finite"));
            }
        }
        let forward = self.target - self.position;
        if !(forward.length_squared() > 0.0) {
            return Err(SettingError::new(
                "camera.target",
                triple(self.target),
                "is the camera's position: no view direction",
            ));
        }
        if self.up == Vec3::ZERO {
            return Err(SettingError::new(
                "camera.up",
                triple(self.up),
                "must not be zero",
            ));
        }
        let sin = forward.normalize().cross(self.up.normalize()).length();
        if !(sin > 1e-6) {
            return Err(SettingError::new(
                "camera.up",
                triple(self.up),
                format!(
                    "is parallel to the view direction {}",
                    triple(forward.normalize())
                ),
            ));
        }
        if !(self.fov_y_deg > 0.0 && self.fov_y_deg < 180.0) {
            return Err(SettingError::new(
                "camera.fov",
                self.fov_y_deg,
                "must lie in (0, 180) degrees",
            ));
        }
        Ok(())
    }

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
