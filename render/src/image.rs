//! Linear RGB images and their files: OpenEXR for the numbers, an sRGB PNG for the eye, and the
//! differences between two images that `nonexp compare` reports.
//!
//! EXR is what Mitsuba 3 writes and reads, so images move between the two without conversion;
//! the PNG is only a preview (clamped to [0, 1], sRGB transfer curve, no tone curve beyond
//! that, like Mitsuba's own `.png` output of an `hdrfilm`).

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use exr::meta::attribute::AttributeValue;
use exr::prelude as x;
use exr::prelude::{ReadChannels as _, ReadLayers as _, WritableImage as _};
use nonexp_grid::atomic_file;

/// A linear RGB image (the renderer's radiance, Mitsuba's `rgb` pixel format), row-major from
/// the top-left pixel.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Columns, in pixels.
    pub width: u32,
    /// Rows, in pixels.
    pub height: u32,
    /// `width * height` linear RGB values, row by row from the top-left pixel. The constructors
    /// and the renderer keep that length, and the EXR and PNG writers rely on it.
    pub pixels: Vec<[f32; 3]>,
}

/// The longest EXR file [`Image::load`] reads: [`MAX_EXR_SAMPLES`] f32 samples uncompressed,
/// with a mebibyte for the header and offset tables.
pub const MAX_IMAGE_BYTES: u64 = 4 * MAX_EXR_SAMPLES + (1 << 20);

/// The first four bytes of every OpenEXR file.
const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// Why an image could not be read or written.
#[derive(Debug)]
pub enum ImageError {
    /// The file could not be opened, read or written.
    Io {
        /// The file, as the caller named it.
        path: PathBuf,
        /// What the operating system said.
        source: io::Error,
    },
    /// The file is not an image this crate reads (not EXR, no R, G, B or Y channel, ...).
    Invalid {
        /// The file, as the caller named it.
        path: PathBuf,
        /// What is wrong with its contents, in words for the user.
        reason: String,
    },
}

impl fmt::Display for ImageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ImageError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            ImageError::Invalid { path, reason } => write!(f, "{}: {reason}", path.display()),
        }
    }
}

impl std::error::Error for ImageError {}

/// What a renderer says of an image in its EXR header (the text attribute `nonexpCamera`: the
/// camera flags, then `; framing: ` and the framed box when the flags left the view to it), so
/// that a comparison of two images can tell when their cameras differ and why: a grid that keeps
/// no scene bounds is framed by its voxels, not by its mesh. One attribute, because the EXR
/// writer orders several by hash, and the same image must give the same bytes.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Provenance {
    /// The camera as the command-line flags that give it back.
    pub camera: Option<String>,
    /// The box the default camera framed, when the flags left the view to it
    /// ([`Framing::name`](crate::scene::Framing::name)).
    pub framing: Option<String>,
}

/// The EXR header attribute of a [`Provenance`], and the separator of its two parts.
const CAMERA_ATTRIBUTE: &str = "nonexpCamera";
const FRAMING_SEPARATOR: &str = "; framing: ";

impl Provenance {
    fn attribute(&self) -> Option<(x::Text, AttributeValue)> {
        let mut value = self.camera.clone()?;
        if let Some(framing) = &self.framing {
            value.push_str(FRAMING_SEPARATOR);
            value.push_str(framing);
        }
        let text = x::Text::new_or_none(value)?;
        Some((x::Text::from(CAMERA_ATTRIBUTE), AttributeValue::Text(text)))
    }

    /// Why image `a` (of `self`) and image `b` (of `other`) are not views through the same
    /// camera, when both say which camera made them and the two differ.
    #[must_use]
    pub fn camera_difference(&self, a: &str, other: &Provenance, b: &str) -> Option<String> {
        let (ca, cb) = (self.camera.as_deref()?, other.camera.as_deref()?);
        if ca == cb {
            return None;
        }
        let mut why = format!(
            "{a} and {b} were rendered with different cameras ({a}: {ca}; {b}: {cb}), so their \
             difference is partly one of view"
        );
        let unbounded = crate::scene::Framing::OccupiedVoxels.name();
        for (name, p) in [(a, self), (b, other)] {
            if p.framing.as_deref() == Some(unbounded) {
                why.push_str(&format!(
                    ". {name} is of a grid that keeps no scene bounds: its default camera framed \
                     its occupied voxels, not its mesh; voxelize the mesh again (grids keep its \
                     bounds) or pass the other image's camera flags"
                ));
            }
        }
        Some(why)
    }

