//! Cluster keys: quantised direction (cube-map cells of about epsilon degrees) and origin
//! (Morton-ordered uniform grid).

use crate::error::SettingError;
use crate::scene::Aabb;
use glam::Vec3;

/// The user's clustering knobs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClusterParams {
    /// Width of a direction cell in degrees (epsilon), in (0, 90].
    pub angle_deg: f32,
    /// Origin grid resolution per axis; 0 derives it from the ray count.
    pub cells: u32,
    /// Clusters larger than this are split (thread balance, Embree stream size).
    pub max_cluster: u32,
    /// Consecutive clusters smaller than this are merged with their Morton neighbours.
    pub min_cluster: u32,
}

impl Default for ClusterParams {
    /// 45-degree direction cells, 8 origin cells per axis, clusters of 16 to 4096 rays, for
    /// both backends: each cluster is one task that gathers, traces and shades its rays, and
    /// larger clusters cost less per ray in the tasks, in Embree's stream calls and in the BVH's
    /// cluster walk (BENCHMARKS.md, "Cluster shape").
    fn default() -> Self {
        ClusterParams {
            angle_deg: 45.0,
            cells: 8,
            max_cluster: 4096,
            min_cluster: 16,
        }
    }
}

impl ClusterParams {
    /// These knobs with the explicitly given ones replaced (the rest keep `self`'s values);
    /// the merge limit stays at most the maximum.
    pub fn with(
        self,
        angle_deg: Option<f32>,
        cells: Option<u32>,
        max_cluster: Option<u32>,
    ) -> Self {
        let max_cluster = max_cluster.unwrap_or(self.max_cluster);
        ClusterParams {
            angle_deg: angle_deg.unwrap_or(self.angle_deg),
            cells: cells.unwrap_or(self.cells),
            max_cluster,
            min_cluster: self.min_cluster.min(max_cluster),
        }
    }

    /// Checks the knobs, naming the bad one (`cluster_angle`, `cluster_cells`,
    /// `max_cluster`, `min_cluster`) and its value.
    pub fn validate(&self) -> Result<(), SettingError> {
        if !(self.angle_deg.is_finite() && self.angle_deg > 0.0 && self.angle_deg <= 90.0) {
            return Err(SettingError::new(
                "cluster_angle",
                self.angle_deg,
                "must be in (0, 90] degrees",
            ));
        }
        if self.cells > 1024 {
            return Err(SettingError::new(
                "cluster_cells",
                self.cells,
                "must be at most 1024 (0 = derive from the scene)",
            ));
        }
        if self.max_cluster == 0 {
            return Err(SettingError::new(
                "max_cluster",
                self.max_cluster,
                "must be at least 1",
            ));
        }
        if self.min_cluster > self.max_cluster {
            return Err(SettingError::new(
                "min_cluster",
                self.min_cluster,
                format!("must be at most max_cluster ({})", self.max_cluster),
            ));
        }
        Ok(())
    }

    /// Direction cells per cube-face edge for this epsilon.
    pub fn dir_cells_per_face(&self) -> u32 {
        ((90.0 / self.angle_deg).ceil() as u32).clamp(1, 1024)
    }

    /// Origin grid resolution for a stream of `rays` rays: the explicit value, or about 64 rays
    /// per origin cell before the direction split, clamped to [4, 128] (measured on a 2M
    /// triangle scene: 16 to 64 cells per axis all gave 1.35-1.40x over random order; 2 gave
    /// 1.19x).
    pub fn origin_cells_for(&self, rays: usize) -> u32 {
        if self.cells > 0 {
            return self.cells;
        }
        ((rays as f64 / 64.0).cbrt().ceil() as u32).clamp(4, 128)
    }
}

/// Spreads the low 10 bits of `v` to every third bit.
const fn part1by2(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x030000ff;
    x = (x | (x << 8)) & 0x0300f00f;
    x = (x | (x << 4)) & 0x030c30c3;
    x = (x | (x << 2)) & 0x09249249;
    x
}

/// `part1by2` of every 10-bit value: three table loads make a Morton code.
static SPREAD: [u32; 1024] = {
    let mut t = [0u32; 1024];
    let mut i = 0;
    while i < 1024 {
        t[i] = part1by2(i as u32);
        i += 1;
    }
    t
};

