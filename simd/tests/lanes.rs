//! The core's functions on eight `F32x8` lanes against the scalar core, lane by lane: the `f64`
//! API is the reference (its error, a few f64 ulp, is nothing in f32 ulp), the `f32` API (within
//! about 1 ulp of exact) is compared as a second check.
//!
//! Each sweep runs twice, once in input order (lanes of a batch mostly share a regime, so the
//! core's `if R::any(..)` skips) and once shuffled (every batch mixes regimes, NaN and
//! out-of-range lanes); the lane results must be bitwise the same both ways.
//!
//! Run with `--nocapture` to see the measured maxima per function and regime.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

mod common;
use std::collections::BTreeMap;

use common::{next_down, next_up, nudge, show, ulp_dist, ulp_err, Rng, Worst};
use nonexp_core::{inverse, kernel, lambert_w, step};
use nonexp_simd::lanes::{lambert_w0_x8, optical_depth_x8, step_x8, transmittance_x8};

/// `e^-2` as the core uses it.
const E_M2: f64 = 0.1353352832366127;

/// A function of `N` f32 arguments in three implementations, and how to measure it.
struct Case<'a, const N: usize> {
    name: &'a str,
    lanes: &'a dyn Fn([[f32; 8]; N]) -> [f32; 8],
    scalar32: &'a dyn Fn([f32; N]) -> f32,
    scalar64: &'a dyn Fn([f64; N]) -> f64,
    /// Regime label of an input, for the per-regime report.
    regime: &'a dyn Fn([f32; N]) -> &'static str,
    /// The unit errors are measured in, given the input and the exact result (default: one f32
    /// ulp of the result).
    unit: Option<&'a dyn Fn([f32; N], f64) -> f64>,
}

#[derive(Default)]
struct Report {
    vs_f64: BTreeMap<&'static str, Worst>,
    /// Distance to the f32 API: f32 steps, or the case's unit if it has one.
    vs_f32: BTreeMap<&'static str, Worst>,
    /// Largest |lanes - f64| among finite results.
    max_abs: Worst,
    nan_mismatch: Vec<String>,
    total: usize,
}

impl Report {
    fn max_vs_f64(&self) -> (f64, String) {
        let mut all = Worst::default();
        self.vs_f64.values().for_each(|w| all.merge(w));
        (all.max, all.at)
    }
    fn max_vs_f32(&self) -> (f64, String) {
        let mut all = Worst::default();
        self.vs_f32.values().for_each(|w| all.merge(w));
        (all.max, all.at)
    }
}

fn eval_batches<const N: usize>(case: &Case<N>, inputs: &[[f32; N]]) -> Vec<f32> {
    let mut out = Vec::with_capacity(inputs.len());
    for chunk in inputs.chunks(8) {
        let mut args = [[0.0_f32; 8]; N];
        for (lane, x) in chunk.iter().chain(std::iter::repeat(&chunk[0])).take(8).enumerate() {
            for j in 0..N {
                args[j][lane] = x[j];
            }
        }
        let got = (case.lanes)(args);
        out.extend_from_slice(&got[..chunk.len()]);
    }
    out
}

