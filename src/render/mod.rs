//! The renderer: camera, BSDFs, lights, film with the four light layers, and the wavefront
//! integrator whose depth loop follows the paper (order the stored rays into clusters → trace
//! and shade cluster by cluster → store the next rays).

pub mod accum;
pub mod alias;
pub mod auto;
pub mod bsdf;
pub mod bump;
pub mod camera;
pub mod film;
pub mod footprint;
pub mod frame;
pub mod light;
pub mod microfacet;
pub mod offset;
pub mod photon;
pub mod photon_map;
pub mod sampler;
pub mod settings;
pub mod shade;
pub mod tiles;
pub mod wavefront;

pub use film::{Film, Layer};
pub use footprint::{Footprint, TextureFilter};
pub use frame::{
    film_from_pixel_sums, render, render_pixels, render_pixels_in, Control, PixelSum, RangeState,
};
pub use photon::{photon_rays, Caustics, PhotonDepth, PhotonParams, PhotonStats};
pub use settings::{check_threads, DepthStats, RenderSettings, RenderStats, MAX_THREADS};
pub use tiles::TileOrder;
