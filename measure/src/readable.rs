//! Numbers as a person reads them in a summary line or a progress bar: a bounded number of
//! significant digits, a unit prefix or an exponent instead of a run of zeros, and counted nouns
//! in the right number.
//!
//! Machine-read outputs (CSV, JSON, `nonexp kernel`) keep every digit and are not formatted
//! here: these functions lose precision on purpose.
//!
//! ```
//! use nonexp_measure::readable::{number, plural, rate};
//! assert_eq!(rate(2_132_149.132_5), "2.132 M/s");
//! assert_eq!(plural(1u32, "thread"), "1 thread");
//! assert_eq!(number(1e30), "1e30");
//! ```

/// Significant digits of [`si`] and [`rate`]: enough to tell two runs apart by a tenth of a
/// percent, few enough to read at a glance.
pub const SI_DIGITS: usize = 4;

/// Significant digits of [`number`]: a float32 carries about 7.2 decimal digits, so 7 shows
/// every stored value of a grid's placement apart without the f64 noise of a conversion.
pub const NUMBER_DIGITS: usize = 7;

/// Prefixes of 10^3, 10^6, ... 10^15; larger values take an exponent.
const PREFIXES: [&str; 5] = ["k", "M", "G", "T", "P"];

/// `NaN`, `inf` or `-inf` for a value that is not finite.
fn non_finite(value: f64) -> Option<String> {
    if value.is_nan() {
        Some("NaN".into())
    } else if value.is_infinite() {
        Some(if value > 0.0 { "inf" } else { "-inf" }.into())
    } else {
        None
    }
}

/// The sign, the `digits` significant digits and the decimal exponent of `value` rounded to
/// `digits` (so 999.95 at 4 digits gives "1000", 3): Rust's `{:e}` rounds correctly, and
/// working on its digits avoids a second rounding in binary.
fn rounded(value: f64, digits: usize) -> (bool, String, i32) {
    let text = format!("{:.*e}", digits.saturating_sub(1), value.abs());
    let (mantissa, exponent) = text.split_once('e').unwrap_or((text.as_str(), "0"));
    (value < 0.0, mantissa.replace('.', ""), exponent.parse().unwrap_or(0))
}

/// The decimal `digits` (a digit string, the first before the point) times 10^`exponent`, written
/// positionally: `("2132", 2)` is `213.2`, `("5", -2)` is `0.05`.
fn positional(digits: &str, exponent: i32) -> String {
    let point = exponent + 1;
    if point <= 0 {
        format!("0.{}{digits}", "0".repeat(point.unsigned_abs() as usize))
    } else if point as usize >= digits.len() {
        format!("{digits}{}", "0".repeat(point as usize - digits.len()))
    } else {
        let (int, frac) = digits.split_at(point as usize);
        format!("{int}.{frac}")
    }
}

/// `value` with [`SI_DIGITS`] significant digits and a prefix for thousands (k, M, G, T, P):
/// `2.132 M`, `845.2`, `0.5000`; an exponent above 10^18 or below 10^-3 (`1.000e30`).
/// Trailing zeros stay, so that every value shows the same precision.
#[must_use]
pub fn si(value: f64) -> String {
    if let Some(text) = non_finite(value) {
        return text;
    }
    if value == 0.0 {
        return "0".into();
    }
    let (negative, digits, exponent) = rounded(value, SI_DIGITS);
    let sign = if negative { "-" } else { "" };
    let group = exponent.div_euclid(3);
    if !(-1..=PREFIXES.len() as i32).contains(&group) || exponent < -3 {
        let (first, rest) = digits.split_at(1);
        return format!("{sign}{first}.{rest}e{exponent}");
    }
    match group {
        g if g <= 0 => format!("{sign}{}", positional(&digits, exponent)),
        g => format!(
            "{sign}{} {}",
            positional(&digits, exponent - 3 * g),
            PREFIXES[(g - 1) as usize]
        ),
    }
}

/// A rate per second as [`si`] writes it: `2.132 M/s`, `845.2/s`.
#[must_use]
pub fn rate(per_second: f64) -> String {
    rate_of(per_second, "")
}

/// A rate of `what` per second: `rate_of(2.1e6, "rays")` is `2.100 M rays/s`.
#[must_use]
pub fn rate_of(per_second: f64, what: &str) -> String {
    if what.is_empty() {
        format!("{}/s", si(per_second))
    } else {
        format!("{} {what}/s", si(per_second))
    }
}

/// `value` with at most [`NUMBER_DIGITS`] significant digits, trailing zeros dropped; written
/// positionally from 10^-4 to below 10^9, with an exponent outside (`1e30`, `1.538462e-21`),
/// so that no value prints as a run of 30 digits.
#[must_use]
pub fn number(value: f64) -> String {
    if let Some(text) = non_finite(value) {
        return text;
    }
    if value == 0.0 {
        return if value.is_sign_negative() { "-0" } else { "0" }.into();
    }
    let (negative, digits, exponent) = rounded(value, NUMBER_DIGITS);
    let digits = digits.trim_end_matches('0');
    let digits = if digits.is_empty() { "0" } else { digits };
    let sign = if negative { "-" } else { "" };
    if (-4..9).contains(&exponent) {
        return format!("{sign}{}", positional(digits, exponent));
    }
    match digits.split_at(1) {
        (first, "") => format!("{sign}{first}e{exponent}"),
        (first, rest) => format!("{sign}{first}.{rest}e{exponent}"),
    }
}

