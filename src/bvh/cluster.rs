//! Cluster traversal: one walk of the tree for a whole cluster of rays.
//!
//! The rays live in compact per-ray records; each stack entry carries a list of the rays
//! still active for its node (a range of one shared index arena, compacted per node). A node
//! is loaded once for all its active rays; its child boxes are tested against eight rays
//! at a time in fixed-size loops that the compiler vectorises. A node reached by fewer than
//! [`ClusterParams::fallback`] rays is finished ray by ray with the single-ray traversal.
//! The triangle test and the tie-break are the single-ray traversal's, and the result of a ray
//! does not depend on the order its triangles are tested in, so both give identical results.

use super::frustum::Frustum;
use super::single::{
    any_from, closest_from, leaf_any, leaf_closest, new_stack, pack_any, prepare, Entry,
    LastOccluder, Stack,
};
use super::tri::{Best, RayPre};
use super::{
    fmin, ray_is_bad, write_hit, Bvh, ClusterParams, Counters, RayBox, ARITY, LEAF_BIT, SLACK,
};
use crate::ray::{Ray, RayHit};
use glam::{Mat4, Vec4};

/// Lanes of the box test.
const W: usize = 8;

#[derive(Clone, Copy)]
struct CEntry {
    child: u32,
    count: u32,
    start: u32,
    len: u32,
}

/// Per-call state of a cluster walk.
struct Walk {
    pre: Vec<RayPre>,
    rb: Vec<RayBox>,
    /// Per ray `(org, tnear)` and `(1 / dir, 0)`: two loads and a 4x4 transpose give four
    /// rays' slab-test operands in SSE lanes (scalar gathers into arrays, read back as
    /// vectors, stalled on store forwarding). The entry past the last ray is a lane filler
    /// that never enters a box.
    org_tnear: Vec<Vec4>,
    inv: Vec<Vec4>,
    /// Current end of each ray's interval: the closest hit so far, or `-inf` once occluded.
    tfar: Vec<f32>,
    best: Vec<Best>,
    arena: Vec<u32>,
    bufs: [Vec<u32>; ARITY],
    stack: Vec<CEntry>,
    single: Stack,
    /// The interval ray of the whole cluster, when its rays allow one.
    frustum: Option<Frustum>,
    /// The pack that last occluded a shadow ray on this thread, tested first on the next
    /// cluster's rays (kept across calls: it is the previous cluster's, a neighbour in
    /// cluster order).
    last: Option<LastOccluder>,
}

impl Walk {
    fn new(n: usize) -> Walk {
        Walk {
            pre: Vec::with_capacity(n),
            rb: Vec::with_capacity(n),
            org_tnear: Vec::with_capacity(n + 1),
            inv: Vec::with_capacity(n + 1),
            tfar: Vec::with_capacity(n + 1),
            best: Vec::new(),
            arena: Vec::with_capacity(4 * n),
            bufs: std::array::from_fn(|_| vec![0; n + W]),
            stack: Vec::with_capacity(64),
            single: new_stack(),
            frustum: None,
            last: None,
        }
    }

    /// Empties the state for a cluster of `n` rays, keeping the allocations: clusters are
    /// small (tens of rays in the renderer), so allocating per call cost more than the walk
    /// of a few nodes.
    fn reset(&mut self, n: usize) {
        self.pre.clear();
        self.rb.clear();
        self.org_tnear.clear();
        self.inv.clear();
        self.tfar.clear();
        self.best.clear();
        self.arena.clear();
        self.stack.clear();
        for b in &mut self.bufs {
            if b.len() < n + W {
                b.resize(n + W, 0);
            }
        }
        self.frustum = None;
    }

    fn push_ray(&mut self, r: &Ray, i: usize) {
        let (pre, rb) = prepare(r);
        self.pre.push(pre);
        self.org_tnear
            .push(Vec4::new(rb.org[0], rb.org[1], rb.org[2], rb.tnear));
        self.inv
            .push(Vec4::new(rb.inv[0], rb.inv[1], rb.inv[2], 0.0));
        self.rb.push(rb);
        self.tfar.push(r.tfar);
        if !ray_is_bad(r) {
            self.arena.push(i as u32);
        }
    }

    fn run<const COUNT: bool, const ANY: bool>(
        &mut self,
        bvh: &Bvh,
        params: &ClusterParams,
        c: &mut Counters,
    ) {
        if self.arena.is_empty() {
            return;
        }
        self.frustum = Frustum::of(
            self.arena
                .iter()
                .filter_map(|&i| Some((self.rb.get(i as usize)?, *self.tfar.get(i as usize)?))),
        );
        // The lane filler: `tfar = -inf` fails every box.
        self.org_tnear.push(Vec4::ZERO);
        self.inv.push(Vec4::ONE);
        self.tfar.push(f32::NEG_INFINITY);
        self.stack.push(CEntry {
            child: 0,
            count: 0,
            start: 0,
            len: self.arena.len() as u32,
        });
        while let Some(e) = self.stack.pop() {
            let (s, l) = (e.start as usize, e.len as usize);
            self.arena.truncate(s + l);
            if l < params.fallback {
                self.fallback::<COUNT, ANY>(bvh, &e, c);
            } else if e.child & LEAF_BIT != 0 {
                self.leaf::<COUNT, ANY>(bvh, &e, c);
            } else {
                self.inner::<COUNT>(bvh, &e, c);
            }
        }
    }

