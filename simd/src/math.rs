//! `exp`, `exp_m1`, `ln` and `ln_1p` on `f32x8`, to well under one ulp.
//!
//! wide's own `exp` and `ln` are within about 1.04 and 1.18 ulp and its `ln` sends subnormals to
//! `-inf`; `exp_m1`/`ln_1p` built on them (wide's, or Kahan's tricks) reach 2.5 to 3.6 ulp, and
//! `exp_m1` is what the kernel inverse's residual is made of. These keep the leading sum of each
//! result as an unevaluated pair (Fast2Sum) so that only the last addition rounds at full weight.
//! The measured maxima are in `tests/transcendentals.rs` (print them with `--nocapture`).
//!
//! Only lane-wise arithmetic, compares, selects and bit casts: no lane depends on another and
//! there are no data-dependent branches. Correct with and without FMA (`mul_add` is then two
//! roundings; nothing here relies on a fused product being exact).

use wide::{f32x8, i32x8, u32x8};

/// `ln 2 = LN2_HI + LN2_LO`; `LN2_HI` has 16 significant bits, so `k * LN2_HI` is exact for
/// `|k| < 256`.
const LN2_HI: f32 = 0.693_145_75; // 45426 / 65536
const LN2_LO: f32 = 1.428_606_8e-6;
const LOG2_E: f32 = core::f32::consts::LOG2_E;
/// `1.5 * 2^23`: adding it rounds to an integer and leaves that integer in the low mantissa bits.
const ROUND: f32 = 12_582_912.0;
const ROUND_BITS: i32 = 0x4B40_0000;

#[inline(always)]
fn splat(v: f32) -> f32x8 {
    f32x8::splat(v)
}

/// `(s, e)` with `s = fl(a + b)` and `s + e = a + b` exactly; needs `|a| >= |b|` (or `a = 0`).
#[inline(always)]
fn fast_two_sum(a: f32x8, b: f32x8) -> (f32x8, f32x8) {
    let s = a + b;
    (s, b - (s - a))
}

/// `2^k` for integer lanes `k` in `[-126, 127]`.
#[inline(always)]
fn pow2i(k: i32x8) -> f32x8 {
    f32x8::from_bits(((k + i32x8::splat(127)) << 23_u32).cast_unsigned())
}

/// `v * 2^k` for `k` in `[-252, 254]`, rounding once (only if the result is subnormal or
/// overflows).
#[inline(always)]
fn scale(v: f32x8, k: i32x8) -> f32x8 {
    let k1 = k >> 1_u32;
    let k2 = k - k1;
    v * pow2i(k1) * pow2i(k2)
}

/// The shared part of `exp` and `exp_m1`: `x = k ln2 + r` with `|r| <= ln2/2 + tiny` and
/// `e^r = 1 + rh + lo` (`lo` about `rh^2 / 2`, to a few units of `2^-24 lo`).
#[inline(always)]
fn exp_reduce(x: f32x8) -> (i32x8, f32x8, f32x8) {
    // Clamped so that k stays in [-150, 128]; below and above, the results are 0 (or -1) and inf.
    let x = x.max(splat(-104.0)).min(splat(89.0));
    let t = x.mul_add(splat(LOG2_E), splat(ROUND));
    let kf = t - splat(ROUND);
    let k = t.to_bits().cast_signed() - i32x8::splat(ROUND_BITS);
    let r_hi = (-kf).mul_add(splat(LN2_HI), x); // exact: kf * LN2_HI is
    let c = kf * splat(LN2_LO);
    let rh = r_hi - c;
    let rl = (r_hi - rh) - c;
    // h(r) = (e^r - 1 - r) / r^2 by its Taylor series; the first omitted term is below 2e-9.
    let h = [1.0 / 40320.0, 1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5_f32]
        .iter()
        .fold(splat(0.0), |acc, &coef| acc.mul_add(rh, splat(coef)));
    // e^(rh + rl) = 1 + rh + rh^2 h + rl (1 + rh) + O(rl^2, rl rh^2).
    let lo = (rh * rh).mul_add(h, rl.mul_add(rh, rl));
    (k, rh, lo)
}

/// `e^x`.
#[inline(always)]
pub(crate) fn exp(x: f32x8) -> f32x8 {
    exp_from(x, exp_reduce(x))
}

#[inline(always)]
fn exp_from(x: f32x8, (k, rh, lo): (i32x8, f32x8, f32x8)) -> f32x8 {
    let (s, err) = fast_two_sum(splat(1.0), rh);
    let v = s + (err + lo);
    x.is_nan().select(x, scale(v, k))
}

/// `(e^x, e^x - 1)` from one reduction: lane by lane bitwise equal to [`exp`] and [`exp_m1`].
#[inline(always)]
pub(crate) fn exp_and_exp_m1(x: f32x8) -> (f32x8, f32x8) {
    let reduced = exp_reduce(x);
    (exp_from(x, reduced), exp_m1_from(x, reduced))
}

