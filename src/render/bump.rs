//! Shading normals perturbed by bump (height) maps and tangent-space normal maps.
//!
//! The tangent frame is the triangle's own: `dp/du` and `dp/dv` from its corner positions and
//! texture coordinates (pbrt's construction). A bump map of height `h(u, v)` (times `-bm`,
//! in scene units) displaces the surface along the normal; the perturbed normal is that of the
//! displaced surface, `(dp/du + h_u n) x (dp/dv + h_v n)`, with the height's gradient from
//! [`crate::scene::TextureMap::bump`]. A normal map's `(x, y, z)` (decoded `2 c - 1`) is
//! `x T + y B + z n`, with `T` along `dp/du` made orthogonal to `n` and `B = n x T` turned to
//! `dp/dv`'s side (MikkTSpace's convention per triangle, as Blender bakes them). A normal map
//! wins over a bump map on the same material. Where the frame is degenerate (no texture
//! coordinates, or all three the same) or the result would face away from the geometric
//! normal, the normal is left as it was.

use crate::scene::{MaterialTextures, Mesh};
use glam::{Vec2, Vec3};

/// `dp/du` and `dp/dv` of triangle `t` with its corners at `corners` (in scene space), or
/// `None` for a degenerate parametrisation.
fn tangents(mesh: &Mesh, t: usize, corners: [Vec3; 3]) -> Option<(Vec3, Vec3)> {
    let [a, b, c] = corners;
    let uv = |u, v| mesh.uv(t, u, v);
    let (t0, t1, t2) = (uv(0.0, 0.0)?, uv(1.0, 0.0)?, uv(0.0, 1.0)?);
    let (d1, d2): (Vec2, Vec2) = (t1 - t0, t2 - t0);
    let det = d1.x * d2.y - d1.y * d2.x;
    if !(det.abs() > 1e-12) {
        return None;
    }
    let (e1, e2) = (b - a, c - a);
    let dpdu = (e1 * d2.y - e2 * d1.y) / det;
    let dpdv = (e2 * d1.x - e1 * d2.x) / det;
    (dpdu.is_finite() && dpdv.is_finite()).then_some((dpdu, dpdv))
}

/// The shading normal `ns` of triangle `t` (its corners in scene space at `corners`) at
/// texture coordinates `uv`, perturbed by the
/// material's normal or bump map (unchanged if it has neither), both read at full
/// resolution; `ng` is the geometric normal on `ns`'s side.
///
/// Why not MIP-mapped like colour maps: filtering a height or normal field flattens it, and
/// the detail lost would have darkened the surface (normals tilted off the light, paths ending
/// below the horizon): on Sibenik, bump maps read from the footprint's MIP level brightened
/// the picture by 20% against the full-resolution one, which is what Mitsuba 3 matches, and
/// shading cost 1.7x more. Turning the lost detail into roughness (Toksvig, LEAN mapping) is
/// the known remedy, not done here.
pub fn perturb(
    mesh: &Mesh,
    t: usize,
    corners: [Vec3; 3],
    textures: &MaterialTextures,
    uv: Vec2,
    ns: Vec3,
    ng: Vec3,
) -> Vec3 {
    if textures.normal.is_none() && textures.bump.is_none() {
        return ns;
    }
    let Some((dpdu, dpdv)) = tangents(mesh, t, corners) else {
        return ns;
    };
    let n = if let Some(map) = &textures.normal {
        let Some(tan) = (dpdu - ns * ns.dot(dpdu)).try_normalize() else {
            return ns;
        };
        let bit = ns.cross(tan);
        let bit = if bit.dot(dpdv) < 0.0 { -bit } else { bit };
        let m = map.normal(uv);
        tan * m.x + bit * m.y + ns * m.z
    } else if let Some(map) = &textures.bump {
        let g = map.bump_gradient(uv);
        let side = dpdu.cross(dpdv).dot(ns).signum();
        (dpdu + ns * g.x).cross(dpdv + ns * g.y) * side
    } else {
        return ns;
    };
    match n.try_normalize() {
        Some(n) if n.dot(ng) > 0.0 => n,
        _ => ns,
    }
}
