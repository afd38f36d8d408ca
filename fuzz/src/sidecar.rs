//! The `mtl_sidecar` fuzz target's checks, shared with `tests/fuzz_regressions.rs` (which
//! includes this file by path, so it must depend on nothing but `clustray`).

use clustray::scene::{ParseError, Sidecar, SidecarError};
use std::path::Path;

/// Parses `text` as the sidecar `fuzz.toml`; panics unless an `Ok` holds only values the loader
/// accepts (finite camera vectors, fov in (0, 180), finite non-negative environment, an envmap
/// scale and rotation and a sun the sky accepts, non-zero sizes) and an `Err` names the file and
/// a line inside the text.
pub fn run(text: &str) {
    match Sidecar::parse(text, Path::new("fuzz.toml")) {
        Ok(sc) => {
            if let Some(c) = &sc.camera {
                for v in [c.position, c.target, c.up].into_iter().flatten() {
                    assert!(v.iter().all(|x| x.is_finite()), "camera vector {v:?}");
                }
                if let Some(f) = c.fov {
                    assert!(f > 0.0 && f < 180.0, "fov {f}");
                }
            }
            if let Some(e) = sc.environment {
                assert!(
                    e.iter().all(|x| x.is_finite() && *x >= 0.0),
                    "environment {e:?}"
                );
            }
            assert!(
                sc.environment.is_none() || sc.envmap.is_none(),
                "environment and envmap both accepted"
            );
            if let Some(m) = &sc.envmap {
                assert!(m.rotate.is_none_or(f32::is_finite), "envmap rotate {m:?}");
                assert!(
                    m.scale.is_none_or(|s| s.is_finite() && s >= 0.0),
                    "envmap scale {m:?}"
                );
            }
            if let Some(s) = sc.sky_spec(Path::new("fuzz.toml")).sun {
                if let Err(e) = clustray::sky::Sun::new(s.direction, s.irradiance, s.angle_deg) {
                    panic!("the sidecar accepted a sun the sky refuses: {e}");
                }
            }
            assert_ne!(sc.width, Some(0), "width 0 accepted");
            assert_ne!(sc.height, Some(0), "height 0 accepted");
        }
        Err(e) => {
            let msg = e.to_string();
            assert!(
                msg.starts_with("fuzz.toml"),
                "message does not name the file: {msg}"
            );
            if let SidecarError::Parse(ParseError { line: Some(l), .. }) = e {
                let lines = text.split('\n').count();
                assert!(
                    l >= 1 && l <= lines,
                    "line {l} outside the {lines}-line text"
                );
            }
        }
    }
}
