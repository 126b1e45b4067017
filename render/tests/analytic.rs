//! The renderer against closed forms: a white furnace returns the environment, an absorbing
//! slab transmits exactly the model's `f(sigma d, gamma)`, Mitsuba's path lengths, and images
//! that depend on the seed alone.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use nonexp_core::kernel::transmittance as kernel;
use nonexp_grid::{GridBuilder, SparseGrid};
use nonexp_render::lights::Lights;
use nonexp_render::medium::GridMedium;
use nonexp_render::path::{render, Rendered, Settings};
use nonexp_simd::camera::Camera;
use nonexp_simd::march::MarchOptions;

/// A grid filling the unit cube with one extinction and mode.
fn filled(n: u32, sigma: f32, gamma: f32) -> SparseGrid {
    let count = (n * n * n) as usize;
    SparseGrid::from_dense(n, &vec![sigma; count], Some(&vec![gamma; count])).unwrap()
}

/// A slab: the voxel layer `k` of an `n^3` grid in the unit cube (thickness `1/n`).
fn slab(n: u32, k: u32, sigma: f32, gamma: f32) -> SparseGrid {
    let mut b = GridBuilder::new(n).unwrap();
    for j in 0..n {
        for i in 0..n {
            b.insert(i, j, k, sigma, gamma);
        }
    }
    b.build()
}

/// Looking straight down -z at the centre of the unit cube from far away with a narrow field
/// of view: every ray crosses the slab within 1e-5 of perpendicular, far from its edges.
fn overhead() -> Camera {
    Camera {
        eye: [0.5, 0.5, 60.0],
        target: [0.5, 0.5, 0.5],
        up: [0.0, 1.0, 0.0],
        vfov_degrees: 0.4,
        length: 100.0,
    }
}

