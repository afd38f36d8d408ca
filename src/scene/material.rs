//! Materials as read from MTL, reduced to the BSDFs clustray shades.
//!
//! Mapping from MTL (documented in the README):
//! - `illum` 4, 6 or 7, or `d` < 1: smooth dielectric with index `Ni` (Fresnel reflection and
//!   refraction), tinted by `Tf` when present;
//! - `illum` 3 or 5, or `Ks` > 0 with `Kd` = 0 and `Ns` >= 1000: perfect mirror of colour `Ks`;
//! - `Ks` > 0 otherwise: Lambert `Kd` plus a normalised Phong lobe `Ks` of exponent `Ns`;
//! - otherwise: Lambert `Kd`.
//!
//! `Ke` adds emission to any of them (emitters are one-sided, along the geometric normal's
//! side facing the incoming ray).

use glam::Vec3;

/// Which scattering model a material uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MaterialKind {
    /// Lambertian.
    Diffuse,
    /// Lambert plus a normalised Phong lobe.
    Glossy,
    /// Perfect specular reflection.
    Mirror,
    /// Smooth dielectric (glass, water).
    Dielectric,
}

/// A material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name from `newmtl`.
    pub name: String,
    /// Scattering model.
    pub kind: MaterialKind,
    /// Diffuse reflectance `Kd`.
    pub diffuse: Vec3,
    /// Specular reflectance `Ks` (mirror colour for mirrors).
    pub specular: Vec3,
    /// Phong exponent `Ns`.
    pub shininess: f32,
    /// Emitted radiance `Ke`.
    pub emission: Vec3,
    /// Index of refraction `Ni` (dielectrics).
    pub ior: f32,
    /// Transmission filter `Tf` (dielectrics; white when absent).
    pub transmission: Vec3,
}

impl Material {
    /// The default grey Lambertian used when a face has no (or an unknown) material.
    pub fn default_grey() -> Material {
        Material::diffuse("default", Vec3::splat(0.5))
    }

    /// A Lambertian material.
    pub fn diffuse(name: &str, albedo: Vec3) -> Material {
        Material {
            name: name.to_string(),
            kind: MaterialKind::Diffuse,
            diffuse: albedo,
            specular: Vec3::ZERO,
            shininess: 1.0,
            emission: Vec3::ZERO,
            ior: 1.5,
            transmission: Vec3::ONE,
        }
    }

    /// Classifies MTL parameters into a material (see the module docs for the mapping).
    #[allow(clippy::too_many_arguments)]
    pub fn from_mtl(
        name: &str,
        kd: Vec3,
        ks: Vec3,
        ns: f32,
        ke: Vec3,
        ni: f32,
        dissolve: f32,
        illum: Option<u8>,
        tf: Option<Vec3>,
    ) -> Material {
        let kind = match illum {
            Some(4) | Some(6) | Some(7) => MaterialKind::Dielectric,
            _ if dissolve < 1.0 => MaterialKind::Dielectric,
            Some(3) | Some(5) => MaterialKind::Mirror,
            _ if ks.max_element() > 0.0 && kd.max_element() == 0.0 && ns >= 1000.0 => {
                MaterialKind::Mirror
            }
            _ if ks.max_element() > 0.0 => MaterialKind::Glossy,
            _ => MaterialKind::Diffuse,
        };
        let clamp01 = |v: Vec3| v.clamp(Vec3::ZERO, Vec3::ONE);
        Material {
            name: name.to_string(),
            kind,
            diffuse: clamp01(kd),
            specular: clamp01(ks),
            shininess: ns.clamp(0.0, 1.0e6),
            emission: ke.max(Vec3::ZERO),
            ior: if ni > 0.0 { ni } else { 1.5 },
            transmission: tf.map(clamp01).unwrap_or(Vec3::ONE),
        }
    }

    /// True for mirror and dielectric materials (delta BSDFs, no next-event estimation).
    pub fn is_specular(&self) -> bool {
        matches!(self.kind, MaterialKind::Mirror | MaterialKind::Dielectric)
    }
}