/// 30-bit Morton code of a 10-bit-per-axis cell.
#[inline]
pub fn morton3(x: u32, y: u32, z: u32) -> u32 {
    let s = |v: u32| SPREAD[(v & 0x3ff) as usize];
    s(x) | (s(y) << 1) | (s(z) << 2)
}

/// Computes cluster keys for rays of one stream.
///
/// Rays from the same place in nearly the same direction share a key; opposite directions
/// never do:
/// ```
/// use clustray::cluster::{ClusterParams, KeyBuilder};
/// use clustray::scene::Aabb;
/// use glam::Vec3;
/// let bounds = Aabb { min: Vec3::ZERO, max: Vec3::splat(10.0) };
/// let kb = KeyBuilder::new(&ClusterParams { angle_deg: 10.0, cells: 8, ..Default::default() }, &bounds, 1000);
/// let p = Vec3::new(1.0, 2.0, 3.0);
/// let d = Vec3::new(0.1, 0.2, 1.0).normalize();
/// assert_eq!(kb.key(p, d), kb.key(p + Vec3::splat(0.01), (d + Vec3::splat(0.001)).normalize()));
/// assert_ne!(kb.key(p, d), kb.key(p, -d));
/// ```
#[derive(Clone, Copy, Debug)]
pub struct KeyBuilder {
    n_dir: u32,
    /// `n_dir` as a float.
    n_dir_f: f32,
    dir_bits: u32,
    grid: u32,
    origin_bits: u32,
    min: Vec3,
    inv_cell: Vec3,
}

impl KeyBuilder {
    /// A key builder for the given parameters, scene bounds and stream size. Keys are 32-bit:
    /// when the direction cells and the origin grid would need more bits, the origin grid is
    /// coarsened to the largest power of two that fits (only for epsilon below ~3 degrees with
    /// more than 64 origin cells per axis).
    pub fn new(params: &ClusterParams, bounds: &Aabb, rays: usize) -> KeyBuilder {
        let n_dir = params.dir_cells_per_face();
        let dir_bits = 32 - (6 * n_dir * n_dir - 1).leading_zeros();
        let max_axis_bits = (32 - dir_bits) / 3;
        let grid = params
            .origin_cells_for(rays)
            .clamp(1, 1 << max_axis_bits.min(10));
        let ext = bounds.extent().max(Vec3::splat(1e-20));
        let min = if bounds.is_empty() {
            Vec3::ZERO
        } else {
            bounds.min
        };
        KeyBuilder {
            n_dir,
            n_dir_f: n_dir as f32,
            dir_bits,
            grid,
            origin_bits: 3 * (32 - (grid - 1).leading_zeros()),
            min,
            inv_cell: Vec3::splat(grid as f32) / ext,
        }
    }

    /// Number of significant bits in the keys this builder produces.
    pub fn key_bits(&self) -> u32 {
        self.origin_bits + self.dir_bits
    }

    /// Origin grid resolution per axis.
    pub fn grid(&self) -> u32 {
        self.grid
    }

    /// Direction cells per cube-face edge.
    pub fn dir_cells_per_face(&self) -> u32 {
        self.n_dir
    }

    /// Index of the direction cell holding `d` (not necessarily normalised). Non-finite or zero
    /// directions land in cell 0.
    #[inline]
    pub fn dir_cell(&self, d: Vec3) -> u32 {
        self.dir_cell_xyz(d.x, d.y, d.z)
    }

    /// [`KeyBuilder::dir_cell`] of direction `(x, y, z)`, written for one lane of
    /// [`KeyBuilder::keys_into`]'s loops as much as for one ray.
    #[inline(always)]
    fn dir_cell_xyz(&self, x: f32, y: f32, z: f32) -> u32 {
        // Bit-mask selects, not branches: random directions would mispredict an if-chain (or
        // the branches the compiler makes of one) on every ray, which cost 3-4x the arithmetic.
        // The major axis picks the face; the two others are the face coordinates.
        let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
        let x_major = (ax >= ay) & (ax >= az);
        let y_major = !x_major & (ay >= az);
        let z_major = !x_major & !y_major;
        let (mx, my, mz) = (lane_mask(x_major), lane_mask(y_major), lane_mask(z_major));
        let pick = |x: f32, y: f32, z: f32| {
            f32::from_bits((x.to_bits() & mx) | (y.to_bits() & my) | (z.to_bits() & mz))
        };
        let major = pick(x, y, z);
        let (u, v) = (pick(y, z, x), pick(z, x, y));
        let m = major.abs();
        let axis = (my & 1) | (mz & 2);
        let face = 2 * axis + u32::from(major < 0.0);
        // Equal-angle warp: atan(u/m) in [-pi/4, pi/4] -> [0, 1), with a cheap polynomial
        // atan (max error 0.004 rad, far below any useful epsilon).
        let inv_m = 1.0 / m;
        let q = |c: f32| {
            let x = c * inv_m;
            let t = x * (1.0 + 0.3477 * (1.0 - x.abs())) * 0.5 + 0.5;
            clamp_cell(t * self.n_dir_f, self.n_dir - 1)
        };
        let cell = (face * self.n_dir + q(u)) * self.n_dir + q(v);
        // Zero, infinite or NaN major components land in cell 0.
        cell & lane_mask(m > 0.0 && m < f32::INFINITY)
    }

