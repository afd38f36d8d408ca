//! Light from infinitely far away: the background (a constant colour or an equirectangular
//! environment map) and an optional sun, as one light the integrator samples and evaluates.
//!
//! # Units and conventions
//! Radiance is linear RGB (the renderer's units, W/m^2/sr per channel); the sun is given by
//! the irradiance it produces on a surface facing it (W/m^2), like Mitsuba 3's `directional`
//! emitter. Directions point *away* from the scene: [`Sky::eval`] takes the direction of an
//! escaping ray, [`Sky::sample`] returns the direction to shoot a shadow ray in. `+y` is up;
//! the environment map's orientation is described in [`envmap`].
//!
//! # What the integrator calls
//! - At a shading point, for next-event estimation: [`Sky::sample`]`(u_pick, u1, u2)` gives a
//!   [`SkySample`]: direction `wi`, `radiance`, `pdf`, `dist` (infinite) and `is_delta`.
//!   Non-delta: `radiance` is *all* the sky's radiance along `wi` (background plus sun disc)
//!   and `pdf` the solid-angle density of the whole mixture, equal to [`Sky::pdf`]`(wi)`; the
//!   estimate is `f * radiance * cos / pdf`, MIS-weighted against the BSDF's pdf. Delta (a sun
//!   of diameter 0): `radiance` is the sun's irradiance, `pdf` the probability of having
//!   picked it; the estimate is `f * radiance * cos / pdf`, no MIS.
//! - On a ray that escapes: [`Sky::eval`]`(dir)` gives the radiance arriving along it and the
//!   solid-angle pdf with which [`Sky::sample`] would have produced `dir` (0 where light
//!   sampling cannot, e.g. a black sky), for the BSDF side of MIS.

mod distribution;
pub mod envmap;
pub mod sun;

pub use distribution::{CellSample, Distribution2D};
pub use envmap::{EnvMap, EnvMapSample};
pub use sun::{Sun, SunSample};

use glam::Vec3;
use std::f32::consts::PI;
use std::path::PathBuf;
use std::sync::Arc;

/// Relative luminance of linear Rec. 709 RGB (the weights Mitsuba 3 uses).
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.212_671 * c.x + 0.715_160 * c.y + 0.072_169 * c.z
}

/// Why a sky cannot be built. Messages start with the file or the part at fault.
#[derive(Debug, thiserror::Error)]
pub enum SkyError {
    /// The environment map file cannot be read or decoded.
    #[error("{path}: cannot load environment map: {message}")]
    Load {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The image layer refused the file (its message names the file).
    #[error("{message}")]
    Image {
        /// The image layer's message.
        message: String,
    },
    /// A parameter or texel is out of range.
    #[error("{what}: {message}")]
    Invalid {
        /// The map's file or the part at fault (`sun`, `environment`).
        what: String,
        /// What is wrong.
        message: String,
    },
}

/// Radiance from directions that hit nothing, without the sun.
#[derive(Clone, Debug)]
pub enum Background {
    /// The same radiance from every direction.
    Constant(Vec3),
    /// An equirectangular environment map.
    Map(Arc<EnvMap>),
}

/// One next-event sample of the sky.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkySample {
    /// Unit direction towards the light (away from the shading point).
    pub wi: Vec3,
    /// Non-delta: radiance arriving along `wi` (background plus sun disc). Delta: the sun's
    /// irradiance.
    pub radiance: Vec3,
    /// Non-delta: solid-angle pdf of `wi` under the whole sky's sampling ([`Sky::pdf`]).
    /// Delta: the probability of having picked the sun.
    pub pdf: f32,
    /// Distance to the light: always infinite (shadow rays run to `tfar = inf`).
    pub dist: f32,
    /// True when the sample is a delta sun (no MIS).
    pub is_delta: bool,
}

/// Everything infinitely far away: background and sun.
#[derive(Clone, Debug)]
pub struct Sky {
    background: Background,
    sun: Option<Sun>,
    /// Probability that [`Sky::sample`] samples the sun rather than the background.
    p_sun: f32,
}

