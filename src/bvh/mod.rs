//! A pure-Rust BVH over a [`Mesh`]: parallel binned-SAH build collapsed into a wide tree,
//! single-ray traversal and a cluster (ray-stream) traversal that walks the tree once for a
//! whole cluster of coherent rays.
//!
//! Conventions are Embree's (see [`crate::ray`]): a hit is accepted for `t` in `(tnear, tfar]`,
//! `u`/`v` weight vertices 1/2, `ng` is Embree's unnormalised `cross(v2 - v0, v0 - v1)`,
//! `geom_id` 0 and `prim_id` the triangle's index in the mesh. Triangles are both-sided. Ties
//! between triangles at exactly the same `t` go to the smaller `prim_id`, so every traversal
//! order gives the same answer bit for bit. Triangles with a non-finite vertex (or a coordinate
//! beyond Embree's 1.844e18 limit, or an index out of range) are left out of the tree, as
//! Embree does, and are never hit.

/// Declares each `$name`, a walk of the tree as a [`Kernel`] for [`dispatch`]: the tree, the
/// walk's other arguments and the counters as fields, and `run` calling
/// `$walk::<S, COUNT>(s, bvh, fields..., c)`.
macro_rules! walk_kernels {
    ($($(#[$doc:meta])* $name:ident { $($field:ident: $ty:ty),+ } => $($walk:ident)::+;)+) => {$(
        $(#[$doc])*
        struct $name<'a, const COUNT: bool> {
            bvh: &'a Bvh,
            $($field: $ty,)+
            c: &'a mut Counters,
        }

        impl<const COUNT: bool> Kernel for $name<'_, COUNT> {
            type Output = ();
            #[inline(always)]
            fn run<S: Simd>(self, s: S) {
                $($walk)::+::<S, COUNT>(s, self.bvh, $(self.$field,)+ self.c)
            }
        }
    )+};
}

mod builder;
mod cluster;
mod collapse;
pub mod entry;
mod frustum;
mod instances;
mod simd;
mod single;
mod tri;

pub use builder::BuildParams;
pub use instances::InstanceLevel;
use simd::{dispatch, Kernel, Selected, Simd};
pub use simd::{Isa, IsaError, ISA_ENV};
pub use tri::Tri;
use tri::Tri4;

/// Children per node: eight, one lane per child in the eight-lane box tests (the cluster
/// walk's frustum test runs on two four-lane halves).
pub const ARITY: usize = 8;

use crate::ray::{HitFilter, Ray, RayHit};
use crate::scene::{Aabb, Mesh};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Child slot value of an empty slot.
pub const EMPTY_CHILD: u32 = u32::MAX;
/// Bit set in a child slot that refers to a leaf (the other bits: first triangle index).
pub const LEAF_BIT: u32 = 1 << 31;

/// A wide BVH node of [`ARITY`] children: the child boxes in structure-of-arrays form, so one
/// pass over the arrays tests a ray against all children (`32 * ARITY` bytes, cache-line
/// aligned).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Node {
    /// Child box minimum x.
    pub min_x: [f32; ARITY],
    /// Child box minimum y.
    pub min_y: [f32; ARITY],
    /// Child box minimum z.
    pub min_z: [f32; ARITY],
    /// Child box maximum x.
    pub max_x: [f32; ARITY],
    /// Child box maximum y.
    pub max_y: [f32; ARITY],
    /// Child box maximum z.
    pub max_z: [f32; ARITY],
    /// Child slots: an inner node index, [`LEAF_BIT`] | first triangle, or [`EMPTY_CHILD`].
    pub child: [u32; ARITY],
    /// Triangle count of leaf children (0 for inner and empty slots).
    pub count: [u32; ARITY],
}

