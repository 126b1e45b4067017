//! The f32 inputs the inverse is measured on, and the error measure (ulp of f32).

use nonexp_core::inverse::E_M2;
use nonexp_core::rng::SplitMix64;

/// A seeded generator so every run measures the same inputs (the project's SplitMix64).
pub struct Rng(SplitMix64);

impl Rng {
    /// The stream of `seed`: the same seed gives the same numbers in every run.
    pub fn new(seed: u64) -> Self {
        Rng(SplitMix64::new(seed ^ 0x9e37_79b9_7f4a_7c15))
    }

    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0.next_f64()
    }

    /// Uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        (((self.0.next_u64() >> 32) * n as u64) >> 32) as usize
    }
}

/// The spacing of f32 numbers at `x`: `2^(e-23)` for `2^e <= |x| < 2^(e+1)`, and the subnormal
/// spacing `2^-149` below the normal range (and at 0).
pub fn ulp_f32(x: f64) -> f64 {
    let a = x.abs();
    if a < f64::from(f32::MIN_POSITIVE) {
        return 2f64.powi(-149);
    }
    let exponent = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
    2f64.powi(exponent - 23)
}

/// Error of `value` against `reference` in ulp of f32 at the reference; `+inf` when `value` is
/// not finite (NaN or infinite where the reference is finite).
pub fn ulp_error(value: f32, reference: f64) -> f64 {
    if !value.is_finite() {
        return f64::INFINITY;
    }
    (f64::from(value) - reference).abs() / ulp_f32(reference)
}

/// Inputs as two parallel arrays.
pub struct Inputs {
    /// The transmittances to invert, in `(0, 1]` (never 0, whose optical depth is infinite).
    pub y: Vec<f32>,
    /// The modes (`gamma`) at the same indices, in `[0, 1]`; as long as `y`.
    pub g: Vec<f32>,
}

/// Clamps to `(0, 1]` for `y` (y = 0 has the infinite reference tau, left out) and `[0, 1]` for
/// `g`, rounding to f32.
fn point(y: f64, g: f64) -> (f32, f32) {
    let g = g.clamp(0.0, 1.0) as f32;
    let mut y = y.clamp(0.0, 1.0) as f32;
    if y <= 0.0 {
        y = f32::from_bits(1); // the smallest subnormal
    }
    (y, g)
}

/// `y` from the main families: uniform, log-uniform down to subnormals, or just below 1.
fn some_y(rng: &mut Rng) -> f64 {
    match rng.below(3) {
        0 => rng.uniform(),
        1 => 2f64.powf(-149.0 * rng.uniform()),
        _ => 1.0 - rng.uniform() * 2f64.powf(-1.0 - 23.0 * rng.uniform()),
    }
}

/// Named hard cases crossed with named modes: the grid every run includes.
fn special_points() -> Vec<(f32, f32)> {
    let gammas: [f64; 13] = [
        0.0,
        2f64.powi(-24),
        2f64.powi(-12),
        1e-3,
        0.05,
        0.1,
        0.134,
        0.5,
        0.9,
        1.0 - 2f64.powi(-12),
        1.0 - 2f64.powi(-20),
        1.0 - 2f64.powi(-24),
        1.0,
    ];
    let mut points = Vec::new();
    for &g in &gammas {
        let kink = g * E_M2;
        let ys: [f64; 16] = [
            1.0,
            1.0 - 2f64.powi(-24),
            1.0 - 2f64.powi(-12),
            0.999,
            0.5,
            0.25,
            1.06e-3,
            1e-7,
            1e-20,
            f64::from(f32::MIN_POSITIVE),
            2f64.powi(-149),
            kink,
            kink * (1.0 + 2f64.powi(-20)),
            kink * (1.0 - 2f64.powi(-20)),
            kink * 1.01,
            kink * 0.99,
        ];
        for &y in &ys {
            points.push(point(y, g));
        }
    }
    points
}

/// `n` inputs in `(0, 1] x [0, 1]`, seeded: uniform (30%), log-uniform `y` down to the smallest
/// subnormal (20%), `y = 1 - 2^-k` (10%), the kink `y = g e^-2 (1 +- 2^-k)` (10%),
/// `g = 1 - 2^-k` (10%), `g = 2^-k` down to `2^-41` (10%), and the special grid, repeated (10%).
/// `k` is drawn continuously from `[1, 24]` unless said otherwise.
pub fn inputs(n: usize, seed: u64) -> Inputs {
    let mut rng = Rng::new(seed);
    let special = special_points();
    let mut y = Vec::with_capacity(n);
    let mut g = Vec::with_capacity(n);
    for i in 0..n {
        let (yi, gi) = match rng.below(10) {
            0..=2 => point(rng.uniform(), rng.uniform()),
            3 | 4 => point(2f64.powf(-149.0 * rng.uniform()), rng.uniform()),
            5 => point(1.0 - rng.uniform() * 2f64.powf(-1.0 - 23.0 * rng.uniform()), rng.uniform()),
            6 => {
                let gi = rng.uniform();
                let rel = 2f64.powf(-1.0 - 23.0 * rng.uniform());
                let sign = if rng.below(2) == 0 { 1.0 } else { -1.0 };
                point(gi * E_M2 * (1.0 + sign * rel), gi)
            }
            7 => {
                let gi = 1.0 - 2f64.powf(-1.0 - 23.0 * rng.uniform());
                point(some_y(&mut rng), gi)
            }
            8 => {
                let gi = 2f64.powf(-1.0 - 40.0 * rng.uniform());
                point(some_y(&mut rng), gi)
            }
            _ => special.get(i % special.len().max(1)).copied().unwrap_or((0.5, 0.5)),
        };
        y.push(yi);
        g.push(gi);
    }
    Inputs { y, g }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ulp_spacing() {
        assert_eq!(ulp_f32(1.0), 2f64.powi(-23));
        assert_eq!(ulp_f32(1.5), 2f64.powi(-23));
        assert_eq!(ulp_f32(0.75), 2f64.powi(-24));
        assert_eq!(ulp_f32(0.0), 2f64.powi(-149));
        assert_eq!(ulp_f32(1e-40), 2f64.powi(-149));
        assert_eq!(ulp_error(1.0, 1.0 + 2f64.powi(-24)), 0.5);
        assert_eq!(ulp_error(f32::NAN, 1.0), f64::INFINITY);
    }

    #[test]
    fn inputs_are_in_domain() {
        let inp = inputs(5000, 7);
        assert_eq!(inp.y.len(), 5000);
        assert!(inp.y.iter().all(|&y| y > 0.0 && y <= 1.0));
        assert!(inp.g.iter().all(|&g| (0.0..=1.0).contains(&g)));
        assert!(inp.y.iter().any(|&y| y < f32::MIN_POSITIVE));
        assert!(inp.g.contains(&1.0) && inp.g.contains(&0.0));
    }
}
