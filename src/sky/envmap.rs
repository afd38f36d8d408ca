//! An equirectangular (latitude-longitude) environment map, looked up and importance-sampled
//! the way Mitsuba 3's `envmap` emitter does it, so a Mitsuba reference of the same map matches
//! texel for texel.
//!
//! # Direction convention (Mitsuba 3's)
//! Map coordinates `u` (along the image's width) and `v` (along its height, top row first)
//! in [0, 1] give `phi = 2 pi u`, `theta = pi v` and the direction
//! `(sin phi sin theta, cos theta, -cos phi sin theta)`:
//! the top row is up (`+y`), the bottom row `-y`; along a row, `u = 0` looks towards `-z`,
//! `u = 1/4` towards `+x`, `u = 1/2` (the image's middle column) towards `+z`, `u = 3/4`
//! towards `-x`. Texel column `i` of a `W`-wide map is centred at `u = (i + 1/2) / W`, texel
//! row `j` of an `H`-high map lies at `v = j / (H - 1)` (the first and last rows sit on the
//! poles), and radiance is bilinearly interpolated between the four nearest texels (wrapping
//! around in `u`).
//!
//! `rotate` turns the map about `+y` by that many degrees, right-handed (`rotate = 90` moves
//! what was at `+z` to `+x`), like a Mitsuba `to_world` of `rotate y` by the same angle;
//! `scale` multiplies the radiance.
//!
//! # Sampling
//! The sphere is cut into `W x (H - 1)` patches, each spanning one texel spacing in `u` and
//! one row spacing in `theta` with a texel at each corner. A patch is picked with probability
//! proportional to the mean luminance of its four corners times its solid angle (that is,
//! luminance x sin theta), by a marginal CDF over rows and conditional CDFs over columns
//! ([`Distribution2D`]); the direction is then uniform in solid angle within the patch. The
//! pdf is therefore positive wherever the interpolated radiance is, and exactly `1 / 4 pi`
//! for a map of uniform luminance.

use super::distribution::Distribution2D;
use super::{luminance, SkyError};
use glam::{Mat3, Vec3};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

/// An equirectangular environment map with its sampling distribution.
#[derive(Clone)]
pub struct EnvMap {
    width: usize,
    height: usize,
    /// Texels (scaled), row-major, top row first.
    texels: Vec<Vec3>,
    /// World direction = `world_from_map * map direction`.
    world_from_map: Mat3,
    map_from_world: Mat3,
    /// Over the `width x (height - 1)` patches; `None` for an all-black map.
    distribution: Option<Distribution2D>,
    /// `cos theta` of each texel row (`height` values).
    row_cos: Vec<f64>,
    /// Integral of the radiance over the sphere, per channel.
    integral: Vec3,
    source: Option<PathBuf>,
    rotate_deg: f32,
    scale: f32,
}

impl std::fmt::Debug for EnvMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EnvMap")
            .field("source", &self.source)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("rotate_deg", &self.rotate_deg)
            .field("scale", &self.scale)
            .field("integral", &self.integral)
            .finish_non_exhaustive()
    }
}

/// A direction sampled from an environment map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvMapSample {
    /// Unit direction towards the environment (world space).
    pub dir: Vec3,
    /// Radiance arriving from `dir`.
    pub radiance: Vec3,
    /// Solid-angle pdf of `dir` (the same as [`EnvMap::pdf`] gives).
    pub pdf: f32,
}

/// Solid angle of a patch between rows with cosines `c0 >= c1`, `1 / width` of the way
/// round.
fn patch_solid_angle(c0: f64, c1: f64, width: usize) -> f64 {
    2.0 * PI / width as f64 * (c0 - c1)
}

