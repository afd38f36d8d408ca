//! A path vertex: the surface a traced ray found, and what shading it adds and spawns.
//!
//! [`SurfaceHit`] is built once per traced ray, by the renderer and by the benchmark's workload
//! alike. [`shade`] credits what the ray found (emission or the environment) to its sample and
//! returns the rays the vertex spawns, untraced: the BSDF continuation, carrying the path's
//! state ([`PathRay`]), and the next-event shadow ray, carrying the light it brings if nothing
//! blocks it ([`ShadowRay`]). Both are 48 bytes: that is all that moves from depth to depth;
//! a sample's light and AOVs stay in place ([`PathAccum`]).

use super::accum::PathAccum;
use super::bsdf;
use super::film::Layer;
use super::footprint::Footprint;
use super::light::{next_event, Lights};
use super::sampler::PathRng;
use super::tiles::TileOrder;
use crate::ray::RayHit;
use crate::scene::{Material, MaterialKind, Scene};
use glam::{Vec2, Vec3};

/// What [`SurfaceHit::batch`] reads from the mesh first: the hit triangle's material and
/// vertices.
#[derive(Clone, Copy, Debug)]
pub struct Fetched {
    material: u32,
    /// In scene space (placed by the hit's instance, if any).
    vertices: [Vec3; 3],
}

/// The surface point a closest-hit query found, with its frame.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit {
    /// Triangle index.
    pub triangle: usize,
    /// Index of its material in `Scene::materials`.
    pub material: u32,
    /// Hit point (interpolated from the barycentrics).
    pub p: Vec3,
    /// Unit direction back along the ray.
    pub wo: Vec3,
    /// Unit winding normal (the side emitters emit to).
    pub n_wind: Vec3,
    /// True if `wo` lies on the winding normal's side.
    pub outside: bool,
    /// Geometric normal turned to `wo`'s side.
    pub ng: Vec3,
    /// Shading normal (interpolated vertex normals, else `n_wind`) turned to `ng`'s side, then
    /// perturbed by the material's bump or normal map ([`super::bump`]).
    pub ns: Vec3,
    /// Distance from the ray origin to `p`.
    pub distance: f32,
    /// Texture coordinates (interpolated `vt`; (0, 0) where the mesh has none).
    pub uv: Vec2,
    /// Width of the lookups' footprint in texture coordinates ([`Footprint`]); 0 where the
    /// material has no filtered texture or filtering is off.
    pub uv_width: f32,
}

impl SurfaceHit {
    /// The hit of a traced record, or `None` for a miss (or a primitive or material the scene
    /// does not have).
    #[inline]
    pub fn new(scene: &Scene, footprint: &Footprint, rh: &RayHit) -> Option<SurfaceHit> {
        let f = Self::fetch(scene, rh)?;
        Self::from_fetched(scene, footprint, rh, f)
    }

    /// The hits of `records` into `out` (emptied first), as [`SurfaceHit::new`] makes them one
    /// by one, with `fetched` as scratch. Why in two loops: the triangle's material and vertices
    /// are three to five cache misses per hit on a big mesh, and the first loop, short, keeps
    /// many hits' misses in flight at once; in one long loop the out-of-order window holds the
    /// misses of one or two.
    pub fn batch(
        scene: &Scene,
        footprint: &Footprint,
        records: &[RayHit],
        fetched: &mut Vec<Option<Fetched>>,
        out: &mut Vec<Option<SurfaceHit>>,
    ) {
        fetched.clear();
        fetched.extend(records.iter().map(|rh| Self::fetch(scene, rh)));
        out.clear();
        out.extend(
            records
                .iter()
                .zip(fetched.iter())
                .map(|(rh, f)| f.and_then(|f| Self::from_fetched(scene, footprint, rh, f))),
        );
    }

    /// The hit triangle's material and vertices, or `None` for a miss (or a primitive or
    /// material the scene does not have).
    #[inline]
    fn fetch(scene: &Scene, rh: &RayHit) -> Option<Fetched> {
        if !rh.is_hit() {
            return None;
        }
        let t = rh.hit.prim_id as usize;
        let material = *scene.mesh.material_ids.get(t)?;
        if material as usize >= scene.materials.len() {
            return None;
        }
        Some(Fetched {
            material,
            vertices: scene.mesh.placed_triangle(t, rh.hit.inst_id),
        })
    }

