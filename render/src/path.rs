//! Volumetric path tracing with next-event estimation, Mitsuba 3's path-length convention and
//! the model's own free-flight sampling.
//!
//! A path's length counts its segments, as Mitsuba's `max_depth` does: 1 sees emitters directly
//! (here the environment, through the medium's transmittance), 2 adds direct light (one
//! scattering event), -1 is unbounded with Russian roulette from [`Settings::rr_depth`] on.
//!
//! The sun, a delta light, is reached by next-event estimation alone: a shadow ray from every
//! scattering point. The environment is reached by the path itself: its next direction is
//! drawn from the phase function or the BSDF, and if that flight escapes, the environment's
//! radiance is added. For a constant environment this is the estimator that next-event
//! estimation with lobe-sampled directions would give, at the cost of one flight (which stops
//! where it scatters) instead of a shadow ray marched out of the scene.
//!
//! After a scattering event, every ray leaving it (shadow rays and the continuing path) starts
//! one voxel further on, so that multiple scattering does not leak through a surface a voxel
//! thick (the paper's rule). On microflakes the step goes along the flake normal the ray
//! reflected about ([`Scene::offset_along_normal`]), out of the surface the voxel stands for;
//! along the ray itself, as the paper has it, a shadow ray towards a low sun would still cross
//! the rest of that surface.
//!
//! Every random number comes from a generator keyed by `(seed, pixel, sample)`, so the image
//! depends only on the seed, not on the thread count.
//!
//! Paths run in groups of [`PATHS_PER_GROUP`] in lockstep, one interaction per round: the
//! flights of a round go to the scene as one batch, which a grid marches in packets of eight,
//! and so do the round's shadow rays, which it marches as a stream of refilled packets. Each
//! path draws its random numbers in the same order as it would alone, so grouping changes
//! nothing in the image.

use core::f64::consts::PI;

use nonexp_core::rng::SplitMix64;
use nonexp_simd::camera::Camera;
use nonexp_simd::counters::Counts;
use rayon::prelude::*;

use crate::image::Image;
use crate::lights::Lights;
use crate::phase::Phase;
use crate::scene::{along, dot, Event, Ray, Scene};
use crate::warp;

/// Paths traced in lockstep: their flights go in packets of eight, their shadow rays in one
/// stream, whose two interleaved halves keep their eight lanes full. 128 rendered fitted
/// city-building (64^3, SGGX) 15-19% faster than 32, whose streams were too short to refill
/// lanes well; 512 was no faster. Each path draws from its own generator, so the image does not
/// depend on it.
pub const PATHS_PER_GROUP: usize = 128;

/// What to render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    /// Image columns, in pixels.
    pub width: u32,
    /// Image rows, in pixels.
    pub height: u32,
    /// Samples per pixel, their positions drawn from [`filter`](Self::filter).
    pub spp: u32,
    /// Keys every path's random numbers with its pixel and sample index: the image depends on
    /// it alone, not on the thread count. Mitsuba's `independent` sampler gets it too, though
    /// its sequences differ.
    pub seed: u64,
    /// Longest path in segments (Mitsuba's `max_depth`); -1 for unbounded.
    pub max_depth: i32,
    /// Scattering events before Russian roulette may end a path (Mitsuba's `rr_depth`).
    pub rr_depth: u32,
    /// How a pixel weighs the image plane around it.
    pub filter: PixelFilter,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            width: 200,
            height: 200,
            spp: 16,
            seed: 1,
            max_depth: -1,
            rr_depth: 5,
            filter: PixelFilter::Box,
        }
    }
}

/// A pixel's reconstruction filter, as Mitsuba 3's `rfilter`. Sample positions are drawn from
/// the filter itself (each sample has weight 1), which converges to the image Mitsuba's
/// weighted splatting of uniform samples converges to: the radiance averaged under the filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PixelFilter {
    /// Uniform over the pixel (Mitsuba's `box`).
    #[default]
    Box,
    /// Mitsuba's `gaussian`: standard deviation 0.5 pixel, cut at 4 deviations (2 pixels) and
    /// lowered by its value there, `max(0, exp(-x^2 / (2 s^2)) - exp(-8))` in x and in y.
    Gaussian,
}

