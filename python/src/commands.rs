//! The CLI's subcommands run in process (`nonexp_cli::invoke`), and the EXR images they write
//! read back, so that `voxelize`, `fit` and `render` in Python are the commands themselves:
//! the same checks, files and messages, with no second implementation to drift from them.

use std::ffi::OsString;
use std::path::PathBuf;

use nonexp_render::image::Image;
use numpy::PyArray1;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

/// Runs `nonexp ARGS...`: `(0, report)` on success, else `(exit status, message)`, the message
/// the binary prints after `error: `. The interpreter's lock is released while it runs.
#[pyfunction]
fn run_command(py: Python<'_>, args: Vec<OsString>) -> (u8, String) {
    match py.detach(|| nonexp_cli::invoke::run(args)) {
        Ok(report) => (0, report),
        Err(failure) => (failure.status, failure.message),
    }
}

/// An RGB EXR image as `(pixels, height, width)`, the pixels row by row, 3 floats each.
#[pyfunction]
fn read_exr<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Bound<'py, PyArray1<f32>>, u32, u32)> {
    let image = py.detach(|| Image::load(&path)).map_err(|e| {
        let message = e.to_string();
        if path.is_file() {
            PyValueError::new_err(message)
        } else {
            PyOSError::new_err(message)
        }
    })?;
    let flat: Vec<f32> = image.pixels.iter().flatten().copied().collect();
    Ok((PyArray1::from_vec(py, flat), image.height, image.width))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_command, m)?)?;
    m.add_function(wrap_pyfunction!(read_exr, m)?)?;
    Ok(())
}
