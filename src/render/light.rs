//! The lights next-event estimation samples: emissive triangles as area lights, sampled in
//! proportion to power (area x max emission), the scene's punctual lights (points, spots,
//! directional: delta lights, chosen against the triangles by power), and the sky.

use super::alias::AliasTable;
use super::bsdf;
use super::offset::offset_origin;
use super::sampler::VertexSamples;
use crate::ray::Ray;
use crate::scene::{Material, PunctualKind, PunctualLight, Scene};
use glam::Vec3;

/// A point sampled on an emitter, seen from a shading point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Point on the emitter.
    pub point: Vec3,
    /// Winding normal of the emitter (its emitting side).
    pub normal: Vec3,
    /// Emitted radiance towards the shading point (zero from the back side).
    pub radiance: Vec3,
    /// Probability density per unit *area* of having picked this point.
    pub pdf_area: f32,
}

/// One emissive triangle, with what sampling a point on it needs.
#[derive(Clone, Copy, Debug)]
struct Emitter {
    vertices: [Vec3; 3],
    /// Unit winding normal (the emitting side).
    normal: Vec3,
    radiance: Vec3,
    /// pdf of picking it divided by its area (= pdf per unit area).
    pdf_area: f32,
}

/// The scene's lights: its emissive triangles, picked by power (an alias table), and its
/// sky. Next-event estimation picks the sky with probability `p_sky` (1/2 when both are
/// sampled, 0 for a black or constant sky) and the triangles otherwise, and every pdf it
/// reports includes that choice, so the MIS weights of emitters hit and rays escaping to the
/// sky match.
#[derive(Clone, Debug)]
pub struct Lights {
    tris: Vec<u32>,
    /// Picks an emitter by power.
    by_power: AliasTable,
    emitters: Vec<Emitter>,
    /// Punctual lights, their table by power, and the probability of picking one of them
    /// rather than a triangle (0 without any: the triangles' numbers are then untouched).
    punctual: Vec<PunctualLight>,
    punctual_by_power: AliasTable,
    p_punctual: f32,
    sky: crate::sky::Sky,
    p_sky: f32,
    /// Flux the emissive triangles send out, `pi sum A max(L)` (the measure the alias table
    /// picks them by).
    triangle_power: f32,
}

/// Winding normal (unnormalised, length = 2 x area) of triangle `t`.
#[inline]
pub fn winding_normal(scene: &Scene, t: usize) -> Vec3 {
    let [a, b, c] = scene.mesh.triangle(t);
    (b - a).cross(c - a)
}

impl Lights {
    /// Collects the emissive triangles of `scene`, lit from outside by `sky` (the scene's
    /// own, or a render's override).
    pub fn new(scene: &Scene, sky: &crate::sky::Sky) -> Lights {
        let tris = scene.emissive_triangles();
        let power: Vec<f32> = tris
            .iter()
            .map(|&t| {
                let m = &scene.materials[scene.mesh.material_ids[t as usize] as usize];
                scene.mesh.triangle_area(t as usize) * m.emission.max_element()
            })
            .collect();
        let (by_power, total) =
            AliasTable::new(&power.iter().map(|&p| f64::from(p)).collect::<Vec<_>>());
        let emitters = tris
            .iter()
            .zip(&power)
            .map(|(&t, &p)| {
                let t = t as usize;
                let m = &scene.materials[scene.mesh.material_ids[t] as usize];
                Emitter {
                    vertices: scene.mesh.triangle(t),
                    normal: winding_normal(scene, t).normalize(),
                    radiance: m.emission,
                    pdf_area: (p as f64 / total) as f32 / scene.mesh.triangle_area(t),
                }
            })
            .collect();
        // A constant sky without a sun is left to BSDF sampling, which finds its light along
        // the BSDF's own directions (for a Lambertian surface with no variance at all), while
        // sampling it uniformly would add noise; a map or a sun is sampled.
        let sampled_sky = !sky.is_black()
            && (sky.sun().is_some() || matches!(sky.background(), crate::sky::Background::Map(_)));
        // Punctual lights against the triangles by power (a triangle emits pi A L).
        let punctual = scene.punctual_lights.clone();
        let (punctual_by_power, p_punctual) = if punctual.is_empty() {
            (AliasTable::default(), 0.0)
        } else {
            let radius = 0.5 * scene.mesh.bounds().extent().length();
            let powers: Vec<f64> = punctual
                .iter()
                .map(|l| f64::from(l.power(radius)))
                .collect();
            let (table, sum) = AliasTable::new(&powers);
            let tri_power = std::f64::consts::PI * total;
            let p = if tris.is_empty() || !(tri_power > 0.0) {
                1.0
            } else {
                (sum / (sum + tri_power)) as f32
            };
            (table, p)
        };
        let local = !tris.is_empty() || !punctual.is_empty();
        let p_sky = match (local, sampled_sky) {
            (_, false) => 0.0,
            (false, true) => 1.0,
            (true, true) => 0.5,
        };
        Lights {
            tris,
            by_power,
            emitters,
            punctual,
            punctual_by_power,
            p_punctual,
            sky: sky.clone(),
            p_sky,
            triangle_power: (std::f64::consts::PI * total) as f32,
        }
    }

