//! Packets of eight segments, one per lane of [`F32x8`](crate::F32x8): the same traversal as
//! [`traverse`](crate::traverse), lane by lane.
//!
//! Two drivers: [`transmittance_packet`] runs eight given segments to their ends;
//! [`transmittance_stream`] (what `transmittance_many` runs) refills lanes with the next
//! segments as they free up, in two streams of eight lanes side by side (`stream_x8`), so
//! that incoherent rays keep the lanes busy (a packet that waits for its longest ray runs 36-47%
//! full on random segments) and the processor overlaps the two streams' chains. Both give
//! bitwise the same per-ray result.
//!
//! Every lane has its own DDA state (cell corner, cell size, distance reached, cached brick),
//! so the rays of a packet need not be coherent: lanes step through different cells, switch
//! between brick and voxel level independently and finish at different times; finished and
//! padding lanes are masked off. The state lives in `f32x8` registers (cell corners as exact
//! integers in `f32`), so crossing, stepping, seeding and clipping run eight-wide with the same
//! operations, in the same order, as the scalar path: both visit the same voxels with bitwise
//! the same pieces. The brick table, masks, payload slots and values are read with one masked
//! gather per lookup (AVX2 builds; a loop over the lanes otherwise, see `gather`).
//!
//! Per-piece math is the core's generic code on [`F32x8`](crate::F32x8):
//! [`nonexp_core::step::step`] for run flushes, [`optical_depth`](nonexp_core::inverse::optical_depth) and
//! [`sample_distance`](nonexp_core::sampling::sample_distance) for free-flight sampling. Runs of equal `gamma` are fused per lane: a
//! lane needs a step (one inverse and one kernel) only when its own `gamma` changes. For
//! transmittance the steps are deferred to a phase of their own (the crate's `deferred`
//! module), so that lanes changing mode at different iterations still share one step;
//! free-flight sampling needs the transmittance at once and steps the lanes that flush in that
//! iteration together (`accumulate::RunsX8`). Lanes that do not step are given `gamma = 1`, depth 0 so
//! that they never pull in the general branch.

mod accumulate;
mod dda;
mod deferred;
mod fixed_step;
mod stream;

use nonexp_grid::SparseGrid;
use wide::f32x8;

use self::accumulate::{BeerStreamX8, BeerX8, SampleBeerX8, SampleRunsX8};
use self::dda::{dda_x8, lanes_of, mask_from_bits, pad, setup_x8, AccumulateX8};
use self::deferred::{ColumnRunsX8, VoxelRunsX8, PACKET_ROWS, STREAM_ROWS};
use self::fixed_step::march_x8;
use self::stream::{stream_x8, Refill};
use crate::counters::Counter;
use crate::flight::{beer_threshold, to_flight, valid_u, FreeFlight};
use crate::lanes::LANES;
use crate::options::{MarchOptions, Mode};
use crate::segment::Segment;
use crate::traverse::{with_view, Channel, Extinction, View, WithView};

/// A packet's transmittance reads payload in the step phase ([`VoxelRunsX8`]) where `gamma`
/// varies per voxel (so runs break at unpredictable voxels) or, in a stream, where extinction
/// depends on direction (its six matrix reads would otherwise sit on the traversal's path; in
/// exponential mode every voxel has `gamma = 1`, so a ray is one run and its step is
/// `exp(-depth)`). Otherwise runs are fused during the traversal ([`ColumnRunsX8`]). A single
/// packet never reads directional extinction in the step phase, so that it needs no table of its
/// rays' directions.
const fn deferred_reads<S: Extinction, G: Channel>(stream: bool) -> bool {
    if stream {
        G::PER_VOXEL || S::DIRECTIONAL
    } else {
        G::PER_VOXEL && !S::DIRECTIONAL
    }
}

