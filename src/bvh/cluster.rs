//! Cluster traversal: one walk of the tree for a whole cluster of rays.
//!
//! The rays live in compact per-ray records; each stack entry carries a list of the rays
//! still active for its node (a range of one shared index arena, compacted per node). A node
//! is loaded once for all its active rays; its child boxes are tested against eight rays
//! at a time in fixed-size loops that the compiler vectorises. A node reached by fewer than
//! [`WalkParams::fallback`] rays is finished ray by ray with the single-ray traversal.
//! The triangle test and the tie-break are the single-ray traversal's, and the result of a ray
//! does not depend on the order its triangles are tested in, so both give identical results.

use super::frustum::Frustum;
use super::simd::{Lanes, Simd};
use super::single::{
    leaf_any, leaf_closest, new_stack, pack_any, prepare, walk, Any, Closest, Entry, LastOccluder,
    Stack,
};
use super::tri::{Best, RayPre};
use super::{
    cull_bound, fmin, ray_is_bad, write_hit, Bvh, Counters, RayBox, WalkParams, ARITY, LEAF_BIT,
    SLACK,
};
use crate::ray::{Ray, RayHit};

/// Lanes of the box test.
const W: usize = 8;

/// For each 8-bit lane mask, its set lanes in increasing order, padded with lane 0.
static COMPACT: [[u8; W]; 256] = {
    let mut t = [[0u8; W]; 256];
    let mut m = 0;
    while m < 256 {
        let (mut l, mut k) = (0, 0);
        while l < W {
            if m & (1 << l) != 0 {
                t[m][k] = l as u8;
                k += 1;
            }
            l += 1;
        }
        m += 1;
    }
    t
};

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
    /// Per ray `(org, tnear, 1 / dir, 0)`: one load per ray and an 8x8 transpose give eight
    /// rays' slab-test operands in vector lanes (scalar gathers into arrays, read back as
    /// vectors, stalled on store forwarding). The entry past the last ray is a lane filler
    /// that never enters a box.
    ray8: Vec<[f32; 8]>,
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
            ray8: Vec::with_capacity(n + 1),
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
        self.ray8.clear();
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

    #[inline(always)]
    fn push_ray<S: Simd>(&mut self, s: S, r: &Ray, i: usize) {
        let (pre, rb) = prepare(s, r);
        self.pre.push(pre);
        let ([x, y, z], [a, b, c]) = (rb.org, rb.inv);
        self.ray8.push([x, y, z, rb.tnear, a, b, c, 0.0]);
        self.rb.push(rb);
        self.tfar.push(r.tfar);
        if !ray_is_bad(r) {
            self.arena.push(i as u32);
        }
    }

    #[inline(always)]
    fn run<S: Simd, const COUNT: bool, const ANY: bool>(
        &mut self,
        s: S,
        bvh: &Bvh,
        params: &WalkParams,
        c: &mut Counters,
    ) {
        if self.arena.is_empty() {
            return;
        }
        self.frustum = Frustum::of(self.arena.iter().filter_map(|&i| {
            Some((
                self.rb.get(i as usize)?,
                cull_bound(*self.tfar.get(i as usize)?),
            ))
        }));
        // The lane filler: `tfar = -inf` fails every box.
        self.ray8.push([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0]);
        self.tfar.push(f32::NEG_INFINITY);
        self.stack.push(CEntry {
            child: 0,
            count: 0,
            start: 0,
            len: self.arena.len() as u32,
        });
        while let Some(e) = self.stack.pop() {
            let (st, l) = (e.start as usize, e.len as usize);
            self.arena.truncate(st + l);
            if l < params.fallback {
                self.fallback::<S, COUNT, ANY>(s, bvh, &e, c);
            } else if e.child & LEAF_BIT != 0 {
                self.leaf::<S, COUNT, ANY>(s, bvh, &e, c);
            } else {
                self.inner::<S, COUNT>(s, bvh, &e, c);
            }
        }
    }

    #[inline(always)]
    fn fallback<S: Simd, const COUNT: bool, const ANY: bool>(
        &mut self,
        s: S,
        bvh: &Bvh,
        e: &CEntry,
        c: &mut Counters,
    ) {
        let start = Entry {
            child: e.child,
            count: e.count,
            t: f32::NEG_INFINITY,
        };
        let (st, l) = (e.start as usize, e.len as usize);
        for k in st..st + l {
            let i = self.arena[k] as usize;
            if ANY {
                let tf = self.tfar[i];
                if tf == f32::NEG_INFINITY {
                    continue;
                }
                let mut q = Any::new(tf);
                let (pre, rb) = (&self.pre[i], &self.rb[i]);
                walk::<S, COUNT, _>(s, bvh, pre, rb, start, &mut q, &mut self.single, c);
                if let Some(p) = q.found {
                    LastOccluder::set(&mut self.last, bvh, p);
                    self.tfar[i] = f32::NEG_INFINITY;
                }
            } else {
                let mut q = Closest(&mut self.best[i]);
                let (pre, rb) = (&self.pre[i], &self.rb[i]);
                walk::<S, COUNT, _>(s, bvh, pre, rb, start, &mut q, &mut self.single, c);
                self.tfar[i] = q.0.t;
            }
        }
    }

    #[inline(always)]
    fn leaf<S: Simd, const COUNT: bool, const ANY: bool>(
        &mut self,
        s: S,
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
                if let Some(p) = leaf_any(s, bvh, &self.pre[i], e.child, e.count, tf) {
                    LastOccluder::set(&mut self.last, bvh, p);
                    self.tfar[i] = f32::NEG_INFINITY;
                }
            } else {
                let b = &mut self.best[i];
                leaf_closest(s, bvh, &self.pre[i], e.child, e.count, b);
                self.tfar[i] = b.t;
            }
        }
    }

    #[inline(always)]
    fn inner<S: Simd, const COUNT: bool>(&mut self, s: S, bvh: &Bvh, e: &CEntry, c: &mut Counters) {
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
            Some(f) => f.children(s, node),
            None => node.full_mask(s),
        };
        for chunk in act.chunks(W) {
            let ray = |l: usize| chunk.get(l).map_or(filler, |&i| i as usize);
            // Eight rays' records as rows, transposed: one vector per component, a lane per ray.
            // Rows as plain arrays first, then loaded one by one: `array::from_fn` and
            // `array::map` are not always inlined, and a lane vector made in a function outside
            // the kernel's instruction set costs a call per lane operation.
            let rows: [[f32; 8]; 8] =
                std::array::from_fn(|l| self.ray8.get(ray(l)).copied().unwrap_or([0.0; 8]));
            let [ox, oy, oz, tn, ix, iy, iz, _] = s.transpose8([
                s.v8(rows[0]),
                s.v8(rows[1]),
                s.v8(rows[2]),
                s.v8(rows[3]),
                s.v8(rows[4]),
                s.v8(rows[5]),
                s.v8(rows[6]),
                s.v8(rows[7]),
            ]);
            let (o, inv) = ([ox, oy, oz], [ix, iy, iz]);
            // `1 / dir < 0` picks the same planes as the single-ray sign test: the two differ
            // only for `inv = -0`, where both planes give the same zero.
            let neg = inv.map(|x| x.lt(s.s8(0.0)));
            let tf = s.v8(std::array::from_fn(|l| {
                cull_bound(self.tfar.get(ray(l)).copied().unwrap_or(f32::NEG_INFINITY))
            }));
            for ci in 0..ARITY {
                if live & (1 << ci) == 0 {
                    continue;
                }
                let lo = [node.min_x[ci], node.min_y[ci], node.min_z[ci]];
                let hi = [node.max_x[ci], node.max_y[ci], node.max_z[ci]];
                let mut t0 = tn;
                let mut t1 = s.s8(f32::INFINITY);
                // The single-ray test's slab test, conservative the same way (exit widened
                // by `SLACK`), as a chain over the axes: here eight rays per test keep the
                // units busy, so latency matters less than in the single-ray walk.
                for a in [2, 1, 0] {
                    let (l, u) = (s.s8(lo[a]), s.s8(hi[a]));
                    let near = neg[a].select(u, l);
                    let far = neg[a].select(l, u);
                    t0 = ((near - o[a]) * inv[a]).fmax(t0);
                    t1 = ((far - o[a]) * inv[a]).fmin(t1);
                }
                let t1 = (t1 * s.s8(SLACK)).fmin(tf);
                let hit = t0.le(t1);
                let hits = hit.bitmask();
                let mn = hit.select(t0, s.s8(f32::INFINITY)).to_array();
                // The hit lanes' ray indices, in lane order, by table: eight independent
                // stores (the rest past the new end are overwritten later), no carried count.
                let buf = &mut self.bufs[ci];
                let k = cnt[ci];
                let lanes = &COMPACT[(hits & 0xff) as usize];
                if let Some(dst) = buf.get_mut(k..k + W) {
                    for (d, &l) in dst.iter_mut().zip(lanes) {
                        *d = chunk.get(l as usize).copied().unwrap_or(0);
                    }
                }
                cnt[ci] = k + (hits & 0xff).count_ones() as usize;
                tmin[ci] = mn.iter().fold(tmin[ci], |m, &x| fmin(x, m));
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

#[inline(always)]
pub(crate) fn intersect<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    rays: &mut [RayHit],
    params: &WalkParams,
    c: &mut Counters,
) {
    if COUNT {
        c.rays += rays.len() as u64;
    }
    // No closure around the walk: a closure is compiled on its own, without the instruction
    // set the kernel's entry function enables, and too large to be inlined back.
    let mut w = take_walk(rays.len());
    for (i, rh) in rays.iter().enumerate() {
        w.push_ray(s, &rh.ray, i);
        w.best.push(Best::new(rh.ray.tfar));
    }
    w.run::<S, COUNT, false>(s, bvh, params, c);
    for (rh, b) in rays.iter_mut().zip(&w.best) {
        if b.prim != u32::MAX {
            write_hit(bvh, rh, b);
        }
    }
    put_walk(w);
}

#[inline(always)]
pub(crate) fn occluded<S: Simd, const COUNT: bool>(
    s: S,
    bvh: &Bvh,
    rays: &mut [Ray],
    params: &WalkParams,
    c: &mut Counters,
) {
    if COUNT {
        c.rays += rays.len() as u64;
    }
    let mut w = take_walk(rays.len());
    for (i, r) in rays.iter().enumerate() {
        w.push_ray(s, r, i);
    }
    // The last occluder first: rays it blocks are done before the walk.
    if let Some(p) = LastOccluder::get(&w.last, bvh) {
        if COUNT {
            c.triangles_tested += 4 * w.arena.len() as u64;
        }
        let before = w.arena.len();
        let mut kept = 0;
        for k in 0..before {
            let i = w.arena[k] as usize;
            let blocked = match (w.pre.get(i), w.tfar.get(i)) {
                (Some(r), Some(&tf)) => pack_any(s, bvh, r, p, tf),
                _ => false,
            };
            if blocked {
                w.tfar[i] = f32::NEG_INFINITY;
            } else {
                w.arena[kept] = w.arena[k];
                kept += 1;
            }
        }
        w.arena.truncate(kept);
        if kept == before {
            // Blocked none of this cluster: drop it until the walk finds an occluder.
            w.last = None;
        }
    }
    w.run::<S, COUNT, true>(s, bvh, params, c);
    for (r, &tf) in rays.iter_mut().zip(&w.tfar) {
        if tf == f32::NEG_INFINITY {
            r.tfar = f32::NEG_INFINITY;
        }
    }
    put_walk(w);
}

thread_local! {
    /// Each thread's walk state, reused from cluster to cluster.
    static WALK: std::cell::RefCell<Option<Box<Walk>>> = const { std::cell::RefCell::new(None) };
}

/// This thread's walk state reset for `n` rays (a fresh one if the state is already in use
/// further up this thread's stack); [`put_walk`] gives it back.
#[inline(always)]
fn take_walk(n: usize) -> Box<Walk> {
    let mut w = WALK
        .with(|c| c.try_borrow_mut().ok().and_then(|mut c| c.take()))
        .unwrap_or_else(|| Box::new(Walk::new(n)));
    w.reset(n);
    w
}

/// Keeps `w` for this thread's next walk.
#[inline(always)]
fn put_walk(w: Box<Walk>) {
    WALK.with(|c| {
        if let Ok(mut c) = c.try_borrow_mut() {
            *c = Some(w);
        }
    });
}
