//! The literature's other ray-sorting keys, as 32-bit keys for the one ordering engine
//! ([`super::StreamOrder`]), so every ordering is sorted, cut into clusters and charged the same
//! way as the paper's.
//!
//! All keys quantise with the paper's grids ([`KeyBuilder`]: the origin grid of
//! [`ClusterParams::cells`] cells per axis over the scene bounds and the cube-map direction
//! cells of epsilon degrees), so at the same knobs they differ in *what* they group by, not in
//! how finely.

use super::key::{morton3, ClusterParams, KeyBuilder};
use crate::scene::Aabb;
use glam::Vec3;

/// What a key groups rays by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyKind {
    /// The paper's key: origin cell (Morton) high, direction cell low.
    Paper,
    /// Direction octant (the signs of the three components) high, origin Morton code low.
    OctantMorton,
    /// The origin's Morton code alone.
    Morton,
    /// The direction cell alone.
    Direction,
    /// The paper's key with the origin cells numbered along a Hilbert curve instead.
    Hilbert,
    /// Origin and estimated termination point, their cells' bits interleaved into one
    /// six-dimensional Morton code (the termination-point key).
    TwoPoint,
    /// Ray classes: origin cell, then octant, then direction cell, so every class lies in one
    /// octant (the BVH's entry-node cache needs one sign per axis for its shaft test).
    RayClass,
}

/// Builds keys of one [`KeyKind`] for one stream.
#[derive(Clone, Copy, Debug)]
pub struct Keys {
    kind: KeyKind,
    kb: KeyBuilder,
    /// The two-point key's grid (at most 32 cells per axis: 6 x 5 bits).
    kb2: KeyBuilder,
    axis_bits2: u32,
}

/// Bits per axis of a grid of `g` cells.
fn axis_bits(g: u32) -> u32 {
    32 - g.saturating_sub(1).leading_zeros()
}

impl Keys {
    /// Keys of `kind` for a stream of `rays` rays over `bounds`, with the paper's knobs
    /// `params`. The origin grid is coarsened (as [`KeyBuilder::new`] does) when the key would
    /// need more than 32 bits.
    pub fn new(kind: KeyKind, params: &ClusterParams, bounds: &Aabb, rays: usize) -> Keys {
        let mut kb = KeyBuilder::new(params, bounds, rays);
        // Ray classes have 3 octant bits more than the paper's key: shrink the grid until they
        // fit. (The octant-Morton key always fits: the direction cells take at least 3 bits.)
        let extra = if kind == KeyKind::RayClass { 3 } else { 0 };
        while kb.key_bits() + extra > 32 && kb.grid() > 1 {
            let p = ClusterParams {
                cells: (1 << (axis_bits(kb.grid()) - 1)).max(1),
                ..*params
            };
            kb = KeyBuilder::new(&p, bounds, rays);
        }
        let g2 = kb.grid().min(32);
        let kb2 = KeyBuilder::new(
            &ClusterParams {
                cells: g2,
                ..*params
            },
            bounds,
            rays,
        );
        Keys {
            kind,
            kb,
            kb2,
            axis_bits2: axis_bits(kb2.grid()),
        }
    }

    /// What the keys group by.
    pub fn kind(&self) -> KeyKind {
        self.kind
    }

    /// The paper's key builder these keys quantise with.
    pub fn builder(&self) -> &KeyBuilder {
        &self.kb
    }

    /// Significant bits of the keys (at most 32).
    pub fn key_bits(&self) -> u32 {
        let kb = &self.kb;
        match self.kind {
            KeyKind::Paper | KeyKind::Hilbert => kb.key_bits(),
            KeyKind::OctantMorton => 3 + kb.origin_bits(),
            KeyKind::Morton => kb.origin_bits(),
            KeyKind::Direction => kb.dir_bits(),
            KeyKind::TwoPoint => 6 * self.axis_bits2,
            KeyKind::RayClass => kb.key_bits() + 3,
        }
    }

