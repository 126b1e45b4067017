//! `nonexp render SCENE -o OUT.exr`: volumetric path tracing of a grid, or the triangle
//! reference of a mesh, with Mitsuba 3's conventions.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::Args;
use nonexp_render::lights::{Lights, Sun};
use nonexp_render::medium::GridMedium;
use nonexp_render::mesh::MeshScene;
use nonexp_render::path::{render_reporting, PixelFilter, Rendered, Settings};
use nonexp_render::scene::Framing;
use nonexp_render::scene::Scene;
use nonexp_simd::camera::{Camera, CameraFlags};

use crate::error::UsageError;
use crate::grid_input::{self, parse_vec3};
use crate::image::parse_res;
use crate::progress::Progress;

pub const LONG_ABOUT: &str = "\
Render a grid (volumetric path tracing) or a triangle mesh (the reference) to a linear RGB \
OpenEXR image plus an sRGB PNG preview. The conventions are Mitsuba 3's, so an image can be \
checked against Mitsuba 3 and scenes moved between the two ('nonexp export --mitsuba' writes \
the matching Mitsuba scene):

Camera: pinhole, --eye --target --up, --fov the VERTICAL field of view in degrees (Mitsuba: \
fov_axis=\"y\"), --res WxH, --filter box (uniform over the pixel, the default) or gaussian \
(Mitsuba's: standard deviation 0.5 pixel, radius 2 pixels, the paper's image protocol). By default the camera \
looks along (-1.25, -0.8, 1.45) and stands just far enough back that the scene's whole \
bounding box is in view: a mesh's bounds, or the scene bounds a grid keeps ('nonexp voxelize' \
keeps the mesh's, 'nonexp fit' hands them on), so a mesh and its grids get one camera; a grid \
that keeps none is framed by its occupied voxels. The camera is printed as the flags that give \
it back, and written into the EXR header (the text attribute nonexpCamera), \
where 'nonexp compare' reads it.

Lights: --sun DX,DY,DZ is the direction the light TRAVELS (Mitsuba 'directional'), \
--sun-irradiance R,G,B the irradiance on a surface facing it, --env R,G,B the radiance of a \
constant environment (Mitsuba 'constant'). --no-sun turns the sun off.

Path length: --max-depth K as Mitsuba's max_depth: 1 shows emitters seen directly, 2 direct \
light only, -1 unbounded with Russian roulette after 5 bounces (rr_depth 5). The image depends \
only on --seed, not on the thread count.

Surfaces (SCENE ending in .obj with its .mtl, .gltf, .glb or .ply): two-sided Lambertian with \
each material's Kd (0.5 grey without one), its map_Kd or glTF base colour texture (bilinear, \
repeating, 8-bit images sRGB-decoded) or the PLY's vertex colours.

Volumes (any other SCENE: a nonexp grid, or a dense .npy/.vol sigma_t imported with gamma = 1): \
sigma_t per world unit, nearest neighbour by the exact DDA (or --march STEP: fixed steps of \
STEP voxel lengths, trilinear), the grid's RGB albedo (0.75 where the grid has none, \
Mitsuba's default), an index-matched boundary. The phase function is isotropic, or, where the \
grid carries SGGX matrices, the SGGX diffuse microflake phase function with the grid's \
direction-dependent extinction. The transmittance model is non-exponential (the grid's gamma) \
by default, --exp for Beer-Lambert: the integrator is the same, only transmittance and free \
flights change. After a scattering event the next ray starts one voxel (--scatter-offset) \
further on, so that multiple scattering does not leak through a surface: along the microflake \
normal it reflected about on SGGX grids (--offset-along normal, out of the surface the voxel \
stands for), along its own direction after isotropic scattering or with --offset-along \
direction.

Output: OUT.exr (channels R, G, B, 32-bit float) and OUT.png (clamped, sRGB), both written \
atomically; a progress bar with samples per second on stderr; --stats S.json the figures: \
samples, wall_s, samples_per_s, bytes_per_sample (bytes of non-empty voxel data read per path \
sample), voxel_steps_per_sample, brick_steps_per_sample, threads.

