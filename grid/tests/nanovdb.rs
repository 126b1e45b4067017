//! The NanoVDB writer (`nonexp_grid::nanovdb`).
//!
//! Without NanoVDB: facts that follow from the headers' definitions (the file header and
//! metadata records of `util/IO.h`, the struct sizes and offsets of `NanoVDB.h` for float and
//! Vec3f, the CRCs of `util/GridChecksum.h`) and from the grid, read back by a decoder written
//! here from those definitions alone, following the child offsets from the root to the leaves.
//!
//! With NanoVDB (the ignored test, which `.ci/run` runs after installing the Debian packages
//! `libnanovdb-tools libnanovdb-dev`): `nanovdb_validate` must pass every grid of files written
//! for several grids, and `tools/nvdb_dump.cpp`, compiled here against the installed headers,
//! must read back from each exactly the grid's voxels and values, its placement, and bytes that
//! NanoVDB's own statistics and checksum recompute unchanged.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use std::collections::BTreeMap;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::process::Command;

use nonexp_core::rng::SplitMix64;
use nonexp_grid::{nanovdb, ChannelData, ChannelKind, GridBuilder, SparseGrid, Storage};

// ---------------------------------------------------------------------------------------------
// The specification, as numbers

/// "NanoVDB0", little-endian.
const MAGIC: u64 = 0x3042_4456_6f6e_614e;
const GRID: usize = 672;
const TREE: usize = 64;
const ROOT_TILE: usize = 32;
const METADATA: usize = 176;
/// The renderer's albedo where a grid stores none (Mitsuba's default).
const DEFAULT_ALBEDO: f32 = 0.75;

/// `sizeof` and `offsetof` of NanoVDB.h's node structs for one value type (x86-64).
#[derive(Clone, Copy, Debug)]
struct Sizes {
    components: usize,
    grid_type: u32,
    root: usize,
    upper: usize,
    lower: usize,
    leaf: usize,
    /// `offsetof(InternalData, mTable)`, the same for both internal levels.
    upper_table: usize,
    lower_table: usize,
    /// `sizeof(InternalData::Tile)`, the union of a value and an `int64_t`.
    slot: usize,
    /// `offsetof(LeafData, mValues)`.
    values: usize,
}

const FLOAT: Sizes = Sizes {
    components: 1,
    grid_type: 1,
    root: 64,
    upper: 270_400,
    lower: 33_856,
    leaf: 2144,
    upper_table: 8256,
    lower_table: 1088,
    slot: 8,
    values: 96,
};

const VEC3F: Sizes = Sizes {
    components: 3,
    grid_type: 6,
    root: 96,
    upper: 532_544,
    lower: 66_624,
    leaf: 6272,
    upper_table: 8256,
    lower_table: 1088,
    slot: 16,
    values: 128,
};

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes(b[at..at + 2].try_into().unwrap())
}
fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}
fn i32_at(b: &[u8], at: usize) -> i32 {
    i32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}
fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}
fn i64_at(b: &[u8], at: usize) -> i64 {
    i64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}
fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}
fn f64_at(b: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(b[at..at + 8].try_into().unwrap())
}

/// `io::stringHash` of util/IO.h.
fn string_hash(s: &str) -> u64 {
    let mut hash = 0u64;
    for &c in s.as_bytes() {
        let overflow = hash >> 56;
        hash = hash.wrapping_mul(67);
        hash = hash.wrapping_add(u64::from(c) + overflow);
    }
    hash
}

/// One grid of a file: its metadata record, name and buffer.
struct Record {
    meta: Vec<u8>,
    name: String,
    buffer: Vec<u8>,
}

/// A file of one segment: header (magic, version, grid count, codec), the records with their
/// null-terminated names, then the buffers, and nothing after them.
fn parse(file: &[u8]) -> (u32, Vec<Record>) {
    assert_eq!(u64_at(file, 0), MAGIC, "file magic");
    let version = u32_at(file, 8);
    let count = u16_at(file, 12) as usize;
    assert_eq!(u16_at(file, 14), 0, "codec NONE");
    let mut at = 16;
    let mut records = Vec::new();
    for _ in 0..count {
        let meta = file[at..at + METADATA].to_vec();
        let name_size = u32_at(&meta, 136) as usize;
        let name_bytes = &file[at + METADATA..at + METADATA + name_size];
        assert_eq!(name_bytes.last(), Some(&0), "names are null-terminated");
        let name = std::str::from_utf8(&name_bytes[..name_size - 1]).unwrap().to_string();
        records.push(Record { meta, name, buffer: Vec::new() });
        at += METADATA + name_size;
    }
    for r in &mut records {
        let size = u64_at(&r.meta, 8) as usize;
        r.buffer = file[at..at + size].to_vec();
        at += size;
    }
    assert_eq!(at, file.len(), "the file ends after the last grid");
    (version, records)
}

fn write(grid: &SparseGrid) -> Vec<u8> {
    let mut bytes = Vec::new();
    nanovdb::write_nanovdb(grid, &mut bytes).unwrap();
    bytes
}

/// The grids the module documentation promises, in order, with their node sizes.
fn expected_grids(grid: &SparseGrid) -> Vec<(&'static str, Sizes)> {
    let mut out = vec![("sigma_t", FLOAT)];
    if *grid.gamma() != ChannelData::Constant(1.0) {
        out.push(("gamma", FLOAT));
    }
    let albedo = [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB];
    if albedo.iter().any(|&k| grid.channel(k).is_some()) {
        out.push(("albedo", VEC3F));
    }
    out
}

