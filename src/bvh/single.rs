//! Single-ray traversal: closest hit and any hit, nearest child first.

use super::tri::{Best, Hits, RayPre, Tri4};
use super::{cull_bound, ray_is_bad, write_hit, Bvh, Counters, Node, RayBox, ARITY, LEAF_BIT};
use crate::ray::{Ray, RayHit};
use wide::f32x8;

/// Traversal stack depth: the build bounds the binary depth to 72 (40 SAH levels, then
/// median splits of at most 2^32 references), every wide node on a root-to-leaf path
/// consumes at least one binary level and pushes at most `ARITY - 1` entries.
pub(crate) const STACK: usize = (ARITY - 1) * 72 + 8;

/// Entry and exit distances of `r` into the child boxes of `n`, clipped to `[tnear, bound]`
/// (exit widened by [`super::SLACK`], through `inv_far`; `bound` is [`cull_bound`] of the ray's current `tfar`, which
/// callers keep rather than recompute per node), and the mask of the non-empty children hit
/// (`entry <= exit`).
#[inline(always)]
pub(crate) fn node_distances(n: &Node, r: &RayBox, bound: f32) -> ([f32; ARITY], u32) {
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
    let v = |a: &[f32; ARITY]| f32x8::new(*a);
    let s = f32x8::splat;
    let (ox, oy, oz) = (s(r.org[0]), s(r.org[1]), s(r.org[2]));
    let (ix, iy, iz) = (s(r.inv[0]), s(r.inv[1]), s(r.inv[2]));
    let (jx, jy, jz) = (s(r.inv_far[0]), s(r.inv_far[1]), s(r.inv_far[2]));
    let x0 = (v(nx) - ox) * ix;
    let y0 = (v(ny) - oy) * iy;
    let z0 = (v(nz) - oz) * iz;
    let x1 = (v(fx) - ox) * jx;
    let y1 = (v(fy) - oy) * jy;
    let z1 = (v(fz) - oz) * jz;
    // Two levels of `maxps`/`minps` rather than a chain of three: this is the walk's
    // critical path. Either returns its second operand when one is NaN (0 * inf: origin on
    // a slab plane, direction parallel); a NaN in `x` is ignored, one in `y` drops `x` too.
    // Both only widen the interval, so the test stays conservative.
    let t0 = x0.fast_max(y0).fast_max(z0.fast_max(s(r.tnear)));
    let t1 = x1.fast_min(y1).fast_min(z1.fast_min(s(bound)));
    let tn = t0.to_array();
    let mask = t0.simd_le(t1).to_bitmask();
    (tn, mask & n.full_mask())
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

/// Starts loading inner node `child` (a software prefetch without `unsafe`): the load is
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
/// others so that the second nearest pops next. `mask` is non-zero.
#[inline(always)]
pub(crate) fn order_children(
    bvh: &Bvh,
    n: &Node,
    tn: &[f32; ARITY],
    mask: u32,
    stack: &mut Stack,
    sp: &mut usize,
) -> Entry {
    let i0 = mask.trailing_zeros() as usize % ARITY;
    let m1 = mask & mask.wrapping_sub(1);
    if m1 == 0 {
        return entry(n, tn, i0);
    }
    let i1 = m1.trailing_zeros() as usize % ARITY;
    let m2 = m1 & (m1 - 1);
    if m2 == 0 {
        let (a, b) = if tn[i1] < tn[i0] { (i1, i0) } else { (i0, i1) };
        push(bvh, stack, sp, entry(n, tn, b));
        return entry(n, tn, a);
    }
    // Three or more: the nearest is walked next and the second nearest pushed last (popped
    // next); the others are pushed in slot order below them. A full sort cost more than the
    // few extra visits it saves.
    let (mut near, mut second) = if tn[i1] < tn[i0] { (i1, i0) } else { (i0, i1) };
    let mut m = m1 & (m1 - 1);
    while m != 0 {
        let i = m.trailing_zeros() as usize % ARITY;
        m &= m - 1;
        if tn[i] < tn[near] {
            second = near;
            near = i;
        } else if tn[i] < tn[second] {
            second = i;
        }
    }
    push_slots(bvh, n, tn, mask & !(1 << near) & !(1 << second), stack, sp);
    push(bvh, stack, sp, entry(n, tn, second));
    entry(n, tn, near)
}

/// Pushes the children of `n` in `mask` in slot order.
#[inline(always)]
fn push_slots(
    bvh: &Bvh,
    n: &Node,
    tn: &[f32; ARITY],
    mask: u32,
    stack: &mut Stack,
    sp: &mut usize,
) {
    let mut m = mask;
    while m != 0 {
        let i = m.trailing_zeros() as usize % ARITY;
        m &= m - 1;
        push(bvh, stack, sp, entry(n, tn, i));
    }
}

/// Any-hit order: the nearest child next, the others pushed in slot order (which occluder is
/// found first does not matter, only how soon).
#[inline(always)]
fn order_any(
    bvh: &Bvh,
    n: &Node,
    tn: &[f32; ARITY],
    mask: u32,
    stack: &mut Stack,
    sp: &mut usize,
) -> Entry {
    let mut near = mask.trailing_zeros() as usize % ARITY;
    let mut m = mask & mask.wrapping_sub(1);
    while m != 0 {
        let i = m.trailing_zeros() as usize % ARITY;
        m &= m - 1;
        if tn[i] < tn[near] {
            near = i;
        }
    }
    push_slots(bvh, n, tn, mask & !(1 << near), stack, sp);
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
pub(crate) fn leaf_closest(bvh: &Bvh, pre: &RayPre, child: u32, count: u32, best: &mut Best) {
    let first = child & !LEAF_BIT;
    for (k, pair) in leaf_packs(bvh, child, count).chunks(2).enumerate() {
        let base = first + 8 * k as u32;
        match pair {
            [a, b] => {
                let h = pre.intersect8(a, b, best.t);
                offer_hits(
                    &h,
                    |l| if l < 4 { a.prim[l] } else { b.prim[l - 4] },
                    base,
                    best,
                );
            }
            [a] => {
                let h = pre.intersect4(a, best.t);
                offer_hits(&h, |l| a.prim[l], base, best);
            }
            _ => {}
        }
    }
}

/// Offers the hit lanes of `h` to `best`; lane `l` is triangle `base + l` of the reordered
/// array, mesh triangle `prim(l)`.
#[inline(always)]
fn offer_hits<A: AsRef<[f32]>>(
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
            best.offer((t, u, v), prim(l), base + l as u32);
        }
    }
}

