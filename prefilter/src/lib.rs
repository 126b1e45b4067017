//! Prefiltering triangle scenes into sparse non-exponential volumes (DESIGN.md §2).
//!
//! The pipeline, each step a module: procedural test scenes ([`scene`]), OBJ/MTL, glTF and PLY meshes
//! and BVH ray casting ([`mesh`], the `nonexp-mesh` crate), binary surface voxelization with the initial extinction, albedo
//! and SGGX matrices ([`voxelize`]), the voxel classes those matrices define ([`voxel_class`]),
//! the cut of mixed-normal voxels in two ([`split_plane`]), and the fit of `sigma_t` and `gamma` per voxel to the
//! mesh's transmittance ([`fit`]); [`pipeline`] runs them all in memory. Long steps report
//! progress through callbacks, and every failure is an [`Error`] that says whether the input
//! or the pipeline was at fault.
//!
//! ```
//! use nonexp_prefilter::{fit::{FitOptions, Problem}, mesh::RayCaster, pipeline, scene, voxelize};
//! let mesh = pipeline::mesh_of(&scene::generate("plane", 1)?);
//! let caster = RayCaster::new(&mesh)?;
//! let placement = voxelize::placement(mesh.bounds(), 8);
//! let grid = voxelize::voxelize(&mesh, &caster, &placement, &Default::default(), |_| {})?;
//! let options = FitOptions { epochs: 2, heldout_segments: 256, ..FitOptions::default() };
//! let report = Problem::new(&grid, &caster).fit(&options, |_epoch, _loss| {});
//! assert!(report.heldout_l1 <= report.initial_heldout_l1);
//! # Ok::<(), nonexp_prefilter::Error>(())
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod appearance;
pub mod coincident;
pub mod fit;
pub mod mesh_match;
pub mod occupancy;
pub mod pipeline;
pub mod scene;
pub mod split_plane;
mod vec3;
pub mod visible_albedo;
pub mod voxel_class;
pub mod voxelize;

#[cfg(test)]
mod test_support;

/// Meshes and their BVH, from their own crate (the renderer needs them without the rest).
pub use nonexp_mesh as mesh;
/// Errors are the mesh crate's: one type from the mesh file to the fitted grid.
pub use nonexp_mesh::error;
pub use nonexp_mesh::{Error, Result};
