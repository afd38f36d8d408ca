//! Helpers shared by the integration tests.
#![allow(dead_code)]

use clustray::backend::embree::{EmbreeBackend, EmbreeMode};
use clustray::embree::Device;
use clustray::scene::{load_obj, LoadOptions, Scene};
use std::path::{Path, PathBuf};

pub mod gltf_write;
pub mod reference;
pub mod unzip;

/// Embree and the BVH (cluster walk) over `scene`, each with the scene's alpha mask as its hit
/// filter, as the command line builds them (the library's factory; high build quality).
pub fn alpha_backends(scene: &Scene) -> Vec<(&'static str, Box<dyn clustray::backend::Backend>)> {
    use clustray::backend::bvh::BvhMode;
    use clustray::backend::{build, BackendChoice, BuildQuality};
    [
        BackendChoice::Embree(EmbreeMode::Auto),
        BackendChoice::Bvh(BvhMode::Cluster),
    ]
    .into_iter()
    .map(|c| {
        let built = build(scene, c, BuildQuality::High).expect("backend");
        (c.name(), built.backend)
    })
    .collect()
}

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The bundled Cornell box.
pub fn cornell() -> Scene {
    load_obj(
        &root().join("scenes/cornell-box.obj"),
        &LoadOptions::default(),
    )
    .expect("load")
}

/// Loads a scene file.
pub fn load(path: &Path) -> Scene {
    load_obj(path, &LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// An Embree backend over `scene`.
pub fn embree(scene: &Scene, mode: EmbreeMode) -> EmbreeBackend {
    EmbreeBackend::new(&Device::new().expect("device"), &scene.mesh, mode).expect("embree")
}
