//! Fuzz target `ray_order`: arbitrary ray streams (origins and directions from raw `f32` bits:
//! NaN, infinities, denormals, zero vectors), arbitrary cluster parameters (validated first;
//! invalid ones skipped) and scene bounds through `clustray::cluster::StreamOrder` for
//! every `Order`, and arbitrary pairs through `radix_sort_pairs`.
//!
//! Properties (`clustray_fuzz::order`): the permutation is a permutation of `0..n`; the
//! clusters partition `0..n` in order, each of `1..=max_cluster` rays; the clustered order is
//! sorted by key and stable; `radix_sort_pairs` equals `std`'s stable sort on the masked key.
#![no_main]

use arbitrary::Arbitrary;
use clustray::cluster::ClusterParams;
use clustray::scene::Aabb;
use clustray_fuzz::order::{check_orders, check_radix, v3};
use glam::Vec3;
use libfuzzer_sys::fuzz_target;

/// One fuzz case.
#[derive(Arbitrary, Debug)]
struct Case {
    /// Raw bits of `angle_deg` (when `angle_raw`), else tenths of a degree.
    angle_bits: u32,
    angle_raw: bool,
    cells: u16,
    max_cluster: u16,
    min_cluster: u16,
    bounds: [u32; 6],
    salt: u64,
    /// Origin xyz and direction xyz as raw bits.
    rays: Vec<[u32; 6]>,
    /// Repeats the ray list up to 8 times (long runs of equal keys).
    repeat: u8,
    sort_bits: u8,
    pairs: Vec<(u64, u32)>,
}

fuzz_target!(|case: Case| {
    let angle_deg = if case.angle_raw {
        f32::from_bits(case.angle_bits)
    } else {
        (case.angle_bits % 1000) as f32 * 0.1
    };
    let params = ClusterParams {
        angle_deg,
        cells: u32::from(case.cells) % 1100,
        max_cluster: u32::from(case.max_cluster) % 3000,
        min_cluster: u32::from(case.min_cluster) % 3000,
    };
    let bounds = Aabb {
        min: v3(&case.bounds[..3]),
        max: v3(&case.bounds[3..]),
    };
    let base: Vec<(Vec3, Vec3)> = case
        .rays
        .iter()
        .take(4096)
        .map(|r| (v3(&r[..3]), v3(&r[3..])))
        .collect();
    let reps = 1 + usize::from(case.repeat % 8);
    let rays: Vec<(Vec3, Vec3)> = (0..reps).flat_map(|_| base.iter().copied()).collect();
    if params.validate().is_ok() {
        check_orders(&params, &bounds, &rays, case.salt);
    }
    let mut pairs = case.pairs;
    pairs.truncate(1 << 16);
    check_radix(&pairs, u32::from(case.sort_bits) % 65);
});
