//! Multi-layer float32 OpenEXR through the OpenEXR 3.1 C API (`OpenEXRCore`).
//!
//! Channel naming follows the convention Nuke and the OpenEXR tools expect: the default layer
//! (name `""`, used for the beauty image) is plain `R`, `G`, `B`; every other layer prefixes
//! its channels, `direct.R`, `normal.X`, `depth.Z`. The file is one scanline part, float32,
//! with lossless compression (ZIP by default). The library stores channels sorted by name.
//!
//! All `unsafe` of the image layer lives in this module (`write.rs` writes, `read.rs` reads). Library errors come back as
//! [`ImageError::Exr`] with the failing call, the code's name and the library's message: the
//! detailed message its error handler gave (captured per thread), else
//! `exr_get_default_error_message`.
#![allow(unsafe_code)]

use crate::image_io::{atomic_write, ImageError};
use clustray_sys::openexr as ffi;
use std::cell::RefCell;
use std::ffi::{c_char, c_int, CStr, CString};
use std::path::Path;

mod read;
mod write;

pub use read::{exr_has_channel, read_exr, read_exr_rgba, RgbaImage};
pub use write::{write_exr, write_exr_with};

/// Pixel data of one layer. Slices are row-major, top row first, `width * height` long.
#[derive(Clone, Copy, Debug)]
pub enum ExrChannels<'a> {
    /// Three channels `R`, `G`, `B` (colour).
    Rgb(&'a [[f32; 3]]),
    /// Three channels `X`, `Y`, `Z` (normals, positions).
    Xyz(&'a [[f32; 3]]),
    /// One channel `Z` (depth).
    Z(&'a [f32]),
    /// One channel with the given suffix (e.g. `"A"`, `"Y"`).
    Single(&'a str, &'a [f32]),
}

/// One layer of an EXR file: a name (`""` for the default layer) and its channels.
#[derive(Clone, Copy, Debug)]
pub struct ExrLayer<'a> {
    /// Layer name; channel names are `NAME.SUFFIX`, or just `SUFFIX` when the name is empty.
    pub name: &'a str,
    /// The pixel data.
    pub channels: ExrChannels<'a>,
}

impl<'a> ExrLayer<'a> {
    /// An RGB layer (`name.R`, `name.G`, `name.B`; `R,G,B` for the empty name).
    pub fn rgb(name: &'a str, data: &'a [[f32; 3]]) -> Self {
        ExrLayer {
            name,
            channels: ExrChannels::Rgb(data),
        }
    }

    /// An XYZ layer (`name.X`, `name.Y`, `name.Z`), e.g. normals.
    pub fn xyz(name: &'a str, data: &'a [[f32; 3]]) -> Self {
        ExrLayer {
            name,
            channels: ExrChannels::Xyz(data),
        }
    }

    /// A single-channel `name.Z` layer, e.g. depth.
    pub fn z(name: &'a str, data: &'a [f32]) -> Self {
        ExrLayer {
            name,
            channels: ExrChannels::Z(data),
        }
    }
}

/// EXR compression methods.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExrCompression {
    /// No compression.
    None,
    /// Lossless deflate in blocks of 16 scanlines (the default).
    Zip,
    /// Lossless wavelet compression (good for noisy images).
    Piz,
    /// Any other method, by its code in the file (reading only; lossy codes are refused for
    /// writing).
    Other(u32),
}

impl ExrCompression {
    fn to_raw(self) -> ffi::exr_compression_t {
        match self {
            ExrCompression::None => ffi::exr_compression_t_EXR_COMPRESSION_NONE,
            ExrCompression::Zip => ffi::exr_compression_t_EXR_COMPRESSION_ZIP,
            ExrCompression::Piz => ffi::exr_compression_t_EXR_COMPRESSION_PIZ,
            ExrCompression::Other(c) => c,
        }
    }

    fn from_raw(c: ffi::exr_compression_t) -> Self {
        match c {
            ffi::exr_compression_t_EXR_COMPRESSION_NONE => ExrCompression::None,
            ffi::exr_compression_t_EXR_COMPRESSION_ZIP => ExrCompression::Zip,
            ffi::exr_compression_t_EXR_COMPRESSION_PIZ => ExrCompression::Piz,
            c => ExrCompression::Other(c),
        }
    }

    fn is_lossless(self) -> bool {
        matches!(
            self.to_raw(),
            ffi::exr_compression_t_EXR_COMPRESSION_NONE
                | ffi::exr_compression_t_EXR_COMPRESSION_RLE
                | ffi::exr_compression_t_EXR_COMPRESSION_ZIPS
                | ffi::exr_compression_t_EXR_COMPRESSION_ZIP
                | ffi::exr_compression_t_EXR_COMPRESSION_PIZ
        )
    }
}

/// One channel read from a file.
#[derive(Clone, Debug, PartialEq)]
pub struct ExrChannel {
    /// Full channel name, e.g. `R` or `direct.G`.
    pub name: String,
    /// `width * height` values, row-major, top row first, converted to f32.
    pub data: Vec<f32>,
}

/// An EXR image as read by [`read_exr`].
#[derive(Clone, Debug, PartialEq)]
pub struct ExrImage {
    /// Width of the data window.
    pub width: u32,
    /// Height of the data window.
    pub height: u32,
    /// Compression of the file.
    pub compression: ExrCompression,
    /// The channels in file order (sorted by name).
    pub channels: Vec<ExrChannel>,
}

