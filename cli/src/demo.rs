//! `nonexp demo`: everything a person should look at first, written into one directory.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;

use crate::atomic;
use crate::chart::inverse::{self, fmt_ulp};
use crate::chart::MeasureArgs;
use crate::error::UsageError;
use nonexp_measure::inverse as measure;

use crate::progress::Progress;
use nonexp_prefilter::fit::Model;

pub const LONG_ABOUT: &str = "\
Write every demo artefact into one directory (created if missing; files are replaced atomically):

  inverse.png   chart of the f32 inverse: accuracy vs cost, stability maps (see 'nonexp chart inverse --help')
  inverse.csv   the numbers of panel A: method,ns_per_eval,max_ulp,median_ulp,nonfinite_fraction
  accuracy.md   table of ours vs Newton-1..8 vs the literal closed form, in f32
  accuracy.csv  the same table: method,ns_per_eval,max_ulp,median_ulp,nonfinite_fraction,max_roundtrip_error
  shell128.nxg  the embedded grid fixtures::shell(128) (hollow sphere, sigma_t = 20, gamma varying over the surface) as a grid file, for 'nonexp transmittance' and 'nonexp render-transmittance'
  transmittance.exr / .png       its transmittance, 400x250 default camera, exact DDA, non-exponential (one f32 channel Y; 8-bit sRGB preview)
  transmittance_exp.exr / .png   the same with Beer-Lambert (exponential)
  scene.obj / scene.mtl          the prefiltering demo's procedural scene (--scene, seed 1)
  sceneN.nxg                     its surface voxelization at --prefilter-res (initial sigma_t, gamma = 1, albedo)
  fitted_exp.nxg, fitted_nonexp.nxg   the grid fitted with each model ('nonexp fit', --prefilter-epochs)
  loss_exp.csv, loss_nonexp.csv  batch L1 per Adam step; summary_exp.json, summary_nonexp.json the fit summaries
  loss.png                       both loss curves in one chart; prefilter.md the size/loss/time table; prefilter.json both summaries
  render_mesh.exr, render_exp.exr, render_nonexp.exr (+ .png)   the mesh and both fits path-traced ('nonexp render' conventions, 160x160, 16 spp, one camera)
  render_montage.png             the three side by side with their differences to the mesh and MSEs

Accuracy: error of tau in ulp of f32 against the f64 inverse of the same f32 inputs (max, \
median), the fraction of NaN/inf results, and the largest round-trip error |f(tau) - y| \
(absolute, f evaluated in f64 at the f32 tau, over finite results). Cost: ns per evaluation, \
median of R timed runs in this process on one core. Prints a summary and the paths written. \
Takes about ten seconds in a release build (most of it the two fits). Exit status 0 on success, 2 on bad arguments, 1 if a \
file cannot be written.";

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Directory to write into.
    #[arg(short, long, value_name = "DIR", default_value = "out/demo")]
    pub output: PathBuf,
    #[command(flatten)]
    pub measure: MeasureArgs,
    /// Scene of the prefiltering demo (see 'nonexp scene --help').
    #[arg(long, default_value = "city-building")]
    pub scene: String,
    /// Grid resolution of the prefiltering demo (4..=256).
    #[arg(long, value_name = "N", default_value_t = 32, value_parser = clap::value_parser!(u32).range(4..=256))]
    pub prefilter_res: u32,
    /// Epochs of each of its fits (0..=1000000).
    #[arg(long, value_name = "E", default_value_t = 128, value_parser = clap::value_parser!(u32).range(0..=i64::from(crate::fit_cmd::MAX_EPOCHS)))]
    pub prefilter_epochs: u32,
}

fn check_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(UsageError(format!(
            "error: --output {}: exists and is not a directory",
            dir.display()
        ))
        .into());
    }
    Ok(())
}

