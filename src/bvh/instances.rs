//! The BVH's second level: a tree over instance boxes, walked by whole clusters, each instance
//! reached tracing its prototype's own [`Bvh`] with the rays moved to object space.
//!
//! A walk carries the rays still active for a node as one range of a shared index arena (the
//! cluster walk's scheme, one level up): a node's box is tested for those rays, the survivors
//! go down, and at an instance they are moved into object space together and traced through the
//! prototype's tree as one cluster (or ray by ray for unordered streams), so a cluster loads
//! each prototype node once per instance it reaches, and the last-occluder cache of shadow rays
//! works across the instances of one prototype (a pack that blocked a ray in one placement is
//! tested first in the next). Affine maps keep the ray parameter, so `tnear`/`tfar` need no
//! change.
//!
//! Ties: which instance a walk meets first depends on the rays it travels with (children are
//! visited nearest first for the cluster's lead ray), so a hit found at exactly the `t` the
//! ray already has replaces it only when its `(instance, triangle)` is smaller, world
//! triangles counting as instance `u32::MAX`. The result is the smallest `(t, instance,
//! triangle)` whatever the order, bit for bit.

use super::{BuildParams, Bvh, Counters, WalkParams};
use crate::ray::{HitFilter, Ray, RayHit, INVALID_ID};
use crate::scene::{Aabb, Instance, Mesh};
use glam::Vec3;
use rayon::prelude::*;
use std::sync::Arc;

/// Fewer rays than this reaching an instance are traced ray by ray even in a cluster: split
/// among instances a cluster is a few rays each, too few for the group walk to pay (measured
/// on `gen-scene --instances`).
const SMALL: usize = 64;

/// Instances per leaf of the top tree.
const LEAF: usize = 2;

/// A node of the top tree: an inner node's children are `a` and `b`; a leaf's instances are
/// `order[a..a + b]`.
#[derive(Clone, Copy, Debug)]
struct TopNode {
    bb: Aabb,
    leaf: bool,
    /// The axis the children were split along (visit order).
    axis: u8,
    a: u32,
    b: u32,
}

/// The prototypes' trees and the tree over their placements.
#[derive(Clone, Debug)]
pub struct InstanceLevel {
    prototypes: Vec<Bvh>,
    instances: Vec<Instance>,
    nodes: Vec<TopNode>,
    order: Vec<u32>,
}

/// Per-call scratch of a walk.
#[derive(Default)]
struct Scratch {
    arena: Vec<u32>,
    /// Inverse directions of the rays (slab tests of the top boxes).
    inv: Vec<Vec3>,
    hits: Vec<RayHit>,
    shadows: Vec<Ray>,
}

impl InstanceLevel {
    /// The second level of `mesh` (`None` without instancing): one tree per prototype, built in
    /// parallel, each filtered by `filter` and traversed on `bvh_isa`-like settings of `like`.
    pub fn build(
        mesh: &Mesh,
        params: BuildParams,
        filter: Option<Arc<dyn HitFilter>>,
        like: &Bvh,
    ) -> Option<InstanceLevel> {
        let inst = &mesh.instancing;
        if inst.is_empty() {
            return None;
        }
        let prototypes: Vec<Bvh> = inst
            .prototypes
            .par_iter()
            .map(|r| {
                let mut b = Bvh::build_range(mesh, r.start as usize..r.end as usize, params);
                b.set_hit_filter(filter.clone());
                b.isa = like.isa;
                b
            })
            .collect();
        let boxes: Vec<Aabb> = inst
            .instances
            .iter()
            .map(|i| pad(i.bounds(&prototypes[i.prototype() as usize].bounds_or_empty())))
            .collect();
        let mut order: Vec<u32> = (0..inst.instances.len() as u32)
            .filter(|&i| !boxes[i as usize].is_empty())
            .collect();
        let mut nodes = Vec::new();
        if !order.is_empty() {
            let n = order.len();
            build_top(&boxes, &mut order, 0, n, &mut nodes);
        }
        Some(InstanceLevel {
            prototypes,
            instances: inst.instances.clone(),
            nodes,
            order,
        })
    }

