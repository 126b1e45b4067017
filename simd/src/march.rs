//! Transmittance and free-flight sampling along segments through a [`SparseGrid`]: the public
//! API over the scalar traversal ([`crate::traverse`]), the 8-lane packets ([`crate::packet`])
//! and `rayon` across packets.
//!
//! ```
//! use nonexp_simd::grid::SparseGrid;
//! use nonexp_simd::march::{transmittance, MarchOptions};
//! // A 2^3 grid filled with sigma_t = 4 in mode gamma = 0.5 (unit cube: voxels 1/2 wide).
//! let grid = SparseGrid::from_dense(2, &[4.0; 8], Some(&[0.5; 8])).unwrap();
//! let seg = [-1.0, 0.25, 0.25, 2.0, 0.25, 0.25]; // crosses the cube along x: length 1 inside
//! let t = transmittance(&grid, &seg, &MarchOptions::exact());
//! assert!((t - nonexp_core::kernel::transmittance(4.0_f32, 0.5)).abs() < 1e-6);
//! let beer = transmittance(&grid, &seg, &MarchOptions::exact().exponential());
//! assert!((beer - (-4.0_f32).exp()).abs() < 1e-6);
//! ```
//!
//! # Modes
//!
//! - [`Mode::Exact`]: the voxel DDA with exact segment lengths. For nearest-neighbour fields the
//!   telescoping step makes this the continuous model's transmittance; runs of equal `gamma`
//!   are fused into one step each.
//! - [`Mode::FixedStep`]: the paper's estimator: trilinear `sigma_t` (and sigma-weighted
//!   `gamma`) at the midpoints of steps of a fixed length, telescoped step by step.
//! - `exponential`: Beer-Lambert on the same traversal, `exp(-sum sigma_t dt)` once at the end;
//!   `gamma` is not read.
//!
//! Results for invalid input: NaN for non-finite endpoints (or a length that overflows) and
//! for a fixed step that is not positive or would need more than
//! [`MAX_SAMPLES`](crate::traverse::MAX_SAMPLES) samples; 1 for segments that miss the grid or
//! have zero length.

use nonexp_core::inverse::optical_depth;
use nonexp_core::sampling::sample_distance;
use nonexp_core::step::step;
use nonexp_core::Real;
use rayon::prelude::*;

use crate::counters::{Counter, Counts, NoCounter};
use crate::grid::SparseGrid;
use crate::packet::{self, THRESHOLD_SLACK};
use crate::sggx;
use crate::traverse::{dda, endpoints, march, setup, with_view, Accumulate, Channel, View, WithView};

/// How the segment is integrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// Voxel DDA with exact segment lengths (nearest-neighbour field).
    Exact,
    /// Fixed steps of this many voxel lengths, trilinear samples at step midpoints.
    FixedStep(f32),
}

/// Options shared by every marcher.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarchOptions {
    pub mode: Mode,
    /// Beer-Lambert instead of the non-exponential model (`gamma` ignored).
    pub exponential: bool,
}

impl Default for MarchOptions {
    fn default() -> Self {
        MarchOptions::exact()
    }
}

impl MarchOptions {
    /// Exact DDA, non-exponential.
    #[must_use]
    pub const fn exact() -> Self {
        MarchOptions { mode: Mode::Exact, exponential: false }
    }
    /// Fixed-step trilinear marching with steps of `step` voxel lengths, non-exponential.
    #[must_use]
    pub const fn fixed_step(step: f32) -> Self {
        MarchOptions { mode: Mode::FixedStep(step), exponential: false }
    }
    /// The same options in exponential mode.
    #[must_use]
    pub const fn exponential(mut self) -> Self {
        self.exponential = true;
        self
    }
}

/// A free-flight event: where along the segment the transmittance fell to `U`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeFlight {
    /// World distance from the segment's start.
    pub distance: f32,
    /// The voxel it happened in (for fixed steps: the voxel of the step's sample point,
    /// clamped to the grid).
    pub voxel: [u32; 3],
}

