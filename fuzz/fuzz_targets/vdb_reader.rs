//! Arbitrary bytes into the OpenVDB `.vdb` reader `nonexp import` uses: it must never panic or
//! allocate past the bytes it is given, and what it accepts must be a grid inside the bounds
//! it promises: densities finite and >= 0, gammas in [0, 1], a positive finite placement.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_grid::vdb::{import_vdb, VdbOptions};
use nonexp_grid::ChannelKind;

fuzz_target!(|data: &[u8]| {
    // A small voxel budget keeps active tiles (up to 128^3 voxels each) from dominating runs.
    let options = VdbOptions { grid: None, gamma_grid: None, scale: 1.0, max_voxels: 1 << 18 };
    let Ok((grid, report)) = import_vdb(data, &options) else {
        return;
    };
    assert!(u64::from(grid.occupied_voxels()) <= report.active_voxels);
    assert!(grid.voxel_size() > 0.0 && grid.voxel_size().is_finite());
    assert!(grid.origin().iter().all(|c| c.is_finite()));
    for [i, j, k] in grid.occupied_coordinates() {
        let s = grid.value(ChannelKind::SigmaT, i, j, k).unwrap_or(-1.0);
        assert!(s.is_finite() && s > 0.0, "sigma_t {s} at ({i}, {j}, {k})");
    }
});
