//! Accuracy and cost of the f32 inverse methods: ours, the published Newton-k and the literal
//! closed form, over the sweep of [`crate::sweep`] against the f64 inverse.

use std::hint::black_box;
use std::time::{Duration, Instant};

use nonexp_core::inverse::optical_depth;
use nonexp_core::reference::{closed_form, newton};

use crate::sweep::{self, Inputs};
use crate::timing::median_of;

/// A way of computing `tau = f^-1(y, g)` in f32.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// `nonexp_core::inverse::optical_depth::<f32>`.
    Ours,
    /// The official operator's Newton iteration with this many steps.
    Newton(u8),
    /// `A + W0(B e^-A)` evaluated literally.
    ClosedForm,
}

impl Method {
    /// Every method, in the order tables list them.
    pub const ALL: [Method; 10] = [
        Method::Ours,
        Method::Newton(1),
        Method::Newton(2),
        Method::Newton(3),
        Method::Newton(4),
        Method::Newton(5),
        Method::Newton(6),
        Method::Newton(7),
        Method::Newton(8),
        Method::ClosedForm,
    ];

    /// Machine name (CSV): `ours`, `newton-5`, `closed-form`.
    pub fn name(self) -> String {
        match self {
            Method::Ours => "ours".to_string(),
            Method::Newton(k) => format!("newton-{k}"),
            Method::ClosedForm => "closed-form".to_string(),
        }
    }

    /// Human name (charts, markdown).
    pub fn label(self) -> String {
        match self {
            Method::Ours => "ours".to_string(),
            Method::Newton(k) => format!("Newton-{k}"),
            Method::ClosedForm => "closed form".to_string(),
        }
    }

    /// One evaluation.
    #[inline]
    pub fn eval(self, y: f32, g: f32) -> f32 {
        match self {
            Method::Ours => optical_depth(y, g),
            Method::Newton(k) => newton(y, g, usize::from(k)),
            Method::ClosedForm => closed_form(y, g),
        }
    }

    /// Evaluates over whole arrays; each method gets its own loop (with a constant iteration
    /// count for Newton), so timing measures the method and not the dispatch.
    pub fn eval_into(self, y: &[f32], g: &[f32], out: &mut [f32]) {
        fn each(y: &[f32], g: &[f32], out: &mut [f32], f: impl Fn(f32, f32) -> f32) {
            for ((o, &yi), &gi) in out.iter_mut().zip(y).zip(g) {
                *o = f(yi, gi);
            }
        }
        match self {
            Method::Ours => each(y, g, out, optical_depth::<f32>),
            Method::Newton(1) => each(y, g, out, |a, b| newton(a, b, 1)),
            Method::Newton(2) => each(y, g, out, |a, b| newton(a, b, 2)),
            Method::Newton(3) => each(y, g, out, |a, b| newton(a, b, 3)),
            Method::Newton(4) => each(y, g, out, |a, b| newton(a, b, 4)),
            Method::Newton(5) => each(y, g, out, |a, b| newton(a, b, 5)),
            Method::Newton(6) => each(y, g, out, |a, b| newton(a, b, 6)),
            Method::Newton(7) => each(y, g, out, |a, b| newton(a, b, 7)),
            Method::Newton(8) => each(y, g, out, |a, b| newton(a, b, 8)),
            Method::Newton(k) => each(y, g, out, |a, b| newton(a, b, usize::from(k))),
            Method::ClosedForm => each(y, g, out, closed_form::<f32>),
        }
    }
}

/// The kernel in f64 without the domain check, so a slightly negative `tau` (the closed form
/// near `y = 1`) still has a meaningful round trip.
fn kernel_f64(tau: f64, g: f64) -> f64 {
    g * (-tau).exp() + (1.0 - g) * (1.0 - 0.5 * tau).max(0.0)
}

/// How one method did on the sweep.
#[derive(Clone, Debug)]
pub struct MethodStats {
    /// The method measured.
    pub method: Method,
    /// Nanoseconds per evaluation on one thread: the median over the repetitions of (time for
    /// the whole sweep / number of inputs).
    pub ns_per_eval: f64,
    /// Largest error in ulp of f32; `inf` if any result was non-finite.
    pub max_ulp: f64,
    /// Median error in ulp (non-finite results count as `inf`).
    pub median_ulp: f64,
    /// Fraction of results that were NaN or infinite (the reference is always finite).
    pub nonfinite_fraction: f64,
    /// Largest `|f(tau) - y|` over finite results, `f` in f64 at the f32 `tau`.
    pub max_roundtrip: f64,
    /// The input with the largest finite ulp error, and that error.
    pub worst_finite: (f32, f32, f64),
    /// The input with the largest round-trip error.
    pub worst_roundtrip: (f32, f32),
}

/// One method's stability map: max error (ulp) per cell, row-major (`rows` rows); a cell
/// none of whose samples is a valid input holds NaN.
#[derive(Clone, Debug)]
pub struct MethodMap {
    /// The method mapped.
    pub method: Method,
    /// `main[row * MAP_MAIN_COLS + col]` over log10 y.
    pub main: Vec<f64>,
    /// `near_one[row * MAP_NEAR_ONE_COLS + col]` over k, y = 1 - 10^-k.
    pub near_one: Vec<f64>,
}