/// The value each exported grid should hold at an occupied voxel.
fn expected_value(grid: &SparseGrid, name: &str, [i, j, k]: [u32; 3]) -> Vec<f32> {
    let v = |kind| grid.value(kind, i, j, k);
    match name {
        "sigma_t" => vec![v(ChannelKind::SigmaT).unwrap()],
        "gamma" => vec![v(ChannelKind::Gamma).unwrap()],
        "albedo" => [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB]
            .iter()
            .map(|&c| v(c).unwrap_or(DEFAULT_ALBEDO))
            .collect(),
        _ => panic!("unexpected grid {name}"),
    }
}

/// Node counts a grid needs: one leaf per occupied brick, one lower node per occupied 128^3
/// block, one upper node per occupied 4096^3 block.
fn node_counts(grid: &SparseGrid) -> [usize; 3] {
    let coords = grid.occupied_coordinates();
    let distinct = |shift: u32| {
        let mut blocks: Vec<[u32; 3]> = coords.iter().map(|c| c.map(|x| x >> shift)).collect();
        blocks.sort_unstable();
        blocks.dedup();
        blocks.len()
    };
    [distinct(3), distinct(7), distinct(12)]
}

/// The inclusive box of the occupied voxels.
fn occupied_box(grid: &SparseGrid) -> Option<[[i32; 3]; 2]> {
    let coords = grid.occupied_coordinates();
    let first = coords.first()?;
    let mut b = [first.map(|c| c as i32); 2];
    for c in &coords {
        for a in 0..3 {
            b[0][a] = b[0][a].min(c[a] as i32);
            b[1][a] = b[1][a].max(c[a] as i32);
        }
    }
    Some(b)
}

