//! Precomputed triangles and the watertight ray/triangle test (Woop, Benthin, Wald 2013).

use glam::Vec4;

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

/// Lane results of [`RayPre::intersect4`]: bit `l` of `mask` set for a hit in lane `l`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit4 {
    pub mask: u32,
    pub t: [f32; 4],
    pub u: [f32; 4],
    pub v: [f32; 4],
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
    /// vertex 1) and `v` (vertex 2) in the lane arrays. The 2D edge functions are recomputed in
    /// double precision in a lane where one of them is exactly zero. The answer depends only
    /// on the ray and the triangle, never on the traversal state or the lane, so every
    /// traversal order gives bit-identical results.
    #[inline(always)]
    pub fn intersect4(&self, p: &Tri4, tmax: f32) -> Hit4 {
        // Explicit four-lane code (glam's `Vec4` is an SSE register on x86-64): the compiler's
        // own vectorisation of the lane loops mixed scalar and vector code here.
        let (kx, ky, kz) = (self.kx as usize, self.ky as usize, self.kz as usize);
        let (ox, oy, oz) = (
            Vec4::splat(self.org[kx]),
            Vec4::splat(self.org[ky]),
            Vec4::splat(self.org[kz]),
        );
        let (sx, sy, sz) = (
            Vec4::splat(self.sx),
            Vec4::splat(self.sy),
            Vec4::splat(self.sz),
        );
        let [p0, p1, p2] = &p.v;
        let lane = |v: &[[f32; 4]; 3], k: usize| Vec4::from_array(v[k % 3]);
        let az = lane(p0, kz) - oz;
        let bz = lane(p1, kz) - oz;
        let cz = lane(p2, kz) - oz;
        let ax = (lane(p0, kx) - ox) - sx * az;
        let ay = (lane(p0, ky) - oy) - sy * az;
        let bx = (lane(p1, kx) - ox) - sx * bz;
        let by = (lane(p1, ky) - oy) - sy * bz;
        let cx = (lane(p2, kx) - ox) - sx * cz;
        let cy = (lane(p2, ky) - oy) - sy * cz;
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        let zero = u.cmpeq(Vec4::ZERO) | v.cmpeq(Vec4::ZERO) | w.cmpeq(Vec4::ZERO);
        if zero.any() {
            // Exact-edge case: the 2D cross products in double precision, in those lanes.
            let (a_x, a_y, b_x, b_y, c_x, c_y) = (
                ax.to_array(),
                ay.to_array(),
                bx.to_array(),
                by.to_array(),
                cx.to_array(),
                cy.to_array(),
            );
            let (mut ua, mut va, mut wa) = (u.to_array(), v.to_array(), w.to_array());
            for l in 0..4 {
                if zero.test(l) {
                    let (ax, ay, bx, by, cx, cy) = (
                        a_x[l] as f64,
                        a_y[l] as f64,
                        b_x[l] as f64,
                        b_y[l] as f64,
                        c_x[l] as f64,
                        c_y[l] as f64,
                    );
                    ua[l] = (cx * by - cy * bx) as f32;
                    va[l] = (ax * cy - ay * cx) as f32;
                    wa[l] = (bx * ay - by * ax) as f32;
                }
            }
            (u, v, w) = (
                Vec4::from_array(ua),
                Vec4::from_array(va),
                Vec4::from_array(wa),
            );
        }
        // `min`/`max` are `minps`/`maxps` (see `super::fmin`); a NaN lane fails the `t` test.
        let neg = u.min(v.min(w)).cmplt(Vec4::ZERO);
        let pos = u.max(v.max(w)).cmpgt(Vec4::ZERO);
        let det = u + v + w;
        let t_scaled = u * (sz * az) + v * (sz * bz) + w * (sz * cz);
        let rcp = Vec4::ONE / det;
        let t = t_scaled * rcp;
        let ok = !(neg & pos)
            & det.cmpne(Vec4::ZERO)
            & t.cmpgt(Vec4::splat(self.tnear))
            & t.cmple(Vec4::splat(tmax));
        Hit4 {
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
