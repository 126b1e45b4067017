//! Arbitrary bytes into the grid file reader: it must never panic, and whatever it accepts must
//! be a grid whose lookups stay in bounds, which writes and reads back to the same grid, which
//! the NanoVDB writer exports without a panic, and whose OpenVDB file reads back with as many
//! voxels.
//!
//! Random bytes almost never pass the checksum, so half of the inputs get a correct CRC-32
//! appended (selected by the first byte): that lets the fuzzer reach the structural checks.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_grid::format::{decode, write_grid};

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    let mut owned;
    let input: &[u8] = if mode & 1 == 1 {
        owned = rest.to_vec();
        owned.extend_from_slice(&crc32fast::hash(rest).to_le_bytes());
        &owned
    } else {
        rest
    };
    let Ok(grid) = decode(input) else {
        return;
    };
    // Accepted: it writes, reads back equal, and every voxel lookup is in range.
    let mut again = Vec::new();
    write_grid(&grid, &mut again).expect("an accepted grid must write");
    assert!(decode(&again).ok() == Some(grid.clone()), "round trip differs");
    nonexp_grid::nanovdb::write_nanovdb(&grid, std::io::sink()).expect("a sink takes any file");
    let mut vdb = Vec::new();
    nonexp_grid::vdb::write::write_vdb(&grid, &mut vdb).expect("a Vec takes any file");
    if grid.occupied_voxels() > 0 {
        let options = nonexp_grid::vdb::VdbOptions {
            grid: None,
            gamma_grid: None,
            scale: 1.0,
            max_voxels: u64::MAX,
        };
        let (back, _) = nonexp_grid::vdb::import_vdb(&vdb, &options).expect("our .vdb reads back");
        assert_eq!(back.occupied_voxels(), grid.occupied_voxels(), "OpenVDB round trip");
    }
    let n = grid.resolution().min(64);
    let occupied = grid.occupied_voxels();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                if let Some(slot) = grid.slot(i, j, k) {
                    assert!(slot < occupied);
                    let (s, g) = grid.voxel(i, j, k);
                    assert!(s > 0.0 && s.is_finite() && (0.0..=1.0).contains(&g));
                }
            }
        }
    }
});
