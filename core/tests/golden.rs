//! Accuracy against the independent high-precision reference in `tests/golden/`
//! (regenerate with `python3 tools/golden/gen_golden.py`).
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

mod common;
use common::{parse_dd, rows, Format, Worst};
use nonexp_core::inverse::optical_depth;
use nonexp_core::kernel::{d_tau, transmittance};
use nonexp_core::lambert_w::{lambert_w0, wright_omega};

fn sweep1<T: std::str::FromStr + Copy + Into<f64>>(
    file: &str,
    format: Format,
    f: impl Fn(T) -> T,
) -> Worst
where
    <T as std::str::FromStr>::Err: std::fmt::Debug,
{
    let mut worst = Worst::default();
    for r in rows(file) {
        let x: T = r[0].parse().unwrap();
        let exact = parse_dd(&r[1]);
        let got: f64 = f(x).into();
        worst.record(format.ulp_error(got, exact), || {
            format!("x={} got={got:e} want={}", r[0], r[1])
        });
    }
    worst
}

fn sweep2<T: std::str::FromStr + Copy + Into<f64>>(
    file: &str,
    format: Format,
    f: impl Fn(T, T) -> T,
) -> Worst
where
    <T as std::str::FromStr>::Err: std::fmt::Debug,
{
    let mut worst = Worst::default();
    for r in rows(file) {
        let a: T = r[0].parse().unwrap();
        let b: T = r[1].parse().unwrap();
        let exact = parse_dd(&r[2]);
        let got: f64 = f(a, b).into();
        worst.record(format.ulp_error(got, exact), || {
            format!("a={} b={} got={got:e} want={}", r[0], r[1], r[2])
        });
    }
    worst
}

fn check(name: &str, worst: Worst, bound: f64) {
    println!(
        "{name}: max {:.3} ulp over {} rows (mean {:.3}) at {}",
        worst.max,
        worst.count,
        worst.sum / worst.count as f64,
        worst.at
    );
    assert!(worst.count > 1000, "{name}: too few rows");
    assert!(worst.max <= bound, "{name}: {:.3} ulp > {bound} at {}", worst.max, worst.at);
}

#[test]
fn lambert_w0_f64_within_4_ulp() {
    check("W0 f64", sweep1::<f64>("w0_f64.csv", Format::F64, lambert_w0), 4.0);
}

#[test]
fn lambert_w0_f32_within_2_ulp() {
    check("W0 f32", sweep1::<f32>("w0_f32.csv", Format::F32, lambert_w0), 2.0);
}

#[test]
fn wright_omega_f64_within_4_ulp() {
    check("omega f64", sweep1::<f64>("omega_f64.csv", Format::F64, wright_omega), 4.0);
}

#[test]
fn wright_omega_f32_within_2_ulp() {
    check("omega f32", sweep1::<f32>("omega_f32.csv", Format::F32, wright_omega), 2.0);
}

#[test]
fn kernel_f32_within_2_ulp() {
    check("kernel f32", sweep2::<f32>("kernel_f32.csv", Format::F32, transmittance), 2.0);
}

#[test]
fn kernel_f64_within_4_ulp() {
    check("kernel f64", sweep2::<f64>("kernel_f64.csv", Format::F64, transmittance), 4.0);
}

#[test]
fn inverse_f32_within_2_ulp() {
    check("inverse f32", sweep2::<f32>("inverse_f32.csv", Format::F32, optical_depth), 2.0);
}

#[test]
fn inverse_f64_within_4_ulp() {
    check("inverse f64", sweep2::<f64>("inverse_f64.csv", Format::F64, optical_depth), 4.0);
}

#[test]
fn inverse_out_of_domain_is_nan() {
    let rows = rows("inverse_domain.csv");
    assert!(rows.len() > 100);
    for r in rows {
        let (y, g): (f64, f64) = (r[0].parse().unwrap(), r[1].parse().unwrap());
        assert_eq!(r[2], "nan");
        assert!(optical_depth(y, g).is_nan(), "f64 y={y} g={g}");
        assert!(
            optical_depth(y as f32, g as f32).is_nan()
                || (0.0..=1.0).contains(&(y as f32)) && (0.0..=1.0).contains(&(g as f32)),
            "f32 y={y} g={g}"
        );
    }
}

/// The `lambert_w` crate (Fukushima's minimax approximations) on the same sweeps, as a peer.
/// Ours must be at least as accurate; the numbers are reported in the README.
#[test]
fn lambert_w0_at_least_as_accurate_as_the_lambert_w_crate() {
    let ours64 = sweep1::<f64>("w0_f64.csv", Format::F64, lambert_w0);
    // The peer returns NaN for the float nearest -1/e (just below -1/e); grant it our convention
    // there so the comparison is about accuracy.
    let peer64 = sweep1::<f64>("w0_f64.csv", Format::F64, |x| {
        if x == -0.36787944117144233 {
            -1.0
        } else {
            lambert_w::lambert_w0(x)
        }
    });
    let ours32 = sweep1::<f32>("w0_f32.csv", Format::F32, lambert_w0);
    let peer32 = sweep1::<f32>("w0_f32.csv", Format::F32, |x| {
        if x == -0.36787945 {
            -1.0
        } else {
            lambert_w::lambert_w0f(x)
        }
    });
    println!(
        "W0 f64: ours {:.3} ulp, lambert_w {:.3} ulp at {}",
        ours64.max, peer64.max, peer64.at
    );
    println!(
        "W0 f32: ours {:.3} ulp, lambert_w {:.3} ulp at {}",
        ours32.max, peer32.max, peer32.at
    );
    assert!(ours64.max <= peer64.max && ours32.max <= peer32.max);
}

/// f32 round trip `f(f^-1(y)) = y` on the golden inputs: within 2 ulp of `y` where one ulp of
/// the depth moves `f` by at most half an ulp of `y` (there `f` is invertible at f32
/// resolution), and within 2 ulp plus that movement everywhere.
#[test]
fn inverse_f32_round_trip_within_2_ulp() {
    let (mut invertible, mut everywhere) = (Worst::default(), Worst::default());
    for r in rows("inverse_f32.csv") {
        let (y, g): (f32, f32) = (r[0].parse().unwrap(), r[1].parse().unwrap());
        if y == 0.0 {
            continue;
        }
        let tau = optical_depth(y, g);
        let back = transmittance(tau, g);
        let ulp_y = Format::F32.ulp(common::Dd::new(f64::from(y)));
        let err = (f64::from(back) - f64::from(y)).abs() / ulp_y;
        let ulp_tau = Format::F32.ulp(common::Dd::new(f64::from(tau)));
        let slope = f64::from(d_tau(tau, g).abs().max(d_tau(tau - tau * f32::EPSILON, g).abs()));
        let movement = slope * ulp_tau / ulp_y;
        let at = || format!("y={y} g={g} tau={tau} back={back} movement={movement:.2}");
        everywhere.record(err - movement, at);
        if movement <= 0.5 {
            invertible.record(err, at);
        }
    }
    println!(
        "f32 round trip where invertible: max {:.3} ulp over {} rows at {}",
        invertible.max, invertible.count, invertible.at
    );
    println!("f32 round trip everywhere, minus one depth ulp's movement: max {:.3} ulp over {} rows at {}", everywhere.max, everywhere.count, everywhere.at);
    assert!(invertible.count > 1000 && invertible.max <= 2.0);
    assert!(everywhere.max <= 2.0);
}