impl Node {
    /// A node with only empty slots (boxes that no ray enters).
    pub const EMPTY: Node = Node {
        min_x: [f32::INFINITY; ARITY],
        min_y: [f32::INFINITY; ARITY],
        min_z: [f32::INFINITY; ARITY],
        max_x: [f32::NEG_INFINITY; ARITY],
        max_y: [f32::NEG_INFINITY; ARITY],
        max_z: [f32::NEG_INFINITY; ARITY],
        child: [EMPTY_CHILD; ARITY],
        count: [0; ARITY],
    };

    fn set(&mut self, i: usize, bb: &Aabb, child: u32, count: u32) {
        if child == EMPTY_CHILD {
            return;
        }
        self.min_x[i] = bb.min.x;
        self.min_y[i] = bb.min.y;
        self.min_z[i] = bb.min.z;
        self.max_x[i] = bb.max.x;
        self.max_y[i] = bb.max.y;
        self.max_z[i] = bb.max.z;
        self.child[i] = child;
        self.count[i] = count;
    }

    /// Box of child slot `i` (empty for an empty slot).
    pub fn child_box(&self, i: usize) -> Aabb {
        Aabb {
            min: glam::Vec3::new(self.min_x[i], self.min_y[i], self.min_z[i]),
            max: glam::Vec3::new(self.max_x[i], self.max_y[i], self.max_z[i]),
        }
    }

    /// Bit `i` set for each non-empty child slot `i`, in one eight-lane compare (the slot
    /// loop compiled to half vector, half scalar code).
    #[inline(always)]
    pub(crate) fn full_mask<S: Simd>(&self, s: S) -> u32 {
        s.ne_u32x8(&self.child, EMPTY_CHILD)
    }
}

/// Slots `4h..4h + 4` of a per-child array as one SSE vector (the box tests run on halves).
#[inline(always)]
pub(crate) fn lanes(a: &[f32; ARITY], h: usize) -> glam::Vec4 {
    glam::Vec4::new(a[4 * h], a[4 * h + 1], a[4 * h + 2], a[4 * h + 3])
}

/// Numbers describing a built BVH.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BvhStats {
    /// Wall-clock build time (parallel, on rayon's pool).
    pub build_time: Duration,
    /// Triangles in the mesh.
    pub triangles: usize,
    /// Triangles left out because a vertex is non-finite, too large or out of range.
    pub invalid_triangles: usize,
    /// Wide ([`ARITY`]-child) nodes.
    pub nodes: usize,
    /// Leaves.
    pub leaves: usize,
    /// Depth of the deepest leaf in the binary build tree (bounds the wide tree's depth).
    pub max_depth: u32,
    /// Bytes of the wide nodes.
    pub node_bytes: usize,
    /// Bytes of the reordered triangles (in packs of four, padding included).
    pub triangle_bytes: usize,
    /// Node bytes per mesh triangle.
    pub node_bytes_per_triangle: f64,
    /// All bytes (nodes and triangles) per mesh triangle.
    pub bytes_per_triangle: f64,
    /// SAH cost of the wide tree: sum over inner nodes of `area/root area * C_TRAV` plus over
    /// leaves of `area/root area * count * C_TRI`, with `C_TRAV = 2`, `C_TRI = 1`.
    pub sah_cost: f64,
}

/// The BVH: wide nodes (root at index 0) and the reordered triangles the leaves index, stored
/// only in packs of four; and the instruction set its traversals run on.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    /// The reordered triangles in packs of four (`packs[k]` holds triangles `4k..4k + 4`);
    /// leaves start at multiples of four, padded with never-hit triangles.
    packs: Vec<Tri4>,
    stats: BvhStats,
    /// Hits the leaves reject (alpha cut-outs), if any.
    filter: Option<Arc<dyn HitFilter>>,
    /// The instruction set the traversals run on.
    isa: Selected,
}

/// Work counters of one traversal call, added to shared totals once per call.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Rays traced.
    pub rays: u64,
    /// Node visits summed over rays.
    pub nodes_visited: u64,
    /// Node loads (once per node for a whole cluster).
    pub node_fetches: u64,
    /// Ray/triangle tests.
    pub triangles_tested: u64,
}

