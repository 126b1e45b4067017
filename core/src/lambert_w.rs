//! The principal branch of the Lambert W function, `W0(x) e^W0(x) = x` on `[-1/e, inf)`, and
//! the Wright omega function `omega(s) = W0(e^s)` (the solution of `w + ln w = s`), which the
//! kernel inverse needs where `e^s` would overflow.
//!
//! Two regimes (Corless et al. 1996, "On the Lambert W function"; Fritsch, Shafer and Crowley
//! 1973, "Solution of the transcendental equation w e^w = x"):
//! - near the branch point, `W0 = v - 1` where `v` solves the entire series
//!   `H(v) = sum_{k>=2} (k-1) v^k / k! = e (x + 1/e)`. The distance to the branch point is formed
//!   with a two-term `1/e`, so no digits cancel; iterating on `w e^w = x` instead would amplify
//!   rounding by `1/(1 + W)`.
//! - elsewhere, Winitzki's approximation refined by two Fritsch (fourth-order) iterations.

use crate::real::{Precision, Real};

/// `1/e` as a head and tail (`1/e = E_INV_HI + E_INV_LO` to about 1e-34).
const E_INV_HI: f64 = 0.36787944117144233;
const E_INV_LO: f64 = -1.2428753672788363e-17;
const E: f64 = core::f64::consts::E;

/// `x + 1/e` below this (|p| <= 1 in the branch-point series) uses the series regime.
const BRANCH_DISTANCE: f64 = 0.5 / E;

/// Coefficients of the branch-point expansion `v = 1 + W0 = sum_k mu_k p^k`,
/// `p = sqrt(2 (e x + 1))`, k = 1..10 (Corless et al. 1996, eq. 4.22); the recurrence is in
/// `tools/golden/README.md`.
const BRANCH_SERIES: [f64; 10] = [
    1.0,
    -0.3333333333333333,
    0.1527777777777778,
    -0.07962962962962963,
    0.044502314814814814,
    -0.02598471487360376,
    0.01563563253233392,
    -0.009616892024299432,
    0.006014543252956118,
    -0.0038112980348919993,
];

/// `(k-1)/k!` for k = 2..18: `H(v) = 1 - (1 - v) e^v` without cancellation for `|v| <= 1`.
const H_SERIES: [f64; 17] = [
    0.5,
    0.3333333333333333,
    0.125,
    0.03333333333333333,
    0.006944444444444444,
    0.0011904761904761906,
    0.00017361111111111112,
    2.2045855379188714e-05,
    2.48015873015873e-06,
    2.505210838544172e-07,
    2.296443268665491e-08,
    1.9270852604185937e-09,
    1.4911969277048643e-10,
    1.0706029224547743e-11,
    7.169215998581078e-13,
    4.498331606952833e-14,
    2.6552651846596585e-15,
];

#[inline(always)]
fn horner<R: Real>(coeffs: &[f64], x: R) -> R {
    coeffs.iter().rev().fold(R::splat(0.0), |acc, &c| acc.mul_add(x, R::splat(c)))
}

/// `W0` near the branch point from `h = e (x + 1/e)`, `0 <= h <= 1/2`.
#[inline(always)]
fn near_branch<R: Real>(h: R) -> R {
    let p = (R::splat(2.0) * h).sqrt();
    let mut v = p * horner(&BRANCH_SERIES, p);
    // Halley on H(v) = h: H' = v e^v, H'' = (1 + v) e^v.
    for _ in 0..2 {
        let ev = v.exp();
        let residual = v * v * horner(&H_SERIES, v) - h;
        let d1 = v * ev;
        let d2 = ev + d1;
        let step = residual * d1 / (d1 * d1 - R::splat(0.5) * residual * d2);
        // At h = 0 (the branch point itself) v = 0 and the step is 0/0.
        v = R::select(v.gt(R::splat(0.0)), v - step, v);
    }
    v - R::splat(1.0)
}

/// One Fritsch iteration given the residual `z = ln(x / w) - w` (or `s - w - ln w`).
#[inline(always)]
fn fritsch_update<R: Real>(w: R, z: R) -> R {
    let a = R::splat(1.0) + w;
    let q = R::splat(2.0) * a * (R::splat(2.0 / 3.0).mul_add(z, a));
    // (q - z) / (q - 2z) written so that q = inf (huge w in omega) gives 1, not NaN.
    let eps = z / a * (R::splat(1.0) + z / (q - R::splat(2.0) * z));
    w.mul_add(eps, w)
}

