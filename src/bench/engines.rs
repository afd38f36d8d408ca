//! The tracing paths the benchmark compares: every (backend, mode) pair, built once per scene.
//!
//! Embree's three submission modes share one committed scene through [`EmbreeView`] (building
//! a 5M-triangle scene three times would cost more than the whole benchmark). The BVH is built
//! once; one backend in [`BvhMode::Cluster`] serves both BVH modes (an `Unordered` stream goes
//! to the single-ray traversal, a `Cluster` stream to the cluster traversal) and a clone with
//! counters on serves the separate counting run, so counting never slows a timed run.

use crate::backend::bvh::{BvhBackend, BvhMode};
use crate::backend::embree::{EmbreeBackend, EmbreeMode};
use crate::backend::{Backend, BackendChoice, StreamKind, TraversalStats};
use crate::embree::{Submission, HAS_STREAMS};
use crate::ray::{Ray, RayHit};
use crate::scene::Mesh;
use std::time::Instant;

/// A backend kind named on the command line (`--backend embree,bvh`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum BackendKind {
    /// Embree 3.
    Embree,
    /// The pure-Rust BVH.
    Bvh,
}

impl BackendKind {
    /// `"embree"` or `"bvh"`.
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Embree => "embree",
            BackendKind::Bvh => "bvh",
        }
    }

    /// Parses `embree` / `bvh`.
    pub fn parse(s: &str) -> Option<BackendKind> {
        match s {
            "embree" => Some(BackendKind::Embree),
            "bvh" => Some(BackendKind::Bvh),
            _ => None,
        }
    }

    /// Every backend this build has, in report order (the BVH needs the cargo feature
    /// `bvh`).
    pub fn available() -> Vec<BackendKind> {
        [BackendKind::Embree, BackendKind::Bvh]
            .into_iter()
            .filter(|k| k.choice().available())
            .collect()
    }

    /// The factory's choice for this backend in the mode a whole render traces with (Embree
    /// `auto`, the BVH's cluster walk).
    pub fn choice(self) -> BackendChoice {
        match self {
            BackendKind::Embree => BackendChoice::Embree(EmbreeMode::Auto),
            BackendKind::Bvh => BackendChoice::Bvh(BvhMode::Cluster),
        }
    }
}

/// One tracing path: a backend and how a cluster is handed to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// Embree in one submission mode (`single` = `rtcIntersect1` loop).
    Embree(EmbreeMode),
    /// The BVH: `false` = single-ray traversal, `true` = cluster traversal.
    Bvh {
        /// Cluster traversal.
        cluster: bool,
    },
    /// The BVH's single-ray traversal started at each ray class's cached entry nodes instead
    /// of the root (mode `entry`; with the `ray-classes` ordering only, whose classes it needs:
    /// [`crate::bvh::entry`], after Hendrich et al. 2019).
    BvhEntry,
}

impl Engine {
    /// Every engine of a backend, in report order.
    pub fn all_of(kind: BackendKind) -> Vec<Engine> {
        match kind {
            // Embree 3: the loop, both streams and packets of eight; Embree 4 (no streams):
            // the loop and every packet width with and without the coherent hint.
            BackendKind::Embree if HAS_STREAMS => vec![
                Engine::Embree(EmbreeMode::Single),
                Engine::Embree(EmbreeMode::IncoherentStream),
                Engine::Embree(EmbreeMode::CoherentStream),
                Engine::Embree(EmbreeMode::Packet8),
            ],
            BackendKind::Embree => EmbreeMode::available_modes()
                .into_iter()
                .filter(|m| *m != EmbreeMode::Auto)
                .map(Engine::Embree)
                .collect(),
            BackendKind::Bvh => vec![
                Engine::Bvh { cluster: false },
                Engine::Bvh { cluster: true },
            ],
        }
    }

    /// The backend it belongs to.
    pub fn backend(self) -> BackendKind {
        match self {
            Engine::Embree(_) => BackendKind::Embree,
            Engine::Bvh { .. } | Engine::BvhEntry => BackendKind::Bvh,
        }
    }