    fn of(attributes: &x::LayerAttributes) -> Provenance {
        let Some(AttributeValue::Text(t)) = attributes.other.get(&x::Text::from(CAMERA_ATTRIBUTE))
        else {
            return Provenance::default();
        };
        let text = t.to_string();
        match text.split_once(FRAMING_SEPARATOR) {
            Some((camera, framing)) => {
                Provenance { camera: Some(camera.into()), framing: Some(framing.into()) }
            }
            None => Provenance { camera: Some(text), framing: None },
        }
    }
}

/// How far apart two images of the same size are, over every pixel and channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Difference {
    /// Mean squared difference per channel value.
    pub mse: f64,
    /// `sqrt(mse)`: a typical difference, in the images' own units (linear radiance).
    pub rmse: f64,
    /// Largest absolute difference of one channel value.
    pub max_abs: f64,
    /// Channel values where either image is NaN or infinite; they count in none of the above.
    pub non_finite: u64,
}

impl Image {
    /// An image of one colour.
    #[must_use]
    pub fn filled(width: u32, height: u32, colour: [f32; 3]) -> Image {
        Image { width, height, pixels: vec![colour; width as usize * height as usize] }
    }

    /// The mean of each channel.
    #[must_use]
    pub fn mean(&self) -> [f64; 3] {
        let n = self.pixels.len().max(1) as f64;
        let mut sum = [0.0f64; 3];
        for p in &self.pixels {
            for (s, &c) in sum.iter_mut().zip(p) {
                *s += f64::from(c);
            }
        }
        sum.map(|s| s / n)
    }

    /// The difference to `other`; `None` when the sizes differ.
    #[must_use]
    pub fn difference(&self, other: &Image) -> Option<Difference> {
        if (self.width, self.height) != (other.width, other.height) {
            return None;
        }
        let (mut sum, mut max_abs, mut count, mut non_finite) = (0.0f64, 0.0f64, 0u64, 0u64);
        for (a, b) in self.pixels.iter().zip(&other.pixels) {
            for c in 0..3 {
                let (a, b) = (f64::from(a[c]), f64::from(b[c]));
                if !a.is_finite() || !b.is_finite() {
                    non_finite += 1;
                    continue;
                }
                let d = a - b;
                sum += d * d;
                max_abs = max_abs.max(d.abs());
                count += 1;
            }
        }
        let mse = if count == 0 { 0.0 } else { sum / count as f64 };
        Some(Difference { mse, rmse: mse.sqrt(), max_abs, non_finite })
    }

    /// The bytes of a linear RGB OpenEXR file: channels R, G, B as 32-bit floats, ZIP scanlines.
    pub fn exr_bytes(&self) -> Result<Vec<u8>, String> {
        self.exr_bytes_with(&Provenance::default())
    }

    /// [`Image::exr_bytes`] with `provenance` in the header.
    pub fn exr_bytes_with(&self, provenance: &Provenance) -> Result<Vec<u8>, String> {
        let channel = |c: usize| {
            x::AnyChannel::new(
                ["R", "G", "B"][c],
                x::FlatSamples::F32(self.pixels.iter().map(|p| p[c]).collect()),
            )
        };
        let channels = [channel(0), channel(1), channel(2)].into_iter();
        encode_exr(self.width, self.height, channels, provenance)
    }

    /// The bytes of the sRGB PNG preview: each channel clamped to [0, 1] (NaN to 0) and put
    /// through the sRGB transfer curve, 8 bits.
    pub fn png_bytes(&self) -> Result<Vec<u8>, String> {
        let rgb: Vec<u8> = self.pixels.iter().flat_map(|p| p.map(srgb8)).collect();
        rgb8_png_bytes(self.width, self.height, &rgb)
    }

