//! The one place a backend is chosen and built: the command line, the benchmarks and the C ABI
//! all come here, so a scene traces the same whichever front end loaded it.
//!
//! [`build`] is the whole story for one scene; a [`Factory`] keeps what several builds share
//! (the Embree device). Both apply the scene's alpha cut-outs ([`AlphaMask::hit_filter`]) and run
//! the BVH's kernels on the instruction set `CLUSTRAY_ISA` names, else the CPU's best. The BVH
//! backend is in the build only with the cargo feature `bvh` (on by default); without it,
//! asking for it is [`Error::Unsupported`].

use super::bvh::{BvhBackend, BvhMode};
use super::embree::{EmbreeBackend, EmbreeMode};
use super::{Backend, BuildQuality};
use crate::bvh::{Bvh, Isa};
use crate::embree::Device;
use crate::ray::HitFilter;
use crate::scene::{AlphaMask, Mesh, Scene};
use crate::Error;
use std::sync::Arc;

/// Which backend to build, and how it traces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendChoice {
    /// Embree 3, submitting streams in this mode.
    Embree(EmbreeMode),
    /// clustray's own BVH (cargo feature `bvh`), traversing in this mode.
    Bvh(BvhMode),
}

impl BackendChoice {
    /// The backend's short name (`"embree"`, `"bvh"`), as [`Backend::name`] and the command
    /// line's `--backend` spell it.
    pub fn name(self) -> &'static str {
        match self {
            BackendChoice::Embree(_) => "embree",
            BackendChoice::Bvh(_) => "bvh",
        }
    }

    /// True if this build of clustray has the backend (the BVH needs the feature `bvh`).
    pub fn available(self) -> bool {
        match self {
            BackendChoice::Embree(_) => true,
            BackendChoice::Bvh(_) => cfg!(feature = "bvh"),
        }
    }
}

/// A backend fresh from [`build`] or [`Factory::build`], with what callers report about it.
pub struct Built {
    /// The backend, ready to trace.
    pub backend: Box<dyn Backend>,
    /// The instruction set the BVH's kernels run on (`None` for Embree).
    pub bvh_isa: Option<Isa>,
}

/// Builds backends of one [`BackendChoice`], each over its own scene.
///
/// For Embree it holds the device every scene is built on (Embree scenes keep their device
/// alive, so a backend may outlive its factory).
pub struct Factory(Kind);

/// A factory's choice with what it shares between builds.
enum Kind {
    Embree(EmbreeMode, Device),
    Bvh(BvhMode),
}

impl Factory {
    /// A factory for `choice`, on a default Embree device when `choice` is Embree.
    pub fn new(choice: BackendChoice) -> Result<Factory, Error> {
        Factory::with_embree_config(choice, "")
    }

    /// A factory for `choice`; for Embree, its device is created with the configuration
    /// string `config` (e.g. `"threads=4"`, empty for the defaults).
    ///
    /// Errors: [`Error::Embree`] if the device does not start; for the BVH,
    /// [`Error::Unsupported`] without the feature `bvh` and [`Error::Isa`] for a bad
    /// `CLUSTRAY_ISA` (checked here, before any scene is loaded).
    pub fn with_embree_config(choice: BackendChoice, config: &str) -> Result<Factory, Error> {
        Ok(Factory(match choice {
            BackendChoice::Embree(mode) => Kind::Embree(mode, Device::with_config(config)?),
            BackendChoice::Bvh(mode) => {
                bvh_isa()?;
                Kind::Bvh(mode)
            }
        }))
    }

    /// What this factory builds.
    pub fn choice(&self) -> BackendChoice {
        match self.0 {
            Kind::Embree(mode, _) => BackendChoice::Embree(mode),
            Kind::Bvh(mode) => BackendChoice::Bvh(mode),
        }
    }

    /// The backend over `scene`'s mesh at `quality`, the scene's alpha cut-outs (`map_d`)
    /// filtering its hits. Call it inside the thread pool the build should use.
    pub fn build(&self, scene: &Scene, quality: BuildQuality) -> Result<Built, Error> {
        self.build_mesh(&scene.mesh, AlphaMask::hit_filter(scene), quality)
    }

    /// The backend over `mesh` at `quality`, every candidate hit tested by `filter` (`None`:
    /// all kept). [`Factory::build`] is this with a scene's alpha mask.
    pub fn build_mesh(
        &self,
        mesh: &Mesh,
        filter: Option<Arc<dyn HitFilter>>,
        quality: BuildQuality,
    ) -> Result<Built, Error> {
        Ok(match &self.0 {
            Kind::Embree(mode, device) => Built {
                backend: Box::new(EmbreeBackend::with_filter(
                    device,
                    mesh,
                    *mode,
                    quality.embree(),
                    filter,
                )?),
                bvh_isa: None,
            },
            Kind::Bvh(mode) => {
                let bvh = build_bvh(mesh, quality, filter.clone())?;
                let isa = bvh.isa();
                let instances = crate::bvh::InstanceLevel::build(mesh, quality.bvh(), filter, &bvh);
                Built {
                    backend: Box::new(BvhBackend::from_bvh(bvh, *mode).with_instances(instances)),
                    bvh_isa: Some(isa),
                }
            }
        })
    }
}

