//! Published ways of inverting the kernel, kept for comparison only (tests, benchmarks and
//! `nonexp chart inverse`). They run in the arithmetic of their argument type, as the
//! originals do in CUDA `float`.

use crate::kernel;
use crate::lambert_w;
use crate::real::{Precision, Real};

/// Newton's method as in the official PyTorch/CUDA operator: clamp `y` to `[0, 1]`, start from
/// `1 - y` when `g < 0.1` and from `-ln(max(y, 1e-4))` otherwise, take `iterations` steps,
/// clamp each iterate at 0, and replace a zero derivative by 1.
#[must_use]
pub fn newton<R: Real>(y: R, g: R, iterations: usize) -> R {
    let (zero, one) = (R::splat(0.0), R::splat(1.0));
    let y = y.max(zero).min(one);
    let mut x = R::select(g.lt(R::splat(0.1)), one - y, -(y.max(R::splat(1e-4)).ln()));
    for _ in 0..iterations {
        let e = (-x).exp();
        let lin = kernel::linear_part(x);
        let f = kernel::combine(e, lin, g);
        let slope = R::select(x.lt(R::splat(2.0)), R::splat(0.5), zero);
        let mut deriv = -(g * e + (one - g) * slope);
        deriv = R::select(deriv.eq(zero), one, deriv);
        x = (x - (f - y) / deriv).max(zero);
    }
    x
}

/// The closed form evaluated literally: `tau = A + W0(B e^-A)` with
/// `A = 2(1-g-y)/(1-g)`, `B = 2g/(1-g)` on the main branch, `ln(g/y)` on the tail and `2(1-y)`
/// for `g = 0`. `W0` itself is this crate's accurate one; what fails is the formula
/// (`B e^-A` overflows as `g -> 1`, `A + W0` cancels as `y -> 1`).
#[must_use]
pub fn closed_form<P: Precision>(y: P, g: P) -> P {
    let (zero, one, two) = (P::splat(0.0), P::splat(1.0), P::splat(2.0));
    let tail = y.le(g * P::splat(crate::inverse::E_M2));
    let a = two * (one - g - y) / (one - g);
    let b = two * g / (one - g);
    let main = a + lambert_w::lambert_w0(b * (-a).exp());
    let tau = P::select(tail, (g / y).ln(), main);
    P::select(g.eq(zero), two * (one - y), tau)
}
