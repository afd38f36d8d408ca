//! The optional scene sidecar: `SCENE.toml` next to `SCENE.obj`.
//!
//! ```toml
//! # all keys optional
//! width = 512                 # image size in pixels
//! height = 512
//! environment = [0.0, 0.0, 0.0]   # constant radiance of rays that escape
//! # or an equirectangular map instead (file relative to this sidecar; .exr or .hdr):
//! # envmap = { file = "sky.exr", rotate = 0.0, scale = 1.0 }
//! [sun]                       # optional
//! direction = [0.3, 1.0, 0.2]     # towards the sun
//! irradiance = [5.0, 5.0, 5.0]    # on a surface facing it (default 1, 1, 1)
//! angle = 0.53                # apparent diameter, degrees (default 0: a delta light)
//! [camera]
//! position = [278.0, 273.0, -800.0]
//! target = [278.0, 273.0, 0.0]
//! up = [0.0, 1.0, 0.0]
//! fov = 39.3                  # vertical field of view, degrees
//! ```
//! Command-line flags override every value.

use super::ParseError;
use crate::sky::{BackgroundSpec, EnvMapSpec, SkySpec, SunSpec};
use glam::Vec3;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// `envmap` block of the sidecar: an equirectangular environment map.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SidecarEnvmap {
    /// `.exr` or `.hdr` file, relative to the sidecar's directory.
    pub file: PathBuf,
    /// Rotation about `+y`, degrees (default 0).
    pub rotate: Option<f32>,
    /// Radiance scale (default 1).
    pub scale: Option<f32>,
}

/// `sun` block of the sidecar: a distant sun.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SidecarSun {
    /// Direction towards the sun.
    pub direction: [f32; 3],
    /// Irradiance on a surface facing the sun (default 1, 1, 1).
    pub irradiance: Option<[f32; 3]>,
    /// Apparent diameter in degrees (default 0: a delta light).
    pub angle: Option<f32>,
}

/// Camera block of the sidecar.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SidecarCamera {
    /// Eye position.
    pub position: Option<[f32; 3]>,
    /// Point looked at.
    pub target: Option<[f32; 3]>,
    /// Up vector.
    pub up: Option<[f32; 3]>,
    /// Vertical field of view in degrees.
    pub fov: Option<f32>,
}

/// Parsed sidecar.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// Image width.
    pub width: Option<u32>,
    /// Image height.
    pub height: Option<u32>,
    /// Constant environment radiance.
    pub environment: Option<[f32; 3]>,
    /// Environment map (instead of `environment`).
    pub envmap: Option<SidecarEnvmap>,
    /// Sun.
    pub sun: Option<SidecarSun>,
    /// Camera.
    pub camera: Option<SidecarCamera>,
}

/// A sidecar that exists but cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SidecarError {
    /// Unreadable file.
    #[error("{path}: cannot read scene description: {source}")]
    Io {
        /// The sidecar path.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Malformed TOML, unknown key or invalid value (the message is the TOML parser's, with
    /// the column, or names the key and its rule).
    #[error(transparent)]
    Parse(ParseError),
}

impl Sidecar {
    /// The sidecar path for a scene file: same stem, `.toml`.
    pub fn path_for(scene: &Path) -> PathBuf {
        scene.with_extension("toml")
    }

