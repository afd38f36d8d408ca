//! The depth-by-depth path tracer of the paper: one pass of samples through every depth.
//!
//! A pass holds at most `max_paths` path samples, numbered in tile order (pixel by pixel, the
//! samples of a pixel together; [`super::frame`] cuts the image into passes). Per depth, the
//! stages read one stream and write the next:
//! 1. **order** the stored continuation rays ([`StreamOrder`]: generation, random or the
//!    paper's clusters; their keys were computed where they were born);
//! 2. **trace and shade, cluster by cluster, clusters in parallel**: each task traces its
//!    cluster's rays as one stream and shades every hit at once, while the cluster's nodes,
//!    triangles and hits are still in cache; shading credits emission to the sample and
//!    *stores* the rays the vertex spawns (continuation and shadow rays, with their cluster
//!    keys) untraced, packed at the start of the task's own region of the born buffers;
//! 3. **order and trace the shadow rays** the same way (or with their parent cluster),
//!    crediting each unblocked one's light;
//! 4. repeat with the continuation rays until every path has ended.
//!
//! Depth 0 is the camera: each task makes the camera rays of a run of samples in tile order
//! and traces them as they come (one coherent stream; no sort).
//!
//! Results never depend on the order: a ray carries its path's state and sample index, random
//! numbers are a function of (sample, vertex), every sample's contributions arrive in depth
//! order, and the samples of a pixel are added to the film in sample order. So every order,
//! thread count and pass split gives a bit-identical image.

use super::accum::PathAccum;
use super::camera::Camera;
use super::footprint::Footprint;
use super::light::Lights;
use super::settings::{DepthStats, RenderSettings};
use super::shade::{shade, Fetched, PathRay, ShadeCtx, ShadowRay, SurfaceHit};
use super::tiles::TileOrder;
use crate::backend::{Backend, StreamKind};
use crate::cluster::{split_clusters, Cluster, KeyBuilder, Order, StreamOrder};
use crate::error::Error;
use crate::ray::{Ray, RayHit};
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// Upper bound of the bytes one path in flight costs: its accumulators, its continuation ray in
/// the current and the next stream with their keys, and the order's sort words (196 bytes). A
/// shadow ray with clusters of its own (random order, `shadow_clusters`) adds its record and
/// key (52 bytes; it is ordered into the continuation rays' slots, with their sort words).
pub const PATH_BYTES: u64 =
    (PathAccum::BYTES + 2 * (std::mem::size_of::<PathRay>() + 4) + 2 * 8) as u64;

/// What a shadow ray with clusters of its own adds to [`PATH_BYTES`].
pub const OWN_SHADOW_BYTES: u64 = (std::mem::size_of::<ShadowRay>() + 4) as u64;

/// What every pass of a render reads.
pub(super) struct Shared<'a> {
    pub(super) scene: &'a crate::scene::Scene,
    pub(super) lights: &'a Lights,
    pub(super) backend: &'a dyn Backend,
    pub(super) settings: &'a RenderSettings,
    pub(super) camera: &'a Camera,
    pub(super) bounds: &'a crate::scene::Aabb,
    pub(super) tiles: TileOrder,
    pub(super) seed_key: u64,
    /// Samples per camera-ray stream; streams start at its multiples in the render's sample
    /// numbers, so every order and range traces the same camera streams.
    pub(super) camera_unit: u64,
    /// The caustic photon maps camera paths read (`--caustics photons`).
    pub(super) photons: Option<&'a super::photon::PhotonMaps>,
}

/// One pass's buffers and sample accumulators, reused from pass to pass, and the render's
/// photon maps, reused by each of its ranges.
#[derive(Default)]
pub(super) struct PassState {
    buf: PassBuffers,
    pub(super) accum: PathAccum,
    pub(super) photons: Option<(super::photon::MapsKey, super::photon::PhotonMaps)>,
}

/// Called after every depth of a pass with the depth, its counters and the paths still live.
pub(super) type AfterDepth<'a> = dyn FnMut(usize, &DepthStats, usize) -> Result<(), Error> + 'a;

