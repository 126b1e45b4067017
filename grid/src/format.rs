//! The on-disk format of a [`SparseGrid`] (versions 1 to 5), its writer and its validating
//! reader. Version 2 adds the SGGX channel kinds (codes 5-10); version 3 adds the compact storage
//! tags (8- and 16-bit codes, half floats: [`crate::storage`]); version 4 adds split voxels
//! ([`crate::split`]); version 5 adds the scene bounds ([`SceneBounds`]). A grid is written in the oldest version that holds it, so files readable
//! by earlier builds stay so.
//!
//! The layout mirrors the in-memory grid (see `docs/grid-format.md` for the byte table, a Python
//! reader and the version policy). All integers are little-endian, `f32` values are IEEE-754
//! bit patterns, and the file ends in a CRC-32 of everything before it:
//!
//! | offset | bytes | content |
//! | --- | --- | --- |
//! | 0 | 8 | magic `b"NONEXPG\0"` |
//! | 8 | 4 | `u32` version (1; 2 when an SGGX channel is present; 3 when a channel is compact; 4 when voxels are split; 5 when the scene bounds are kept) |
//! | 12 | 52 | header: resolution, bricks per axis, origin `f32[3]`, voxel size, occupied voxels, occupied bricks, channel count, flags, split voxels `k` (version 4 with flag 1, else zero), 8 reserved zero bytes |
//! | 64 | `4 b^3` | brick table, `u32` per brick, `u32::MAX` = empty |
//! | ... | `84 B` | per occupied brick: mask `u64[8]`, first `u32`, prefix `u16[8]` |
//! | ... | `12 B` | per split voxel (flag 1), slots ascending: first part's slot `u32`, the plane's normal as octahedral codes `i16[2]` and its offset `f32` ([`SplitPlane::codes`]) |
//! | ... | 24 | scene bounds (flag 2, version 5): `lo: f32[3]`, `hi: f32[3]`, finite, `lo <= hi` |
//! | ... | ... | per channel: kind `u32`, storage `u32`, then the values (below) |
//! | end - 4 | 4 | CRC-32/ISO-HDLC of bytes `[0, end - 4)` |
//!
//! Channel values by storage tag (`m` payload slots: occupied voxels plus split voxels; no
//! padding):
//!
//! | tag | name | values | allowed for |
//! | --- | --- | --- | --- |
//! | 0 | constant | one `f32` | every channel |
//! | 1 | per voxel | `m` x `f32` | every channel |
//! | 2 | 8-bit codes (v3) | `lo: f32`, `hi: f32`, `m` x `u8`; value `lo + (hi - lo) (q / 255)` | all but `sigma_t` |
//! | 3 | 16-bit codes (v3) | `lo: f32`, `hi: f32`, `m` x `u16`; value `lo + (hi - lo) (q / 65535)` | albedo, SGGX |
//! | 4 | half floats (v3) | `m` x IEEE binary16 | `sigma_t` |
//!
//! The allowed pairs are the ones the marchers have a reader for; `lo` and `hi` must be finite
//! with `lo <= hi`.
//!
//! # Reading untrusted files
//!
//! [`read_grid`] never panics and never allocates more than a small multiple of the input's
//! size: the header's counts are checked against caps first (resolution at most
//! [`MAX_RESOLUTION`], occupied bricks at most `b^3`, ...), every section's length is computed in
//! `u64` and compared with the bytes actually present before anything is allocated for it. It
//! then checks every invariant the traversal relies on: brick ids in range and each used exactly
//! once, masks without bits outside the grid, prefix counts equal to the mask popcounts, `first`
//! equal to the running voxel count, the header's occupied count equal to the masks', one value
//! per occupied voxel, `sigma_t` finite and positive, `gamma` in `[0, 1]`, extra channels finite.
//!
//! Which error is reported: a file that is shorter or longer than its own header implies is
//! reported as truncated (or as having trailing bytes); otherwise, when the checksum does not
//! match, the file is reported as corrupt ("checksum mismatch") rather than by whatever
//! structural check the damage happens to trip first. A file whose checksum matches but whose
//! content is invalid (a writer bug, a hand-made file) gets the precise structural error.

use core::fmt;
use std::io::{self, BufWriter, Read, Write};
use std::path::Path;

use crate::atomic_file;
use crate::sparse::{
    Brick, ChannelData, ChannelKind, GridError, GridParts, SceneBounds, SparseGrid, BRICK_EDGE,
    BRICK_VOXELS, EMPTY_BRICK, MAX_RESOLUTION,
};
use crate::split::{SplitPlane, Splits};

/// First eight bytes of every grid file.
pub const MAGIC: [u8; 8] = *b"NONEXPG\0";
/// The newest format version this build writes and reads (it reads every version from 1).
pub const VERSION: u32 = 5;
/// Channel kind codes each version defines: version `v` knows codes `0 ..= KNOWN_CODES[v - 1]`.
const KNOWN_CODES: [u32; 5] = [4, 10, 10, 10, 10];
/// The first version with the compact storage tags.
const COMPACT_VERSION: u32 = 3;
/// The first version with split voxels.
const SPLIT_VERSION: u32 = 4;
/// Header flag: a split-voxel section follows the brick records.
pub const FLAG_SPLITS: u32 = 1;
/// The first version with scene bounds.
const BOUNDS_VERSION: u32 = 5;
/// Header flag: the scene bounds follow the split records (or the brick records).
pub const FLAG_SCENE_BOUNDS: u32 = 2;
/// Bytes of the scene bounds: `lo: f32[3]`, `hi: f32[3]`.
pub const SCENE_BOUNDS_BYTES: u64 = 24;
/// Bytes of one split record: slot `u32`, octahedral normal `i16[2]`, offset `f32`.
pub const SPLIT_RECORD_BYTES: u64 = 12;
/// Bytes before the brick table (magic, version and the fixed header).
pub const HEADER_BYTES: u64 = 64;
/// Bytes of one brick record: mask `u64[8]`, first `u32`, prefix `u16[8]`.
pub const BRICK_RECORD_BYTES: u64 = 84;
/// Storage tag of a channel stored as one value.
pub const STORAGE_CONSTANT: u32 = 0;
/// Storage tag of a channel stored as one value per occupied voxel.
pub const STORAGE_PER_VOXEL: u32 = 1;
/// Storage tag of 8-bit codes over `[lo, hi]` (version 3).
pub const STORAGE_UNORM8: u32 = 2;
/// Storage tag of 16-bit codes over `[lo, hi]` (version 3).
pub const STORAGE_UNORM16: u32 = 3;
/// Storage tag of half floats (version 3).
pub const STORAGE_HALF: u32 = 4;

/// The storage tag of `data`.
fn storage_tag(data: &ChannelData) -> u32 {
    match data {
        ChannelData::Constant(_) => STORAGE_CONSTANT,
        ChannelData::PerVoxel(_) => STORAGE_PER_VOXEL,
        ChannelData::Unorm8 { .. } => STORAGE_UNORM8,
        ChannelData::Unorm16 { .. } => STORAGE_UNORM16,
        ChannelData::Half(_) => STORAGE_HALF,
    }
}