fn run<const N: usize>(case: &Case<N>, inputs: &[[f32; N]]) -> Report {
    let in_order = eval_batches(case, inputs);
    let mut idx: Vec<usize> = (0..inputs.len()).collect();
    Rng::new(0x5eed_0000 + inputs.len() as u64).shuffle(&mut idx);
    let shuffled_inputs: Vec<[f32; N]> = idx.iter().map(|&i| inputs[i]).collect();
    let shuffled = eval_batches(case, &shuffled_inputs);
    for (k, &i) in idx.iter().enumerate() {
        let (a, b) = (in_order[i], shuffled[k]);
        assert!(
            (a.is_nan() && b.is_nan()) || a.to_bits() == b.to_bits(),
            "{}: lane result depends on the other lanes at ({}): {a:e} vs {b:e}",
            case.name,
            show(&inputs[i])
        );
    }

    let mut rep = Report { total: inputs.len(), ..Report::default() };
    for (x, &got) in inputs.iter().zip(&in_order) {
        let want64 = (case.scalar64)(x.map(f64::from));
        let want32 = (case.scalar32)(*x);
        let label = (case.regime)(*x);
        if got.is_nan() != want64.is_nan() || got.is_nan() != want32.is_nan() {
            if rep.nan_mismatch.len() < 10 {
                rep.nan_mismatch
                    .push(format!("({}) lanes {got:e}, f32 {want32:e}, f64 {want64:e}", show(x)));
            }
            continue;
        }
        let (err, err32) = match case.unit {
            Some(unit) if got.is_finite() && want64.is_finite() => {
                let u = unit(*x, want64);
                ((f64::from(got) - want64).abs() / u, (got - want32).abs() as f64 / u)
            }
            _ => (ulp_err(got, want64), ulp_dist(got, want32) as f64),
        };
        rep.vs_f64
            .entry(label)
            .or_default()
            .record(err, || format!("({}) lanes {got:e}, f64 {want64:e}", show(x)));
        rep.vs_f32
            .entry(label)
            .or_default()
            .record(err32, || format!("({}) lanes {got:e}, f32 {want32:e}", show(x)));
        if got.is_finite() && want64.is_finite() {
            rep.max_abs.record((f64::from(got) - want64).abs(), || {
                format!("({}) lanes {got:e}, f64 {want64:e}", show(x))
            });
        }
    }
    rep
}

/// Runs, prints and asserts: NaN-ness agrees everywhere, error vs f64 within `tol64` (in the
/// case's unit), distance to the f32 API within `tol32` f32 steps.
fn check<const N: usize>(case: &Case<N>, inputs: &[[f32; N]], tol64: f64, tol32: f64) -> Report {
    let rep = run(case, inputs);
    let unit = if case.unit.is_some() { "units" } else { "ulp" };
    println!("== {} ({} inputs, {} batches of 8)", case.name, rep.total, rep.total.div_ceil(8));
    for (label, w) in &rep.vs_f64 {
        let w32 = &rep.vs_f32[label];
        println!(
            "   {label:<20} vs f64 {:>6.3} {unit} ({} inputs) at {}\n   {:<20} vs f32 {:>6.3} {unit} at {}",
            w.max, w.count, w.at, "", w32.max, w32.at
        );
    }
    let (m64, at64) = rep.max_vs_f64();
    let (m32, at32) = rep.max_vs_f32();
    println!("   overall: {m64:.3} {unit} vs f64 (tolerance {tol64}), {m32:.3} vs f32 (tolerance {tol32})");
    println!("   largest absolute error vs f64: {:e} at {}", rep.max_abs.max, rep.max_abs.at);
    assert!(
        rep.nan_mismatch.is_empty(),
        "{}: NaN-ness differs: {:#?}",
        case.name,
        rep.nan_mismatch
    );
    assert!(m64 <= tol64, "{}: {m64} {unit} vs f64 > {tol64} at {at64}", case.name);
    assert!(m32 <= tol32, "{}: {m32} {unit} vs f32 > {tol32} at {at32}", case.name);
    rep
}

/// A tighter bound for one regime of a report.
fn check_regime(rep: &Report, name: &str, regime: &str, tol64: f64) {
    let w = &rep.vs_f64[regime];
    assert!(w.max <= tol64, "{name} [{regime}]: {} > {tol64} at {}", w.max, w.at);
}

// ---------------------------------------------------------------------------------------------
// Inputs

/// Modes: the ends, next to them, a grid, and invalid values.
fn gammas() -> Vec<f32> {
    let mut g = vec![
        0.0,
        -0.0,
        f32::from_bits(1),
        1e-40,
        f32::MIN_POSITIVE,
        1e-30,
        2f32.powi(-24),
        1e-6,
        1e-4,
        1e-3,
        0.01,
        0.05,
        0.99,
        0.999,
        0.9999,
        1.0 - 2f32.powi(-23),
        next_down(1.0),
        1.0,
    ];
    g.extend((1..32).map(|i| i as f32 / 32.0));
    g.extend([-1e-38, -1e-7, -1.0, next_up(1.0), 2.0, f32::INFINITY, f32::NEG_INFINITY, f32::NAN]);
    g
}