struct PacketT<'a, C> {
    segs: &'a [Segment],
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for PacketT<'_, C> {
    type Out = [f32; LANES];
    #[inline(always)]
    fn run<S: Extinction, G: Channel>(self, v: View<'_, S, G>) -> [f32; LANES] {
        let (segs, live) = pad(self.segs);
        let (t, bad) = if self.options.exponential {
            let mut acc = BeerX8 { depth: f32x8::splat(0.0) };
            let (bad, _) = drive_x8(&v, &segs, live, self.options, &mut acc, self.counter);
            (acc.finish(), bad)
        } else {
            let mut t = [1.0f32; LANES];
            let lanes = core::array::from_fn(|lane| lane);
            let bad = if deferred_reads::<S, G>(false)
                && self.options.mode == Mode::Exact
                && v.splits.is_empty()
            {
                let mut acc = VoxelRunsX8::<S, G, PACKET_ROWS>::new(v, &mut t);
                let r = setup_x8(v.grid, &segs, 0.0, v.n as f32);
                dda_x8(&v, &r, live, &mut acc, self.counter);
                acc.finish_lanes(0xff, &lanes, 0);
                acc.flush();
                r.invalid.to_bitmask() & live
            } else {
                let mut acc = ColumnRunsX8::<PACKET_ROWS>::new(&mut t);
                let (bad, _) = drive_x8(&v, &segs, live, self.options, &mut acc, self.counter);
                acc.finish_lanes(0xff, &lanes, 0);
                acc.flush();
                bad
            };
            (f32x8::new(t), bad)
        };
        mask_from_bits(bad).select(f32x8::splat(f32::NAN), t).to_array()
    }
}

struct PacketSample<'a, C> {
    segs: &'a [Segment],
    us: &'a [f32],
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for PacketSample<'_, C> {
    type Out = [Option<FreeFlight>; LANES];
    #[inline(always)]
    fn run<S: Extinction, G: Channel>(self, v: View<'_, S, G>) -> [Option<FreeFlight>; LANES] {
        let mut u = [0.5f32; LANES];
        let mut valid = 0u32;
        for (lane, &x) in self.us.iter().take(LANES.min(self.segs.len())).enumerate() {
            if valid_u(x) {
                u[lane] = x;
                valid |= 1 << lane;
            }
        }
        // Lanes without a valid u are left out of the traversal.
        let mut segs = [Segment::default(); LANES];
        for lane in lanes_of(valid) {
            segs[lane] = self.segs[lane];
        }
        let (found, distance, voxel, offset) = if self.options.exponential {
            let mut acc = SampleBeerX8::new(f32x8::new(u.map(beer_threshold)));
            let (_, offset) = drive_x8(&v, &segs, valid, self.options, &mut acc, self.counter);
            (acc.found, acc.distance, acc.voxel, offset)
        } else {
            let mut acc = SampleRunsX8::new(f32x8::new(u));
            let (_, offset) = drive_x8(&v, &segs, valid, self.options, &mut acc, self.counter);
            (acc.found, acc.distance, acc.voxel, offset)
        };
        let mut out = [None; LANES];
        for lane in lanes_of(found & valid) {
            out[lane] = Some(to_flight(distance[lane] + offset[lane], voxel[lane]));
        }
        out
    }
}

/// Runs a packet accumulator over the traversal `options` selects, for the lanes in `live`;
/// returns the lanes whose result is NaN (invalid input or options) and each lane's offset of
/// the part marched (`RaySetup::offset`).
#[inline(always)]
fn drive_x8<S: Extinction, G: Channel, A: AccumulateX8, C: Counter>(
    v: &View<'_, S, G>,
    segs: &[Segment; LANES],
    live: u32,
    options: &MarchOptions,
    acc: &mut A,
    counter: &mut C,
) -> (u32, [f32; LANES]) {
    let n = v.n as f32;
    match options.mode {
        Mode::Exact => {
            let r = setup_x8(v.grid, segs, 0.0, n);
            dda_x8(v, &r, live, acc, counter);
            (r.invalid.to_bitmask() & live, r.offset.to_array())
        }
        Mode::FixedStep(step) => {
            let r = setup_x8(v.grid, segs, -0.5, n + 0.5);
            let bad = march_x8(v, &r, live, step * v.grid.voxel_size(), true, acc, counter);
            ((r.invalid.to_bitmask() & live) | bad, r.offset.to_array())
        }
    }
}

