//! Punctual lights: points, spots and directional lights of no size (glTF's
//! `KHR_lights_punctual`), in clustray's radiometric units. Next-event estimation samples them
//! as delta lights; no ray ever hits one.

use glam::Vec3;

/// Where a punctual light is and how it sends its light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PunctualKind {
    /// Light from a point, the same in every direction.
    Point {
        /// Position.
        position: Vec3,
    },
    /// Light from a point into a cone, fading from the inner to the outer angle (glTF's
    /// falloff: linear in the cosine, squared).
    Spot {
        /// Position.
        position: Vec3,
        /// Unit direction the cone points along.
        direction: Vec3,
        /// Cosine of the inner cone angle (full intensity inside).
        cos_inner: f32,
        /// Cosine of the outer cone angle (no light outside).
        cos_outer: f32,
    },
    /// Parallel light from one direction (an infinitely far point).
    Directional {
        /// Unit direction from the scene towards the light.
        towards: Vec3,
    },
}

/// A punctual light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PunctualLight {
    /// Kind and placement.
    pub kind: PunctualKind,
    /// Point and spot: radiant intensity (W/sr, RGB) on the cone's axis. Directional:
    /// irradiance (W/m^2) on a surface facing the light.
    pub intensity: Vec3,
}

impl PunctualLight {
    /// The intensity sent along unit direction `dir` leaving the light (points and spots;
    /// a directional light's irradiance for directional ones).
    #[inline]
    pub fn intensity_towards(&self, dir: Vec3) -> Vec3 {
        match self.kind {
            PunctualKind::Spot {
                direction,
                cos_inner,
                cos_outer,
                ..
            } => {
                let c = dir.dot(direction);
                let t = if cos_inner > cos_outer {
                    ((c - cos_outer) / (cos_inner - cos_outer)).clamp(0.0, 1.0)
                } else if c >= cos_outer {
                    1.0
                } else {
                    0.0
                };
                self.intensity * (t * t)
            }
            _ => self.intensity,
        }
    }

    /// The power used to choose among lights: the flux of a point (`4 pi I`) or a spot (its
    /// cone's solid angle times `I`), and for a directional light its irradiance over the disc
    /// of the scene's bounding sphere of radius `scene_radius`.
    pub fn power(&self, scene_radius: f32) -> f32 {
        let i = self.intensity.max_element().max(0.0);
        match self.kind {
            PunctualKind::Point { .. } => 4.0 * std::f32::consts::PI * i,
            PunctualKind::Spot { cos_outer, .. } => {
                2.0 * std::f32::consts::PI * (1.0 - cos_outer.clamp(-1.0, 1.0)) * i
            }
            PunctualKind::Directional { .. } => {
                std::f32::consts::PI * scene_radius * scene_radius * i
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spot_is_full_inside_its_inner_cone_dark_outside_its_outer_and_fades_between() {
        let spot = PunctualLight {
            kind: PunctualKind::Spot {
                position: Vec3::ZERO,
                direction: -Vec3::Z,
                cos_inner: 0.9,
                cos_outer: 0.8,
            },
            intensity: Vec3::splat(2.0),
        };
        assert_eq!(spot.intensity_towards(-Vec3::Z), Vec3::splat(2.0));
        assert_eq!(spot.intensity_towards(Vec3::X), Vec3::ZERO);
        let mid = Vec3::new((1.0f32 - 0.85 * 0.85).sqrt(), 0.0, -0.85);
        assert!((spot.intensity_towards(mid).x - 2.0 * 0.25).abs() < 1e-4);
    }
}