    fn fallback<const COUNT: bool, const ANY: bool>(
        &mut self,
        bvh: &Bvh,
        e: &CEntry,
        c: &mut Counters,
    ) {
        let start = Entry {
            child: e.child,
            count: e.count,
            t: f32::NEG_INFINITY,
        };
        let (s, l) = (e.start as usize, e.len as usize);
        for k in s..s + l {
            let i = self.arena[k] as usize;
            if ANY {
                let tf = self.tfar[i];
                if tf == f32::NEG_INFINITY {
                    continue;
                }
                if let Some(p) = any_from::<COUNT>(
                    bvh,
                    &self.pre[i],
                    &self.rb[i],
                    start,
                    tf,
                    &mut self.single,
                    c,
                ) {
                    LastOccluder::set(&mut self.last, bvh, p);
                    self.tfar[i] = f32::NEG_INFINITY;
                }
            } else {
                let b = &mut self.best[i];
                closest_from::<COUNT>(
                    bvh,
                    &self.pre[i],
                    &self.rb[i],
                    start,
                    b,
                    &mut self.single,
                    c,
                );
                self.tfar[i] = b.t;
            }
        }
    }

    fn leaf<const COUNT: bool, const ANY: bool>(
        &mut self,
        bvh: &Bvh,
        e: &CEntry,
        c: &mut Counters,
    ) {
        let act = &self.arena[e.start as usize..(e.start + e.len) as usize];
        if COUNT {
            c.triangles_tested += e.count as u64 * act.len() as u64;
        }
        for &i in act {
            let i = i as usize;
            if ANY {
                let tf = self.tfar[i];
                if tf == f32::NEG_INFINITY {
                    continue;
                }
                if let Some(p) = leaf_any(bvh, &self.pre[i], e.child, e.count, tf) {
                    LastOccluder::set(&mut self.last, bvh, p);
                    self.tfar[i] = f32::NEG_INFINITY;
                }
            } else {
                let b = &mut self.best[i];
                leaf_closest(bvh, &self.pre[i], e.child, e.count, b);
                self.tfar[i] = b.t;
            }
        }
    }

    fn inner<const COUNT: bool>(&mut self, bvh: &Bvh, e: &CEntry, c: &mut Counters) {
        let Some(node) = bvh.nodes.get(e.child as usize) else {
            return;
        };
        if COUNT {
            c.node_fetches += 1;
            c.nodes_visited += e.len as u64;
        }
        let mut cnt = [0usize; ARITY];
        let mut tmin = [f32::INFINITY; ARITY];
        let act = &self.arena[e.start as usize..(e.start + e.len) as usize];
        let filler = self.tfar.len() - 1;
        // Children no ray of the cluster can enter are skipped for all rays.
        let live = match &self.frustum {
            Some(f) => f.children(node),
            None => node.full_mask(),
        };
        for chunk in act.chunks(W) {
            let ray = |l: usize| chunk.get(l).map_or(filler, |&i| i as usize);
            // The eight lanes as two SSE halves.
            let half = |h: usize| {
                let r = [ray(4 * h), ray(4 * h + 1), ray(4 * h + 2), ray(4 * h + 3)];
                // The four rays' vectors as columns, transposed: one row per component.
                let rows = |v: &[Vec4]| {
                    let col = |k: usize| v.get(r[k]).copied().unwrap_or(Vec4::ZERO);
                    Mat4::from_cols(col(0), col(1), col(2), col(3)).transpose()
                };
                let (o, iv) = (rows(&self.org_tnear), rows(&self.inv));
                let tf = |k: usize| self.tfar.get(r[k]).copied().unwrap_or(f32::NEG_INFINITY);
                let inv = [iv.x_axis, iv.y_axis, iv.z_axis];
                (
                    [o.x_axis, o.y_axis, o.z_axis],
                    inv,
                    // `1 / dir < 0` picks the same planes as the single-ray sign test: the
                    // two differ only for `inv = -0`, where both planes give the same zero.
                    inv.map(|x| x.cmplt(Vec4::ZERO)),
                    o.w_axis,
                    Vec4::new(tf(0), tf(1), tf(2), tf(3)),
                )
            };
            let halves = [half(0), half(1)];
            for ci in 0..ARITY {
                if live & (1 << ci) == 0 {
                    continue;
                }
                let lo = [node.min_x[ci], node.min_y[ci], node.min_z[ci]];
                let hi = [node.max_x[ci], node.max_y[ci], node.max_z[ci]];
                let mut hits = 0u32;
                let mut mn = Vec4::INFINITY;
                for (h, (o, inv, neg, tn, tf)) in halves.iter().enumerate() {
                    let mut t0 = *tn;
                    let mut t1 = Vec4::INFINITY;
                    // Same operations and operand order as the single-ray test.
                    for a in [2, 1, 0] {
                        let (l, u) = (Vec4::splat(lo[a]), Vec4::splat(hi[a]));
                        let near = Vec4::select(neg[a], u, l);
                        let far = Vec4::select(neg[a], l, u);
                        t0 = ((near - o[a]) * inv[a]).max(t0);
                        t1 = ((far - o[a]) * inv[a]).min(t1);
                    }
                    let t1 = (t1 * Vec4::splat(SLACK)).min(*tf);
                    let hit = t0.cmple(t1);
                    hits |= hit.bitmask() << (4 * h);
                    mn = Vec4::select(hit, t0, Vec4::INFINITY).min(mn);
                }
                let buf = &mut self.bufs[ci];
                let mut k = cnt[ci];
                for (l, &i) in chunk.iter().enumerate() {
                    buf[k] = i;
                    k += (hits >> l) as usize & 1;
                }
                cnt[ci] = k;
                tmin[ci] = fmin(mn.min_element(), tmin[ci]);
            }
        }
        // Push the children farthest first, so the nearest is walked next.
        let mut order = [0usize; ARITY];
        let mut k = 0;
        for (ci, &n) in cnt.iter().enumerate() {
            if n > 0 {
                order[k] = ci;
                k += 1;
            }
        }
        for i in 1..k {
            let x = order[i];
            let mut j = i;
            while j > 0 && tmin[order[j - 1]] < tmin[x] {
                order[j] = order[j - 1];
                j -= 1;
            }
            order[j] = x;
        }
        for &ci in &order[..k] {
            let start = self.arena.len();
            self.arena.extend_from_slice(&self.bufs[ci][..cnt[ci]]);
            self.stack.push(CEntry {
                child: node.child[ci],
                count: node.count[ci],
                start: start as u32,
                len: cnt[ci] as u32,
            });
        }
    }
}

