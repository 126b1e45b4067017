//! The sparse voxel grid: an `n^3` grid of per-voxel channels where only occupied voxels cost
//! payload memory.
//!
//! # Layout, and why
//!
//! Voxels are grouped in bricks of `8^3`. A dense table over bricks (`ceil(n/8)^3` entries of
//! 4 bytes) says which bricks hold anything; each occupied brick keeps a 512-bit occupancy mask,
//! the index of its first voxel in the packed channel arrays, and per-word prefix counts, so a
//! voxel's payload slot is `first + prefix[z] + popcount(mask[z] below the voxel's bit)`.
//!
//! - Payload is exactly *occupied voxels x channels x 4 bytes*: empty voxels inside an occupied
//!   brick cost one bit, not a value (surface voxelizations fill bricks sparsely, so storing
//!   whole bricks would multiply memory several times).
//! - The index is about `4 (n/8)^3 + 84 B x occupied bricks`; for n = 256 the dense table is
//!   128 KiB. A two-level table is all the depth these resolutions need (a deeper tree would add
//!   a pointer chase to every lookup for no memory gain at `n <= 1024`).
//! - Two levels give the traversal two granularities to skip at: whole empty bricks and, inside a
//!   brick, empty voxels by their mask bit, without reading payload (a NanoVDB-style HDDA).
//! - A channel whose value is the same in every occupied voxel is stored once
//!   ([`ChannelData::Constant`]): an exponential-only grid carries no gamma array.
//!
//! Placement: the grid covers the axis-aligned cube `origin + [0, n * voxel_size]^3`; voxel
//! `(i, j, k)` covers `origin + [i, i+1) x [j, j+1) x [k, k+1) * voxel_size`. The default is the
//! unit cube (`origin = 0`, `voxel_size = 1/n`).

use core::fmt;

use crate::split::{SplitError, SplitPlane, Splits};

/// Voxels along one edge of a brick.
pub const BRICK_EDGE: u32 = 8;
/// Voxels in a brick.
pub const BRICK_VOXELS: usize = 512;
/// Brick-table entry of an empty brick.
pub const EMPTY_BRICK: u32 = u32::MAX;
/// Largest supported resolution (keeps every index and count in `u32`).
pub const MAX_RESOLUTION: u32 = 2048;

/// The largest coordinate magnitude anything in the world may have (grid corners, segment
/// and mesh coordinates, camera positions). Marching takes differences and products of
/// coordinates in f32: far below this bound they stay finite (swept in the tests), and a grid
/// or segment beyond it would give NaN, so such inputs are refused where they are read.
pub const WORLD_LIMIT: f32 = 1e30;

/// The quantity a channel holds. The numeric codes are part of the file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ChannelKind {
    /// Extinction coefficient `sigma_t` (per unit world length); zero means empty space.
    SigmaT,
    /// Transmittance mode `gamma` in `[0, 1]`.
    Gamma,
    /// Single-scattering albedo, red: the fraction of extinction that scatters rather than
    /// absorbs (finite; `[0, 1]` for a physical medium, which dense import requires).
    AlbedoR,
    /// Single-scattering albedo, green (as [`ChannelKind::AlbedoR`]).
    AlbedoG,
    /// Single-scattering albedo, blue (as [`ChannelKind::AlbedoR`]).
    AlbedoB,
    /// The symmetric matrix `S` of an SGGX microflake distribution (Heitz et al. 2015), entries
    /// `xx, yy, zz, xy, xz, yz` (format version 2): the voxel's extinction in direction `w` is
    /// `sigma_t * sqrt(w^T S w)`, its projected area. From surface normals `S = E[n n^T]`, so a
    /// voxel holding one flat surface blocks rays in proportion to `|n . w|`.
    ///
    /// This is entry `xx`, a diagonal one: finite and `>= 0`.
    SggxXx,
    /// SGGX entry `yy` (see [`ChannelKind::SggxXx`]): finite and `>= 0`.
    SggxYy,
    /// SGGX entry `zz` (see [`ChannelKind::SggxXx`]): finite and `>= 0`.
    SggxZz,
    /// SGGX entry `xy` (see [`ChannelKind::SggxXx`]): finite, of either sign.
    SggxXy,
    /// SGGX entry `xz` (see [`ChannelKind::SggxXx`]): finite, of either sign.
    SggxXz,
    /// SGGX entry `yz` (see [`ChannelKind::SggxXx`]): finite, of either sign.
    SggxYz,
}

/// The SGGX channels in matrix-entry order `xx, yy, zz, xy, xz, yz`.
pub const SGGX_CHANNELS: [ChannelKind; 6] = [
    ChannelKind::SggxXx,
    ChannelKind::SggxYy,
    ChannelKind::SggxZz,
    ChannelKind::SggxXy,
    ChannelKind::SggxXz,
    ChannelKind::SggxYz,
];

impl ChannelKind {
    /// Code used in the file format.
    pub fn code(self) -> u32 {
        match self {
            ChannelKind::SigmaT => 0,
            ChannelKind::Gamma => 1,
            ChannelKind::AlbedoR => 2,
            ChannelKind::AlbedoG => 3,
            ChannelKind::AlbedoB => 4,
            ChannelKind::SggxXx => 5,
            ChannelKind::SggxYy => 6,
            ChannelKind::SggxZz => 7,
            ChannelKind::SggxXy => 8,
            ChannelKind::SggxXz => 9,
            ChannelKind::SggxYz => 10,
        }
    }
    /// The kind with file-format code `code`.
    pub fn from_code(code: u32) -> Option<ChannelKind> {
        Some(match code {
            0 => ChannelKind::SigmaT,
            1 => ChannelKind::Gamma,
            2 => ChannelKind::AlbedoR,
            3 => ChannelKind::AlbedoG,
            4 => ChannelKind::AlbedoB,
            5 => ChannelKind::SggxXx,
            6 => ChannelKind::SggxYy,
            7 => ChannelKind::SggxZz,
            8 => ChannelKind::SggxXy,
            9 => ChannelKind::SggxXz,
            10 => ChannelKind::SggxYz,
            _ => return None,
        })
    }
    /// Whether `value` is in the range of an occupied voxel's value of this kind: what the
    /// file reader, [`SparseGrid::set_channel`] and [`BrickBuilder::push`] accept, so that
    /// every way into a grid keeps the marchers' assumptions (a positive finite `sigma_t`, a
    /// `gamma` the kernel is defined for, SGGX diagonals that make a positive matrix).
    #[must_use]
    pub fn accepts(self, value: f32) -> bool {
        match self {
            ChannelKind::SigmaT => value.is_finite() && value > 0.0,
            ChannelKind::Gamma => (0.0..=1.0).contains(&value),
            ChannelKind::SggxXx | ChannelKind::SggxYy | ChannelKind::SggxZz => {
                value.is_finite() && value >= 0.0
            }
            _ => value.is_finite(),
        }
    }
    /// [`ChannelKind::accepts`]'s range as a message states it.
    #[must_use]
    pub fn expected(self) -> &'static str {
        match self {
            ChannelKind::SigmaT => "must be finite and > 0",
            ChannelKind::Gamma => "outside [0, 1]",
            ChannelKind::SggxXx | ChannelKind::SggxYy | ChannelKind::SggxZz => {
                "must be finite and >= 0"
            }
            _ => "must be finite",
        }
    }
    /// Lower-case name for messages and reports.
    pub fn name(self) -> &'static str {
        match self {
            ChannelKind::SigmaT => "sigma_t",
            ChannelKind::Gamma => "gamma",
            ChannelKind::AlbedoR => "albedo_r",
            ChannelKind::AlbedoG => "albedo_g",
            ChannelKind::AlbedoB => "albedo_b",
            ChannelKind::SggxXx => "sggx_xx",
            ChannelKind::SggxYy => "sggx_yy",
            ChannelKind::SggxZz => "sggx_zz",
            ChannelKind::SggxXy => "sggx_xy",
            ChannelKind::SggxXz => "sggx_xz",
            ChannelKind::SggxYz => "sggx_yz",
        }
    }
}

