//! The depth-by-depth path tracer of the paper.
//!
//! One pass holds at most `max_paths` paths (pixel-major, sample-minor). Per depth:
//! 1. [`order_stream`]: key and order the stored rays (generation / random / clustered) and
//!    build the ray records directly in slot order;
//! 2. [`trace_closest`]: trace them cluster by cluster, clusters in parallel;
//! 3. [`shade`]: shade every hit and *store* the next rays (BSDF continuation and next-event
//!    shadow rays) without tracing them;
//! 4. order and trace the shadow rays the same way ([`trace_shadows`]), and repeat with the
//!    continuation rays until every path has ended (max depth, Russian roulette).
//!
//! Payload travels by index (`Ray::id` = path index), so the order of tracing never changes a
//! result; contributions are summed per path in a fixed order and paths are added to the film
//! in path order, so every order and thread count gives a bit-identical image.

use super::bsdf;
use super::camera::Camera;
use super::film::{Film, Layer};
use super::light::{winding_normal, Lights};
use super::offset::offset_origin;
use super::sampler::{dim, PathRng};
use crate::backend::{Backend, StreamKind};
use crate::cluster::{Cluster, ClusterParams, Order, Ordering};
use crate::ray::{Ray, RayHit};
use crate::scene::{MaterialKind, Scene};
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// What to render and how to order the work.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Samples per pixel.
    pub spp: u32,
    /// Maximum number of scattering events per path (0 = emitters only, 1 = direct light).
    pub max_depth: u32,
    /// Russian roulette starts at this many scattering events.
    pub rr_depth: u32,
    /// Ray order of every depth.
    pub order: Order,
    /// Clustering knobs (clustered order).
    pub cluster: ClusterParams,
    /// Random seed.
    pub seed: u32,
    /// Most paths held by one pass (bounds memory: about 0.5 KiB per path).
    pub max_paths: usize,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 256,
            height: 256,
            spp: 16,
            max_depth: 8,
            rr_depth: 3,
            order: Order::Clustered,
            cluster: ClusterParams::default(),
            seed: 0,
            max_paths: 1 << 20,
        }
    }
}

impl RenderSettings {
    /// Checks every value, naming the bad one.
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 || self.width > 65536 || self.height > 65536 {
            return Err(format!(
                "image size {}x{} must be between 1x1 and 65536x65536",
                self.width, self.height
            ));
        }
        if self.spp == 0 || self.spp > 1 << 20 {
            return Err(format!("--spp {} must be between 1 and 1048576", self.spp));
        }
        if self.max_depth > 1024 {
            return Err(format!(
                "--max-depth {} must be at most 1024",
                self.max_depth
            ));
        }
        if self.max_paths == 0 {
            return Err("max paths per pass must be positive".into());
        }
        self.cluster.validate()
    }

    /// Bytes the film needs (sums of beauty, four layers, albedo, normal and depth, plus the
    /// means computed for output).
    pub fn film_bytes(&self) -> u64 {
        let pixels = self.width as u64 * self.height as u64;
        pixels * (2 * 7 * std::mem::size_of::<Vec3>() as u64 + 2 * 4)
    }

    /// The number of paths each pass may hold: `max_paths`, lowered so a pass fits in half of
    /// the memory left after the film. Fails (naming the sizes) when even the film does not fit.
    pub fn paths_per_pass(&self) -> Result<usize, String> {
        let Some(avail) = crate::memory::mem_available() else {
            return Ok(self.max_paths);
        };
        let film = self.film_bytes();
        if film > avail / 10 * 8 {
            return Err(format!(
                "image {}x{} needs {} for its film, but only {} of memory is available",
                self.width,
                self.height,
                crate::memory::gib(film),
                crate::memory::gib(avail)
            ));
        }
        let fit = ((avail - film) / 2 / PATH_BYTES) as usize;
        Ok(self.max_paths.min(fit.max(4096)))
    }
}

/// Upper bound of the bytes one path in flight costs: its state, its ray in the generation
/// list, the ordered stream record, its shading result, a shadow ray and the sort buffers.
pub const PATH_BYTES: u64 = (std::mem::size_of::<Path>()
    + 2 * std::mem::size_of::<Ray>()
    + std::mem::size_of::<RayHit>()
    + std::mem::size_of::<ShadeOut>()
    + std::mem::size_of::<ShadowRay>()
    + std::mem::size_of::<Ray>()
    + 4 * 16) as u64;

