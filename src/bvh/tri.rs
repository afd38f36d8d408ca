//! Precomputed triangles and the watertight ray/triangle test (Woop, Benthin, Wald 2013).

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

    /// Watertight intersection. Returns `(t, u, v)` for a hit with `t > tnear` (the caller
    /// checks the upper end and breaks ties); `u` weights vertex 1, `v` vertex 2.
    /// The answer depends only on the ray and the triangle, never on the traversal state, so
    /// every traversal order gives bit-identical results.
    #[inline(always)]
    pub fn intersect(&self, tri: &Tri) -> Option<(f32, f32, f32)> {
        let (kx, ky, kz) = (
            self.kx as usize % 3,
            self.ky as usize % 3,
            self.kz as usize % 3,
        );
        let a = sub(tri.v0, self.org);
        let b = sub(tri.v1, self.org);
        let c = sub(tri.v2, self.org);
        let ax = a[kx] - self.sx * a[kz];
        let ay = a[ky] - self.sy * a[kz];
        let bx = b[kx] - self.sx * b[kz];
        let by = b[ky] - self.sy * b[kz];
        let cx = c[kx] - self.sx * c[kz];
        let cy = c[ky] - self.sy * c[kz];
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        if u == 0.0 || v == 0.0 || w == 0.0 {
            // Exact-edge case: recompute the 2D cross products in double precision.
            let (ax, ay, bx, by, cx, cy) = (
                ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64,
            );
            u = (cx * by - cy * bx) as f32;
            v = (ax * cy - ay * cx) as f32;
            w = (bx * ay - by * ax) as f32;
        }
        if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
            return None;
        }
        let det = u + v + w;
        if det == 0.0 {
            return None;
        }
        let az = self.sz * a[kz];
        let bz = self.sz * b[kz];
        let cz = self.sz * c[kz];
        let t_scaled = u * az + v * bz + w * cz;
        let rcp = 1.0 / det;
        let t = t_scaled * rcp;
        // `!(t > tnear)` also rejects NaN.
        if !(t > self.tnear) {
            return None;
        }
        Some((t, v * rcp, w * rcp))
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

    /// Any-hit acceptance: the hit lies within `(tnear, tfar]`.
    #[inline(always)]
    pub fn within(hit: (f32, f32, f32), tfar: f32) -> bool {
        hit.0 <= tfar
    }
}
