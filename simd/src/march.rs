//! Transmittance and free-flight sampling along segments through a [`SparseGrid`]: the public
//! API over the scalar traversal ([`crate::traverse`]), the 8-lane packets ([`crate::packet`])
//! and `rayon` across packets.
//!
//! ```
//! use nonexp_grid::SparseGrid;
//! use nonexp_simd::march::{transmittance, transmittance_many, MarchOptions};
//! use nonexp_simd::Segment;
//! // A 2^3 grid filled with sigma_t = 4 in mode gamma = 0.5 (unit cube: voxels 1/2 wide).
//! let grid = SparseGrid::from_dense(2, &[4.0; 8], Some(&[0.5; 8])).unwrap();
//! let seg = Segment::new([-1.0, 0.25, 0.25], [2.0, 0.25, 0.25]); // length 1 inside the cube
//! let t = transmittance(&grid, &seg, &MarchOptions::exact());
//! assert!((t - nonexp_core::kernel::transmittance(4.0_f32, 0.5)).abs() < 1e-6);
//! let beer = transmittance(&grid, &seg, &MarchOptions::exact().exponential());
//! assert!((beer - (-4.0_f32).exp()).abs() < 1e-6);
//! // Many segments: packets of eight across the current rayon pool, or the scalar path.
//! let many = transmittance_many(&grid, &[seg; 100], &MarchOptions::exact());
//! let scalar = transmittance_many(&grid, &[seg; 100], &MarchOptions::exact().scalar().one_thread());
//! assert!(many.iter().zip(&scalar).all(|(a, b)| (a - b).abs() < 4e-6));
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
//! Grids with SGGX channels ([`crate::sggx`]) have direction-dependent extinction; every
//! function here, scalar and packet, takes it into account.
//!
//! Results for invalid input: NaN for non-finite endpoints and for a fixed step that is not
//! positive or would need more than [`MAX_SAMPLES`](crate::traverse::MAX_SAMPLES) samples; 1 for
//! segments that miss the grid or have zero length.
//!
//! Far endpoints cost no accuracy: every path marches the part of the segment near the grid,
//! cut in `f64` ([`Segment::clip_to_box`](crate::segment::Segment::clip_to_box)), so any finite
//! endpoints (up to `f32::MAX`, and lengths past it) give the answer of the part inside the
//! grid; free-flight distances are still measured from the segment's own start (within `f32`
//! rounding of that distance).

use rayon::prelude::*;

use nonexp_grid::SparseGrid;

use crate::counters::{BatchCounter, Counter, Counts, NoCounter};
pub use crate::flight::FreeFlight;
pub use crate::options::{Lanes, MarchOptions, Mode, Threads};
use crate::packet;
use crate::scalar;
use crate::segment::Segment;

/// Transmittance along `seg` (scalar reference path; see the module docs for modes and invalid
/// input).
#[must_use]
pub fn transmittance(grid: &SparseGrid, seg: &Segment, options: &MarchOptions) -> f32 {
    transmittance_counted(grid, seg, options, &mut NoCounter)
}

/// [`transmittance`], reporting steps and payload bytes to `counter`.
pub fn transmittance_counted<C: Counter>(
    grid: &SparseGrid,
    seg: &Segment,
    options: &MarchOptions,
    counter: &mut C,
) -> f32 {
    scalar::transmittance(grid, seg, options, counter)
}

/// Free-flight sampling: the distance from the segment's start at which the transmittance
/// falls to `u` (in `(0, 1)`, else `None`), and the voxel where that happens; `None` if it stays
/// above `u` to the end. Solved analytically inside the voxel (or fixed step) where it happens.
#[must_use]
pub fn sample(
    grid: &SparseGrid,
    seg: &Segment,
    u: f32,
    options: &MarchOptions,
) -> Option<FreeFlight> {
    sample_counted(grid, seg, u, options, &mut NoCounter)
}

/// [`sample`], reporting steps and payload bytes to `counter`.
pub fn sample_counted<C: Counter>(
    grid: &SparseGrid,
    seg: &Segment,
    u: f32,
    options: &MarchOptions,
    counter: &mut C,
) -> Option<FreeFlight> {
    scalar::sample(grid, seg, u, options, counter)
}

/// Rays per `rayon` task: 64 packets, enough work (tens of microseconds) to amortise
/// scheduling while leaving hundreds of tasks for load balance on a 100k-ray image.
pub const RAYS_PER_TASK: usize = 512;

/// Transmittance of every segment: by `options.lanes` in packets of eight (refilled streams)
/// or one at a time, by `options.threads` in chunks of [`RAYS_PER_TASK`] across the current
/// `rayon` pool or on the calling thread.
#[must_use]
pub fn transmittance_many(
    grid: &SparseGrid,
    segments: &[Segment],
    options: &MarchOptions,
) -> Vec<f32> {
    let mut out = vec![0.0; segments.len()];
    transmittance_many_counted(grid, segments, options, &mut out, &mut NoCounter);
    out
}