/// Transmittances (or `y`): 0, 1, near 1, near 1/2, a grid, powers of two and ten down into the
/// subnormals, and invalid values.
fn transmittances(grid: usize) -> Vec<f32> {
    let mut y = vec![
        0.0,
        -0.0,
        1.0,
        0.5,
        0.25,
        0.1,
        1e-45,
        3e-45,
        1e-42,
        1e-40,
        next_down(f32::MIN_POSITIVE),
    ];
    y.push(f32::MIN_POSITIVE);
    y.extend((0..=grid).map(|i| i as f32 / grid as f32));
    y.extend((1..=64).map(|k| 1.0 - k as f32 * 2f32.powi(-24)));
    y.extend((1..=16).map(|k| 1.0 - k as f32 * 2f32.powi(-16)));
    y.extend((-8..=8).map(|k| nudge(0.5, k)));
    y.extend(
        (0..=149).map(|k| 2f32.powi(-k.min(126)) * if k > 126 { 2f32.powi(126 - k) } else { 1.0 }),
    );
    y.extend((0..=149).map(|k| 1.5 * 2f64.powi(-k) as f32));
    y.extend((0..=180).map(|e| 10f64.powf(-e as f64 / 4.0) as f32));
    y.extend([
        -1e-45,
        -1e-7,
        -1.0,
        next_up(1.0),
        1.5,
        2.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
    ]);
    y
}

/// `y` next to the kink `g e^-2` of each mode.
fn kink_points(gs: &[f32], radius: i32) -> Vec<[f32; 2]> {
    let mut v = Vec::new();
    for &g in gs {
        if !(g > 0.0 && g <= 1.0) {
            continue;
        }
        let y0 = (f64::from(g) * E_M2) as f32;
        v.extend((-radius..=radius).map(|k| [nudge(y0, k), g]));
        // The first few f32 steps either side are where the branch switches.
        v.extend([2.0, 0.5, 1.01, 0.99].map(|s| [(f64::from(g) * E_M2 * s) as f32, g]));
    }
    v
}

/// Random modes: uniform, and log-uniform towards 0 and towards 1.
fn random_gamma(rng: &mut Rng) -> f32 {
    match rng.next_u64() % 3 {
        0 => rng.uniform() as f32,
        1 => rng.log_uniform(40.0) as f32,
        _ => (1.0 - rng.log_uniform(24.0)) as f32,
    }
}

/// Random transmittances: uniform, log-uniform down into the subnormals, and close to 1.
fn random_transmittance(rng: &mut Rng) -> f32 {
    match rng.next_u64() % 3 {
        0 => rng.uniform() as f32,
        1 => rng.log_uniform(150.0) as f32,
        _ => (1.0 - rng.log_uniform(24.0)) as f32,
    }
}

const RANDOM: usize = 200_000;

fn product(a: &[f32], b: &[f32]) -> Vec<[f32; 2]> {
    a.iter().flat_map(|&x| b.iter().map(move |&y| [x, y])).collect()
}

fn in_unit(x: f32) -> bool {
    (0.0..=1.0).contains(&x)
}

// ---------------------------------------------------------------------------------------------

#[test]
fn transmittance_on_lanes() {
    let mut taus: Vec<f32> =
        vec![0.0, -0.0, 1e-45, 1e-40, 1e-30, 1e-10, 2f32.powi(-24), 1e-6, 1e-4];
    taus.extend((0..=1024).map(|i| i as f32 / 256.0));
    taus.extend((-32..=32).map(|k| nudge(2.0, k)));
    taus.extend((-60..=20).map(|e| 10f64.powf(f64::from(e) / 8.0) as f32));
    taus.extend([
        50.0, 80.0, 87.0, 88.0, 88.7, 89.0, 100.0, 103.0, 103.9, 104.0, 110.0, 150.0, 1e4, 1e10,
        3e38,
    ]);
    taus.extend([f32::INFINITY, -1e-45, -1e-7, -1.0, f32::NEG_INFINITY, f32::NAN]);
    let mut inputs = product(&taus, &gammas());
    let mut rng = Rng::new(1);
    inputs.extend((0..RANDOM).map(|_| [(rng.uniform() * 6.0) as f32, random_gamma(&mut rng)]));
    inputs.extend(
        (0..RANDOM / 4).map(|_| [(rng.log_uniform(60.0) * 100.0) as f32, random_gamma(&mut rng)]),
    );
    let case = Case {
        name: "kernel::transmittance",
        lanes: &|[t, g]| transmittance_x8(t, g),
        scalar32: &|[t, g]| kernel::transmittance(t, g),
        scalar64: &|[t, g]| kernel::transmittance(t, g),
        regime: &|[t, g]| match () {
            _ if !(t >= 0.0 && in_unit(g)) => "invalid",
            _ if t < 2.0 => "tau < 2",
            _ => "tau >= 2 (exp only)",
        },
        unit: None,
    };
    check(&case, &inputs, 2.5, 3.0);
}

