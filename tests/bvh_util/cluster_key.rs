//! The quick clustering key of the BVH measurements, shared by tests/bvh_util.rs and
//! examples/bvh_agree.rs (included with `#[path]`).

use glam::Vec3;

/// Cluster key of a ray of direction `dir` from `org`: cube-map direction cell (`dir_cells`²
/// per face), then the Morton code of the origin on a 2^`org_bits` grid over `bounds`.
pub fn cluster_key(
    dir: Vec3,
    org: Vec3,
    bounds: &clustray::scene::Aabb,
    dir_cells: u32,
    org_bits: u32,
) -> u64 {
    let d = dir;
    // Cube-map face and cell.
    let a = d.abs();
    let (face, u, v) = if a.x >= a.y && a.x >= a.z {
        (if d.x > 0.0 { 0 } else { 1 }, d.y / a.x, d.z / a.x)
    } else if a.y >= a.z {
        (if d.y > 0.0 { 2 } else { 3 }, d.x / a.y, d.z / a.y)
    } else {
        (if d.z > 0.0 { 4 } else { 5 }, d.x / a.z, d.y / a.z)
    };
    let q = |x: f32| (((x * 0.5 + 0.5) * dir_cells as f32) as u32).min(dir_cells - 1) as u64;
    let dcell = (face * dir_cells as u64 + q(u)) * dir_cells as u64 + q(v);
    let n = (1u32 << org_bits) as f32;
    let p = (org - bounds.min) / bounds.extent().max(Vec3::splat(1e-20));
    let qi = |x: f32| ((x * n).clamp(0.0, n - 1.0)) as u64;
    let (x, y, z) = (qi(p.x), qi(p.y), qi(p.z));
    let mut m = 0u64;
    for bit in 0..org_bits {
        m |= ((x >> bit) & 1) << (3 * bit);
        m |= ((y >> bit) & 1) << (3 * bit + 1);
        m |= ((z >> bit) & 1) << (3 * bit + 2);
    }
    (dcell << (3 * org_bits)) | m
}