    /// The prototypes' trees, in [`crate::scene::Instancing::prototypes`]' order.
    pub fn prototypes(&self) -> &[Bvh] {
        &self.prototypes
    }

    /// Bytes of the top tree and the placements (the per-instance memory).
    pub fn top_bytes(&self) -> usize {
        self.nodes.len() * std::mem::size_of::<TopNode>()
            + self.order.len() * 4
            + self.instances.len() * std::mem::size_of::<Instance>()
    }

    /// Closest hits of `rays` on the instances, improving the hits they carry (the world
    /// triangles' walk comes first). `cluster`: each prototype is traced with the cluster walk,
    /// else ray by ray.
    pub fn intersect<const COUNT: bool>(
        &self,
        rays: &mut [RayHit],
        cluster: bool,
        params: &WalkParams,
        c: &mut Counters,
    ) {
        if self.nodes.is_empty() || rays.is_empty() {
            return;
        }
        let mut s = Scratch::default();
        s.inv.extend(rays.iter().map(|r| inv_dir(&r.ray)));
        s.arena.extend(0..rays.len() as u32);
        let lead = rays[0].ray.dir();
        self.visit_closest::<COUNT>(0, 0, rays.len(), lead, rays, cluster, params, &mut s, c);
    }

    /// Occlusion of `rays` by the instances (rays already occluded are left alone).
    pub fn occluded<const COUNT: bool>(
        &self,
        rays: &mut [Ray],
        cluster: bool,
        params: &WalkParams,
        c: &mut Counters,
    ) {
        if self.nodes.is_empty() || rays.is_empty() {
            return;
        }
        let mut s = Scratch::default();
        s.inv.extend(rays.iter().map(inv_dir));
        s.arena
            .extend((0..rays.len() as u32).filter(|&i| !rays[i as usize].is_occluded()));
        let n = s.arena.len();
        self.visit_any::<COUNT>(0, 0, n, rays, cluster, params, &mut s, c);
    }

    /// The rays of `arena[from..to]` whose interval meets node `node`'s box, appended to the
    /// arena; returns where they start.
    fn survivors<const COUNT: bool>(
        &self,
        node: usize,
        from: usize,
        to: usize,
        ray: impl Fn(usize) -> (Vec3, f32, f32),
        s: &mut Scratch,
        c: &mut Counters,
    ) -> usize {
        let bb = self.nodes[node].bb;
        let start = s.arena.len();
        if COUNT {
            c.node_fetches += 1;
            c.nodes_visited += (to - from) as u64;
        }
        for k in from..to {
            let i = s.arena[k] as usize;
            let (org, tnear, tfar) = ray(i);
            if slab(&bb, org, s.inv[i], tnear, tfar) {
                s.arena.push(i as u32);
            }
        }
        start
    }

    #[allow(clippy::too_many_arguments)]
    fn visit_closest<const COUNT: bool>(
        &self,
        node: usize,
        from: usize,
        to: usize,
        lead: Vec3,
        rays: &mut [RayHit],
        cluster: bool,
        params: &WalkParams,
        s: &mut Scratch,
        c: &mut Counters,
    ) {
        let start = self.survivors::<COUNT>(
            node,
            from,
            to,
            |i| (rays[i].ray.org(), rays[i].ray.tnear, rays[i].ray.tfar),
            s,
            c,
        );
        let end = s.arena.len();
        if start < end {
            let n = self.nodes[node];
            if n.leaf {
                for k in n.a..n.a + n.b {
                    let inst = self.order[k as usize];
                    self.trace_closest::<COUNT>(inst, start, end, rays, cluster, params, s, c);
                }
            } else {
                let (near, far) = nearest_first(&n, lead);
                self.visit_closest::<COUNT>(near, start, end, lead, rays, cluster, params, s, c);
                self.visit_closest::<COUNT>(far, start, end, lead, rays, cluster, params, s, c);
            }
        }
        s.arena.truncate(start);
    }

