//! The precision channels are stored at: `f32`, or compact codes that cut the bytes a marcher
//! reads per voxel from 4 to 1 or 2.
//!
//! | channel | [`Storage::F32`] | [`Storage::Compact`] | [`Storage::Compact8`] |
//! | --- | --- | --- | --- |
//! | `sigma_t` | `f32` | half float (relative error at most `2^-11`) | half float |
//! | `gamma`, albedo | `f32` | 8 bits over `[0, 1]` (`q / 255`, error at most `1/510`) | 8 bits |
//! | SGGX entries | `f32` | 16 bits over the channel's `[min, max]` | 8 bits over `[min, max]` |
//!
//! Channels stored once stay so. Conversions start from the values as they are (an already
//! compact channel is decoded first), so converting twice to the same storage changes nothing
//! further, and [`Storage::F32`] gives the decoded values at full precision.

use core::fmt;
use core::str::FromStr;

use crate::sparse::{ChannelData, ChannelKind, GridError, SparseGrid};

/// How per-voxel channels are stored (see the module table).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Storage {
    /// Every channel at `f32`.
    #[default]
    F32,
    /// `sigma_t` as half floats, `gamma` and albedo as 8-bit codes, SGGX entries as 16-bit codes.
    Compact,
    /// As [`Storage::Compact`], with 8-bit SGGX entries.
    Compact8,
}

impl Storage {
    /// The names [`Storage::from_str`] accepts, in declaration order.
    pub const NAMES: [&'static str; 3] = ["f32", "compact", "compact8"];
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Storage::F32 => "f32",
            Storage::Compact => "compact",
            Storage::Compact8 => "compact8",
        }
    }
}

impl fmt::Display for Storage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Storage {
    type Err = String;
    fn from_str(s: &str) -> Result<Storage, String> {
        match s {
            "f32" => Ok(Storage::F32),
            "compact" => Ok(Storage::Compact),
            "compact8" => Ok(Storage::Compact8),
            _ => Err(format!("unknown storage {s:?} (expected f32, compact or compact8)")),
        }
    }
}

/// Largest finite half float.
const HALF_MAX: f32 = 65504.0;
/// Smallest positive half float (a subnormal, `2^-24`): what a positive `sigma_t` too small for
/// a half becomes, so that an occupied voxel stays occupied.
const HALF_MIN_POSITIVE: u16 = 1;

/// The half float nearest to `v` (ties to even), as bits.
#[must_use]
pub fn f32_to_f16(v: f32) -> u16 {
    half::f16::from_f32(v).to_bits()
}

/// The 8-bit code nearest to `v` in `[lo, hi]` (0 when `hi == lo`).
#[must_use]
pub fn quantise8(v: f32, lo: f32, hi: f32) -> u8 {
    quantise(v, lo, hi, 255.0) as u8
}

/// The 16-bit code nearest to `v` in `[lo, hi]` (0 when `hi == lo`).
#[must_use]
pub fn quantise16(v: f32, lo: f32, hi: f32) -> u16 {
    quantise(v, lo, hi, 65535.0) as u16
}

fn quantise(v: f32, lo: f32, hi: f32, top: f32) -> f32 {
    let span = hi - lo;
    if span > 0.0 {
        ((v - lo) / span * top).round().clamp(0.0, top)
    } else {
        0.0
    }
}

/// `[min, max]` of `values`, or `[0, 0]` for none.
fn range(values: &[f32]) -> (f32, f32) {
    let lo = values.iter().copied().fold(f32::INFINITY, f32::min);
    let hi = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if lo <= hi {
        (lo, hi)
    } else {
        (0.0, 0.0)
    }
}

fn unorm8_of(values: &[f32], lo: f32, hi: f32) -> ChannelData {
    ChannelData::Unorm8 { values: values.iter().map(|&v| quantise8(v, lo, hi)).collect(), lo, hi }
}

fn unorm16_of(values: &[f32], lo: f32, hi: f32) -> ChannelData {
    ChannelData::Unorm16 { values: values.iter().map(|&v| quantise16(v, lo, hi)).collect(), lo, hi }
}

fn half_of(kind: ChannelKind, values: &[f32]) -> Result<ChannelData, GridError> {
    let mut out = Vec::with_capacity(values.len());
    for (index, &v) in values.iter().enumerate() {
        if v.is_nan() || v.abs() > HALF_MAX {
            return Err(GridError::Value { channel: kind.name(), index, value: v });
        }
        let bits = f32_to_f16(v);
        out.push(if bits == 0 && v > 0.0 { HALF_MIN_POSITIVE } else { bits });
    }
    Ok(ChannelData::Half(out))
}

impl SparseGrid {
    /// The grid with its per-voxel channels stored as `storage` says (see the module table);
    /// constant channels stay constant. Fails if a value cannot be represented (a `sigma_t`
    /// above the largest half float, 65504).
    pub fn with_storage(self, storage: Storage) -> Result<SparseGrid, GridError> {
        self.map_channels(|kind, data| convert(kind, data, storage))
    }
}

/// Channel `data` of `kind` stored as `storage` says.
fn convert(
    kind: ChannelKind,
    data: &ChannelData,
    storage: Storage,
) -> Result<ChannelData, GridError> {
    if !data.is_per_voxel() {
        return Ok(data.clone());
    }
    let values = data.to_f32();
    Ok(match (storage, kind) {
        (Storage::F32, _) => ChannelData::PerVoxel(values),
        (_, ChannelKind::SigmaT) => half_of(kind, &values)?,
        (
            _,
            ChannelKind::Gamma | ChannelKind::AlbedoR | ChannelKind::AlbedoG | ChannelKind::AlbedoB,
        ) => {
            let (lo, hi) = range(&values);
            unorm8_of(&values, lo.min(0.0), hi.max(1.0))
        }
        (Storage::Compact, _) => {
            let (lo, hi) = range(&values);
            unorm16_of(&values, lo, hi)
        }
        (Storage::Compact8, _) => {
            let (lo, hi) = range(&values);
            unorm8_of(&values, lo, hi)
        }
    })
}
