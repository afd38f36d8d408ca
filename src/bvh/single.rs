//! Single-ray traversal: closest hit and any hit, nearest child first.

use super::simd::{Lanes, Simd};
use super::tri::{Best, Hits, RayPre, Tri4};
use super::{
    cull_bound, ray_is_bad, write_hit, Bvh, Counters, Node, RayBox, ARITY, EMPTY_CHILD, LEAF_BIT,
};
use crate::ray::{Ray, RayHit};

/// Traversal stack depth: the build bounds the binary depth to 72 (40 SAH levels, then
/// median splits of at most 2^32 references), every wide node on a root-to-leaf path
/// consumes at least one binary level and pushes at most `ARITY - 1` entries.
pub(crate) const STACK: usize = (ARITY - 1) * 72 + 8;

/// Entry and exit distances of `r` into the child boxes of `n`, clipped to `[tnear, bound]`
/// (exit widened by [`super::SLACK`], through `inv_far`; `bound` is [`cull_bound`] of the ray's current `tfar`, which
/// callers keep rather than recompute per node), and the mask of the non-empty children hit
/// (`entry <= exit`).
#[inline(always)]
pub(crate) fn node_distances<S: Simd>(
    s: S,
    n: &Node,
    r: &RayBox,
    bound: f32,
) -> ([f32; ARITY], u32) {
    if r.fused {
        node_distances_in::<S, true>(s, n, r, bound)
    } else {
        node_distances_in::<S, false>(s, n, r, bound)
    }
}

/// [`node_distances`] in the fused (`FUSED`, see [`RayBox::fused`]) or the subtracting form.
#[inline(always)]
fn node_distances_in<S: Simd, const FUSED: bool>(
    s: S,
    n: &Node,
    r: &RayBox,
    bound: f32,
) -> ([f32; ARITY], u32) {
    let (nx, fx) = if r.neg[0] {
        (&n.max_x, &n.min_x)
    } else {
        (&n.min_x, &n.max_x)
    };
    let (ny, fy) = if r.neg[1] {
        (&n.max_y, &n.min_y)
    } else {
        (&n.min_y, &n.max_y)
    };
    let (nz, fz) = if r.neg[2] {
        (&n.max_z, &n.min_z)
    } else {
        (&n.min_z, &n.max_z)
    };
    let v = |a: &[f32; ARITY]| s.v8(*a);
    let k = |x: f32| s.s8(x);
    let (ox, oy, oz) = (k(r.org[0]), k(r.org[1]), k(r.org[2]));
    let (ix, iy, iz) = (k(r.inv[0]), k(r.inv[1]), k(r.inv[2]));
    let (jx, jy, jz) = (k(r.inv_far[0]), k(r.inv_far[1]), k(r.inv_far[2]));
    let (x0, y0, z0, x1, y1, z1) = if FUSED {
        // One rounding after the exact `plane * inv + c`; `c`'s shift keeps it conservative.
        let (nc, fc) = (r.near_c.map(k), r.far_c.map(k));
        (
            v(nx).mul_add(ix, nc[0]),
            v(ny).mul_add(iy, nc[1]),
            v(nz).mul_add(iz, nc[2]),
            v(fx).mul_add(jx, fc[0]),
            v(fy).mul_add(jy, fc[1]),
            v(fz).mul_add(jz, fc[2]),
        )
    } else {
        (
            (v(nx) - ox) * ix,
            (v(ny) - oy) * iy,
            (v(nz) - oz) * iz,
            (v(fx) - ox) * jx,
            (v(fy) - oy) * jy,
            (v(fz) - oz) * jz,
        )
    };
    // Two levels of `maxps`/`minps` rather than a chain of three: this is the walk's
    // critical path. Either returns its second operand when one is NaN (0 * inf: origin on
    // a slab plane, direction parallel); a NaN in `x` is ignored, one in `y` drops `x` too.
    // Both only widen the interval, so the test stays conservative.
    let t0 = x0.fmax(y0).fmax(z0.fmax(k(r.tnear)));
    let t1 = x1.fmin(y1).fmin(z1.fmin(k(bound)));
    let tn = t0.to_array();
    let mask = t0.le(t1).bitmask();
    (tn, mask & s.ne_u32x8(&n.child, EMPTY_CHILD))
}

