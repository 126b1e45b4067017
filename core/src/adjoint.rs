//! Reverse-mode derivatives of the telescoping step without storing the forward states
//! (the memoryless adjoint of DESIGN.md §1): each reverse step first recovers the transmittance
//! before the step by inverting it, `T_prev = f(f^-1(T, g) - sigma dt, g)`, then applies the
//! chain rule.
//!
//! Inversion cannot recover a state that was rounded away: `T = 0` (linear mode reaches it
//! exactly, every mode reaches it by underflow) and subnormal `T`. The memoryless step reports
//! that as [`InformationLost`], and the caller falls back to a stored or recomputed `T_prev`
//! with [`adjoint_step_from`].

use crate::inverse::{self, E_M2};
use crate::kernel;
use crate::real::{single_precision_target, Precision, Real};

/// The gradients of one step `T = step(t_prev, sigma_dt, g)` times the incoming adjoint `dL/dT`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdjointStep<P> {
    /// The transmittance before the step.
    pub t_prev: P,
    /// `dL/d(sigma_dt)`; for `dL/d sigma` multiply by the segment length.
    pub d_sigma_dt: P,
    /// `dL/dg`.
    pub d_gamma: P,
    /// `dL/dT_prev`, the adjoint to carry to the previous step.
    pub d_t_prev: P,
}

/// The transmittance before a step cannot be recovered from the one after it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InformationLost<P> {
    /// The transmittance after the step (0 or subnormal).
    pub t: P,
}

/// Gradients given the state before the step: `(d_sigma_dt, d_gamma, d_t_prev)`, all per unit
/// incoming adjoint times `d_t`.
#[inline(always)]
pub(crate) fn gradients_in<R: Real>(
    t_prev: R,
    sigma_dt: R,
    g: R,
    d_t: R,
    single: bool,
) -> (R, R, R) {
    let (zero, one) = (R::splat(0.0), R::splat(1.0));
    // Tail: T = t_prev e^-sigma_dt, independent of g.
    let tail = t_prev.le(g * R::splat(E_M2)) & g.gt(zero);
    let (mut d_sd, mut d_g, mut d_tp) = (zero, zero, zero);
    if R::any(tail) {
        let decay = (-sigma_dt).exp();
        d_sd = -(t_prev * decay);
        d_tp = decay;
    }
    let general = !tail;
    if R::any(general) {
        let (tau_prev, dtau_dy, dtau_dg) = inverse::with_derivatives_in(t_prev, g, single);
        let tau = tau_prev + sigma_dt;
        let (slope, f_gamma) = kernel::partials_in(tau, g);
        let g_general = slope.mul_add(dtau_dg, f_gamma);
        let tp_general = slope * dtau_dy;
        // Linear mode at T_prev = 0: the step maps everything to 0 (tau_prev = 2, slope 0).
        let absorbed = t_prev.eq(zero);
        let tp_general = R::select(absorbed, R::select(sigma_dt.eq(zero), one, zero), tp_general);
        let sd_general = R::select(absorbed, zero, slope);
        let g_general = R::select(absorbed, zero, g_general);
        d_sd = R::select(general, sd_general, d_sd);
        d_g = R::select(general, g_general, d_g);
        d_tp = R::select(general, tp_general, d_tp);
    }
    (d_t * d_sd, d_t * d_g, d_t * d_tp)
}

/// The state before a step from the state after it; the mask marks lanes where that is lost.
#[inline(always)]
pub(crate) fn recover_in<R: Real>(t: R, sigma_dt: R, g: R, single: bool) -> (R, R::Mask) {
    let zero = R::splat(0.0);
    let smallest_normal =
        R::splat(if single { 1.1754943508222875e-38 } else { 2.2250738585072014e-308 });
    // Inverting through the tail is a multiplication; elsewhere go through the depth.
    let through_tail = t.le(g * R::splat(E_M2)) & g.gt(zero);
    let via_tail = if R::any(through_tail) { t * sigma_dt.exp() } else { R::splat(f64::NAN) };
    let tail_consistent = via_tail.le(g * R::splat(E_M2));
    let on_tail = through_tail & tail_consistent;
    let too_small = !t.ge(smallest_normal);
    if R::all(on_tail) {
        // Opaque stretches end here: no inverse needed (and the depth form agrees with this).
        return (via_tail, too_small | via_tail.is_nan());
    }
    let tau_prev = inverse::inverse_in(t, g, single) - sigma_dt;
    let via_depth = kernel::eval_in(tau_prev.max(zero), g);
    let t_prev = R::select(on_tail, via_tail, via_depth);
    // A negative recovered depth beyond rounding means t was not produced by this step.
    let inconsistent = tau_prev.lt(R::splat(-1e-6) * (R::splat(1.0) + sigma_dt));
    let lost = too_small | inconsistent | t_prev.is_nan();
    (t_prev, lost)
}

/// The memoryless adjoint of [`crate::step::step`]: recovers `t_prev` from `t`, the
/// transmittance after the step, and returns the gradients times `d_t = dL/dT`.
///
/// Returns [`InformationLost`] where `t_prev` cannot (for a SIMD type: in any lane) be recovered (`t` is 0 or subnormal, or
/// inconsistent with `sigma_dt`); fall back to [`adjoint_step_from`] with a stored state.
///
/// ```
/// use nonexp_core::adjoint::{adjoint_step, adjoint_step_from};
/// use nonexp_core::step::step;
/// let (t0, s, g) = (0.8_f64, 0.4, 0.3);
/// let t1 = step(t0, s, g);
/// let back = adjoint_step(t1, s, g, 1.0).unwrap();
/// assert!((back.t_prev - t0).abs() < 1e-14);
/// let h = 1e-6;
/// let fd = (step(t0, s + h, g) - step(t0, s - h, g)) / (2.0 * h);
/// assert!((back.d_sigma_dt - fd).abs() < 1e-8);
/// // Linear mode reaches T = 0 exactly: nothing to invert.
/// assert!(adjoint_step(step(0.3_f64, 1.0, 0.0), 1.0, 0.0, 1.0).is_err());
/// assert_eq!(adjoint_step_from(0.3_f64, 1.0, 0.0, 1.0).d_sigma_dt, 0.0);
/// ```
#[inline]
pub fn adjoint_step<P: Precision>(
    t: P,
    sigma_dt: P,
    g: P,
    d_t: P,
) -> Result<AdjointStep<P>, InformationLost<P>> {
    let single = single_precision_target::<P>();
    let (t_prev, lost) = recover_in(t.to_work(), sigma_dt.to_work(), g.to_work(), single);
    if <P::Work as Real>::any(lost) {
        return Err(InformationLost { t });
    }
    Ok(adjoint_step_from(P::from_work(t_prev), sigma_dt, g, d_t))
}

/// The adjoint of one step given the state before it (from a checkpoint or a recomputation).
#[inline]
#[must_use]
pub fn adjoint_step_from<P: Precision>(t_prev: P, sigma_dt: P, g: P, d_t: P) -> AdjointStep<P> {
    let single = single_precision_target::<P>();
    let (d_sd, d_g, d_tp) =
        gradients_in(t_prev.to_work(), sigma_dt.to_work(), g.to_work(), d_t.to_work(), single);
    AdjointStep {
        t_prev,
        d_sigma_dt: P::from_work(d_sd),
        d_gamma: P::from_work(d_g),
        d_t_prev: P::from_work(d_tp),
    }
}