/// The pack (index into the packs) of leaf slot `child` holding a triangle in
/// `(tnear, tfar]` of the ray, if any (the first such pack of the leaf).
#[inline(always)]
pub(crate) fn leaf_any(bvh: &Bvh, pre: &RayPre, child: u32, count: u32, tfar: f32) -> Option<u32> {
    let p0 = (child & !LEAF_BIT) / 4;
    for (k, pair) in leaf_packs(bvh, child, count).chunks(2).enumerate() {
        let mask = match pair {
            [a, b] => pre.intersect8(a, b, tfar).mask,
            [a] => pre.intersect4(a, tfar).mask,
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
pub(crate) fn pack_any(bvh: &Bvh, pre: &RayPre, pack: u32, tfar: f32) -> bool {
    bvh.packs
        .get(pack as usize)
        .is_some_and(|pk| pre.intersect4(pk, tfar).mask != 0)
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

/// Closest-hit traversal of the subtree `start` for one prepared ray, improving `best`.
#[inline]
pub(crate) fn closest_from<const COUNT: bool>(
    bvh: &Bvh,
    pre: &RayPre,
    rb: &RayBox,
    start: Entry,
    best: &mut Best,
    stack: &mut Stack,
    c: &mut Counters,
) {
    let mut sp = 0;
    let mut cur = start;
    // The culling bound of the closest hit so far; only a leaf test changes it.
    let mut bound = cull_bound(best.t);
    loop {
        if cur.child & LEAF_BIT != 0 {
            if COUNT {
                c.triangles_tested += cur.count as u64;
            }
            leaf_closest(bvh, pre, cur.child, cur.count, best);
            bound = cull_bound(best.t);
        } else if let Some(n) = bvh.nodes.get(cur.child as usize) {
            if COUNT {
                c.nodes_visited += 1;
                c.node_fetches += 1;
            }
            let (tn, m) = node_distances(n, rb, bound);
            if m != 0 {
                cur = order_children(bvh, n, &tn, m, stack, &mut sp);
                continue;
            }
        }
        // Pop the nearest entry not beyond the closest hit.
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

/// Any-hit traversal of the subtree `start`: the pack of a triangle in `(tnear, tfar]`, if
/// any.
#[inline]
pub(crate) fn any_from<const COUNT: bool>(
    bvh: &Bvh,
    pre: &RayPre,
    rb: &RayBox,
    start: Entry,
    tfar: f32,
    stack: &mut Stack,
    c: &mut Counters,
) -> Option<u32> {
    let mut sp = 0;
    let mut cur = start;
    let bound = cull_bound(tfar);
    loop {
        if cur.child & LEAF_BIT != 0 {
            if COUNT {
                c.triangles_tested += cur.count as u64;
            }
            if let Some(p) = leaf_any(bvh, pre, cur.child, cur.count, tfar) {
                return Some(p);
            }
        } else if let Some(n) = bvh.nodes.get(cur.child as usize) {
            if COUNT {
                c.nodes_visited += 1;
                c.node_fetches += 1;
            }
            let (tn, m) = node_distances(n, rb, bound);
            if m != 0 {
                cur = order_any(bvh, n, &tn, m, stack, &mut sp);
                continue;
            }
        }
        if sp == 0 {
            return None;
        }
        sp -= 1;
        cur = stack[sp];
    }
}

pub(crate) const ROOT: Entry = Entry {
    child: 0,
    count: 0,
    t: f32::NEG_INFINITY,
};

#[inline]
pub(crate) fn prepare(r: &Ray) -> (RayPre, RayBox) {
    let org = [r.org_x, r.org_y, r.org_z];
    let dir = [r.dir_x, r.dir_y, r.dir_z];
    (
        RayPre::new(org, dir, r.tnear),
        RayBox::new(org, dir, r.tnear),
    )
}

pub(crate) fn intersect<const COUNT: bool>(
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
    let (pre, rb) = prepare(&rh.ray);
    let mut best = Best::new(rh.ray.tfar);
    closest_from::<COUNT>(bvh, &pre, &rb, ROOT, &mut best, stack, c);
    if best.prim != u32::MAX {
        write_hit(bvh, rh, &best);
    }
}

pub(crate) fn occluded<const COUNT: bool>(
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
    let (pre, rb) = prepare(ray);
    if let Some(p) = LastOccluder::get(last, bvh) {
        if COUNT {
            c.triangles_tested += 4;
        }
        if pack_any(bvh, &pre, p, ray.tfar) {
            ray.tfar = f32::NEG_INFINITY;
            return;
        }
        // A miss drops the candidate until a descent finds the next occluder: in incoherent
        // order the test would miss again, and a cached pack is then no longer in cache.
        *last = None;
    }
    if let Some(p) = any_from::<COUNT>(bvh, &pre, &rb, ROOT, ray.tfar, stack, c) {
        LastOccluder::set(last, bvh, p);
        ray.tfar = f32::NEG_INFINITY;
    }
}
