//! Indexed triangle mesh with per-triangle material ids and optional per-vertex normals and
//! texture coordinates.

use super::instance::Instancing;
use glam::{Vec2, Vec3};

/// Axis-aligned bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// Minimum corner.
    pub min: Vec3,
    /// Maximum corner.
    pub max: Vec3,
}

impl Aabb {
    /// The empty box (min = +inf, max = -inf), identity for [`Aabb::grow`].
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// Grows the box to contain `p`.
    #[inline]
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    /// The union of two boxes.
    #[inline]
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    /// True if the box contains no point.
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    /// Extent along each axis (zero for an empty box).
    pub fn extent(&self) -> Vec3 {
        if self.is_empty() {
            Vec3::ZERO
        } else {
            self.max - self.min
        }
    }

    /// Centre point.
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Surface area (zero for an empty box).
    pub fn surface_area(&self) -> f32 {
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
}

/// One indexed triangle mesh. Triangle `t` has vertices `indices[t]`, material
/// `material_ids[t]`; `normals` and `uvs`, when present, are per vertex and indexed like
/// positions (a vertex is one distinct position, texture coordinate and normal combination).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<[f32; 3]>,
    /// Optional per-vertex shading normals (same length as `positions`; zero where a vertex
    /// has none).
    pub normals: Option<Vec<[f32; 3]>>,
    /// Optional per-vertex texture coordinates (same length as `positions`), as written in the
    /// OBJ: v = 0 is the bottom of an image.
    pub uvs: Option<Vec<[f32; 2]>>,
    /// Triangle vertex indices.
    pub indices: Vec<[u32; 3]>,
    /// Material index per triangle.
    pub material_ids: Vec<u32>,
    /// Prototypes and their placements ([`super::instance`]); empty when every triangle is in
    /// scene space.
    pub instancing: Instancing,
}

impl Mesh {
    /// Number of triangles.
    #[inline]
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    /// The three vertices of triangle `t`.
    #[inline]
    pub fn triangle(&self, t: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[t];
        [
            Vec3::from(self.positions[a as usize]),
            Vec3::from(self.positions[b as usize]),
            Vec3::from(self.positions[c as usize]),
        ]
    }