/// Builds the backend `choice` over `scene` at `quality`, with the scene's alpha cut-outs as
/// its hit filter (Embree on a new default device): [`Factory::new`] then [`Factory::build`].
pub fn build(scene: &Scene, choice: BackendChoice, quality: BuildQuality) -> Result<Built, Error> {
    Factory::new(choice)?.build(scene, quality)
}

/// The BVH over `mesh` at `quality`, `filter` testing its leaves' candidate hits, its kernels
/// on `CLUSTRAY_ISA`'s instruction set (else the CPU's best): what the BVH backend of
/// [`build`] traverses, for callers that need the tree itself (the benchmarks). Builds in
/// parallel on rayon's current pool.
///
/// Errors: [`Error::Unsupported`] without the feature `bvh`; [`Error::Isa`] for a bad
/// `CLUSTRAY_ISA`.
pub fn build_bvh(
    mesh: &Mesh,
    quality: BuildQuality,
    filter: Option<Arc<dyn HitFilter>>,
) -> Result<Bvh, Error> {
    let isa = bvh_isa()?;
    let mut bvh = Bvh::build_with(mesh, quality.bvh());
    bvh.set_hit_filter(filter);
    Ok(bvh.with_isa(isa)?)
}

/// The instruction set of the BVH's kernels, read from the environment at every call (a C host
/// may set `CLUSTRAY_ISA` between devices); [`Error::Unsupported`] without the feature `bvh`.
#[cfg(feature = "bvh")]
fn bvh_isa() -> Result<Isa, Error> {
    Ok(Isa::from_env()?)
}

/// Without the feature `bvh` no BVH backend is built.
#[cfg(not(feature = "bvh"))]
fn bvh_isa() -> Result<Isa, Error> {
    Err(Error::Unsupported {
        what: "the bvh backend",
        feature: "bvh",
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::StreamKind;
    use crate::ray::{Ray, RayHit};
    use crate::scene::{load_obj, LoadOptions};

    fn cornell() -> Scene {
        let obj = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.obj");
        load_obj(&obj, &LoadOptions::default()).expect("the bundled Cornell box loads")
    }

    /// Both backends come out of the one factory, named as chosen, only the BVH with an
    /// instruction set, and agree on what the camera's central ray hits.
    #[test]
    fn each_choice_builds_its_backend() {
        let scene = cornell();
        let c = scene.camera;
        let mut prims = Vec::new();
        for choice in [
            BackendChoice::Embree(EmbreeMode::Auto),
            BackendChoice::Bvh(BvhMode::Cluster),
        ] {
            let built = match build(&scene, choice, BuildQuality::High) {
                Ok(b) => b,
                Err(Error::Unsupported { .. }) if !choice.available() => continue,
                Err(e) => panic!("{}: {e}", choice.name()),
            };
            assert_eq!(built.backend.name(), choice.name());
            assert_eq!(
                built.bvh_isa.is_some(),
                matches!(choice, BackendChoice::Bvh(_))
            );
            let dir = (c.target - c.position).normalize();
            let mut rays = [RayHit::new(Ray::new(
                c.position,
                dir,
                0.0,
                f32::INFINITY,
                0,
            ))];
            built.backend.intersect(&mut rays, StreamKind::Unordered);
            assert!(rays[0].is_hit(), "{}", choice.name());
            prims.push(rays[0].hit.prim_id);
        }
        assert!(prims.windows(2).all(|w| w[0] == w[1]), "{prims:?}");
    }

    /// The BVH is a choice of this build exactly when the feature `bvh` is on; without it
    /// the factory says so before any scene is built.
    #[test]
    fn the_bvh_needs_its_feature() {
        let choice = BackendChoice::Bvh(BvhMode::Single);
        assert_eq!(choice.available(), cfg!(feature = "bvh"));
        assert!(BackendChoice::Embree(EmbreeMode::Single).available());
        match Factory::new(choice) {
            Ok(f) => {
                assert!(choice.available());
                assert_eq!(f.choice(), choice);
            }
            Err(e) => {
                assert!(!choice.available());
                assert!(matches!(e, Error::Unsupported { .. }), "{e}");
                assert!(e.to_string().contains("cargo feature `bvh`"), "{e}");
            }
        }
    }
}
