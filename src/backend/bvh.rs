//! The pure-Rust BVH backend ([`crate::bvh`]): single-ray or cluster traversal.

use super::{Backend, StreamKind, TraversalStats};
use crate::bvh::entry::EntryCut;
use crate::bvh::{Bvh, Counters, InstanceLevel, WalkParams};
use crate::ray::{Ray, RayHit};
use crate::scene::Mesh;
use std::sync::atomic::{AtomicU64, Ordering};

/// How the BVH backend traces a stream (`--bvh-mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BvhMode {
    /// One single-ray traversal per ray, whatever the stream kind.
    Single,
    /// Cluster traversal for clusters and camera rays; single-ray for unordered streams.
    #[default]
    Cluster,
}

impl BvhMode {
    /// Parses a `--bvh-mode` value.
    pub fn parse(s: &str) -> Option<BvhMode> {
        Some(match s {
            "single" => BvhMode::Single,
            "cluster" => BvhMode::Cluster,
            _ => return None,
        })
    }

    /// The command-line spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            BvhMode::Single => "single",
            BvhMode::Cluster => "cluster",
        }
    }
}

/// Largest slice traced as one cluster when a whole `Primary`/`Cluster` stream is handed to
/// [`Backend::intersect`]; longer streams are cut into consecutive pieces of this size.
pub const MAX_CLUSTER: usize = 4096;

/// Pure-Rust BVH tracing backend.
pub struct BvhBackend {
    bvh: Bvh,
    /// The prototypes' trees and the tree over their placements, for a mesh with instancing.
    instances: Option<InstanceLevel>,
    mode: BvhMode,
    params: WalkParams,
    counting: bool,
    rays: AtomicU64,
    nodes_visited: AtomicU64,
    node_fetches: AtomicU64,
    triangles_tested: AtomicU64,
}

impl BvhBackend {
    /// Builds the BVH over `mesh` (in parallel) for the given mode; counters off; no hit
    /// filter; its kernels on [`crate::bvh::Isa::configured`] (`CLUSTRAY_ISA` as read once per
    /// process). The backends the command line, the benchmarks and the C ABI trace come from
    /// [`super::factory`] instead, which applies the scene's alpha cut-outs and reads
    /// `CLUSTRAY_ISA` at every build: use it (or [`BvhBackend::from_bvh`] over
    /// [`super::build_bvh`]) for a filtered tree.
    pub fn new(mesh: &Mesh, mode: BvhMode) -> Self {
        Self::with_quality(mesh, mode, super::BuildQuality::High)
    }

    /// [`BvhBackend::new`] with a build quality.
    pub fn with_quality(mesh: &Mesh, mode: BvhMode, quality: super::BuildQuality) -> Self {
        let bvh = Bvh::build_with(mesh, quality.bvh());
        let instances = InstanceLevel::build(mesh, quality.bvh(), None, &bvh);
        Self::from_bvh(bvh, mode).with_instances(instances)
    }

    /// Adds the second level of a mesh with instancing ([`InstanceLevel::build`]); the tree
    /// of [`BvhBackend::from_bvh`] is then its world triangles' tree.
    pub fn with_instances(mut self, instances: Option<InstanceLevel>) -> Self {
        self.instances = instances;
        self
    }

    /// The second level, for a mesh with instancing.
    pub fn instances(&self) -> Option<&InstanceLevel> {
        self.instances.as_ref()
    }

    /// A backend over an already built BVH.
    pub fn from_bvh(bvh: Bvh, mode: BvhMode) -> Self {
        BvhBackend {
            bvh,
            instances: None,
            mode,
            params: WalkParams::default(),
            counting: false,
            rays: AtomicU64::new(0),
            nodes_visited: AtomicU64::new(0),
            node_fetches: AtomicU64::new(0),
            triangles_tested: AtomicU64::new(0),
        }
    }

    /// Turns the traversal counters on or off (off costs nothing: the traversal is
    /// monomorphised without counting code). Counts accumulate per call and are added to
    /// shared totals once per call.
    pub fn with_counters(mut self, on: bool) -> Self {
        self.counting = on;
        self
    }

    /// Sets the cluster traversal's tuning.
    pub fn with_walk_params(mut self, params: WalkParams) -> Self {
        self.params = params;
        self
    }

    /// The traversal mode.
    pub fn mode(&self) -> BvhMode {
        self.mode
    }