/// The active voxels of a grid buffer and their values, found by following the root tiles' and
/// internal nodes' child offsets down to the leaves.
fn decode(buf: &[u8], s: Sizes) -> BTreeMap<[i32; 3], Vec<f32>> {
    let mut out = BTreeMap::new();
    let root = GRID + u64_at(buf, GRID + 24) as usize;
    let children = |node: usize, log2dim: u32, table: usize| -> Vec<usize> {
        let mask = 32 + (1usize << (3 * log2dim)) / 8;
        let mut found = Vec::new();
        for slot in 0..1usize << (3 * log2dim) {
            if buf[mask + node + slot / 8] >> (slot % 8) & 1 == 1 {
                let offset = i64_at(buf, node + table + slot * s.slot);
                assert!(offset > 0, "children follow their parents");
                found.push(node + offset as usize);
            }
        }
        found
    };
    for t in 0..u32_at(buf, root + 24) as usize {
        let tile = root + s.root + t * ROOT_TILE;
        let upper = root + usize::try_from(i64_at(buf, tile + 8)).unwrap();
        assert_eq!(upper % 32, 0);
        for lower in children(upper, 5, s.upper_table) {
            assert_eq!(lower % 32, 0);
            for leaf in children(lower, 4, s.lower_table) {
                assert_eq!(leaf % 32, 0);
                let origin = [0, 4, 8].map(|o| i32_at(buf, leaf + o) & !7);
                for n in 0..512 {
                    if u64_at(buf, leaf + 16 + 8 * (n / 64)) >> (n % 64) & 1 == 1 {
                        let ijk = [
                            origin[0] + (n >> 6) as i32,
                            origin[1] + (n >> 3 & 7) as i32,
                            origin[2] + (n & 7) as i32,
                        ];
                        let at = leaf + s.values + n * 4 * s.components;
                        let v = (0..s.components).map(|c| f32_at(buf, at + 4 * c)).collect();
                        assert!(out.insert(ijk, v).is_none(), "voxel {ijk:?} twice");
                    }
                }
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Test grids

/// Uniform in `0..n`.
fn below(rng: &mut SplitMix64, n: u32) -> u32 {
    ((rng.next_f64() * f64::from(n)) as u32).min(n - 1)
}

/// `count` random voxels in an `n^3` grid with per-voxel gamma (about half in a small cluster,
/// so that some leaves hold many voxels), placed at `origin` with voxel size `h`.
fn random(n: u32, count: usize, seed: u64, origin: [f32; 3], h: f32) -> SparseGrid {
    let mut rng = SplitMix64::new(seed);
    let mut b = GridBuilder::new(n).unwrap();
    for _ in 0..count {
        let c = if rng.next_f64() < 0.5 {
            [below(&mut rng, n), below(&mut rng, n), below(&mut rng, n)]
        } else {
            [0, 1, 2].map(|a| (n / 3 + a * 5 + below(&mut rng, 12)).min(n - 1))
        };
        let sigma = (0.01 + 50.0 * rng.next_f64() * rng.next_f64()) as f32;
        b.insert(c[0], c[1], c[2], sigma, rng.next_f64() as f32);
    }
    b.build().with_placement(origin, h).unwrap()
}

fn with_albedo(mut grid: SparseGrid, kinds: &[ChannelKind], seed: u64) -> SparseGrid {
    let mut rng = SplitMix64::new(seed);
    let count = grid.occupied_voxels() as usize;
    for &kind in kinds {
        grid.add_channel(kind, (0..count).map(|_| rng.next_f64() as f32).collect()).unwrap();
    }
    grid
}

const RGB: [ChannelKind; 3] = [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB];

/// The grids both the structural and the NanoVDB checks run on, named.
fn cases() -> Vec<(&'static str, SparseGrid)> {
    let single = {
        let mut b = GridBuilder::new(1).unwrap();
        b.insert(0, 0, 0, 3.0, 1.0);
        b.build()
    };
    // Corners 1599 voxels apart: 13 lower nodes (128^3) per axis, still one upper node (4096^3).
    // Not 2048: GridBuilder's u32 sort key (brick id * 512 + voxel) overflows past n = 1624.
    let corners = {
        let n = 1600;
        let mut b = GridBuilder::new(n).unwrap();
        let mut value = 1.0;
        for k in [0, n - 1] {
            for j in [0, n - 1] {
                for i in [0, n - 1] {
                    b.insert(i, j, k, value, value / 10.0);
                    value += 1.0;
                }
            }
        }
        b.insert(800, 800, 800, 0.5, 0.0);
        b.insert(807, 800, 800, 0.25, 0.125);
        b.build().with_placement([-10.0, 5.0, 0.25], 0.01).unwrap()
    };
    let albedo = with_albedo(random(300, 6000, 7, [-3.7, 0.1, 12.0], 0.0173), &RGB, 8);
    let red_only =
        with_albedo(random(150, 800, 9, [0.0; 3], 1.0 / 150.0), &[ChannelKind::AlbedoR], 10);
    let exponential = {
        let mut b = GridBuilder::new(160).unwrap();
        for i in 0..160 {
            b.insert(i, (i * 7) % 160, (i * 13) % 160, 1.0 + i as f32, 1.0);
        }
        b.build().with_placement([100.0, -50.0, 0.0], 2.5).unwrap()
    };
    let half = {
        let mut b = GridBuilder::new(40).unwrap();
        for i in 0..40 {
            b.insert(i, i, 39 - i, 2.0 * i as f32 + 0.5, 0.5);
        }
        b.build()
    };
    let compact = with_albedo(random(200, 3000, 11, [1.0, 2.0, 3.0], 0.5), &RGB, 12)
        .with_storage(Storage::Compact)
        .unwrap();
    let sggx = {
        let mut g = random(64, 500, 13, [0.0; 3], 1.0 / 64.0);
        let count = g.occupied_voxels() as usize;
        for kind in nonexp_grid::SGGX_CHANNELS {
            g.add_channel(kind, vec![0.25; count]).unwrap();
        }
        g
    };
    let empty = GridBuilder::new(17).unwrap().build();
    vec![
        ("single voxel", single),
        ("1600^3 corners and centre", corners),
        ("300^3 random with albedo", albedo),
        ("red albedo only", red_only),
        ("exponential", exponential),
        ("gamma 0.5 everywhere", half),
        ("compact storage", compact),
        ("sggx", sggx),
        ("empty", empty),
    ]
}

// ---------------------------------------------------------------------------------------------
// Without NanoVDB

#[test]
fn file_header_and_records_follow_io_h() {
    for (case, grid) in cases() {
        let file = write(&grid);
        let (version, records) = parse(&file);
        assert_eq!(version >> 21, 32, "{case}: major version 32");
        assert_eq!(version, 32 << 21 | 4 << 10 | 2, "{case}: 32.4.2");
        let expected = expected_grids(&grid);
        let names: Vec<&str> = records.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, expected.iter().map(|e| e.0).collect::<Vec<_>>(), "{case}");
        assert_eq!(names, nanovdb::exported_grids(&grid), "{case}");
        let [leaves, lowers, uppers] = node_counts(&grid);
        for (r, (name, sizes)) in records.iter().zip(&expected) {
            let m = &r.meta;
            assert_eq!(u64_at(m, 0), u64_at(m, 8), "{case} {name}: uncompressed");
            assert_eq!(u64_at(m, 16), string_hash(name), "{case} {name}: name hash");
            assert_eq!(u64_at(m, 24), u64::from(grid.occupied_voxels()), "{case} {name}");
            assert_eq!(u32_at(m, 32), sizes.grid_type, "{case} {name}: grid type");
            let class = if *name == "sigma_t" { 2 } else { 0 };
            assert_eq!(u32_at(m, 36), class, "{case} {name}: fog volume or unknown");
            for a in 0..3 {
                assert_eq!(f64_at(m, 112 + 8 * a), f64::from(grid.voxel_size()), "{case} {name}");
            }
            let counts = [0, 1, 2, 3].map(|l| u32_at(m, 140 + 4 * l) as usize);
            assert_eq!(counts, [leaves, lowers, uppers, 1], "{case} {name}: node counts");
            assert_eq!([0, 1, 2].map(|l| u32_at(m, 156 + 4 * l)), [0; 3], "{case}: no tiles");
            assert_eq!(u32_at(m, 172), version, "{case} {name}");
            // The metadata repeats the grid's boxes.
            assert_eq!(m[40..88], r.buffer[560..608], "{case} {name}: world box");
            let root = GRID + TREE;
            assert_eq!(m[88..112], r.buffer[root..root + 24], "{case} {name}: index box");
        }
    }
}

#[test]
fn grid_buffers_are_aligned_and_sized_by_their_nodes() {
    for (case, grid) in cases() {
        let file = write(&grid);
        let (_, records) = parse(&file);
        let [leaves, lowers, uppers] = node_counts(&grid);
        for (r, (name, s)) in records.iter().zip(expected_grids(&grid)) {
            let b = &r.buffer;
            let root = GRID + TREE;
            let first_upper = root + s.root + uppers * ROOT_TILE;
            let first_lower = first_upper + uppers * s.upper;
            let first_leaf = first_lower + lowers * s.lower;
            let size = first_leaf + leaves * s.leaf;
            assert_eq!(b.len(), size, "{case} {name}: breadth-first, no blind data");
            for at in [root, first_upper, first_lower, first_leaf, size] {
                assert_eq!(at % 32, 0, "{case} {name}: 32-byte aligned");
            }
            assert_eq!(u64_at(b, 0), MAGIC, "{case} {name}");
            assert_ne!(u64_at(b, 8), u64::MAX, "{case} {name}: a checksum, not the disabled one");
            assert_eq!(u32_at(b, 16), u32_at(&file, 8), "{case} {name}: version");
            assert_eq!((u32_at(b, 24), u32_at(b, 28)), (0, 1), "{case} {name}: one grid a buffer");
            assert_eq!(u64_at(b, 32) as usize, size, "{case} {name}");
            assert_eq!(&b[40..40 + name.len() + 1], format!("{name}\0").as_bytes());
            assert_eq!(u32_at(b, 636), s.grid_type, "{case} {name}");
            assert_eq!((i64_at(b, 640), u32_at(b, 648)), (0, 0), "{case} {name}: no blind data");
            let flags = u32_at(b, 20);
            assert_eq!(flags & 1 << 5, 1 << 5, "{case} {name}: breadth-first");
            assert_eq!(flags & 0b11100, 0b11100, "{case} {name}: min/max, average, deviation");
            assert_eq!(flags & 2 != 0, grid.occupied_voxels() > 0, "{case} {name}: has a box");
            // TreeData: first leaf, lower, upper node and root as offsets from the tree.
            let offset = |count: usize, at: usize| if count > 0 { (at - GRID) as u64 } else { 0 };
            let offsets = [0, 1, 2, 3].map(|l| u64_at(b, GRID + 8 * l));
            let want = [
                offset(leaves, first_leaf),
                offset(lowers, first_lower),
                offset(uppers, first_upper),
                TREE as u64,
            ];
            assert_eq!(offsets, want, "{case} {name}: node offsets");
            let counts = [0, 1, 2].map(|l| u32_at(b, GRID + 32 + 4 * l) as usize);
            assert_eq!(counts, [leaves, lowers, uppers], "{case} {name}");
            assert_eq!(u64_at(b, GRID + 56), u64::from(grid.occupied_voxels()), "{case} {name}");
            assert_eq!(u32_at(b, root + 24) as usize, uppers, "{case} {name}: root tiles");
        }
    }
}

#[test]
fn every_voxel_is_where_nanovdb_looks_for_it() {
    for (case, grid) in cases() {
        let (_, records) = parse(&write(&grid));
        let coords = grid.occupied_coordinates();
        for (r, (name, s)) in records.iter().zip(expected_grids(&grid)) {
            let found = decode(&r.buffer, s);
            assert_eq!(found.len(), coords.len(), "{case} {name}: active voxels");
            for &c in &coords {
                let ijk = c.map(|x| x as i32);
                let got = found.get(&ijk).unwrap_or_else(|| panic!("{case} {name}: no {c:?}"));
                let want = expected_value(&grid, name, c);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(got), bits(&want), "{case} {name} at {c:?}");
            }
            // The index box of the root, of what is occupied (NanoVDB's empty box otherwise).
            let root = GRID + TREE;
            let index = [0, 1, 2, 3, 4, 5].map(|a| i32_at(&r.buffer, root + 4 * a));
            let want = occupied_box(&grid)
                .map_or([i32::MAX, i32::MAX, i32::MAX, i32::MIN, i32::MIN, i32::MIN], |[lo, hi]| {
                    [lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]]
                });
            assert_eq!(index, want, "{case} {name}: index box");
        }
    }
}

#[test]
fn the_map_puts_index_points_at_voxel_centres() {
    for (case, grid) in cases() {
        let (_, records) = parse(&write(&grid));
        let h = f64::from(grid.voxel_size());
        let o = grid.origin().map(f64::from);
        for r in &records {
            let b = &r.buffer;
            let map = 296;
            for (row, o) in o.iter().enumerate() {
                for col in 0..3 {
                    let want = if row == col { h } else { 0.0 };
                    assert_eq!(f64_at(b, map + 88 + 8 * (3 * row + col)), want, "{case} matD");
                    assert_eq!(f32_at(b, map + 4 * (3 * row + col)), want as f32, "{case} matF");
                    let inverse = f64_at(b, map + 160 + 8 * (3 * row + col));
                    if row == col {
                        assert!((inverse * h - 1.0).abs() < 1e-15, "{case}: inverse {inverse}");
                    } else {
                        assert_eq!(inverse, 0.0);
                    }
                }
                // Index point 0 is the centre of voxel 0.
                let t = f64_at(b, map + 232 + 8 * row);
                assert!((t - (o + h / 2.0)).abs() <= 1e-12 * (1.0 + t.abs()), "{case} {t}");
                assert_eq!(f32_at(b, map + 72 + 4 * row), t as f32, "{case} vecF");
                assert_eq!(f64_at(b, 608 + 8 * row), h, "{case} voxel size");
            }
            // The world box: the map of the index box [min, max + 1] (NanoVDB's definition).
            if let Some([lo, hi]) = occupied_box(&grid) {
                for a in 0..3 {
                    let at = |x: f64| o[a] + h / 2.0 + h * x;
                    let (wlo, whi) = (f64_at(b, 560 + 8 * a), f64_at(b, 584 + 8 * a));
                    let tol = 1e-9 * (1.0 + at(f64::from(hi[a]) + 1.0).abs());
                    assert!((wlo - at(f64::from(lo[a]))).abs() < tol, "{case} world min {wlo}");
                    assert!((whi - at(f64::from(hi[a]) + 1.0)).abs() < tol, "{case} world max");
                }
            }
        }
    }
}

#[test]
fn checksums_are_the_two_crcs_of_grid_checksum_h() {
    for (case, grid) in cases() {
        let (_, records) = parse(&write(&grid));
        let [leaves, lowers, uppers] = node_counts(&grid);
        for (r, (name, s)) in records.iter().zip(expected_grids(&grid)) {
            let b = &r.buffer;
            let head = GRID + TREE + s.root + uppers * ROOT_TILE;
            let stored = u64_at(b, 8);
            assert_eq!(stored as u32, crc32fast::hash(&b[16..head]), "{case} {name}: head");
            // Then one CRC per node, upper nodes first, each widened to uint_fast32_t (8 bytes).
            let mut nodes = crc32fast::Hasher::new();
            let mut at = head;
            for (count, size) in [(uppers, s.upper), (lowers, s.lower), (leaves, s.leaf)] {
                for _ in 0..count {
                    nodes.update(&u64::from(crc32fast::hash(&b[at..at + size])).to_le_bytes());
                    at += size;
                }
            }
            let want = if uppers == 0 { u32::MAX } else { nodes.finalize() };
            assert_eq!((stored >> 32) as u32, want, "{case} {name}: nodes");
        }
    }
}

#[test]
fn leaf_statistics_are_those_of_its_active_values() {
    // One leaf, three voxels: min, max, population mean and standard deviation.
    let mut b = GridBuilder::new(8).unwrap();
    for (i, v) in [(0, 1.0f32), (3, 2.0), (7, 6.0)] {
        b.insert(i, 1, 2, v, 1.0);
    }
    let (_, records) = parse(&write(&b.build()));
    let buf = &records[0].buffer;
    let leaf = buf.len() - FLOAT.leaf;
    assert_eq!([0, 4, 8].map(|o| i32_at(buf, leaf + o)), [0, 1, 2], "box min");
    assert_eq!(buf[leaf + 12..leaf + 16], [7, 0, 0, 2], "box extent, has-box flag");
    assert_eq!([80, 84, 88].map(|o| f32_at(buf, leaf + o)), [1.0, 6.0, 3.0]);
    let deviation = ((4.0 + 1.0 + 9.0) / 3.0f64).sqrt() as f32;
    assert_eq!(f32_at(buf, leaf + 92), deviation);
}

#[test]
fn sggx_and_exponential_gamma_are_left_out() {
    let grids = cases();
    let get = |name: &str| &grids.iter().find(|c| c.0 == name).unwrap().1;
    assert_eq!(nanovdb::exported_grids(get("sggx")), ["sigma_t", "gamma"]);
    assert_eq!(nanovdb::exported_grids(get("exponential")), ["sigma_t"]);
    assert_eq!(nanovdb::exported_grids(get("red albedo only")), ["sigma_t", "gamma", "albedo"]);
    let text = String::from_utf8_lossy(&write(get("sggx"))).into_owned();
    assert!(!text.contains("sggx"), "no SGGX grid or name");
}

#[test]
fn save_is_atomic_and_write_errors_come_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.nvdb");
    let grid = &cases()[2].1;
    nanovdb::save(grid, &path).unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), write(grid));
    assert!(nanovdb::save(grid, dir.path()).is_err(), "a directory is not a file");

    /// Accepts `left` bytes, then fails.
    struct Full {
        left: usize,
    }
    impl Write for Full {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.left == 0 {
                return Err(io::Error::other("disk full"));
            }
            let n = buf.len().min(self.left);
            self.left -= n;
            Ok(n)
        }
        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }
    let size = write(grid).len();
    for left in [0, 10, 700, size / 2, size - 1] {
        let err = nanovdb::write_nanovdb(grid, Full { left }).unwrap_err();
        assert_eq!(err.to_string(), "disk full");
    }
    nanovdb::write_nanovdb(grid, Full { left: size }).unwrap();
}

