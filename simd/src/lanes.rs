//! [`F32x8`]: eight `f32` lanes of [`wide::f32x8`] as a [`Real`] and a [`Precision`], so that
//! every generic function of `nonexp-core` runs on eight inputs at once.
//!
//! ```
//! use nonexp_simd::lanes::{optical_depth_x8, F32x8};
//! let tau = optical_depth_x8([1.0, 0.25, 0.0, 0.5, 1e-40, 0.3, 0.9, 1.5], [0.3, 0.0, 0.5, 1.0, 0.9, 0.5, 0.2, 0.5]);
//! assert_eq!(&tau[..3], &[0.0, 1.5, f32::INFINITY]);
//! assert!(tau[7].is_nan());
//! // The same through the generic core API:
//! let t = nonexp_core::kernel::transmittance(F32x8::from(tau), F32x8::from([0.3, 0.0, 0.5, 1.0, 0.9, 0.5, 0.2, 0.5]));
//! assert!((t.to_array()[5] - 0.3).abs() < 1e-6);
//! ```
//!
//! # Precision
//!
//! The lanes work in `f32` ([`Precision::Work`] is `F32x8` itself), where the scalar `f32` API
//! works in `f64` and rounds once; results are a few ulp from the exact values instead of about
//! one. Measured maxima over the sweeps in `tests/` (dense grids, every hard corner and 200k
//! random inputs per function; with AVX2+FMA / without AVX), and the tolerance asserted:
//!
//! | function | max error vs exact | asserted | vs scalar `f32` API |
//! |---|---|---|---|
//! | `exp` | 0.76 / 0.76 ulp (all 2^32 inputs) | 1 | |
//! | `exp_m1` | 0.87 / 0.96 ulp (all 2^32 inputs) | 1 | |
//! | `ln` (subnormals included) | 0.86 / 0.89 ulp (all 2^32 inputs) | 1 | |
//! | `ln_1p` | 0.91 / 0.94 ulp (all 2^32 inputs) | 1 | |
//! | [`kernel::transmittance`] | 1.85 / 1.92 ulp | 2.5 | 2 ulp |
//! | [`inverse::optical_depth`] | 2.42 / 2.70 ulp (tail 0.77) | 3.5 | 2 / 3 ulp |
//! | [`lambert_w::lambert_w0`] | 5.4 / 5.2 ulp near the branch point, 1.4 elsewhere | 6.5 | 5 ulp |
//! | [`step::step`] | 1.46 / 1.73 units (see below) | 2.5 | 1.6 / 2.0 units |
//!
//! The transcendentals are this crate's (`math.rs`): wide's own `exp` and `ln` are within
//! 1.04 / 1.18 ulp but `ln` sends subnormals to `-inf`, and `exp_m1`/`ln_1p` built on them reach
//! 2.5 to 3.6 ulp. `sqrt` is wide's (correctly rounded).
//!
//! [`step::step`] is `f(f^-1(t) + sigma dt)` with both depths rounded to `f32`; `f` scales that
//! rounding by `|f'(tau)|`, which is an absolute error near `2^-24` however small the result. Near
//! `f = 0` in modes close to linear (`g -> 0`, `tau -> 2`) that is many ulp of the result (e.g.
//! `step(5.6e-14, 0, 1e-45)` gives 0). The unit of the table is therefore one ulp of the result
//! plus `|f'(tau)| (f^-1(t) + tau) 2^-24`; the exponential and linear shortcuts are within 1.4
//! and 0.5 ulp, and the absolute error is at most `2.2 * 2^-24` (asserted: `4 * 2^-24`).
//!
//! # Lane semantics
//!
//! - Comparisons are IEEE ordered (false for NaN); masks are all-ones/all-zeros lanes.
//! - [`Real::min`]/[`Real::max`] return the other operand where one is NaN: wide's `min`/`max`
//!   compute `rhs.is_nan() ? self : minps(self, rhs)`, and `minps`/`maxps` return their second
//!   operand when either is NaN, so a NaN `self` yields `rhs` and a NaN `rhs` yields `self` (both
//!   NaN: NaN). Which zero `min(-0, +0)` returns is unspecified, as for `f32::min`.
//! - [`Real::mul_add`] is wide's `mul_add`: one fused `vfmadd` with AVX+FMA enabled, otherwise
//!   `a * b + c` with two roundings (as the scalar impl in the core).
//! - [`Real::select`] is wide's `select` (`blendv`; wide 1.7 split the old `blend` into
//!   `select` and `bitselect`), [`Real::any`]/[`Real::all`] read the `movemask`.
//!
//! [`kernel::transmittance`]: nonexp_core::kernel::transmittance
//! [`inverse::optical_depth`]: nonexp_core::inverse::optical_depth
//! [`lambert_w::lambert_w0`]: nonexp_core::lambert_w::lambert_w0
//! [`step::step`]: nonexp_core::step::step

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use nonexp_core::real::Mask;
use nonexp_core::{Precision, Real};
use wide::f32x8;

