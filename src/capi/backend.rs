//! The backend a device traces with: a `clustray_backend` value resolved to the library's
//! [`Factory`], and the library's errors turned into the C ABI's codes.

use super::error::{Error, CLUSTRAY_ERROR_BACKEND, CLUSTRAY_ERROR_UNSUPPORTED};
use super::types::{clustray_backend, CLUSTRAY_BACKEND_BVH, CLUSTRAY_BACKEND_EMBREE};
use crate::backend::bvh::BvhMode;
use crate::backend::embree::EmbreeMode;
use crate::backend::{Backend, BackendChoice, BuildQuality, Factory};
use crate::cluster::ClusterParams;
use crate::scene::Scene;

/// A device's backend choice, with what it needs to build scenes (Embree's device).
pub(crate) struct BackendKind {
    factory: Factory,
}

impl BackendKind {
    /// Resolves a `clustray_backend` value; `threads` (0 = all cores) also caps Embree's own
    /// build threads.
    ///
    /// A backend left out of this build ([`BVH_AVAILABLE`]) is `CLUSTRAY_ERROR_UNSUPPORTED`; a
    /// bad `CLUSTRAY_ISA` for the BVH is `CLUSTRAY_ERROR_INVALID_ARGUMENT`, reported here
    /// before any scene is loaded.
    pub(crate) fn new(kind: clustray_backend, threads: usize) -> Result<BackendKind, Error> {
        // The C ABI always traces in the modes the renderer measured fastest.
        let choice = match kind {
            CLUSTRAY_BACKEND_EMBREE => BackendChoice::Embree(EmbreeMode::Auto),
            CLUSTRAY_BACKEND_BVH if !BVH_AVAILABLE => return Err(bvh_unsupported()),
            CLUSTRAY_BACKEND_BVH => BackendChoice::Bvh(BvhMode::Cluster),
            other => {
                return Err(Error::invalid(format!(
                    "backend {other} is not a clustray_backend (expected \
                     CLUSTRAY_BACKEND_EMBREE = 0 or CLUSTRAY_BACKEND_BVH = 1)"
                )))
            }
        };
        let config = if threads > 0 {
            format!("threads={threads}")
        } else {
            String::new()
        };
        let factory = Factory::with_embree_config(choice, &config).map_err(c_error)?;
        Ok(BackendKind { factory })
    }

    /// The cluster shape that options leaving the knobs at 0 get (`ClusterParams::default`,
    /// the same on both devices; measured in BENCHMARKS.md, "Cluster shape").
    pub(crate) fn cluster_defaults(&self) -> ClusterParams {
        ClusterParams::default()
    }

    /// Builds an acceleration structure over `scene`'s mesh, its alpha cut-outs (`map_d`)
    /// filtering hits, at the default build quality for its size. Call inside the device's
    /// thread pool.
    pub(crate) fn build(&self, scene: &Scene) -> Result<Box<dyn Backend>, Error> {
        let quality = BuildQuality::for_triangles(scene.mesh.triangle_count());
        self.factory
            .build(scene, quality)
            .map(|b| b.backend)
            .map_err(c_error)
    }
}

/// The C ABI's code and message for an error of the library's factory.
fn c_error(e: crate::Error) -> Error {
    match e {
        // `CLUSTRAY_ISA` is the host's parameter, like the arguments.
        crate::Error::Isa(e) => Error::invalid(e.to_string()),
        // Embree's errors, and anything else a build reports, are the backend failing.
        other => Error::new(CLUSTRAY_ERROR_BACKEND, other.to_string()),
    }
}

// ---- BVH WIRING POINT ------------------------------------------------------------------------
// To build the C ABI without the BVH, set `BVH_AVAILABLE = false`: devices asking for
// `CLUSTRAY_BACKEND_BVH` then fail with `CLUSTRAY_ERROR_UNSUPPORTED`.

/// Whether `CLUSTRAY_BACKEND_BVH` is usable in this build.
const BVH_AVAILABLE: bool = true;

/// The error for a backend this build lacks.
fn bvh_unsupported() -> Error {
    Error::new(
        CLUSTRAY_ERROR_UNSUPPORTED,
        "backend CLUSTRAY_BACKEND_BVH is not available in this build of clustray",
    )
}
// ---- end of BVH WIRING POINT -----------------------------------------------------------------