impl Counters {
    /// Adds `o` into `self`.
    pub fn add(&mut self, o: &Counters) {
        self.rays += o.rays;
        self.nodes_visited += o.nodes_visited;
        self.node_fetches += o.node_fetches;
        self.triangles_tested += o.triangles_tested;
    }
}

/// Tuning of the BVH's cluster walk (how a cluster's rays traverse the tree; how rays are
/// grouped into clusters is `cluster::ClusterParams`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WalkParams {
    /// A node reached by fewer active rays than this is finished ray by ray (single-ray
    /// traversal of the subtree).
    pub fallback: usize,
}

impl Default for WalkParams {
    fn default() -> Self {
        WalkParams { fallback: 8 }
    }
}

impl Bvh {
    /// Sets the test every candidate hit must pass (alpha cut-outs; `None`: all are kept).
    pub fn set_hit_filter(&mut self, filter: Option<Arc<dyn HitFilter>>) {
        self.filter = filter;
    }

    /// True if the leaves' candidate hit at `(u, v)` of mesh triangle `prim` is to be
    /// ignored (never for a BVH without a filter).
    #[inline(always)]
    pub(crate) fn rejects(&self, prim: u32, u: f32, v: f32) -> bool {
        match &self.filter {
            Some(f) => f.rejects(prim, u, v),
            None => false,
        }
    }

    /// Builds the BVH over `mesh` (in parallel on rayon's current pool), full quality. Its
    /// traversals run on [`Isa::configured`] (see [`Bvh::with_isa`]).
    pub fn build(mesh: &Mesh) -> Bvh {
        Bvh::build_with(mesh, BuildParams::HIGH)
    }

    /// Builds the BVH over `mesh`'s world triangles (all of them without instancing; a
    /// prototype's get their own tree, [`Bvh::build_range`]) with the given build parameters.
    pub fn build_with(mesh: &Mesh, params: BuildParams) -> Bvh {
        Bvh::build_range(mesh, 0..mesh.world_triangles(), params)
    }

    /// Builds the BVH over the triangles `range` of `mesh`, as they are stored (a prototype's
    /// in object space); hits name them by their index in the whole mesh.
    pub fn build_range(mesh: &Mesh, range: std::ops::Range<usize>, params: BuildParams) -> Bvh {
        let t0 = Instant::now();
        let n = range.len();
        let b = builder::build(mesh, range, params);
        let build_time = t0.elapsed();
        let node_bytes = b.nodes.len() * std::mem::size_of::<Node>();
        // Both arrays are read at random by every ray: huge pages (see `memory::huge_vec`).
        let mut packs: Vec<Tri4> = crate::memory::huge_vec(b.tris.len().div_ceil(4));
        packs.extend(b.tris.chunks(4).map(Tri4::pack));
        drop(b.tris);
        let triangle_bytes = packs.len() * std::mem::size_of::<Tri4>();
        let per = |x: usize| if n == 0 { 0.0 } else { x as f64 / n as f64 };
        let mut bvh = Bvh {
            filter: None,
            stats: BvhStats {
                build_time,
                triangles: n,
                invalid_triangles: b.invalid,
                nodes: b.nodes.len(),
                leaves: b.leaves,
                max_depth: b.max_depth,
                node_bytes,
                triangle_bytes,
                node_bytes_per_triangle: per(node_bytes),
                bytes_per_triangle: per(node_bytes + triangle_bytes),
                sah_cost: 0.0,
            },
            nodes: crate::memory::into_huge(b.nodes),
            packs,
            isa: Selected::configured(),
        };
        bvh.stats.sah_cost = bvh.compute_sah();
        bvh
    }

    /// Build statistics.
    pub fn stats(&self) -> &BvhStats {
        &self.stats
    }

    /// The instruction set the traversals run on.
    pub fn isa(&self) -> Isa {
        self.isa.isa()
    }

