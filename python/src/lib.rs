//! The native half of the `nonexp` Python package: the core's kernels over flat, contiguous
//! NumPy arrays of one precision, the official operator's contract (`[rays, steps]` in, the
//! transmittance after every step out, and its backward by the memoryless adjoint), grids, and
//! the CLI's subcommands run in process.
//!
//! Broadcasting, dtype choice and shapes live in `nonexp/__init__.py`; here every array is one
//! dimension long, all of one length and one float type, so each function is a loop the
//! compiler vectorises, run with the interpreter's lock released.

// PyO3's macros expand to the unsafe FFI glue of the CPython API; no code here is unsafe.
#![allow(unsafe_code)]
#![warn(missing_docs)]

mod commands;
mod elementwise;
mod grid;
mod steps;

use pyo3::prelude::*;

/// The native module, `nonexp._native`.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    elementwise::register(m)?;
    steps::register(m)?;
    commands::register(m)?;
    m.add_class::<grid::Grid>()?;
    Ok(())
}