/// Counters of one depth, summed over passes.
#[derive(Clone, Debug, Default)]
pub struct DepthStats {
    /// Continuation (or camera) rays traced.
    pub rays: u64,
    /// Shadow rays traced.
    pub shadow_rays: u64,
    /// Clusters (work units) of the continuation rays.
    pub clusters: u64,
    /// Largest cluster.
    pub max_cluster: u64,
    /// Seconds spent ordering (keys, sort, building records), continuation + shadow.
    pub order_s: f64,
    /// Seconds spent tracing, continuation + shadow.
    pub trace_s: f64,
    /// Seconds spent shading and applying results.
    pub shade_s: f64,
}

/// Counters of a whole render.
#[derive(Clone, Debug, Default)]
pub struct RenderStats {
    /// Per depth (index 0 = camera rays).
    pub depths: Vec<DepthStats>,
    /// Number of passes.
    pub passes: usize,
    /// Wall-clock seconds of the render.
    pub seconds: f64,
}

impl RenderStats {
    /// All rays traced (continuation + shadow).
    pub fn total_rays(&self) -> u64 {
        self.depths.iter().map(|d| d.rays + d.shadow_rays).sum()
    }

    /// Seconds spent (ordering, tracing, shading), summed over depths.
    pub fn stage_seconds(&self) -> (f64, f64, f64) {
        self.depths.iter().fold((0.0, 0.0, 0.0), |a, d| {
            (a.0 + d.order_s, a.1 + d.trace_s, a.2 + d.shade_s)
        })
    }
}

/// State of one path sample.
#[derive(Clone, Copy, Debug)]
struct Path {
    pixel: u32,
    sample: u32,
    throughput: Vec3,
    /// Solid-angle pdf of the BSDF sample that made the current ray; 0 = delta or camera.
    prev_pdf: f32,
    v1_specular: bool,
    specular_after_v1: bool,
    beauty: Vec3,
    layers: [Vec3; 4],
    albedo: Vec3,
    normal: Vec3,
    depth: f32,
}

impl Path {
    #[inline]
    fn add(&mut self, c: Vec3, layer: Layer) {
        self.beauty += c;
        self.layers[layer as usize] += c;
    }
}

/// What shading one hit produced.
#[derive(Clone, Copy, Debug, Default)]
struct ShadeOut {
    emitted: Vec3,
    emitted_layer: u8,
    aov: Option<(Vec3, Vec3, f32)>,
    next: Option<NextRay>,
    shadow: Option<ShadowRay>,
}

#[derive(Clone, Copy, Debug)]
struct NextRay {
    ray: Ray,
    throughput: Vec3,
    pdf: f32,
    v1_specular: bool,
    specular_after_v1: bool,
}

#[derive(Clone, Copy, Debug)]
struct ShadowRay {
    ray: Ray,
    contribution: Vec3,
    layer: Layer,
    path: u32,
}

/// Per-pass buffers reused from depth to depth.
#[derive(Default)]
struct Buffers {
    stream: Vec<RayHit>,
    outs: Vec<ShadeOut>,
    shadows: Vec<ShadowRay>,
    shadow_stream: Vec<Ray>,
}

fn layer_from(i: u8) -> Layer {
    match i {
        1 => Layer::Specular,
        2 => Layer::Indirect,
        3 => Layer::Caustics,
        _ => Layer::Direct,
    }
}

/// Scene data the stages read.
struct Ctx<'a> {
    scene: &'a Scene,
    lights: &'a Lights,
    settings: &'a RenderSettings,
}

/// Renders `scene` with `backend`. `on_pass(done, total)` is called after every pass.
pub fn render(
    scene: &Scene,
    backend: &dyn Backend,
    settings: &RenderSettings,
    on_pass: &mut dyn FnMut(usize, usize),
) -> Result<(Film, RenderStats), String> {
    settings.validate()?;
    settings.paths_per_pass()?;
    let start = Instant::now();
    let lights = Lights::new(scene);
    let ctx = Ctx {
        scene,
        lights: &lights,
        settings,
    };
    let camera = Camera::new(&scene.camera, settings.width, settings.height);
    let mut film = Film::new(settings.width, settings.height);
    let items = film.pixels() as u64 * settings.spp as u64;
    let per_pass = settings.paths_per_pass()?.max(1) as u64;
    let passes = items.div_ceil(per_pass) as usize;
    let mut stats = RenderStats {
        passes,
        ..Default::default()
    };
    for pass in 0..passes {
        let first = pass as u64 * per_pass;
        let last = (first + per_pass).min(items);
        render_pass(&ctx, backend, &camera, first, last, &mut film, &mut stats);
        on_pass(pass + 1, passes);
    }
    film.spp = settings.spp;
    stats.seconds = start.elapsed().as_secs_f64();
    Ok((film, stats))
}

