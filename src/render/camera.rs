//! Pinhole camera: pixel (x, y) + jitter → primary ray.

use crate::scene::CameraDesc;
use glam::Vec3;

/// A pinhole camera set up for an image size.
#[derive(Clone, Copy, Debug)]
pub struct Camera {
    origin: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    width: u32,
    height: u32,
    tan_half: f32,
}

impl Camera {
    /// A camera for `desc` rendering `width x height` pixels.
    pub fn new(desc: &CameraDesc, width: u32, height: u32) -> Camera {
        let forward = (desc.target - desc.position)
            .try_normalize()
            .unwrap_or(-Vec3::Z);
        let right = forward
            .cross(desc.up)
            .try_normalize()
            .unwrap_or_else(|| forward.any_orthonormal_vector());
        let up = right.cross(forward);
        Camera {
            origin: desc.position,
            forward,
            right,
            up,
            width,
            height,
            tan_half: (desc.fov_y_deg.to_radians() * 0.5).tan(),
        }
    }

    /// Eye position.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// Height of a pixel on the image plane one unit in front of the eye: the angle (in
    /// radians, for small angles) one pixel spans at the image centre.
    pub fn pixel_angle(&self) -> f32 {
        2.0 * self.tan_half / self.height as f32
    }

    /// Normalised direction through image point (x + jx, y + jy), y down.
    #[inline]
    pub fn direction(&self, x: u32, y: u32, jx: f32, jy: f32) -> Vec3 {
        let aspect = self.width as f32 / self.height as f32;
        let sx = (2.0 * (x as f32 + jx) / self.width as f32 - 1.0) * self.tan_half * aspect;
        let sy = (1.0 - 2.0 * (y as f32 + jy) / self.height as f32) * self.tan_half;
        (self.forward + self.right * sx + self.up * sy).normalize()
    }
}