/// What the shading stage does with each traced ray of a stream: the camera paths' [`shade`],
/// or a photon's deposit and bounce ([`super::photon`]). Both run through the same depth loop
/// (order, trace cluster by cluster, shade, store the spawned rays with their keys).
pub(super) trait Vertex: Sync {
    /// What a cluster task collects besides the rays it spawns (photon deposits); `()` for
    /// camera paths.
    type Out: Default + Send;
    /// Shades one traced ray whose hit is vertex `depth + 1` (`hit` `None` for a miss) and
    /// returns the continuation and shadow rays it spawns, untraced.
    fn shade(
        &self,
        st: &PathRay,
        hit: Option<&SurfaceHit>,
        depth: u32,
        out: &mut Self::Out,
    ) -> (Option<PathRay>, Option<ShadowRay>);
}

/// Camera paths: [`shade`] with the pass's [`ShadeCtx`].
struct CameraPaths<'a>(&'a ShadeCtx<'a>);

impl Vertex for CameraPaths<'_> {
    type Out = ();
    #[inline]
    fn shade(
        &self,
        st: &PathRay,
        hit: Option<&SurfaceHit>,
        depth: u32,
        _: &mut (),
    ) -> (Option<PathRay>, Option<ShadowRay>) {
        shade(self.0, st, hit, depth)
    }
}

/// Stored rays a stream starts from, written in chunks of this many (one region each).
const EMIT_CHUNK: usize = 4096;

impl Shared<'_> {
    /// Runs samples `first..last` through every depth.
    /// `batch`: the pass is a pixel-order batch run inside one task.
    pub(super) fn run_pass(
        &self,
        st: &mut PassState,
        first: u64,
        last: u64,
        batch: bool,
        after: &mut AfterDepth,
    ) -> Result<(), Error> {
        let s = self.settings;
        let n = (last - first) as usize;
        st.buf.reset(n, s.order, s.own_shadow_clusters());
        st.accum.reset(n);
        let cx = ShadeCtx {
            scene: self.scene,
            footprint: Footprint::new(self.camera, s.spp, s.texture_filter),
            lights: self.lights,
            accum: &st.accum,
            tiles: self.tiles,
            spp: s.spp,
            first,
            seed_key: self.seed_key,
            max_depth: s.max_depth,
            rr_depth: s.rr_depth,
            photons: self.photons,
        };
        let pass = PassCtx {
            min_tasks: if batch { usize::MAX } else { 1 },
            cx: &cx,
            backend: self.backend,
            settings: s,
            camera: self.camera,
            bounds: self.bounds,
            camera_unit: self.camera_unit,
        };
        let mut depth = 0u32;
        let mut live = n;
        let paths = CameraPaths(&cx);
        while live > 0 {
            let (ds, _) = pass.depth(&mut st.buf, depth, n, &paths);
            live = st.buf.live();
            after(depth as usize, &ds, live)?;
            depth += 1;
        }
        Ok(())
    }

    /// Runs a stream of `n` rays that start on surfaces rather than at the camera (photons
    /// leaving emitters) through every depth from 1, shaded by `v`: `emit(i)` makes ray `i`
    /// (or none). The rays are stored, keyed and ordered like any continuation rays. Returns
    /// each depth's counters (index 0 = the emitted rays) and what the tasks collected.
    pub(super) fn run_emitted<V: Vertex>(
        &self,
        st: &mut PassState,
        cx: &ShadeCtx,
        n: usize,
        emit: impl Fn(u32) -> Option<PathRay> + Sync,
        v: &V,
    ) -> (Vec<DepthStats>, Vec<V::Out>) {
        let s = self.settings;
        let buf = &mut st.buf;
        buf.reset(n, s.order, s.own_shadow_clusters());
        let kb = KeyBuilder::new(&s.cluster, self.bounds, n);
        let clustered = s.order == Order::Clustered;
        let t0 = Instant::now();
        let emit_chunk = |c: usize, rays: &mut [PathRay]| {
            let mut k = 0;
            for i in 0..rays.len() {
                if let Some(r) = emit((c * EMIT_CHUNK + i) as u32) {
                    rays[k] = r;
                    k += 1;
                }
            }
            k
        };
        let born = &mut buf.born[..n];
        let counts: Vec<u32> = if clustered {
            let keys = &mut buf.keys[..n];
            (
                born.par_chunks_mut(EMIT_CHUNK),
                keys.par_chunks_mut(EMIT_CHUNK),
            )
                .into_par_iter()
                .enumerate()
                .map(|(c, (rays, keys))| {
                    let k = emit_chunk(c, rays);
                    kb.keys_into(&rays[..k], &mut keys[..k], |r: &PathRay| (r.org, r.dir));
                    k as u32
                })
                .collect()
        } else {
            born.par_chunks_mut(EMIT_CHUNK)
                .enumerate()
                .map(|(c, rays)| emit_chunk(c, rays) as u32)
                .collect()
        };
        buf.key_bits = kb.key_bits();
        buf.regions.clear();
        buf.regions
            .extend(counts.iter().enumerate().map(|(c, &len)| Cluster {
                start: (c * EMIT_CHUNK) as u32,
                len,
            }));
        let emitted = DepthStats {
            rays: counts.iter().map(|&c| u64::from(c)).sum(),
            shade_s: secs(t0, Instant::now()),
            ..DepthStats::default()
        };
        let pass = PassCtx {
            min_tasks: 1,
            cx,
            backend: self.backend,
            settings: s,
            camera: self.camera,
            bounds: self.bounds,
            camera_unit: self.camera_unit,
        };
        let mut depths = vec![emitted];
        let mut outs = Vec::new();
        let mut depth = 1;
        while buf.live() > 0 {
            let (ds, o) = pass.depth(buf, depth, n, v);
            depths.push(ds);
            outs.extend(o);
            depth += 1;
        }
        (depths, outs)
    }
}