    /// Writes `path` (an `.exr`) and its preview next to it (`.png`), each atomically, and
    /// returns the preview's path.
    pub fn save(&self, path: &Path) -> Result<PathBuf, ImageError> {
        let png_path = path.with_extension("png");
        let invalid = |reason| ImageError::Invalid { path: path.to_path_buf(), reason };
        let exr = self.exr_bytes().map_err(invalid)?;
        let png = self.png_bytes().map_err(invalid)?;
        write_file(path, &exr)?;
        write_file(&png_path, &png)?;
        Ok(png_path)
    }

    /// Reads an OpenEXR file: its R, G and B channels, or a single Y channel as grey (what
    /// `render-transmittance` writes). Any other channels (alpha, depth) are ignored.
    pub fn load(path: &Path) -> Result<Image, ImageError> {
        Image::load_with_channels(path).map(|(image, _)| image)
    }

    /// [`Image::load`], with the number of colour channels the file has (1 for Y, 3 for R, G,
    /// B), so that a caller comparing a grey image with a colour one can say so.
    pub fn load_with_channels(path: &Path) -> Result<(Image, usize), ImageError> {
        Image::load_with_provenance(path).map(|(image, channels, _)| (image, channels))
    }

    /// [`Image::load_with_channels`], with what the renderer said of the image.
    pub fn load_with_provenance(path: &Path) -> Result<(Image, usize, Provenance), ImageError> {
        let bytes = nonexp_grid::input_file::read_after_prefix(path, MAX_IMAGE_BYTES, 4, |head| {
            if head == EXR_MAGIC {
                Ok(())
            } else {
                Err("not an OpenEXR file (it does not start with the EXR magic number)".to_string())
            }
        })
        .map_err(|e| match e.into_io_error() {
            Ok(source) => ImageError::Io { path: path.to_path_buf(), source },
            Err(e) => {
                ImageError::Invalid { path: path.to_path_buf(), reason: e.problem.to_string() }
            }
        })?;
        Image::decode_exr(bytes)
            .map_err(|reason| ImageError::Invalid { path: path.to_path_buf(), reason })
    }

    /// [`Image::load`] of a file's bytes; the error says what is wrong with them. The header's
    /// sizes are checked against [`MAX_EXR_SAMPLES`] before anything is decoded, so a small
    /// file cannot claim gigabytes.
    pub fn from_exr_bytes(bytes: Vec<u8>) -> Result<Image, String> {
        Image::decode_exr(bytes).map(|(image, _, _)| image)
    }

    /// [`Image::from_exr_bytes`] with the file's number of colour channels and provenance.
    fn decode_exr(bytes: Vec<u8>) -> Result<(Image, usize, Provenance), String> {
        let meta = x::MetaData::read_from_buffered(io::Cursor::new(&bytes), false)
            .map_err(|e| format!("not a readable OpenEXR image ({e})"))?;
        let mut samples = 0u64;
        for header in meta.headers.iter() {
            let (w, h) = (header.layer_size.0 as u64, header.layer_size.1 as u64);
            let channels = header.channels.list.len() as u64;
            samples = samples.saturating_add(w.saturating_mul(h).saturating_mul(channels.max(3)));
        }
        if samples > MAX_EXR_SAMPLES {
            return Err(format!(
                "the header declares {samples} samples (pixels x channels), more than the {MAX_EXR_SAMPLES} this reader takes"
            ));
        }
        let image = x::read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .non_parallel()
            .from_buffered(io::Cursor::new(bytes))
            .map_err(|e| format!("not a readable OpenEXR image ({e})"))?;
        let layer = image.layer_data;
        let size = layer.size;
        let (width, height) = (
            u32::try_from(size.0).map_err(|_| "image too wide".to_string())?,
            u32::try_from(size.1).map_err(|_| "image too tall".to_string())?,
        );
        let find = |name: &str| {
            layer.channel_data.list.iter().find(|c| c.name.eq(name)).map(|c| &c.sample_data)
        };
        let values = |s: &x::FlatSamples| -> Vec<f32> {
            match s {
                x::FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
                x::FlatSamples::F32(v) => v.clone(),
                x::FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
            }
        };
        let (planes, channels): ([Vec<f32>; 3], usize) =
            match (find("R"), find("G"), find("B"), find("Y")) {
                (Some(r), Some(g), Some(b), _) => ([values(r), values(g), values(b)], 3),
                (_, _, _, Some(y)) => {
                    let y = values(y);
                    ([y.clone(), y.clone(), y], 1)
                }
                _ => {
                    let names: Vec<String> =
                        layer.channel_data.list.iter().map(|c| c.name.to_string()).collect();
                    return Err(format!(
                        "no R, G, B or Y channel (channels: {})",
                        names.join(", ")
                    ));
                }
            };
        let pixels = (0..size.0 * size.1).map(|i| [planes[0][i], planes[1][i], planes[2][i]]);
        let provenance = Provenance::of(&layer.attributes);
        Ok((Image { width, height, pixels: pixels.collect() }, channels, provenance))
    }
}