/// Whether a channel of `kind` may be stored with `tag` (the pairs the marchers read).
fn tag_allowed(kind: ChannelKind, tag: u32) -> bool {
    match tag {
        STORAGE_CONSTANT | STORAGE_PER_VOXEL => true,
        STORAGE_UNORM8 => kind != ChannelKind::SigmaT,
        STORAGE_UNORM16 => !matches!(kind, ChannelKind::SigmaT | ChannelKind::Gamma),
        STORAGE_HALF => kind == ChannelKind::SigmaT,
        _ => false,
    }
}
/// Channels a file can hold (one per known [`ChannelKind`], no duplicates; version 1: 5).
pub const MAX_CHANNELS: u32 = 11;

/// The highest channel code a file of `version` may hold.
fn known_codes(version: u32) -> u32 {
    KNOWN_CODES.get(version.saturating_sub(1) as usize).copied().unwrap_or(0)
}

/// The oldest version that can hold these channels (and splits, and scene bounds).
fn version_for(channels: &[(ChannelKind, &ChannelData)], split: bool, bounds: bool) -> u32 {
    let top = channels.iter().map(|(k, _)| k.code()).max().unwrap_or(0);
    let compact = channels.iter().any(|(_, c)| storage_tag(c) > STORAGE_PER_VOXEL);
    let oldest = if bounds {
        BOUNDS_VERSION
    } else if split {
        SPLIT_VERSION
    } else if compact {
        COMPACT_VERSION
    } else {
        1
    };
    (oldest..=VERSION).find(|&v| top <= known_codes(v)).unwrap_or(VERSION)
}
/// Bytes of the trailing checksum.
const CHECKSUM_BYTES: u64 = 4;

/// Why a grid file could not be read (or a grid could not be written).
#[derive(Debug)]
#[non_exhaustive]
pub enum FormatError {
    /// Reading the input failed.
    Io(io::Error),
    /// The file does not start with [`MAGIC`].
    BadMagic {
        /// The input's first bytes, up to eight.
        found: Vec<u8>,
    },
    /// The version field names a version this build cannot read.
    UnsupportedVersion {
        /// The version field's value.
        found: u32,
    },
    /// The file ends before a section its header implies.
    Truncated {
        /// The section cut short (`"header"`, `"brick table (...)"`, a channel's values, ...).
        what: String,
        /// Byte offset where that section starts.
        offset: u64,
        /// Bytes the section needs.
        needed: u64,
        /// Length of the input in bytes.
        file_len: u64,
    },
    /// Bytes follow the checksum. `file_len` is the input's length ([`decode`]) or, from
    /// [`read_grid`], which stops reading one byte past `end`, `end + 1`.
    TrailingBytes {
        /// Offset just past the checksum: the file length the header implies.
        end: u64,
        /// Length of the input, as above.
        file_len: u64,
    },
    /// The CRC-32 stored at the end does not match the bytes before it.
    ChecksumMismatch {
        /// The CRC-32 in the file's last four bytes.
        stored: u32,
        /// The CRC-32 of the bytes before them.
        computed: u32,
    },
    /// A header field is out of range or inconsistent.
    Header {
        /// The field's name: `resolution`, `bricks_per_axis`, `origin`, `voxel_size`,
        /// `occupied_voxels`, `occupied_bricks`, `channel_count`, `flags`, `split_voxels` or
        /// `reserved`.
        field: &'static str,
        /// Byte offset of the field in the file.
        offset: u64,
        /// What is wrong with it.
        message: String,
    },
    /// A brick-table entry is invalid.
    BrickTable {
        /// The entry's index in the table, `bx + b (by + b bz)` for `b` bricks per axis.
        entry: u64,
        /// Byte offset of the entry.
        offset: u64,
        /// What is wrong with it.
        message: String,
    },
    /// A brick record is invalid.
    Brick {
        /// The brick's id: its index among the brick records.
        brick: u32,
        /// Byte offset of its record.
        offset: u64,
        /// What is wrong with it.
        message: String,
    },
    /// The header's occupied-voxel count differs from the masks' popcount.
    OccupiedMismatch {
        /// The header's occupied-voxel count.
        header: u32,
        /// The voxels the brick masks mark.
        masks: u64,
    },
    /// A channel has a kind code this build does not know.
    UnknownChannel {
        /// Position of the channel among the file's channels, from 0.
        index: u32,
        /// Byte offset of the channel's kind code.
        offset: u64,
        /// The kind code found.
        code: u32,
        /// The file's version, which says which codes exist.
        version: u32,
    },
    /// A channel has a storage tag its version does not define, or one not allowed for its kind.
    UnknownStorage {
        /// Position of the channel among the file's channels, from 0 (always 0 when
        /// [`write_grid`] refuses a grid).
        index: u32,
        /// Byte offset of the storage tag (of the channel, when [`write_grid`] refuses it).
        offset: u64,
        /// The channel's name ([`ChannelKind::name`]).
        channel: &'static str,
        /// The storage tag found.
        tag: u32,
        /// The file's version ([`VERSION`] when [`write_grid`] refuses a grid).
        version: u32,
    },
    /// The `[lo, hi]` range of a channel of codes is not finite and ordered.
    CodeRange {
        /// The channel's name.
        channel: &'static str,
        /// Byte offset of the range (the channel's data, after its kind and tag).
        offset: u64,
        /// The value code 0 stands for.
        lo: f32,
        /// The value the largest code (255 or 65535) stands for.
        hi: f32,
    },
    /// A channel kind appears twice.
    DuplicateChannel {
        /// Position of the second occurrence among the file's channels, from 0.
        index: u32,
        /// Byte offset of its kind code.
        offset: u64,
        /// The channel's name.
        channel: &'static str,
    },
    /// No `sigma_t` channel.
    MissingSigmaT,
    /// A channel value is outside its range (`slot` is `None` for a constant channel).
    Value {
        /// The channel's name.
        channel: &'static str,
        /// The payload slot: occupied voxels in brick order, then the split voxels' second
        /// parts.
        slot: Option<u32>,
        /// Byte offset of the value (or code) in the file.
        offset: u64,
        /// The value, decoded to `f32`.
        value: f32,
        /// The range it breaks, as text for the message.
        expected: &'static str,
    },
    /// The parts did not assemble into a grid.
    Grid(GridError),
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FormatError::Io(e) => write!(f, "read failed: {e}"),
            FormatError::BadMagic { found } => {
                write!(f, "bad magic: expected \"NONEXPG\\0\" (a nonexp grid file), found \"{}\"", found.escape_ascii())
            }
            FormatError::UnsupportedVersion { found } => {
                write!(f, "unsupported version {found} (this build reads 1 to {VERSION})")
            }
            FormatError::Truncated { what, offset, needed, file_len } => {
                write!(f, "truncated: expected {needed} bytes of {what} at offset {offset}, file has {file_len}")
            }
            FormatError::TrailingBytes { end, .. } => write!(
                f,
                "unexpected data after the checksum, which ends at offset {end} (the length the header implies)"
            ),
            FormatError::ChecksumMismatch { stored, computed } => write!(
                f,
                "checksum mismatch: stored CRC-32 {stored:#010x}, computed {computed:#010x} (the file is corrupt)"
            ),
            FormatError::Header { field, offset, message } => {
                write!(f, "header field {field} at offset {offset}: {message}")
            }
            FormatError::BrickTable { entry, offset, message } => {
                write!(f, "brick table entry {entry} (offset {offset}) {message}")
            }
            FormatError::Brick { brick, offset, message } => write!(f, "brick {brick} (offset {offset}): {message}"),
            FormatError::OccupiedMismatch { header, masks } => {
                write!(f, "occupied voxel count {header} does not match masks ({masks})")
            }
            FormatError::UnknownChannel { index, offset, code, version } => write!(
                f,
                "channel {index} at offset {offset}: unknown channel kind {code} (version {version} defines 0..={})",
                known_codes(*version)
            ),
            FormatError::UnknownStorage { index, offset, channel, tag, version } => write!(
                f,
                "channel {index} ({channel}) at offset {offset}: storage tag {tag} is unknown or not allowed for {channel} in version {version} (0 constant, 1 per voxel; from version 3: 2 8-bit codes, all but sigma_t; 3 16-bit codes, albedo and SGGX; 4 half floats, sigma_t)"
            ),
            FormatError::CodeRange { channel, offset, lo, hi } => write!(
                f,
                "{channel} code range [{lo}, {hi}] at offset {offset} must be finite with lo <= hi"
            ),
            FormatError::DuplicateChannel { index, offset, channel } => {
                write!(f, "channel {index} at offset {offset}: duplicate channel {channel}")
            }
            FormatError::MissingSigmaT => write!(f, "missing sigma_t channel"),
            FormatError::Value { channel, slot: Some(slot), offset, value, expected } => {
                write!(f, "{channel} value {value} at slot {slot} (offset {offset}) {expected}")
            }
            FormatError::Value { channel, slot: None, offset, value, expected } => {
                write!(f, "{channel} constant value {value} (offset {offset}) {expected}")
            }
            FormatError::Grid(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for FormatError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            FormatError::Io(e) => Some(e),
            FormatError::Grid(e) => Some(e),
            _ => None,
        }
    }
}

