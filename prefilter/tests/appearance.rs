//! The albedo a viewer outside sees: the voxelizer's visible albedo and the appearance step
//! after a fit, on a closed red cube with a white square hidden inside it, just behind one
//! face. No line from outside can reach the white square, so the colour seen from outside is
//! red everywhere, while the chords inside the voxels of that face see both.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nonexp_grid::ChannelKind;
use nonexp_prefilter::appearance::{self, LINES_PER_VOXEL};
use nonexp_prefilter::fit::{FitOptions, Problem};
use nonexp_prefilter::mesh::{Mesh, RayCaster};
use nonexp_prefilter::visible_albedo::exterior_hits;
use nonexp_prefilter::voxelize::{self, AlbedoSource, VoxelizeOptions};

const RED: [f32; 3] = [0.8, 0.1, 0.1];
const WHITE: [f32; 3] = [0.9, 0.9, 0.9];

/// The cube `[-1, 1]^3` in red (12 triangles) and a white square at `x = 0.97` inside it.
fn cube_with_hidden_square() -> Mesh {
    let mut triangles = Vec::new();
    for axis in 0..3 {
        for side in [-1.0f32, 1.0] {
            let corner = |u: f32, v: f32| {
                let mut p = [0.0f32; 3];
                p[axis] = side;
                p[(axis + 1) % 3] = u;
                p[(axis + 2) % 3] = v;
                p
            };
            let (a, b, c, d) =
                (corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0));
            triangles.push([a, b, c]);
            triangles.push([a, c, d]);
        }
    }
    let mut colours = vec![RED; triangles.len()];
    let (a, b, c, d) = ([0.97, -0.9, -0.9], [0.97, 0.9, -0.9], [0.97, 0.9, 0.9], [0.97, -0.9, 0.9]);
    triangles.push([a, b, c]);
    triangles.push([a, c, d]);
    colours.extend([WHITE; 2]);
    Mesh::untextured(triangles, colours)
}

fn albedo(grid: &nonexp_grid::SparseGrid, slot: u32) -> [f32; 3] {
    [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB]
        .map(|k| grid.channel(k).unwrap().at(slot))
}

#[test]
fn the_outside_sees_only_the_red_cube() {
    let mesh = cube_with_hidden_square();
    let caster = RayCaster::new(&mesh).unwrap();
    let placement = voxelize::placement(mesh.bounds(), 10);
    let chords = VoxelizeOptions { albedo: AlbedoSource::Chords, ..VoxelizeOptions::default() };
    let by_chords = voxelize::voxelize(&mesh, &caster, &placement, &chords, |_| {}).unwrap();
    let visible =
        voxelize::voxelize(&mesh, &caster, &placement, &Default::default(), |_| {}).unwrap();
    let hits = exterior_hits(&mesh, &caster, &visible, 200_000, 3);
    let mut seen = 0;
    for (slot, (sum, &n)) in hits.colour.iter().zip(&hits.weight).enumerate() {
        if n == 0.0 {
            continue;
        }
        seen += 1;
        for c in 0..3 {
            let mean = sum[c] / n;
            assert!((mean - f64::from(RED[c])).abs() < 1e-6, "slot {slot}: {mean} in channel {c}");
        }
    }
    assert!(seen > 100, "{seen} voxels seen from outside");
    // The chords see white in the voxels of the +x face; the visible albedo removes at least
    // three quarters of that tint (the chords' mean is a prior worth two hits).
    let mut tinted = 0;
    for slot in 0..visible.occupied_voxels() {
        let (c, v) = (albedo(&by_chords, slot), albedo(&visible, slot));
        if c[1] > 0.2 && hits.weight[slot as usize] >= 50.0 {
            tinted += 1;
            assert!(v[1] < 0.1 + 0.25 * (c[1] - 0.1), "slot {slot}: chords {c:?}, visible {v:?}");
        }
    }
    assert!(tinted > 10, "{tinted} voxels where the chords saw the white square");
}

#[test]
fn the_appearance_step_paints_what_the_outside_sees() {
    let mesh = cube_with_hidden_square();
    let caster = RayCaster::new(&mesh).unwrap();
    let placement = voxelize::placement(mesh.bounds(), 10);
    let mut grid =
        voxelize::voxelize(&mesh, &caster, &placement, &Default::default(), |_| {}).unwrap();
    let occupied = grid.occupied_voxels();
    // A wrong albedo everywhere, which the step has to overrule.
    for kind in [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB] {
        grid.set_channel(kind, vec![0.5; occupied as usize]).unwrap();
    }
    let options = FitOptions { epochs: 4, exponential: true, ..FitOptions::default() };
    let problem = Problem::new(&grid, &caster);
    let report = problem.fit(&options, |_, _| {});
    let mut fitted = problem.fitted_grid(&report.params).unwrap();
    let lines = LINES_PER_VOXEL * u64::from(occupied);
    let done = appearance::fit_albedo(&mut fitted, &mesh, &caster, lines, 1, true).unwrap();
    assert_eq!(done.lines, lines);
    assert!(done.voting_lines > lines / 4, "{done:?}");
    assert!(done.mean_change > 0.1, "{done:?}");
    let mut green: Vec<f32> = (0..occupied).map(|slot| albedo(&fitted, slot)[1]).collect();
    green.sort_by(f32::total_cmp);
    // Every vote is for red (green 0.1); the prior (0.5) counts for one vote, and the median
    // voxel gets about twenty.
    let median = green[green.len() / 2];
    assert!(median < 0.15, "median green {median}");
    assert!(green.iter().all(|g| (0.1 - 1e-6..=0.5 + 1e-6).contains(g)), "{green:?}");
}
