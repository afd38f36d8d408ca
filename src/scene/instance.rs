//! Instancing: a mesh stored once, in its own (object) space, and placed many times by affine
//! transforms, as glTF nodes that share a mesh place it.
//!
//! A [`Mesh`](super::Mesh) with instancing keeps its triangles in two parts: first the *world*
//! triangles (already in scene space, traced as they are), then the *prototypes*, consecutive
//! triangle ranges in object space that are traced only through their [`Instance`]s. Backends
//! build one acceleration structure per prototype and one over the placements (Embree's
//! instance geometry; the BVH's two-level walk), so memory and build time grow with the
//! unique triangles, not the placed ones. A hit on an instance reports the instance's index in
//! `Hit::inst_id`, the prototype triangle's index in the mesh in `prim_id` and the geometric
//! normal in scene space; shading moves the triangle to scene space with the instance's
//! transform ([`Instance::place`]).
//!
//! Emitting triangles are never instanced (the loaders copy a mesh whose material emits):
//! each emitting triangle is a light of its own, sampled by its area in scene space.

use super::mesh::Aabb;
use glam::{Affine3A, Mat3, Vec3};
use std::ops::Range;

/// One placement of a prototype: its transform to scene space and what shading needs of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    prototype: u32,
    to_world: Affine3A,
    to_object: Affine3A,
    /// Inverse transpose of the linear part: takes normals to scene space.
    normal_to_world: Mat3,
    mirrors: bool,
}

impl Instance {
    /// Prototype `prototype` placed by `to_world`; `None` where the transform is not finite
    /// or not invertible (such a placement has no surface to hit).
    pub fn new(prototype: u32, to_world: Affine3A) -> Option<Instance> {
        let det = to_world.matrix3.determinant();
        if !(to_world.is_finite() && det.abs() > 0.0 && det.is_finite()) {
            return None;
        }
        let to_object = to_world.inverse();
        if !to_object.is_finite() {
            return None;
        }
        Some(Instance {
            prototype,
            to_world,
            to_object,
            normal_to_world: Mat3::from(to_object.matrix3).transpose(),
            mirrors: det < 0.0,
        })
    }

    /// Index of the placed prototype in [`Instancing::prototypes`].
    #[inline]
    pub fn prototype(&self) -> u32 {
        self.prototype
    }

    /// Object space to scene space.
    #[inline]
    pub fn to_world(&self) -> &Affine3A {
        &self.to_world
    }

    /// Scene space to object space (what rays are moved by before a prototype is traced).
    #[inline]
    pub fn to_object(&self) -> &Affine3A {
        &self.to_object
    }

    /// A normal (or any covector) of object space in scene space, not normalised.
    #[inline]
    pub fn normal(&self, n: Vec3) -> Vec3 {
        self.normal_to_world * n
    }

    /// True when the transform mirrors (negative determinant): a triangle's winding turns,
    /// so the side it faces is the other one of its placed corners' winding.
    #[inline]
    pub fn mirrors(&self) -> bool {
        self.mirrors
    }

    /// Corners of an object-space triangle in scene space.
    #[inline]
    pub fn place(&self, corners: [Vec3; 3]) -> [Vec3; 3] {
        corners.map(|p| self.to_world.transform_point3(p))
    }

    /// Scene-space box around an object-space box (its eight corners placed).
    pub fn bounds(&self, object: &Aabb) -> Aabb {
        let mut b = Aabb::EMPTY;
        if object.is_empty() {
            return b;
        }
        for i in 0..8 {
            let c = Vec3::new(
                if i & 1 == 0 {
                    object.min.x
                } else {
                    object.max.x
                },
                if i & 2 == 0 {
                    object.min.y
                } else {
                    object.max.y
                },
                if i & 4 == 0 {
                    object.min.z
                } else {
                    object.max.z
                },
            );
            b.grow(self.to_world.transform_point3(c));
        }
        b
    }
}

/// The prototypes of a mesh and their placements (empty: no instancing).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Instancing {
    /// Triangle ranges of the mesh in object space, in order, one after the other, the last
    /// ending at the mesh's last triangle; the triangles before the first are world triangles.
    pub prototypes: Vec<Range<u32>>,
    /// The placements.
    pub instances: Vec<Instance>,
}

impl Instancing {
    /// True when nothing is instanced.
    pub fn is_empty(&self) -> bool {
        self.prototypes.is_empty()
    }

    /// How many of the mesh's `triangles` are world triangles (the rest are prototypes').
    #[inline]
    pub fn world_triangles(&self, triangles: usize) -> usize {
        self.prototypes
            .first()
            .map_or(triangles, |r| r.start as usize)
    }

