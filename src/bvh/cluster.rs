//! Cluster traversal: one walk of the tree for a whole cluster of rays.
//!
//! The rays live in compact per-ray records; each stack entry carries a list of the rays
//! still active for its node (a range of one shared index arena, compacted per node). A node
//! is loaded once for all its active rays; its four child boxes are tested against eight rays
//! at a time in fixed-size loops that the compiler vectorises. A node reached by fewer than
//! [`ClusterParams::fallback`] rays is finished ray by ray with the single-ray traversal.
//! The triangle test and the tie-break are the single-ray traversal's, and the result of a ray
//! does not depend on the order its triangles are tested in, so both give identical results.

use super::single::{
    any_from, closest_from, leaf_any, leaf_closest, new_stack, prepare, Entry, Stack,
};
use super::tri::{Best, RayPre};
use super::{
    fmax, fmin, ray_is_bad, write_hit, Bvh, ClusterParams, Counters, RayBox, EMPTY_CHILD, LEAF_BIT,
    SLACK,
};
use crate::ray::{Ray, RayHit};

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
    /// Current end of each ray's interval: the closest hit so far, or `-inf` once occluded.
    tfar: Vec<f32>,
    best: Vec<Best>,
    arena: Vec<u32>,
    bufs: [Vec<u32>; 4],
    stack: Vec<CEntry>,
    single: Stack,
}

impl Walk {
    fn new(n: usize) -> Walk {
        Walk {
            pre: Vec::with_capacity(n),
            rb: Vec::with_capacity(n),
            tfar: Vec::with_capacity(n),
            best: Vec::new(),
            arena: Vec::with_capacity(4 * n),
            bufs: [
                vec![0; n + W],
                vec![0; n + W],
                vec![0; n + W],
                vec![0; n + W],
            ],
            stack: Vec::with_capacity(64),
            single: new_stack(),
        }
    }

    fn push_ray(&mut self, r: &Ray, i: usize) {
        let (pre, rb) = prepare(r);
        self.pre.push(pre);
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
                if any_from::<COUNT>(
                    bvh,
                    &self.pre[i],
                    &self.rb[i],
                    start,
                    tf,
                    &mut self.single,
                    c,
                ) {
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
                if tf != f32::NEG_INFINITY && leaf_any(bvh, &self.pre[i], e.child, e.count, tf) {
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
        let mut cnt = [0usize; 4];
        let mut tmin = [f32::INFINITY; 4];
        let act = &self.arena[e.start as usize..(e.start + e.len) as usize];
        for chunk in act.chunks(W) {
            let m = chunk.len();
            let mut ox = [0f32; W];
            let mut oy = [0f32; W];
            let mut oz = [0f32; W];
            let mut ix = [0f32; W];
            let mut iy = [0f32; W];
            let mut iz = [0f32; W];
            let mut nx = [false; W];
            let mut ny = [false; W];
            let mut nz = [false; W];
            let mut tn = [0f32; W];
            let mut tf = [f32::NEG_INFINITY; W];
            for (l, &i) in chunk.iter().enumerate() {
                let r = &self.rb[i as usize];
                ox[l] = r.org[0];
                oy[l] = r.org[1];
                oz[l] = r.org[2];
                ix[l] = r.inv[0];
                iy[l] = r.inv[1];
                iz[l] = r.inv[2];
                nx[l] = r.neg[0];
                ny[l] = r.neg[1];
                nz[l] = r.neg[2];
                tn[l] = r.tnear;
                tf[l] = self.tfar[i as usize];
            }
            for ci in 0..4 {
                if node.child[ci] == EMPTY_CHILD {
                    continue;
                }
                let (ax, bx) = (node.min_x[ci], node.max_x[ci]);
                let (ay, by) = (node.min_y[ci], node.max_y[ci]);
                let (az, bz) = (node.min_z[ci], node.max_z[ci]);
                let mut hit = [false; W];
                let mut t0s = [0f32; W];
                for l in 0..W {
                    let (lx, hx) = if nx[l] { (bx, ax) } else { (ax, bx) };
                    let (ly, hy) = if ny[l] { (by, ay) } else { (ay, by) };
                    let (lz, hz) = if nz[l] { (bz, az) } else { (az, bz) };
                    let x0 = (lx - ox[l]) * ix[l];
                    let y0 = (ly - oy[l]) * iy[l];
                    let z0 = (lz - oz[l]) * iz[l];
                    let x1 = (hx - ox[l]) * ix[l];
                    let y1 = (hy - oy[l]) * iy[l];
                    let z1 = (hz - oz[l]) * iz[l];
                    let t0 = fmax(x0, fmax(y0, fmax(z0, tn[l])));
                    let t1 = fmin(fmin(x1, fmin(y1, fmin(z1, f32::INFINITY))) * SLACK, tf[l]);
                    hit[l] = t0 <= t1;
                    t0s[l] = if t0 <= t1 { t0 } else { f32::INFINITY };
                }
                let buf = &mut self.bufs[ci];
                let mut k = cnt[ci];
                for l in 0..m {
                    buf[k] = chunk[l];
                    k += hit[l] as usize;
                }
                cnt[ci] = k;
                let mut mn = tmin[ci];
                for &t in &t0s {
                    mn = fmin(t, mn);
                }
                tmin[ci] = mn;
            }
        }
        // Push the children farthest first, so the nearest is walked next.
        let mut order = [0usize; 4];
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
    let mut w = Walk::new(rays.len());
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
    let mut w = Walk::new(rays.len());
    for (i, r) in rays.iter().enumerate() {
        w.push_ray(r, i);
    }
    w.run::<COUNT, true>(bvh, params, c);
    for (r, &tf) in rays.iter_mut().zip(&w.tfar) {
        if tf == f32::NEG_INFINITY {
            r.tfar = f32::NEG_INFINITY;
        }
    }
}