#[test]
fn optical_depth_on_lanes() {
    let gs = gammas();
    let mut inputs = product(&transmittances(1024), &gs);
    inputs.extend(kink_points(&gs, 16));
    let mut rng = Rng::new(2);
    inputs.extend((0..RANDOM).map(|_| [random_transmittance(&mut rng), random_gamma(&mut rng)]));
    // Around the kink of random modes.
    inputs.extend((0..RANDOM / 4).map(|_| {
        let g = random_gamma(&mut rng);
        [(f64::from(g) * E_M2 * (1.0 + (rng.uniform() - 0.5) * 1e-3)) as f32, g]
    }));
    let case = Case {
        name: "inverse::optical_depth",
        lanes: &|[y, g]| optical_depth_x8(y, g),
        scalar32: &|[y, g]| inverse::optical_depth(y, g),
        scalar64: &|[y, g]| inverse::optical_depth(y, g),
        regime: &|[y, g]| match () {
            _ if !(in_unit(y) && in_unit(g)) => "invalid",
            _ if y == 0.0 => "y = 0",
            _ if f64::from(y) <= f64::from(g) * E_M2 => "tail y <= g e^-2",
            _ if g == 0.0 => "linear g = 0",
            _ if y >= 0.5 => "main, y >= 1/2",
            _ => "main, y < 1/2",
        },
        unit: None,
    };
    let rep = check(&case, &inputs, 3.5, 4.0);
    check_regime(&rep, case.name, "tail y <= g e^-2", 1.0);
    check_regime(&rep, case.name, "linear g = 0", 0.5);
}

#[test]
fn lambert_w0_on_lanes() {
    let x0 = -0.367_879_45_f32; // the f32 nearest -1/e (just below it)
    let mut xs: Vec<f32> =
        vec![x0, next_down(x0), -0.4, -1.0, f32::NEG_INFINITY, f32::NAN, 0.0, -0.0, f32::INFINITY];
    xs.extend((1..=2000).map(|k| nudge(x0, k)));
    xs.extend(
        (0..=120).map(|e| (-1.0 / std::f64::consts::E + 10f64.powf(-f64::from(e) / 15.0)) as f32),
    );
    let switch = (-0.5 / std::f64::consts::E) as f32; // where the branch-point series ends
    xs.extend((-64..=64).map(|k| nudge(switch, k)));
    xs.extend((-94..=2560).map(|i| i as f32 / 256.0));
    xs.extend((-360..=308).map(|e| 10f64.powf(f64::from(e) / 8.0) as f32));
    xs.extend((-360..=-8).map(|e| -(10f64.powf(f64::from(e) / 8.0) as f32)));
    xs.extend([1e-45, -1e-45, f32::MIN_POSITIVE, -f32::MIN_POSITIVE, f32::MAX, 1e30, 1e38]);
    let mut rng = Rng::new(4);
    xs.extend((0..RANDOM).map(|_| match rng.next_u64() % 3 {
        0 => (-1.0 / std::f64::consts::E + rng.log_uniform(40.0) * 0.6) as f32,
        1 => (rng.uniform() * 20.0 - 0.36) as f32,
        _ => rng.log_uniform(250.0).recip() as f32,
    }));
    let inputs: Vec<[f32; 1]> = xs.into_iter().map(|x| [x]).collect();
    let case = Case {
        name: "lambert_w::lambert_w0",
        lanes: &|[x]| lambert_w0_x8(x),
        scalar32: &|[x]| lambert_w::lambert_w0(x),
        scalar64: &|[x]| {
            // The f32 API maps the f32 nearest -1/e (which lies below -1/e) to -1; so does the
            // lane API. The f64 reference at that input is NaN: use -1 there too.
            if x == f64::from(-0.367_879_45_f32) {
                -1.0
            } else {
                lambert_w::lambert_w0(x)
            }
        },
        regime: &|[x]| match () {
            _ if x.is_nan() || f64::from(x) < -1.0 / std::f64::consts::E - 1e-9 => "invalid",
            _ if f64::from(x) + 1.0 / std::f64::consts::E < 0.5 / std::f64::consts::E => {
                "near branch point"
            }
            _ => "away from branch",
        },
        unit: None,
    };
    let rep = check(&case, &inputs, 6.5, 7.0);
    check_regime(&rep, case.name, "away from branch", 2.0);
}

