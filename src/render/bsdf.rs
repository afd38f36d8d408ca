//! Scattering: Lambert, Lambert + normalised Phong, perfect mirror, smooth dielectric, and
//! glTF's metallic-roughness model (GGX over Lambert; [`super::microfacet`]).
//!
//! Conventions: `wo` points away from the surface towards where the path came from, `wi` towards
//! where light comes from; all normalised. `n` is the shading normal turned to `wo`'s side.
//! `value` returned by [`sample`] is `f * |cos| / pdf` (the throughput multiplier).

use super::microfacet;
use super::offset::offset_origin;
use super::sampler::VertexSamples;
use crate::ray::Ray;
use crate::scene::{Material, MaterialKind};
use glam::Vec3;
use std::f32::consts::{FRAC_1_PI, PI};

/// A sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// Incident direction.
    pub wi: Vec3,
    /// `f * |cos| / pdf`.
    pub value: Vec3,
    /// Solid-angle pdf (0 for delta lobes).
    pub pdf: f32,
    /// True for mirror/dielectric (delta) events.
    pub specular: bool,
}

/// An orthonormal basis around `n` (Duff et al. 2017).
#[inline]
pub fn basis(n: Vec3) -> (Vec3, Vec3) {
    let s = 1f32.copysign(n.z);
    let a = -1.0 / (s + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + s * n.x * n.x * a, s * b, -s * n.x),
        Vec3::new(b, s + n.y * n.y * a, -n.y),
    )
}

#[inline]
fn to_world(n: Vec3, local: Vec3) -> Vec3 {
    let (t, b) = basis(n);
    t * local.x + b * local.y + n * local.z
}

#[inline]
fn cosine_hemisphere(u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = 2.0 * PI * u2;
    Vec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u1).max(0.0).sqrt())
}

/// Mirror direction of `wo` about `n`.
#[inline]
pub fn reflect(wo: Vec3, n: Vec3) -> Vec3 {
    2.0 * wo.dot(n) * n - wo
}

/// Unpolarised Fresnel reflectance of a dielectric interface; `cos_i` > 0 on the incident
/// side, `eta` = n_incident / n_transmitted.
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (rs * rs + rp * rp)
}

fn lobe_split(m: &Material) -> f32 {
    let kd = m.diffuse.max_element();
    let ks = m.specular.max_element();
    if kd + ks <= 0.0 {
        0.0
    } else {
        ks / (kd + ks)
    }
}

/// Schlick's approximation of Fresnel reflectance, from `f0` at normal incidence to `f90` at
/// grazing, at cosine `c`.
#[inline]
fn schlick(f0: Vec3, f90: f32, c: f32) -> Vec3 {
    let k = (1.0 - c).clamp(0.0, 1.0);
    let k2 = k * k;
    f0 + (Vec3::splat(f90) - f0) * (k2 * k2 * k)
}

/// The dielectric part's Fresnel at cosine `c`: index `ior`'s normal-incidence reflectance
/// times the specular colour, both ends scaled by the specular weight (glTF's
/// `KHR_materials_specular`).
#[inline]
fn dielectric_fresnel(m: &Material, c: f32) -> Vec3 {
    let r = (m.ior - 1.0) / (m.ior + 1.0);
    let w = m.specular_weight.clamp(0.0, 1.0);
    let f0 = (m.specular * (r * r)).min(Vec3::ONE) * w;
    schlick(f0, w, c)
}

/// Probability of sampling the GGX lobe rather than the Lambertian base: the lobes' expected
/// weights at `wo` (cosine `cos_o` to the normal).
#[inline]
fn specular_probability(m: &Material, cos_o: f32) -> f32 {
    let f = dielectric_fresnel(m, cos_o).max_element();
    let ws = m.metallic + (1.0 - m.metallic) * f;
    let wd = (1.0 - m.metallic) * (1.0 - f) * m.diffuse.max_element();
    if ws + wd <= 0.0 {
        1.0
    } else {
        ws / (ws + wd)
    }
}

