//! The value arrays of OpenVDB nodes (`io::readCompressedValues`): per node, a flag byte that
//! says how inactive values were stored, at most two inactive values and a selection mask,
//! then the values themselves, possibly only the active ones, as half or full floats, raw,
//! zlib or Blosc compressed.

use super::stream::Stream;
use super::{blosc, VdbError};

/// `COMPRESS_ZIP`, `COMPRESS_ACTIVE_MASK`, `COMPRESS_BLOSC` of `io/Compression.h`.
pub(crate) const COMPRESS_ZIP: u32 = 0x1;
pub(crate) const COMPRESS_ACTIVE_MASK: u32 = 0x2;
pub(crate) const COMPRESS_BLOSC: u32 = 0x4;

/// How a grid's values are stored: the value type, half-float saving, and the compression.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Encoding {
    /// 4 for `float`, 8 for `double`.
    pub(crate) value_bytes: usize,
    /// Saved as half floats (`_HalfFloat` grids): node values, not tiles of the root.
    pub(crate) half: bool,
    pub(crate) compression: u32,
    /// The tree's background value, which stands in for inactive values the file leaves out.
    pub(crate) background: f64,
}

impl Encoding {
    /// One full-precision value (root tiles, inactive values, the background).
    pub(crate) fn value(&self, s: &mut Stream, what: &str) -> Result<f64, VdbError> {
        Ok(match self.value_bytes {
            8 => s.f64(what)?,
            _ => f64::from(f32::from_le_bytes(s.array(what)?)),
        })
    }
}

// The flag byte before each node's values (`io/Compression.h`).
const NO_MASK_OR_INACTIVE_VALS: u8 = 0;
// 1, NO_MASK_AND_MINUS_BG: inactive values are minus the background (the default case below).
const NO_MASK_AND_ONE_INACTIVE_VAL: u8 = 2;
const MASK_AND_NO_INACTIVE_VALS: u8 = 3;
const MASK_AND_ONE_INACTIVE_VAL: u8 = 4;
const MASK_AND_TWO_INACTIVE_VALS: u8 = 5;
const NO_MASK_AND_ALL_VALS: u8 = 6;

/// Reads the `count` values of a node whose active bits are `active` (`count` bits), and
/// returns all of them, inactive ones restored as OpenVDB restores them.
pub(crate) fn read_node_values(
    s: &mut Stream,
    enc: &Encoding,
    active: &[u64],
    count: usize,
    node: &str,
) -> Result<Vec<f64>, VdbError> {
    let flag = s.u8(node)?;
    if flag > NO_MASK_AND_ALL_VALS {
        return Err(VdbError::new(format!(
            "{node}: value flag {flag} at byte {} is not one OpenVDB writes (0 to 6)",
            s.pos() - 1
        )));
    }
    let background = enc.background;
    let mut inactive1 = background;
    let mut inactive0 = if flag == NO_MASK_OR_INACTIVE_VALS { background } else { -background };
    if matches!(
        flag,
        NO_MASK_AND_ONE_INACTIVE_VAL | MASK_AND_ONE_INACTIVE_VAL | MASK_AND_TWO_INACTIVE_VALS
    ) {
        inactive0 = enc.value(s, node)?;
        if flag == MASK_AND_TWO_INACTIVE_VALS {
            inactive1 = enc.value(s, node)?;
        }
    }
    let selection = if matches!(
        flag,
        MASK_AND_NO_INACTIVE_VALS | MASK_AND_ONE_INACTIVE_VAL | MASK_AND_TWO_INACTIVE_VALS
    ) {
        Some(s.mask(count / 64, node)?)
    } else {
        None
    };
    let bit = |mask: &[u64], i: usize| mask.get(i / 64).is_some_and(|w| w >> (i % 64) & 1 == 1);
    let active_only = enc.compression & COMPRESS_ACTIVE_MASK != 0 && flag != NO_MASK_AND_ALL_VALS;
    let stored =
        if active_only { active.iter().map(|w| w.count_ones() as usize).sum() } else { count };
    let element = if enc.half { 2 } else { enc.value_bytes };
    // OpenVDB's half reader returns before the buffer when there is nothing to read, so an
    // empty half buffer has no size prefix (a full-float one does).
    let bytes = if enc.half && stored == 0 {
        Vec::new()
    } else {
        read_data(s, enc.compression, stored * element, node)?
    };
    let decoded = bytes.chunks_exact(element).map(|c| match c.len() {
        2 => f64::from(half::f16::from_le_bytes([c[0], c[1]]).to_f32()),
        4 => f64::from(f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
        _ => f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]),
    });
    if stored == count {
        return Ok(decoded.collect());
    }
    let mut decoded = decoded;
    let mut values = Vec::with_capacity(count);
    for i in 0..count {
        let v = if bit(active, i) {
            decoded.next().unwrap_or(background)
        } else if selection.as_deref().is_some_and(|m| bit(m, i)) {
            inactive1
        } else {
            inactive0
        };
        values.push(v);
    }
    Ok(values)
}

/// One buffer of `len` bytes (`io::readData`): raw, or zlib or Blosc behind an `i64` size,
/// negative for a buffer that compression did not shrink and that is stored raw.
fn read_data(
    s: &mut Stream,
    compression: u32,
    len: usize,
    node: &str,
) -> Result<Vec<u8>, VdbError> {
    if compression & (COMPRESS_BLOSC | COMPRESS_ZIP) == 0 {
        return Ok(s.take(len, node)?.to_vec());
    }
    let at = s.pos();
    let size = s.i64(node)?;
    if size <= 0 {
        if size.unsigned_abs() != len as u64 {
            return Err(VdbError::new(format!(
                "{node}: the uncompressed buffer at byte {at} holds {} bytes, expected {len}",
                size.unsigned_abs()
            )));
        }
        return Ok(s.take(len, node)?.to_vec());
    }
    let packed = s.take(usize::try_from(size).unwrap_or(usize::MAX), node)?;
    if compression & COMPRESS_BLOSC != 0 {
        return blosc::decompress(packed, len)
            .map_err(|e| VdbError::new(format!("{node}: buffer at byte {at}: {e}")));
    }
    let mut out = vec![0u8; len];
    let mut z = flate2::Decompress::new(true);
    let status = z.decompress(packed, &mut out, flate2::FlushDecompress::Finish);
    let complete = matches!(status, Ok(flate2::Status::StreamEnd)) && z.total_out() == len as u64;
    if !complete {
        return Err(VdbError::new(format!(
            "{node}: the zlib buffer at byte {at} does not decompress to the {len} bytes the node needs{}",
            status.err().map(|e| format!(" ({e})")).unwrap_or_default()
        )));
    }
    Ok(out)
}