/// The values of one channel over the occupied voxels.
///
/// Besides `f32`, a channel can be stored at the precision a scene needs (see the `storage`
/// module): fewer bytes per voxel is fewer bytes read per sample, which is what a
/// marcher through a large grid waits on.
#[derive(Clone, Debug, PartialEq)]
pub enum ChannelData {
    /// The same value in every occupied voxel.
    Constant(f32),
    /// One value per occupied voxel, in payload-slot order.
    PerVoxel(Vec<f32>),
    /// One 8-bit code `q` per occupied voxel, standing for [`unorm8`]`(q, lo, hi)`.
    Unorm8 {
        /// The codes, in payload-slot order.
        values: Vec<u8>,
        /// The value code 0 stands for; finite, at most `hi`.
        lo: f32,
        /// The value code 255 stands for; finite.
        hi: f32,
    },
    /// One 16-bit code `q` per occupied voxel, standing for [`unorm16`]`(q, lo, hi)`.
    Unorm16 {
        /// The codes, in payload-slot order.
        values: Vec<u16>,
        /// The value code 0 stands for; finite, at most `hi`.
        lo: f32,
        /// The value code 65535 stands for; finite.
        hi: f32,
    },
    /// One IEEE-754 binary16 bit pattern per occupied voxel ([`f16_to_f32`]).
    Half(Vec<u16>),
}

/// The value an 8-bit code stands for: `lo + (hi - lo) * (q / 255)`, in this order of `f32`
/// operations (every reader, scalar or in lanes, rounds the same way). With `[lo, hi] = [0, 1]`
/// it is `q / 255` exactly.
#[inline(always)]
#[must_use]
pub fn unorm8(q: u8, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * (f32::from(q) / 255.0)
}

/// The value a 16-bit code stands for: `lo + (hi - lo) * (q / 65535)` (see [`unorm8`]).
#[inline(always)]
#[must_use]
pub fn unorm16(q: u16, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * (f32::from(q) / 65535.0)
}

/// The `f32` value of an IEEE-754 binary16 bit pattern (exact: every half is an `f32`).
#[inline(always)]
#[must_use]
pub fn f16_to_f32(bits: u16) -> f32 {
    half::f16::from_bits(bits).to_f32()
}

impl ChannelData {
    /// The value at payload slot `slot` (NaN past the end).
    #[inline(always)]
    pub fn at(&self, slot: u32) -> f32 {
        let slot = slot as usize;
        match self {
            ChannelData::Constant(v) => *v,
            ChannelData::PerVoxel(values) => values.get(slot).copied().unwrap_or(f32::NAN),
            ChannelData::Unorm8 { values, lo, hi } => {
                values.get(slot).map_or(f32::NAN, |&q| unorm8(q, *lo, *hi))
            }
            ChannelData::Unorm16 { values, lo, hi } => {
                values.get(slot).map_or(f32::NAN, |&q| unorm16(q, *lo, *hi))
            }
            ChannelData::Half(values) => values.get(slot).map_or(f32::NAN, |&b| f16_to_f32(b)),
        }
    }
    /// Values stored (1 for a constant).
    pub fn stored_values(&self) -> usize {
        match self {
            ChannelData::Constant(_) => 1,
            ChannelData::PerVoxel(v) => v.len(),
            ChannelData::Unorm8 { values, .. } => values.len(),
            ChannelData::Unorm16 { values, .. } | ChannelData::Half(values) => values.len(),
        }
    }
    /// Whether one value per occupied voxel is stored (in any precision).
    pub fn is_per_voxel(&self) -> bool {
        !matches!(self, ChannelData::Constant(_))
    }
    /// Every value at `f32`, in slot order (one value for a constant).
    pub fn to_f32(&self) -> Vec<f32> {
        (0..self.stored_values() as u32).map(|slot| self.at(slot)).collect()
    }
    /// Bytes of payload this channel stores.
    pub fn payload_bytes(&self) -> usize {
        match self {
            ChannelData::Constant(_) => 0,
            _ => self.stored_values() * self.bytes_per_voxel(),
        }
    }
    /// Bytes read from this channel per voxel visited (0 for a constant).
    pub fn bytes_per_voxel(&self) -> usize {
        match self {
            ChannelData::Constant(_) => 0,
            ChannelData::PerVoxel(_) => 4,
            ChannelData::Unorm8 { .. } => 1,
            ChannelData::Unorm16 { .. } | ChannelData::Half(_) => 2,
        }
    }
    /// The channel with the values at `slots` appended, in that order, in the same
    /// representation (the second parts of split voxels start as copies of their first parts).
    #[must_use]
    pub fn with_copies(&self, slots: &[u32]) -> ChannelData {
        fn extend<T: Copy>(values: &[T], slots: &[u32]) -> Vec<T> {
            let mut out = values.to_vec();
            out.extend(slots.iter().filter_map(|&s| values.get(s as usize).copied()));
            out
        }
        match self {
            ChannelData::Constant(v) => ChannelData::Constant(*v),
            ChannelData::PerVoxel(v) => ChannelData::PerVoxel(extend(v, slots)),
            ChannelData::Unorm8 { values, lo, hi } => {
                ChannelData::Unorm8 { values: extend(values, slots), lo: *lo, hi: *hi }
            }
            ChannelData::Unorm16 { values, lo, hi } => {
                ChannelData::Unorm16 { values: extend(values, slots), lo: *lo, hi: *hi }
            }
            ChannelData::Half(v) => ChannelData::Half(extend(v, slots)),
        }
    }
    /// `Constant` if all values are equal (bitwise), else `PerVoxel`.
    pub fn compact(values: Vec<f32>) -> ChannelData {
        match values.first() {
            Some(&first) if values.iter().all(|v| v.to_bits() == first.to_bits()) => {
                ChannelData::Constant(first)
            }
            None => ChannelData::Constant(0.0),
            _ => ChannelData::PerVoxel(values),
        }
    }
}

/// An occupied brick: which of its voxels are occupied and where their payload starts.
/// `repr(C)`: the packet traversal reads it as 22 words of 32 bits (`gather`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C)]
pub struct Brick {
    /// Occupancy bits; word `z` holds the `8 x 8` slice at local `z`, bit `x + 8 y`.
    pub mask: [u64; 8],
    /// Payload slot of the brick's first occupied voxel.
    pub first: u32,
    /// Occupied voxels in the words before word `z`.
    pub prefix: [u16; 8],
}

impl Brick {
    /// Whether local voxel `(x, y, z)` (each `0..8`) is occupied.
    #[inline(always)]
    pub fn occupied(&self, x: u32, y: u32, z: u32) -> bool {
        let word = self.mask[(z & 7) as usize];
        word >> ((x & 7) + 8 * (y & 7)) & 1 == 1
    }
    /// Payload slot of local voxel `(x, y, z)`, if occupied.
    #[inline(always)]
    pub fn slot(&self, x: u32, y: u32, z: u32) -> Option<u32> {
        let zi = (z & 7) as usize;
        let word = self.mask[zi];
        let bit = (x & 7) + 8 * (y & 7);
        if word >> bit & 1 == 0 {
            return None;
        }
        let below = (word & ((1u64 << bit) - 1)).count_ones();
        Some(self.first + u32::from(self.prefix[zi]) + below)
    }
    /// Occupied voxels in this brick.
    pub fn count(&self) -> u32 {
        self.mask.iter().map(|w| w.count_ones()).sum()
    }
}

