//! Materials as read from MTL, reduced to the BSDFs clustray shades.
//!
//! Mapping from MTL (documented in the README):
//! - `illum` 4, 6 or 7, or `d` < 1: smooth dielectric with index `Ni` (Fresnel reflection and
//!   refraction), tinted by `Tf` when present;
//! - `illum` 3 or 5, or `Ks` > 0 with `Kd` = 0 and `Ns` >= 1000: perfect mirror of colour `Ks`;
//! - `Ks` > 0 otherwise: Lambert `Kd` plus a normalised Phong lobe `Ks` of exponent `Ns`;
//! - otherwise: Lambert `Kd`;
//! - `Pr` or `Pm` (the PBR extension), unless glass: glTF's metallic-roughness model
//!   ([`MaterialKind::MetallicRoughness`]) of base colour `Kd`, metalness `Pm` (default 0),
//!   roughness `Pr` (default 0.5) and index `Ni` (the loader's `convert_material`).
//!
//! `Ke` adds emission to any of them (emitters are one-sided, along the geometric normal's
//! side facing the incoming ray).
//!
//! Texture maps ([`MaterialTextures`]) *replace* the constant they stand for where they are
//! used: `map_Kd` replaces `Kd`, `map_Ks` replaces `Ks`, `map_d` replaces `d`. That is what
//! Blender's OBJ importer does (the image is linked to the Base Color socket, whose constant
//! `Kd` is then unused; its exporter writes no `Kd` beside a `map_Kd`) and how Mitsuba's
//! `reflectance` works (a constant or a texture). The MTL spec multiplies `Kd` by `map_Kd`,
//! but exporters write `Kd 0.8` or `Kd 1` next to textures meant as the colour, so a product
//! would darken them. The constants stay in the material: they are what is used when the
//! texture could not be read, and they still choose the scattering model.