/// The most samples (pixels times channels, at least 3 per pixel) an OpenEXR file may declare:
/// 2^28, an RGB image of 9459x9459 (89 million pixels), about 3 GB decoded.
pub const MAX_EXR_SAMPLES: u64 = 1 << 28;

/// The bytes of a one-channel (`Y`) f32 OpenEXR image.
pub fn gray_exr_bytes(width: u32, height: u32, values: &[f32]) -> Result<Vec<u8>, String> {
    gray_exr_bytes_with(width, height, values, &Provenance::default())
}

/// [`gray_exr_bytes`] with `provenance` in the header.
pub fn gray_exr_bytes_with(
    width: u32,
    height: u32,
    values: &[f32],
    provenance: &Provenance,
) -> Result<Vec<u8>, String> {
    let channel = x::AnyChannel::new("Y", x::FlatSamples::F32(values.to_vec()));
    encode_exr(width, height, std::iter::once(channel), provenance)
}

/// The bytes of an 8-bit grey PNG of `values` through [`srgb8`].
pub fn gray_png_bytes(width: u32, height: u32, values: &[f32]) -> Result<Vec<u8>, String> {
    let gray: Vec<u8> = values.iter().map(|&v| srgb8(v)).collect();
    png_bytes(width, height, png::ColorType::Grayscale, &gray)
}

/// The bytes of an 8-bit RGB PNG of already encoded sRGB values, row-major, 3 per pixel.
pub fn rgb8_png_bytes(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>, String> {
    png_bytes(width, height, png::ColorType::Rgb, rgb)
}

/// The sRGB transfer curve of a linear value in [0, 1], to 8 bits (NaN to 0).
#[must_use]
pub fn srgb8(v: f32) -> u8 {
    let v = if v.is_nan() { 0.0 } else { f64::from(v).clamp(0.0, 1.0) };
    let e = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (e * 255.0).round().clamp(0.0, 255.0) as u8
}

/// Writes `bytes` to `path` atomically.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ImageError> {
    atomic_file::write_with(path, |w| w.write_all(bytes))
        .map_err(|source| ImageError::Io { path: path.to_path_buf(), source })
}

fn encode_exr(
    width: u32,
    height: u32,
    channels: impl Iterator<Item = x::AnyChannel<x::FlatSamples>>,
    provenance: &Provenance,
) -> Result<Vec<u8>, String> {
    let list: x::SmallVec<[x::AnyChannel<x::FlatSamples>; 4]> = channels.collect();
    let mut attributes = x::LayerAttributes::default();
    attributes.other.extend(provenance.attribute());
    let layer = x::Layer::new(
        (width as usize, height as usize),
        attributes,
        x::Encoding::SMALL_LOSSLESS,
        x::AnyChannels::sort(list),
    );
    let mut cursor = io::Cursor::new(Vec::new());
    x::Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_buffered(&mut cursor)
        .map_err(|e| format!("encoding EXR: {e}"))?;
    Ok(cursor.into_inner())
}

