//! [`F32x8x2`]: two [`F32x8`] as one sixteen-lane [`Real`], for evaluating two independent
//! computations of the core in one call.
//!
//! Every operation is applied to both halves in turn, so the two halves' instructions
//! interleave: where one step of the core is a long dependency chain (a guess, an `exp`, a
//! divide, an `exp`), the processor overlaps the two chains instead of waiting on each
//! (the deferred step phase, in the crate's `deferred` module, steps its two columns per lane
//! this way).
//! Each half computes exactly what [`F32x8`] computes for it: the core's branches test all
//! sixteen lanes, and its results per lane never depend on which branch the other lanes took.

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use nonexp_core::real::Mask;
use nonexp_core::{Precision, Real};

use crate::lanes::{F32x8, M32x8};

/// Sixteen `f32` lanes as two [`F32x8`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct F32x8x2(pub F32x8, pub F32x8);

/// A mask of [`F32x8x2`]: one [`M32x8`] per half.
#[derive(Clone, Copy, Debug)]
pub struct M32x8x2(pub M32x8, pub M32x8);

impl BitAnd for M32x8x2 {
    type Output = Self;
    #[inline(always)]
    fn bitand(self, o: Self) -> Self {
        M32x8x2(self.0 & o.0, self.1 & o.1)
    }
}
impl BitOr for M32x8x2 {
    type Output = Self;
    #[inline(always)]
    fn bitor(self, o: Self) -> Self {
        M32x8x2(self.0 | o.0, self.1 | o.1)
    }
}
impl Not for M32x8x2 {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        M32x8x2(!self.0, !self.1)
    }
}
impl Mask for M32x8x2 {}

macro_rules! binary {
    ($tr:ident, $f:ident) => {
        impl $tr for F32x8x2 {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                F32x8x2(self.0.$f(o.0), self.1.$f(o.1))
            }
        }
    };
}
binary!(Add, add);
binary!(Sub, sub);
binary!(Mul, mul);
binary!(Div, div);

impl Neg for F32x8x2 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        F32x8x2(-self.0, -self.1)
    }
}

macro_rules! each {
    ($($f:ident),*) => {
        $(
            #[inline(always)]
            fn $f(self) -> Self {
                F32x8x2(Real::$f(self.0), Real::$f(self.1))
            }
        )*
    };
}

macro_rules! compare {
    ($($f:ident),*) => {
        $(
            #[inline(always)]
            fn $f(self, o: Self) -> M32x8x2 {
                M32x8x2(Real::$f(self.0, o.0), Real::$f(self.1, o.1))
            }
        )*
    };
}

impl Real for F32x8x2 {
    type Mask = M32x8x2;
    const EPSILON: f64 = F32x8::EPSILON;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        F32x8x2(F32x8::splat(v), F32x8::splat(v))
    }
    #[inline(always)]
    fn splat_split(hi: f64, lo: f64) -> (Self, Self) {
        let (h, l) = F32x8::splat_split(hi, lo);
        (F32x8x2(h, h), F32x8x2(l, l))
    }
    each!(exp, exp_m1, ln, ln_1p, sqrt, abs);
    #[inline(always)]
    fn exp_and_exp_m1(self) -> (Self, Self) {
        let ((e0, m0), (e1, m1)) = (Real::exp_and_exp_m1(self.0), Real::exp_and_exp_m1(self.1));
        (F32x8x2(e0, e1), F32x8x2(m0, m1))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        F32x8x2(Real::mul_add(self.0, a.0, b.0), Real::mul_add(self.1, a.1, b.1))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        F32x8x2(Real::min(self.0, o.0), Real::min(self.1, o.1))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        F32x8x2(Real::max(self.0, o.0), Real::max(self.1, o.1))
    }
    compare!(lt, le, gt, ge, eq);
    #[inline(always)]
    fn is_nan(self) -> M32x8x2 {
        M32x8x2(Real::is_nan(self.0), Real::is_nan(self.1))
    }
    #[inline(always)]
    fn select(mask: M32x8x2, a: Self, b: Self) -> Self {
        F32x8x2(F32x8::select(mask.0, a.0, b.0), F32x8::select(mask.1, a.1, b.1))
    }
    #[inline(always)]
    fn any(mask: M32x8x2) -> bool {
        F32x8::any(mask.0) || F32x8::any(mask.1)
    }
    #[inline(always)]
    fn all(mask: M32x8x2) -> bool {
        F32x8::all(mask.0) && F32x8::all(mask.1)
    }
}

/// Single-precision lanes working in themselves, as [`F32x8`].
impl Precision for F32x8x2 {
    type Work = F32x8x2;
    #[inline(always)]
    fn to_work(self) -> F32x8x2 {
        self
    }
    #[inline(always)]
    fn from_work(w: F32x8x2) -> F32x8x2 {
        w
    }
}
