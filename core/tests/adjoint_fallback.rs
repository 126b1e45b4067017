//! The memoryless adjoint reports lost information instead of returning wrong gradients.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use nonexp_core::adjoint::{adjoint_step, adjoint_step_from};
use nonexp_core::step::step;

#[test]
fn linear_mode_reaching_zero_is_lost() {
    let t = step(0.4_f64, 1.0, 0.0);
    assert_eq!(t, 0.0);
    let err = adjoint_step(t, 1.0, 0.0, 1.0).unwrap_err();
    assert_eq!(err.t, 0.0);
    // With the stored state the gradient is the one-sided derivative: T is flat at 0.
    let from = adjoint_step_from(0.4_f64, 1.0, 0.0, 1.0);
    assert_eq!(from.d_sigma_dt, 0.0);
    assert_eq!(from.d_t_prev, 0.0);
}

#[test]
fn underflow_to_subnormal_is_lost() {
    let t = step(1.0_f64, 740.0, 0.7);
    assert!(t > 0.0 && t < f64::MIN_POSITIVE);
    assert!(adjoint_step(t, 740.0, 0.7, 1.0).is_err());
    let t32 = step(1.0_f32, 95.0, 0.7);
    assert!(t32 < f32::MIN_POSITIVE);
    assert!(adjoint_step(t32, 95.0, 0.7, 1.0).is_err());
}

#[test]
fn inconsistent_state_is_lost() {
    // T = 0.99 cannot follow a step of depth 3 from any T_prev <= 1 in mode 0.5.
    assert!(adjoint_step(0.99_f64, 3.0, 0.5, 1.0).is_err());
}

#[test]
fn ordinary_chain_recovers_every_state() {
    let segs = [(0.3, 0.2), (0.1, 0.9), (0.5, 0.5), (0.7, 1.0), (0.2, 0.0), (1.5, 0.6)];
    let mut ts = vec![1.0_f64];
    for &(s, g) in &segs {
        let t = *ts.last().unwrap();
        ts.push(step(t, s, g));
    }
    let mut t = *ts.last().unwrap();
    for (i, &(s, g)) in segs.iter().enumerate().rev() {
        let back = adjoint_step(t, s, g, 1.0).unwrap();
        assert!((back.t_prev - ts[i]).abs() < 1e-13, "step {i}: {} vs {}", back.t_prev, ts[i]);
        t = back.t_prev;
    }
}

/// Linear mode with a tiny transmittance: the depth rounds to the kink (tau = 2) though the
/// point lies on the linear branch, where dtau/dy = -2 and dtau/dg = 2 (e^-tau - y) (theory:
/// tau = 2 (1 - y) and the inverse function theorem). Using the slope right of the kink there
/// made the derivatives infinite and the gradients NaN.
#[test]
fn derivatives_at_a_depth_rounded_onto_the_kink_stay_on_the_linear_branch() {
    use nonexp_core::inverse::optical_depth_with_derivatives;
    for y in [1e-25_f64, 1e-300, 5e-324, 1e-17] {
        let r = optical_depth_with_derivatives(y, 0.0);
        assert_eq!(r.d_y, -2.0, "y = {y:e}");
        let expected = 2.0 * ((-r.tau).exp() - y);
        assert!((r.d_gamma - expected).abs() < 1e-15, "y = {y:e}: {} vs {expected}", r.d_gamma);
    }
    let back = adjoint_step_from(1.075e-25_f64, 4.64, 0.0, 0.02);
    assert!(
        back.d_sigma_dt.is_finite() && back.d_gamma.is_finite() && back.d_t_prev.is_finite(),
        "{back:?}"
    );
    // Beyond the end of the linear ramp nothing depends on the depth; gamma still matters
    // (theory: T = g e^-tau + ... so dT/dg = e^-tau there).
    assert_eq!(back.d_sigma_dt, 0.0);
    assert!((back.d_gamma - 0.02 * (-(2.0 + 4.64_f64)).exp()).abs() < 1e-15, "{back:?}");
}
