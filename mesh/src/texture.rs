//! Diffuse-colour textures: PNG and JPEG images decoded to linear RGB and sampled as Mitsuba 3's
//! `bitmap` texture samples them by default (bilinear filtering, wrap mode `repeat`).
//!
//! 8-bit colour images are sRGB-encoded by convention (glTF requires it of base colour
//! textures; Mitsuba's `bitmap` assumes it of 8-bit images): they are decoded with the exact sRGB
//! transfer function, so that a texture averages to the reflectance the renderer sees. 16-bit
//! images are taken as linear, as Mitsuba takes them.

use std::path::Path;

use crate::error::{Error, Result};

/// A decoded image: linear RGB reflectance in `[0, 1]`, row 0 at the top of the image.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: u32,
    height: u32,
    texels: Vec<[f32; 3]>,
}

/// The exact sRGB electro-optical transfer function (IEC 61966-2-1): an encoded value in
/// `[0, 1]` to linear.
#[must_use]
pub fn srgb_to_linear(encoded: f32) -> f32 {
    if encoded <= 0.04045 {
        encoded / 12.92
    } else {
        ((encoded + 0.055) / 1.055).powf(2.4)
    }
}

/// The sRGB decoding of each of the 256 8-bit values, computed once per image.
fn srgb_table() -> [f32; 256] {
    core::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0))
}

impl Texture {
    /// A texture from linear texels, row by row from the top; `None` unless there are
    /// `width * height > 0` of them.
    #[must_use]
    pub fn from_linear(width: u32, height: u32, texels: Vec<[f32; 3]>) -> Option<Texture> {
        let count = u64::from(width) * u64::from(height);
        (count > 0 && texels.len() as u64 == count).then_some(Texture { width, height, texels })
    }