    /// The mode's name in reports (`single`, `incoherent-stream`, `coherent-stream`, `packet8`,
    /// `cluster`).
    pub fn mode(self) -> &'static str {
        match self {
            Engine::Embree(m) => m.as_str(),
            Engine::Bvh { cluster: false } => "single",
            Engine::Bvh { cluster: true } => "cluster",
            Engine::BvhEntry => "entry",
        }
    }

    /// The stream kind the engine's backend is called with.
    fn kind(self) -> StreamKind {
        match self {
            Engine::Bvh { cluster: true } | Engine::Embree(EmbreeMode::CoherentStream) => {
                StreamKind::Cluster
            }
            _ => StreamKind::Unordered,
        }
    }
}

/// Embree's committed scene seen through one submission mode.
pub struct EmbreeView<'a> {
    backend: &'a EmbreeBackend,
    how: Submission,
}

impl<'a> EmbreeView<'a> {
    /// `backend`'s scene traced in `mode` (`Auto` behaves as `Single`; on an instanced scene
    /// the coherent modes as their incoherent twins, [`EmbreeMode::resolve_on`]); an error for
    /// a mode the linked Embree does not have ([`EmbreeMode::check`]).
    pub fn new(backend: &'a EmbreeBackend, mode: EmbreeMode) -> Result<Self, crate::Error> {
        mode.check()?;
        let mode = match mode {
            EmbreeMode::Auto => EmbreeMode::Single,
            m => m,
        };
        Ok(EmbreeView {
            backend,
            how: mode
                .resolve_on(StreamKind::Unordered, backend.is_instanced())
                .submission()?,
        })
    }
}

impl Backend for EmbreeView<'_> {
    fn name(&self) -> &'static str {
        "embree"
    }

    fn intersect(&self, rays: &mut [RayHit], _kind: StreamKind) {
        self.backend.intersect_as(rays, self.how);
    }

    fn occluded(&self, rays: &mut [Ray], _kind: StreamKind) {
        self.backend.occluded_as(rays, self.how);
    }
}

/// The built acceleration structures of one scene.
pub struct Engines {
    embree: EmbreeBackend,
    bvh: Option<(BvhBackend, BvhBackend)>,
    /// Seconds to build the Embree scene.
    pub embree_build_s: f64,
    /// Seconds to build the BVH (`None` when not built).
    pub bvh_build_s: Option<f64>,
    /// Bytes per triangle of the BVH (nodes + triangle records), when built.
    pub bvh_bytes_per_triangle: Option<f64>,
    /// The instruction set the BVH's traversals run on, when built.
    pub bvh_isa: Option<crate::bvh::Isa>,
}

impl Engines {
    /// Builds Embree (always: the workload is generated with it) and, when asked, the BVH,
    /// both at high quality. Asking for the BVH in a build without the cargo feature `bvh` is
    /// [`crate::Error::Unsupported`].
    pub fn build(
        device: &crate::embree::Device,
        mesh: &Mesh,
        with_bvh: bool,
    ) -> crate::Result<Engines> {
        Engines::build_with_quality(device, mesh, with_bvh, crate::backend::BuildQuality::High)
    }

    /// [`Engines::build`] at the given build quality.
    pub fn build_with_quality(
        device: &crate::embree::Device,
        mesh: &Mesh,
        with_bvh: bool,
        quality: crate::backend::BuildQuality,
    ) -> crate::Result<Engines> {
        let t = Instant::now();
        let embree = EmbreeBackend::with_quality(device, mesh, EmbreeMode::Auto, quality.embree())?;
        let embree_build_s = t.elapsed().as_secs_f64();
        let (bvh, bvh_build_s, bpt) = if with_bvh {
            let t = Instant::now();
            // The factory's BVH (no alpha filter: the workload traces the bare mesh), kept
            // concrete for the counting twin and the build statistics.
            let built = crate::backend::build_bvh(mesh, quality, None)?;
            let level = crate::bvh::InstanceLevel::build(mesh, quality.bvh(), None, &built);
            let s = t.elapsed().as_secs_f64();
            let bpt = built.stats().bytes_per_triangle;
            let isa = built.isa();
            let counting = BvhBackend::from_bvh(built.clone(), BvhMode::Cluster)
                .with_instances(level.clone())
                .with_counters(true);
            let timed = BvhBackend::from_bvh(built, BvhMode::Cluster).with_instances(level);
            (Some((timed, counting)), Some(s), Some((bpt, isa)))
        } else {
            (None, None, None)
        };
        Ok(Engines {
            embree,
            bvh,
            embree_build_s,
            bvh_build_s,
            bvh_bytes_per_triangle: bpt.map(|b| b.0),
            bvh_isa: bpt.map(|b| b.1),
        })
    }

