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
