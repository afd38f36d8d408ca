//! The GGX (Trowbridge-Reitz) microfacet distribution, isotropic, in a local frame whose +z is
//! the shading normal: its normal distribution `D`, Smith's masking (`G1`, and `G2`
//! height-correlated), and sampling of the normals visible from a direction (Heitz 2018), whose
//! pdf is `G1(wo) D(h) max(0, wo.h) / wo.z`.

use glam::Vec3;
use std::f32::consts::PI;

/// Smallest GGX alpha used: below it the lobe is a mirror that `f32` cannot resolve (`D` at
/// its peak is `1 / (pi alpha^2)`).
pub const MIN_ALPHA: f32 = 1.0e-3;

/// GGX alpha of perceptual roughness `r` (glTF's and Disney's mapping: `r^2`).
#[inline]
pub fn alpha_of_roughness(r: f32) -> f32 {
    (r * r).max(MIN_ALPHA)
}

/// The normal distribution at half vector `h` (local, unit).
#[inline]
pub fn d(h: Vec3, alpha: f32) -> f32 {
    if h.z <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let c2 = h.z * h.z;
    let k = c2 * (a2 - 1.0) + 1.0;
    a2 / (PI * k * k)
}

/// Smith's Lambda for direction `w` (local, unit).
#[inline]
pub fn lambda(w: Vec3, alpha: f32) -> f32 {
    let c2 = w.z * w.z;
    if c2 <= 0.0 {
        return f32::INFINITY;
    }
    let tan2 = ((1.0 - c2) / c2).max(0.0);
    0.5 * ((1.0 + alpha * alpha * tan2).sqrt() - 1.0)
}

/// Smith's masking of one direction.
#[inline]
pub fn g1(w: Vec3, alpha: f32) -> f32 {
    1.0 / (1.0 + lambda(w, alpha))
}

/// Height-correlated masking-shadowing of the pair (Heitz 2014, eq. 99).
#[inline]
pub fn g2(wo: Vec3, wi: Vec3, alpha: f32) -> f32 {
    1.0 / (1.0 + lambda(wo, alpha) + lambda(wi, alpha))
}

/// A microfacet normal visible from `wo` (local, `wo.z > 0`), from two uniform numbers.
pub fn sample_visible_normal(wo: Vec3, alpha: f32, u1: f32, u2: f32) -> Vec3 {
    // Stretch the view so the distribution becomes the unit hemisphere's.
    let v = Vec3::new(alpha * wo.x, alpha * wo.y, wo.z).normalize();
    let len2 = v.x * v.x + v.y * v.y;
    let t1 = if len2 > 0.0 {
        Vec3::new(-v.y, v.x, 0.0) / len2.sqrt()
    } else {
        Vec3::X
    };
    let t2 = v.cross(t1);
    // A uniform point on the disc, its lower half squeezed onto the part the view sees.
    let r = u1.sqrt();
    let phi = 2.0 * PI * u2;
    let p1 = r * phi.cos();
    let mut p2 = r * phi.sin();
    let s = 0.5 * (1.0 + v.z);
    p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
    let n = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * v;
    // Unstretch.
    Vec3::new(alpha * n.x, alpha * n.y, n.z.max(1.0e-7)).normalize()
}

/// The solid-angle pdf of `wi = reflect(wo, h)` when `h` is drawn by
/// [`sample_visible_normal`]: `G1(wo) D(h) / (4 wo.z)`.
#[inline]
pub fn reflection_pdf(wo: Vec3, h: Vec3, alpha: f32) -> f32 {
    if wo.z <= 0.0 {
        return 0.0;
    }
    g1(wo, alpha) * d(h, alpha) / (4.0 * wo.z)
}

/// Integrals over the hemisphere for the tests of this module and of the BSDFs.
#[cfg(test)]
pub(crate) mod test_util {
    use glam::{DVec4, Vec3, Vec4};
    use std::f32::consts::PI;

    /// The integral of `f` over the upper hemisphere (+z), by the midpoint rule in (t, phi)
    /// with cos theta = 1 - t^2 (nodes close together near the pole, where sharp lobes are):
    /// d(omega) = 2 t dt d(phi). `n` x `n` nodes; four integrands at once.
    pub fn hemisphere(n: usize, f: impl Fn(Vec3) -> Vec4) -> Vec4 {
        let mut s = DVec4::ZERO;
        for i in 0..n {
            let t = (i as f32 + 0.5) / n as f32;
            let c = 1.0 - t * t;
            let st = (1.0 - c * c).max(0.0).sqrt();
            for j in 0..n {
                let phi = 2.0 * PI * (j as f32 + 0.5) / n as f32;
                let w = Vec3::new(st * phi.cos(), st * phi.sin(), c);
                s += (f(w) * (2.0 * t)).as_dvec4();
            }
        }
        (s * (2.0 * std::f64::consts::PI / (n * n) as f64)).as_vec4()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`test_util::hemisphere`] of one integrand.
    fn hemisphere(n: usize, f: impl Fn(Vec3) -> f32) -> f32 {
        test_util::hemisphere(n, |w| glam::Vec4::splat(f(w))).x
    }

    #[test]
    fn projected_normals_integrate_to_one_and_visible_normals_to_one() {
        for alpha in [0.1f32, 0.3, 0.7, 1.0] {
            let proj = hemisphere(800, |h| d(h, alpha) * h.z);
            assert!((proj - 1.0).abs() < 5e-3, "alpha {alpha}: {proj}");
            let wo = Vec3::new(0.6, 0.0, 0.8);
            let vis = hemisphere(800, |h| {
                g1(wo, alpha) * d(h, alpha) * wo.dot(h).max(0.0) / wo.z
            });
            assert!((vis - 1.0).abs() < 5e-3, "alpha {alpha}: visible {vis}");
        }
    }

    #[test]
    fn visible_normal_samples_follow_their_density() {
        // The mean of h.z under the samples equals its integral against the density.
        let (alpha, wo) = (0.4f32, Vec3::new(0.8, 0.0, 0.6));
        let k = 256;
        let mut mean = 0.0f64;
        for i in 0..k {
            for j in 0..k {
                let h = sample_visible_normal(
                    wo,
                    alpha,
                    (i as f32 + 0.5) / k as f32,
                    (j as f32 + 0.5) / k as f32,
                );
                mean += f64::from(h.z);
            }
        }
        let mean = (mean / (k * k) as f64) as f32;
        let want = hemisphere(800, |h| {
            h.z * g1(wo, alpha) * d(h, alpha) * wo.dot(h).max(0.0) / wo.z
        });
        assert!((mean - want).abs() < 2e-3, "{mean} vs {want}");
    }
}
