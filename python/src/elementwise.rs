//! The core's scalar functions over arrays: kernel, inverse, telescoping step, memoryless
//! adjoint step and free-flight distance, each element on its own.

use nonexp_core::{adjoint, inverse, kernel, sampling, step, Precision, Real};
use numpy::{Element, PyArray1, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The arrays `args` as slices of one float type, all of one length.
pub(crate) fn slices<'a, P: Element, const N: usize>(
    arrays: &'a [PyReadonlyArray1<'_, P>; N],
) -> PyResult<([&'a [P]; N], usize)> {
    let mut out: [&[P]; N] = [&[]; N];
    for (o, a) in out.iter_mut().zip(arrays) {
        *o = a.as_slice().map_err(|e| PyValueError::new_err(format!("array: {e}")))?;
    }
    let len = out.first().map_or(0, |s| s.len());
    if let Some(other) = out.iter().find(|s| s.len() != len) {
        return Err(PyValueError::new_err(format!(
            "arrays of {len} and {} elements: the native functions take equal lengths",
            other.len()
        )));
    }
    Ok((out, len))
}

/// `f` of the `i`-th elements of `N` arrays, for every `i`, with the interpreter's lock
/// released.
fn map<'py, P, const N: usize>(
    py: Python<'py>,
    args: [&Bound<'py, PyAny>; N],
    f: impl Fn([P; N]) -> P + Sync,
) -> PyResult<Py<PyAny>>
where
    P: Element + Precision + Send + Sync,
{
    let arrays = extract::<P, N>(args)?;
    let (s, len) = slices(&arrays)?;
    let out: Vec<P> = py.detach(|| (0..len).map(|i| f(s.map(|a| a[i]))).collect());
    Ok(PyArray1::from_vec(py, out).into_any().unbind())
}

pub(crate) fn extract<'py, P: Element, const N: usize>(
    args: [&Bound<'py, PyAny>; N],
) -> PyResult<[PyReadonlyArray1<'py, P>; N]> {
    let list: Vec<PyReadonlyArray1<'py, P>> =
        args.iter().map(|a| a.extract()).collect::<PyResult<_>>()?;
    list.try_into().map_err(|_| PyValueError::new_err("wrong number of arrays"))
}

/// Runs `$f` (a closure over `[P; N]`) in f64 when `$double`, else in f32.
macro_rules! in_precision {
    ($py:expr, $double:expr, [$($arg:expr),+], $f:expr) => {
        if $double {
            map::<f64, _>($py, [$($arg),+], $f)
        } else {
            map::<f32, _>($py, [$($arg),+], $f)
        }
    };
}

/// `f(tau, g)`, the transmittance after optical depth `tau` in mode `g`.
#[pyfunction]
fn transmittance<'py>(
    py: Python<'py>,
    tau: &Bound<'py, PyAny>,
    g: &Bound<'py, PyAny>,
    double: bool,
) -> PyResult<Py<PyAny>> {
    in_precision!(py, double, [tau, g], |[t, g]| kernel::transmittance(t, g))
}

/// `f^-1(y, g)`, the optical depth at which the transmittance is `y`.
#[pyfunction]
fn optical_depth<'py>(
    py: Python<'py>,
    y: &Bound<'py, PyAny>,
    g: &Bound<'py, PyAny>,
    double: bool,
) -> PyResult<Py<PyAny>> {
    in_precision!(py, double, [y, g], |[y, g]| inverse::optical_depth(y, g))
}

/// One telescoping step from transmittance `t` by optical depth `sigma_dt` in mode `g`.
#[pyfunction(name = "step")]
fn telescoping_step<'py>(
    py: Python<'py>,
    t: &Bound<'py, PyAny>,
    sigma_dt: &Bound<'py, PyAny>,
    g: &Bound<'py, PyAny>,
    double: bool,
) -> PyResult<Py<PyAny>> {
    in_precision!(py, double, [t, sigma_dt, g], |[t, s, g]| step::step(t, s, g))
}

/// The free-flight distance for `u` from transmittance `t_in` through a constant segment
/// (`sigma`, `g`, `length`); NaN where the flight leaves the segment.
#[pyfunction]
fn sample_distance<'py>(
    py: Python<'py>,
    t_in: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
    sigma: &Bound<'py, PyAny>,
    g: &Bound<'py, PyAny>,
    length: &Bound<'py, PyAny>,
    double: bool,
) -> PyResult<Py<PyAny>> {
    in_precision!(py, double, [t_in, u, sigma, g, length], |[t, u, s, g, l]| {
        sampling::sample_distance(t, u, s, g, l).unwrap_or(Real::splat(f64::NAN))
    })
}

/// The memoryless adjoint of [`step`] at each element: `(t_prev, d_sigma_dt, d_gamma,
/// d_t_prev, lost)`, `lost` true (and the rest NaN) where `t_prev` cannot be recovered.
#[pyfunction]
fn adjoint_step<'py>(
    py: Python<'py>,
    t: &Bound<'py, PyAny>,
    sigma_dt: &Bound<'py, PyAny>,
    g: &Bound<'py, PyAny>,
    d_t: &Bound<'py, PyAny>,
    double: bool,
) -> PyResult<Py<PyAny>> {
    if double {
        adjoint_in::<f64>(py, [t, sigma_dt, g, d_t])
    } else {
        adjoint_in::<f32>(py, [t, sigma_dt, g, d_t])
    }
}

fn adjoint_in<'py, P>(py: Python<'py>, args: [&Bound<'py, PyAny>; 4]) -> PyResult<Py<PyAny>>
where
    P: Element + Precision + Send + Sync,
{
    let arrays = extract::<P, 4>(args)?;
    let ([t, s, g, d], len) = slices(&arrays)?;
    let nan = P::splat(f64::NAN);
    let (columns, lost) = py.detach(|| {
        let mut columns: [Vec<P>; 4] = core::array::from_fn(|_| Vec::with_capacity(len));
        let mut lost = Vec::with_capacity(len);
        for i in 0..len {
            let r = adjoint::adjoint_step(t[i], s[i], g[i], d[i]);
            let values = r.map_or([nan; 4], |a| [a.t_prev, a.d_sigma_dt, a.d_gamma, a.d_t_prev]);
            for (c, v) in columns.iter_mut().zip(values) {
                c.push(v);
            }
            lost.push(r.is_err());
        }
        (columns, lost)
    });
    let [a, b, c, e] = columns.map(|c| PyArray1::from_vec(py, c).into_any());
    let lost = PyArray1::from_vec(py, lost).into_any();
    Ok((a, b, c, e, lost).into_pyobject(py)?.into_any().unbind())
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(transmittance, m)?)?;
    m.add_function(wrap_pyfunction!(optical_depth, m)?)?;
    m.add_function(wrap_pyfunction!(telescoping_step, m)?)?;
    m.add_function(wrap_pyfunction!(sample_distance, m)?)?;
    m.add_function(wrap_pyfunction!(adjoint_step, m)?)?;
    Ok(())
}
