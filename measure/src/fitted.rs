//! The fitted grid the headline's `_fitted` comparisons march, and their rays: a real
//! prefiltered scene rather than an embedded test grid, so that the figures carry the modes,
//! extinctions and SGGX matrices a fit produces.
//!
//! The grid is what `nonexp scene city-building`, `nonexp voxelize --res 64` and
//! `nonexp fit --model nonexp --epochs 32 --lr-gamma 0.15` write (the same library calls, the
//! other settings the defaults). A fit of the default 256 epochs takes half a minute or more on
//! two cores, too long for a bench. The modes are what the marcher's cost depends on, and they
//! move by about the learning rate per Adam step: 32 epochs are 8x fewer steps, so the modes'
//! learning rate is 3x the default to reach a similar distribution (the quartiles, measured in
//! BENCHMARKS.md, "Bench keys on a fitted grid": 0, 0, 0.21, 0.59, 1 against the full fit's
//! 0, 0.03, 0.22, 0.54, 1; the default rate at 32 epochs gives 0, 0.54, 0.69, 0.83, 1).

use std::time::Instant;

use nonexp_grid::SparseGrid;
use nonexp_prefilter::fit::{FitOptions, Problem};
use nonexp_prefilter::mesh::RayCaster;
use nonexp_prefilter::{pipeline, scene, voxelize};
use nonexp_simd::camera::Camera;
use nonexp_simd::Segment;

use crate::sweep::Rng;

/// The scene the grid is prefiltered from.
pub const SCENE: &str = "city-building";

/// Held-out segments of the fit: the bench never reads its held-out loss, and the held-out set
/// does not change the fitted parameters (it has its own random stream).
const HELDOUT_SEGMENTS: usize = 256;

/// Learning rate of the modes (see the module's notes).
pub const LR_GAMMA: f64 = 0.15;

/// Resolution and epochs of the fit: the real ones, or tiny ones for `--quick`.
#[must_use]
pub fn size(quick: bool) -> (u32, u32) {
    if quick {
        (16, 2)
    } else {
        (64, 32)
    }
}

/// Progress steps of [`build`]: per grid (whole, then split) the voxelization, then one per
/// epoch.
#[must_use]
pub fn steps(quick: bool) -> u64 {
    2 * (1 + u64::from(size(quick).1))
}

/// The grid and how it was made.
#[derive(Clone, Debug)]
pub struct Fitted {
    /// The scene voxelized whole (with SGGX matrices) and fitted with the non-exponential
    /// model: the grid of the `_fitted` and `sggx_` comparisons.
    pub grid: SparseGrid,
    /// The same scene voxelized with split voxels and fitted alike (the `nonexp-split` model).
    pub split_grid: SparseGrid,
    /// Voxels along each edge of both grids' cube ([`size`]: 64, or 16 for `--quick`).
    pub resolution: u32,
    /// Epochs of each fit ([`size`]: 32, or 2 for `--quick`).
    pub epochs: u32,
    /// Minimum, quartiles and maximum of the fitted modes.
    pub gamma_quartiles: Vec<f64>,
    /// The whole grid's held-out loss after the fit (`FitReport::heldout_l1`): mean
    /// `|T - T_ref|` per held-out segment against the mesh, over 256 segments rather than
    /// `nonexp fit`'s 32768, so a rough figure.
    pub heldout_l1: f64,
    /// Wall seconds of the voxelization and the fit.
    pub build_s: f64,
}

