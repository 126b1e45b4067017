//! Writing a grid as an OpenVDB `.vdb` file: `density` (sigma_t, a fog volume), `gamma` unless it
//! is 1 everywhere, and `albedo` (a `vec3s` grid) when the grid has albedo, the names Houdini,
//! Blender and OpenVDB's renderers look for. SGGX channels have no OpenVDB counterpart and are
//! left out.
//!
//! The file is what OpenVDB 10 writes with `COMPRESS_ZIP | COMPRESS_ACTIVE_MASK` (format 224):
//! each brick becomes a leaf, only active values are stored, zlib compressed where that helps.
//! Index `(i, j, k)` is our voxel `(i, j, k)` and the transform is `voxel_size * ijk + origin +
//! voxel_size / 2`: OpenVDB centres its voxels on index points, so each voxel covers the same
//! world box in both programs, and [`super::import_vdb`] reads the file back to the same grid
//! (moved to the leaf-aligned corner of its occupied voxels).

use std::collections::BTreeMap;
use std::io::{self, Write};

use flate2::write::ZlibEncoder;
use flate2::Compression;

use super::values::{COMPRESS_ACTIVE_MASK, COMPRESS_ZIP};
use super::{MAGIC, NEWEST_VERSION};
use crate::sparse::{ChannelData, ChannelKind, SparseGrid, EMPTY_BRICK};

/// A fixed UUID: the file's identity only matters to OpenVDB's delayed loading of one file
/// opened twice, and a fixed one keeps the output reproducible.
const UUID: &[u8; 36] = b"6e6f6e65-7870-4000-8000-766462777269";

/// One grid of the file: its name, class, and where each voxel's value comes from.
struct Export<'g> {
    name: &'static str,
    class: &'static str,
    channels: Vec<&'g ChannelData>,
}

fn exports(grid: &SparseGrid) -> Vec<Export<'_>> {
    let mut out =
        vec![Export { name: "density", class: "fog volume", channels: vec![grid.sigma_t()] }];
    if *grid.gamma() != ChannelData::Constant(1.0) {
        out.push(Export { name: "gamma", class: "unknown", channels: vec![grid.gamma()] });
    }
    let albedo =
        [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB].map(|k| grid.channel(k));
    if let [Some(r), Some(g), Some(b)] = albedo {
        out.push(Export { name: "albedo", class: "unknown", channels: vec![r, g, b] });
    }
    out
}

/// The names of the grids [`write_vdb`] writes for `grid`, in file order.
pub fn exported_grids(grid: &SparseGrid) -> Vec<&'static str> {
    exports(grid).iter().map(|e| e.name).collect()
}

fn string(buf: &mut Vec<u8>, s: &str) {
    buf.extend_from_slice(&(s.len() as u32).to_le_bytes());
    buf.extend_from_slice(s.as_bytes());
}

fn vec3d(buf: &mut Vec<u8>, v: [f64; 3]) {
    for c in v {
        buf.extend_from_slice(&c.to_le_bytes());
    }
}

/// A node's values as `io::writeCompressedValues` writes them with active-mask compression and
/// every inactive value at the background: flag 0, then the active values, zlib compressed
/// behind their size, or raw behind minus their size where zlib does not shrink them.
fn node_values(buf: &mut Vec<u8>, active_values: &[u8]) -> io::Result<()> {
    buf.push(0);
    let mut z = ZlibEncoder::new(Vec::new(), Compression::default());
    z.write_all(active_values)?;
    let packed = z.finish()?;
    if !active_values.is_empty() && packed.len() < active_values.len() {
        buf.extend_from_slice(&(packed.len() as i64).to_le_bytes());
        buf.extend_from_slice(&packed);
    } else {
        buf.extend_from_slice(&(-(active_values.len() as i64)).to_le_bytes());
        buf.extend_from_slice(active_values);
    }
    Ok(())
}

