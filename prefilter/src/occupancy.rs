//! Which voxels a mesh's triangles touch, in work and memory bounded ahead of time.
//!
//! The cost of finding a triangle's voxels is the number of voxel columns it spans (those its
//! bounding box covers across the axis its normal is nearest), so a mesh costs about the sum of
//! its triangles' projected areas in voxels: about the number of occupied voxels for a surface, but `k` times that when
//! `k` triangles lie over one another (nested copies, a fan of big triangles). The chords of a
//! voxel then cost `k` times as much too: a ray must test every triangle over the point it hits
//! to know the nearest. No data structure removes that for triangles in one plane, so the sum
//! has a stated bound, [`MAX_TRIANGLE_COLUMNS`], checked in `O(n)` before any work. Each voxel
//! keeps its lowest triangle in a dense array of `n^3` entries (64 MB at 256^3), so the memory
//! does not grow with the overlaps.

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::mesh::Mesh;
use crate::voxelize::{dense_pass, voxel_coordinates, voxel_range, Placement};

/// The most voxel columns the triangles of one mesh may span together: 2^24 (16.8M), 256 times
/// the columns of one face of a 256^3 grid. A surface spans about two thirds of a column per
/// occupied voxel, so this is several times what the densest surface the grid can hold needs;
/// beyond it, triangles lie over one another by the hundred.
pub const MAX_TRIANGLE_COLUMNS: u64 = 1 << 24;

/// The voxel columns triangle `tri` spans in placement `p` (0 outside the grid).
fn columns(tri: &[[f32; 3]; 3], p: &Placement) -> u64 {
    let q = voxel_coordinates(tri, p);
    let Some((lo, hi, d)) = voxel_range(&q, p.resolution) else { return 0 };
    let span = |a: usize| (hi[a] - lo[a] + 1) as u64;
    span((d + 1) % 3) * span((d + 2) % 3)
}

/// [`crate::voxelize::occupied_with_triangle`] within the bound [`MAX_TRIANGLE_COLUMNS`]
/// (checked first, in `O(n)`): a mesh beyond it is an input error that gives the count.
/// `progress` is called with the number of triangles just done.
pub fn occupied_within_bounds(
    mesh: &Mesh,
    p: &Placement,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<(u32, u32)>> {
    let spanned: u64 = mesh.triangles.par_iter().map(|t| columns(t, p)).sum();
    if spanned > MAX_TRIANGLE_COLUMNS {
        return Err(Error::Input(format!(
            "its {} triangles span {spanned} voxel columns together at {}^3, more than the \
             {MAX_TRIANGLE_COLUMNS} allowed: large triangles lie over one another or cross the grid \
             by the hundred",
            mesh.triangles.len(),
            p.resolution
        )));
    }
    Ok(dense_pass(mesh, p, progress))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::DEFAULT_COLOUR;

    /// The unit voxel grid of `n^3`.
    fn unit(n: u32) -> Placement {
        Placement { origin: [0.0; 3], voxel_size: 1.0, resolution: n }
    }

    /// A right triangle in the plane z = 0.5 with legs from 0.5 to 10.5 along x and y: its
    /// bounds touch voxels 0..=10 on both axes, 121 columns along z.
    const LEGS: [[f32; 3]; 3] = [[0.5, 0.5, 0.5], [10.5, 0.5, 0.5], [0.5, 10.5, 0.5]];

    #[test]
    fn a_triangle_spans_the_columns_of_its_bounds_across_its_normal() {
        assert_eq!(columns(&LEGS, &unit(16)), 121);
        let upright = LEGS.map(|[x, y, z]| [x, z, y]);
        assert_eq!(columns(&upright, &unit(16)), 121, "normal along y");
        assert_eq!(columns(&LEGS, &unit(8)), 64, "clipped to the 8^3 grid");
        let outside = LEGS.map(|[x, y, _]| [x, y, 20.0]);
        assert_eq!(columns(&outside, &unit(16)), 0);
    }

    #[test]
    fn a_mesh_over_the_bound_is_refused_with_its_count_and_one_under_it_is_not() {
        let copies = (MAX_TRIANGLE_COLUMNS / 121 + 1) as usize;
        let mut triangles = vec![LEGS; copies];
        // Not coincident: each copy is shifted by a different fraction inside the same voxels.
        for (i, t) in triangles.iter_mut().enumerate() {
            let dz = i as f32 / copies as f32 * 0.25;
            *t = t.map(|[x, y, z]| [x, y, z + dz]);
        }
        let mesh = Mesh::untextured(triangles, vec![DEFAULT_COLOUR; copies]);
        let refused = occupied_within_bounds(&mesh, &unit(16), &|_| {});
        let expected = format!("span {} voxel columns", copies as u64 * 121);
        assert!(matches!(&refused, Err(Error::Input(m)) if m.contains(&expected)), "{refused:?}");
        let few = Mesh::untextured(vec![LEGS; 3], vec![DEFAULT_COLOUR; 3]);
        let accepted = occupied_within_bounds(&few, &unit(16), &|_| {});
        assert_eq!(accepted, Ok(crate::voxelize::occupied_with_triangle(&few, &unit(16))));
        // The triangle is x, y >= 0.5, x + y <= 11 at z = 0.5; closed voxel (i, j, 0) touches it
        // when its lower corner, clamped to 0.5, is inside: 11 voxels at i = 0, 10 at j = 0 < i,
        // and 11 - i for each i in 1..=10 with j >= 1.
        let expected = 11 + 10 + (1..=10).map(|i| 11 - i).sum::<usize>();
        assert_eq!(accepted.map(|v| v.len()), Ok(expected));
    }
}
