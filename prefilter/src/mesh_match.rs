//! Whether a grid was voxelized from a mesh: what a fit checks before fitting one to the other.
//!
//! A grid fitted against a mesh it does not hold would be fitted to visibility through empty
//! space, which silently gives a useless grid. A grid voxelized from the mesh covers its bounds
//! and occupies exactly the voxels its triangles overlap.

use nonexp_grid::SparseGrid;

use crate::mesh::Mesh;
use crate::voxelize::{occupied_voxels, Placement};

/// Below this share of the grid's occupied voxels touching the mesh, the grid is refused.
pub const MIN_GRID_ON_MESH: f64 = 0.5;
/// Below this share either way (the grid's voxels on the mesh, the mesh's voxels in the grid),
/// the match is partial: a grid voxelized from this mesh has both at or near 1.
pub const WARN_MATCH: f64 = 0.95;

/// How a grid and a mesh match.
#[derive(Clone, Debug, PartialEq)]
pub enum MeshMatch {
    /// The grid has no occupied voxel.
    Empty,
    /// The mesh's bounds reach outside the grid's box (by more than a voxel).
    NotCovered {
        /// The mesh's minimum corner, world units.
        lo: [f32; 3],
        /// The mesh's maximum corner.
        hi: [f32; 3],
        /// The grid box's minimum corner.
        origin: [f32; 3],
        /// The grid box's edge, `resolution * voxel_size`.
        edge: f32,
    },
    /// The grid's occupancy against the voxels the mesh's triangles overlap at its placement.
    Occupancy {
        /// Share of the grid's occupied voxels that a triangle overlaps, in `[0, 1]`; below
        /// [`MIN_GRID_ON_MESH`] the grid is refused.
        grid_on_mesh: f64,
        /// Share of the voxels the triangles overlap that the grid occupies, in `[0, 1]`: low
        /// when the grid misses part of the mesh.
        mesh_in_grid: f64,
        /// Occupied voxels of the grid: the denominator of `grid_on_mesh`.
        occupied: u32,
        /// Voxels the triangles overlap at the grid's placement: the denominator of
        /// `mesh_in_grid`.
        touched: usize,
    },
}

impl MeshMatch {
    /// Compares `grid` with `mesh`.
    #[must_use]
    pub fn of(grid: &SparseGrid, mesh: &Mesh) -> MeshMatch {
        if grid.occupied_voxels() == 0 {
            return MeshMatch::Empty;
        }
        let (lo, hi) = mesh.bounds();
        let origin = grid.origin();
        let edge = grid.voxel_size() * grid.resolution() as f32;
        let slack = grid.voxel_size();
        if !(0..3).all(|a| lo[a] >= origin[a] - slack && hi[a] <= origin[a] + edge + slack) {
            return MeshMatch::NotCovered { lo, hi, origin, edge };
        }
        let placement =
            Placement { origin, voxel_size: grid.voxel_size(), resolution: grid.resolution() };
        let touched = occupied_voxels(mesh, &placement);
        let shared =
            touched.iter().filter(|&&[i, j, k]| grid.voxel(i, j, k).0 > 0.0).count() as f64;
        MeshMatch::Occupancy {
            grid_on_mesh: shared / f64::from(grid.occupied_voxels()),
            mesh_in_grid: shared / touched.len().max(1) as f64,
            occupied: grid.occupied_voxels(),
            touched: touched.len(),
        }
    }

    /// Why a fit must refuse the pair, if it must.
    #[must_use]
    pub fn refusal(&self) -> Option<String> {
        match self {
            MeshMatch::Empty => Some("the grid has no occupied voxels".to_string()),
            MeshMatch::NotCovered { lo, hi, origin, edge } => Some(format!(
                "the grid (box {origin:?} + {edge}) does not cover the mesh (bounds {lo:?} .. {hi:?}): was it voxelized from this mesh?"
            )),
            MeshMatch::Occupancy { grid_on_mesh, .. } if *grid_on_mesh < MIN_GRID_ON_MESH => {
                Some(format!(
                    "does not match the mesh: {} (at least {:.0}% expected; was the grid voxelized from this mesh?)",
                    self.occupancy(),
                    100.0 * MIN_GRID_ON_MESH
                ))
            }
            MeshMatch::Occupancy { .. } => None,
        }
    }

    /// What to warn about when the pair matches only in part.
    #[must_use]
    pub fn warning(&self) -> Option<String> {
        match self {
            MeshMatch::Occupancy { grid_on_mesh, mesh_in_grid, .. }
                if *grid_on_mesh >= MIN_GRID_ON_MESH
                    && (*grid_on_mesh < WARN_MATCH || *mesh_in_grid < WARN_MATCH) =>
            {
                Some(format!("matches the mesh only in part: {}", self.occupancy()))
            }
            _ => None,
        }
    }

    fn occupancy(&self) -> String {
        match self {
            MeshMatch::Occupancy { grid_on_mesh, mesh_in_grid, occupied, touched } => format!(
                "{:.1}% of the grid's {occupied} occupied voxels touch the mesh, and {:.1}% of the {touched} voxels the mesh touches are occupied",
                100.0 * grid_on_mesh,
                100.0 * mesh_in_grid,
            ),
            _ => String::new(),
        }
    }
}