/// Mitsuba's `gaussian` filter: its standard deviation and radius, in pixels.
const GAUSSIAN_STDDEV: f64 = 0.5;
const GAUSSIAN_RADIUS: f64 = 4.0 * GAUSSIAN_STDDEV;

impl PixelFilter {
    /// A sample's image-plane coordinate along one axis for the pixel of index `pixel`, in
    /// pixels (the pixel spans `[pixel, pixel + 1)`).
    fn position(self, pixel: u32, r: &mut SplitMix64) -> f64 {
        let corner = f64::from(pixel);
        match self {
            PixelFilter::Box => corner + r.next_f64(),
            PixelFilter::Gaussian => {
                let alpha = -1.0 / (2.0 * GAUSSIAN_STDDEV * GAUSSIAN_STDDEV);
                let floor = (alpha * GAUSSIAN_RADIUS * GAUSSIAN_RADIUS).exp();
                // Rejection from the uniform box under the filter's peak: 3.2 tries on average.
                loop {
                    let x = (2.0 * r.next_f64() - 1.0) * GAUSSIAN_RADIUS;
                    let weight = ((alpha * x * x).exp() - floor).max(0.0) / (1.0 - floor);
                    if r.next_f64() < weight {
                        return corner + 0.5 + x;
                    }
                }
            }
        }
    }
}

/// A rendered image and what producing it read.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// Linear RGB radiance, the mean of each pixel's samples.
    pub image: Image,
    /// Path samples traced.
    pub samples: u64,
    /// Traversal counts over all rays (free flights and shadow rays): steps and payload bytes.
    pub counts: Counts,
}

impl Rendered {
    /// Bytes of non-empty voxel data read per path sample.
    #[must_use]
    pub fn bytes_per_sample(&self) -> f64 {
        self.counts.payload_bytes as f64 / self.samples.max(1) as f64
    }
}

/// Uniform in `(0, 1)`, as free-flight sampling needs it.
fn open_unit(r: &mut SplitMix64) -> f32 {
    loop {
        let u = r.next_f64() as f32;
        if u > 0.0 && u < 1.0 {
            return u;
        }
    }
}

/// How an interaction scatters light: a phase function in a medium, a Lambertian lobe on a
/// surface.
enum Lobe {
    Phase(Phase),
    Lambert([f64; 3]),
}

impl Lobe {
    /// A direction from the lobe itself (weight 1), and the normal of the surface or flake it
    /// left (`None` for the isotropic phase); `wi` points back along the incoming ray.
    fn sample(&self, wi: [f64; 3], r: &mut SplitMix64) -> ([f64; 3], Option<[f64; 3]>) {
        match self {
            Lobe::Phase(p) => p.sample_with_flake(wi, r),
            Lobe::Lambert(n) => (warp::cosine_around(*n, r), Some(*n)),
        }
    }

    /// The lobe's value towards `wo` per unit albedo, cosine included (or an unbiased
    /// estimate of it), and the normal that estimate reflected about, as in
    /// [`sample`](Self::sample).
    fn value(&self, wi: [f64; 3], wo: [f64; 3], r: &mut SplitMix64) -> (f64, Option<[f64; 3]>) {
        match self {
            Lobe::Phase(p) => p.value_with_flake(wi, wo, r),
            Lobe::Lambert(n) => (dot(*n, wo).max(0.0) / PI, Some(*n)),
        }
    }
}

/// One path in flight.
struct Path {
    ray: Ray,
    throughput: [f64; 3],
    radiance: [f64; 3],
    scatters: u32,
    rng: SplitMix64,
    alive: bool,
}

/// A shadow ray and what it carries to its path if it gets through.
struct Shadow {
    path: usize,
    ray: Ray,
    weight: [f64; 3],
}

/// The lights as the integrator uses them: the environment, and the unit direction towards the
/// sun with its irradiance.
struct Emitters {
    env: [f64; 3],
    sun: Option<([f64; 3], [f64; 3])>,
}

