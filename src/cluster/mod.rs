//! The paper's idea in one place: cluster keys and the ordering of a ray stream.
//!
//! A stored ray gets a key `(origin cell, direction cell)`:
//! - **direction cell**: the sphere of directions is cut into the six faces of a cube map, each
//!   face into `n x n` cells whose edges are equal *angles* (the face coordinate is warped by
//!   `atan`), with `n = ceil(90° / epsilon)`; so a cell spans about epsilon degrees each way
//!   (the user's `--cluster-angle`);
//! - **origin cell**: a uniform `g x g x g` grid over the scene bounds (`--cluster-cells g`, or
//!   derived from the ray count: about 64 rays per cell), numbered along a Morton (Z-order)
//!   curve so cells adjacent in the key are adjacent in space.
//!
//! The key is origin-major: consecutive clusters start in the same region (then in Morton-
//! neighbouring regions) and differ in direction, so the nodes and triangles around their
//! origins stay in cache from one cluster to the next, and tiny clusters merge with their
//! neighbours (BENCHMARKS.md, "Key layout", has the measurement behind this choice).
//! Ordering ([`StreamOrder`]) is a parallel LSD radix sort of packed `(key, born index)` words on
//! the key's significant bits, stable, so ties keep born order and the result is independent of
//! the thread count.

mod key;
pub mod keys;
mod order;
mod radix;
pub mod stream;

pub use key::{ClusterParams, KeyBuilder};
pub use order::{Cluster, Order, OrderStats, UnknownOrder, AUTO_MIN_RAYS, AUTO_MIN_TRIANGLES};
pub use radix::{radix_sort_by, radix_sort_pairs, radix_sort_u64};
pub use stream::{split_clusters, StreamOrder};