impl EnvMap {
    /// A map from `width x height` linear RGB texels (row-major, top row first), turned by
    /// `rotate_deg` about `+y` and scaled by `scale`. Texels must be finite and non-negative,
    /// the map at least 2 x 2 texels; `source` names the map in messages.
    pub fn from_texels(
        width: usize,
        height: usize,
        texels: &[[f32; 3]],
        rotate_deg: f32,
        scale: f32,
        source: Option<&Path>,
    ) -> Result<EnvMap, SkyError> {
        let name = || {
            source.map_or_else(
                || "environment map".to_string(),
                |p| p.display().to_string(),
            )
        };
        let bad = |message: String| SkyError::Invalid {
            what: name(),
            message,
        };
        if width < 2 || height < 2 {
            return Err(bad(format!(
                "{width}x{height} texels: an environment map needs at least 2x2"
            )));
        }
        if width.checked_mul(height) != Some(texels.len()) {
            return Err(bad(format!(
                "{} texels given for {width}x{height}",
                texels.len()
            )));
        }
        if let Err(e) = super::EnvMapSpec::check_scale(scale) {
            return Err(bad(e.message_with("scale")));
        }
        if let Err(e) = super::EnvMapSpec::check_rotate(rotate_deg) {
            return Err(bad(e.message_with("rotation")));
        }
        if let Some(i) = texels
            .iter()
            .position(|t| t.iter().any(|c| !(c.is_finite() && *c >= 0.0)))
        {
            return Err(bad(format!(
                "texel ({}, {}) = {:?} is negative or not finite",
                i % width,
                i / width,
                texels[i]
            )));
        }
        let texels: Vec<Vec3> = texels.iter().map(|&t| Vec3::from(t) * scale).collect();
        let row_cos: Vec<f64> = (0..height)
            .map(|j| (PI * j as f64 / (height - 1) as f64).cos())
            .collect();
        // The last row's cosine is exactly -1 (cos(pi) rounds to it; made explicit).
        let mut row_cos = row_cos;
        row_cos[0] = 1.0;
        row_cos[height - 1] = -1.0;

        let lum: Vec<f64> = texels.iter().map(|&t| luminance(t) as f64).collect();
        let patches = width * (height - 1);
        let mut weights = Vec::with_capacity(patches);
        let mut integral = [0.0f64; 3];
        for j in 0..height - 1 {
            let (c0, c1) = (row_cos[j], row_cos[j + 1]);
            let omega = patch_solid_angle(c0, c1, width);
            // Exact integral of the bilinear radiance over a patch:
            // (2 pi / W) * [A (I0 - I1) + B I1], A and B the means of its top and bottom
            // corners, I0 = int sin, I1 = int t sin over the patch's theta range.
            let (t0, t1) = (
                PI * j as f64 / (height - 1) as f64,
                PI * (j + 1) as f64 / (height - 1) as f64,
            );
            let dt = t1 - t0;
            let i0 = c0 - c1;
            let i1 = -c1 + (t1.sin() - t0.sin()) / dt;
            for i in 0..width {
                let i2 = (i + 1) % width;
                let corners = [
                    j * width + i,
                    j * width + i2,
                    (j + 1) * width + i,
                    (j + 1) * width + i2,
                ];
                let mean_lum = corners.iter().map(|&k| lum[k]).sum::<f64>() / 4.0;
                weights.push(mean_lum * omega);
                for (ch, acc) in integral.iter_mut().enumerate() {
                    let a = (texels[corners[0]][ch] as f64 + texels[corners[1]][ch] as f64) / 2.0;
                    let b = (texels[corners[2]][ch] as f64 + texels[corners[3]][ch] as f64) / 2.0;
                    *acc += 2.0 * PI / width as f64 * (a * (i0 - i1) + b * i1);
                }
            }
        }
        let world_from_map = Mat3::from_rotation_y(rotate_deg.to_radians());
        Ok(EnvMap {
            width,
            height,
            texels,
            world_from_map,
            map_from_world: world_from_map.transpose(),
            distribution: Distribution2D::new(width, height - 1, &weights),
            row_cos,
            integral: Vec3::new(integral[0] as f32, integral[1] as f32, integral[2] as f32),
            source: source.map(Path::to_path_buf),
            rotate_deg,
            scale,
        })
    }

