//! The float operations the traversal needs beyond [`Real`], written once for `f32` and
//! [`F32x8`] so that the scalar and packet paths round alike.

use nonexp_core::Real;

use crate::lanes::F32x8;

/// The float operations the traversal needs beyond [`Real`], for `f32` and [`F32x8`].
pub(crate) trait Lane: Real {
    /// `self * a + b` fused where the target has FMA (as `wide` does), else two roundings:
    /// the scalar and packet paths then round identically.
    fn fma(self, a: Self, b: Self) -> Self;
    fn floor(self) -> Self;
}

impl Lane for f32 {
    #[inline(always)]
    fn fma(self, a: f32, b: f32) -> f32 {
        if cfg!(target_feature = "fma") {
            f32::mul_add(self, a, b)
        } else {
            self * a + b
        }
    }
    #[inline(always)]
    fn floor(self) -> f32 {
        f32::floor(self)
    }
}

impl Lane for F32x8 {
    #[inline(always)]
    fn fma(self, a: F32x8, b: F32x8) -> F32x8 {
        F32x8(self.0.mul_add(a.0, b.0))
    }
    #[inline(always)]
    fn floor(self) -> F32x8 {
        F32x8(self.0.floor())
    }
}

/// `[f(0), f(1), f(2)]`, written out: `array::map` is not always inlined, and in the DDA's
/// inner loop a call per step costs more than the step.
#[inline(always)]
pub(crate) fn per_axis<T>(f: impl Fn(usize) -> T) -> [T; 3] {
    [f(0), f(1), f(2)]
}