    /// The BVH (for its build statistics).
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// Closest hits of `rays`, each traced single-ray from the entry points `cut` of their
    /// ray class ([`Bvh::entry_cut`]; the same results as from the root).
    pub fn intersect_from_cut(&self, cut: &EntryCut, rays: &mut [RayHit]) {
        let mut c = Counters::default();
        if self.counting {
            self.bvh.intersect_from_cut::<true>(cut, rays, &mut c);
            self.add(&c);
        } else {
            self.bvh.intersect_from_cut::<false>(cut, rays, &mut c);
        }
    }

    /// Occlusion of `rays` from the entry points `cut` of their ray class.
    pub fn occluded_from_cut(&self, cut: &EntryCut, rays: &mut [Ray]) {
        let mut c = Counters::default();
        if self.counting {
            self.bvh.occluded_from_cut::<true>(cut, rays, &mut c);
            self.add(&c);
        } else {
            self.bvh.occluded_from_cut::<false>(cut, rays, &mut c);
        }
    }

    fn add(&self, c: &Counters) {
        self.rays.fetch_add(c.rays, Ordering::Relaxed);
        self.nodes_visited
            .fetch_add(c.nodes_visited, Ordering::Relaxed);
        self.node_fetches
            .fetch_add(c.node_fetches, Ordering::Relaxed);
        self.triangles_tested
            .fetch_add(c.triangles_tested, Ordering::Relaxed);
    }

    fn cluster_kind(&self, kind: StreamKind) -> bool {
        self.mode == BvhMode::Cluster && kind != StreamKind::Unordered
    }

    fn trace<const COUNT: bool>(&self, rays: &mut [RayHit], cluster: bool, c: &mut Counters) {
        if cluster {
            for ch in rays.chunks_mut(MAX_CLUSTER) {
                self.bvh.intersect_cluster::<COUNT>(ch, &self.params, c);
            }
        } else {
            self.bvh.intersect_rays::<COUNT>(rays, c);
        }
        if let Some(level) = &self.instances {
            for ch in rays.chunks_mut(MAX_CLUSTER) {
                level.intersect::<COUNT>(ch, cluster, &self.params, c);
            }
        }
    }

    fn shadow<const COUNT: bool>(&self, rays: &mut [Ray], cluster: bool, c: &mut Counters) {
        if cluster {
            for ch in rays.chunks_mut(MAX_CLUSTER) {
                self.bvh.occluded_cluster::<COUNT>(ch, &self.params, c);
            }
        } else {
            self.bvh.occluded_rays::<COUNT>(rays, c);
        }
        if let Some(level) = &self.instances {
            for ch in rays.chunks_mut(MAX_CLUSTER) {
                level.occluded::<COUNT>(ch, cluster, &self.params, c);
            }
        }
    }
}

impl Backend for BvhBackend {
    fn name(&self) -> &'static str {
        "bvh"
    }

    fn intersect(&self, rays: &mut [RayHit], kind: StreamKind) {
        let cluster = self.cluster_kind(kind);
        let mut c = Counters::default();
        if self.counting {
            self.trace::<true>(rays, cluster, &mut c);
            self.add(&c);
        } else {
            self.trace::<false>(rays, cluster, &mut c);
        }
    }

    fn occluded(&self, rays: &mut [Ray], kind: StreamKind) {
        let cluster = self.cluster_kind(kind);
        let mut c = Counters::default();
        if self.counting {
            self.shadow::<true>(rays, cluster, &mut c);
            self.add(&c);
        } else {
            self.shadow::<false>(rays, cluster, &mut c);
        }
    }

    fn stats(&self) -> Option<TraversalStats> {
        self.counting.then(|| TraversalStats {
            rays: self.rays.load(Ordering::Relaxed),
            nodes_visited: self.nodes_visited.load(Ordering::Relaxed),
            node_fetches: self.node_fetches.load(Ordering::Relaxed),
            triangles_tested: self.triangles_tested.load(Ordering::Relaxed),
        })
    }

    fn reset_stats(&self) {
        self.rays.store(0, Ordering::Relaxed);
        self.nodes_visited.store(0, Ordering::Relaxed);
        self.node_fetches.store(0, Ordering::Relaxed);
        self.triangles_tested.store(0, Ordering::Relaxed);
    }
}
