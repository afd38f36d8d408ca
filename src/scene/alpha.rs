//! Alpha cut-outs: which points of which triangles rays pass through (`map_d`).
//!
//! A triangle whose material has an alpha map is transparent where the map's value at the
//! hit's texture coordinates is below [`AlphaMask::CUTOFF`] (a binary mask, as glTF's `MASK`
//! mode and Blender's "Alpha Clip"): the hit is rejected inside the traversal of both backends
//! and the ray continues unchanged. The test is a pure function of the triangle and the
//! barycentrics, so every ray order sees the same holes. Materials without `map_d` stay opaque
//! (a constant `d` < 1 keeps its meaning, a dielectric).

use super::{Mesh, Scene, TextureMap};
use crate::ray::HitFilter;
use glam::Vec2;

/// Per-triangle alpha maps and texture coordinates of a scene's cut-out triangles.
#[derive(Debug)]
pub struct AlphaMask {
    /// Per mesh triangle: index into `cutouts`, or `u32::MAX` for an opaque triangle.
    slot: Vec<u32>,
    /// Per cut-out triangle: its alpha map (index into `maps`) and corner texture coordinates.
    cutouts: Vec<(u32, [Vec2; 3])>,
    maps: Vec<TextureMap>,
}

impl AlphaMask {
    /// Alpha values below this are holes.
    pub const CUTOFF: f32 = 0.5;

    /// The mask of `scene` as the hit filter a backend takes (`None`: the scene has no cut-out).
    pub fn hit_filter(scene: &Scene) -> Option<std::sync::Arc<dyn HitFilter>> {
        AlphaMask::of_scene(scene).map(|m| std::sync::Arc::new(m) as std::sync::Arc<dyn HitFilter>)
    }

    /// The mask of `scene`, or `None` if no triangle's material has an alpha map.
    pub fn of_scene(scene: &Scene) -> Option<AlphaMask> {
        AlphaMask::new(
            &scene.mesh,
            &scene
                .materials
                .iter()
                .map(|m| m.textures.alpha.clone())
                .collect::<Vec<_>>(),
        )
    }

    /// The mask of `mesh` whose material `i` has alpha map `alpha[i]`; `None` if none has.
    pub fn new(mesh: &Mesh, alpha: &[Option<TextureMap>]) -> Option<AlphaMask> {
        let mut map_of = vec![u32::MAX; alpha.len()];
        let mut maps = Vec::new();
        for (i, a) in alpha.iter().enumerate() {
            if let Some(a) = a {
                map_of[i] = maps.len() as u32;
                maps.push(a.clone());
            }
        }
        if maps.is_empty() {
            return None;
        }
        let mut slot = vec![u32::MAX; mesh.triangle_count()];
        let mut cutouts = Vec::new();
        for (t, s) in slot.iter_mut().enumerate() {
            let map = mesh
                .material_ids
                .get(t)
                .and_then(|&m| map_of.get(m as usize))
                .copied()
                .unwrap_or(u32::MAX);
            if map == u32::MAX {
                continue;
            }
            let corner = |k: usize| {
                let uv = mesh.uv(t, [0.0, 1.0, 0.0][k], [0.0, 0.0, 1.0][k]);
                uv.unwrap_or(Vec2::ZERO)
            };
            *s = cutouts.len() as u32;
            cutouts.push((map, [corner(0), corner(1), corner(2)]));
        }
        Some(AlphaMask {
            slot,
            cutouts,
            maps,
        })
    }

    /// The alpha at barycentrics `(u, v)` of mesh triangle `prim` (1 for opaque triangles).
    #[inline]
    pub fn alpha(&self, prim: u32, u: f32, v: f32) -> f32 {
        let Some(&s) = self.slot.get(prim as usize) else {
            return 1.0;
        };
        let Some((map, [a, b, c])) = self.cutouts.get(s as usize) else {
            return 1.0;
        };
        let uv = *a * (1.0 - u - v) + *b * u + *c * v;
        self.maps.get(*map as usize).map_or(1.0, |m| m.scalar(uv))
    }
}

impl HitFilter for AlphaMask {
    #[inline]
    fn rejects(&self, prim: u32, u: f32, v: f32) -> bool {
        self.alpha(prim, u, v) < AlphaMask::CUTOFF
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::texture::MapOptions;
    use crate::scene::Texture;
    use std::sync::Arc;

    #[test]
    fn holes_follow_the_texture_and_other_triangles_stay_opaque() {
        // 2x1 texture: left texel transparent, right opaque.
        let tex = Texture::from_rgba8(2, 1, vec![[255, 255, 255, 0], [255, 255, 255, 255]])
            .expect("texture");
        let map = TextureMap::alpha_map(
            Arc::new(tex),
            MapOptions {
                clamp: true,
                ..MapOptions::default()
            },
        );
        let mesh = Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
            indices: vec![[0, 1, 2], [0, 1, 2]],
            material_ids: vec![0, 1],
            ..Mesh::default()
        };
        let m = AlphaMask::new(&mesh, &[Some(map), None]).expect("a cut-out material");
        // u is the weight of corner 1, whose uv is (1, 0): texture x follows u.
        assert!(m.rejects(0, 0.05, 0.1));
        assert!(!m.rejects(0, 0.95, 0.0));
        assert!(!m.rejects(1, 0.05, 0.1));
        assert!(!m.rejects(7, 0.05, 0.1));
        assert!(AlphaMask::new(&mesh, &[None, None]).is_none());
    }
}