/// A traversal stack, allocated once per stream call and reused for every ray.
pub(crate) type Stack = [Entry; STACK];

/// A fresh stack.
#[inline]
pub(crate) fn new_stack() -> Stack {
    [Entry::default(); STACK]
}

#[derive(Clone, Copy, Default)]
pub(crate) struct Entry {
    pub child: u32,
    pub count: u32,
    pub t: f32,
}

/// The stack entry of child slot `i` of `n`.
#[inline(always)]
fn entry(n: &Node, tn: &[f32; ARITY], i: usize) -> Entry {
    Entry {
        child: n.child[i],
        count: n.count[i],
        t: tn[i],
    }
}

/// Starts loading inner node `child` (a software prefetch in safe code): the load is
/// issued now and the traversal goes on while it is in flight, so the node is likely cached
/// when popped. Measured: +7% single-ray random-order throughput on 1M triangles; doing the
/// same for leaf packs gave nothing.
#[inline(always)]
pub(crate) fn touch(bvh: &Bvh, child: u32) {
    if child & LEAF_BIT == 0 {
        if let Some(n) = bvh.nodes.get(child as usize) {
            std::hint::black_box(n.min_x[0]);
        }
    }
}

#[inline(always)]
fn push(bvh: &Bvh, stack: &mut Stack, sp: &mut usize, e: Entry) {
    touch(bvh, e.child);
    if let Some(x) = stack.get_mut(*sp) {
        *x = e;
        *sp += 1;
    }
}

/// The children of `n` in `mask` (entry distances `tn`): returns the nearest and pushes the
/// others. With `nearest_two` (closest hit; a constant where inlined) the second nearest is
/// pushed last, so that it pops next; without (any hit: which occluder is found first does
/// not matter, only how soon) the others go in slot order. `mask` is non-zero.
#[inline(always)]
pub(crate) fn order_children(
    bvh: &Bvh,
    n: &Node,
    tn: &[f32; ARITY],
    mask: u32,
    nearest_two: bool,
    stack: &mut Stack,
    sp: &mut usize,
) -> Entry {
    let i0 = mask.trailing_zeros() as usize % ARITY;
    let m1 = mask & mask.wrapping_sub(1);
    if m1 == 0 {
        return entry(n, tn, i0);
    }
    let i1 = m1.trailing_zeros() as usize % ARITY;
    let (mut near, mut second) = if tn[i1] < tn[i0] { (i1, i0) } else { (i0, i1) };
    let m2 = m1 & (m1 - 1);
    if m2 == 0 {
        push(bvh, stack, sp, entry(n, tn, second));
        return entry(n, tn, near);
    }
    // Three or more: the others are pushed in slot order, below the second nearest when it
    // is kept apart. A full sort cost more than the few extra visits it saves.
    let mut m = m2;
    while m != 0 {
        let i = m.trailing_zeros() as usize % ARITY;
        m &= m - 1;
        if tn[i] < tn[near] {
            second = near;
            near = i;
        } else if nearest_two && tn[i] < tn[second] {
            second = i;
        }
    }
    let apart = if nearest_two { 1 << second } else { 0 };
    let mut m = mask & !(1 << near) & !apart;
    while m != 0 {
        let i = m.trailing_zeros() as usize % ARITY;
        m &= m - 1;
        push(bvh, stack, sp, entry(n, tn, i));
    }
    if nearest_two {
        push(bvh, stack, sp, entry(n, tn, second));
    }
    entry(n, tn, near)
}

/// The packs of leaf slot `child` holding `count` triangles.
#[inline(always)]
fn leaf_packs(bvh: &Bvh, child: u32, count: u32) -> &[Tri4] {
    let p0 = ((child & !LEAF_BIT) / 4) as usize;
    let np = count.div_ceil(4) as usize;
    bvh.packs.get(p0..p0 + np).unwrap_or(&[])
}

