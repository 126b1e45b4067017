//! The prefiltering pipeline through the crate's public API alone: scene, mesh, voxelization,
//! both fits, the fitted grid, and the errors a caller gets for bad input.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nonexp_grid::{ChannelData, ChannelKind};
use nonexp_prefilter::fit::{FitOptions, Problem};
use nonexp_prefilter::mesh::RayCaster;
use nonexp_prefilter::{pipeline, scene, voxelize, Error};

fn small(exponential: bool) -> FitOptions {
    FitOptions {
        exponential,
        epochs: 6,
        batch: 2000,
        heldout_segments: 2048,
        heldout_rays: 16,
        ..FitOptions::default()
    }
}

#[test]
fn both_fits_lower_the_held_out_loss_and_keep_the_voxels() {
    let mesh = pipeline::mesh_of(&scene::generate("checkerboards", 1).unwrap());
    let caster = RayCaster::new(&mesh).unwrap();
    let placement = voxelize::placement(mesh.bounds(), 12);
    let grid = voxelize::voxelize(&mesh, &caster, &placement, &Default::default(), |_| {}).unwrap();
    assert!(grid.occupied_voxels() > 100, "{} voxels", grid.occupied_voxels());
    assert!(grid.sggx().is_some(), "the voxelizer stores SGGX matrices by default");
    let problem = Problem::new(&grid, &caster);
    for exponential in [true, false] {
        let mut steps = 0;
        let report = problem.fit(&small(exponential), |_, loss| {
            assert!(loss.is_finite() && loss >= 0.0);
            steps += 1;
        });
        assert_eq!(steps, report.records.len());
        assert!(
            report.heldout_l1 < 0.9 * report.initial_heldout_l1,
            "exp {exponential}: held-out {} from {}",
            report.heldout_l1,
            report.initial_heldout_l1
        );
        let fitted = problem.fitted_grid(&report.params).unwrap();
        assert_eq!(fitted.occupied_voxels(), grid.occupied_voxels());
        assert_eq!(fitted.occupied_coordinates(), grid.occupied_coordinates());
        assert_eq!((fitted.origin(), fitted.voxel_size()), (grid.origin(), grid.voxel_size()));
        let albedo = |g: &nonexp_grid::SparseGrid| {
            g.extra_channels()
                .iter()
                .find(|(k, _)| *k == ChannelKind::AlbedoR)
                .map(|(_, c)| c.clone())
        };
        assert_eq!(albedo(&fitted), albedo(&grid), "albedo is kept");
        if exponential {
            assert_eq!(
                fitted.gamma(),
                &ChannelData::Constant(1.0),
                "exp keeps gamma at 1, stored once"
            );
        } else {
            let q = report.gamma_quartiles();
            assert_eq!(q.len(), 5);
            assert!(q.windows(2).all(|w| w[0] <= w[1]) && q[0] >= 0.0 && q[4] <= 1.0, "{q:?}");
            assert!(q[0] < 1.0, "some voxel left exponential mode: {q:?}");
        }
    }
}

#[test]
fn fits_do_not_depend_on_the_thread_count() {
    let mesh = pipeline::mesh_of(&scene::generate("plane", 1).unwrap());
    let caster = RayCaster::new(&mesh).unwrap();
    let grid = voxelize::voxelize(
        &mesh,
        &caster,
        &voxelize::placement(mesh.bounds(), 10),
        &Default::default(),
        |_| {},
    )
    .unwrap();
    let problem = Problem::new(&grid, &caster);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| problem.fit(&small(false), |_, _| {}))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.params.log_depth, two.params.log_depth);
    assert_eq!(one.params.gamma, two.params.gamma);
    assert_eq!(one.heldout_l1.to_bits(), two.heldout_l1.to_bits());
}

