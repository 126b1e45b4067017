//! Deterministic procedural grids: the scenes `nonexp demo`, `nonexp bench` and the charts
//! measure on, and the tests' grids. They are built in code, so every build measures the same
//! grid without a data file, and a run of the OpenVDB peer can be matched voxel for voxel.
//!
//! The shell follows the OpenVDB peer's `make_case.py` (`shell128`) formula for formula, in
//! `f64` rounded once to `f32`, so its sigma field matches the peer's data; `random_grid`
//! follows `small24`'s distribution with the project's own generator (the values differ from
//! NumPy's).

use nonexp_core::rng::SplitMix64;

use crate::sparse::{GridBuilder, SparseGrid, MAX_RESOLUTION};
/// A builder for `n` clamped into `1..=MAX_RESOLUTION` (scene functions never fail).
fn builder(n: u32) -> (u32, GridBuilder) {
    let n = n.clamp(1, MAX_RESOLUTION);
    match GridBuilder::new(n) {
        Ok(b) => (n, b),
        Err(_) => unreachable!("resolution {n} is in range"),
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
                let r = ((x - SHELL_CENTRE).powi(2)
                    + (y - SHELL_CENTRE).powi(2)
                    + (z - SHELL_CENTRE).powi(2))
                .sqrt();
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
