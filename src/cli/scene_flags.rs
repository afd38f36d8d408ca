//! The `render` flags that change the scene or the picture rather than the algorithm: camera
//! (`--camera-*`, `--fov`), sky (`--environment`, `--envmap*`, `--sun*`) and the PNG's look
//! (`--exposure`, `--tonemap`). Each overrides the sidecar's value of the same key.

use super::CliError;
use clap::Args;
use clustray::image_io::{PngLook, ToneMap};
use clustray::scene::CameraDesc;
use clustray::sky::{Background, BackgroundSpec, EnvMapSpec, Sky, SkySpec, SunSpec};
use glam::Vec3;
use std::path::PathBuf;

/// Camera, sky and picture flags of `clustray render`.
#[derive(Args, Debug, Default)]
pub struct SceneFlags {
    /// The glTF file's camera to render through, by name or index (default: its first
    /// camera; the `--camera-*` flags and the sidecar's keys still apply over it).
    #[arg(long, value_name = "NAME|INDEX")]
    pub camera: Option<String>,
    /// Camera position X,Y,Z (overrides the sidecar's camera.position).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub camera_position: Option<String>,
    /// Point the camera looks at, X,Y,Z (overrides camera.target).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub camera_target: Option<String>,
    /// Camera up vector X,Y,Z (overrides camera.up; default 0,1,0).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub camera_up: Option<String>,
    /// Vertical field of view in degrees, in (0, 180) (overrides camera.fov).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub fov: Option<f32>,
    /// Constant sky: radiance R,G,B of every ray that escapes (replaces the sidecar's
    /// environment or envmap).
    #[arg(long, value_name = "R,G,B", allow_hyphen_values = true)]
    pub environment: Option<String>,
    /// Equirectangular environment map (.exr or .hdr; Mitsuba 3's orientation: the image's
    /// middle column looks towards +z, its top row is +y).
    #[arg(long, value_name = "FILE")]
    pub envmap: Option<PathBuf>,
    /// Rotation of the environment map about +y, degrees (right-handed: 90 turns +z to +x).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub envmap_rotate: Option<f32>,
    /// Radiance scale of the environment map.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub envmap_scale: Option<f32>,
    /// A distant sun towards direction X,Y,Z (from the scene to the sun).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub sun: Option<String>,
    /// The sun's irradiance R,G,B on a surface facing it, W/m^2 (default 1,1,1).
    #[arg(long, value_name = "R,G,B", allow_hyphen_values = true)]
    pub sun_irradiance: Option<String>,
    /// The sun's apparent diameter in degrees, [0, 180) (default 0: a delta light; the real
    /// sun is 0.53).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true)]
    pub sun_angle: Option<f32>,
    /// PNG exposure in stops: linear values are multiplied by 2^EV (the EXR stays linear).
    #[arg(
        long,
        value_name = "EV",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub exposure: f32,
    /// PNG tone curve: clamp (clip at 1) or filmic (ACES fit of Narkowicz).
    #[arg(long, default_value = "clamp")]
    pub tonemap: String,
}

/// The camera values given on the command line.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CameraFlags {
    position: Option<Vec3>,
    target: Option<Vec3>,
    up: Option<Vec3>,
    fov: Option<f32>,
}

/// Parses `X,Y,Z`: three finite comma-separated numbers.
fn triplet(flag: &str, value: &str) -> Result<Vec3, CliError> {
    let parts: Vec<&str> = value.split(',').collect();
    if parts.len() != 3 {
        return Err(CliError::usage(format!(
            "{flag} {value}: expected three comma-separated numbers (X,Y,Z), got {}",
            parts.len()
        )));
    }
    let mut v = [0.0f32; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        let x: f32 = p.trim().parse().map_err(|_| {
            CliError::usage(format!("{flag} {value}: '{}' is not a number", p.trim()))
        })?;
        if !x.is_finite() {
            return Err(CliError::usage(format!(
                "{flag} {value}: '{}' is not a finite number",
                p.trim()
            )));
        }
        *slot = x;
    }
    Ok(Vec3::from(v))
}

/// A non-zero direction.
fn direction(flag: &str, value: &str) -> Result<Vec3, CliError> {
    let v = triplet(flag, value)?;
    if v.length_squared() == 0.0 {
        return Err(CliError::usage(format!(
            "{flag} {value}: a direction must be non-zero"
        )));
    }
    Ok(v)
}

/// A non-negative radiance or irradiance.
fn radiance(flag: &str, value: &str) -> Result<Vec3, CliError> {
    let v = triplet(flag, value)?;
    if v.min_element() < 0.0 {
        return Err(CliError::usage(format!(
            "{flag} {value}: must be non-negative"
        )));
    }
    Ok(v)
}

