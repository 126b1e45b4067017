//! NanoVDB export: a grid's channels as named grids of one `.nvdb` file, so that renderers and
//! tools that read NanoVDB (the OpenVDB tools, Blender, GPU ray marchers) can load our grids.
//!
//! # What is written
//!
//! One file segment (codec NONE) holding, in this order:
//!
//! - `sigma_t`: a float grid of class fog volume, background 0, whose active voxels are the
//!   occupied voxels of the grid;
//! - `gamma`: a float grid with the same active voxels (class unknown: it is not a density),
//!   unless the grid's gamma is the constant 1, where the grid is exponential everywhere and the
//!   grid would only say so at the cost of a copy of the tree;
//! - `albedo`: a Vec3f grid (red, green, blue) with the same active voxels, if the grid has any
//!   albedo channel; a missing component is [`MISSING_ALBEDO`], what the renderer uses.
//!
//! The SGGX channels are not exported: NanoVDB has no value type for a symmetric matrix, and six
//! loose float grids would be read by no NanoVDB consumer as direction-dependent extinction.
//!
//! # Placement
//!
//! NanoVDB, like OpenVDB, puts voxel `(i, j, k)`'s value at the index point `(i, j, k)`: values
//! are cell-centred. Our voxel `(i, j, k)` covers `origin + [i, i+1) x [j, j+1) x [k, k+1) *
//! voxel_size`, so the NanoVDB index is our index and the map (index to world, in both its
//! `f32` and its `f64` matrices) is `world = voxel_size * ijk + origin + voxel_size / 2`: a
//! uniform scale and a translation, which puts index point `(i, j, k)` at our voxel's centre.
//! The world bounding box follows NanoVDB's own definition, the map of the index box
//! `[min, max + 1]` (`GridStats.h`), which every NanoVDB file has and its tools recompute: it
//! lies half a voxel towards `+` of the occupied voxels' cells, which are the map of
//! `[i - 1/2, i + 1/2]`.
//!
//! # Layout
//!
//! The target is NanoVDB 32.4 (OpenVDB 10.0), whose headers (`NanoVDB.h`, `util/IO.h`,
//! `util/GridChecksum.h`, `util/GridStats.h`) are the specification followed here: the file
//! header and one metadata record plus name per grid, then each grid's buffer, `[GridData 672 B]
//! [TreeData 64 B][RootData][root tiles][upper nodes 32^3][lower nodes 16^3][leaves 8^3]`,
//! breadth-first, every node 32-byte aligned. Our bricks are NanoVDB's leaves (8^3, brick `b`
//! covering voxels `8b .. 8b + 8`), so one occupied brick is one leaf. Every byte is written
//! explicitly, little-endian. The statistics (bounding boxes, minimum, maximum, average and
//! standard deviation per node; for a Vec3f grid those of the squared length, as NanoVDB keeps
//! them) and the checksum (two CRC-32s: grid, tree and root; then every node) are computed in
//! the order and precision of `gridStats` and `updateChecksum` with full mode, so that NanoVDB's
//! tools, recomputing them, find the same bytes and `nanovdb_validate` checks every node.

use std::io::{self, Write};
use std::ops::Range;
use std::path::Path;

use crate::atomic_file;
use crate::sparse::{ChannelData, ChannelKind, SparseGrid, BRICK_EDGE};

/// `"NanoVDB0"` read as a little-endian `u64`: the first bytes of the file and of every grid.
pub const MAGIC: u64 = 0x3042_4456_6f6e_614e;
/// The NanoVDB version written (major, minor, patch); readers accept any file of the same major.
pub const VERSION: [u32; 3] = [32, 4, 2];
/// Every grid and node starts at a multiple of this many bytes of its grid's buffer.
const ALIGNMENT: usize = 32;
/// The albedo of a component the grid does not store: the renderer's default
/// (`nonexp_render::medium::DEFAULT_ALBEDO`, Mitsuba 3's), so that the file renders as the grid.
pub const MISSING_ALBEDO: f32 = 0.75;

/// Bytes of the file header (magic, version, grid count, codec).
const FILE_HEADER_BYTES: usize = 16;
/// Bytes of one grid's metadata record in the file header, before its name.
const METADATA_BYTES: usize = 176;
/// Bytes of a grid's `GridData`, the start of its buffer.
const GRID_DATA_BYTES: usize = 672;
/// Bytes of a grid's `TreeData`, after its `GridData`.
const TREE_DATA_BYTES: usize = 64;

