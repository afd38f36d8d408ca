//! Writing the render's files.

use super::CliError;
use clustray::render::Film;
use std::path::Path;

/// Writes the beauty PNG (and the EXR when asked).
pub fn write_outputs(film: &Film, png: &Path, exr: Option<&Path>) -> Result<(), CliError> {
    let beauty = film.beauty_mean();
    let rgb: Vec<[f32; 3]> = beauty.iter().map(|v| v.to_array()).collect();
    write_png_tmp(png, film.width, film.height, &rgb)?;
    if let Some(e) = exr {
        return Err(CliError::failed(format!(
            "{}: EXR output not available yet",
            e.display()
        )));
    }
    Ok(())
}

fn write_png_tmp(path: &Path, w: u32, h: u32, rgb: &[[f32; 3]]) -> Result<(), CliError> {
    let enc = |x: f32| -> u8 {
        let x = x.clamp(0.0, 1.0);
        let s = if x <= 0.0031308 {
            12.92 * x
        } else {
            1.055 * x.powf(1.0 / 2.4) - 0.055
        };
        (s * 255.0 + 0.5) as u8
    };
    let buf: Vec<u8> = rgb.iter().flat_map(|p| p.map(enc)).collect();
    let img =
        image::RgbImage::from_raw(w, h, buf).ok_or_else(|| CliError::failed("bad image size"))?;
    let tmp = path.with_extension("png.tmp");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| CliError::failed(format!("{}: {e}", path.display())))?;
    std::fs::rename(&tmp, path).map_err(|e| CliError::failed(format!("{}: {e}", path.display())))
}
