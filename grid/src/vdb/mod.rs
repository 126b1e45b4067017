//! OpenVDB `.vdb` files in: float (and double) grids, as OpenVDB 3 and later write them (file
//! format versions 222 to 224), uncompressed, zlib or Blosc compressed, with or without
//! active-mask compression, saved as half or full floats, with active tiles at every level.
//!
//! No crate reads these files fully: `vdb-rs`, the one Rust reader, drops tiles (so a fog
//! volume filled by `tree.fill` imports as empty) and panics on transforms it does not know.
//! The format is documented by OpenVDB's own reader (`io/Archive.cc`, `io/Compression.h`,
//! `tree/RootNode.h`, `InternalNode.h`, `LeafNode.h`), which this module follows step by step,
//! checking every length against the file so that a truncated or hostile file gets an error
//! that names the grid, the node and the byte offset.
//!
//! # Placement
//!
//! OpenVDB puts the value of voxel `(i, j, k)` at the index point `(i, j, k)`: the voxel is
//! the cell `[i - 1/2, i + 1/2)` (cell-centred), mapped to world space by the grid's
//! transform. Only uniform scale and translation are accepted (`voxel_size * ijk +
//! translation`), as our voxels are cubes. [`import_vdb`] takes the active voxels' index
//! bounding box, moves its minimum down to a multiple of 8 (so OpenVDB's leaves land on our
//! bricks), and makes that corner our voxel `(0, 0, 0)`: our voxel `(i', j', k')` is
//! OpenVDB's `(i' + base_x, ...)` and covers the same world box,
//! `origin + [i', i' + 1) * voxel_size` with `origin = voxel_size * (base - 1/2) + translation`.

mod blosc;
mod stream;
pub mod tree;
mod values;
pub mod write;

use core::fmt;

use crate::sparse::{BrickBuilder, SparseGrid, MAX_RESOLUTION};
use stream::Stream;
pub use tree::{Leaf, Lookup, Tile, Tree};
use values::{Encoding, COMPRESS_ACTIVE_MASK, COMPRESS_BLOSC, COMPRESS_ZIP};

/// Why a `.vdb` file could not be read; the message names what was wrong and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VdbError(String);

impl VdbError {
    pub(crate) fn new(message: String) -> VdbError {
        VdbError(message)
    }
}

impl fmt::Display for VdbError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for VdbError {}

/// `int64` 0x56444220, "` BDV`".
pub const MAGIC: [u8; 8] = [0x20, 0x42, 0x44, 0x56, 0, 0, 0, 0];
/// `OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION`: per-grid compression and per-node value
/// flags, written by OpenVDB 3.0 (2014) and later.
const OLDEST_VERSION: u32 = 222;
/// `OPENVDB_FILE_VERSION_MULTIPASS_IO`, what OpenVDB has written since 6.0.
const NEWEST_VERSION: u32 = 224;
/// Separates a grid's name from the suffix that makes duplicate names unique.
const NAME_SUFFIX_SEPARATOR: char = '\u{1e}';

/// One grid of a file, as its descriptor and metadata describe it.
#[derive(Clone, Debug, PartialEq)]
pub struct GridInfo {
    /// The grid's name, without the suffix OpenVDB appends to tell grids of one name apart.
    pub name: String,
    /// The tree type, e.g. `Tree_float_5_4_3`, without the half-float suffix.
    pub tree_type: String,
    /// Saved as half floats.
    pub half: bool,
    /// The grid class metadata (`fog volume`, `level set`, ...), if present.
    pub class: Option<String>,
    /// Set when the grid shares the tree of another grid.
    pub instance_parent: String,
    grid_pos: u64,
    block_pos: u64,
    compression: u32,
}

impl GridInfo {
    /// The value type of a standard tree (`float`, `double`, `vec3s`, `int32`, ...).
    pub fn value_type(&self) -> &str {
        self.tree_type
            .strip_prefix("Tree_")
            .and_then(|t| t.strip_suffix("_5_4_3"))
            .unwrap_or(&self.tree_type)
    }

    /// The compression, as OpenVDB names it.
    pub fn compression_name(&self) -> String {
        let mut parts = Vec::new();
        if self.compression & COMPRESS_ZIP != 0 {
            parts.push("zip");
        }
        if self.compression & COMPRESS_BLOSC != 0 {
            parts.push("blosc");
        }
        if self.compression & COMPRESS_ACTIVE_MASK != 0 {
            parts.push("active values");
        }
        if parts.is_empty() {
            "none".into()
        } else {
            parts.join(" + ")
        }
    }
}