impl From<io::Error> for FormatError {
    fn from(e: io::Error) -> Self {
        FormatError::Io(e)
    }
}

// ---------------------------------------------------------------------------------------------
// Writing

/// The channels in file order: `sigma_t`, `gamma`, then the extra channels as added.
fn channels(grid: &SparseGrid) -> Vec<(ChannelKind, &ChannelData)> {
    let mut list = vec![(ChannelKind::SigmaT, grid.sigma_t()), (ChannelKind::Gamma, grid.gamma())];
    list.extend(grid.extra_channels().iter().map(|(k, c)| (*k, c)));
    list
}

fn channel_bytes(data: &ChannelData) -> u64 {
    8 + match data {
        ChannelData::Constant(_) => 4,
        ChannelData::PerVoxel(v) => 4 * v.len() as u64,
        ChannelData::Unorm8 { values, .. } => 8 + values.len() as u64,
        ChannelData::Unorm16 { values, .. } => 8 + 2 * values.len() as u64,
        ChannelData::Half(values) => 2 * values.len() as u64,
    }
}

/// Size in bytes of the file [`write_grid`] writes for `grid`.
pub fn encoded_len(grid: &SparseGrid) -> u64 {
    HEADER_BYTES
        + 4 * grid.brick_table().len() as u64
        + BRICK_RECORD_BYTES * grid.bricks().len() as u64
        + SPLIT_RECORD_BYTES * u64::from(grid.splits().len())
        + if grid.scene_bounds().is_some() { SCENE_BOUNDS_BYTES } else { 0 }
        + channels(grid).iter().map(|(_, c)| channel_bytes(c)).sum::<u64>()
        + CHECKSUM_BYTES
}

/// A writer that counts bytes and keeps a running CRC-32 of them.
struct CrcWriter<W: Write> {
    inner: W,
    crc: crc32fast::Hasher,
}

impl<W: Write> CrcWriter<W> {
    fn put(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.crc.update(bytes);
        self.inner.write_all(bytes)
    }
    fn u32(&mut self, v: u32) -> io::Result<()> {
        self.put(&v.to_le_bytes())
    }
    fn f32(&mut self, v: f32) -> io::Result<()> {
        self.put(&v.to_bits().to_le_bytes())
    }
}