/// The error unit of a step: one ulp of the result, plus (off the exact shortcuts) what rounding
/// the depths to f32 costs: `|f'(tau)| (tau_in + tau) 2^-24`, `tau_in = f^-1(t)`,
/// `tau = tau_in + sigma dt`. The lanes round `tau_in` and `tau` to f32 where the scalar f32 API
/// keeps them in f64; near `f = 0` in modes close to linear that term dominates the ulp.
fn step_unit([t, s, g]: [f32; 3], exact: f64) -> f64 {
    let (t, s, g) = (f64::from(t), f64::from(s), f64::from(g));
    let plain = common::ulp_f32(exact);
    if t <= g * E_M2 || g == 1.0 || g == 0.0 || t == 0.0 {
        return plain;
    }
    let tau_in = inverse::optical_depth(t, g);
    let tau = tau_in + s;
    plain + kernel::d_tau(tau, g).abs() * (tau_in + tau) * 2f64.powi(-24)
}

/// The step's sweep: every transmittance x depth x mode of the grids, points around the kink,
/// random inputs.
fn step_inputs() -> Vec<[f32; 3]> {
    let gs = gammas();
    let ts = transmittances(128);
    let sdts: Vec<f32> = vec![
        0.0,
        -0.0,
        1e-45,
        1e-30,
        1e-7,
        1e-4,
        1e-3,
        0.01,
        0.05,
        0.1,
        0.3,
        0.5,
        1.0,
        1.5,
        1.999,
        2.0,
        2.5,
        4.0,
        10.0,
        50.0,
        100.0,
        1e10,
        f32::INFINITY,
        -1e-7,
        -1.0,
        f32::NAN,
    ];
    let mut inputs: Vec<[f32; 3]> = Vec::new();
    for &t in &ts {
        for &s in &sdts {
            for &g in &gs {
                inputs.push([t, s, g]);
            }
        }
    }
    for [y, g] in kink_points(&gs, 8) {
        for &s in &sdts {
            inputs.push([y, s, g]);
        }
    }
    let mut rng = Rng::new(3);
    inputs.extend((0..RANDOM).map(|_| {
        let s = if rng.next_u64().is_multiple_of(2) {
            rng.uniform() * 4.0
        } else {
            rng.log_uniform(30.0)
        };
        [random_transmittance(&mut rng), s as f32, random_gamma(&mut rng)]
    }));
    inputs
}

#[test]
fn step_on_lanes() {
    let inputs = step_inputs();
    let case = Case {
        name: "step::step",
        lanes: &|[t, s, g]| step_x8(t, s, g),
        scalar32: &|[t, s, g]| step::step(t, s, g),
        scalar64: &|[t, s, g]| step::step(t, s, g),
        regime: &|[t, s, g]| match () {
            _ if !(in_unit(t) && in_unit(g) && s >= 0.0) => "invalid",
            _ if f64::from(t) <= f64::from(g) * E_M2 || g == 1.0 => "exponential",
            _ if g == 0.0 => "linear",
            _ => "general",
        },
        unit: Some(&step_unit),
    };
    let rep = check(&case, &inputs, 2.5, 3.0);
    check_regime(&rep, case.name, "exponential", 2.0);
    check_regime(&rep, case.name, "linear", 0.5);
    let abs_tol = 4.0 * 2f64.powi(-24);
    assert!(
        rep.max_abs.max <= abs_tol,
        "step: absolute error {:e} > {abs_tol:e} at {}",
        rep.max_abs.max,
        rep.max_abs.at
    );
}

