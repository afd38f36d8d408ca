//! The tracing interface the renderer, the benchmarks and the C ABI use for every query.
//!
//! A backend holds a committed acceleration structure over one [`Mesh`](crate::scene::Mesh)
//! (one geometry, `geom_id` 0, `prim_id` = triangle index) and answers closest-hit and occlusion
//! queries over *streams* of ray records. The [`StreamKind`] says how the stream was ordered so
//! the backend can pick its fastest traversal for it; the result never depends on it.
//!
//! [`build`] (or a [`Factory`], for several scenes on one Embree device) is how the command
//! line, the benchmarks and the C ABI make a backend for a scene: a [`BackendChoice`] and a
//! [`BuildQuality`]. The pure-Rust BVH backend is chosen there only with the cargo feature
//! `bvh` (default on).

pub mod bvh;
pub mod embree;
pub mod factory;

pub use factory::{build, build_bvh, BackendChoice, Built, Factory};

use crate::ray::{Ray, RayHit};

/// How much work building the acceleration structure may take (`--build-quality`): a
/// faster build traces a little slower. [`BuildQuality::for_triangles`] is the default.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BuildQuality {
    /// Fastest build: Embree's low quality (Morton) build; BVH with 8 bins and SAH only near
    /// the root.
    Low,
    /// Embree's medium quality (binned SAH, no spatial splits); BVH with 16 bins.
    Medium,
    /// Embree's high quality (spatial splits); BVH with 32 bins, SAH at every depth.
    High,
}

impl BuildQuality {
    /// Scenes with more triangles than this get [`BuildQuality::Medium`] by default,
    /// smaller ones [`BuildQuality::High`] (BENCHMARKS.md, "Scene loading").
    pub const HIGH_UP_TO: usize = 1_000_000;

    /// Parses a `--build-quality` value.
    pub fn parse(s: &str) -> Option<BuildQuality> {
        Some(match s {
            "low" => BuildQuality::Low,
            "medium" => BuildQuality::Medium,
            "high" => BuildQuality::High,
            _ => return None,
        })
    }

    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            BuildQuality::Low => "low",
            BuildQuality::Medium => "medium",
            BuildQuality::High => "high",
        }
    }

    /// The default for a scene of `triangles` triangles.
    pub fn for_triangles(triangles: usize) -> BuildQuality {
        if triangles > Self::HIGH_UP_TO {
            BuildQuality::Medium
        } else {
            BuildQuality::High
        }
    }

    /// Embree's setting.
    pub fn embree(self) -> crate::embree::BuildQuality {
        match self {
            BuildQuality::Low => crate::embree::BuildQuality::Low,
            BuildQuality::Medium => crate::embree::BuildQuality::Medium,
            BuildQuality::High => crate::embree::BuildQuality::High,
        }
    }

    /// The BVH builder's parameters.
    pub fn bvh(self) -> crate::bvh::BuildParams {
        use crate::bvh::BuildParams;
        match self {
            BuildQuality::Low => BuildParams {
                bins: 8,
                sah_depth: 12,
            },
            BuildQuality::Medium => BuildParams {
                bins: 16,
                ..BuildParams::HIGH
            },
            BuildQuality::High => BuildParams::HIGH,
        }
    }
}

/// What the caller knows about the coherence of a stream handed to a backend.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamKind {
    /// Camera rays of neighbouring pixels: highly coherent.
    Primary,
    /// One cluster of the ordered stream: rays with nearby origins and directions within
    /// epsilon of each other.
    Cluster,
    /// No particular order (generation or random order).
    Unordered,
}

/// A tracing backend. Implementations are immutable after construction and safe to call from
/// many threads at once.
pub trait Backend: Send + Sync {
    /// Short name (`"embree"`, `"bvh"`).
    fn name(&self) -> &'static str;

    /// Closest hit for every record of `rays`: on a hit, `ray.tfar` becomes the distance and
    /// `hit` is filled in; on a miss the record is unchanged (`hit.geom_id == INVALID_ID`).
    fn intersect(&self, rays: &mut [RayHit], kind: StreamKind);

    /// Occlusion for every ray of `rays`: `tfar` becomes `-inf` where anything lies in
    /// `[tnear, tfar]`; unoccluded rays are unchanged.
    fn occluded(&self, rays: &mut [Ray], kind: StreamKind);

    /// Traces one cluster (a contiguous slice of the ordered stream). Backends with a real
    /// group traversal override this; the default is a coherent-hinted stream.
    fn intersect_cluster(&self, cluster: &mut [RayHit]) {
        self.intersect(cluster, StreamKind::Cluster);
    }

    /// Occlusion for one cluster of shadow rays.
    fn occluded_cluster(&self, cluster: &mut [Ray]) {
        self.occluded(cluster, StreamKind::Cluster);
    }

    /// Traversal counters accumulated since the last [`Backend::reset_stats`], for backends that
    /// count (the BVH with counters enabled). `None` when not counted.
    fn stats(&self) -> Option<TraversalStats> {
        None
    }

    /// Resets the traversal counters.
    fn reset_stats(&self) {}
}

/// Work counters of a traversal, summed over all rays traced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalStats {
    /// Rays traced.
    pub rays: u64,
    /// Node visits summed over rays (a node tested for N rays counts N).
    pub nodes_visited: u64,
    /// Node loads from memory (a node loaded once for a whole cluster counts once).
    pub node_fetches: u64,
    /// Ray/triangle tests.
    pub triangles_tested: u64,
}