    /// The same tree, traversed on `isa`; an error if this CPU cannot run it. Every
    /// instruction set gives the same results bit for bit.
    pub fn with_isa(mut self, isa: Isa) -> Result<Bvh, IsaError> {
        self.isa = Selected::new(isa).ok_or_else(|| {
            let names: Vec<&str> = Isa::all_available().iter().map(|i| i.name()).collect();
            IsaError::Unavailable(isa.name(), names.join(", "))
        })?;
        Ok(self)
    }

    /// The wide nodes; the root is index 0.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The reordered triangles that leaves index, unpacked into a new vector (the tree keeps
    /// them only in packs of four). Each leaf starts at a multiple of four; the slots between
    /// leaves are padding (never hit, `prim` `u32::MAX`).
    pub fn triangles(&self) -> Vec<Tri> {
        (0..self.packs.len() * 4)
            .filter_map(|i| self.triangle(i))
            .collect()
    }

    /// Triangle `i` of the reordered array (see [`Bvh::triangles`]), `None` past the end.
    pub fn triangle(&self, i: usize) -> Option<Tri> {
        let (p, l) = (self.packs.get(i / 4)?, i % 4);
        let vertex = |j: usize| [p.v[j][0][l], p.v[j][1][l], p.v[j][2][l]];
        Some(Tri {
            v0: vertex(0),
            v1: vertex(1),
            v2: vertex(2),
            prim: p.prim[l],
        })
    }

    /// Bounds of the whole tree (the union of the root's child boxes).
    pub fn bounds(&self) -> Aabb {
        let r = &self.nodes[0];
        (0..ARITY).fold(Aabb::EMPTY, |a, i| a.union(&r.child_box(i)))
    }

    fn compute_sah(&self) -> f64 {
        let root = self.bounds().surface_area() as f64;
        if !(root > 0.0) {
            return 0.0;
        }
        let mut cost = builder::C_TRAV as f64; // the root node itself
        for n in &self.nodes {
            for i in 0..ARITY {
                let a = n.child_box(i).surface_area() as f64 / root;
                match n.child[i] {
                    EMPTY_CHILD => {}
                    c if c & LEAF_BIT != 0 => cost += a * n.count[i] as f64 * builder::C_TRI as f64,
                    _ => cost += a * builder::C_TRAV as f64,
                }
            }
        }
        cost
    }

    /// Closest hit of one ray (see the module docs for the conventions).
    pub fn intersect1(&self, rh: &mut RayHit) {
        self.intersect_rays::<false>(std::slice::from_mut(rh), &mut Counters::default());
    }

    /// Occlusion of one ray: `tfar` becomes `-inf` if any triangle lies in `(tnear, tfar]`.
    pub fn occluded1(&self, ray: &mut Ray) {
        self.occluded_rays::<false>(std::slice::from_mut(ray), &mut Counters::default());
    }

    /// Closest hits of `rays`, one single-ray traversal each, counting work into `c` when
    /// `COUNT`.
    pub fn intersect_rays<const COUNT: bool>(&self, rays: &mut [RayHit], c: &mut Counters) {
        dispatch(self.isa, IntersectRays::<COUNT> { bvh: self, rays, c })
    }

    /// Occlusion of `rays`, one single-ray traversal each, counting work into `c` when
    /// `COUNT`.
    pub fn occluded_rays<const COUNT: bool>(&self, rays: &mut [Ray], c: &mut Counters) {
        dispatch(self.isa, OccludedRays::<COUNT> { bvh: self, rays, c })
    }

    /// Closest hits of a cluster of rays in one walk of the tree. Gives exactly the results
    /// of [`Bvh::intersect1`] on every ray.
    pub fn intersect_cluster<const COUNT: bool>(
        &self,
        rays: &mut [RayHit],
        params: &WalkParams,
        c: &mut Counters,
    ) {
        dispatch(
            self.isa,
            IntersectCluster::<COUNT> {
                bvh: self,
                rays,
                params,
                c,
            },
        )
    }

