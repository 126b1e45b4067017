//! Arbitrary bit patterns into every core function: no panic, no hang, and the model's
//! invariants hold wherever the input is in the domain.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_core::adjoint::adjoint_step;
use nonexp_core::inverse::optical_depth;
use nonexp_core::kernel::transmittance;
use nonexp_core::lambert_w::{lambert_w0, wright_omega};
use nonexp_core::sampling::sample_distance;
use nonexp_core::step::step;

fn check<P>(a: P, b: P, c: P)
where
    P: nonexp_core::Precision + PartialOrd + Into<f64>,
{
    let zero = P::splat(0.0);
    let one = P::splat(1.0);
    let in_unit = |v: P| v >= zero && v <= one;

    let tau = optical_depth(a, b);
    if in_unit(a) && in_unit(b) {
        assert!(!tau.into().is_nan() && tau >= zero, "inverse out of range");
        if tau <= P::splat(2.0) || b > zero {
            // The kernel maps the depth back into [0, 1].
            let t = transmittance(tau, b);
            assert!(in_unit(t));
        }
    } else {
        assert!(tau.into().is_nan(), "out-of-domain inverse must be NaN");
    }

    let t1 = step(a, c, b);
    if in_unit(a) && in_unit(b) && c >= zero {
        assert!(t1 <= a && t1 >= zero, "step added light or left [0, 1]");
        let _ = adjoint_step(t1, c, b, one);
        let _ = sample_distance(a, t1, c, b, one);
    } else {
        assert!(t1.into().is_nan());
    }

    let w = lambert_w0(a);
    if w.into().is_finite() {
        assert!(w >= P::splat(-1.0));
    }
    let _ = wright_omega(a);
    let _ = transmittance(a, b);
}

fuzz_target!(|data: [u8; 24]| {
    let word = |i: usize| u64::from_le_bytes(data[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
    check(f64::from_bits(word(0)), f64::from_bits(word(1)), f64::from_bits(word(2)));
    check(
        f32::from_bits(word(0) as u32),
        f32::from_bits(word(1) as u32),
        f32::from_bits((word(2) >> 32) as u32),
    );
});
