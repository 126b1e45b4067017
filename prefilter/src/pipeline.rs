//! The prefiltering pipeline end to end, in memory: scene -> surface voxelization -> fits of
//! the models. What `chart convergence` and `demo` run; the subcommands `scene`, `voxelize`
//! and `fit` run the same steps through files.

use std::time::Instant;

use crate::error::Result;
use nonexp_grid::format;
use nonexp_grid::{MemoryReport, SparseGrid};

use crate::fit::{FitOptions, FitReport, Model, Problem};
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
    /// Voxels along each axis of the cubic grid.
    pub resolution: u32,
    /// The unsplit grid's size in memory, as voxelized (before any fit).
    pub memory: MemoryReport,
    /// The unsplit grid's size in the file format.
    pub file_bytes: u64,
    /// Seconds the unsplit voxelization took.
    pub voxelize_s: f64,
    /// The split grid of [`Model::NonexpSplit`], when that model was fitted.
    pub split: Option<SplitGrid>,
    /// `(model, report)` per fitted model.
    pub fits: Vec<(Model, FitReport)>,
}

/// What the split voxelization of a case costs.
#[derive(Clone, Copy, Debug)]
pub struct SplitGrid {
    /// Voxels cut in two, each with a second payload slot.
    pub split_voxels: u32,
    /// The split grid's size in memory.
    pub memory: MemoryReport,
    /// The split grid's size in the file format.
    pub file_bytes: u64,
    /// Seconds the split voxelization took.
    pub voxelize_s: f64,
}

impl Case {
    /// The report of `model`'s fit, if `model` was among those [`run_case`] was asked for.
    pub fn fit(&self, model: Model) -> Option<&FitReport> {
        self.fits.iter().find(|(m, _)| *m == model).map(|(_, r)| r)
    }
}

/// Voxelizes `mesh` at `n`^3 (and again with split voxels if a model needs them) and fits each
/// model of `models`.
pub fn run_case(
    mesh: &Mesh,
    caster: &RayCaster,
    n: u32,
    options: &FitOptions,
    models: &[Model],
    mut progress: impl FnMut(&str),
) -> Result<Case> {
    let placement = voxelize::placement(mesh.bounds(), n);
    let voxelized = |split: bool| -> Result<(SparseGrid, f64)> {
        let start = Instant::now();
        let voxelize_options =
            VoxelizeOptions { seed: options.seed, split, ..VoxelizeOptions::default() };
        let grid = voxelize::voxelize(mesh, caster, &placement, &voxelize_options, |_| {})?;
        Ok((grid, start.elapsed().as_secs_f64()))
    };
    let (grid, voxelize_s) = voxelized(false)?;
    let split_grid = match models.contains(&Model::NonexpSplit) {
        true => Some(voxelized(true)?),
        false => None,
    };
    let mut fits = Vec::new();
    for &model in models {
        progress(model.name());
        let structure = match (model, &split_grid) {
            (Model::NonexpSplit, Some((g, _))) => g,
            _ => &grid,
        };
        let problem = Problem::new(structure, caster);
        let report = problem.fit(&model.options(options), |_, _| {});
        fits.push((model, report));
    }
    Ok(Case {
        resolution: n,
        memory: grid.memory(),
        file_bytes: format::encoded_len(&grid),
        voxelize_s,
        split: split_grid.map(|(g, voxelize_s)| SplitGrid {
            split_voxels: g.splits().len(),
            memory: g.memory(),
            file_bytes: format::encoded_len(&g),
            voxelize_s,
        }),
        fits,
    })
}
