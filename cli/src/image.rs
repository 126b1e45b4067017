//! Image sizes and paths, and the one-channel images of `render-transmittance` (the encoders live in
//! `nonexp_render::image`).

use std::path::{Path, PathBuf};

use anyhow::Result;
use nonexp_render::image::{gray_exr_bytes_with, gray_png_bytes, Provenance};
use nonexp_render::scene::Framing;
use nonexp_simd::camera::Camera;

use crate::atomic;
use crate::error::UsageError;

fn usage(message: String) -> anyhow::Error {
    UsageError(message).into()
}

/// What an image says of its camera: the flags that give it back and, when the flags left the
/// view to the scene, the box that was framed.
pub fn provenance(camera: &Camera, framed: Option<Framing>, length: bool) -> Provenance {
    let framing = framed.map(|f| f.name().to_string());
    Provenance { camera: Some(camera.flags(length)), framing }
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
    provenance: &Provenance,
) -> Result<(PathBuf, PathBuf)> {
    let png_path = exr_path.with_extension("png");
    let exr = gray_exr_bytes_with(width, height, pixels, provenance).map_err(anyhow::Error::msg)?;
    atomic::write(exr_path, &exr)?;
    atomic::write(&png_path, &gray_png_bytes(width, height, pixels).map_err(anyhow::Error::msg)?)?;
    Ok((exr_path.to_path_buf(), png_path))
}

/// Stages a rendered image as `X.exr` and its preview `X.png`; returns the preview's path.
pub fn write_rgb(
    exr_path: &Path,
    image: &nonexp_render::image::Image,
    provenance: &Provenance,
) -> Result<PathBuf> {
    let png_path = exr_path.with_extension("png");
    atomic::write(exr_path, &image.exr_bytes_with(provenance).map_err(anyhow::Error::msg)?)?;
    atomic::write(&png_path, &image.png_bytes().map_err(anyhow::Error::msg)?)?;
    Ok(png_path)
}

/// Largest width or height accepted by --res.
pub const MAX_SIDE: u32 = 16384;

/// Parses `WxH` (also `W*H`, `WXH`).
pub fn parse_res(text: &str) -> Result<(u32, u32)> {
    let bad = || {
        usage(format!("error: --res {text:?}: expected WIDTHxHEIGHT with both in 1..={MAX_SIDE}, e.g. 400x250"))
    };
    let lower = text.trim().to_ascii_lowercase();
    let (w, h) = lower.split_once(['x', '*']).ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
        return Err(bad());
    }
    Ok((w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn res_parsing() {
        assert_eq!(parse_res("400x250").ok(), Some((400, 250)));
        assert_eq!(parse_res(" 3X2 ").ok(), Some((3, 2)));
        for bad in ["0x10", "10x0", "x10", "10", "axb", "20000x10", "-1x5"] {
            assert!(parse_res(bad).is_err(), "{bad}");
        }
    }
}