/// Why a grid could not be built or read.
#[derive(Clone, Debug, PartialEq)]
pub enum GridError {
    /// The resolution is zero or above [`MAX_RESOLUTION`].
    Resolution(u64),
    /// A channel was given the wrong number of values.
    Shape {
        /// The channel's name ([`ChannelKind::name`]).
        channel: &'static str,
        /// The count it needs: `n^3` for [`SparseGrid::from_dense`], else
        /// [`SparseGrid::payload_slots`].
        expected: usize,
        /// The count it was given.
        found: usize,
    },
    /// A value is out of its channel's range (NaN, negative `sigma_t`, `gamma` outside `[0, 1]`).
    Value {
        /// The channel's name.
        channel: &'static str,
        /// Where the value is in the slice given: the dense index `i + n (j + n k)` for
        /// [`SparseGrid::from_dense`], the payload slot for [`SparseGrid::set_channel`].
        index: usize,
        /// The value.
        value: f32,
    },
    /// The placement is not finite and positive.
    Placement,
    /// A channel was given twice.
    DuplicateChannel(&'static str),
    /// A brick given to [`BrickBuilder`] lies outside the grid, was given twice, or came with
    /// a number of values other than its occupied voxels.
    Brick {
        /// The brick's coordinates: it covers voxels `8 brick .. 8 brick + 8`.
        brick: [u32; 3],
        /// What is wrong with it, as text for the message.
        problem: &'static str,
    },
    /// A value given to [`BrickBuilder::push`] is outside its channel's range
    /// ([`ChannelKind::accepts`]).
    BrickValue {
        /// The brick's coordinates.
        brick: [u32; 3],
        /// The channel's name.
        channel: &'static str,
        /// The value's position in the slice given, the brick's occupied voxels in bit order.
        index: usize,
        /// The value.
        value: f32,
        /// The range, as text ([`ChannelKind::expected`]).
        expected: &'static str,
    },
    /// A voxel given to [`GridBuilder::try_insert`] lies outside the grid, or one of its
    /// values is outside its channel's range ([`ChannelKind::accepts`]).
    Voxel {
        /// The voxel's index coordinates `(i, j, k)`.
        voxel: [u32; 3],
        /// What is wrong with it, as text for the message.
        problem: String,
    },
    /// A voxel split is invalid ([`crate::split`]).
    Split(SplitError),
    /// Scene bounds that are not finite, not ordered (`lo <= hi` on every axis) or not within
    /// [`WORLD_LIMIT`].
    SceneBounds(SceneBounds),
}

impl fmt::Display for GridError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            GridError::Resolution(n) => write!(f, "resolution {n} is outside 1..={MAX_RESOLUTION}"),
            GridError::Shape { channel, expected, found } => {
                write!(f, "{channel} has {found} values, expected {expected} (n^3)")
            }
            GridError::Value { channel, index, value } => {
                write!(f, "{channel}[{index}] = {value} is out of range")
            }
            GridError::Placement => {
                write!(
                    f,
                    "origin and voxel size must be finite, voxel size positive, and the whole grid within {WORLD_LIMIT:e} of the world's origin"
                )
            }
            GridError::DuplicateChannel(name) => write!(f, "channel {name} given twice"),
            GridError::BrickValue { brick: [x, y, z], channel, index, value, expected } => write!(
                f,
                "brick ({x}, {y}, {z}): {channel} of its occupied voxel {index} (bit order) is {value}: {expected}"
            ),
            GridError::Voxel { voxel: [i, j, k], problem } => {
                write!(f, "voxel ({i}, {j}, {k}): {problem}")
            }
            GridError::Brick { brick: [x, y, z], problem } => {
                write!(f, "brick ({x}, {y}, {z}) {problem}")
            }
            GridError::Split(e) => write!(f, "{e}"),
            GridError::SceneBounds(b) => write!(
                f,
                "scene bounds {:?} to {:?} must be finite, ordered (lo <= hi) and within {WORLD_LIMIT:e} of the world's origin",
                b.lo, b.hi
            ),
        }
    }
}

impl std::error::Error for GridError {}

/// Memory used by a grid, split the way the sparse layout is accounted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MemoryReport {
    /// Resolution `n` of the `n^3` grid.
    pub resolution: u32,
    /// Occupied voxels (a split voxel counts once).
    pub occupied_voxels: u64,
    /// Bricks holding at least one occupied voxel.
    pub occupied_bricks: u64,
    /// Channel values actually stored (a constant channel costs nothing).
    pub payload_bytes: u64,
    /// Brick table plus per-brick masks, offsets and prefix counts, plus the split index.
    pub index_bytes: u64,
}

impl MemoryReport {
    /// All voxels of the dense `n^3` box.
    pub fn dense_voxels(&self) -> u64 {
        u64::from(self.resolution).pow(3)
    }
    /// Percentage of the dense box that is empty.
    pub fn percent_empty(&self) -> f64 {
        100.0 * (1.0 - self.occupied_voxels as f64 / self.dense_voxels() as f64)
    }
    /// Payload plus index: what the sparse layout costs. The interpolation-support bits
    /// derived from the masks (`(b + 2)^3` bits for `b` bricks per axis) are not counted.
    pub fn total_bytes(&self) -> u64 {
        self.payload_bytes + self.index_bytes
    }
}

/// The world box of what a grid was made from, such as the mesh a grid was voxelized from.
///
/// A renderer frames a grid by this box when it is kept, so that the grid and its source get
/// the same default camera: the voxels that touch a surface reach up to a voxel past it, and a
/// camera fitted to them stands further back than one fitted to the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneBounds {
    /// The least corner.
    pub lo: [f32; 3],
    /// The greatest corner.
    pub hi: [f32; 3],
}

impl SceneBounds {
    /// Whether the box can be kept: finite, ordered and within [`WORLD_LIMIT`].
    #[must_use]
    pub fn is_valid(&self) -> bool {
        let inside = |c: f32| c.is_finite() && c.abs() <= WORLD_LIMIT;
        (0..3).all(|a| inside(self.lo[a]) && inside(self.hi[a]) && self.lo[a] <= self.hi[a])
    }
}

/// The sparse grid. Build it with [`SparseGrid::from_dense`] or [`GridBuilder`].
#[derive(Clone, Debug, PartialEq)]
pub struct SparseGrid {
    resolution: u32,
    bricks_per_axis: u32,
    origin: [f32; 3],
    voxel_size: f32,
    brick_table: Vec<u32>,
    bricks: Vec<Brick>,
    occupied: u32,
    sigma_t: ChannelData,
    gamma: ChannelData,
    extra: Vec<(ChannelKind, ChannelData)>,
    /// Voxels cut in two parts; every per-voxel channel holds `occupied + splits` values.
    splits: Splits,
    /// The box of the grid's source, when it is known.
    scene_bounds: Option<SceneBounds>,
    /// Derived from the masks: one bit per brick cell of the halo-padded brick grid
    /// (`(b + 2)^3`, offset 1) saying whether trilinear interpolation can be non-zero there.
    support: Vec<u64>,
}