fn render_pass(
    ctx: &Ctx,
    backend: &dyn Backend,
    camera: &Camera,
    first: u64,
    last: u64,
    film: &mut Film,
    stats: &mut RenderStats,
) {
    let s = ctx.settings;
    let spp = s.spp as u64;
    let (mut paths, mut active): (Vec<Path>, Vec<Ray>) = (first..last)
        .into_par_iter()
        .map(|item| {
            let pixel = (item / spp) as u32;
            let sample = (item % spp) as u32;
            let rng = PathRng::new(s.seed, pixel, sample);
            let (x, y) = (pixel % s.width, pixel / s.width);
            let dir = camera.direction(x, y, rng.get(0, dim::PIXEL_X), rng.get(0, dim::PIXEL_Y));
            let path = Path {
                pixel,
                sample,
                throughput: Vec3::ONE,
                prev_pdf: 0.0,
                v1_specular: false,
                specular_after_v1: false,
                beauty: Vec3::ZERO,
                layers: [Vec3::ZERO; 4],
                albedo: Vec3::ZERO,
                normal: Vec3::ZERO,
                depth: 0.0,
            };
            let ray = Ray::new(
                camera.origin(),
                dir,
                0.0,
                f32::INFINITY,
                (item - first) as u32,
            );
            (path, ray)
        })
        .unzip();

    let bounds = ctx.scene.mesh.bounds();
    let mut buffers = Buffers::default();
    let mut depth = 0u32;
    while !active.is_empty() {
        if stats.depths.len() <= depth as usize {
            stats.depths.push(DepthStats::default());
        }
        let mut ds = std::mem::take(&mut stats.depths[depth as usize]);
        let salt = (s.seed as u64) << 32 | depth as u64;

        // (2) order the stored rays, building records directly in slot order.
        let t0 = Instant::now();
        let ordering = order_stream(&active, s, &bounds, salt, &mut buffers.stream);
        ds.order_s += t0.elapsed().as_secs_f64();
        ds.rays += active.len() as u64;
        ds.clusters += ordering.clusters.len() as u64;
        ds.max_cluster = ds.max_cluster.max(ordering.stats.max_cluster as u64);

        // (3) trace cluster by cluster.
        let t1 = Instant::now();
        trace_closest(
            backend,
            &mut buffers.stream,
            &ordering.clusters,
            s.order,
            depth == 0,
        );
        ds.trace_s += t1.elapsed().as_secs_f64();

        // (1, next depth) shade the hits in slot order, storing the new rays. Results are
        // applied per path, so the slot order never changes what a path accumulates.
        let t2 = Instant::now();
        buffers.outs.clear();
        buffers.outs.par_extend(
            buffers
                .stream
                .par_iter()
                .map(|rh| shade(ctx, &paths[rh.ray.id as usize], rh, depth)),
        );
        let mut next: Vec<Ray> = Vec::with_capacity(active.len());
        buffers.shadows.clear();
        for (rh, out) in buffers.stream.iter().zip(&buffers.outs) {
            let id = rh.ray.id;
            let p = &mut paths[id as usize];
            p.add(out.emitted, layer_from(out.emitted_layer));
            if let Some((a, n, d)) = out.aov {
                p.albedo = a;
                p.normal = n;
                p.depth = d;
            }
            if let Some(mut sh) = out.shadow {
                sh.path = id;
                buffers.shadows.push(sh);
            }
            if let Some(nx) = out.next {
                p.throughput = nx.throughput;
                p.prev_pdf = nx.pdf;
                p.v1_specular = nx.v1_specular;
                p.specular_after_v1 = nx.specular_after_v1;
                let mut r = nx.ray;
                r.id = id;
                next.push(r);
            }
        }
        ds.shade_s += t2.elapsed().as_secs_f64();

        // Shadow rays of this depth: ordered and traced the same way.
        if !buffers.shadows.is_empty() {
            let (order_s, trace_s) = trace_shadows(
                backend,
                &buffers.shadows,
                s,
                &bounds,
                salt ^ 0x5bd1e995,
                &mut buffers.shadow_stream,
            );
            ds.order_s += order_s;
            ds.trace_s += trace_s;
            ds.shadow_rays += buffers.shadows.len() as u64;
            for r in &buffers.shadow_stream {
                if !r.is_occluded() {
                    let sh = &buffers.shadows[r.id as usize];
                    paths[sh.path as usize].add(sh.contribution, sh.layer);
                }
            }
        }
        stats.depths[depth as usize] = ds;
        active = next;
        depth += 1;
    }

    // Paths are in (pixel, sample) order: adding them in order keeps sums deterministic.
    for p in &paths {
        let i = p.pixel as usize;
        film.beauty[i] += p.beauty;
        for l in 0..4 {
            film.layers[l][i] += p.layers[l];
        }
        film.albedo[i] += p.albedo;
        film.normal[i] += p.normal;
        film.depth[i] += p.depth;
        let _ = p.sample;
    }
}