/// A uniform-scale transform: voxel `(i, j, k)` is centred at `voxel_size * (i, j, k) +
/// translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// World edge length of a voxel (the map's scale, the same on every axis).
    pub voxel_size: f64,
    /// World position of the centre of index voxel `(0, 0, 0)`.
    pub translation: [f64; 3],
}

/// A scalar grid read from a file.
#[derive(Clone, Debug)]
pub struct ScalarGrid {
    /// The grid's descriptor.
    pub info: GridInfo,
    /// How its index coordinates map to world space.
    pub transform: Transform,
    /// Its leaves and tiles, values widened to `f64`.
    pub tree: Tree,
}

/// A parsed file header and its grid descriptors; grids are read on demand.
pub struct VdbFile<'a> {
    bytes: &'a [u8],
    /// The file format version, 222 to 224.
    pub version: u32,
    /// Every grid's descriptor, in file order.
    pub grids: Vec<GridInfo>,
}

impl<'a> VdbFile<'a> {
    /// Reads the header (`Archive::readHeader`) and every grid descriptor.
    pub fn parse(bytes: &'a [u8]) -> Result<VdbFile<'a>, VdbError> {
        let mut s = Stream::new(bytes);
        if s.array::<8>("the magic number").ok() != Some(MAGIC) {
            return Err(VdbError::new(
                "not an OpenVDB file: it does not start with the VDB magic number".into(),
            ));
        }
        let version = s.u32("the file format version")?;
        if !(OLDEST_VERSION..=NEWEST_VERSION).contains(&version) {
            return Err(VdbError::new(format!(
                "file format version {version} is not supported: versions {OLDEST_VERSION} (OpenVDB 3) to {NEWEST_VERSION} are; re-save the file with a current OpenVDB"
            )));
        }
        s.u32("the library major version")?;
        s.u32("the library minor version")?;
        if s.u8("the grid-offsets flag")? == 0 {
            return Err(VdbError::new(
                "the file was written as a stream without grid offsets (io::Stream), which is not supported: re-save it with io::File".into(),
            ));
        }
        s.take(36, "the file's UUID")?;
        read_metadata(&mut s, "the file metadata")?;
        let count = s.i32("the grid count")?;
        let count = usize::try_from(count)
            .map_err(|_| VdbError::new(format!("grid count {count} is negative")))?;
        let mut grids = Vec::new();
        for g in 0..count {
            let what = format!("grid descriptor {g}");
            let unique = s.string(&what)?;
            let name = unique.split(NAME_SUFFIX_SEPARATOR).next().unwrap_or_default().to_string();
            let mut tree_type = s.string(&what)?;
            let half = tree_type.ends_with("_HalfFloat");
            if half {
                tree_type.truncate(tree_type.len() - "_HalfFloat".len());
            }
            let instance_parent = s.string(&what)?;
            let grid_pos = s.u64(&what)?;
            let block_pos = s.u64(&what)?;
            let end_pos = s.u64(&what)?;
            s.seek(grid_pos, &format!("grid '{name}'"))?;
            let compression = s.u32(&format!("grid '{name}''s compression"))?;
            if compression & !(COMPRESS_ZIP | COMPRESS_ACTIVE_MASK | COMPRESS_BLOSC) != 0 {
                return Err(VdbError::new(format!(
                    "grid '{name}': unknown compression flags {compression:#x}"
                )));
            }
            let meta = read_metadata(&mut s, &format!("grid '{name}''s metadata"))?;
            let class = meta.into_iter().find(|(k, _)| k == "class").map(|(_, v)| v);
            grids.push(GridInfo {
                name,
                tree_type,
                half,
                class,
                instance_parent,
                grid_pos,
                block_pos,
                compression,
            });
            s.seek(end_pos, &format!("the end of grid {g}"))?;
        }
        Ok(VdbFile { bytes, version, grids })
    }

    /// The grid named `name`.
    pub fn grid(&self, name: &str) -> Option<&GridInfo> {
        self.grids.iter().find(|g| g.name == name)
    }

    /// The grids, as `name (type)`, for messages.
    pub fn listing(&self) -> String {
        let list: Vec<String> =
            self.grids.iter().map(|g| format!("'{}' ({})", g.name, g.value_type())).collect();
        if list.is_empty() {
            "the file has no grids".into()
        } else {
            format!("the file has {}", list.join(", "))
        }
    }

    /// Reads a `float` or `double` grid (`Archive::readGrid`).
    pub fn read_scalar(&self, info: &GridInfo) -> Result<ScalarGrid, VdbError> {
        let name = &info.name;
        let value_bytes = match info.tree_type.as_str() {
            "Tree_float_5_4_3" => 4,
            "Tree_double_5_4_3" => 8,
            other => {
                return Err(VdbError::new(format!(
                    "grid '{name}' is a {other} grid: only scalar float or double grids (Tree_float_5_4_3, Tree_double_5_4_3) hold a density"
                )))
            }
        };
        if !info.instance_parent.is_empty() {
            return Err(VdbError::new(format!(
                "grid '{name}' is an instance of grid '{}' (it shares its tree): instanced grids are not supported; import '{}' instead",
                info.instance_parent, info.instance_parent
            )));
        }
        let mut s = Stream::new(self.bytes);
        s.seek(info.grid_pos, &format!("grid '{name}'"))?;
        s.u32("the grid's compression")?;
        read_metadata(&mut s, &format!("grid '{name}''s metadata"))?;
        let transform = read_transform(&mut s, name)?;
        let mut enc = Encoding {
            value_bytes,
            half: info.half,
            compression: info.compression,
            background: 0.0,
        };
        let tree = tree::read_tree(&mut s, &mut enc, info.block_pos)
            .map_err(|e| VdbError::new(format!("grid '{name}': {e}")))?;
        Ok(ScalarGrid { info: info.clone(), transform, tree })
    }
}

/// Reads a metadata table (`MetaMap::readMeta`) and returns its string entries; the others
/// are skipped by their stored size.
fn read_metadata(s: &mut Stream, what: &str) -> Result<Vec<(String, String)>, VdbError> {
    let count = s.u32(what)?;
    let mut strings = Vec::new();
    for _ in 0..count {
        let name = s.string(what)?;
        let kind = s.string(what)?;
        let size = s.u32(what)? as usize;
        let value = s.take(size, what)?;
        if kind == "string" {
            strings.push((name, String::from_utf8_lossy(value).into_owned()));
        }
    }
    Ok(strings)
}

/// Reads a transform (`Transform::read`, `math::Maps`), accepting only those that map voxels
/// to cubes without rotation.
fn read_transform(s: &mut Stream, grid: &str) -> Result<Transform, VdbError> {
    let what = format!("grid '{grid}''s transform");
    let kind = s.string(&what)?;
    let refuse = |why: String| {
        VdbError::new(format!(
            "grid '{grid}' has transform {kind}, which {why}: only uniform scale and translation are supported, since grid voxels are cubes (resample it, e.g. with OpenVDB's tools::resampleToMatch)"
        ))
    };
    let (scale, translation) = match kind.as_str() {
        "UniformScaleMap" | "ScaleMap" => {
            let scale = s.vec3d(&what)?;
            for _ in 0..4 {
                s.vec3d(&what)?;
            }
            (scale, [0.0; 3])
        }
        "UniformScaleTranslateMap" | "ScaleTranslateMap" => {
            let translation = s.vec3d(&what)?;
            let scale = s.vec3d(&what)?;
            for _ in 0..4 {
                s.vec3d(&what)?;
            }
            (scale, translation)
        }
        "TranslationMap" => ([1.0; 3], s.vec3d(&what)?),
        "AffineMap" | "UnitaryMap" => {
            let mut m = [0.0f64; 16];
            for v in &mut m {
                *v = s.f64(&what)?;
            }
            let off_diagonal = [m[1], m[2], m[4], m[6], m[8], m[9], m[3], m[7], m[11]];
            let size = m[0].abs().max(m[5].abs()).max(m[10].abs());
            if off_diagonal.iter().any(|&x| x.abs() > 1e-12 * size) || m[15] != 1.0 {
                return Err(refuse("rotates, shears or projects".into()));
            }
            ([m[0], m[5], m[10]], [m[12], m[13], m[14]])
        }
        _ => return Err(refuse("is not linear".into())),
    };
    let voxel_size = scale[0];
    if !(voxel_size.is_finite() && voxel_size > 0.0 && translation.iter().all(|t| t.is_finite())) {
        return Err(refuse(format!("has scale {scale:?} and translation {translation:?}")));
    }
    if scale.iter().any(|&c| (c - voxel_size).abs() > 1e-9 * voxel_size) {
        return Err(refuse(format!(
            "scales the axes differently ({}, {}, {})",
            scale[0], scale[1], scale[2]
        )));
    }
    Ok(Transform { voxel_size, translation })
}

/// What an import took from the file, for the report.
#[derive(Clone, Debug, PartialEq)]
pub struct VdbImport {
    /// Name of the grid `sigma_t` was read from.
    pub sigma_grid: String,
    /// Name of the grid `gamma` was read from, if one was asked for.
    pub gamma_grid: Option<String>,
    /// The density grid's class metadata (`fog volume`, ...), if present.
    pub class: Option<String>,
    /// The density grid's compression ([`GridInfo::compression_name`]).
    pub compression: String,
    /// Whether the density grid was saved as half floats.
    pub half: bool,
    /// The density grid's transform.
    pub transform: Transform,
    /// OpenVDB index of our voxel `(0, 0, 0)`.
    pub base: [i32; 3],
    /// Least corner of the active voxels' index bounding box (inclusive).
    pub index_min: [i32; 3],
    /// Greatest corner of that box (inclusive).
    pub index_max: [i32; 3],
    /// Active voxels of the density grid, tiles expanded (what [`VdbOptions::max_voxels`]
    /// bounds); those whose value is 0 are empty in the grid.
    pub active_voxels: u64,
    /// Active tiles, each expanded into voxels.
    pub active_tiles: u64,
    /// The voxels those tiles cover.
    pub tile_voxels: u64,
    /// Leaf nodes (`8^3` blocks) of the density grid.
    pub leaves: usize,
}

impl ScalarGrid {
    /// Active voxels, counting tiles as the voxels they cover.
    pub fn active_voxels(&self) -> u64 {
        let leaves: u64 = self
            .tree
            .leaves
            .iter()
            .map(|l| l.active.iter().map(|w| u64::from(w.count_ones())).sum::<u64>())
            .sum();
        let tiles: u64 =
            self.tree.tiles.iter().filter(|t| t.active).map(|t| u64::from(t.edge).pow(3)).sum();
        leaves + tiles
    }

