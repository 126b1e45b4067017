//! The OpenVDB tree of a float grid, standard configuration 5-4-3: a root table of
//! `4096^3`-voxel internal nodes (32^3 children each), `128^3`-voxel internal nodes (16^3
//! children each) and `8^3` leaves. The topology comes first in the file (masks and tile
//! values, depth first); the leaves' values follow in the same order (`readBuffers`).
//!
//! What is kept is what an importer needs: the leaves with their values and active masks,
//! and the tiles with their extent and state. Inside a node, child `n` of a node with `2^L`
//! children per axis sits at local `(x, y, z)` with `n = x 2^(2L) + y 2^L + z`: z varies
//! fastest, unlike our bricks.

use std::collections::HashMap;

use super::stream::Stream;
use super::values::{read_node_values, Encoding};
use super::VdbError;

/// A leaf: `8^3` values at `origin` (a multiple of 8), with their active bits.
#[derive(Clone, Debug)]
pub struct Leaf {
    /// Index coordinates of the leaf's least voxel, a multiple of 8 on each axis.
    pub origin: [i32; 3],
    /// Bit `n` is voxel `origin + (n >> 6, (n >> 3) & 7, n & 7)`.
    pub active: [u64; 8],
    /// All 512 values, value `n` at voxel bit `n` of `active`; inactive ones are what OpenVDB
    /// restores for them (the background, or the values the node's flags give).
    pub values: Vec<f64>,
}

/// A tile: one value for a cube of `edge^3` voxels at `origin`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tile {
    /// Index coordinates of the least voxel it covers, a multiple of `edge`.
    pub origin: [i32; 3],
    /// Voxels along each axis: 8 (a tile of a lower internal node), 128 (an upper internal
    /// node's) or 4096 (the root's).
    pub edge: u32,
    /// The value of every voxel it covers.
    pub value: f64,
    /// Whether those voxels are active; an import reads only active ones.
    pub active: bool,
}

/// The tree of one grid.
#[derive(Clone, Debug, Default)]
pub struct Tree {
    /// The value where no leaf or tile is, inactive.
    pub background: f64,
    /// Every leaf, in the order the file stores them.
    pub leaves: Vec<Leaf>,
    /// The root's tiles, and the internal nodes' tiles except inactive ones at the background
    /// value (which mean what an absent node means).
    pub tiles: Vec<Tile>,
}

/// Local coordinate `n` of a node with `2^log2` children per axis, scaled by the child edge.
fn child_origin(origin: [i32; 3], n: usize, log2: u32, child_log2: u32) -> [i32; 3] {
    let m = (1usize << log2) - 1;
    let local = [n >> (2 * log2), (n >> log2) & m, n & m];
    let mut o = origin;
    for (c, l) in o.iter_mut().zip(local) {
        *c = c.wrapping_add((l as i32) << child_log2);
    }
    o
}

fn bit(mask: &[u64], n: usize) -> bool {
    mask.get(n / 64).is_some_and(|w| w >> (n % 64) & 1 == 1)
}

/// The bits set in `mask`, ascending.
fn ones(mask: &[u64]) -> impl Iterator<Item = usize> + '_ {
    mask.iter().enumerate().flat_map(|(w, &word)| {
        let mut bits = word;
        std::iter::from_fn(move || {
            (bits != 0).then(|| {
                let b = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                w * 64 + b
            })
        })
    })
}

