//! The few vector operations the scene generators, the voxelizer and the fit's segments need,
//! on plain `[f32; 3]` and `[f64; 3]` (one copy for both precisions, instead of one per module).
//! Each is written out in one order of operations, so results are the same wherever it is used.

use core::ops::{Add, Div, Mul, Sub};

/// `f32` or `f64`.
pub trait Coord:
    Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
{
    const ZERO: Self;
    const ONE: Self;
    fn sqrt(self) -> Self;
}

impl Coord for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    fn sqrt(self) -> f32 {
        f32::sqrt(self)
    }
}

impl Coord for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
}

pub type V3 = [f64; 3];

pub fn add<T: Coord>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

pub fn sub<T: Coord>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub fn scale<T: Coord>(a: [T; 3], s: T) -> [T; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

pub fn dot<T: Coord>(a: [T; 3], b: [T; 3]) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn cross<T: Coord>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// `a / |a|` by one reciprocal; `+z` for the zero vector.
pub fn normalize<T: Coord>(a: [T; 3]) -> [T; 3] {
    let l = dot(a, a).sqrt();
    if l > T::ZERO {
        scale(a, T::ONE / l)
    } else {
        [T::ZERO, T::ZERO, T::ONE]
    }
}

/// A uniform direction on the unit sphere (uniform height, uniform azimuth).
pub fn random_unit(r: &mut nonexp_core::rng::SplitMix64) -> [f64; 3] {
    let z = r.uniform(-1.0, 1.0);
    let phi = r.uniform(0.0, std::f64::consts::TAU);
    let rho = (1.0 - z * z).max(0.0).sqrt();
    [rho * phi.cos(), rho * phi.sin(), z]
}

/// `a / |a|` by division (non-finite for the zero vector).
pub fn unit<T: Coord>(a: [T; 3]) -> [T; 3] {
    let l = dot(a, a).sqrt();
    a.map(|c| c / l)
}
