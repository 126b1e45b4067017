//! A subcommand run from another program (the Python package's `voxelize`, `fit`, `render`):
//! the binary's parsing, checks, work, atomic outputs and messages, with the report handed
//! back instead of printed and the exit status as a value instead of the process's end.
//!
//! So a library caller meets every rule the binary keeps (no input overwritten, all outputs or
//! none) and reads the same error text a shell user would.

use std::ffi::OsString;
use std::fmt;
use std::sync::{Mutex, PoisonError};

use clap::{CommandFactory, FromArgMatches};

use crate::error::UsageError;
use crate::{negative_values_reach_range_checks, run_committed, stdout, Cli};

/// Held while a command runs: a command's staged outputs and its captured report are
/// process-wide, so two commands at once would commit or read each other's.
static RUNNING: Mutex<()> = Mutex::new(());

/// Why a command failed: the message the binary prints after `error: `, and its exit status.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Failure {
    /// What was wrong, naming the flag, file or value (without the leading `error: `).
    pub message: String,
    /// The binary's exit status for it: 2 bad arguments or input, 1 a runtime failure (a file
    /// that cannot be written).
    pub status: u8,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

impl From<&anyhow::Error> for Failure {
    fn from(err: &anyhow::Error) -> Failure {
        let input = |message: &str| Failure {
            message: message.strip_prefix("error: ").unwrap_or(message).to_string(),
            status: 2,
        };
        if let Some(usage) = err.downcast_ref::<UsageError>() {
            input(&usage.0)
        } else if let Some(nonexp_prefilter::Error::Input(message)) =
            err.downcast_ref::<nonexp_prefilter::Error>()
        {
            input(message)
        } else {
            Failure { message: format!("{err:#}"), status: 1 }
        }
    }
}

/// Runs `nonexp ARGS...` (`args` without the program name, e.g. `["voxelize", "m.obj", "-o",
/// "g.nxg"]`) and returns what it would have printed on standard output. `--help` and
/// `--version` succeed with their text as the report. Progress bars still go to standard error
/// when it is a terminal. Commands run one at a time.
pub fn run<I, T>(args: I) -> Result<String, Failure>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let _one_at_a_time = RUNNING.lock().unwrap_or_else(PoisonError::into_inner);
    let argv = std::iter::once(OsString::from("nonexp")).chain(args.into_iter().map(Into::into));
    let matches =
        match negative_values_reach_range_checks(Cli::command()).try_get_matches_from(argv) {
            Ok(matches) => matches,
            Err(e) => return parse_outcome(&e),
        };
    let cli = Cli::from_arg_matches(&matches).map_err(|e| parse_failure(&e))?;
    let (outcome, report) = stdout::captured(|| run_committed(cli));
    match outcome {
        Ok(()) => Ok(report),
        Err(err) => Err(Failure::from(&err)),
    }
}

/// What clap's refusal of the arguments means: help and version texts are reports, the rest
/// usage errors (as is the help clap shows for a
/// missing subcommand, which the binary exits 2 on).
fn parse_outcome(e: &clap::Error) -> Result<String, Failure> {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => Ok(e.render().to_string()),
        _ => Err(parse_failure(e)),
    }
}

fn parse_failure(e: &clap::Error) -> Failure {
    let text = e.render().to_string();
    let text = text.trim_end();
    Failure { message: text.strip_prefix("error: ").unwrap_or(text).to_string(), status: 2 }
}