Exit status: 0 success; 2 bad arguments or a bad SCENE (the message names it); 1 if a file \
cannot be written.";

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// A grid (.nxg, .npy, .vol) or a triangle mesh (.obj with its .mtl, .gltf, .glb, .ply).
    #[arg(value_name = "SCENE", long_help = format!("A grid (.nxg, .npy, .vol) or a triangle mesh. {}", nonexp_prefilter::mesh::limits::SUMMARY))]
    pub scene: PathBuf,
    /// The EXR to write; the PNG preview goes next to it.
    #[arg(short, long, value_name = "OUT.exr")]
    pub output: PathBuf,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Beer-Lambert transmittance (gamma ignored).
    #[arg(long)]
    pub exp: bool,
    /// Fixed-step trilinear marching, STEP voxel lengths (default: exact DDA).
    #[arg(long, value_name = "STEP", value_parser = grid_input::parse_step)]
    pub march: Option<f32>,
    /// March shadow rays from the light back to the point (the model is not reciprocal).
    #[arg(long)]
    pub reverse_shadow_rays: bool,
    /// How far rays leaving a scattering event start from it, in voxel lengths (the paper's
    /// rule: 1; Mitsuba's volpath: 0).
    #[arg(long, value_name = "VOXELS", default_value_t = 1.0, value_parser = parse_offset)]
    pub scatter_offset: f64,
    /// Which way that offset goes after scattering on SGGX microflakes: 'normal' (along the
    /// flake normal the ray reflected about, out of the surface the voxel stands for) or
    /// 'direction' (along the new ray, the paper's rule, which lets a low sun's shadow ray be
    /// shadowed by the surface itself). Isotropic scattering always offsets along the ray.
    #[arg(long, value_name = "WAY", action = clap::ArgAction::Set, default_value = "normal", value_parser = PossibleValuesParser::new(["normal", "direction"]).map(|s| s == "direction"))]
    pub offset_along: bool,
    /// Write the render's figures as JSON.
    #[arg(long, value_name = "S.json")]
    pub stats: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Refuse runs estimated to need more memory than this (bytes, or K/M/G/T: 512M, 8G).
    #[arg(long, value_name = "SIZE", default_value = crate::memory::DEFAULT_LIMIT, value_parser = crate::memory::parse_size)]
    pub max_memory: u64,
}

/// `--filter`: box or gaussian.
pub fn filter_parser() -> impl TypedValueParser<Value = PixelFilter> {
    PossibleValuesParser::new(["box", "gaussian"]).map(|s| {
        if s == "gaussian" {
            PixelFilter::Gaussian
        } else {
            PixelFilter::Box
        }
    })
}

/// The image, camera, lights and path length: the flags 'nonexp render' and 'nonexp export
/// --mitsuba' share, so that both describe the same picture with the same defaults.
#[derive(Args, Debug)]
pub struct ViewArgs {
    /// Image size WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "320x240")]
    pub res: String,
    /// Samples per pixel.
    #[arg(long, value_name = "N", default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub spp: u32,
    /// Seed of every random number.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Longest path in segments (Mitsuba's max_depth); -1 unbounded.
    #[arg(long, value_name = "K", default_value_t = -1, allow_negative_numbers = true, value_parser = clap::value_parser!(i32).range(-1..=10_000))]
    pub max_depth: i32,
    /// Eye position (default: the whole scene in view).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<[f64; 3]>,
    /// Point looked at (default: the scene's centre).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true)]
    pub target: Option<[f64; 3]>,
    /// Up direction.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_vec3, allow_hyphen_values = true, default_value = "0,1,0")]
    pub up: [f64; 3],
    /// Vertical field of view, degrees.
    #[arg(long, value_name = "DEG", default_value_t = 24.0)]
    pub fov: f64,
    /// Pixel filter: box (uniform over the pixel) or gaussian (Mitsuba's, standard deviation
    /// 0.5 pixel, radius 2).
    #[arg(long, value_name = "FILTER", default_value = "box", value_parser = filter_parser())]
    pub filter: PixelFilter,
    /// Direction the sunlight travels.
    #[arg(long, value_name = "DX,DY,DZ", value_parser = parse_vec3, allow_hyphen_values = true, default_value = "-0.3,-1,0.8")]
    pub sun: [f64; 3],
    /// Irradiance on a surface facing the sun, linear RGB.
    #[arg(long, value_name = "R,G,B", value_parser = parse_rgb, allow_hyphen_values = true, default_value = "3,3,3")]
    pub sun_irradiance: [f32; 3],
    /// No sun; the environment alone.
    #[arg(long)]
    pub no_sun: bool,
    /// Radiance of the constant environment, linear RGB.
    #[arg(long, value_name = "R,G,B", value_parser = parse_rgb, allow_hyphen_values = true, default_value = "0.3,0.3,0.3")]
    pub env: [f32; 3],
}

