//! The grid file format: round trips, every truncation, every single-byte corruption (with and
//! without a recomputed checksum), crafted headers and one crafted file per structural check.
//!
//! Byte offsets are computed here from the layout in docs/grid-format.md, and the checksum by a
//! bitwise CRC-32 written here, not by the code under test.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use std::collections::HashSet;

use nonexp_core::rng::SplitMix64;
use nonexp_grid::format::{self, decode, encoded_len, read_grid, write_grid, FormatError};
use nonexp_grid::{ChannelData, ChannelKind, GridBuilder, SparseGrid, Storage, EMPTY_BRICK};

/// CRC-32/ISO-HDLC (reflected, polynomial 0xEDB88320, init and final xor 0xFFFFFFFF), bit by bit.
fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// Rewrites the trailing checksum so the file passes the CRC check.
fn fix_crc(bytes: &mut [u8]) {
    let body = bytes.len() - 4;
    let crc = crc32(&bytes[..body]);
    bytes[body..].copy_from_slice(&crc.to_le_bytes());
}

fn put_u32(bytes: &mut [u8], at: usize, v: u32) {
    bytes[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn get_u32(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap())
}

/// A random grid: about `fill` of the voxels occupied, random sigma and gamma.
fn random_grid(n: u32, fill: f64, seed: u64) -> SparseGrid {
    let mut rng = SplitMix64::new(seed);
    let total = (n as usize).pow(3);
    let mut sigma = vec![0.0f32; total];
    let mut gamma = vec![0.0f32; total];
    for (s, g) in sigma.iter_mut().zip(gamma.iter_mut()) {
        if rng.next_f64() < fill {
            *s = (0.01 + 20.0 * rng.next_f64()) as f32;
            *g = rng.next_f64() as f32;
        }
    }
    SparseGrid::from_dense(n, &sigma, Some(&gamma)).unwrap()
}

fn encode(grid: &SparseGrid) -> Vec<u8> {
    let mut bytes = Vec::new();
    write_grid(grid, &mut bytes).unwrap();
    bytes
}

/// Checks, through the public API only, every invariant the traversal relies on.
fn check_invariants(grid: &SparseGrid) {
    let n = grid.resolution();
    let b = n.div_ceil(8);
    assert_eq!(grid.bricks_per_axis(), b);
    assert_eq!(grid.brick_table().len(), (b as usize).pow(3));
    let bricks = grid.bricks();
    let mut seen = HashSet::new();
    for (entry, &id) in grid.brick_table().iter().enumerate() {
        if id == EMPTY_BRICK {
            continue;
        }
        assert!((id as usize) < bricks.len(), "entry {entry} -> {id}");
        assert!(seen.insert(id), "brick {id} used twice");
        let (bx, by, bz) = (entry as u32 % b, entry as u32 / b % b, entry as u32 / b / b);
        let brick = &bricks[id as usize];
        for z in 0..8 {
            for y in 0..8 {
                for x in 0..8 {
                    if brick.occupied(x, y, z) {
                        assert!(
                            bx * 8 + x < n && by * 8 + y < n && bz * 8 + z < n,
                            "voxel outside the grid"
                        );
                    }
                }
            }
        }
    }
    assert_eq!(seen.len(), bricks.len(), "unreferenced bricks");
    let mut running = 0u32;
    for brick in bricks {
        assert_ne!(brick.count(), 0);
        assert_eq!(brick.first, running);
        let mut below = 0u32;
        for z in 0..8 {
            assert_eq!(u32::from(brick.prefix[z]), below);
            below += brick.mask[z].count_ones();
        }
        running += below;
    }
    assert_eq!(grid.occupied_voxels(), running);
    let occupied = running as usize;
    let check = |c: &ChannelData, ok: &dyn Fn(f32) -> bool| match c {
        ChannelData::Constant(v) => assert!(occupied == 0 || ok(*v), "constant {v}"),
        c => {
            assert_eq!(c.stored_values(), occupied);
            assert!(c.to_f32().iter().all(|&x| ok(x)));
        }
    };
    check(grid.sigma_t(), &|v| v.is_finite() && v > 0.0);
    check(grid.gamma(), &|v| (0.0..=1.0).contains(&v));
    for (_, c) in grid.extra_channels() {
        check(c, &|v: f32| v.is_finite());
    }
    assert!(grid.voxel_size() > 0.0 && grid.voxel_size().is_finite());
    assert!(grid.origin().iter().all(|c| c.is_finite()));
}

#[test]
fn the_test_crc_is_iso_hdlc() {
    // The standard check value of CRC-32/ISO-HDLC.
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

fn test_grids() -> Vec<(&'static str, SparseGrid)> {
    let mut with_extra = random_grid(12, 0.3, 7);
    let occ = with_extra.occupied_voxels() as usize;
    with_extra
        .add_channel(ChannelKind::AlbedoR, (0..occ).map(|i| (i % 7) as f32 / 7.0).collect())
        .unwrap();
    with_extra.add_channel(ChannelKind::AlbedoB, vec![0.5; occ]).unwrap();
    let mut single = GridBuilder::new(20).unwrap();
    single.insert(19, 19, 19, 3.5, 0.25);
    let mut corner = GridBuilder::new(1).unwrap();
    corner.insert(0, 0, 0, 1.0, 0.0);
    let solid = SparseGrid::from_dense(9, &vec![2.0; 729], None).unwrap();
    vec![
        ("random 13^3", random_grid(13, 0.4, 1)),
        ("random 24^3 sparse", random_grid(24, 0.03, 2)),
        ("random 33^3", random_grid(33, 0.2, 3)),
        ("empty", GridBuilder::new(16).unwrap().build()),
        ("empty 1^3", GridBuilder::new(1).unwrap().build()),
        ("single voxel in the far corner", single.build()),
        ("single voxel 1^3", corner.build()),
        ("constant channels", solid),
        ("exponential only", SparseGrid::from_dense(10, &random_dense_sigma(10, 5), None).unwrap()),
        ("extra channels", with_extra),
        ("placement", random_grid(17, 0.1, 4).with_placement([-1.5, 2.25, 1000.0], 0.125).unwrap()),
        ("sggx channels (version 2)", with_sggx(random_grid(11, 0.3, 8))),
        ("compact (version 3)", with_extra_compact()),
        (
            "compact sggx",
            with_sggx(random_grid(11, 0.3, 8)).with_storage(Storage::Compact).unwrap(),
        ),
        (
            "compact8 sggx",
            with_sggx(random_grid(11, 0.3, 8)).with_storage(Storage::Compact8).unwrap(),
        ),
    ]
}

/// A grid with albedo channels, stored compactly.
fn with_extra_compact() -> SparseGrid {
    let mut grid = random_grid(13, 0.3, 12);
    let occ = grid.occupied_voxels() as usize;
    grid.add_channel(ChannelKind::AlbedoR, (0..occ).map(|i| (i % 7) as f32 / 6.0).collect())
        .unwrap();
    grid.add_channel(ChannelKind::AlbedoG, vec![0.25; occ]).unwrap();
    grid.with_storage(Storage::Compact).unwrap()
}

/// `grid` with the six SGGX channels (diagonal per voxel, off-diagonal one constant).
fn with_sggx(mut grid: SparseGrid) -> SparseGrid {
    let occ = grid.occupied_voxels() as usize;
    for (c, kind) in nonexp_grid::SGGX_CHANNELS.into_iter().enumerate() {
        let values = if c < 3 {
            (0..occ).map(|i| ((i + c) % 5) as f32 / 5.0).collect()
        } else {
            vec![-0.125; occ]
        };
        grid.add_channel(kind, values).unwrap();
    }
    grid
}

/// The version field: 1 unless an SGGX channel needs version 2.
fn expected_version(grid: &SparseGrid) -> u32 {
    let compact = |c: &ChannelData| c.is_per_voxel() && !matches!(c, ChannelData::PerVoxel(_));
    if compact(grid.sigma_t())
        || compact(grid.gamma())
        || grid.extra_channels().iter().any(|(_, c)| compact(c))
    {
        3
    } else if grid.extra_channels().iter().any(|(k, _)| k.code() >= 5) {
        2
    } else {
        1
    }
}

fn random_dense_sigma(n: u32, seed: u64) -> Vec<f32> {
    let mut rng = SplitMix64::new(seed);
    (0..n.pow(3))
        .map(|_| if rng.next_f64() < 0.5 { (1.0 + rng.next_f64()) as f32 } else { 0.0 })
        .collect()
}

#[test]
fn round_trip_equals_the_original() {
    let dir = tempfile::tempdir().unwrap();
    for (name, grid) in test_grids() {
        check_invariants(&grid);
        let bytes = encode(&grid);
        assert_eq!(bytes.len() as u64, encoded_len(&grid), "{name}");
        // Size from the documented layout.
        let per_channel = |c: &ChannelData| match c {
            ChannelData::Constant(_) => 12,
            ChannelData::PerVoxel(v) => 8 + 4 * v.len(),
            ChannelData::Unorm8 { values, .. } => 16 + values.len(),
            ChannelData::Unorm16 { values, .. } => 16 + 2 * values.len(),
            ChannelData::Half(v) => 8 + 2 * v.len(),
        };
        let channels = per_channel(grid.sigma_t())
            + per_channel(grid.gamma())
            + grid.extra_channels().iter().map(|(_, c)| per_channel(c)).sum::<usize>();
        let expected = 64 + 4 * grid.brick_table().len() + 84 * grid.bricks().len() + channels + 4;
        assert_eq!(bytes.len(), expected, "{name}");
        assert_eq!(&bytes[..8], b"NONEXPG\0");
        assert_eq!(get_u32(&bytes, 8), expected_version(&grid), "{name}");
        assert_eq!(crc32(&bytes[..bytes.len() - 4]), get_u32(&bytes, bytes.len() - 4), "{name}");

        let back = read_grid(bytes.as_slice()).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(back, grid, "{name}");
        check_invariants(&back);

        let path = dir.path().join(format!("{}.nxg", name.replace(' ', "_")));
        format::save(&grid, &path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), bytes, "{name}");
        assert_eq!(format::load(&path).unwrap(), grid, "{name}");
    }
    // save leaves exactly the target files, no temporaries.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), test_grids().len());
}

#[test]
fn save_replaces_atomically_and_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.nxg");
    let a = random_grid(9, 0.5, 11);
    let b = random_grid(9, 0.1, 12);
    format::save(&a, &path).unwrap();
    format::save(&b, &path).unwrap();
    assert_eq!(format::load(&path).unwrap(), b);
    // A grid the reader would reject is refused before anything is written.
    let mut builder = GridBuilder::new(4).unwrap();
    builder.insert(1, 1, 1, 1.0, 1.5);
    let bad = builder.build();
    let err = format::save(&bad, &path).unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
    assert!(err.to_string().contains("gamma constant value 1.5"), "{err}");
    assert_eq!(format::load(&path).unwrap(), b);
    assert!(format::save(&a, dir.path().join("missing/dir/g.nxg")).is_err());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn every_truncation_is_rejected() {
    for (name, grid) in
        [("random 9^3", random_grid(9, 0.3, 21)), ("extra", test_grids().swap_remove(9).1)]
    {
        let bytes = encode(&grid);
        for len in 0..bytes.len() {
            match decode(&bytes[..len]) {
                Err(FormatError::Truncated { offset, needed, file_len, .. }) => {
                    assert_eq!(file_len, len as u64);
                    assert!(offset + needed > file_len, "{name} len {len}");
                }
                other => panic!("{name}: prefix of {len} bytes gave {other:?}"),
            }
        }
        // And one byte too many.
        let mut long = bytes.clone();
        long.push(0);
        assert!(matches!(decode(&long), Err(FormatError::TrailingBytes { .. })), "{name}");
    }
    let e = decode(&encode(&random_grid(9, 0.3, 21))[..90]).unwrap_err().to_string();
    assert_eq!(
        e,
        "truncated: expected 32 bytes of brick table (2^3 entries) at offset 64, file has 90"
    );
}

#[test]
fn every_single_byte_corruption_is_rejected() {
    let grid = random_grid(9, 0.3, 31);
    let bytes = encode(&grid);
    let crc_at = bytes.len() - 4;
    let (mut rejected, mut accepted) = (0, 0);
    for at in 0..bytes.len() {
        for flip in [0x01u8, 0x10, 0x80, 0xff] {
            let mut bad = bytes.clone();
            bad[at] ^= flip;
            let result = decode(&bad);
            assert!(result.is_err(), "flip {flip:#x} at {at} accepted");
            if at < 12 || at >= crc_at {
                continue;
            }
            assert!(
                matches!(
                    result,
                    Err(FormatError::ChecksumMismatch { .. }
                        | FormatError::Truncated { .. }
                        | FormatError::TrailingBytes { .. })
                ),
                "at {at}: {result:?}"
            );
            // With the checksum recomputed, the structural checks alone must catch it or the
            // result must be a valid grid.
            fix_crc(&mut bad);
            match decode(&bad) {
                Err(FormatError::ChecksumMismatch { .. }) => {
                    panic!("recomputed checksum rejected at {at}")
                }
                Err(e) => {
                    assert!(!e.to_string().is_empty());
                    rejected += 1;
                }
                Ok(g) => {
                    check_invariants(&g);
                    // The encoding is canonical: writing the accepted grid gives the same bytes.
                    assert_eq!(encode(&g), bad, "flip {flip:#x} at {at}");
                    accepted += 1;
                }
            }
        }
    }
    println!("recomputed-checksum corruptions: {rejected} rejected, {accepted} valid grids");
    assert!(rejected > 0 && accepted > 0);
}

/// A header-only file (plus `tail` zero bytes and a correct checksum).
fn crafted(fields: [u32; 11], tail: usize) -> Vec<u8> {
    let mut bytes = b"NONEXPG\0".to_vec();
    for f in fields {
        bytes.extend_from_slice(&f.to_le_bytes());
    }
    bytes.resize(64 + tail + 4, 0);
    fix_crc(&mut bytes);
    bytes
}

/// Fields after the magic: version, n, b, origin x y z, voxel size, occupied voxels, occupied
/// bricks, channel count, flags.
fn fields(n: u32, b: u32, occupied: u32, bricks: u32, channels: u32) -> [u32; 11] {
    [1, n, b, 0, 0, 0, (1.0f32 / n as f32).to_bits(), occupied, bricks, channels, 0]
}

#[test]
fn crafted_headers_are_rejected_with_the_field() {
    let cases: Vec<([u32; 11], &str)> = vec![
        (fields(0, 0, 0, 0, 2), "resolution 0 outside 1..=2048"),
        (fields(4096, 512, 0, 0, 2), "resolution 4096 outside"),
        (fields(64, 9, 0, 0, 2), "bricks per axis 9 does not match resolution 64 (expected 8)"),
        (fields(8, 1, 0, 2, 2), "2 occupied bricks exceed the 1 bricks"),
        (fields(8, 1, 513, 1, 2), "513 occupied voxels exceed"),
        (fields(2, 1, 9, 1, 2), "9 occupied voxels exceed"),
        (fields(8, 1, 0, 0, 0), "channel count 0 outside 1..=5"),
        (fields(8, 1, 0, 0, 6), "channel count 6"),
        (
            {
                let mut f = fields(8, 1, 0, 0, 2);
                f[10] = 4;
                f
            },
            "unknown flags 0x4",
        ),
        (
            {
                let mut f = fields(8, 1, 0, 0, 2);
                f[6] = 0;
                f
            },
            "voxel size 0",
        ),
        (
            {
                let mut f = fields(8, 1, 0, 0, 2);
                f[6] = f32::INFINITY.to_bits();
                f
            },
            "voxel size inf",
        ),
        (
            {
                let mut f = fields(8, 1, 0, 0, 2);
                f[4] = f32::NAN.to_bits();
                f
            },
            "origin",
        ),
    ];
    for (f, want) in cases {
        let e = decode(&crafted(f, 4)).unwrap_err();
        assert!(matches!(e, FormatError::Header { .. }), "{e}");
        assert!(e.to_string().contains(want), "{e} lacks {want:?}");
    }
    let mut reserved = crafted(fields(8, 1, 0, 0, 2), 4);
    reserved[60] = 1;
    fix_crc(&mut reserved);
    assert!(decode(&reserved).unwrap_err().to_string().contains("reserved bytes must be zero"));
}

#[test]
fn huge_consistent_counts_are_truncated_not_allocated() {
    // The largest counts the header caps allow: 2048^3, every brick occupied, u32::MAX voxels
    // (the cap min(bricks * 512, n^3) = 2^33 exceeds u32::MAX), five channels; in a 68-byte file.
    let f = fields(2048, 256, u32::MAX, 256u32.pow(3), 5);
    let e = decode(&crafted(f, 0)).unwrap_err();
    match &e {
        FormatError::Truncated { offset: 64, needed, file_len: 68, what } => {
            assert_eq!(*needed, 4 * 256u64.pow(3));
            assert!(what.contains("brick table"));
        }
        other => panic!("{other}"),
    }
    assert!(e.to_string().contains("expected 67108864 bytes of brick table"), "{e}");
    // Through a reader as well.
    assert!(matches!(read_grid(crafted(f, 0).as_slice()), Err(FormatError::Truncated { .. })));
}

/// Offsets of the sections of a written grid, from the documented layout.
struct Layout {
    table: usize,
    bricks: usize,
    channels: usize,
}

fn layout(grid: &SparseGrid) -> Layout {
    let table = 64;
    let bricks = table + 4 * grid.brick_table().len();
    let channels = bricks + 84 * grid.bricks().len();
    Layout { table, bricks, channels }
}

/// Edits a written file, recomputes the checksum and returns the error.
fn corrupt(grid: &SparseGrid, edit: impl FnOnce(&mut Vec<u8>, &Layout)) -> String {
    let mut bytes = encode(grid);
    edit(&mut bytes, &layout(grid));
    fix_crc(&mut bytes);
    match decode(&bytes) {
        Err(FormatError::ChecksumMismatch { .. }) => panic!("checksum not fixed"),
        Err(e) => e.to_string(),
        Ok(_) => panic!("edit accepted"),
    }
}

/// Version 1 does not know the SGGX kinds: the same bytes labelled version 1 are refused by
/// name, and version 2 refuses codes past its own.
#[test]
fn channel_kinds_are_checked_against_the_file_version() {
    let grid = with_sggx(random_grid(9, 0.3, 9));
    let mut bytes = encode(&grid);
    assert_eq!(get_u32(&bytes, 8), 2);
    put_u32(&mut bytes, 8, 1);
    fix_crc(&mut bytes);
    let e = decode(&bytes).unwrap_err().to_string();
    assert!(e.contains("channel count 8 outside 1..=5"), "{e}");
    // Version 2 with a code it does not define.
    let mut bytes = encode(&grid);
    let l = layout(&grid);
    put_u32(&mut bytes, l.channels, 11);
    fix_crc(&mut bytes);
    let e = decode(&bytes).unwrap_err().to_string();
    assert!(e.contains("unknown channel kind 11 (version 2 defines 0..=10)"), "{e}");
    // A version-1 file with five channels, one of them an SGGX kind.
    let mut small = random_grid(9, 0.3, 9);
    let occ = small.occupied_voxels() as usize;
    small.add_channel(ChannelKind::AlbedoR, vec![0.5; occ]).unwrap();
    let mut bytes = encode(&small);
    assert_eq!(get_u32(&bytes, 8), 1);
    let l = layout(&small);
    put_u32(&mut bytes, l.channels, 7);
    fix_crc(&mut bytes);
    let e = decode(&bytes).unwrap_err().to_string();
    assert!(e.contains("unknown channel kind 7 (version 1 defines 0..=4)"), "{e}");
}

#[test]
fn structural_errors_name_the_problem() {
    // Two bricks: (0,0,0) and (1,1,1) of a 16^3 grid, 3 + 2 voxels; per-voxel sigma and gamma.
    let mut builder = GridBuilder::new(16).unwrap();
    for (i, j, k, s, g) in [
        (0, 0, 0, 1.0, 0.1),
        (1, 0, 0, 2.0, 0.2),
        (0, 1, 1, 3.0, 0.3),
        (8, 8, 8, 4.0, 0.4),
        (15, 15, 15, 5.0, 0.5),
    ] {
        builder.insert(i, j, k, s, g);
    }
    let grid = builder.build();
    assert_eq!(grid.bricks().len(), 2);
    let entry_111 = 1 + 2 + 4; // brick (1,1,1) in a 2^3 table, x fastest
    let sigma_values = |l: &Layout| l.channels + 8;
    let gamma_values = |l: &Layout| l.channels + 8 + 4 * 5 + 8;

    type Edit<'a> = Box<dyn FnOnce(&mut Vec<u8>, &Layout) + 'a>;
    let cases: Vec<(Edit<'_>, &str)> = vec![
        (
            Box::new(|b, l| put_u32(b, l.table + 4 * entry_111, 900)),
            "brick table entry 7 (offset 92) points to brick 900 of 2",
        ),
        (
            Box::new(|b, l| put_u32(b, l.table + 4 * entry_111, 0)),
            "points to brick 0, already used by entry 0",
        ),
        (
            Box::new(|b, l| put_u32(b, l.table + 4 * entry_111, EMPTY_BRICK)),
            "brick 1 (offset 180): is not referenced",
        ),
        (Box::new(|b, _| put_u32(b, 36, 4)), "occupied voxel count 4 does not match masks (5)"),
        // Brick 1's first: 3 -> 2.
        (
            Box::new(|b, l| put_u32(b, l.bricks + 84 + 64, 2)),
            "brick 1 (offset 180): first = 2, expected 3",
        ),
        // Brick 0's prefix[1] (voxel (0,1,1) is in word 1, two voxels in word 0): 2 -> 1.
        (Box::new(|b, l| b[l.bricks + 68 + 2] = 1), "prefix[1] = 1, masks give 2"),
        // Brick 1's mask moved to word 7 where the grid is 16 = 2 * 8 deep: still inside, so
        // use a 9-voxel-wide case below for the outside check; here clear brick 1's mask.
        (
            Box::new(|b, l| b[l.bricks + 84..l.bricks + 84 + 64].fill(0)),
            "brick 1 (offset 180): empty mask",
        ),
        (
            Box::new(|b, l| {
                b[sigma_values(l) + 8..sigma_values(l) + 12]
                    .copy_from_slice(&f32::NAN.to_le_bytes())
            }),
            "sigma_t value NaN at slot 2",
        ),
        (
            Box::new(|b, l| {
                b[sigma_values(l)..sigma_values(l) + 4].copy_from_slice(&(-1.0f32).to_le_bytes())
            }),
            "sigma_t value -1 at slot 0",
        ),
        (
            Box::new(|b, l| {
                b[sigma_values(l) + 4..sigma_values(l) + 8].copy_from_slice(&0.0f32.to_le_bytes())
            }),
            "sigma_t value 0 at slot 1",
        ),
        (
            Box::new(|b, l| {
                b[gamma_values(l) + 16..gamma_values(l) + 20].copy_from_slice(&1.5f32.to_le_bytes())
            }),
            "gamma value 1.5 at slot 4",
        ),
        (Box::new(|b, l| put_u32(b, l.channels, 9)), "unknown channel kind 9"),
        (
            Box::new(|b, l| put_u32(b, l.channels + 4, 2)),
            "storage tag 2 is unknown or not allowed for sigma_t in version 1",
        ),
        (Box::new(|b, l| put_u32(b, l.channels + 8 + 20, 0)), "channel 1 at offset"),
        (Box::new(|b, _| b[8] = 7), "unsupported version 7 (this build reads 1 to 5)"),
        (Box::new(|b, _| b[0] = b'X'), "bad magic"),
    ];
    for (edit, want) in cases {
        let e = corrupt(&grid, edit);
        assert!(e.contains(want), "{e:?} lacks {want:?}");
    }
    let dup = corrupt(&grid, |b, l| put_u32(b, l.channels + 8 + 20, 0));
    assert!(dup.contains("duplicate channel sigma_t"), "{dup}");

    // Missing sigma_t: the file's only channel is gamma (drop the sigma channel).
    let e = corrupt(&grid, |b, l| {
        b.drain(l.channels..l.channels + 8 + 20);
        put_u32(b, 44, 1);
    });
    assert_eq!(e, "missing sigma_t channel");
    // Without gamma, the grid is exponential.
    let mut bytes = encode(&grid);
    let l = layout(&grid);
    bytes.drain(l.channels + 28..l.channels + 56);
    put_u32(&mut bytes, 44, 1);
    fix_crc(&mut bytes);
    assert_eq!(decode(&bytes).unwrap().gamma(), &ChannelData::Constant(1.0));

    // A mask bit outside a 9^3 grid: brick (1,0,0) holds x = 8 only.
    let mut builder = GridBuilder::new(9).unwrap();
    builder.insert(8, 0, 0, 1.0, 1.0);
    let edge = builder.build();
    let e = corrupt(&edge, |b, l| {
        // Bit x = 1 of row 0 (global x = 9) alongside the existing bit 0.
        b[l.bricks] |= 0b10;
        // Keep the count and prefixes consistent so the outside check is the one that fires.
        put_u32(b, 36, 2);
        for z in 1..8 {
            b[l.bricks + 68 + 2 * z] = 2;
        }
        let ch = l.channels;
        // sigma constant -> per-voxel would change lengths; both channels are constant here.
        assert_eq!(get_u32(b, ch + 4), 0);
    });
    assert!(e.contains("outside the 9^3 grid"), "{e}");

    // Checksum damage alone.
    let mut bytes = encode(&grid);
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    let e = decode(&bytes).unwrap_err().to_string();
    assert!(e.starts_with("checksum mismatch"), "{e}");
}

#[test]
fn streams_are_read_only_as_far_as_the_header_allows() {
    use std::io::Read;
    for (name, grid) in test_grids() {
        let bytes = encode(&grid);
        // A valid grid followed by an endless stream: refused, and the read stops.
        let endless = bytes.as_slice().chain(std::io::repeat(7));
        match read_grid(endless) {
            Err(FormatError::TrailingBytes { end, .. }) => {
                assert_eq!(end, bytes.len() as u64, "{name}")
            }
            other => panic!("{name}: {other:?}"),
        }
        // Read in one-byte pieces: same grid.
        struct Trickle<'a>(&'a [u8]);
        impl Read for Trickle<'_> {
            fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
                match (self.0.split_first(), buf.first_mut()) {
                    (Some((&b, rest)), Some(slot)) => {
                        *slot = b;
                        self.0 = rest;
                        Ok(1)
                    }
                    _ => Ok(0),
                }
            }
        }
        assert_eq!(read_grid(Trickle(&bytes)).unwrap(), grid, "{name}");
    }
    // Not a grid file: refused after the first bytes, even from an endless stream.
    assert!(matches!(read_grid(std::io::repeat(0)), Err(FormatError::BadMagic { .. })));
}

#[test]
fn io_errors_are_reported() {
    struct Failing;
    impl std::io::Read for Failing {
        fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
            Err(std::io::Error::other("disk on fire"))
        }
    }
    let e = read_grid(Failing).unwrap_err();
    assert!(matches!(e, FormatError::Io(_)));
    assert!(e.to_string().contains("disk on fire"));
    assert!(matches!(format::load("/nonexistent/grid.nxg"), Err(FormatError::Io(_))));
}
