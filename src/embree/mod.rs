//! Safe layer over Embree 3 or 4 (whichever `clustray-sys` found): ownership, errors, and the
//! one place the two generations differ ([`Submission`]; `query.rs`).
//!
//! Follows Embree's own shape: [`Device`] → [`SceneBuilder`] → triangle geometry → [`commit`]
//! → [`Scene`] queries. Above this module nothing knows which Embree it has, except to report
//! [`EMBREE_MAJOR`] / [`Device::version`] and to choose among the submissions that exist
//! ([`HAS_STREAMS`]). Every Embree error reported through the device's error callback comes
//! back as an [`EmbreeError`]; nothing is ignored.
//!
//! [`commit`]: SceneBuilder::commit
#![allow(unsafe_code)]

mod device;
mod query;
mod scene;

pub use device::{Device, EmbreeError};
pub use query::{PacketWidth, StreamFlag, Submission, EMBREE_MAJOR, EMBREE_VERSION, HAS_STREAMS};
pub use scene::{BuildQuality, Scene, SceneBuilder, SceneFlags};