/// `e^x - 1`, as `2^k ((1 - 2^-k) + rh + lo)` with the leading sum kept exact.
#[inline(always)]
pub(crate) fn exp_m1(x: f32x8) -> f32x8 {
    exp_m1_from(x, exp_reduce(x))
}

#[inline(always)]
fn exp_m1_from(x: f32x8, (k, rh, lo): (i32x8, f32x8, f32x8)) -> f32x8 {
    // For k <= -25 (x < -16.9) 1 - 2^-k is not exact: there e^x < 2^-24 and e^x - 1 is taken
    // literally, with one rounding.
    let literal = k.simd_lt(i32x8::splat(-24));
    let literal_f = f32x8::from_bits(literal.cast_unsigned());
    let nk = -k;
    let q = literal_f.select(splat(0.0), pow2i(nk >> 1_u32) * pow2i(nk - (nk >> 1_u32)));
    // a = 1 - 2^-k: exact for -24 <= k <= 24; for k >= 25 it rounds to 1 and a_err = -2^-k.
    let a = splat(1.0) - q;
    let a_err = (splat(1.0) - a) - q;
    // |a| >= 1/2 > |rh| except for k = 0, where a = 0: Fast2Sum applies.
    let (s, err) = fast_two_sum(a, rh);
    let v = s + ((err + lo) + a_err);
    let scaled = scale(v, k);
    let r = literal_f.select(scaled - splat(1.0), scaled);
    // NaN passes through; -0 keeps its sign (the sum above gives +0).
    (x.is_nan() | x.simd_eq(splat(0.0))).select(x, r)
}

/// `ln(u) = sum + tail` for finite normal `u > 0` times `2^-offset` (`offset` is added to the
/// exponent): `u = 2^k m`, `m` in `[sqrt(1/2), sqrt 2)`, `f = m - 1` (exact), and
/// `ln m = f - f^2/2 + s (f^2/2 + R(s^2))`, `s = f / (2 + f)` (fdlibm's `logf`).
#[inline(always)]
fn ln_parts(u: f32x8, offset: f32x8) -> (f32x8, f32x8) {
    let ix = u.to_bits() + u32x8::splat(0x3f80_0000 - 0x3f35_04f3);
    let kf =
        f32x8::from_bits((ix >> 23_u32) | u32x8::splat(0x4B00_0000)) - splat(8_388_735.0) + offset;
    let m = f32x8::from_bits((ix & u32x8::splat(0x007f_ffff)) + u32x8::splat(0x3f35_04f3));
    let f = m - splat(1.0);
    let s = f / (splat(2.0) + f);
    let z = s * s;
    // R(z) = 2z/3 + 2z^2/5 + ... (2 atanh s = 2s + s R); z <= 0.0295, first omitted term ~1e-10.
    let r = z * [2.0 / 11.0, 2.0 / 9.0, 2.0 / 7.0, 2.0 / 5.0, 2.0 / 3.0_f32]
        .iter()
        .fold(splat(0.0), |acc, &coef| acc.mul_add(z, splat(coef)));
    let hfsq = splat(0.5) * f * f;
    // |k LN2_HI| >= ln 2 > |f| unless k = 0: Fast2Sum applies.
    let (sum, err) = fast_two_sum(kf * splat(LN2_HI), f);
    let tail = s.mul_add(hfsq + r, kf.mul_add(splat(LN2_LO), err) - hfsq);
    (sum, tail)
}

/// Natural logarithm, subnormals included.
#[inline(always)]
pub(crate) fn ln(x: f32x8) -> f32x8 {
    let zero = splat(0.0);
    let subnormal = x.simd_lt(splat(f32::MIN_POSITIVE)) & x.simd_gt(zero);
    let u = subnormal.select(x * splat(16_777_216.0), x); // 2^24
    let (sum, tail) = ln_parts(u, subnormal.select(splat(-24.0), zero));
    let r = sum + tail;
    let r = x.simd_eq(zero).select(splat(f32::NEG_INFINITY), r);
    let r = x.simd_eq(splat(f32::INFINITY)).select(x, r);
    (x.simd_lt(zero) | x.is_nan()).select(splat(f32::NAN), r)
}

/// `ln(1 + x)`: `u = 1 + x` rounded, its rounding error `c` recovered exactly, and
/// `ln(1 + x) = ln u + c / u` to within `2^-48`.
#[inline(always)]
pub(crate) fn ln_1p(x: f32x8) -> f32x8 {
    let one = splat(1.0);
    let u = x + one;
    // u >= 2: x >= 1 and u - x is exact; u < 2: u - 1 is exact (Sterbenz, or u = 1 + x exactly).
    let c = u.simd_ge(splat(2.0)).select(one - (u - x), x - (u - one));
    let (sum, tail) = ln_parts(u, splat(0.0));
    let r = sum + (tail + c / u);
    let r = u.simd_eq(splat(0.0)).select(splat(f32::NEG_INFINITY), r);
    let r = x.simd_eq(splat(f32::INFINITY)).select(x, r);
    let r = x.simd_eq(splat(0.0)).select(x, r); // keeps -0
    (u.simd_lt(splat(0.0)) | x.is_nan()).select(splat(f32::NAN), r)
}