/// Reads `Tree::readTopology` then `Tree::readBuffers`: `s` is at the topology, and the
/// buffers start at `block_pos`.
pub(crate) fn read_tree(
    s: &mut Stream,
    enc: &mut Encoding,
    block_pos: u64,
) -> Result<Tree, VdbError> {
    let buffers = s.u32("the tree's buffer count")?;
    if buffers != 1 {
        return Err(VdbError::new(format!(
            "the tree has {buffers} buffers per leaf; OpenVDB writes 1 (multi-buffer trees are not supported)"
        )));
    }
    let background = enc.value(s, "the background value")?;
    enc.background = background;
    let mut tree = Tree { background, ..Tree::default() };
    let tile_count = s.u32("the root's tile count")?;
    let child_count = s.u32("the root's child count")?;
    for _ in 0..tile_count {
        let origin = s.coord("a root tile")?;
        let value = enc.value(s, "a root tile")?;
        let active = s.u8("a root tile")? != 0;
        tree.tiles.push(Tile { origin, edge: 4096, value, active });
    }
    let mut leaf_origins: Vec<[i32; 3]> = Vec::new();
    let mut upper_origins = Vec::new();
    for _ in 0..child_count {
        let origin = s.coord("a root child")?;
        if origin.iter().any(|c| c % 4096 != 0) {
            return Err(VdbError::new(format!(
                "root child at {origin:?} is not on the 4096-voxel lattice: not a 5-4-3 tree, or corrupt"
            )));
        }
        upper_origins.push((origin, leaf_origins.len()));
        read_internal(s, enc, origin, 5, &mut tree.tiles, &mut leaf_origins)?;
    }
    // OpenVDB keeps root children in a map ordered by coordinate and reads the buffers in
    // that order; a well-formed file already lists them so.
    let mut sorted = upper_origins.clone();
    sorted.sort_by_key(|&(o, _)| o);
    if sorted.windows(2).any(|w| w[0].0 == w[1].0) {
        return Err(VdbError::new("two root children share an origin: the file is corrupt".into()));
    }
    if sorted != upper_origins {
        return Err(VdbError::new(
            "the root's children are not in coordinate order: the file is corrupt".into(),
        ));
    }
    s.seek(block_pos, "the grid's leaf buffers")?;
    for origin in leaf_origins {
        let node = format!("leaf at {origin:?}");
        let mask = s.mask(8, &node)?;
        let mut active = [0u64; 8];
        active.copy_from_slice(&mask);
        let values = read_node_values(s, enc, &active, 512, &node)?;
        tree.leaves.push(Leaf { origin, active, values });
    }
    Ok(tree)
}

/// `InternalNode::readTopology` of a node with `2^log2` children per axis (5 or 4) at `origin`.
fn read_internal(
    s: &mut Stream,
    enc: &Encoding,
    origin: [i32; 3],
    log2: u32,
    tiles: &mut Vec<Tile>,
    leaves: &mut Vec<[i32; 3]>,
) -> Result<(), VdbError> {
    let count = 1usize << (3 * log2);
    let child_log2 = if log2 == 5 { 7 } else { 3 };
    let node = format!("internal node at {origin:?}");
    let children = s.mask(count / 64, &node)?;
    let active = s.mask(count / 64, &node)?;
    let values = read_node_values(s, enc, &active, count, &node)?;
    // Inactive tiles at the background value are what an absent node means; only the others
    // are kept (an upper node alone has 32768 entries).
    for (n, &value) in values.iter().enumerate() {
        if !bit(&children, n) && (bit(&active, n) || value != enc.background) {
            let o = child_origin(origin, n, log2, child_log2);
            tiles.push(Tile { origin: o, edge: 1 << child_log2, value, active: bit(&active, n) });
        }
    }
    for n in ones(&children) {
        let o = child_origin(origin, n, log2, child_log2);
        if log2 == 5 {
            read_internal(s, enc, o, 4, tiles, leaves)?;
        } else {
            // LeafNode::readTopology: the value mask, read again with the values.
            s.take(64, "a leaf's value mask")?;
            leaves.push(o);
        }
    }
    Ok(())
}

/// Point lookups into a tree, the way OpenVDB's accessor answers: the leaf's value, else the
/// tile's, else the background.
pub struct Lookup<'a> {
    tree: &'a Tree,
    leaves: HashMap<[i32; 3], usize>,
    tiles: HashMap<([i32; 3], u32), usize>,
}

impl<'a> Lookup<'a> {
    /// Indexes the leaves and tiles of `tree` by origin, for [`Lookup::get`].
    pub fn new(tree: &'a Tree) -> Lookup<'a> {
        let leaves = tree.leaves.iter().enumerate().map(|(i, l)| (l.origin, i)).collect();
        let tiles = tree.tiles.iter().enumerate().map(|(i, t)| ((t.origin, t.edge), i)).collect();
        Lookup { tree, leaves, tiles }
    }

    /// The value at voxel `c`, and whether it is active.
    pub fn get(&self, c: [i32; 3]) -> (f64, bool) {
        let floor = |edge: i32| c.map(|x| x & !(edge - 1));
        if let Some(leaf) = self.leaves.get(&floor(8)).and_then(|&i| self.tree.leaves.get(i)) {
            let [x, y, z] = c.map(|x| (x & 7) as usize);
            let n = (x << 6) | (y << 3) | z;
            return (
                leaf.values.get(n).copied().unwrap_or(self.tree.background),
                bit(&leaf.active, n),
            );
        }
        for edge in [8u32, 128, 4096] {
            if let Some(t) =
                self.tiles.get(&(floor(edge as i32), edge)).and_then(|&i| self.tree.tiles.get(i))
            {
                return (t.value, t.active);
            }
        }
        (self.tree.background, false)
    }
}
