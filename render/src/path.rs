//! Volumetric path tracing with next-event estimation, Mitsuba 3's path-length convention and
//! the model's own free-flight sampling.
//!
//! A path's length counts its segments, as Mitsuba's `max_depth` does: 1 sees emitters directly
//! (here the environment, through the medium's transmittance), 2 adds direct light (one
//! scattering event, next-event estimation to the sun and the environment), -1 is unbounded
//! with Russian roulette from [`Settings::rr_depth`] on. The environment is reached by
//! next-event estimation (a uniform direction from each scattering point) and, for paths that
//! never scattered, directly; a path that escapes after scattering adds nothing, so no light is
//! counted twice.
//!
//! After a scattering event, every ray leaving it (shadow rays and the continuing path) starts
//! one voxel further along its direction. The paper does this so that multiple scattering does
//! not leak through a surface a voxel thick.
//!
//! Every random number comes from a generator keyed by `(seed, pixel, sample)`, so the image
//! depends only on the seed, not on the thread count.

use core::f64::consts::PI;

use nonexp_core::rng::SplitMix64;
use nonexp_simd::camera::Camera;
use nonexp_simd::counters::Counts;
use rayon::prelude::*;

use crate::image::Image;
use crate::lights::Lights;
use crate::medium::{Flight, GridMedium};

/// What to render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Settings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel (box filter: uniform positions over the pixel).
    pub spp: u32,
    pub seed: u64,
    /// Longest path in segments (Mitsuba's `max_depth`); -1 for unbounded.
    pub max_depth: i32,
    /// Scattering events before Russian roulette may end a path (Mitsuba's `rr_depth`).
    pub rr_depth: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings { width: 200, height: 200, spp: 16, seed: 1, max_depth: -1, rr_depth: 5 }
    }
}

/// A rendered image and what producing it read.
#[derive(Clone, Debug)]
pub struct Rendered {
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

/// A uniform direction on the unit sphere.
fn sphere(r: &mut SplitMix64) -> [f64; 3] {
    let z = r.uniform(-1.0, 1.0);
    let phi = r.uniform(0.0, 2.0 * PI);
    let rho = (1.0 - z * z).max(0.0).sqrt();
    [rho * phi.cos(), rho * phi.sin(), z]
}

fn ahead(p: [f64; 3], dir: [f64; 3], t: f64) -> [f64; 3] {
    [p[0] + t * dir[0], p[1] + t * dir[1], p[2] + t * dir[2]]
}

/// One path from `origin` along unit `dir`: its radiance.
fn trace(
    medium: &GridMedium<'_>,
    lights: &Lights,
    settings: &Settings,
    mut origin: [f64; 3],
    mut dir: [f64; 3],
    r: &mut SplitMix64,
    counts: &mut Counts,
) -> [f64; 3] {
    let env = lights.environment.map(f64::from);
    let sun = lights.sun.and_then(|s| s.towards().map(|w| (w, s.irradiance.map(f64::from))));
    let offset = medium.voxel_size();
    let allowed = |segments: u32| {
        settings.max_depth < 0 || i64::from(segments) <= i64::from(settings.max_depth)
    };
    let mut throughput = [1.0f64; 3];
    let mut radiance = [0.0f64; 3];
    let mut scatters = 0u32;
    loop {
        match medium.fly(origin, dir, open_unit(r), counts) {
            Flight::Escaped => {
                if scatters == 0 && allowed(1) {
                    for c in 0..3 {
                        radiance[c] += throughput[c] * env[c];
                    }
                }
                return radiance;
            }
            Flight::Scattered { point, voxel } => {
                scatters += 1;
                let albedo = medium.albedo(voxel);
                for c in 0..3 {
                    throughput[c] *= f64::from(albedo[c]);
                }
                if allowed(scatters + 1) {
                    if let Some((towards, irradiance)) = sun {
                        let t = f64::from(medium.transmittance(
                            ahead(point, towards, offset),
                            towards,
                            counts,
                        ));
                        // Isotropic phase 1 / (4 pi) times the sun's irradiance.
                        for c in 0..3 {
                            radiance[c] += throughput[c] * irradiance[c] * t / (4.0 * PI);
                        }
                    }
                    // A uniform direction: its pdf 1 / (4 pi) cancels the phase function.
                    let w = sphere(r);
                    let t = f64::from(medium.transmittance(ahead(point, w, offset), w, counts));
                    for c in 0..3 {
                        radiance[c] += throughput[c] * env[c] * t;
                    }
                }
                if !allowed(scatters + 2) {
                    return radiance;
                }
                if scatters >= settings.rr_depth {
                    let q = throughput.iter().copied().fold(0.0f64, f64::max).min(0.95);
                    if r.next_f64() >= q {
                        return radiance;
                    }
                    throughput = throughput.map(|c| c / q);
                }
                dir = sphere(r);
                origin = ahead(point, dir, offset);
            }
        }
    }
}

/// Renders the medium as `camera` sees it, rows across the current `rayon` pool.
#[must_use]
pub fn render(
    medium: &GridMedium<'_>,
    lights: &Lights,
    camera: &Camera,
    settings: &Settings,
) -> Rendered {
    let (w, h) = (settings.width, settings.height);
    let view = camera.view(w, h);
    let eye = view.eye();
    let spp = settings.spp.max(1);
    let rows: Vec<(Vec<[f32; 3]>, Counts)> = (0..h)
        .into_par_iter()
        .map(|row| {
            let mut counts = Counts::default();
            let pixels = (0..w)
                .map(|col| {
                    let pixel = u64::from(row) * u64::from(w) + u64::from(col);
                    let mut sum = [0.0f64; 3];
                    for s in 0..spp {
                        let mut r = SplitMix64::keyed(settings.seed, pixel, u64::from(s));
                        let (x, y) = (f64::from(col) + r.next_f64(), f64::from(row) + r.next_f64());
                        let dir = view.direction_at(x, y);
                        let l = trace(medium, lights, settings, eye, dir, &mut r, &mut counts);
                        for c in 0..3 {
                            sum[c] += l[c];
                        }
                    }
                    sum.map(|c| (c / f64::from(spp)) as f32)
                })
                .collect();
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
