//! Ray classes with cached entry nodes (after Hendrich et al. 2019, "Ray Classification for
//! Accelerated BVH Traversal"): rays that share an origin cell, an octant and a direction cell
//! form a class; for each class a *cut* of the tree — at most a budget of subtrees that together
//! hold every triangle a ray of the class can reach — is computed once and cached, and every
//! ray of the class is traced single-ray from those entry points instead of from the root, so
//! the top levels of the tree are tested once per class instead of once per ray.
//!
//! The class's shaft is the interval ray (`frustum::Frustum`) of the class's own rays: origins in
//! their bounding box, each inverse direction component in its interval (one sign per axis,
//! which the class's octant guarantees). A subtree that the shaft misses is entered by no ray
//! of the class, so the cut drops it; the cut grows by opening its largest inner node while the
//! budget allows. Each ray then tests the cut's boxes as one node's children (nearest first)
//! and walks on exactly as the single-ray traversal would, so the result is the same bit for
//! bit. (Hendrich et al. bound a class by its cell in 5D ray space and build the cut lazily for
//! rays still to come; bounding the rays at hand culls more but needs them all first, as a
//! stored stream has.)

use super::frustum::Frustum;
use super::simd::{dispatch, Kernel, Simd};
use super::single::{
    new_stack, node_distances, pack_any, prepare, walk, Any, Closest, Entry, LastOccluder, Stack,
    ROOT,
};
use super::tri::{Best, RayPre};
use super::{
    cull_bound, ray_is_bad, write_hit, Bvh, Counters, Node, RayBox, ARITY, EMPTY_CHILD, LEAF_BIT,
};
use crate::ray::{Ray, RayHit};
use crate::scene::Aabb;

/// Default largest cut: 16 entry subtrees, two eight-wide box tests per ray in place of the
/// root's and those of every opened node the ray would have visited.
pub const DEFAULT_ENTRY_BUDGET: usize = 16;
/// Largest budget a cut may have.
pub const MAX_ENTRY_BUDGET: usize = 256;

/// The cached entry points of one ray class.
#[derive(Clone, Debug, Default)]
pub struct EntryCut {
    /// The entries as the children of virtual nodes (eight per node); `None` = start at the
    /// root (the class's rays admit no shaft: mixed signs, non-finite values).
    nodes: Option<Vec<Node>>,
    entries: usize,
}

impl EntryCut {
    /// A cut that starts every ray at the root.
    pub fn root() -> EntryCut {
        EntryCut {
            nodes: None,
            entries: 1,
        }
    }

    /// True if rays start at the root.
    pub fn is_root(&self) -> bool {
        self.nodes.is_none()
    }

    /// Number of entry subtrees (1 for the root; 0 when no ray of the class can hit anything).
    pub fn len(&self) -> usize {
        self.entries
    }

    /// True if the cut holds no subtree (no ray of its class can hit a triangle).
    pub fn is_empty(&self) -> bool {
        self.entries == 0
    }
}

impl Bvh {
    /// The entry cut of the class made of `rays` (see the module docs): at most `budget`
    /// (clamped to [`ARITY`]..=[`MAX_ENTRY_BUDGET`]) subtrees holding every triangle some ray of the
    /// class can hit. Cost: one shaft test per opened node.
    pub fn entry_cut(&self, rays: &[Ray], budget: usize) -> EntryCut {
        dispatch(
            self.isa,
            CutOf {
                bvh: self,
                rays,
                budget,
            },
        )
    }

    /// Closest hits of `rays`, each traced single-ray from the entry points of `cut` (which
    /// must be the cut of a class holding these rays: [`Bvh::entry_cut`] of them or of a
    /// superset). Gives exactly the results of [`Bvh::intersect1`].
    pub fn intersect_from_cut<const COUNT: bool>(
        &self,
        cut: &EntryCut,
        rays: &mut [RayHit],
        c: &mut Counters,
    ) {
        dispatch(
            self.isa,
            IntersectFromCut::<COUNT> {
                bvh: self,
                cut,
                rays,
                c,
            },
        )
    }

    /// Occlusion of `rays` from the entry points of `cut` (as [`Bvh::intersect_from_cut`]),
    /// with the single-ray path's last-occluder cache. Gives exactly the results of
    /// [`Bvh::occluded1`].
    pub fn occluded_from_cut<const COUNT: bool>(
        &self,
        cut: &EntryCut,
        rays: &mut [Ray],
        c: &mut Counters,
    ) {
        dispatch(
            self.isa,
            OccludedFromCut::<COUNT> {
                bvh: self,
                cut,
                rays,
                c,
            },
        )
    }
}