/// Map geometry: log10 y from the smallest subnormal to 1.
pub const MAP_LOG_Y: (f64, f64) = (-44.8, 0.0);
/// `k` for the strip `y = 1 - 10^-k`.
pub const MAP_NEAR_ONE_K: (f64, f64) = (0.3, 7.3);
/// Rows: `u = log10(g / (1 - g))`; `|u| > MAP_LOGIT_EXACT` are the exact `g = 0` / `g = 1` rows.
pub const MAP_LOGIT: (f64, f64) = (-8.0, 8.0);
/// Row coordinates at or below `-MAP_LOGIT_EXACT` sample exactly `g = 0`, at or above
/// `MAP_LOGIT_EXACT` exactly `g = 1` ([`gamma_of_logit`]): the rows where the modes are pure.
pub const MAP_LOGIT_EXACT: f64 = 7.5;
/// Columns of the main strip, evenly spaced over [`MAP_LOG_Y`] (0.2 decades of `y` each).
pub const MAP_MAIN_COLS: usize = 224;
/// Columns of the near-one strip, evenly spaced over [`MAP_NEAR_ONE_K`] (0.1 in `k` each).
pub const MAP_NEAR_ONE_COLS: usize = 70;
/// Rows of both strips, evenly spaced over [`MAP_LOGIT`] (1/6 of a decade of `g / (1 - g)`
/// each).
pub const MAP_ROWS: usize = 96;
/// Samples per cell along each axis (the cell shows the maximum).
const MAP_SUB: usize = 2;

/// `g` for the row coordinate `u` (logit scale, exact 0 and 1 at the ends).
pub fn gamma_of_logit(u: f64) -> f64 {
    if u <= -MAP_LOGIT_EXACT {
        0.0
    } else if u >= MAP_LOGIT_EXACT {
        1.0
    } else {
        1.0 / (1.0 + 10f64.powf(-u))
    }
}

/// Everything `chart inverse` draws and `demo` tabulates.
pub struct Measurement {
    /// Inputs of the sweep ([`Options::inputs`]): what every method's errors and timings are
    /// over.
    pub n_inputs: usize,
    /// Timed passes of the whole sweep per method ([`Options::reps`], at least 1).
    pub reps: usize,
    /// One per method, in the order of [`Method::ALL`].
    pub stats: Vec<MethodStats>,
    /// One per method, in the order of [`Method::ALL`].
    pub maps: Vec<MethodMap>,
    /// Wall time of the whole measurement: reference, errors, timings and maps.
    pub elapsed: Duration,
}

/// How much to measure.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Inputs of the sweep ([`sweep::inputs`]).
    pub inputs: usize,
    /// Timed passes of the whole sweep per method, the methods interleaved in each; 0 counts
    /// as 1.
    pub reps: usize,
    /// Seed of the sweep's inputs: the same seed measures the same inputs.
    pub seed: u64,
}

impl Options {
    /// The progress steps [`measure`] reports in all.
    #[must_use]
    pub fn steps(&self) -> u64 {
        (Method::ALL.len() * (2 + self.reps.max(1))) as u64 + 1
    }
}

fn stats_for(
    method: Method,
    inputs: &Inputs,
    reference: &[f64],
    out: &[f32],
    ns_per_eval: f64,
) -> MethodStats {
    let mut errors = Vec::with_capacity(out.len());
    let mut nonfinite = 0usize;
    let mut worst_finite = (f32::NAN, f32::NAN, 0.0);
    let mut max_roundtrip = 0.0f64;
    let mut worst_roundtrip = (f32::NAN, f32::NAN);
    for (((&y, &g), &r), &t) in inputs.y.iter().zip(&inputs.g).zip(reference).zip(out) {
        if !r.is_finite() {
            continue; // no meaningful error (y = 0); the sweep does not generate these
        }
        let e = sweep::ulp_error(t, r);
        if e.is_finite() {
            if e > worst_finite.2 {
                worst_finite = (y, g, e);
            }
            let rt = (kernel_f64(f64::from(t), f64::from(g)) - f64::from(y)).abs();
            if rt > max_roundtrip {
                max_roundtrip = rt;
                worst_roundtrip = (y, g);
            }
        } else {
            nonfinite += 1;
        }
        errors.push(e);
    }
    let counted = errors.len();
    let max_ulp = errors.iter().copied().fold(0.0, f64::max);
    MethodStats {
        method,
        ns_per_eval,
        max_ulp,
        median_ulp: median_of(&mut errors),
        nonfinite_fraction: if counted == 0 { f64::NAN } else { nonfinite as f64 / counted as f64 },
        max_roundtrip,
        worst_finite,
        worst_roundtrip,
    }
}

