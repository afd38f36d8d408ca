//! # clustray
//!
//! A CPU ray-stream tracer that traces secondary rays *cluster by cluster*: each bounce's rays
//! are stored, grouped by direction (solid-angle cells of width epsilon) and origin (a Morton-
//! ordered grid of spatial cells), and traced one cluster at a time so BVH nodes and triangles
//! stay in cache. The image does not change; only the order of work does.
//!
//! Layers, bottom to top: [`clustray_sys`] (raw bindings) → [`embree`] (safe Embree layer) →
//! [`backend`] (the tracing trait, with Embree and pure-Rust BVH implementations, and
//! [`backend::build`], the factory every front end makes its backend with) → [`scene`]
//! (meshes, materials, loading) → [`cluster`] (ray keys and the ordered stream) → [`render`]
//! (the depth-by-depth path tracer and its film). [`sky`] and [`image_io`] sit beside them;
//! [`bench`](mod@bench) measures ray orders on top of all of them. Every fallible call returns
//! [`Error`].
//!
//! # Example: render a generated scene in cluster order
//!
//! ```
//! use clustray::backend::bvh::{BvhBackend, BvhMode};
//! use clustray::backend::embree::{EmbreeBackend, EmbreeMode};
//! use clustray::cluster::Order;
//! use clustray::render::{render, Control, Layer, RenderSettings};
//! use clustray::scene::generate::{generate, write_scene, GenParams};
//! use clustray::scene::{load_obj, LoadOptions};
//!
//! # fn main() -> clustray::Result<()> {
//! // A room with a ceiling light and displaced spheres (20 000 triangles), written as OBJ + MTL
//! // and loaded back like any scene.
//! let dir = std::env::temp_dir().join(format!("clustray-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir).map_err(|e| clustray::Error::File {
//!     path: dir.clone(),
//!     message: e.to_string(),
//! })?;
//! let obj = dir.join("room.obj");
//! write_scene(&generate(&GenParams { triangles: 20_000, seed: 1, base: None })?, &obj)?;
//! let scene = load_obj(&obj, &LoadOptions::default())?;
//!
//! let settings = RenderSettings {
//!     width: 32,
//!     height: 24,
//!     spp: 2,
//!     max_depth: 3,
//!     order: Order::Clustered,
//!     ..RenderSettings::default()
//! };
//! let device = clustray::embree::Device::new()?;
//! let embree = EmbreeBackend::new(&device, &scene.mesh, EmbreeMode::Auto)?;
//! let (film, stats) = render(&scene, &embree, &settings, &mut Control::default())?;
//! assert_eq!(film.pixels(), 32 * 24);
//! assert!(stats.total_rays() > 0);
//!
//! // The order changes only the speed: the same image from pixel order, and from the pure-Rust
//! // BVH (which agrees with Embree up to float rounding).
//! let pixel_order = RenderSettings { order: Order::Generation, ..settings.clone() };
//! let (same, _) = render(&scene, &embree, &pixel_order, &mut Control::default())?;
//! assert_eq!(film.beauty_mean(), same.beauty_mean());
//! let bvh = BvhBackend::new(&scene.mesh, BvhMode::Cluster);
//! let (other, _) = render(&scene, &bvh, &settings, &mut Control::default())?;
//! let total = |f: &clustray::render::Film, l| f.layer_mean(l).iter().map(|c| c.element_sum()).sum::<f32>();
//! let (a, b) = (total(&film, Layer::Direct), total(&other, Layer::Direct));
//! assert!(a > 0.0 && (a - b).abs() <= 0.02 * a, "embree {a}, bvh {b}");
//! # let _ = std::fs::remove_dir_all(&dir);
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]
// `unsafe` lives only in the FFI layers (`embree`, `openexr`, `capi`) and the CPU-dispatch module
// (`bvh/simd.rs`: kernels compiled for an instruction set chosen at run time), which allow it.
#![deny(unsafe_code)]
// `!(x > 0.0)` is used on purpose: it is true for NaN, which must be rejected too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// No unwrap/expect on input-derived data in the library (tests may).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used))]

pub use error::{Error, Result, SettingError};
pub use memory::huge_page_policy;

pub mod backend;
pub mod bench;
pub mod bvh;
// The C ABI: its functions are exported from the cdylib whatever the module's visibility; the
// module is public only so that the Rust tests can call them directly.
#[cfg(feature = "capi")]
#[doc(hidden)]
pub mod capi;
pub mod cluster;
pub mod embree;
pub mod error;
pub mod image_io;
mod memory;
mod openexr;
pub mod ray;
pub mod rayfile;
pub mod render;
pub mod scene;
pub mod sky;