/// Slightly below `e^-2`, so that `t <= g * TAIL_KINK` in `f32` implies `t <= g e^-2` exactly.
pub(crate) const TAIL_KINK: f32 = 0.135_335_2;

/// True when a run entered with transmittance `t` is past the kink of both modes: there
/// `f(f^-1(T, g) + d, g) = T e^-d` whatever `g` (only the exponential part is left), so a change
/// of mode need not end the run, and opaque stretches with varying `gamma` cost one `exp`.
#[inline(always)]
pub(crate) fn in_tail_of_both(t: f32, g_run: f32, g_next: f32) -> bool {
    t <= g_run * TAIL_KINK && t <= g_next * TAIL_KINK
}

/// Transmittance by runs of equal `gamma` (the fused telescoping update), one ray; runs past
/// the kink continue across changes of `gamma` ([`in_tail_of_both`]).
struct Runs {
    t: f32,
    gamma: f32,
    depth: f32,
}

impl Runs {
    fn new() -> Self {
        Runs { t: 1.0, gamma: 1.0, depth: 0.0 }
    }
    #[inline(always)]
    fn flush(&mut self) {
        if self.depth > 0.0 {
            self.t = step(self.t, self.depth, self.gamma);
        }
    }
    /// Starts a run in mode `gamma` if it differs from the current one; returns true if it did.
    #[inline(always)]
    fn enter(&mut self, gamma: f32) -> bool {
        // IEEE equality: the only two bit patterns it merges, -0 and +0, are the same mode.
        if gamma != self.gamma {
            if in_tail_of_both(self.t, self.gamma, gamma) {
                // Only the exponential part is left in either mode: the run goes on.
                self.gamma = gamma;
                return false;
            }
            self.flush();
            self.gamma = gamma;
            self.depth = 0.0;
            return true;
        }
        false
    }
    fn finish(mut self) -> f32 {
        self.flush();
        self.t
    }
}

impl Accumulate for Runs {
    #[inline(always)]
    fn piece(&mut self, sigma: f32, gamma: f32, _s: f32, ds: f32, _voxel: [f32; 3]) -> bool {
        self.enter(gamma);
        self.depth = crate::traverse::Lane::fma(sigma, ds, self.depth);
        false
    }
}

/// Exponential transmittance: sums optical depth.
struct Beer {
    depth: f32,
}

impl Accumulate for Beer {
    #[inline(always)]
    fn piece(&mut self, sigma: f32, _gamma: f32, _s: f32, ds: f32, _voxel: [f32; 3]) -> bool {
        self.depth = crate::traverse::Lane::fma(sigma, ds, self.depth);
        false
    }
}

/// Free-flight sampling by runs (see [`packet`] for the lanes version).
struct SampleRuns {
    runs: Runs,
    u: f32,
    threshold: f32,
    hit: Option<(f32, [f32; 3])>,
}

impl Accumulate for SampleRuns {
    #[inline(always)]
    fn piece(&mut self, sigma: f32, gamma: f32, s: f32, ds: f32, voxel: [f32; 3]) -> bool {
        let r = &mut self.runs;
        if r.enter(gamma) {
            self.threshold = f32::NAN;
        }
        if self.threshold.is_nan() {
            self.threshold = optical_depth(self.u, r.gamma) - optical_depth(r.t, r.gamma);
        }
        let after = crate::traverse::Lane::fma(sigma, ds, r.depth);
        if after >= self.threshold - self.threshold.abs() * THRESHOLD_SLACK {
            let t_entry = step(r.t, r.depth, r.gamma);
            if let Some(d) = sample_distance(t_entry, self.u, sigma, r.gamma, f32::INFINITY) {
                if d <= ds {
                    self.hit = Some((s + d, voxel));
                    return true;
                }
            }
        }
        r.depth = after;
        false
    }
}

/// Free-flight sampling in exponential mode.
struct SampleBeer {
    depth: f32,
    threshold: f32,
    hit: Option<(f32, [f32; 3])>,
}