/// Writes `grid` in the oldest format version that holds its channels (1 without SGGX). Fails with [`io::ErrorKind::InvalidInput`] (before writing
/// anything) if the grid holds a value the reader would reject, e.g. a `gamma` outside `[0, 1]`
/// given to [`GridBuilder::insert`](crate::sparse::GridBuilder::insert), so a written file always
/// reads back.
pub fn write_grid(grid: &SparseGrid, w: impl Write) -> io::Result<()> {
    let list = channels(grid);
    let occupied = grid.occupied_voxels();
    let slots = grid.payload_slots();
    let splits = grid.splits();
    let mut offset = HEADER_BYTES
        + 4 * grid.brick_table().len() as u64
        + BRICK_RECORD_BYTES * grid.bricks().len() as u64
        + SPLIT_RECORD_BYTES * u64::from(splits.len())
        + if grid.scene_bounds().is_some() { SCENE_BOUNDS_BYTES } else { 0 };
    for (kind, data) in &list {
        let bad = |e: FormatError| {
            io::Error::new(io::ErrorKind::InvalidInput, format!("cannot write the grid: {e}"))
        };
        if data.is_per_voxel() && data.stored_values() != slots as usize {
            return Err(bad(FormatError::Grid(GridError::Shape {
                channel: kind.name(),
                expected: slots as usize,
                found: data.stored_values(),
            })));
        }
        let tag = storage_tag(data);
        if !tag_allowed(*kind, tag) {
            return Err(bad(FormatError::UnknownStorage {
                index: 0,
                offset,
                channel: kind.name(),
                tag,
                version: VERSION,
            }));
        }
        check_channel(*kind, data, occupied, offset + 8).map_err(bad)?;
        offset += channel_bytes(data);
    }

    let mut out =
        CrcWriter { inner: BufWriter::with_capacity(1 << 16, w), crc: crc32fast::Hasher::new() };
    out.put(&MAGIC)?;
    let bounds = grid.scene_bounds();
    out.u32(version_for(&list, !splits.is_empty(), bounds.is_some()))?;
    out.u32(grid.resolution())?;
    out.u32(grid.bricks_per_axis())?;
    for c in grid.origin() {
        out.f32(c)?;
    }
    out.f32(grid.voxel_size())?;
    out.u32(occupied)?;
    out.u32(grid.bricks().len() as u32)?;
    out.u32(list.len() as u32)?;
    let split_flag = if splits.is_empty() { 0 } else { FLAG_SPLITS };
    out.u32(split_flag | if bounds.is_some() { FLAG_SCENE_BOUNDS } else { 0 })?;
    out.u32(splits.len())?;
    out.put(&[0u8; 8])?; // reserved
    for &id in grid.brick_table() {
        out.u32(id)?;
    }
    for brick in grid.bricks() {
        let mut record = [0u8; BRICK_RECORD_BYTES as usize];
        let (masks, rest) = record.split_at_mut(64);
        for (dst, word) in masks.chunks_exact_mut(8).zip(brick.mask) {
            dst.copy_from_slice(&word.to_le_bytes());
        }
        let (first, prefix) = rest.split_at_mut(4);
        first.copy_from_slice(&brick.first.to_le_bytes());
        for (dst, p) in prefix.chunks_exact_mut(2).zip(brick.prefix) {
            dst.copy_from_slice(&p.to_le_bytes());
        }
        out.put(&record)?;
    }
    for (_, slot, plane) in splits.iter() {
        // Planes of a grid are the ones codes give (`Splits::new`), so this is exact.
        let (codes, offset) = plane.codes().ok_or_else(|| {
            io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("split of slot {slot}: invalid plane"),
            )
        })?;
        out.u32(slot)?;
        for c in codes {
            out.put(&c.to_le_bytes())?;
        }
        out.f32(offset)?;
    }
    if let Some(b) = bounds {
        for c in b.lo.into_iter().chain(b.hi) {
            out.f32(c)?;
        }
    }
    for (kind, data) in &list {
        out.u32(kind.code())?;
        out.u32(storage_tag(data))?;
        match data {
            ChannelData::Constant(v) => out.f32(*v)?,
            ChannelData::PerVoxel(values) => {
                for &v in values {
                    out.f32(v)?;
                }
            }
            ChannelData::Unorm8 { values, lo, hi } => {
                out.f32(*lo)?;
                out.f32(*hi)?;
                out.put(values)?;
            }
            ChannelData::Unorm16 { values, lo, hi } => {
                out.f32(*lo)?;
                out.f32(*hi)?;
                for &q in values {
                    out.put(&q.to_le_bytes())?;
                }
            }
            ChannelData::Half(values) => {
                for &q in values {
                    out.put(&q.to_le_bytes())?;
                }
            }
        }
    }
    let crc = out.crc.clone().finalize();
    out.inner.write_all(&crc.to_le_bytes())?;
    out.inner.flush()
}

/// Writes `grid` to `path` atomically: a temporary file in the same directory is written, synced
/// and renamed over `path`, so `path` is either the old file or the complete new one, never a
/// partial file. The directory must exist.
pub fn save(grid: &SparseGrid, path: impl AsRef<Path>) -> io::Result<()> {
    atomic_file::write_with(path.as_ref(), |w| write_grid(grid, w))
}

// ---------------------------------------------------------------------------------------------
// Reading

/// Reads a grid written by [`write_grid`] (format version 1 to [`VERSION`]), validating
/// everything.
///
/// Reads the 64-byte header first and then at most one byte more than the longest file that
/// header allows, so neither a stream that never ends nor data following the grid is read
/// into memory without bound.
pub fn read_grid(mut r: impl Read) -> Result<SparseGrid, FormatError> {
    let mut data = Vec::with_capacity(HEADER_BYTES as usize);
    r.by_ref().take(HEADER_BYTES).read_to_end(&mut data)?;
    if data.len() as u64 == HEADER_BYTES && data.starts_with(&MAGIC) {
        let limit = longest_file(Fields(&data)).saturating_sub(HEADER_BYTES).saturating_add(1);
        r.take(limit).read_to_end(&mut data)?;
    }
    decode(&data)
}

/// The longest file a header allows (counts clamped to their caps; channels all per voxel, with
/// room for a code range).
fn longest_file(header: Fields<'_>) -> u64 {
    let b = u64::from(header.u32(16).min(MAX_RESOLUTION.div_ceil(BRICK_EDGE)));
    let bricks = u64::from(header.u32(40)).min(b.pow(3));
    let voxels = u64::from(header.u32(36));
    let splits = u64::from(header.u32(52)).min(voxels);
    let channels = u64::from(header.u32(44).min(MAX_CHANNELS));
    let voxels = voxels + splits;
    HEADER_BYTES
        + 4 * b.pow(3)
        + BRICK_RECORD_BYTES * bricks
        + SPLIT_RECORD_BYTES * splits
        + channels * (16 + 4 * voxels.max(1))
        + CHECKSUM_BYTES
}

/// Reads the grid file at `path` (see [`read_grid`]).
/// Anything but a regular file is refused before it is opened for reading (a FIFO would block
/// the open, a device never end).
pub fn load(path: impl AsRef<Path>) -> Result<SparseGrid, FormatError> {
    let (file, _) = crate::input_file::open(path.as_ref(), u64::MAX).map_err(|e| {
        FormatError::Io(
            e.into_io_error()
                .unwrap_or_else(|e| io::Error::new(io::ErrorKind::InvalidInput, e.to_string())),
        )
    })?;
    read_grid(file)
}

/// Decodes a whole grid file held in memory (see [`read_grid`]).
pub fn decode(data: &[u8]) -> Result<SparseGrid, FormatError> {
    let file_len = data.len() as u64;
    // Magic and version first: a file of another kind or version is named as such, whatever its
    // checksum.
    let head = data.get(..MAGIC.len()).unwrap_or(data);
    if head != &MAGIC[..head.len()] {
        return Err(FormatError::BadMagic { found: head.to_vec() });
    }
    if head.len() < MAGIC.len() {
        return Err(FormatError::Truncated {
            what: "magic".into(),
            offset: 0,
            needed: 8,
            file_len,
        });
    }
    let Some(version) = le_u32(data, 8) else {
        return Err(FormatError::Truncated {
            what: "version".into(),
            offset: 8,
            needed: 4,
            file_len,
        });
    };
    if !(1..=VERSION).contains(&version) {
        return Err(FormatError::UnsupportedVersion { found: version });
    }

    let checksum = match data.len().checked_sub(CHECKSUM_BYTES as usize) {
        Some(body_len) if body_len as u64 >= HEADER_BYTES => {
            let (body, _) = data.split_at(body_len);
            le_u32(data, body_len).map(|stored| (stored, crc32fast::hash(body)))
        }
        _ => None,
    };
    let checksum_ok = matches!(checksum, Some((stored, computed)) if stored == computed);
    let mismatch =
        |(stored, computed): (u32, u32)| FormatError::ChecksumMismatch { stored, computed };

    match parse(data) {
        Ok(parts) => match checksum {
            Some(sum) if !checksum_ok => Err(mismatch(sum)),
            _ => SparseGrid::from_parts(parts).map_err(FormatError::Grid),
        },
        Err(e @ (FormatError::Truncated { .. } | FormatError::TrailingBytes { .. })) => Err(e),
        Err(e) => match checksum {
            Some(sum) if !checksum_ok => Err(mismatch(sum)),
            _ => Err(e),
        },
    }
}

