//! The arithmetic the model is written in, so one copy of each formula serves scalar `f32`/`f64`
//! here and SIMD lanes in `nonexp-simd`.
//!
//! Branches are written as masks and [`Real::select`]; [`Real::any`] lets a whole regime be
//! skipped when no lane needs it (for a scalar that is an ordinary `if`).

use core::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// A lane-wise mask: `bool` for scalars, a lane mask for SIMD types.
pub trait Mask: Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> {}
impl Mask for bool {}

/// Floating-point numbers (or packs of them) the model can be evaluated in.
///
/// Transcendentals must be accurate to about one ulp: the accuracy bounds of this crate are
/// measured for `f32`/`f64` backed by `libm`.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// The comparison result type.
    type Mask: Mask;

    /// Unit roundoff (half an ulp of 1) of one lane.
    const EPSILON: f64;

    /// Every lane set to `v` (rounded to the lane type).
    fn splat(v: f64) -> Self;
    /// A constant `hi + lo` given to about twice `f64` precision, as two lane values: `hi`
    /// rounded to the lane type, and the rounded remainder.
    fn splat_split(hi: f64, lo: f64) -> (Self, Self);

    /// `e^self`; where the model needs it next to `exp_m1` of the same argument, prefer
    /// [`Real::exp_and_exp_m1`], which lane types can make cheaper.
    fn exp(self) -> Self;
    /// `exp(self) - 1`, accurate near 0.
    fn exp_m1(self) -> Self;
    /// `(exp(self), exp_m1(self))`, each lane bitwise equal to the two calls; lane types can
    /// share the argument reduction and polynomial between them.
    #[inline(always)]
    fn exp_and_exp_m1(self) -> (Self, Self) {
        (self.exp(), self.exp_m1())
    }
    /// Natural logarithm; for `ln(1 + x)` with `x` near 0 use [`Real::ln_1p`], which does not
    /// lose the digits of `x` to the rounding of `1 + x`.
    fn ln(self) -> Self;
    /// `ln(1 + self)`, accurate near 0.
    fn ln_1p(self) -> Self;
    /// Square root, correctly rounded (IEEE 754 requires it of `f32` and `f64`).
    fn sqrt(self) -> Self;
    /// `self * a + b`; fused where the target has FMA, otherwise two roundings.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// Absolute value: clears the sign bit, so `-0` gives `+0` and NaN stays NaN.
    fn abs(self) -> Self;
    /// Lane-wise minimum; returns the other operand where one is NaN.
    fn min(self, other: Self) -> Self;
    /// Lane-wise maximum; returns the other operand where one is NaN.
    fn max(self, other: Self) -> Self;

    /// `self < other`, lane by lane. Like every comparison here it is ordered: false in a lane
    /// where either operand is NaN, so a domain check written as comparisons rejects NaN.
    fn lt(self, other: Self) -> Self::Mask;
    /// `self <= other`, lane by lane; false where either operand is NaN.
    fn le(self, other: Self) -> Self::Mask;
    /// `self > other`, lane by lane; false where either operand is NaN.
    fn gt(self, other: Self) -> Self::Mask;
    /// `self >= other`, lane by lane; false where either operand is NaN.
    fn ge(self, other: Self) -> Self::Mask;
    /// `self == other`, lane by lane; false where either operand is NaN, and true for
    /// `-0 == +0`.
    fn eq(self, other: Self) -> Self::Mask;
    /// Set in the lanes that hold NaN, which every comparison above reports as false.
    fn is_nan(self) -> Self::Mask;

    /// `mask ? a : b`, lane by lane.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// True if any lane of `mask` is set.
    fn any(mask: Self::Mask) -> bool;
    /// True if every lane of `mask` is set.
    fn all(mask: Self::Mask) -> bool;
}