/// Each value as [`number`] writes it, joined by ", ": a point or a vector, `1.5, -2, 0.25`.
#[must_use]
pub fn numbers(values: impl IntoIterator<Item = f64>) -> String {
    list(values.into_iter().map(number))
}

/// Each item's `Display`, joined by ", ": integer coordinates stay exact, `-153, -40, -37`.
#[must_use]
pub fn list<T: std::fmt::Display>(items: impl IntoIterator<Item = T>) -> String {
    items.into_iter().map(|i| i.to_string()).collect::<Vec<_>>().join(", ")
}

/// `count` and `noun`, with an `s` unless the count is one: `1 thread`, `2 threads`,
/// `0 segments`.
#[must_use]
pub fn plural(count: impl Into<u64>, noun: &str) -> String {
    let count = count.into();
    if count == 1 {
        format!("1 {noun}")
    } else {
        format!("{count} {noun}s")
    }
}

/// [`plural`] for a `usize` count (voxels, segments, triangles held in memory).
#[must_use]
pub fn plural_n(count: usize, noun: &str) -> String {
    plural(count as u64, noun)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn si_prefixes_and_rounding() {
        assert_eq!(si(0.0), "0");
        assert_eq!(si(1.0), "1.000");
        assert_eq!(si(845.24), "845.2");
        assert_eq!(si(999.94), "999.9");
        assert_eq!(si(999.95), "1.000 k");
        assert_eq!(si(999_950.0), "1.000 M");
        assert_eq!(si(2_132_149.132_5), "2.132 M");
        assert_eq!(si(12_346.0), "12.35 k");
        assert_eq!(si(12_344.0), "12.34 k");
        assert_eq!(si(-12_346.0), "-12.35 k");
        assert_eq!(si(4.2e15), "4.200 P");
        assert_eq!(si(1e18), "1.000e18");
        assert_eq!(si(1e30), "1.000e30");
        assert_eq!(si(f64::from(f32::MAX)), "3.403e38");
        assert_eq!(si(0.5), "0.5000");
        assert_eq!(si(0.001234), "0.001234");
        assert_eq!(si(0.0001234), "1.234e-4");
    }

    #[test]
    fn si_non_finite() {
        assert_eq!(si(f64::NAN), "NaN");
        assert_eq!(si(f64::INFINITY), "inf");
        assert_eq!(si(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn rates() {
        assert_eq!(rate(2_132_149.132_5), "2.132 M/s");
        assert_eq!(rate(845.2), "845.2/s");
        assert_eq!(rate(0.0), "0/s");
        assert_eq!(rate(f64::INFINITY), "inf/s");
        assert_eq!(rate_of(549_188.0, "samples"), "549.2 k samples/s");
        assert_eq!(rate_of(17.0, "rays"), "17.00 rays/s");
    }

    #[test]
    fn number_values() {
        assert_eq!(number(0.0), "0");
        assert_eq!(number(-0.0), "-0");
        assert_eq!(number(1.0), "1");
        assert_eq!(number(-2.0), "-2");
        assert_eq!(number(0.25), "0.25");
        assert_eq!(number(0.050000000000000044), "0.05");
        assert_eq!(number(f64::from(-1.1034483f32)), "-1.103448");
        assert_eq!(number(999.99995), "1000");
        assert_eq!(number(123_456_789.0), "123456800");
        assert_eq!(number(1e9), "1e9");
        assert_eq!(number(1e30), "1e30");
        assert_eq!(number(-8.830108e18), "-8.830108e18");
        assert_eq!(number(f64::from(f32::MAX)), "3.402823e38");
        assert_eq!(number(0.0001), "0.0001");
        assert_eq!(number(0.00001234), "1.234e-5");
        assert_eq!(number(1.5384616e-21), "1.538462e-21");
        assert_eq!(number(f64::NAN), "NaN");
        assert_eq!(number(f64::NEG_INFINITY), "-inf");
        assert_eq!(numbers([1.5, -2.0, 0.25]), "1.5, -2, 0.25");
        assert_eq!(numbers([1e-30]), "1e-30");
        assert_eq!(list([-153, 123_456_789, 0]), "-153, 123456789, 0");
    }

    #[test]
    fn plurals() {
        assert_eq!(plural(0u32, "segment"), "0 segments");
        assert_eq!(plural(1u32, "thread"), "1 thread");
        assert_eq!(plural(2u64, "thread"), "2 threads");
        assert_eq!(plural_n(1, "voxel"), "1 voxel");
        assert_eq!(plural_n(9494, "voxel"), "9494 voxels");
    }
}