/// One call whose lanes take different regimes, with the results spelled out.
#[test]
fn mixed_regimes_in_one_call() {
    let nan = f32::NAN;
    let close = |lanes: [f32; 8], scalar: [f32; 8], tol: u64| {
        for i in 0..8 {
            assert!(
                ulp_dist(lanes[i], scalar[i]) <= tol,
                "lane {i}: {:e} vs scalar {:e}",
                lanes[i],
                scalar[i]
            );
        }
    };

    // y = 1, linear, absorbed (linear / other), tail (subnormal y), Beer-Lambert, main, invalid.
    let y = [1.0, 0.25, 0.0, 0.0, 1e-40, 0.5, 0.3, 1.5];
    let g = [0.3, 0.0, 0.0, 0.5, 0.9, 1.0, 0.5, 0.5];
    let tau = optical_depth_x8(y, g);
    assert_eq!(&tau[..4], &[0.0, 1.5, 2.0, f32::INFINITY]);
    assert!(tau[7].is_nan());
    close(tau, std::array::from_fn(|i| inverse::optical_depth(y[i], g[i])), 3);
    let g_bad = [nan, -0.1, 1.1, f32::INFINITY, 0.5, 0.5, 0.5, 0.5];
    let y_bad = [0.5, 0.5, 0.5, 0.5, nan, -1e-30, f32::INFINITY, 0.5];
    let tau_bad = optical_depth_x8(y_bad, g_bad);
    assert!(tau_bad[..7].iter().all(|t| t.is_nan()), "{tau_bad:?}");
    assert!(!tau_bad[7].is_nan());

    // The kernel at each of those depths gives y back, to a few ulp.
    let back = transmittance_x8(tau, g);
    for i in 0..7 {
        assert!(ulp_dist(back[i], y[i]) <= 4, "lane {i}: f(f^-1({:e})) = {:e}", y[i], back[i]);
    }
    let t = transmittance_x8(
        [0.0, 2.0, 2.0, f32::INFINITY, 1.0, -1.0, nan, 1.0],
        [0.3, 0.0, 1.0, 0.5, 0.5, 0.5, 0.5, 2.0],
    );
    assert_eq!(&t[..4], &[1.0, 0.0, (-2.0_f32).exp(), 0.0]);
    assert!(t[5].is_nan() && t[6].is_nan() && t[7].is_nan());

    // Step: Beer-Lambert, linear, absorbed, tail, general near 1 and near the kink, zero
    // depth, negative depth.
    let tt = [1.0, 0.75, 0.0, 0.01, 0.999, 0.2, 0.6, 0.5];
    let s = [0.5, 0.5, 3.0, 1.0, 0.01, 0.3, 0.0, -1.0];
    let gg = [1.0, 0.0, 0.4, 0.5, 0.3, 0.9, 0.6, 0.5];
    let out = step_x8(tt, s, gg);
    assert_eq!(out[1], 0.5);
    assert_eq!(out[2], 0.0);
    assert!(out[7].is_nan());
    close(out, std::array::from_fn(|i| step::step(tt[i], s[i], gg[i])), 3);
    for i in 0..7 {
        assert!(out[i] <= tt[i], "lane {i}: step added light");
    }

    let w = lambert_w0_x8([-0.367_879_45, -0.3, -0.1, 0.0, -0.0, 1.0, f32::INFINITY, -0.4]);
    assert_eq!(w[0], -1.0);
    assert_eq!(w[3].to_bits(), 0.0_f32.to_bits());
    assert_eq!(w[4].to_bits(), (-0.0_f32).to_bits());
    assert_eq!(w[6], f32::INFINITY);
    assert!(w[7].is_nan());
    close(
        w,
        std::array::from_fn(|i| {
            lambert_w::lambert_w0(
                [-0.367_879_45, -0.3, -0.1, 0.0, -0.0, 1.0, f32::INFINITY, -0.4][i],
            )
        }),
        7,
    );
}

