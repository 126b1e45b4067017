//! `nonexp export GRID [--mitsuba DIR] [--npy DIR]`: a grid as a Mitsuba 3 scene or as dense
//! NumPy arrays (`nonexp_render::mitsuba`, `nonexp_grid::dense`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use nonexp_grid::dense::npy;
use nonexp_render::lights::{self, Lights};
use nonexp_render::medium::GridMedium;
use nonexp_render::mitsuba::{self, GridScene};
use nonexp_render::path::Settings;
use nonexp_simd::camera::Camera;

use crate::error::UsageError;
use crate::{atomic, grid_input, render_cmd};

pub const LONG_ABOUT: &str = "\
Export a grid for other tools. At least one of --mitsuba and --npy; both may be given.

--mitsuba DIR writes a Mitsuba 3 scene of the grid: DIR/sigma_t.vol (1 channel), DIR/albedo.vol \
(3 channels, RGB: the grid's albedo, or 0.75 where it has none, as 'nonexp render' uses) and \
DIR/scene.xml. Render it with 'mitsuba DIR/scene.xml' or in Python with \
mi.set_variant('scalar_rgb'); mi.render(mi.load_file('DIR/scene.xml')). The conventions are \
those of 'nonexp render': the grid is a cube with a null BSDF (index-matched boundary) over the \
grid's box, filled with a heterogeneous medium whose sigma_t (per world unit) and albedo are \
gridvolumes with nearest-neighbour lookup, each to_world mapping the unit cube onto the box, \
isotropic phase; a perspective camera with fov_axis=\"y\" (--fov is the VERTICAL field of view; \
Mitsuba's default axis is x), a box pixel filter, the independent sampler with --spp samples; \
a directional sun (--sun is the direction the light travels, --sun-irradiance the irradiance on \
a surface facing it; irradiance 0,0,0 leaves the sun out) and a constant environment (--env \
radiance); the volpath integrator with --max-depth (Mitsuba's meaning: 1 = emitters seen \
directly, 2 = direct light, -1 = unbounded) and rr_depth 5. Mitsuba has only Beer-Lambert \
transmittance and isotropic extinction: a gamma other than 1 and SGGX channels are dropped, \
with a warning on stderr.

--npy DIR writes each channel of the grid as a dense float32 array of shape (n, n, n) indexed \
[z, y, x], 0 in empty voxels: DIR/sigma_t.npy, DIR/gamma.npy and one file per further channel \
(albedo_r.npy, albedo_g.npy, albedo_b.npy, sggx_xx.npy ...). 'nonexp import DIR/sigma_t.npy \
--gamma DIR/gamma.npy' reads them back (placed in the unit cube: .npy has no placement).

DIR is created if missing; every file is written atomically; a file that would overwrite GRID is \
refused. The camera's defaults frame the grid as 'nonexp render' does. Exit status: 0 success; 2 bad arguments or a bad GRID (message naming the file); 1 if a file \
cannot be written.";

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("what").required(true).multiple(true).args(["mitsuba", "npy"])))]
pub struct ExportArgs {
    /// The grid (nonexp grid file; .npy/.vol are imported on the fly with gamma = 1).
    #[arg(value_name = "GRID")]
    pub grid: PathBuf,
    /// Write a Mitsuba 3 scene (scene.xml, sigma_t.vol, albedo.vol) into DIR.
    #[arg(long, value_name = "DIR")]
    pub mitsuba: Option<PathBuf>,
    /// Write every channel as a dense .npy into DIR.
    #[arg(long, value_name = "DIR")]
    pub npy: Option<PathBuf>,
    /// Eye position x,y,z (default: frames the grid).
    #[arg(long, value_name = "X,Y,Z", value_parser = grid_input::parse_vec3)]
    pub eye: Option<[f64; 3]>,
    /// Point looked at (default: the grid's centre).
    #[arg(long, value_name = "X,Y,Z", value_parser = grid_input::parse_vec3)]
    pub target: Option<[f64; 3]>,
    /// Up direction (default 0,1,0).
    #[arg(long, value_name = "X,Y,Z", value_parser = grid_input::parse_vec3)]
    pub up: Option<[f64; 3]>,
    /// Vertical field of view, degrees (default 24).
    #[arg(long, value_name = "DEG")]
    pub fov: Option<f64>,
    /// Image size WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "200x200")]
    pub res: String,
    /// Samples per pixel.
    #[arg(long, value_name = "N", default_value_t = Settings::default().spp)]
    pub spp: u32,
    /// The sampler's seed.
    #[arg(long, value_name = "S", default_value_t = Settings::default().seed)]
    pub seed: u64,
    /// Direction the sun's light travels (default -0.5,-1,0.4).
    #[arg(long, value_name = "DX,DY,DZ", value_parser = grid_input::parse_vec3)]
    pub sun: Option<[f64; 3]>,
    /// The sun's irradiance, linear RGB (default 3,3,3).
    #[arg(long, value_name = "R,G,B", value_parser = grid_input::parse_vec3)]
    pub sun_irradiance: Option<[f64; 3]>,
    /// Constant environment radiance, linear RGB (default 0.3,0.3,0.3).
    #[arg(long, value_name = "R,G,B", value_parser = grid_input::parse_vec3)]
    pub env: Option<[f64; 3]>,
    /// Longest path in segments, Mitsuba's max_depth (-1: unbounded).
    #[arg(long, value_name = "K", default_value_t = Settings::default().max_depth, allow_negative_numbers = true)]
    pub max_depth: i32,
}

