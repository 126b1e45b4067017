//! The inverse of the kernel in its first argument: the optical depth `tau = f^-1(y, g)` at
//! which mode `g` has transmittance `y`, and its partial derivatives.
//!
//! Two branches meet at the kink `y = g e^-2` (`tau = 2`):
//! - the tail, `y <= g e^-2`: only the exponential part is left, `tau = ln(g / y)`;
//! - the main branch, `tau < 2`: `F(tau) = g (1 - e^-tau) + (1-g)/2 tau = 1 - y`. Its closed form
//!   is `A + W0(B e^-A)`, but that overflows as `g -> 1` and cancels as `y -> 1`. Instead a fitted
//!   rational guess (`inverse_guess.rs`, within 4e-3 or 1e-4) is refined by one fourth-order
//!   step on the residual, written as `F(tau) - (1 - y)` for `y >= 1/2` (where `1 - y` is exact)
//!   and as `y - f(tau)` below. All derivatives of the residual come from the one `expm1` or
//!   `exp` that the residual needs.

use crate::inverse_guess::{GUESS_COARSE, GUESS_FINE};
use crate::kernel;
use crate::real::{single_precision_target, Precision, Real};

/// `e^-2`.
pub const E_M2: f64 = 0.1353352832366127;

/// `ln 2`.
const LN_2: f64 = core::f64::consts::LN_2;

/// True where `(y, g)` lies in `[0, 1]^2` (false for NaN).
#[inline(always)]
pub(crate) fn in_domain<R: Real>(y: R, g: R) -> R::Mask {
    let (zero, one) = (R::splat(0.0), R::splat(1.0));
    y.ge(zero) & y.le(one) & g.ge(zero) & g.le(one)
}

/// True where `y` lies on the tail (exponential-only) branch: `0 < y <= g e^-2`.
#[inline(always)]
pub(crate) fn on_tail<R: Real>(y: R, g: R) -> R::Mask {
    // Scaled by 2^64 (exactly) so that g e^-2 is not rounded to the subnormal grid.
    let scale = R::splat(18446744073709551616.0);
    (y * scale).le((g * scale) * R::splat(E_M2)) & y.gt(R::splat(0.0))
}

/// `ln(g / y)` on the tail, rescaling `y` where `g / y` would overflow.
#[inline(always)]
pub(crate) fn tail_branch<R: Real>(y: R, g: R) -> R {
    let ratio = g / y;
    let overflow = ratio.eq(R::splat(f64::INFINITY));
    let mut tau = ratio.ln();
    if R::any(overflow) {
        // y is subnormal here; 2^64 keeps y * 2^64 normal in f32 and g / (y 2^64) finite in f64.
        let scaled = (g / (y * R::splat(18446744073709551616.0))).ln() + R::splat(64.0 * LN_2);
        tau = R::select(overflow, scaled, tau);
    }
    tau
}

/// One fourth-order step (series reversion of the residual's Taylor expansion) on the main
/// branch. `c = (1-g)/2`, `d = 1 - y`.
#[inline(always)]
fn refine<R: Real>(t: R, y: R, d: R, g: R, c: R, use_d_form: R::Mask) -> R {
    // tau < ~1 where use_d_form: expm1 keeps the residual's leading digits; tau > ln 2
    // elsewhere: g e^-tau straight from exp (1 + expm1 would lose three bits at tau ~ 2). Mixed
    // lanes take both from one argument reduction.
    let zero = R::splat(0.0);
    let (ex, em1) = if R::all(use_d_form) {
        (zero, (-t).exp_m1())
    } else if R::any(use_d_form) {
        (-t).exp_and_exp_m1()
    } else {
        ((-t).exp(), zero)
    };
    let residual_d = (-g).mul_add(em1, c.mul_add(t, -d));
    let ex = g * ex;
    let residual_y = y - c.mul_add(R::splat(2.0) - t, ex);
    let e = R::select(use_d_form, g.mul_add(em1, g), ex); // g e^-t
    let residual = R::select(use_d_form, residual_d, residual_y);
    let inv = R::splat(1.0) / (e + c);
    let h = residual * inv;
    let q = e * inv;
    let correction = (R::splat(0.5) * q).mul_add(q, -q * R::splat(1.0 / 6.0));
    let series = correction.mul_add(h * h, (R::splat(-0.5) * q).mul_add(h, R::splat(1.0)));
    (-h).mul_add(series, t)
}

/// The main branch, `g e^-2 < y <= 1`.
#[inline(always)]
pub(crate) fn main_branch<R: Real>(y: R, g: R, single: bool) -> R {
    let (zero, half, one, two) = (R::splat(0.0), R::splat(0.5), R::splat(1.0), R::splat(2.0));
    let d = one - y;
    let c = (one - g) * half;
    let guess = if single { GUESS_COARSE.eval(d, g) } else { GUESS_FINE.eval(d, g) };
    let mut t = (d * guess).max(zero).min(two);
    let use_d_form = y.ge(half);
    t = refine(t, y, d, g, c, use_d_form);
    if !single {
        t = refine(t, y, d, g, c, use_d_form);
    }
    // Linear mode is exact in closed form.
    R::select(g.eq(zero), two * d, t.max(zero).min(two))
}