pub fn run(args: &DemoArgs) -> Result<()> {
    let dir = &args.output;
    check_dir(dir)?;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating directory {}", dir.display()))?;
    let options = args.measure.options();
    let mut progress = Progress::new(options.steps(), "inputs");
    let m = measure::measure(options, |n, phase| progress.step(n, phase));
    progress.finish();
    let (png, csv) = inverse::write(&m, &dir.join("inverse.png"))?;
    let md_path = dir.join("accuracy.md");
    let acc_csv_path = dir.join("accuracy.csv");
    atomic::write(&md_path, inverse::accuracy_md(&m).as_bytes())?;
    atomic::write(&acc_csv_path, inverse::panel_a_csv(&m.stats).as_bytes())?;

    say!(
        "Inverse kernel tau = f^-1(y, gamma) in f32, {} inputs, errors vs the f64 inverse:",
        m.n_inputs
    );
    say!(
        "{:<12} {:>9} {:>10} {:>10} {:>11} {:>12}",
        "method",
        "ns/eval",
        "max ulp",
        "median",
        "non-finite",
        "round trip"
    );
    for st in &m.stats {
        say!(
            "{:<12} {:>9.2} {:>10} {:>10} {:>10.2}% {:>12.2e}",
            st.method.label(),
            st.ns_per_eval,
            fmt_ulp(st.max_ulp),
            fmt_ulp(st.median_ulp),
            100.0 * st.nonfinite_fraction,
            st.max_roundtrip
        );
    }
    say!("measured in {:.1} s", m.elapsed.as_secs_f64());
    atomic::commit()?;
    for p in [&png, &csv, &md_path, &acc_csv_path] {
        say!("wrote {}", p.display());
    }
    render_shell(dir)?;
    prefilter(args)
}

/// Scene -> voxelize -> fit (exp and nonexp) through the same code as the subcommands, then
/// the loss chart of both fits and a summary.
fn prefilter(args: &DemoArgs) -> Result<()> {
    use crate::chart::convergence::{self, SceneResult};
    use crate::fit_cmd::{self, FitJob};
    use nonexp_prefilter::fit::FitOptions;
    use nonexp_prefilter::voxelize::VoxelizeOptions;
    let dir = &args.output;
    let n = args.prefilter_res;
    say!(
        "\nPrefiltering {} at {n}^3: scene -> voxelize -> fit exp and nonexp ({} epochs each)",
        args.scene,
        args.prefilter_epochs
    );
    let mesh = dir.join("scene.obj");
    crate::scene_cmd::write_scene(&args.scene, 1, &mesh)?;
    // Each step reads what the one before wrote.
    atomic::commit()?;
    let grid = dir.join(format!("scene{n}.nxg"));
    let start = std::time::Instant::now();
    crate::voxelize_cmd::voxelize_file(
        &mesh,
        n,
        &grid,
        &VoxelizeOptions::default(),
        nonexp_grid::Storage::F32,
    )?;
    atomic::commit()?;
    let voxelize_s = start.elapsed().as_secs_f64();
    let mut fits = Vec::new();
    let mut summaries = serde_json::Map::new();
    let mut memory = None;
    let mut file_bytes = 0;
    for (exponential, name) in [(true, "exp"), (false, "nonexp")] {
        let fit_args = FitJob {
            grid: grid.clone(),
            mesh: mesh.clone(),
            output: dir.join(format!("fitted_{name}.nxg")),
            log: Some(dir.join(format!("loss_{name}.csv"))),
            summary: Some(dir.join(format!("summary_{name}.json"))),
            options: FitOptions {
                exponential,
                epochs: args.prefilter_epochs,
                ..FitOptions::default()
            },
            isotropic: false,
            storage: nonexp_grid::Storage::F32,
            model: if exponential { fit_cmd::Model::Exp } else { fit_cmd::Model::Nonexp },
            appearance: true,
        };
        let (input, report, fitted) = fit_cmd::fit_files(&fit_args, false)?;
        fit_cmd::write_outputs(&fit_args, &input, &report, &fitted)?;
        atomic::commit()?;
        say!(
            "{name:<7} held-out L1 {:.5} (from {:.5}), train {:.5}, {:.1} s -> {}",
            report.heldout_l1,
            report.initial_heldout_l1,
            report.train_l1,
            report.wall_s,
            fit_args.output.display()
        );
        summaries.insert(name.to_string(), fit_cmd::summary_json(&fit_args, &input, &report));
        memory = Some(input.memory());
        file_bytes = nonexp_grid::format::encoded_len(&input);
        let model = if exponential { Model::Exp } else { Model::Nonexp };
        fits.push((model, report));
    }
    let Some(memory) = memory else { return Ok(()) };
    let case = nonexp_prefilter::pipeline::Case {
        resolution: n,
        memory,
        file_bytes,
        voxelize_s,
        split: None,
        fits,
    };
    let results = [SceneResult { name: args.scene.clone(), cases: vec![case] }];
    let png = dir.join("loss.png");
    atomic::write(&png, &convergence::render_png(&results, n, args.prefilter_epochs)?)?;
    let summary = dir.join("prefilter.json");
    let json = serde_json::to_string_pretty(&serde_json::Value::Object(summaries))?;
    atomic::write(&summary, format!("{json}\n").as_bytes())?;
    let table = dir.join("prefilter.md");
    atomic::write(
        &table,
        convergence::table_md(&results, args.prefilter_epochs, start.elapsed().as_secs_f64())
            .as_bytes(),
    )?;
    atomic::commit()?;
    for p in [&png, &summary, &table] {
        say!("wrote {}", p.display());
    }
    render_fits(dir, &mesh)
}