    /// Loads an equirectangular map from an OpenEXR (`.exr`, default `R,G,B` layer, half or
    /// float, scanline or tiled) or Radiance (`.hdr`, RGBE) file. Alpha is ignored. Errors name
    /// the file.
    pub fn load(path: &Path, rotate_deg: f32, scale: f32) -> Result<EnvMap, SkyError> {
        let io = |message: String| SkyError::Load {
            path: path.to_path_buf(),
            message,
        };
        match std::fs::metadata(path) {
            Ok(m) if m.is_file() => {}
            Ok(_) => return Err(io("not a regular file".to_string())),
            Err(e) => return Err(io(e.to_string())),
        }
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let (w, h, rgb) = match ext.as_str() {
            "exr" => {
                let img = crate::image_io::read_exr_rgba(path).map_err(|e| SkyError::Image {
                    message: e.to_string(),
                })?;
                let rgb: Vec<[f32; 3]> = img.data.iter().map(|p| [p[0], p[1], p[2]]).collect();
                (img.width as usize, img.height as usize, rgb)
            }
            "hdr" => {
                let file = std::fs::File::open(path).map_err(|e| io(e.to_string()))?;
                let dec = image::codecs::hdr::HdrDecoder::new(std::io::BufReader::new(file))
                    .map_err(|e| io(format!("Radiance HDR: {e}")))?;
                let img = image::DynamicImage::from_decoder(dec)
                    .map_err(|e| io(format!("Radiance HDR: {e}")))?
                    .into_rgb32f();
                let (w, h) = (img.width() as usize, img.height() as usize);
                let rgb = img.pixels().map(|p| p.0).collect();
                (w, h, rgb)
            }
            _ => {
                return Err(io(
                    "unsupported environment map format (expected .exr or .hdr)".to_string(),
                ))
            }
        };
        EnvMap::from_texels(w, h, &rgb, rotate_deg, scale, Some(path))
    }

    /// Width in texels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in texels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The file the map was loaded from, if any.
    pub fn source(&self) -> Option<&Path> {
        self.source.as_deref()
    }

    /// Rotation about `+y`, degrees.
    pub fn rotate_deg(&self) -> f32 {
        self.rotate_deg
    }

    /// Radiance scale.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// Integral of the radiance over the sphere of directions (radiance x steradians), per
    /// channel, exact for the bilinear lookup.
    pub fn integral(&self) -> Vec3 {
        self.integral
    }

    /// `(u, v)` of a world direction (any length but zero).
    pub fn uv(&self, dir: Vec3) -> (f64, f64) {
        let d = (self.map_from_world * dir).as_dvec3().normalize_or_zero();
        let mut u = d.x.atan2(-d.z) / (2.0 * PI);
        if u < 0.0 {
            u += 1.0;
        }
        if u >= 1.0 {
            u -= 1.0;
        }
        (u, d.y.clamp(-1.0, 1.0).acos() / PI)
    }

    /// World direction of map coordinates `(u, v)`.
    pub fn direction(&self, u: f64, v: f64) -> Vec3 {
        let (phi, theta) = (2.0 * PI * u, PI * v);
        let (sp, cp) = phi.sin_cos();
        let (st, ct) = theta.sin_cos();
        self.world_from_map * Vec3::new((sp * st) as f32, ct as f32, (-cp * st) as f32)
    }

    /// The patch `(column, row)` of `(u, v)` and the bilinear weights inside it.
    fn locate(&self, u: f64, v: f64) -> (usize, usize, f64, f64) {
        let w = self.width as f64;
        let mut x = u * w - 0.5;
        if x < 0.0 {
            x += w;
        }
        let i = (x.floor() as usize).min(self.width - 1);
        let fx = (x - i as f64).clamp(0.0, 1.0);
        let y = v * (self.height - 1) as f64;
        let j = (y.floor().max(0.0) as usize).min(self.height - 2);
        let fy = (y - j as f64).clamp(0.0, 1.0);
        (i, j, fx, fy)
    }