/// The split of the held-out loss by voxel class covers every segment once: the classes' means,
/// weighted by their segments, give the overall mean; a plane is one normal throughout (but where it
/// only grazes a voxel), a building has edges; a grid without normal statistics has no split.
#[test]
fn the_held_out_loss_splits_by_voxel_class() {
    use nonexp_prefilter::voxel_class::VoxelClass;
    let fit = |name: &str, n: u32, sggx: bool| {
        let mesh = pipeline::mesh_of(&scene::generate(name, 1).unwrap());
        let caster = RayCaster::new(&mesh).unwrap();
        let placement = voxelize::placement(mesh.bounds(), n);
        let options = voxelize::VoxelizeOptions { sggx, ..Default::default() };
        let grid = voxelize::voxelize(&mesh, &caster, &placement, &options, |_| {}).unwrap();
        let report = Problem::new(&grid, &caster).fit(&small(false), |_, _| {});
        (grid.occupied_voxels() as usize, report)
    };
    let (voxels, plane) = fit("plane", 12, true);
    let classes = plane.heldout_by_class.expect("SGGX grids have classes");
    let grazed = classes[VoxelClass::Grazed.index()].voxels;
    assert_eq!(classes[VoxelClass::OneNormal.index()].voxels + grazed, voxels, "{classes:?}");
    assert!(grazed < voxels / 3, "{classes:?}");
    let (voxels, building) = fit("city-building", 16, true);
    let classes = building.heldout_by_class.unwrap();
    assert_eq!(classes.iter().map(|c| c.voxels).sum::<usize>(), voxels);
    assert_eq!(classes.iter().map(|c| c.segments).sum::<usize>(), small(false).heldout_segments);
    for class in [VoxelClass::OneNormal, VoxelClass::MixedNormals] {
        assert!(classes[class.index()].segments > 100, "{class:?}: {classes:?}");
    }
    let weighted = |l1: fn(&nonexp_prefilter::fit::ClassLoss) -> f64| {
        classes.iter().filter(|c| c.segments > 0).map(|c| l1(c) * c.segments as f64).sum::<f64>()
            / small(false).heldout_segments as f64
    };
    assert!((weighted(|c| c.l1) - building.heldout_l1).abs() < 1e-12, "{classes:?}");
    assert!((weighted(|c| c.initial_l1) - building.initial_heldout_l1).abs() < 1e-12);
    let (_, isotropic) = fit("city-building", 16, false);
    assert!(isotropic.heldout_by_class.is_none());
}

/// The held-out loss a snapped fit reports is the loss of the grid it writes: evaluated again
/// from the grid read back from its file, as a caller holding only the file would.
#[test]
fn snapped_fits_report_the_loss_of_the_written_grid() {
    let mesh = pipeline::mesh_of(&scene::generate("city-building", 1).unwrap());
    let caster = RayCaster::new(&mesh).unwrap();
    let placement = voxelize::placement(mesh.bounds(), 12);
    let grid = voxelize::voxelize(&mesh, &caster, &placement, &Default::default(), |_| {}).unwrap();
    let problem = Problem::new(&grid, &caster);
    let unsnapped = problem.fit(&small(false), |_, _| {});
    assert_eq!(unsnapped.snapped_voxels, 0);
    assert_eq!(unsnapped.heldout_l1.to_bits(), unsnapped.heldout_l1_before_snap.to_bits());
    let mixed = unsnapped.params.gamma.iter().filter(|&&g| g > 0.0 && g < 1.0).count();
    assert!(mixed > 0, "the fit left some mode between the pure ones");
    for eps in [0.0, 0.5] {
        let report = problem.fit(&FitOptions { snap_modes: Some(eps), ..small(false) }, |_, _| {});
        assert_eq!(report.heldout_l1_before_snap.to_bits(), unsnapped.heldout_l1.to_bits());
        if eps == 0.0 {
            assert_eq!(report.snapped_voxels, 0);
            assert_eq!(report.params.gamma, unsnapped.params.gamma);
            assert_eq!(report.heldout_l1.to_bits(), unsnapped.heldout_l1.to_bits());
        } else {
            assert_eq!(report.snapped_voxels, mixed);
            assert!(report.params.gamma.iter().all(|&g| g == 0.0 || g == 1.0));
        }
        let mut bytes = Vec::new();
        nonexp_grid::format::write_grid(&problem.fitted_grid(&report.params).unwrap(), &mut bytes)
            .unwrap();
        let written = nonexp_grid::format::decode(&bytes).unwrap();
        let again = Problem::new(&written, &caster);
        let loss = again.heldout_loss(&again.grid_params(), &small(false));
        // The file holds sigma_t in f32: the loss moves by far less than snapping moves it.
        assert!(
            (loss - report.heldout_l1).abs() < 1e-6,
            "eps {eps}: {loss} vs {}",
            report.heldout_l1
        );
    }
}

