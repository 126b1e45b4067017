//! Where would more capacity per voxel pay? Fits a scene at `n^3` and at `(2n)^3` (both models,
//! the fit defaults) and measures all four fits on the same held-out segments, drawn as the
//! `n^3` fit draws them (20 of its voxels long, anchored in its voxels, 32 jittered reference
//! rays), split by the class of the anchor voxel at `n^3`. The finer grid has eight voxels
//! where the coarse one has one: its loss per class bounds what splitting the coarse voxels of
//! that class could reach with the same kernel.
//!
//! ```text
//! cargo run --release -p nonexp-prefilter --example capacity [SCENE] [N] [SEGMENTS]
//! ```
//! (defaults `city-building 64 32768`; about 7 minutes on 2 cores at 64).

use nonexp_prefilter::fit::segments::{anchored_segment, reference, rng, Frame};
use nonexp_prefilter::fit::{FitOptions, Problem};
use nonexp_prefilter::mesh::RayCaster;
use nonexp_prefilter::voxel_class::VoxelClass;
use nonexp_prefilter::{pipeline, scene, voxelize};
use nonexp_simd::march::{transmittance, MarchOptions};
use nonexp_simd::Segment;
use rayon::prelude::*;

/// Random streams of the held-out draws (apart from the fit's own).
const SEED: u64 = 7;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("city-building", String::as_str);
    let n: u32 = args.get(2).map_or(Ok(64), |s| s.parse())?;
    let count: usize = args.get(3).map_or(Ok(32_768), |s| s.parse())?;
    let mesh = pipeline::mesh_of(&scene::generate(name, 1)?);
    let caster = RayCaster::new(&mesh)?;
    let grids = [n, 2 * n]
        .iter()
        .map(|&res| {
            let placement = voxelize::placement(mesh.bounds(), res);
            voxelize::voxelize(&mesh, &caster, &placement, &Default::default(), |_| {})
        })
        .collect::<Result<Vec<_>, _>>()?;
    let coarse = &grids[0];
    let coordinates = coarse.occupied_coordinates();
    let matrices = coarse.sggx().ok_or("the voxelizer wrote no SGGX matrices")?;
    let frame = Frame { origin: coarse.origin(), voxel_size: coarse.voxel_size() };
    let voxels = coordinates.len() as u64;
    let held_out: Vec<(Segment, f32, VoxelClass)> = (0..count as u64)
        .into_par_iter()
        .map(|i| {
            let slot = (rng(SEED, 1, i).next_u64() % voxels) as u32;
            let mut r = rng(SEED, 2, i);
            let seg = anchored_segment(&frame, coordinates[slot as usize], &mut r);
            let t_ref = reference(&caster, &frame, &seg, 32, &mut r);
            (seg, t_ref, VoxelClass::of(matrices.map(|c| c.at(slot))))
        })
        .collect();
    println!("{name}: {count} held-out segments of {n}^3, mean |T - T_ref| by class of the anchor");
    println!("| grid | model | all | one_normal | mixed_normals | aggregate | grazed |");
    println!("|---|---|---:|---:|---:|---:|---:|");
    for grid in &grids {
        let problem = Problem::new(grid, &caster);
        for exponential in [true, false] {
            let report =
                problem.fit(&FitOptions { exponential, ..FitOptions::default() }, |_, _| {});
            let fitted = problem.fitted_grid(&report.params)?;
            let options = MarchOptions { exponential, ..MarchOptions::default() };
            let mut sum = [0.0f64; VoxelClass::COUNT];
            let mut segments = [0usize; VoxelClass::COUNT];
            let losses: Vec<(f64, VoxelClass)> = held_out
                .par_iter()
                .map(|(seg, t_ref, class)| {
                    (f64::from((transmittance(&fitted, seg, &options) - t_ref).abs()), *class)
                })
                .collect();
            for (loss, class) in &losses {
                sum[class.index()] += loss;
                segments[class.index()] += 1;
            }
            let all = sum.iter().sum::<f64>() / count.max(1) as f64;
            let cells: Vec<String> = (0..VoxelClass::COUNT)
                .map(|k| {
                    if segments[k] == 0 {
                        "-".to_string()
                    } else {
                        format!("{:.5} ({})", sum[k] / segments[k] as f64, segments[k])
                    }
                })
                .collect();
            let model = if exponential { "exp" } else { "nonexp" };
            let res = grid.resolution();
            println!("| {res}^3 | {model} | {all:.5} | {} |", cells.join(" | "));
        }
    }
    Ok(())
}
