//! The error kind that maps to exit status 2.

use std::fmt;

/// Bad input or a bad combination of arguments: printed as is on stderr, exit status 2.
/// Every other error is a runtime failure (exit status 1).
#[derive(Debug)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}
