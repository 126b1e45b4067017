//! Error measurement shared by the lane tests: ulp of f32 results against an `f64` reference
//! (treated as exact) and integer ulp distances between two `f32` results.
#![allow(dead_code, clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use std::fmt::Write as _;

/// 2^e for the exponents used here (normal f64).
pub fn pow2(e: i32) -> f64 {
    f64::from_bits(((e + 1023) as u64) << 52)
}

/// One ulp of f32 at the exact value `r` (subnormal spacing `2^-149` below the normals).
pub fn ulp_f32(r: f64) -> f64 {
    let a = r.abs();
    if a < pow2(-126) {
        return pow2(-149);
    }
    let e = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    pow2(e.min(127) - 23)
}

/// |got - want| in f32 ulp of `want`; 0 when both are NaN or the same infinity (or `want`
/// rounds to `got` = inf), infinite when only one is NaN or non-finite.
pub fn ulp_err(got: f32, want: f64) -> f64 {
    if got.is_nan() || want.is_nan() {
        return if got.is_nan() && want.is_nan() { 0.0 } else { f64::INFINITY };
    }
    if got.is_infinite() || want.is_infinite() {
        return if f64::from(got) == want || got == want as f32 { 0.0 } else { f64::INFINITY };
    }
    (f64::from(got) - want).abs() / ulp_f32(want)
}

/// f32 on a line of integers where neighbouring floats differ by one (`-0` and `+0` are 0).
fn ordered(x: f32) -> i64 {
    let i = x.to_bits() as i32;
    if i < 0 {
        i64::from(i32::MIN) - i64::from(i)
    } else {
        i64::from(i)
    }
}

/// Number of f32 steps between `a` and `b`; 0 for two NaNs, `u64::MAX` for one.
pub fn ulp_dist(a: f32, b: f32) -> u64 {
    if a.is_nan() || b.is_nan() {
        return if a.is_nan() && b.is_nan() { 0 } else { u64::MAX };
    }
    (ordered(a) - ordered(b)).unsigned_abs()
}

pub fn next_up(x: f32) -> f32 {
    if x.is_nan() || x == f32::INFINITY {
        return x;
    }
    if x == 0.0 {
        return f32::from_bits(1);
    }
    let b = x.to_bits();
    f32::from_bits(if x > 0.0 { b + 1 } else { b - 1 })
}

pub fn next_down(x: f32) -> f32 {
    -next_up(-x)
}

/// `x` moved by `k` f32 steps (negative: down).
pub fn nudge(mut x: f32, k: i32) -> f32 {
    for _ in 0..k.unsigned_abs() {
        x = if k > 0 { next_up(x) } else { next_down(x) };
    }
    x
}

/// The largest error seen, where it occurred, and how many samples were taken.
#[derive(Clone, Debug, Default)]
pub struct Worst {
    pub max: f64,
    pub at: String,
    pub count: usize,
}

impl Worst {
    pub fn record(&mut self, err: f64, at: impl FnOnce() -> String) {
        self.count += 1;
        if err > self.max {
            self.max = err;
            self.at = at();
        }
    }
    pub fn merge(&mut self, o: &Worst) {
        self.count += o.count;
        if o.max > self.max {
            self.max = o.max;
            self.at.clone_from(&o.at);
        }
    }
}

/// The project's seeded generator with the draws the lane tests use.
pub struct Rng(nonexp_core::rng::SplitMix64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(nonexp_core::rng::SplitMix64::new(seed))
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0.next_f64()
    }
    /// `2^-(e * uniform)`: log-uniform in (2^-e, 1].
    pub fn log_uniform(&mut self, e: f64) -> f64 {
        (-e * self.uniform()).exp2()
    }
    pub fn shuffle<T>(&mut self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = (self.next_u64() % (i as u64 + 1)) as usize;
            v.swap(i, j);
        }
    }
}

/// Formats a lane input for messages.
pub fn show(xs: &[f32]) -> String {
    let mut s = String::new();
    for (i, x) in xs.iter().enumerate() {
        if i > 0 {
            s.push_str(", ");
        }
        write!(s, "{x:e}").unwrap();
    }
    s
}
