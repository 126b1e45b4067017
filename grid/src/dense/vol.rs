//! Mitsuba 3 `.vol` grid files (the `gridvolume` plugin's binary format, shared with Mitsuba
//! 0.6), little-endian:
//!
//! | bytes | content |
//! | --- | --- |
//! | 0..3 | ASCII `V`, `O`, `L` |
//! | 3 | version, `3` |
//! | 4..8 | `i32` encoding, `1` = float32 (the only one Mitsuba 3 supports) |
//! | 8..20 | `i32` xres, yres, zres |
//! | 20..24 | `i32` channels (Mitsuba: 1, 3 or 6; we read 1 and 3 and write any) |
//! | 24..48 | `f32` bbox xmin, ymin, zmin, xmax, ymax, zmax |
//! | 48.. | `xres * yres * zres * channels` `f32`, `data[((z * yres + y) * xres + x) * channels + c]` |
//!
//! Mitsuba 3 places a grid volume in the unit cube mapped by the volume's `to_world` and ignores
//! the file's bbox unless the volume sets `use_grid_bbox = true`; we write the grid's placement
//! there and read it back as the placement on import.

use core::fmt;
use std::io::{self, BufWriter, Read, Write};
use std::path::Path;

use super::{count_rest, fill, read_values, DenseVolume, Placement, ShortRead};
use crate::atomic_file;
use crate::sparse::{SparseGrid, MAX_RESOLUTION};

/// Bytes before the data.
pub const HEADER_BYTES: u64 = 48;
/// The format version Mitsuba 3 reads.
pub const VERSION: u8 = 3;
/// Encoding code of float32 data.
pub const ENCODING_F32: i32 = 1;

/// Why a `.vol` file could not be read.
#[derive(Debug)]
#[non_exhaustive]
pub enum VolError {
    /// Reading failed.
    Io(io::Error),
    /// The file does not start with `VOL`.
    BadMagic,
    /// The file ends inside the 48-byte header.
    TruncatedHeader {
        /// Bytes the file holds.
        found: u64,
    },
    /// A version byte other than 3.
    Version(u8),
    /// An encoding other than float32.
    Encoding(i32),
    /// A channel count other than 1 or 3.
    Channels(i32),
    /// A resolution is not positive or above [`MAX_RESOLUTION`].
    Resolution([i32; 3]),
    /// The bounding box is not finite, empty, or not a cube.
    BBox {
        /// The box as stored: min x, y, z, then max x, y, z.
        bbox: [f32; 6],
        /// What is wrong with it, as text for the message.
        reason: &'static str,
    },
    /// The data is shorter than the resolution implies.
    TruncatedData {
        /// Bytes of data the resolution and channel count imply, 4 per value.
        expected: u64,
        /// Bytes of data the file holds after the header.
        found: u64,
    },
    /// Bytes follow the data.
    TrailingBytes {
        /// Bytes that follow the data.
        extra: u64,
    },
}

impl fmt::Display for VolError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            VolError::Io(e) => write!(f, "read failed: {e}"),
            VolError::BadMagic => write!(f, "not a Mitsuba .vol file (it does not start with \"VOL\")"),
            VolError::TruncatedHeader { found } => {
                write!(f, "truncated: expected a {HEADER_BYTES}-byte .vol header, file has {found} bytes")
            }
            VolError::Version(v) => write!(f, "unsupported .vol version {v} (this reader knows {VERSION})"),
            VolError::Encoding(e) => {
                write!(f, "unsupported .vol encoding {e}: only {ENCODING_F32} (float32) is supported, as in Mitsuba 3")
            }
            VolError::Channels(c) => write!(
                f,
                "the .vol file has {c} channels: 1 (sigma_t, gamma, grey albedo) or 3 (RGB albedo) are supported"
            ),
            VolError::Resolution([x, y, z]) => {
                write!(f, "resolution {x} x {y} x {z}: each must be in 1..={MAX_RESOLUTION}")
            }
            VolError::BBox { bbox, reason } => write!(
                f,
                "bounding box min ({}, {}, {}) max ({}, {}, {}) {reason}",
                bbox[0], bbox[1], bbox[2], bbox[3], bbox[4], bbox[5]
            ),
            VolError::TruncatedData { expected, found } => write!(
                f,
                "truncated: expected {expected} bytes of voxel data at offset {HEADER_BYTES}, file has {found} there"
            ),
            VolError::TrailingBytes { extra } => write!(f, "{extra} unexpected bytes after the voxel data"),
        }
    }
}

