//! Image files: one-channel f32 OpenEXR and its 8-bit sRGB PNG preview, written atomically.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use exr::prelude::*;

use crate::atomic;
use crate::error::UsageError;

fn usage(message: String) -> anyhow::Error {
    UsageError(message).into()
}

/// The EXR bytes of a one-channel (`Y`) f32 image.
pub fn exr_bytes(width: u32, height: u32, pixels: &[f32]) -> Result<Vec<u8>> {
    let channel = AnyChannel::new("Y", FlatSamples::F32(pixels.to_vec()));
    let mut list = SmallVec::new();
    list.push(channel);
    let layer = Layer::new(
        (width as usize, height as usize),
        LayerAttributes::named("transmittance"),
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(list),
    );
    let image = Image::from_layer(layer);
    let mut cursor = std::io::Cursor::new(Vec::new());
    image
        .write()
        .non_parallel()
        .to_buffered(&mut cursor)
        .map_err(|e| anyhow::anyhow!("encoding EXR: {e}"))?;
    Ok(cursor.into_inner())
}

/// sRGB transfer curve of a value in [0, 1] to 8 bits (NaN to 0).
pub fn srgb8(t: f32) -> u8 {
    let v = if t.is_nan() { 0.0 } else { f64::from(t).clamp(0.0, 1.0) };
    let e = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (e * 255.0).round().clamp(0.0, 255.0) as u8
}

/// The PNG bytes of the 8-bit grayscale preview.
pub fn png_bytes(width: u32, height: u32, pixels: &[f32]) -> Result<Vec<u8>> {
    let gray: Vec<u8> = pixels.iter().map(|&t| srgb8(t)).collect();
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Grayscale);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut writer = encoder.write_header().context("encoding PNG")?;
        writer.write_image_data(&gray).context("encoding PNG")?;
        writer.finish().context("encoding PNG")?;
    }
    Ok(out)
}

/// Checks that `path` ends in `.exr` and is not a directory.
pub fn check_exr_path(path: &Path) -> Result<()> {
    let is_exr =
        path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    if !is_exr {
        return Err(usage(format!(
            "error: -o {}: the output file must end in .exr",
            path.display()
        )));
    }
    if path.is_dir() {
        return Err(usage(format!("error: -o {}: is a directory", path.display())));
    }
    Ok(())
}

/// Writes `T.exr` and `T.png` atomically; returns both paths.
pub fn write_images(
    exr_path: &Path,
    width: u32,
    height: u32,
    pixels: &[f32],
) -> Result<(PathBuf, PathBuf)> {
    let png_path = exr_path.with_extension("png");
    atomic::write(exr_path, &exr_bytes(width, height, pixels)?)?;
    atomic::write(&png_path, &png_bytes(width, height, pixels)?)?;
    Ok((exr_path.to_path_buf(), png_path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_ends() {
        assert_eq!(srgb8(1.0), 255);
        assert_eq!(srgb8(0.0), 0);
        assert_eq!(srgb8(f32::NAN), 0);
        assert_eq!(srgb8(0.5), 188);
    }
}