macro_rules! impl_real_scalar {
    ($t:ty, $eps:expr, $exp:path, $expm1:path, $ln:path, $ln1p:path, $sqrt:path, $fma:path) => {
        impl Real for $t {
            type Mask = bool;
            const EPSILON: f64 = $eps;
            #[inline(always)]
            fn splat(v: f64) -> Self {
                v as $t
            }
            #[inline(always)]
            fn splat_split(hi: f64, lo: f64) -> (Self, Self) {
                let head = hi as $t;
                (head, ((hi - head as f64) + lo) as $t)
            }
            #[inline(always)]
            fn exp(self) -> Self {
                $exp(self)
            }
            #[inline(always)]
            fn exp_m1(self) -> Self {
                $expm1(self)
            }
            #[inline(always)]
            fn ln(self) -> Self {
                $ln(self)
            }
            #[inline(always)]
            fn ln_1p(self) -> Self {
                $ln1p(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                // Both are correctly rounded. libm's is an inline `sqrtss` in the legacy SSE
                // encoding, which inside AVX code waits on the upper halves of the vector
                // registers (2.7x the time of an exponential fixed-step march of an SGGX grid);
                // with `std`, the compiler's intrinsic takes the encoding of the target.
                #[cfg(feature = "std")]
                return <$t>::sqrt(self);
                #[cfg(not(feature = "std"))]
                $sqrt(self)
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                // A software FMA is slow on targets without the instruction; two roundings are
                // accurate enough for every use here (Horner steps, Newton residuals). With
                // `std`, the compiler's intrinsic inlines to the instruction (the same correctly
                // rounded result as libm's, which dispatches at run time through a pointer).
                #[cfg(feature = "std")]
                if cfg!(target_feature = "fma") {
                    return <$t>::mul_add(self, a, b);
                }
                if cfg!(target_feature = "fma") {
                    $fma(self, a, b)
                } else {
                    self * a + b
                }
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn lt(self, other: Self) -> bool {
                self < other
            }
            #[inline(always)]
            fn le(self, other: Self) -> bool {
                self <= other
            }
            #[inline(always)]
            fn gt(self, other: Self) -> bool {
                self > other
            }
            #[inline(always)]
            fn ge(self, other: Self) -> bool {
                self >= other
            }
            #[inline(always)]
            fn eq(self, other: Self) -> bool {
                self == other
            }
            #[inline(always)]
            fn is_nan(self) -> bool {
                <$t>::is_nan(self)
            }
            #[inline(always)]
            fn select(mask: bool, a: Self, b: Self) -> Self {
                if mask {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn any(mask: bool) -> bool {
                mask
            }
            #[inline(always)]
            fn all(mask: bool) -> bool {
                mask
            }
        }
    };
}

impl_real_scalar!(
    f32,
    5.960464477539063e-8,
    libm::expf,
    libm::expm1f,
    libm::logf,
    libm::log1pf,
    libm::sqrtf,
    libm::fmaf
);
impl_real_scalar!(
    f64,
    1.1102230246251565e-16,
    libm::exp,
    libm::expm1,
    libm::log,
    libm::log1p,
    libm::sqrt,
    libm::fma
);

/// A type the public functions accept and return: it names the [`Real`] the work is done in
/// and how precise the result must be.
///
/// `f32` works in `f64` and rounds once at the end, which is what makes its results correctly
/// rounded or nearly so; `f64` works in itself. A SIMD type may work in its own lanes and accept
/// a few ulp more (see `nonexp-simd`).
pub trait Precision: Real {
    /// The arithmetic the formulas run in.
    type Work: Real;
    /// An argument in the working arithmetic; exact (widening `f32` to `f64` loses nothing).
    fn to_work(self) -> Self::Work;
    /// A result rounded back from the working arithmetic: for `f32`, the single rounding its
    /// accuracy bound counts.
    fn from_work(w: Self::Work) -> Self;
}

impl Precision for f32 {
    type Work = f64;
    #[inline(always)]
    fn to_work(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn from_work(w: f64) -> f32 {
        w as f32
    }
}

impl Precision for f64 {
    type Work = f64;
    #[inline(always)]
    fn to_work(self) -> f64 {
        self
    }
    #[inline(always)]
    fn from_work(w: f64) -> f64 {
        w
    }
}

/// True when a result only needs single precision (selects cheaper guesses and fewer steps).
#[inline(always)]
pub(crate) fn single_precision_target<P: Real>() -> bool {
    P::EPSILON > 1e-12
}