impl SceneFlags {
    /// The camera flags, checked (before any work).
    pub fn camera(&self) -> Result<CameraFlags, CliError> {
        let point =
            |flag: &str, v: &Option<String>| v.as_deref().map(|s| triplet(flag, s)).transpose();
        let cam = CameraFlags {
            position: point("--camera-position", &self.camera_position)?,
            target: point("--camera-target", &self.camera_target)?,
            up: self
                .camera_up
                .as_deref()
                .map(|s| direction("--camera-up", s))
                .transpose()?,
            fov: self.fov,
        };
        if let Some(f) = cam.fov {
            if !(f > 0.0 && f < 180.0) {
                return Err(CliError::usage(format!(
                    "--fov {f}: must lie in (0, 180) degrees"
                )));
            }
        }
        if let (Some(p), Some(t)) = (cam.position, cam.target) {
            if p == t {
                return Err(CliError::usage(format!(
                    "--camera-position and --camera-target are the same point ({p}): no view direction"
                )));
            }
        }
        Ok(cam)
    }

    /// The sky: the sidecar's (`base`) with the flags given replacing its keys. Checked
    /// before any work: numbers, a missing `--envmap` file, flags that need a map or a sun.
    pub fn sky_spec(&self, base: SkySpec) -> Result<SkySpec, CliError> {
        let mut spec = base;
        if self.environment.is_some() && self.envmap.is_some() {
            return Err(CliError::usage(
                "--environment and --envmap both set the background: give one",
            ));
        }
        if let Some(e) = &self.environment {
            spec.background = BackgroundSpec::Constant(radiance("--environment", e)?);
        }
        if let Some(f) = &self.envmap {
            if !f.is_file() {
                return Err(CliError::usage(format!(
                    "--envmap {}: file not found",
                    f.display()
                )));
            }
            spec.background = BackgroundSpec::Map(EnvMapSpec {
                file: f.clone(),
                rotate_deg: 0.0,
                scale: 1.0,
            });
        }
        if self.envmap_rotate.is_some() || self.envmap_scale.is_some() {
            let BackgroundSpec::Map(m) = &mut spec.background else {
                return Err(CliError::usage(
                    "--envmap-rotate and --envmap-scale need an environment map (--envmap or the sidecar's envmap)",
                ));
            };
            if let Some(r) = self.envmap_rotate {
                EnvMapSpec::check_rotate(r)
                    .map_err(|e| CliError::usage(e.message_with("--envmap-rotate")))?;
                m.rotate_deg = r;
            }
            if let Some(s) = self.envmap_scale {
                EnvMapSpec::check_scale(s)
                    .map_err(|e| CliError::usage(e.message_with("--envmap-scale")))?;
                m.scale = s;
            }
        }
        if let Some(d) = &self.sun {
            let d = direction("--sun", d)?;
            match &mut spec.sun {
                Some(s) => s.direction = d,
                None => {
                    spec.sun = Some(SunSpec {
                        direction: d,
                        irradiance: Vec3::ONE,
                        angle_deg: 0.0,
                    })
                }
            }
        }
        let irradiance = self
            .sun_irradiance
            .as_deref()
            .map(|e| radiance("--sun-irradiance", e))
            .transpose()?;
        if let Some(a) = self.sun_angle {
            if !(a.is_finite() && (0.0..180.0).contains(&a)) {
                return Err(CliError::usage(format!(
                    "--sun-angle {a}: the apparent diameter must lie in [0, 180) degrees"
                )));
            }
        }
        match &mut spec.sun {
            Some(s) => {
                if let Some(e) = irradiance {
                    s.irradiance = e;
                }
                if let Some(a) = self.sun_angle {
                    s.angle_deg = a;
                }
            }
            None if irradiance.is_some() || self.sun_angle.is_some() => {
                return Err(CliError::usage(
                    "--sun-irradiance and --sun-angle need a sun direction (--sun X,Y,Z or the sidecar's sun)",
                ))
            }
            None => {}
        }
        Ok(spec)
    }

    /// The PNG's exposure and tone curve.
    pub fn look(&self) -> Result<PngLook, CliError> {
        if !self.exposure.is_finite() {
            return Err(CliError::usage(format!(
                "--exposure {}: must be finite",
                self.exposure
            )));
        }
        let tonemap = ToneMap::parse(&self.tonemap).ok_or_else(|| {
            CliError::usage(format!(
                "--tonemap {}: expected clamp or filmic",
                self.tonemap
            ))
        })?;
        Ok(PngLook {
            exposure_ev: self.exposure,
            tonemap,
        })
    }
}

impl CameraFlags {
    /// `desc` (the sidecar's camera, or the one framing the scene) with the flags applied;
    /// refuses what [`CameraDesc::check`] refuses (no view direction, an up vector along it).
    pub fn apply(&self, mut desc: CameraDesc) -> Result<CameraDesc, CliError> {
        if let Some(p) = self.position {
            desc.position = p;
        }
        if let Some(t) = self.target {
            desc.target = t;
        }
        if let Some(u) = self.up {
            desc.up = u;
        }
        if let Some(f) = self.fov {
            desc.fov_y_deg = f;
        }
        // The library's one camera rule, its fields spelled as the flags that set them.
        desc.check().map_err(|e| {
            let flag = match e.setting {
                "camera.position" => "--camera-position",
                "camera.target" => "--camera-target",
                "camera.up" => "--camera-up",
                _ => "--fov",
            };
            CliError::usage(e.message_with(flag))
        })?;
        Ok(desc)
    }
}

