//! What a render is asked to do, what it may cost in memory, and what it reports.

use super::wavefront::{OWN_SHADOW_BYTES, PATH_BYTES};
use crate::cluster::{ClusterParams, Order};
use crate::error::{Error, SettingError};
use glam::Vec3;

/// Most worker threads a render, a benchmark or a C ABI device may ask for.
pub const MAX_THREADS: usize = 4096;

/// The one rule for a worker thread count, whichever front end gives it (`--threads`, the C
/// ABI's device, where 0 is first turned into one per core): between 1 and [`MAX_THREADS`].
pub fn check_threads(threads: usize) -> Result<(), SettingError> {
    if (1..=MAX_THREADS).contains(&threads) {
        Ok(())
    } else {
        Err(SettingError::new(
            "threads",
            threads,
            format!("must be between 1 and {MAX_THREADS}"),
        ))
    }
}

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
    /// Ray order of every depth after the camera rays (`Auto` is resolved per render).
    pub order: Order,
    /// Clustering knobs (clustered order).
    pub cluster: ClusterParams,
    /// Random seed.
    pub seed: u32,
    /// Most paths held by one pass (bounds memory: [`super::wavefront::PATH_BYTES`] per path).
    pub max_paths: usize,
    /// Clustered order: order the shadow rays into clusters of their own, by their own keys
    /// (the default), instead of tracing each cluster's shadow rays with it right after it is
    /// shaded, which skips their ordering but loses most of their coherence (BENCHMARKS.md).
    pub shadow_clusters: bool,
    /// The camera, when not the scene's.
    pub camera: Option<crate::scene::CameraDesc>,
    /// The sky (background and sun), when not the scene's.
    pub sky: Option<crate::sky::Sky>,
    /// How texture lookups are filtered (MIP-mapped by default).
    pub texture_filter: super::TextureFilter,
    /// How the caustic layer is estimated (path tracing by default, or photon maps).
    pub caustics: super::photon::Caustics,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 256,
            height: 256,
            spp: 16,
            max_depth: 8,
            rr_depth: 3,
            order: Order::Auto,
            cluster: ClusterParams::default(),
            seed: 0,
            max_paths: 1 << 20,
            shadow_clusters: true,
            camera: None,
            sky: None,
            texture_filter: super::TextureFilter::Trilinear,
            caustics: super::photon::Caustics::Paths,
        }
    }
}

impl RenderSettings {
    /// Checks every value, naming the bad setting and its value.
    pub fn validate(&self) -> Result<(), SettingError> {
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if v == 0 || v > 65536 {
                return Err(SettingError::new(name, v, "must be between 1 and 65536"));
            }
        }
        if self.spp == 0 || self.spp > 1 << 20 {
            return Err(SettingError::new(
                "spp",
                self.spp,
                "must be between 1 and 1048576",
            ));
        }
        if self.max_depth > 1024 {
            return Err(SettingError::new(
                "max_depth",
                self.max_depth,
                "must be at most 1024",
            ));
        }
        if self.max_paths == 0 || self.max_paths > u32::MAX as usize {
            return Err(SettingError::new(
                "max_paths",
                self.max_paths,
                "must be between 1 and 2^32 - 1",
            ));
        }
        self.caustics.validate()?;
        self.cluster.validate()
    }

    /// True when shadow rays are ordered into clusters of their own: always in random order
    /// (the baseline shuffles every stream), with `shadow_clusters` in clustered order.
    pub fn own_shadow_clusters(&self) -> bool {
        match self.order {
            Order::Random => true,
            Order::Clustered => self.shadow_clusters,
            Order::Generation | Order::Auto => false,
        }
    }

    /// Bytes the film needs (sums of beauty, four layers, albedo, normal and depth in tile
    /// order, the same in image order for output, and the means computed for output).
    pub fn film_bytes(&self) -> u64 {
        let pixels = self.width as u64 * self.height as u64;
        pixels * (3 * 7 * std::mem::size_of::<Vec3>() as u64 + 3 * 4)
    }

    /// The number of paths each pass may hold: `max_paths`, lowered so a pass fits in half of
    /// the memory left after the film. Fails (naming the sizes) when even the film does not fit.
    pub fn paths_per_pass(&self) -> Result<usize, Error> {
        let Some(avail) = crate::memory::mem_available() else {
            return Ok(self.max_paths);
        };
        let film = self.film_bytes();
        if film > avail / 10 * 8 {
            return Err(Error::Memory(format!(
                "image {}x{} needs {} for its film, but only {} of memory is available",
                self.width,
                self.height,
                crate::memory::gib(film),
                crate::memory::gib(avail)
            )));
        }
        let per_path = if self.own_shadow_clusters() {
            PATH_BYTES + OWN_SHADOW_BYTES
        } else {
            PATH_BYTES
        };
        let fit = ((avail - film) / 2 / per_path) as usize;
        Ok(self.max_paths.min(fit.max(4096)))
    }
}

