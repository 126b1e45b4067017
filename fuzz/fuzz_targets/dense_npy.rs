//! Arbitrary bytes into the `.npy` reader `nonexp import` uses: it must never panic, and what it
//! accepts must hold `n^3` values, which the grid builder either takes or refuses with an error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_grid::dense::npy::read_npy;
use nonexp_grid::SparseGrid;

fuzz_target!(|data: &[u8]| {
    let Ok(volume) = read_npy(data) else {
        return;
    };
    let n = volume.resolution as usize;
    assert_eq!(volume.values.len(), n * n * n, "an accepted volume holds n^3 values");
    if let Ok(grid) = SparseGrid::from_dense(volume.resolution, &volume.values, None) {
        assert!(u64::from(grid.occupied_voxels()) <= (n * n * n) as u64);
    }
});
