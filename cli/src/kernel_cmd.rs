//! `nonexp kernel FN [--f64]`: the core functions as a stdin/stdout filter, for scripting and for
//! checking the core from outside.

use std::io::{self, BufRead, Write};

use clap::{Args, ValueEnum};
use nonexp_core::{inverse, kernel, lambert_w, reference, step};

use crate::csv_filter::{for_each_row, parse_fields, run_stdio, Number, RowError, Shortest};

/// `nonexp kernel --help`.
pub const LONG_ABOUT: &str = "\
Evaluate a core function on CSV rows read from stdin and write one result per line to stdout.

Input: one row per line, fields separated by commas, spaces around fields allowed. Blank lines \
and lines starting with '#' are skipped. Numbers are parsed with Rust's str::parse for the chosen \
type, so '1e-3', 'inf', '-inf' and 'NaN' are accepted.

Output: the shortest decimal that parses back to the same value, in f32 unless \
--f64 is given, e.g. '0.5', '1', '0.000001', '-0'. NaN is printed as 'NaN', infinities as 'inf' \
and '-inf'. Magnitudes outside [1e-5, 1e16) are written with an exponent ('1e-30').

Out-of-domain input is not an error: the core returns NaN for it (e.g. 'inverse' with y > 1).

Exit status: 0 on success, also when stdout is closed early (broken pipe); 2 on a malformed row \
(wrong number of fields, a field that is not a number): the run stops there with \
'error: line N: <what is wrong>' on stderr, N counting every input line from 1, and the results of the \
rows before it stay printed; 1 on a read or write failure.";

/// The function to evaluate; the fields each input row must have follow the colon.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Function {
    /// tau,gamma -> T = f(tau, gamma), the transmittance after optical depth tau
    Eval,
    /// y,gamma -> tau = f^-1(y, gamma), the optical depth at which the transmittance is y
    Inverse,
    /// T,sigma_dt,gamma -> T' = f(f^-1(T, gamma) + sigma_dt, gamma), one telescoping step
    Step,
    /// x -> W0(x), the principal branch of the Lambert W function
    #[value(name = "lambert-w0")]
    LambertW0,
    /// s -> omega(s) = W0(e^s), the Wright omega function
    Omega,
    /// tau,gamma -> df/dtau (right derivative at the kink tau = 2)
    DTau,
    /// tau,gamma -> df/dgamma
    DGamma,
    /// y,gamma -> "tau,dtau/dy,dtau/dgamma" (three comma-separated values per line)
    InverseDerivatives,
    /// y,gamma,k -> tau by the official operator's Newton iteration, k = 0..=64 steps (comparison only)
    Newton,
    /// y,gamma -> tau = A + W0(B e^-A) evaluated literally (comparison only)
    ClosedForm,
}

impl Function {
    /// Names of the fields each row must have.
    fn fields(self) -> &'static [&'static str] {
        match self {
            Function::Eval | Function::DTau | Function::DGamma => &["tau", "gamma"],
            Function::Inverse | Function::InverseDerivatives | Function::ClosedForm => {
                &["y", "gamma"]
            }
            Function::Newton => &["y", "gamma", "k"],
            Function::Step => &["T", "sigma_dt", "gamma"],
            Function::LambertW0 => &["x"],
            Function::Omega => &["s"],
        }
    }
}

/// The flags of `nonexp kernel`.
#[derive(Args, Debug)]
pub struct KernelArgs {
    /// The function to evaluate.
    #[arg(value_name = "FN")]
    pub function: Function,
    /// Parse, compute and print in f64 instead of f32.
    #[arg(long)]
    pub f64: bool,
}

/// Largest Newton step count `kernel newton` accepts.
const MAX_NEWTON_STEPS: f64 = 64.0;

fn parse_row<P: Number>(
    text: &str,
    function: Function,
    line: u64,
    values: &mut Vec<P>,
) -> Result<(), RowError> {
    parse_fields(text, function.fields(), line, values)?;
    if function == Function::Newton {
        let k = values.get(2).map_or(f64::NAN, |v| v.to_f64());
        if !(k.fract() == 0.0 && (0.0..=MAX_NEWTON_STEPS).contains(&k)) {
            let field = text.split(',').nth(2).unwrap_or("").trim();
            return Err(RowError::Input {
                line,
                message: format!("field 3 (k): {field:?} is not a whole number of steps in 0..={MAX_NEWTON_STEPS}"),
            });
        }
    }
    Ok(())
}

