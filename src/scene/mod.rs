//! The scene as every backend and the renderer see it: one indexed triangle mesh with a material
//! per triangle (some of it instanced prototypes), the emissive triangles, a camera and the sky (background and sun), loaded from
//! Wavefront OBJ/MTL or glTF 2.0 ([`load_scene`]).

pub mod alpha;
mod camera;
pub mod generate;
pub mod gltf;
pub mod instance;
mod load;
mod material;
mod mesh;
mod obj;
mod parse_error;
pub mod punctual;
mod sidecar;
pub mod texture;
mod texture_name;
mod warning;

pub use alpha::AlphaMask;
pub use camera::CameraDesc;
pub use instance::{Instance, Instancing};
pub use load::{load_obj, load_scene, LoadOptions, SceneError};
pub use material::{Material, MaterialKind};
pub use mesh::{Aabb, Mesh};
pub use parse_error::ParseError;
pub use punctual::{PunctualKind, PunctualLight};
pub use sidecar::{Sidecar, SidecarEnvmap, SidecarError, SidecarSun};
pub use texture::{MaterialTextures, Texture, TextureError, TextureMap};
pub use warning::{Warning, WarningKind};

use crate::sky::Sky;

/// A loaded scene, ready for a backend to build over.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The geometry.
    pub mesh: Mesh,
    /// Materials; `mesh.material_ids` index into this.
    pub materials: Vec<Material>,
    /// Camera (from the sidecar, or framing the bounds).
    pub camera: CameraDesc,
    /// Light from directions that hit nothing: constant or environment-map background, and
    /// an optional sun.
    pub sky: Sky,
    /// Lights of no size (glTF's `KHR_lights_punctual`): points, spots, directional lights.
    pub punctual_lights: Vec<PunctualLight>,
    /// Warnings collected while loading (unsupported MTL statements, missing MTL...), in the
    /// order they were found.
    pub warnings: Vec<Warning>,
}

impl Scene {
    /// Builds the MIP pyramids of every texture map shading filters
    /// ([`MaterialTextures::filtered`]), in parallel, once per texture and colour space.
    /// Loading does it; a render does it for a scene made otherwise (a no-op when built).
    pub fn prepare_mips(&self) {
        use rayon::prelude::*;
        // Every render call runs this: one hash lookup per map, not a scan of those seen.
        let mut seen = std::collections::HashSet::new();
        let maps: Vec<&TextureMap> = self
            .materials
            .iter()
            .flat_map(|m| m.textures.filtered())
            .filter(|m| {
                seen.insert((
                    std::sync::Arc::as_ptr(&m.texture),
                    m.color_space == texture::ColorSpace::Srgb,
                ))
            })
            .collect();
        maps.par_iter().for_each(|m| m.prepare_mips());
    }

    /// Indices of world triangles whose material emits light and whose area is non-zero
    /// (prototypes' triangles are never lights: see [`instance`]).
    pub fn emissive_triangles(&self) -> Vec<u32> {
        (0..self.mesh.world_triangles() as u32)
            .filter(|&t| {
                let m = &self.materials[self.mesh.material_ids[t as usize] as usize];
                m.emission.max_element() > 0.0 && self.mesh.triangle_area(t as usize) > 0.0
            })
            .collect()
    }
}
