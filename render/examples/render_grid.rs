//! What an embedding program does to get a picture of a grid: wrap it in a [`GridMedium`], pick
//! lights, a camera and [`Settings`], and call [`render_reporting`]. The image is linear RGB
//! radiance with Mitsuba 3's conventions (a `directional` sun, a `constant` environment,
//! `max_depth` path lengths), written as an OpenEXR file with an sRGB PNG preview beside it.
//!
//! `cargo run --release -p nonexp-render --example render_grid -- [GRID]`; without a GRID it
//! renders the procedural shell (a hollow sphere in the unit cube, 32^3 voxels). The image is
//! 64x48 at 16 samples per pixel, well under a second in a release build, written to
//! `render_grid.exr` (and `.png`) in the temporary directory; the example fails if any pixel is
//! NaN or infinite or if the whole image is black.

use std::sync::atomic::{AtomicU64, Ordering};

use nonexp_render::lights::Lights;
use nonexp_render::medium::GridMedium;
use nonexp_render::path::{render_reporting, Settings};
use nonexp_render::scene::Scene;
use nonexp_simd::camera::Camera;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let grid = match std::env::args_os().nth(1) {
        Some(p) => nonexp_grid::open(std::path::Path::new(&p))?,
        None => nonexp_grid::procedural::shell(32),
    };
    // The grid's own albedo channels (0.75, Mitsuba's default, where it has none), the exact
    // DDA and the non-exponential transmittance model.
    let medium = GridMedium::new(&grid);
    // `nonexp render`'s default lights: a sun from above, behind and to the right of the
    // default camera, and a grey environment.
    let lights = Lights::default();
    // Unbounded paths with Russian roulette from the fifth scattering event, box pixel filter.
    let settings = Settings { width: 64, height: 48, spp: 16, ..Settings::default() };
    // The default view direction, moved back until the box the grid frames (the scene bounds
    // it keeps, else its occupied voxels) is all in view, as `nonexp render` places it.
    let (lo, hi) = Scene::bounds(&medium);
    let camera = Camera::showing(lo, hi, settings.width, settings.height);

    let traced = AtomicU64::new(0);
    let rendered = render_reporting(&medium, &lights, &camera, &settings, &|n| {
        traced.fetch_add(n, Ordering::Relaxed);
    });
    let image = &rendered.image;
    println!(
        "{}^3 voxels, {} occupied; {}x{} pixels, {} samples ({} reported), camera {}",
        grid.resolution(),
        grid.occupied_voxels(),
        image.width,
        image.height,
        rendered.samples,
        traced.load(Ordering::Relaxed),
        camera.flags(false)
    );

    let bad = image.pixels.iter().flatten().filter(|c| !c.is_finite()).count();
    if bad > 0 {
        return Err(format!("{bad} channel values are NaN or infinite").into());
    }
    if image.pixels.iter().flatten().all(|&c| c <= 0.0) {
        return Err("the image is black".into());
    }

    let path = std::env::temp_dir().join("render_grid.exr");
    let png = image.save(&path)?;
    let mean = image.mean();
    println!("wrote {} (preview {})", path.display(), png.display());
    println!(
        "mean pixel value (linear RGB) {:.4} {:.4} {:.4}; {:.1} bytes of voxel data per sample",
        mean[0],
        mean[1],
        mean[2],
        rendered.bytes_per_sample()
    );
    Ok(())
}