fn png_bytes(
    width: u32,
    height: u32,
    colour: png::ColorType,
    data: &[u8],
) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(colour);
        encoder.set_depth(png::BitDepth::Eight);
        encoder.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let err = |e: png::EncodingError| format!("encoding PNG: {e}");
        let mut writer = encoder.write_header().map_err(err)?;
        writer.write_image_data(data).map_err(err)?;
        writer.finish().map_err(err)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn provenance_reads_back_and_the_bytes_do_not_vary() {
        let image = Image::filled(3, 2, [0.25, 0.5, 1.0]);
        let camera = Some("--eye 1,2,3 --target 0,0,0 --up 0,1,0 --fov 24".to_string());
        for provenance in [
            Provenance::default(),
            Provenance { camera: camera.clone(), framing: None },
            Provenance { camera, framing: Some("mesh bounds".into()) },
        ] {
            let bytes = image.exr_bytes_with(&provenance).unwrap();
            // Encoded again (a new attribute map, a new hash order), the file is the same.
            assert_eq!(image.exr_bytes_with(&provenance.clone()).unwrap(), bytes);
            let (back, channels, read) = Image::decode_exr(bytes).unwrap();
            assert_eq!((back, channels, read), (image.clone(), 3, provenance.clone()));
            let grey = gray_exr_bytes_with(3, 2, &[0.5; 6], &provenance).unwrap();
            assert_eq!(Image::decode_exr(grey).unwrap().2, provenance);
        }
    }

    #[test]
    fn camera_differences_are_named_with_their_cause() {
        let camera = |eye: &str| Some(format!("--eye {eye} --target 0,0,0"));
        let mesh = Provenance { camera: camera("1,2,3"), framing: Some("mesh bounds".into()) };
        let unbounded = crate::scene::Framing::OccupiedVoxels.name().to_string();
        let grid = Provenance { camera: camera("2,2,3"), framing: Some(unbounded) };
        let why = mesh.camera_difference("m.exr", &grid, "g.exr").unwrap();
        assert!(why.contains("--eye 1,2,3") && why.contains("--eye 2,2,3"), "{why}");
        assert!(why.contains("g.exr is of a grid that keeps no scene bounds"), "{why}");
        assert!(!why.contains("m.exr is of a grid"), "{why}");
        let same = Provenance { camera: camera("1,2,3"), framing: None };
        assert_eq!(mesh.camera_difference("a", &same, "b"), None);
        assert_eq!(mesh.camera_difference("a", &Provenance::default(), "b"), None);
    }

    #[test]
    fn srgb_ends_and_middle() {
        assert_eq!(srgb8(1.0), 255);
        assert_eq!(srgb8(0.0), 0);
        assert_eq!(srgb8(f32::NAN), 0);
        // 1.055 * 0.5^(1/2.4) - 0.055 = 0.7354 -> 187.5 -> 188.
        assert_eq!(srgb8(0.5), 188);
    }

    #[test]
    fn exr_round_trips_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.exr");
        let pixels = vec![[0.0, 1.5, -2.0], [f32::MIN_POSITIVE, 1e30, 0.25]];
        let image = Image { width: 2, height: 1, pixels };
        let png = image.save(&path).unwrap();
        assert_eq!(png, dir.path().join("a.png"));
        assert_eq!(&std::fs::read(&png).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(Image::load(&path).unwrap(), image);
    }

    #[test]
    fn gray_exr_reads_as_grey() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("y.exr");
        write_file(&path, &gray_exr_bytes(1, 2, &[0.5, 2.0]).unwrap()).unwrap();
        let image = Image::load(&path).unwrap();
        assert_eq!(image.pixels, vec![[0.5; 3], [2.0; 3]]);
    }

    #[test]
    fn not_an_exr_is_invalid() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b.exr");
        std::fs::write(&path, b"P3 not an exr").unwrap();
        assert!(matches!(Image::load(&path), Err(ImageError::Invalid { .. })));
        let missing = dir.path().join("none.exr");
        assert!(matches!(Image::load(&missing), Err(ImageError::Io { .. })));
    }

    #[test]
    fn difference_by_hand() {
        let a = Image { width: 2, height: 1, pixels: vec![[0.0; 3], [1.0, 2.0, 3.0]] };
        let b = Image { width: 2, height: 1, pixels: vec![[0.5, 0.0, 0.0], [1.0, 2.0, f32::NAN]] };
        let d = a.difference(&b).unwrap();
        // Five finite pairs: squared differences 0.25, 0, 0, 0, 0.
        assert_eq!(d.non_finite, 1);
        assert!((d.mse - 0.05).abs() < 1e-15);
        assert!((d.max_abs - 0.5).abs() < 1e-15);
        assert!(a.difference(&Image::filled(1, 1, [0.0; 3])).is_none());
    }
}
