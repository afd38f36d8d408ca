//! MIP pyramids: each level of a texture half the size of the one below (rounded down, at
//! least one texel), down to 1x1, so that a lookup whose footprint covers many texels reads a
//! few texels of a smaller image that already hold their mean.
//!
//! A level's texel is the box mean of the 2x2 (3 where a size is odd) texels under it, taken
//! in the colour space a map reads the texture in: an sRGB colour map is averaged in linear
//! light (averaging the encoded bytes darkens every edge between light and dark). Levels hold
//! linear values, 16-bit for 8- and 16-bit images, float for float ones: re-encoding them as
//! 8-bit sRGB, as GPUs do, would brighten a black-and-white checker's mean by 0.6% (the
//! nearest code to linear 0.5 is 0.503). So one pyramid is built per colour space a texture
//! is read in, on first use or at load ([`super::Texture::prepare_mips`]), each level in
//! parallel; an 8-bit texture's pyramids add two thirds of its own size each.

use super::{srgb_table, srgb_to_linear, ColorSpace, Texels};
use glam::Vec4;
use rayon::prelude::*;
use std::sync::OnceLock;

/// Texels of one image level, with its size.
#[derive(Clone, Copy)]
pub(super) struct LevelRef<'a> {
    pub(super) width: u32,
    pub(super) height: u32,
    pub(super) texels: &'a Texels,
}

impl LevelRef<'_> {
    /// Linear RGBA of texel `(x, y)` (clamped to the image), row 0 at the top; RGB
    /// sRGB-decoded when `space` is [`ColorSpace::Srgb`] and the texels are not float.
    #[inline]
    pub(super) fn texel(&self, x: u32, y: u32, space: ColorSpace) -> Vec4 {
        let i =
            y.min(self.height - 1) as usize * self.width as usize + x.min(self.width - 1) as usize;
        match self.texels {
            Texels::L8(t) => {
                let l = t[i];
                if space == ColorSpace::Srgb {
                    let v = srgb_table()[l as usize];
                    Vec4::new(v, v, v, 1.0)
                } else {
                    let v = l as f32;
                    Vec4::new(v, v, v, 255.0) / 255.0
                }
            }
            Texels::U8(t) => {
                let [r, g, b, a] = t[i];
                let alpha = f32::from(a) / 255.0;
                if space == ColorSpace::Srgb {
                    let lut = srgb_table();
                    Vec4::new(lut[r as usize], lut[g as usize], lut[b as usize], alpha)
                } else {
                    Vec4::new(r as f32, g as f32, b as f32, a as f32) / 255.0
                }
            }
            Texels::U16(t) => {
                let c = Vec4::from(t[i].map(|v| f32::from(v) / 65535.0));
                if space == ColorSpace::Srgb {
                    Vec4::new(
                        srgb_to_linear(c.x),
                        srgb_to_linear(c.y),
                        srgb_to_linear(c.z),
                        c.w,
                    )
                } else {
                    c
                }
            }
            Texels::F32(t) => Vec4::from(t[i]),
        }
    }

    /// Bilinear lookup between texel centres at texture coordinates `uv` (finite, already
    /// clamped to [0, 1] where `clamp`; v = 0 at the bottom), repeating outside [0, 1] or,
    /// with `clamp`, extending the edge texels.
    #[inline]
    pub(super) fn bilinear(&self, uv: glam::Vec2, space: ColorSpace, clamp: bool) -> Vec4 {
        let (w, h) = (self.width as f32, self.height as f32);
        let x = uv.x * w - 0.5;
        let y = (1.0 - uv.y) * h - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |i: f32, n: u32| -> u32 {
            let i = i as i64; // saturates
            if clamp {
                i.clamp(0, i64::from(n) - 1) as u32
            } else {
                i.rem_euclid(i64::from(n)) as u32
            }
        };
        let (xa, xb) = (wrap(x0, self.width), wrap(x0 + 1.0, self.width));
        let (ya, yb) = (wrap(y0, self.height), wrap(y0 + 1.0, self.height));
        let top = self
            .texel(xa, ya, space)
            .lerp(self.texel(xb, ya, space), fx);
        let bottom = self
            .texel(xa, yb, space)
            .lerp(self.texel(xb, yb, space), fx);
        top.lerp(bottom, fy)
    }

    /// The level above: half the size (rounded down, at least 1), each texel the mean of the
    /// texels under it read in `space`, stored linear (16-bit, or float for float texels).
    fn reduce(&self, space: ColorSpace) -> Level {
        let (sw, sh) = (self.width, self.height);
        let (dw, dh) = ((sw / 2).max(1), (sh / 2).max(1));
        // Source texels [d * s / n, (d + 1) * s / n): 2 each, 3 for the last of an odd size.
        let span = |d: u32, s: u32, n: u32| {
            let (a, b) = (u64::from(d) * u64::from(s), u64::from(d + 1) * u64::from(s));
            (a / u64::from(n)) as u32..(b / u64::from(n)) as u32
        };
        let mean = |i: usize| -> Vec4 {
            let (x, y) = ((i % dw as usize) as u32, (i / dw as usize) as u32);
            let (xs, ys) = (span(x, sw, dw), span(y, sh, dh));
            let mut sum = Vec4::ZERO;
            for sy in ys.clone() {
                for sx in xs.clone() {
                    sum += self.texel(sx, sy, space);
                }
            }
            sum / (xs.len() * ys.len()) as f32
        };
        let n = dw as usize * dh as usize;
        let texels = match self.texels {
            Texels::L8(_) | Texels::U8(_) | Texels::U16(_) => Texels::U16(
                (0..n)
                    .into_par_iter()
                    .map(|i| {
                        mean(i)
                            .to_array()
                            .map(|v| (v.clamp(0.0, 1.0) * 65535.0 + 0.5) as u16)
                    })
                    .collect(),
            ),
            Texels::F32(_) => {
                Texels::F32((0..n).into_par_iter().map(|i| mean(i).to_array()).collect())
            }
        };
        Level {
            width: dw,
            height: dh,
            texels,
        }
    }
}