/// Orders `rays` and builds their records in slot order into `stream` (reused between depths
/// so its pages stay mapped).
fn order_stream(
    rays: &[Ray],
    s: &RenderSettings,
    bounds: &crate::scene::Aabb,
    salt: u64,
    stream: &mut Vec<RayHit>,
) -> Ordering {
    let ordering = Ordering::compute(s.order, &s.cluster, bounds, rays.len(), salt, |i| {
        (rays[i].org(), rays[i].dir())
    });
    stream.clear();
    stream.par_extend(
        (0..rays.len())
            .into_par_iter()
            .map(|slot| RayHit::new(rays[ordering.source(slot)])),
    );
    ordering
}

/// Cuts `items` into the disjoint slices of `clusters` (which partition it in order).
pub fn split_clusters<'a, T>(mut items: &'a mut [T], clusters: &[Cluster]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(clusters.len());
    for c in clusters {
        let (head, tail) = std::mem::take(&mut items).split_at_mut(c.len as usize);
        out.push(head);
        items = tail;
    }
    out
}

/// Traces an ordered stream, clusters in parallel.
pub fn trace_closest(
    backend: &dyn Backend,
    stream: &mut [RayHit],
    clusters: &[Cluster],
    order: Order,
    primary: bool,
) {
    split_clusters(stream, clusters)
        .into_par_iter()
        .for_each(|c| match (order, primary) {
            (Order::Random, _) => backend.intersect(c, StreamKind::Unordered),
            (_, true) => backend.intersect(c, StreamKind::Primary),
            (Order::Clustered, false) => backend.intersect_cluster(c),
            (Order::Generation, false) => backend.intersect(c, StreamKind::Unordered),
        });
}

