//! A conservative box test for a whole set of rays at once.
//!
//! The rays of a cluster share a direction cell and an origin cell, so one interval "ray"
//! (origins in a box, each inverse direction component in an interval of one sign) bounds
//! them all. A child box that this interval ray misses is missed by every ray of the set, and
//! the cluster walk skips it without a per-ray test. The bound is exact in floating point,
//! not only in real arithmetic: rounding to nearest is monotone, so the interval ends, formed
//! with the same operations as the per-ray slab test, bracket every ray's rounded values.

use super::simd::Simd;
use super::{lanes, Node, RayBox, ARITY, SLACK};
use glam::Vec4;

/// The interval ray bounding a set of rays.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Frustum {
    org_min: [f32; 3],
    org_max: [f32; 3],
    /// Per axis, the smallest and largest inverse direction component (all of one sign).
    inv_lo: [f32; 3],
    inv_hi: [f32; 3],
    neg: [bool; 3],
    tnear: f32,
    tfar: f32,
}

impl Frustum {
    /// The interval ray of `rays` (`(ray, tfar)` pairs), or `None` when it would not cull
    /// safely: an empty set, directions of both signs on an axis, an infinite direction
    /// component, or a non-finite origin, `1/dir` or `tnear`.
    pub fn of<'a>(rays: impl Iterator<Item = (&'a RayBox, f32)>) -> Option<Frustum> {
        let mut f = Frustum {
            org_min: [f32::INFINITY; 3],
            org_max: [f32::NEG_INFINITY; 3],
            inv_lo: [f32::INFINITY; 3],
            inv_hi: [f32::NEG_INFINITY; 3],
            neg: [false; 3],
            tnear: f32::INFINITY,
            tfar: f32::NEG_INFINITY,
        };
        let mut first = true;
        for (r, tfar) in rays {
            for a in 0..3 {
                if first {
                    f.neg[a] = r.neg[a];
                } else if f.neg[a] != r.neg[a] {
                    return None;
                }
                f.org_min[a] = f.org_min[a].min(r.org[a]);
                f.org_max[a] = f.org_max[a].max(r.org[a]);
                f.inv_lo[a] = f.inv_lo[a].min(r.inv[a]);
                f.inv_hi[a] = f.inv_hi[a].max(r.inv[a]);
            }
            f.tnear = f.tnear.min(r.tnear);
            f.tfar = f.tfar.max(tfar);
            first = false;
        }
        let finite = |v: &[f32; 3]| v.iter().all(|x| x.is_finite());
        // A zero 1/dir (an infinite direction component) could meet an infinite difference
        // and make a NaN corner product, which min/max would not order conservatively.
        let nonzero = |v: &[f32; 3]| v.iter().all(|&x| x != 0.0);
        let ok = !first
            && finite(&f.org_min)
            && finite(&f.org_max)
            && finite(&f.inv_lo)
            && finite(&f.inv_hi)
            && nonzero(&f.inv_lo)
            && nonzero(&f.inv_hi)
            && f.tnear.is_finite()
            && !f.tfar.is_nan();
        ok.then_some(f)
    }

    /// Mask of the non-empty children of `n` that some ray of the set may enter (a child
    /// outside the mask is entered by none).
    #[inline(always)]
    pub fn children<S: Simd>(&self, s: S, n: &Node) -> u32 {
        let planes = [
            (&n.min_x, &n.max_x),
            (&n.min_y, &n.max_y),
            (&n.min_z, &n.max_z),
        ];
        let mut mask = 0;
        for h in 0..ARITY / 4 {
            let mut t0 = Vec4::splat(self.tnear);
            let mut t1 = Vec4::INFINITY;
            for a in [2, 1, 0] {
                let (lo, hi) = planes[a];
                let (near, far) = if self.neg[a] {
                    (lanes(hi, h), lanes(lo, h))
                } else {
                    (lanes(lo, h), lanes(hi, h))
                };
                let (omin, omax) = (Vec4::splat(self.org_min[a]), Vec4::splat(self.org_max[a]));
                let (ilo, ihi) = (Vec4::splat(self.inv_lo[a]), Vec4::splat(self.inv_hi[a]));
                // Every ray's (plane - org) lies in [plane - omax, plane - omin], and its
                // product with 1/dir lies between the corner products.
                let (dn0, dn1) = (near - omax, near - omin);
                let (df0, df1) = (far - omax, far - omin);
                let near_lo = (dn0 * ilo).min(dn0 * ihi).min((dn1 * ilo).min(dn1 * ihi));
                let far_hi = (df0 * ilo).max(df0 * ihi).max((df1 * ilo).max(df1 * ihi));
                t0 = near_lo.max(t0);
                t1 = far_hi.min(t1);
            }
            let t1 = (t1 * Vec4::splat(SLACK)).min(Vec4::splat(self.tfar));
            mask |= t0.cmple(t1).bitmask() << (4 * h);
        }
        mask & n.full_mask(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::simd::{dispatch, Isa, Kernel, Selected};
    use crate::bvh::single::node_distances;
    use crate::bvh::test_rng::Lcg;

    /// Every child a ray of the set enters (by the per-ray slab test the traversals use) is
    /// in the frustum's mask, over many random sets, including boxes touching the origins
    /// and rays nearly parallel to a slab.
    #[test]
    fn frustum_never_culls_a_child_some_ray_enters() {
        for isa in Isa::all_available() {
            let (entered, culled) = dispatch(Selected::new(isa).expect("available"), Cases);
            // The test means something: rays do enter children, and the frustum does cull.
            assert!(entered > 1000 && culled > 1000, "{isa}: {entered} {culled}");
        }
    }

    /// The cases of [`frustum_never_culls_a_child_some_ray_enters`] on one instruction set:
    /// returns the children entered and culled.
    struct Cases;

    impl Kernel for Cases {
        type Output = (u32, u32);
        fn run<S: Simd>(self, s: S) -> (u32, u32) {
            cases(s)
        }
    }

    fn cases<S: Simd>(s: S) -> (u32, u32) {
        let mut g = Lcg(7);
        let (mut entered, mut culled) = (0, 0);
        for case in 0..3000 {
            let spread = if case % 3 == 0 { 1e-3 } else { 0.3 };
            let c = [g.r(-1.0, 1.0), g.r(-1.0, 1.0), g.r(-1.0, 1.0)];
            let sign = [g.f() < 0.5, g.f() < 0.5, g.f() < 0.5];
            let rays: Vec<(RayBox, f32)> = (0..16)
                .map(|k| {
                    let o = [0, 1, 2].map(|a| c[a] + g.r(-spread, spread));
                    let d = [0, 1, 2].map(|a| {
                        // One axis sometimes nearly parallel (huge 1/dir).
                        let m = if k % 5 == 0 && a == 1 {
                            1e-6
                        } else {
                            g.r(0.05, 1.0)
                        };
                        if sign[a] {
                            -m
                        } else {
                            m
                        }
                    });
                    (RayBox::new(o, d, 0.0, S::FAST_FMA), g.r(0.5, 10.0))
                })
                .collect();
            // As the cluster walk builds it: on the bound the box tests compare against.
            let f = Frustum::of(rays.iter().map(|(r, t)| (r, crate::bvh::cull_bound(*t))))
                .expect("one octant");
            let mut n = Node::EMPTY;
            for i in 0..ARITY {
                let lo = [0, 1, 2].map(|a| c[a] + g.r(-1.5, 1.0));
                let ext = [0, 1, 2].map(|_| g.r(0.0, 1.0));
                n.min_x[i] = lo[0];
                n.min_y[i] = lo[1];
                n.min_z[i] = lo[2];
                n.max_x[i] = lo[0] + ext[0];
                n.max_y[i] = lo[1] + ext[1];
                n.max_z[i] = lo[2] + ext[2];
                n.child[i] = i as u32 + 1;
            }
            let live = f.children(s, &n);
            let mut any = 0;
            for (r, t) in &rays {
                any |= node_distances(s, &n, r, crate::bvh::cull_bound(*t)).1;
            }
            assert_eq!(any & !live, 0, "case {case}: culled a child a ray enters");
            entered += any.count_ones();
            culled += (!live & 0xff).count_ones();
        }
        (entered, culled)
    }

    #[test]
    fn mixed_signs_or_nothing_give_no_frustum() {
        let a = RayBox::new([0.0; 3], [1.0, 1.0, 1.0], 0.0, true);
        let b = RayBox::new([0.0; 3], [1.0, -1.0, 1.0], 0.0, true);
        assert!(Frustum::of([(&a, 1.0), (&b, 1.0)].into_iter()).is_none());
        assert!(Frustum::of(std::iter::empty()).is_none());
        let z = RayBox::new([0.0; 3], [0.0, 1.0, 1.0], 0.0, true); // 1/0 = inf
        assert!(Frustum::of([(&z, 1.0)].into_iter()).is_none());
        let i = RayBox::new([0.0; 3], [f32::INFINITY, 1.0, 1.0], 0.0, true); // 1/inf = 0
        assert!(Frustum::of([(&i, 1.0)].into_iter()).is_none());
    }
}