    /// The instance `inst_id` names (a hit's `Hit::inst_id`); `None` for a world triangle's
    /// hit (`INVALID_ID`) or an index past the end.
    #[inline]
    pub fn get(&self, inst_id: u32) -> Option<&Instance> {
        self.instances.get(inst_id as usize)
    }

    /// Checks the layout against a mesh of `triangles` triangles: prototypes consecutive,
    /// non-empty and ending at the last triangle; every instance's prototype exists. The
    /// message says what is wrong.
    pub fn check(&self, triangles: usize) -> Result<(), String> {
        let mut at = self.world_triangles(triangles) as u64;
        for (i, r) in self.prototypes.iter().enumerate() {
            if r.start as u64 != at || r.end <= r.start {
                return Err(format!(
                    "prototype {i} covers triangles {}..{} (expected a non-empty range from {at})",
                    r.start, r.end
                ));
            }
            at = r.end as u64;
        }
        if at != triangles as u64 {
            return Err(format!(
                "the prototypes end at triangle {at} of {triangles}"
            ));
        }
        if let Some((i, inst)) = self
            .instances
            .iter()
            .enumerate()
            .find(|(_, inst)| inst.prototype as usize >= self.prototypes.len())
        {
            return Err(format!(
                "instance {i} places prototype {} of {}",
                inst.prototype,
                self.prototypes.len()
            ));
        }
        Ok(())
    }

    /// Triangles a render sees: the world ones plus every placement's prototype.
    pub fn placed_triangles(&self, triangles: usize) -> u64 {
        self.world_triangles(triangles) as u64
            + self
                .instances
                .iter()
                .map(|i| {
                    let r = &self.prototypes[i.prototype as usize];
                    (r.end - r.start) as u64
                })
                .sum::<u64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Quat;

    #[test]
    fn an_instance_places_corners_normals_and_boxes_consistently() {
        let to_world = Affine3A::from_scale_rotation_translation(
            Vec3::new(2.0, 1.0, 0.5),
            Quat::from_rotation_y(0.7),
            Vec3::new(1.0, -2.0, 3.0),
        );
        let i = Instance::new(0, to_world).expect("invertible");
        assert!(!i.mirrors());
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let [a, b, c] = i.place(tri);
        // The placed normal is perpendicular to the placed edges.
        let n = i.normal(Vec3::Z);
        assert!(n.dot(b - a).abs() < 1e-5 && n.dot(c - a).abs() < 1e-5);
        // ... and on the winding's side.
        assert!(n.dot((b - a).cross(c - a)) > 0.0);
        let bb = i.bounds(&Aabb {
            min: Vec3::ZERO,
            max: Vec3::ONE,
        });
        for p in [a, b, c] {
            assert!(p.cmpge(bb.min - 1e-5).all() && p.cmple(bb.max + 1e-5).all());
        }
        let back = i.to_object().transform_point3(b);
        assert!((back - Vec3::X).length() < 1e-5);
        let mirror = Instance::new(0, Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0))).unwrap();
        assert!(mirror.mirrors());
        assert!(Instance::new(0, Affine3A::from_scale(Vec3::new(0.0, 1.0, 1.0))).is_none());
        assert!(Instance::new(0, Affine3A::from_translation(Vec3::NAN)).is_none());
    }

    #[test]
    fn check_names_what_is_wrong_with_a_layout() {
        let inst = Instance::new(0, Affine3A::IDENTITY).unwrap();
        let ok = Instancing {
            prototypes: vec![4..6, 6..10],
            instances: vec![inst, inst],
        };
        assert_eq!(ok.check(10), Ok(()));
        assert_eq!(ok.world_triangles(10), 4);
        assert_eq!(ok.placed_triangles(10), 4 + 2 + 2);
        assert!(ok
            .check(11)
            .unwrap_err()
            .contains("end at triangle 10 of 11"));
        let gap = Instancing {
            prototypes: vec![4..6, 7..10],
            ..ok.clone()
        };
        assert!(gap.check(10).unwrap_err().contains("prototype 1"));
        let far = Instancing {
            instances: vec![Instance::new(2, Affine3A::IDENTITY).unwrap()],
            ..ok.clone()
        };
        assert!(far
            .check(10)
            .unwrap_err()
            .contains("instance 0 places prototype 2"));
        assert_eq!(Instancing::default().world_triangles(7), 7);
        assert_eq!(Instancing::default().check(7), Ok(()));
    }
}