impl std::error::Error for VolError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            VolError::Io(e) => Some(e),
            _ => None,
        }
    }
}

/// The placement a bbox describes: origin at the min corner, voxel size = edge / resolution
/// on each axis. The box must be finite and non-empty, and its voxels cubes (the three sizes
/// equal up to f32 rounding of the corners).
fn placement(bbox: [f32; 6], res: [u32; 3]) -> Result<Placement, VolError> {
    let bad = |reason| Err(VolError::BBox { bbox, reason });
    if !bbox.iter().all(|v| v.is_finite()) {
        return bad("is not finite");
    }
    let [x0, y0, z0, x1, y1, z1] = bbox.map(f64::from);
    let edges = [x1 - x0, y1 - y0, z1 - z0];
    if !edges.iter().all(|&e| e > 0.0) {
        return bad("is empty (max must exceed min on every axis)");
    }
    let sizes = [0, 1, 2].map(|d| edges[d] / f64::from(res[d]));
    let largest = sizes.iter().fold(0.0f64, |a, &e| a.max(e));
    let smallest = sizes.iter().fold(f64::INFINITY, |a, &e| a.min(e));
    let magnitude = bbox.iter().fold(0.0f64, |a, &v| a.max(f64::from(v).abs()));
    // Rounding the corners to f32 moves each edge by at most one ulp of the largest coordinate.
    let smallest_res = f64::from(res.into_iter().min().unwrap_or(1));
    let tolerance = 1e-6 * largest + 4.0 * f64::from(f32::EPSILON) * magnitude / smallest_res;
    if largest - smallest > tolerance {
        return bad(
            "does not give cubic voxels: each edge divided by its resolution must be the same",
        );
    }
    let voxel_size = ((sizes[0] + sizes[1] + sizes[2]) / 3.0) as f32;
    if !(voxel_size.is_finite() && voxel_size > 0.0) {
        return bad("gives no positive f32 voxel size");
    }
    Ok(Placement { origin: [bbox[0], bbox[1], bbox[2]], voxel_size })
}

/// Reads a float32 `.vol` file of 1 or 3 channels and any resolution with cubic voxels; the
/// bbox becomes the placement. The values are not range-checked here.
pub fn read_vol(mut r: impl Read) -> Result<DenseVolume, VolError> {
    let mut head = [0u8; HEADER_BYTES as usize];
    let got = fill(&mut r, &mut head).map_err(VolError::Io)?;
    let magic = head.get(..got.min(3)).unwrap_or_default();
    if magic != &b"VOL"[..magic.len()] {
        return Err(VolError::BadMagic);
    }
    if got < head.len() {
        return Err(VolError::TruncatedHeader { found: got as u64 });
    }
    let word = |at: usize| -> [u8; 4] {
        head.get(at..at + 4).and_then(|s| s.try_into().ok()).unwrap_or_default()
    };
    let int = |at: usize| i32::from_le_bytes(word(at));
    let float = |at: usize| f32::from_le_bytes(word(at));
    let version = head.get(3).copied().unwrap_or(0);
    if version != VERSION {
        return Err(VolError::Version(version));
    }
    let encoding = int(4);
    if encoding != ENCODING_F32 {
        return Err(VolError::Encoding(encoding));
    }
    let res = [int(8), int(12), int(16)];
    let channels = int(20);
    if !matches!(channels, 1 | 3) {
        return Err(VolError::Channels(channels));
    }
    if !res.iter().all(|&v| v > 0 && v as u32 <= MAX_RESOLUTION) {
        return Err(VolError::Resolution(res));
    }
    let shape = res.map(|v| v as u32);
    let bbox = [float(24), float(28), float(32), float(36), float(40), float(44)];
    let placement = placement(bbox, shape)?;
    let count = shape.iter().map(|&v| u64::from(v)).product::<u64>() * channels as u64;
    let values = match read_values(&mut r, count, false) {
        Ok(v) => v,
        Err(ShortRead::Io(e)) => return Err(VolError::Io(e)),
        Err(ShortRead::Eof(found)) => {
            return Err(VolError::TruncatedData { expected: 4 * count, found })
        }
    };
    let extra = count_rest(&mut r).map_err(VolError::Io)?;
    if extra > 0 {
        return Err(VolError::TrailingBytes { extra });
    }
    Ok(DenseVolume { shape, channels: channels as u32, values, placement: Some(placement) })
}

