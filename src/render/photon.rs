//! Caustics by photons (`--caustics photons`): a progressive photon map in the manner of
//! Knaus and Zwicker's probabilistic PPM, traced through the renderer's own ray streams.
//!
//! Before the camera paths, every sample index `j` of a pixel (`0..spp`) gets its own photon
//! pass: photons leave the emissive triangles (picked by power, cosine-distributed) and the
//! sky (a direction by the sky's own sampling, then a point on a disc as wide as the scene's
//! bounding sphere, facing it: [`Sources`]), and each
//! depth's photon rays are stored, keyed, ordered by `--order` and traced cluster by cluster
//! exactly as camera paths' continuation rays are ([`super::wavefront::Shared::run_emitted`]).
//! A photon bounces off mirrors and glass only; when it reaches a non-specular surface after
//! at least one such bounce it is stored there ([`PhotonMap`]) and ends. Camera sample `j` of
//! every pixel reads map `j` at each of its gather vertices (every non-specular vertex, weighted
//! by the path's throughput there, as Jensen's caustic photon map is used) with radius
//! `r_j`, which shrinks as `r_j^2 = r_0^2 prod_{i=1..j} (i + a) / (i + 1)`, `a = 2/3`: each
//! estimate is biased by its radius, and the pixel's mean over its samples converges as the
//! radius and the photons per radius grow in the right proportion.
//!
//! The path tracer leaves out exactly the paths the photons carry (the emission its path
//! finds through specular vertices only, after a gather vertex: [`super::shade`]'s chain
//! state), so the four layers still add up to the beauty and the caustic layer converges to
//! the one path tracing gives; the sky's light found that way is left out too. Punctual lights
//! send no photons: their caustics stay path traced (a point light's through glass is then
//! missing in both modes, as before). A delta sun's caustics, which path tracing cannot find,
//! come from its photons.

use super::bsdf;
use super::offset::offset_origin;
use super::photon_map::{Deposit, PhotonMap};
use super::sampler::PathRng;
use super::settings::DepthStats;
use super::shade::{PathRay, ShadowRay, SurfaceHit};
use super::wavefront::{PassState, Shared, Vertex};
use crate::backend::{Backend, StreamKind};
use crate::error::{Error, SettingError};
use crate::ray::{Ray, RayHit};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;
use std::str::FromStr;
use std::time::Instant;

/// How the caustic layer (light reaching a non-specular surface through mirrors or glass) is
/// estimated.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Caustics {
    /// By the path tracer alone (found when a path through the specular surfaces happens to
    /// hit an emitter).
    #[default]
    Paths,
    /// By a progressive photon map per sample of a pixel, traced from the emitters.
    Photons(PhotonParams),
}

/// The photon passes' knobs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhotonParams {
    /// Photons emitted per pass (one pass per sample of a pixel); `None`: one per four pixels,
    /// at least 4096.
    pub per_pass: Option<u32>,
    /// The first pass's lookup radius in scene units; `None`: 1/64 of the scene's bounding
    /// box diagonal.
    pub radius: Option<f32>,
}

/// A caustics mode name that is not one of [`Caustics`]'.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown caustics mode '{0}' (expected paths or photons)")]
pub struct UnknownCaustics(pub String);

impl FromStr for Caustics {
    type Err = UnknownCaustics;
    /// `paths` or `photons` (with the default knobs).
    fn from_str(s: &str) -> Result<Caustics, UnknownCaustics> {
        match s {
            "paths" => Ok(Caustics::Paths),
            "photons" => Ok(Caustics::Photons(PhotonParams::default())),
            _ => Err(UnknownCaustics(s.to_string())),
        }
    }
}

impl Caustics {
    /// The command-line spelling.
    pub fn as_str(&self) -> &'static str {
        match self {
            Caustics::Paths => "paths",
            Caustics::Photons(_) => "photons",
        }
    }

    /// Checks the photon knobs, naming the bad one.
    pub fn validate(&self) -> Result<(), SettingError> {
        let Caustics::Photons(p) = self else {
            return Ok(());
        };
        if p.per_pass == Some(0) {
            return Err(SettingError::new("photons", 0, "must be at least 1"));
        }
        if let Some(r) = p.radius {
            if !(r > 0.0 && r.is_finite()) {
                return Err(SettingError::new(
                    "photon_radius",
                    r,
                    "must be a positive, finite length in scene units",
                ));
            }
        }
        Ok(())
    }
}