fn le_u32(data: &[u8], at: usize) -> Option<u32> {
    let bytes: [u8; 4] = data.get(at..at.checked_add(4)?)?.try_into().ok()?;
    Some(u32::from_le_bytes(bytes))
}

/// Reads little-endian values out of a slice known to be long enough (zero past its end).
struct Fields<'a>(&'a [u8]);

impl Fields<'_> {
    fn u16(&self, at: usize) -> u16 {
        self.array::<2>(at).map(u16::from_le_bytes).unwrap_or(0)
    }
    fn u32(&self, at: usize) -> u32 {
        self.array::<4>(at).map(u32::from_le_bytes).unwrap_or(0)
    }
    fn u64(&self, at: usize) -> u64 {
        self.array::<8>(at).map(u64::from_le_bytes).unwrap_or(0)
    }
    fn f32(&self, at: usize) -> f32 {
        f32::from_bits(self.u32(at))
    }
    fn array<const N: usize>(&self, at: usize) -> Option<[u8; N]> {
        self.0.get(at..at.checked_add(N)?)?.try_into().ok()
    }
}

/// A position in the file; `take` hands out a section only if all of it is present.
struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn offset(&self) -> u64 {
        self.pos as u64
    }
    fn take(&mut self, len: u64, what: impl FnOnce() -> String) -> Result<&'a [u8], FormatError> {
        let remaining = self.data.len().saturating_sub(self.pos) as u64;
        let truncated = || FormatError::Truncated {
            what: what(),
            offset: self.pos as u64,
            needed: len,
            file_len: self.data.len() as u64,
        };
        if len > remaining {
            return Err(truncated());
        }
        // len <= remaining <= data.len(), so it fits in usize.
        let end = self.pos + len as usize;
        let Some(section) = self.data.get(self.pos..end) else {
            return Err(truncated());
        };
        self.pos = end;
        Ok(section)
    }
}

fn header_error(field: &'static str, offset: u64, message: String) -> FormatError {
    FormatError::Header { field, offset, message }
}

/// Checks a channel's values against its kind's range; `offset` is that of its first value.
fn check_channel(
    kind: ChannelKind,
    data: &ChannelData,
    occupied: u32,
    offset: u64,
) -> Result<(), FormatError> {
    let (ok, expected) = (|v: f32| kind.accepts(v), kind.expected());
    let channel = kind.name();
    match data {
        // An empty grid's constant sigma_t is never read; the builder stores 0 there.
        ChannelData::Constant(v) if kind == ChannelKind::SigmaT && occupied == 0 => {
            if v.is_finite() && *v >= 0.0 {
                Ok(())
            } else {
                Err(FormatError::Value {
                    channel,
                    slot: None,
                    offset,
                    value: *v,
                    expected: "must be finite and >= 0",
                })
            }
        }
        ChannelData::Constant(v) => match ok(*v) {
            true => Ok(()),
            false => Err(FormatError::Value { channel, slot: None, offset, value: *v, expected }),
        },
        _ => {
            let (header, width) = match data {
                ChannelData::Unorm8 { lo, hi, .. } | ChannelData::Unorm16 { lo, hi, .. } => {
                    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                        return Err(FormatError::CodeRange { channel, offset, lo: *lo, hi: *hi });
                    }
                    (8, data.bytes_per_voxel() as u64)
                }
                _ => (0, data.bytes_per_voxel() as u64),
            };
            match (0..data.stored_values() as u32).find(|&slot| !ok(data.at(slot))) {
                None => Ok(()),
                Some(slot) => Err(FormatError::Value {
                    channel,
                    slot: Some(slot),
                    offset: offset + header + width * u64::from(slot),
                    value: data.at(slot),
                    expected,
                }),
            }
        }
    }
}

/// The mask bits of a brick that lie inside an `n^3` grid, per word (`z`).
fn inside_mask(n: u32, bx: u32, by: u32, bz: u32) -> [u64; 8] {
    let extent = |b: u32| n.saturating_sub(b * BRICK_EDGE).min(BRICK_EDGE);
    let (vx, vy, vz) = (extent(bx), extent(by), extent(bz));
    let row = if vx >= 8 { 0xff } else { (1u64 << vx) - 1 };
    let mut slice = 0u64;
    for y in 0..vy {
        slice |= row << (8 * y);
    }
    let mut mask = [0u64; 8];
    for (z, word) in mask.iter_mut().enumerate() {
        if (z as u32) < vz {
            *word = slice;
        }
    }
    mask
}

/// Parses and validates everything except the checksum's value.
/// The header fields after the magic, as read (validated by [`parse_header`]).
struct Header {
    version: u32,
    n: u32,
    b: u32,
    origin: [f32; 3],
    voxel_size: f32,
    occupied: u32,
    brick_count: u32,
    channel_count: u32,
    /// Split voxels (0 without [`FLAG_SPLITS`]).
    splits: u32,
    /// Whether the scene bounds are kept ([`FLAG_SCENE_BOUNDS`]).
    bounds: bool,
}