use crate::math;

/// Number of lanes.
pub const LANES: usize = 8;

/// Eight `f32` lanes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(transparent)]
pub struct F32x8(pub f32x8);

/// A lane mask: each lane all ones (true) or all zeros (false), as wide's comparisons return.
#[derive(Clone, Copy, Debug)]
#[repr(transparent)]
pub struct M32x8(f32x8);

impl F32x8 {
    /// Lanes from an array.
    #[inline(always)]
    #[must_use]
    pub fn from_array(lanes: [f32; LANES]) -> Self {
        F32x8(f32x8::new(lanes))
    }
    /// The lanes as an array.
    #[inline(always)]
    #[must_use]
    pub fn to_array(self) -> [f32; LANES] {
        self.0.to_array()
    }
    /// Every lane set to `v`.
    #[inline(always)]
    #[must_use]
    pub fn splat_f32(v: f32) -> Self {
        F32x8(f32x8::splat(v))
    }
}

impl From<[f32; LANES]> for F32x8 {
    #[inline(always)]
    fn from(lanes: [f32; LANES]) -> Self {
        F32x8::from_array(lanes)
    }
}

impl From<F32x8> for [f32; LANES] {
    #[inline(always)]
    fn from(v: F32x8) -> Self {
        v.to_array()
    }
}

impl From<f32x8> for F32x8 {
    #[inline(always)]
    fn from(v: f32x8) -> Self {
        F32x8(v)
    }
}

impl From<F32x8> for f32x8 {
    #[inline(always)]
    fn from(v: F32x8) -> Self {
        v.0
    }
}

impl M32x8 {
    /// The mask as `wide` lanes (all bits set where true), for code on raw `f32x8`.
    #[inline(always)]
    pub(crate) fn lanes(self) -> f32x8 {
        self.0
    }
    /// One bit per lane, lane 0 in bit 0.
    #[inline(always)]
    #[must_use]
    pub fn to_bitmask(self) -> u32 {
        self.0.to_bitmask()
    }
    /// The lanes as booleans.
    #[inline]
    #[must_use]
    pub fn to_array(self) -> [bool; LANES] {
        let bits = self.to_bitmask();
        core::array::from_fn(|i| bits & (1 << i) != 0)
    }
    /// A mask from booleans.
    #[inline]
    #[must_use]
    pub fn from_array(lanes: [bool; LANES]) -> Self {
        let all = f32::from_bits(u32::MAX);
        M32x8(f32x8::new(lanes.map(|b| if b { all } else { 0.0 })))
    }
}

impl PartialEq for M32x8 {
    fn eq(&self, other: &Self) -> bool {
        self.to_bitmask() == other.to_bitmask()
    }
}
impl Eq for M32x8 {}

impl BitAnd for M32x8 {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, rhs: Self) -> Self {
        M32x8(self.0 & rhs.0)
    }
}
impl BitOr for M32x8 {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, rhs: Self) -> Self {
        M32x8(self.0 | rhs.0)
    }
}
impl Not for M32x8 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        M32x8(!self.0)
    }
}
impl Mask for M32x8 {}

macro_rules! binop {
    ($tr:ident, $f:ident) => {
        impl $tr for F32x8 {
            type Output = Self;
            #[inline(always)]
            fn $f(self, rhs: Self) -> Self {
                F32x8($tr::$f(self.0, rhs.0))
            }
        }
    };
}
binop!(Add, add);
binop!(Sub, sub);
binop!(Mul, mul);
binop!(Div, div);

impl Neg for F32x8 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        F32x8(-self.0)
    }
}