    #[allow(clippy::too_many_arguments)]
    fn visit_any<const COUNT: bool>(
        &self,
        node: usize,
        from: usize,
        to: usize,
        rays: &mut [Ray],
        cluster: bool,
        params: &WalkParams,
        s: &mut Scratch,
        c: &mut Counters,
    ) {
        let start = self.survivors::<COUNT>(
            node,
            from,
            to,
            |i| (rays[i].org(), rays[i].tnear, rays[i].tfar),
            s,
            c,
        );
        let end = s.arena.len();
        if start < end {
            let n = self.nodes[node];
            if n.leaf {
                for k in n.a..n.a + n.b {
                    let inst = self.order[k as usize];
                    self.trace_any::<COUNT>(inst, start, end, rays, cluster, params, s, c);
                }
            } else {
                let (a, b) = (n.a as usize, n.b as usize);
                self.visit_any::<COUNT>(a, start, end, rays, cluster, params, s, c);
                self.visit_any::<COUNT>(b, start, end, rays, cluster, params, s, c);
            }
        }
        s.arena.truncate(start);
    }

    /// Traces the rays `arena[from..to]` through instance `inst`.
    #[allow(clippy::too_many_arguments)]
    fn trace_closest<const COUNT: bool>(
        &self,
        inst: u32,
        from: usize,
        to: usize,
        rays: &mut [RayHit],
        cluster: bool,
        params: &WalkParams,
        s: &mut Scratch,
        c: &mut Counters,
    ) {
        let instance = &self.instances[inst as usize];
        let m = instance.to_object();
        let mut hits = std::mem::take(&mut s.hits);
        hits.clear();
        hits.extend(s.arena[from..to].iter().map(|&i| {
            let r = &rays[i as usize].ray;
            let (o, d) = (m.transform_point3(r.org()), m.transform_vector3(r.dir()));
            RayHit {
                ray: Ray::new(o, d, r.tnear, r.tfar, r.id),
                hit: crate::ray::Hit::NONE,
            }
        }));
        let bvh = &self.prototypes[instance.prototype() as usize];
        trace_prototype::<COUNT>(bvh, &mut hits, cluster, params, c);
        for (k, h) in hits.iter().enumerate() {
            if h.hit.geom_id == INVALID_ID {
                continue;
            }
            let rh = &mut rays[s.arena[from + k] as usize];
            let old_key = (rh.hit.inst_id, rh.hit.prim_id);
            let better = h.ray.tfar < rh.ray.tfar
                || (rh.hit.geom_id == INVALID_ID)
                || (inst, h.hit.prim_id) < old_key;
            if !better {
                continue;
            }
            let ng = instance.normal(h.hit.ng());
            rh.ray.tfar = h.ray.tfar;
            rh.hit = crate::ray::Hit {
                ng_x: ng.x,
                ng_y: ng.y,
                ng_z: ng.z,
                inst_id: inst,
                ..h.hit
            };
        }
        s.hits = hits;
    }

    #[allow(clippy::too_many_arguments)]
    fn trace_any<const COUNT: bool>(
        &self,
        inst: u32,
        from: usize,
        to: usize,
        rays: &mut [Ray],
        cluster: bool,
        params: &WalkParams,
        s: &mut Scratch,
        c: &mut Counters,
    ) {
        let instance = &self.instances[inst as usize];
        let m = instance.to_object();
        let mut shadows = std::mem::take(&mut s.shadows);
        shadows.clear();
        shadows.extend(s.arena[from..to].iter().map(|&i| {
            let r = &rays[i as usize];
            let (o, d) = (m.transform_point3(r.org()), m.transform_vector3(r.dir()));
            Ray::new(o, d, r.tnear, r.tfar, r.id)
        }));
        let bvh = &self.prototypes[instance.prototype() as usize];
        if cluster && shadows.len() >= SMALL {
            for ch in shadows.chunks_mut(crate::backend::bvh::MAX_CLUSTER) {
                bvh.occluded_cluster::<COUNT>(ch, params, c);
            }
        } else {
            bvh.occluded_rays::<COUNT>(&mut shadows, c);
        }
        for (k, r) in shadows.iter().enumerate() {
            if r.is_occluded() {
                rays[s.arena[from + k] as usize].tfar = f32::NEG_INFINITY;
            }
        }
        s.shadows = shadows;
    }
}