    /// Morton index of the origin cell holding `p` (clamped into the grid; NaN → cell 0).
    #[inline]
    pub fn origin_cell(&self, p: Vec3) -> u32 {
        let [x, y, z] = self.origin_cell_coords(p);
        morton3(x, y, z)
    }

    /// Grid coordinates of the origin cell holding `p` (clamped into the grid; NaN → 0).
    #[inline]
    pub fn origin_cell_coords(&self, p: Vec3) -> [u32; 3] {
        let c = (p - self.min) * self.inv_cell;
        // `as u32` saturates (negative → 0) and maps NaN to 0.
        let q = |x: f32| (x as u32).min(self.grid - 1);
        [q(c.x), q(c.y), q(c.z)]
    }

    /// Bits of the direction-cell part of [`KeyBuilder::key`].
    pub fn dir_bits(&self) -> u32 {
        self.dir_bits
    }

    /// Bits of the origin part of [`KeyBuilder::key`] (three per axis of the grid).
    pub fn origin_bits(&self) -> u32 {
        self.origin_bits
    }

    /// The packed key: origin Morton code in the high bits, direction cell in the low bits
    /// ([`KeyBuilder::key_bits`] of them, at most 32).
    #[inline]
    pub fn key(&self, org: Vec3, dir: Vec3) -> u32 {
        (self.origin_cell(org) << self.dir_bits) | self.dir_cell(dir)
    }

    /// [`KeyBuilder::key`] of every ray of `rays` (its origin and direction by `ray`) into
    /// `keys`, the same values, eight rays at a time in lane loops the compiler vectorises (a
    /// renderer keys every ray it spawns; one at a time a key cost ~16 ns).
    pub fn keys_into<R>(&self, rays: &[R], keys: &mut [u32], ray: impl Fn(&R) -> (Vec3, Vec3)) {
        const L: usize = 8;
        let mut rays = rays.chunks_exact(L);
        let mut out = keys.chunks_exact_mut(L);
        for (rs, ks) in (&mut rays).zip(&mut out) {
            let mut o = [[0.0f32; L]; 3];
            let mut d = [[0.0f32; L]; 3];
            for (l, r) in rs.iter().enumerate() {
                let (a, b) = ray(r);
                for k in 0..3 {
                    o[k][l] = a[k];
                    d[k][l] = b[k];
                }
            }
            let k8 = self.keys8(&o, &d);
            ks.copy_from_slice(&k8);
        }
        for (r, k) in rays.remainder().iter().zip(out.into_remainder()) {
            let (a, b) = ray(r);
            *k = self.key(a, b);
        }
    }

    /// Eight keys from lane arrays of origins and directions (see [`KeyBuilder::keys_into`]):
    /// the scalar key's operations, lane by lane, so the same bits (the Morton code by bit
    /// spreading rather than [`morton3`]'s table, whose loads do not vectorise).
    #[inline]
    fn keys8(&self, o: &[[f32; 8]; 3], d: &[[f32; 8]; 3]) -> [u32; 8] {
        // Two lane loops, not one: fused, the compiler no longer vectorised it (measured).
        let mut org = [0u32; 8];
        for (l, g) in org.iter_mut().enumerate() {
            let q = |k: usize| {
                let c = (o[k][l] - self.min[k]) * self.inv_cell[k];
                part1by2(clamp_cell(c, self.grid - 1))
            };
            *g = q(0) | (q(1) << 1) | (q(2) << 2);
        }
        let mut dir = [0u32; 8];
        for (l, c) in dir.iter_mut().enumerate() {
            *c = self.dir_cell_xyz(d[0][l], d[1][l], d[2][l]);
        }
        std::array::from_fn(|l| (org[l] << self.dir_bits) | dir[l])
    }
}

