//! Precomputed triangles and the watertight ray/triangle test (Woop, Benthin, Wald 2013).

use super::simd::{Lanes, Make, Simd};

/// One triangle of the reordered leaf array: the three vertices in the mesh's order and the
/// triangle's index in the mesh (`prim_id`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Tri {
    /// Vertex 0.
    pub v0: [f32; 3],
    /// Vertex 1.
    pub v1: [f32; 3],
    /// Vertex 2.
    pub v2: [f32; 3],
    /// Index of the triangle in the mesh.
    pub prim: u32,
}

impl Tri {
    /// Embree's unnormalised geometric normal: `cross(v2 - v0, v0 - v1)`, i.e. the direction
    /// of `cross(v1 - v0, v2 - v0)`, computed with Embree's factorisation.
    #[inline]
    pub fn ng(&self) -> [f32; 3] {
        let e1 = sub(self.v0, self.v1);
        let e2 = sub(self.v2, self.v0);
        cross(e2, e1)
    }
}

/// Four triangles of a leaf in structure-of-arrays form, `v[vertex][axis][lane]`, tested
/// against one ray in one pass of straight-line lane loops. Unused lanes hold NaN vertices
/// (never hit) and `prim` `u32::MAX`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(16))]
pub(crate) struct Tri4 {
    pub v: [[[f32; 4]; 3]; 3],
    pub prim: [u32; 4],
}

impl Tri4 {
    /// Packs up to four triangles (the rest of the lanes are padding).
    pub fn pack(tris: &[Tri]) -> Tri4 {
        let mut p = Tri4 {
            v: [[[f32::NAN; 4]; 3]; 3],
            prim: [u32::MAX; 4],
        };
        for (l, t) in tris.iter().take(4).enumerate() {
            for a in 0..3 {
                p.v[0][a][l] = t.v0[a];
                p.v[1][a][l] = t.v1[a];
                p.v[2][a][l] = t.v2[a];
            }
            p.prim[l] = t.prim;
        }
        p
    }
}

/// Lane results of the watertight test ([`RayPre::intersect4`], [`RayPre::intersect8`]):
/// bit `l` of `mask` set for a hit in lane `l`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hits<A> {
    pub mask: u32,
    pub t: A,
    pub u: A,
    pub v: A,
}

#[inline(always)]
pub(crate) fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Per-ray constants of the watertight test: the dimension permutation and the shear.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct RayPre {
    pub org: [f32; 3],
    pub kx: u8,
    pub ky: u8,
    pub kz: u8,
    pub sx: f32,
    pub sy: f32,
    pub sz: f32,
    pub tnear: f32,
}

