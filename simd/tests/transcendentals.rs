//! The lane transcendentals measured against `f64` (std, treated as exact for f32) over dense
//! strided sweeps of every f32 range that matters, plus the special values.
//!
//! Run with `--nocapture` to see the measured maxima.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

mod common;
use common::{show, ulp_err, Worst};
use nonexp_core::Real;
use nonexp_simd::F32x8;
use wide::f32x8;

/// Every `stride`-th f32 bit pattern from `lo` to `hi` (both non-negative), with sign `sign`.
fn strided(lo: f32, hi: f32, stride: u32, negative: bool) -> Vec<f32> {
    let (a, b) = (lo.to_bits(), hi.to_bits());
    let mut v: Vec<f32> = (a..=b).step_by(stride as usize).map(f32::from_bits).collect();
    v.push(hi);
    if negative {
        v.iter_mut().for_each(|x| *x = -*x);
    }
    v
}

fn measure(
    name: &str,
    xs: &[f32],
    lanes: impl Fn(F32x8) -> F32x8,
    reference: impl Fn(f64) -> f64,
) -> Worst {
    let mut worst = Worst::default();
    for chunk in xs.chunks(8) {
        let mut a = [chunk[0]; 8];
        a[..chunk.len()].copy_from_slice(chunk);
        let got = lanes(F32x8::from(a)).to_array();
        for i in 0..chunk.len() {
            let want = reference(f64::from(a[i]));
            let err = ulp_err(got[i], want);
            worst.record(err, || format!("x={:e} got={:e} want={want:e}", a[i], got[i]));
        }
    }
    println!("{name:>22}: max {:.3} ulp over {} inputs at {}", worst.max, worst.count, worst.at);
    worst
}

const STRIDE: u32 = 61;

/// Kahan's expm1 on wide's exp and ln (the alternative measured against ours).
fn kahan_exp_m1(x: f32x8) -> f32x8 {
    let u = x.exp();
    let um1 = u - f32x8::ONE;
    let general = um1 * (x / u.ln());
    let big = u.simd_eq(f32x8::splat(f32::INFINITY));
    let r = (um1.simd_eq(-f32x8::ONE) | big).select(um1, general);
    u.simd_eq(f32x8::ONE).select(x, r)
}

/// Kahan's log1p on wide's ln.
fn kahan_ln_1p(x: f32x8) -> f32x8 {
    let u = x + f32x8::ONE;
    let ln_u = u.ln();
    let r = u.simd_eq(f32x8::splat(f32::INFINITY)).select(ln_u, ln_u * (x / (u - f32x8::ONE)));
    u.simd_eq(f32x8::ONE).select(x, r)
}

fn specials() -> Vec<f32> {
    vec![
        0.0,
        -0.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        1.0,
        -1.0,
        f32::MIN_POSITIVE,
        -f32::MIN_POSITIVE,
        f32::from_bits(1),
        -f32::from_bits(1),
        f32::MAX,
        -f32::MAX,
        88.72283,
        88.72284,
        88.723,
        -87.33654,
        -103.27893,
        -103.97208,
        -104.0,
        0.346_573_6,
        -0.346_573_6,
    ]
}

fn check_specials(
    name: &str,
    lanes: impl Fn(F32x8) -> F32x8,
    reference: impl Fn(f64) -> f64,
    bound: f64,
) {
    let xs = specials();
    let w = measure(&format!("{name} specials"), &xs, &lanes, &reference);
    assert!(w.max <= bound, "{name} specials: {} at {}", w.max, w.at);
    // NaN-ness and signed zeros lane by lane.
    for chunk in xs.chunks(8) {
        let mut a = [chunk[0]; 8];
        a[..chunk.len()].copy_from_slice(chunk);
        let got = lanes(F32x8::from(a)).to_array();
        for i in 0..chunk.len() {
            let want = reference(f64::from(a[i]));
            assert_eq!(got[i].is_nan(), want.is_nan(), "{name} NaN-ness at {}", show(&a));
            if want == 0.0 {
                assert_eq!(
                    got[i].is_sign_negative(),
                    want.is_sign_negative(),
                    "{name}({:e}) = {:e}, want {want:e}",
                    a[i],
                    got[i]
                );
            }
        }
    }
}

#[test]
fn exp_within_1_ulp() {
    let mut xs = strided(0.0, 89.0, STRIDE, false);
    xs.extend(strided(0.0, 104.0, STRIDE, true));
    let w = measure("exp", &xs, Real::exp, f64::exp);
    measure("wide exp", &xs, |x| F32x8(x.0.exp()), f64::exp);
    assert!(w.max <= 1.0, "exp: {} at {}", w.max, w.at);
    check_specials("exp", Real::exp, f64::exp, 1.0);
}