impl Default for Sky {
    fn default() -> Sky {
        Sky::black()
    }
}

impl Sky {
    /// No light from outside.
    pub fn black() -> Sky {
        Sky::constant(Vec3::ZERO)
    }

    /// A constant background of radiance `c`, no sun.
    pub fn constant(c: Vec3) -> Sky {
        Sky::new(Background::Constant(c), None)
    }

    /// A background and an optional sun. Next-event estimation picks the sun with
    /// probability `lum(E) / (lum(E) + int lum(L) dw / 4)`: its irradiance against the
    /// irradiance scale of the background (`pi L` for a constant `L`).
    pub fn new(background: Background, sun: Option<Sun>) -> Sky {
        let bg_power = match &background {
            Background::Constant(c) => luminance(*c).max(0.0) * PI,
            Background::Map(m) => luminance(m.integral()).max(0.0) / 4.0,
        };
        let sun_power = sun.map_or(0.0, |s| luminance(s.irradiance()).max(0.0));
        let p_sun = if sun_power > 0.0 {
            sun_power / (sun_power + bg_power)
        } else {
            0.0
        };
        Sky {
            background,
            sun,
            p_sun,
        }
    }

    /// The background.
    pub fn background(&self) -> &Background {
        &self.background
    }

    /// The sun, if any.
    pub fn sun(&self) -> Option<&Sun> {
        self.sun.as_ref()
    }

    /// The constant background radiance (zero for an environment map).
    pub fn constant_radiance(&self) -> Vec3 {
        match &self.background {
            Background::Constant(c) => *c,
            Background::Map(_) => Vec3::ZERO,
        }
    }

    /// True if no light comes from outside the scene.
    pub fn is_black(&self) -> bool {
        let bg = match &self.background {
            Background::Constant(c) => c.max_element() > 0.0,
            Background::Map(m) => m.integral().max_element() > 0.0,
        };
        !bg && self.p_sun == 0.0
    }

    /// Radiance integrated over the sphere of directions (radiance x steradians), per
    /// channel, plus the sun's irradiance: the flux per unit area of a disc that faces every
    /// direction in turn, which is what photons leaving the sky carry through the scene's
    /// disc. Zero for a black sky.
    pub fn flux_density(&self) -> Vec3 {
        let bg = match &self.background {
            Background::Constant(c) => c.max(Vec3::ZERO) * (4.0 * PI),
            Background::Map(m) => m.integral().max(Vec3::ZERO),
        };
        bg + self
            .sun
            .map_or(Vec3::ZERO, |s| s.irradiance().max(Vec3::ZERO))
    }

    /// Probability that [`Sky::sample`] picks the sun.
    pub fn sun_probability(&self) -> f32 {
        self.p_sun
    }

    fn background_radiance(&self, dir: Vec3) -> Vec3 {
        match &self.background {
            Background::Constant(c) => *c,
            Background::Map(m) => m.eval(dir),
        }
    }

    fn background_pdf(&self, dir: Vec3) -> f32 {
        match &self.background {
            Background::Constant(c) if c.max_element() > 0.0 => 1.0 / (4.0 * PI),
            Background::Constant(_) => 0.0,
            Background::Map(m) => m.pdf(dir),
        }
    }

    /// Radiance arriving along direction `dir` (unit, pointing away from the scene): the
    /// background plus the sun's disc (a delta sun is never seen).
    pub fn radiance(&self, dir: Vec3) -> Vec3 {
        let sun = self.sun.map_or(Vec3::ZERO, |s| s.eval(dir));
        self.background_radiance(dir) + sun
    }

    /// Solid-angle pdf with which [`Sky::sample`] produces the non-delta direction `dir`.
    pub fn pdf(&self, dir: Vec3) -> f32 {
        let sun = self.sun.map_or(0.0, |s| s.pdf(dir));
        (1.0 - self.p_sun) * self.background_pdf(dir) + self.p_sun * sun
    }

