//! Image output (and EXR input): sRGB PNG through the `image` crate and multi-layer float32
//! OpenEXR through the system OpenEXR 3.1 C API (the crate's thin `openexr` FFI layer).
//!
//! Every writer goes through [`atomic_write`]: the data is written to a temporary file
//! `.NAME.tmp-PID` in the destination directory and renamed over `NAME` only once it is
//! complete, so an interrupted or failed write never leaves a half-written output file.

mod png;

pub use crate::openexr::{
    read_exr, read_exr_rgba, write_exr, write_exr_with, ExrChannel, ExrChannels, ExrCompression,
    ExrImage, ExrLayer, RgbaImage,
};
pub use png::{aces_filmic, srgb_encode, write_png, write_png_with, PngLook, ToneMap};

use std::fs;
use std::path::{Path, PathBuf};

/// Why an image could not be written or read. Every message begins with the file's path.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// A file-system operation failed.
    #[error("{path}: {what}: {source}")]
    Io {
        /// The file (the destination, not the temporary file).
        path: PathBuf,
        /// What was being done.
        what: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The OpenEXR library reported an error.
    #[error("{path}: OpenEXR: {call}: {message} ({code_name})")]
    Exr {
        /// The file.
        path: PathBuf,
        /// The C function that failed.
        call: &'static str,
        /// The library's error code.
        code: i32,
        /// The error code's name (`exr_get_error_code_as_string`).
        code_name: String,
        /// The library's message (its detailed message where it gave one, else
        /// `exr_get_default_error_message`).
        message: String,
    },
    /// PNG encoding or decoding failed.
    #[error("{path}: PNG: {message}")]
    Png {
        /// The file.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
    /// The caller's data or the file's content cannot be used (size mismatch, unsupported
    /// layout...).
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl ImageError {
    pub(crate) fn invalid(path: &Path, message: impl Into<String>) -> ImageError {
        ImageError::Invalid {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }

    pub(crate) fn io(path: &Path, what: impl Into<String>, source: std::io::Error) -> ImageError {
        ImageError::Io {
            path: path.to_path_buf(),
            what: what.into(),
            source,
        }
    }
}

/// The temporary file [`atomic_write`] uses for `path`: `.NAME.tmp-PID` in the same directory.
pub fn temp_path_for(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    let tmp = format!(".{name}.tmp-{}", std::process::id());
    match path.parent() {
        Some(dir) => dir.join(tmp),
        None => PathBuf::from(tmp),
    }
}

/// The directory `path` will be written into (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Checks, before any work starts, that `path` can be written: it names a file (not a
/// directory), its directory exists, and a file can be created there (a temporary file is
/// created and removed again). The CLI uses this to reject bad output paths up front.
pub fn check_output_path(path: &Path) -> Result<(), ImageError> {
    if path.file_name().is_none() || path.is_dir() {
        return Err(ImageError::invalid(
            path,
            "output path is a directory, not a file",
        ));
    }
    let dir = parent_dir(path);
    match fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(ImageError::invalid(
                path,
                format!("{} is not a directory", dir.display()),
            ))
        }
        Err(e) => {
            return Err(ImageError::io(
                path,
                format!("output directory {}", dir.display()),
                e,
            ))
        }
    }
    let tmp = temp_path_for(path);
    fs::File::create(&tmp).map_err(|e| {
        ImageError::io(
            path,
            format!("cannot create a file in {}", dir.display()),
            e,
        )
    })?;
    let _ = fs::remove_file(&tmp);
    Ok(())
}

/// Removes the temporary file on drop unless the write was committed.
struct TempGuard<'a> {
    tmp: &'a Path,
    committed: bool,
}

impl Drop for TempGuard<'_> {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_file(self.tmp);
        }
    }
}

/// Writes `bytes` to `path` atomically (temp file, flush, rename), for reports and other
/// non-image outputs.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    atomic_write(path, |tmp| {
        fs::write(tmp, bytes).map_err(|e| ImageError::io(path, "writing", e))
    })
}

/// Writes `path` atomically: `write` is called with the temporary file's path
/// ([`temp_path_for`]) and must create and fill it; on success the file is flushed to disk
/// and renamed to `path`. On any error (or a panic in `write`) the temporary file is removed
/// and `path` is left as it was.
pub fn atomic_write<F>(path: &Path, write: F) -> Result<(), ImageError>
where
    F: FnOnce(&Path) -> Result<(), ImageError>,
{
    if path.file_name().is_none() {
        return Err(ImageError::invalid(
            path,
            "output path does not name a file",
        ));
    }
    let dir = parent_dir(path);
    if !dir.is_dir() {
        return Err(ImageError::io(
            path,
            format!("output directory {}", dir.display()),
            std::io::Error::new(std::io::ErrorKind::NotFound, "directory does not exist"),
        ));
    }
    let tmp = temp_path_for(path);
    let mut guard = TempGuard {
        tmp: &tmp,
        committed: false,
    };
    write(&tmp)?;
    fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .map_err(|e| ImageError::io(path, format!("flushing {}", tmp.display()), e))?;
    fs::rename(&tmp, path)
        .map_err(|e| ImageError::io(path, format!("renaming {} into place", tmp.display()), e))?;
    guard.committed = true;
    Ok(())
}
