//! One pass's caustic photon map: the photons that reached a non-specular surface through
//! one or more specular (mirror, glass) bounces, in a hash grid of cells twice the search
//! radius wide, and the density estimate a camera path's vertex reads from it.
//!
//! The grid is built from the deposits sorted by (photon, bounce) and then counted into
//! buckets, so its layout, and the order in which a lookup adds photons up, depend only on the
//! photons themselves, never on the order they were traced in: every ray order and thread
//! count gives the same bits.

use glam::Vec3;
use rayon::prelude::*;

/// A photon stored where it landed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deposit {
    /// Where it landed.
    pub p: Vec3,
    /// Unit direction back towards where it came from (the `wi` of a lookup).
    pub wi: Vec3,
    /// Its flux (already divided by the pass's photon count).
    pub power: Vec3,
    /// Geometric normal of the surface, on the side the photon arrived from.
    pub n: Vec3,
    /// The photon's number in its pass.
    pub photon: u32,
    /// Specular bounces between the emitter and here (at least 1).
    pub bounces: u32,
}

/// Deposits closer than this in normal (cosine) are on another surface: a lookup skips them,
/// so light does not leak round corners or through thin walls.
const SAME_SURFACE_COS: f32 = 0.5;

/// The photons of one pass in a hash grid.
#[derive(Clone, Debug, Default)]
pub struct PhotonMap {
    radius: f32,
    /// `1 / (2 radius)`: grid cells are as wide as a lookup's disc.
    inv_cell: f32,
    /// `deposits[starts[b]..starts[b + 1]]` are the photons hashed to bucket `b`.
    starts: Vec<u32>,
    deposits: Vec<Deposit>,
}

#[inline]
fn cell_of(p: Vec3, inv_cell: f32) -> [i32; 3] {
    let c = (p * inv_cell).floor();
    // Saturating float-to-int casts: a far point lands in an edge cell, never UB.
    [c.x as i32, c.y as i32, c.z as i32]
}

#[inline]
fn bucket_of(c: [i32; 3], mask: usize) -> usize {
    let h = (c[0] as u32).wrapping_mul(73_856_093)
        ^ (c[1] as u32).wrapping_mul(19_349_663)
        ^ (c[2] as u32).wrapping_mul(83_492_791);
    h as usize & mask
}

impl PhotonMap {
    /// The map of `deposits` for lookups of `radius` (> 0).
    pub fn build(mut deposits: Vec<Deposit>, radius: f32) -> PhotonMap {
        // (photon, bounce) is unique: this sort fixes the order whatever the trace order was.
        deposits.par_sort_unstable_by_key(|d| (d.photon, d.bounces));
        let inv_cell = 0.5 / radius;
        let buckets = deposits.len().next_power_of_two().max(1);
        let mask = buckets - 1;
        let bucket: Vec<u32> = deposits
            .par_iter()
            .map(|d| bucket_of(cell_of(d.p, inv_cell), mask) as u32)
            .collect();
        let mut starts = vec![0u32; buckets + 1];
        for &b in &bucket {
            starts[b as usize + 1] += 1;
        }
        for i in 0..buckets {
            starts[i + 1] += starts[i];
        }
        // A stable counting sort: within a bucket the photons stay in (photon, bounce) order.
        let mut next = starts.clone();
        let mut sorted = vec![
            Deposit {
                p: Vec3::ZERO,
                wi: Vec3::ZERO,
                power: Vec3::ZERO,
                n: Vec3::ZERO,
                photon: 0,
                bounces: 0,
            };
            deposits.len()
        ];
        for (d, &b) in deposits.iter().zip(&bucket) {
            let slot = &mut next[b as usize];
            sorted[*slot as usize] = *d;
            *slot += 1;
        }
        PhotonMap {
            radius,
            inv_cell,
            starts,
            deposits: sorted,
        }
    }

    /// The lookup radius.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// Photons stored.
    pub fn len(&self) -> usize {
        self.deposits.len()
    }

    /// True if no photon landed.
    pub fn is_empty(&self) -> bool {
        self.deposits.is_empty()
    }

    /// Bytes the map holds.
    pub fn bytes(&self) -> usize {
        self.deposits.len() * std::mem::size_of::<Deposit>() + self.starts.len() * 4
    }

