//! Images of transmittance alone: what a camera sees through a grid with nothing lit, one
//! segment per pixel centre, marched in packets. The quickest look at a grid, and the image
//! the OpenVDB peer's data is checked against.

use nonexp_grid::SparseGrid;
use nonexp_simd::camera::Camera;
use nonexp_simd::march::{transmittance_many, MarchOptions};
use rayon::prelude::*;

/// Rows per parallel task.
const BAND_ROWS: usize = 4;

/// `width x height` transmittance values (row-major from the top-left pixel) along the
/// camera's segments, rows across the current `rayon` pool; `rows_done` hears of each band.
#[must_use]
pub fn transmittance_image(
    grid: &SparseGrid,
    camera: &Camera,
    width: u32,
    height: u32,
    options: &MarchOptions,
    rows_done: &(dyn Fn(u32) + Sync),
) -> Vec<f32> {
    let w = width as usize;
    let mut pixels = vec![0.0f32; w * height as usize];
    pixels.par_chunks_mut(w * BAND_ROWS).enumerate().for_each(|(band, out)| {
        let mut segs = Vec::with_capacity(out.len());
        let first = (band * BAND_ROWS) as u32;
        let rows = (out.len() / w.max(1)) as u32;
        for row in first..first + rows {
            camera.row_segments(width, height, row, &mut segs);
        }
        out.copy_from_slice(&transmittance_many(grid, &segs, &options.one_thread()));
        rows_done(rows);
    });
    pixels
}

/// `(mean, min, fraction below 1)` of transmittance values.
#[must_use]
pub fn summary(pixels: &[f32]) -> (f64, f64, f64) {
    let n = pixels.len().max(1) as f64;
    let mean = pixels.iter().map(|&t| f64::from(t)).sum::<f64>() / n;
    let min = pixels.iter().map(|&t| f64::from(t)).fold(f64::INFINITY, f64::min);
    let below = pixels.iter().filter(|&&t| t < 1.0).count() as f64 / n;
    (mean, min, below)
}
