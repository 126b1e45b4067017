//! Arbitrary bytes into the Mitsuba `.vol` reader `nonexp import` uses: it must never panic, and
//! what it accepts must hold `n^3` values and a finite placement, if it has one.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_grid::dense::vol::read_vol;
use nonexp_grid::SparseGrid;

fuzz_target!(|data: &[u8]| {
    let Ok(volume) = read_vol(data) else {
        return;
    };
    let n = volume.resolution as usize;
    assert_eq!(volume.values.len(), n * n * n, "an accepted volume holds n^3 values");
    if let Some(p) = volume.placement {
        assert!(p.voxel_size > 0.0 && p.voxel_size.is_finite());
        assert!(p.origin.iter().all(|c| c.is_finite()));
    }
    let _ = SparseGrid::from_dense(volume.resolution, &volume.values, None);
});