impl SparseGrid {
    /// A grid from dense arrays of `n^3` values, x fastest then y then z (the layout of a NumPy
    /// array of shape `(nz, ny, nx)`). Voxels with `sigma_t == 0` are empty; `gamma = None`
    /// means exponential everywhere (`gamma = 1`, stored once).
    pub fn from_dense(
        n: u32,
        sigma_t: &[f32],
        gamma: Option<&[f32]>,
    ) -> Result<SparseGrid, GridError> {
        let mut builder = GridBuilder::new(n)?;
        let expected = (n as usize).pow(3);
        if sigma_t.len() != expected {
            return Err(GridError::Shape { channel: "sigma_t", expected, found: sigma_t.len() });
        }
        if let Some(g) = gamma {
            if g.len() != expected {
                return Err(GridError::Shape { channel: "gamma", expected, found: g.len() });
            }
        }
        let mut index = 0usize;
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let s = sigma_t.get(index).copied().unwrap_or(0.0);
                    if !s.is_finite() || s < 0.0 {
                        return Err(GridError::Value { channel: "sigma_t", index, value: s });
                    }
                    if s > 0.0 {
                        let g = gamma.and_then(|g| g.get(index).copied()).unwrap_or(1.0);
                        if !ChannelKind::Gamma.accepts(g) {
                            return Err(GridError::Value { channel: "gamma", index, value: g });
                        }
                        builder.insert(i, j, k, s, g);
                    }
                    index += 1;
                }
            }
        }
        Ok(builder.build())
    }

    /// Resolution `n` of the `n^3` grid.
    #[inline]
    pub fn resolution(&self) -> u32 {
        self.resolution
    }
    /// Bricks along one axis, `ceil(n / 8)`.
    #[inline]
    pub fn bricks_per_axis(&self) -> u32 {
        self.bricks_per_axis
    }
    /// World position of the grid's corner `(0, 0, 0)`.
    #[inline]
    pub fn origin(&self) -> [f32; 3] {
        self.origin
    }
    /// World edge length of a voxel.
    #[inline]
    pub fn voxel_size(&self) -> f32 {
        self.voxel_size
    }
    /// Places the grid at `origin` with voxels of edge `voxel_size` (world units).
    pub fn with_placement(
        mut self,
        origin: [f32; 3],
        voxel_size: f32,
    ) -> Result<SparseGrid, GridError> {
        let far_corner = f64::from(self.resolution) * f64::from(voxel_size);
        let within = |c: f32| f64::from(c).abs() + far_corner <= f64::from(WORLD_LIMIT);
        if !(voxel_size > 0.0 && voxel_size.is_finite() && origin.iter().all(|&c| within(c))) {
            return Err(GridError::Placement);
        }
        self.origin = origin;
        self.voxel_size = voxel_size;
        Ok(self)
    }

    /// The box of the grid's source (a mesh's bounds), kept with the grid and in its file.
    #[inline]
    pub fn scene_bounds(&self) -> Option<SceneBounds> {
        self.scene_bounds
    }

    /// Keeps `bounds` as the box of the grid's source (`None` forgets it).
    ///
    /// # Errors
    /// [`GridError::SceneBounds`] when the box is not finite, ordered and within
    /// [`WORLD_LIMIT`].
    pub fn with_scene_bounds(
        mut self,
        bounds: Option<SceneBounds>,
    ) -> Result<SparseGrid, GridError> {
        if let Some(b) = bounds.filter(|b| !b.is_valid()) {
            return Err(GridError::SceneBounds(b));
        }
        self.scene_bounds = bounds;
        Ok(self)
    }
    /// Occupied voxels.
    #[inline]
    pub fn occupied_voxels(&self) -> u32 {
        self.occupied
    }
    /// The occupied bricks, in brick-id order.
    #[inline]
    pub fn bricks(&self) -> &[Brick] {
        &self.bricks
    }
    /// The dense brick table (x fastest), [`EMPTY_BRICK`] for empty bricks.
    #[inline]
    pub fn brick_table(&self) -> &[u32] {
        &self.brick_table
    }
    /// The brick at brick coordinates `(bx, by, bz)`, if occupied (and inside the grid).
    #[inline(always)]
    pub fn brick(&self, bx: u32, by: u32, bz: u32) -> Option<&Brick> {
        let b = self.bricks_per_axis;
        if bx >= b || by >= b || bz >= b {
            return None;
        }
        let id = *self.brick_table.get((bx + b * (by + b * bz)) as usize)?;
        self.bricks.get(id as usize)
    }
    /// Payload slot of voxel `(i, j, k)`, if occupied.
    #[inline(always)]
    pub fn slot(&self, i: u32, j: u32, k: u32) -> Option<u32> {
        self.brick(i >> 3, j >> 3, k >> 3)?.slot(i, j, k)
    }
    /// Payload slot of the part of voxel `voxel` that holds world point `point` (the voxel's
    /// own slot unless it is split), if the voxel is occupied: what a renderer reads a
    /// scattering event's albedo and phase function from.
    pub fn slot_at(&self, voxel: [u32; 3], point: [f64; 3]) -> Option<u32> {
        let slot = self.slot(voxel[0], voxel[1], voxel[2])?;
        if self.splits.is_empty() {
            return Some(slot);
        }
        let (o, vs) = (self.origin, f64::from(self.voxel_size));
        let u = core::array::from_fn(|a| {
            ((point[a] - f64::from(o[a])) / vs - f64::from(voxel[a])) as f32
        });
        Some(self.splits.part_at(slot, self.occupied, u))
    }
    /// Index coordinates of every occupied voxel, in payload-slot order (entry `s` is the voxel
    /// whose slot is `s`): what per-voxel parameter arrays, such as a fit's, are indexed by.
    pub fn occupied_coordinates(&self) -> Vec<[u32; 3]> {
        let b = self.bricks_per_axis;
        let mut out = vec![[0u32; 3]; self.occupied as usize];
        for (id, &entry) in self.brick_table.iter().enumerate() {
            let Some(brick) = self.bricks.get(entry as usize) else { continue };
            let id = id as u32;
            let corner = [(id % b) * 8, (id / b % b) * 8, (id / (b * b)) * 8];
            for (z, &word) in brick.mask.iter().enumerate() {
                let mut bits = word;
                while bits != 0 {
                    let bit = bits.trailing_zeros();
                    bits &= bits - 1;
                    let local = [bit % 8, bit / 8, z as u32];
                    if let Some(slot) = brick.slot(local[0], local[1], local[2]) {
                        if let Some(o) = out.get_mut(slot as usize) {
                            *o = [corner[0] + local[0], corner[1] + local[1], corner[2] + local[2]];
                        }
                    }
                }
            }
        }
        out
    }
    /// `(sigma_t, gamma)` of voxel `(i, j, k)`; `(0, 1)` for empty voxels and outside the grid.
    #[inline]
    pub fn voxel(&self, i: u32, j: u32, k: u32) -> (f32, f32) {
        match self.slot(i, j, k) {
            Some(slot) => (self.sigma_t.at(slot), self.gamma.at(slot)),
            None => (0.0, 1.0),
        }
    }
    /// The extinction channel.
    #[inline]
    pub fn sigma_t(&self) -> &ChannelData {
        &self.sigma_t
    }
    /// The transmittance-mode channel.
    #[inline]
    pub fn gamma(&self) -> &ChannelData {
        &self.gamma
    }
    /// Further channels (albedo, ...), in the order they were added.
    #[inline]
    pub fn extra_channels(&self) -> &[(ChannelKind, ChannelData)] {
        &self.extra
    }
    /// The channel of `kind`, if the grid has it (`sigma_t` and `gamma` it always has).
    pub fn channel(&self, kind: ChannelKind) -> Option<&ChannelData> {
        match kind {
            ChannelKind::SigmaT => Some(&self.sigma_t),
            ChannelKind::Gamma => Some(&self.gamma),
            _ => self.extra.iter().find(|(k, _)| *k == kind).map(|(_, c)| c),
        }
    }
    /// Every channel's kind: `sigma_t`, `gamma`, then the others in the order they were added.
    pub fn channel_kinds(&self) -> Vec<ChannelKind> {
        let first = [ChannelKind::SigmaT, ChannelKind::Gamma];
        first.into_iter().chain(self.extra.iter().map(|(k, _)| *k)).collect()
    }
    /// Channel `kind` at voxel `(i, j, k)`; `None` for an empty voxel or a missing channel.
    #[inline]
    pub fn value(&self, kind: ChannelKind, i: u32, j: u32, k: u32) -> Option<f32> {
        Some(self.channel(kind)?.at(self.slot(i, j, k)?))
    }
    /// The SGGX matrix channels in [`SGGX_CHANNELS`] order, if the grid has all six.
    pub fn sggx(&self) -> Option<[&ChannelData; 6]> {
        let [a, b, c, d, e, f] = SGGX_CHANNELS.map(|kind| self.channel(kind));
        Some([a?, b?, c?, d?, e?, f?])
    }
    /// Adds a channel of one value per payload slot ([`Self::payload_slots`], in slot order),
    /// stored once if constant.
    pub fn add_channel(&mut self, kind: ChannelKind, values: Vec<f32>) -> Result<(), GridError> {
        if matches!(kind, ChannelKind::SigmaT | ChannelKind::Gamma)
            || self.extra.iter().any(|(k, _)| *k == kind)
        {
            return Err(GridError::DuplicateChannel(kind.name()));
        }
        self.check_length(kind, values.len())?;
        self.extra.push((kind, ChannelData::compact(values)));
        Ok(())
    }
    fn check_length(&self, kind: ChannelKind, found: usize) -> Result<(), GridError> {
        let expected = self.payload_slots() as usize;
        if found == expected {
            Ok(())
        } else {
            Err(GridError::Shape { channel: kind.name(), expected, found })
        }
    }
    /// Replaces the values of channel `kind` (one per payload slot, stored once if constant).
    /// `sigma_t` must stay finite and positive, `gamma` in `[0, 1]`, the others finite.
    pub fn set_channel(&mut self, kind: ChannelKind, values: Vec<f32>) -> Result<(), GridError> {
        self.check_length(kind, values.len())?;
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, &v)| !kind.accepts(v)) {
            return Err(GridError::Value { channel: kind.name(), index, value });
        }
        let data = ChannelData::compact(values);
        match kind {
            ChannelKind::SigmaT => self.sigma_t = data,
            ChannelKind::Gamma => self.gamma = data,
            _ => match self.extra.iter_mut().find(|(k, _)| *k == kind) {
                Some((_, c)) => *c = data,
                None => self.extra.push((kind, data)),
            },
        }
        Ok(())
    }
    /// The split voxels ([`crate::split`]).
    #[inline(always)]
    pub fn splits(&self) -> &Splits {
        &self.splits
    }
    /// Payload slots: one per occupied voxel plus one per split voxel's second part.
    #[inline]
    pub fn payload_slots(&self) -> u32 {
        self.occupied + self.splits.len()
    }
    /// Splits the voxels of `list` (first-part slot and plane, any order) in two; each second
    /// part starts with a copy of its voxel's values in every channel. A grid already split
    /// keeps its splits only if `list` holds them.
    pub fn split(self, list: Vec<(u32, SplitPlane)>) -> Result<SparseGrid, GridError> {
        let mut grid = self.without_splits();
        grid.splits = Splits::new(grid.occupied, list).map_err(GridError::Split)?;
        let primary = grid.splits.primary().to_vec();
        grid.map_channels(|_, data| Ok(data.with_copies(&primary)))
    }
    /// The grid with every voxel whole again: each voxel keeps its first part's values.
    #[must_use]
    pub fn without_splits(mut self) -> SparseGrid {
        if self.splits.is_empty() {
            return self;
        }
        let occupied = self.occupied;
        self.splits = Splits::default();
        let keep = |data: &ChannelData| match truncated(data, occupied as usize) {
            ChannelData::PerVoxel(v) => ChannelData::compact(v),
            other => other,
        };
        self.sigma_t = keep(&self.sigma_t);
        self.gamma = keep(&self.gamma);
        for (_, data) in &mut self.extra {
            *data = keep(data);
        }
        self
    }
    /// Whether trilinear interpolation (voxel centres at `i + 1/2`, empty voxels 0) can be
    /// non-zero anywhere in brick cell `(cx, cy, cz)`, which covers voxel coordinates
    /// `[8c, 8c + 8)` per axis. Cells `-1` and `b` (one past the last brick) are valid too,
    /// since interpolation reaches half a voxel outside the grid; anything further is `false`.
    /// A fixed-step marcher skips cells where this is false without changing its result.
    #[inline(always)]
    pub fn interpolation_support(&self, cx: i32, cy: i32, cz: i32) -> bool {
        let padded = self.bricks_per_axis as i64 + 2;
        let (x, y, z) = (i64::from(cx) + 1, i64::from(cy) + 1, i64::from(cz) + 1);
        if !(0..padded).contains(&x) || !(0..padded).contains(&y) || !(0..padded).contains(&z) {
            return false;
        }
        let index = (x + padded * (y + padded * z)) as usize;
        self.support.get(index / 64).is_some_and(|w| w >> (index % 64) & 1 == 1)
    }
    /// The grid with every channel replaced by `f(kind, channel)` (what the storage
    /// conversions build on: the layout stays, only the payload's representation changes).
    pub(crate) fn map_channels(
        mut self,
        mut f: impl FnMut(ChannelKind, &ChannelData) -> Result<ChannelData, GridError>,
    ) -> Result<SparseGrid, GridError> {
        self.sigma_t = f(ChannelKind::SigmaT, &self.sigma_t)?;
        self.gamma = f(ChannelKind::Gamma, &self.gamma)?;
        for (kind, data) in &mut self.extra {
            *data = f(*kind, data)?;
        }
        Ok(self)
    }
    /// Bytes of payload read when visiting one occupied voxel for `(sigma_t, gamma)`.
    #[inline]
    pub fn bytes_per_voxel_visit(&self) -> usize {
        self.sigma_t.bytes_per_voxel() + self.gamma.bytes_per_voxel()
    }

    /// Memory split into payload and index.
    pub fn memory(&self) -> MemoryReport {
        let payload = self.sigma_t.payload_bytes()
            + self.gamma.payload_bytes()
            + self.extra.iter().map(|(_, c)| c.payload_bytes()).sum::<usize>();
        let index = self.brick_table.len() * 4
            + self.bricks.len() * core::mem::size_of::<Brick>()
            + self.splits.index_bytes();
        MemoryReport {
            resolution: self.resolution,
            occupied_voxels: u64::from(self.occupied),
            occupied_bricks: self.bricks.len() as u64,
            payload_bytes: payload as u64,
            index_bytes: index as u64,
        }
    }

    /// Assembles a grid from parts already validated by the file reader.
    pub(crate) fn from_parts(parts: GridParts) -> Result<SparseGrid, GridError> {
        let GridParts {
            resolution,
            origin,
            voxel_size,
            brick_table,
            bricks,
            sigma_t,
            gamma,
            extra,
            splits,
            scene_bounds,
        } = parts;
        let bricks_per_axis = resolution.div_ceil(BRICK_EDGE);
        let occupied = bricks.iter().map(Brick::count).sum();
        let support = interpolation_support(bricks_per_axis, &brick_table, &bricks);
        SparseGrid {
            resolution,
            bricks_per_axis,
            origin: [0.0; 3],
            voxel_size: 1.0,
            brick_table,
            bricks,
            occupied,
            sigma_t,
            gamma,
            extra,
            splits,
            scene_bounds: None,
            support,
        }
        .with_placement(origin, voxel_size)?
        .with_scene_bounds(scene_bounds)
    }
}

