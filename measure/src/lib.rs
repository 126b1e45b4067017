//! Measuring the project's speed and accuracy, for `nonexp bench`, the charts and the demo.
//!
//! These machines are shared and noisy, so speed is only ever reported as ratios of variants
//! timed side by side in one run, their passes interleaved ([`timing`]). [`headline`] holds the
//! headline comparisons (on embedded test grids and on the fitted scene [`fitted`] builds),
//! [`files`] the throughput on given files (for the OpenVDB peer), and
//! [`inverse`] the accuracy and cost of the f32 inverse methods over the input sweep of
//! [`sweep`], against the f64 inverse; [`reciprocity`] maps the model's non-reciprocity across two
//! voxels. [`render_eval`] prefilters the procedural scenes and renders each grid against its
//! triangle mesh (image error, render cost), [`access`] counts the voxel data a path sample
//! reads. Results are plain data; formatting them is the caller's, with [`readable`] for the
//! numbers a person reads (rates, counts, values of any magnitude).
//!
//! ```
//! use nonexp_measure::inverse::{measure, Method, Options};
//! let m = measure(Options { inputs: 500, reps: 1, seed: 1 }, |_, _| {});
//! let ours = m.stats.iter().find(|s| s.method == Method::Ours).unwrap();
//! assert!(ours.max_ulp <= 1.0);
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod access;
pub mod cpu;
pub mod files;
pub mod fit_report;
pub mod fitted;
pub mod headline;
pub mod inverse;
pub mod json;
pub mod readable;
pub mod reciprocity;
pub mod render_eval;
pub mod sweep;
pub mod timing;