/// The radius exponent of probabilistic PPM (Knaus and Zwicker 2011): the radius of pass `j`
/// falls as `j^((a - 1) / 2)`.
const ALPHA: f32 = 2.0 / 3.0;

/// The default first radius, as a fraction of the scene's bounding box diagonal.
const AUTO_RADIUS: f32 = 1.0 / 64.0;

/// The lookup radius of pass `j` (from 0) after a first radius `r0`.
pub fn pass_radius(r0: f32, j: u32) -> f32 {
    let mut r2 = f64::from(r0) * f64::from(r0);
    for i in 1..=j {
        r2 *= (f64::from(i) + f64::from(ALPHA)) / (f64::from(i) + 1.0);
    }
    r2.sqrt() as f32
}

/// What the photon passes of a render cost and stored.
#[derive(Clone, Debug, Default)]
pub struct PhotonStats {
    /// Photon passes (one per sample of a pixel).
    pub passes: u32,
    /// Photons emitted per pass.
    pub per_pass: u32,
    /// Photons stored, over all passes.
    pub deposits: u64,
    /// Bytes of the photon maps.
    pub bytes: u64,
    /// The first and the last pass's lookup radius.
    pub radius: (f32, f32),
    /// Per depth of the photon streams (index 0: the emitted photons; `rays` counts photon
    /// rays traced at depths 1 and up), summed over passes; stage seconds per thread.
    pub depths: Vec<DepthStats>,
    /// Seconds spent building the grids.
    pub build_s: f64,
    /// Wall-clock seconds of all photon passes.
    pub seconds: f64,
}

impl PhotonStats {
    /// Photon rays traced (every depth after emission).
    pub fn rays(&self) -> u64 {
        self.depths.iter().skip(1).map(|d| d.rays).sum()
    }
}

/// The photon maps of a render: one per sample of a pixel.
#[derive(Clone, Debug, Default)]
pub struct PhotonMaps {
    maps: Vec<PhotonMap>,
    /// True when the sky sent photons into these maps: the path tracer then leaves out the
    /// sky light it finds through specular vertices after a gather vertex, as it does the
    /// triangles'.
    pub(super) sky: bool,
    /// What building them cost.
    pub stats: PhotonStats,
}

impl PhotonMaps {
    /// The map camera sample `sample` (numbered in the render) reads.
    #[inline]
    pub fn for_sample(&self, sample: u64, spp: u32) -> &PhotonMap {
        &self.maps[(sample % u64::from(spp.max(1))) as usize % self.maps.len().max(1)]
    }

    /// The maps, by sample index.
    pub fn maps(&self) -> &[PhotonMap] {
        &self.maps
    }
}

/// What the maps of a render depend on: a cache of them is valid for another range or order
/// of the same render (their bits do not depend on the order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct MapsKey {
    seed: u32,
    spp: u32,
    max_depth: u32,
    per_pass: u32,
    radius: f32,
    scene: usize,
}

/// The photons' shading: store at a non-specular surface after a specular bounce, bounce off
/// a specular one.
struct PhotonVertex<'a> {
    scene: &'a Scene,
    key: u64,
    pass: u32,
    /// Number in the pass of the stream's first photon.
    first: u32,
    /// Most specular bounces a stored photon may have had (`max_depth - 1`).
    max_bounces: u32,
}

impl PhotonVertex<'_> {
    #[inline]
    fn rng(&self, photon: u32) -> PathRng {
        PathRng::new(self.key, u64::from(self.pass) << 32 | u64::from(photon))
    }
}