impl Accumulate for SampleBeer {
    #[inline(always)]
    fn piece(&mut self, sigma: f32, _gamma: f32, s: f32, ds: f32, voxel: [f32; 3]) -> bool {
        let after = crate::traverse::Lane::fma(sigma, ds, self.depth);
        if after >= self.threshold {
            let d = ((self.threshold - self.depth) / sigma).max(0.0).min(ds);
            self.hit = Some((s + d, voxel));
            return true;
        }
        self.depth = after;
        false
    }
}

/// `-ln U`, the exponential threshold depth (scalar, so both paths use the same value).
#[inline]
pub(crate) fn beer_threshold(u: f32) -> f32 {
    -Real::ln(u)
}

/// Free-flight samples must be strictly inside `(0, 1)`.
#[inline]
pub(crate) fn valid_u(u: f32) -> bool {
    u > 0.0 && u < 1.0
}

pub(crate) fn to_flight(distance: f32, voxel: [f32; 3]) -> FreeFlight {
    FreeFlight { distance, voxel: voxel.map(|c| c as u32) }
}

/// Runs a scalar accumulator over the traversal `options` selects; false if the options are
/// invalid for this segment (NaN result).
#[inline(always)]
fn drive<S: Channel, G: Channel, A: Accumulate, C: Counter>(
    v: &View<'_, S, G>,
    seg: &[f32; 6],
    options: &MarchOptions,
    skip: bool,
    acc: &mut A,
    counter: &mut C,
) -> bool {
    let (p0, p1) = endpoints(seg);
    let g = v.grid;
    let n = v.n as f32;
    match options.mode {
        Mode::Exact => {
            let r = setup(g.origin(), g.voxel_size(), p0, p1, 0.0, n);
            if r.invalid {
                return false;
            }
            dda(v, &r, acc, counter);
            true
        }
        Mode::FixedStep(step) => {
            let r = setup(g.origin(), g.voxel_size(), p0, p1, -0.5, n + 0.5);
            if r.invalid {
                return false;
            }
            march(v, &r, step * g.voxel_size(), skip, acc, counter)
        }
    }
}

struct ScalarT<'a, C> {
    seg: &'a [f32; 6],
    options: &'a MarchOptions,
    skip: bool,
    counter: &'a mut C,
}

impl<C: Counter> WithView for ScalarT<'_, C> {
    type Out = f32;
    #[inline(always)]
    fn run<S: Channel, G: Channel>(self, v: View<'_, S, G>) -> f32 {
        if self.options.exponential {
            let mut acc = Beer { depth: 0.0 };
            if !drive(&v, self.seg, self.options, self.skip, &mut acc, self.counter) {
                return f32::NAN;
            }
            Real::exp(-acc.depth)
        } else {
            let mut acc = Runs::new();
            if !drive(&v, self.seg, self.options, self.skip, &mut acc, self.counter) {
                return f32::NAN;
            }
            acc.finish()
        }
    }
}

struct ScalarSample<'a, C> {
    seg: &'a [f32; 6],
    u: f32,
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for ScalarSample<'_, C> {
    type Out = Option<FreeFlight>;
    #[inline(always)]
    fn run<S: Channel, G: Channel>(self, v: View<'_, S, G>) -> Option<FreeFlight> {
        if !valid_u(self.u) {
            return None;
        }
        let hit = if self.options.exponential {
            let mut acc = SampleBeer { depth: 0.0, threshold: beer_threshold(self.u), hit: None };
            drive(&v, self.seg, self.options, true, &mut acc, self.counter);
            acc.hit
        } else {
            let mut acc = SampleRuns { runs: Runs::new(), u: self.u, threshold: f32::NAN, hit: None };
            drive(&v, self.seg, self.options, true, &mut acc, self.counter);
            acc.hit
        };
        hit.map(|(d, voxel)| to_flight(d, voxel))
    }
}