/// Reads and checks the 64 header bytes: every count against its cap, before anything is
/// allocated from it.
fn parse_header(cur: &mut Cursor<'_>) -> Result<Header, FormatError> {
    let version = Fields(cur.take(12, || "magic and version".into())?).u32(8);
    let header = Fields(cur.take(HEADER_BYTES - 12, || "header".into())?);
    // Offsets below are absolute; header fields start at 12.
    let field = |at: u64| (at - 12) as usize;
    let n = header.u32(field(12));
    let b = header.u32(field(16));
    let origin = [header.f32(field(20)), header.f32(field(24)), header.f32(field(28))];
    let voxel_size = header.f32(field(32));
    let occupied = header.u32(field(36));
    let brick_count = header.u32(field(40));
    let channel_count = header.u32(field(44));
    let flags = header.u32(field(48));
    let splits = header.u32(field(52));

    if n == 0 || n > MAX_RESOLUTION {
        return Err(header_error(
            "resolution",
            12,
            format!("resolution {n} outside 1..={MAX_RESOLUTION}"),
        ));
    }
    let expected_b = n.div_ceil(BRICK_EDGE);
    if b != expected_b {
        return Err(header_error(
            "bricks_per_axis",
            16,
            format!("bricks per axis {b} does not match resolution {n} (expected {expected_b})"),
        ));
    }
    if !origin.iter().all(|c| c.is_finite()) {
        return Err(header_error("origin", 20, format!("origin {origin:?} is not finite")));
    }
    if !(voxel_size.is_finite() && voxel_size > 0.0) {
        return Err(header_error(
            "voxel_size",
            32,
            format!("voxel size {voxel_size} is not finite and positive"),
        ));
    }
    let table_len = u64::from(b).pow(3);
    if u64::from(brick_count) > table_len {
        return Err(header_error(
            "occupied_bricks",
            40,
            format!("{brick_count} occupied bricks exceed the {table_len} bricks of a {n}^3 grid"),
        ));
    }
    let voxel_cap = (u64::from(brick_count) * BRICK_VOXELS as u64).min(u64::from(n).pow(3));
    if u64::from(occupied) > voxel_cap {
        return Err(header_error(
            "occupied_voxels",
            36,
            format!("{occupied} occupied voxels exceed what {brick_count} bricks of a {n}^3 grid hold ({voxel_cap})"),
        ));
    }
    let max_channels = known_codes(version) + 1;
    if channel_count == 0 || channel_count > max_channels {
        return Err(header_error(
            "channel_count",
            44,
            format!("channel count {channel_count} outside 1..={max_channels} (one per channel kind of version {version})"),
        ));
    }
    let known_flags = match version {
        BOUNDS_VERSION.. => FLAG_SPLITS | FLAG_SCENE_BOUNDS,
        SPLIT_VERSION => FLAG_SPLITS,
        _ => 0,
    };
    if flags & !known_flags != 0 {
        return Err(header_error(
            "flags",
            48,
            match known_flags {
                0 => format!("unknown flags {flags:#x} (version {version} defines none)"),
                k => format!("unknown flags {flags:#x} (version {version} defines {k:#x})"),
            },
        ));
    }
    if flags & FLAG_SPLITS != 0 && splits > occupied {
        return Err(header_error(
            "split_voxels",
            52,
            format!("{splits} split voxels exceed the {occupied} occupied voxels"),
        ));
    }
    let reserved_from = if flags & FLAG_SPLITS != 0 { 56 } else { 52 };
    if let Some(at) =
        header.0.get(field(reserved_from)..).and_then(|r| r.iter().position(|&x| x != 0))
    {
        return Err(header_error(
            "reserved",
            reserved_from + at as u64,
            "reserved bytes must be zero".into(),
        ));
    }
    let splits = if flags & FLAG_SPLITS != 0 { splits } else { 0 };
    let bounds = flags & FLAG_SCENE_BOUNDS != 0;
    Ok(Header {
        version,
        n,
        b,
        origin,
        voxel_size,
        occupied,
        brick_count,
        channel_count,
        splits,
        bounds,
    })
}

/// The brick records: masks, first slots and prefix counts, each consistent with the ones
/// before it and, all together, with the header's occupied count.
fn parse_bricks(
    records: &[u8],
    records_offset: u64,
    occupied: u32,
) -> Result<Vec<Brick>, FormatError> {
    let brick_count = records.len() / BRICK_RECORD_BYTES as usize;
    let mut bricks = Vec::with_capacity(brick_count);
    let mut running: u64 = 0;
    for (id, record) in records.chunks_exact(BRICK_RECORD_BYTES as usize).enumerate() {
        let offset = records_offset + id as u64 * BRICK_RECORD_BYTES;
        let brick_error =
            |message: String| FormatError::Brick { brick: id as u32, offset, message };
        let r = Fields(record);
        let mut brick = Brick { mask: [0; 8], first: r.u32(64), prefix: [0; 8] };
        for (z, word) in brick.mask.iter_mut().enumerate() {
            *word = r.u64(8 * z);
        }
        for (z, p) in brick.prefix.iter_mut().enumerate() {
            *p = r.u16(68 + 2 * z);
        }
        if brick.mask.iter().all(|&w| w == 0) {
            return Err(brick_error("empty mask (an occupied brick must hold a voxel)".into()));
        }
        let mut below = 0u32;
        for (z, (&p, word)) in brick.prefix.iter().zip(brick.mask).enumerate() {
            if u32::from(p) != below {
                return Err(brick_error(format!("prefix[{z}] = {p}, masks give {below}")));
            }
            below += word.count_ones();
        }
        if u64::from(brick.first) != running {
            return Err(brick_error(format!(
                "first = {}, expected {running} (the voxels of the bricks before it)",
                brick.first
            )));
        }
        running += u64::from(below);
        bricks.push(brick);
    }
    if running != u64::from(occupied) {
        return Err(FormatError::OccupiedMismatch { header: occupied, masks: running });
    }

    Ok(bricks)
}

/// The brick table: every entry empty or naming a brick once, every brick named, and no
/// brick with voxels outside the grid where it is placed.
fn parse_table(
    table_bytes: &[u8],
    table_offset: u64,
    records_offset: u64,
    h: &Header,
    bricks: &[Brick],
) -> Result<Vec<u32>, FormatError> {
    let (n, b, brick_count) = (h.n, h.b, h.brick_count);
    let table_len = u64::from(b).pow(3);
    let mut brick_table = Vec::with_capacity(table_len as usize);
    let mut used_by = vec![u64::MAX; brick_count as usize];
    for (entry, bytes) in table_bytes.chunks_exact(4).enumerate() {
        let entry = entry as u64;
        let id = Fields(bytes).u32(0);
        brick_table.push(id);
        if id == EMPTY_BRICK {
            continue;
        }
        let offset = table_offset + 4 * entry;
        let table_error = |message: String| FormatError::BrickTable { entry, offset, message };
        let Some(slot) = used_by.get_mut(id as usize) else {
            return Err(table_error(format!("points to brick {id} of {brick_count}")));
        };
        if *slot != u64::MAX {
            return Err(table_error(format!("points to brick {id}, already used by entry {slot}")));
        }
        *slot = entry;
        // entry < b^3 <= 256^3, so the coordinates fit in u32.
        let (bx, by, bz) = (
            (entry % u64::from(b)) as u32,
            (entry / u64::from(b) % u64::from(b)) as u32,
            (entry / u64::from(b) / u64::from(b)) as u32,
        );
        let inside = inside_mask(n, bx, by, bz);
        if let Some(brick) = bricks.get(id as usize) {
            if let Some(z) = (0..8).find(|&z| brick.mask[z] & !inside[z] != 0) {
                return Err(table_error(format!(
                    "places brick {id} at brick ({bx}, {by}, {bz}), where its mask word {z} has voxels outside the {n}^3 grid"
                )));
            }
        }
    }
    if let Some(id) = used_by.iter().position(|&e| e == u64::MAX) {
        return Err(FormatError::Brick {
            brick: id as u32,
            offset: records_offset + id as u64 * BRICK_RECORD_BYTES,
            message: "is not referenced by any brick-table entry".into(),
        });
    }

    Ok(brick_table)
}

/// `sigma_t` (if present: its absence is reported after the file's length is checked), `gamma`
/// (1 when absent: a file without it is exponential everywhere) and the other channels.
type Channels = (Option<ChannelData>, ChannelData, Vec<(ChannelKind, ChannelData)>);