    /// The sky these lights were made with (the scene's or a render's override).
    pub fn sky(&self) -> &crate::sky::Sky {
        &self.sky
    }

    /// Flux the emissive triangles send out, `pi sum A max(L)` over the triangles (0 without
    /// any): what photon emission weighs them against the sky with.
    pub fn triangle_power(&self) -> f32 {
        self.triangle_power
    }

    /// True if the scene has no emissive triangle, no punctual light and a black sky.
    pub fn is_empty(&self) -> bool {
        self.tris.is_empty() && self.punctual.is_empty() && self.p_sky == 0.0
    }

    /// The probability with which next-event estimation samples the sky.
    pub fn sky_probability(&self) -> f32 {
        self.p_sky
    }

    /// Radiance arriving along an escaping ray's unit direction `dir`, and the solid-angle
    /// pdf next-event estimation would have sampled `dir` with (its sky choice included).
    #[inline]
    pub fn escape(&self, dir: Vec3) -> (Vec3, f32) {
        let (l, pdf) = self.sky.eval(dir);
        (l, pdf * self.p_sky)
    }

    /// Number of emissive triangles.
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    /// Area pdf with which [`Lights::sample`] would produce a point on triangle `t` (0 if `t`
    /// does not emit).
    pub fn pdf_area(&self, t: u32) -> f32 {
        match self.tris.binary_search(&t) {
            Ok(i) => self.emitters[i].pdf_area * (1.0 - self.p_sky) * (1.0 - self.p_punctual),
            Err(_) => 0.0,
        }
    }

    /// Samples a point on an emitter with three uniform numbers.
    #[inline]
    pub fn sample(&self, u_pick: f32, u1: f32, u2: f32) -> Option<LightSample> {
        let e = &self.emitters[self.by_power.pick(u_pick)?];
        let [a, b, c] = e.vertices;
        let su = u1.sqrt();
        let (ba, bb) = (1.0 - su, u2 * su);
        let point = a * ba + b * bb + c * (1.0 - ba - bb);
        Some(LightSample {
            point,
            normal: e.normal,
            radiance: e.radiance,
            pdf_area: e.pdf_area,
        })
    }
}

/// A next-event estimation sample: the untraced shadow ray towards a point on an emitter and
/// what its contribution needs.
#[derive(Clone, Copy, Debug)]
pub struct NextEvent {
    /// Shadow ray from the offset shading point to the offset emitter point (`tfar` just short
    /// of 1, direction unnormalised).
    pub ray: Ray,
    /// BSDF times cosine towards the emitter.
    pub f: Vec3,
    /// Solid-angle pdf the BSDF would have sampled that direction with.
    pub bsdf_pdf: f32,
    /// Solid-angle pdf of the light sample.
    pub light_pdf: f32,
    /// Radiance the emitter sends towards the shading point (for a delta sun: its
    /// irradiance).
    pub radiance: Vec3,
    /// True for a delta light (a sun of diameter 0): no MIS, `light_pdf` is a probability.
    pub delta: bool,
}