/// A pass's streams, allocated once per render and reused by every depth and pass.
#[derive(Default)]
struct PassBuffers {
    /// Continuation rays born by the last depth and their keys; once they are ordered, the
    /// shading tasks write the next depth's into the same buffers.
    born: Vec<PathRay>,
    keys: Vec<u32>,
    /// The significant bits of `keys`: those of the key builder that made them (its origin grid
    /// depends on the ray count of the depth that spawned them, with `--cluster-cells 0`), not
    /// of a builder for the pass.
    key_bits: u32,
    /// Runs of `born` that hold rays.
    regions: Vec<Cluster>,
    /// The continuation rays in slot order; once they are shaded, the shadow rays in slot
    /// order (as `PathRay`s field for field, see `From<ShadowRay> for PathRay`). One order for
    /// both streams: the continuation rays' slots are dead by the time the shadow rays are
    /// ordered, and a second set of slots would be ~45 MB more fresh pages per render of 1M
    /// paths (BENCHMARKS.md, "first touch").
    order: StreamOrder<PathRay>,
    /// Shadow rays with clusters of their own (random order, `shadow_clusters`).
    shadows: Vec<ShadowRay>,
    shadow_keys: Vec<u32>,
    shadow_regions: Vec<Cluster>,
}

impl PassBuffers {
    /// Sizes the buffers for passes of `n` samples: the continuation rays always, their keys
    /// for the clustered order, the shadow buffer only when shadow rays get clusters of their
    /// own.
    fn reset(&mut self, n: usize, order: Order, own_shadows: bool) {
        let keys = order == Order::Clustered;
        let (kn, sn) = (if keys { n } else { 0 }, if own_shadows { n } else { 0 });
        let skn = if keys { sn } else { 0 };
        // Written by every depth, read in cluster order: huge pages (see `memory::huge_vec`).
        crate::memory::reserve_huge(&mut self.born, n);
        crate::memory::reserve_huge(&mut self.keys, kn);
        crate::memory::reserve_huge(&mut self.shadows, sn);
        crate::memory::reserve_huge(&mut self.shadow_keys, skn);
        // First writes in parallel (`memory::resize_parallel`): these are fresh pages.
        crate::memory::resize_parallel(&mut self.born, n, PathRay::default);
        crate::memory::resize_parallel(&mut self.keys, kn, || 0);
        crate::memory::resize_parallel(&mut self.shadows, sn, ShadowRay::default);
        crate::memory::resize_parallel(&mut self.shadow_keys, skn, || 0);
        self.order.reserve(n, order != Order::Generation);
        self.regions.clear();
        self.shadow_regions.clear();
    }

    /// Paths still going after the last depth: the continuation rays stored for the next.
    fn live(&self) -> usize {
        self.regions.iter().map(|r| r.len as usize).sum()
    }
}

/// Seconds per stage of the cluster tasks, summed over tasks.
#[derive(Clone, Copy, Debug, Default)]
struct TaskTimes {
    gather: f64,
    trace: f64,
    shade: f64,
}

impl TaskTimes {
    fn sum(a: TaskTimes, b: TaskTimes) -> TaskTimes {
        TaskTimes {
            gather: a.gather + b.gather,
            trace: a.trace + b.trace,
            shade: a.shade + b.shade,
        }
    }
}