/// [`Bvh::entry_cut`] as a kernel.
struct CutOf<'a> {
    bvh: &'a Bvh,
    rays: &'a [Ray],
    budget: usize,
}

impl Kernel for CutOf<'_> {
    type Output = EntryCut;
    #[inline(always)]
    fn run<S: Simd>(self, s: S) -> EntryCut {
        entry_cut(s, self.bvh, self.rays, self.budget)
    }
}

walk_kernels! {
    /// [`Bvh::intersect_from_cut`] as a kernel.
    IntersectFromCut { cut: &'a EntryCut, rays: &'a mut [RayHit] } => intersect_from_cut;
    /// [`Bvh::occluded_from_cut`] as a kernel.
    OccludedFromCut { cut: &'a EntryCut, rays: &'a mut [Ray] } => occluded_from_cut;
}

/// (child slot, leaf count, box) of every child of `n` the shaft may enter.
#[inline(always)]
fn live<S: Simd>(s: S, shaft: &Frustum, n: &Node) -> Vec<(u32, u32, Aabb)> {
    let m = shaft.children(s, n);
    let mut out = Vec::with_capacity(m.count_ones() as usize);
    for i in 0..ARITY {
        if m & (1 << i) != 0 {
            out.push((n.child[i], n.count[i], n.child_box(i)));
        }
    }
    out
}

/// [`Bvh::entry_cut`] on the lanes of `s`.
#[inline(always)]
fn entry_cut<S: Simd>(s: S, bvh: &Bvh, rays: &[Ray], budget: usize) -> EntryCut {
    let budget = budget.clamp(ARITY, MAX_ENTRY_BUDGET);
    let mut boxes: Vec<(RayBox, f32)> = Vec::with_capacity(rays.len());
    for r in rays {
        if !ray_is_bad(r) {
            boxes.push((prepare(s, r).1, cull_bound(r.tfar)));
        }
    }
    if boxes.is_empty() {
        return EntryCut {
            nodes: Some(Vec::new()),
            entries: 0,
        };
    }
    let Some(shaft) = Frustum::of(boxes.iter().map(|(b, t)| (b, *t))) else {
        return EntryCut::root();
    };
    let Some(root) = bvh.nodes.first() else {
        return EntryCut::root();
    };
    // A cut entry: child reference, triangle count, box.
    type Entry = (u32, u32, Aabb);
    let mut cut: Vec<Entry> = live(s, &shaft, root);
    // Open inner entries while the cut fits the budget, those the shaft enters fewest
    // children of first (the cut deepens where the class is narrow: there an opened node
    // saves its test on every ray), larger boxes first among equals. An entry that does
    // not fit is left closed.
    let mut closed = vec![false; 0];
    loop {
        closed.resize(cut.len(), false);
        let mut best: Option<(usize, Vec<Entry>)> = None;
        for (i, e) in cut.iter().enumerate() {
            if closed[i] || e.0 & LEAF_BIT != 0 || e.0 == EMPTY_CHILD {
                continue;
            }
            let Some(node) = bvh.nodes.get(e.0 as usize) else {
                continue;
            };
            let kids = live(s, &shaft, node);
            if cut.len() - 1 + kids.len() > budget {
                closed[i] = true;
                continue;
            }
            let better = best.as_ref().is_none_or(|(j, k)| {
                (kids.len(), -cut[i].2.surface_area()) < (k.len(), -cut[*j].2.surface_area())
            });
            if better {
                best = Some((i, kids));
            }
        }
        let Some((i, kids)) = best else {
            break;
        };
        cut.swap_remove(i);
        closed.swap_remove(i);
        cut.extend(kids);
    }
    let mut nodes = vec![Node::EMPTY; cut.len().div_ceil(ARITY)];
    for (k, (child, count, bb)) in cut.iter().enumerate() {
        nodes[k / ARITY].set(k % ARITY, bb, *child, *count);
    }
    EntryCut {
        nodes: Some(nodes),
        entries: cut.len(),
    }
}

/// [`Bvh::intersect_from_cut`] on the lanes of `s`.
#[inline(always)]
fn intersect_from_cut<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    cut: &EntryCut,
    rays: &mut [RayHit],
    c: &mut Counters,
) {
    let mut stack = new_stack();
    let mut entries = Vec::with_capacity(cut.entries);
    for rh in rays {
        if COUNT {
            c.rays += 1;
        }
        if ray_is_bad(&rh.ray) {
            continue;
        }
        let (pre, rb) = prepare(s, &rh.ray);
        let mut best = Best::new(rh.ray.tfar);
        let q = &mut Closest(&mut best);
        match &cut.nodes {
            None => walk::<S, COUNT, _>(s, bvh, &pre, &rb, ROOT, q, &mut stack, c),
            Some(nodes) => {
                entered::<S, COUNT>(s, nodes, &rb, rh.ray.tfar, &mut entries, c);
                for e in &entries {
                    if e.t <= cull_bound(q.0.t) {
                        walk::<S, COUNT, _>(s, bvh, &pre, &rb, *e, q, &mut stack, c);
                    }
                }
            }
        }
        if best.prim != u32::MAX {
            write_hit(bvh, rh, &best);
        }
    }
}