/// Transmittance along the world segment `seg = [x0, y0, z0, x1, y1, z1]` (scalar reference
/// path; see the module docs for modes and invalid input).
#[must_use]
pub fn transmittance(grid: &SparseGrid, seg: &[f32; 6], options: &MarchOptions) -> f32 {
    transmittance_counted(grid, seg, options, &mut NoCounter)
}

/// [`transmittance`], reporting steps and payload bytes to `counter`.
pub fn transmittance_counted<C: Counter>(grid: &SparseGrid, seg: &[f32; 6], options: &MarchOptions, counter: &mut C) -> f32 {
    if let Some(s) = grid.sggx() {
        return sggx::transmittance(grid, s, seg, options);
    }
    with_view(grid, !options.exponential, ScalarT { seg, options, skip: true, counter })
}

/// [`transmittance`] in [`Mode::FixedStep`] without empty-space skipping: every sample is
/// interpolated. Exists to show (in tests) that skipping changes nothing; in the other modes it
/// is [`transmittance`].
#[must_use]
pub fn transmittance_without_skipping(grid: &SparseGrid, seg: &[f32; 6], options: &MarchOptions) -> f32 {
    with_view(grid, !options.exponential, ScalarT { seg, options, skip: false, counter: &mut NoCounter })
}

/// Free-flight sampling: the distance from the segment's start at which the transmittance
/// falls to `u` (in `(0, 1)`, else `None`), and the voxel where that happens; `None` if it stays
/// above `u` to the end. Solved analytically inside the voxel (or fixed step) where it happens.
#[must_use]
pub fn sample(grid: &SparseGrid, seg: &[f32; 6], u: f32, options: &MarchOptions) -> Option<FreeFlight> {
    sample_counted(grid, seg, u, options, &mut NoCounter)
}

/// [`sample`], reporting steps and payload bytes to `counter`.
pub fn sample_counted<C: Counter>(
    grid: &SparseGrid,
    seg: &[f32; 6],
    u: f32,
    options: &MarchOptions,
    counter: &mut C,
) -> Option<FreeFlight> {
    if let Some(s) = grid.sggx() {
        return sggx::sample(grid, s, seg, u, options);
    }
    with_view(grid, !options.exponential, ScalarSample { seg, u, options, counter })
}

/// Rays per `rayon` task: 64 packets, enough work (tens of microseconds) to amortise
/// scheduling while leaving hundreds of tasks for load balance on a 100k-ray image.
pub const RAYS_PER_TASK: usize = 512;

/// Transmittance of every segment on eight lanes, one thread
/// ([`transmittance_stream`](packet::transmittance_stream): lanes are refilled as rays end).
#[must_use]
pub fn transmittance_many_serial(grid: &SparseGrid, segments: &[[f32; 6]], options: &MarchOptions) -> Vec<f32> {
    let mut out = vec![0.0; segments.len()];
    fill_transmittance(grid, segments, options, &mut out);
    out
}

fn fill_transmittance(grid: &SparseGrid, segments: &[[f32; 6]], options: &MarchOptions, out: &mut [f32]) {
    if grid.sggx().is_some() {
        // No packet path for direction-dependent extinction yet: the scalar one, per segment.
        for (o, seg) in out.iter_mut().zip(segments) {
            *o = transmittance(grid, seg, options);
        }
        return;
    }
    packet::transmittance_stream(grid, segments, options, out);
}

/// Transmittance of every segment: packets of eight, chunks of [`RAYS_PER_TASK`] across the
/// current `rayon` pool (the global one, or the one this is called from inside).
#[must_use]
pub fn transmittance_many(grid: &SparseGrid, segments: &[[f32; 6]], options: &MarchOptions) -> Vec<f32> {
    let mut out = vec![0.0; segments.len()];
    out.par_chunks_mut(RAYS_PER_TASK)
        .zip(segments.par_chunks(RAYS_PER_TASK))
        .for_each(|(o, s)| fill_transmittance(grid, s, options, o));
    out
}