/// The raw parts of a grid (what the file format stores).
#[derive(Clone, Debug)]
pub(crate) struct GridParts {
    pub resolution: u32,
    pub origin: [f32; 3],
    pub voxel_size: f32,
    pub brick_table: Vec<u32>,
    pub bricks: Vec<Brick>,
    pub sigma_t: ChannelData,
    pub gamma: ChannelData,
    pub extra: Vec<(ChannelKind, ChannelData)>,
    pub splits: Splits,
    pub scene_bounds: Option<SceneBounds>,
}

/// Collects occupied voxels in any order and packs them into a [`SparseGrid`].
#[derive(Clone, Debug)]
pub struct GridBuilder {
    resolution: u32,
    voxels: Vec<(u64, f32, f32)>,
}

impl GridBuilder {
    /// An empty `n^3` grid.
    pub fn new(n: u32) -> Result<GridBuilder, GridError> {
        if n == 0 || n > MAX_RESOLUTION {
            return Err(GridError::Resolution(u64::from(n)));
        }
        Ok(GridBuilder { resolution: n, voxels: Vec::new() })
    }
    /// As [`GridBuilder::insert`], for values from outside the program (an embedder's own
    /// data): a voxel outside the grid, a `sigma_t` that is not finite and > 0 or a `gamma`
    /// outside `[0, 1]` is refused with the voxel and the value named, instead of being
    /// dropped (coordinates, `sigma_t <= 0`) or kept for the marchers to turn into NaN.
    pub fn try_insert(
        &mut self,
        i: u32,
        j: u32,
        k: u32,
        sigma_t: f32,
        gamma: f32,
    ) -> Result<(), GridError> {
        let n = self.resolution;
        let refuse = |problem: String| Err(GridError::Voxel { voxel: [i, j, k], problem });
        if i >= n || j >= n || k >= n {
            return refuse(format!("outside the {n}^3 grid"));
        }
        for (kind, value) in [(ChannelKind::SigmaT, sigma_t), (ChannelKind::Gamma, gamma)] {
            if !kind.accepts(value) {
                return refuse(format!("{} is {value}: {}", kind.name(), kind.expected()));
            }
        }
        self.insert(i, j, k, sigma_t, gamma);
        Ok(())
    }
    /// Sets voxel `(i, j, k)` (later inserts of the same voxel win). Coordinates outside the grid
    /// and `sigma_t <= 0` are ignored, and the values are not checked: this is the builder's
    /// path for values the program made itself; [`GridBuilder::try_insert`] checks them.
    pub fn insert(&mut self, i: u32, j: u32, k: u32, sigma_t: f32, gamma: f32) {
        let n = self.resolution;
        if i < n && j < n && k < n && sigma_t > 0.0 {
            self.voxels.push((self.key(i, j, k), sigma_t, gamma));
        }
    }
    /// Sort key: brick id (x fastest) then local index, so payload follows brick order. In
    /// `u64`: a 2048^3 grid has 2^33 voxels.
    fn key(&self, i: u32, j: u32, k: u32) -> u64 {
        let b = u64::from(self.resolution.div_ceil(BRICK_EDGE));
        let brick = u64::from(i >> 3) + b * (u64::from(j >> 3) + b * u64::from(k >> 3));
        brick * BRICK_VOXELS as u64 + u64::from((i & 7) + 8 * (j & 7) + 64 * (k & 7))
    }
    /// Packs the voxels.
    pub fn build(mut self) -> SparseGrid {
        // Stable sort keeps insertion order among duplicates; keep the last of each key, in
        // place (a copy would double the builder's peak memory).
        self.voxels.sort_by_key(|v| v.0);
        self.voxels.dedup_by(|later, kept| {
            let same = later.0 == kept.0;
            if same {
                *kept = *later;
            }
            same
        });
        let mut bricks: Vec<(u32, [u64; 8])> = Vec::new();
        for &(key, _, _) in &self.voxels {
            let id = (key / BRICK_VOXELS as u64) as u32;
            let local = (key % BRICK_VOXELS as u64) as usize;
            if bricks.last().is_none_or(|&(last, _)| last != id) {
                bricks.push((id, [0; 8]));
            }
            if let Some((_, mask)) = bricks.last_mut() {
                mask[local / 64] |= 1u64 << (local % 64);
            }
        }
        let sigma_t = self.voxels.iter().map(|v| v.1).collect();
        let gamma = self.voxels.iter().map(|v| v.2).collect();
        pack(self.resolution, &bricks, sigma_t, gamma)
    }
}