    /// For a ray escaping along `dir`: the radiance it brings back and the solid-angle pdf
    /// of light sampling that direction (for MIS).
    pub fn eval(&self, dir: Vec3) -> (Vec3, f32) {
        (self.radiance(dir), self.pdf(dir))
    }

    /// Samples the sky for next-event estimation with three uniform numbers in [0, 1):
    /// `u_pick` chooses the sun or the background, `u1, u2` the direction. `None` when the
    /// sky is black or the sample carries no radiance.
    pub fn sample(&self, u_pick: f32, u1: f32, u2: f32) -> Option<SkySample> {
        let sample = if u_pick < self.p_sun {
            let sun = self.sun.as_ref()?;
            let s = sun.sample(u1, u2);
            if s.is_delta {
                return (s.radiance.max_element() > 0.0).then_some(SkySample {
                    wi: s.dir,
                    radiance: s.radiance,
                    pdf: self.p_sun,
                    dist: f32::INFINITY,
                    is_delta: true,
                });
            }
            s.dir
        } else {
            match &self.background {
                Background::Constant(c) => {
                    if !(c.max_element() > 0.0) {
                        return None;
                    }
                    uniform_sphere(u1, u2)
                }
                Background::Map(m) => m.sample(u1, u2)?.dir,
            }
        };
        let (radiance, pdf) = self.eval(sample);
        (pdf > 0.0 && pdf.is_finite() && radiance.max_element() > 0.0).then_some(SkySample {
            wi: sample,
            radiance,
            pdf,
            dist: f32::INFINITY,
            is_delta: false,
        })
    }
}

/// A uniformly distributed unit vector (pdf `1 / 4 pi`).
fn uniform_sphere(u1: f32, u2: f32) -> Vec3 {
    let z = 1.0 - 2.0 * u1;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u2).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// The user's description of a sky (sidecar keys and command-line flags), before any file is
/// loaded; [`SkySpec::build`] turns it into a [`Sky`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SkySpec {
    /// The background.
    pub background: BackgroundSpec,
    /// The sun, if any.
    pub sun: Option<SunSpec>,
}

/// The background of a [`SkySpec`].
#[derive(Clone, Debug, PartialEq)]
pub enum BackgroundSpec {
    /// A constant radiance.
    Constant(Vec3),
    /// An environment map file.
    Map(EnvMapSpec),
}

impl Default for BackgroundSpec {
    fn default() -> Self {
        BackgroundSpec::Constant(Vec3::ZERO)
    }
}

/// An environment map to load.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvMapSpec {
    /// `.exr` or `.hdr` file.
    pub file: PathBuf,
    /// Rotation about `+y`, degrees.
    pub rotate_deg: f32,
    /// Radiance scale.
    pub scale: f32,
}

impl EnvMapSpec {
    /// The one rule for a map's radiance scale, whichever front end gives it (flag, sidecar,
    /// C ABI): finite and non-negative (0 makes the map black). The error's setting is
    /// `envmap.scale`; each front end names it its own way
    /// ([`SettingError::message_with`](crate::error::SettingError::message_with)).
    pub fn check_scale(scale: f32) -> Result<(), crate::error::SettingError> {
        if scale.is_finite() && scale >= 0.0 {
            Ok(())
        } else {
            Err(crate::error::SettingError::new(
                "envmap.scale",
                scale,
                "must be finite and non-negative",
            ))
        }
    }

    /// The one rule for a map's rotation: finite (setting `envmap.rotate`).
    pub fn check_rotate(deg: f32) -> Result<(), crate::error::SettingError> {
        if deg.is_finite() {
            Ok(())
        } else {
            Err(crate::error::SettingError::new(
                "envmap.rotate",
                deg,
                "must be finite",
            ))
        }
    }
}

