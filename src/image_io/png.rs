//! sRGB PNG output.

use super::{atomic_write, ImageError};
use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};
use std::io::{BufWriter, Write};
use std::path::Path;

/// Encodes one linear value with the sRGB transfer function (IEC 61966-2-1), no tone
/// mapping: values are clamped to [0, 1] (NaN gives 0), encoded, and rounded to the nearest
/// 8-bit code. `srgb_encode(0.5) == 188`.
pub fn srgb_encode(linear: f32) -> u8 {
    let l = if linear.is_nan() {
        0.0
    } else {
        f64::from(linear).clamp(0.0, 1.0)
    };
    let v = if l <= 0.003_130_8 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    // v lies in [0, 1]; the cast saturates in any case.
    (v * 255.0 + 0.5) as u8
}

/// Writes a linear-RGB image as an 8-bit sRGB PNG (row-major, top row first), atomically
/// (see [`atomic_write`]).
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    rgb_linear: &[[f32; 3]],
) -> Result<(), ImageError> {
    let expected = (width as u64) * (height as u64);
    if width == 0 || height == 0 {
        return Err(ImageError::invalid(
            path,
            format!("image size {width}x{height} is empty"),
        ));
    }
    if rgb_linear.len() as u64 != expected {
        return Err(ImageError::invalid(
            path,
            format!(
                "{} pixels given for a {width}x{height} image ({expected} expected)",
                rgb_linear.len()
            ),
        ));
    }
    let bytes: Vec<u8> = rgb_linear.iter().flat_map(|p| p.map(srgb_encode)).collect();
    atomic_write(path, |tmp| {
        let file = std::fs::File::create(tmp)
            .map_err(|e| ImageError::io(path, format!("creating {}", tmp.display()), e))?;
        let mut w = BufWriter::new(file);
        PngEncoder::new(&mut w)
            .write_image(&bytes, width, height, ExtendedColorType::Rgb8)
            .map_err(|e| ImageError::Png {
                path: path.to_path_buf(),
                message: e.to_string(),
            })?;
        w.flush()
            .map_err(|e| ImageError::io(path, format!("writing {}", tmp.display()), e))
    })
}
