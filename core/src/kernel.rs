//! The transmittance kernel `f(tau, g) = g e^-tau + (1-g) max(0, 1 - tau/2)` and its partial
//! derivatives.
//!
//! `g = 1` is Beer-Lambert, `g = 0` the linear (surface-like) mode; the `/2` gives both the same
//! mean free path. The kernel has a kink at `tau = 2`, where the linear part reaches zero;
//! derivatives there are taken from the right (the linear part is already flat).

use crate::real::{Precision, Real};

/// Inputs inside the domain: `tau >= 0` (including `+inf`), `0 <= g <= 1`; false for NaN.
#[inline(always)]
pub(crate) fn in_domain<R: Real>(tau: R, g: R) -> R::Mask {
    tau.ge(R::splat(0.0)) & g.ge(R::splat(0.0)) & g.le(R::splat(1.0))
}

/// `max(0, 1 - tau/2)`, exact for `tau` in `[1, 2]` and rounded once elsewhere.
#[inline(always)]
pub(crate) fn linear_part<R: Real>(tau: R) -> R {
    R::splat(-0.5).mul_add(tau, R::splat(1.0)).max(R::splat(0.0))
}

/// `f` from `e = exp(-tau)` and `lin = max(0, 1 - tau/2)`, without rounding `1 - g`.
#[inline(always)]
pub(crate) fn combine<R: Real>(e: R, lin: R, g: R) -> R {
    g.mul_add(e, (-g).mul_add(lin, lin))
}

#[inline(always)]
pub(crate) fn eval_in<R: Real>(tau: R, g: R) -> R {
    let value = combine((-tau).exp(), linear_part(tau), g);
    R::select(in_domain(tau, g), value, R::splat(f64::NAN))
}

/// The transmittance `f(tau, g)` after optical depth `tau` in mode `g`.
///
/// Out-of-domain input (`tau < 0`, `g` outside `[0, 1]`, NaN) gives NaN; `tau = +inf` gives 0.
///
/// ```
/// use nonexp_core::kernel::transmittance;
/// assert_eq!(transmittance(0.0_f64, 0.3), 1.0);
/// assert!((transmittance(1.0_f64, 1.0) - (-1.0_f64).exp()).abs() < 1e-16);
/// assert_eq!(transmittance(2.0_f32, 0.0), 0.0);          // linear mode is opaque at tau = 2
/// assert_eq!(transmittance(f64::INFINITY, 0.5), 0.0);
/// assert!(transmittance(-1.0_f64, 0.5).is_nan());
/// assert!(transmittance(1.0_f32, 1.5).is_nan());
/// ```
#[inline]
#[must_use]
pub fn transmittance<P: Precision>(tau: P, g: P) -> P {
    P::from_work(eval_in(tau.to_work(), g.to_work()))
}

#[inline(always)]
pub(crate) fn d_tau_in<R: Real>(tau: R, g: R) -> R {
    let e = (-tau).exp();
    let slope = R::select(tau.lt(R::splat(2.0)), R::splat(0.5), R::splat(0.0));
    let value = -(g.mul_add(e, (-g).mul_add(slope, slope)));
    R::select(in_domain(tau, g), value, R::splat(f64::NAN))
}

/// `df/dtau = -g e^-tau - (1-g)/2 [tau < 2]` (always `<= 0`).
///
/// ```
/// use nonexp_core::kernel::d_tau;
/// assert_eq!(d_tau(0.0_f64, 0.0), -0.5);
/// assert_eq!(d_tau(2.0_f64, 0.0), 0.0);     // right derivative at the kink
/// assert!(d_tau(f64::NAN, 0.5).is_nan());
/// ```
#[inline]
#[must_use]
pub fn d_tau<P: Precision>(tau: P, g: P) -> P {
    P::from_work(d_tau_in(tau.to_work(), g.to_work()))
}

/// `(df/dtau, df/dg)` with one exponential between them (the adjoint needs both at one point).
#[inline(always)]
pub(crate) fn partials_in<R: Real>(tau: R, g: R) -> (R, R) {
    let e = (-tau).exp();
    let lin = linear_part(tau);
    let slope = R::select(tau.lt(R::splat(2.0)), R::splat(0.5), R::splat(0.0));
    let nan = R::splat(f64::NAN);
    let ok = in_domain(tau, g);
    let d_tau = R::select(ok, -(g.mul_add(e, (-g).mul_add(slope, slope))), nan);
    (d_tau, R::select(ok, e - lin, nan))
}

#[inline(always)]
pub(crate) fn d_gamma_in<R: Real>(tau: R, g: R) -> R {
    let value = (-tau).exp() - linear_part(tau);
    R::select(in_domain(tau, g), value, R::splat(f64::NAN))
}

/// `df/dg = e^-tau - max(0, 1 - tau/2)`: negative below the kink region's crossing, positive
/// beyond it, zero at `tau = 0`.
///
/// ```
/// use nonexp_core::kernel::d_gamma;
/// assert_eq!(d_gamma(0.0_f64, 0.5), 0.0);
/// assert!((d_gamma(2.0_f64, 0.5) - (-2.0_f64).exp()).abs() < 1e-16);
/// ```
#[inline]
#[must_use]
pub fn d_gamma<P: Precision>(tau: P, g: P) -> P {
    P::from_work(d_gamma_in(tau.to_work(), g.to_work()))
}
