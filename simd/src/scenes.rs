//! Deterministic procedural grids and segment sets for tests, benchmarks and the CLI demo.
//!
//! The shell and the camera follow the OpenVDB peer's `make_case.py` (`shell128`, the
//! 400 x 250 camera) formula for formula, in `f64` rounded once to `f32`, so the sigma field and
//! the segments match the peer's data; `random_grid` follows `small24`'s distribution with this
//! module's own generator (the values differ from NumPy's).

use crate::grid::{GridBuilder, SparseGrid, MAX_RESOLUTION};

/// A builder for `n` clamped into `1..=MAX_RESOLUTION` (scene functions never fail).
fn builder(n: u32) -> (u32, GridBuilder) {
    let n = n.clamp(1, MAX_RESOLUTION);
    match GridBuilder::new(n) {
        Ok(b) => (n, b),
        Err(_) => unreachable!("resolution {n} is in range"),
    }
}

/// SplitMix64: a small, fast, well-mixed generator; enough for procedural data.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    #[must_use]
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// An `n^3` grid in the unit cube where a fraction `fill` of the voxels is occupied with
/// `sigma_t = 10^U(-1, 1.3)` (as the peer's `small24`, which has `fill = 0.4`) and `gamma`
/// uniform in `[0, 1]`. Every occupied voxel has its own `gamma`, so runs never fuse: the
/// worst case for the non-exponential model's cost.
#[must_use]
pub fn random_grid(n: u32, fill: f64, seed: u64) -> SparseGrid {
    let mut rng = SplitMix64::new(seed);
    let (n, mut b) = builder(n);
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let occupied = rng.next_f64() < fill;
                let sigma = 10f64.powf(rng.uniform(-1.0, 1.3)) as f32;
                let gamma = rng.next_f64() as f32;
                if occupied {
                    b.insert(i, j, k, sigma, gamma);
                }
            }
        }
    }
    b.build()
}

/// Centre and radius of the shell, as the peer's.
const SHELL_CENTRE: f64 = 0.5;
const SHELL_RADIUS: f64 = 0.35;
/// Extinction in the shell (per unit world length).
pub const SHELL_SIGMA: f32 = 20.0;

/// `gamma` over the shell: smooth in the angles, `0.5 + 0.5 sin(3 phi) sin(2 theta + 1)`, which
/// covers `[0, 1]` and changes from voxel to voxel (no two neighbours share a bit pattern).
fn shell_gamma(x: f64, y: f64, z: f64) -> f32 {
    let (dx, dy, dz) = (x - SHELL_CENTRE, y - SHELL_CENTRE, z - SHELL_CENTRE);
    let r = (dx * dx + dy * dy + dz * dz).sqrt().max(1e-12);
    let theta = (dy / r).clamp(-1.0, 1.0).acos();
    let phi = dz.atan2(dx);
    (0.5 + 0.5 * (3.0 * phi).sin() * (2.0 * theta + 1.0).sin()).clamp(0.0, 1.0) as f32
}

fn shell_with(n: u32, gamma: impl Fn(f64, f64, f64) -> f32) -> SparseGrid {
    let (n, mut b) = builder(n);
    let nf = f64::from(n);
    let c = |i: u32| (f64::from(i) + 0.5) / nf;
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let (x, y, z) = (c(i), c(j), c(k));
                let r = ((x - SHELL_CENTRE).powi(2) + (y - SHELL_CENTRE).powi(2) + (z - SHELL_CENTRE).powi(2)).sqrt();
                if (r - SHELL_RADIUS).abs() < 1.0 / nf {
                    b.insert(i, j, k, SHELL_SIGMA, gamma(x, y, z));
                }
            }
        }
    }
    b.build()
}

/// A hollow sphere in the unit cube (centre 0.5, radius 0.35, the voxels whose centre is within
/// one voxel of the sphere, so two voxels thick; `sigma_t = 20`) with `gamma` varying smoothly
/// over the surface. At `n = 128` the sigma field is the peer's `shell128`.
#[must_use]
pub fn shell(n: u32) -> SparseGrid {
    shell_with(n, shell_gamma)
}

/// [`shell`] with `gamma = 1` everywhere (stored once): the exponential-only variant.
#[must_use]
pub fn shell_exponential(n: u32) -> SparseGrid {
    shell_with(n, |_, _, _| 1.0)
}

/// A pinhole camera: segments from the eye through pixel centres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: [f64; 3],
    pub target: [f64; 3],
    pub up: [f64; 3],
    /// Vertical field of view, degrees.
    pub vfov_degrees: f64,
    /// Segment length (world units).
    pub length: f64,
}

impl Default for Camera {
    /// The peer's camera: eye (1.75, 1.3, -0.95) looking at the cube's centre, 24 degrees
    /// vertical field of view, segments of length 4.
    fn default() -> Self {
        Camera { eye: [1.75, 1.3, -0.95], target: [0.5, 0.5, 0.5], up: [0.0, 1.0, 0.0], vfov_degrees: 24.0, length: 4.0 }
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    a.map(|c| c / l)
}

/// `width x height` camera segments, row-major from the top-left pixel (so consecutive
/// segments, and the packets of eight made from them, are neighbouring pixels of one row).
#[must_use]
pub fn camera_segments(width: u32, height: u32, camera: &Camera) -> Vec<[f32; 6]> {
    let fwd = normalize(sub(camera.target, camera.eye));
    let right = normalize(cross(fwd, camera.up));
    let upv = cross(right, fwd);
    let th = (camera.vfov_degrees.to_radians() / 2.0).tan();
    let (w, h) = (f64::from(width), f64::from(height));
    let mut out = Vec::with_capacity(width as usize * height as usize);
    for row in 0..height {
        let py = (1.0 - (f64::from(row) + 0.5) / h * 2.0) * th;
        for col in 0..width {
            let px = ((f64::from(col) + 0.5) / w * 2.0 - 1.0) * th * w / h;
            let d = normalize([0, 1, 2].map(|a| fwd[a] + px * right[a] + py * upv[a]));
            let e = camera.eye;
            let b = [0, 1, 2].map(|a| e[a] + camera.length * d[a]);
            out.push([e[0] as f32, e[1] as f32, e[2] as f32, b[0] as f32, b[1] as f32, b[2] as f32]);
        }
    }
    out
}

/// `count` segments with both endpoints uniform in `[-0.3, 1.3]^3` (the peer's random
/// segments): incoherent rays, many of them partly or wholly outside the unit cube.
#[must_use]
pub fn random_segments(count: usize, seed: u64) -> Vec<[f32; 6]> {
    let mut rng = SplitMix64::new(seed);
    (0..count).map(|_| core::array::from_fn(|_| rng.uniform(-0.3, 1.3) as f32)).collect()
}