impl Vertex for PhotonVertex<'_> {
    type Out = Vec<Deposit>;

    fn shade(
        &self,
        st: &PathRay,
        hit: Option<&SurfaceHit>,
        depth: u32,
        out: &mut Vec<Deposit>,
    ) -> (Option<PathRay>, Option<ShadowRay>) {
        let Some(h) = hit else {
            return (None, None);
        };
        let textured;
        let mat = match h.material(self.scene) {
            m if m.has_color_textures() => {
                textured = m.at_uv(h.uv, h.uv_width);
                &textured
            }
            m => m,
        };
        let bounces = st.flags;
        let photon = self.first + st.path;
        if !mat.is_specular() {
            if bounces >= 1 {
                out.push(Deposit {
                    p: h.p,
                    wi: h.wo,
                    power: st.throughput,
                    n: h.ng,
                    photon,
                    bounces,
                });
            }
            return (None, None);
        }
        if bounces >= self.max_bounces {
            return (None, None);
        }
        let u = self.rng(photon).vertex(depth);
        let Some(bs) = bsdf::sample_photon(mat, h.wo, h.ns, h.ng, h.outside, &u) else {
            return (None, None);
        };
        // Roulette on what the bounce keeps: glass keeps the photon's power, a tinted mirror
        // keeps it by ending some photons.
        let q = bs.value.max_element().min(1.0);
        if !(u.roulette < q) {
            return (None, None);
        }
        let throughput = st.throughput * bs.value / q;
        if !(throughput.max_element() > 0.0) || !throughput.is_finite() {
            return (None, None);
        }
        let ray = bsdf::continuation_ray(h.p, h.ng, bs.wi, 0);
        (
            Some(PathRay {
                org: ray.org(),
                dir: ray.dir(),
                throughput,
                prev_pdf: 0.0,
                path: st.path,
                flags: bounces + 1,
            }),
            None,
        )
    }
}

/// Where photons leave from: the emissive triangles, picked by power, and the sky (its
/// background and sun), through a disc as wide as the scene's bounding sphere that faces the
/// sampled direction, picked against the triangles by the flux each sends in.
pub(super) struct Sources<'a> {
    lights: &'a super::light::Lights,
    /// Probability that a photon leaves the sky (0 for a black sky).
    p_sky: f32,
    centre: Vec3,
    radius: f32,
}

impl<'a> Sources<'a> {
    /// The photon sources of `lights` in a scene bounded by `bounds`.
    pub(super) fn new(lights: &'a super::light::Lights, bounds: &crate::scene::Aabb) -> Self {
        let radius = 0.5 * bounds.extent().length();
        let sky =
            std::f32::consts::PI * radius * radius * lights.sky().flux_density().max_element();
        let tris = lights.triangle_power();
        let p_sky = if sky > 0.0 && sky.is_finite() && radius > 0.0 {
            if tris > 0.0 {
                sky / (sky + tris)
            } else {
                1.0
            }
        } else {
            0.0
        };
        Sources {
            lights,
            p_sky,
            centre: bounds.center(),
            radius,
        }
    }

    /// Emitted photon number `photon` of pass `pass` (of `per_pass`), as the ray of stream
    /// index `path`, or `None` where the light sample is degenerate.
    fn emit(&self, key: u64, pass: u32, photon: u32, per_pass: u32, path: u32) -> Option<PathRay> {
        let v = PathRng::new(key, u64::from(pass) << 32 | u64::from(photon)).vertex(0);
        let n = per_pass as f32;
        let (org, dir, power) = if v.bsdf_lobe < self.p_sky {
            // From the sky: a direction by the sky's own sampling, then a point on the disc
            // facing it outside the bounding sphere; flux L pi R^2 / pdf (a delta sun: E pi
            // R^2 / its pick probability).
            let ss = self
                .lights
                .sky()
                .sample(v.light_pick, v.light_uv[0], v.light_uv[1])?;
            let (t, b) = bsdf::basis(ss.wi);
            let r = self.radius * v.bsdf_uv[0].sqrt();
            let (sin, cos) = (2.0 * std::f32::consts::PI * v.bsdf_uv[1]).sin_cos();
            let org = self.centre + ss.wi * (1.01 * self.radius) + (t * cos + b * sin) * r;
            let disc = std::f32::consts::PI * self.radius * self.radius;
            (
                org,
                -ss.wi,
                ss.radiance * (disc / (ss.pdf * self.p_sky * n)),
            )
        } else {
            let ls = self
                .lights
                .sample(v.light_pick, v.light_uv[0], v.light_uv[1])?;
            if !(ls.pdf_area > 0.0) {
                return None;
            }
            let dir = bsdf::cosine_direction(ls.normal, v.bsdf_uv[0], v.bsdf_uv[1]);
            // Flux of a cosine-distributed direction from a Lambertian emitter: L pi / pdf_area.
            let pdf = ls.pdf_area * n * (1.0 - self.p_sky);
            let power = ls.radiance * (std::f32::consts::PI / pdf);
            (offset_origin(ls.point, ls.normal), dir, power)
        };
        if !(power.max_element() > 0.0) || !power.is_finite() {
            return None;
        }
        Some(PathRay {
            org,
            dir,
            throughput: power,
            prev_pdf: 0.0,
            path,
            flags: 0,
        })
    }
}