/// Tests the triangles of leaf slot `child` against one ray, improving `best`: two packs
/// at a time in eight lanes (a leaf holds at most eight triangles, so one pass).
#[inline(always)]
pub(crate) fn leaf_closest<S: Simd>(
    s: S,
    bvh: &Bvh,
    pre: &RayPre,
    child: u32,
    count: u32,
    best: &mut Best,
) {
    let first = child & !LEAF_BIT;
    for (k, pair) in leaf_packs(bvh, child, count).chunks(2).enumerate() {
        let base = first + 8 * k as u32;
        match pair {
            [a, b] => {
                let h = pre.intersect8(s, a, b, best.t);
                offer_hits(
                    bvh,
                    &h,
                    |l| if l < 4 { a.prim[l] } else { b.prim[l - 4] },
                    base,
                    best,
                );
            }
            [a] => {
                let h = pre.intersect4(s, a, best.t);
                offer_hits(bvh, &h, |l| a.prim[l], base, best);
            }
            _ => {}
        }
    }
}

/// Offers the hit lanes of `h` to `best`; lane `l` is triangle `base + l` of the reordered
/// array, mesh triangle `prim(l)`.
#[inline(always)]
fn offer_hits<A: AsRef<[f32]>>(
    bvh: &Bvh,
    h: &Hits<A>,
    prim: impl Fn(usize) -> u32,
    base: u32,
    best: &mut Best,
) {
    let (t, u, v) = (h.t.as_ref(), h.u.as_ref(), h.v.as_ref());
    let mut m = h.mask;
    while m != 0 {
        let l = m.trailing_zeros() as usize;
        m &= m - 1;
        if let (Some(&t), Some(&u), Some(&v)) = (t.get(l), u.get(l), v.get(l)) {
            // The filter (a texture lookup) only for hits that would be taken.
            if t <= best.t && !bvh.rejects(prim(l), u, v) {
                best.offer((t, u, v), prim(l), base + l as u32);
            }
        }
    }
}

/// The pack (index into the packs) of leaf slot `child` holding a triangle in
/// `(tnear, tfar]` of the ray, if any (the first such pack of the leaf).
#[inline(always)]
pub(crate) fn leaf_any<S: Simd>(
    s: S,
    bvh: &Bvh,
    pre: &RayPre,
    child: u32,
    count: u32,
    tfar: f32,
) -> Option<u32> {
    let p0 = (child & !LEAF_BIT) / 4;
    for (k, pair) in leaf_packs(bvh, child, count).chunks(2).enumerate() {
        let mask = match pair {
            [a, b] => kept(bvh, &pre.intersect8(s, a, b, tfar), |l| {
                if l < 4 {
                    a.prim[l]
                } else {
                    b.prim[l - 4]
                }
            }),
            [a] => kept(bvh, &pre.intersect4(s, a, tfar), |l| a.prim[l]),
            _ => 0,
        };
        if mask != 0 {
            let second = (mask & 0xf == 0) as u32;
            return Some(p0 + 2 * k as u32 + second);
        }
    }
    None
}

/// True if a triangle of pack `pack` lies in `(tnear, tfar]` of the ray (false for an index
/// past the end).
#[inline(always)]
pub(crate) fn pack_any<S: Simd>(s: S, bvh: &Bvh, pre: &RayPre, pack: u32, tfar: f32) -> bool {
    bvh.packs
        .get(pack as usize)
        .is_some_and(|pk| kept(bvh, &pre.intersect4(s, pk, tfar), |l| pk.prim[l]) != 0)
}

/// The hit lanes of `h` the BVH's hit filter keeps (all of them without a filter); lane `l`
/// is mesh triangle `prim(l)`.
#[inline(always)]
fn kept<A: AsRef<[f32]>>(bvh: &Bvh, h: &Hits<A>, prim: impl Fn(usize) -> u32) -> u32 {
    let mut mask = h.mask;
    if mask == 0 || bvh.filter.is_none() {
        return mask;
    }
    let (u, v) = (h.u.as_ref(), h.v.as_ref());
    let mut m = mask;
    while m != 0 {
        let l = m.trailing_zeros() as usize;
        m &= m - 1;
        let (ul, vl) = (u.get(l).copied(), v.get(l).copied());
        if bvh.rejects(prim(l), ul.unwrap_or(0.0), vl.unwrap_or(0.0)) {
            mask &= !(1 << l);
        }
    }
    mask
}