/// Generates, voxelizes (with SGGX matrices, whole and split) and fits the scene
/// non-exponentially; `progress(steps)` after each voxelization and each epoch, [`steps`] in
/// all.
///
/// # Errors
/// The message of a pipeline step that failed.
pub fn build(quick: bool, mut progress: impl FnMut(u64)) -> Result<Fitted, String> {
    let start = Instant::now();
    let (resolution, epochs) = size(quick);
    let err = |e: nonexp_prefilter::Error| format!("building the fitted {SCENE} grid: {e}");
    let mesh = pipeline::mesh_of(&scene::generate(SCENE, 1).map_err(err)?);
    let caster = RayCaster::new(&mesh).map_err(err)?;
    let placement = voxelize::placement(mesh.bounds(), resolution);
    let options = FitOptions {
        epochs,
        lr_gamma: LR_GAMMA,
        heldout_segments: HELDOUT_SEGMENTS,
        ..FitOptions::default()
    };
    let mut fitted = |split: bool| {
        let voxelize_options = voxelize::VoxelizeOptions { split, ..Default::default() };
        let voxels = voxelize::voxelize(&mesh, &caster, &placement, &voxelize_options, |_| {})?;
        progress(1);
        let problem = Problem::new(&voxels, &caster);
        let mut done = 0u32;
        let report = problem.fit(&options, |epoch, _| {
            if epoch + 1 > done {
                progress(u64::from(epoch + 1 - done));
                done = epoch + 1;
            }
        });
        progress(u64::from(epochs.saturating_sub(done)));
        Ok((problem.fitted_grid(&report.params)?, report))
    };
    let (grid, report) = fitted(false).map_err(err)?;
    let (split_grid, _) = fitted(true).map_err(err)?;
    Ok(Fitted {
        grid,
        split_grid,
        resolution,
        epochs,
        gamma_quartiles: report.gamma_quartiles(),
        heldout_l1: report.heldout_l1,
        build_s: start.elapsed().as_secs_f64(),
    })
}

/// `n` segments of length 8 from points uniform on the sphere of radius 4 about the origin
/// towards points uniform in `[-1, 1]^3`: every one passes through the box the scenes fill
/// (city-building spans `[-0.8, 0.8] x [-1, 0.9] x [-0.8, 0.8]`, its grids a cube a few
/// percent larger) and ends beyond it, from every direction.
#[must_use]
pub fn sphere_segments(n: usize, seed: u64) -> Vec<Segment> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let z = 2.0 * rng.uniform() - 1.0;
            let phi = std::f64::consts::TAU * rng.uniform();
            let r = (1.0 - z * z).max(0.0).sqrt();
            let start = [4.0 * r * phi.cos(), 4.0 * r * phi.sin(), 4.0 * z];
            let target: [f64; 3] = std::array::from_fn(|_| 2.0 * rng.uniform() - 1.0);
            let d: [f64; 3] = std::array::from_fn(|a| target[a] - start[a]);
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(f64::MIN_POSITIVE);
            let end: [f64; 3] = std::array::from_fn(|a| start[a] + 8.0 * d[a] / len);
            Segment { start: start.map(|v| v as f32), end: end.map(|v| v as f32) }
        })
        .collect()
}

/// The default camera's view direction, framing the grid's box, `width` x `height` rays.
#[must_use]
pub fn camera_segments(grid: &SparseGrid, width: u32, height: u32) -> Vec<Segment> {
    let lo = grid.origin().map(f64::from);
    let edge = f64::from(grid.voxel_size()) * f64::from(grid.resolution());
    let hi = lo.map(|v| v + edge);
    Camera::showing(lo, hi, width, height).segments(width, height)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The segments have length 8, start on the sphere of radius 4 and pass through the cube
    /// `[-1, 1]^3`.
    #[test]
    fn sphere_segments_start_on_the_sphere_and_cross_the_cube() {
        let segs = sphere_segments(2000, 3);
        assert_eq!(segs.len(), 2000);
        let norm = |v: [f32; 3]| v.iter().map(|x| f64::from(*x).powi(2)).sum::<f64>().sqrt();
        for s in &segs {
            assert!((norm(s.start) - 4.0).abs() < 1e-5, "{s:?}");
            let d: [f32; 3] = std::array::from_fn(|a| s.end[a] - s.start[a]);
            assert!((norm(d) - 8.0).abs() < 1e-5, "{s:?}");
            // Some point of the segment, sampled every 0.01, lies in [-1, 1]^3.
            let inside = (0..=800).any(|k| {
                let t = k as f32 / 800.0;
                (0..3).all(|a| (s.start[a] + t * d[a]).abs() <= 1.0 + 1e-2)
            });
            assert!(inside, "{s:?} misses the cube");
        }
    }
}