    #[inline]
    fn from_fetched(
        scene: &Scene,
        footprint: &Footprint,
        rh: &RayHit,
        f: Fetched,
    ) -> Option<SurfaceHit> {
        let t = rh.hit.prim_id as usize;
        let material = f.material;
        let ray_dir = rh.ray.dir();
        let dir_len = ray_dir.length();
        let wo = -ray_dir / dir_len;
        let [a, b, c] = f.vertices;
        let (u, v) = (rh.hit.u, rh.hit.v);
        let p = a * (1.0 - u - v) + b * u + c * v;
        let n_wind = (b - a).cross(c - a).try_normalize().unwrap_or(Vec3::Z);
        let instance = scene.mesh.instancing.get(rh.hit.inst_id);
        // A mirroring placement keeps the prototype's front side: its corners' winding turns.
        let n_wind = match instance {
            Some(i) if i.mirrors() => -n_wind,
            _ => n_wind,
        };
        let outside = n_wind.dot(wo) > 0.0;
        let ng = if outside { n_wind } else { -n_wind };
        let ns = scene.mesh.shading_normal(t, u, v);
        let ns = match instance {
            Some(i) => ns.and_then(|n| i.normal(n).try_normalize()),
            None => ns,
        };
        let mut ns = ns.unwrap_or(n_wind);
        if ns.dot(ng) < 0.0 {
            ns = -ns;
        }
        let uv = scene.mesh.uv(t, u, v).unwrap_or(Vec2::ZERO);
        let m = &scene.materials[material as usize];
        let textures = &m.textures;
        let uv_width = if footprint.is_on() && m.has_color_textures() {
            footprint.width_at(p, n_wind) * scene.mesh.uv_per_world_at(t, f.vertices)
        } else {
            0.0
        };
        let ns = super::bump::perturb(&scene.mesh, t, f.vertices, textures, uv, ns, ng);
        Some(SurfaceHit {
            uv,
            uv_width,
            triangle: t,
            material,
            p,
            wo,
            n_wind,
            outside,
            ng,
            ns,
            distance: rh.ray.tfar * dir_len,
        })
    }

    /// Its material.
    #[inline]
    pub fn material<'a>(&self, scene: &'a Scene) -> &'a Material {
        &scene.materials[self.material as usize]
    }

    /// The albedo AOV of material `m`.
    pub fn albedo(m: &Material) -> Vec3 {
        match m.kind {
            MaterialKind::Diffuse | MaterialKind::Glossy | MaterialKind::MetallicRoughness => {
                m.diffuse
            }
            MaterialKind::Mirror => m.specular,
            MaterialKind::Dielectric => m.transmission,
        }
    }
}

/// `PathRay::flags`: the first surface was specular.
pub const V1_SPECULAR: u32 = 1;
/// `PathRay::flags`: a vertex after the first was specular.
pub const SPECULAR_AFTER_V1: u32 = 2;

/// `PathRay::flags` bits 2-3: where the path stands against the caustic photon maps
/// (`--caustics photons`), which estimate, at every non-specular vertex (a *gather vertex*),
/// the light reaching it from an emitter through one or more specular vertices. No
/// non-specular vertex yet.
pub const CHAIN_NO_GATHER: u32 = 0;
/// The ray leaves a gather vertex.
pub const CHAIN_LEFT_GATHER: u32 = 1;
/// Only specular vertices since the last gather vertex, at least one: emission found now is
/// what the photons carried there, and is not added again.
pub const CHAIN_CAUSTIC: u32 = 2;
const CHAIN_SHIFT: u32 = 2;

/// The chain state (`CHAIN_*`) of a path's flags.
#[inline]
pub fn chain_state(flags: u32) -> u32 {
    (flags >> CHAIN_SHIFT) & 3
}

/// The chain state after a vertex whose scattering was `specular`.
#[inline]
fn next_chain(state: u32, specular: bool) -> u32 {
    match (state, specular) {
        (_, false) => CHAIN_LEFT_GATHER,
        (CHAIN_NO_GATHER, true) => CHAIN_NO_GATHER,
        (_, true) => CHAIN_CAUSTIC,
    }
}

/// A continuation ray and the state of its path.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PathRay {
    /// Ray origin (offset off the surface).
    pub org: Vec3,
    /// Unit direction.
    pub dir: Vec3,
    /// Product of the BSDF weights so far.
    pub throughput: Vec3,
    /// Solid-angle pdf of the BSDF sample that made this ray; 0 = delta or camera.
    pub prev_pdf: f32,
    /// The path's sample index within its pass.
    pub path: u32,
    /// [`V1_SPECULAR`], [`SPECULAR_AFTER_V1`].
    pub flags: u32,
}

/// A next-event shadow ray and the light it brings to its sample if unoccluded.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ShadowRay {
    /// Origin (offset off the surface).
    pub org: Vec3,
    /// Towards the (offset) light point, unnormalised: the light is at `t = 1`.
    pub dir: Vec3,
    /// What the sample gains if nothing blocks the ray.
    pub contribution: Vec3,
    /// End of the tested interval (just short of the light).
    pub tfar: f32,
    /// The path's sample index within its pass.
    pub path: u32,
    /// The [`Layer`] the light counts in.
    pub layer: u32,
}