#[test]
fn bad_input_is_an_input_error_that_names_it() {
    match scene::generate("no-such-scene", 1) {
        Err(Error::Input(message)) => assert!(
            message.contains("no-such-scene") && message.contains("city-building"),
            "{message}"
        ),
        other => panic!("expected an input error, got {:?}", other.map(|s| s.triangle_count())),
    }
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.obj");
    match nonexp_prefilter::mesh::Mesh::load(&missing) {
        Err(Error::Input(message)) => assert!(message.contains("missing.obj"), "{message}"),
        other => panic!("expected an input error, got {:?}", other.map(|m| m.triangles.len())),
    }
    let empty = nonexp_prefilter::mesh::Mesh::default();
    assert!(RayCaster::new(&empty).is_err(), "no BVH over an empty mesh");
}

/// `voxelize` with `split` cuts mixed-normal voxels only, each part with one face's normals,
/// and the split model's fit lowers the held-out loss below the unsplit nonexp fit's on a scene
/// of box edges; its fitted grid keeps the splits and survives the file format.
#[test]
fn split_voxels_cut_mixed_normal_voxels_and_fit_their_parts() {
    use nonexp_prefilter::voxel_class::VoxelClass;
    let mesh = pipeline::mesh_of(&scene::generate("city-building", 1).unwrap());
    let caster = RayCaster::new(&mesh).unwrap();
    let placement = voxelize::placement(mesh.bounds(), 24);
    let whole =
        voxelize::voxelize(&mesh, &caster, &placement, &Default::default(), |_| {}).unwrap();
    let options = voxelize::VoxelizeOptions { split: true, ..Default::default() };
    let split = voxelize::voxelize(&mesh, &caster, &placement, &options, |_| {}).unwrap();
    assert_eq!(split.occupied_coordinates(), whole.occupied_coordinates());
    let occupied = split.occupied_voxels();
    let k = split.splits().len();
    let matrix = |g: &nonexp_grid::SparseGrid, slot: u32| g.sggx().unwrap().map(|c| c.at(slot));
    let mixed = (0..occupied)
        .filter(|&s| VoxelClass::of(matrix(&whole, s)) == VoxelClass::MixedNormals)
        .count() as u32;
    assert!(k > mixed / 3 && k <= mixed, "{k} split of {mixed} mixed-normal voxels");
    assert_eq!(split.payload_slots(), occupied + k);
    let mut one_normal_parts = 0;
    for (index, slot, _) in split.splits().iter() {
        assert_eq!(VoxelClass::of(matrix(&whole, slot)), VoxelClass::MixedNormals);
        for part in [slot, occupied + index] {
            let m = matrix(&split, part);
            assert!((m[0] + m[1] + m[2] - 1.0).abs() < 1e-5, "trace of part {part}: {m:?}");
            if VoxelClass::of(m) == VoxelClass::OneNormal {
                one_normal_parts += 1;
            }
        }
    }
    assert!(one_normal_parts > k, "{one_normal_parts} of {} parts hold one normal", 2 * k);
    // Unsplit voxels keep the whole-voxel estimate.
    for slot in (0..occupied).filter(|&s| split.splits().of(s, occupied).is_none()) {
        assert_eq!(split.sigma_t().at(slot), whole.sigma_t().at(slot));
        assert_eq!(matrix(&split, slot), matrix(&whole, slot));
    }
    let fit_options = FitOptions { epochs: 24, ..small(false) };
    let plain = Problem::new(&whole, &caster).fit(&fit_options, |_, _| {});
    let problem = Problem::new(&split, &caster);
    let report = problem.fit(&fit_options, |_, _| {});
    assert!(
        report.heldout_l1 < 0.97 * plain.heldout_l1,
        "split {} against nonexp {}",
        report.heldout_l1,
        plain.heldout_l1
    );
    let fitted = problem.fitted_grid(&report.params).unwrap();
    assert_eq!(fitted.splits(), split.splits());
    let mut bytes = Vec::new();
    nonexp_grid::format::write_grid(&fitted, &mut bytes).unwrap();
    let back = nonexp_grid::format::decode(&bytes).unwrap();
    assert_eq!(back, fitted);
    let again = Problem::new(&back, &caster)
        .heldout_loss(&Problem::new(&back, &caster).grid_params(), &fit_options);
    assert!((again - report.heldout_l1).abs() < 2e-4, "{again} vs {}", report.heldout_l1);
}