    /// Parses sidecar text; `path` is only used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Sidecar, SidecarError> {
        let sc: Sidecar = toml::from_str(text).map_err(|e| {
            let (line, col) = match e.span() {
                Some(span) => {
                    let before = &text.as_bytes()[..span.start.min(text.len())];
                    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
                    let col = before.iter().rev().take_while(|&&b| b != b'\n').count() + 1;
                    (Some(line), Some(col))
                }
                None => (None, None),
            };
            SidecarError::Parse(ParseError {
                path: path.to_path_buf(),
                line,
                message: match col {
                    Some(c) => format!("column {c}: {}", e.message().trim_end().replace('\n', " ")),
                    None => e.to_string().trim_end().replace('\n', " "),
                },
            })
        })?;
        let bad = |key: &str, what: &str| {
            SidecarError::Parse(ParseError {
                path: path.to_path_buf(),
                line: key_line(text, key),
                message: what.to_string(),
            })
        };
        if let Some(c) = &sc.camera {
            for (key, v) in [("position", c.position), ("target", c.target), ("up", c.up)] {
                if v.is_some_and(|v| v.iter().any(|x| !x.is_finite())) {
                    return Err(bad(key, &format!("camera.{key} must be finite")));
                }
            }
            if let Some(f) = c.fov {
                if !(f > 0.0 && f < 180.0) {
                    return Err(SidecarError::Parse(ParseError {
                        path: path.to_path_buf(),
                        line: key_line(text, "fov"),
                        message: format!("camera.fov = {f} must lie in (0, 180) degrees"),
                    }));
                }
            }
        }
        if let Some(e) = sc.environment {
            if e.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(bad(
                    "environment",
                    "environment must be finite and non-negative",
                ));
            }
        }
        if sc.environment.is_some() && sc.envmap.is_some() {
            return Err(bad(
                "envmap",
                "give either environment (a constant) or envmap, not both",
            ));
        }
        if let Some(m) = &sc.envmap {
            let line = key_line(text, "file").or_else(|| key_line(text, "envmap"));
            let err = |message: String| {
                SidecarError::Parse(ParseError {
                    path: path.to_path_buf(),
                    line,
                    message,
                })
            };
            if m.file.as_os_str().is_empty() {
                return Err(err("envmap.file is empty".to_string()));
            }
            if let Some(r) = m.rotate {
                crate::sky::EnvMapSpec::check_rotate(r)
                    .map_err(|e| err(e.message_with("envmap.rotate =")))?;
            }
            if let Some(s) = m.scale {
                crate::sky::EnvMapSpec::check_scale(s)
                    .map_err(|e| err(e.message_with("envmap.scale =")))?;
            }
        }
        if let Some(sun) = &sc.sun {
            let line = key_line(text, "direction").or_else(|| key_line(text, "sun"));
            let err = |message: String| {
                SidecarError::Parse(ParseError {
                    path: path.to_path_buf(),
                    line,
                    message,
                })
            };
            let d = Vec3::from(sun.direction);
            if !d.is_finite() || d.length_squared() == 0.0 {
                return Err(err(format!(
                    "sun.direction = {:?} must be finite and non-zero",
                    sun.direction
                )));
            }
            if let Some(e) = sun.irradiance {
                if e.iter().any(|x| !x.is_finite() || *x < 0.0) {
                    return Err(err(format!(
                        "sun.irradiance = {e:?} must be finite and non-negative"
                    )));
                }
            }
            if let Some(a) = sun.angle {
                if !(a.is_finite() && (0.0..180.0).contains(&a)) {
                    return Err(err(format!("sun.angle = {a} must lie in [0, 180) degrees")));
                }
            }
        }
        for (key, v) in [("width", sc.width), ("height", sc.height)] {
            if v == Some(0) {
                return Err(bad(key, &format!("{key} must be positive")));
            }
        }
        Ok(sc)
    }

    /// The sky this sidecar describes (black when it names none); `sidecar` is the
    /// sidecar's own path, which the envmap file is relative to.
    pub fn sky_spec(&self, sidecar: &Path) -> SkySpec {
        let dir = sidecar.parent().unwrap_or(Path::new(""));
        let background = match (&self.envmap, self.environment) {
            (Some(m), _) => BackgroundSpec::Map(EnvMapSpec {
                file: dir.join(&m.file),
                rotate_deg: m.rotate.unwrap_or(0.0),
                scale: m.scale.unwrap_or(1.0),
            }),
            (None, Some(e)) => BackgroundSpec::Constant(Vec3::from(e)),
            (None, None) => BackgroundSpec::default(),
        };
        SkySpec {
            background,
            sun: self.sun.as_ref().map(|s| SunSpec {
                direction: Vec3::from(s.direction),
                irradiance: Vec3::from(s.irradiance.unwrap_or([1.0; 3])),
                angle_deg: s.angle.unwrap_or(0.0),
            }),
        }
    }

    /// Loads the sidecar at `path`; `Ok(None)` if there is none.
    pub fn load(path: &Path) -> Result<Option<Sidecar>, SidecarError> {
        match std::fs::read_to_string(path) {
            Ok(text) => Sidecar::parse(&text, path).map(Some),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(source) => Err(SidecarError::Io {
                path: path.to_path_buf(),
                source,
            }),
        }
    }
}

/// The 1-based line of the first `key = ...` assignment in `text` (for messages about values
/// that parse but are invalid).
fn key_line(text: &str, key: &str) -> Option<usize> {
    text.lines()
        .position(|l| {
            l.trim_start()
                .strip_prefix(key)
                .is_some_and(|rest| rest.trim_start().starts_with('='))
        })
        .map(|i| i + 1)
}
