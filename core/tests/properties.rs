//! Property tests of the model's identities and invariants (proptest).
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use nonexp_core::adjoint::{adjoint_step, adjoint_step_from};
use nonexp_core::inverse::optical_depth;
use nonexp_core::kernel::{d_tau, transmittance};
use nonexp_core::sampling::sample_distance;
use nonexp_core::step::{step, ModeRun};
use proptest::prelude::*;

const EPS64: f64 = f64::EPSILON; // 2^-52, one ulp of 1
const EPS32: f64 = f32::EPSILON as f64;

fn gamma() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => 0.0..=1.0f64,
        1 => Just(0.0),
        1 => Just(1.0),
        1 => (1u32..52).prop_map(|k| 1.0 - 2f64.powi(-(k as i32))),
        1 => (1u32..60).prop_map(|k| 2f64.powi(-(k as i32))),
    ]
}

fn depths(max_len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(
        prop_oneof![3 => 0.0..2.0f64, 1 => 0.0..1e-3f64, 1 => 0.0..20.0f64],
        1..max_len,
    )
}

fn ulp64(x: f64) -> f64 {
    let a = x.abs().max(f64::MIN_POSITIVE);
    f64::from_bits(a.to_bits() + 1) - a
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, max_global_rejects: 20000, ..ProptestConfig::default() })]

    /// Any subdivision of a constant-mode segment telescopes to f(sum of depths): absolute error
    /// at most (3n + 3) ulp(1) in f64 (per-step rounding only; absolute errors never grow, since
    /// |f_tau| does not increase with depth), relative (2n + 2) ulp where only the exponential
    /// part is left.
    #[test]
    fn subdivision_telescopes(g in gamma(), pieces in depths(40)) {
        let mut t = 1.0f64;
        for &s in &pieces {
            t = step(t, s, g);
        }
        let total: f64 = pieces.iter().sum();
        let exact = transmittance(total, g);
        let n = pieces.len() as f64;
        prop_assert!((t - exact).abs() <= (3.0 * n + 3.0) * EPS64, "n={n} t={t} exact={exact}");
        if g == 1.0 || total > 2.0 {
            // The reference's own error: the rounded sum moves f by up to |f_tau| n ulp(total).
            let sum_error = d_tau(total, g).abs() * n * ulp64(total);
            prop_assert!((t - exact).abs() <= (2.0 * n + 2.0) * ulp64(exact) + sum_error + f64::MIN_POSITIVE, "relative: t={t} exact={exact}");
        }
        // The fused run gives the same in one inverse and one kernel evaluation.
        let mut run = ModeRun::new(1.0f64, g);
        for &s in &pieces { run.add(s); }
        prop_assert!((run.transmittance() - exact).abs() <= 4.0 * EPS64 * n.max(1.0));
    }

    /// The same in f32: each step rounds to f32, so the bound is (n + 2) ulp(1) of f32.
    #[test]
    fn subdivision_telescopes_f32(g in gamma(), pieces in depths(40)) {
        let g32 = g as f32;
        let mut t = 1.0f32;
        for &s in &pieces {
            t = step(t, s as f32, g32);
        }
        let total: f64 = pieces.iter().map(|&s| f64::from(s as f32)).sum();
        let exact = transmittance(total, f64::from(g32));
        let n = pieces.len() as f64;
        prop_assert!((f64::from(t) - exact).abs() <= (n + 2.0) * EPS32, "n={n} t={t} exact={exact}");
    }

    /// gamma = 1 is Beer-Lambert.
    #[test]
    fn exponential_mode_is_beer_lambert(pieces in depths(30)) {
        let mut t = 1.0f64;
        for &s in &pieces { t = step(t, s, 1.0); }
        let total: f64 = pieces.iter().sum();
        let bl = (-total).exp();
        let n = pieces.len() as f64;
        // One rounding per factor, plus the reference's own error from the rounded sum.
        let sum_error = bl * n * ulp64(total);
        prop_assert!((t - bl).abs() <= (2.0 * n + 2.0) * ulp64(bl) + sum_error + 4.0 * 5e-324, "t={t} bl={bl}");
    }

    /// Steps never add light and stay in [0, 1].
    #[test]
    fn steps_never_increase(t in 0.0..=1.0f64, s in prop_oneof![0.0..3.0f64, 0.0..1e-12f64, Just(f64::INFINITY)], g in gamma()) {
        let t1 = step(t, s, g);
        prop_assert!(t1 <= t && t1 >= 0.0, "t={t} s={s} g={g} -> {t1}");
        let t32 = step(t as f32, s as f32, g as f32);
        prop_assert!(t32 <= t as f32 && t32 >= 0.0);
    }

    /// f(f^-1(y)) = y within 2 ulp of y plus what two ulp of tau move f, and f^-1(f(tau)) = tau
    /// within 2 ulp of tau plus what two ulp of T move the depth: each direction allows the
    /// kernel's and the inverse's own errors (both within 2 ulp on the golden sweeps, in f64).
    #[test]
    fn round_trips(y in prop_oneof![0.0..=1.0f64, (1u32..1000).prop_map(|k| 10f64.powf(-(k as f64) * 0.3))], g in gamma()) {
        prop_assume!(y > 0.0);
        let tau = optical_depth(y, g);
        prop_assume!(tau.is_finite());
        let back = transmittance(tau, g);
        // Steepest slope within one ulp of tau (the left one at the kink), over the inverse's
        // error of up to 2 ulp of tau. (With one ulp, about 3 in 10^6 random inputs exceeded
        // the bound in the FMA build and 1.5 in 10^5 without FMA: the inverse is off by up to
        // 1.65 ulp in f64.)
        let slope = d_tau(tau, g).abs().max(d_tau(tau - ulp64(tau), g).abs());
        let slack = 2.0 * slope * ulp64(tau);
        prop_assert!((back - y).abs() <= 2.0 * ulp64(y) + slack, "y={y} g={g} tau={tau} back={back}");
    }

    #[test]
    fn inverse_round_trips(tau in prop_oneof![0.0..4.0f64, 0.0..1e-6f64, 1.99..2.01f64, 2.0..600.0f64], g in gamma()) {
        let y = transmittance(tau, g);
        prop_assume!(y > f64::MIN_POSITIVE && (g > 0.0 || tau < 2.0));
        let back = optical_depth(y, g);
        // y carries the kernel's error (within 2 ulp), which the inverse maps through 1/|f_tau|.
        let slack = 2.0 * ulp64(y) / d_tau(tau, g).abs();
        prop_assert!((back - tau).abs() <= 2.0 * ulp64(tau) + slack, "tau={tau} g={g} y={y} back={back}");
    }

    /// The f32 path is the f64 path rounded: within one f32 ulp of it.
    #[test]
    fn f32_agrees_with_f64(y in 0.0..=1.0f32, g in 0.0..=1.0f32, tau in 0.0..30.0f32) {
        let t32 = optical_depth(y, g);
        let t64 = optical_depth(f64::from(y), f64::from(g));
        if t64.is_finite() {
            let ulp = (f64::from(t64 as f32).abs().max(1e-38) * EPS32).max(1e-45);
            prop_assert!((f64::from(t32) - t64).abs() <= ulp, "y={y} g={g} {t32} vs {t64}");
        }
        let k32 = transmittance(tau, g);
        let k64 = transmittance(f64::from(tau), f64::from(g));
        prop_assert!((f64::from(k32) - k64).abs() <= (k64 * EPS32).max(1e-45));
    }

    /// Sampling: the transmittance at the sampled distance is U.
    #[test]
    fn sampled_distance_hits_u(t_in in 0.0..=1.0f64, u in 0.0..=1.0f64, sigma in 0.01..50.0f64, g in gamma(), length in 0.0..5.0f64) {
        match sample_distance(t_in, u, sigma, g, length) {
            Some(d) => {
                prop_assert!((0.0..=length).contains(&d));
                if u < t_in {
                    let t = step(t_in, sigma * d, g);
                    prop_assert!((t - u).abs() <= 8.0 * EPS64, "t_in={t_in} u={u} d={d} T(d)={t}");
                }
            }
            None => {
                // Not reached: the segment ends above u.
                prop_assert!(u < t_in);
                prop_assert!(step(t_in, sigma * length, g) >= u - 8.0 * EPS64);
            }
        }
    }

    /// The memoryless adjoint matches central finite differences of a chain of steps, with the
    /// fallback to stored states where inversion loses information.
    #[test]
    fn adjoint_matches_finite_differences(
        segs in prop::collection::vec((0.0..0.8f64, prop_oneof![4 => 0.02..0.98f64, 1 => Just(1.0), 1 => Just(0.0)]), 1..10),
    ) {
        let forward = |segs: &[(f64, f64)]| -> Vec<f64> {
            let mut ts = vec![1.0];
            for &(s, g) in segs { let t = *ts.last().unwrap(); ts.push(step(t, s, g)); }
            ts
        };
        let ts = forward(&segs);
        // Skip chains that sit on a kink or touch zero, where f is not differentiable.
        let mut tau_near_kink = false;
        for (i, &(s, g)) in segs.iter().enumerate() {
            let a = optical_depth(ts[i], g);
            if (a - 2.0).abs() < 1e-3 || (a + s - 2.0).abs() < 1e-3 { tau_near_kink = true; }
        }
        prop_assume!(!tau_near_kink && *ts.last().unwrap() > 1e-6);
        let n = segs.len();
        let mut d_t = 1.0;
        let mut t = *ts.last().unwrap();
        let mut grads = vec![(0.0, 0.0); n];
        for i in (0..n).rev() {
            let (s, g) = segs[i];
            let back = match adjoint_step(t, s, g, d_t) {
                Ok(b) => b,
                Err(_) => adjoint_step_from(ts[i], s, g, d_t),
            };
            prop_assert!((back.t_prev - ts[i]).abs() <= 1e-9, "recovered {} vs {}", back.t_prev, ts[i]);
            grads[i] = (back.d_sigma_dt, back.d_gamma);
            d_t = back.d_t_prev;
            t = back.t_prev;
        }
        let h = 1e-6;
        for i in 0..n {
            let mut plus = segs.clone(); plus[i].0 += h;
            let mut minus = segs.clone(); minus[i].0 = (minus[i].0 - h).max(0.0);
            let span = plus[i].0 - minus[i].0;
            let fd_s = (forward(&plus)[n] - forward(&minus)[n]) / span;
            prop_assert!((grads[i].0 - fd_s).abs() <= 1e-6 * (1.0 + fd_s.abs()), "d_sigma[{i}] {} vs fd {fd_s}", grads[i].0);
            let g = segs[i].1;
            if g > h && g < 1.0 - h {
                let mut plus = segs.clone(); plus[i].1 += h;
                let mut minus = segs.clone(); minus[i].1 -= h;
                let fd_g = (forward(&plus)[n] - forward(&minus)[n]) / (2.0 * h);
                prop_assert!((grads[i].1 - fd_g).abs() <= 1e-6 * (1.0 + fd_g.abs()), "d_gamma[{i}] {} vs fd {fd_g}", grads[i].1);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    /// The kernel's and the inverse's partial derivatives against central differences (f64),
    /// away from the kink where f is not differentiable.
    #[test]
    fn derivatives_match_finite_differences(tau in 0.0..6.0f64, g in 0.001..0.999f64) {
        prop_assume!((tau - 2.0).abs() > 1e-3 && tau > 1e-3);
        let h = 1e-6;
        let fd_tau = (transmittance(tau + h, g) - transmittance(tau - h, g)) / (2.0 * h);
        let fd_g = (transmittance(tau, g + h) - transmittance(tau, g - h)) / (2.0 * h);
        prop_assert!((d_tau(tau, g) - fd_tau).abs() < 1e-8);
        prop_assert!((nonexp_core::kernel::d_gamma(tau, g) - fd_g).abs() < 1e-8);

        let y = transmittance(tau, g);
        let r = nonexp_core::inverse::optical_depth_with_derivatives(y, g);
        let hy = 1e-7 * y;
        let fd_y = (optical_depth(y + hy, g) - optical_depth(y - hy, g)) / (2.0 * hy);
        let fd_gi = (optical_depth(y, g + h) - optical_depth(y, g - h)) / (2.0 * h);
        prop_assert!((r.d_y - fd_y).abs() <= 1e-5 * fd_y.abs(), "d_y {} vs {fd_y}", r.d_y);
        prop_assert!((r.d_gamma - fd_gi).abs() <= 1e-5 * (1.0 + fd_gi.abs()), "d_gamma {} vs {fd_gi}", r.d_gamma);
    }
}

proptest! {
    /// An empty step returns its input exactly, in every regime.
    #[test]
    fn empty_step_is_identity(t in 0.0..=1.0f64, g in gamma()) {
        prop_assert_eq!(step(t, 0.0, g), t);
        prop_assert_eq!(step(t as f32, 0.0, g as f32), t as f32);
    }
}