impl Real for F32x8 {
    type Mask = M32x8;

    /// `2^-24`.
    const EPSILON: f64 = 5.960464477539063e-8;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        F32x8(f32x8::splat(v as f32))
    }
    #[inline(always)]
    fn splat_split(hi: f64, lo: f64) -> (Self, Self) {
        let head = hi as f32;
        (F32x8(f32x8::splat(head)), F32x8(f32x8::splat(((hi - f64::from(head)) + lo) as f32)))
    }

    #[inline(always)]
    fn exp(self) -> Self {
        F32x8(math::exp(self.0))
    }
    #[inline(always)]
    fn exp_m1(self) -> Self {
        F32x8(math::exp_m1(self.0))
    }
    #[inline(always)]
    fn exp_and_exp_m1(self) -> (Self, Self) {
        let (e, em1) = math::exp_and_exp_m1(self.0);
        (F32x8(e), F32x8(em1))
    }
    #[inline(always)]
    fn ln(self) -> Self {
        F32x8(math::ln(self.0))
    }
    #[inline(always)]
    fn ln_1p(self) -> Self {
        F32x8(math::ln_1p(self.0))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F32x8(self.0.sqrt())
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        F32x8(self.0.mul_add(a.0, b.0))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F32x8(self.0.abs())
    }
    #[inline(always)]
    fn min(self, other: Self) -> Self {
        F32x8(self.0.min(other.0))
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        F32x8(self.0.max(other.0))
    }

    #[inline(always)]
    fn lt(self, other: Self) -> M32x8 {
        M32x8(self.0.simd_lt(other.0))
    }
    #[inline(always)]
    fn le(self, other: Self) -> M32x8 {
        M32x8(self.0.simd_le(other.0))
    }
    #[inline(always)]
    fn gt(self, other: Self) -> M32x8 {
        M32x8(self.0.simd_gt(other.0))
    }
    #[inline(always)]
    fn ge(self, other: Self) -> M32x8 {
        M32x8(self.0.simd_ge(other.0))
    }
    #[inline(always)]
    fn eq(self, other: Self) -> M32x8 {
        M32x8(self.0.simd_eq(other.0))
    }
    #[inline(always)]
    fn is_nan(self) -> M32x8 {
        M32x8(self.0.is_nan())
    }

    #[inline(always)]
    fn select(mask: M32x8, a: Self, b: Self) -> Self {
        F32x8(mask.0.select(a.0, b.0))
    }
    #[inline(always)]
    fn any(mask: M32x8) -> bool {
        mask.0.any()
    }
    #[inline(always)]
    fn all(mask: M32x8) -> bool {
        mask.0.all()
    }
}

/// Single-precision lanes working in themselves (see the module docs for the accuracy).
impl Precision for F32x8 {
    type Work = F32x8;
    #[inline(always)]
    fn to_work(self) -> F32x8 {
        self
    }
    #[inline(always)]
    fn from_work(w: F32x8) -> F32x8 {
        w
    }
}

/// [`nonexp_core::kernel::transmittance`] on eight lanes.
#[inline]
#[must_use]
pub fn transmittance_x8(tau: [f32; LANES], g: [f32; LANES]) -> [f32; LANES] {
    nonexp_core::kernel::transmittance(F32x8::from(tau), F32x8::from(g)).to_array()
}

/// [`nonexp_core::inverse::optical_depth`] on eight lanes.
#[inline]
#[must_use]
pub fn optical_depth_x8(y: [f32; LANES], g: [f32; LANES]) -> [f32; LANES] {
    nonexp_core::inverse::optical_depth(F32x8::from(y), F32x8::from(g)).to_array()
}

/// [`nonexp_core::step::step`] on eight lanes.
#[inline]
#[must_use]
pub fn step_x8(t: [f32; LANES], sigma_dt: [f32; LANES], g: [f32; LANES]) -> [f32; LANES] {
    nonexp_core::step::step(F32x8::from(t), F32x8::from(sigma_dt), F32x8::from(g)).to_array()
}

/// [`nonexp_core::lambert_w::lambert_w0`] on eight lanes.
#[inline]
#[must_use]
pub fn lambert_w0_x8(x: [f32; LANES]) -> [f32; LANES] {
    nonexp_core::lambert_w::lambert_w0(F32x8::from(x)).to_array()
}