/// Transmittance of up to eight segments as one packet (lane `i` = `segs[i]`; lanes past
/// `segs.len()` are inert and return 1), reporting to `counter` per lane mask
/// ([`LaneCounts`](crate::counters::LaneCounts) keeps lanes apart,
/// [`Counts`](crate::counters::Counts) sums them, [`NoCounter`](crate::counters::NoCounter)
/// costs nothing). Same modes and invalid-input results as
/// [`march::transmittance`](crate::march::transmittance), within a few ulp of it per lane.
/// Grids with SGGX channels get their direction-dependent extinction, lane by lane.
pub fn transmittance_packet<C: Counter>(
    grid: &SparseGrid,
    segs: &[Segment],
    options: &MarchOptions,
    counter: &mut C,
) -> [f32; LANES] {
    with_view(grid, !options.exponential, PacketT { segs, options, counter })
}

/// Free-flight samples of up to eight segments as one packet (`us[i]` for `segs[i]`), as
/// [`march::sample`](crate::march::sample) per lane; lanes without a segment or a valid `u`
/// give `None`. Counters as for [`transmittance_packet`].
pub fn sample_packet<C: Counter>(
    grid: &SparseGrid,
    segs: &[Segment],
    us: &[f32],
    options: &MarchOptions,
    counter: &mut C,
) -> [Option<FreeFlight>; LANES] {
    with_view(grid, !options.exponential, PacketSample { segs, us, options, counter })
}

/// Streams of at most this many segments run with [`PACKET_ROWS`]-deep columns (the results
/// do not depend on the depth).
const SHORT_STREAM: usize = 256;

struct StreamT<'a, C> {
    segs: &'a [Segment],
    out: &'a mut [f32],
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for StreamT<'_, C> {
    type Out = ();
    #[inline(always)]
    fn run<S: Extinction, G: Channel>(self, v: View<'_, S, G>) {
        let (segs, out, counter) = (self.segs, self.out, self.counter);
        if self.options.exponential && !S::DIRECTIONAL {
            stream_x8(
                &v,
                segs,
                out,
                |out| BeerStreamX8 { beer: BeerX8 { depth: f32x8::splat(0.0) }, out },
                counter,
            );
        } else if segs.len() <= SHORT_STREAM {
            // Short streams (a renderer's batch of shadow rays) with short columns: zeroing and
            // moving the long ones would cost more than their rays.
            if deferred_reads::<S, G>(true) && v.splits.is_empty() {
                stream_x8(&v, segs, out, |o| VoxelRunsX8::<S, G, PACKET_ROWS>::new(v, o), counter);
            } else {
                stream_x8(&v, segs, out, ColumnRunsX8::<PACKET_ROWS>::new, counter);
            }
        } else if deferred_reads::<S, G>(true) && v.splits.is_empty() {
            stream_x8(&v, segs, out, |out| VoxelRunsX8::<S, G, STREAM_ROWS>::new(v, out), counter);
        } else {
            stream_x8(&v, segs, out, ColumnRunsX8::<STREAM_ROWS>::new, counter);
        }
    }
}

/// Transmittance of every segment in `segs` into `out` (same length) on eight refilled lanes,
/// on the calling thread: in [`Mode::Exact`] each lane takes the next segment as soon as enough
/// lanes are free, so incoherent rays keep the lanes busy; fixed steps go packet by packet. Per
/// lane the result is that of [`transmittance_packet`] (the same traversal and accumulation;
/// bitwise equal). `counter` sees lane slots, not rays.
pub fn transmittance_stream<C: Counter>(
    grid: &SparseGrid,
    segs: &[Segment],
    options: &MarchOptions,
    out: &mut [f32],
    counter: &mut C,
) {
    match options.mode {
        Mode::Exact => {
            with_view(grid, !options.exponential, StreamT { segs, out, options, counter })
        }
        Mode::FixedStep(_) => {
            for (chunk, o) in segs.chunks(LANES).zip(out.chunks_mut(LANES)) {
                let t = transmittance_packet(grid, chunk, options, counter);
                for (dst, src) in o.iter_mut().zip(t) {
                    *dst = src;
                }
            }
        }
    }
}