/// The last occluder: the pack that blocked the previous occluded ray, tested first on the
/// next one (the paper's candidate cache, for shadow rays). In cluster order neighbouring
/// shadow rays share occluders, and a hit there ends the ray without a descent; a miss costs
/// one four-triangle test. Occlusion is a yes/no answer, so testing an extra triangle first
/// cannot change it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LastOccluder {
    /// Which tree the pack index belongs to (its pack array's address).
    tree: usize,
    pack: u32,
}

impl LastOccluder {
    /// The cached pack for `bvh`, if the cache holds one of this tree.
    #[inline]
    pub fn get(slot: &Option<LastOccluder>, bvh: &Bvh) -> Option<u32> {
        slot.filter(|l| l.tree == bvh.packs.as_ptr() as usize)
            .map(|l| l.pack)
    }

    /// Remembers `pack` of `bvh`.
    #[inline]
    pub fn set(slot: &mut Option<LastOccluder>, bvh: &Bvh, pack: u32) {
        *slot = Some(LastOccluder {
            tree: bvh.packs.as_ptr() as usize,
            pack,
        });
    }
}

/// What a walk of the tree looks for: the closest hit or any hit. The walk ([`walk`]) is
/// one; a query says how a leaf is tested, which children come next and when the walk ends.
pub(crate) trait Query {
    /// Tests the triangles of leaf slot `child` (`count` of them); true ends the walk.
    fn leaf<S: Simd>(&mut self, s: S, bvh: &Bvh, pre: &RayPre, child: u32, count: u32) -> bool;
    /// The culling bound of boxes and stack entries (only a leaf test changes it).
    fn bound(&self) -> f32;
    /// Children in [`order_children`]'s closest-hit order (the second nearest popped next)
    /// rather than its any-hit order (only the nearest first).
    const NEAREST_TWO: bool;
}

/// The closest hit, improving `best`; children nearest first, the second nearest next.
pub(crate) struct Closest<'a>(pub &'a mut Best);

impl Query for Closest<'_> {
    const NEAREST_TWO: bool = true;

    #[inline(always)]
    fn leaf<S: Simd>(&mut self, s: S, bvh: &Bvh, pre: &RayPre, child: u32, count: u32) -> bool {
        leaf_closest(s, bvh, pre, child, count, self.0);
        false
    }

    #[inline(always)]
    fn bound(&self) -> f32 {
        cull_bound(self.0.t)
    }
}

/// Any triangle in `(tnear, tfar]`: `found` is the pack of the first one met.
pub(crate) struct Any {
    tfar: f32,
    /// The pack of the first triangle met in `(tnear, tfar]`.
    pub found: Option<u32>,
}

impl Any {
    /// Any hit in `(tnear, tfar]`, none found yet.
    #[inline(always)]
    pub fn new(tfar: f32) -> Any {
        Any { tfar, found: None }
    }
}

impl Query for Any {
    const NEAREST_TWO: bool = false;

    #[inline(always)]
    fn leaf<S: Simd>(&mut self, s: S, bvh: &Bvh, pre: &RayPre, child: u32, count: u32) -> bool {
        self.found = leaf_any(s, bvh, pre, child, count, self.tfar);
        self.found.is_some()
    }

    #[inline(always)]
    fn bound(&self) -> f32 {
        cull_bound(self.tfar)
    }
}

/// The walk of the subtree `start` for query `q` (one prepared ray): leaves tested as met,
/// inner nodes' children ordered by the query, stack entries beyond the query's bound dropped
/// when popped.
// The instruction-set token is the eighth argument; the others are separate borrows of the
// cluster walk's state.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn walk<S: Simd, const COUNT: bool, Q: Query>(
    s: S,
    bvh: &Bvh,
    pre: &RayPre,
    rb: &RayBox,
    start: Entry,
    q: &mut Q,
    stack: &mut Stack,
    c: &mut Counters,
) {
    let mut sp = 0;
    let mut cur = start;
    let mut bound = q.bound();
    loop {
        if cur.child & LEAF_BIT != 0 {
            if COUNT {
                c.triangles_tested += cur.count as u64;
            }
            if q.leaf(s, bvh, pre, cur.child, cur.count) {
                return;
            }
            bound = q.bound();
        } else if let Some(n) = bvh.nodes.get(cur.child as usize) {
            if COUNT {
                c.nodes_visited += 1;
                c.node_fetches += 1;
            }
            let (tn, m) = node_distances(s, n, rb, bound);
            if m != 0 {
                cur = order_children(bvh, n, &tn, m, Q::NEAREST_TWO, stack, &mut sp);
                continue;
            }
        }
        // Pop the nearest entry not beyond the bound.
        loop {
            if sp == 0 {
                return;
            }
            sp -= 1;
            let e = stack[sp];
            if e.t <= bound {
                cur = e;
                break;
            }
        }
    }
}