#[test]
fn ln_within_1_ulp() {
    // Every positive f32 (subnormals included), strided.
    let xs = strided(0.0, f32::MAX, STRIDE, false);
    let w = measure("ln", &xs, Real::ln, f64::ln);
    let normal = strided(f32::MIN_POSITIVE, f32::MAX, STRIDE, false);
    measure("wide ln (normal x)", &normal, |x| F32x8(x.0.ln()), f64::ln);
    assert!(w.max <= 1.0, "ln: {} at {}", w.max, w.at);
    let subnormals = strided(0.0, f32::MIN_POSITIVE, 7, false);
    let w = measure("ln subnormal", &subnormals, Real::ln, f64::ln);
    assert!(w.max <= 1.0, "ln subnormal: {} at {}", w.max, w.at);
    let mut neg = strided(f32::from_bits(1), f32::MAX, 9973, true);
    neg.push(f32::NEG_INFINITY);
    for x in neg {
        assert!(F32x8::splat(f64::from(x)).ln().to_array()[0].is_nan(), "ln({x:e}) not NaN");
    }
    check_specials("ln", Real::ln, f64::ln, 1.0);
}

#[test]
fn exp_m1_within_1_ulp() {
    let mut xs = strided(0.0, 89.0, STRIDE, false);
    xs.extend(strided(0.0, 104.0, STRIDE, true));
    let w = measure("exp_m1", &xs, Real::exp_m1, f64::exp_m1);
    // For comparison only: wide's own exp_m1 (exp(x) - 1 outside |x| < ln2/2) and Kahan's
    // (u - 1) x / ln u on wide's exp and ln.
    measure("wide exp_m1", &xs, |x| F32x8(x.0.exp_m1()), f64::exp_m1);
    measure("Kahan on wide exp/ln", &xs, |x| F32x8(kahan_exp_m1(x.0)), f64::exp_m1);
    assert!(w.max <= 1.0, "exp_m1: {} at {}", w.max, w.at);
    check_specials("exp_m1", Real::exp_m1, f64::exp_m1, 1.0);
}

#[test]
fn exp_and_exp_m1_equal_the_separate_functions_bitwise() {
    let mut xs = strided(0.0, 89.0, STRIDE, false);
    xs.extend(strided(0.0, 104.0, STRIDE, true));
    xs.extend(specials());
    for chunk in xs.chunks(8) {
        let mut a = [chunk[0]; 8];
        a[..chunk.len()].copy_from_slice(chunk);
        let x = F32x8::from(a);
        let (e, em1) = x.exp_and_exp_m1();
        let (e, em1, want_e, want_em1) =
            (e.to_array(), em1.to_array(), x.exp().to_array(), x.exp_m1().to_array());
        for i in 0..8 {
            assert_eq!(e[i].to_bits(), want_e[i].to_bits(), "exp({:e})", a[i]);
            assert_eq!(em1[i].to_bits(), want_em1[i].to_bits(), "exp_m1({:e})", a[i]);
        }
    }
}

#[test]
fn ln_1p_within_1_ulp() {
    let mut xs = strided(0.0, f32::MAX, STRIDE, false);
    xs.extend(strided(0.0, 1.0, STRIDE, true));
    let w = measure("ln_1p", &xs, Real::ln_1p, f64::ln_1p);
    measure("wide ln_1p", &xs, |x| F32x8(x.0.ln_1p()), f64::ln_1p);
    measure("Kahan on wide ln", &xs, |x| F32x8(kahan_ln_1p(x.0)), f64::ln_1p);
    assert!(w.max <= 1.0, "ln_1p: {} at {}", w.max, w.at);
    check_specials("ln_1p", Real::ln_1p, f64::ln_1p, 1.0);
    for x in [-1.5_f32, -2.0, -1e30, f32::NEG_INFINITY] {
        assert!(F32x8::splat(f64::from(x)).ln_1p().to_array()[0].is_nan(), "ln_1p({x:e}) not NaN");
    }
}

#[test]
fn sqrt_is_correctly_rounded() {
    let xs = strided(0.0, f32::MAX, 997, false);
    let w = measure("sqrt", &xs, Real::sqrt, f64::sqrt);
    assert!(w.max <= 0.5, "sqrt: {} at {}", w.max, w.at);
}