/// One line saying what lights the scene from outside, for the summary.
pub fn describe_sky(sky: &Sky) -> String {
    let bg = match sky.background() {
        Background::Constant(c) if c.max_element() > 0.0 => {
            format!("constant {}, {}, {}", c.x, c.y, c.z)
        }
        Background::Constant(_) => "black".to_string(),
        Background::Map(m) => format!(
            "envmap {} ({}x{}, rotate {} deg, scale {})",
            m.source()
                .map_or_else(String::new, |p| p.display().to_string()),
            m.width(),
            m.height(),
            m.rotate_deg(),
            m.scale()
        ),
    };
    match sky.sun() {
        Some(s) => {
            let (d, e) = (s.direction(), s.irradiance());
            format!(
                "{bg}; sun towards {:.3}, {:.3}, {:.3}, irradiance {}, {}, {}, diameter {} deg",
                d.x,
                d.y,
                d.z,
                e.x,
                e.y,
                e.z,
                s.angle_deg()
            )
        }
        None => bg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets() {
        assert_eq!(
            triplet("--x", "1, -2,3e1").ok(),
            Some(Vec3::new(1.0, -2.0, 30.0))
        );
        for bad in ["1,2", "1,2,3,4", "a,b,c", "nan,0,0", "1e39,0,0", ""] {
            let e = triplet("--x", bad).err().unwrap().message;
            assert!(e.starts_with(&format!("--x {bad}:")), "{e}");
        }
        assert!(direction("--sun", "0,0,0").is_err());
        assert!(radiance("--environment", "1,-1,1").is_err());
    }

    #[test]
    fn flags_override_the_sidecar_key_by_key() {
        let base = SkySpec {
            background: BackgroundSpec::Map(EnvMapSpec {
                file: PathBuf::from("side.hdr"),
                rotate_deg: 10.0,
                scale: 2.0,
            }),
            sun: Some(SunSpec {
                direction: Vec3::Y,
                irradiance: Vec3::splat(3.0),
                angle_deg: 0.5,
            }),
        };
        let f = SceneFlags {
            envmap_scale: Some(4.0),
            sun_angle: Some(1.0),
            ..Default::default()
        };
        let s = f.sky_spec(base.clone()).ok().unwrap();
        let BackgroundSpec::Map(m) = &s.background else {
            panic!("map expected")
        };
        assert_eq!((m.rotate_deg, m.scale), (10.0, 4.0));
        let sun = s.sun.unwrap();
        assert_eq!(
            (sun.direction, sun.irradiance, sun.angle_deg),
            (Vec3::Y, Vec3::splat(3.0), 1.0)
        );
        // --environment replaces the sidecar's map.
        let f = SceneFlags {
            environment: Some("0.5,0.5,0.5".into()),
            ..Default::default()
        };
        let s = f.sky_spec(base).ok().unwrap();
        assert_eq!(s.background, BackgroundSpec::Constant(Vec3::splat(0.5)));
        // Map and sun knobs without a map or a sun.
        for f in [
            SceneFlags {
                envmap_rotate: Some(1.0),
                ..Default::default()
            },
            SceneFlags {
                sun_irradiance: Some("1,1,1".into()),
                ..Default::default()
            },
        ] {
            assert!(f.sky_spec(SkySpec::default()).is_err());
        }
    }

    #[test]
    fn camera_checks() {
        let desc = CameraDesc {
            position: Vec3::ZERO,
            target: -Vec3::Z,
            up: Vec3::Y,
            fov_y_deg: 40.0,
        };
        let f = SceneFlags {
            camera_target: Some("0,0,0".into()),
            ..Default::default()
        };
        assert!(f.camera().ok().unwrap().apply(desc).is_err());
        let f = SceneFlags {
            camera_up: Some("0,0,1".into()),
            ..Default::default()
        };
        assert!(f.camera().ok().unwrap().apply(desc).is_err());
        for fov in [0.0, 180.0, -5.0, f32::NAN] {
            let f = SceneFlags {
                fov: Some(fov),
                ..Default::default()
            };
            assert!(f.camera().is_err(), "{fov}");
        }
        let f = SceneFlags {
            camera_position: Some("1,2,3".into()),
            fov: Some(60.0),
            ..Default::default()
        };
        let d = f.camera().ok().unwrap().apply(desc).ok().unwrap();
        assert_eq!(
            (d.position, d.target, d.fov_y_deg),
            (Vec3::new(1.0, 2.0, 3.0), -Vec3::Z, 60.0)
        );
    }
}
