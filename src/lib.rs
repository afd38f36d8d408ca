//! # clustray
//!
//! A CPU ray-stream tracer that traces secondary rays *cluster by cluster*: each bounce's rays
//! are stored, grouped by direction (solid-angle cells of width epsilon) and origin (a Morton-
//! ordered grid of spatial cells), and traced one cluster at a time so BVH nodes and triangles
//! stay in cache. The image does not change; only the order of work does.
//!
//! Layers, bottom to top: [`clustray_sys`] (raw bindings) → [`embree`] (safe Embree layer) →
//! [`backend`] (the tracing trait, with Embree and pure-Rust BVH implementations) → [`scene`]
//! (meshes, materials, loading).
#![warn(missing_docs)]

pub mod backend;
pub mod cluster;
pub mod embree;
pub mod ray;
pub mod scene;
