//! Arbitrary bytes into the Mitsuba `.vol` reader `nonexp import` uses: it must never panic, and
//! what it accepts must hold a value per voxel and channel and a finite placement, if it has one.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_grid::dense::vol::read_vol;
use nonexp_grid::SparseGrid;

fuzz_target!(|data: &[u8]| {
    let Ok(volume) = read_vol(data) else {
        return;
    };
    let [x, y, z] = volume.shape.map(|n| n as usize);
    let voxels = x * y * z;
    assert_eq!(volume.values.len(), voxels * volume.channels as usize, "an accepted volume holds every voxel's values");
    assert!(volume.shape.iter().all(|&n| n >= 1) && volume.cube() >= 1);
    if let Some(p) = volume.placement {
        assert!(p.voxel_size > 0.0 && p.voxel_size.is_finite());
        assert!(p.origin.iter().all(|c| c.is_finite()));
    }
    if volume.channels == 1 && x == y && y == z {
        let _ = SparseGrid::from_dense(volume.cube(), &volume.values, None);
    }
});