/// The grid of `bricks` (ids ascending, x fastest, each with its occupancy) whose occupied
/// voxels' values are `sigma_t` and `gamma` in brick order, then bit order: the one place both
/// builders make a [`SparseGrid`].
fn pack(n: u32, bricks: &[(u32, [u64; 8])], sigma_t: Vec<f32>, gamma: Vec<f32>) -> SparseGrid {
    let b = n.div_ceil(BRICK_EDGE);
    let mut brick_table = vec![EMPTY_BRICK; (b as usize).pow(3)];
    let mut packed = Vec::with_capacity(bricks.len());
    let mut first = 0u32;
    for &(id, mask) in bricks {
        if let Some(entry) = brick_table.get_mut(id as usize) {
            *entry = packed.len() as u32;
        }
        let mut prefix = [0u16; 8];
        let mut running = 0u16;
        for (p, word) in prefix.iter_mut().zip(mask) {
            *p = running;
            running += word.count_ones() as u16;
        }
        packed.push(Brick { mask, first, prefix });
        first += u32::from(running);
    }
    let support = interpolation_support(b, &brick_table, &packed);
    SparseGrid {
        resolution: n,
        bricks_per_axis: b,
        origin: [0.0; 3],
        voxel_size: 1.0 / n as f32,
        brick_table,
        bricks: packed,
        occupied: first,
        sigma_t: ChannelData::compact(sigma_t),
        gamma: ChannelData::compact(gamma),
        extra: Vec::new(),
        splits: Splits::default(),
        scene_bounds: None,
        support,
    }
}

/// The first `len` values of a per-voxel channel, in its representation.
fn truncated(data: &ChannelData, len: usize) -> ChannelData {
    match data {
        ChannelData::Constant(v) => ChannelData::Constant(*v),
        ChannelData::PerVoxel(v) => ChannelData::PerVoxel(v[..len.min(v.len())].to_vec()),
        ChannelData::Unorm8 { values, lo, hi } => ChannelData::Unorm8 {
            values: values[..len.min(values.len())].to_vec(),
            lo: *lo,
            hi: *hi,
        },
        ChannelData::Unorm16 { values, lo, hi } => ChannelData::Unorm16 {
            values: values[..len.min(values.len())].to_vec(),
            lo: *lo,
            hi: *hi,
        },
        ChannelData::Half(v) => ChannelData::Half(v[..len.min(v.len())].to_vec()),
    }
}

/// Collects whole bricks and packs them into a [`SparseGrid`], for input that already comes in
/// `8^3` blocks (OpenVDB's leaves): no per-voxel sort and no copy of every voxel, which were
/// two thirds of a `.vdb` import's time with [`GridBuilder`].
#[derive(Clone, Debug)]
pub struct BrickBuilder {
    resolution: u32,
    /// Brick id (x fastest), occupancy, and where its values start.
    bricks: Vec<(u32, [u64; 8], usize)>,
    sigma_t: Vec<f32>,
    gamma: Vec<f32>,
}

impl BrickBuilder {
    /// An empty `n^3` grid.
    pub fn new(n: u32) -> Result<BrickBuilder, GridError> {
        if n == 0 || n > MAX_RESOLUTION {
            return Err(GridError::Resolution(u64::from(n)));
        }
        Ok(BrickBuilder {
            resolution: n,
            bricks: Vec::new(),
            sigma_t: Vec::new(),
            gamma: Vec::new(),
        })
    }

    /// Adds brick `brick` (brick coordinates, voxels `8 brick .. 8 brick + 8`) with the voxels
    /// `mask` marks (bit `x + 8 y` of word `z`, as [`Brick::mask`]) and their values in bit
    /// order. An empty mask adds nothing; a brick may be given once. Values outside their
    /// channel's range ([`ChannelKind::accepts`]: `sigma_t` finite and > 0, since the mask says
    /// the voxel is occupied; `gamma` in `[0, 1]`) are refused, naming the brick and the value,
    /// so a grid built here holds nothing the marchers would turn into NaN.
    pub fn push(
        &mut self,
        brick: [u32; 3],
        mask: [u64; 8],
        sigma_t: &[f32],
        gamma: &[f32],
    ) -> Result<(), GridError> {
        let count = mask.iter().map(|w| w.count_ones() as usize).sum::<usize>();
        if count == 0 {
            return Ok(());
        }
        let n = self.resolution;
        let b = n.div_ceil(BRICK_EDGE);
        if brick.iter().any(|&c| c >= b) {
            return Err(GridError::Brick { brick, problem: "lies outside the grid" });
        }
        if sigma_t.len() != count || gamma.len() != count {
            return Err(GridError::Brick {
                brick,
                problem: "has a value count other than its voxel count",
            });
        }
        // The last brick along an axis may reach past n: none of its voxels there may be set.
        for (axis, &c) in brick.iter().enumerate() {
            let inside = n - c * BRICK_EDGE;
            if inside < BRICK_EDGE {
                let outside = (0..512u32).filter(|&l| [l % 8, l / 8 % 8, l / 64][axis] >= inside);
                if outside.into_iter().any(|l| mask[(l / 64) as usize] >> (l % 64) & 1 == 1) {
                    return Err(GridError::Brick {
                        brick,
                        problem: "marks voxels outside the grid",
                    });
                }
            }
        }
        for (kind, values) in [(ChannelKind::SigmaT, sigma_t), (ChannelKind::Gamma, gamma)] {
            if let Some((index, &value)) =
                values.iter().enumerate().find(|(_, &v)| !kind.accepts(v))
            {
                let (channel, expected) = (kind.name(), kind.expected());
                return Err(GridError::BrickValue { brick, channel, index, value, expected });
            }
        }
        let id = brick[0] + b * (brick[1] + b * brick[2]);
        self.bricks.push((id, mask, self.sigma_t.len()));
        self.sigma_t.extend_from_slice(sigma_t);
        self.gamma.extend_from_slice(gamma);
        Ok(())
    }

