//! Recording a caller's batch of rays into a ray stream file (the format of
//! [`crate::rayfile`]), so a host that traces with `clustray_trace` can benchmark its own rays
//! with `clustray bench SCENE --rays-file FILE`.

use super::error::{clustray_error, guard, Error, CLUSTRAY_ERROR_IO};
use super::types::clustray_ray;
use crate::rayfile::{self, Columns, Format, RayFile, RayLabel, StoredRay};
use std::ffi::{c_char, CStr};
use std::path::PathBuf;

/// What a recorded batch of rays is (its label in the ray file).
pub type clustray_ray_kind = u32;
/// No label: the file's unlabelled rays form one closest-hit stream.
pub const CLUSTRAY_RAYS_UNLABELLED: clustray_ray_kind = 0;
/// Camera (primary) rays; `depth` must be 0.
pub const CLUSTRAY_RAYS_CAMERA: clustray_ray_kind = 1;
/// Continuation rays after scattering event `depth` (1..=255): closest-hit queries.
pub const CLUSTRAY_RAYS_BOUNCE: clustray_ray_kind = 2;
/// Next-event (shadow) rays of scattering vertex `depth` (1..=255): occlusion queries.
pub const CLUSTRAY_RAYS_SHADOW: clustray_ray_kind = 3;
/// Photon rays, segment `depth` (1..=255) of a photon's path from an emitter: closest-hit
/// queries.
pub const CLUSTRAY_RAYS_PHOTON: clustray_ray_kind = 4;

/// The label of a `(kind, depth)` pair from C.
fn label_of(kind: clustray_ray_kind, depth: u32) -> Result<RayLabel, Error> {
    let d = u8::try_from(depth).ok().filter(|&d| d >= 1);
    match (kind, d) {
        (CLUSTRAY_RAYS_UNLABELLED, _) if depth == 0 => Ok(RayLabel::Unlabelled),
        (CLUSTRAY_RAYS_CAMERA, _) if depth == 0 => Ok(RayLabel::Camera),
        (CLUSTRAY_RAYS_BOUNCE, Some(d)) => Ok(RayLabel::Bounce(d)),
        (CLUSTRAY_RAYS_SHADOW, Some(d)) => Ok(RayLabel::Shadow(d)),
        (CLUSTRAY_RAYS_PHOTON, Some(d)) => Ok(RayLabel::Photon(d)),
        (CLUSTRAY_RAYS_UNLABELLED | CLUSTRAY_RAYS_CAMERA, _) => Err(Error::invalid(format!(
            "depth {depth} with kind {kind}: unlabelled and camera rays have depth 0"
        ))),
        (CLUSTRAY_RAYS_BOUNCE | CLUSTRAY_RAYS_SHADOW | CLUSTRAY_RAYS_PHOTON, _) => {
            Err(Error::invalid(format!(
                "depth {depth}: bounce, shadow and photon rays need a depth from 1 to 255"
            )))
        }
        _ => Err(Error::invalid(format!(
            "kind {kind} is not a clustray_ray_kind (expected CLUSTRAY_RAYS_UNLABELLED = 0, \
             CLUSTRAY_RAYS_CAMERA = 1, CLUSTRAY_RAYS_BOUNCE = 2, CLUSTRAY_RAYS_SHADOW = 3 or \
             CLUSTRAY_RAYS_PHOTON = 4)"
        ))),
    }
}

/// Writes (or, with `append`, adds to) the ray file `path`: `rays` labelled `label`.
pub(crate) fn record(
    rays: &[clustray_ray],
    label: RayLabel,
    path: PathBuf,
    append: bool,
) -> Result<(), Error> {
    let mut file = if append && path.exists() {
        rayfile::read(&path).map_err(|e| Error::new(CLUSTRAY_ERROR_IO, e.to_string()))?
    } else {
        RayFile::default()
    };
    file.rays.reserve(rays.len());
    for r in rays {
        file.rays.push(StoredRay {
            org: r.origin,
            tnear: r.tnear,
            dir: r.direction,
            tfar: r.tfar,
            label,
            prev_len: f32::NAN,
        });
    }
    let first = file.rays.len() - rays.len();
    if let Err(m) = rayfile::validate(&file.rays[first..]) {
        return Err(Error::invalid(format!(
            "{}: not written: {m} (a ray file holds valid rays only: finite origin, finite \
             non-zero direction, 0 <= tnear <= tfar)",
            path.display()
        )));
    }
    let columns = Columns {
        label: file.columns.label || label != RayLabel::Unlabelled,
        prev_len: file.columns.prev_len,
    };
    rayfile::write(&path, &file.rays, columns, Format::for_path(&path))
        .map_err(|e| Error::new(CLUSTRAY_ERROR_IO, e.to_string()))
}

/// Records `n` rays into the ray stream file `path` (the format `clustray bench --rays-file`
/// reads; see the README): a file ending in `.csv` gets the text format, any other the binary
/// one. `kind` and `depth` label the batch (`CLUSTRAY_RAYS_BOUNCE` with depth 1 = first-bounce
/// rays); with `append` non-zero the batch is added after the rays already in the file (a
/// missing file is created), so the batches of every depth of a render build one file. The file
/// is written to a temporary name and renamed: an error leaves it as it was.
///
/// `n == 0` writes a file with no new rays (`rays` may then be NULL).
///
/// Errors: `NULL_ARGUMENT` (`path`, or `rays` with `n > 0`); `INVALID_ARGUMENT` (an unknown
/// kind, a depth that does not fit it, or an invalid ray — NaN, infinite origin, zero
/// direction, `tnear > tfar`, negative `tnear`: the message names its index); `IO` (the file
/// cannot be read back for appending or written).
///
/// # Safety
/// `rays` is NULL or points to `n` readable rays; `path` is NULL or a NUL-terminated string.
#[no_mangle]
pub unsafe extern "C" fn clustray_record_rays(
    rays: *const clustray_ray,
    n: usize,
    kind: clustray_ray_kind,
    depth: u32,
    path: *const c_char,
    append: u32,
) -> clustray_error {
    guard(|| {
        if path.is_null() {
            return Err(Error::null("path"));
        }
        let rays: &[clustray_ray] = if n == 0 {
            &[]
        } else if rays.is_null() {
            return Err(Error::null("rays"));
        } else {
            // SAFETY: non-NULL, `n` readable rays by the caller's contract; plain data.
            unsafe { std::slice::from_raw_parts(rays, n) }
        };
        // SAFETY: non-NULL and NUL-terminated by the caller's contract.
        let bytes = unsafe { CStr::from_ptr(path) }.to_bytes();
        let path: PathBuf = {
            use std::os::unix::ffi::OsStrExt;
            std::ffi::OsStr::from_bytes(bytes).into()
        };
        let label = label_of(kind, depth)?;
        record(rays, label, path, append != 0)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_and_depths_map_to_labels() {
        assert_eq!(label_of(0, 0), Ok(RayLabel::Unlabelled));
        assert_eq!(label_of(1, 0), Ok(RayLabel::Camera));
        assert_eq!(label_of(2, 3), Ok(RayLabel::Bounce(3)));
        assert_eq!(label_of(3, 255), Ok(RayLabel::Shadow(255)));
        assert_eq!(label_of(4, 2), Ok(RayLabel::Photon(2)));
        assert!(label_of(4, 0).is_err());
        for (k, d) in [(1, 1), (2, 0), (3, 256), (5, 1), (0, 2)] {
            assert!(label_of(k, d).is_err(), "{k} {d}");
        }
    }
}
