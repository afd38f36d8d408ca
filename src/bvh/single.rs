//! Single-ray traversal: closest hit and any hit, nearest child first.

use super::tri::{Best, RayPre, Tri4};
use super::{
    fmax, fmin, ray_is_bad, write_hit, Bvh, Counters, Node4, RayBox, EMPTY_CHILD, LEAF_BIT, SLACK,
};
use crate::ray::{Ray, RayHit};

/// Traversal stack depth: the build bounds the binary depth to under 70, and a 4-wide node
/// pushes at most 4 entries per level.
pub(crate) const STACK: usize = 320;

/// Entry and exit distances of `r` into the four child boxes of `n`, clipped to
/// `[tnear, tfar]` (exit widened by [`SLACK`]). A child is hit when `entry <= exit`.
#[inline(always)]
pub(crate) fn node_distances(n: &Node4, r: &RayBox, tfar: f32) -> ([f32; 4], [bool; 4]) {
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
    let mut tn = [0f32; 4];
    let mut hit = [false; 4];
    for i in 0..4 {
        let x0 = (nx[i] - r.org[0]) * r.inv[0];
        let y0 = (ny[i] - r.org[1]) * r.inv[1];
        let z0 = (nz[i] - r.org[2]) * r.inv[2];
        let x1 = (fx[i] - r.org[0]) * r.inv[0];
        let y1 = (fy[i] - r.org[1]) * r.inv[1];
        let z1 = (fz[i] - r.org[2]) * r.inv[2];
        // NaN (0 * inf: origin on a slab plane, direction parallel) sits in the first operand
        // and is ignored.
        let t0 = fmax(x0, fmax(y0, fmax(z0, r.tnear)));
        let t1 = fmin(fmin(x1, fmin(y1, fmin(z1, f32::INFINITY))) * SLACK, tfar);
        tn[i] = t0;
        hit[i] = t0 <= t1;
    }
    (tn, hit)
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

/// Pushes the hit children of `n` onto the stack, farthest first (so the nearest pops next).
#[inline(always)]
pub(crate) fn push_children(
    n: &Node4,
    tn: &[f32; 4],
    hit: &[bool; 4],
    stack: &mut Stack,
    sp: &mut usize,
) {
    let mut e = [Entry::default(); 4];
    let mut k = 0;
    for i in 0..4 {
        if hit[i] && n.child[i] != EMPTY_CHILD {
            e[k] = Entry {
                child: n.child[i],
                count: n.count[i],
                t: tn[i],
            };
            k += 1;
        }
    }
    // Insertion sort by decreasing entry distance.
    for i in 1..k {
        let x = e[i];
        let mut j = i;
        while j > 0 && e[j - 1].t < x.t {
            e[j] = e[j - 1];
            j -= 1;
        }
        e[j] = x;
    }
    for x in &e[..k] {
        if *sp < STACK {
            stack[*sp] = *x;
            *sp += 1;
        }
    }
}

/// The packs of leaf slot `child` holding `count` triangles.
#[inline(always)]
fn leaf_packs(bvh: &Bvh, child: u32, count: u32) -> &[Tri4] {
    let p0 = ((child & !LEAF_BIT) / 4) as usize;
    let np = count.div_ceil(4) as usize;
    bvh.packs.get(p0..p0 + np).unwrap_or(&[])
}

/// Tests the triangles of leaf slot `child` against one ray, improving `best`.
#[inline(always)]
pub(crate) fn leaf_closest(bvh: &Bvh, pre: &RayPre, child: u32, count: u32, best: &mut Best) {
    let first = child & !LEAF_BIT;
    for (k, pk) in leaf_packs(bvh, child, count).iter().enumerate() {
        let h = pre.intersect4(pk, best.t);
        let mut m = h.mask;
        while m != 0 {
            let l = m.trailing_zeros() as usize;
            m &= m - 1;
            let idx = first + 4 * k as u32 + l as u32;
            best.offer((h.t[l], h.u[l], h.v[l]), pk.prim[l], idx);
        }
    }
}

/// True if a triangle of leaf slot `child` lies in `(tnear, tfar]` of the ray.
#[inline(always)]
pub(crate) fn leaf_any(bvh: &Bvh, pre: &RayPre, child: u32, count: u32, tfar: f32) -> bool {
    leaf_packs(bvh, child, count)
        .iter()
        .any(|pk| pre.intersect4(pk, tfar).mask != 0)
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
    stack[0] = start;
    let mut sp = 1;
    while sp > 0 {
        sp -= 1;
        let e = stack[sp];
        if e.t > best.t {
            continue;
        }
        if e.child & LEAF_BIT != 0 {
            if COUNT {
                c.triangles_tested += e.count as u64;
            }
            leaf_closest(bvh, pre, e.child, e.count, best);
        } else if let Some(n) = bvh.nodes.get(e.child as usize) {
            if COUNT {
                c.nodes_visited += 1;
                c.node_fetches += 1;
            }
            let (tn, hit) = node_distances(n, rb, best.t);
            push_children(n, &tn, &hit, stack, &mut sp);
        }
    }
}

/// Any-hit traversal of the subtree `start`: true if a triangle lies in `(tnear, tfar]`.
#[inline]
pub(crate) fn any_from<const COUNT: bool>(
    bvh: &Bvh,
    pre: &RayPre,
    rb: &RayBox,
    start: Entry,
    tfar: f32,
    stack: &mut Stack,
    c: &mut Counters,
) -> bool {
    stack[0] = start;
    let mut sp = 1;
    while sp > 0 {
        sp -= 1;
        let e = stack[sp];
        if e.child & LEAF_BIT != 0 {
            if COUNT {
                c.triangles_tested += e.count as u64;
            }
            if leaf_any(bvh, pre, e.child, e.count, tfar) {
                return true;
            }
        } else if let Some(n) = bvh.nodes.get(e.child as usize) {
            if COUNT {
                c.nodes_visited += 1;
                c.node_fetches += 1;
            }
            let (tn, hit) = node_distances(n, rb, tfar);
            push_children(n, &tn, &hit, stack, &mut sp);
        }
    }
    false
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
    c: &mut Counters,
) {
    if COUNT {
        c.rays += 1;
    }
    if ray_is_bad(ray) {
        return;
    }
    let (pre, rb) = prepare(ray);
    if any_from::<COUNT>(bvh, &pre, &rb, ROOT, ray.tfar, stack, c) {
        ray.tfar = f32::NEG_INFINITY;
    }
}