    /// Packs the bricks.
    pub fn build(mut self) -> Result<SparseGrid, GridError> {
        let b = self.resolution.div_ceil(BRICK_EDGE);
        self.bricks.sort_unstable_by_key(|e| e.0);
        if let Some(w) = self.bricks.windows(2).find(|w| w[0].0 == w[1].0) {
            let id = w[0].0;
            return Err(GridError::Brick {
                brick: [id % b, id / b % b, id / b / b],
                problem: "was given twice",
            });
        }
        // Bricks pushed in id order already have their values in brick order.
        let in_order = self.bricks.windows(2).all(|w| w[0].2 < w[1].2);
        let (sigma_t, gamma) = if in_order {
            (self.sigma_t, self.gamma)
        } else {
            let mut sigma_t = Vec::with_capacity(self.sigma_t.len());
            let mut gamma = Vec::with_capacity(self.gamma.len());
            for &(_, mask, start) in &self.bricks {
                let end = start + mask.iter().map(|w| w.count_ones() as usize).sum::<usize>();
                sigma_t.extend_from_slice(&self.sigma_t[start..end]);
                gamma.extend_from_slice(&self.gamma[start..end]);
            }
            (sigma_t, gamma)
        };
        let bricks: Vec<(u32, [u64; 8])> =
            self.bricks.iter().map(|&(id, mask, _)| (id, mask)).collect();
        Ok(pack(self.resolution, &bricks, sigma_t, gamma))
    }
}