    /// The density estimate of reflected caustic radiance at `p` on a surface of geometric
    /// normal `ng` (turned to the viewer): the sum of `f(wi) * power` over the photons within
    /// the radius that arrived on the viewer's side after at most `max_bounces` specular
    /// bounces, divided by the disc's area. `f` is the BSDF without the cosine.
    #[inline]
    pub fn estimate(&self, p: Vec3, ng: Vec3, max_bounces: u32, f: impl Fn(Vec3) -> Vec3) -> Vec3 {
        if self.deposits.is_empty() {
            return Vec3::ZERO;
        }
        let r = self.radius;
        let lo = cell_of(p - Vec3::splat(r), self.inv_cell);
        let hi = cell_of(p + Vec3::splat(r), self.inv_cell);
        let mask = self.starts.len() - 2;
        // At most 2 cells per axis (cells are 2r wide); two cells may share a bucket, which
        // must then be read once.
        let mut seen = [usize::MAX; 8];
        let mut count = 0;
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    let b = bucket_of([x, y, z], mask);
                    if count < seen.len() && !seen[..count].contains(&b) {
                        seen[count] = b;
                        count += 1;
                    }
                }
            }
        }
        let seen = &mut seen[..count];
        seen.sort_unstable(); // a fixed summation order
        let r2 = r * r;
        let mut sum = Vec3::ZERO;
        for &b in seen.iter() {
            let (s, e) = (self.starts[b] as usize, self.starts[b + 1] as usize);
            for d in &self.deposits[s..e] {
                if d.bounces <= max_bounces
                    && (d.p - p).length_squared() <= r2
                    && d.n.dot(ng) > SAME_SURFACE_COS
                {
                    sum += f(d.wi) * d.power;
                }
            }
        }
        sum / (std::f32::consts::PI * r2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deposit(p: Vec3, photon: u32) -> Deposit {
        Deposit {
            p,
            wi: Vec3::Z,
            power: Vec3::ONE,
            n: Vec3::Z,
            photon,
            bounces: 1,
        }
    }

    /// Brute force over every deposit, against the grid, at points near cell corners too.
    #[test]
    fn lookups_find_exactly_the_photons_within_the_radius_once() {
        let mut deps = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        for i in 0..5000 {
            deps.push(deposit(Vec3::new(rnd(), rnd(), 0.01 * rnd()), i));
        }
        let r = 0.05;
        let map = PhotonMap::build(deps.clone(), r);
        assert_eq!(map.len(), 5000);
        for q in 0..300 {
            let p = if q % 3 == 0 {
                Vec3::new(0.1 * (q % 10) as f32, 0.1 * (q / 10 % 10) as f32, 0.0)
            } else {
                Vec3::new(rnd(), rnd(), 0.0)
            };
            let brute = deps
                .iter()
                .filter(|d| (d.p - p).length_squared() <= r * r)
                .count() as f32;
            let got = map.estimate(p, Vec3::Z, 1, |_| Vec3::ONE).x * std::f32::consts::PI * r * r;
            assert!(
                (got - brute).abs() < 1e-2 * brute.max(1.0),
                "{got} vs {brute} at {p}"
            );
        }
    }

    #[test]
    fn photons_on_another_surface_or_after_too_many_bounces_are_skipped() {
        let mut a = deposit(Vec3::ZERO, 0);
        a.n = -Vec3::Z;
        let mut b = deposit(Vec3::ZERO, 1);
        b.bounces = 3;
        let map = PhotonMap::build(vec![a, b], 0.1);
        assert_eq!(
            map.estimate(Vec3::ZERO, Vec3::Z, 2, |_| Vec3::ONE),
            Vec3::ZERO
        );
        assert!(map.estimate(Vec3::ZERO, Vec3::Z, 3, |_| Vec3::ONE).x > 0.0);
    }

    #[test]
    fn the_layout_does_not_depend_on_the_order_photons_arrive_in() {
        let deps: Vec<Deposit> = (0..100)
            .map(|i| deposit(Vec3::new(i as f32 * 0.013, 0.0, 0.0), i))
            .collect();
        let mut rev = deps.clone();
        rev.reverse();
        let (a, b) = (PhotonMap::build(deps, 0.02), PhotonMap::build(rev, 0.02));
        assert_eq!(a.deposits, b.deposits);
        assert_eq!(a.starts, b.starts);
    }
}