/// What one cluster task wrote: its continuation and shadow rays, its times and what its
/// vertices collected.
#[derive(Clone, Copy, Debug, Default)]
struct TaskOut<O> {
    next: u32,
    shadows: u32,
    times: TaskTimes,
    out: O,
}

/// A cluster task's gather buffers, one set per worker thread, reused by every task.
#[derive(Default)]
struct Scratch {
    fetched: Vec<Option<Fetched>>,
    hits: Vec<Option<SurfaceHit>>,
    states: Vec<PathRay>,
    records: Vec<RayHit>,
    shadows: Vec<ShadowRay>,
    shadow_records: Vec<Ray>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// Runs `f` on this thread's scratch. A backend that uses rayon inside its trace lets this
/// thread run another cluster task while the scratch is borrowed; that nested task gets a fresh
/// scratch of its own instead of failing to borrow it (the common case borrows, as before).
fn with_scratch<R>(f: impl FnOnce(&mut Scratch) -> R) -> R {
    SCRATCH.with(|c| match c.try_borrow_mut() {
        Ok(mut sc) => f(&mut sc),
        Err(_) => f(&mut Scratch::default()),
    })
}

struct PassCtx<'a> {
    /// Smallest number of cluster tasks a worker takes at once: all of them for a pixel-order
    /// batch (one task already runs it; splitting would only add synchronisation).
    min_tasks: usize,
    cx: &'a ShadeCtx<'a>,
    backend: &'a dyn Backend,
    settings: &'a RenderSettings,
    camera: &'a Camera,
    bounds: &'a crate::scene::Aabb,
    camera_unit: u64,
}

#[inline]
fn secs(a: Instant, b: Instant) -> f64 {
    (b - a).as_secs_f64()
}

/// Splits a stage's wall-clock seconds between its parts in proportion to the time the tasks
/// spent in each, so the parts add up to the stage.
fn split_stage(wall: f64, t: TaskTimes) -> TaskTimes {
    let total = t.gather + t.trace + t.shade;
    if total > 0.0 {
        TaskTimes {
            gather: wall * t.gather / total,
            trace: wall * t.trace / total,
            shade: wall * t.shade / total,
        }
    } else {
        TaskTimes::default()
    }
}