/// One level above the texture's own texels.
pub(super) struct Level {
    width: u32,
    height: u32,
    texels: Texels,
}

impl Level {
    /// Its texels.
    pub(super) fn view(&self) -> LevelRef<'_> {
        LevelRef {
            width: self.width,
            height: self.height,
            texels: &self.texels,
        }
    }

    /// Bytes its texels take.
    fn bytes(&self) -> usize {
        self.texels.bytes()
    }
}

/// The pyramids of a texture, one per colour space it is read in, built when first asked for.
#[derive(Default)]
pub(super) struct Pyramids {
    srgb: OnceLock<Vec<Level>>,
    linear: OnceLock<Vec<Level>>,
}

/// Derived data: a texture prints (and compares in tests) the same whether or not its
/// pyramids were built yet.
impl std::fmt::Debug for Pyramids {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Pyramids")
    }
}

impl Pyramids {
    /// The levels above `base` read in `space` (level 1 first, 1x1 last; empty for a 1x1
    /// texture), built on first use. Their texels are linear: read them with
    /// [`ColorSpace::Linear`].
    pub(super) fn levels(&self, base: LevelRef, space: ColorSpace) -> &[Level] {
        let cell = match space {
            ColorSpace::Srgb => &self.srgb,
            ColorSpace::Linear => &self.linear,
        };
        cell.get_or_init(|| {
            let mut levels: Vec<Level> = Vec::new();
            loop {
                let (below, below_space) = match levels.last() {
                    None => (base, space),
                    Some(l) => (l.view(), ColorSpace::Linear),
                };
                if below.width == 1 && below.height == 1 {
                    return levels;
                }
                let up = below.reduce(below_space);
                levels.push(up);
            }
        })
    }

