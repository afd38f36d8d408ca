//! The benchmark's ray workload: the secondary rays a render of the scene would trace, built
//! once and stored.
//!
//! Camera rays (one per pixel, jittered) are traced; at every primary hit the renderer's own
//! building blocks ([`SurfaceHit`], [`bsdf::sample`], [`next_event`], [`offset_origin`],
//! [`PathRng`]) make
//! the first bounce's continuation ray and its next-event shadow ray; the continuation rays are
//! traced and the second bounce's rays are made the same way. A scene without emitters gets
//! shadow rays towards a fixed sun direction instead (occlusion to infinity). The four streams
//! (`bounce1`, `shadow1`, `bounce2`, `shadow2`) are what the benchmark orders and traces.

use crate::backend::{Backend, StreamKind};
use crate::ray::{Ray, RayHit};
use crate::rayfile::{Columns, RayFile, RayLabel, StoredRay};
use crate::render::bsdf;
use crate::render::camera::Camera;
use crate::render::footprint::Footprint;
use crate::render::light::{next_event, Lights};
use crate::render::offset::offset_origin;
use crate::render::sampler::{seed_key, PathRng};
use crate::render::shade::SurfaceHit;
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;

/// Direction of the sun used for shadow rays when the scene has no emitter (towards the light).
pub const SUN_DIRECTION: Vec3 = Vec3::new(0.267_261_24, 0.801_783_7, 0.534_522_5);

/// What a stream's rays ask.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RayKind {
    /// Closest-hit queries (continuation rays), traced as 80-byte [`RayHit`] records.
    Closest,
    /// Occlusion queries (next-event shadow rays), traced as 48-byte [`Ray`] records.
    Shadow,
}

impl RayKind {
    /// `"closest"` or `"shadow"`.
    pub fn as_str(self) -> &'static str {
        match self {
            RayKind::Closest => "closest",
            RayKind::Shadow => "shadow",
        }
    }
}

/// One stored stream, in generation order (camera pixel order).
#[derive(Clone, Debug)]
pub struct Stream {
    /// `bounce1`, `shadow1`, `bounce2`, `shadow2` (a ray file's streams: its labels' names,
    /// [`RayLabel::name`]).
    pub name: String,
    /// Query type.
    pub kind: RayKind,
    /// The rays; `id` is the index in this vector.
    pub rays: Vec<Ray>,
    /// What the rays are (the stream's label in a ray file).
    pub label: RayLabel,
    /// Per ray, the length (world units) of the path segment that ended at its origin: the
    /// previous depth's hit distance (the camera ray's for `bounce1`/`shadow1`, the first
    /// bounce's for `bounce2`/`shadow2`); NaN where unknown. Empty = unknown for every ray.
    /// The termination-point ordering estimates where a ray ends from it.
    pub prev_len: Vec<f32>,
}

impl Stream {
    /// A stream of `rays` (ids = indices) labelled `label`, with no `prev_len`.
    pub fn new(label: RayLabel, rays: Vec<Ray>) -> Stream {
        Stream {
            name: label.name(),
            kind: if label.is_shadow() {
                RayKind::Shadow
            } else {
                RayKind::Closest
            },
            rays: rays
                .into_iter()
                .enumerate()
                .map(|(i, r)| Ray { id: i as u32, ..r })
                .collect(),
            label,
            prev_len: Vec::new(),
        }
    }

    /// `prev_len` of ray `i` (NaN when unknown).
    #[inline]
    pub fn prev_len_of(&self, i: usize) -> f32 {
        self.prev_len.get(i).copied().unwrap_or(f32::NAN)
    }
}

/// Knobs of [`Workload::build`].
#[derive(Clone, Copy, Debug)]
pub struct WorkloadParams {
    /// Upper bound on the total number of stored secondary rays (every camera path yields at
    /// most four: two bounces and their shadow rays).
    pub max_rays: usize,
    /// Image aspect ratio (width / height) of the camera.
    pub aspect: f32,
    /// Random seed (the renderer's `--seed`).
    pub seed: u32,
}

/// The stored workload.
#[derive(Clone, Debug)]
pub struct Workload {
    /// Camera image width used to spawn the paths.
    pub width: u32,
    /// Camera image height.
    pub height: u32,
    /// Camera rays traced (not part of the benchmark streams).
    pub camera_rays: usize,
    /// True when shadow rays go to the scene's emitters, false for the fixed sun direction.
    pub emitter_shadows: bool,
    /// The streams, in depth order.
    pub streams: Vec<Stream>,
}