impl PassCtx<'_> {
    /// True when shadow rays are ordered into clusters of their own; otherwise each cluster
    /// task traces the shadow rays it spawned right after shading, as one stream.
    fn own_shadow_clusters(&self) -> bool {
        self.settings.own_shadow_clusters()
    }

    /// Runs depth `depth` of a pass of `n` samples: orders the stored rays (none at depth 0),
    /// traces and shades them cluster by cluster, and traces and credits the shadow rays.
    /// Leaves the next depth's rays in `buf.born`.
    fn depth<V: Vertex>(
        &self,
        buf: &mut PassBuffers,
        depth: u32,
        n: usize,
        v: &V,
    ) -> (DepthStats, Vec<V::Out>) {
        let s = self.settings;
        let mut ds = DepthStats::default();
        let salt = (s.seed as u64) << 32 | depth as u64;

        // (1) Order. Camera rays are made in tile order and traced as they come.
        let t0 = Instant::now();
        let camera_units: Vec<Cluster>;
        let units: &[Cluster] = if depth == 0 {
            camera_units = camera_streams(self.cx.first, n, self.camera_unit);
            &camera_units
        } else {
            buf.order.order(
                s.order,
                &s.cluster,
                salt,
                buf.key_bits,
                &buf.born,
                &buf.keys,
                &buf.regions,
            );
            ds.largest_bucket = buf.order.stats().largest_bucket as u64;
            ds.buckets_used = buf.order.stats().buckets_used as u64;
            buf.order.clusters()
        };
        let rays: usize = units.iter().map(|c| c.len as usize).sum();
        ds.rays = rays as u64;
        ds.clusters = units.len() as u64;
        ds.max_cluster = units.iter().map(|c| c.len as u64).max().unwrap_or(0);
        ds.order_s += secs(t0, Instant::now());

        // (2) Trace and shade cluster by cluster. Keys of the spawned rays are for a stream of
        // at most `rays` rays.
        let kb = KeyBuilder::new(&s.cluster, self.bounds, rays);
        let clustered = s.order == Order::Clustered;
        let own_shadows = self.own_shadow_clusters();
        let t_stage = Instant::now();
        let mut outs: Vec<TaskOut<V::Out>> = {
            let order = &buf.order;
            let next = split_clusters(&mut buf.born, units);
            let next_keys = split_clusters(&mut buf.keys, units);
            let shadows = split_clusters(&mut buf.shadows, units);
            let shadow_keys = split_clusters(&mut buf.shadow_keys, units);
            (units.par_iter(), next, next_keys, shadows, shadow_keys)
                .into_par_iter()
                .with_min_len(self.min_tasks)
                .map(|(c, next, next_keys, shadows, shadow_keys)| {
                    with_scratch(|sc| {
                        let t0 = Instant::now();
                        sc.states.clear();
                        sc.records.clear();
                        if depth == 0 {
                            self.camera_rays(c, sc);
                        } else {
                            sc.records.extend(order.cluster(c).iter().map(|st| {
                                RayHit::new(Ray::new(st.org, st.dir, 0.0, f32::INFINITY, st.path))
                            }));
                        }
                        let Scratch {
                            states,
                            records,
                            fetched,
                            hits,
                            shadows: task_shadows,
                            shadow_records,
                        } = sc;
                        let states: &[PathRay] = if depth == 0 { states } else { order.cluster(c) };
                        let t1 = Instant::now();
                        trace_closest(self.backend, records, s.order, depth == 0);
                        let t2 = Instant::now();
                        let (mut nn, mut ns) = (0usize, 0usize);
                        let mut out = V::Out::default();
                        task_shadows.clear();
                        SurfaceHit::batch(
                            self.cx.scene,
                            &self.cx.footprint,
                            records,
                            fetched,
                            hits,
                        );
                        for (st, hit) in states.iter().zip(hits.iter()) {
                            let (cont, shadow) = v.shade(st, hit.as_ref(), depth, &mut out);
                            if let Some(r) = cont {
                                next[nn] = r;
                                nn += 1;
                            }
                            if let Some(r) = shadow {
                                if own_shadows {
                                    shadows[ns] = r;
                                } else {
                                    task_shadows.push(r);
                                }
                                ns += 1;
                            }
                        }
                        if clustered {
                            // Keys of the spawned rays, batched (`KeyBuilder::keys_into`).
                            let ray = |r: &PathRay| (r.org, r.dir);
                            kb.keys_into(&next[..nn], &mut next_keys[..nn], ray);
                            if own_shadows {
                                let ray = |r: &ShadowRay| (r.org, r.dir);
                                kb.keys_into(&shadows[..ns], &mut shadow_keys[..ns], ray);
                            }
                        }
                        let t3 = Instant::now();
                        let mut times = TaskTimes {
                            // Making camera rays is spawning, not ordering.
                            gather: if depth == 0 { 0.0 } else { secs(t0, t1) },
                            trace: secs(t1, t2),
                            shade: secs(t2, t3) + if depth == 0 { secs(t0, t1) } else { 0.0 },
                        };
                        if !own_shadows && !task_shadows.is_empty() {
                            times = TaskTimes::sum(
                                times,
                                self.shadow_unit(task_shadows.iter().copied(), shadow_records),
                            );
                        }
                        TaskOut {
                            next: nn as u32,
                            shadows: ns as u32,
                            times,
                            out,
                        }
                    })
                })
                .collect()
        };
        let times = outs
            .iter()
            .map(|o| o.times)
            .fold(TaskTimes::default(), TaskTimes::sum);
        let times = split_stage(secs(t_stage, Instant::now()), times);
        ds.order_s += times.gather;
        ds.trace_s += times.trace;
        ds.shade_s += times.shade;
        let region = |c: &Cluster, len: u32| Cluster {
            start: c.start,
            len,
        };
        ds.shadow_rays = outs.iter().map(|o| o.shadows as u64).sum();
        buf.key_bits = kb.key_bits();
        buf.regions.clear();
        buf.regions
            .extend(units.iter().zip(&outs).map(|(c, o)| region(c, o.next)));

        // (3) Shadow rays with clusters of their own: ordered and traced the same way.
        if own_shadows && ds.shadow_rays > 0 {
            buf.shadow_regions.clear();
            buf.shadow_regions
                .extend(units.iter().zip(&outs).map(|(c, o)| region(c, o.shadows)));
            let t0 = Instant::now();
            buf.order.order(
                s.order,
                &s.cluster,
                salt ^ 0x5bd1e995,
                kb.key_bits(),
                &buf.shadows,
                &buf.shadow_keys,
                &buf.shadow_regions,
            );
            ds.order_s += secs(t0, Instant::now());
            let t_stage = Instant::now();
            let order = &buf.order;
            let times = order
                .clusters()
                .par_iter()
                .map(|c| {
                    with_scratch(|sc| {
                        let t0 = Instant::now();
                        let rays = order.cluster(c).iter().map(|&r| ShadowRay::from(r));
                        let t = self.shadow_unit(rays, &mut sc.shadow_records);
                        // Reading the shadow rays in slot order is this order's gather.
                        TaskTimes {
                            gather: t.gather + (secs(t0, Instant::now()) - t.trace - t.shade),
                            ..t
                        }
                    })
                })
                .reduce(TaskTimes::default, TaskTimes::sum);
            let times = split_stage(secs(t_stage, Instant::now()), times);
            ds.order_s += times.gather;
            ds.trace_s += times.trace;
            ds.shade_s += times.shade;
        }
        let collected = outs
            .iter_mut()
            .map(|o| std::mem::take(&mut o.out))
            .collect();
        (ds, collected)
    }

    /// Traces one unit of shadow rays as one stream and credits the light of the unblocked
    /// ones; `records` is scratch. Returns the times of tracing and crediting (`gather` 0).
    fn shadow_unit(
        &self,
        shadows: impl Iterator<Item = ShadowRay> + Clone,
        records: &mut Vec<Ray>,
    ) -> TaskTimes {
        records.clear();
        records.extend(
            shadows
                .clone()
                .map(|r| Ray::new(r.org, r.dir, 0.0, r.tfar, r.path)),
        );
        let t1 = Instant::now();
        trace_occluded(self.backend, records, self.settings.order);
        let t2 = Instant::now();
        for (r, traced) in shadows.zip(records.iter()) {
            if !traced.is_occluded() {
                self.cx.accum.add(r.path, r.layer(), r.contribution);
            }
        }
        TaskTimes {
            gather: 0.0,
            trace: secs(t1, t2),
            shade: secs(t2, Instant::now()),
        }
    }

    /// The camera rays of samples `c.start..c.start + c.len` of the pass, into the scratch.
    fn camera_rays(&self, c: &Cluster, sc: &mut Scratch) {
        let cx = self.cx;
        let spp = cx.spp as u64;
        for path in c.start..c.start + c.len {
            let item = cx.first + path as u64;
            let (x, y) = cx.tiles.pixel((item / spp) as usize);
            let (jx, jy) = cx.rng(path).pixel_jitter();
            let dir = self.camera.direction(x, y, jx, jy);
            let org = self.camera.origin();
            sc.states.push(PathRay {
                org,
                dir,
                throughput: Vec3::ONE,
                prev_pdf: 0.0,
                path,
                flags: 0,
            });
            sc.records
                .push(RayHit::new(Ray::new(org, dir, 0.0, f32::INFINITY, path)));
        }
    }
}