#[test]
fn min_max_return_the_other_operand_for_nan() {
    let nan = f32::NAN;
    let a = F32x8::from([1.0, nan, nan, -2.0, 0.5, f32::INFINITY, -0.0, 3.0]);
    let b = F32x8::from([nan, 2.0, nan, -3.0, 0.25, 1.0, 1.0, f32::NEG_INFINITY]);
    let mn = a.min(b).to_array();
    let mx = a.max(b).to_array();
    assert_eq!(mn[0], 1.0);
    assert_eq!(mn[1], 2.0);
    assert!(mn[2].is_nan());
    assert_eq!(&mn[3..], &[-3.0, 0.25, 1.0, -0.0, f32::NEG_INFINITY]);
    assert_eq!(mx[0], 1.0);
    assert_eq!(mx[1], 2.0);
    assert!(mx[2].is_nan());
    assert_eq!(&mx[3..], &[-2.0, 0.5, f32::INFINITY, 1.0, 3.0]);
    // Same as the scalar core impl (f32::min/max) lane by lane.
    let (aa, bb) = (a.to_array(), b.to_array());
    for i in 0..8 {
        let (s_mn, s_mx) = (Real::min(aa[i], bb[i]), Real::max(aa[i], bb[i]));
        assert!(s_mn == mn[i] || (s_mn.is_nan() && mn[i].is_nan()));
        assert!(s_mx == mx[i] || (s_mx.is_nan() && mx[i].is_nan()));
    }
}

#[test]
fn masks_select_any_all() {
    let a = F32x8::from([0.0, 1.0, 2.0, f32::NAN, 4.0, 5.0, 6.0, 7.0]);
    let m = a.lt(F32x8::splat(3.0));
    assert_eq!(m.to_array(), [true, true, true, false, false, false, false, false]);
    assert_eq!(m.to_bitmask(), 0b0000_0111);
    assert!(F32x8::any(m));
    assert!(!F32x8::all(m));
    assert!(F32x8::all(m | !m));
    assert!(!F32x8::any(m & !m));
    assert_eq!(a.is_nan().to_bitmask(), 0b0000_1000);
    assert_eq!(a.ge(a).to_bitmask(), 0b1111_0111, "NaN compares false");
    let s = F32x8::select(m, F32x8::splat(-1.0), a).to_array();
    assert_eq!(&s[..3], &[-1.0; 3]);
    assert!(s[3].is_nan());
    assert_eq!(&s[4..], &[4.0, 5.0, 6.0, 7.0]);
    assert_eq!(nonexp_simd::M32x8::from_array(m.to_array()), m);
}

#[test]
fn mul_add_fuses_exactly_when_fma_is_enabled() {
    // (1 + 2^-12)^2 - (1 + 2^-11) = 2^-24: lost by two roundings, kept by one.
    let x = F32x8::splat(1.0 + 2f64.powi(-12));
    let r = x.mul_add(x, F32x8::splat(-(1.0 + 2f64.powi(-11)))).to_array()[0];
    if cfg!(target_feature = "fma") {
        assert_eq!(r, 2f32.powi(-24));
    } else {
        assert_eq!(r, 0.0);
    }
}

/// Every f32 input (2^32 of them) through each function, on all cores (four minutes on two) in
/// release. `cargo test -p nonexp-simd --release --test transcendentals -- --ignored --nocapture`
#[test]
#[ignore = "exhaustive: run by hand"]
fn exhaustive() {
    type Lane = fn(F32x8) -> F32x8;
    type Reference = fn(f64) -> f64;
    let cases: [(&str, Lane, Reference); 4] = [
        ("exp", Real::exp, f64::exp),
        ("exp_m1", Real::exp_m1, f64::exp_m1),
        ("ln", Real::ln, f64::ln),
        ("ln_1p", Real::ln_1p, f64::ln_1p),
    ];
    let threads = std::thread::available_parallelism().map_or(4, |n| n.get()) as u64;
    for (name, lanes, reference) in cases {
        let per = (1u64 << 32).div_ceil(threads);
        let worst = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    scope.spawn(move || {
                        let mut worst = Worst::default();
                        let (lo, hi) = (t * per, ((t + 1) * per).min(1 << 32));
                        let mut bits = lo;
                        while bits < hi {
                            let a: [f32; 8] = std::array::from_fn(|i| {
                                f32::from_bits((bits + i as u64).min(hi - 1) as u32)
                            });
                            let got = lanes(F32x8::from(a)).to_array();
                            for i in 0..8 {
                                let want = reference(f64::from(a[i]));
                                let err = ulp_err(got[i], want);
                                worst.record(err, || {
                                    format!("x={:e} got={:e} want={want:e}", a[i], got[i])
                                });
                            }
                            bits += 8;
                        }
                        worst
                    })
                })
                .collect();
            let mut all = Worst::default();
            for h in handles {
                all.merge(&h.join().unwrap());
            }
            all
        });
        println!("{name:>8}: max {:.4} ulp over all 2^32 inputs at {}", worst.max, worst.at);
        assert!(worst.max <= 1.0, "{name}: {} at {}", worst.max, worst.at);
    }
}