    /// Occlusion of a cluster of rays in one walk of the tree. Gives exactly the results of
    /// [`Bvh::occluded1`] on every ray.
    pub fn occluded_cluster<const COUNT: bool>(
        &self,
        rays: &mut [Ray],
        params: &WalkParams,
        c: &mut Counters,
    ) {
        dispatch(
            self.isa,
            OccludedCluster::<COUNT> {
                bvh: self,
                rays,
                params,
                c,
            },
        )
    }
}

walk_kernels! {
    /// [`Bvh::intersect_rays`] as a kernel.
    IntersectRays { rays: &'a mut [RayHit] } => single::intersect_stream;
    /// [`Bvh::occluded_rays`] as a kernel.
    OccludedRays { rays: &'a mut [Ray] } => single::occluded_stream;
    /// [`Bvh::intersect_cluster`] as a kernel.
    IntersectCluster { rays: &'a mut [RayHit], params: &'a WalkParams } => cluster::intersect;
    /// [`Bvh::occluded_cluster`] as a kernel.
    OccludedCluster { rays: &'a mut [Ray], params: &'a WalkParams } => cluster::occluded;
}

/// `min` with SSE `minps` semantics (the second operand when either is NaN), which
/// vectorises to one instruction.
#[inline(always)]
pub(crate) fn fmin(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// The bound box tests and stack pops compare entry distances against: `t` widened by
/// 2^-12 of itself. A box's computed entry distance can exceed the computed `t` of a hit
/// inside it by rounding (a triangle on the box's face); comparing against `t` itself then
/// culls that box once an equally close or barely farther hit is known, and which of the two
/// wins would depend on the order the tree is walked in. With the widening, the box of the
/// final answer is never culled (unless the watertight test's `t` is off by more than 2^-12
/// of itself, which takes a nearly degenerate, grazing hit), so every traversal order gives
/// the same `(t, prim_id)`. It only ever visits more; hits are still accepted in
/// `(tnear, tfar]` exactly.
#[inline(always)]
pub(crate) fn cull_bound(t: f32) -> f32 {
    const W: f32 = 1.0 + 1.0 / 4096.0;
    if t >= 0.0 {
        t * W
    } else {
        t * (1.0 / W)
    }
}

/// `1 + 2 * gamma(3)`: widening the exit distance by this keeps the slab test conservative
/// under rounding (Ize 2013, PBRT v3), so no triangle hit is lost to a box test.
pub(crate) const SLACK: f32 =
    1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// A ray prepared for slab tests.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RayBox {
    pub org: [f32; 3],
    pub inv: [f32; 3],
    /// `inv * SLACK`, for exit distances: `(far - org) * inv_far` carries the same rounding
    /// factors as `(far - org) * inv * SLACK` (four roundings and one `SLACK` either way), so
    /// it is as conservative, one multiply shorter on the single-ray walk's critical path.
    pub inv_far: [f32; 3],
    /// `-org * inv`, lowered by more than its rounding error: with it a near-plane distance is
    /// one fused multiply-add, `plane * inv + near_c`, never above `(plane - org) * inv`.
    pub near_c: [f32; 3],
    /// `-org * inv_far`, raised by more than its rounding error (exit distances).
    pub far_c: [f32; 3],
    /// True where the fused form is valid: the instruction set has an FMA instruction and
    /// every `inv` and `org * inv` is finite (a zero direction component takes the subtracting form, whose `0 * inf` NaN the
    /// test ignores).
    pub fused: bool,
    pub neg: [bool; 3],
    pub tnear: f32,
}

impl RayBox {
    #[inline]
    pub fn new(org: [f32; 3], dir: [f32; 3], tnear: f32, fma: bool) -> RayBox {
        let inv = [1.0 / dir[0], 1.0 / dir[1], 1.0 / dir[2]];
        let inv_far = inv.map(|x| x * SLACK);
        // `org * inv` and the subtraction below round by at most 2^-24 of it each; the shift of
        // 2^-21 covers both, so `near_c <= -org * inv <= far_c` holds exactly.
        let shift = |oi: f32| oi.abs() * (1.0 / (1u32 << 21) as f32);
        let near_c = [0, 1, 2].map(|a| -(org[a] * inv[a]) - shift(org[a] * inv[a]));
        let far_c = [0, 1, 2].map(|a| -(org[a] * inv_far[a]) + shift(org[a] * inv_far[a]));
        let fused = fma
            && inv
                .iter()
                .chain(&near_c)
                .chain(&far_c)
                .all(|x| x.is_finite());
        RayBox {
            org,
            inv,
            inv_far,
            near_c,
            far_c,
            fused,
            neg: [
                inv[0].is_sign_negative(),
                inv[1].is_sign_negative(),
                inv[2].is_sign_negative(),
            ],
            tnear,
        }
    }
}

/// True when any origin or direction component (or `tnear`/`tfar`) is NaN, or the direction
/// is zero: such rays are answered "miss" / "not occluded" without traversal.
#[inline]
pub(crate) fn ray_is_bad(r: &Ray) -> bool {
    let v = [
        r.org_x, r.org_y, r.org_z, r.dir_x, r.dir_y, r.dir_z, r.tnear, r.tfar,
    ];
    v.iter().any(|x| x.is_nan()) || (r.dir_x == 0.0 && r.dir_y == 0.0 && r.dir_z == 0.0)
}

/// Writes a closest hit into the record.
#[inline]
pub(crate) fn write_hit(bvh: &Bvh, rh: &mut RayHit, best: &tri::Best) {
    // From the pack the leaf test just read, so still cached.
    let Some(tri) = bvh.triangle(best.idx as usize) else {
        return;
    };
    let ng = tri.ng();
    rh.ray.tfar = best.t;
    rh.hit.ng_x = ng[0];
    rh.hit.ng_y = ng[1];
    rh.hit.ng_z = ng[2];
    rh.hit.u = best.u;
    rh.hit.v = best.v;
    rh.hit.prim_id = tri.prim;
    rh.hit.geom_id = 0;
    rh.hit.inst_id = crate::ray::INVALID_ID;
}

/// A small deterministic generator for the BVH's unit tests.
#[cfg(test)]
pub(crate) mod test_rng {
    pub(crate) struct Lcg(pub u64);
    impl Lcg {
        /// Uniform in [0, 1).
        pub fn f(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 40) as f32 / (1u64 << 24) as f32
        }
        /// Uniform in [a, b).
        pub fn r(&mut self, a: f32, b: f32) -> f32 {
            a + (b - a) * self.f()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::fmin;
    use glam::Vec4;

    fn fmax(a: f32, b: f32) -> f32 {
        if a > b {
            a
        } else {
            b
        }
    }

    /// The box and triangle tests rely on `Vec4::min`/`max` treating NaN like `fmin`/`fmax`
    /// (`minps`/`maxps`: the second operand wins); a glam backend that differs fails here.
    #[test]
    fn vec4_min_max_keep_the_nan_rule() {
        let a = Vec4::new(f32::NAN, 1.0, f32::NAN, -0.0);
        let b = Vec4::new(2.0, f32::NAN, f32::NAN, 0.0);
        let (mn, mx) = (a.min(b).to_array(), a.max(b).to_array());
        let (aa, ba) = (a.to_array(), b.to_array());
        for l in 0..4 {
            let (m, x) = (fmin(aa[l], ba[l]), fmax(aa[l], ba[l]));
            assert_eq!(mn[l].to_bits(), m.to_bits(), "min lane {l}");
            assert_eq!(mx[l].to_bits(), x.to_bits(), "max lane {l}");
        }
    }
}
