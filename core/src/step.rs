//! The telescoping update `T' = f(f^-1(T, g) + sigma dt, g)`: ray marching that keeps the
//! fundamental theorem of calculus, so piecewise-constant fields with exact segment lengths
//! give the continuous model's transmittance with no quadrature error.
//!
//! Exact shortcuts: `g = 1` and the tail (`T <= g e^-2`, where only the exponential part is
//! left) multiply by `e^-sigma dt`; `g = 0` subtracts `sigma dt / 2`; `T = 0` stays 0. A run of
//! steps in one mode telescopes into a single step with the summed depth ([`ModeRun`]).

use crate::inverse::{self, E_M2};
use crate::kernel;
use crate::real::{single_precision_target, Precision, Real};

#[inline(always)]
pub(crate) fn step_in<R: Real>(t: R, sigma_dt: R, g: R, single: bool) -> R {
    let (zero, one) = (R::splat(0.0), R::splat(1.0));
    let valid = inverse::in_domain(t, g) & sigma_dt.ge(zero);
    let exponential = t.le(g * R::splat(E_M2)) | g.eq(one);
    let linear = g.eq(zero) & !exponential;
    let general = !(exponential | linear);
    let mut out = R::splat(f64::NAN);
    if R::any(general & valid) {
        // One exponential serves both kinds of lane: e^-sigma_dt for the exponential ones and
        // the kernel's e^-tau for the general ones.
        let tau = inverse::main_branch(t, g, single) + sigma_dt;
        let e = (-R::select(general, tau, sigma_dt)).exp();
        let kernel = R::select(
            kernel::in_domain(tau, g),
            kernel::combine(e, kernel::linear_part(tau), g),
            out,
        );
        out = R::select(general, kernel, R::select(exponential, t * e, out));
    } else if R::any(exponential) {
        out = R::select(exponential, t * (-sigma_dt).exp(), out);
    }
    if R::any(linear) {
        out = R::select(linear, R::splat(-0.5).mul_add(sigma_dt, t).max(zero), out);
    }
    // Rounding must never let a step add light, and an empty step changes nothing.
    let out = R::select(sigma_dt.eq(zero), t, out.min(t));
    R::select(valid, out, R::splat(f64::NAN))
}

/// One telescoping step: the transmittance after optical depth `sigma_dt` more, in mode `g`,
/// starting from transmittance `t`. Never larger than `t`.
///
/// Domain `0 <= t <= 1`, `0 <= g <= 1`, `sigma_dt >= 0` (including `+inf`); otherwise NaN.
///
/// ```
/// use nonexp_core::step::step;
/// assert_eq!(step(1.0_f64, 0.5, 1.0), (-0.5_f64).exp());        // Beer-Lambert
/// assert_eq!(step(0.75_f64, 0.5, 0.0), 0.5);                     // linear: T - sigma dt / 2
/// assert_eq!(step(0.0_f32, 3.0, 0.4), 0.0);                      // absorbed stays absorbed
/// let (a, b) = (step(step(1.0_f64, 0.3, 0.6), 0.9, 0.6), step(1.0_f64, 1.2, 0.6));
/// assert!((a - b).abs() < 1e-15);                                // telescoping
/// assert!(step(0.5_f64, -1.0, 0.5).is_nan());
/// ```
#[inline]
#[must_use]
pub fn step<P: Precision>(t: P, sigma_dt: P, g: P) -> P {
    P::from_work(step_in(
        t.to_work(),
        sigma_dt.to_work(),
        g.to_work(),
        single_precision_target::<P>(),
    ))
}

/// A run of steps in one mode `g`: accumulates optical depth and evaluates one inverse and one
/// kernel at the end, which by the telescoping identity equals stepping voxel by voxel.
///
/// ```
/// use nonexp_core::step::{step, ModeRun};
/// let mut run = ModeRun::new(0.9_f64, 0.3);
/// for sigma_dt in [0.1, 0.25, 0.05] {
///     run.add(sigma_dt);
/// }
/// let voxel_by_voxel = step(step(step(0.9, 0.1, 0.3), 0.25, 0.3), 0.05, 0.3);
/// assert!((run.transmittance() - voxel_by_voxel).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeRun<P> {
    t_in: P,
    gamma: P,
    depth: P,
}

impl<P: Precision> ModeRun<P> {
    /// A run in mode `gamma` entered with transmittance `t_in`.
    #[inline]
    #[must_use]
    pub fn new(t_in: P, gamma: P) -> Self {
        ModeRun { t_in, gamma, depth: P::splat(0.0) }
    }
    /// Adds a segment of optical depth `sigma_dt`.
    #[inline]
    pub fn add(&mut self, sigma_dt: P) {
        self.depth = self.depth + sigma_dt;
    }
    /// The mode of this run.
    #[inline]
    #[must_use]
    pub fn gamma(&self) -> P {
        self.gamma
    }
    /// The optical depth accumulated so far.
    #[inline]
    #[must_use]
    pub fn depth(&self) -> P {
        self.depth
    }
    /// The transmittance at the end of the run.
    #[inline]
    #[must_use]
    pub fn transmittance(&self) -> P {
        step(self.t_in, self.depth, self.gamma)
    }
}
