//! CSV rows on stdin to one result per line on stdout: the loop, the row errors, number parsing
//! and formatting shared by the filter subcommands (`kernel`, `transmittance`).

use std::fmt::{self, Display};
use std::io::{self, BufRead, BufWriter, Write};
use std::num::ParseFloatError;
use std::str::FromStr;

use nonexp_core::Precision;

use crate::error::UsageError;

/// Why a filter run stopped early.
#[derive(Debug)]
pub enum RowError {
    /// A malformed input row (exit status 2).
    Input {
        /// The row's line number in the input, from 1.
        line: u64,
        /// What is wrong with it, naming the field.
        message: String,
    },
    /// Reading stdin or writing stdout failed (exit status 1).
    Io(io::Error),
}

impl From<io::Error> for RowError {
    fn from(err: io::Error) -> Self {
        RowError::Io(err)
    }
}

/// A float type a filter parses, computes and prints in.
pub trait Number: Precision + FromStr<Err = ParseFloatError> + Display + fmt::LowerExp {
    /// The value widened exactly, for checks done once in f64 whatever the filter's type.
    fn to_f64(self) -> f64;
}

impl Number for f32 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

impl Number for f64 {
    fn to_f64(self) -> f64 {
        self
    }
}

/// The shortest round-trip digits, positional for moderate magnitudes and with an exponent
/// outside [1e-5, 1e16) (as Python's repr does), so 1e-30 stays `1e-30`.
pub struct Shortest<P>(pub P);

impl<P: Number> Display for Shortest<P> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.to_f64().abs();
        if a.is_finite() && a != 0.0 && !(1e-5..1e16).contains(&a) {
            write!(f, "{:e}", self.0)
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// The fields of a segment row.
pub const SEGMENT_FIELDS: [&str; 6] = ["x0", "y0", "z0", "x1", "y1", "z1"];

/// Parses a segment row `x0,y0,z0,x1,y1,z1`, every finite coordinate within the world's bound
/// ([`nonexp_grid::WORLD_LIMIT`]: beyond it, marching would give NaN; a non-finite one gives
/// NaN, which is what it asks for).
pub fn segment_row(
    text: &str,
    line: u64,
    values: &mut Vec<f32>,
) -> Result<nonexp_simd::Segment, RowError> {
    parse_fields(text, &SEGMENT_FIELDS, line, values)?;
    let mut s = [0.0f32; 6];
    for ((slot, &v), name) in s.iter_mut().zip(values.iter()).zip(SEGMENT_FIELDS) {
        if v.is_finite() && v.abs() > nonexp_grid::WORLD_LIMIT {
            return Err(RowError::Input {
                line,
                message: format!(
                    "{name} = {v:e} is beyond the world's bound of {:e}",
                    nonexp_grid::WORLD_LIMIT
                ),
            });
        }
        *slot = v;
    }
    Ok(nonexp_simd::Segment::from(s))
}

/// Parses a row of exactly `names.len()` comma-separated numbers into `values`.
pub fn parse_fields<P: Number>(
    text: &str,
    names: &[&str],
    line: u64,
    values: &mut Vec<P>,
) -> Result<(), RowError> {
    let fields: Vec<&str> = text.split(',').collect();
    if fields.len() != names.len() {
        let plural = if names.len() == 1 { "" } else { "s" };
        return Err(RowError::Input {
            line,
            message: format!(
                "expected {} field{plural} ({}), found {}",
                names.len(),
                names.join(","),
                fields.len()
            ),
        });
    }
    values.clear();
    for (index, (field, name)) in fields.iter().zip(names).enumerate() {
        let field = field.trim();
        if field.is_empty() {
            return Err(RowError::Input {
                line,
                message: format!("field {} ({name}) is empty", index + 1),
            });
        }
        match field.parse::<P>() {
            Ok(v) => values.push(v),
            Err(err) => {
                return Err(RowError::Input {
                    line,
                    message: format!(
                        "field {} ({name}): {field:?} is not a number ({err})",
                        index + 1
                    ),
                })
            }
        }
    }
    Ok(())
}

/// Calls `handle(line_number, trimmed_text)` for every row that is not blank or a `#` comment.
pub fn for_each_row<R: BufRead + ?Sized>(
    input: &mut R,
    mut handle: impl FnMut(u64, &str) -> Result<(), RowError>,
) -> Result<(), RowError> {
    let mut raw = Vec::new();
    let mut line: u64 = 0;
    loop {
        raw.clear();
        if input.read_until(b'\n', &mut raw)? == 0 {
            return Ok(());
        }
        line += 1;
        let Ok(text) = std::str::from_utf8(&raw) else {
            return Err(RowError::Input { line, message: "not valid UTF-8".to_string() });
        };
        let text = text.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        handle(line, text)?;
    }
}

/// Runs `body` from stdin to a buffered stdout and maps its outcome to the exit-status
/// contract: a malformed row is a [`UsageError`] `line N: ...` (status 2, printed after `error: `), a closed stdout
/// (broken pipe) ends quietly, other I/O failures are runtime errors (status 1). Rows written
/// before an error stay written.
pub fn run_stdio(
    command: &str,
    body: impl FnOnce(&mut dyn BufRead, &mut BufWriter<io::StdoutLock<'static>>) -> Result<(), RowError>,
) -> anyhow::Result<()> {
    crate::stdout::require_open().map_err(|e| e.context(command.to_string()))?;
    let stdin = io::stdin();
    let mut input = stdin.lock();
    let mut out = BufWriter::with_capacity(1 << 16, io::stdout().lock());
    let result = body(&mut input, &mut out);
    let flushed = out.flush();
    let broken_pipe = |e: &io::Error| e.kind() == io::ErrorKind::BrokenPipe;
    match result {
        Err(RowError::Io(e)) if broken_pipe(&e) => Ok(()),
        Err(RowError::Io(e)) => {
            Err(anyhow::Error::new(e)
                .context(format!("{command}: reading stdin or writing stdout")))
        }
        Err(RowError::Input { line, message }) => {
            Err(UsageError(format!("line {line}: {message}")).into())
        }
        Ok(()) => match flushed {
            Err(e) if broken_pipe(&e) => Ok(()),
            Err(e) => Err(anyhow::Error::new(e).context(format!("{command}: writing stdout"))),
            Ok(()) => Ok(()),
        },
    }
}