const GRID_TYPE_FLOAT: u32 = 1;
const GRID_TYPE_VEC3F: u32 = 6;
const CLASS_UNKNOWN: u32 = 0;
const CLASS_FOG_VOLUME: u32 = 2;
const FLAG_HAS_BBOX: u32 = 1 << 1;
const FLAG_HAS_MIN_MAX: u32 = 1 << 2;
const FLAG_HAS_AVERAGE: u32 = 1 << 3;
const FLAG_HAS_STD_DEVIATION: u32 = 1 << 4;
const FLAG_BREADTH_FIRST: u32 = 1 << 5;
/// Node flag bit 1: the node holds active values (its bounding box is set).
const NODE_HAS_BBOX: u8 = 2;
/// A checksum half that was not computed: an empty tree has no nodes to checksum.
const CRC_EMPTY: u32 = u32::MAX;

fn version_word() -> u32 {
    VERSION[0] << 21 | VERSION[1] << 10 | VERSION[2]
}

const fn align(bytes: usize) -> usize {
    (bytes + ALIGNMENT - 1) & !(ALIGNMENT - 1)
}

/// NanoVDB's `io::stringHash`, which readers compare before the name when looking a grid up.
fn name_hash(name: &str) -> u64 {
    name.bytes().fold(0u64, |hash, byte| {
        let overflow = hash >> 56;
        hash.wrapping_mul(67).wrapping_add(u64::from(byte) + overflow)
    })
}

/// The names of the grids [`write_nanovdb`] writes for `grid`, in file order.
pub fn exported_grids(grid: &SparseGrid) -> Vec<&'static str> {
    exports(grid).iter().map(|e| e.name).collect()
}

/// Writes `grid` atomically to `path` as a `.nvdb` file ([`write_nanovdb`]).
pub fn save(grid: &SparseGrid, path: impl AsRef<Path>) -> io::Result<()> {
    atomic_file::write_with(path.as_ref(), |w| write_nanovdb(grid, w))
}

/// Writes `grid` as one `.nvdb` file: `sigma_t`, `gamma` unless it is 1 everywhere, `albedo` if
/// the grid has albedo (see the module documentation; SGGX channels are not exported).
///
/// The nodes are encoded twice, once for the checksum that heads each grid and once for
/// writing, so that memory stays at one node (plus a few words of statistics per node) rather
/// than the whole file, which is several times the grid's size: a leaf stores all 512 values of
/// its brick. `out` should be buffered.
pub fn write_nanovdb<W: Write>(grid: &SparseGrid, mut out: W) -> io::Result<()> {
    let topology = Topology::new(grid);
    let encoded: Vec<Encoded<'_>> =
        exports(grid).into_iter().map(|export| Encoded::new(grid, &topology, export)).collect();

    let mut header = Vec::with_capacity(FILE_HEADER_BYTES + encoded.len() * METADATA_BYTES);
    header.extend_from_slice(&MAGIC.to_le_bytes());
    header.extend_from_slice(&version_word().to_le_bytes());
    header.extend_from_slice(&(encoded.len() as u16).to_le_bytes());
    header.extend_from_slice(&0u16.to_le_bytes()); // codec NONE
    for e in &encoded {
        header.extend_from_slice(&e.metadata(&topology));
        header.extend_from_slice(e.export.name.as_bytes());
        header.push(0);
    }
    out.write_all(&header)?;

    let mut buf = Vec::new();
    for e in &encoded {
        out.write_all(&e.head)?;
        for k in 0..topology.uppers.len() {
            e.upper(&topology, k, &mut buf);
            out.write_all(&buf)?;
        }
        for j in 0..topology.lowers.len() {
            e.lower(&topology, j, &mut buf);
            out.write_all(&buf)?;
        }
        for i in 0..topology.leaves.len() {
            e.leaf(grid, &topology, i, &mut buf);
            out.write_all(&buf)?;
        }
    }
    out.flush()
}

// ---------------------------------------------------------------------------------------------
// What is exported

/// Where a grid's voxel values come from.
#[derive(Clone, Copy)]
enum Source<'g> {
    Scalar(&'g ChannelData),
    Rgb([Option<&'g ChannelData>; 3]),
}

impl Source<'_> {
    fn components(self) -> usize {
        match self {
            Source::Scalar(_) => 1,
            Source::Rgb(_) => 3,
        }
    }
    /// The value at payload slot `slot` (unused components 0).
    fn at(self, slot: u32) -> [f32; 3] {
        match self {
            Source::Scalar(c) => [c.at(slot), 0.0, 0.0],
            Source::Rgb(c) => c.map(|c| c.map_or(MISSING_ALBEDO, |c| c.at(slot))),
        }
    }
}

struct Export<'g> {
    name: &'static str,
    class: u32,
    source: Source<'g>,
}