/// Mean of the first channel over the image, and its standard error from the pixels' spread.
fn mean_and_error(r: &Rendered) -> (f64, f64) {
    let v: Vec<f64> = r.image.pixels.iter().map(|p| f64::from(p[0])).collect();
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[test]
fn a_white_furnace_returns_the_environment() {
    let lights = Lights { sun: None, environment: [0.5, 0.5, 0.5] };
    let camera = Camera::framing([0.0; 3], 1.0);
    for (gamma, exponential) in [(1.0, true), (0.5, false), (0.0, false), (1.0, false)] {
        let grid = filled(8, 6.0, gamma);
        let options =
            if exponential { MarchOptions::exact().exponential() } else { MarchOptions::exact() };
        let medium = GridMedium::new(&grid).with_albedo([1.0; 3]).with_options(options);
        let settings = Settings { width: 24, height: 24, spp: 24, seed: 7, ..Settings::default() };
        let r = render(&medium, &lights, &camera, &settings);
        let (mean, err) = mean_and_error(&r);
        assert!(err > 0.0 && err < 0.01, "gamma {gamma}: standard error {err}");
        assert!(
            (mean - 0.5).abs() < 4.0 * err + 1e-3,
            "gamma {gamma} exp {exponential}: mean {mean} +- {err}, expected 0.5"
        );
        // One sigma and one mode for the whole grid: stored once, so no payload is read.
        assert!(
            r.counts.voxel_steps > 0 && r.counts.payload_bytes == 0 && r.samples == 24 * 24 * 24
        );
    }
}

#[test]
fn an_absorbing_slab_transmits_the_closed_form() {
    let lights = Lights { sun: None, environment: [1.0; 3] };
    let (n, sigma) = (8u32, 9.0f32);
    let depth = sigma / n as f32; // optical depth across the one-voxel slab
    for (gamma, exponential) in [(1.0f32, true), (0.0, false), (0.3, false), (0.8, false)] {
        let grid = slab(n, 3, sigma, gamma);
        let options =
            if exponential { MarchOptions::exact().exponential() } else { MarchOptions::exact() };
        let medium = GridMedium::new(&grid).with_albedo([0.0; 3]).with_options(options);
        let settings = Settings { width: 16, height: 16, spp: 64, seed: 11, ..Settings::default() };
        let r = render(&medium, &lights, &overhead(), &settings);
        let want = f64::from(kernel(depth, gamma));
        // Each sample escapes (1) or is absorbed (0): a Bernoulli of mean `want`.
        let samples = f64::from(16 * 16 * 64);
        let err = (want * (1.0 - want) / samples).sqrt();
        let (mean, _) = mean_and_error(&r);
        assert!(
            (mean - want).abs() < 4.0 * err + 1e-4,
            "gamma {gamma}: mean {mean}, closed form {want} +- {err}"
        );
    }
}

#[test]
fn max_depth_one_sees_only_the_environment_through_the_medium() {
    let lights = Lights { sun: None, environment: [1.0; 3] };
    let (n, sigma, gamma) = (8u32, 9.0f32, 0.4f32);
    let grid = slab(n, 3, sigma, gamma);
    // Albedo 1, but paths of one segment cannot scatter light back: the slab's transmittance.
    let medium = GridMedium::new(&grid).with_albedo([1.0; 3]);
    let settings =
        Settings { width: 16, height: 16, spp: 64, seed: 3, max_depth: 1, ..Settings::default() };
    let r = render(&medium, &lights, &overhead(), &settings);
    let want = f64::from(kernel(sigma / n as f32, gamma));
    let err = (want * (1.0 - want) / f64::from(16 * 16 * 64)).sqrt();
    let (mean, _) = mean_and_error(&r);
    assert!((mean - want).abs() < 4.0 * err + 1e-4, "mean {mean}, closed form {want}");
    // With scattering allowed the same slab is brighter: light scattered towards the camera.
    let more = render(&medium, &lights, &overhead(), &Settings { max_depth: -1, ..settings });
    assert!(mean_and_error(&more).0 > mean + 0.05, "multiple scattering adds nothing");
}

#[test]
fn mode_one_renders_as_beer_lambert_within_noise() {
    let lights = Lights { sun: None, environment: [0.8, 0.6, 0.4] };
    let grid = filled(8, 4.0, 1.0);
    let settings = Settings { width: 20, height: 20, spp: 32, seed: 5, ..Settings::default() };
    let camera = Camera::framing([0.0; 3], 1.0);
    let nonexp = render(&GridMedium::new(&grid), &lights, &camera, &settings);
    let exp = render(
        &GridMedium::new(&grid).with_options(MarchOptions::exact().exponential()),
        &lights,
        &camera,
        &settings,
    );
    let (a, ea) = mean_and_error(&nonexp);
    let (b, eb) = mean_and_error(&exp);
    assert!(
        (a - b).abs() < 4.0 * (ea * ea + eb * eb).sqrt() + 1e-4,
        "nonexp {a} +- {ea}, exp {b} +- {eb}"
    );
}

#[test]
fn the_image_depends_on_the_seed_alone() {
    let lights = Lights {
        sun: Some(nonexp_render::lights::Sun {
            direction: [-0.3, -1.0, -0.2],
            irradiance: [2.0, 1.8, 1.5],
        }),
        environment: [0.2, 0.25, 0.3],
    };
    let grid = nonexp_grid::procedural::shell(32);
    let medium = GridMedium::new(&grid);
    let camera = Camera::framing([0.0; 3], 1.0);
    let settings = Settings { width: 32, height: 24, spp: 4, seed: 9, ..Settings::default() };
    let in_pool = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| render(&medium, &lights, &camera, &settings))
    };
    let (one, two) = (in_pool(1), in_pool(2));
    assert_eq!(one.image, two.image);
    assert_eq!(one.counts, two.counts);
    let other = render(&medium, &lights, &camera, &Settings { seed: 10, ..settings });
    assert_ne!(one.image, other.image, "the seed changes nothing");
    assert!(one.image.pixels.iter().flatten().all(|c| c.is_finite() && *c >= 0.0));
    assert!(one.image.mean()[0] > 0.0);
    // The shell stores its modes per voxel: every occupied voxel a ray reads costs 4 bytes.
    assert!(one.bytes_per_sample() > 0.0 && one.counts.payload_bytes % 4 == 0);
}