    /// True if [`Keys::key`] reads its `end` argument.
    pub fn needs_end(&self) -> bool {
        self.kind == KeyKind::TwoPoint
    }

    /// The key of a ray from `org` along `dir`; `end` is its estimated termination point
    /// ([`termination_point`]), read by the two-point key only.
    #[inline]
    pub fn key(&self, org: Vec3, dir: Vec3, end: Vec3) -> u32 {
        let kb = &self.kb;
        match self.kind {
            KeyKind::Paper => kb.key(org, dir),
            KeyKind::OctantMorton => (octant(dir) << kb.origin_bits()) | kb.origin_cell(org),
            KeyKind::Morton => kb.origin_cell(org),
            KeyKind::Direction => kb.dir_cell(dir),
            KeyKind::Hilbert => {
                let [x, y, z] = kb.origin_cell_coords(org);
                let h = hilbert3([x, y, z], kb.origin_bits() / 3);
                (h << kb.dir_bits()) | kb.dir_cell(dir)
            }
            KeyKind::TwoPoint => morton6(
                self.kb2.origin_cell_coords(org),
                self.kb2.origin_cell_coords(end),
                self.axis_bits2,
            ),
            KeyKind::RayClass => {
                let class = (kb.origin_cell(org) << 3) | octant(dir);
                (class << kb.dir_bits()) | kb.dir_cell(dir)
            }
        }
    }
}

/// The direction octant: bit 0 = x negative, bit 1 = y, bit 2 = z (a `-0.0` counts as negative,
/// as the BVH's slab test's sign of `1 / dir` does).
#[inline]
pub fn octant(d: Vec3) -> u32 {
    u32::from(d.x.is_sign_negative())
        | u32::from(d.y.is_sign_negative()) << 1
        | u32::from(d.z.is_sign_negative()) << 2
}

/// One step of Skilling's transform at bit `q` (a power of two) for axis `i`: inverts the low
/// bits of `x[0]` where `x[i]` has bit `q`, else exchanges them between `x[0]` and `x[i]`. Its
/// own inverse: [`hilbert3`] and the tests' inverse run it in opposite orders.
#[inline]
fn hilbert_exchange(x: &mut [u32; 3], i: usize, q: u32) {
    let p = q - 1;
    if x[i] & q != 0 {
        x[0] ^= p;
    } else {
        let t = (x[0] ^ x[i]) & p;
        x[0] ^= t;
        x[i] ^= t;
    }
}

/// Index of cell `c` (each coordinate below `2^bits`, `bits` at most 10) along the 3D Hilbert
/// curve over the `2^bits`-cube (Skilling's transpose algorithm): consecutive indices are
/// face-adjacent cells, which a Morton curve's jumps are not.
pub fn hilbert3(c: [u32; 3], bits: u32) -> u32 {
    if bits == 0 {
        return 0;
    }
    let mut x = c.map(|v| v & ((1 << bits) - 1));
    let m = 1u32 << (bits - 1);
    // Inverse undo.
    let mut q = m;
    while q > 1 {
        for i in 0..3 {
            hilbert_exchange(&mut x, i, q);
        }
        q >>= 1;
    }
    // Gray encode.
    x[1] ^= x[0];
    x[2] ^= x[1];
    let mut t = 0;
    let mut q = m;
    while q > 1 {
        if x[2] & q != 0 {
            t ^= q - 1;
        }
        q >>= 1;
    }
    for v in &mut x {
        *v ^= t;
    }
    // The transposed form, bit-interleaved (x[0] most significant).
    let mut h = 0;
    for j in (0..bits).rev() {
        for v in x {
            h = (h << 1) | ((v >> j) & 1);
        }
    }
    h
}