// ---------------------------------------------------------------------------------------------
// With NanoVDB

const INSTALL: &str = "apt-get install libnanovdb-tools libnanovdb-dev g++";

/// The dump program, compiled against the installed headers (again when its source changes),
/// once per test run: the tests that use it run in parallel, and a binary rewritten while
/// another test executes it fails with "text file busy".
fn dump_program() -> PathBuf {
    static BUILT: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    BUILT.get_or_init(compile_dump_program).clone()
}

fn compile_dump_program() -> PathBuf {
    let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tools/nvdb_dump.cpp");
    let binary = Path::new(env!("CARGO_TARGET_TMPDIR")).join("nvdb_dump");
    if !Path::new("/usr/include/nanovdb/util/IO.h").exists() {
        panic!("the NanoVDB headers are missing (/usr/include/nanovdb): {INSTALL}");
    }
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    if modified(&binary).is_none() || modified(&binary) < modified(&source) {
        let fresh = binary.with_extension("new");
        let out = Command::new("g++")
            .args(["-O1", "-std=c++17", "-I/usr/include", "-o"])
            .arg(&fresh)
            .arg(&source)
            .output()
            .unwrap_or_else(|e| panic!("cannot run g++ ({e}): {INSTALL}"));
        assert!(
            out.status.success(),
            "compiling {}: {}",
            source.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::rename(&fresh, &binary).unwrap();
    }
    binary
}

/// `nanovdb_validate` on `path`: the names of the grids it passed. Its exit status is 0 even
/// when a grid fails, so its report is read instead.
fn validate(path: &Path) -> (Vec<String>, Vec<String>) {
    let out = Command::new("nanovdb_validate")
        .arg("-v")
        .arg(path)
        .output()
        .unwrap_or_else(|e| panic!("cannot run nanovdb_validate ({e}): {INSTALL}"));
    let text =
        format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    let (mut passed, mut failed) = (Vec::new(), Vec::new());
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("Grid named \"") {
            let (name, verdict) = rest.split_once("\": ").unwrap_or_else(|| panic!("{text}"));
            match verdict.trim() {
                "passed" => passed.push(name.to_string()),
                _ => failed.push(format!("{name}: {verdict} ({text})")),
            }
        }
    }
    (passed, failed)
}