impl Workload {
    /// Builds the workload of `scene`, tracing camera and first-bounce rays with `tracer`
    /// (Embree in the benchmark). Cost: two traced streams plus shading, linear in the rays.
    pub fn build(scene: &Scene, tracer: &dyn Backend, p: &WorkloadParams) -> Workload {
        let paths = (p.max_rays / 4).max(1);
        let aspect = if p.aspect.is_finite() && p.aspect > 0.0 {
            p.aspect
        } else {
            1.0
        };
        let width = ((paths as f64 * aspect as f64).sqrt().round() as usize).clamp(1, paths);
        let height = (paths / width).max(1);
        let camera = Camera::new(&scene.camera, width as u32, height as u32);
        let lights = Lights::new(scene, &scene.sky);
        let key = seed_key(p.seed);

        let mut primary: Vec<RayHit> = (0..width * height)
            .into_par_iter()
            .map(|pixel| {
                let (jx, jy) = PathRng::new(key, pixel as u64).pixel_jitter();
                let (x, y) = ((pixel % width) as u32, (pixel / width) as u32);
                let dir = camera.direction(x, y, jx, jy);
                RayHit::new(Ray::new(
                    camera.origin(),
                    dir,
                    0.0,
                    f32::INFINITY,
                    pixel as u32,
                ))
            })
            .collect();
        trace_chunks(tracer, &mut primary, StreamKind::Primary);

        let (bounce1, shadow1) = scatter_all(scene, &lights, &primary, 1, key);
        let mut traced1: Vec<RayHit> = bounce1.0.iter().map(|&r| RayHit::new(r)).collect();
        trace_chunks(tracer, &mut traced1, StreamKind::Unordered);
        // `traced1[i].ray.id` is the pixel of bounce-1 ray i.
        let (bounce2, shadow2) = scatter_all(scene, &lights, &traced1, 2, key);

        // Ids become stream indices (the pixel was only needed to seed the next bounce).
        let stream = |label, (v, prev_len): (Vec<Ray>, Vec<f32>)| Stream {
            prev_len,
            ..Stream::new(label, v)
        };
        Workload {
            width: width as u32,
            height: height as u32,
            camera_rays: primary.len(),
            emitter_shadows: !lights.is_empty(),
            streams: vec![
                stream(RayLabel::Bounce(1), bounce1),
                stream(RayLabel::Shadow(1), shadow1),
                stream(RayLabel::Bounce(2), bounce2),
                stream(RayLabel::Shadow(2), shadow2),
            ],
        }
    }

    /// The photon workload of `scene`: the photon rays of a render's first photon pass
    /// ([`crate::render::photon_rays`], `photons` photons, depth `max_depth`), one closest-hit
    /// stream per depth labelled `photon1`, `photon2`... (`photon1` leaves the emitters), each
    /// with its `prev_len`. No streams when the scene has no emissive triangle and a black sky.
    pub fn photons(
        scene: &Scene,
        tracer: &dyn Backend,
        photons: u32,
        max_depth: u32,
        seed: u32,
    ) -> Workload {
        let depths = crate::render::photon_rays(scene, tracer, seed, max_depth, photons);
        let streams = depths
            .into_iter()
            .enumerate()
            .map(|(d, (rays, prev_len))| Stream {
                prev_len,
                ..Stream::new(RayLabel::Photon((d + 1).min(255) as u8), rays)
            })
            .collect();
        Workload {
            width: 0,
            height: 0,
            camera_rays: 0,
            emitter_shadows: false,
            streams,
        }
    }

    /// The workload stored in a ray file: one stream per label (camera, then each depth's
    /// bounce and shadow rays, unlabelled rays last), each in file order. Shadow streams are
    /// occlusion queries, the others closest-hit queries.
    pub fn from_ray_file(file: &RayFile) -> Workload {
        let mut labels: Vec<RayLabel> = Vec::new();
        for r in &file.rays {
            if !labels.contains(&r.label) {
                labels.push(r.label);
            }
        }
        labels.sort_by_key(|l| l.stream_rank());
        let streams: Vec<Stream> = labels
            .into_iter()
            .map(|label| {
                let mine = file.rays.iter().filter(|r| r.label == label);
                let rays: Vec<Ray> = mine
                    .clone()
                    .map(|r| Ray::new(Vec3::from(r.org), Vec3::from(r.dir), r.tnear, r.tfar, 0))
                    .collect();
                let prev_len = if file.columns.prev_len {
                    mine.map(|r| r.prev_len).collect()
                } else {
                    Vec::new()
                };
                Stream {
                    prev_len,
                    ..Stream::new(label, rays)
                }
            })
            .collect();
        Workload {
            width: 0,
            height: 0,
            camera_rays: 0,
            emitter_shadows: streams
                .iter()
                .any(|s| s.kind == RayKind::Shadow && s.rays.iter().any(|r| r.tfar.is_finite())),
            streams,
        }
    }