pub(crate) const ROOT: Entry = Entry {
    child: 0,
    count: 0,
    t: f32::NEG_INFINITY,
};

/// The ray's constants for the triangle and box tests; the box test's fused form where the
/// instruction set has a fused multiply-add instruction.
#[inline(always)]
pub(crate) fn prepare<S: Simd>(_: S, r: &Ray) -> (RayPre, RayBox) {
    let org = [r.org_x, r.org_y, r.org_z];
    let dir = [r.dir_x, r.dir_y, r.dir_z];
    (
        RayPre::new(org, dir, r.tnear),
        RayBox::new(org, dir, r.tnear, S::FAST_FMA),
    )
}

/// Closest hits of `rays`, one traversal each (one stack for all).
#[inline(always)]
pub(crate) fn intersect_stream<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    rays: &mut [RayHit],
    c: &mut Counters,
) {
    let mut stack = new_stack();
    for rh in rays {
        intersect::<S, COUNT>(s, bvh, rh, &mut stack, c);
    }
}

/// Occlusion of `rays`, one traversal each, the last occluder tested first.
#[inline(always)]
pub(crate) fn occluded_stream<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    rays: &mut [Ray],
    c: &mut Counters,
) {
    let mut stack = new_stack();
    let mut last = None;
    for r in rays {
        occluded::<S, COUNT>(s, bvh, r, &mut stack, &mut last, c);
    }
}

#[inline(always)]
fn intersect<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    rh: &mut RayHit,
    stack: &mut Stack,
    c: &mut Counters,
) {
    if COUNT {
        c.rays += 1;
    }
    if ray_is_bad(&rh.ray) {
        return;
    }
    let (pre, rb) = prepare(s, &rh.ray);
    let mut best = Best::new(rh.ray.tfar);
    walk::<S, COUNT, _>(s, bvh, &pre, &rb, ROOT, &mut Closest(&mut best), stack, c);
    if best.prim != u32::MAX {
        write_hit(bvh, rh, &best);
    }
}

#[inline(always)]
fn occluded<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    ray: &mut Ray,
    stack: &mut Stack,
    last: &mut Option<LastOccluder>,
    c: &mut Counters,
) {
    if COUNT {
        c.rays += 1;
    }
    if ray_is_bad(ray) {
        return;
    }
    let (pre, rb) = prepare(s, ray);
    if let Some(p) = LastOccluder::get(last, bvh) {
        if COUNT {
            c.triangles_tested += 4;
        }
        if pack_any(s, bvh, &pre, p, ray.tfar) {
            ray.tfar = f32::NEG_INFINITY;
            return;
        }
        // A miss drops the candidate until a descent finds the next occluder: in incoherent
        // order the test would miss again, and a cached pack is then no longer in cache.
        *last = None;
    }
    let mut q = Any::new(ray.tfar);
    walk::<S, COUNT, _>(s, bvh, &pre, &rb, ROOT, &mut q, stack, c);
    if let Some(p) = q.found {
        LastOccluder::set(last, bvh, p);
        ray.tfar = f32::NEG_INFINITY;
    }
}

#[cfg(test)]
mod tests {
    use super::node_distances;
    use crate::bvh::simd::{dispatch, Isa, Kernel, Selected, Simd};
    use crate::bvh::test_rng::Lcg;
    use crate::bvh::{cull_bound, Node, RayBox, ARITY};

