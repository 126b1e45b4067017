//! Where the published inversions fail and ours does not, measured on the independent golden
//! sweep (`tests/golden/inverse_f32.csv`) and on the cases DESIGN.md names.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

mod common;
use common::{parse_dd, rows, Format};
use nonexp_core::inverse::optical_depth;
use nonexp_core::kernel::transmittance;
use nonexp_core::reference::{closed_form, newton};

/// Max ulp error of `method` over the golden f32 inverse sweep, and the fraction of non-finite
/// results where the reference is finite.
fn sweep(method: impl Fn(f32, f32) -> f32) -> (f64, f64) {
    let mut max = 0.0f64;
    let (mut nonfinite, mut n) = (0usize, 0usize);
    for r in rows("inverse_f32.csv") {
        let (y, g): (f32, f32) = (r[0].parse().unwrap(), r[1].parse().unwrap());
        let exact = parse_dd(&r[2]);
        if !exact.hi.is_finite() {
            continue;
        }
        n += 1;
        let got = method(y, g);
        if !got.is_finite() {
            nonfinite += 1;
            continue;
        }
        max = max.max(Format::F32.ulp_error(f64::from(got), exact));
    }
    (max, nonfinite as f64 / n as f64)
}

#[test]
fn newton_5_fails_where_ours_does_not() {
    let (ours, ours_nonfinite) = sweep(optical_depth::<f32>);
    let (newton5, _) = sweep(|y, g| newton(y, g, 5));
    println!("golden f32 sweep: ours {ours:.3} ulp, Newton-5 {newton5:.3e} ulp");
    assert!(ours <= 1.0 && ours_nonfinite == 0.0);
    assert!(newton5 > 1e5, "Newton-5 max error {newton5} ulp");

    // DESIGN.md: y = 1.06e-3, g = 0.134 round-trips to 2.9e-3 under Newton-5 (a 2.8x error).
    let (y, g) = (1.06e-3_f32, 0.134_f32);
    let newton_trip = (transmittance(newton(y, g, 5), g) - y).abs();
    let ours_trip = (transmittance(optical_depth(y, g), g) - y).abs();
    println!("round trip at y={y} g={g}: Newton-5 {newton_trip:e}, ours {ours_trip:e}");
    assert!(newton_trip > 1e-3);
    assert!(ours_trip <= 2.0 * f32::EPSILON * y);
}

#[test]
fn literal_closed_form_fails_near_gamma_one_and_y_one() {
    let (closed, _) = sweep(closed_form::<f32>);
    println!("golden f32 sweep: closed form {closed:.3e} ulp (finite results only)");
    assert!(closed > 1e5);

    // Non-finite for a large share of inputs as g -> 1 (B e^-A overflows in f32).
    let mut state = 0x9e3779b97f4a7c15u64;
    let mut uniform = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    let (mut closed_bad, mut ours_bad, n) = (0, 0, 20_000);
    for _ in 0..n {
        let g = 1.0 - 0.02 * uniform();
        let y = uniform().max(f32::MIN_POSITIVE);
        if !closed_form(y, g).is_finite() {
            closed_bad += 1;
        }
        if !optical_depth(y, g).is_finite() {
            ours_bad += 1;
        }
    }
    println!("g in (0.98, 1]: closed form non-finite {closed_bad}/{n}, ours {ours_bad}/{n}");
    assert!(closed_bad as f64 / n as f64 > 0.05);
    assert_eq!(ours_bad, 0);

    // y -> 1: A + W0(...) cancels (the depth is about 2(1-y)/(1+g)); reference: the f64 path,
    // which the golden tests hold within 2 ulp of f64.
    let (y, g) = (1.0 - 2f32.powi(-20), 0.5f32);
    let expected = optical_depth(f64::from(y), f64::from(g));
    let rel = |v: f32| (f64::from(v) - expected).abs() / expected;
    println!(
        "y = 1 - 2^-20: closed form rel err {:e}, ours {:e}",
        rel(closed_form(y, g)),
        rel(optical_depth(y, g))
    );
    assert!(rel(closed_form(y, g)) > 1e-3);
    assert!(rel(optical_depth(y, g)) <= f64::from(f32::EPSILON));
}