/// The channels: known kinds of this version, each once, with valid values.
fn parse_channels(cur: &mut Cursor<'_>, h: &Header) -> Result<Channels, FormatError> {
    let (version, occupied, channel_count) = (h.version, h.occupied, h.channel_count);
    let slots = occupied + h.splits;
    let mut sigma_t = None;
    let mut gamma = None;
    let mut extra: Vec<(ChannelKind, ChannelData)> = Vec::new();
    for index in 0..channel_count {
        let offset = cur.offset();
        let head = Fields(cur.take(8, || format!("channel {index} header"))?);
        let code = head.u32(0);
        let tag = head.u32(4);
        let Some(kind) = ChannelKind::from_code(code).filter(|_| code <= known_codes(version))
        else {
            return Err(FormatError::UnknownChannel { index, offset, code, version });
        };
        let name = kind.name();
        let seen = match kind {
            ChannelKind::SigmaT => sigma_t.is_some(),
            ChannelKind::Gamma => gamma.is_some(),
            _ => extra.iter().any(|(k, _)| *k == kind),
        };
        if seen {
            return Err(FormatError::DuplicateChannel { index, offset, channel: name });
        }
        let values_offset = cur.offset();
        if !tag_allowed(kind, tag) || (tag > STORAGE_PER_VOXEL && version < COMPACT_VERSION) {
            return Err(FormatError::UnknownStorage {
                index,
                offset: offset + 4,
                channel: name,
                tag,
                version,
            });
        }
        let m = u64::from(slots);
        let mut values = |width: u64, what: &str| {
            cur.take(width * m, || format!("channel {index} ({name}) values ({slots} x {what})"))
        };
        let channel = match tag {
            STORAGE_CONSTANT => ChannelData::Constant(
                Fields(cur.take(4, || format!("channel {index} ({name}) value"))?).f32(0),
            ),
            STORAGE_PER_VOXEL => ChannelData::PerVoxel(
                values(4, "f32")?.chunks_exact(4).map(|c| Fields(c).f32(0)).collect(),
            ),
            STORAGE_HALF => ChannelData::Half(
                values(2, "f16")?.chunks_exact(2).map(|c| Fields(c).u16(0)).collect(),
            ),
            _ => {
                let range = Fields(cur.take(8, || format!("channel {index} ({name}) code range"))?);
                let (lo, hi) = (range.f32(0), range.f32(4));
                let mut values = |width: u64, what: &str| {
                    cur.take(width * m, || {
                        format!("channel {index} ({name}) values ({slots} x {what})")
                    })
                };
                if tag == STORAGE_UNORM8 {
                    ChannelData::Unorm8 { values: values(1, "u8")?.to_vec(), lo, hi }
                } else {
                    let codes = values(2, "u16")?;
                    ChannelData::Unorm16 {
                        values: codes.chunks_exact(2).map(|c| Fields(c).u16(0)).collect(),
                        lo,
                        hi,
                    }
                }
            }
        };
        check_channel(kind, &channel, occupied, values_offset)?;
        match kind {
            ChannelKind::SigmaT => sigma_t = Some(channel),
            ChannelKind::Gamma => gamma = Some(channel),
            _ => extra.push((kind, channel)),
        }
    }
    Ok((sigma_t, gamma.unwrap_or(ChannelData::Constant(1.0)), extra))
}

fn parse(data: &[u8]) -> Result<GridParts, FormatError> {
    let mut cur = Cursor { data, pos: 0 };
    let h = parse_header(&mut cur)?;
    let (b, brick_count) = (h.b, h.brick_count);
    // Brick table and brick records: lengths are checked against the file before any allocation.
    let table_len = u64::from(b).pow(3);
    let table_offset = cur.offset();
    let table_bytes = cur.take(4 * table_len, || format!("brick table ({b}^3 entries)"))?;
    let records_offset = cur.offset();
    let records = cur.take(BRICK_RECORD_BYTES * u64::from(brick_count), || {
        format!("brick records ({brick_count} x {BRICK_RECORD_BYTES})")
    })?;
    let bricks = parse_bricks(records, records_offset, h.occupied)?;
    let brick_table = parse_table(table_bytes, table_offset, records_offset, &h, &bricks)?;
    let splits = parse_splits(&mut cur, &h)?;
    let scene_bounds = if h.bounds { Some(parse_scene_bounds(&mut cur)?) } else { None };
    let (sigma_t, gamma, extra) = parse_channels(&mut cur, &h)?;
    cur.take(CHECKSUM_BYTES, || "checksum".into())?;
    if cur.pos != data.len() {
        return Err(FormatError::TrailingBytes { end: cur.offset(), file_len: data.len() as u64 });
    }
    let sigma_t = sigma_t.ok_or(FormatError::MissingSigmaT)?;
    Ok(GridParts {
        resolution: h.n,
        origin: h.origin,
        voxel_size: h.voxel_size,
        brick_table,
        bricks,
        sigma_t,
        gamma,
        extra,
        splits,
        scene_bounds,
    })
}

/// The scene bounds: six finite values, ordered, within the world.
fn parse_scene_bounds(cur: &mut Cursor<'_>) -> Result<SceneBounds, FormatError> {
    let offset = cur.offset();
    let f = Fields(cur.take(SCENE_BOUNDS_BYTES, || "scene bounds".into())?);
    let lo = [f.f32(0), f.f32(4), f.f32(8)];
    let hi = [f.f32(12), f.f32(16), f.f32(20)];
    let bounds = SceneBounds { lo, hi };
    if !bounds.is_valid() {
        return Err(header_error(
            "scene_bounds",
            offset,
            format!(
                "scene bounds {lo:?} to {hi:?} are not finite, ordered (lo <= hi) and within {:e}",
                crate::WORLD_LIMIT
            ),
        ));
    }
    Ok(bounds)
}