/// [`transmittance_many`] into `out` (`out[i]` for `segments[i]`, as far as both go), reporting
/// steps and payload bytes to `counter`. The results are those of [`transmittance_many`] bit for
/// bit, and the counts the sum of every segment's.
///
/// ```
/// use nonexp_grid::SparseGrid;
/// use nonexp_simd::counters::Counts;
/// use nonexp_simd::march::{transmittance_many, transmittance_many_counted, MarchOptions};
/// use nonexp_simd::Segment;
/// let grid = SparseGrid::from_dense(2, &[4.0; 8], Some(&[0.5; 8])).unwrap();
/// let segs = [Segment::new([-1.0, 0.25, 0.25], [2.0, 0.25, 0.25]); 10];
/// let (mut out, mut counts) = (vec![0.0; segs.len()], Counts::default());
/// transmittance_many_counted(&grid, &segs, &MarchOptions::exact(), &mut out, &mut counts);
/// assert_eq!(out, transmittance_many(&grid, &segs, &MarchOptions::exact()));
/// assert_eq!(counts.occupied_voxels, 2 * 10); // two voxels along each segment
/// ```
pub fn transmittance_many_counted<C: BatchCounter>(
    grid: &SparseGrid,
    segments: &[Segment],
    options: &MarchOptions,
    out: &mut [f32],
    counter: &mut C,
) {
    let count = segments.len().min(out.len());
    let (segments, out) = (&segments[..count], &mut out[..count]);
    match options.threads {
        Threads::One => fill_transmittance(grid, segments, options, out, counter),
        Threads::Pool => counter.merge(
            out.par_chunks_mut(RAYS_PER_TASK)
                .zip(segments.par_chunks(RAYS_PER_TASK))
                .map(|(o, s)| {
                    let mut task = C::default();
                    fill_transmittance(grid, s, options, o, &mut task);
                    task
                })
                .reduce(C::default, merged),
        ),
    }
}

/// `a` with `b`'s counts added: how the batch functions combine their tasks' counters.
fn merged<C: BatchCounter>(mut a: C, b: C) -> C {
    a.merge(b);
    a
}

fn fill_transmittance<C: Counter>(
    grid: &SparseGrid,
    segments: &[Segment],
    options: &MarchOptions,
    out: &mut [f32],
    counter: &mut C,
) {
    if options.lanes == Lanes::Scalar {
        for (o, seg) in out.iter_mut().zip(segments) {
            *o = transmittance_counted(grid, seg, options, counter);
        }
        return;
    }
    packet::transmittance_stream(grid, segments, options, out, counter);
}

/// Free-flight samples of every segment (`us[i]` for `segments[i]`; missing `u` give `None`),
/// over lanes and threads as [`transmittance_many`].
#[must_use]
pub fn sample_many(
    grid: &SparseGrid,
    segments: &[Segment],
    us: &[f32],
    options: &MarchOptions,
) -> Vec<Option<FreeFlight>> {
    let mut out = vec![None; segments.len()];
    sample_many_counted(grid, segments, us, options, &mut out, &mut NoCounter);
    out
}

/// [`sample_many`] into `out` (`out[i]` for `segments[i]`, as far as both go; `None` where `us`
/// has no entry), reporting steps and payload bytes to `counter` as
/// [`transmittance_many_counted`] does.
pub fn sample_many_counted<C: BatchCounter>(
    grid: &SparseGrid,
    segments: &[Segment],
    us: &[f32],
    options: &MarchOptions,
    out: &mut [Option<FreeFlight>],
    counter: &mut C,
) {
    let written = segments.len().min(out.len());
    let count = written.min(us.len());
    out[count..written].fill(None);
    let (segments, us, out) = (&segments[..count], &us[..count], &mut out[..count]);
    match options.threads {
        Threads::One => fill_samples(grid, segments, us, options, out, counter),
        Threads::Pool => counter.merge(
            out.par_chunks_mut(RAYS_PER_TASK)
                .zip(segments.par_chunks(RAYS_PER_TASK).zip(us.par_chunks(RAYS_PER_TASK)))
                .map(|(o, (s, u))| {
                    let mut task = C::default();
                    fill_samples(grid, s, u, options, o, &mut task);
                    task
                })
                .reduce(C::default, merged),
        ),
    }
}

fn fill_samples<C: Counter>(
    grid: &SparseGrid,
    segments: &[Segment],
    us: &[f32],
    options: &MarchOptions,
    out: &mut [Option<FreeFlight>],
    counter: &mut C,
) {
    if options.lanes == Lanes::Scalar {
        for ((o, seg), &u) in out.iter_mut().zip(segments).zip(us) {
            *o = sample_counted(grid, seg, u, options, counter);
        }
        return;
    }
    for ((segs, u), o) in segments.chunks(8).zip(us.chunks(8)).zip(out.chunks_mut(8)) {
        let f = packet::sample_packet(grid, segs, u, options, counter);
        o.copy_from_slice(&f[..o.len()]);
    }
}

/// Counts of the scalar traversal of every segment (an untimed pass for steps per second and
/// bytes per ray): [`transmittance_many_counted`] on the scalar path and the calling thread,
/// whatever `options.lanes` and `options.threads` say, the transmittances dropped.
#[must_use]
pub fn count_many(grid: &SparseGrid, segments: &[Segment], options: &MarchOptions) -> Counts {
    let mut counts = Counts::default();
    let mut out = vec![0.0; segments.len()];
    let options = options.scalar().one_thread();
    transmittance_many_counted(grid, segments, &options, &mut out, &mut counts);
    counts
}