fn trace_prototype<const COUNT: bool>(
    bvh: &Bvh,
    hits: &mut [RayHit],
    cluster: bool,
    params: &WalkParams,
    c: &mut Counters,
) {
    if cluster && hits.len() >= SMALL {
        for ch in hits.chunks_mut(crate::backend::bvh::MAX_CLUSTER) {
            bvh.intersect_cluster::<COUNT>(ch, params, c);
        }
    } else {
        bvh.intersect_rays::<COUNT>(hits, c);
    }
}

impl Bvh {
    /// Bounds of the tree, empty for a tree without triangles.
    fn bounds_or_empty(&self) -> Aabb {
        if self.stats.triangles == self.stats.invalid_triangles {
            Aabb::EMPTY
        } else {
            self.bounds()
        }
    }
}

/// The children of inner node `n` in the order a ray along `dir` meets them.
#[inline]
fn nearest_first(n: &TopNode, dir: Vec3) -> (usize, usize) {
    let (a, b) = (n.a as usize, n.b as usize);
    if dir[n.axis as usize] < 0.0 {
        (b, a)
    } else {
        (a, b)
    }
}

/// `1 / dir` per component.
#[inline]
fn inv_dir(r: &Ray) -> Vec3 {
    Vec3::ONE / r.dir()
}

/// True if the ray meets box `bb` within `[tnear, tfar]` (conservatively: the boxes are
/// padded, the far end widened by a few ulps).
#[inline]
fn slab(bb: &Aabb, org: Vec3, inv: Vec3, tnear: f32, tfar: f32) -> bool {
    let t1 = (bb.min - org) * inv;
    let t2 = (bb.max - org) * inv;
    let lo = t1.min(t2).max_element().max(tnear);
    let hi = t1.max(t2).min_element().min(tfar);
    lo <= hi * (1.0 + 4.0 * f32::EPSILON)
}

/// A box grown by a small fraction of its size (and of its distance from the origin), so
/// rounding in the placement cannot cut off a triangle's edge.
fn pad(b: Aabb) -> Aabb {
    if b.is_empty() {
        return b;
    }
    let e = (b.max - b.min).max_element() * 1e-5
        + b.min.abs().max(b.max.abs()).max_element() * 4.0 * f32::EPSILON;
    Aabb {
        min: b.min - Vec3::splat(e),
        max: b.max + Vec3::splat(e),
    }
}

/// Builds the top tree over `order[lo..hi]` (median split along the widest axis of the
/// centres), appending nodes; returns the subtree's node index.
fn build_top(
    boxes: &[Aabb],
    order: &mut [u32],
    lo: usize,
    hi: usize,
    nodes: &mut Vec<TopNode>,
) -> usize {
    let bb = order[lo..hi]
        .iter()
        .fold(Aabb::EMPTY, |a, &i| a.union(&boxes[i as usize]));
    let me = nodes.len();
    nodes.push(TopNode {
        bb,
        leaf: true,
        axis: 0,
        a: lo as u32,
        b: (hi - lo) as u32,
    });
    if hi - lo <= LEAF {
        return me;
    }
    let mut centres = Aabb::EMPTY;
    for &i in &order[lo..hi] {
        centres.grow(boxes[i as usize].center());
    }
    let e = centres.extent();
    let axis = if e.x >= e.y && e.x >= e.z {
        0
    } else if e.y >= e.z {
        1
    } else {
        2
    };
    let mid = (lo + hi) / 2;
    order[lo..hi].select_nth_unstable_by(mid - lo, |&p, &q| {
        let (cp, cq) = (boxes[p as usize].center(), boxes[q as usize].center());
        cp[axis].total_cmp(&cq[axis]).then(p.cmp(&q))
    });
    let a = build_top(boxes, order, lo, mid, nodes);
    let b = build_top(boxes, order, mid, hi, nodes);
    nodes[me] = TopNode {
        bb,
        leaf: false,
        axis: axis as u8,
        a: a as u32,
        b: b as u32,
    };
    me
}