/// Within 1e-6 of `want`, relative to the grid's extent (or to `want`, if larger).
fn close(got: f64, want: f64, extent: f64) -> bool {
    (got - want).abs() <= 1e-6 * want.abs().max(extent)
}

fn numbers(fields: &[&str]) -> Vec<f64> {
    fields.iter().map(|f| f.parse::<f64>().unwrap()).collect()
}

#[test]
#[ignore = "needs the NanoVDB tools and headers: run by .ci/run after installing libnanovdb-tools libnanovdb-dev"]
fn nanovdb_reads_what_we_write() {
    let dump = dump_program();
    let dir = tempfile::tempdir().unwrap();
    for (index, (case, grid)) in cases().into_iter().enumerate() {
        let path = dir.path().join(format!("case{index}.nvdb"));
        nanovdb::save(&grid, &path).unwrap();
        let expected = expected_grids(&grid);
        let names: Vec<String> = expected.iter().map(|e| e.0.to_string()).collect();

        let (passed, failed) = validate(&path);
        assert!(failed.is_empty(), "{case}: nanovdb_validate failed {failed:?}");
        assert_eq!(passed, names, "{case}: nanovdb_validate passed these grids");

        let out = Command::new(&dump).arg(&path).output().unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(
            out.status.success(),
            "{case}: nvdb_dump: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let h = f64::from(grid.voxel_size());
        let origin = grid.origin().map(f64::from);
        let extent = h * f64::from(grid.resolution());
        let coords = grid.occupied_coordinates();
        let mut lines = text.lines().map(|l| l.split_whitespace().collect::<Vec<_>>());
        assert_eq!(lines.next().unwrap()[3], expected.len().to_string(), "{case}: grid count");
        for (name, sizes) in &expected {
            let head = lines.next().unwrap();
            let kind = if sizes.components == 1 { "float" } else { "Vec3f" };
            let class = if *name == "sigma_t" { "FOG" } else { "?" };
            assert_eq!(head, ["grid", name, kind, class, &coords.len().to_string()], "{case}");
            let world000 = lines.next().unwrap();
            assert_eq!(world000[0], "world000");
            for (a, got) in numbers(&world000[1..]).into_iter().enumerate() {
                let want = origin[a] + h / 2.0;
                assert!(close(got, want, extent), "{case} {name}: voxel 0 at {got}, want {want}");
            }
            let size = lines.next().unwrap();
            assert_eq!(size[0], "voxel_size");
            assert!(numbers(&size[1..]).iter().all(|&v| close(v, h, h)), "{case}: {size:?}");
            let index = lines.next().unwrap();
            let index: Vec<i64> = index[1..].iter().map(|v| v.parse().unwrap()).collect();
            let world = lines.next().unwrap();
            let world = numbers(&world[1..]);
            if let Some([lo, hi]) = occupied_box(&grid) {
                let want: Vec<i64> = lo.iter().chain(&hi).map(|&c| i64::from(c)).collect();
                assert_eq!(index, want, "{case} {name}: index box");
                for a in 0..3 {
                    let at = |x: i32| origin[a] + h / 2.0 + h * f64::from(x);
                    assert!(close(world[a], at(lo[a]), extent), "{case}: world box {world:?}");
                    assert!(close(world[a + 3], at(hi[a] + 1), extent), "{case}: {world:?}");
                }
            } else {
                assert_eq!(
                    index,
                    [2147483647, 2147483647, 2147483647, -2147483648, -2147483648, -2147483648]
                );
            }
            assert_eq!(lines.next().unwrap(), ["restats", "identical"], "{case} {name}");
            let mut found = BTreeMap::new();
            loop {
                let line = lines.next().unwrap();
                if line[0] == "end" {
                    assert_eq!(line[1], *name);
                    break;
                }
                assert_eq!(line[0], "v", "{case}: {line:?}");
                let ijk: Vec<u32> = line[1..4].iter().map(|v| v.parse().unwrap()).collect();
                let values: Vec<u32> =
                    line[4..].iter().map(|v| v.parse::<f32>().unwrap().to_bits()).collect();
                assert!(found.insert([ijk[0], ijk[1], ijk[2]], values).is_none());
            }
            assert_eq!(found.len(), coords.len(), "{case} {name}: voxels");
            for &c in &coords {
                let want: Vec<u32> =
                    expected_value(&grid, name, c).iter().map(|v| v.to_bits()).collect();
                assert_eq!(found.get(&c), Some(&want), "{case} {name} at {c:?}");
            }
        }
        assert!(lines.next().is_none(), "{case}: nothing after the last grid");
    }

    // The checksum covers the leaves: one flipped bit in a value fails validation.
    let path = dir.path().join("case2.nvdb");
    let mut bytes = std::fs::read(&path).unwrap();
    let last = bytes.len() - 8;
    bytes[last] ^= 1;
    let broken = dir.path().join("broken.nvdb");
    std::fs::write(&broken, &bytes).unwrap();
    let (passed, failed) = validate(&broken);
    assert_eq!(passed, ["sigma_t", "gamma"], "the grids before the change still pass");
    assert!(failed.len() == 1 && failed[0].starts_with("albedo"), "{failed:?}");
}

/// OpenVDB's dump of a fixture (`tools/make_vdb_fixtures.sh`): voxel size, translation, and
/// the active voxels `(i, j, k) -> value` (no tiles in the files used here).
type OpenVdbDump = (f64, [f64; 3], Vec<([i64; 3], f64)>);

/// A fixture, its gamma grid, and OpenVDB's dump of each exported grid.
type RoundTrip<'a> = (&'a str, Option<&'a str>, &'a [(&'a str, &'a str)]);