/// [`transmittance_many`] inside `pool` (e.g. a `rayon::ThreadPoolBuilder` pool of a chosen
/// size, to compare thread counts).
#[must_use]
pub fn transmittance_many_in(pool: &rayon::ThreadPool, grid: &SparseGrid, segments: &[[f32; 6]], options: &MarchOptions) -> Vec<f32> {
    pool.install(|| transmittance_many(grid, segments, options))
}

/// Transmittance of every segment with the scalar path, one thread (the reference).
#[must_use]
pub fn transmittance_many_scalar(grid: &SparseGrid, segments: &[[f32; 6]], options: &MarchOptions) -> Vec<f32> {
    segments.iter().map(|s| transmittance(grid, s, options)).collect()
}

fn fill_samples(grid: &SparseGrid, segments: &[[f32; 6]], us: &[f32], options: &MarchOptions, out: &mut [Option<FreeFlight>]) {
    if grid.sggx().is_some() {
        for ((o, seg), &u) in out.iter_mut().zip(segments).zip(us) {
            *o = sample(grid, seg, u, options);
        }
        return;
    }
    for ((segs, u), o) in segments.chunks(8).zip(us.chunks(8)).zip(out.chunks_mut(8)) {
        let f = packet::sample_packet(grid, segs, u, options);
        o.copy_from_slice(f.get(..o.len()).unwrap_or(&[]));
    }
}

/// Free-flight samples of every segment (`us[i]` for `segments[i]`; missing `u` give `None`),
/// packets of eight on one thread.
#[must_use]
pub fn sample_many_serial(grid: &SparseGrid, segments: &[[f32; 6]], us: &[f32], options: &MarchOptions) -> Vec<Option<FreeFlight>> {
    let count = segments.len().min(us.len());
    let mut out = vec![None; segments.len()];
    fill_samples(grid, &segments[..count], &us[..count], options, &mut out[..count]);
    out
}

/// Free-flight samples of every segment across the current `rayon` pool.
#[must_use]
pub fn sample_many(grid: &SparseGrid, segments: &[[f32; 6]], us: &[f32], options: &MarchOptions) -> Vec<Option<FreeFlight>> {
    let count = segments.len().min(us.len());
    let mut out = vec![None; segments.len()];
    out[..count]
        .par_chunks_mut(RAYS_PER_TASK)
        .zip(segments[..count].par_chunks(RAYS_PER_TASK).zip(us[..count].par_chunks(RAYS_PER_TASK)))
        .for_each(|(o, (s, u))| fill_samples(grid, s, u, options, o));
    out
}

/// Counts of the scalar traversal of every segment (an untimed pass for steps per second and
/// bytes per ray).
#[must_use]
pub fn count_many(grid: &SparseGrid, segments: &[[f32; 6]], options: &MarchOptions) -> Counts {
    let mut counts = Counts::default();
    for s in segments {
        let _ = transmittance_counted(grid, s, options, &mut counts);
    }
    counts
}

/// One occupied voxel a segment crosses: its payload slot and the world length inside it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    pub slot: u32,
    /// World distance from the segment's start to where the segment enters the voxel.
    pub start: f32,
    pub length: f32,
}

struct Collect<'a> {
    grid: &'a SparseGrid,
    out: &'a mut Vec<Crossing>,
}

impl Accumulate for Collect<'_> {
    #[inline(always)]
    fn piece(&mut self, _sigma: f32, _gamma: f32, s: f32, ds: f32, voxel: [f32; 3]) -> bool {
        if let Some(slot) = self.grid.slot(voxel[0] as u32, voxel[1] as u32, voxel[2] as u32) {
            self.out.push(Crossing { slot, start: s, length: ds });
        }
        false
    }
}

struct CollectCrossings<'a> {
    seg: &'a [f32; 6],
    out: &'a mut Vec<Crossing>,
}

impl WithView for CollectCrossings<'_> {
    type Out = bool;
    fn run<S: Channel, G: Channel>(self, v: View<'_, S, G>) -> bool {
        let mut acc = Collect { grid: v.grid, out: self.out };
        drive(&v, self.seg, &MarchOptions::exact(), false, &mut acc, &mut NoCounter)
    }
}

