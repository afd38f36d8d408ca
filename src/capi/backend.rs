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
    /// The value the host passed, for messages (`CLUSTRAY_BACKEND_BVH`).
    c_name: &'static str,
}

impl BackendKind {
    /// Resolves a `clustray_backend` value; `threads` (0 = all cores) also caps Embree's own
    /// build threads.
    ///
    /// A backend left out of this build (the BVH without the cargo feature `bvh`) is
    /// `CLUSTRAY_ERROR_UNSUPPORTED`; a bad `CLUSTRAY_ISA` for the BVH is
    /// `CLUSTRAY_ERROR_INVALID_ARGUMENT`, reported here before any scene is loaded.
    pub(crate) fn new(kind: clustray_backend, threads: usize) -> Result<BackendKind, Error> {
        // The C ABI always traces in the modes the renderer measured fastest.
        let (choice, c_name) = match kind {
            CLUSTRAY_BACKEND_EMBREE => (
                BackendChoice::Embree(EmbreeMode::Auto),
                "CLUSTRAY_BACKEND_EMBREE",
            ),
            CLUSTRAY_BACKEND_BVH => (BackendChoice::Bvh(BvhMode::Cluster), "CLUSTRAY_BACKEND_BVH"),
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
        let factory =
            Factory::with_embree_config(choice, &config).map_err(|e| c_error(e, c_name))?;
        Ok(BackendKind { factory, c_name })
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
            .map_err(|e| c_error(e, self.c_name))
    }
}

/// The C ABI's code and message for an error of the library's factory; `c_name` is the
/// backend the host asked for.
fn c_error(e: crate::Error, c_name: &str) -> Error {
    match e {
        crate::Error::Unsupported { .. } => Error::new(
            CLUSTRAY_ERROR_UNSUPPORTED,
            format!("backend {c_name} is not available in this build of clustray"),
        ),
        // `CLUSTRAY_ISA` is the host's parameter, like the arguments.
        crate::Error::Isa(e) => Error::invalid(e.to_string()),
        // Embree's errors, and anything else a build reports, are the backend failing.
        other => Error::new(CLUSTRAY_ERROR_BACKEND, other.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `CLUSTRAY_BACKEND_BVH` makes a device exactly when the feature `bvh` is on, and is
    /// `CLUSTRAY_ERROR_UNSUPPORTED` otherwise; an unknown value is an invalid argument.
    #[test]
    fn the_bvh_device_needs_its_feature() {
        let made = BackendKind::new(CLUSTRAY_BACKEND_BVH, 1);
        assert_eq!(made.is_ok(), cfg!(feature = "bvh"));
        if let Err(e) = made {
            assert_eq!(e.code, CLUSTRAY_ERROR_UNSUPPORTED);
            assert_eq!(
                e.message,
                "backend CLUSTRAY_BACKEND_BVH is not available in this build of clustray"
            );
        }
        let e = BackendKind::new(7, 1).err().expect("7 is no backend");
        assert_eq!(e.code, super::super::error::CLUSTRAY_ERROR_INVALID_ARGUMENT);
    }
}