impl ExrImage {
    /// The data of the channel called `name`, if present.
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.data.as_slice())
    }

    /// The channel names in file order.
    pub fn channel_names(&self) -> Vec<&str> {
        self.channels.iter().map(|c| c.name.as_str()).collect()
    }
}

// ---------------------------------------------------------------------------------------------
// Error plumbing

thread_local! {
    /// The last detailed message the library's error handler gave on this thread.
    static LAST_MESSAGE: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Error handler installed in every context: records the detailed message instead of the
/// library's default of printing it to stderr.
unsafe extern "C" fn record_error(
    _ctxt: ffi::exr_const_context_t,
    _code: ffi::exr_result_t,
    msg: *const c_char,
) {
    if msg.is_null() {
        return;
    }
    // SAFETY: the library passes a NUL-terminated message that stays valid for the duration
    // of this call; it is copied before returning.
    let text = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    // Never panic across the C boundary: ignore a TLS that is being torn down or borrowed.
    let _ = LAST_MESSAGE.try_with(|m| {
        if let Ok(mut slot) = m.try_borrow_mut() {
            *slot = Some(text);
        }
    });
}

fn take_last_message() -> Option<String> {
    LAST_MESSAGE
        .try_with(|m| m.try_borrow_mut().ok().and_then(|mut s| s.take()))
        .ok()
        .flatten()
}

/// Copies a static library string.
fn static_str(p: *const c_char) -> String {
    if p.is_null() {
        return String::from("unknown error");
    }
    // SAFETY: `exr_get_error_code_as_string` and `exr_get_default_error_message` return
    // pointers to NUL-terminated strings compiled into the library (never freed).
    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
}

/// Turns a library result into `Ok` or an [`ImageError::Exr`] naming `path` and `call`.
fn check(path: &Path, call: &'static str, rv: ffi::exr_result_t) -> Result<(), ImageError> {
    if rv == ffi::exr_error_code_t_EXR_ERR_SUCCESS as ffi::exr_result_t {
        return Ok(());
    }
    // SAFETY: both functions accept any code and return static strings.
    let (code_name, default) = unsafe {
        (
            static_str(ffi::exr_get_error_code_as_string(rv)),
            static_str(ffi::exr_get_default_error_message(rv)),
        )
    };
    Err(ImageError::Exr {
        path: path.to_path_buf(),
        call,
        code: rv,
        code_name,
        message: take_last_message().unwrap_or(default),
    })
}

fn initializer() -> ffi::exr_context_initializer_t {
    // Same values as the header's EXR_DEFAULT_CONTEXT_INITIALIZER, plus our error handler.
    ffi::exr_context_initializer_t {
        size: std::mem::size_of::<ffi::exr_context_initializer_t>(),
        error_handler_fn: Some(record_error),
        zip_level: -2,
        dwa_quality: -1.0,
        ..Default::default()
    }
}

fn path_cstring(path: &Path) -> Result<CString, ImageError> {
    #[cfg(unix)]
    let bytes = {
        use std::os::unix::ffi::OsStrExt;
        path.as_os_str().as_bytes().to_vec()
    };
    #[cfg(not(unix))]
    let bytes = path
        .to_str()
        .ok_or_else(|| ImageError::invalid(path, "path is not valid Unicode"))?
        .as_bytes()
        .to_vec();
    CString::new(bytes).map_err(|_| ImageError::invalid(path, "path contains a NUL byte"))
}

/// Owns an `exr_context_t`; `exr_finish` on drop.
struct Context {
    ctxt: ffi::exr_context_t,
}

impl Context {
    /// Finishes explicitly (for writing: flushes the chunk table) and reports the result.
    fn finish(mut self, path: &Path) -> Result<(), ImageError> {
        // SAFETY: `ctxt` was returned by exr_start_read/exr_start_write and is finished
        // exactly once (drop sees the pointer nulled below).
        let rv = unsafe { ffi::exr_finish(&mut self.ctxt) };
        self.ctxt = std::ptr::null_mut();
        check(path, "exr_finish", rv)
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        if !self.ctxt.is_null() {
            // SAFETY: as in `finish`; errors are irrelevant on this (error) path.
            unsafe {
                ffi::exr_finish(&mut self.ctxt);
            }
        }
    }
}

/// Owns an encode pipeline; destroyed (before its context) on drop.
///
/// The pipeline is boxed because it is self-referential: for few channels the library points
/// `channels` at an array inside the struct and compares the two addresses when destroying
/// it, so the struct must never move once initialised.
struct Encoder {
    ctxt: ffi::exr_context_t,
    pipe: Box<ffi::exr_encode_pipeline_t>,
    initialized: bool,
}

impl Drop for Encoder {
    fn drop(&mut self) {
        if self.initialized {
            // SAFETY: the pipeline was initialised on `ctxt`, which outlives this guard
            // (declared after the context, dropped before it).
            unsafe {
                ffi::exr_encoding_destroy(self.ctxt, &mut *self.pipe);
            }
        }
    }
}

/// Owns a decode pipeline; destroyed (before its context) on drop. Boxed for the same reason
/// as [`Encoder`].
struct Decoder {
    ctxt: ffi::exr_context_t,
    pipe: Box<ffi::exr_decode_pipeline_t>,
    initialized: bool,
}

impl Drop for Decoder {
    fn drop(&mut self) {
        if self.initialized {
            // SAFETY: as for `Encoder`.
            unsafe {
                ffi::exr_decoding_destroy(self.ctxt, &mut *self.pipe);
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Writing
