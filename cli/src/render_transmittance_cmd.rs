//! `nonexp render-transmittance GRID --res WxH [camera flags] -o T.exr`: an image of the
//! transmittance through the grid along pinhole-camera rays, as a one-channel f32 EXR plus an
//! 8-bit PNG preview.

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use nonexp_render::medium::framed_box;
use nonexp_render::transmittance::{summary, transmittance_image};
use nonexp_simd::camera::{Camera, CameraError, CameraFlags};

use crate::error::UsageError;
use crate::grid_input;
use crate::image::{self, parse_res};
use crate::progress::Progress;

pub const LONG_ABOUT: &str = "\
Render the transmittance through a grid as seen by a pinhole camera: one ray segment per pixel \
from the eye through the pixel centre, of length --length (world units), row-major from the \
top-left pixel.

Camera defaults are those of 'nonexp render', so the two frame a grid alike: the camera looks \
along (-1.25, -0.8, 1.45) at the centre of the scene bounds the grid keeps (those of the mesh \
it was voxelized from), or of its occupied voxels when it keeps none, up (0, 1, 0), 24 degrees \
vertical field of view, just far enough back that the whole box is in view; segments run from \
the eye to |eye - target| + the box diagonal. A --target alone moves the eye with it. The \
camera is printed as the flags that give it back (the OpenVDB peer's camera is --eye \
1.75,1.3,-0.95 --target 0.5,0.5,0.5 --length 4 on a unit-cube grid). The camera also goes into the EXR header, \
as 'nonexp render' writes it.

Model flags as in 'nonexp transmittance': exact DDA of the nearest-neighbour field by default, \
--march STEP for fixed-step trilinear marching (STEP in voxel lengths), --exp for Beer-Lambert; \
grids with SGGX matrices get direction-dependent extinction.

Output: T.exr, an OpenEXR image with one 32-bit float channel 'Y' (the transmittance, 1 where a \
ray misses the grid), ZIP-compressed scanlines; and next to it T.png (same stem), an 8-bit \
grayscale preview with the sRGB transfer curve (T = 1 white, T = 0 black, NaN black). Both are \
written atomically (encoded in memory, then a temporary file renamed over the target). Rays are \
marched with the 8-lane packet marcher on all cores (--threads), a progress bar counts rows on \
stderr (shown after a second, on a terminal). Prints the resolution, the time and rays per \
second.

Exit status: 0 success; 2 bad arguments (--res not WxH with both in 1..=16384, -o not ending \
in .exr, a degenerate camera) or a bad GRID (message naming the file and the problem); 1 if a \
file cannot be written.";

#[derive(Args, Debug)]
pub struct RenderArgs {
    /// The grid (nonexp grid file; .npy/.vol are imported on the fly with gamma = 1).
    #[arg(value_name = "GRID")]
    pub grid: PathBuf,
    /// Image size in pixels, WIDTHxHEIGHT (each 1..=16384).
    #[arg(long, value_name = "WxH", default_value = "400x250")]
    pub res: String,
    /// The EXR file to write; the PNG preview goes next to it with the extension .png.
    #[arg(short, long, value_name = "T.exr")]
    pub output: PathBuf,
    /// Eye position x,y,z (world units; default: the whole scene in view, see above).
    #[arg(long, value_name = "X,Y,Z", value_parser = grid_input::parse_vec3, allow_hyphen_values = true)]
    pub eye: Option<[f64; 3]>,
    /// Point looked at, x,y,z (default: the centre of the scene bounds, see above).
    #[arg(long, value_name = "X,Y,Z", value_parser = grid_input::parse_vec3, allow_hyphen_values = true)]
    pub target: Option<[f64; 3]>,
    /// Up direction x,y,z (default 0,1,0).
    #[arg(long, value_name = "X,Y,Z", value_parser = grid_input::parse_vec3, allow_hyphen_values = true)]
    pub up: Option<[f64; 3]>,
    /// Vertical field of view in degrees (default 24), in (0, 180).
    #[arg(long, value_name = "DEG")]
    pub fov: Option<f64>,
    /// Ray segment length in world units (default: reaching past the far side of the box).
    #[arg(long, value_name = "L", value_parser = grid_input::parse_length)]
    pub length: Option<f64>,
    /// Fixed-step trilinear marching with steps of STEP voxel lengths (default: exact DDA).
    #[arg(long, value_name = "STEP", value_parser = grid_input::parse_step)]
    pub march: Option<f32>,
    /// Beer-Lambert (exponential) transmittance; gamma is ignored.
    #[arg(long)]
    pub exp: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
    /// Refuse runs estimated to need more memory than this (bytes, or K/M/G/T: 512M, 8G).
    #[arg(long, value_name = "SIZE", default_value = crate::memory::DEFAULT_LIMIT, value_parser = crate::memory::parse_size)]
    pub max_memory: u64,
}

fn usage(message: String) -> anyhow::Error {
    UsageError(message).into()
}

/// The camera flags as given, each one left out left to [`CameraFlags::resolve`].
fn camera_flags(args: &RenderArgs) -> CameraFlags {
    let (eye, target, up, vfov_degrees, length) =
        (args.eye, args.target, args.up, args.fov, args.length);
    CameraFlags { eye, target, up, vfov_degrees, length }
}

/// The camera flags with `nonexp render`'s defaults filled in, framing `[lo, hi]`.
pub fn camera_for(
    (lo, hi): ([f64; 3], [f64; 3]),
    args: &RenderArgs,
    width: u32,
    height: u32,
) -> Result<Camera> {
    camera_flags(args).resolve(lo, hi, width, height).map_err(|e| {
        usage(match e {
            CameraError::FieldOfView(v) => format!("error: --fov {v}: must be in (0, 180) degrees"),
            CameraError::Length(l) => format!("error: --length {l}: must be positive and finite"),
            CameraError::EyeAtTarget => "error: --eye and --target are the same point".to_string(),
            CameraError::Up => {
                "error: --up is zero or parallel to the viewing direction".to_string()
            }
        })
    })
}

pub fn run(args: &RenderArgs) -> Result<()> {
    let (width, height) = parse_res(&args.res)?;
    image::check_exr_path(&args.output)?;
    let preview = args.output.with_extension("png");
    crate::atomic::check_paths(
        &[("GRID", args.grid.as_path())],
        &[("-o", args.output.as_path()), ("-o (its PNG preview)", preview.as_path())],
    )?;
    let estimate = crate::memory::image_estimate(
        width,
        height,
        crate::memory::TRANSMITTANCE_BYTES_PER_PIXEL,
        &args.grid,
    );
    crate::memory::check(&format!("--res {}", args.res), estimate, args.max_memory)?;
    let grid = grid_input::load(&args.grid, "GRID")?;
    let (bounds, framing) = framed_box(&grid);
    let camera = camera_for(bounds, args, width, height)?;
    let framed = camera_flags(args).leaves_view_open().then_some(framing);
    let options = grid_input::options(args.march, args.exp);
    let pool = crate::transmittance_cmd::pool(args.threads)?;
    let threads = pool
        .as_ref()
        .map_or_else(rayon::current_num_threads, rayon::ThreadPool::current_num_threads);
    let progress = Mutex::new(Progress::new(u64::from(height), "rows"));
    let start = Instant::now();
    let rows_done = |rows: u32| {
        if let Ok(mut p) = progress.lock() {
            p.step(u64::from(rows), "rows");
        }
    };
    let render = || transmittance_image(&grid, &camera, width, height, &options, &rows_done);
    let pixels = match &pool {
        Some(p) => p.install(render),
        None => render(),
    };
    let elapsed = start.elapsed().as_secs_f64();
    if let Ok(p) = progress.into_inner() {
        p.finish();
    }
    let provenance = crate::image::provenance(&camera, framed, true);
    let (exr_path, png_path) =
        image::write_images(&args.output, width, height, &pixels, &provenance)?;
    let rays = f64::from(width) * f64::from(height);
    let (mean, min, below) = summary(&pixels);
    let model = match (args.march, args.exp) {
        (None, false) => "exact DDA, non-exponential".to_string(),
        (None, true) => "exact DDA, exponential".to_string(),
        (Some(s), false) => format!("fixed step {s} voxels (trilinear), non-exponential"),
        (Some(s), true) => format!("fixed step {s} voxels (trilinear), exponential"),
    };
    say!("grid        {}", grid_input::describe(&grid));
    say!("model       {model}");
    say!("camera      {}", camera.flags(true));
    if let Some(f) = framed {
        say!("framing     {}", f.name());
    }
    say!("resolution  {width}x{height} ({rays} rays)");
    say!(
        "time        {elapsed:.4} s on {}, {}",
        nonexp_measure::readable::plural_n(threads, "thread"),
        nonexp_measure::readable::rate_of(rays / elapsed.max(1e-9), "rays")
    );
    say!("T           mean {mean:.4}, min {min:.4}, {:.1}% of pixels below 1", 100.0 * below);
    say!("wrote {}", exr_path.display());
    say!("wrote {}", png_path.display());
    Ok(())
}