const _: () = {
    assert!(std::mem::size_of::<PathRay>() == 48);
    assert!(std::mem::size_of::<ShadowRay>() == 48);
};

/// A shadow ray in a [`PathRay`]'s 48 bytes, field for field (bits unchanged): `contribution`
/// in `throughput`, `tfar` in `prev_pdf`, `layer` in `flags`. The renderer orders both streams
/// into the same slots, one after the other.
impl From<ShadowRay> for PathRay {
    #[inline]
    fn from(r: ShadowRay) -> PathRay {
        PathRay {
            org: r.org,
            dir: r.dir,
            throughput: r.contribution,
            prev_pdf: r.tfar,
            path: r.path,
            flags: r.layer,
        }
    }
}

/// The shadow ray a [`PathRay`] slot holds (the inverse of `From<ShadowRay> for PathRay`).
impl From<PathRay> for ShadowRay {
    #[inline]
    fn from(r: PathRay) -> ShadowRay {
        ShadowRay {
            org: r.org,
            dir: r.dir,
            contribution: r.throughput,
            tfar: r.prev_pdf,
            path: r.path,
            layer: r.flags,
        }
    }
}

impl ShadowRay {
    /// The layer the contribution counts in.
    #[inline]
    pub fn layer(&self) -> Layer {
        match self.layer {
            0 => Layer::Direct,
            1 => Layer::Specular,
            2 => Layer::Indirect,
            _ => Layer::Caustics,
        }
    }
}

/// What shading reads besides the ray: the scene, its lights, the samples' accumulators,
/// where each sample's random numbers come from and the camera's pixel footprint.
pub struct ShadeCtx<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// The camera's pixel footprint, for texture filtering.
    pub footprint: Footprint,
    /// Its emitters.
    pub lights: &'a Lights,
    /// The samples of the pass.
    pub accum: &'a PathAccum,
    /// Pixel order of the image.
    pub tiles: TileOrder,
    /// Samples per pixel.
    pub spp: u32,
    /// Index of the pass's first sample in the render.
    pub first: u64,
    /// Hashed random seed ([`super::sampler::seed_key`]).
    pub seed_key: u64,
    /// Maximum scattering events.
    pub max_depth: u32,
    /// Russian roulette starts here.
    pub rr_depth: u32,
    /// The caustic photon maps, one per sample of a pixel (`--caustics photons`); `None`:
    /// caustics by path tracing alone.
    pub photons: Option<&'a super::photon::PhotonMaps>,
}

impl ShadeCtx<'_> {
    /// The random stream of sample `path` of the pass.
    #[inline]
    pub fn rng(&self, path: u32) -> PathRng {
        PathRng::new(self.seed_key, self.first + path as u64)
    }
}

