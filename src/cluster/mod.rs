//! The paper's idea in one place: cluster keys and the ordering of a ray stream.
//!
//! A stored ray gets a key `(direction cell, origin cell)`:
//! - **direction cell**: the sphere of directions is cut into the six faces of a cube map, each
//!   face into `n x n` cells whose edges are equal *angles* (the face coordinate is warped by
//!   `atan`), with `n = ceil(90° / epsilon)`; so a cell spans about epsilon degrees each way
//!   (the user's `--cluster-angle`);
//! - **origin cell**: a uniform `g x g x g` grid over the scene bounds (`--cluster-cells g`, or
//!   derived from the scene size), numbered along a Morton (Z-order) curve so cells adjacent in
//!   the key are adjacent in space.
//!
//! The key is direction-major: consecutive clusters point the same way from neighbouring
//! regions, which is what lets tiny clusters be merged with their Morton neighbours.
//! Ordering is a parallel LSD radix sort on the packed key (only its significant bits), stable,
//! so ties keep generation order and the result is independent of thread count.

mod key;
mod order;
mod radix;

pub use key::{ClusterParams, KeyBuilder};
pub use order::{Cluster, Order, OrderStats, Ordering};
pub use radix::radix_sort_pairs;
