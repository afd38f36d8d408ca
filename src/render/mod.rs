//! The renderer: camera, materials, lights, film and the wavefront integrator whose depth loop
//! follows the paper (generate → order into clusters → trace cluster by cluster → shade).

pub mod bsdf;
pub mod camera;
pub mod film;
pub mod light;
pub mod offset;
pub mod sampler;
pub mod wavefront;

pub use film::{Film, Layer};
pub use wavefront::{render, DepthStats, RenderSettings, RenderStats};
