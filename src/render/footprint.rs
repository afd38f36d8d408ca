//! How much of a texture one lookup stands for: the footprint of a pixel's sample where a ray
//! hits, from which the MIP level of every texture lookup there is chosen
//! ([`crate::scene::TextureMap::sample_at`]).
//!
//! The footprint is pbrt-v4's camera approximation, not a cone carried along the path: at any
//! path vertex, it is the width of the pixel the camera would see there, `pixel_angle * r /
//! |cos|` (`r` the distance from the eye, `cos` between the geometric normal and the view
//! ray: a surface seen edge-on spreads the pixel over more of it), scaled by
//! `max(1/8, 1/sqrt(spp))` because supersampling filters what is finer than a sample's share
//! of the pixel. It needs no state per path (nothing more moves between depths), is a
//! function of the hit point only (so every order, thread count and pass split gives the same
//! image), and agrees with a ray cone for the camera rays, where aliasing shows. After a rough
//! bounce it keeps secondary lookups about as sharp as the camera sees the same surface,
//! which is what pbrt-v4 does; the lookup's width is the footprint's long axis (isotropic
//! trilinear filtering: no aliasing at grazing angles, some blur along them).
//!
//! [`TextureFilter::Bilinear`] turns it off: every lookup reads the full-resolution texels, as
//! before MIP-mapping (and as Mitsuba 3's bitmap textures do).

use super::camera::Camera;
use glam::Vec3;
use std::str::FromStr;

/// How texture lookups are filtered (`--texture-filter`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TextureFilter {
    /// MIP-mapped: bilinear in the two levels around the footprint's, blended ([`Footprint`]).
    #[default]
    Trilinear,
    /// The full-resolution texels only, bilinear: aliasing where a pixel covers many texels.
    Bilinear,
}

/// A texture filter name that is not one of [`TextureFilter`]'s.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown texture filter '{0}' (expected trilinear or bilinear)")]
pub struct UnknownTextureFilter(pub String);

impl FromStr for TextureFilter {
    type Err = UnknownTextureFilter;
    fn from_str(s: &str) -> Result<TextureFilter, UnknownTextureFilter> {
        match s {
            "trilinear" => Ok(TextureFilter::Trilinear),
            "bilinear" => Ok(TextureFilter::Bilinear),
            _ => Err(UnknownTextureFilter(s.to_string())),
        }
    }
}

impl TextureFilter {
    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            TextureFilter::Trilinear => "trilinear",
            TextureFilter::Bilinear => "bilinear",
        }
    }
}

/// The pixel footprint of a render's camera at any point of the scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    eye: Vec3,
    /// Width of a sample's share of a pixel, per unit of distance from the eye; 0: no
    /// filtering (every footprint is 0).
    angle: f32,
}

/// Cosines below this count as this: a surface seen exactly edge-on gets a large, finite
/// footprint (the lookup then reads the top MIP levels).
const MIN_COS: f32 = 1e-3;

impl Footprint {
    /// No footprint anywhere: lookups read the full-resolution texels.
    pub const NONE: Footprint = Footprint {
        eye: Vec3::ZERO,
        angle: 0.0,
    };

    /// The footprint of `camera`'s pixels at `spp` samples each, or [`Footprint::NONE`] for
    /// [`TextureFilter::Bilinear`].
    pub fn new(camera: &Camera, spp: u32, filter: TextureFilter) -> Footprint {
        match filter {
            TextureFilter::Bilinear => Footprint::NONE,
            TextureFilter::Trilinear => Footprint {
                eye: camera.origin(),
                angle: camera.pixel_angle() * (1.0 / (spp.max(1) as f32).sqrt()).max(0.125),
            },
        }
    }

    /// True where lookups are filtered.
    #[inline]
    pub fn is_on(&self) -> bool {
        self.angle > 0.0
    }

    /// The footprint's width in scene units at `p` on a surface of unit normal `n` (either
    /// side); 0 when off.
    #[inline]
    pub fn width_at(&self, p: Vec3, n: Vec3) -> f32 {
        if !self.is_on() {
            return 0.0;
        }
        let d = p - self.eye;
        let r = d.length();
        if !(r > 0.0) {
            return 0.0;
        }
        let cos = (n.dot(d) / r).abs().max(MIN_COS);
        self.angle * r / cos
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::CameraDesc;

    fn camera(fov_y_deg: f32, height: u32) -> Camera {
        let desc = CameraDesc {
            position: Vec3::ZERO,
            target: -Vec3::Z,
            up: Vec3::Y,
            fov_y_deg,
        };
        Camera::new(&desc, height, height)
    }

    /// Facing the camera at distance d, one pixel of a 90-degree, H-pixel image is 2 d / H
    /// wide (the image plane at distance d is 2 d tall); edge-on it widens by 1 / cos.
    #[test]
    fn a_pixel_facing_the_camera_is_two_d_over_h_wide() {
        let fp = Footprint::new(&camera(90.0, 100), 1, TextureFilter::Trilinear);
        let w = fp.width_at(Vec3::new(0.0, 0.0, -5.0), Vec3::Z);
        assert!((w - 2.0 * 5.0 / 100.0).abs() < 1e-6, "{w}");
        let tilted = Vec3::new(0.0, 0.6f32.acos().sin(), 0.6);
        let w60 = fp.width_at(Vec3::new(0.0, 0.0, -5.0), tilted);
        assert!((w60 - w / 0.6).abs() < 1e-5, "{w60}");
        // The normal's side does not matter.
        assert_eq!(fp.width_at(Vec3::new(0.0, 0.0, -5.0), -Vec3::Z), w);
    }

    /// Supersampling shrinks the footprint by 1 / sqrt(spp), to an eighth at most.
    #[test]
    fn samples_share_the_pixel_down_to_an_eighth() {
        let p = Vec3::new(0.0, 0.0, -1.0);
        let w = |spp| {
            Footprint::new(&camera(60.0, 64), spp, TextureFilter::Trilinear).width_at(p, Vec3::Z)
        };
        assert!((w(4) - w(1) / 2.0).abs() < 1e-7);
        assert!((w(64) - w(1) / 8.0).abs() < 1e-7);
        assert_eq!(w(1024), w(64));
        let off = Footprint::new(&camera(60.0, 64), 1, TextureFilter::Bilinear);
        assert_eq!(off.width_at(p, Vec3::Z), 0.0);
        assert!(!off.is_on());
    }

    #[test]
    fn filter_names_parse_and_print() {
        for f in [TextureFilter::Trilinear, TextureFilter::Bilinear] {
            assert_eq!(f.as_str().parse::<TextureFilter>(), Ok(f));
        }
        let e = "anisotropic".parse::<TextureFilter>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "unknown texture filter 'anisotropic' (expected trilinear or bilinear)"
        );
    }
}