/// The metallic-roughness BSDF times cosine and its sampling pdf, `lo`/`li` in the shading
/// frame (+z the normal).
fn eval_metallic_roughness(m: &Material, lo: Vec3, li: Vec3) -> (Vec3, f32) {
    if lo.z <= 0.0 || li.z <= 0.0 {
        return (Vec3::ZERO, 0.0);
    }
    let Some(h) = (lo + li).try_normalize() else {
        return (Vec3::ZERO, 0.0);
    };
    let alpha = microfacet::alpha_of_roughness(m.roughness);
    let voh = lo.dot(h).max(0.0);
    // (Where the cosines' product underflows, G2 is 0: the bound keeps 0 * inf out.)
    let dv =
        microfacet::d(h, alpha) * microfacet::g2(lo, li, alpha) / (4.0 * lo.z * li.z).max(1.0e-20);
    let f_metal = schlick(m.diffuse, 1.0, voh);
    let f_diel = dielectric_fresnel(m, voh);
    let f = m.metallic * f_metal * dv
        + (1.0 - m.metallic) * (f_diel * dv + (Vec3::ONE - f_diel) * m.diffuse * FRAC_1_PI);
    let ps = specular_probability(m, lo.z);
    let pdf = ps * microfacet::reflection_pdf(lo, h, alpha) + (1.0 - ps) * li.z * FRAC_1_PI;
    (f * li.z, pdf)
}

/// `v` in the frame of `n` (+z along it).
#[inline]
fn to_local(n: Vec3, v: Vec3) -> Vec3 {
    let (t, b) = basis(n);
    Vec3::new(v.dot(t), v.dot(b), v.dot(n))
}

/// BSDF times cosine and the solid-angle pdf [`sample`] would have for `wi`; non-delta
/// materials only (delta materials return zero).
pub fn eval(m: &Material, wo: Vec3, wi: Vec3, n: Vec3) -> (Vec3, f32) {
    let cos_i = wi.dot(n);
    if cos_i <= 0.0 {
        return (Vec3::ZERO, 0.0);
    }
    match m.kind {
        MaterialKind::MetallicRoughness => {
            eval_metallic_roughness(m, to_local(n, wo), to_local(n, wi))
        }
        MaterialKind::Diffuse => (m.diffuse * FRAC_1_PI * cos_i, cos_i * FRAC_1_PI),
        MaterialKind::Glossy => {
            let ps = lobe_split(m);
            let cos_a = reflect(wo, n).dot(wi).max(0.0);
            let lobe = cos_a.powf(m.shininess);
            let f =
                m.diffuse * FRAC_1_PI + m.specular * ((m.shininess + 2.0) * 0.5 * FRAC_1_PI * lobe);
            let pdf =
                (1.0 - ps) * cos_i * FRAC_1_PI + ps * (m.shininess + 1.0) * 0.5 * FRAC_1_PI * lobe;
            (f * cos_i, pdf)
        }
        MaterialKind::Mirror | MaterialKind::Dielectric => (Vec3::ZERO, 0.0),
    }
}

/// [`sample`] with the BSDF numbers `u` of a path vertex. Shared by the renderer and the
/// benchmark workload so both draw the same continuation directions.
#[inline]
pub fn sample_vertex(
    m: &Material,
    wo: Vec3,
    n: Vec3,
    ng: Vec3,
    outside: bool,
    u: &VertexSamples,
) -> Option<BsdfSample> {
    sample(
        m,
        wo,
        n,
        ng,
        outside,
        u.bsdf_lobe,
        u.bsdf_uv[0],
        u.bsdf_uv[1],
    )
}

/// A unit direction around `n` drawn with density `cos / pi` from two uniform numbers.
#[inline]
pub fn cosine_direction(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    to_world(n, cosine_hemisphere(u1, u2))
}

