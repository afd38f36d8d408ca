//! Robust ray origins: offset a surface point along the geometric normal by a few ulps of its
//! own magnitude (Wächter & Binder, "A Fast and Robust Method for Avoiding Self-Intersection",
//! Ray Tracing Gems ch. 6), so rays neither re-hit their own triangle nor a coplanar duplicate
//! face (McGuire's CornellBox-Original has those), at any scene scale.

use glam::Vec3;

const ORIGIN: f32 = 1.0 / 32.0;
const FLOAT_SCALE: f32 = 1.0 / 65536.0;
const INT_SCALE: f32 = 256.0;

/// `p` moved off its surface to the side of `n` (the geometric normal, normalised, pointing to
/// the side the new ray leaves on).
#[inline]
pub fn offset_origin(p: Vec3, n: Vec3) -> Vec3 {
    let of = n * INT_SCALE;
    let step = |p: f32, o: f32, nn: f32| -> f32 {
        if p.abs() < ORIGIN {
            p + FLOAT_SCALE * nn
        } else {
            let o = o as i32;
            let bits = p.to_bits() as i32;
            f32::from_bits((if p < 0.0 { bits - o } else { bits + o }) as u32)
        }
    };
    Vec3::new(
        step(p.x, of.x, n.x),
        step(p.y, of.y, n.y),
        step(p.z, of.z, n.z),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_to_the_normal_side_at_any_scale() {
        for scale in [1e-3f32, 1.0, 500.0, 1e6] {
            let p = Vec3::new(0.3, -0.7, 0.2) * scale;
            let n = Vec3::new(0.0, 1.0, 0.0);
            let q = offset_origin(p, n);
            assert!(q.y > p.y, "scale {scale}");
            assert!((q.y - p.y) < 1e-3 * scale.max(1.0));
            let q = offset_origin(p, -n);
            assert!(q.y < p.y, "scale {scale}");
        }
    }
}