fn exports(grid: &SparseGrid) -> Vec<Export<'_>> {
    let mut out = vec![Export {
        name: "sigma_t",
        class: CLASS_FOG_VOLUME,
        source: Source::Scalar(grid.sigma_t()),
    }];
    if *grid.gamma() != ChannelData::Constant(1.0) {
        out.push(Export {
            name: "gamma",
            class: CLASS_UNKNOWN,
            source: Source::Scalar(grid.gamma()),
        });
    }
    let albedo =
        [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB].map(|k| grid.channel(k));
    if albedo.iter().any(Option::is_some) {
        out.push(Export { name: "albedo", class: CLASS_UNKNOWN, source: Source::Rgb(albedo) });
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Byte layout of the nodes (NanoVDB.h; the sizes for float are 64, 270400, 33856 and 2144 bytes,
// for Vec3f 96, 532544, 66624 and 6272)

/// An internal node: `bbox` (6 x i32), `flags` (u64), value mask, child mask, minimum, maximum,
/// average, standard deviation, then (32-byte aligned) the table of `2^(3 log2dim)` slots, each
/// a union of a tile value and an `i64` child offset.
#[derive(Clone, Copy, Debug)]
struct Internal {
    log2dim: u32,
    /// log2 of the node's edge in voxels (12 upper, 7 lower).
    total: u32,
    /// log2 of a child's edge in voxels (7 upper, 3 lower).
    child_total: u32,
    child_mask: usize,
    stats: usize,
    table: usize,
    slot: usize,
    size: usize,
}

impl Internal {
    fn new(log2dim: u32, child_total: u32, value: usize) -> Internal {
        let mask = (1usize << (3 * log2dim)) / 8;
        let stats = 32 + 2 * mask;
        let table = align(stats + 2 * value + 8);
        // The union of a value and an i64 is 8-byte aligned.
        let slot = value.max(8).div_ceil(8) * 8;
        Internal {
            log2dim,
            total: log2dim + child_total,
            child_total,
            child_mask: 32 + mask,
            stats,
            table,
            slot,
            size: align(table + (1usize << (3 * log2dim)) * slot),
        }
    }
    /// The table slot of the child containing index point `ijk` (x slowest, z fastest).
    fn slot_of(&self, ijk: [i32; 3]) -> usize {
        let local = ijk.map(|c| ((c & ((1 << self.total) - 1)) >> self.child_total) as usize);
        local[0] << (2 * self.log2dim) | local[1] << self.log2dim | local[2]
    }
}

#[derive(Clone, Copy, Debug)]
struct Layout {
    value: usize,
    root: usize,
    root_tile: usize,
    upper: Internal,
    lower: Internal,
    /// Offset of the leaf's 512 values: after origin, bbox extents, flags, value mask, stats.
    leaf_values: usize,
    leaf: usize,
}

impl Layout {
    fn new(components: usize) -> Layout {
        let value = 4 * components;
        let leaf_values = align(80 + 2 * value + 8);
        Layout {
            value,
            // bbox, table size, background, minimum, maximum, average, standard deviation.
            root: align(28 + 3 * value + 8),
            // key (u64), child (i64), state (u32), value.
            root_tile: align(20 + value),
            upper: Internal::new(5, 7, value),
            lower: Internal::new(4, 3, value),
            leaf_values,
            leaf: align(leaf_values + 512 * value),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// The tree (the same for every exported grid)

struct Leaf {
    brick: usize,
    origin: [i32; 3],
}

/// An internal node and the consecutive nodes of the level below that are its children.
struct Parent {
    origin: [i32; 3],
    children: Range<usize>,
}

struct Topology {
    leaves: Vec<Leaf>,
    lowers: Vec<Parent>,
    uppers: Vec<Parent>,
    voxels: u64,
    origin: [f32; 3],
    voxel_size: f32,
}

impl Topology {
    /// The occupied bricks in NanoVDB's node order: upper nodes by origin (x, then y, then z),
    /// as the root's tiles are sorted; inside a node, children by table slot. That is the order
    /// `NodeManager` visits nodes in, which the checksum follows.
    fn new(grid: &SparseGrid) -> Topology {
        let b = grid.bricks_per_axis();
        // Which node and slot a leaf falls in does not depend on the value type.
        let Layout { upper, lower, .. } = Layout::new(1);
        let mut leaves: Vec<Leaf> = Vec::with_capacity(grid.bricks().len());
        for (id, &entry) in grid.brick_table().iter().enumerate() {
            let Some(brick) = grid.bricks().get(entry as usize) else { continue };
            if brick.count() == 0 {
                continue;
            }
            let id = id as u32;
            let brick_xyz = [id % b, id / b % b, id / (b * b)];
            leaves.push(Leaf {
                brick: entry as usize,
                origin: brick_xyz.map(|c| (c * BRICK_EDGE) as i32),
            });
        }
        leaves.sort_by_key(|l| {
            (l.origin.map(|c| c >> upper.total), upper.slot_of(l.origin), lower.slot_of(l.origin))
        });
        let node_origin = |o: [i32; 3], total: u32| o.map(|c| c & !((1 << total) - 1));
        let mut lowers: Vec<Parent> = Vec::new();
        for (i, leaf) in leaves.iter().enumerate() {
            let origin = node_origin(leaf.origin, lower.total);
            match lowers.last_mut() {
                Some(last) if last.origin == origin => last.children.end = i + 1,
                _ => lowers.push(Parent { origin, children: i..i + 1 }),
            }
        }
        let mut uppers: Vec<Parent> = Vec::new();
        for (j, node) in lowers.iter().enumerate() {
            let origin = node_origin(node.origin, upper.total);
            match uppers.last_mut() {
                Some(last) if last.origin == origin => last.children.end = j + 1,
                _ => uppers.push(Parent { origin, children: j..j + 1 }),
            }
        }
        let voxels = leaves
            .iter()
            .filter_map(|l| grid.bricks().get(l.brick))
            .map(|brick| u64::from(brick.count()))
            .sum();
        Topology {
            leaves,
            lowers,
            uppers,
            voxels,
            origin: grid.origin(),
            voxel_size: grid.voxel_size(),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Statistics, as GridStats.h computes them

/// One node's statistics (`GridStats::NodeStats` with `Stats<ValueT>`): extrema ordered by a
/// key (the value itself, or a vector's squared length as `f32`), the Welford mean and sum of
/// squared deviations of the key in `f64`, and the inclusive index bounding box.
#[derive(Clone, Copy, Debug)]
struct Stats {
    min_key: f32,
    min: [f32; 3],
    max_key: f32,
    max: [f32; 3],
    count: u64,
    mean: f64,
    aux: f64,
    bbox: [[i32; 3]; 2],
}

impl Stats {
    /// What NanoVDB starts from: extrema at the ends of the `f32` range, an empty box.
    fn new() -> Stats {
        Stats {
            min_key: f32::MAX,
            min: [f32::MAX; 3],
            max_key: f32::MIN,
            max: [f32::MIN; 3],
            count: 0,
            mean: 0.0,
            aux: 0.0,
            bbox: [[i32::MAX; 3], [i32::MIN; 3]],
        }
    }
    /// `Stats::add(const ValueT&)`: one active voxel.
    fn add_value(&mut self, key: f32, value: [f32; 3]) {
        if key < self.min_key {
            (self.min_key, self.min) = (key, value);
        }
        if key > self.max_key {
            (self.max_key, self.max) = (key, value);
        }
        self.count += 1;
        let delta = f64::from(key) - self.mean;
        self.mean += delta / self.count as f64;
        self.aux += delta * (f64::from(key) - self.mean);
    }
    /// `NodeStats::add`: a child's statistics (Chan's parallel update) and its box.
    fn add(&mut self, other: &Stats) {
        if other.count > 0 {
            let (n, m) = (self.count as f64, other.count as f64);
            let denom = 1.0 / (n + m);
            let delta = other.mean - self.mean;
            self.mean += denom * delta * m;
            self.aux += other.aux + denom * delta * delta * n * m;
            if other.min_key < self.min_key {
                (self.min_key, self.min) = (other.min_key, other.min);
            }
            if other.max_key > self.max_key {
                (self.max_key, self.max) = (other.max_key, other.max);
            }
            self.count += other.count;
        }
        for a in 0..3 {
            self.bbox[0][a] = self.bbox[0][a].min(other.bbox[0][a]);
            self.bbox[1][a] = self.bbox[1][a].max(other.bbox[1][a]);
        }
    }
    fn average(&self) -> f32 {
        self.mean as f32
    }
    /// The population standard deviation (0 below two samples).
    fn deviation(&self) -> f32 {
        let variance = if self.count < 2 { 0.0 } else { self.aux / self.count as f64 };
        variance.sqrt() as f32
    }
    /// Minimum, maximum (`components` floats each), average and standard deviation.
    fn put(&self, buf: &mut [u8], at: usize, components: usize) {
        let mut at = at;
        for v in [&self.min, &self.max] {
            for c in &v[..components] {
                put(buf, at, &c.to_le_bytes());
                at += 4;
            }
        }
        put(buf, at, &self.average().to_le_bytes());
        put(buf, at + 4, &self.deviation().to_le_bytes());
    }
}

/// The key NanoVDB orders and averages values by: a float itself, a vector's squared length
/// (`Vec3::lengthSqr`, summed in this order in `f32`).
fn key(value: [f32; 3], components: usize) -> f32 {
    if components == 1 {
        value[0]
    } else {
        value[0] * value[0] + value[1] * value[1] + value[2] * value[2]
    }
}

fn put(buf: &mut [u8], at: usize, bytes: &[u8]) {
    let dst = buf.get_mut(at..at + bytes.len());
    debug_assert!(dst.is_some(), "write of {} bytes at {at} past {}", bytes.len(), buf.len());
    if let Some(dst) = dst {
        dst.copy_from_slice(bytes);
    }
}

fn put_coord(buf: &mut [u8], at: usize, ijk: [i32; 3]) {
    for (a, c) in ijk.iter().enumerate() {
        put(buf, at + 4 * a, &c.to_le_bytes());
    }
}

fn put_f64s(buf: &mut [u8], at: usize, values: &[f64]) {
    for (i, v) in values.iter().enumerate() {
        put(buf, at + 8 * i, &v.to_le_bytes());
    }
}

fn put_f32s(buf: &mut [u8], at: usize, values: &[f32]) {
    for (i, v) in values.iter().enumerate() {
        put(buf, at + 4 * i, &v.to_le_bytes());
    }
}

/// The world bounding box as `GridStats` derives it from the index box `[min, max + 1]` and the
/// map (`Map::applyMap`: one fused multiply-add per axis, as the map is diagonal); an empty tree
/// has NanoVDB's empty `BBox<Vec3d>()`.
fn world_bbox(topology: &Topology, index: &[[i32; 3]; 2], non_empty: bool) -> [[f64; 3]; 2] {
    if !non_empty {
        return [[f64::MAX; 3], [-f64::MAX; 3]];
    }
    let (h, t) = Encoded::map(topology);
    [
        std::array::from_fn(|a| f64::from(index[0][a]).mul_add(h, t[a])),
        std::array::from_fn(|a| (f64::from(index[1][a]) + 1.0).mul_add(h, t[a])),
    ]
}

// ---------------------------------------------------------------------------------------------
// One grid of the file

/// A grid's statistics and checksum, from a first pass over its nodes.
struct Encoded<'g> {
    export: Export<'g>,
    layout: Layout,
    leaf_stats: Vec<Stats>,
    lower_stats: Vec<Stats>,
    upper_stats: Vec<Stats>,
    /// `GridData`, `TreeData`, `RootData` and the root tiles, checksum included.
    head: Vec<u8>,
}

/// Byte offsets of the parts of a grid's buffer.
struct Offsets {
    root: usize,
    uppers: usize,
    lowers: usize,
    leaves: usize,
    end: usize,
}

impl<'g> Encoded<'g> {
    fn new(grid: &SparseGrid, topology: &Topology, export: Export<'g>) -> Encoded<'g> {
        let layout = Layout::new(export.source.components());
        let mut e = Encoded {
            export,
            layout,
            leaf_stats: Vec::with_capacity(topology.leaves.len()),
            lower_stats: Vec::with_capacity(topology.lowers.len()),
            upper_stats: Vec::with_capacity(topology.uppers.len()),
            head: Vec::new(),
        };
        let mut buf = Vec::new();
        let mut leaf_crcs = Vec::with_capacity(topology.leaves.len());
        for i in 0..topology.leaves.len() {
            let stats = e.leaf(grid, topology, i, &mut buf);
            e.leaf_stats.push(stats);
            leaf_crcs.push(crc32fast::hash(&buf));
        }
        let mut lower_crcs = Vec::with_capacity(topology.lowers.len());
        for j in 0..topology.lowers.len() {
            let stats = e.lower(topology, j, &mut buf);
            e.lower_stats.push(stats);
            lower_crcs.push(crc32fast::hash(&buf));
        }
        let mut upper_crcs = Vec::with_capacity(topology.uppers.len());
        for k in 0..topology.uppers.len() {
            let stats = e.upper(topology, k, &mut buf);
            e.upper_stats.push(stats);
            upper_crcs.push(crc32fast::hash(&buf));
        }
        e.head = e.head_bytes(topology);
        // GridChecksum: the first CRC over the head past magic and checksum, the second over the
        // nodes' CRCs, each stored as a std::uint_fast32_t (8 bytes on the 64-bit Linux ABI),
        // upper nodes first.
        let head_crc = crc32fast::hash(e.head.get(16..).unwrap_or_default());
        let nodes_crc = if topology.uppers.is_empty() {
            CRC_EMPTY
        } else {
            let mut hasher = crc32fast::Hasher::new();
            for crc in upper_crcs.iter().chain(&lower_crcs).chain(&leaf_crcs) {
                hasher.update(&u64::from(*crc).to_le_bytes());
            }
            hasher.finalize()
        };
        let checksum = u64::from(head_crc) | u64::from(nodes_crc) << 32;
        put(&mut e.head, 8, &checksum.to_le_bytes());
        e
    }

    fn offsets(&self, topology: &Topology) -> Offsets {
        let l = &self.layout;
        let root = GRID_DATA_BYTES + TREE_DATA_BYTES;
        let uppers = root + l.root + topology.uppers.len() * l.root_tile;
        let lowers = uppers + topology.uppers.len() * l.upper.size;
        let leaves = lowers + topology.lowers.len() * l.lower.size;
        let end = leaves + topology.leaves.len() * l.leaf;
        Offsets { root, uppers, lowers, leaves, end }
    }

    fn grid_type(&self) -> u32 {
        match self.export.source {
            Source::Scalar(_) => GRID_TYPE_FLOAT,
            Source::Rgb(_) => GRID_TYPE_VEC3F,
        }
    }

    fn root_stats(&self) -> Stats {
        let mut total = Stats::new();
        for s in &self.upper_stats {
            total.add(s);
        }
        total
    }

    /// Leaf `i` into `buf`, returning its statistics (`GridStats::process(Node0&)`).
    fn leaf(&self, grid: &SparseGrid, topology: &Topology, i: usize, buf: &mut Vec<u8>) -> Stats {
        let l = &self.layout;
        let components = self.export.source.components();
        buf.clear();
        buf.resize(l.leaf, 0);
        let mut stats = Stats::new();
        let Some((leaf, brick)) =
            topology.leaves.get(i).and_then(|leaf| Some((leaf, grid.bricks().get(leaf.brick)?)))
        else {
            return stats;
        };
        let mut mask = [0u64; 8];
        let (mut lo, mut hi) = ([u32::MAX; 3], [0u32; 3]);
        // NanoVDB's voxel offset is x * 64 + y * 8 + z, the active values visited in its order.
        for n in 0..512u32 {
            let (x, y, z) = (n >> 6, n >> 3 & 7, n & 7);
            let Some(slot) = brick.slot(x, y, z) else { continue };
            mask[x as usize] |= 1u64 << (n & 63);
            let value = self.export.source.at(slot);
            put_f32s(buf, l.leaf_values + n as usize * l.value, &value[..components]);
            stats.add_value(key(value, components), value);
            for (a, c) in [x, y, z].into_iter().enumerate() {
                lo[a] = lo[a].min(c);
                hi[a] = hi[a].max(c);
            }
        }
        if lo[0] == u32::MAX {
            put_coord(buf, 0, leaf.origin);
            return stats;
        }
        let min: [i32; 3] = std::array::from_fn(|a| leaf.origin[a] + lo[a] as i32);
        stats.bbox = [min, std::array::from_fn(|a| leaf.origin[a] + hi[a] as i32)];
        put_coord(buf, 0, min);
        put(buf, 12, &[(hi[0] - lo[0]) as u8, (hi[1] - lo[1]) as u8, (hi[2] - lo[2]) as u8]);
        put(buf, 15, &[NODE_HAS_BBOX]);
        for (z, word) in mask.iter().enumerate() {
            put(buf, 16 + 8 * z, &word.to_le_bytes());
        }
        stats.put(buf, 80, components);
        stats
    }

    /// Lower node `j` into `buf`, returning its statistics.
    fn lower(&self, topology: &Topology, j: usize, buf: &mut Vec<u8>) -> Stats {
        let l = &self.layout;
        let offsets = self.offsets(topology);
        let Some(node) = topology.lowers.get(j) else { return Stats::new() };
        let at = offsets.lowers + j * l.lower.size;
        let children = node.children.clone().filter_map(|i| {
            let leaf = topology.leaves.get(i)?;
            Some((leaf.origin, offsets.leaves + i * l.leaf, self.leaf_stats.get(i)?))
        });
        self.internal(&l.lower, at, children, buf)
    }

    /// Upper node `k` into `buf`, returning its statistics.
    fn upper(&self, topology: &Topology, k: usize, buf: &mut Vec<u8>) -> Stats {
        let l = &self.layout;
        let offsets = self.offsets(topology);
        let Some(node) = topology.uppers.get(k) else { return Stats::new() };
        let at = offsets.uppers + k * l.upper.size;
        let children = node.children.clone().filter_map(|j| {
            let lower = topology.lowers.get(j)?;
            Some((lower.origin, offsets.lowers + j * l.lower.size, self.lower_stats.get(j)?))
        });
        self.internal(&l.upper, at, children, buf)
    }

    /// An internal node at buffer offset `at` whose children (origin, buffer offset, statistics)
    /// come in table order (`GridStats::process(NodeT&)`). Tiles are inactive background (0).
    fn internal<'s>(
        &self,
        node: &Internal,
        at: usize,
        children: impl Iterator<Item = ([i32; 3], usize, &'s Stats)>,
        buf: &mut Vec<u8>,
    ) -> Stats {
        buf.clear();
        buf.resize(node.size, 0);
        let mut total = Stats::new();
        let mut mask = vec![0u64; (1usize << (3 * node.log2dim)) / 64];
        for (origin, child_at, stats) in children {
            let slot = node.slot_of(origin);
            if let Some(word) = mask.get_mut(slot / 64) {
                *word |= 1 << (slot % 64);
            }
            put(buf, node.table + slot * node.slot, &((child_at - at) as i64).to_le_bytes());
            total.add(stats);
        }
        for (w, word) in mask.iter().enumerate() {
            put(buf, node.child_mask + 8 * w, &word.to_le_bytes());
        }
        put_coord(buf, 0, total.bbox[0]);
        put_coord(buf, 12, total.bbox[1]);
        put(buf, 24, &u64::from(NODE_HAS_BBOX).to_le_bytes());
        total.put(buf, node.stats, self.export.source.components());
        total
    }

    /// The map's `f64` scale and translation: index point `(i, j, k)` at our voxel's centre.
    fn map(topology: &Topology) -> (f64, [f64; 3]) {
        let h = f64::from(topology.voxel_size);
        (h, topology.origin.map(|o| f64::from(o) + h / 2.0))
    }

    /// `GridData`, `TreeData`, `RootData` and the root tiles, with a zero checksum.
    fn head_bytes(&self, topology: &Topology) -> Vec<u8> {
        let l = &self.layout;
        let o = self.offsets(topology);
        let components = self.export.source.components();
        let mut b = vec![0u8; o.uppers];
        let root = self.root_stats();
        let non_empty = !topology.uppers.is_empty();

        // GridData
        put(&mut b, 0, &MAGIC.to_le_bytes());
        put(&mut b, 16, &version_word().to_le_bytes());
        let mut flags = FLAG_BREADTH_FIRST | FLAG_HAS_MIN_MAX | FLAG_HAS_AVERAGE;
        flags |= FLAG_HAS_STD_DEVIATION;
        if non_empty {
            flags |= FLAG_HAS_BBOX;
        }
        put(&mut b, 20, &flags.to_le_bytes());
        put(&mut b, 24, &0u32.to_le_bytes()); // grid index in its buffer
        put(&mut b, 28, &1u32.to_le_bytes()); // grids in its buffer
        put(&mut b, 32, &(o.end as u64).to_le_bytes());
        put(&mut b, 40, self.export.name.as_bytes());
        let (h, t) = Self::map(topology);
        let map = 296;
        let diagonal = |d: f64| [d, 0.0, 0.0, 0.0, d, 0.0, 0.0, 0.0, d];
        put_f32s(&mut b, map, &diagonal(h).map(|v| v as f32));
        put_f32s(&mut b, map + 36, &diagonal(1.0 / h).map(|v| v as f32));
        put_f32s(&mut b, map + 72, &t.map(|v| v as f32));
        put_f32s(&mut b, map + 84, &[1.0]); // taper
        put_f64s(&mut b, map + 88, &diagonal(h));
        put_f64s(&mut b, map + 160, &diagonal(1.0 / h));
        put_f64s(&mut b, map + 232, &t);
        put_f64s(&mut b, map + 256, &[1.0]);
        let world = world_bbox(topology, &root.bbox, non_empty);
        put_f64s(&mut b, 560, &world[0]);
        put_f64s(&mut b, 584, &world[1]);
        put_f64s(&mut b, 608, &[h; 3]);
        put(&mut b, 632, &self.export.class.to_le_bytes());
        put(&mut b, 636, &self.grid_type().to_le_bytes());
        // No blind data: offset, count and the three spare words stay 0.

        // TreeData: offsets from the tree to the first leaf, lower, upper node and the root.
        let tree = GRID_DATA_BYTES;
        let first = |count: usize, at: usize| if count > 0 { (at - tree) as u64 } else { 0 };
        put(&mut b, tree, &first(topology.leaves.len(), o.leaves).to_le_bytes());
        put(&mut b, tree + 8, &first(topology.lowers.len(), o.lowers).to_le_bytes());
        put(&mut b, tree + 16, &first(topology.uppers.len(), o.uppers).to_le_bytes());
        put(&mut b, tree + 24, &((o.root - tree) as u64).to_le_bytes());
        let counts = [topology.leaves.len(), topology.lowers.len(), topology.uppers.len()];
        for (level, count) in counts.iter().enumerate() {
            put(&mut b, tree + 32 + 4 * level, &(*count as u32).to_le_bytes());
        }
        // No active tiles at any level (tree + 44 .. tree + 56).
        put(&mut b, tree + 56, &topology.voxels.to_le_bytes());

        // RootData: an empty root has the background as extrema, zero statistics.
        put_coord(&mut b, o.root, root.bbox[0]);
        put_coord(&mut b, o.root + 12, root.bbox[1]);
        put(&mut b, o.root + 24, &(topology.uppers.len() as u32).to_le_bytes());
        // background (0) at o.root + 28
        if non_empty {
            root.put(&mut b, o.root + 28 + l.value, components);
        }
        for (k, upper) in topology.uppers.iter().enumerate() {
            let tile = o.root + l.root + k * l.root_tile;
            let key = upper.origin.map(|c| u64::from(c as u32 >> l.upper.total));
            put(&mut b, tile, &(key[2] | key[1] << 21 | key[0] << 42).to_le_bytes());
            let child = o.uppers + k * l.upper.size - o.root;
            put(&mut b, tile + 8, &(child as i64).to_le_bytes());
            // state and value stay 0: a child tile.
        }
        b
    }

    /// This grid's record in the file header (`io::MetaData`), before its name.
    fn metadata(&self, topology: &Topology) -> [u8; METADATA_BYTES] {
        let mut m = [0u8; METADATA_BYTES];
        let size = self.offsets(topology).end as u64;
        let root = self.root_stats();
        let non_empty = !topology.uppers.is_empty();
        put(&mut m, 0, &size.to_le_bytes());
        put(&mut m, 8, &size.to_le_bytes()); // bytes on disk: codec NONE
        put(&mut m, 16, &name_hash(self.export.name).to_le_bytes());
        put(&mut m, 24, &topology.voxels.to_le_bytes());
        put(&mut m, 32, &self.grid_type().to_le_bytes());
        put(&mut m, 36, &self.export.class.to_le_bytes());
        let world = world_bbox(topology, &root.bbox, non_empty);
        put_f64s(&mut m, 40, &world[0]);
        put_f64s(&mut m, 64, &world[1]);
        put_coord(&mut m, 88, root.bbox[0]);
        put_coord(&mut m, 100, root.bbox[1]);
        put_f64s(&mut m, 112, &[f64::from(topology.voxel_size); 3]);
        put(&mut m, 136, &(self.export.name.len() as u32 + 1).to_le_bytes());
        let counts = [topology.leaves.len(), topology.lowers.len(), topology.uppers.len(), 1];
        for (level, count) in counts.iter().enumerate() {
            put(&mut m, 140 + 4 * level, &(*count as u32).to_le_bytes());
        }
        // tile counts (156..168), codec and padding (168..172) stay 0.
        put(&mut m, 172, &version_word().to_le_bytes());
        m
    }
}