    /// The workload as stored rays (streams one after another, each labelled), and the
    /// columns they need, for [`crate::rayfile::write`].
    pub fn to_stored_rays(&self) -> (Vec<StoredRay>, Columns) {
        let rays = self
            .streams
            .iter()
            .flat_map(|s| {
                s.rays.iter().enumerate().map(move |(i, r)| StoredRay {
                    org: r.org().to_array(),
                    tnear: r.tnear,
                    dir: r.dir().to_array(),
                    tfar: r.tfar,
                    label: s.label,
                    prev_len: s.prev_len_of(i),
                })
            })
            .collect();
        let columns = Columns {
            label: self.streams.iter().any(|s| s.label != RayLabel::Unlabelled),
            prev_len: self.streams.iter().any(|s| !s.prev_len.is_empty()),
        };
        (rays, columns)
    }

    /// The streams and their sizes, `"photon1 1000, photon2 80"`.
    pub fn stream_counts(&self) -> String {
        self.streams
            .iter()
            .map(|s| format!("{} {}", s.name, s.rays.len()))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Total stored rays over all streams.
    pub fn total_rays(&self) -> usize {
        self.streams.iter().map(|s| s.rays.len()).sum()
    }

    /// The first `n` rays of every stream at most (keeps test and profiling runs small).
    pub fn truncate_each(&mut self, n: usize) {
        for s in &mut self.streams {
            s.rays.truncate(n);
        }
    }
}

/// Traces `rays` in parallel chunks of 4096 (workload building only; not timed).
fn trace_chunks(tracer: &dyn Backend, rays: &mut [RayHit], kind: StreamKind) {
    rays.par_chunks_mut(4096)
        .for_each(|c| tracer.intersect(c, kind));
}

/// Rays of one stream with each ray's `prev_len`.
type WithPrevLen = (Vec<Ray>, Vec<f32>);

/// Shades every traced ray of `traced` (whose `ray.id` is its pixel) as scattering event `k`
/// and returns the continuation and shadow rays (their `id` = pixel), in input order, each
/// with the length of the traced segment it starts from.
fn scatter_all(
    scene: &Scene,
    lights: &Lights,
    traced: &[RayHit],
    k: u32,
    key: u64,
) -> (WithPrevLen, WithPrevLen) {
    let outs: Vec<(Option<Ray>, Option<Ray>)> = traced
        .par_iter()
        .map(|rh| scatter(scene, lights, rh, k, key))
        .collect();
    let mut next = (
        Vec::with_capacity(outs.len()),
        Vec::with_capacity(outs.len()),
    );
    let mut shadow = (
        Vec::with_capacity(outs.len()),
        Vec::with_capacity(outs.len()),
    );
    for ((n, s), rh) in outs.into_iter().zip(traced) {
        // The segment that ended at this vertex: hit distance times the direction's length.
        let len = rh.ray.tfar * rh.ray.dir().length();
        for (out, r) in [(&mut next, n), (&mut shadow, s)] {
            if let Some(r) = r {
                out.0.push(r);
                out.1.push(len);
            }
        }
    }
    (next, shadow)
}

/// One hit, shaded the way the renderer's `shade` makes rays: the NEE shadow ray (non-delta
/// materials; to an emitter, else to the sun) and the BSDF continuation ray.
fn scatter(
    scene: &Scene,
    lights: &Lights,
    rh: &RayHit,
    k: u32,
    key: u64,
) -> (Option<Ray>, Option<Ray>) {
    let Some(h) = SurfaceHit::new(scene, &Footprint::NONE, rh) else {
        return (None, None);
    };
    let pixel = rh.ray.id;
    let mat = h.material(scene);
    let u = PathRng::new(key, pixel as u64).vertex(k);
    let mut shadow = None;
    if !mat.is_specular() {
        if lights.is_empty() {
            if SUN_DIRECTION.dot(h.ng) > 0.0 {
                shadow = Some(Ray::new(
                    offset_origin(h.p, h.ng),
                    SUN_DIRECTION,
                    0.0,
                    f32::INFINITY,
                    pixel,
                ));
            }
        } else if let Some(ne) = next_event(lights, mat, h.p, h.wo, h.ns, h.ng, &u) {
            shadow = Some(Ray {
                id: pixel,
                ..ne.ray
            });
        }
    }
    let next = bsdf::sample_vertex(mat, h.wo, h.ns, h.ng, h.outside, &u)
        .map(|bs| bsdf::continuation_ray(h.p, h.ng, bs.wi, pixel));
    (next, shadow)
}