    /// The exact entry/exit interval of the ray `o + t d` (f32 inputs, f64 arithmetic) in the
    /// box `lo..hi`, clipped to `[0, bound]`; `None` if empty.
    fn exact(o: [f32; 3], d: [f32; 3], lo: [f32; 3], hi: [f32; 3], bound: f32) -> Option<f64> {
        let (mut t0, mut t1) = (0.0f64, bound as f64);
        for a in 0..3 {
            let (o, d, l, h) = (o[a] as f64, d[a] as f64, lo[a] as f64, hi[a] as f64);
            if d == 0.0 {
                if o < l || o > h {
                    return None;
                }
                continue;
            }
            let (ta, tb) = ((l - o) / d, (h - o) / d);
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
        (t0 <= t1).then_some(t0)
    }

    /// The single-ray slab test, in both its forms (fused multiply-add where the ray allows
    /// it, subtracting where a direction component is zero), never culls a child the ray
    /// enters, and never reports an entry beyond the bound: rays aimed at points of box faces,
    /// edges and corners, with the bound at the aimed point, origins next to the boxes and far
    /// from the world origin.
    #[test]
    fn slab_test_never_culls_a_child_the_ray_enters() {
        for isa in Isa::all_available() {
            let sel = Selected::new(isa).expect("available");
            let (checked, fused) = dispatch(sel, SlabTest);
            assert!(
                checked > 20000,
                "{isa}: only {checked} entered children checked"
            );
            if isa != Isa::Baseline {
                assert!(fused > 10000, "{isa}: fused form only on {fused} rays");
            }
        }
    }

    /// The cases of [`slab_test_never_culls_a_child_the_ray_enters`]: returns the number of
    /// entered children checked and of rays that took the fused form.
    struct SlabTest;

    impl Kernel for SlabTest {
        type Output = (usize, usize);
        fn run<S: Simd>(self, s: S) -> (usize, usize) {
            slab_cases(s)
        }
    }

    fn slab_cases<S: Simd>(s: S) -> (usize, usize) {
        let mut g = Lcg(11);
        let (mut checked, mut fused) = (0, 0);
        for case in 0..20000 {
            let scale = [1.0, 1e3, 1e5][case % 3];
            let c = [0, 1, 2].map(|_| g.r(-scale, scale));
            let size = [1e-3, 1.0][case % 2] * scale.max(1.0) * 1e-2;
            let mut n = Node::EMPTY;
            let mut boxes = Vec::new();
            for i in 0..ARITY {
                let lo = [0, 1, 2].map(|a| c[a] + g.r(-size, size));
                let hi = [0, 1, 2].map(|a| lo[a] + g.r(0.0, size));
                let bb = crate::scene::Aabb {
                    min: glam::Vec3::from_array(lo),
                    max: glam::Vec3::from_array(hi),
                };
                n.set(i, &bb, i as u32 + 1, 0);
                boxes.push((lo, hi));
            }
            // Aim at a point of a face of one box; snap more coordinates to make edges and
            // corners.
            let (lo, hi) = boxes[case % ARITY];
            let mut target = [0, 1, 2].map(|a| g.r(lo[a], hi[a]));
            for a in 0..3 {
                if a == case % 3 || g.f() < 0.3 {
                    target[a] = if g.f() < 0.5 { lo[a] } else { hi[a] };
                }
            }
            let reach = if case % 4 == 0 {
                1e-3 * size
            } else {
                3.0 * size
            };
            let mut o = [0, 1, 2].map(|a| target[a] + g.r(-reach, reach));
            let mut d = [0, 1, 2].map(|a| target[a] - o[a]);
            if case % 7 == 0 {
                // A zero direction component, the origin in the aimed point's plane.
                let a = (case / 7) % 3;
                d[a] = if case % 2 == 0 { 0.0 } else { -0.0 };
                o[a] = target[a];
            }
            if d.iter().all(|&x| x == 0.0) {
                continue;
            }
            let rb = RayBox::new(o, d, 0.0, S::FAST_FMA);
            fused += rb.fused as usize;
            // The aimed point lies at t = 1 (up to rounding of `d`).
            let bound = cull_bound(if case % 5 == 0 { 1.0 } else { g.r(0.5, 4.0) });
            let (tn, mask) = node_distances(s, &n, &rb, bound);
            for (i, &(lo, hi)) in boxes.iter().enumerate() {
                if let Some(t0) = exact(o, d, lo, hi, bound) {
                    checked += 1;
                    assert!(
                        mask & (1 << i) != 0,
                        "case {case}: child {i} culled, exact entry {t0}, fused {}",
                        rb.fused
                    );
                    assert!(tn[i] <= bound, "case {case}: entry {} > bound", tn[i]);
                }
            }
        }
        (checked, fused)
    }
}