/// Samples `first..end` cut at the multiples of `unit` in the render's sample numbers, as
/// `(start, end)` spans: the one grid of camera-ray streams, for pixel-order batches and the
/// camera units of passes alike.
pub(super) fn grid_spans(first: u64, end: u64, unit: u64) -> impl Iterator<Item = (u64, u64)> {
    let unit = unit.max(1);
    (first / unit..end.div_ceil(unit))
        .map(move |k| ((k * unit).max(first), ((k + 1) * unit).min(end)))
        .filter(|(a, b)| a < b)
}

/// The camera-ray streams of a pass of `n` samples from sample `first` ([`grid_spans`]).
fn camera_streams(first: u64, n: usize, unit: u64) -> Vec<Cluster> {
    grid_spans(first, first + n as u64, unit)
        .map(|(a, b)| Cluster {
            start: (a - first) as u32,
            len: (b - a) as u32,
        })
        .collect()
}

/// Traces one work unit of closest-hit records the way its order calls for: camera rays as a
/// coherent stream, clusters with the backend's cluster traversal, anything else ray by ray.
pub fn trace_closest(backend: &dyn Backend, records: &mut [RayHit], order: Order, primary: bool) {
    match (order, primary) {
        (_, true) => backend.intersect(records, StreamKind::Primary),
        (Order::Clustered, false) => backend.intersect_cluster(records),
        _ => backend.intersect(records, StreamKind::Unordered),
    }
}

/// Traces one work unit of shadow rays the way its order calls for.
pub fn trace_occluded(backend: &dyn Backend, records: &mut [Ray], order: Order) {
    match order {
        Order::Clustered => backend.occluded_cluster(records),
        _ => backend.occluded(records, StreamKind::Unordered),
    }
}
