//! Volume access (the paper's Table 1): bytes of non-empty voxel data read per path sample,
//! multiple scattering with next-event estimation, per scene and resolution, rendering with
//! the non-exponential model and with Beer-Lambert.
//!
//! The grids are the surface voxelizations (`nonexp voxelize`'s defaults), or, with
//! [`AccessOptions::fit_epochs`], fits of each model from them. The camera frames the mesh's
//! bounding box ([`crate::render_eval::camera_for`]), so every resolution of a scene is seen
//! alike. What counts as read is the marcher's counter (`nonexp_simd::counters`): 4 bytes per
//! channel stored per voxel (`sigma_t`, `gamma` unless Beer-Lambert, the six SGGX entries) for
//! every occupied voxel a free flight or shadow ray visits.

use nonexp_prefilter::fit::{FitOptions, Problem};
use nonexp_prefilter::mesh::RayCaster;
use nonexp_prefilter::voxelize::{self, VoxelizeOptions};
use nonexp_prefilter::{pipeline, scene, Result};
use nonexp_render::lights::Lights;
use nonexp_render::medium::GridMedium;
use nonexp_render::path::Settings;

use crate::render_eval::{camera_for, march_options, shoot, Figures};

/// What to render.
#[derive(Clone, Debug)]
pub struct AccessOptions {
    /// Image size, samples per pixel, seed and path length of every render (by default 200 x
    /// 200 pixels at 16 samples per pixel).
    pub settings: Settings,
    /// The lights of every render.
    pub lights: Lights,
    /// `nonexp voxelize`'s options, the same at every resolution.
    pub voxelize: VoxelizeOptions,
    /// Epochs of a fit of each model before rendering (the exp fit rendered with Beer-Lambert,
    /// the nonexp fit with the model); 0 renders the voxelized grid both ways.
    pub fit_epochs: u32,
    /// Scene seed (`city` and `trees` use it).
    pub scene_seed: u64,
}

impl Default for AccessOptions {
    fn default() -> Self {
        AccessOptions {
            settings: Settings { width: 200, height: 200, spp: 16, ..Settings::default() },
            lights: Lights::default(),
            voxelize: VoxelizeOptions::default(),
            fit_epochs: 0,
            scene_seed: 1,
        }
    }
}

/// One scene at one resolution.
#[derive(Clone, Debug, PartialEq)]
pub struct AccessRow {
    /// Voxels along each edge of the grid's cube.
    pub resolution: u32,
    /// Occupied voxels of the voxelization (the fits keep the same voxels).
    pub occupied_voxels: u32,
    /// Rendered with the non-exponential model.
    pub nonexp: Figures,
    /// Rendered with Beer-Lambert.
    pub exp: Figures,
}

/// One scene at every resolution, in the order asked.
#[derive(Clone, Debug, PartialEq)]
pub struct AccessScene {
    /// The scene's name, as `nonexp scene` takes it.
    pub name: String,
    /// One per resolution, in the order asked.
    pub rows: Vec<AccessRow>,
}

impl AccessScene {
    /// The least-squares slope of ln(bytes per sample) against ln(resolution): the exponent
    /// `k` of growth like `res^k` (below 1 is sublinear). NaN with fewer than two resolutions
    /// or a row that read nothing.
    #[must_use]
    pub fn growth_exponent(&self, exponential: bool) -> f64 {
        let points: Vec<(f64, f64)> = self
            .rows
            .iter()
            .map(|r| {
                let f = if exponential { &r.exp } else { &r.nonexp };
                (f64::from(r.resolution).ln(), f.bytes_per_sample.ln())
            })
            .collect();
        slope(&points)
    }
}

/// The least-squares slope through `points`; NaN for fewer than two distinct x or non-finite y.
#[must_use]
pub fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    if points.len() < 2 || points.iter().any(|p| !p.1.is_finite()) {
        return f64::NAN;
    }
    let (mx, my) = points.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx > 0.0 {
        sxy / sxx
    } else {
        f64::NAN
    }
}

/// Progress steps of one scene at `resolutions`: a voxelization, two fits and two renders each.
#[must_use]
pub fn steps(resolutions: usize) -> u64 {
    5 * resolutions as u64
}

/// Voxelizes scene `name` at each of `resolutions` (fitting with
/// [`AccessOptions::fit_epochs`]) and renders it both ways; `progress(steps, what)` reports
/// [`steps`] in all.
///
/// # Errors
/// An unknown scene name, a resolution the voxelizer refuses, or a fitted grid that cannot be
/// built.
pub fn measure_access(
    name: &str,
    resolutions: &[u32],
    options: &AccessOptions,
    progress: &mut dyn FnMut(u64, &str),
) -> Result<AccessScene> {
    let mesh = pipeline::mesh_of(&scene::generate(name, options.scene_seed)?);
    let caster = RayCaster::new(&mesh)?;
    let camera = camera_for(&mesh, &options.settings);
    let mut rows = Vec::with_capacity(resolutions.len());
    for &n in resolutions {
        progress(0, &format!("{name} {n}^3 voxelize"));
        let placement = voxelize::placement(mesh.bounds(), n);
        let grid = voxelize::voxelize(&mesh, &caster, &placement, &options.voxelize, |_| {})?;
        progress(1, &format!("{name} {n}^3 fit"));
        let problem = Problem::new(&grid, &caster);
        let fitted = |exponential: bool| {
            let fit =
                FitOptions { exponential, epochs: options.fit_epochs, ..FitOptions::default() };
            problem.fitted_grid(&problem.fit(&fit, |_, _| {}).params)
        };
        let (exp_grid, nonexp_grid) = if options.fit_epochs == 0 {
            (grid.clone(), grid.clone())
        } else {
            (fitted(true)?, fitted(false)?)
        };
        progress(2, &format!("{name} {n}^3 render"));
        let go = |g, exponential| {
            let medium = GridMedium::new(g).with_options(march_options(exponential));
            shoot(&medium, &options.lights, &camera, &options.settings).figures
        };
        let nonexp = go(&nonexp_grid, false);
        let exp = go(&exp_grid, true);
        progress(2, &format!("{name} {n}^3 done"));
        rows.push(AccessRow {
            resolution: n,
            occupied_voxels: grid.occupied_voxels(),
            nonexp,
            exp,
        });
    }
    Ok(AccessScene { name: name.to_string(), rows })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_powers() {
        let pts: Vec<(f64, f64)> = [16.0f64, 32.0, 64.0, 128.0]
            .iter()
            .map(|&r| (r.ln(), (3.0 * r.powf(0.4)).ln()))
            .collect();
        assert!((slope(&pts) - 0.4).abs() < 1e-12);
        assert!(slope(&pts[..1]).is_nan());
        assert!(slope(&[(1.0, 0.0), (2.0, f64::NEG_INFINITY)]).is_nan());
    }
}
