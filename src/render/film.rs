//! The film: per-pixel sums of beauty, the paper's four light components and the first-hit
//! AOVs, divided by the sample count at the end.

use glam::Vec3;

/// The four light components of the paper; every path contribution goes to exactly one.
///
/// Classification (by the first surface vertex `v1` the camera ray hits, and the vertex `vk`
/// the light arrives at — straight from an emitter, by next-event estimation or by a BSDF
/// sample that hits an emitter or escapes to the environment):
/// - light arriving at the camera itself (emitter or environment seen directly): `Direct`;
/// - `v1` specular (mirror, glass): `Specular`;
/// - `k == 1` (light reaching the non-specular first surface straight from an emitter):
///   `Direct`;
/// - `k >= 2` and some vertex `v2..vk` is specular: `Caustics`;
/// - otherwise (`k >= 2`, only diffuse/glossy vertices): `Indirect`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layer {
    /// Emitters seen directly, and light reaching the first visible surface from an emitter.
    Direct = 0,
    /// Paths whose first scattering is specular.
    Specular = 1,
    /// Diffuse/glossy inter-reflection with no specular vertex.
    Indirect = 2,
    /// Diffuse/glossy vertex lit through at least one specular vertex.
    Caustics = 3,
}

impl Layer {
    /// The layer names, in index order.
    pub const NAMES: [&'static str; 4] = ["direct", "specular", "indirect", "caustics"];

    /// Classifies light arriving at path vertex `k` (0 = the camera).
    #[inline]
    pub fn classify(k: u32, v1_specular: bool, specular_after_v1: bool) -> Layer {
        if k == 0 {
            Layer::Direct
        } else if v1_specular {
            Layer::Specular
        } else if k == 1 {
            Layer::Direct
        } else if specular_after_v1 {
            Layer::Caustics
        } else {
            Layer::Indirect
        }
    }
}

/// Accumulated image.
#[derive(Clone, Debug)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Samples per pixel accumulated (the divisor).
    pub spp: u32,
    /// Sum of every contribution, accumulated independently of the layers.
    pub beauty: Vec<Vec3>,
    /// Per-layer sums, indexed by [`Layer`].
    pub layers: [Vec<Vec3>; 4],
    /// First-hit albedo sums.
    pub albedo: Vec<Vec3>,
    /// First-hit shading normal sums.
    pub normal: Vec<Vec3>,
    /// First-hit distance sums (0 for misses).
    pub depth: Vec<f32>,
}

impl Film {
    /// A black film.
    pub fn new(width: u32, height: u32) -> Film {
        let n = (width as usize) * (height as usize);
        Film {
            width,
            height,
            spp: 0,
            beauty: vec![Vec3::ZERO; n],
            layers: std::array::from_fn(|_| vec![Vec3::ZERO; n]),
            albedo: vec![Vec3::ZERO; n],
            normal: vec![Vec3::ZERO; n],
            depth: vec![0.0; n],
        }
    }

    /// Number of pixels.
    pub fn pixels(&self) -> usize {
        self.beauty.len()
    }

    fn scale(&self) -> f32 {
        if self.spp == 0 {
            0.0
        } else {
            1.0 / self.spp as f32
        }
    }

    /// Mean beauty per pixel.
    pub fn beauty_mean(&self) -> Vec<Vec3> {
        let s = self.scale();
        self.beauty.iter().map(|&v| v * s).collect()
    }

    /// Mean of one layer per pixel.
    pub fn layer_mean(&self, layer: Layer) -> Vec<Vec3> {
        let s = self.scale();
        self.layers[layer as usize].iter().map(|&v| v * s).collect()
    }

    /// Mean first-hit albedo.
    pub fn albedo_mean(&self) -> Vec<Vec3> {
        let s = self.scale();
        self.albedo.iter().map(|&v| v * s).collect()
    }

    /// Mean first-hit normal.
    pub fn normal_mean(&self) -> Vec<Vec3> {
        let s = self.scale();
        self.normal.iter().map(|&v| v * s).collect()
    }

    /// Mean first-hit distance.
    pub fn depth_mean(&self) -> Vec<f32> {
        let s = self.scale();
        self.depth.iter().map(|&v| v * s).collect()
    }
}