/// The mesh and both fits path-traced with one camera and the default lights, side by side.
fn render_fits(dir: &Path, mesh_path: &Path) -> Result<()> {
    use nonexp_measure::render_eval::{camera_for, march_options};
    use nonexp_render::{lights::Lights, medium::GridMedium, mesh::MeshScene, path};
    let (w, h, spp) = (160, 160, 16);
    let settings = path::Settings { width: w, height: h, spp, ..path::Settings::default() };
    let mesh = nonexp_prefilter::mesh::Mesh::load(mesh_path)?;
    let camera = camera_for(&mesh, &settings);
    let mesh = MeshScene::new(mesh)?;
    say!("\nPath-traced, {w}x{h}, {spp} spp, default lights, one camera framing the mesh:");
    let mut images = Vec::new();
    let start = std::time::Instant::now();
    images.push(("mesh", path::render(&mesh, &Lights::default(), &camera, &settings)));
    for (name, exponential) in [("exp", true), ("nonexp", false)] {
        let grid = crate::grid_input::load(&dir.join(format!("fitted_{name}.nxg")), "fit")?;
        let medium = GridMedium::new(&grid).with_options(march_options(exponential));
        images.push((name, path::render(&medium, &Lights::default(), &camera, &settings)));
    }
    for (name, r) in &images {
        let exr = dir.join(format!("render_{name}.exr"));
        let provenance = crate::image::provenance(&camera, None, false);
        crate::image::write_rgb(&exr, &r.image, &provenance)?;
        atomic::commit()?;
        say!("wrote {} (and .png)", exr.display());
    }
    let entries: Vec<(&str, &nonexp_render::image::Image)> =
        images.iter().map(|(n, r)| (*n, &r.image)).collect();
    let montage = dir.join("render_montage.png");
    let report = crate::chart::montage::montage(&entries, &montage)?;
    for ((name, r), d) in images.iter().skip(1).zip(&report.differences) {
        say!(
            "{name:<7} MSE vs mesh {:.3e} (x100: {:.4}), {:.1} bytes/sample",
            d.mse,
            100.0 * d.mse,
            r.bytes_per_sample()
        );
    }
    atomic::commit()?;
    say!("rendered in {:.1} s", start.elapsed().as_secs_f64());
    say!("wrote {}", montage.display());
    Ok(())
}

/// The transmittance images of the embedded shell, non-exponential and exponential.
fn render_shell(dir: &Path) -> Result<()> {
    use nonexp_grid::fixtures::shell;
    use nonexp_simd::camera::Camera;
    use nonexp_simd::march::MarchOptions;
    let (w, h) = (400, 250);
    let grid = shell(128);
    let grid_path = dir.join("shell128.nxg");
    nonexp_grid::format::save(&grid, &grid_path)
        .with_context(|| format!("writing {}", grid_path.display()))?;
    say!(
        "\nTransmittance of shell(128) ({} occupied voxels), {w}x{h} default camera, exact DDA:",
        grid.occupied_voxels()
    );
    let camera = Camera::default();
    for (name, options) in [
        ("transmittance", MarchOptions::exact()),
        ("transmittance_exp", MarchOptions::exact().exponential()),
    ] {
        let start = std::time::Instant::now();
        let pixels = nonexp_render::transmittance::transmittance_image(
            &grid,
            &camera,
            w,
            h,
            &options,
            &|_| {},
        );
        let secs = start.elapsed().as_secs_f64();
        let provenance = crate::image::provenance(&camera, None, true);
        let exr = dir.join(format!("{name}.exr"));
        let (exr, png) = crate::image::write_images(&exr, w, h, &pixels, &provenance)?;
        let (mean, min, below) = nonexp_render::transmittance::summary(&pixels);
        say!(
            "{:<18} {}, mean T {mean:.4}, min T {min:.4}, {:.1}% of pixels below 1",
            if options.exponential { "exponential" } else { "non-exponential" },
            nonexp_measure::readable::rate_of(f64::from(w * h) / secs.max(1e-9), "rays"),
            100.0 * below
        );
        atomic::commit()?;
        say!("wrote {}", exr.display());
        say!("wrote {}", png.display());
    }
    say!("wrote {}", grid_path.display());
    Ok(())
}