/// The six coordinates of two cells (`bits` per coordinate, at most 5) interleaved into one
/// Morton code: bit `j` of coordinate `d` (origin x, y, z, then end x, y, z) lands at
/// `6 j + d`.
pub fn morton6(a: [u32; 3], b: [u32; 3], bits: u32) -> u32 {
    let c = [a[0], a[1], a[2], b[0], b[1], b[2]];
    let mut k = 0;
    for j in 0..bits.min(5) {
        for (d, v) in c.iter().enumerate() {
            k |= ((v >> j) & 1) << (6 * j + d as u32);
        }
    }
    k
}

/// A 3D Morton code of a cell (re-exported for the orderings' documentation and tests).
pub fn morton(c: [u32; 3]) -> u32 {
    morton3(c[0], c[1], c[2])
}

/// Where a ray is estimated to end, for the two-point key:
/// - a shadow ray ends where it is aimed: `org + tfar * dir` (the light sample), or where it
///   leaves `bounds` when `tfar` is infinite (the sun);
/// - a closest-hit ray is assumed to travel as far as its path's previous segment
///   (`prev_len`, world units: the previous depth's hit distance), clipped to `tfar` and to
///   where it leaves `bounds`; without `prev_len` (NaN) it is taken to the bounds' exit.
pub fn termination_point(
    org: Vec3,
    dir: Vec3,
    tfar: f32,
    prev_len: f32,
    shadow: bool,
    bounds: &Aabb,
) -> Vec3 {
    let len = dir.length();
    if !(len > 0.0 && len.is_finite()) {
        return org;
    }
    let d = dir / len;
    let exit = box_exit(org, d, bounds);
    let reach = tfar * len;
    let t = if shadow {
        if reach.is_finite() {
            reach
        } else {
            exit
        }
    } else if prev_len.is_finite() {
        prev_len.min(reach).min(exit)
    } else {
        exit.min(reach)
    };
    org + d * t.max(0.0)
}