    /// Inclusive index bounding box of the active voxels, if there are any.
    pub fn active_bbox(&self) -> Option<([i32; 3], [i32; 3])> {
        let mut lo = [i64::MAX; 3];
        let mut hi = [i64::MIN; 3];
        let mut grow = |a: [i64; 3], b: [i64; 3]| {
            for d in 0..3 {
                lo[d] = lo[d].min(a[d]);
                hi[d] = hi[d].max(b[d]);
            }
        };
        for leaf in &self.tree.leaves {
            for n in 0..512 {
                if leaf.active[n / 64] >> (n % 64) & 1 == 1 {
                    let c = [(n >> 6) as i64, ((n >> 3) & 7) as i64, (n & 7) as i64];
                    let p = [0, 1, 2].map(|d| i64::from(leaf.origin[d]) + c[d]);
                    grow(p, p);
                }
            }
        }
        for t in self.tree.tiles.iter().filter(|t| t.active) {
            let a = t.origin.map(i64::from);
            grow(a, a.map(|c| c + i64::from(t.edge) - 1));
        }
        if lo[0] > hi[0] {
            return None;
        }
        let clamp =
            |v: [i64; 3]| v.map(|c| c.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32);
        Some((clamp(lo), clamp(hi)))
    }
}

/// Options of [`import_vdb`].
#[derive(Clone, Debug)]
pub struct VdbOptions<'n> {
    /// The density grid; `None` takes `density`, or the file's only scalar grid.
    pub grid: Option<&'n str>,
    /// The grid `gamma` is read from: same transform as the density's, values in `[0, 1]` at
    /// the density's active voxels. `None` is `gamma = 1`.
    pub gamma_grid: Option<&'n str>,
    /// `sigma_t = scale * density`.
    pub scale: f64,
    /// Refuse grids with more active voxels than this (tiles expanded), before expanding them.
    pub max_voxels: u64,
}