/// The split records: slots ascending and occupied, planes finite with a normal.
fn parse_splits(cur: &mut Cursor<'_>, h: &Header) -> Result<Splits, FormatError> {
    let offset = cur.offset();
    let count = h.splits;
    let records = cur.take(SPLIT_RECORD_BYTES * u64::from(count), || {
        format!("split records ({count} x {SPLIT_RECORD_BYTES})")
    })?;
    let mut list = Vec::with_capacity(count as usize);
    for (i, r) in records.chunks_exact(SPLIT_RECORD_BYTES as usize).enumerate() {
        let f = Fields(r);
        let slot = f.u32(0);
        let codes = [f.u16(4) as i16, f.u16(6) as i16];
        let plane = SplitPlane::from_codes(codes, f.f32(8));
        let at = offset + SPLIT_RECORD_BYTES * i as u64;
        let bad = |message: String| FormatError::Header { field: "split", offset: at, message };
        if list.last().is_some_and(|&(last, _): &(u32, SplitPlane)| slot <= last) {
            return Err(bad(format!("split {i}: slot {slot} does not follow the previous one")));
        }
        if slot >= h.occupied {
            return Err(bad(format!(
                "split {i}: slot {slot} is not one of the {} occupied voxels",
                h.occupied
            )));
        }
        if !plane.offset.is_finite() {
            return Err(bad(format!("split {i}: plane offset {} is not finite", plane.offset)));
        }
        list.push((slot, plane));
    }
    Splits::new(h.occupied, list).map_err(|e| FormatError::Grid(GridError::Split(e)))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn inside_mask_cuts_edge_bricks() {
        assert_eq!(inside_mask(16, 1, 1, 1), [u64::MAX; 8]);
        let m = inside_mask(9, 1, 0, 0);
        // x < 1 of each row, all rows, all slices.
        assert_eq!(m[0], 0x0101_0101_0101_0101);
        assert_eq!(m[7], m[0]);
        let m = inside_mask(10, 0, 1, 1);
        assert_eq!(m[0], 0xffff);
        assert_eq!(m[1], 0xffff);
        assert_eq!(m[2], 0);
    }

    fn split_grid() -> SparseGrid {
        let sigma: Vec<f32> =
            (0..27).map(|i| if i % 2 == 0 { 1.0 + i as f32 } else { 0.0 }).collect();
        let grid = SparseGrid::from_dense(3, &sigma, None).unwrap();
        let plane = |t: f32| SplitPlane { normal: [1.0, t, 0.0], offset: 0.5 };
        let mut grid = grid.split(vec![(5, plane(0.5)), (2, plane(-1.0))]).unwrap();
        let slots = grid.payload_slots();
        grid.set_channel(ChannelKind::SigmaT, (0..slots).map(|s| 0.5 + s as f32).collect())
            .unwrap();
        grid.set_channel(ChannelKind::Gamma, (0..slots).map(|s| s as f32 / slots as f32).collect())
            .unwrap();
        grid
    }

    #[test]
    fn split_grids_are_version_4_and_read_back() {
        let grid = split_grid();
        assert_eq!(grid.payload_slots(), grid.occupied_voxels() + 2);
        let mut bytes = Vec::new();
        write_grid(&grid, &mut bytes).unwrap();
        assert_eq!(bytes.len() as u64, encoded_len(&grid));
        assert_eq!(le_u32(&bytes, 8), Some(4));
        assert_eq!(le_u32(&bytes, 48), Some(FLAG_SPLITS));
        assert_eq!(le_u32(&bytes, 52), Some(2));
        let back = decode(&bytes).unwrap();
        assert_eq!(back, grid);
        assert_eq!(back.splits().primary(), &[2, 5]);
        // The same grid whole again is the version it was before splitting.
        let whole = grid.without_splits();
        let mut bytes = Vec::new();
        write_grid(&whole, &mut bytes).unwrap();
        assert_eq!(le_u32(&bytes, 8), Some(1));
        assert_eq!(decode(&bytes).unwrap().payload_slots(), whole.occupied_voxels());
    }

    /// Rewrites bytes `at..at + 4` and the checksum, so that the structural check answers.
    fn patched(mut bytes: Vec<u8>, at: usize, value: [u8; 4]) -> Vec<u8> {
        bytes[at..at + 4].copy_from_slice(&value);
        let body = bytes.len() - 4;
        let crc = crc32fast::hash(&bytes[..body]);
        bytes[body..].copy_from_slice(&crc.to_le_bytes());
        bytes
    }

    #[test]
    fn bad_split_records_are_named() {
        let grid = split_grid();
        let mut bytes = Vec::new();
        write_grid(&grid, &mut bytes).unwrap();
        let records = (HEADER_BYTES + 4 + BRICK_RECORD_BYTES) as usize;
        let cases = [
            (records, 5u32.to_le_bytes(), "does not follow"),
            (records + 12, 99u32.to_le_bytes(), "not one of the"),
            (records + 8, f32::NAN.to_bits().to_le_bytes(), "not finite"),
            (52, 100u32.to_le_bytes(), "exceed"),
            (8, 3u32.to_le_bytes(), "unknown flags"),
        ];
        for (at, value, message) in cases {
            let err = decode(&patched(bytes.clone(), at, value)).unwrap_err().to_string();
            assert!(err.contains(message), "patch at {at}: {err}");
        }
    }

    #[test]
    fn scene_bounds_make_version_5_and_read_back() {
        let bounds = SceneBounds { lo: [-0.25, 0.0, 0.125], hi: [0.75, 0.5, 0.625] };
        for grid in [split_grid(), split_grid().without_splits()] {
            let kept = grid.clone().with_scene_bounds(Some(bounds)).unwrap();
            let mut bytes = Vec::new();
            write_grid(&kept, &mut bytes).unwrap();
            assert_eq!(bytes.len() as u64, encoded_len(&kept));
            assert_eq!(le_u32(&bytes, 8), Some(5));
            let split = u32::from(!grid.splits().is_empty());
            assert_eq!(le_u32(&bytes, 48), Some(split | FLAG_SCENE_BOUNDS));
            let back = decode(&bytes).unwrap();
            assert_eq!(back.scene_bounds(), Some(bounds));
            assert_eq!(back, kept);
            // Forgetting the bounds gives back the version the grid had without them.
            let mut bytes = Vec::new();
            write_grid(&kept.with_scene_bounds(None).unwrap(), &mut bytes).unwrap();
            assert_eq!(le_u32(&bytes, 8), Some(if split == 1 { 4 } else { 1 }));
        }
    }

    #[test]
    fn bad_scene_bounds_are_refused() {
        let grid = split_grid().without_splits();
        let bounds = SceneBounds { lo: [0.0; 3], hi: [1.0; 3] };
        for bad in [
            SceneBounds { lo: [f32::NAN, 0.0, 0.0], ..bounds },
            SceneBounds { hi: [1.0, -1.0, 1.0], ..bounds },
            SceneBounds { hi: [1.0, 1.0, f32::INFINITY], ..bounds },
            SceneBounds { lo: [-2e30, 0.0, 0.0], ..bounds },
        ] {
            let err = grid.clone().with_scene_bounds(Some(bad)).unwrap_err();
            assert!(matches!(err, GridError::SceneBounds(_)), "{bad:?}: {err}");
        }
        let mut bytes = Vec::new();
        write_grid(&grid.with_scene_bounds(Some(bounds)).unwrap(), &mut bytes).unwrap();
        let at = (HEADER_BYTES + 4 + BRICK_RECORD_BYTES) as usize;
        let cases = [
            (at, f32::NAN.to_bits().to_le_bytes(), "scene bounds"),
            (at + 16, (-1.0f32).to_bits().to_le_bytes(), "ordered"),
            // Version 4 defines no bounds flag.
            (8, 4u32.to_le_bytes(), "unknown flags 0x2 (version 4 defines 0x1)"),
        ];
        for (at, value, message) in cases {
            let err = decode(&patched(bytes.clone(), at, value)).unwrap_err().to_string();
            assert!(err.contains(message), "patch at {at}: {err}");
        }
    }

    #[test]
    fn encoded_len_is_the_written_length() {
        let grid = SparseGrid::from_dense(
            3,
            &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0].repeat(3),
            None,
        )
        .unwrap();
        let mut bytes = Vec::new();
        write_grid(&grid, &mut bytes).unwrap();
        assert_eq!(bytes.len() as u64, encoded_len(&grid));
    }
}