/// [`sample_vertex`] for a photon, which carries flux, not radiance, from the light: `wo`
/// points back to where the photon came from and `wi` is where it goes. The only asymmetric
/// event here is refraction, whose `(n_i / n_t)^2` compression of radiance flux does not
/// undergo; it is taken back out.
#[inline]
pub fn sample_photon(
    m: &Material,
    wo: Vec3,
    n: Vec3,
    ng: Vec3,
    outside: bool,
    u: &VertexSamples,
) -> Option<BsdfSample> {
    let mut bs = sample_vertex(m, wo, n, ng, outside, u)?;
    if m.kind == MaterialKind::Dielectric && bs.wi.dot(ng) < 0.0 {
        let eta = if outside { 1.0 / m.ior } else { m.ior };
        bs.value /= eta * eta;
    }
    Some(bs)
}

/// The continuation ray from hit point `p` along `wi`, its origin offset off the surface (of
/// geometric normal `ng`) on the side `wi` leaves by.
pub fn continuation_ray(p: Vec3, ng: Vec3, wi: Vec3, id: u32) -> Ray {
    let side = if wi.dot(ng) > 0.0 { ng } else { -ng };
    Ray::new(offset_origin(p, side), wi, 0.0, f32::INFINITY, id)
}

/// The sample of a non-delta material along the drawn direction `wi`: refused below the
/// geometric or shading surface; its value and pdf from [`eval`], as next-event estimation
/// sees the same direction (the pdf goes into MIS weights: the same bits both ways).
#[inline]
fn non_delta_sample(m: &Material, wo: Vec3, wi: Vec3, n: Vec3, ng: Vec3) -> Option<BsdfSample> {
    if wi.dot(ng) <= 0.0 || wi.dot(n) <= 0.0 {
        return None;
    }
    let (f, pdf) = eval(m, wo, wi, n);
    if pdf <= 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi,
        value: f / pdf,
        pdf,
        specular: false,
    })
}