/// [`Bvh::occluded_from_cut`] on the lanes of `s`.
#[inline(always)]
fn occluded_from_cut<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    cut: &EntryCut,
    rays: &mut [Ray],
    c: &mut Counters,
) {
    let mut stack = new_stack();
    let mut entries = Vec::with_capacity(cut.entries);
    let mut last: Option<LastOccluder> = None;
    for r in rays {
        if COUNT {
            c.rays += 1;
        }
        if ray_is_bad(r) {
            continue;
        }
        let (pre, rb) = prepare(s, r);
        if let Some(p) = LastOccluder::get(&last, bvh) {
            if COUNT {
                c.triangles_tested += 4;
            }
            if pack_any(s, bvh, &pre, p, r.tfar) {
                r.tfar = f32::NEG_INFINITY;
                continue;
            }
            last = None;
        }
        if let Some(p) =
            any_in_cut::<S, COUNT>(s, bvh, cut, &pre, &rb, r.tfar, &mut entries, &mut stack, c)
        {
            LastOccluder::set(&mut last, bvh, p);
            r.tfar = f32::NEG_INFINITY;
        }
    }
}

/// The entries of the cut's virtual `nodes` that the ray enters (within `tfar`), nearest first.
#[inline(always)]
fn entered<S: Simd, const COUNT: bool>(
    s: S,
    nodes: &[Node],
    rb: &RayBox,
    tfar: f32,
    out: &mut Vec<Entry>,
    c: &mut Counters,
) {
    out.clear();
    let bound = cull_bound(tfar);
    for n in nodes {
        if COUNT {
            c.nodes_visited += 1;
            c.node_fetches += 1;
        }
        let (tn, mut m) = node_distances(s, n, rb, bound);
        while m != 0 {
            let i = m.trailing_zeros() as usize % ARITY;
            m &= m - 1;
            out.push(Entry {
                child: n.child[i],
                count: n.count[i],
                t: tn[i],
            });
        }
    }
    out.sort_by(|a, b| a.t.total_cmp(&b.t));
}