/// The occupied voxels the segment crosses, in order along it, with the exact lengths of the
/// exact DDA (appended to `out`; zero-length touches included). This is what a differentiable
/// marcher needs to give each voxel its share of a gradient. False if the segment is invalid
/// (non-finite endpoints).
pub fn crossings(grid: &SparseGrid, seg: &[f32; 6], out: &mut Vec<Crossing>) -> bool {
    with_view(grid, false, CollectCrossings { seg, out })
}

/// One fixed-step sample of a segment with its trilinear stencil: the payload slots of the
/// eight corner voxels (`u32::MAX` where empty or outside, weight 0) and their weights, in the
/// corner order of the forward marcher (x fastest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// World distance from the segment's start to the step's start.
    pub start: f32,
    /// World length of the step.
    pub length: f32,
    pub slots: [u32; 8],
    pub weights: [f32; 8],
}

/// Slot of an empty corner in a [`Sample`].
pub const NO_SLOT: u32 = u32::MAX;

struct CollectSamples<'a> {
    grid: &'a SparseGrid,
    out: &'a mut Vec<Sample>,
}

impl Accumulate for CollectSamples<'_> {
    const POINTS: bool = true;
    #[inline(always)]
    fn piece(&mut self, _sigma: f32, _gamma: f32, _s: f32, _ds: f32, _voxel: [f32; 3]) -> bool {
        false
    }
    #[inline(always)]
    fn point(&mut self, x: [f32; 3], start: f32, ds: f32) {
        let u = x.map(|c| c - 0.5);
        let base = u.map(f32::floor);
        let f = [u[0] - base[0], u[1] - base[1], u[2] - base[2]];
        let w = [[1.0 - f[0], f[0]], [1.0 - f[1], f[1]], [1.0 - f[2], f[2]]];
        let b = base.map(|c| c as i32);
        let n = self.grid.resolution() as i32;
        let mut sample = Sample { start, length: ds, slots: [NO_SLOT; 8], weights: [0.0; 8] };
        let mut any = false;
        for corner in 0..8usize {
            let (dx, dy, dz) = (corner & 1, corner >> 1 & 1, corner >> 2);
            let (i, j, k) = (b[0] + dx as i32, b[1] + dy as i32, b[2] + dz as i32);
            if i < 0 || j < 0 || k < 0 || i >= n || j >= n || k >= n {
                continue;
            }
            if let Some(slot) = self.grid.slot(i as u32, j as u32, k as u32) {
                let weight = (w[0][dx] * w[1][dy]) * w[2][dz];
                if weight > 0.0 {
                    sample.slots[corner] = slot;
                    sample.weights[corner] = weight;
                    any = true;
                }
            }
        }
        if any {
            self.out.push(sample);
        }
    }
}

struct CollectSampleList<'a> {
    seg: &'a [f32; 6],
    step: f32,
    out: &'a mut Vec<Sample>,
}

impl WithView for CollectSampleList<'_> {
    type Out = bool;
    fn run<S: Channel, G: Channel>(self, v: View<'_, S, G>) -> bool {
        let mut acc = CollectSamples { grid: v.grid, out: self.out };
        drive(&v, self.seg, &MarchOptions::fixed_step(self.step), true, &mut acc, &mut NoCounter)
    }
}

/// The fixed-step samples (steps of `step` voxel lengths) of [`Mode::FixedStep`] that touch an
/// occupied voxel, in order along the segment, with their trilinear stencils (appended to
/// `out`): the fixed-step counterpart of [`crossings`], for a differentiable marcher. With the
/// grid's own values the stencils give back the forward marcher's `sigma_t` and `gamma`. False
/// if the segment or the step is invalid.
pub fn samples(grid: &SparseGrid, seg: &[f32; 6], step: f32, out: &mut Vec<Sample>) -> bool {
    with_view(grid, false, CollectSampleList { seg, step, out })
}