/// The rest of the generic API runs on lanes too (a coarse check; the sweeps above are the
/// accuracy tests).
#[test]
fn other_generic_functions_on_lanes() {
    use nonexp_simd::F32x8;
    let y = F32x8::from([1.0, 0.9, 0.5, 0.2, 0.05, 1e-3, 1e-20, 0.0]);
    let g = F32x8::from([0.3, 0.0, 0.5, 0.7, 0.9, 1.0, 0.4, 0.6]);
    let d = inverse::optical_depth_with_derivatives(y, g);
    assert_eq!(d.tau.to_array(), inverse::optical_depth(y, g).to_array());
    let (ya, ga) = (y.to_array(), g.to_array());
    for i in 0..8 {
        let s = inverse::optical_depth_with_derivatives(ya[i], ga[i]);
        for (lane, scalar) in [(d.d_y.to_array()[i], s.d_y), (d.d_gamma.to_array()[i], s.d_gamma)] {
            assert!(
                lane == scalar
                    || (lane.is_nan() && scalar.is_nan())
                    || (lane - scalar).abs() <= 1e-5 * scalar.abs(),
                "lane {i}: derivative {lane:e} vs scalar {scalar:e}"
            );
        }
    }
    let s = F32x8::from([-1e30, -50.0, -1.0, 0.0, 1.0, 20.0, 1e30, f32::INFINITY]);
    let om = lambert_w::wright_omega(s).to_array();
    let sa = s.to_array();
    for i in 0..8 {
        let want = lambert_w::wright_omega(f64::from(sa[i]));
        assert!(ulp_err(om[i], want) <= 4.0, "omega({:e}) = {:e}, want {want:e}", sa[i], om[i]);
    }
    let mut run = step::ModeRun::new(F32x8::from([0.9; 8]), g);
    for sigma_dt in [0.1, 0.25, 0.05] {
        run.add(F32x8::from([sigma_dt; 8]));
    }
    let voxel_by_voxel =
        step_x8(step_x8(step_x8([0.9; 8], [0.1; 8], ga), [0.25; 8], ga), [0.05; 8], ga);
    let telescoped = run.transmittance().to_array();
    for i in 0..8 {
        assert!(
            (telescoped[i] - voxel_by_voxel[i]).abs() <= 4e-7,
            "lane {i}: {telescoped:?} vs {voxel_by_voxel:?}"
        );
    }
}

/// Two independent steps in one call ([`F32x8x2`]) give each half bitwise what [`F32x8`] gives
/// it, whatever regimes the other half holds (the core's branches test all sixteen lanes).
#[test]
fn pair_steps_equal_eight_lane_steps_bitwise() {
    use nonexp_simd::lanes::F32x8;
    use nonexp_simd::pair::F32x8x2;
    let inputs = step_inputs();
    let mut shuffled = inputs.clone();
    let mut rng = Rng::new(11);
    for i in (1..shuffled.len()).rev() {
        shuffled.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
    }
    let col = |chunk: &[[f32; 3]], k: usize| F32x8::from(std::array::from_fn(|l| chunk[l][k]));
    let mut compared = 0;
    for (a, b) in inputs.chunks_exact(8).zip(shuffled.chunks_exact(8)) {
        let pair = step::step(
            F32x8x2(col(a, 0), col(b, 0)),
            F32x8x2(col(a, 1), col(b, 1)),
            F32x8x2(col(a, 2), col(b, 2)),
        );
        for (half, chunk) in [(pair.0, a), (pair.1, b)] {
            let alone = step::step(col(chunk, 0), col(chunk, 1), col(chunk, 2));
            for ((got, want), input) in half.to_array().into_iter().zip(alone.to_array()).zip(chunk)
            {
                assert!(
                    got.to_bits() == want.to_bits(),
                    "step{input:?}: pair {got} vs eight lanes {want}"
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 100_000, "only {compared} lanes compared");
}
