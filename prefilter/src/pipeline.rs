//! The prefiltering pipeline end to end, in memory: scene -> surface voxelization -> fits of
//! both models. What `chart convergence` and `demo` run; the subcommands `scene`, `voxelize`
//! and `fit` run the same steps through files.

use std::time::Instant;

use crate::error::Result;
use nonexp_grid::format;
use nonexp_grid::MemoryReport;

use crate::fit::{FitOptions, FitReport, Problem};
use crate::mesh::{Mesh, RayCaster};
use crate::scene::Scene;
use crate::voxelize::{self, VoxelizeOptions};

/// The triangles of a generated scene as the pipeline sees them (what loading its OBJ gives).
pub fn mesh_of(scene: &Scene) -> Mesh {
    let mut mesh = Mesh::default();
    for (face, &material) in scene.faces.iter().zip(&scene.face_material) {
        let corner = |i: u32| scene.positions.get(i as usize).copied().unwrap_or([0.0; 3]);
        mesh.triangles.push([corner(face[0]), corner(face[1]), corner(face[2])]);
        let colour =
            scene.materials.get(material as usize).map_or(crate::mesh::DEFAULT_COLOUR, |m| m.1);
        mesh.colours.push(colour);
    }
    mesh
}

/// One scene at one resolution: the voxelized grid and the fits.
pub struct Case {
    pub resolution: u32,
    pub memory: MemoryReport,
    pub file_bytes: u64,
    pub voxelize_s: f64,
    /// `(exponential, report)` per fitted model.
    pub fits: Vec<(bool, FitReport)>,
}

impl Case {
    pub fn fit(&self, exponential: bool) -> Option<&FitReport> {
        self.fits.iter().find(|(e, _)| *e == exponential).map(|(_, r)| r)
    }
}

/// Voxelizes `mesh` at `n`^3 and fits each model of `models` (true = exponential).
pub fn run_case(
    mesh: &Mesh,
    caster: &RayCaster,
    n: u32,
    options: &FitOptions,
    models: &[bool],
    mut progress: impl FnMut(&str),
) -> Result<Case> {
    let start = Instant::now();
    let placement = voxelize::placement(mesh.bounds(), n);
    let grid = voxelize::voxelize(
        mesh,
        caster,
        &placement,
        &VoxelizeOptions { seed: options.seed, ..VoxelizeOptions::default() },
        |_| {},
    )?;
    let voxelize_s = start.elapsed().as_secs_f64();
    let memory = grid.memory();
    let file_bytes = format::encoded_len(&grid);
    let problem = Problem::new(&grid, caster);
    let mut fits = Vec::new();
    for &exponential in models {
        progress(if exponential { "exp" } else { "nonexp" });
        let report = problem.fit(&FitOptions { exponential, ..options.clone() }, |_, _| {});
        fits.push((exponential, report));
    }
    Ok(Case { resolution: n, memory, file_bytes, voxelize_s, fits })
}