fn parse_offset(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if (0.0..=16.0).contains(&v) => Ok(v),
        _ => Err(format!("{text:?}: expected a number of voxel lengths in [0, 16]")),
    }
}

fn parse_rgb(text: &str) -> Result<[f32; 3], String> {
    let v = parse_vec3(text)?;
    if v.iter().any(|&c| c < 0.0) {
        return Err(format!("{text:?}: colours must not be negative"));
    }
    Ok(v.map(|c| c as f32))
}

/// True for a SCENE read as a triangle mesh.
pub fn is_mesh(path: &Path) -> bool {
    nonexp_prefilter::mesh::is_mesh_path(path)
}

/// The camera flags of the view flags: `--up` and `--fov` always given (their defaults are the
/// command's), the length left to [`CameraFlags::resolve`] (a render has no `--length`).
fn camera_flags(args: &ViewArgs) -> CameraFlags {
    let (eye, target, up, vfov_degrees) = (args.eye, args.target, Some(args.up), Some(args.fov));
    CameraFlags { eye, target, up, vfov_degrees, length: None }
}

/// The camera of the flags, framing `bounds` where they leave it open.
pub fn camera(args: &ViewArgs, bounds: ([f64; 3], [f64; 3]), w: u32, h: u32) -> Result<Camera> {
    let camera = camera_flags(args).resolve(bounds.0, bounds.1, w, h);
    Ok(camera.map_err(|e| UsageError(format!("error: camera: {e}")))?)
}

/// The lights of the flags.
pub fn lights(args: &ViewArgs) -> Result<Lights> {
    let sun = Sun { direction: args.sun, irradiance: args.sun_irradiance };
    if !args.no_sun && sun.towards().is_none() {
        return Err(UsageError("error: --sun: the direction must not be zero".into()).into());
    }
    Ok(Lights { sun: (!args.no_sun).then_some(sun), environment: args.env })
}

/// The image size, samples, seed and path length of the flags.
pub fn settings(args: &ViewArgs) -> Result<Settings> {
    let (width, height) = parse_res(&args.res)?;
    let (spp, seed, max_depth) = (args.spp, args.seed, args.max_depth);
    let filter = args.filter;
    Ok(Settings { width, height, spp, seed, max_depth, filter, ..Settings::default() })
}

