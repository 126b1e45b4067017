//! Timing variants side by side: on a shared, noisy machine only ratios measured in one run,
//! with the variants' passes interleaved, say anything.

use std::hint::black_box;
use std::time::Instant;

/// The median, ignoring nothing: an even count takes the mean of the middle two unless the
/// upper one is infinite (then the median is infinite, not a huge mean).
pub fn median_of(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    match values.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => values.get(n / 2).copied().unwrap_or(f64::NAN),
        n => {
            let lo = values.get(n / 2 - 1).copied().unwrap_or(f64::NAN);
            let hi = values.get(n / 2).copied().unwrap_or(f64::NAN);
            if hi.is_infinite() {
                hi
            } else {
                0.5 * (lo + hi)
            }
        }
    }
}

/// The smallest value (`+inf` for none).
pub fn min_of(values: &[f64]) -> f64 {
    values.iter().copied().fold(f64::INFINITY, f64::min)
}

/// The sum of the results, as a pass's checksum (so the work cannot be optimised away).
pub fn checksum(t: &[f32]) -> f64 {
    t.iter().map(|&x| f64::from(x)).sum()
}

/// One timed variant: a pass returns a checksum so the work cannot be optimised away.
pub struct Variant<'a> {
    /// The variant's key in reports (`packet`, `scalar`, `2_threads`, ...): the JSON object
    /// name of its timings and the column a table shows it in.
    pub name: &'static str,
    pass: Box<dyn FnMut() -> f64 + 'a>,
    /// Run one untimed pass right before each timed one (steady state: threads and CPUs busy).
    warm: bool,
    /// Seconds per timed pass, in order.
    pub times: Vec<f64>,
}

impl<'a> Variant<'a> {
    /// A variant timing one call of `pass` per pass; `pass` returns a checksum of its results
    /// (such as [`checksum`]), which [`alternate`] keeps from being optimised away.
    pub fn new(name: &'static str, pass: impl FnMut() -> f64 + 'a) -> Self {
        Variant { name, pass: Box::new(pass), warm: false, times: Vec::new() }
    }

    /// With an untimed pass before each timed one.
    #[must_use]
    pub fn warm(mut self) -> Self {
        self.warm = true;
        self
    }

    /// Median seconds per timed pass ([`median_of`] the times); NaN before any pass.
    pub fn median(&self) -> f64 {
        median_of(&mut self.times.clone())
    }

    /// Seconds of the fastest timed pass: the least disturbed by other load; `+inf` before any
    /// pass.
    pub fn best(&self) -> f64 {
        min_of(&self.times)
    }
}

/// One warm-up pass each, then `passes` rounds of A B A B ..., so that drifts in the machine's
/// speed hit every variant alike.
pub fn alternate(variants: &mut [Variant<'_>], passes: u32) {
    for v in variants.iter_mut() {
        black_box((v.pass)());
    }
    for _ in 0..passes {
        for v in variants.iter_mut() {
            if v.warm {
                black_box((v.pass)());
            }
            let t0 = Instant::now();
            black_box((v.pass)());
            v.times.push(t0.elapsed().as_secs_f64());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median_of(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median_of(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median_of(&mut [1.0, f64::INFINITY]), f64::INFINITY);
        assert!(median_of(&mut []).is_nan());
        assert_eq!(min_of(&[2.0, 0.5, 1.0]), 0.5);
    }

    #[test]
    fn every_variant_gets_every_pass() {
        let mut a_runs = 0;
        let mut b_runs = 0;
        let mut v = [
            Variant::new("a", || {
                a_runs += 1;
                1.0
            }),
            Variant::new("b", || {
                b_runs += 1;
                2.0
            })
            .warm(),
        ];
        alternate(&mut v, 4);
        assert_eq!((v[0].times.len(), v[1].times.len()), (4, 4));
        drop(v);
        // One warm-up each, then per round one pass of a and two of b (warm + timed).
        assert_eq!((a_runs, b_runs), (5, 9));
    }
}