/// Packets and the scalar marcher draw the same random numbers and take the same decisions up
/// to float rounding, so their images agree pixel by pixel except where rounding flipped one
/// decision of a path; and so their means agree within noise.
#[test]
fn packet_and_scalar_lanes_render_alike() {
    let grid = nonexp_grid::procedural::random_grid(16, 0.3, 4);
    let lights = Lights::default();
    let camera = Camera::showing([0.0; 3], [1.0; 3], 20, 20);
    let settings = Settings { width: 20, height: 20, spp: 8, seed: 3, ..Settings::default() };
    for options in [MarchOptions::exact(), MarchOptions::exact().exponential()] {
        let packets =
            render(&GridMedium::new(&grid).with_options(options), &lights, &camera, &settings);
        let scalar = render(
            &GridMedium::new(&grid).with_options(options.scalar()),
            &lights,
            &camera,
            &settings,
        );
        let close = packets
            .image
            .pixels
            .iter()
            .zip(&scalar.image.pixels)
            .filter(|(a, b)| (0..3).all(|c| (a[c] - b[c]).abs() <= 1e-4 * (1.0 + a[c].abs())))
            .count();
        assert!(close >= 390, "{close} of 400 pixels agree");
        assert_eq!(packets.samples, scalar.samples);
        let (a, b) = (packets.image.mean(), scalar.image.mean());
        assert!((a[0] - b[0]).abs() < 0.01 * a[0], "{a:?} vs {b:?}");
    }
}

/// A one-voxel slab of flat microflakes (`S = z z^T`, the matrix `nonexp voxelize` stores for
/// a face normal to z) under a low sun, direct light only: the camera ray scatters with
/// probability `1 - exp(-sigma s)`, the visible flake is the slab's normal, and a shadow ray
/// that starts one voxel out along that normal has left the slab, so the radiance is
/// `a E cos(theta) / pi (1 - exp(-sigma s))`, a Lambertian surface's times the coverage. A
/// shadow ray offset along its own direction (the paper's rule) rises only `cos(theta)` of a
/// voxel and is shadowed by the slab itself.
#[test]
fn a_flat_flake_slab_under_a_low_sun_shades_as_a_lambertian_surface() {
    use nonexp_grid::SGGX_CHANNELS;
    use nonexp_render::lights::Sun;
    let (n, sigma) = (8u32, 16.0f32);
    let mut grid = slab(n, 3, sigma, 1.0);
    let voxels = grid.occupied_voxels() as usize;
    for (kind, value) in SGGX_CHANNELS.into_iter().zip([0.0f32, 0.0, 1.0, 0.0, 0.0, 0.0]) {
        grid.add_channel(kind, vec![value; voxels]).unwrap();
    }
    // Light travelling down at cos(theta) = 0.3 to the slab's normal.
    let cos = 0.3f64;
    let sun = Sun { direction: [(1.0 - cos * cos).sqrt(), 0.0, -cos], irradiance: [2.0; 3] };
    let lights = Lights { sun: Some(sun), environment: [0.0; 3] };
    let albedo = 0.6f32;
    let settings =
        Settings { width: 16, height: 16, spp: 64, seed: 5, max_depth: 2, ..Settings::default() };
    let medium = GridMedium::new(&grid)
        .with_albedo([albedo; 3])
        .with_options(MarchOptions::exact().exponential());
    let coverage = 1.0 - (-f64::from(sigma) / f64::from(n)).exp();
    let lit = f64::from(albedo) * 2.0 * cos / core::f64::consts::PI;
    let want = lit * coverage;
    // Each sample is `lit` (it scattered) or 0: a scaled Bernoulli of mean `coverage`.
    let samples = f64::from(16 * 16 * 64);
    let err = lit * (coverage * (1.0 - coverage) / samples).sqrt();
    let (mean, _) = mean_and_error(&render(&medium, &lights, &overhead(), &settings));
    assert!((mean - want).abs() < 4.0 * err + 2e-3 * want, "{mean} vs {want} +- {err}");
    let along_ray = medium.clone().with_offset_along_direction();
    let (darker, _) = mean_and_error(&render(&along_ray, &lights, &overhead(), &settings));
    assert!(darker < want - 10.0 * err, "offset along the ray: {darker} vs {want} +- {err}");
}