/// Traces `paths` to the end, in lockstep.
fn trace_group<S: Scene + ?Sized>(
    scene: &S,
    emitters: &Emitters,
    settings: &Settings,
    paths: &mut [Path],
    counts: &mut Counts,
) {
    let allowed = |segments: u32| {
        settings.max_depth < 0 || i64::from(segments) <= i64::from(settings.max_depth)
    };
    let mut shadows: Vec<Shadow> = Vec::with_capacity(2 * paths.len());
    let mut rays: Vec<Ray> = Vec::with_capacity(2 * paths.len());
    let mut transmittance: Vec<f32> = Vec::with_capacity(2 * paths.len());
    let (mut flying, mut flights, mut us, mut events) = (
        Vec::with_capacity(paths.len()),
        Vec::with_capacity(paths.len()),
        Vec::with_capacity(paths.len()),
        Vec::with_capacity(paths.len()),
    );
    while paths.iter().any(|p| p.alive) {
        shadows.clear();
        flying.clear();
        flights.clear();
        us.clear();
        for (index, path) in paths.iter_mut().enumerate().filter(|(_, p)| p.alive) {
            flying.push(index);
            flights.push(path.ray);
            us.push(open_unit(&mut path.rng));
        }
        events.clear();
        events.resize(flights.len(), Event::Escaped);
        scene.flights(&flights, &us, &mut events, counts);
        for (&index, &event) in flying.iter().zip(&events) {
            let Some(path) = paths.get_mut(index) else { continue };
            let (point, albedo, lobe) = match event {
                Event::Escaped => {
                    if allowed(path.scatters + 1) {
                        for c in 0..3 {
                            path.radiance[c] += path.throughput[c] * emitters.env[c];
                        }
                    }
                    path.alive = false;
                    continue;
                }
                Event::Medium { point, albedo, phase } => (point, albedo, Lobe::Phase(phase)),
                Event::Surface { point, normal, albedo } => (point, albedo, Lobe::Lambert(normal)),
            };
            let offset = scene.offset(&event);
            let along_normal = scene.offset_along_normal();
            let spawn = |dir: [f64; 3], normal: Option<[f64; 3]>| Ray {
                origin: match normal {
                    Some(n) if along_normal => along(point, n, offset),
                    _ => along(point, dir, offset),
                },
                dir,
            };
            path.scatters += 1;
            for (t, &a) in path.throughput.iter_mut().zip(&albedo) {
                *t *= f64::from(a);
            }
            let wi = path.ray.dir.map(|c| -c);
            // Both the shadow ray and the next flight are segment `scatters + 1`.
            if !allowed(path.scatters + 1) {
                path.alive = false;
                continue;
            }
            if let Some((towards, irradiance)) = emitters.sun {
                let (f, normal) = lobe.value(wi, towards, &mut path.rng);
                if f > 0.0 {
                    let weight = core::array::from_fn(|c| path.throughput[c] * irradiance[c] * f);
                    shadows.push(Shadow { path: index, ray: spawn(towards, normal), weight });
                }
            }
            if path.scatters >= settings.rr_depth {
                let q = path.throughput.iter().copied().fold(0.0f64, f64::max).min(0.95);
                if path.rng.next_f64() >= q {
                    path.alive = false;
                    continue;
                }
                path.throughput = path.throughput.map(|c| c / q);
            }
            let (dir, normal) = lobe.sample(wi, &mut path.rng);
            path.ray = spawn(dir, normal);
        }
        if shadows.is_empty() {
            continue;
        }
        rays.clear();
        rays.extend(shadows.iter().map(|s| s.ray));
        transmittance.clear();
        transmittance.resize(rays.len(), 0.0);
        scene.transmittances(&rays, &mut transmittance, counts);
        for (shadow, &t) in shadows.iter().zip(&transmittance) {
            for (l, w) in paths[shadow.path].radiance.iter_mut().zip(shadow.weight) {
                *l += w * f64::from(t);
            }
        }
    }
}

/// Renders the scene as `camera` sees it, rows across the current `rayon` pool.
#[must_use]
pub fn render<S: Scene + ?Sized>(
    scene: &S,
    lights: &Lights,
    camera: &Camera,
    settings: &Settings,
) -> Rendered {
    render_reporting(scene, lights, camera, settings, &|_| {})
}

