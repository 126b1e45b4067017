//! Scratch: exp, nonexp and nonexp-split held-out L1 by class on one scene.
use nonexp_prefilter::fit::{FitOptions, Problem};
use nonexp_prefilter::mesh::RayCaster;
use nonexp_prefilter::{pipeline, scene, voxelize};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("city-building", String::as_str);
    let n: u32 = args.get(2).map_or(Ok(64), |s| s.parse())?;
    let epochs: u32 = args.get(3).map_or(Ok(256), |s| s.parse())?;
    let mesh = pipeline::mesh_of(&scene::generate(name, 1)?);
    let caster = RayCaster::new(&mesh)?;
    let placement = voxelize::placement(mesh.bounds(), n);
    let plain = voxelize::voxelize(&mesh, &caster, &placement, &Default::default(), |_| {})?;
    let opts = voxelize::VoxelizeOptions { split: true, ..Default::default() };
    let split = voxelize::voxelize(&mesh, &caster, &placement, &opts, |_| {})?;
    println!("{name} {n}: occupied {} split {}", plain.occupied_voxels(), split.splits().len());
    let fo = FitOptions { epochs, ..FitOptions::default() };
    for (label, grid, exponential) in
        [("exp", &plain, true), ("nonexp", &plain, false), ("split", &split, false)]
    {
        let problem = Problem::new(grid, &caster);
        let r = problem.fit(&FitOptions { exponential, ..fo.clone() }, |_, _| {});
        let by: Vec<String> =
            r.heldout_by_class.unwrap().iter().map(|c| format!("{:.5}", c.l1)).collect();
        println!(
            "{label}: heldout {:.5} initial {:.5} by class {:?} wall {:.1}s",
            r.heldout_l1, r.initial_heldout_l1, by, r.wall_s
        );
    }
    Ok(())
}