/// A sun to build.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SunSpec {
    /// Direction towards the sun.
    pub direction: Vec3,
    /// Irradiance on a surface facing it.
    pub irradiance: Vec3,
    /// Apparent diameter, degrees (0: delta light).
    pub angle_deg: f32,
}

impl SkySpec {
    /// Loads the map (if any) and builds the sky.
    pub fn build(&self) -> Result<Sky, SkyError> {
        let background = match &self.background {
            BackgroundSpec::Constant(c) => {
                if !(c.is_finite() && c.min_element() >= 0.0) {
                    return Err(SkyError::Invalid {
                        what: "environment".to_string(),
                        message: format!("radiance {c} must be finite and non-negative"),
                    });
                }
                Background::Constant(*c)
            }
            BackgroundSpec::Map(m) => {
                Background::Map(Arc::new(EnvMap::load(&m.file, m.rotate_deg, m.scale)?))
            }
        };
        let sun = self
            .sun
            .map(|s| Sun::new(s.direction, s.irradiance, s.angle_deg))
            .transpose()?;
        Ok(Sky::new(background, sun))
    }
}

#[cfg(test)]
pub(crate) mod test_util {
    use glam::Vec3;

    /// The 2D Halton sequence (bases 2 and 3): low-discrepancy points for deterministic
    /// Monte Carlo checks.
    #[derive(Default)]
    pub struct Halton {
        i: u32,
    }

    fn radical_inverse(mut i: u32, base: u32) -> f32 {
        let (mut f, mut r) = (1.0f64, 0.0f64);
        while i > 0 {
            f /= base as f64;
            r += f * (i % base) as f64;
            i /= base;
        }
        r as f32
    }

    impl Halton {
        pub fn next2(&mut self) -> [f32; 2] {
            self.i += 1;
            [radical_inverse(self.i, 2), radical_inverse(self.i, 3)]
        }
    }

