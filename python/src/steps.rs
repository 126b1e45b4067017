//! The official operator's contract on CPU: `sigmat` and `gamma` of shape `[rays, steps]`
//! (optical depth and mode of each step, in ray order), the transmittance after every step
//! out, and the backward pass from an upstream gradient on every output.
//!
//! The backward pass is the memoryless adjoint (DESIGN.md §1): it starts from each ray's final
//! transmittance and recovers the earlier states by inverting the steps, so it needs no stored
//! forward states. Where a state was rounded away (`T = 0` or subnormal), that ray's states are
//! recomputed forward from `T = 1` and the rest of its reverse pass uses them.

use nonexp_core::adjoint::{adjoint_step, adjoint_step_from};
use nonexp_core::step::step;
use nonexp_core::Precision;
use numpy::{Element, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::elementwise::{extract, slices};

/// The transmittance after each step of each ray, from `T = 1`.
fn forward<P: Precision + Send + Sync>(sigmat: &[P], gamma: &[P], steps: usize) -> Vec<P> {
    let mut out = vec![P::splat(1.0); sigmat.len()];
    out.par_chunks_mut(steps.max(1))
        .zip(sigmat.par_chunks(steps.max(1)).zip(gamma.par_chunks(steps.max(1))))
        .for_each(|(t_out, (s, g))| {
            let mut t = P::splat(1.0);
            for ((o, &s), &g) in t_out.iter_mut().zip(s).zip(g) {
                t = step(t, s, g);
                *o = t;
            }
        });
    out
}

/// One ray's reverse pass: gradients of every step into `d_s` and `d_g`; whether it had to
/// recompute its states.
fn backward_ray<P: Precision>(
    (s, g, d_t): (&[P], &[P], &[P]),
    t_final: P,
    (d_s, d_g): (&mut [P], &mut [P]),
) -> bool {
    let mut carried = P::splat(0.0);
    let mut t = t_final;
    let mut stored: Option<Vec<P>> = None;
    for i in (0..s.len()).rev() {
        carried = carried + d_t[i];
        let states = match &stored {
            Some(states) => states,
            None => match adjoint_step(t, s[i], g[i], carried) {
                Ok(r) => {
                    (d_s[i], d_g[i], carried, t) = (r.d_sigma_dt, r.d_gamma, r.d_t_prev, r.t_prev);
                    continue;
                }
                Err(_) => {
                    // States before each step, from T = 1.
                    let mut before = Vec::with_capacity(i + 1);
                    let mut state = P::splat(1.0);
                    for j in 0..=i {
                        before.push(state);
                        state = step(state, s[j], g[j]);
                    }
                    stored.insert(before)
                }
            },
        };
        let r = adjoint_step_from(states[i], s[i], g[i], carried);
        (d_s[i], d_g[i], carried) = (r.d_sigma_dt, r.d_gamma, r.d_t_prev);
    }
    stored.is_some()
}

/// `transmittance_steps(sigmat, gamma, steps)`: flat `[rays * steps]` arrays in, the
/// transmittance after every step out (same layout).
#[pyfunction]
fn transmittance_steps<'py>(
    py: Python<'py>,
    sigmat: &Bound<'py, PyAny>,
    gamma: &Bound<'py, PyAny>,
    steps: usize,
    double: bool,
) -> PyResult<Py<PyAny>> {
    fn go<'py, P: Element + Precision + Send + Sync>(
        py: Python<'py>,
        args: [&Bound<'py, PyAny>; 2],
        steps: usize,
    ) -> PyResult<Py<PyAny>> {
        let arrays = extract::<P, 2>(args)?;
        let ([s, g], len) = slices(&arrays)?;
        check_layout(len, steps)?;
        let out = py.detach(|| forward(s, g, steps));
        Ok(PyArray1::from_vec(py, out).into_any().unbind())
    }
    if double {
        go::<f64>(py, [sigmat, gamma], steps)
    } else {
        go::<f32>(py, [sigmat, gamma], steps)
    }
}

fn check_layout(len: usize, steps: usize) -> PyResult<()> {
    if steps == 0 && len > 0 || steps > 0 && !len.is_multiple_of(steps) {
        return Err(PyValueError::new_err(format!(
            "{len} values are not a whole number of rays of {steps} steps"
        )));
    }
    Ok(())
}

/// The backward pass of [`transmittance_steps`]: from `sigmat`, `gamma`, each ray's final
/// transmittance `t_final` (`[rays]`) and the upstream gradient on every output `grad_t`,
/// `(grad_sigmat, grad_gamma, rays_recomputed)`.
#[pyfunction]
fn transmittance_steps_backward<'py>(
    py: Python<'py>,
    sigmat: &Bound<'py, PyAny>,
    gamma: &Bound<'py, PyAny>,
    t_final: &Bound<'py, PyAny>,
    grad_t: &Bound<'py, PyAny>,
    steps: usize,
    double: bool,
) -> PyResult<Py<PyAny>> {
    fn go<'py, P: Element + Precision + Send + Sync>(
        py: Python<'py>,
        [sigmat, gamma, t_final, grad_t]: [&Bound<'py, PyAny>; 4],
        steps: usize,
    ) -> PyResult<Py<PyAny>> {
        let arrays = extract::<P, 3>([sigmat, gamma, grad_t])?;
        let ([s, g, d_t], len) = slices(&arrays)?;
        check_layout(len, steps)?;
        let finals = extract::<P, 1>([t_final])?;
        let ([t_final], rays) = slices(&finals)?;
        if rays * steps != len {
            return Err(PyValueError::new_err(format!(
                "t_final has {rays} values for {} rays",
                len / steps.max(1)
            )));
        }
        let (d_s, d_g, recomputed) = py.detach(|| {
            let zero = P::splat(0.0);
            let (mut d_s, mut d_g) = (vec![zero; len], vec![zero; len]);
            let chunk = steps.max(1);
            let recomputed: usize = d_s
                .par_chunks_mut(chunk)
                .zip(d_g.par_chunks_mut(chunk))
                .enumerate()
                .map(|(ray, (ds, dg))| {
                    let at = ray * chunk..(ray + 1) * chunk;
                    let inputs = (&s[at.clone()], &g[at.clone()], &d_t[at]);
                    usize::from(backward_ray(inputs, t_final[ray], (ds, dg)))
                })
                .sum();
            (d_s, d_g, recomputed)
        });
        let (d_s, d_g) = (PyArray1::from_vec(py, d_s), PyArray1::from_vec(py, d_g));
        Ok((d_s, d_g, recomputed).into_pyobject(py)?.into_any().unbind())
    }
    if double {
        go::<f64>(py, [sigmat, gamma, t_final, grad_t], steps)
    } else {
        go::<f32>(py, [sigmat, gamma, t_final, grad_t], steps)
    }
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(transmittance_steps, m)?)?;
    m.add_function(wrap_pyfunction!(transmittance_steps_backward, m)?)?;
    Ok(())
}