    /// Decodes a PNG or JPEG image (`what` names it in errors: the file and its role). Images
    /// over `max_pixels` are refused before they are decoded.
    pub fn decode(bytes: &[u8], what: &str, max_pixels: u64) -> Result<Texture> {
        let bad = |why: String| Error::Input(format!("{what}: {why}"));
        let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| bad(format!("cannot be read ({e})")))?;
        let format = reader.format().ok_or_else(|| bad("is not a PNG or JPEG image".into()))?;
        let mut decoder = reader.into_decoder().map_err(|e| bad(format!("{format:?}: {e}")))?;
        let (width, height) = image::ImageDecoder::dimensions(&decoder);
        let pixels = u64::from(width) * u64::from(height);
        if pixels > max_pixels {
            return Err(bad(format!(
                "{width}x{height} pixels, over the limit of {max_pixels} pixels for a texture"
            )));
        }
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(pixels.saturating_mul(16));
        image::ImageDecoder::set_limits(&mut decoder, limits)
            .map_err(|e| bad(format!("{format:?}: {e}")))?;
        let decoded = image::DynamicImage::from_decoder(decoder)
            .map_err(|e| bad(format!("{format:?}: {e}")))?;
        Texture::from_image(&decoded).ok_or_else(|| bad("has no pixels".into()))
    }

    /// Linear RGB of a decoded image: 8-bit colour through the sRGB curve, 16-bit and float as
    /// linear; alpha is dropped (a diffuse model has no cut-outs).
    fn from_image(image: &image::DynamicImage) -> Option<Texture> {
        use image::DynamicImage as D;
        let (width, height) = (image.width(), image.height());
        let texels = match image {
            D::ImageLuma8(_) | D::ImageLumaA8(_) | D::ImageRgb8(_) | D::ImageRgba8(_) => {
                let table = srgb_table();
                image
                    .to_rgb8()
                    .pixels()
                    .map(|p| p.0.map(|c| table.get(usize::from(c)).copied().unwrap_or(0.0)))
                    .collect()
            }
            _ => image.to_rgb32f().pixels().map(|p| p.0.map(|c| c.clamp(0.0, 1.0))).collect(),
        };
        Texture::from_linear(width, height, texels)
    }

    /// Reads and decodes the image at `path` under the bounds of [`super::limits`].
    pub fn load(path: &Path, role: &str) -> Result<Texture> {
        let what = format!("{role} {}", path.display());
        let bytes = super::read_input(path, super::limits::TEXTURE_BYTES, role)?;
        Texture::decode(&bytes, &what, super::limits::TEXTURE_PIXELS)
    }

    /// Width and height in pixels.
    #[must_use]
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The texel at column `x`, row `y`, both wrapped (wrap mode `repeat`).
    fn texel(&self, x: i64, y: i64) -> [f32; 3] {
        let (w, h) = (i64::from(self.width), i64::from(self.height));
        let index = y.rem_euclid(h) * w + x.rem_euclid(w);
        self.texels.get(index as usize).copied().unwrap_or([0.0; 3])
    }

    /// Bilinear sample at image coordinates `(s, t)` in `[0, 1)` over the image (`s` to the
    /// right, `t` down from the top row), texel centres at half-integers as in Mitsuba's
    /// `bitmap`; coordinates outside repeat the image.
    #[must_use]
    pub fn sample(&self, s: f32, t: f32) -> [f32; 3] {
        if !(s.is_finite() && t.is_finite()) {
            return self.texel(0, 0);
        }
        let x = f64::from(s) * f64::from(self.width) - 0.5;
        let y = f64::from(t) * f64::from(self.height) - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let lerp = |a: [f32; 3], b: [f32; 3], f: f32| -> [f32; 3] {
            core::array::from_fn(|i| a[i] + (b[i] - a[i]) * f)
        };
        let top = lerp(self.texel(x0, y0), self.texel(x0 + 1, y0), fx);
        let bottom = lerp(self.texel(x0, y0 + 1), self.texel(x0 + 1, y0 + 1), fx);
        lerp(top, bottom, fy)
    }

    /// The mean of all texels: a triangle's colour where no point on it is known.
    #[must_use]
    pub fn mean(&self) -> [f32; 3] {
        let mut sum = [0.0f64; 3];
        for t in &self.texels {
            for (s, c) in sum.iter_mut().zip(t) {
                *s += f64::from(*c);
            }
        }
        sum.map(|s| (s / self.texels.len().max(1) as f64) as f32)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The sRGB curve against its closed form at points worked by hand: 0 and 1 are fixed, the
    /// linear segment is `c / 12.92`, and mid-grey 0.5 decodes to `(0.555 / 1.055)^2.4`.
    #[test]
    fn srgb_decoding_matches_its_closed_form() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-7);
        assert!((srgb_to_linear(0.04) - 0.04 / 12.92).abs() < 1e-9);
        // (0.555 / 1.055)^2.4 = exp(2.4 ln 0.526066...) = 0.214041...
        assert!((srgb_to_linear(0.5) - 0.214_041_14).abs() < 1e-6, "{}", srgb_to_linear(0.5));
        // The two pieces meet at 0.04045 to within 1e-7 (continuity of the standard's curve).
        let below = 0.04045f32 / 12.92;
        let above = ((0.04045f32 + 0.055) / 1.055).powf(2.4);
        assert!((below - above).abs() < 1e-7);
    }

    fn two_by_one() -> Texture {
        Texture::from_linear(2, 1, vec![[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).unwrap()
    }

    /// At texel centres the sample is the texel; halfway between two it is their mean; at the
    /// image's edge it blends with the texel wrapped round from the other side.
    #[test]
    fn bilinear_sampling_wraps_round() {
        let t = two_by_one();
        assert_eq!(t.sample(0.25, 0.5), [1.0, 0.0, 0.0]);
        assert_eq!(t.sample(0.75, 0.5), [0.0, 0.0, 1.0]);
        assert_eq!(t.sample(0.5, 0.5), [0.5, 0.0, 0.5]);
        assert_eq!(t.sample(0.0, 0.5), [0.5, 0.0, 0.5], "left edge blends with the right texel");
        assert_eq!(t.sample(1.25, -3.0), [1.0, 0.0, 0.0], "repeats in both directions");
        assert_eq!(t.mean(), [0.5, 0.0, 0.5]);
    }

    /// A PNG written by the `png` crate decodes through the sRGB curve, row 0 at the top.
    #[test]
    fn eight_bit_png_decodes_through_the_srgb_curve() {
        let mut bytes = Vec::new();
        {
            let mut encoder = png::Encoder::new(&mut bytes, 1, 2);
            encoder.set_color(png::ColorType::Rgb);
            let mut writer = encoder.write_header().unwrap();
            writer.write_image_data(&[255, 128, 0, 0, 0, 255]).unwrap();
        }
        let t = Texture::decode(&bytes, "test", 100).unwrap();
        assert_eq!(t.size(), (1, 2));
        let top = t.sample(0.5, 0.25);
        assert!((top[1] - srgb_to_linear(128.0 / 255.0)).abs() < 1e-6 && top[0] == 1.0);
        assert_eq!(t.sample(0.5, 0.75), [0.0, 0.0, 1.0]);
        let e = Texture::decode(&bytes, "big.png", 1).unwrap_err().to_string();
        assert!(e.contains("big.png: 1x2 pixels, over the limit of 1 pixels"), "{e}");
        let e = Texture::decode(b"not an image", "junk.png", 100).unwrap_err().to_string();
        assert!(e.starts_with("junk.png: is not a PNG or JPEG"), "{e}");
    }
}
