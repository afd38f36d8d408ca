//! The tracing interface the renderer, the benchmarks and the C ABI use for every query.
//!
//! A backend holds a committed acceleration structure over one [`Mesh`](crate::scene::Mesh)
//! (one geometry, `geom_id` 0, `prim_id` = triangle index) and answers closest-hit and occlusion
//! queries over *streams* of ray records. The [`StreamKind`] says how the stream was ordered so
//! the backend can pick its fastest traversal for it; the result never depends on it.

pub mod bvh;
pub mod embree;

use crate::ray::{Ray, RayHit};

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
