//! Counter-based random numbers: a pure function of (seed, pixel, sample, depth, dimension),
//! never of execution order, so every ray order and thread count gives the same image.

/// Random-number dimensions used by the integrator at each depth.
pub mod dim {
    /// Pixel jitter x.
    pub const PIXEL_X: u32 = 0;
    /// Pixel jitter y.
    pub const PIXEL_Y: u32 = 1;
    /// Emitter triangle choice.
    pub const LIGHT_PICK: u32 = 2;
    /// Point on the emitter, first coordinate.
    pub const LIGHT_U: u32 = 3;
    /// Point on the emitter, second coordinate.
    pub const LIGHT_V: u32 = 4;
    /// BSDF lobe choice.
    pub const BSDF_LOBE: u32 = 5;
    /// BSDF direction, first coordinate.
    pub const BSDF_U: u32 = 6;
    /// BSDF direction, second coordinate.
    pub const BSDF_V: u32 = 7;
    /// Russian roulette.
    pub const ROULETTE: u32 = 8;
}

#[inline]
fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58476d1ce4e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d049bb133111eb);
    z ^ (z >> 31)
}

/// The random stream of one path sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PathRng {
    base: u64,
}

impl PathRng {
    /// The stream of sample `sample` of pixel `pixel` under `seed`.
    #[inline]
    pub fn new(seed: u32, pixel: u32, sample: u32) -> PathRng {
        PathRng {
            base: mix64(
                ((pixel as u64) << 32 | sample as u64) ^ mix64(seed as u64 ^ 0x5851f42d4c957f2d),
            ),
        }
    }

    /// Uniform number in [0, 1) for `(depth, dimension)`.
    #[inline]
    pub fn get(&self, depth: u32, dimension: u32) -> f32 {
        let h = mix64(
            self.base ^ ((depth as u64) << 16 | dimension as u64).wrapping_mul(0x9e3779b97f4a7c15),
        );
        (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_and_decorrelated() {
        let n = 200_000;
        let mut sum = 0.0f64;
        let mut sum_xy = 0.0f64;
        for i in 0..n {
            let r = PathRng::new(1, i / 16, i % 16);
            let (a, b) = (r.get(0, 0) as f64, r.get(0, 1) as f64);
            assert!((0.0..1.0).contains(&a));
            sum += a;
            sum_xy += (a - 0.5) * (b - 0.5);
        }
        assert!((sum / n as f64 - 0.5).abs() < 0.005);
        assert!((sum_xy / n as f64).abs() < 0.002);
        assert_ne!(
            PathRng::new(1, 2, 3).get(1, 2),
            PathRng::new(2, 2, 3).get(1, 2)
        );
    }
}