/// Any-hit from the cut's entries: the pack of a triangle in `(tnear, tfar]`, if any.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn any_in_cut<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    cut: &EntryCut,
    pre: &RayPre,
    rb: &RayBox,
    tfar: f32,
    entries: &mut Vec<Entry>,
    stack: &mut Stack,
    c: &mut Counters,
) -> Option<u32> {
    let mut q = Any::new(tfar);
    let Some(nodes) = &cut.nodes else {
        walk::<S, COUNT, _>(s, bvh, pre, rb, ROOT, &mut q, stack, c);
        return q.found;
    };
    entered::<S, COUNT>(s, nodes, rb, tfar, entries, c);
    // A loop, not `find_map`: a closure may be compiled outside the kernel's instruction set.
    for e in entries.iter() {
        walk::<S, COUNT, _>(s, bvh, pre, rb, *e, &mut q, stack, c);
        if q.found.is_some() {
            break;
        }
    }
    q.found
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::keys::{KeyKind, Keys};
    use crate::cluster::ClusterParams;
    use crate::scene::Mesh;
    use glam::Vec3;

    /// A soup of small random triangles in the unit cube.
    fn soup(n: usize, seed: u64) -> Mesh {
        let mut g = crate::bvh::test_rng::Lcg(seed);
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        for t in 0..n {
            let c = Vec3::new(g.f(), g.f(), g.f());
            for _ in 0..3 {
                positions.push(
                    (c + Vec3::new(g.r(-0.05, 0.05), g.r(-0.05, 0.05), g.r(-0.05, 0.05)))
                        .to_array(),
                );
            }
            indices.push([3 * t as u32, 3 * t as u32 + 1, 3 * t as u32 + 2]);
        }
        Mesh {
            material_ids: vec![0; indices.len()],
            positions,
            normals: None,
            uvs: None,
            indices,
            instancing: Default::default(),
        }
    }

    /// Rays grouped into classes by the ray-class key give, traced from their class's cut,
    /// exactly the single-ray results, closest hit and occlusion; and the cut does skip the
    /// root on most classes.
    #[test]
    fn tracing_from_the_class_cut_equals_tracing_from_the_root() {
        let mesh = soup(3000, 5);
        let bvh = Bvh::build(&mesh);
        let bounds = mesh.bounds();
        let mut g = crate::bvh::test_rng::Lcg(9);
        let rays: Vec<Ray> = (0..4000)
            .map(|i| {
                let o = Vec3::new(g.f(), g.f(), g.f());
                let mut d = Vec3::new(g.r(-1.0, 1.0), g.r(-1.0, 1.0), g.r(-1.0, 1.0));
                if i % 50 == 0 {
                    d.y = 0.0; // axis-parallel: an infinite 1/dir, no shaft for its class
                }
                let tfar = if i % 3 == 0 { 0.3 } else { f32::INFINITY };
                Ray::new(o, d, 0.0, tfar, i)
            })
            .collect();
        let p = ClusterParams {
            angle_deg: 30.0,
            cells: 4,
            ..Default::default()
        };
        let keys = Keys::new(KeyKind::RayClass, &p, &bounds, rays.len());
        let mut classes: std::collections::BTreeMap<u32, Vec<Ray>> = Default::default();
        for r in &rays {
            classes
                .entry(keys.key(r.org(), r.dir(), r.org()))
                .or_default()
                .push(*r);
        }
        let (mut rooted, mut cut_entries, mut hits, mut blocked) = (0, 0, 0, 0);
        for class in classes.values() {
            let cut = bvh.entry_cut(class, 16);
            assert!(cut.len() <= 16);
            rooted += usize::from(cut.is_root());
            cut_entries += cut.len();
            let mut want: Vec<RayHit> = class.iter().map(|&r| RayHit::new(r)).collect();
            let mut got = want.clone();
            want.iter_mut().for_each(|rh| bvh.intersect1(rh));
            bvh.intersect_from_cut::<false>(&cut, &mut got, &mut Counters::default());
            assert_eq!(got, want);
            hits += want.iter().filter(|r| r.is_hit()).count();
            let mut want: Vec<Ray> = class.clone();
            let mut got = want.clone();
            want.iter_mut().for_each(|r| bvh.occluded1(r));
            bvh.occluded_from_cut::<false>(&cut, &mut got, &mut Counters::default());
            assert_eq!(got, want);
            blocked += want.iter().filter(|r| r.is_occluded()).count();
        }
        assert!(hits > 1000 && blocked > 1000, "{hits} {blocked}");
        assert!(
            rooted > 0,
            "the axis-parallel rays' classes start at the root"
        );
        assert!(rooted * 4 < classes.len(), "{rooted} of {}", classes.len());
        assert!(
            cut_entries > 2 * classes.len(),
            "cuts are more than the root's children"
        );
    }

    /// On a coherent class (a thin beam) the cut goes below the root's children, and tracing
    /// from it tests exactly the triangles the root walk tests. (Whether it saves node visits
    /// depends on how far the rays go: the shaft reaches to `tfar`, the rays stop at their first
    /// hit; the bench's counting run reports the visits per ray of the `entry` rows.)
    #[test]
    fn a_thin_class_gets_a_deep_cut_and_the_same_triangle_tests() {
        let mesh = soup(20000, 3);
        let bvh = Bvh::build(&mesh);
        let rays: Vec<RayHit> = (0..256)
            .map(|i| {
                let f = i as f32 / 256.0;
                let o = Vec3::new(0.1 + 0.002 * f, 0.1, 0.1);
                let d = Vec3::new(1.0, 0.85 + 0.002 * f, 0.9);
                RayHit::new(Ray::new(o, d, 0.0, f32::INFINITY, i))
            })
            .collect();
        let plain: Vec<Ray> = rays.iter().map(|r| r.ray).collect();
        let cut = bvh.entry_cut(&plain, DEFAULT_ENTRY_BUDGET);
        assert!(!cut.is_root() && cut.len() <= DEFAULT_ENTRY_BUDGET);
        // Some entry is below the root's children.
        let root = &bvh.nodes()[0];
        let below = cut.nodes.iter().flatten().any(|n| {
            n.child
                .iter()
                .any(|&c| c != EMPTY_CHILD && !root.child.contains(&c))
        });
        assert!(below, "the cut is the root's children only");
        let (mut a, mut b) = (Counters::default(), Counters::default());
        let mut x = rays.clone();
        bvh.intersect_rays::<true>(&mut x, &mut a);
        let mut y = rays.clone();
        bvh.intersect_from_cut::<true>(&cut, &mut y, &mut b);
        assert_eq!(x, y);
        assert_eq!(b.triangles_tested, a.triangles_tested);
    }
}