/// Samples an emitter point for shading point `p` (a path vertex drawing the numbers `u`;
/// `ng` geometric and `ns` shading normal on `wo`'s side). `None` for delta materials,
/// back-facing or blocked-by-geometry configurations and zero BSDF. Shared by the renderer and
/// the benchmark workload so both spawn the same shadow rays.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn next_event(
    lights: &Lights,
    mat: &Material,
    p: Vec3,
    wo: Vec3,
    ns: Vec3,
    ng: Vec3,
    u: &VertexSamples,
) -> Option<NextEvent> {
    if mat.is_specular() {
        return None;
    }
    let p_sky = lights.p_sky;
    if u.light_pick < p_sky {
        // The sky, with the pick number reused.
        let sk = lights
            .sky
            .sample(u.light_pick / p_sky, u.light_uv[0], u.light_uv[1])?;
        let wi = sk.wi;
        if !(wi.dot(ng) > 0.0) {
            return None;
        }
        let (f, bsdf_pdf) = bsdf::eval(mat, wo, wi, ns);
        let light_pdf = sk.pdf * p_sky;
        if !(f.max_element() > 0.0 && light_pdf > 0.0 && light_pdf.is_finite()) {
            return None;
        }
        return Some(NextEvent {
            ray: Ray::new(offset_origin(p, ng), wi, 0.0, f32::INFINITY, 0),
            f,
            bsdf_pdf,
            light_pdf,
            radiance: sk.radiance,
            delta: sk.is_delta,
        });
    }
    let mut u_pick = if p_sky > 0.0 {
        (u.light_pick - p_sky) / (1.0 - p_sky)
    } else {
        u.light_pick
    };
    let p_punctual = lights.p_punctual;
    if p_punctual > 0.0 {
        if u_pick < p_punctual {
            let table = &lights.punctual_by_power;
            let i = table.pick(u_pick / p_punctual)?;
            let prob = table.prob(i) * p_punctual * (1.0 - p_sky);
            return punctual_event(&lights.punctual[i], prob, mat, p, wo, ns, ng);
        }
        u_pick = (u_pick - p_punctual) / (1.0 - p_punctual);
    }
    let ls = lights.sample(u_pick, u.light_uv[0], u.light_uv[1])?;
    let d = ls.point - p;
    let dist2 = d.length_squared();
    let wi = d / dist2.sqrt();
    let cos_l = -wi.dot(ls.normal);
    if !(cos_l > 0.0 && wi.dot(ng) > 0.0 && dist2 > 0.0) {
        return None;
    }
    let (f, bsdf_pdf) = bsdf::eval(mat, wo, wi, ns);
    let light_pdf = ls.pdf_area * (1.0 - p_sky) * dist2 / cos_l;
    if !(f.max_element() > 0.0 && light_pdf > 0.0 && light_pdf.is_finite()) {
        return None;
    }
    let org = offset_origin(p, ng);
    let target = offset_origin(ls.point, ls.normal);
    Some(NextEvent {
        ray: Ray::new(org, target - org, 0.0, 1.0 - 1e-4, 0),
        f,
        bsdf_pdf,
        light_pdf,
        radiance: ls.radiance,
        delta: false,
    })
}

/// Next-event estimation towards punctual light `l`, picked with probability `prob`: a delta
/// light (`radiance` is the irradiance it brings at `p`, `light_pdf` that probability).
#[inline]
fn punctual_event(
    l: &PunctualLight,
    prob: f32,
    mat: &Material,
    p: Vec3,
    wo: Vec3,
    ns: Vec3,
    ng: Vec3,
) -> Option<NextEvent> {
    if !(prob > 0.0) {
        return None;
    }
    let org = offset_origin(p, ng);
    let (wi, irradiance, ray) = match l.kind {
        PunctualKind::Directional { towards } => (
            towards,
            l.intensity,
            Ray::new(org, towards, 0.0, f32::INFINITY, 0),
        ),
        PunctualKind::Point { position } | PunctualKind::Spot { position, .. } => {
            let d = position - p;
            let dist2 = d.length_squared();
            if !(dist2 > 0.0) {
                return None;
            }
            let wi = d / dist2.sqrt();
            let e = l.intensity_towards(-wi) / dist2;
            (wi, e, Ray::new(org, position - org, 0.0, 1.0 - 1e-4, 0))
        }
    };
    if !(wi.dot(ng) > 0.0 && irradiance.max_element() > 0.0) {
        return None;
    }
    let (f, bsdf_pdf) = bsdf::eval(mat, wo, wi, ns);
    if !(f.max_element() > 0.0) {
        return None;
    }
    Some(NextEvent {
        ray,
        f,
        bsdf_pdf,
        light_pdf: prob,
        radiance: irradiance,
        delta: true,
    })
}