/// Samples an incident direction. `ng` is the geometric normal turned to `wo`'s side and
/// `outside` says whether `wo` lies on the side the triangle's winding normal faces (for
/// dielectrics: outside = entering the medium). Returns `None` when the sample is absorbed or
/// would go below the geometric surface.
#[allow(clippy::too_many_arguments)]
pub fn sample(
    m: &Material,
    wo: Vec3,
    n: Vec3,
    ng: Vec3,
    outside: bool,
    u_lobe: f32,
    u1: f32,
    u2: f32,
) -> Option<BsdfSample> {
    match m.kind {
        MaterialKind::MetallicRoughness => {
            let lo = to_local(n, wo);
            if lo.z <= 0.0 {
                return None;
            }
            let li = if u_lobe < specular_probability(m, lo.z) {
                let alpha = microfacet::alpha_of_roughness(m.roughness);
                let h = microfacet::sample_visible_normal(lo, alpha, u1, u2);
                2.0 * lo.dot(h) * h - lo
            } else {
                cosine_hemisphere(u1, u2)
            };
            non_delta_sample(m, wo, to_world(n, li), n, ng)
        }
        MaterialKind::Diffuse | MaterialKind::Glossy => {
            let ps = if m.kind == MaterialKind::Glossy {
                lobe_split(m)
            } else {
                0.0
            };
            let wi = if u_lobe < ps {
                // Phong lobe around the mirror direction.
                let cos_a = u1.powf(1.0 / (m.shininess + 1.0));
                let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
                let phi = 2.0 * PI * u2;
                to_world(
                    reflect(wo, n),
                    Vec3::new(sin_a * phi.cos(), sin_a * phi.sin(), cos_a),
                )
            } else {
                to_world(n, cosine_hemisphere(u1, u2))
            };
            non_delta_sample(m, wo, wi, n, ng)
        }
        MaterialKind::Mirror => {
            let wi = reflect(wo, n);
            if wi.dot(ng) <= 0.0 {
                return None;
            }
            Some(BsdfSample {
                wi,
                value: m.specular,
                pdf: 0.0,
                specular: true,
            })
        }
        MaterialKind::Dielectric => {
            let eta = if outside { 1.0 / m.ior } else { m.ior };
            let cos_i = wo.dot(n).clamp(0.0, 1.0);
            let f = fresnel_dielectric(cos_i, eta);
            if u_lobe < f {
                let wi = reflect(wo, n);
                Some(BsdfSample {
                    wi,
                    value: Vec3::ONE,
                    pdf: 0.0,
                    specular: true,
                })
            } else {
                let sin2_t = eta * eta * (1.0 - cos_i * cos_i);
                let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
                let wi = (-wo * eta + n * (eta * cos_i - cos_t)).normalize();
                // Radiance is compressed into the denser medium: scale by (n_i / n_t)^2.
                let tint = if outside { m.transmission } else { Vec3::ONE };
                Some(BsdfSample {
                    wi,
                    value: tint * (eta * eta),
                    pdf: 0.0,
                    specular: true,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambert_sampling_is_unbiased() {
        // Mean of value over samples = albedo (white furnace of a single bounce).
        let m = Material::diffuse("t", Vec3::splat(0.6));
        let n = Vec3::new(0.3, 0.4, 0.866).normalize();
        let wo = n;
        let mut sum = Vec3::ZERO;
        let k = 64;
        for i in 0..k {
            for j in 0..k {
                let s = sample(
                    &m,
                    wo,
                    n,
                    n,
                    true,
                    0.5,
                    (i as f32 + 0.5) / k as f32,
                    (j as f32 + 0.5) / k as f32,
                )
                .unwrap();
                sum += s.value;
            }
        }
        let mean = sum / (k * k) as f32;
        assert!(
            (mean - Vec3::splat(0.6)).abs().max_element() < 1e-3,
            "{mean}"
        );
    }

    #[test]
    fn fresnel_limits() {
        assert!((fresnel_dielectric(1.0, 1.0 / 1.5) - 0.04).abs() < 1e-3);
        assert_eq!(fresnel_dielectric(0.1, 1.5), 1.0); // total internal reflection
    }

    #[test]
    fn glossy_pdf_matches_sampling_density() {
        // Integral of pdf over the hemisphere ~ 1 (checked by Monte Carlo with uniform dirs).
        let mut m = Material::diffuse("g", Vec3::splat(0.3));
        m.kind = MaterialKind::Glossy;
        m.specular = Vec3::splat(0.5);
        m.shininess = 20.0;
        let n = Vec3::Z;
        let wo = Vec3::new(0.5, 0.0, 0.866).normalize();
        let k = 400;
        let mut integral = 0.0f64;
        for i in 0..k {
            for j in 0..k {
                let u1 = (i as f32 + 0.5) / k as f32;
                let u2 = (j as f32 + 0.5) / k as f32;
                // uniform hemisphere, pdf 1/(2 pi)
                let z = u1;
                let r = (1.0 - z * z).sqrt();
                let wi = Vec3::new(r * (2.0 * PI * u2).cos(), r * (2.0 * PI * u2).sin(), z);
                integral += (eval(&m, wo, wi, n).1 * 2.0 * PI) as f64;
            }
        }
        integral /= (k * k) as f64;
        // Part of the Phong lobe falls below the horizon, so slightly under 1.
        assert!(integral > 0.9 && integral < 1.01, "{integral}");
    }

    /// Mean of `value` over stratified samples: the albedo by sampling.
    fn sampled_albedo(m: &Material, wo: Vec3, k: usize) -> Vec3 {
        let n = Vec3::Z;
        let mut sum = glam::DVec3::ZERO;
        for l in 0..4 {
            for i in 0..k {
                for j in 0..k {
                    let u = |x: usize| (x as f32 + 0.5) / k as f32;
                    // The lobe choice from a golden-ratio sequence: a few fixed strata would
                    // pick the lobes in proportions other than their probabilities.
                    let n_sample = ((l * k + i) * k + j) as f64;
                    let u_lobe = (n_sample * 0.618_033_988_749_895).fract() as f32;
                    if let Some(s) = sample(m, wo, n, n, true, u_lobe, u(i), u(j)) {
                        sum += s.value.as_dvec3();
                    }
                }
            }
        }
        (sum / (4 * k * k) as f64).as_vec3()
    }

    /// The albedo by integrating `eval` over the hemisphere, and the integral of its pdf.
    fn integrated_albedo(m: &Material, wo: Vec3, k: usize) -> (Vec3, f32) {
        let v = crate::render::microfacet::test_util::hemisphere(k, |wi| {
            let (fc, pdf) = eval(m, wo, wi, Vec3::Z);
            fc.extend(pdf)
        });
        (v.truncate(), v.w)
    }

    #[test]
    fn metallic_roughness_sampling_agrees_with_its_evaluation() {
        let wos = [
            Vec3::Z,
            Vec3::new(0.6, 0.0, 0.8),
            Vec3::new(-0.3, 0.9, 0.316).normalize(),
        ];
        for (metallic, roughness) in [(1.0, 0.4), (1.0, 1.0), (0.0, 0.5), (0.5, 0.7), (0.0, 1.0)] {
            let m = Material::metallic_roughness(
                "t",
                Vec3::new(0.9, 0.6, 0.3),
                metallic,
                roughness,
                1.5,
            );
            for wo in wos {
                let s = sampled_albedo(&m, wo, 96);
                let (e, pdf_total) = integrated_albedo(&m, wo, 1000);
                let rel = ((s - e).abs() / e.max(Vec3::splat(1e-3))).max_element();
                assert!(
                    rel < 0.02,
                    "m {metallic} r {roughness} wo {wo}: sampled {s}, integrated {e}"
                );
                // The pdf is a density; what falls below the horizon is lost (at roughness 1
                // seen from the normal, half the reflected normals send it down).
                assert!(
                    pdf_total <= 1.005 && pdf_total > 0.45,
                    "m {metallic} r {roughness} wo {wo}: pdf integrates to {pdf_total}"
                );
                assert!(e.max_element() <= 1.0 + 1e-3, "albedo {e} exceeds 1");
            }
        }
    }

    #[test]
    fn metallic_roughness_is_reciprocal() {
        let m = Material::metallic_roughness("t", Vec3::new(0.8, 0.5, 0.2), 0.3, 0.45, 1.6);
        let n = Vec3::Z;
        let dirs = [
            Vec3::new(0.2, 0.1, 0.97),
            Vec3::new(-0.7, 0.3, 0.4),
            Vec3::new(0.5, -0.5, 0.7),
        ];
        for a in dirs {
            for b in dirs {
                let (a, b) = (a.normalize(), b.normalize());
                let fab = eval(&m, a, b, n).0 / b.z;
                let fba = eval(&m, b, a, n).0 / a.z;
                assert!(
                    (fab - fba).abs().max_element() <= 1e-5 * fab.max_element().max(1.0),
                    "{fab} {fba}"
                );
            }
        }
    }

    #[test]
    fn a_white_rough_conductor_loses_only_what_single_scattering_loses() {
        // F = 1 (base colour white, metallic): the albedo is the GGX single-scattering
        // albedo, 1 when smooth, falling with roughness, never above 1.
        let white = |r| Material::metallic_roughness("w", Vec3::ONE, 1.0, r, 1.5);
        let albedo = |r, wo| integrated_albedo(&white(r), wo, 1000).0.x;
        let (normal, grazing) = (Vec3::Z, Vec3::new(0.94, 0.0, 0.342));
        assert!(albedo(0.15, normal) > 0.985, "{}", albedo(0.15, normal));
        // Falling with roughness; at roughness 1 (alpha 1) seen from the normal, half the
        // reflected microfacet normals send light below the horizon, and masking takes more.
        let mut last = 1.0;
        for r in [0.3, 0.6, 1.0] {
            let a = albedo(r, normal);
            assert!(a < last && a > 0.25, "roughness {r}: {a}");
            last = a;
        }
        // Closed form at alpha 1 seen from the normal: D = 1/pi, G1(wo) = 1, and
        // G2 = 2 cos_i / (1 + cos_i), so the albedo is the integral over the upper hemisphere
        // of G2 / (4 pi), which is 1 - ln 2.
        let want = 1.0 - std::f32::consts::LN_2;
        assert!(
            (albedo(1.0, normal) - want).abs() < 1e-3,
            "{} vs {want}",
            albedo(1.0, normal)
        );
        assert!(albedo(1.0, grazing) <= 1.0);
    }
}
