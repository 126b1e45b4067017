//! Arbitrary bytes into the `.npy` reader `nonexp import` uses: it must never panic, and what it
//! accepts must hold a value per voxel and channel, which the grid builder either takes or refuses with an error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_grid::dense::npy::read_npy;
use nonexp_grid::SparseGrid;

fuzz_target!(|data: &[u8]| {
    let Ok(volume) = read_npy(data) else {
        return;
    };
    let [x, y, z] = volume.shape.map(|n| n as usize);
    let voxels = x * y * z;
    assert_eq!(volume.values.len(), voxels * volume.channels as usize, "an accepted volume holds every voxel's values");
    assert!(volume.shape.iter().all(|&n| n >= 1) && volume.cube() >= 1);
    if volume.channels == 1 && x == y && y == z {
        if let Ok(grid) = SparseGrid::from_dense(volume.cube(), &volume.values, None) {
            assert!(u64::from(grid.occupied_voxels()) <= voxels as u64);
        }
    }
});
