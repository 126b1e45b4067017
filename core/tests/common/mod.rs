//! Reading the golden CSVs (`tools/golden/gen_golden.py`) and measuring errors in ulp.
//!
//! References are 40-digit decimals; they are parsed into a double-double so that the error of
//! an f64 result is measured against the exact value, not against its rounding.
#![allow(dead_code, clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use std::path::PathBuf;

pub fn golden_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden").join(name)
}

/// Data rows of a golden file, as string fields.
pub fn rows(name: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(golden_path(name)).expect("golden file");
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .map(|l| l.split(',').map(|s| s.trim().to_string()).collect())
        .collect()
}

/// An unevaluated sum `hi + lo` with `|lo| <= ulp(hi)/2`.
#[derive(Clone, Copy, Debug)]
pub struct Dd {
    pub hi: f64,
    pub lo: f64,
}

fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, a.mul_add(b, -p))
}

impl Dd {
    pub fn new(v: f64) -> Dd {
        Dd { hi: v, lo: 0.0 }
    }
    fn from_u64(n: u64) -> Dd {
        let hi = n as f64;
        let lo = (n as i128 - hi as i128) as f64;
        Dd { hi, lo }
    }
    pub fn add(self, o: Dd) -> Dd {
        let (s, e) = two_sum(self.hi, o.hi);
        let (hi, lo) = two_sum(s, e + self.lo + o.lo);
        Dd { hi, lo }
    }
    pub fn mul(self, o: Dd) -> Dd {
        let (p, e) = two_prod(self.hi, o.hi);
        let (hi, lo) = two_sum(p, e + self.hi * o.lo + self.lo * o.hi);
        Dd { hi, lo }
    }
    fn pow10(e: i32) -> Dd {
        // 10^e by squaring in double-double; relative error ~1e-30, far below what we measure.
        let (mut base, mut n) =
            if e >= 0 { (Dd::new(10.0), e) } else { (Dd::new(0.1).fix_tenth(), -e) };
        let mut acc = Dd::new(1.0);
        while n > 0 {
            if n & 1 == 1 {
                acc = acc.mul(base);
            }
            base = base.mul(base);
            n >>= 1;
        }
        acc
    }
    fn fix_tenth(self) -> Dd {
        // 0.1 = hi + lo exactly to double-double precision.
        Dd { hi: 0.1, lo: -5.551115123125783e-18 }
    }
}

/// Parse a decimal (`1.25e-3`, `-0.0000596…`, `inf`, `nan`) into a double-double.
pub fn parse_dd(s: &str) -> Dd {
    let s = s.trim();
    match s {
        "inf" | "+inf" => return Dd::new(f64::INFINITY),
        "-inf" => return Dd::new(f64::NEG_INFINITY),
        "nan" => return Dd::new(f64::NAN),
        _ => {}
    }
    let (neg, body) = match s.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let (mant, exp) = match body.find(['e', 'E']) {
        Some(i) => (&body[..i], body[i + 1..].parse::<i32>().unwrap()),
        None => (body, 0),
    };
    let (int_part, frac_part) = match mant.find('.') {
        Some(i) => (&mant[..i], &mant[i + 1..]),
        None => (mant, ""),
    };
    let mut digits: String = format!("{int_part}{frac_part}");
    let exp10 = exp - frac_part.len() as i32;
    let trimmed = digits.trim_start_matches('0').to_string();
    digits = if trimmed.is_empty() { "0".into() } else { trimmed };
    let hi_f = s.parse::<f64>().unwrap();
    if hi_f == 0.0 || !hi_f.is_finite() || hi_f.abs() < 1e-290 {
        // Near and below the subnormal range the tail is not representable: measure against
        // the correctly rounded value (error known to within half an ulp).
        return Dd::new(hi_f);
    }
    // value = digits * 10^exp10, digits split into chunks of at most 18 digits.
    let mut acc = Dd::new(0.0);
    let mut rest = digits.as_str();
    let mut chunks = Vec::new();
    while !rest.is_empty() {
        let take = rest.len().min(18);
        chunks.push(&rest[..take]);
        rest = &rest[take..];
    }
    let total_len: i32 = digits.len() as i32;
    let mut consumed = 0;
    for c in &chunks {
        consumed += c.len() as i32;
        let n: u64 = c.parse().unwrap();
        let scale = Dd::pow10(total_len - consumed + exp10);
        acc = acc.add(Dd::from_u64(n).mul(scale));
    }
    // The correctly rounded head from the parser, the rest from the double-double sum.
    let lo = (acc.hi - hi_f) + acc.lo;
    let v = Dd { hi: hi_f, lo };
    if neg {
        Dd { hi: -v.hi, lo: -v.lo }
    } else {
        v
    }
}

/// A floating-point format for ulp measurement.
#[derive(Clone, Copy)]
pub enum Format {
    F32,
    F64,
}

impl Format {
    /// One ulp of the exact value `r` in this format (subnormal spacing below the normals).
    pub fn ulp(self, r: Dd) -> f64 {
        let a = r.hi.abs();
        let (mant_bits, min_exp) = match self {
            Format::F32 => (23, -126),
            Format::F64 => (52, -1022),
        };
        if a == 0.0 {
            return pow2(min_exp - mant_bits);
        }
        let mut e = ((a.to_bits() >> 52) & 0x7ff) as i32 - 1023;
        if (a.to_bits() >> 52) & 0x7ff == 0 {
            e = -1023; // f64 subnormal: below every f32 normal anyway
        }
        // hi a power of two with the exact value just below it: the ulp below.
        if a.to_bits() & ((1u64 << 52) - 1) == 0 && r.lo * r.hi.signum() < 0.0 {
            e -= 1;
        }
        pow2(e.max(min_exp) - mant_bits)
    }

    /// |computed - exact| in ulp of the exact value; 0 when both are the same infinity or NaN,
    /// infinite when only one of them is non-finite.
    pub fn ulp_error(self, computed: f64, exact: Dd) -> f64 {
        if exact.hi.is_nan() || computed.is_nan() {
            return if exact.hi.is_nan() && computed.is_nan() { 0.0 } else { f64::INFINITY };
        }
        if exact.hi.is_infinite() || computed.is_infinite() {
            return if exact.hi == computed { 0.0 } else { f64::INFINITY };
        }
        let diff = (computed - exact.hi) - exact.lo;
        diff.abs() / self.ulp(exact)
    }
}

/// The largest error over a sweep, with the input where it occurs.
#[derive(Debug, Default, Clone)]
pub struct Worst {
    pub max: f64,
    pub at: String,
    pub count: usize,
    pub sum: f64,
}

impl Worst {
    pub fn record(&mut self, err: f64, at: impl FnOnce() -> String) {
        self.count += 1;
        self.sum += err.min(1e6);
        if err > self.max || (err.is_nan() && !self.max.is_nan()) {
            self.max = err;
            self.at = at();
        }
    }
}

/// 2^e exactly, subnormals included (`powi` underflows through 1/2^-e).
pub fn pow2(e: i32) -> f64 {
    if e >= -1022 {
        f64::from_bits(((e + 1023) as u64) << 52)
    } else {
        f64::from_bits(1u64 << (e + 1074))
    }
}