fn openvdb_expect(name: &str) -> OpenVdbDump {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/vdb").join(name);
    let text = std::fs::read_to_string(path).unwrap();
    let (mut h, mut t, mut voxels) = (0.0, [0.0; 3], Vec::new());
    for line in text.lines() {
        if let Some(v) = line.strip_prefix("# voxel_size=") {
            h = v.parse().unwrap();
        } else if let Some(v) = line.strip_prefix("# translation=") {
            let n = numbers(&v.split(',').collect::<Vec<_>>());
            t = [n[0], n[1], n[2]];
        } else if !line.starts_with('#') {
            let f: Vec<&str> = line.split(',').collect();
            assert_ne!(f[0], "tile", "{name}: this check takes fixtures without tiles");
            let ijk: Vec<i64> = f[..3].iter().map(|v| v.parse().unwrap()).collect();
            voxels.push(([ijk[0], ijk[1], ijk[2]], f[3].parse().unwrap()));
        }
    }
    (h, t, voxels)
}

#[test]
#[ignore = "needs the NanoVDB tools and headers: run by .ci/run after installing libnanovdb-tools libnanovdb-dev"]
fn openvdb_files_keep_values_and_placement_through_nanovdb() {
    use nonexp_grid::vdb::{import_vdb, VdbOptions};
    let dump = dump_program();
    let dir = tempfile::tempdir().unwrap();
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/vdb");
    let cases: [RoundTrip; 4] = [
        ("fog_blosc.vdb", None, &[("sigma_t", "fog_blosc.expect.csv")]),
        ("fog_half.vdb", None, &[("sigma_t", "fog_half.expect.csv")]),
        ("double.vdb", None, &[("sigma_t", "double.expect.csv")]),
        ("gamma.vdb", Some("gamma"), &[("sigma_t", "gamma.density.expect.csv")]),
    ];
    for (file, gamma, grids) in cases {
        let bytes = std::fs::read(fixtures.join(file)).unwrap();
        let options = VdbOptions { grid: None, gamma_grid: gamma, scale: 1.0, max_voxels: 1 << 30 };
        let (grid, _) = import_vdb(&bytes, &options).unwrap();
        let path = dir.path().join(file.replace(".vdb", ".nvdb"));
        nanovdb::save(&grid, &path).unwrap();
        let (_, failed) = validate(&path);
        assert!(failed.is_empty(), "{file}: nanovdb_validate failed {failed:?}");
        let out = Command::new(&dump).arg(&path).output().unwrap();
        assert!(out.status.success(), "{file}: {}", String::from_utf8_lossy(&out.stderr));
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        for &(name, expect) in grids {
            let (h, t, voxels) = openvdb_expect(expect);
            // The grid's block in the dump: its world000 line, then its voxels up to "end".
            let start = text.find(&format!("grid {name} ")).unwrap();
            let block = &text[start..text[start..].find(&format!("end {name}")).unwrap() + start];
            let mut world000 = [0.0; 3];
            let mut nano: BTreeMap<[i64; 3], u32> = BTreeMap::new();
            for line in block.lines().map(|l| l.split_whitespace().collect::<Vec<_>>()) {
                match line[0] {
                    "world000" => {
                        let w = numbers(&line[1..]);
                        world000 = [w[0], w[1], w[2]];
                    }
                    "v" => {
                        let ijk: Vec<i64> = line[1..4].iter().map(|v| v.parse().unwrap()).collect();
                        nano.insert(
                            [ijk[0], ijk[1], ijk[2]],
                            line[4].parse::<f32>().unwrap().to_bits(),
                        );
                    }
                    _ => {}
                }
            }
            let hn = f64::from(grid.voxel_size());
            let mut matched = 0;
            for (ijk, value) in voxels.iter().filter(|(_, v)| *v > 0.0) {
                // OpenVDB's voxel centre, and the NanoVDB voxel whose centre is nearest to it.
                let centre = [0, 1, 2].map(|a| h * ijk[a] as f64 + t[a]);
                let index = [0, 1, 2].map(|a| ((centre[a] - world000[a]) / hn).round() as i64);
                for a in 0..3 {
                    let placed = world000[a] + hn * index[a] as f64;
                    assert!(
                        (placed - centre[a]).abs() <= 1e-6 * (1.0 + centre[a].abs()),
                        "{file} {name}: OpenVDB voxel {ijk:?} at {centre:?}, NanoVDB {index:?} at {placed}"
                    );
                }
                assert_eq!(
                    nano.get(&index),
                    Some(&(*value as f32).to_bits()),
                    "{file} {name}: {ijk:?}"
                );
                matched += 1;
            }
            assert_eq!(matched, nano.len(), "{file} {name}: no NanoVDB voxel beyond OpenVDB's");
        }
    }
}

