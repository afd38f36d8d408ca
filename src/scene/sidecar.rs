//! The optional scene sidecar: `SCENE.toml` next to `SCENE.obj`.
//!
//! ```toml
//! # all keys optional
//! width = 512                 # image size in pixels
//! height = 512
//! environment = [0.0, 0.0, 0.0]   # radiance of rays that escape
//! [camera]
//! position = [278.0, 273.0, -800.0]
//! target = [278.0, 273.0, 0.0]
//! up = [0.0, 1.0, 0.0]
//! fov = 39.3                  # vertical field of view, degrees
//! ```
//! Command-line flags override every value.

use serde::Deserialize;
use std::path::{Path, PathBuf};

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
    /// Environment radiance.
    pub environment: Option<[f32; 3]>,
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
    /// Malformed TOML, unknown key or invalid value.
    #[error("{path}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Parse {
        /// The sidecar path.
        path: PathBuf,
        /// 1-based line, when known.
        line: Option<usize>,
        /// What is wrong (the TOML parser's message, with the column).
        message: String,
    },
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
            SidecarError::Parse {
                path: path.to_path_buf(),
                line,
                message: match col {
                    Some(c) => format!("column {c}: {}", e.message().trim_end().replace('\n', " ")),
                    None => e.to_string().trim_end().replace('\n', " "),
                },
            }
        })?;
        let bad = |key: &str, what: &str| SidecarError::Parse {
            path: path.to_path_buf(),
            line: key_line(text, key),
            message: what.to_string(),
        };
        if let Some(c) = &sc.camera {
            for (key, v) in [("position", c.position), ("target", c.target), ("up", c.up)] {
                if v.is_some_and(|v| v.iter().any(|x| !x.is_finite())) {
                    return Err(bad(key, &format!("camera.{key} must be finite")));
                }
            }
            if let Some(f) = c.fov {
                if !(f > 0.0 && f < 180.0) {
                    return Err(SidecarError::Parse {
                        path: path.to_path_buf(),
                        line: key_line(text, "fov"),
                        message: format!("camera.fov = {f} must lie in (0, 180) degrees"),
                    });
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
        for (key, v) in [("width", sc.width), ("height", sc.height)] {
            if v == Some(0) {
                return Err(bad(key, &format!("{key} must be positive")));
            }
        }
        Ok(sc)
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