/// The photons' random stream key of a render with seed `seed` (apart from the camera paths').
fn photon_key(seed: u32) -> u64 {
    super::sampler::seed_key(seed) ^ 0x9e6c_63d0_676a_9a99
}

/// One depth of [`photon_rays`]: the rays (`id` = the photon's number in the pass) and, per ray, the
/// length of the segment that ended at its origin (NaN for emitted photons).
pub type PhotonDepth = (Vec<Ray>, Vec<f32>);

/// The photon rays a render with `seed` and `max_depth` traces in its first photon pass of
/// `photons` photons (the same emission, bounces and roulette, bit for bit), depth by depth:
/// element 0 leaves the emitters, element `d` leaves the photons' `d`th (specular) bounce.
/// Traced with `tracer` in emission order, unordered; what `clustray bench --workload photons`
/// stores (labels `photonN`) and then orders and times. Empty when the scene has no emissive
/// triangle and a black sky (punctual lights send no photons).
pub fn photon_rays(
    scene: &Scene,
    tracer: &dyn Backend,
    seed: u32,
    max_depth: u32,
    photons: u32,
) -> Vec<PhotonDepth> {
    let lights = super::light::Lights::new(scene, &scene.sky);
    let sources = Sources::new(&lights, &scene.mesh.bounds());
    let key = photon_key(seed);
    let v = PhotonVertex {
        scene,
        key,
        pass: 0,
        first: 0,
        max_bounces: max_depth.saturating_sub(1),
    };
    let mut live: Vec<(PathRay, f32)> = (0..photons)
        .into_par_iter()
        .filter_map(|i| Some((sources.emit(key, 0, i, photons, i)?, f32::NAN)))
        .collect();
    let mut depths = Vec::new();
    let mut depth = 1;
    while !live.is_empty() {
        let rays: Vec<Ray> = live
            .iter()
            .map(|(st, _)| Ray::new(st.org, st.dir, 0.0, f32::INFINITY, st.path))
            .collect();
        let mut records: Vec<RayHit> = rays.iter().map(|&r| RayHit::new(r)).collect();
        records
            .par_chunks_mut(4096)
            .for_each(|c| tracer.intersect(c, StreamKind::Unordered));
        let next: Vec<(PathRay, f32)> = live
            .par_iter()
            .zip(records.par_iter())
            .filter_map(|((st, _), rh)| {
                let hit = SurfaceHit::new(scene, &super::Footprint::NONE, rh);
                let (cont, _) = v.shade(st, hit.as_ref(), depth, &mut Vec::new());
                cont.map(|c| (c, rh.ray.tfar * rh.ray.dir().length()))
            })
            .collect();
        depths.push((rays, live.iter().map(|&(_, l)| l).collect()));
        live = next;
        depth += 1;
    }
    depths
}