use super::texture::MaterialTextures;
use glam::{Vec2, Vec3};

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
    /// glTF 2.0's metallic-roughness model (its spec's Appendix B): a GGX (Trowbridge-Reitz)
    /// microfacet lobe of roughness `roughness` (`alpha = roughness^2`, height-correlated Smith
    /// masking) over a Lambertian base, mixed by `metallic` between a dielectric (Schlick
    /// Fresnel from `((ior - 1) / (ior + 1))^2 * specular * specular_weight` at normal
    /// incidence to `specular_weight` at grazing, `KHR_materials_specular`'s, over the base
    /// colour `diffuse`) and a conductor whose reflectance at normal incidence is the base
    /// colour.
    MetallicRoughness,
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
    /// Metalness in [0, 1] ([`MaterialKind::MetallicRoughness`]).
    pub metallic: f32,
    /// Perceptual roughness in [0, 1] ([`MaterialKind::MetallicRoughness`]; GGX alpha is its
    /// square).
    pub roughness: f32,
    /// Strength of the dielectric's specular reflection in [0, 1]
    /// ([`MaterialKind::MetallicRoughness`]; `KHR_materials_specular`'s `specularFactor`; 0
    /// leaves the Lambertian base alone).
    pub specular_weight: f32,
    /// Texture maps (shared images: cloning a material is cheap).
    pub textures: MaterialTextures,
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
            metallic: 0.0,
            roughness: 1.0,
            specular_weight: 1.0,
            textures: MaterialTextures::default(),
        }
    }

    /// A metallic-roughness material ([`MaterialKind::MetallicRoughness`]) of base colour
    /// `base`; the dielectric's reflectance is that of index `ior` (times `specular`).
    pub fn metallic_roughness(
        name: &str,
        base: Vec3,
        metallic: f32,
        roughness: f32,
        ior: f32,
    ) -> Material {
        Material {
            kind: MaterialKind::MetallicRoughness,
            specular: Vec3::ONE,
            metallic: metallic.clamp(0.0, 1.0),
            roughness: roughness.clamp(0.0, 1.0),
            ior: if ior >= 1.0 { ior } else { 1.5 },
            ..Material::diffuse(name, base.clamp(Vec3::ZERO, Vec3::ONE))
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
            metallic: 0.0,
            roughness: 1.0,
            specular_weight: 1.0,
            textures: MaterialTextures::default(),
        }
    }

    /// True if a texture varies this material's scattering over the surface: a colour map
    /// (`map_Kd`, `map_Ks`, glTF's base colour) or glTF's metallic-roughness map: the maps
    /// [`Material::at_uv`] reads, which are the ones filtered by a footprint
    /// ([`MaterialTextures::filtered`]).
    #[inline]
    pub fn has_color_textures(&self) -> bool {
        self.textures.filtered().next().is_some()
    }

    /// This material's scattering parameters at texture coordinates `uv`: `map_Kd` and
    /// `map_Ks` (linear RGB, clamped to [0, 1]) replace `Kd` and `Ks`, a metallic-roughness
    /// map's green and blue replace `roughness` and `metallic`, each looked up filtered over a
    /// footprint `uv_width` wide ([`crate::render::Footprint`]; 0: full resolution). The copy
    /// has no name and no textures, so it costs no allocation; shading uses it in place of
    /// `self`.
    pub fn at_uv(&self, uv: Vec2, uv_width: f32) -> Material {
        let (metallic, roughness) = match &self.textures.metallic_roughness {
            Some(map) => {
                let c = map.sample_at(uv, uv_width);
                (c.z.clamp(0.0, 1.0), c.y.clamp(0.0, 1.0))
            }
            None => (self.metallic, self.roughness),
        };
        let clamp01 = |v: Vec3| v.clamp(Vec3::ZERO, Vec3::ONE);
        let lookup = |m: &Option<super::TextureMap>, constant: Vec3| match m {
            Some(map) => clamp01(map.sample_at(uv, uv_width).truncate()),
            None => constant,
        };
        Material {
            name: String::new(),
            kind: self.kind,
            diffuse: lookup(&self.textures.diffuse, self.diffuse),
            specular: lookup(&self.textures.specular, self.specular),
            shininess: self.shininess,
            emission: self.emission,
            ior: self.ior,
            transmission: self.transmission,
            metallic,
            roughness,
            specular_weight: self.specular_weight,
            textures: MaterialTextures::default(),
        }
    }

    /// True for mirror and dielectric materials (delta BSDFs, no next-event estimation).
    pub fn is_specular(&self) -> bool {
        matches!(self.kind, MaterialKind::Mirror | MaterialKind::Dielectric)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::texture::{srgb_to_linear, MapOptions, TextureMap};
    use crate::scene::Texture;
    use std::sync::Arc;

    #[test]
    fn colour_maps_replace_kd_and_ks_and_leave_the_rest() {
        let tex = |c: [u8; 4]| Arc::new(Texture::from_rgba8(1, 1, vec![c]).expect("texture"));
        let mut m = Material::from_mtl(
            "g",
            Vec3::splat(0.8),
            Vec3::splat(0.9),
            50.0,
            Vec3::ZERO,
            1.5,
            1.0,
            None,
            None,
        );
        assert_eq!(m.kind, MaterialKind::Glossy);
        assert!(!m.has_color_textures());
        assert_eq!(m.at_uv(Vec2::ZERO, 0.0).diffuse, m.diffuse);
        m.textures.specular = Some(TextureMap::color_map(
            tex([255, 128, 0, 255]),
            MapOptions::default(),
        ));
        assert!(m.has_color_textures());
        let at = m.at_uv(Vec2::new(0.3, 0.7), 0.0);
        assert_eq!(at.diffuse, Vec3::splat(0.8));
        let want = Vec3::new(1.0, srgb_to_linear(128.0 / 255.0), 0.0);
        assert!(
            (at.specular - want).abs().max_element() < 1e-6,
            "{}",
            at.specular
        );
        assert_eq!((at.kind, at.shininess), (m.kind, m.shininess));
        m.textures.diffuse = Some(TextureMap::color_map(
            tex([0, 0, 255, 255]),
            MapOptions::default(),
        ));
        assert_eq!(m.at_uv(Vec2::ZERO, 0.0).diffuse, Vec3::Z);
    }
}