fn write_result<P: Number, W: Write>(out: &mut W, function: Function, v: &[P]) -> io::Result<()> {
    // parse_row checked the field count of the function.
    let arg = |i: usize| v[i];
    match function {
        Function::Eval => writeln!(out, "{}", Shortest(kernel::transmittance(arg(0), arg(1)))),
        Function::Inverse => writeln!(out, "{}", Shortest(inverse::optical_depth(arg(0), arg(1)))),
        Function::Step => writeln!(out, "{}", Shortest(step::step(arg(0), arg(1), arg(2)))),
        Function::LambertW0 => writeln!(out, "{}", Shortest(lambert_w::lambert_w0(arg(0)))),
        Function::Omega => writeln!(out, "{}", Shortest(lambert_w::wright_omega(arg(0)))),
        Function::DTau => writeln!(out, "{}", Shortest(kernel::d_tau(arg(0), arg(1)))),
        Function::DGamma => writeln!(out, "{}", Shortest(kernel::d_gamma(arg(0), arg(1)))),
        Function::Newton => {
            // parse_row checked that k is a whole number in range.
            let k = arg(2).to_f64() as usize;
            writeln!(out, "{}", Shortest(reference::newton(arg(0), arg(1), k)))
        }
        Function::ClosedForm => {
            writeln!(out, "{}", Shortest(reference::closed_form(arg(0), arg(1))))
        }
        Function::InverseDerivatives => {
            let r = inverse::optical_depth_with_derivatives(arg(0), arg(1));
            writeln!(out, "{},{},{}", Shortest(r.tau), Shortest(r.d_y), Shortest(r.d_gamma))
        }
    }
}

fn filter_as<P: Number, R: BufRead + ?Sized, W: Write>(
    function: Function,
    input: &mut R,
    out: &mut W,
) -> Result<(), RowError> {
    let mut values: Vec<P> = Vec::with_capacity(3);
    for_each_row(input, |line, text| {
        parse_row(text, function, line, &mut values)?;
        write_result(out, function, &values)?;
        Ok(())
    })
}

/// Runs the filter from `input` to `out`. Results written before an error stay written (the
/// caller flushes `out` in every case).
pub fn filter<R: BufRead + ?Sized, W: Write>(
    function: Function,
    f64: bool,
    input: &mut R,
    out: &mut W,
) -> Result<(), RowError> {
    if f64 {
        filter_as::<f64, R, W>(function, input, out)
    } else {
        filter_as::<f32, R, W>(function, input, out)
    }
}

/// `nonexp kernel`: stdin to stdout. A closed stdout (broken pipe) ends the run quietly.
pub fn run(args: &KernelArgs) -> anyhow::Result<()> {
    run_stdio("kernel", |input, out| filter(args.function, args.f64, input, out))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_str(function: Function, f64: bool, input: &str) -> (String, Option<(u64, String)>) {
        let mut out = Vec::new();
        let result = filter(function, f64, &mut input.as_bytes(), &mut out);
        let err = match result {
            Ok(()) => None,
            Err(RowError::Input { line, message }) => Some((line, message)),
            Err(RowError::Io(e)) => Some((0, e.to_string())),
        };
        (String::from_utf8_lossy(&out).into_owned(), err)
    }

    #[test]
    fn eval_rows_and_comments() {
        let (out, err) = run_str(Function::Eval, false, "# header\n\n0, 0.3\n inf ,0.5\r\n");
        assert_eq!(out, "1\n0\n");
        assert!(err.is_none());
    }

    #[test]
    fn bad_rows_report_line_numbers() {
        let (out, err) = run_str(Function::Inverse, false, "1,0.5\n# c\n0.5\n");
        assert_eq!(out, "0\n");
        assert_eq!(err, Some((3, "expected 2 fields (y,gamma), found 1".to_string())));
        let (_, err) = run_str(Function::LambertW0, true, "abc\n");
        assert!(err.is_some_and(|(line, m)| line == 1 && m.contains("\"abc\" is not a number")));
        let (_, err) = run_str(Function::Step, false, "1,,1\n");
        assert_eq!(err, Some((1, "field 2 (sigma_dt) is empty".to_string())));
    }

    #[test]
    fn out_of_domain_is_nan() {
        let (out, err) = run_str(Function::Inverse, true, "1.5,0.5\n0.5,-1\nNaN,0.5\n");
        assert_eq!(out, "NaN\nNaN\nNaN\n");
        assert!(err.is_none());
    }

    #[test]
    fn derivatives_have_three_values() {
        let (out, err) = run_str(Function::InverseDerivatives, true, "0.5,0\n");
        assert!(err.is_none());
        let v: Vec<f64> = out.trim().split(',').filter_map(|f| f.parse().ok()).collect();
        assert_eq!(v.len(), 3);
        // g = 0: tau = 2 (1 - y) = 1, dtau/dy = -2, dtau/dg = -f_g / f_tau = 2 e^-1 - 1.
        assert_eq!(v[..2], [1.0, -2.0]);
        assert!((v[2] - (2.0 * (-1.0_f64).exp() - 1.0)).abs() < 1e-15);
    }
}
