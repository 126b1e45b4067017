//! Free-flight sampling inside one segment of constant `sigma` and `g`: the distance at which
//! the transmittance drops to a uniform sample `U`.
//!
//! With constant parameters the answer is analytic, `t = (f^-1(U) - f^-1(T_in)) / sigma`
//! (the reference implementation bisects instead); the tail and the pure modes use forms that
//! do not subtract two depths.

use crate::inverse::{self, E_M2};
use crate::real::{single_precision_target, Precision, Real};

#[inline(always)]
pub(crate) fn distance_in<R: Real>(t_in: R, u: R, sigma: R, g: R, length: R, single: bool) -> R {
    let (zero, one) = (R::splat(0.0), R::splat(1.0));
    let inf = R::splat(f64::INFINITY);
    let exponential = t_in.le(g * R::splat(E_M2)) | g.eq(one);
    let linear = g.eq(zero);
    let mut depth = R::select(linear, R::splat(2.0) * (t_in - u), (t_in / u).ln());
    let general = !(exponential | linear);
    if R::any(general) {
        let between = inverse::inverse_in(u, g, single) - inverse::inverse_in(t_in, g, single);
        depth = R::select(general, between, depth);
    }
    let t = depth / sigma;
    let reached = u.ge(t_in);
    let t = R::select(reached, zero, t);
    let valid =
        inverse::in_domain(t_in, g) & inverse::in_domain(u, g) & sigma.ge(zero) & length.ge(zero);
    // NaN (0/0 at sigma = 0) and anything past the end mean "not in this segment".
    let inside = t.le(length);
    R::select(valid & inside, t, R::select(valid, inf, R::splat(f64::NAN)))
}

/// The distance into a segment of length `length`, extinction `sigma` and mode `g`, entered with
/// transmittance `t_in`, at which the transmittance falls to `u`; `None` if it stays above `u`
/// to the end of the segment (for a SIMD type: in any lane). `Some(0)` when `u >= t_in` already.
///
/// Out-of-domain input (probabilities outside `[0, 1]`, negative `sigma` or `length`, NaN)
/// gives `None` too.
///
/// ```
/// use nonexp_core::sampling::sample_distance;
/// use nonexp_core::step::step;
/// let (t_in, u, sigma, g) = (0.9_f64, 0.4, 2.0, 0.5);
/// let d = sample_distance(t_in, u, sigma, g, 10.0).unwrap();
/// assert!((step(t_in, sigma * d, g) - u).abs() < 1e-14);
/// assert_eq!(sample_distance(t_in, u, sigma, g, 0.01), None);   // not within the segment
/// assert_eq!(sample_distance(t_in, u, 0.0, g, 10.0), None);     // empty space
/// ```
#[inline]
#[must_use]
pub fn sample_distance<P: Precision>(t_in: P, u: P, sigma: P, g: P, length: P) -> Option<P> {
    let single = single_precision_target::<P>();
    let t = distance_in(
        t_in.to_work(),
        u.to_work(),
        sigma.to_work(),
        g.to_work(),
        length.to_work(),
        single,
    );
    let t = P::from_work(t);
    if P::all(t.le(length)) {
        Some(t)
    } else {
        None
    }
}