/// The tree shape every grid of the file shares: the occupied bricks as leaves, under the lower
/// (128^3) and upper (4096^3; one suffices, as grids are at most 2048^3) internal nodes.
struct Shape {
    /// Lower node index in the upper node -> leaf index in the lower node -> brick number.
    lowers: BTreeMap<usize, BTreeMap<usize, usize>>,
    /// Per brick: its origin in voxels.
    origins: Vec<[u32; 3]>,
    /// Per brick: its active mask as a leaf stores it (bit `(x << 6) | (y << 3) | z`), written
    /// twice per grid (topology and buffers) and the same for every grid.
    leaf_masks: Vec<Vec<u8>>,
}

fn shape(grid: &SparseGrid) -> Shape {
    let b = grid.bricks_per_axis() as usize;
    let mut lowers: BTreeMap<usize, BTreeMap<usize, usize>> = BTreeMap::new();
    let mut origins = vec![[0u32; 3]; grid.bricks().len()];
    for (id, &entry) in grid.brick_table().iter().enumerate() {
        if entry == EMPTY_BRICK {
            continue;
        }
        let o = [id % b, id / b % b, id / b / b].map(|c| (c * 8) as u32);
        if let Some(slot) = origins.get_mut(entry as usize) {
            *slot = o;
        }
        // Child n of a node with 2^L children per axis is (x << 2L) + (y << L) + z.
        let [x, y, z] = o.map(|c| c as usize);
        let lower = ((x >> 7) << 10) | ((y >> 7) << 5) | (z >> 7);
        let leaf = (((x >> 3) & 15) << 8) | (((y >> 3) & 15) << 4) | ((z >> 3) & 15);
        lowers.entry(lower).or_default().insert(leaf, entry as usize);
    }
    let leaf_masks = (0..origins.len()).map(|brick| leaf_mask(grid, &origins, brick)).collect();
    Shape { lowers, origins, leaf_masks }
}