/// Cell values of one strip: `xs(col, sub)` gives `y`, rows over the logit of `g`.
fn map_strip(
    method: Method,
    cols: usize,
    y_of: &dyn Fn(f64) -> f64,
    x_range: (f64, f64),
) -> Vec<f64> {
    let mut cells = vec![f64::NAN; cols * MAP_ROWS];
    let (x0, x1) = x_range;
    let (u0, u1) = MAP_LOGIT;
    for row in 0..MAP_ROWS {
        for col in 0..cols {
            let mut worst: Option<f64> = None;
            for sy in 0..MAP_SUB {
                let u = u0
                    + (u1 - u0) * (row as f64 + (sy as f64 + 0.5) / MAP_SUB as f64)
                        / MAP_ROWS as f64;
                let g = gamma_of_logit(u) as f32;
                for sx in 0..MAP_SUB {
                    let x = x0
                        + (x1 - x0) * (col as f64 + (sx as f64 + 0.5) / MAP_SUB as f64)
                            / cols as f64;
                    let y = y_of(x) as f32;
                    if !(y > 0.0 && y <= 1.0) {
                        continue;
                    }
                    let reference = optical_depth::<f64>(f64::from(y), f64::from(g));
                    if !reference.is_finite() {
                        continue;
                    }
                    let e = sweep::ulp_error(method.eval(y, g), reference);
                    worst = Some(worst.map_or(e, |w: f64| w.max(e)));
                }
            }
            if let (Some(w), Some(cell)) = (worst, cells.get_mut(row * cols + col)) {
                *cell = w;
            }
        }
    }
    cells
}

/// Runs the sweep: errors against the f64 inverse, timings, and the stability maps.
/// `progress(steps, phase)` is called as work is done, [`Options::steps`] steps in all.
pub fn measure(opts: Options, mut progress: impl FnMut(u64, &str)) -> Measurement {
    let start = Instant::now();
    let methods = Method::ALL;
    let reps = opts.reps.max(1);

    let inputs = sweep::inputs(opts.inputs, opts.seed);
    let reference: Vec<f64> = inputs
        .y
        .iter()
        .zip(&inputs.g)
        .map(|(&y, &g)| optical_depth::<f64>(f64::from(y), f64::from(g)))
        .collect();
    progress(1, "accuracy");

    // One untimed pass per method: its results give the errors, and it warms the caches.
    let mut outputs: Vec<Vec<f32>> = Vec::with_capacity(methods.len());
    for m in methods {
        let mut out = vec![0.0f32; inputs.y.len()];
        m.eval_into(&inputs.y, &inputs.g, &mut out);
        outputs.push(out);
        progress(1, "accuracy");
    }

    // Timing: methods interleaved within each repetition so drifts hit all of them alike.
    let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(reps); methods.len()];
    let mut scratch = vec![0.0f32; inputs.y.len()];
    let n = inputs.y.len().max(1) as f64;
    for _ in 0..reps {
        for (m, samples) in methods.iter().zip(times.iter_mut()) {
            let t0 = Instant::now();
            m.eval_into(black_box(&inputs.y), black_box(&inputs.g), &mut scratch);
            black_box(&mut scratch);
            samples.push(t0.elapsed().as_secs_f64() * 1e9 / n);
            progress(1, "timing");
        }
    }

    let mut stats = Vec::with_capacity(methods.len());
    for ((m, out), samples) in methods.iter().zip(&outputs).zip(times.iter_mut()) {
        stats.push(stats_for(*m, &inputs, &reference, out, median_of(samples)));
    }

    let log_y = |x: f64| 10f64.powf(x);
    let near_one = |k: f64| 1.0 - 10f64.powf(-k);
    let mut maps = Vec::with_capacity(methods.len());
    for m in methods {
        maps.push(MethodMap {
            method: m,
            main: map_strip(m, MAP_MAIN_COLS, &log_y, MAP_LOG_Y),
            near_one: map_strip(m, MAP_NEAR_ONE_COLS, &near_one, MAP_NEAR_ONE_K),
        });
        progress(1, "maps");
    }

    Measurement { n_inputs: inputs.y.len(), reps, stats, maps, elapsed: start.elapsed() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_measurement_has_every_method() {
        let options = Options { inputs: 2000, reps: 1, seed: 3 };
        let mut steps = 0;
        let m = measure(options, |n, _| steps += n);
        assert_eq!(steps, options.steps());
        assert_eq!(m.stats.len(), 10);
        let ours = &m.stats[0];
        assert_eq!(ours.method, Method::Ours);
        assert!(ours.max_ulp <= 1.0, "ours: {} ulp", ours.max_ulp);
        assert_eq!(ours.nonfinite_fraction, 0.0);
        // The literal closed form breaks down near g = 1 (non-finite) and y = 1.
        let closed = &m.stats[9];
        assert!(closed.nonfinite_fraction > 0.0);
        // One Newton step is far from converged.
        assert!(m.stats[1].max_ulp > 1e3);
        assert_eq!(m.maps[0].main.len(), MAP_MAIN_COLS * MAP_ROWS);
    }
}