pub(crate) fn intersect<const COUNT: bool>(
    bvh: &Bvh,
    rays: &mut [RayHit],
    params: &ClusterParams,
    c: &mut Counters,
) {
    if COUNT {
        c.rays += rays.len() as u64;
    }
    with_walk(rays.len(), |w| {
        for (i, rh) in rays.iter().enumerate() {
            w.push_ray(&rh.ray, i);
            w.best.push(Best::new(rh.ray.tfar));
        }
        w.run::<COUNT, false>(bvh, params, c);
        for (rh, b) in rays.iter_mut().zip(&w.best) {
            if b.prim != u32::MAX {
                write_hit(bvh, rh, b);
            }
        }
    });
}

pub(crate) fn occluded<const COUNT: bool>(
    bvh: &Bvh,
    rays: &mut [Ray],
    params: &ClusterParams,
    c: &mut Counters,
) {
    if COUNT {
        c.rays += rays.len() as u64;
    }
    with_walk(rays.len(), |w| {
        for (i, r) in rays.iter().enumerate() {
            w.push_ray(r, i);
        }
        // The last occluder first: rays it blocks are done before the walk.
        if let Some(p) = LastOccluder::get(&w.last, bvh) {
            if COUNT {
                c.triangles_tested += 4 * w.arena.len() as u64;
            }
            let before = w.arena.len();
            let (pre, tfar) = (&w.pre, &mut w.tfar);
            w.arena.retain(|&i| {
                let i = i as usize;
                let blocked = pre
                    .get(i)
                    .zip(tfar.get(i))
                    .is_some_and(|(r, &tf)| pack_any(bvh, r, p, tf));
                if blocked {
                    if let Some(t) = tfar.get_mut(i) {
                        *t = f32::NEG_INFINITY;
                    }
                }
                !blocked
            });
            if w.arena.len() == before {
                // Blocked none of this cluster: drop it until the walk finds an occluder.
                w.last = None;
            }
        }
        w.run::<COUNT, true>(bvh, params, c);
        for (r, &tf) in rays.iter_mut().zip(&w.tfar) {
            if tf == f32::NEG_INFINITY {
                r.tfar = f32::NEG_INFINITY;
            }
        }
    });
}

thread_local! {
    /// Each thread's walk state, reused from cluster to cluster.
    static WALK: std::cell::RefCell<Option<Box<Walk>>> = const { std::cell::RefCell::new(None) };
}

/// Runs `f` on this thread's walk state reset for `n` rays (a fresh one if the state is
/// already in use further up this thread's stack).
fn with_walk<R>(n: usize, f: impl FnOnce(&mut Walk) -> R) -> R {
    let mut w = WALK
        .with(|c| c.try_borrow_mut().ok().and_then(|mut c| c.take()))
        .unwrap_or_else(|| Box::new(Walk::new(n)));
    w.reset(n);
    let r = f(&mut w);
    WALK.with(|c| {
        if let Ok(mut c) = c.try_borrow_mut() {
            *c = Some(w);
        }
    });
    r
}