    /// The Embree backend in `Auto` mode (used to build the workload).
    pub fn embree(&self) -> &EmbreeBackend {
        &self.embree
    }

    /// True if the engine's backend was built. The entry-cut engine walks the world
    /// triangles' tree only, so it is not run on a mesh with instancing.
    pub fn has(&self, e: Engine) -> bool {
        match e {
            Engine::Embree(m) => m.available(),
            Engine::Bvh { .. } => self.bvh.is_some(),
            Engine::BvhEntry => self
                .bvh
                .as_ref()
                .is_some_and(|(b, _)| b.instances().is_none()),
        }
    }

    /// The timed BVH backend, when built.
    pub fn bvh(&self) -> Option<&BvhBackend> {
        self.bvh.as_ref().map(|(b, _)| b)
    }

    /// Traces one cluster of closest-hit records with engine `e` (no-op if not built or not in
    /// the linked Embree; the
    /// `entry` engine without its classes' cuts starts at the root).
    #[inline]
    pub fn intersect(&self, e: Engine, rays: &mut [RayHit]) {
        match e {
            Engine::Embree(m) => {
                if let Ok(view) = EmbreeView::new(&self.embree, m) {
                    view.intersect(rays, e.kind());
                }
            }
            Engine::Bvh { .. } | Engine::BvhEntry => {
                if let Some((b, _)) = &self.bvh {
                    b.intersect(rays, e.kind());
                }
            }
        }
    }

    /// Traces one cluster of shadow rays with engine `e` (no-op if not built or not in the
    /// linked Embree).
    #[inline]
    pub fn occluded(&self, e: Engine, rays: &mut [Ray]) {
        match e {
            Engine::Embree(m) => {
                if let Ok(view) = EmbreeView::new(&self.embree, m) {
                    view.occluded(rays, e.kind());
                }
            }
            Engine::Bvh { .. } | Engine::BvhEntry => {
                if let Some((b, _)) = &self.bvh {
                    b.occluded(rays, e.kind());
                }
            }
        }
    }

    /// The counting twin of engine `e`, if it counts (BVH only); its counters are reset.
    pub fn counting(&self, e: Engine) -> Option<CountingEngine<'_>> {
        match (e, &self.bvh) {
            (Engine::Bvh { .. } | Engine::BvhEntry, Some((_, c))) => {
                c.reset_stats();
                Some(CountingEngine {
                    backend: c,
                    kind: e.kind(),
                })
            }
            _ => None,
        }
    }
}

/// A backend with counters on, for the untimed counting run.
pub struct CountingEngine<'a> {
    backend: &'a BvhBackend,
    kind: StreamKind,
}

impl CountingEngine<'_> {
    /// Traces closest-hit records, counting.
    pub fn intersect(&self, rays: &mut [RayHit]) {
        self.backend.intersect(rays, self.kind);
    }

    /// Traces shadow rays, counting.
    pub fn occluded(&self, rays: &mut [Ray]) {
        self.backend.occluded(rays, self.kind);
    }

    /// The counting backend itself (for the `entry` engine's traversal from cuts).
    pub fn backend(&self) -> &BvhBackend {
        self.backend
    }

    /// Counters since the engine was taken.
    pub fn stats(&self) -> TraversalStats {
        self.backend.stats().unwrap_or_default()
    }
}