#[inline]
fn power2(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// Shades one traced ray (its hit is path vertex `depth + 1`; `hit` its surface, `None` for a
/// miss): credits what it found to its sample and returns the continuation and shadow rays it
/// spawns, untraced. Shading tasks build the hits of a whole cluster first, in a short loop
/// whose cache misses on the triangles overlap, then shade them.
#[inline]
pub fn shade(
    cx: &ShadeCtx,
    st: &PathRay,
    hit: Option<&SurfaceHit>,
    depth: u32,
) -> (Option<PathRay>, Option<ShadowRay>) {
    let scene = cx.scene;
    let tp = st.throughput;
    let arrive = |k: u32| {
        Layer::classify(
            k,
            st.flags & V1_SPECULAR != 0,
            st.flags & SPECULAR_AFTER_V1 != 0,
        )
    };
    let Some(h) = hit else {
        // Escaped to the sky: MIS-weighted against next-event estimation of the sky, except
        // after the camera or a specular bounce, which light sampling cannot reach. Not what
        // the sky's photons already carry (specular vertices only since a gather vertex).
        let carried = cx.photons.is_some_and(|m| m.sky)
            && depth > 0
            && chain_state(st.flags) == CHAIN_CAUSTIC;
        let (l, sky_pdf) = cx.lights.escape(st.dir);
        if l.max_element() > 0.0 && !carried {
            let w = if depth == 0 || st.prev_pdf == 0.0 {
                1.0
            } else {
                power2(st.prev_pdf, sky_pdf)
            };
            cx.accum.add(st.path, arrive(depth), tp * l * w);
        }
        return (None, None);
    };
    // Textured colours replace the constants at this point (an unnamed, texture-less copy).
    let textured;
    let mat = match h.material(scene) {
        m if m.has_color_textures() => {
            textured = m.at_uv(h.uv, h.uv_width);
            &textured
        }
        m => m,
    };
    // Emission, one-sided along the winding normal; not what the photon maps already carry.
    let chain = chain_state(st.flags);
    let photons = cx.photons;
    let carried = photons.is_some() && chain == CHAIN_CAUSTIC && depth > 0;
    if h.outside && mat.emission.max_element() > 0.0 && !carried {
        let w = if depth == 0 || st.prev_pdf == 0.0 {
            1.0
        } else {
            let dist = h.distance;
            let light_pdf =
                cx.lights.pdf_area(h.triangle as u32) * dist * dist / h.n_wind.dot(h.wo);
            power2(st.prev_pdf, light_pdf)
        };
        cx.accum.add(st.path, arrive(depth), tp * mat.emission * w);
    }
    if depth == 0 {
        cx.accum
            .set_aov(st.path, SurfaceHit::albedo(mat), h.ns, h.distance);
    }
    let k = depth + 1;
    if k > cx.max_depth {
        return (None, None);
    }
    // A gather vertex reads its caustic light from the photon map of its sample: paths of at
    // most `max_depth - k` specular bounces after it, as path tracing would have found.
    if let (Some(maps), false) = (photons, mat.is_specular()) {
        let map = maps.for_sample(cx.first + st.path as u64, cx.spp);
        let l = map.estimate(h.p, h.ng, cx.max_depth - k, |wi| {
            let cos = wi.dot(h.ns);
            if cos > 0.0 {
                bsdf::eval(mat, h.wo, wi, h.ns).0 / cos
            } else {
                Vec3::ZERO
            }
        });
        if l.max_element() > 0.0 {
            let layer = Layer::classify(k + 1, st.flags & V1_SPECULAR != 0, true);
            cx.accum.add(st.path, layer, tp * l);
        }
    }
    let u = cx.rng(st.path).vertex(k);
    // Next-event estimation towards an emitter (non-delta materials only).
    let shadow = next_event(cx.lights, mat, h.p, h.wo, h.ns, h.ng, &u).map(|ne| ShadowRay {
        org: ne.ray.org(),
        dir: ne.ray.dir(),
        contribution: if ne.delta {
            tp * ne.f * ne.radiance / ne.light_pdf
        } else {
            tp * ne.f * ne.radiance * (power2(ne.light_pdf, ne.bsdf_pdf) / ne.light_pdf)
        },
        tfar: ne.ray.tfar,
        path: st.path,
        layer: arrive(k) as u32,
    });
    // BSDF sample: the continuation ray.
    let Some(bs) = bsdf::sample_vertex(mat, h.wo, h.ns, h.ng, h.outside, &u) else {
        return (None, shadow);
    };
    let mut throughput = tp * bs.value;
    if k >= cx.rr_depth {
        let q = throughput.max_element().min(0.95);
        if !(u.roulette < q) {
            return (None, shadow);
        }
        throughput /= q;
    }
    if !(throughput.max_element() > 0.0) || !throughput.is_finite() {
        return (None, shadow);
    }
    let layers = if depth == 0 {
        if bs.specular {
            V1_SPECULAR
        } else {
            0
        }
    } else if bs.specular {
        st.flags | SPECULAR_AFTER_V1
    } else {
        st.flags
    };
    let flags = (layers & (V1_SPECULAR | SPECULAR_AFTER_V1))
        | next_chain(chain, bs.specular) << CHAIN_SHIFT;
    let ray = bsdf::continuation_ray(h.p, h.ng, bs.wi, 0);
    (
        Some(PathRay {
            org: ray.org(),
            dir: ray.dir(),
            throughput,
            prev_pdf: bs.pdf,
            path: st.path,
            flags,
        }),
        shadow,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shadow ray survives its stay in a path ray's slot bit for bit, odd floats included.
    #[test]
    fn shadow_rays_round_trip_through_path_ray_slots() {
        let odd = f32::from_bits(0x7fc0_1234); // a NaN with a payload
        let r = ShadowRay {
            org: Vec3::new(1.0, -0.0, 3.5),
            dir: Vec3::new(odd, f32::INFINITY, 1e-40),
            contribution: Vec3::new(0.25, 0.5, f32::MIN_POSITIVE),
            tfar: 0.999,
            path: 123_456,
            layer: 3,
        };
        let back = ShadowRay::from(PathRay::from(r));
        let bits = |s: &ShadowRay| {
            let v = [s.org, s.dir, s.contribution];
            let mut b: Vec<u32> = v
                .iter()
                .flat_map(|x| x.to_array())
                .map(f32::to_bits)
                .collect();
            b.extend([s.tfar.to_bits(), s.path, s.layer]);
            b
        };
        assert_eq!(bits(&back), bits(&r));
        assert_eq!(back.layer(), Layer::Caustics);
    }
}