pub fn run(args: &RenderArgs) -> Result<()> {
    let settings = settings(&args.view)?;
    let (width, height) = (settings.width, settings.height);
    crate::image::check_exr_path(&args.output)?;
    let companions = nonexp_prefilter::mesh::companion_files(&args.scene);
    let mut inputs = vec![("SCENE", args.scene.as_path())];
    inputs.extend(companions.iter().map(|(role, p)| (role.as_str(), p.as_path())));
    let png = args.output.with_extension("png");
    let mut outputs = vec![("-o", args.output.as_path()), ("the PNG preview", png.as_path())];
    outputs.extend(args.stats.as_deref().map(|p| ("--stats", p)));
    crate::atomic::check_paths(&inputs, &outputs)?;
    if let Some(p) = &args.stats {
        crate::atomic::expect_extension("--stats", p, "json", "a JSON document")?;
    }
    let estimate = crate::memory::image_estimate(
        width,
        height,
        crate::memory::RENDER_BYTES_PER_PIXEL,
        &args.scene,
    );
    crate::memory::check(&format!("--res {}", args.view.res), estimate, args.max_memory)?;
    let lights = lights(&args.view)?;
    let pool = crate::transmittance_cmd::pool(args.threads)?;
    let go = |scene: &dyn Scene| -> Result<(Rendered, f64, Camera, Framing)> {
        let camera = camera(&args.view, scene.bounds(), width, height)?;
        let total = u64::from(width) * u64::from(height) * u64::from(settings.spp);
        let progress = Mutex::new(Progress::with_rate(total, "samples"));
        let report = |n: u64| {
            if let Ok(mut p) = progress.lock() {
                p.step(n, "samples");
            }
        };
        let start = Instant::now();
        let rendered = match &pool {
            Some(p) => p.install(|| render_reporting(scene, &lights, &camera, &settings, &report)),
            None => render_reporting(scene, &lights, &camera, &settings, &report),
        };
        let wall = start.elapsed().as_secs_f64();
        if let Ok(p) = progress.into_inner() {
            p.finish();
        }
        Ok((rendered, wall, camera, scene.framing()))
    };
    let ((rendered, wall, camera, framing), what) = if is_mesh(&args.scene) {
        let grid_only = [
            (args.exp, "--exp"),
            (args.march.is_some(), "--march"),
            (args.reverse_shadow_rays, "--reverse-shadow-rays"),
            (args.scatter_offset != 1.0, "--scatter-offset"),
            (args.offset_along, "--offset-along direction"),
        ];
        let ignored: Vec<&str> = grid_only.iter().filter(|(on, _)| *on).map(|(_, f)| *f).collect();
        if !ignored.is_empty() {
            let scene = args.scene.display();
            eprintln!(
                "warning: {scene}: {} apply to grids only; a mesh ignores them",
                ignored.join(", ")
            );
        }
        let mesh = nonexp_prefilter::mesh::Mesh::load(&args.scene)?;
        let what = format!("mesh, {} triangles", mesh.triangles.len());
        (go(&MeshScene::new(mesh)?)?, what)
    } else {
        let grid = grid_input::load(&args.scene, "SCENE")?;
        let mut medium =
            GridMedium::new(&grid).with_options(grid_input::options(args.march, args.exp));
        medium = medium.with_scatter_offset(args.scatter_offset);
        if args.offset_along {
            medium = medium.with_offset_along_direction();
        }
        if args.reverse_shadow_rays {
            medium = medium.with_shadow_rays_reversed();
        }
        let what = format!("grid {}", grid_input::describe(&grid));
        (go(&medium)?, what)
    };
    let threads =
        pool.as_ref().map_or_else(rayon::current_num_threads, |p| p.current_num_threads());
    let framed = camera_flags(&args.view).leaves_view_open().then_some(framing);
    let provenance = crate::image::provenance(&camera, framed, false);
    let written_png = crate::image::write_rgb(&args.output, &rendered.image, &provenance)?;
    let samples = rendered.samples as f64;
    let per = |v: u64| v as f64 / samples.max(1.0);
    let stats = serde_json::json!({
        "scene": args.scene.display().to_string(),
        "width": width, "height": height, "spp": settings.spp, "seed": settings.seed,
        "max_depth": settings.max_depth, "exponential": args.exp, "march_step": args.march,
        "samples": rendered.samples,
        "wall_s": wall,
        "samples_per_s": samples / wall.max(1e-9),
        "bytes_per_sample": rendered.bytes_per_sample(),
        "voxel_steps_per_sample": per(rendered.counts.voxel_steps),
        "brick_steps_per_sample": per(rendered.counts.brick_steps),
        "threads": threads,
        "mean": rendered.image.mean(),
    });
    if let Some(path) = &args.stats {
        let text = serde_json::to_string_pretty(&stats).context("encoding --stats")?;
        crate::atomic::write(path, format!("{text}\n").as_bytes())?;
    }
    say!("scene       {what}");
    say!("camera      {}", camera.flags(false));
    if let Some(f) = framed {
        say!("framing     {}", f.name());
    }
    let depth = match settings.max_depth {
        -1 => "unbounded (Russian roulette from 5)".to_string(),
        d => d.to_string(),
    };
    let (spp, seed) = (settings.spp, settings.seed);
    say!("image       {width}x{height}, {spp} spp, max depth {depth}, seed {seed}");
    say!(
        "time        {wall:.3} s on {}, {}",
        nonexp_measure::readable::plural_n(threads, "thread"),
        nonexp_measure::readable::rate_of(samples / wall.max(1e-9), "samples")
    );
    say!(
        "access      {:.1} bytes/sample, {:.1} voxel steps/sample",
        rendered.bytes_per_sample(),
        per(rendered.counts.voxel_steps)
    );
    let m = rendered.image.mean();
    say!("mean        {:.4} {:.4} {:.4}", m[0], m[1], m[2]);
    say!("wrote {}", args.output.display());
    say!("wrote {}", written_png.display());
    if let Some(path) = &args.stats {
        say!("wrote {}", path.display());
    }
    Ok(())
}