/// Distance along the unit direction `d` from `org` to where it leaves `b` (0 if it never is
/// inside going forward, or the box is empty).
fn box_exit(org: Vec3, d: Vec3, b: &Aabb) -> f32 {
    if b.is_empty() {
        return 0.0;
    }
    let mut t = f32::INFINITY;
    for a in 0..3 {
        let (o, v) = (org[a], d[a]);
        let plane = if v > 0.0 {
            b.max[a]
        } else if v < 0.0 {
            b.min[a]
        } else {
            continue;
        };
        t = t.min((plane - o) / v);
    }
    if t.is_finite() {
        t.max(0.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cell of Hilbert index `h` (the inverse of [`hilbert3`]), for the tests.
    fn hilbert3_inverse(h: u32, bits: u32) -> [u32; 3] {
        let mut x = [0u32; 3];
        for j in 0..bits {
            for (i, v) in x.iter_mut().enumerate() {
                let bit = (h >> (3 * j + (2 - i as u32))) & 1;
                *v |= bit << j;
            }
        }
        let n = 2u32 << (bits - 1);
        let t = x[2] >> 1;
        x[2] ^= x[1];
        x[1] ^= x[0];
        x[0] ^= t;
        let mut q = 2;
        while q != n {
            for i in (0..3).rev() {
                hilbert_exchange(&mut x, i, q);
            }
            q <<= 1;
        }
        x
    }

    #[test]
    fn hilbert_is_a_face_adjacent_bijection() {
        for bits in 1..=4u32 {
            let n = 1u32 << (3 * bits);
            let mut seen = vec![false; n as usize];
            let mut prev: Option<[u32; 3]> = None;
            for h in 0..n {
                let c = hilbert3_inverse(h, bits);
                assert_eq!(hilbert3(c, bits), h, "bits {bits}, index {h}");
                let lin = (c[0] | c[1] << bits | c[2] << (2 * bits)) as usize;
                assert!(!seen[lin], "cell {c:?} twice");
                seen[lin] = true;
                if let Some(p) = prev {
                    let dist: u32 = (0..3).map(|a| p[a].abs_diff(c[a])).sum();
                    assert_eq!(dist, 1, "bits {bits}: {p:?} -> {c:?}");
                }
                prev = Some(c);
            }
        }
        // Morton, by contrast, jumps.
        assert_eq!(morton([1, 1, 1]), 7);
        assert_eq!(morton([2, 0, 0]), 8);
    }

    #[test]
    fn morton6_interleaves_origin_and_end() {
        assert_eq!(morton6([1, 0, 0], [0, 0, 0], 5), 1);
        assert_eq!(morton6([0, 0, 0], [0, 0, 1], 5), 1 << 5);
        assert_eq!(morton6([2, 0, 0], [0, 0, 0], 5), 1 << 6);
        assert_eq!(morton6([31; 3], [31; 3], 5), (1 << 30) - 1);
    }

    #[test]
    fn every_key_fits_its_bits_and_classes_keep_one_octant() {
        let bounds = Aabb {
            min: Vec3::ZERO,
            max: Vec3::splat(4.0),
        };
        let kinds = [
            KeyKind::Paper,
            KeyKind::OctantMorton,
            KeyKind::Morton,
            KeyKind::Direction,
            KeyKind::Hilbert,
            KeyKind::TwoPoint,
            KeyKind::RayClass,
        ];
        for cells in [0, 2, 8, 128, 1024] {
            for angle in [2.0, 10.0, 45.0, 90.0] {
                let p = ClusterParams {
                    angle_deg: angle,
                    cells,
                    ..Default::default()
                };
                for kind in kinds {
                    let k = Keys::new(kind, &p, &bounds, 1 << 20);
                    let bits = k.key_bits();
                    assert!(bits <= 32, "{kind:?} cells {cells} angle {angle}: {bits}");
                    for i in 0..500 {
                        let f = i as f32;
                        let o = Vec3::new((f * 0.37).fract(), (f * 0.71).fract(), 0.5) * 4.0;
                        let d = Vec3::new((f * 1.3).sin(), (f * 0.7).cos(), -0.3 + 0.001 * f);
                        let key = k.key(o, d, o + d);
                        assert!(bits == 32 || key >> bits == 0, "{kind:?}: {key:x} / {bits}");
                        if kind == KeyKind::RayClass {
                            let shift = k.builder().dir_bits();
                            assert_eq!((key >> shift) & 7, octant(d));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn termination_points_follow_the_stream_kind() {
        let b = Aabb {
            min: Vec3::ZERO,
            max: Vec3::splat(10.0),
        };
        let o = Vec3::new(1.0, 1.0, 1.0);
        let d = Vec3::new(0.0, 0.0, 2.0); // unnormalised: t is in units of |d| = 2
                                          // Shadow ray aimed 3 units of t away: the light point.
        let p = termination_point(o, d, 3.0, f32::NAN, true, &b);
        assert!((p - Vec3::new(1.0, 1.0, 7.0)).length() < 1e-5);
        // Sun ray: where it leaves the box.
        let p = termination_point(o, d, f32::INFINITY, 5.0, true, &b);
        assert!((p - Vec3::new(1.0, 1.0, 10.0)).length() < 1e-5);
        // Bounce ray: the previous segment's length (world units).
        let p = termination_point(o, d, f32::INFINITY, 4.0, false, &b);
        assert!((p - Vec3::new(1.0, 1.0, 5.0)).length() < 1e-5);
        // Without it, the box exit; never beyond it.
        let p = termination_point(o, d, f32::INFINITY, f32::NAN, false, &b);
        assert!((p - Vec3::new(1.0, 1.0, 10.0)).length() < 1e-5);
        let p = termination_point(o, d, f32::INFINITY, 1e9, false, &b);
        assert!((p - Vec3::new(1.0, 1.0, 10.0)).length() < 1e-5);
        assert_eq!(
            termination_point(o, Vec3::ZERO, 1.0, 1.0, false, &b),
            o,
            "degenerate direction"
        );
    }
}