    /// Radiance arriving from world direction `dir` (pointing away from the scene).
    pub fn eval(&self, dir: Vec3) -> Vec3 {
        let (u, v) = self.uv(dir);
        let (i, j, fx, fy) = self.locate(u, v);
        let i2 = (i + 1) % self.width;
        let t = |col: usize, row: usize| self.texels[row * self.width + col].as_dvec3();
        let top = t(i, j) * (1.0 - fx) + t(i2, j) * fx;
        let bottom = t(i, j + 1) * (1.0 - fx) + t(i2, j + 1) * fx;
        (top * (1.0 - fy) + bottom * fy).as_vec3()
    }

    /// Solid-angle pdf with which [`EnvMap::sample`] picks world direction `dir`.
    pub fn pdf(&self, dir: Vec3) -> f32 {
        let Some(d) = &self.distribution else {
            return 0.0;
        };
        let (u, v) = self.uv(dir);
        let (i, j, _, _) = self.locate(u, v);
        let omega = patch_solid_angle(self.row_cos[j], self.row_cos[j + 1], self.width);
        (d.prob(i, j) as f64 / omega) as f32
    }

    /// Samples a direction with two uniform numbers in [0, 1); `None` for a black map.
    pub fn sample(&self, u1: f32, u2: f32) -> Option<EnvMapSample> {
        let d = self.distribution.as_ref()?;
        let s = d.sample(u1, u2);
        let (c0, c1) = (self.row_cos[s.row], self.row_cos[s.row + 1]);
        let omega = patch_solid_angle(c0, c1, self.width);
        // Uniform in solid angle inside the patch: phi uniform, cos theta uniform.
        let mut u = (s.col as f64 + 0.5 + s.frac_col as f64) / self.width as f64;
        if u >= 1.0 {
            u -= 1.0;
        }
        let cos_t = (c0 - s.frac_row as f64 * (c0 - c1)).clamp(-1.0, 1.0);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let (sp, cp) = (2.0 * PI * u).sin_cos();
        let local = glam::DVec3::new(sp * sin_t, cos_t, -cp * sin_t);
        let dir = (self.world_from_map * local.as_vec3()).normalize();
        let pdf = (s.prob as f64 / omega) as f32;
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(EnvMapSample {
            dir,
            radiance: self.eval(dir),
            pdf,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sky::test_util::{sphere_grid, Halton};

    /// A map with smoothly varying, coloured texels and a dark band.
    fn test_map(w: usize, h: usize, rotate: f32) -> EnvMap {
        let texels: Vec<[f32; 3]> = (0..w * h)
            .map(|k| {
                let (i, j) = ((k % w) as f32, (k / w) as f32);
                let r = 1.0 + (i * 0.7).sin().abs() * 3.0;
                let g = if j as usize == h / 2 {
                    0.0
                } else {
                    0.5 + j * 0.1
                };
                let b = ((i + j) % 3.0) * 0.25;
                [r, g, b]
            })
            .collect();
        EnvMap::from_texels(w, h, &texels, rotate, 1.5, None).unwrap()
    }

    #[test]
    fn mitsuba_axes() {
        // One bright texel per axis direction; each must be seen (brightest) along that axis.
        let (w, h) = (16, 9);
        let e = EnvMap::from_texels(w, h, &vec![[1.0; 3]; w * h], 0.0, 1.0, None).unwrap();
        let cases = [
            (Vec3::Y, (None, 0.0)),
            (-Vec3::Y, (None, 1.0)),
            (-Vec3::Z, (Some(0.0), 0.5)),
            (Vec3::X, (Some(0.25), 0.5)),
            (Vec3::Z, (Some(0.5), 0.5)),
            (-Vec3::X, (Some(0.75), 0.5)),
        ];
        for (dir, (u_want, v_want)) in cases {
            let (u, v) = e.uv(dir);
            assert!((v - v_want).abs() < 1e-6, "{dir}: v {v}");
            if let Some(uw) = u_want {
                let du = (u - uw).abs().min(1.0 - (u - uw).abs());
                assert!(du < 1e-6, "{dir}: u {u}");
                assert!(e.direction(u, v).distance(dir) < 1e-5);
            }
        }
    }

    #[test]
    fn texel_lookup_is_mitsubas() {
        // Texel (i, j) is seen exactly at u = (i + 1/2) / W, v = j / (H - 1).
        let (w, h) = (8, 5);
        let texels: Vec<[f32; 3]> = (0..w * h).map(|k| [k as f32, 0.0, 1.0]).collect();
        let e = EnvMap::from_texels(w, h, &texels, 0.0, 1.0, None).unwrap();
        for j in 1..h - 1 {
            for i in 0..w {
                let d = e.direction((i as f64 + 0.5) / w as f64, j as f64 / (h - 1) as f64);
                let got = e.eval(d);
                assert!(
                    (got.x - (j * w + i) as f32).abs() < 1e-3,
                    "texel {i},{j}: {got}"
                );
            }
        }
        // Halfway between columns 7 and 0 (wrapping), row 2: the mean of both.
        let d = e.direction(0.0, 0.5);
        assert!((e.eval(d).x - (16.0 + 23.0) / 2.0).abs() < 1e-3);
        // Halfway between rows 1 and 2 at column 3.
        let d = e.direction(3.5 / 8.0, 1.5 / 4.0);
        assert!(
            (e.eval(d).x - (11.0 + 19.0) / 2.0).abs() < 1e-3,
            "{}",
            e.eval(d)
        );
    }

    #[test]
    fn rotation_turns_plus_z_to_plus_x() {
        let (w, h) = (16, 9);
        let mut texels = vec![[0.0f32; 3]; w * h];
        // Texel nearest +z: middle column u = 1/2 -> i = 7.5 (use both), equator row 4.
        texels[4 * w + 7] = [10.0; 3];
        texels[4 * w + 8] = [10.0; 3];
        let e0 = EnvMap::from_texels(w, h, &texels, 0.0, 1.0, None).unwrap();
        let e90 = EnvMap::from_texels(w, h, &texels, 90.0, 1.0, None).unwrap();
        assert!(e0.eval(Vec3::Z).x > 9.9);
        assert!(e0.eval(Vec3::X).x < 1e-6);
        assert!(e90.eval(Vec3::X).x > 9.9);
        assert!(e90.eval(Vec3::Z).x < 1e-6);
        // The pdf turns with it.
        assert!((e90.pdf(Vec3::X) - e0.pdf(Vec3::Z)).abs() < 1e-3 * e0.pdf(Vec3::Z));
    }

    #[test]
    fn pdf_integrates_to_one() {
        for rot in [0.0, 33.0] {
            let e = test_map(24, 13, rot);
            let n = 400;
            let sum: f64 =
                sphere_grid(n).map(|d| e.pdf(d) as f64).sum::<f64>() * 4.0 * PI / (n * n) as f64;
            assert!((sum - 1.0).abs() < 2e-3, "rotate {rot}: {sum}");
        }
    }

    #[test]
    fn sample_then_pdf_agree_and_radiance_is_eval() {
        let e = test_map(24, 13, 21.0);
        let mut q = Halton::default();
        for _ in 0..20_000 {
            let [u1, u2] = q.next2();
            let s = e.sample(u1, u2).unwrap();
            assert!((s.dir.length() - 1.0).abs() < 1e-5);
            let p = e.pdf(s.dir);
            assert!((s.pdf - p).abs() <= 1e-3 * p, "{s:?} pdf() {p}");
            assert_eq!(s.radiance, e.eval(s.dir));
        }
    }

    #[test]
    fn furnace_estimate_matches_the_integral() {
        let e = test_map(24, 13, 0.0);
        // Independent check of the closed-form integral: a fine midpoint rule over the sphere.
        let n = 600;
        let quad = sphere_grid(n)
            .map(|d| e.eval(d).as_dvec3())
            .fold(glam::DVec3::ZERO, |a, b| a + b)
            * (4.0 * PI / (n * n) as f64);
        let exact = e.integral().as_dvec3();
        assert!(
            (quad - exact).abs().max_element() < 2e-3 * exact.max_element(),
            "{quad} vs {exact}"
        );
        // E[eval / pdf] with the map's own sampling.
        let mut q = Halton::default();
        let m = 200_000;
        let mut acc = glam::DVec3::ZERO;
        for _ in 0..m {
            let [u1, u2] = q.next2();
            let s = e.sample(u1, u2).unwrap();
            acc += s.radiance.as_dvec3() / s.pdf as f64;
        }
        let est = acc / m as f64;
        for ch in 0..3 {
            assert!(
                (est[ch] - exact[ch]).abs() < 5e-3 * exact[ch],
                "ch {ch}: {est} vs {exact}"
            );
        }
    }

    #[test]
    fn uniform_map_is_sampled_uniformly() {
        let e = EnvMap::from_texels(10, 6, &vec![[2.0, 2.0, 2.0]; 60], 10.0, 0.5, None).unwrap();
        let p = 1.0 / (4.0 * std::f32::consts::PI);
        for d in sphere_grid(20) {
            assert!((e.pdf(d) - p).abs() < 1e-4 * p);
            assert!((e.eval(d) - Vec3::ONE).abs().max_element() < 1e-5);
        }
        assert!(
            (e.integral() - Vec3::splat(4.0 * std::f32::consts::PI))
                .abs()
                .max_element()
                < 1e-4
        );
    }

    #[test]
    fn one_bright_texel_is_where_the_samples_go() {
        let (w, h) = (32, 17);
        let mut texels = vec![[0.001f32; 3]; w * h];
        let (bi, bj) = (5, 11);
        texels[bj * w + bi] = [1000.0; 3];
        let e = EnvMap::from_texels(w, h, &texels, 0.0, 1.0, None).unwrap();
        let bright = e.direction((bi as f64 + 0.5) / w as f64, bj as f64 / (h - 1) as f64);
        // Neighbouring texels are one column (2 pi / 32) or one row (pi / 16) away.
        let cell = (PI / 16.0) as f32 * 1.5;
        let mut q = Halton::default();
        let n = 10_000;
        let near = (0..n)
            .filter(|_| {
                let [u1, u2] = q.next2();
                e.sample(u1, u2).unwrap().dir.angle_between(bright) < cell
            })
            .count();
        assert!(near as f64 > 0.99 * n as f64, "{near} of {n}");
        assert!(e.pdf(bright) > 100.0 * e.pdf(-bright));
    }

    #[test]
    fn bad_maps_are_rejected() {
        let ok = vec![[1.0f32; 3]; 4];
        assert!(EnvMap::from_texels(1, 4, &ok, 0.0, 1.0, None).is_err());
        assert!(EnvMap::from_texels(2, 1, &ok[..2], 0.0, 1.0, None).is_err());
        assert!(EnvMap::from_texels(2, 2, &ok[..3], 0.0, 1.0, None).is_err());
        assert!(EnvMap::from_texels(2, 2, &ok, 0.0, -1.0, None).is_err());
        assert!(EnvMap::from_texels(2, 2, &ok, f32::NAN, 1.0, None).is_err());
        let mut bad = ok.clone();
        bad[3] = [0.0, f32::NAN, 0.0];
        let e = EnvMap::from_texels(2, 2, &bad, 0.0, 1.0, Some(Path::new("sky.exr")))
            .unwrap_err()
            .to_string();
        assert!(e.contains("sky.exr") && e.contains("(1, 1)"), "{e}");
        bad[3] = [-1.0, 0.0, 0.0];
        assert!(EnvMap::from_texels(2, 2, &bad, 0.0, 1.0, None).is_err());
        // A black map is valid: nothing to sample, pdf 0.
        let black = EnvMap::from_texels(2, 2, &[[0.0; 3]; 4], 0.0, 1.0, None).unwrap();
        assert!(black.sample(0.5, 0.5).is_none());
        assert_eq!(black.pdf(Vec3::Y), 0.0);
    }
}
