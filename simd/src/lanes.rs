//! [`F32x8`]: eight `f32` lanes of [`wide::f32x8`] as a [`Real`] and a [`Precision`], so that
//! every generic function of `nonexp-core` runs on eight inputs at once.
//!
//! # Precision
//!
//! The lanes work in `f32` ([`Precision::Work`] is `F32x8` itself), unlike the scalar `f32` API,
//! which works in `f64` and rounds once. Results are therefore a few ulp from the scalar ones;
//! the bounds measured by `tests/lanes.rs` are:
//!
//! | function | max error vs the exact value (scalar `f64` API) |
//! |---|---|
//! | `exp` (wide) | 1.0 ulp |
//! | `ln` (wide, subnormals rescaled here) | 0.9 ulp |
//! | `exp_m1` (Kahan, from wide's `exp`/`ln`) | 1.5 ulp |
//! | `ln_1p` (Kahan, from wide's `ln`) | 1.3 ulp |
//! | [`kernel::transmittance`] | 2.5 ulp |
//! | [`inverse::optical_depth`] | 3.5 ulp |
//! | [`lambert_w::lambert_w0`] | 4 ulp |
//! | [`step::step`] | see below |
//!
//! (The test prints the current maxima; the table is the tolerance it asserts, a little above.)
//!
//! [`step::step`] is `f(f^-1(t) + sigma dt)`: the depth `f^-1(t) + sigma dt` is rounded to
//! `f32`, and `f` amplifies that by its condition number `tau |f'(tau)| / f(tau)`, which grows
//! without bound as `f -> 0` near the kink in modes close to linear (`g -> 0`, `tau -> 2`).
//! Its error is bounded as a few ulp of `max(result, t * 2^-10)` rather than of the result.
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
//! - [`Real::select`] is wide's `select` (`blendv`), [`Real::any`]/[`Real::all`] read the
//!   `movemask`.
//!
//! [`kernel::transmittance`]: nonexp_core::kernel::transmittance
//! [`inverse::optical_depth`]: nonexp_core::inverse::optical_depth
//! [`lambert_w::lambert_w0`]: nonexp_core::lambert_w::lambert_w0
//! [`step::step`]: nonexp_core::step::step

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use nonexp_core::real::Mask;
use nonexp_core::{Precision, Real};
use wide::f32x8;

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

/// `ln` on lanes: wide's `ln`, which maps subnormal input to `-inf`, with subnormals scaled by
/// `2^24` first.
#[inline(always)]
fn ln_lanes(x: f32x8) -> f32x8 {
    let subnormal = x.simd_lt(f32x8::splat(f32::MIN_POSITIVE)) & x.simd_gt(f32x8::ZERO);
    if subnormal.any() {
        const SCALE: f32 = 16777216.0; // 2^24
        // 24 ln 2 rounded to f32 (error 5e-8, under 0.01 ulp of results near -90).
        const SHIFT: f32 = 16.635_532;
        let scaled = subnormal.select(x * f32x8::splat(SCALE), x).ln();
        let fixed = scaled - f32x8::splat(SHIFT);
        subnormal.select(fixed, scaled)
    } else {
        x.ln()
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
        F32x8(self.0.exp())
    }
    /// Kahan's `expm1`: with `u = exp(x)`, `(u - 1) x / ln u` cancels the error of `u` (exact
    /// where `u` rounds to 1 or `u - 1` to `-1`).
    #[inline(always)]
    fn exp_m1(self) -> Self {
        let x = self.0;
        let u = x.exp();
        let um1 = u - f32x8::ONE;
        let general = um1 * (x / ln_lanes(u)); // x / ln u ~ 1: no overflow
        let one = u.simd_eq(f32x8::ONE);
        let minus_one = um1.simd_eq(-f32x8::ONE);
        // u = inf: inf * (x / inf) is NaN; the answer is u.
        let big = u.simd_eq(f32x8::splat(f32::INFINITY));
        F32x8(one.select(x, (minus_one | big).select(um1, general)))
    }
    #[inline(always)]
    fn ln(self) -> Self {
        F32x8(ln_lanes(self.0))
    }
    /// Kahan's `log1p`: with `u = 1 + x`, `ln(u) x / (u - 1)` cancels the rounding of `u`.
    #[inline(always)]
    fn ln_1p(self) -> Self {
        let x = self.0;
        let u = x + f32x8::ONE;
        let ln_u = ln_lanes(u);
        let general = ln_u * (x / (u - f32x8::ONE)); // x / (u - 1) ~ 1: no overflow
        let one = u.simd_eq(f32x8::ONE);
        // u = inf (x = inf or huge): ln u * (inf / inf) is NaN; the answer is ln u.
        let big = u.simd_eq(f32x8::splat(f32::INFINITY));
        F32x8(one.select(x, big.select(ln_u, general)))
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