impl Shared<'_> {
    /// Leaves the photon maps of this render (`params`) in `cache`: kept when it holds this
    /// render's, else traced and built, `paths_per_pass` photons at a time through `st`.
    pub(super) fn photon_maps(
        &self,
        params: &PhotonParams,
        cache: &mut Option<(MapsKey, PhotonMaps)>,
        st: &mut PassState,
        paths_per_pass: usize,
    ) -> Result<(), Error> {
        let s = self.settings;
        let pixels = u64::from(s.width) * u64::from(s.height);
        let per_pass = params
            .per_pass
            .unwrap_or_else(|| (pixels / 4).clamp(4096, u64::from(u32::MAX)) as u32);
        let r0 = params
            .radius
            .unwrap_or_else(|| self.bounds.extent().length() * AUTO_RADIUS);
        if !(r0 > 0.0 && r0.is_finite()) {
            return Err(Error::Setting(SettingError::new(
                "photon_radius",
                r0,
                "the scene's bounds give no default radius; give one",
            )));
        }
        let key = MapsKey {
            seed: s.seed,
            spp: s.spp,
            max_depth: s.max_depth,
            per_pass,
            radius: r0,
            scene: self.scene as *const _ as usize,
        };
        if cache.as_ref().is_some_and(|(k, _)| *k == key) {
            return Ok(());
        }
        let start = Instant::now();
        let rng_key = photon_key(s.seed);
        let dummy = super::accum::PathAccum::default();
        let cx = super::shade::ShadeCtx {
            scene: self.scene,
            footprint: super::Footprint::NONE,
            lights: self.lights,
            accum: &dummy,
            tiles: self.tiles,
            spp: s.spp,
            first: 0,
            seed_key: rng_key,
            max_depth: s.max_depth,
            rr_depth: s.rr_depth,
            photons: None,
        };
        let chunk = paths_per_pass.clamp(1, u32::MAX as usize) as u32;
        let mut stats = PhotonStats {
            passes: s.spp,
            per_pass,
            ..PhotonStats::default()
        };
        let mut r2 = f64::from(r0) * f64::from(r0);
        let sources = Sources::new(self.lights, self.bounds);
        let mut maps = Vec::with_capacity(s.spp as usize);
        for pass in 0..s.spp {
            let mut deposits = Vec::new();
            let mut first = 0u32;
            while first < per_pass {
                let n = chunk.min(per_pass - first);
                let v = PhotonVertex {
                    scene: self.scene,
                    key: rng_key,
                    pass,
                    first,
                    max_bounces: s.max_depth.saturating_sub(1),
                };
                let (depths, outs) = self.run_emitted(
                    st,
                    &cx,
                    n as usize,
                    |i| sources.emit(rng_key, pass, first + i, per_pass, i),
                    &v,
                );
                for (d, ds) in depths.iter().enumerate() {
                    if stats.depths.len() <= d {
                        stats.depths.resize(d + 1, DepthStats::default());
                    }
                    stats.depths[d].add(ds);
                }
                deposits.extend(outs.into_iter().flatten());
                first += n;
            }
            let t = Instant::now();
            stats.deposits += deposits.len() as u64;
            if pass > 0 {
                r2 *= (f64::from(pass) + f64::from(ALPHA)) / (f64::from(pass) + 1.0);
            }
            let map = PhotonMap::build(deposits, r2.sqrt() as f32);
            stats.bytes += map.bytes() as u64;
            stats.build_s += t.elapsed().as_secs_f64();
            maps.push(map);
        }
        stats.radius = (r0, r2.sqrt() as f32);
        stats.seconds = start.elapsed().as_secs_f64();
        let sky = sources.p_sky > 0.0;
        *cache = Some((key, PhotonMaps { maps, stats, sky }));
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radii_shrink_as_probabilistic_ppm_prescribes() {
        assert_eq!(pass_radius(0.5, 0), 0.5);
        let r1 = pass_radius(1.0, 1);
        assert!((r1 * r1 - (1.0 + ALPHA) / 2.0).abs() < 1e-6);
        // r_j^2 ~ j^(a - 1) for large j: the ratio over a doubling is 2^(a - 1).
        let (a, b) = (pass_radius(1.0, 1000), pass_radius(1.0, 2000));
        let ratio = (b * b) / (a * a);
        assert!((ratio - 2f32.powf(ALPHA - 1.0)).abs() < 1e-3, "{ratio}");
    }

    #[test]
    fn bad_knobs_are_refused_by_name() {
        let bad = |p: PhotonParams| Caustics::Photons(p).validate().unwrap_err().to_string();
        let e = bad(PhotonParams {
            per_pass: Some(0),
            radius: None,
        });
        assert!(e.contains("photons") && e.contains("at least 1"), "{e}");
        for r in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let e = bad(PhotonParams {
                per_pass: None,
                radius: Some(r),
            });
            assert!(e.contains("photon_radius"), "{e}");
        }
        assert!(Caustics::Paths.validate().is_ok());
        assert_eq!(
            "photons".parse::<Caustics>().map(|c| c.as_str()),
            Ok("photons")
        );
        assert!("photon".parse::<Caustics>().is_err());
    }
}