/// Orders and traces shadow rays into `stream` (slot order; `Ray::id` = index into
/// `shadows`); returns the seconds spent ordering and tracing.
fn trace_shadows(
    backend: &dyn Backend,
    shadows: &[ShadowRay],
    s: &RenderSettings,
    bounds: &crate::scene::Aabb,
    salt: u64,
    stream: &mut Vec<Ray>,
) -> (f64, f64) {
    let t0 = Instant::now();
    let ordering = Ordering::compute(s.order, &s.cluster, bounds, shadows.len(), salt, |i| {
        (shadows[i].ray.org(), shadows[i].ray.dir())
    });
    stream.clear();
    stream.par_extend((0..shadows.len()).into_par_iter().map(|slot| {
        let src = ordering.source(slot);
        let mut r = shadows[src].ray;
        r.id = src as u32;
        r
    }));
    let order_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    split_clusters(stream, &ordering.clusters)
        .into_par_iter()
        .for_each(|c| match s.order {
            Order::Clustered => backend.occluded_cluster(c),
            _ => backend.occluded(c, StreamKind::Unordered),
        });
    (order_s, t1.elapsed().as_secs_f64())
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

/// Shades one traced ray of path `path` at `depth` (its hit is path vertex `depth + 1`).
fn shade(ctx: &Ctx, path: &Path, rh: &RayHit, depth: u32) -> ShadeOut {
    let scene = ctx.scene;
    let s = ctx.settings;
    let mut out = ShadeOut::default();
    let tp = path.throughput;
    let arrive = |k: u32| Layer::classify(k, path.v1_specular, path.specular_after_v1) as u8;
    if !rh.is_hit() {
        out.emitted = tp * scene.environment;
        out.emitted_layer = arrive(depth);
        if depth == 0 {
            out.aov = Some((Vec3::ZERO, Vec3::ZERO, 0.0));
        }
        return out;
    }
    let t = rh.hit.prim_id as usize;
    let mat = &scene.materials[scene.mesh.material_ids[t] as usize];
    let ray_dir = rh.ray.dir();
    let dir_len = ray_dir.length();
    let wo = -ray_dir / dir_len;
    let [a, b, c] = scene.mesh.triangle(t);
    let (u, v) = (rh.hit.u, rh.hit.v);
    let p = a * (1.0 - u - v) + b * u + c * v;
    let wn = winding_normal(scene, t);
    let n_wind = wn.try_normalize().unwrap_or(Vec3::Z);
    let outside = n_wind.dot(wo) > 0.0;
    let ng = if outside { n_wind } else { -n_wind };
    let mut ns = scene.mesh.shading_normal(t, u, v).unwrap_or(n_wind);
    if ns.dot(ng) < 0.0 {
        ns = -ns;
    }
    // Emission, one-sided along the winding normal.
    if outside && mat.emission.max_element() > 0.0 {
        let w = if depth == 0 || path.prev_pdf == 0.0 {
            1.0
        } else {
            let dist = rh.ray.tfar * dir_len;
            let light_pdf = ctx.lights.pdf_area(t as u32) * dist * dist / n_wind.dot(wo);
            power2(path.prev_pdf, light_pdf)
        };
        out.emitted = tp * mat.emission * w;
        out.emitted_layer = arrive(depth);
    }
    if depth == 0 {
        let albedo = match mat.kind {
            MaterialKind::Diffuse | MaterialKind::Glossy => mat.diffuse,
            MaterialKind::Mirror => mat.specular,
            MaterialKind::Dielectric => mat.transmission,
        };
        out.aov = Some((albedo, ns, rh.ray.tfar * dir_len));
    }
    let k = depth + 1;
    if k > s.max_depth {
        return out;
    }
    let rng = PathRng::new(s.seed, path.pixel, path.sample);
    // Next-event estimation towards an emitter (non-delta materials only).
    if !mat.is_specular() {
        if let Some(ls) = ctx.lights.sample(
            scene,
            rng.get(k, dim::LIGHT_PICK),
            rng.get(k, dim::LIGHT_U),
            rng.get(k, dim::LIGHT_V),
        ) {
            let d = ls.point - p;
            let dist2 = d.length_squared();
            let wi = d / dist2.sqrt();
            let cos_l = -wi.dot(ls.normal);
            if cos_l > 0.0 && wi.dot(ng) > 0.0 && dist2 > 0.0 {
                let (f, bsdf_pdf) = bsdf::eval(mat, wo, wi, ns);
                let light_pdf = ls.pdf_area * dist2 / cos_l;
                if f.max_element() > 0.0 && light_pdf > 0.0 && light_pdf.is_finite() {
                    let w = power2(light_pdf, bsdf_pdf);
                    let org = offset_origin(p, ng);
                    let target = offset_origin(ls.point, ls.normal);
                    out.shadow = Some(ShadowRay {
                        ray: Ray::new(org, target - org, 0.0, 1.0 - 1e-4, 0),
                        contribution: tp * f * ls.radiance * (w / light_pdf),
                        layer: layer_from(arrive(k)),
                        path: 0,
                    });
                }
            }
        }
    }
    // BSDF sample: the continuation ray.
    let Some(bs) = bsdf::sample(
        mat,
        wo,
        ns,
        ng,
        outside,
        rng.get(k, dim::BSDF_LOBE),
        rng.get(k, dim::BSDF_U),
        rng.get(k, dim::BSDF_V),
    ) else {
        return out;
    };
    let mut throughput = tp * bs.value;
    if k >= s.rr_depth {
        let q = throughput.max_element().min(0.95);
        if !(rng.get(k, dim::ROULETTE) < q) {
            return out;
        }
        throughput /= q;
    }
    if !(throughput.max_element() > 0.0) || !throughput.is_finite() {
        return out;
    }
    let (v1_specular, specular_after_v1) = if depth == 0 {
        (bs.specular, false)
    } else {
        (path.v1_specular, path.specular_after_v1 || bs.specular)
    };
    let side = if bs.wi.dot(ng) > 0.0 { ng } else { -ng };
    out.next = Some(NextRay {
        ray: Ray::new(offset_origin(p, side), bs.wi, 0.0, f32::INFINITY, 0),
        throughput,
        pdf: bs.pdf,
        v1_specular,
        specular_after_v1,
    });
    out
}
