//! The kink test of the marchers: is a run already past the kink of its mode?
//!
//! Below `T = g e^-2` only the exponential part of the kernel is left, so there
//! `f(f^-1(T, g) + d, g) = T e^-d` whatever `g`. A run that entered there can go on across a
//! change of mode without a step, which is why an opaque stretch of varying `gamma` costs one
//! `exp`. The test must never say yes above the kink (the fused result would then be wrong),
//! so it compares against a constant slightly below `e^-2`, and it scales both sides by
//! `2^64`: for subnormal `g` the product `g e^-2` would otherwise round on the subnormal grid,
//! possibly up, past the kink. Scaling by a power of two is exact, so for every normal product
//! the answer is that of the plain comparison.

use nonexp_core::Real;
use wide::f32x8;

use crate::lanes::F32x8;

/// `2^64`.
const SCALE: f64 = 18_446_744_073_709_551_616.0;

/// Slightly below `e^-2` (by about five ulp), so that `t <= g TAIL_KINK` after rounding implies
/// `t <= g e^-2` exactly.
const TAIL_KINK: f64 = 0.135_335_2;

/// True where a run in mode `g` entered with transmittance `t` is past the kink: `t <= g e^-2`.
#[inline(always)]
pub(crate) fn in_tail<R: Real>(t: R, g: R) -> R::Mask {
    (t * R::splat(SCALE)).le(g * R::splat(SCALE * TAIL_KINK))
}

/// True where a run entered with `t` is past the kink of both `g_run` and `g_next`: a change
/// of mode from one to the other need not end the run.
#[inline(always)]
pub(crate) fn in_tail_of_both<R: Real>(t: R, g_run: R, g_next: R) -> R::Mask {
    in_tail(t, g_run) & in_tail(t, g_next)
}

/// [`in_tail_of_both`] on raw `wide` lanes, as a lane mask.
#[inline(always)]
pub(crate) fn in_tail_of_both_x8(t: f32x8, g_run: f32x8, g_next: f32x8) -> f32x8 {
    in_tail_of_both(F32x8(t), F32x8(g_run), F32x8(g_next)).lanes()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `t <= g e^-2` decided in f64 (exact for these f32 inputs: the product of an f32 and the
    /// f64 `e^-2` is off by far less than the f32 spacing of `t`).
    fn below_kink(t: f32, g: f32) -> bool {
        f64::from(t) <= f64::from(g) * 0.135_335_283_236_612_7
    }

    #[test]
    fn never_says_yes_above_the_kink_also_for_subnormal_modes() {
        let mut gs: Vec<f32> = vec![
            f32::from_bits(1),
            f32::from_bits(7),
            f32::from_bits(0x0040_0000),
            f32::MIN_POSITIVE,
        ];
        gs.extend([1e-30f32, 1e-3, 0.1, 0.5, 0.999_999_9, 1.0]);
        let mut checked = 0;
        for &g in &gs {
            // Values of t around the kink, a few ulp either side, and far from it.
            let kink = (f64::from(g) * 0.135_335_283_236_612_7) as f32;
            let mut ts = vec![0.0f32, kink, 2.0 * kink, 0.5 * kink, 1.0];
            let mut up = kink;
            let mut down = kink;
            for _ in 0..8 {
                up = f32::from_bits(up.to_bits() + 1);
                down = f32::from_bits(down.to_bits().saturating_sub(1));
                ts.extend([up, down]);
            }
            for &t in &ts {
                let scalar: bool = in_tail(t, g);
                assert!(!scalar || below_kink(t, g), "t = {t:e}, g = {g:e}: tail above the kink");
                // Far enough below the kink, the test must say yes (the fusion is used).
                if f64::from(t) <= f64::from(g) * 0.1353 {
                    assert!(scalar, "t = {t:e}, g = {g:e}: not in the tail");
                }
                let lanes = in_tail(F32x8::splat_f32(t), F32x8::splat_f32(g)).to_array();
                assert!(
                    lanes.iter().all(|&l| l == scalar),
                    "t = {t:e}, g = {g:e}: lanes {lanes:?}, scalar {scalar}"
                );
                let both = in_tail_of_both_x8(f32x8::splat(t), f32x8::splat(g), f32x8::splat(1.0))
                    .to_bitmask();
                assert_eq!(both == 0xff, scalar && in_tail(t, 1.0f32), "t = {t:e}, g = {g:e}");
                checked += 1;
            }
        }
        assert!(checked > 150);
    }

    /// The unscaled comparison is wrong on the subnormal grid, which is what the scaling is for.
    #[test]
    fn the_plain_comparison_would_be_wrong_for_a_subnormal_mode() {
        let g = f32::from_bits(7);
        let plain_kink = g * TAIL_KINK as f32;
        assert!(
            !below_kink(plain_kink, g),
            "the plain product {plain_kink:e} rounds above the kink"
        );
        assert!(!in_tail(plain_kink, g));
    }
}