    /// `n x n` directions at the centres of an equal-area grid in (z, phi): each stands for
    /// `4 pi / n^2` steradians.
    pub fn sphere_grid(n: usize) -> impl Iterator<Item = Vec3> {
        (0..n * n).map(move |k| {
            let (i, j) = (k / n, k % n);
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let phi = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            Vec3::new((r * phi.cos()) as f32, z as f32, (r * phi.sin()) as f32)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::{sphere_grid, Halton};
    use super::*;

    fn map() -> Arc<EnvMap> {
        let (w, h) = (16, 9);
        let texels: Vec<[f32; 3]> = (0..w * h)
            .map(|k| [(k % 5) as f32 * 0.3 + 0.1, 0.5, (k % 7) as f32 * 0.1])
            .collect();
        Arc::new(EnvMap::from_texels(w, h, &texels, 15.0, 1.0, None).unwrap())
    }

    fn skies() -> Vec<Sky> {
        let disc = Sun::new(Vec3::new(0.5, 1.0, 0.2), Vec3::new(20.0, 18.0, 15.0), 8.0).unwrap();
        let delta = Sun::new(Vec3::new(-0.5, 1.0, 0.2), Vec3::splat(10.0), 0.0).unwrap();
        vec![
            Sky::constant(Vec3::new(0.2, 0.4, 0.6)),
            Sky::new(Background::Map(map()), None),
            Sky::new(Background::Map(map()), Some(disc)),
            Sky::new(Background::Constant(Vec3::splat(0.3)), Some(disc)),
            Sky::new(Background::Constant(Vec3::ZERO), Some(disc)),
            Sky::new(Background::Map(map()), Some(delta)),
        ]
    }

    #[test]
    fn non_delta_pdf_integrates_to_the_non_delta_share() {
        for (k, sky) in skies().iter().enumerate() {
            let n = 1500;
            let mut sum: f64 = sphere_grid(n).map(|d| sky.pdf(d) as f64).sum::<f64>();
            sum *= 4.0 * std::f64::consts::PI / (n * n) as f64;
            let delta = sky.sun().is_some_and(|s| s.is_delta());
            let want = if delta {
                1.0 - sky.sun_probability() as f64
            } else {
                1.0
            };
            assert!((sum - want).abs() < 5e-3, "sky {k}: {sum} vs {want}");
        }
    }

    #[test]
    fn samples_agree_with_eval() {
        for (k, sky) in skies().iter().enumerate() {
            let mut q = Halton::default();
            for i in 0..5000 {
                let [u1, u2] = q.next2();
                let pick = (i as f32 + 0.5) / 5000.0;
                let Some(s) = sky.sample(pick, u1, u2) else {
                    panic!("sky {k}: no sample");
                };
                assert_eq!(s.dist, f32::INFINITY);
                if s.is_delta {
                    assert_eq!(s.pdf, sky.sun_probability());
                    assert_eq!(s.radiance, sky.sun().unwrap().irradiance());
                    continue;
                }
                let (l, p) = sky.eval(s.wi);
                assert_eq!(l, s.radiance, "sky {k}");
                assert!((p - s.pdf).abs() <= 1e-6 * p, "sky {k}");
            }
        }
    }

    /// Irradiance on an upward-facing surface, estimated through next-event samples only,
    /// against the same integral by quadrature of the background plus the sun's `E cos`
    /// (exact for a disc wholly above the horizon: the integral of `dir` over a cone of
    /// half-angle `a` is `pi sin^2 a` times its axis).
    #[test]
    fn next_event_estimate_of_irradiance_is_unbiased() {
        let n_up = Vec3::Y;
        for (k, sky) in skies().iter().enumerate() {
            let n = 1000;
            let mut quad: f64 = sphere_grid(n)
                .map(|d| (luminance(sky.background_radiance(d)) * d.dot(n_up).max(0.0)) as f64)
                .sum::<f64>()
                * 4.0
                * std::f64::consts::PI
                / (n * n) as f64;
            if let Some(s) = sky.sun() {
                quad += (luminance(s.irradiance()) * s.direction().dot(n_up).max(0.0)) as f64;
            }
            let mut q = Halton::default();
            let m = 400_000;
            let mut acc = 0.0f64;
            for i in 0..m {
                let [u1, u2] = q.next2();
                // A third, independent stream for the pick.
                let pick = ((i as f64 * 0.618_033_988_749_895).fract()) as f32;
                if let Some(s) = sky.sample(pick, u1, u2) {
                    acc += (luminance(s.radiance) * s.wi.dot(n_up).max(0.0) / s.pdf) as f64;
                }
            }
            let est = acc / m as f64;
            assert!((est - quad).abs() < 1e-2 * quad, "sky {k}: {est} vs {quad}");
        }
    }

    #[test]
    fn black_sky() {
        let sky = Sky::black();
        assert!(sky.is_black());
        assert!(sky.sample(0.5, 0.5, 0.5).is_none());
        assert_eq!(sky.eval(Vec3::Y), (Vec3::ZERO, 0.0));
        assert!(!Sky::constant(Vec3::new(0.0, 0.1, 0.0)).is_black());
        let sun = Sun::new(Vec3::Y, Vec3::ONE, 0.0).unwrap();
        let s = Sky::new(Background::Constant(Vec3::ZERO), Some(sun));
        assert!(!s.is_black());
        assert_eq!(s.sun_probability(), 1.0);
    }

    #[test]
    fn spec_validates() {
        let mut spec = SkySpec::default();
        assert!(spec.build().unwrap().is_black());
        spec.background = BackgroundSpec::Constant(Vec3::new(-1.0, 0.0, 0.0));
        assert!(spec.build().is_err());
        spec.background = BackgroundSpec::Map(EnvMapSpec {
            file: PathBuf::from("/nonexistent/sky.hdr"),
            rotate_deg: 0.0,
            scale: 1.0,
        });
        let e = spec.build().unwrap_err().to_string();
        assert!(e.contains("/nonexistent/sky.hdr"), "{e}");
    }
}