/// [`render`], calling `progress` with the number of path samples of each finished row.
#[must_use]
pub fn render_reporting<S: Scene + ?Sized>(
    scene: &S,
    lights: &Lights,
    camera: &Camera,
    settings: &Settings,
    progress: &(dyn Fn(u64) + Sync),
) -> Rendered {
    let (w, h) = (settings.width, settings.height);
    let view = camera.view(w, h);
    let eye = view.eye();
    let spp = settings.spp.max(1);
    let emitters = Emitters {
        env: lights.environment.map(f64::from),
        sun: lights.sun.and_then(|s| s.towards().map(|w| (w, s.irradiance.map(f64::from)))),
    };
    let rows: Vec<(Vec<[f32; 3]>, Counts)> = (0..h)
        .into_par_iter()
        .map(|row| {
            let mut counts = Counts::default();
            let mut sums = vec![[0.0f64; 3]; w as usize];
            let work: Vec<(u32, u32)> =
                (0..w).flat_map(|col| (0..spp).map(move |s| (col, s))).collect();
            let mut paths = Vec::with_capacity(PATHS_PER_GROUP);
            for group in work.chunks(PATHS_PER_GROUP) {
                paths.clear();
                for &(col, s) in group {
                    let pixel = u64::from(row) * u64::from(w) + u64::from(col);
                    let mut rng = SplitMix64::keyed(settings.seed, pixel, u64::from(s));
                    let x = settings.filter.position(col, &mut rng);
                    let y = settings.filter.position(row, &mut rng);
                    paths.push(Path {
                        ray: Ray { origin: eye, dir: view.direction_at(x, y) },
                        throughput: [1.0; 3],
                        radiance: [0.0; 3],
                        scatters: 0,
                        rng,
                        alive: true,
                    });
                }
                trace_group(scene, &emitters, settings, &mut paths, &mut counts);
                for (&(col, _), path) in group.iter().zip(&paths) {
                    if let Some(sum) = sums.get_mut(col as usize) {
                        for (s, l) in sum.iter_mut().zip(path.radiance) {
                            *s += l;
                        }
                    }
                }
            }
            progress(u64::from(w) * u64::from(spp));
            let pixels = sums.iter().map(|s| s.map(|c| (c / f64::from(spp)) as f32)).collect();
            (pixels, counts)
        })
        .collect();
    let mut counts = Counts::default();
    let mut pixels = Vec::with_capacity(w as usize * h as usize);
    for (row, c) in rows {
        pixels.extend(row);
        counts.add(&c);
    }
    Rendered {
        image: Image { width: w, height: h, pixels },
        samples: u64::from(w) * u64::from(h) * u64::from(spp),
        counts,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Positions drawn for Mitsuba's gaussian filter follow `max(0, exp(-x^2 / (2 s^2)) -
    /// exp(-8))` on `[-2, 2]` around the pixel's centre: their second and fourth moments
    /// against the filter's, integrated by the midpoint rule. The box filter stays uniform
    /// over the pixel.
    #[test]
    fn pixel_filters_draw_from_their_weights() {
        let f = |x: f64| ((-x * x / 0.5).exp() - (-8.0f64).exp()).max(0.0);
        let k = 200_000;
        let (mut w, mut m2, mut m4) = (0.0, 0.0, 0.0);
        for i in 0..k {
            let x = -2.0 + 4.0 * (f64::from(i) + 0.5) / f64::from(k);
            w += f(x);
            m2 += f(x) * x * x;
            m4 += f(x) * x.powi(4);
        }
        let (want2, want4) = (m2 / w, m4 / w);
        let mut r = SplitMix64::new(21);
        let n = 400_000;
        let (mut s2, mut s4, mut widest) = (0.0, 0.0, 0.0f64);
        for _ in 0..n {
            let x = PixelFilter::Gaussian.position(7, &mut r) - 7.5;
            s2 += x * x;
            s4 += x.powi(4);
            widest = widest.max(x.abs());
        }
        let (s2, s4) = (s2 / f64::from(n), s4 / f64::from(n));
        // Standard errors at this n: about 1e-4 (second moment) and 2.5e-4 (fourth).
        assert!((s2 - want2).abs() < 6e-4, "E[x^2] {s2} vs {want2}");
        assert!((s4 - want4).abs() < 1.5e-3, "E[x^4] {s4} vs {want4}");
        assert!(widest <= 2.0, "{widest}");
        for _ in 0..1000 {
            let x = PixelFilter::Box.position(3, &mut r);
            assert!((3.0..4.0).contains(&x), "{x}");
        }
    }
}