    /// Area of triangle `t`.
    pub fn triangle_area(&self, t: usize) -> f32 {
        let [a, b, c] = self.triangle(t);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Number of world triangles (in scene space; all of them without instancing).
    #[inline]
    pub fn world_triangles(&self) -> usize {
        self.instancing.world_triangles(self.indices.len())
    }

    /// Triangles a render sees: the world ones plus each instance's prototype.
    pub fn placed_triangle_count(&self) -> u64 {
        self.instancing.placed_triangles(self.indices.len())
    }

    /// Corners of triangle `t` in scene space: as stored for a world triangle
    /// (`inst_id` = `INVALID_ID`), else placed by instance `inst_id`.
    #[inline]
    pub fn placed_triangle(&self, t: usize, inst_id: u32) -> [Vec3; 3] {
        let tri = self.triangle(t);
        match self.instancing.get(inst_id) {
            Some(i) => i.place(tri),
            None => tri,
        }
    }

    /// Scene-space bounds of everything traced: the world triangles and every instance.
    pub fn bounds(&self) -> Aabb {
        let world = self.range_bounds(0..self.world_triangles());
        let prototypes: Vec<Aabb> = self
            .instancing
            .prototypes
            .iter()
            .map(|r| self.range_bounds(r.start as usize..r.end as usize))
            .collect();
        self.instancing.instances.iter().fold(world, |b, i| {
            b.union(&i.bounds(&prototypes[i.prototype() as usize]))
        })
    }

    /// Bounds of the vertices of triangles `range`, as stored (object space for a
    /// prototype's).
    pub fn range_bounds(&self, range: std::ops::Range<usize>) -> Aabb {
        use rayon::prelude::*;
        self.indices[range]
            .par_chunks(1 << 16)
            .map(|tris| {
                let mut b = Aabb::EMPTY;
                for tri in tris {
                    for &i in tri {
                        b.grow(Vec3::from(self.positions[i as usize]));
                    }
                }
                b
            })
            .reduce(|| Aabb::EMPTY, |a, b| a.union(&b))
    }

    /// Interpolated, normalised shading normal at barycentrics (u, v) of triangle `t`, or `None`
    /// if the mesh has no normals or they cancel out.
    pub fn shading_normal(&self, t: usize, u: f32, v: f32) -> Option<Vec3> {
        let normals = self.normals.as_ref()?;
        let [a, b, c] = self.indices[t];
        let n = Vec3::from(normals[a as usize]) * (1.0 - u - v)
            + Vec3::from(normals[b as usize]) * u
            + Vec3::from(normals[c as usize]) * v;
        n.try_normalize()
    }

    /// Interpolated texture coordinates at barycentrics (u, v) of triangle `t`, or `None` if
    /// the mesh has none.
    pub fn uv(&self, t: usize, u: f32, v: f32) -> Option<Vec2> {
        let uvs = self.uvs.as_ref()?;
        let [a, b, c] = self.indices[t];
        Some(
            Vec2::from(uvs[a as usize]) * (1.0 - u - v)
                + Vec2::from(uvs[b as usize]) * u
                + Vec2::from(uvs[c as usize]) * v,
        )
    }

    /// How fast texture coordinates change across triangle `t`: the square root of its area
    /// in texture coordinates over its area in the scene, i.e. texture-coordinate units per
    /// scene unit (0 where the mesh has no texture coordinates or either area is 0). A
    /// footprint `w` scene units wide covers `w` times this of the texture (the ray cones'
    /// triangle LOD constant, Akenine-Moeller et al. 2019).
    pub fn uv_per_world(&self, t: usize) -> f32 {
        self.uv_per_world_at(t, self.triangle(t))
    }

    /// [`Mesh::uv_per_world`] of triangle `t` with its corners at `corners` (an instance's
    /// triangle placed in scene space).
    pub fn uv_per_world_at(&self, t: usize, corners: [Vec3; 3]) -> f32 {
        let Some(uvs) = self.uvs.as_ref() else {
            return 0.0;
        };
        let [a, b, c] = self.indices[t].map(|i| i as usize);
        let [ta, tb, tc] = [uvs[a], uvs[b], uvs[c]].map(Vec2::from);
        let uv_area = (tb - ta).perp_dot(tc - ta).abs();
        let [pa, pb, pc] = corners;
        let area = (pb - pa).cross(pc - pa).length();
        let r = (uv_area / area).sqrt();
        if r.is_finite() {
            r
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A right triangle of legs 2 whose texture coordinates are half its positions: 0.5
    /// texture units per scene unit, whatever its orientation or winding; none without
    /// coordinates, or where they collapse.
    #[test]
    fn uv_per_world_is_the_ratio_of_the_lengths() {
        let mut m = Mesh {
            positions: vec![[0.0; 3], [0.0, 0.0, 2.0], [0.0, 2.0, 0.0]],
            uvs: Some(vec![[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]]),
            indices: vec![[0, 1, 2], [0, 0, 0]],
            material_ids: vec![0, 0],
            ..Mesh::default()
        };
        assert!((m.uv_per_world(0) - 0.5).abs() < 1e-7);
        assert_eq!(m.uv_per_world(1), 0.0); // zero areas
        m.uvs = None;
        assert_eq!(m.uv_per_world(0), 0.0);
    }

    #[test]
    fn uv_interpolates_with_the_barycentrics_of_shading_normal() {
        let m = Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]),
            indices: vec![[0, 1, 2]],
            material_ids: vec![0],
            ..Mesh::default()
        };
        assert_eq!(m.uv(0, 0.0, 0.0), Some(Vec2::ZERO));
        assert_eq!(m.uv(0, 1.0, 0.0), Some(Vec2::X));
        assert_eq!(m.uv(0, 0.25, 0.5), Some(Vec2::new(0.25, 0.5)));
        assert_eq!(Mesh { uvs: None, ..m }.uv(0, 0.2, 0.2), None);
    }
}