#[inline(always)]
pub(crate) fn inverse_in<R: Real>(y: R, g: R, single: bool) -> R {
    let zero = R::splat(0.0);
    let valid = in_domain(y, g);
    let tail = on_tail(y, g);
    let mut tau = R::splat(f64::NAN);
    if R::any(tail & valid) {
        tau = R::select(tail, tail_branch(y, g), tau);
    }
    let main = valid & !tail & y.gt(zero);
    if R::any(main) {
        tau = R::select(main, main_branch(y, g, single), tau);
    }
    // y = 0 absorbs: linear mode reaches it at tau = 2, every other mode only at infinity.
    let absorbed = R::select(g.eq(zero), R::splat(2.0), R::splat(f64::INFINITY));
    tau = R::select(y.eq(zero), absorbed, tau);
    R::select(valid, tau, R::splat(f64::NAN))
}

/// The optical depth `tau = f^-1(y, g)` at which mode `g` has transmittance `y`.
///
/// Domain `0 <= y <= 1`, `0 <= g <= 1`; anything else (and NaN) gives NaN. `y = 1` gives 0;
/// `y = 0` gives 2 in linear mode (`g = 0`) and `+inf` otherwise.
///
/// Accuracy against a 130-digit reference (README): f32 within 1 ulp, f64 within 4 ulp,
/// including `g -> 0, 1`, `y -> 0, 1`, the kink and subnormals.
///
/// ```
/// use nonexp_core::inverse::optical_depth;
/// assert_eq!(optical_depth(1.0_f64, 0.3), 0.0);
/// assert!((optical_depth(0.5_f64, 1.0) - core::f64::consts::LN_2).abs() < 1e-16);
/// assert_eq!(optical_depth(0.25_f32, 0.0), 1.5);                 // linear: 2 (1 - y)
/// assert_eq!(optical_depth(0.0_f64, 0.0), 2.0);
/// assert_eq!(optical_depth(0.0_f64, 0.5), f64::INFINITY);
/// assert!(optical_depth(1.5_f64, 0.5).is_nan());
/// assert!(optical_depth(0.5_f32, f32::NAN).is_nan());
/// ```
#[inline]
#[must_use]
pub fn optical_depth<P: Precision>(y: P, g: P) -> P {
    P::from_work(inverse_in(y.to_work(), g.to_work(), single_precision_target::<P>()))
}

/// `tau = f^-1(y, g)` with `dtau/dy = 1 / f_tau(tau)` and `dtau/dg = -f_g(tau) / f_tau(tau)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DepthWithDerivatives<P> {
    /// The optical depth, as [`optical_depth`] gives it (NaN outside the domain).
    pub tau: P,
    /// `dtau/dy`, never positive; `-2` in linear mode (`g = 0`) for `y > 0`.
    pub d_y: P,
    /// `dtau/dg` at fixed `y`, the derivative a fit of the mode `gamma` needs.
    pub d_gamma: P,
}

#[inline(always)]
pub(crate) fn with_derivatives_in<R: Real>(y: R, g: R, single: bool) -> (R, R, R) {
    let tau = inverse_in(y, g, single);
    // The branch is decided by y, not by the rounded tau: above the kink value the point lies
    // on the main branch (tau < 2), even where tau rounds to 2 (linear mode with a tiny y), so
    // the left slope applies there; at and below the kink value, the tail's.
    let main = !on_tail(y, g) & y.gt(R::splat(0.0));
    let e = (-tau).exp();
    let half_linear = (-g).mul_add(R::splat(0.5), R::splat(0.5));
    let slope = -(g * e + R::select(main, half_linear, R::splat(0.0)));
    let ok = kernel::in_domain(tau, g);
    let slope = R::select(ok, slope, R::splat(f64::NAN));
    let d_y = R::splat(1.0) / slope;
    let f_gamma = R::select(ok, e - kernel::linear_part(tau), R::splat(f64::NAN));
    let d_gamma = -f_gamma * d_y;
    (tau, d_y, d_gamma)
}

/// The inverse and its partial derivatives (inverse function theorem).
///
/// At `y = 0` the derivatives are infinite (`dtau/dy = -inf`) except in linear mode; at the
/// kink the right derivative of `f` is used, as in [`kernel::d_tau`].
///
/// ```
/// use nonexp_core::inverse::optical_depth_with_derivatives;
/// let r = optical_depth_with_derivatives(0.5_f64, 1.0);   // tau = -ln y
/// assert!((r.d_y + 2.0).abs() < 1e-15);
/// let lin = optical_depth_with_derivatives(0.5_f64, 0.0); // tau = 2 (1 - y)
/// assert_eq!(lin.d_y, -2.0);
/// ```
#[inline]
#[must_use]
pub fn optical_depth_with_derivatives<P: Precision>(y: P, g: P) -> DepthWithDerivatives<P> {
    let (tau, d_y, d_gamma) =
        with_derivatives_in(y.to_work(), g.to_work(), single_precision_target::<P>());
    DepthWithDerivatives {
        tau: P::from_work(tau),
        d_y: P::from_work(d_y),
        d_gamma: P::from_work(d_gamma),
    }
}