fn usage(message: String) -> anyhow::Error {
    UsageError(message).into()
}

fn scene(medium: &GridMedium<'_>, args: &ExportArgs) -> Result<GridScene> {
    let (width, height) = render_cmd::parse_res(&args.res)?;
    let (lo, hi) = medium.bounds();
    let mut camera = Camera::framing(lo, hi[0] - lo[0]);
    camera.eye = args.eye.unwrap_or(camera.eye);
    camera.target = args.target.unwrap_or(camera.target);
    camera.up = args.up.unwrap_or(camera.up);
    camera.vfov_degrees = args.fov.unwrap_or(camera.vfov_degrees);
    camera.validate().map_err(|e| usage(format!("error: camera: {e}")))?;
    let lights = Lights::new(
        args.sun.unwrap_or(lights::DEFAULT_SUN_DIRECTION),
        args.sun_irradiance.unwrap_or(lights::DEFAULT_SUN_IRRADIANCE.map(f64::from)),
        args.env.unwrap_or(lights::DEFAULT_ENVIRONMENT.map(f64::from)),
    )
    .map_err(|e| usage(format!("error: lights: {e}")))?;
    let (spp, seed, max_depth) = (args.spp.max(1), args.seed, args.max_depth);
    let settings = Settings { width, height, spp, seed, max_depth, ..Settings::default() };
    Ok(GridScene::new(medium, camera, lights, settings))
}

pub fn run(args: &ExportArgs) -> Result<()> {
    let grid = grid_input::load(&args.grid, "GRID")?;
    let medium = GridMedium::new(&grid);
    let scene = args.mitsuba.as_ref().map(|_| scene(&medium, args)).transpose()?;
    let mut outputs: Vec<(&str, PathBuf)> = Vec::new();
    if let Some(dir) = &args.mitsuba {
        outputs.extend(mitsuba::FILES.map(|f| ("--mitsuba", dir.join(f))));
    }
    if let Some(dir) = &args.npy {
        outputs.extend(
            grid.channel_kinds().into_iter().map(|k| ("--npy", dir.join(npy::channel_file(k)))),
        );
    }
    let roles: Vec<(&str, &Path)> = outputs.iter().map(|(f, p)| (*f, p.as_path())).collect();
    atomic::check_paths(&[("GRID", args.grid.as_path())], &roles)?;
    say!("grid   {}", grid_input::describe(&grid));
    let mut written = Vec::new();
    if let (Some(dir), Some(mut scene)) = (&args.mitsuba, scene) {
        scene.notes = mitsuba::unsupported(&grid);
        for note in &scene.notes {
            eprintln!("warning: {}: {note}", args.grid.display());
        }
        written.extend(mitsuba::save(dir, &medium, &scene).context("export --mitsuba")?);
    }
    if let Some(dir) = &args.npy {
        written.extend(npy::save_channels(&grid, dir).context("export --npy")?);
    }
    for path in written {
        say!("wrote  {}", path.display());
    }
    Ok(())
}