/// The dilated brick mask behind [`SparseGrid::interpolation_support`]: brick cell `c` (over
/// `-1..=b` per axis) is set when some occupied voxel lies within one voxel of it, i.e. in the
/// voxel range `8c - 1 ..= 8c + 8`. Trilinear interpolation with voxel centres at `i + 1/2`
/// reads voxels `floor(x - 1/2)` and the next one, so a sample anywhere in a cell that is not
/// set reads only empty voxels and is exactly zero.
fn interpolation_support(b: u32, brick_table: &[u32], bricks: &[Brick]) -> Vec<u64> {
    let padded = b as usize + 2;
    let mut bits = vec![0u64; (padded * padded * padded).div_ceil(64)];
    let b = b as usize;
    for bz in 0..b {
        for by in 0..b {
            for bx in 0..b {
                let Some(brick) =
                    brick_table.get(bx + b * (by + b * bz)).and_then(|&id| bricks.get(id as usize))
                else {
                    continue;
                };
                // Which of the 27 neighbour cells an occupied voxel of this brick reaches:
                // offset -1 on an axis needs local coordinate 0, offset +1 needs 7.
                let mut reach = 0u32;
                for (z, &word) in brick.mask.iter().enumerate() {
                    let mut w = word;
                    while w != 0 {
                        let bit = w.trailing_zeros() as usize;
                        w &= w - 1;
                        let local = [bit & 7, bit >> 3, z];
                        let sets = local.map(|c| [c == 0, true, c == 7]);
                        for (dz, &oz) in sets[2].iter().enumerate() {
                            for (dy, &oy) in sets[1].iter().enumerate() {
                                for (dx, &ox) in sets[0].iter().enumerate() {
                                    if ox && oy && oz {
                                        reach |= 1 << (dx + 3 * (dy + 3 * dz));
                                    }
                                }
                            }
                        }
                    }
                }
                for d in 0..27usize {
                    if reach >> d & 1 == 1 {
                        // Cell (bx + dx - 1) sits at padded index (bx + dx).
                        let (cx, cy, cz) = (bx + d % 3, by + (d / 3) % 3, bz + d / 9);
                        let index = cx + padded * (cy + padded * cz);
                        if let Some(word) = bits.get_mut(index / 64) {
                            *word |= 1 << (index % 64);
                        }
                    }
                }
            }
        }
    }
    bits
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A deterministic pseudo-random dense grid: ~`fill` of the voxels occupied.
    fn dense(n: u32, fill: f64, seed: u64) -> (Vec<f32>, Vec<f32>) {
        let mut s = seed | 1;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let total = (n as usize).pow(3);
        let mut sigma = vec![0.0; total];
        let mut gamma = vec![0.0; total];
        for (s, g) in sigma.iter_mut().zip(gamma.iter_mut()) {
            if next() < fill {
                *s = (0.1 + 10.0 * next()) as f32;
                *g = next() as f32;
            }
        }
        (sigma, gamma)
    }

    #[test]
    fn lookups_match_the_dense_arrays() {
        for &(n, fill) in &[(1u32, 1.0), (7, 0.3), (8, 0.05), (13, 0.5), (24, 0.4), (33, 0.02)] {
            let (sigma, gamma) = dense(n, fill, u64::from(n) * 31);
            let grid = SparseGrid::from_dense(n, &sigma, Some(&gamma)).unwrap();
            let mut occupied = 0;
            for k in 0..n {
                for j in 0..n {
                    for i in 0..n {
                        let idx = (i + n * (j + n * k)) as usize;
                        let (s, g) = grid.voxel(i, j, k);
                        if sigma[idx] > 0.0 {
                            occupied += 1;
                            assert_eq!((s, g), (sigma[idx], gamma[idx]), "n={n} ({i},{j},{k})");
                        } else {
                            assert_eq!(grid.slot(i, j, k), None);
                            assert_eq!((s, g), (0.0, 1.0));
                        }
                    }
                }
            }
            assert_eq!(grid.occupied_voxels(), occupied);
            assert_eq!(grid.voxel(n, 0, 0), (0.0, 1.0));
            assert_eq!(grid.voxel(u32::MAX, u32::MAX, 0), (0.0, 1.0));
        }
    }

    #[test]
    fn memory_is_payload_plus_index() {
        let n = 64;
        let (sigma, gamma) = dense(n, 0.02, 5);
        let grid = SparseGrid::from_dense(n, &sigma, Some(&gamma)).unwrap();
        let m = grid.memory();
        assert_eq!(m.payload_bytes, m.occupied_voxels * 8);
        let bricks = u64::from(n / 8).pow(3);
        assert_eq!(
            m.index_bytes,
            bricks * 4 + m.occupied_bricks * core::mem::size_of::<Brick>() as u64
        );
        assert!(m.percent_empty() > 97.0 && m.percent_empty() < 99.0);
    }

    #[test]
    fn constant_channels_are_stored_once() {
        let n = 16;
        let (sigma, _) = dense(n, 0.3, 9);
        let exp_only = SparseGrid::from_dense(n, &sigma, None).unwrap();
        assert_eq!(exp_only.gamma(), &ChannelData::Constant(1.0));
        assert_eq!(exp_only.memory().payload_bytes, u64::from(exp_only.occupied_voxels()) * 4);
        assert_eq!(exp_only.bytes_per_voxel_visit(), 4);
        let flat = vec![2.5f32; (n as usize).pow(3)];
        let solid = SparseGrid::from_dense(n, &flat, None).unwrap();
        assert_eq!(solid.memory().payload_bytes, 0);
        assert_eq!(solid.voxel(3, 4, 5), (2.5, 1.0));
    }

    #[test]
    fn bad_input_is_rejected_with_the_reason() {
        assert_eq!(GridBuilder::new(0).unwrap_err(), GridError::Resolution(0));
        assert!(matches!(
            SparseGrid::from_dense(2, &[1.0; 7], None),
            Err(GridError::Shape { found: 7, .. })
        ));
        let mut s = vec![0.0; 8];
        s[3] = f32::NAN;
        assert!(matches!(
            SparseGrid::from_dense(2, &s, None),
            Err(GridError::Value { index: 3, .. })
        ));
        s[3] = -1.0;
        assert!(SparseGrid::from_dense(2, &s, None).is_err());
        let g = vec![1.5; 8];
        assert!(matches!(
            SparseGrid::from_dense(2, &[1.0; 8], Some(&g)),
            Err(GridError::Value { channel: "gamma", .. })
        ));
        let grid = SparseGrid::from_dense(2, &[1.0; 8], None).unwrap();
        assert_eq!(grid.clone().with_placement([0.0; 3], 0.0).unwrap_err(), GridError::Placement);
    }

    #[test]
    fn builder_keeps_the_last_insert() {
        let mut b = GridBuilder::new(4).unwrap();
        b.insert(1, 2, 3, 1.0, 0.5);
        b.insert(1, 2, 3, 2.0, 0.25);
        b.insert(9, 0, 0, 1.0, 1.0);
        let grid = b.build();
        assert_eq!(grid.occupied_voxels(), 1);
        assert_eq!(grid.voxel(1, 2, 3), (2.0, 0.25));
    }

    #[test]
    fn the_largest_grid_places_its_far_corners() {
        // 2048^3 = 2^33 voxels: keys past u32 (brick 256^3 - 1 times 512).
        let n = MAX_RESOLUTION;
        let mut b = GridBuilder::new(n).unwrap();
        let corners =
            [[0, 0, 0], [n - 1, 0, 0], [0, n - 1, n - 1], [n - 1, n - 1, n - 1], [1700, 900, 2000]];
        for (v, c) in corners.iter().enumerate() {
            b.insert(c[0], c[1], c[2], 1.0 + v as f32, 1.0);
        }
        let grid = b.build();
        assert_eq!(grid.occupied_voxels(), corners.len() as u32);
        for (v, c) in corners.iter().enumerate() {
            assert_eq!(grid.voxel(c[0], c[1], c[2]).0, 1.0 + v as f32, "{c:?}");
        }
    }

    #[test]
    fn brick_builder_packs_bricks_in_any_order() {
        let mut b = BrickBuilder::new(20).unwrap();
        // Brick (2, 0, 0) first, then (0, 1, 0): payload must end up in brick order.
        let mut m1 = [0u64; 8];
        m1[3] = 1 << (2 + 8); // local (x, y, z) = (2, 1, 3): bit x + 8 y of word z
        b.push([2, 0, 0], m1, &[5.0], &[0.5]).unwrap();
        let mut m0 = [0u64; 8];
        m0[0] = 0b11; // local (0, 0, 0) and (1, 0, 0)
        b.push([0, 1, 0], m0, &[1.0, 2.0], &[1.0, 0.25]).unwrap();
        b.push([1, 1, 1], [0; 8], &[], &[]).unwrap();
        let grid = b.build().unwrap();
        assert_eq!(grid.occupied_voxels(), 3);
        assert_eq!(grid.voxel(18, 1, 3), (5.0, 0.5));
        assert_eq!(grid.voxel(0, 8, 0), (1.0, 1.0));
        assert_eq!(grid.voxel(1, 8, 0), (2.0, 0.25));
        let mut voxel_built = GridBuilder::new(20).unwrap();
        voxel_built.insert(18, 1, 3, 5.0, 0.5);
        voxel_built.insert(0, 8, 0, 1.0, 1.0);
        voxel_built.insert(1, 8, 0, 2.0, 0.25);
        assert_eq!(grid, voxel_built.build(), "the same grid as voxel by voxel");
    }

    #[test]
    fn brick_builder_refuses_bad_bricks() {
        let one = {
            let mut m = [0u64; 8];
            m[0] = 1;
            m
        };
        let mut b = BrickBuilder::new(20).unwrap();
        assert!(b.push([3, 0, 0], one, &[1.0], &[1.0]).is_err(), "past the grid");
        assert!(b.push([0, 0, 0], one, &[1.0, 2.0], &[1.0, 1.0]).is_err(), "value count");
        // Brick 2 along x covers voxels 16..24 of a 20-voxel grid: local x = 4 is voxel 20.
        let mut edge = [0u64; 8];
        edge[0] = 1 << 4;
        assert!(b.push([2, 0, 0], edge, &[1.0], &[1.0]).is_err(), "a voxel outside the grid");
        b.push([0, 0, 0], one, &[1.0], &[1.0]).unwrap();
        b.push([0, 0, 0], one, &[1.0], &[1.0]).unwrap();
        assert!(b.build().is_err(), "a brick twice");
    }

    #[test]
    fn try_insert_refuses_what_insert_would_drop_or_keep_unchecked() {
        let cases = [
            ([4, 0, 0], 1.0, 1.0, "voxel (4, 0, 0): outside the 4^3 grid"),
            ([0, 0, 9], 1.0, 1.0, "voxel (0, 0, 9): outside the 4^3 grid"),
            ([1, 2, 3], 0.0, 1.0, "voxel (1, 2, 3): sigma_t is 0: must be finite and > 0"),
            ([1, 2, 3], f32::NAN, 1.0, "sigma_t is NaN"),
            ([1, 2, 3], f32::INFINITY, 1.0, "sigma_t is inf"),
            ([1, 2, 3], 1.0, -0.5, "voxel (1, 2, 3): gamma is -0.5: outside [0, 1]"),
            ([1, 2, 3], 1.0, f32::NAN, "gamma is NaN"),
        ];
        for ([i, j, k], s, g, message) in cases {
            let mut b = GridBuilder::new(4).unwrap();
            let e = b.try_insert(i, j, k, s, g).unwrap_err().to_string();
            assert!(e.contains(message), "{e}");
            assert_eq!(b.build().occupied_voxels(), 0, "{message}: nothing was kept");
        }
        let mut b = GridBuilder::new(4).unwrap();
        b.try_insert(3, 3, 3, f32::MIN_POSITIVE, 0.0).unwrap();
        b.try_insert(0, 0, 0, f32::MAX, 1.0).unwrap();
        let grid = b.build();
        assert_eq!(grid.voxel(3, 3, 3), (f32::MIN_POSITIVE, 0.0));
        assert_eq!(grid.voxel(0, 0, 0), (f32::MAX, 1.0));
    }

    #[test]
    fn brick_builder_refuses_values_the_marchers_cannot_take() {
        let two = {
            let mut m = [0u64; 8];
            m[1] = 0b11;
            m
        };
        let cases: [(&[f32], &[f32], &str); 6] = [
            (&[1.0, f32::NAN], &[1.0, 1.0], "sigma_t of its occupied voxel 1 (bit order) is NaN"),
            (&[0.0, 1.0], &[1.0, 1.0], "sigma_t of its occupied voxel 0 (bit order) is 0"),
            (&[1.0, -2.0], &[1.0, 1.0], "is -2: must be finite and > 0"),
            (&[f32::INFINITY, 1.0], &[1.0, 1.0], "is inf: must be finite and > 0"),
            (&[1.0, 1.0], &[1.5, 0.0], "gamma of its occupied voxel 0 (bit order) is 1.5"),
            (&[1.0, 1.0], &[0.0, f32::NAN], "gamma of its occupied voxel 1 (bit order) is NaN"),
        ];
        for (sigma_t, gamma, message) in cases {
            let mut b = BrickBuilder::new(16).unwrap();
            let e = b.push([1, 0, 1], two, sigma_t, gamma).unwrap_err().to_string();
            assert!(e.starts_with("brick (1, 0, 1): ") && e.contains(message), "{e}");
        }
        let mut b = BrickBuilder::new(16).unwrap();
        b.push([1, 0, 1], two, &[f32::MIN_POSITIVE, f32::MAX], &[0.0, 1.0]).unwrap();
        assert_eq!(b.build().unwrap().occupied_voxels(), 2, "the range's ends are accepted");
    }
}