fn mask_bytes(bits: impl Iterator<Item = usize>, count: usize) -> Vec<u8> {
    let mut words = vec![0u64; count / 64];
    for n in bits {
        if let Some(w) = words.get_mut(n / 64) {
            *w |= 1 << (n % 64);
        }
    }
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// One grid: descriptor, metadata, transform, topology and leaf buffers, with the positions in
/// the descriptor patched once known. `at` is the grid's offset in the file.
fn encode_grid(
    grid: &SparseGrid,
    shape: &Shape,
    export: &Export,
    at: usize,
) -> io::Result<Vec<u8>> {
    let components = export.channels.len();
    let tree_type = if components == 3 { "Tree_vec3s_5_4_3" } else { "Tree_float_5_4_3" };
    let mut buf = Vec::new();
    string(&mut buf, export.name);
    string(&mut buf, tree_type);
    string(&mut buf, "");
    let positions = buf.len();
    buf.extend_from_slice(&[0u8; 24]);
    let grid_pos = at + buf.len();
    buf.extend_from_slice(&(COMPRESS_ZIP | COMPRESS_ACTIVE_MASK).to_le_bytes());
    // Metadata: class and name, strings.
    buf.extend_from_slice(&2u32.to_le_bytes());
    for (key, value) in [("class", export.class), ("name", export.name)] {
        string(&mut buf, key);
        string(&mut buf, "string");
        string(&mut buf, value);
    }
    let h = f64::from(grid.voxel_size());
    let o = grid.origin().map(|c| f64::from(c) + h / 2.0);
    string(&mut buf, "UniformScaleTranslateMap");
    for v in [o, [h; 3], [h; 3], [1.0 / h; 3], [1.0 / (h * h); 3], [0.5 / h; 3]] {
        vec3d(&mut buf, v);
    }
    // Topology: one buffer per leaf, the background (zero), no root tiles, one upper node.
    buf.extend_from_slice(&1u32.to_le_bytes());
    buf.extend_from_slice(&vec![0u8; 4 * components]);
    buf.extend_from_slice(&0u32.to_le_bytes());
    let uppers = u32::from(!shape.lowers.is_empty());
    buf.extend_from_slice(&uppers.to_le_bytes());
    if uppers == 1 {
        coord(&mut buf, [0, 0, 0]);
        buf.extend_from_slice(&mask_bytes(shape.lowers.keys().copied(), 32768));
        buf.extend_from_slice(&[0u8; 4096]);
        node_values(&mut buf, &[])?;
        for leaves in shape.lowers.values() {
            buf.extend_from_slice(&mask_bytes(leaves.keys().copied(), 4096));
            buf.extend_from_slice(&[0u8; 512]);
            node_values(&mut buf, &[])?;
            for &brick in leaves.values() {
                buf.extend_from_slice(&shape.leaf_masks[brick]);
            }
        }
    }
    let block_pos = at + buf.len();
    for leaves in shape.lowers.values() {
        for &brick in leaves.values() {
            buf.extend_from_slice(&shape.leaf_masks[brick]);
            let mut values = Vec::new();
            let origin = shape.origins.get(brick).copied().unwrap_or_default();
            for n in 0..512u32 {
                let [x, y, z] =
                    [origin[0] + (n >> 6), origin[1] + ((n >> 3) & 7), origin[2] + (n & 7)];
                if let Some(slot) = grid.slot(x, y, z) {
                    for c in &export.channels {
                        values.extend_from_slice(&c.at(slot).to_le_bytes());
                    }
                }
            }
            node_values(&mut buf, &values)?;
        }
    }
    let end_pos = at + buf.len();
    for (k, p) in [grid_pos, block_pos, end_pos].into_iter().enumerate() {
        buf[positions + 8 * k..positions + 8 * k + 8].copy_from_slice(&(p as i64).to_le_bytes());
    }
    Ok(buf)
}

fn coord(buf: &mut Vec<u8>, c: [i32; 3]) {
    for v in c {
        buf.extend_from_slice(&v.to_le_bytes());
    }
}

/// A leaf's active mask in OpenVDB's order (z fastest) from the brick's (x fastest).
fn leaf_mask(grid: &SparseGrid, origins: &[[u32; 3]], brick: usize) -> Vec<u8> {
    let origin = origins.get(brick).copied().unwrap_or_default();
    let bits = (0..512usize).filter(|&n| {
        let [x, y, z] = [n >> 6, (n >> 3) & 7, n & 7].map(|c| c as u32);
        grid.slot(origin[0] + x, origin[1] + y, origin[2] + z).is_some()
    });
    mask_bytes(bits, 512)
}

/// Writes `grid` as an OpenVDB file (see the module documentation).
pub fn write_vdb<W: Write>(grid: &SparseGrid, mut out: W) -> io::Result<()> {
    let mut file = Vec::new();
    file.extend_from_slice(&MAGIC);
    file.extend_from_slice(&NEWEST_VERSION.to_le_bytes());
    file.extend_from_slice(&10u32.to_le_bytes());
    file.extend_from_slice(&0u32.to_le_bytes());
    file.push(1);
    file.extend_from_slice(UUID);
    file.extend_from_slice(&0u32.to_le_bytes());
    let exports = exports(grid);
    file.extend_from_slice(&(exports.len() as i32).to_le_bytes());
    let shape = shape(grid);
    for export in &exports {
        let encoded = encode_grid(grid, &shape, export, file.len())?;
        file.extend_from_slice(&encoded);
    }
    out.write_all(&file)?;
    out.flush()
}

/// Writes `grid` atomically to `path` as a `.vdb` file ([`write_vdb`]).
pub fn save(grid: &SparseGrid, path: impl AsRef<std::path::Path>) -> io::Result<()> {
    crate::atomic_file::write_with(path.as_ref(), |w| write_vdb(grid, w))
}
