//! The prefiltering pipeline as an embedder calls it, in memory and without files: a generated
//! triangle scene, its BVH, the surface voxelization, and fits of the Beer-Lambert and the
//! non-exponential model to the mesh's transmittance, each fitted grid ready to march or save.
//! It fails if a fit does not lower the held-out loss it starts from, or if the
//! non-exponential fit ends worse than the exponential one.
//!
//! ```text
//! cargo run --release -p nonexp-prefilter --example prefilter_scene [SCENE] [N]
//! ```
//! (defaults `city-building 16`: a second or two; `nonexp scene --help` lists the scenes).

use nonexp_prefilter::fit::{FitOptions, Model, Problem};
use nonexp_prefilter::mesh::RayCaster;
use nonexp_prefilter::voxelize::{self, VoxelizeOptions};
use nonexp_prefilter::{pipeline, scene};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("city-building", String::as_str);
    let n: u32 = args.get(2).map_or(Ok(16), |s| s.parse())?;

    let mesh = pipeline::mesh_of(&scene::generate(name, 1)?);
    let caster = RayCaster::new(&mesh)?;
    let placement = voxelize::placement(mesh.bounds(), n);
    let grid = voxelize::voxelize(&mesh, &caster, &placement, &VoxelizeOptions::default(), |_| {})?;
    println!(
        "{name}: {} triangles -> {} occupied voxels at {n}^3",
        mesh.triangles.len(),
        grid.occupied_voxels()
    );

    let options = FitOptions { epochs: 16, heldout_segments: 4096, ..FitOptions::default() };
    let problem = Problem::new(&grid, &caster);
    let mut held_out = Vec::new();
    for model in [Model::Exp, Model::Nonexp] {
        let report = problem.fit(&model.options(&options), |_, _| {});
        let fitted = problem.fitted_grid(&report.params)?;
        println!(
            "{:>6}: held-out L1 {:.5} (from {:.5}), {} voxels, {:.2} s",
            model.name(),
            report.heldout_l1,
            report.initial_heldout_l1,
            fitted.occupied_voxels(),
            report.wall_s
        );
        if report.heldout_l1 >= report.initial_heldout_l1 {
            return Err(format!("the {} fit did not lower its held-out loss", model.name()).into());
        }
        held_out.push(report.heldout_l1);
    }
    if held_out[1] > held_out[0] {
        return Err(format!(
            "the non-exponential fit ({:.5}) ends worse than the exponential one ({:.5})",
            held_out[1], held_out[0]
        )
        .into());
    }
    Ok(())
}