/// Winitzki's approximation, within 2% on `(-0.19, inf)`.
#[inline(always)]
fn winitzki<R: Real>(x: R) -> R {
    let l = x.ln_1p();
    l * (R::splat(1.0) - l.ln_1p() / (R::splat(2.0) + l))
}

/// `W0` away from the branch point (`x >= -0.18`), by Fritsch iterations on `w e^w = x`.
#[inline(always)]
fn away_from_branch<R: Real>(x: R) -> R {
    let mut w = winitzki(x);
    for _ in 0..2 {
        w = fritsch_update(w, (x / w).ln() - w);
    }
    w
}

#[inline(always)]
pub(crate) fn w0_in<R: Real>(x: R) -> R {
    let (hi, lo) = R::splat_split(E_INV_HI, E_INV_LO);
    let distance = (x + hi) + lo;
    let branch = distance.lt(R::splat(BRANCH_DISTANCE));
    let mut w = R::splat(f64::NAN);
    if R::any(!branch) {
        w = R::select(branch, w, away_from_branch(x));
    }
    if R::any(branch) {
        let h = distance * R::splat(E);
        w = R::select(branch, near_branch(h), w);
    }
    // 0 and +inf are fixed points (0/0 and inf/inf in the iteration); -0 keeps its sign.
    w = R::select(x.eq(R::splat(0.0)) | x.eq(R::splat(f64::INFINITY)), x, w);
    R::select(distance.lt(R::splat(0.0)) | x.is_nan(), R::splat(f64::NAN), w)
}

/// The principal branch `W0(x)` of the Lambert W function, `W0 e^W0 = x`, `W0 >= -1`.
///
/// Domain `[-1/e, inf]`: below `-1/e` and for NaN the result is NaN. `-1/e` itself is not a
/// float; the float nearest to it lies just below and maps to `-1` by convention.
///
/// Accuracy against a 130-digit reference (README): f64 within 4 ulp, f32 within 1 ulp.
///
/// ```
/// use nonexp_core::lambert_w::lambert_w0;
/// assert_eq!(lambert_w0(0.0_f64), 0.0);
/// assert!((lambert_w0(1.0_f64) - 0.5671432904097838).abs() < 2e-16);
/// assert!((lambert_w0(core::f64::consts::E) - 1.0).abs() < 4e-16);
/// assert_eq!(lambert_w0(-1.0_f64 / core::f64::consts::E), -1.0);
/// assert!(lambert_w0(-0.4_f64).is_nan());
/// assert_eq!(lambert_w0(f32::INFINITY), f32::INFINITY);
/// assert!(lambert_w0(f32::NAN).is_nan());
/// ```
#[inline]
#[must_use]
pub fn lambert_w0<P: Precision>(x: P) -> P {
    let w = P::from_work(w0_in(x.to_work()));
    P::select(x.eq(P::splat(-E_INV_HI)), P::splat(-1.0), w)
}

#[inline(always)]
pub(crate) fn omega_in<R: Real>(s: R) -> R {
    let zero = R::splat(0.0);
    let positive = s.ge(zero);
    let mut w = R::splat(f64::NAN);
    if R::any(!positive) {
        // e^s < 1: W0 is well conditioned there and e^s cannot overflow.
        w = R::select(positive, w, w0_in(s.exp()));
    }
    if R::any(positive) {
        let small = s.le(R::splat(20.0));
        let ln_s = s.max(R::splat(1.0)).ln();
        let asymptotic = s - ln_s + ln_s / s;
        let mut v = R::select(small, winitzki(s.min(R::splat(20.0)).exp()), asymptotic);
        for _ in 0..3 {
            v = fritsch_update(v, s - v - v.ln());
        }
        // Huge s: w = s to working precision, and the update stays finite but may not be.
        v = R::select(s.eq(R::splat(f64::INFINITY)), s, v);
        w = R::select(positive, v, w);
    }
    w
}

/// The Wright omega function on the real line, `omega(s) = W0(e^s)`: the `w > 0` with
/// `w + ln w = s`. Finite for every finite `s`, including those where `e^s` overflows.
///
/// ```
/// use nonexp_core::lambert_w::wright_omega;
/// assert_eq!(wright_omega(1.0_f64), 1.0);
/// assert!((wright_omega(1e300_f64) / 1e300 - 1.0).abs() < 1e-15);
/// assert_eq!(wright_omega(f64::NEG_INFINITY), 0.0);
/// assert_eq!(wright_omega(f64::INFINITY), f64::INFINITY);
/// assert!(wright_omega(f32::NAN).is_nan());
/// ```
#[inline]
#[must_use]
pub fn wright_omega<P: Precision>(s: P) -> P {
    P::from_work(omega_in(s.to_work()))
}
