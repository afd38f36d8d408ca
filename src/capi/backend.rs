//! The backend a device traces with, and the one place where the BVH backend is wired in.

use super::error::{Error, CLUSTRAY_ERROR_BACKEND, CLUSTRAY_ERROR_UNSUPPORTED};
use super::types::{clustray_backend, CLUSTRAY_BACKEND_BVH, CLUSTRAY_BACKEND_EMBREE};
use crate::backend::embree::{EmbreeBackend, EmbreeMode};
use crate::backend::{Backend, BuildQuality};
use crate::cluster::ClusterParams;
use crate::embree::Device;
use crate::ray::HitFilter;
use crate::scene::{AlphaMask, Mesh, Scene};
use std::sync::Arc;

/// A device's backend choice, with what it needs to build scenes.
pub(crate) enum BackendKind {
    /// Embree: scenes are built on this Embree device.
    Embree(Device),
    /// The pure-Rust BVH: needs nothing shared.
    Bvh,
}

impl BackendKind {
    /// Resolves a `clustray_backend` value; `threads` (0 = all cores) also caps Embree's own
    /// build threads.
    pub(crate) fn new(kind: clustray_backend, threads: usize) -> Result<BackendKind, Error> {
        match kind {
            CLUSTRAY_BACKEND_EMBREE => {
                let config = if threads > 0 {
                    format!("threads={threads}")
                } else {
                    String::new()
                };
                let device = Device::with_config(&config)
                    .map_err(|e| Error::new(CLUSTRAY_ERROR_BACKEND, e.to_string()))?;
                Ok(BackendKind::Embree(device))
            }
            CLUSTRAY_BACKEND_BVH => {
                if BVH_AVAILABLE {
                    bvh_isa()?;
                    Ok(BackendKind::Bvh)
                } else {
                    Err(bvh_unsupported())
                }
            }
            other => Err(Error::invalid(format!(
                "backend {other} is not a clustray_backend (expected CLUSTRAY_BACKEND_EMBREE = 0 \
                 or CLUSTRAY_BACKEND_BVH = 1)"
            ))),
        }
    }

    /// The cluster shape that options leaving the knobs at 0 get (`ClusterParams::default`,
    /// the same on both devices; measured in BENCHMARKS.md, "Cluster shape").
    pub(crate) fn cluster_defaults(&self) -> ClusterParams {
        match self {
            BackendKind::Embree(_) | BackendKind::Bvh => ClusterParams::default(),
        }
    }

    /// Builds an acceleration structure over `scene`'s mesh, its alpha cut-outs (`map_d`)
    /// filtering hits, at the default build quality for its size. Call inside the device's
    /// thread pool.
    pub(crate) fn build(&self, scene: &Scene) -> Result<Box<dyn Backend>, Error> {
        let mesh = &scene.mesh;
        let quality = BuildQuality::for_triangles(mesh.triangle_count());
        let alpha = AlphaMask::hit_filter(scene);
        match self {
            BackendKind::Embree(device) => {
                EmbreeBackend::with_filter(device, mesh, EmbreeMode::Auto, quality.embree(), alpha)
                    .map(|b| Box::new(b) as Box<dyn Backend>)
                    .map_err(|e| Error::new(CLUSTRAY_ERROR_BACKEND, e.to_string()))
            }
            BackendKind::Bvh => build_bvh(mesh, quality, alpha),
        }
    }
}

// ---- BVH WIRING POINT ------------------------------------------------------------------------
// The only place the C ABI names the pure-Rust BVH backend. To build without it, set
// `BVH_AVAILABLE = false` and make `build_bvh` return `Err(bvh_unsupported())`: devices asking
// for `CLUSTRAY_BACKEND_BVH` then fail with `CLUSTRAY_ERROR_UNSUPPORTED`.

/// Whether `CLUSTRAY_BACKEND_BVH` is usable in this build.
const BVH_AVAILABLE: bool = true;

/// The instruction set of the BVH's kernels: the best this CPU runs, or the one
/// `CLUSTRAY_ISA` forces (an error naming the value if it is unknown or the CPU lacks it).
fn bvh_isa() -> Result<crate::bvh::Isa, Error> {
    crate::bvh::Isa::from_env().map_err(|e| Error::invalid(e.to_string()))
}

/// Builds the BVH backend (cluster traversal) over `mesh` at `quality`, `alpha` filtering its
/// hits in the leaves, on [`bvh_isa`].
fn build_bvh(
    mesh: &Mesh,
    quality: BuildQuality,
    alpha: Option<Arc<dyn HitFilter>>,
) -> Result<Box<dyn Backend>, Error> {
    use crate::backend::bvh::{BvhBackend, BvhMode};
    let isa = bvh_isa()?;
    let mut bvh = crate::bvh::Bvh::build_with(mesh, quality.bvh());
    bvh.set_hit_filter(alpha);
    let bvh = bvh
        .with_isa(isa)
        .map_err(|e| Error::invalid(e.to_string()))?;
    Ok(Box::new(BvhBackend::from_bvh(bvh, BvhMode::Cluster)))
}

/// The error for a backend this build lacks.
#[allow(dead_code)]
fn bvh_unsupported() -> Error {
    Error::new(
        CLUSTRAY_ERROR_UNSUPPORTED,
        "backend CLUSTRAY_BACKEND_BVH is not available in this build of clustray",
    )
}
// ---- end of BVH WIRING POINT -----------------------------------------------------------------
