//! A fit's outcome as the lines a person reads after `nonexp fit` (and in the Python package's
//! verbose report): the losses before and after, by voxel class, and where the time went. The
//! machine-read forms are [`crate::json::fit_summary`] and [`crate::json::fit_log_csv`].

use nonexp_grid::SparseGrid;
use nonexp_prefilter::fit::snap::pure_share;
use nonexp_prefilter::fit::{FitOptions, FitReport};
use nonexp_prefilter::voxel_class::VoxelClass;

use crate::readable::{plural, plural_n};

/// The report of fitting `model` (its name, as `--model` spells it) to `grid` with `options`,
/// one line per figure, each ending in a newline.
#[must_use]
pub fn lines(model: &str, grid: &SparseGrid, options: &FitOptions, report: &FitReport) -> String {
    let mut out = format!(
        "fit {model}: {} at {}^3, {} ({}) in {:.1} s\n",
        plural(grid.occupied_voxels(), "voxel"),
        grid.resolution(),
        plural(options.epochs, "epoch"),
        plural_n(report.records.len(), "step"),
        report.wall_s
    );
    let mut line = |text: String| {
        out.push_str(&text);
        out.push('\n');
    };
    if let Some(s) = report.appearance_s {
        line(format!("  albedo refitted to the mesh's colour along exterior rays in {s:.2} s"));
    }
    line(format!(
        "  L1: train {:.5}  held-out {:.5} (from {:.5} before fitting)",
        report.train_l1, report.heldout_l1, report.initial_heldout_l1
    ));
    if let Some(eps) = options.snap_modes {
        let voxels = report.params.gamma.len().max(1) as f64;
        line(format!(
            "  snapped gamma within {eps} of 0 or 1: {} voxels ({:.1}%), held-out L1 {:.5} before snapping, {:.5} after; {:.1}% of voxels now in a pure mode",
            report.snapped_voxels,
            100.0 * report.snapped_voxels as f64 / voxels,
            report.heldout_l1_before_snap,
            report.heldout_l1,
            100.0 * pure_share(&report.params.gamma)
        ));
    }
    if let Some(by_class) = report.heldout_by_class {
        let voxels = by_class.iter().map(|c| c.voxels).sum::<usize>().max(1) as f64;
        for (class, c) in VoxelClass::ALL.iter().zip(by_class) {
            let loss = match c.segments {
                0 => " (none held out)".to_string(),
                _ => format!(": {:.5} (from {:.5})", c.l1, c.initial_l1),
            };
            let (name, share) = (class.name(), 100.0 * c.voxels as f64 / voxels);
            let segments = plural_n(c.segments, "segment");
            line(format!("  held-out L1, {name:<13} {share:5.1}% of voxels, {segments:>15}{loss}"));
        }
    }
    line(format!(
        "  {:.0}% of thread time in ray casting; {:.2}% of segments needed the adjoint's fallback",
        100.0 * report.reference_share,
        100.0 * report.fallback_share
    ));
    out
}
