//! The error type of meshes and of the prefiltering pipeline built on them.
//!
//! Two kinds, because a caller reacts to them differently: bad input is the user's to fix (a
//! command-line tool reports it as a usage error), a broken invariant is a bug to report.

use core::fmt;

/// What went wrong, with a message that names the input or the value at fault.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Error {
    /// A mesh, grid, scene name or option that cannot be used as given.
    Input(String),
    /// Something the pipeline relies on did not hold.
    Internal(String),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Input(m) | Error::Internal(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Error {}

impl From<nonexp_grid::GridError> for Error {
    fn from(e: nonexp_grid::GridError) -> Self {
        Error::Internal(e.to_string())
    }
}

/// The crate's fallible results, every failure an [`Error`].
pub type Result<T> = core::result::Result<T, Error>;

/// What the crate's own tests return: any error, with `?` on strings and library errors alike.
#[cfg(test)]
pub(crate) type TestResult<T = ()> = core::result::Result<T, Box<dyn std::error::Error>>;