    /// Bytes of the pyramids built so far.
    pub(super) fn bytes(&self) -> usize {
        [&self.srgb, &self.linear]
            .iter()
            .filter_map(|c| c.get())
            .flatten()
            .map(Level::bytes)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::super::{MapOptions, Texture, TextureMap};
    use super::*;
    use glam::Vec2;
    use std::sync::Arc;

    fn checker(n: u32) -> Texture {
        let t = (0..n * n)
            .map(|i| {
                let v = if (i % n + i / n).is_multiple_of(2) {
                    255
                } else {
                    0
                };
                [v, v, v, 255]
            })
            .collect();
        Texture::from_rgba8(n, n, t).expect("texture")
    }

    /// Black and white average to half the light, not to half the code (sRGB code 128 is
    /// linear 0.216), and are kept at 16 bits: no 8-bit code rounds the mean (the nearest is
    /// linear 0.503). Read linearly, the same texels also average to 0.5.
    #[test]
    fn srgb_levels_average_light_not_codes() {
        let t = checker(2);
        assert_eq!(t.mip_levels(), 1);
        let uv = Vec2::new(0.3, 0.6);
        let srgb = t.sample_lod(uv, ColorSpace::Srgb, false, 1.0);
        assert!((srgb.x - 0.5).abs() < 1e-4, "{srgb}");
        assert_eq!(srgb.w, 1.0);
        let linear = t.sample_lod(uv, ColorSpace::Linear, false, 1.0);
        assert!((linear.x - 0.5).abs() < 1e-4, "{linear}");
    }

    /// Level 0 and below is exactly the bilinear lookup; level 0.5 halfway to level 1; a level
    /// above the top reads the top; a float texture's top level is its exact mean.
    #[test]
    fn levels_blend_linearly_and_end_at_the_mean() {
        let n = 8;
        let texels: Vec<[f32; 4]> = (0..n * n)
            .map(|i| {
                let f = ((i * 37) % 11) as f32 / 10.0;
                [f, 1.0 - f, 0.25 * f, 1.0]
            })
            .collect();
        let t = Texture {
            texels: Texels::F32(texels.clone()),
            ..checker(n)
        };
        let uv = Vec2::new(0.37, 0.81);
        let lin = ColorSpace::Linear;
        assert_eq!(t.sample_lod(uv, lin, false, 0.0), t.sample(uv, lin, false));
        assert_eq!(t.sample_lod(uv, lin, false, -3.0), t.sample(uv, lin, false));
        let (l0, l1) = (
            t.sample_lod(uv, lin, false, 0.0),
            t.sample_lod(uv, lin, false, 1.0),
        );
        let half = t.sample_lod(uv, lin, false, 0.5);
        assert!((half - (l0 + l1) * 0.5).abs().max_element() < 1e-6);
        let mean = texels.iter().map(|&c| Vec4::from(c)).sum::<Vec4>() / (n * n) as f32;
        assert_eq!(t.mip_levels(), 3);
        for lod in [3.0, 7.5, f32::INFINITY] {
            let top = t.sample_lod(uv, lin, false, lod);
            assert!(
                (top - mean).abs().max_element() < 1e-6,
                "{lod}: {top} {mean}"
            );
        }
        // A texture's bytes grow by its pyramid once built: 16 + 4 + 1 texels of 16 bytes.
        assert_eq!(t.bytes(), (64 + 16 + 4 + 1) * 16);
    }

    /// Odd sizes halve rounding down, the last texel of a row joining its neighbours: a
    /// constant image stays constant at every level, down to 1x1.
    #[test]
    fn odd_sizes_reduce_to_one_texel() {
        let t = Texture::from_rgba8(5, 3, vec![[200, 100, 50, 255]; 15]).expect("texture");
        assert_eq!(t.mip_levels(), 2);
        let levels = t.mips.levels(t.base(), ColorSpace::Srgb);
        let sizes: Vec<(u32, u32)> = levels.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, [(2, 1), (1, 1)]);
        let want = t.texel(0, 0, ColorSpace::Srgb);
        for lod in [0.0, 0.7, 1.0, 1.5, 2.0, 9.0] {
            let got = t.sample_lod(Vec2::new(0.9, 0.1), ColorSpace::Srgb, false, lod);
            // Levels are 16-bit: within half a code.
            assert!(
                (got - want).abs().max_element() < 1e-5,
                "{lod}: {got} {want}"
            );
        }
    }

    /// A map's level is log2 of the texels its footprint covers along the larger side, after
    /// `-s`: a 256-texel texture read 4 texels wide is level 2, with `-s 2 2` level 3.
    #[test]
    fn a_footprint_of_k_texels_is_level_log2_k() {
        let t = Arc::new(checker(256));
        let m = TextureMap::color_map(t.clone(), MapOptions::default());
        assert_eq!(m.lod(0.0), 0.0);
        assert_eq!(m.lod(1.0 / 256.0), 0.0);
        assert_eq!(m.lod(4.0 / 256.0), 2.0);
        let scaled = TextureMap::color_map(
            t,
            MapOptions {
                scale: Vec2::splat(2.0),
                ..MapOptions::default()
            },
        );
        assert_eq!(scaled.lod(4.0 / 256.0), 3.0);
        // The checker's mean at any footprint wider than two texels.
        let c = m.sample_at(Vec2::new(0.1, 0.2), 64.0 / 256.0);
        assert!((c.x - 0.5).abs() < 1e-4, "{c}");
        // No footprint: the full-resolution lookup, bit for bit.
        let uv = Vec2::new(0.123, 0.456);
        assert_eq!(m.sample_at(uv, 0.0), m.sample(uv));
    }
}