/// The bbox of a grid's placement: `origin` to `origin + n * voxel_size` (rounded once to f32).
pub fn grid_bbox(grid: &SparseGrid) -> [f32; 6] {
    let o = grid.origin();
    let edge = f64::from(grid.resolution()) * f64::from(grid.voxel_size());
    let far = o.map(|c| (f64::from(c) + edge) as f32);
    [o[0], o[1], o[2], far[0], far[1], far[2]]
}

/// Writes the grid's `sigma_t` as a dense single-channel float32 `.vol` (zeros in empty voxels,
/// the bbox from the grid's placement). The data is streamed row by row.
pub fn write_vol(grid: &SparseGrid, w: impl Write) -> io::Result<()> {
    write_vol_channels(grid, w, |i, j, k| [grid.voxel(i, j, k).0])
}

/// Writes a dense float32 `.vol` of `C` channels over the grid's `n^3` voxels and placement
/// (Mitsuba 3 reads 1, 3 and 6 channels; 3 is RGB): voxel `(i, j, k)` holds `value(i, j, k)`.
/// The data is streamed row by row, x fastest, channels interleaved.
pub fn write_vol_channels<const C: usize>(
    grid: &SparseGrid,
    w: impl Write,
    value: impl Fn(u32, u32, u32) -> [f32; C],
) -> io::Result<()> {
    let mut out = BufWriter::with_capacity(1 << 16, w);
    let n = grid.resolution();
    out.write_all(b"VOL")?;
    out.write_all(&[VERSION])?;
    out.write_all(&ENCODING_F32.to_le_bytes())?;
    for _ in 0..3 {
        out.write_all(&(n as i32).to_le_bytes())?;
    }
    out.write_all(&(C as i32).to_le_bytes())?;
    for v in grid_bbox(grid) {
        out.write_all(&v.to_le_bytes())?;
    }
    let mut row = Vec::with_capacity(4 * C * n as usize);
    for k in 0..n {
        for j in 0..n {
            row.clear();
            for i in 0..n {
                for v in value(i, j, k) {
                    row.extend_from_slice(&v.to_le_bytes());
                }
            }
            out.write_all(&row)?;
        }
    }
    out.flush()
}

/// Writes [`write_vol`]'s output to `path` atomically (temporary file in the same directory,
/// then rename). The directory must exist.
pub fn save_vol(grid: &SparseGrid, path: impl AsRef<Path>) -> io::Result<()> {
    atomic_file::write_with(path.as_ref(), |w| write_vol(grid, w))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn bbox_to_placement() {
        let p = placement([0.0, 0.0, 0.0, 1.0, 1.0, 1.0], [64; 3]).unwrap();
        assert_eq!(p, Placement { origin: [0.0; 3], voxel_size: 1.0 / 64.0 });
        let p = placement([-2.0, 1.0, 3.0, 2.0, 5.0, 7.0], [8; 3]).unwrap();
        assert_eq!(p, Placement { origin: [-2.0, 1.0, 3.0], voxel_size: 0.5 });
        assert!(placement([0.0, 0.0, 0.0, 1.0, 1.0, 2.0], [4; 3]).is_err());
        // A box of 4 x 4 x 8 voxels of edge 1/4: not a cube, but cubic voxels.
        let p = placement([0.0, 0.0, 0.0, 1.0, 1.0, 2.0], [4, 4, 8]).unwrap();
        assert_eq!(p, Placement { origin: [0.0; 3], voxel_size: 0.25 });
        assert!(placement([0.0, 0.0, 0.0, 1.0, 1.0, 1.01], [4; 3]).is_err());
        assert!(placement([0.0, 0.0, 0.0, 0.0, 1.0, 1.0], [4; 3]).is_err());
        assert!(placement([1.0, 0.0, 0.0, 0.0, 1.0, 1.0], [4; 3]).is_err());
        assert!(placement([f32::NAN, 0.0, 0.0, 1.0, 1.0, 1.0], [4; 3]).is_err());
        // Far from the origin, the corners round to f32 and the edges differ by an ulp.
        let o = 1000.3f32;
        let far = (f64::from(o) + 0.7) as f32;
        assert!(placement([o, 0.0, 0.0, far, 0.7, 0.7], [7; 3]).is_ok());
    }
}