impl RayPre {
    #[inline]
    pub fn new(org: [f32; 3], dir: [f32; 3], tnear: f32) -> RayPre {
        let ad = [dir[0].abs(), dir[1].abs(), dir[2].abs()];
        let kz: usize = if ad[0] >= ad[1] && ad[0] >= ad[2] {
            0
        } else if ad[1] >= ad[2] {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = dir[kz];
        RayPre {
            org,
            kx: kx as u8,
            ky: ky as u8,
            kz: kz as u8,
            sx: dir[kx] / dz,
            sy: dir[ky] / dz,
            sz: 1.0 / dz,
            tnear,
        }
    }

    /// Watertight intersection with the four lanes of `p` at once: bit `l` of the mask is
    /// set for a hit in lane `l` with `t` in `(tnear, tmax]`, with `t`, `u` (weight of
    /// vertex 1) and `v` (vertex 2) in the lane arrays. The answer depends only on the ray and
    /// the triangle, never on the traversal state or the lane, so every traversal order gives
    /// bit-identical results.
    #[inline(always)]
    pub fn intersect4<S: Simd>(&self, s: S, p: &Tri4, tmax: f32) -> Hits<[f32; 4]> {
        self.watertight::<S::F4>(s, |vert, k| s.v4(p.v[vert][k]), tmax)
    }

    /// [`RayPre::intersect4`] of two packs in one eight-lane pass: lanes 0-3 are `a`'s,
    /// 4-7 are `b`'s. A leaf of five to eight triangles costs one test instead of two.
    #[inline(always)]
    pub fn intersect8<S: Simd>(&self, s: S, a: &Tri4, b: &Tri4, tmax: f32) -> Hits<[f32; 8]> {
        self.watertight::<S::F8>(
            s,
            |vert, k| {
                let (lo, hi) = (a.v[vert][k], b.v[vert][k]);
                s.v8([lo[0], lo[1], lo[2], lo[3], hi[0], hi[1], hi[2], hi[3]])
            },
            tmax,
        )
    }

    /// The watertight test on one vector of triangles; `vertex(i, axis)` loads that
    /// coordinate of vertex `i` of every lane. The 2D edge functions are recomputed in double
    /// precision in a lane where one of them is exactly zero.
    #[inline(always)]
    fn watertight<L: Lanes>(
        &self,
        m: impl Make<L>,
        vertex: impl Fn(usize, usize) -> L,
        tmax: f32,
    ) -> Hits<L::Array> {
        let (kx, ky, kz) = (
            self.kx as usize % 3,
            self.ky as usize % 3,
            self.kz as usize % 3,
        );
        let s = |x: f32| m.splat(x);
        let (ox, oy, oz) = (s(self.org[kx]), s(self.org[ky]), s(self.org[kz]));
        let (sx, sy, sz) = (s(self.sx), s(self.sy), s(self.sz));
        let az = vertex(0, kz) - oz;
        let bz = vertex(1, kz) - oz;
        let cz = vertex(2, kz) - oz;
        // The shear of each vertex is one function of that vertex alone (fused, on every
        // instruction set), so triangles sharing an edge see the same sheared endpoints: the edge
        // functions below stay exact negatives of each other across it (watertightness).
        let ax = sx.mul_neg_add(az, vertex(0, kx) - ox);
        let ay = sy.mul_neg_add(az, vertex(0, ky) - oy);
        let bx = sx.mul_neg_add(bz, vertex(1, kx) - ox);
        let by = sy.mul_neg_add(bz, vertex(1, ky) - oy);
        let cx = sx.mul_neg_add(cz, vertex(2, kx) - ox);
        let cy = sy.mul_neg_add(cz, vertex(2, ky) - oy);
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        let zero = s(0.0);
        let on_edge = u.eq(zero) | v.eq(zero) | w.eq(zero);
        if on_edge.any() {
            // Exact-edge case: the 2D cross products in double precision, in those lanes.
            let edge = on_edge.bitmask();
            let (a_x, a_y, b_x, b_y, c_x, c_y) = (
                ax.to_array(),
                ay.to_array(),
                bx.to_array(),
                by.to_array(),
                cx.to_array(),
                cy.to_array(),
            );
            let (mut ua, mut va, mut wa) = (u.to_array(), v.to_array(), w.to_array());
            for l in 0..ua.as_ref().len() {
                if edge & (1 << l) != 0 {
                    let g = |a: &L::Array| a.as_ref()[l] as f64;
                    let (ax, ay, bx, by, cx, cy) =
                        (g(&a_x), g(&a_y), g(&b_x), g(&b_y), g(&c_x), g(&c_y));
                    ua.as_mut()[l] = (cx * by - cy * bx) as f32;
                    va.as_mut()[l] = (ax * cy - ay * cx) as f32;
                    wa.as_mut()[l] = (bx * ay - by * ax) as f32;
                }
            }
            (u, v, w) = (m.load(ua), m.load(va), m.load(wa));
        }
        // `fmin`/`fmax` are `minps`/`maxps`; a NaN lane fails the `t` test.
        let neg = u.fmin(v.fmin(w)).lt(zero);
        let pos = u.fmax(v.fmax(w)).gt(zero);
        let det = u + v + w;
        let t_scaled = u * (sz * az) + v * (sz * bz) + w * (sz * cz);
        let rcp = s(1.0) / det;
        let t = t_scaled * rcp;
        let ok = !(neg & pos) & det.ne(zero) & t.gt(s(self.tnear)) & t.le(s(tmax));
        Hits {
            mask: ok.bitmask(),
            t: t.to_array(),
            u: (v * rcp).to_array(),
            v: (w * rcp).to_array(),
        }
    }
}

/// Closest hit found so far for one ray.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Best {
    pub t: f32,
    pub prim: u32,
    /// Index of the hit triangle in the reordered array.
    pub idx: u32,
    pub u: f32,
    pub v: f32,
}

impl Best {
    #[inline]
    pub fn new(tfar: f32) -> Best {
        Best {
            t: tfar,
            prim: u32::MAX,
            idx: u32::MAX,
            u: 0.0,
            v: 0.0,
        }
    }

    /// Accepts `(t, u, v)` on triangle `prim` if it is closer, or equally close with a
    /// smaller `prim` (the deterministic tie-break). `t` equal to the initial `tfar` is
    /// accepted (the interval is `(tnear, tfar]`, Embree's convention).
    #[inline(always)]
    pub fn offer(&mut self, hit: (f32, f32, f32), prim: u32, idx: u32) {
        let (t, u, v) = hit;
        if t < self.t || (t == self.t && prim < self.prim) {
            self.t = t;
            self.prim = prim;
            self.idx = idx;
            self.u = u;
            self.v = v;
        }
    }
}