/// Counters of one depth, summed over passes. Stage seconds are per thread: the time the
/// threads spent in the stage, divided by the thread count, so the stages of a depth add up to
/// about its wall-clock time.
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
    /// Continuation rays in the largest bucket of the order's key sort (the most of any pass;
    /// clustered and random order): a sort one worker does alone
    /// ([`crate::cluster::OrderStats::largest_bucket`]).
    pub largest_bucket: u64,
    /// Non-empty buckets of that sort's first pass (of 256; the fewest of any pass): few
    /// means the keys' top bits were not where the sort was told they are.
    pub buckets_used: u64,
    /// Seconds spent ordering (sorting keys, cutting clusters, gathering each cluster's rays),
    /// continuation + shadow.
    pub order_s: f64,
    /// Seconds spent tracing, continuation + shadow.
    pub trace_s: f64,
    /// Seconds spent shading (making the hit, light sampling, spawning rays and their keys)
    /// and crediting shadow rays.
    pub shade_s: f64,
}

impl DepthStats {
    /// Seconds spent (ordering, tracing, shading), summed over `depths`.
    pub fn stage_sums(depths: &[DepthStats]) -> (f64, f64, f64) {
        depths.iter().fold((0.0, 0.0, 0.0), |a, d| {
            (a.0 + d.order_s, a.1 + d.trace_s, a.2 + d.shade_s)
        })
    }

    pub(super) fn add(&mut self, o: &DepthStats) {
        self.rays += o.rays;
        self.shadow_rays += o.shadow_rays;
        self.clusters += o.clusters;
        self.max_cluster = self.max_cluster.max(o.max_cluster);
        self.largest_bucket = self.largest_bucket.max(o.largest_bucket);
        self.buckets_used = match (self.buckets_used, o.buckets_used) {
            (0, b) | (b, 0) => b,
            (a, b) => a.min(b),
        };
        self.order_s += o.order_s;
        self.trace_s += o.trace_s;
        self.shade_s += o.shade_s;
    }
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
    /// Wall-clock seconds of adding the passes' samples to the film and producing the image.
    pub film_s: f64,
    /// The order the render traced its secondary rays in.
    pub order: Order,
    /// What `auto` measured before choosing it, when the render was large enough to measure
    /// ([`super::auto`]).
    pub auto_probe: Option<super::auto::AutoProbe>,
    /// The photon passes (`--caustics photons`), once per render however many ranges it
    /// renders in.
    pub photons: Option<super::photon::PhotonStats>,
}

impl RenderStats {
    /// All rays traced (continuation + shadow).
    pub fn total_rays(&self) -> u64 {
        self.depths.iter().map(|d| d.rays + d.shadow_rays).sum()
    }

    /// Seconds spent (ordering, tracing, shading), summed over depths.
    pub fn stage_seconds(&self) -> (f64, f64, f64) {
        DepthStats::stage_sums(&self.depths)
    }

    /// Adds a depth's counters to depth `depth` (growing the list as needed).
    pub fn add_depth(&mut self, depth: usize, d: &DepthStats) {
        if self.depths.len() <= depth {
            self.depths.resize(depth + 1, DepthStats::default());
        }
        self.depths[depth].add(d);
    }

    /// Adds the counters, passes and seconds of another render's stats (a part of the same
    /// image) to these; the order and probe stay.
    pub fn absorb(&mut self, o: &RenderStats) {
        for (d, ds) in o.depths.iter().enumerate() {
            self.add_depth(d, ds);
        }
        self.passes += o.passes;
        self.seconds += o.seconds;
        self.film_s += o.film_s;
        if self.photons.is_none() {
            self.photons.clone_from(&o.photons);
        }
    }
}