fn pick_grid<'f>(
    file: &'f VdbFile,
    name: Option<&str>,
    flag: &str,
) -> Result<&'f GridInfo, VdbError> {
    match name {
        Some(n) => file.grid(n).ok_or_else(|| {
            VdbError::new(format!("{flag} {n}: no grid named '{n}': {}", file.listing()))
        }),
        None => {
            if let Some(g) = file.grid("density") {
                return Ok(g);
            }
            let scalar: Vec<&GridInfo> = file
                .grids
                .iter()
                .filter(|g| matches!(g.value_type(), "float" | "double"))
                .collect();
            match scalar.as_slice() {
                [one] => Ok(one),
                _ => Err(VdbError::new(format!(
                    "no grid named 'density' and no single scalar grid to take instead: {}; name one with --grid",
                    file.listing()
                ))),
            }
        }
    }
}

/// Reads a density grid (and optionally a gamma grid) from the bytes of a `.vdb` file into a
/// sparse grid: `sigma_t = scale * value` on the active voxels, empty elsewhere (inactive
/// voxels are empty whatever value they store, as OpenVDB's renderers treat them), and
/// `gamma` from the gamma grid's value at each of those voxels (active or not, so a gamma
/// grid can rely on its background). See the module documentation for the placement.
pub fn import_vdb(bytes: &[u8], options: &VdbOptions) -> Result<(SparseGrid, VdbImport), VdbError> {
    let file = VdbFile::parse(bytes)?;
    let info = pick_grid(&file, options.grid, "--grid")?;
    let name = info.name.clone();
    if info.class.as_deref() == Some("level set") {
        return Err(VdbError::new(format!(
            "grid '{name}' is a level set (signed distances, negative inside), not a density: convert it to a fog volume first (OpenVDB's tools::sdfToFogVolume)"
        )));
    }
    let sigma = file.read_scalar(info)?;
    let gamma = match options.gamma_grid {
        None => None,
        Some(g) => {
            let gi = pick_grid(&file, Some(g), "--gamma-grid")?;
            let gamma = file.read_scalar(gi)?;
            let (a, b) = (sigma.transform, gamma.transform);
            let tol = 1e-9 * a.voxel_size;
            let same = (a.voxel_size - b.voxel_size).abs() <= tol
                && a.translation
                    .iter()
                    .zip(b.translation)
                    .all(|(x, y)| (x - y).abs() <= tol.max(1e-12 * x.abs()));
            if !same {
                return Err(VdbError::new(format!(
                    "grid '{g}' has a different transform (voxel size {}, translation {:?}) from grid '{name}' (voxel size {}, translation {:?}): gamma must lie on the density's voxels",
                    b.voxel_size, b.translation, a.voxel_size, a.translation
                )));
            }
            Some(gamma)
        }
    };
    let active = sigma.active_voxels();
    if active > options.max_voxels {
        return Err(VdbError::new(format!(
            "grid '{name}' has {active} active voxels (tiles expanded): more than the limit of {} (raise the memory limit, --max-memory)",
            options.max_voxels
        )));
    }
    let Some((lo, hi)) = sigma.active_bbox() else {
        return Err(VdbError::new(format!(
            "grid '{name}' has no active voxels: nothing to import"
        )));
    };
    let base = lo.map(|c| c.div_euclid(8) * 8);
    let extent = (0..3).map(|d| i64::from(hi[d]) - i64::from(base[d]) + 1).max().unwrap_or(1);
    if extent > i64::from(MAX_RESOLUTION) {
        return Err(VdbError::new(format!(
            "grid '{name}''s active voxels span index box {lo:?} to {hi:?}, {extent} voxels along an axis (from the leaf-aligned corner {base:?}): at most {MAX_RESOLUTION} are supported"
        )));
    }
    let n = extent as u32;
    let scale = options.scale;
    let t = sigma.transform;
    let lookup = gamma.as_ref().map(|g| (g, Lookup::new(&g.tree)));
    let grid_error = |e: crate::sparse::GridError| VdbError::new(format!("grid '{name}': {e}"));
    let mut builder = BrickBuilder::new(n).map_err(grid_error)?;
    // One voxel's sigma_t and gamma, checked.
    let voxel = |c: [i32; 3], value: f64| -> Result<(f32, f32), VdbError> {
        let s = value * scale;
        if !(value.is_finite() && value >= 0.0 && (s as f32).is_finite()) {
            let why = if value.is_finite() && value >= 0.0 {
                format!("times --scale {scale} is {s}, past the largest f32")
            } else {
                "a density must be finite and >= 0 (0 is empty space)".into()
            };
            return Err(VdbError::new(format!(
                "grid '{name}': active voxel {c:?} is {value}: {why}"
            )));
        }
        let g = match &lookup {
            None => 1.0,
            Some((g, l)) => {
                let v = l.get(c).0;
                if !(0.0..=1.0).contains(&v) {
                    return Err(VdbError::new(format!(
                        "grid '{}': voxel {c:?} is {v}, where '{name}' is active: gamma must lie in [0, 1]",
                        g.info.name
                    )));
                }
                v as f32
            }
        };
        Ok((s as f32, g))
    };
    // Leaves are bricks: OpenVDB's bit (x << 6) | (y << 3) | z is our bit x + 8 y + 64 z.
    let (mut sigma_t, mut gammas) = (Vec::with_capacity(512), Vec::with_capacity(512));
    for leaf in &sigma.tree.leaves {
        let mut mask = [0u64; 8];
        sigma_t.clear();
        gammas.clear();
        for (z, word) in mask.iter_mut().enumerate() {
            for y in 0..8usize {
                for x in 0..8usize {
                    let n = (x << 6) | (y << 3) | z;
                    if leaf.active[n / 64] >> (n % 64) & 1 == 0 {
                        continue;
                    }
                    let value = leaf.values.get(n).copied().unwrap_or(sigma.tree.background);
                    let o = leaf.origin;
                    let (s, g) = voxel([o[0] + x as i32, o[1] + y as i32, o[2] + z as i32], value)?;
                    if s > 0.0 {
                        *word |= 1 << (x + 8 * y);
                        sigma_t.push(s);
                        gammas.push(g);
                    }
                }
            }
        }
        let brick = [0, 1, 2].map(|d| ((leaf.origin[d] - base[d]) / 8) as u32);
        builder.push(brick, mask, &sigma_t, &gammas).map_err(grid_error)?;
    }
    // Active tiles cover whole bricks, with one value (gamma may still vary).
    let mut tile_voxels = 0u64;
    for tile in sigma.tree.tiles.iter().filter(|t| t.active) {
        tile_voxels += u64::from(tile.edge).pow(3);
        let per_axis = (tile.edge / 8) as i32;
        for bz in 0..per_axis {
            for by in 0..per_axis {
                for bx in 0..per_axis {
                    let o = [0, 1, 2].map(|d| tile.origin[d] + 8 * [bx, by, bz][d]);
                    sigma_t.clear();
                    gammas.clear();
                    for z in 0..8 {
                        for y in 0..8 {
                            for x in 0..8 {
                                let (s, g) = voxel([o[0] + x, o[1] + y, o[2] + z], tile.value)?;
                                sigma_t.push(s);
                                gammas.push(g);
                            }
                        }
                    }
                    if sigma_t.first().is_some_and(|&s| s > 0.0) {
                        let brick = [0, 1, 2].map(|d| ((o[d] - base[d]) / 8) as u32);
                        builder
                            .push(brick, [u64::MAX; 8], &sigma_t, &gammas)
                            .map_err(grid_error)?;
                    }
                }
            }
        }
    }
    let origin =
        [0, 1, 2].map(|d| (t.voxel_size * (f64::from(base[d]) - 0.5) + t.translation[d]) as f32);
    let grid =
        builder.build().map_err(grid_error)?.with_placement(origin, t.voxel_size as f32).map_err(
            |e| {
                VdbError::new(format!(
                    "grid '{name}': voxel size {} and translation {:?}: {e}",
                    t.voxel_size, t.translation
                ))
            },
        )?;
    let report = VdbImport {
        sigma_grid: name,
        gamma_grid: gamma.as_ref().map(|g| g.info.name.clone()),
        class: sigma.info.class.clone(),
        compression: sigma.info.compression_name(),
        half: sigma.info.half,
        transform: t,
        base,
        index_min: lo,
        index_max: hi,
        active_voxels: active,
        active_tiles: sigma.tree.tiles.iter().filter(|t| t.active).count() as u64,
        tile_voxels,
        leaves: sigma.tree.leaves.len(),
    };
    Ok((grid, report))
}