/// The grids of a `nvdb_dump` listing: name -> (voxel 0's world position, voxel -> value bits).
type Dumped = BTreeMap<String, ([f64; 3], BTreeMap<[i64; 3], Vec<u32>>)>;

fn parse_dump(text: &str) -> Dumped {
    let mut out = Dumped::new();
    let mut current = String::new();
    for line in text.lines().map(|l| l.split_whitespace().collect::<Vec<_>>()) {
        match line.first().copied() {
            Some("grid") => {
                current = line[1].to_string();
                out.insert(current.clone(), ([0.0; 3], BTreeMap::new()));
            }
            Some("world000") => {
                let w = numbers(&line[1..]);
                if let Some(g) = out.get_mut(&current) {
                    g.0 = [w[0], w[1], w[2]];
                }
            }
            Some("v") => {
                let ijk: Vec<i64> = line[1..4].iter().map(|v| v.parse().unwrap()).collect();
                let bits = line[4..].iter().map(|v| v.parse::<f32>().unwrap().to_bits()).collect();
                if let Some(g) = out.get_mut(&current) {
                    g.1.insert([ijk[0], ijk[1], ijk[2]], bits);
                }
            }
            _ => {}
        }
    }
    out
}

#[test]
#[ignore = "needs the NanoVDB tools (nanovdb_convert reads .vdb with OpenVDB): run by .ci/run after installing libnanovdb-tools libnanovdb-dev"]
fn openvdb_reads_the_vdb_files_we_write() {
    use nonexp_grid::vdb::write as vdb_write;
    let dump = dump_program();
    let dir = tempfile::tempdir().unwrap();
    for (index, (case, grid)) in cases().into_iter().enumerate() {
        let vdb = dir.path().join(format!("case{index}.vdb"));
        let nvdb = dir.path().join(format!("case{index}.nvdb"));
        vdb_write::save(&grid, &vdb).unwrap();
        // OpenVDB reads the file (inside nanovdb_convert); NanoVDB's headers read its output.
        let out = Command::new("nanovdb_convert")
            .arg("-f")
            .arg(&vdb)
            .arg(&nvdb)
            .output()
            .unwrap_or_else(|e| panic!("cannot run nanovdb_convert ({e}): {INSTALL}"));
        let names = vdb_write::exported_grids(&grid);
        if grid.occupied_voxels() == 0 {
            continue; // OpenVDB has nothing to convert in an empty grid
        }
        assert!(out.status.success(), "{case}: {}", String::from_utf8_lossy(&out.stderr));
        let out = Command::new(&dump).arg(&nvdb).output().unwrap();
        assert!(out.status.success(), "{case}: {}", String::from_utf8_lossy(&out.stderr));
        let grids = parse_dump(&String::from_utf8_lossy(&out.stdout));
        assert_eq!(
            grids.keys().cloned().collect::<Vec<_>>().len(),
            names.len(),
            "{case}: {grids:?}"
        );
        let h = f64::from(grid.voxel_size());
        let extent = h * f64::from(grid.resolution());
        for name in names {
            let (world000, voxels) = &grids[name];
            for a in 0..3 {
                let want = f64::from(grid.origin()[a]) + h / 2.0;
                assert!(close(world000[a], want, extent), "{case} {name}: voxel 0 at {world000:?}");
            }
            let coords = grid.occupied_coordinates();
            assert_eq!(voxels.len(), coords.len(), "{case} {name}: active voxels");
            let ours = match name {
                "density" => "sigma_t",
                other => other,
            };
            for [i, j, k] in coords {
                let want: Vec<u32> =
                    expected_value(&grid, ours, [i, j, k]).iter().map(|v| v.to_bits()).collect();
                let got = voxels.get(&[i64::from(i), i64::from(j), i64::from(k)]);
                assert_eq!(got, Some(&want), "{case} {name} at ({i}, {j}, {k})");
            }
        }
    }
}