/// All ones where `b`, else zero: a select without a branch.
#[inline(always)]
fn lane_mask(b: bool) -> u32 {
    0u32.wrapping_sub(u32::from(b))
}

/// Cell `x` truncated and clamped to `0..=hi`, NaN to 0: what `(x as u32).min(hi)` gives for
/// every float, with the clamp first so that the conversion can be a vector one.
#[inline(always)]
fn clamp_cell(x: f32, hi: u32) -> u32 {
    x.max(0.0).min(hi as f32) as i32 as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn given_knobs_replace_the_base_shape_and_merging_stays_below_the_maximum() {
        let b = ClusterParams::default();
        assert_eq!(b.with(None, None, None), b);
        let p = b.with(Some(20.0), None, Some(8));
        assert_eq!((p.angle_deg, p.cells, p.max_cluster), (20.0, b.cells, 8));
        assert_eq!(p.min_cluster, 8, "merge limit clamped to the maximum");
        assert!(b.validate().is_ok() && p.validate().is_ok());
        let q = ClusterParams::default().with(None, Some(3), None);
        assert_eq!((q.angle_deg, q.cells, q.max_cluster), (45.0, 3, 4096));
    }

    #[test]
    fn direction_cells_cover_epsilon() {
        let p = ClusterParams {
            angle_deg: 10.0,
            ..Default::default()
        };
        let kb = KeyBuilder::new(&p, &Aabb::EMPTY, 1000);
        assert_eq!(kb.dir_cells_per_face(), 9);
        // Two directions 1 degree apart share a cell most of the time; 30 degrees never.
        let a = Vec3::new(0.05, 0.1, 1.0).normalize();
        let rot = glam::Quat::from_rotation_y(30f32.to_radians());
        assert_ne!(kb.dir_cell(a), kb.dir_cell(rot * a));
        // Every cell index in range, including degenerate input.
        for d in [
            Vec3::X,
            -Vec3::X,
            Vec3::Y,
            -Vec3::Y,
            Vec3::Z,
            -Vec3::Z,
            Vec3::ZERO,
        ] {
            assert!(kb.dir_cell(d) < 6 * 81);
        }
        assert_eq!(kb.dir_cell(Vec3::NAN), 0);
    }

    /// The batched keys are the one-by-one keys, bit for bit, odd directions and origins
    /// outside the grid included.
    #[test]
    fn batched_keys_are_the_scalar_keys() {
        let special = [
            0.0f32,
            -0.0,
            1.0,
            -1.0,
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1e-30,
            0.5,
            -7.0,
            1e30,
        ];
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut rays = Vec::new();
        for &a in &special {
            for &b in &special {
                for &c in &special {
                    rays.push((Vec3::new(a, b, c), Vec3::new(c, a, b)));
                }
            }
        }
        for _ in 0..50_000 {
            let mut f = || (next() >> 40) as f32 / (1u64 << 24) as f32 * 14.0 - 2.0;
            let o = Vec3::new(f(), f(), f());
            let d = Vec3::new(f(), f(), f());
            rays.push((o, d));
            rays.push((o, Vec3::new(d.x, d.x, -d.x)));
        }
        let bounds = Aabb {
            min: Vec3::ZERO,
            max: Vec3::splat(10.0),
        };
        for (angle, cells) in [(45.0, 8), (10.0, 16), (3.0, 64), (90.0, 1), (1.0, 0)] {
            let p = ClusterParams {
                angle_deg: angle,
                cells,
                ..Default::default()
            };
            let kb = KeyBuilder::new(&p, &bounds, 1 << 20);
            let mut got = vec![0; rays.len()];
            kb.keys_into(&rays, &mut got, |&(o, d)| (o, d));
            for (i, &(o, d)) in rays.iter().enumerate() {
                assert_eq!(
                    got[i],
                    kb.key(o, d),
                    "angle {angle} cells {cells}: {o:?} {d:?}"
                );
            }
        }
    }

    #[test]
    fn morton_interleaves() {
        assert_eq!(morton3(1, 0, 0), 1);
        assert_eq!(morton3(0, 1, 0), 2);
        assert_eq!(morton3(0, 0, 1), 4);
        assert_eq!(morton3(1023, 1023, 1023), (1 << 30) - 1);
    }
}
