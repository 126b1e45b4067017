//! Packets of eight segments, one per lane of [`F32x8`]: the same traversal as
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
//! Per-piece math is the core's generic code on [`F32x8`]:
//! [`nonexp_core::step::step`] for run flushes, [`optical_depth`] and
//! [`sample_distance`] for free-flight sampling. Runs of equal `gamma` are fused per lane: a
//! lane needs a step (one inverse and one kernel) only when its own `gamma` changes. For
//! transmittance the steps are deferred to a phase of their own (the crate's `deferred`
//! module), so that lanes changing mode at different iterations still share one step;
//! free-flight sampling needs the transmittance at once and steps the lanes that flush in that
//! iteration together ([`RunsX8`]). Lanes that do not step are given `gamma = 1`, depth 0 so
//! that they never pull in the general branch.

use nonexp_core::inverse::optical_depth;
use nonexp_core::sampling::sample_distance;
use nonexp_core::step::step;
use nonexp_core::Real;
use wide::{f32x8, i32x8, u32x8};

use crate::counters::{Counter, NoCounter};
use crate::deferred::{ColumnRunsX8, VoxelRunsX8, PACKET_ROWS, STREAM_ROWS};
use crate::gather::{self, BRICK_WORDS, FIRST_WORD, PREFIX_WORD};
use crate::grid::SparseGrid;
use crate::lanes::{F32x8, LANES};
use crate::march::{beer_threshold, to_flight, valid_u, FreeFlight, MarchOptions, Mode};
use crate::traverse::{setup, step_bound, with_view, Channel, RaySetup, View, WithView, MAX_SAMPLES};



/// The lanes set in `bits` as a mask.
#[inline(always)]
pub(crate) fn mask_from_bits(bits: u32) -> f32x8 {
    let lanes = i32x8::new([1, 2, 4, 8, 16, 32, 64, 128]);
    let m = (i32x8::splat(bits as i32) & lanes).simd_eq(lanes);
    wide::bytemuck::cast::<i32x8, f32x8>(m)
}

/// Iterates over the lanes set in `bits`.
#[inline(always)]
pub(crate) fn lanes_of(bits: u32) -> impl Iterator<Item = usize> {
    let mut m = bits & 0xff;
    core::iter::from_fn(move || {
        if m == 0 {
            return None;
        }
        let lane = m.trailing_zeros() as usize;
        m &= m - 1;
        Some(lane)
    })
}

/// Up to eight segments as a full packet and the bits of the lanes that hold one; the padding
/// lanes get a zero-length segment and are never live.
#[inline(always)]
pub(crate) fn pad(segs: &[[f32; 6]]) -> ([[f32; 6]; LANES], u32) {
    let mut out = [[0.0f32; 6]; LANES];
    let mut live = 0u32;
    for (lane, (slot, seg)) in out.iter_mut().zip(segs).enumerate() {
        *slot = *seg;
        live |= 1 << lane;
    }
    (out, live)
}

/// Clips eight segments to the box `[lo, hi)^3` (index units).
#[inline(always)]
pub(crate) fn setup_x8(grid: &SparseGrid, segs: &[[f32; 6]; LANES], lo: f32, hi: f32) -> RaySetup<F32x8> {
    let col = |c: usize| F32x8::from_array(core::array::from_fn(|lane| segs.get(lane).and_then(|s| s.get(c)).copied().unwrap_or(0.0)));
    let p0 = [col(0), col(1), col(2)];
    let p1 = [col(3), col(4), col(5)];
    setup(grid.origin(), grid.voxel_size(), p0, p1, F32x8::splat_f32(lo), F32x8::splat_f32(hi))
}

/// What the packet traversal feeds: pieces for the lanes in `occ`.
pub(crate) trait AccumulateX8 {
    /// Pieces `[s, s + ds]` of constant `sigma_t > 0` and `gamma` for the lanes set in `occ`
    /// (a mask). Returns the lanes that want to stop, as bits.
    fn pieces(&mut self, occ: f32x8, sigma: f32x8, gamma: f32x8, s: f32x8, ds: f32x8, voxel: &[f32x8; 3]) -> u32;
}

/// Where the occupied voxel of each lane lies in its brick: enough to find its payload slot
/// ([`slot_x8`]) without reading the mask again.
#[derive(Clone, Copy, Debug)]
pub(crate) struct VoxelAt {
    /// The brick's index in the grid's bricks.
    pub brick: i32x8,
    /// Local `z`: the mask word.
    pub z: i32x8,
    /// 1 where the voxel's bit is in the word's upper 32 bits.
    pub half: i32x8,
    /// Occupied voxels below the voxel's bit in its 32-bit half of the word.
    pub below: i32x8,
}

/// The payload slots of the voxels at `at` in the lanes of `occ`:
/// `first + prefix[z] + (occupied voxels of mask[z] below the bit)`.
#[inline(always)]
pub(crate) fn slot_x8(bricks: &[crate::grid::Brick], at: &VoxelAt, occ: f32x8) -> i32x8 {
    let base = at.brick * i32x8::splat(BRICK_WORDS);
    let z = at.z;
    let upper = occ & wide::bytemuck::cast::<i32x8, f32x8>(at.half.simd_eq(i32x8::splat(1)));
    let mut below = at.below;
    if upper.any() {
        below += gather::popcount(gather::brick_words(bricks, base + z + z, upper));
    }
    let first = gather::brick_words(bricks, base + i32x8::splat(FIRST_WORD), occ);
    let pair = gather::brick_words(bricks, base + i32x8::splat(PREFIX_WORD) + (z >> 1_u32), occ);
    let odd: u32x8 = wide::bytemuck::cast((z & i32x8::splat(1)) * i32x8::splat(16));
    let prefix = wide::bytemuck::cast::<u32x8, i32x8>((wide::bytemuck::cast::<i32x8, u32x8>(pair) >> odd) & u32x8::splat(0xffff));
    first + prefix + below
}

/// What the exact DDA feeds: the occupied voxels of the lanes in `occ_bits`, crossed over
/// `[s, s + ds]`. Accumulators of pieces ([`AccumulateX8`]) get the voxels' payload read here
/// and now; an accumulator can instead take the addresses and read the payload later, eight
/// entries at a time ([`crate::deferred::VoxelRunsX8`]).
pub(crate) trait VisitX8 {
    /// Returns the lanes that want to stop, as bits.
    fn visit<S: Channel, G: Channel>(&mut self, v: &View<'_, S, G>, occ_bits: u32, at: &VoxelAt, s: f32x8, ds: f32x8, voxel: &[f32x8; 3]) -> u32;
}

impl<A: AccumulateX8> VisitX8 for A {
    #[inline(always)]
    fn visit<S: Channel, G: Channel>(&mut self, v: &View<'_, S, G>, occ_bits: u32, at: &VoxelAt, s: f32x8, ds: f32x8, voxel: &[f32x8; 3]) -> u32 {
        let occ = mask_from_bits(occ_bits);
        let (sigma, gamma) = if View::<S, G>::BYTES == 0 {
            (v.sigma.at_x8(i32x8::splat(0), occ), v.gamma.at_x8(i32x8::splat(0), occ))
        } else {
            let slot = slot_x8(v.bricks, at, occ);
            (v.sigma.at_x8(slot, occ), v.gamma.at_x8(slot, occ))
        };
        self.pieces(occ, sigma, gamma, s, ds, voxel)
    }
}

/// The DDA state of eight lanes: one ray per lane, each with its own cell, cell size,
/// distance reached, brick and step count (see the module docs and [`crate::traverse`]).
pub(crate) struct DdaX8<'g> {
    a: [f32x8; 3],
    dn: [f32x8; 3],
    ac: [f32x8; 3],
    ic: [f32x8; 3],
    posf: [f32x8; 3],
    sgn: [f32x8; 3],
    s: f32x8,
    s_end: f32x8,
    ijk: [f32x8; 3],
    dim: f32x8,
    steps: f32x8,
    bound: f32x8,
    /// The brick each lane is in (its index in the grid's bricks), -1 for empty ones, so the
    /// mask-bit test needs no branch: lanes in empty bricks read no bits.
    brick: i32x8,
    grid: core::marker::PhantomData<&'g SparseGrid>,
    /// Lanes still traversing.
    pub alive: u32,
}

impl<'g> DdaX8<'g> {
    /// No lane traversing.
    pub fn new<S: Channel, G: Channel>(v: &View<'g, S, G>) -> Self {
        let z = [f32x8::splat(0.0); 3];
        DdaX8 {
            a: z,
            dn: z,
            ac: z,
            ic: z,
            posf: z,
            sgn: z,
            s: f32x8::splat(0.0),
            s_end: f32x8::splat(0.0),
            ijk: z,
            dim: f32x8::splat(8.0),
            steps: f32x8::splat(0.0),
            bound: f32x8::splat(step_bound(v.n) as f32),
            brick: i32x8::splat(-1),
            grid: core::marker::PhantomData,
            alive: 0,
        }
    }

    /// True if every traversing lane has fewer than `fraction` `n` voxel planes left to cross.
    #[inline(always)]
    fn nearly_done(&self, n: u32, fraction: f32) -> bool {
        let planes = (self.s_end - self.s) * (self.dn[0].abs() + self.dn[1].abs() + self.dn[2].abs());
        let far = planes.simd_ge(f32x8::splat(fraction * n as f32)).to_bitmask() & self.alive;
        far == 0
    }

    /// Starts the rays of `r` in the lanes set in `lanes` (other lanes keep their state):
    /// seed the voxel at the clipped start, look up its brick, pick the cell size.
    #[inline(always)]
    pub fn start<S: Channel, G: Channel>(&mut self, v: &View<'g, S, G>, r: &RaySetup<F32x8>, lanes: u32) {
        let m = mask_from_bits(lanes);
        let pick = |new: [F32x8; 3], old: [f32x8; 3]| [0, 1, 2].map(|ax| m.select(new[ax].0, old[ax]));
        self.a = pick(r.a, self.a);
        self.dn = pick(r.dn, self.dn);
        self.ac = pick(r.ac, self.ac);
        self.ic = pick(r.ic, self.ic);
        self.posf = pick(r.posf, self.posf);
        self.sgn = pick(r.sgn, self.sgn);
        self.s = m.select(r.s0.0, self.s);
        self.s_end = m.select(r.s1.0, self.s_end);
        self.steps = m.select(f32x8::splat(0.0), self.steps);
        let start = r.hit.to_bitmask() & lanes;
        self.alive = (self.alive & !lanes) | start;
        let eighth = f32x8::splat(0.125);
        let n_max = f32x8::splat(v.n as f32 - 1.0);
        let zero = f32x8::splat(0.0);
        let ijk = [0, 1, 2].map(|ax| self.seed(ax, zero, n_max));
        let bc = ijk.map(|c| (c * eighth).floor());
        let started = mask_from_bits(start);
        let id = brick_ids(v, &bc, started);
        self.brick = select_i32(m, id, self.brick);
        let full = started & has_brick(id);
        let eight = f32x8::splat(8.0);
        for ax in 0..3 {
            self.ijk[ax] = m.select(full.select(ijk[ax], bc[ax] * eight), self.ijk[ax]);
        }
        self.dim = m.select(full.select(f32x8::splat(1.0), eight), self.dim);
    }

    /// The voxel at the current distance on axis `ax`, clamped to `[lo, hi]` (`max`/`min`, not
    /// the fast forms, so that even a NaN position lands in range).
    #[inline(always)]
    fn seed(&self, ax: usize, lo: f32x8, hi: f32x8) -> f32x8 {
        self.s.mul_add(self.dn[ax], self.a[ax]).floor().max(lo).min(hi)
    }

    /// One iteration for every live lane: visit the cell (mask bit, then payload, then `acc`),
    /// step to the nearest crossing, enter the next brick if the step left this one.
    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // axes index several arrays at once
    pub fn advance<S: Channel, G: Channel, A: VisitX8, C: Counter>(&mut self, v: &View<'g, S, G>, acc: &mut A, counter: &mut C) {
        let (zero, one, eight) = (f32x8::splat(0.0), f32x8::splat(1.0), f32x8::splat(8.0));
        let eighth = f32x8::splat(0.125);
        let n_max = f32x8::splat(v.n as f32 - 1.0);
        let nfx = f32x8::splat(v.n as f32);
        let (ijk, dim) = (self.ijk, self.dim);
        let next = [0, 1, 2].map(|ax| (self.posf[ax].mul_add(dim, ijk[ax]) - self.ac[ax]) * self.ic[ax]);
        let s_exit = next[0].fast_min(next[1]).fast_min(next[2]).fast_min(self.s_end);
        let s = self.s;
        let s_new = s.fast_max(s_exit);
        let voxel_level = dim.simd_eq(one).to_bitmask() & self.alive;
        counter.voxel_steps(voxel_level);
        counter.brick_steps(self.alive & !voxel_level);
        if voxel_level != 0 {
            // Mask bit first (all lanes at voxel level, one gather: occupancy is unpredictable),
            // then payload for the occupied lanes only.
            let local = ijk.map(|c| (c - (c * eighth).floor() * eight).fast_round_int());
            let bit = local[0] + local[1] * i32x8::splat(8); // x + 8 y, in 0..64
            let z = local[2];
            let base = self.brick * i32x8::splat(BRICK_WORDS);
            let half = bit >> 5_u32;
            let word = base + z + z + half; // the 32-bit half of mask[z] holding the bit
            let at_voxels = mask_from_bits(voxel_level) & has_brick(self.brick);
            let w = gather::brick_words(v.bricks, word, at_voxels);
            let b: u32x8 = wide::bytemuck::cast(bit & i32x8::splat(31));
            let wu: u32x8 = wide::bytemuck::cast(w);
            let set = ((wu >> b) & u32x8::splat(1)).simd_eq(u32x8::splat(1));
            let occ_bits = wide::bytemuck::cast::<u32x8, f32x8>(set).to_bitmask() & voxel_level;
            // Exponential mode with one sigma reads nothing more: no branch on the mask bits.
            if occ_bits != 0 || View::<S, G>::BYTES == 0 {
                let below = gather::popcount(w & wide::bytemuck::cast::<u32x8, i32x8>((u32x8::splat(1) << b) - u32x8::splat(1)));
                let at = VoxelAt { brick: self.brick, z, half, below };
                counter.payload(occ_bits, View::<S, G>::BYTES);
                let stop = acc.visit(v, occ_bits, &at, s, s_new - s, &ijk);
                self.alive &= !stop;
            }
        }
        self.s = s_new;
        self.steps += one;
        self.alive &= (s_exit.simd_lt(self.s_end) & self.steps.simd_lt(self.bound)).to_bitmask();
        if self.alive == 0 {
            return;
        }
        // Step to the nearest crossing (ties: x, then y, then z). Only the stepped coordinate
        // changes, so only it can leave the grid or the brick.
        let x_min = next[0].simd_le(next[1]) & next[0].simd_le(next[2]);
        let y_min = !x_min & next[1].simd_le(next[2]);
        let old = x_min.select(ijk[0], y_min.select(ijk[1], ijk[2]));
        let dir = x_min.select(self.sgn[0], y_min.select(self.sgn[1], self.sgn[2]));
        let new = dir.mul_add(dim, old);
        self.ijk[0] = x_min.select(new, ijk[0]);
        self.ijk[1] = y_min.select(new, ijk[1]);
        self.ijk[2] = (x_min | y_min).select(ijk[2], new);
        let outside = new.simd_lt(zero) | new.simd_ge(nfx);
        self.alive &= !outside.to_bitmask();
        let crossed = dim.simd_eq(eight) | (new * eighth).floor().simd_ne((old * eighth).floor());
        let enter = crossed.to_bitmask() & self.alive;
        if enter != 0 {
            let bc = self.ijk.map(|c| (c * eighth).floor());
            let entering = mask_from_bits(enter);
            let id = brick_ids(v, &bc, entering);
            self.brick = select_i32(entering, id, self.brick);
            let occupied = has_brick(id);
            let empty = entering & !occupied;
            let reseed = entering & occupied & dim.simd_eq(eight);
            for ax in 0..3 {
                let lo = bc[ax] * eight;
                let hi = (lo + f32x8::splat(7.0)).min(n_max);
                let fresh = self.seed(ax, lo, hi);
                self.ijk[ax] = empty.select(lo, reseed.select(fresh, self.ijk[ax]));
            }
            self.dim = empty.select(eight, reseed.select(one, dim));
        }
    }
}

/// Exact DDA of one packet: the lanes in `live` from start to end.
#[inline(always)]
pub(crate) fn dda_x8<S: Channel, G: Channel, A: VisitX8, C: Counter>(
    v: &View<'_, S, G>,
    r: &RaySetup<F32x8>,
    live: u32,
    acc: &mut A,
    counter: &mut C,
) {
    let mut d = DdaX8::new(v);
    d.start(v, r, live);
    while d.alive != 0 {
        d.advance(v, acc, counter);
    }
}

/// Accumulators that can end and restart single lanes (for [`stream_x8`]); they write the
/// results into the output they hold.
pub(crate) trait Refill: VisitX8 {
    /// Ends the rays in the lanes in `lanes`: lane `l` is ray `rays[l]`, whose transmittance is
    /// written now or later (at the latest by [`Refill::flush`]); NaN for the lanes in `invalid`.
    fn finish_lanes(&mut self, lanes: u32, rays: &[usize; LANES], invalid: u32);
    /// Writes every result still held.
    fn flush(&mut self);
    /// Starts fresh rays in the lanes in `lanes` (after [`Refill::finish_lanes`] on them).
    fn reset(&mut self, lanes: u32);
}

/// Exact-DDA transmittance of a stream of segments on eight lanes that are refilled as they
/// finish: incoherent rays end at very different times, and a packet that waited for its
/// longest ray would run with most lanes idle (36-47% full on random segments). Lanes are
/// refilled once enough are free, unless every traversing lane is close to its end (a
/// [`RefillRule`] for coherent input and one for incoherent input), so the setup is shared by
/// several rays.
///
/// Two streams run side by side, one per half of `segs` (each with its own accumulator from
/// `make`, on its half of `out`), one iteration of each in turn: one DDA iteration is a chain of
/// dependent operations from one cell to the next, and the processor overlaps the two
/// streams' chains.
pub(crate) fn stream_x8<'o, S: Channel, G: Channel, A: Refill, C: Counter>(
    v: &View<'_, S, G>,
    segs: &[[f32; 6]],
    out: &'o mut [f32],
    make: impl Fn(&'o mut [f32]) -> A,
    counter: &mut C,
) {
    let part = segs.len().div_ceil(STREAMS).max(1);
    let mut outs = out.chunks_mut(part);
    let mut accs: [A; STREAMS] = core::array::from_fn(|_| make(outs.next().unwrap_or_default()));
    let mut parts = segs.chunks(part);
    let mut streams: [Stream<'_, '_>; STREAMS] = core::array::from_fn(|_| Stream::new(v, parts.next().unwrap_or_default()));
    loop {
        let mut busy = false;
        for (stream, acc) in streams.iter_mut().zip(accs.iter_mut()) {
            busy |= stream.iterate(v, acc, counter);
        }
        if !busy {
            return;
        }
    }
}

/// Streams [`stream_x8`] runs side by side.
const STREAMS: usize = 2;

/// One stream of [`stream_x8`]: eight refilled lanes over its segments.
struct Stream<'s, 'g> {
    d: DdaX8<'g>,
    lanes: StreamLanes,
    rule: RefillRule,
    segs: &'s [[f32; 6]],
    done: bool,
}

impl<'s, 'g> Stream<'s, 'g> {
    fn new<S: Channel, G: Channel>(v: &View<'g, S, G>, segs: &'s [[f32; 6]]) -> Self {
        Stream { d: DdaX8::new(v), lanes: StreamLanes { ray: [0; LANES], held: 0, invalid: 0, next: 0 }, rule: refill_rule(segs), segs, done: false }
    }

    /// Refills lanes if it is time, then one DDA iteration; false once every ray has ended
    /// and its result is written.
    #[inline(always)]
    fn iterate<S: Channel, G: Channel, A: Refill, C: Counter>(&mut self, v: &View<'g, S, G>, acc: &mut A, counter: &mut C) -> bool {
        if self.done {
            return false;
        }
        let free = !self.d.alive & 0xff;
        if (free.count_ones() >= self.rule.free && !self.d.nearly_done(v.n, self.rule.nearly_done)) || self.d.alive == 0 {
            let refilled = self.lanes.refill(v, self.segs, free, &mut self.d, acc);
            if !refilled && self.d.alive == 0 {
                acc.flush();
                self.done = true;
                return false;
            }
        }
        if self.d.alive != 0 {
            self.d.advance(v, acc, counter);
        }
        true
    }
}

/// When [`stream_x8`] refills lanes: once `free` lanes are free (the setup is shared by the
/// new rays), unless every traversing lane has fewer than `nearly_done` `n` voxel planes left to
/// cross (then the last lanes finish first, so that rays that end close together refill
/// together, with one setup for eight rays).
#[derive(Clone, Copy, Debug)]
struct RefillRule {
    free: u32,
    nearly_done: f32,
}

/// For coherent input (camera rays), whose lanes end close together. Measured side by side on
/// shell(128) camera rays with two streams: 3.93-3.99x the scalar marcher at (4, 0.5),
/// 4.03-4.04x at (5, 0.5), 4.04-4.05x at (4, 0.75).
const REFILL_COHERENT: RefillRule = RefillRule { free: 5, nearly_done: 0.75 };

/// For incoherent input, whose lanes end at very different times: refilling at three is about
/// 8% faster on random segments than at four, and waiting for the last lanes longer (0.75)
/// about 4% slower.
const REFILL_INCOHERENT: RefillRule = RefillRule { free: 3, nearly_done: 0.5 };

/// Consecutive segments whose directions agree this well on average (mean cosine) count as
/// coherent: neighbouring camera rays are within a fraction of a degree, random ones average 0.
const COHERENT_COSINE: f32 = 0.9;

/// [`REFILL_COHERENT`] or [`REFILL_INCOHERENT`], judged from the directions of the first
/// segments. Only the speed depends on it: per lane the result is the same either way.
fn refill_rule(segs: &[[f32; 6]]) -> RefillRule {
    let unit = |s: &[f32; 6]| {
        let d = [s[3] - s[0], s[4] - s[1], s[5] - s[2]];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        (l > 0.0 && l.is_finite()).then(|| d.map(|c| c / l))
    };
    let dirs: Vec<[f32; 3]> = segs.iter().take(65).filter_map(unit).collect();
    let pairs = dirs.len().saturating_sub(1);
    if pairs == 0 {
        return REFILL_COHERENT;
    }
    let cosines: f32 = dirs.windows(2).map(|w| w[0][0] * w[1][0] + w[0][1] * w[1][1] + w[0][2] * w[1][2]).sum();
    if cosines / pairs as f32 >= COHERENT_COSINE {
        REFILL_COHERENT
    } else {
        REFILL_INCOHERENT
    }
}

/// Which ray each lane of [`stream_x8`] holds.
struct StreamLanes {
    ray: [usize; LANES],
    /// Lanes holding a ray (traversing, or finished and not yet handed to the accumulator).
    held: u32,
    invalid: u32,
    /// The next segment to start.
    next: usize,
}

impl StreamLanes {
    /// Ends the rays of the `free` lanes and starts the next segments there; false if there
    /// were none left. Out of line: it runs once per few rays, and the traversal loop keeps its
    /// registers.
    #[inline(never)]
    fn refill<'g, S: Channel, G: Channel, A: Refill>(&mut self, v: &View<'g, S, G>, segs: &[[f32; 6]], free: u32, d: &mut DdaX8<'g>, acc: &mut A) -> bool {
        let done = free & self.held;
        if done != 0 {
            acc.finish_lanes(done, &self.ray, self.invalid & done);
            self.held &= !done;
        }
        if self.next >= segs.len() {
            return false;
        }
        let mut batch = [[0.0f32; 6]; LANES];
        let mut lanes = 0u32;
        for lane in lanes_of(free) {
            let Some(seg) = segs.get(self.next) else { break };
            batch[lane] = *seg;
            self.ray[lane] = self.next;
            self.next += 1;
            lanes |= 1 << lane;
        }
        let r = setup_x8(v.grid, &batch, 0.0, v.n as f32);
        d.start(v, &r, lanes);
        acc.reset(lanes);
        self.invalid = (self.invalid & !lanes) | (r.invalid.to_bitmask() & lanes);
        self.held |= lanes;
        true
    }
}

/// The brick index of brick cell `bc` (brick coordinates in range, as exact integers) in the
/// lanes of `lanes`, -1 for empty bricks (and for table entries past the bricks, which the
/// scalar path also treats as empty) and for other lanes.
#[inline(always)]
fn brick_ids<S: Channel, G: Channel>(v: &View<'_, S, G>, bc: &[f32x8; 3], lanes: f32x8) -> i32x8 {
    let nb = f32x8::splat(v.nb as f32);
    // Exact: brick-table indices are below 2^24.
    let index = bc[2].mul_add(nb, bc[1]).mul_add(nb, bc[0]).fast_round_int();
    let id = gather::u32s(v.table, index, lanes);
    let known = lanes & wide::bytemuck::cast::<i32x8, f32x8>(!id.simd_lt(i32x8::splat(0)) & id.simd_lt(i32x8::splat(i32::try_from(v.bricks.len()).unwrap_or(i32::MAX))));
    select_i32(known, id, i32x8::splat(-1))
}

/// Lanes whose brick index is not -1.
#[inline(always)]
fn has_brick(id: i32x8) -> f32x8 {
    wide::bytemuck::cast(!id.simd_lt(i32x8::splat(0)))
}

/// `mask ? a : b` on integer lanes.
#[inline(always)]
fn select_i32(mask: f32x8, a: i32x8, b: i32x8) -> i32x8 {
    mask.select(a, b)
}

/// Trilinear `(sigma_t, gamma)` for the lanes in `lanes` (same corner order and rounding as
/// the scalar [`trilinear`](crate::traverse::trilinear)), and the occupied corners read per lane.
#[inline(always)]
fn trilinear_x8<S: Channel, G: Channel>(v: &View<'_, S, G>, x: &[f32x8; 3], lanes: u32) -> (f32x8, f32x8, [u32; LANES]) {
    let half = f32x8::splat(0.5);
    let one = f32x8::splat(1.0);
    let u = x.map(|c| c - half);
    let base = u.map(|c| c.floor());
    let f = [u[0] - base[0], u[1] - base[1], u[2] - base[2]];
    let w = [[one - f[0], f[0]], [one - f[1], f[1]], [one - f[2], f[2]]];
    let bi = base.map(|c| c.round_int().to_array());
    let mut sigma = f32x8::splat(0.0);
    let mut weighted = f32x8::splat(0.0);
    let mut reads = [0u32; LANES];
    for dz in 0..2usize {
        for dy in 0..2usize {
            for dx in 0..2usize {
                let (mut s, mut g) = ([0.0f32; LANES], [0.0f32; LANES]);
                for lane in lanes_of(lanes) {
                    if let Some((sv, gv)) = v.voxel(bi[0][lane] + dx as i32, bi[1][lane] + dy as i32, bi[2][lane] + dz as i32) {
                        s[lane] = sv;
                        g[lane] = gv;
                        reads[lane] += 1;
                    }
                }
                let weight = (w[0][dx] * w[1][dy]) * w[2][dz];
                let ws = weight * f32x8::new(s);
                sigma += ws;
                weighted = ws.mul_add(f32x8::new(g), weighted);
            }
        }
    }
    let positive = sigma.simd_gt(f32x8::splat(0.0));
    let gamma = positive.select((weighted / sigma).max(f32x8::splat(0.0)).min(one), one);
    (sigma, gamma, reads)
}

/// Fixed-step marching on eight lanes (see [`crate::traverse`]'s `march`). Lanes whose step
/// count exceeds [`MAX_SAMPLES`] are returned as bits (their result is NaN).
#[inline(always)]
pub(crate) fn march_x8<S: Channel, G: Channel, A: AccumulateX8, C: Counter>(
    v: &View<'_, S, G>,
    r: &RaySetup<F32x8>,
    live: u32,
    h: f32,
    skip: bool,
    acc: &mut A,
    counter: &mut C,
) -> u32 {
    let mut alive_bits = r.hit.to_bitmask() & live;
    if alive_bits == 0 {
        return 0;
    }
    let (s0, s1) = (r.s0.0, r.s1.0);
    let hx = f32x8::splat(h);
    let count = ((s1 - s0) / hx).ceil();
    let too_many = (!(count.simd_le(f32x8::splat(MAX_SAMPLES)))).to_bitmask() & alive_bits;
    if h.is_nan() || h <= 0.0 {
        return alive_bits;
    }
    alive_bits &= !too_many;
    let (a, dn, ac, ic, posf) = (r.a.map(|x| x.0), r.dn.map(|x| x.0), r.ac.map(|x| x.0), r.ic.map(|x| x.0), r.posf.map(|x| x.0));
    let (one, half, eighth, eight) = (f32x8::splat(1.0), f32x8::splat(0.5), f32x8::splat(0.125), f32x8::splat(8.0));
    let nbf = f32x8::splat(v.nb as f32);
    let n_max = f32x8::splat(v.n as f32 - 1.0);
    let mut k = f32x8::splat(0.0);
    let max_count = count.to_array().iter().zip(0..).filter(|(_, l)| alive_bits >> l & 1 == 1).map(|(c, _)| *c as u32).max().unwrap_or(0);
    for _ in 0..max_count.saturating_add(2) {
        let start = k.mul_add(hx, s0);
        alive_bits &= start.simd_lt(s1).to_bitmask();
        if alive_bits == 0 {
            break;
        }
        let end = (k + one).mul_add(hx, s0).min(s1);
        let mid = half * (start + end);
        let x = [0, 1, 2].map(|ax| mid.mul_add(dn[ax], a[ax]));
        let mut sample_bits = alive_bits;
        if skip {
            let cell = x.map(|c| (c * eighth).floor().max(-one).min(nbf));
            let ci = cell.map(|c| c.round_int().to_array());
            let mut idle = 0u32;
            for lane in lanes_of(alive_bits) {
                if !v.grid.interpolation_support(ci[0][lane], ci[1][lane], ci[2][lane]) {
                    idle |= 1 << lane;
                }
            }
            if idle != 0 {
                counter.brick_steps(idle);
                sample_bits &= !idle;
                let exit = [0, 1, 2].map(|ax| ((cell[ax] + posf[ax]) * eight - ac[ax]) * ic[ax]);
                let s_exit = exit[0].min(exit[1]).min(exit[2]);
                let first = ((s_exit - s0) / hx - half).ceil() - one;
                let jumped = (k + one).max(first.min(count));
                k = mask_from_bits(idle).select(jumped, k);
            }
        }
        if sample_bits != 0 {
            counter.voxel_steps(sample_bits);
            let (sigma, gamma, reads) = trilinear_x8(v, &x, sample_bits);
            for (lane, &r) in reads.iter().enumerate() {
                for _ in 0..r {
                    counter.payload(1 << lane, View::<S, G>::BYTES);
                }
            }
            let occ = mask_from_bits(sample_bits) & sigma.simd_gt(f32x8::splat(0.0));
            if occ.any() {
                let voxel = x.map(|c| c.floor().max(f32x8::splat(0.0)).min(n_max));
                let stop = acc.pieces(occ, sigma, gamma, start, end - start, &voxel);
                alive_bits &= !stop;
            }
            k = mask_from_bits(sample_bits).select(k + one, k);
        }
    }
    too_many
}

/// [`crate::march::in_tail_of_both`] on eight lanes: where a run entered with `t` in mode
/// `g_run` is past the kink of both `g_run` and `g_next`, a change of mode does not end it.
#[inline(always)]
pub(crate) fn in_tail_of_both_x8(t: f32x8, g_run: f32x8, g_next: f32x8) -> f32x8 {
    let kink = f32x8::splat(crate::march::TAIL_KINK);
    t.simd_le(g_run * kink) & t.simd_le(g_next * kink)
}

/// Transmittance by runs of equal `gamma` (the fused update), eight lanes.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RunsX8 {
    pub t: f32x8,
    pub gamma: f32x8,
    pub depth: f32x8,
}

impl RunsX8 {
    pub fn new() -> Self {
        RunsX8 { t: f32x8::splat(1.0), gamma: f32x8::splat(1.0), depth: f32x8::splat(0.0) }
    }
    /// Ends the runs of the lanes in `flush` (a mask): one step for all of them.
    #[inline(always)]
    fn flush(&mut self, flush: f32x8) {
        let one = f32x8::splat(1.0);
        let g = flush.select(self.gamma, one);
        let d = flush.select(self.depth, f32x8::splat(0.0));
        let stepped = step(F32x8(self.t), F32x8(d), F32x8(g)).0;
        self.t = flush.select(stepped, self.t);
    }
}

impl AccumulateX8 for RunsX8 {
    #[inline(always)]
    fn pieces(&mut self, occ: f32x8, sigma: f32x8, gamma: f32x8, _s: f32x8, ds: f32x8, _voxel: &[f32x8; 3]) -> u32 {
        let change = occ & gamma.simd_ne(self.gamma);
        // Past the kink of both modes the run goes on.
        let restart = change & !in_tail_of_both_x8(self.t, self.gamma, gamma);
        let flush = restart & self.depth.simd_gt(f32x8::splat(0.0));
        if flush.any() {
            self.flush(flush);
        }
        self.gamma = change.select(gamma, self.gamma);
        self.depth = restart.select(f32x8::splat(0.0), self.depth);
        self.depth = occ.select(sigma.mul_add(ds, self.depth), self.depth);
        0
    }
}

/// Exponential transmittance: sums optical depth, one `exp` at the end.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BeerX8 {
    pub depth: f32x8,
}

impl BeerX8 {
    pub fn finish(self) -> f32x8 {
        F32x8(-self.depth).exp().0
    }
}

/// [`BeerX8`] writing the results of a stream of rays.
pub(crate) struct BeerStreamX8<'o> {
    beer: BeerX8,
    out: &'o mut [f32],
}

impl AccumulateX8 for BeerStreamX8<'_> {
    #[inline(always)]
    fn pieces(&mut self, occ: f32x8, sigma: f32x8, gamma: f32x8, s: f32x8, ds: f32x8, voxel: &[f32x8; 3]) -> u32 {
        self.beer.pieces(occ, sigma, gamma, s, ds, voxel)
    }
}

impl Refill for BeerStreamX8<'_> {
    #[inline(always)]
    fn finish_lanes(&mut self, lanes: u32, rays: &[usize; LANES], invalid: u32) {
        let t = self.beer.finish().to_array();
        for lane in lanes_of(lanes) {
            if let Some(o) = rays.get(lane).and_then(|&r| self.out.get_mut(r)) {
                *o = if invalid >> lane & 1 == 1 { f32::NAN } else { t[lane] };
            }
        }
    }
    fn flush(&mut self) {}
    #[inline(always)]
    fn reset(&mut self, lanes: u32) {
        self.beer.depth = mask_from_bits(lanes).select(f32x8::splat(0.0), self.beer.depth);
    }
}

impl AccumulateX8 for BeerX8 {
    #[inline(always)]
    fn pieces(&mut self, occ: f32x8, sigma: f32x8, _gamma: f32x8, _s: f32x8, ds: f32x8, _voxel: &[f32x8; 3]) -> u32 {
        self.depth = occ.select(sigma.mul_add(ds, self.depth), self.depth);
        0
    }
}

/// Relative slack on a run's threshold depth before the exact per-voxel check is made.
pub(crate) const THRESHOLD_SLACK: f32 = 1.0e-5;

/// Free-flight sampling by runs: per lane, the run's threshold depth
/// `f^-1(U, g) - f^-1(T_run, g)` says which voxel to solve in; the distance inside it comes from
/// [`sample_distance`] at the transmittance entering that voxel.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SampleRunsX8 {
    pub runs: RunsX8,
    pub u: f32x8,
    pub threshold: f32x8,
    pub distance: [f32; LANES],
    pub voxel: [[f32; 3]; LANES],
    pub found: u32,
}

impl SampleRunsX8 {
    pub fn new(u: f32x8) -> Self {
        SampleRunsX8 {
            runs: RunsX8::new(),
            u,
            threshold: f32x8::splat(f32::NAN),
            distance: [f32::NAN; LANES],
            voxel: [[0.0; 3]; LANES],
            found: 0,
        }
    }
}

#[inline(always)]
fn record(distance: &mut [f32; LANES], voxel: &mut [[f32; 3]; LANES], bits: u32, d: f32x8, vox: &[f32x8; 3]) {
    let (d, vx, vy, vz) = (d.to_array(), vox[0].to_array(), vox[1].to_array(), vox[2].to_array());
    for lane in lanes_of(bits) {
        distance[lane] = d[lane];
        voxel[lane] = [vx[lane], vy[lane], vz[lane]];
    }
}

impl AccumulateX8 for SampleRunsX8 {
    #[inline(always)]
    fn pieces(&mut self, occ: f32x8, sigma: f32x8, gamma: f32x8, s: f32x8, ds: f32x8, voxel: &[f32x8; 3]) -> u32 {
        let zero = f32x8::splat(0.0);
        let one = f32x8::splat(1.0);
        let r = &mut self.runs;
        let change = occ & gamma.simd_ne(r.gamma);
        let flush = change & r.depth.simd_gt(zero);
        if flush.any() {
            r.flush(flush);
        }
        r.gamma = change.select(gamma, r.gamma);
        r.depth = change.select(zero, r.depth);
        self.threshold = change.select(f32x8::splat(f32::NAN), self.threshold);
        let need = occ & self.threshold.is_nan();
        if need.any() {
            let g = need.select(r.gamma, one);
            let t = need.select(r.t, one);
            let u = need.select(self.u, one);
            let thr = (F32x8(optical_depth(F32x8(u), F32x8(g)).0) - optical_depth(F32x8(t), F32x8(g))).0;
            self.threshold = need.select(thr, self.threshold);
        }
        let after = sigma.mul_add(ds, r.depth);
        let slack = self.threshold.abs() * f32x8::splat(THRESHOLD_SLACK);
        let candidate = occ & after.simd_ge(self.threshold - slack);
        let mut stop = 0u32;
        if candidate.any() {
            let g = candidate.select(r.gamma, one);
            let d = candidate.select(r.depth, zero);
            let t_entry = step(F32x8(r.t), F32x8(d), F32x8(g)).0;
            let t_in = candidate.select(t_entry, one);
            let u = candidate.select(self.u, f32x8::splat(0.5));
            let sig = candidate.select(sigma, one);
            let inf = F32x8::splat_f32(f32::INFINITY);
            if let Some(dist) = sample_distance(F32x8(t_in), F32x8(u), F32x8(sig), F32x8(g), inf) {
                let inside = candidate & dist.0.simd_le(ds);
                stop = inside.to_bitmask();
                record(&mut self.distance, &mut self.voxel, stop, s + dist.0, voxel);
                self.found |= stop;
            }
        }
        r.depth = occ.select(after, r.depth);
        stop
    }
}

/// Free-flight sampling in exponential mode: the event is where the summed depth reaches
/// `-ln U`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SampleBeerX8 {
    pub depth: f32x8,
    pub threshold: f32x8,
    pub distance: [f32; LANES],
    pub voxel: [[f32; 3]; LANES],
    pub found: u32,
}

impl SampleBeerX8 {
    /// `threshold` per lane is `-ln U` (computed by the caller as the scalar path does).
    pub fn new(threshold: f32x8) -> Self {
        SampleBeerX8 { depth: f32x8::splat(0.0), threshold, distance: [f32::NAN; LANES], voxel: [[0.0; 3]; LANES], found: 0 }
    }
}

impl AccumulateX8 for SampleBeerX8 {
    #[inline(always)]
    fn pieces(&mut self, occ: f32x8, sigma: f32x8, _gamma: f32x8, s: f32x8, ds: f32x8, voxel: &[f32x8; 3]) -> u32 {
        let after = sigma.mul_add(ds, self.depth);
        let hit = occ & after.simd_ge(self.threshold);
        let stop = hit.to_bitmask();
        if stop != 0 {
            let d = ((self.threshold - self.depth) / sigma).max(f32x8::splat(0.0)).min(ds);
            record(&mut self.distance, &mut self.voxel, stop, s + d, voxel);
            self.found |= stop;
        }
        self.depth = occ.select(after, self.depth);
        stop
    }
}

struct PacketT<'a, C> {
    segs: &'a [[f32; 6]],
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for PacketT<'_, C> {
    type Out = [f32; LANES];
    #[inline(always)]
    fn run<S: Channel, G: Channel>(self, v: View<'_, S, G>) -> [f32; LANES] {
        let (segs, live) = pad(self.segs);
        let (t, bad) = if self.options.exponential {
            let mut acc = BeerX8 { depth: f32x8::splat(0.0) };
            let bad = drive_x8(&v, &segs, live, self.options, &mut acc, self.counter);
            (acc.finish(), bad)
        } else {
            let mut t = [1.0f32; LANES];
            let lanes = core::array::from_fn(|lane| lane);
            let bad = if G::BYTES != 0 && self.options.mode == Mode::Exact {
                let mut acc = VoxelRunsX8::<S, G, PACKET_ROWS>::new(v, &mut t);
                let r = setup_x8(v.grid, &segs, 0.0, v.n as f32);
                dda_x8(&v, &r, live, &mut acc, self.counter);
                acc.finish_lanes(0xff, &lanes, 0);
                acc.flush();
                r.invalid.to_bitmask() & live
            } else {
                let mut acc = ColumnRunsX8::<PACKET_ROWS>::new(&mut t);
                let bad = drive_x8(&v, &segs, live, self.options, &mut acc, self.counter);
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
    segs: &'a [[f32; 6]],
    us: &'a [f32],
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for PacketSample<'_, C> {
    type Out = [Option<FreeFlight>; LANES];
    #[inline(always)]
    fn run<S: Channel, G: Channel>(self, v: View<'_, S, G>) -> [Option<FreeFlight>; LANES] {
        let mut u = [0.5f32; LANES];
        let mut valid = 0u32;
        for (lane, &x) in self.us.iter().take(LANES.min(self.segs.len())).enumerate() {
            if valid_u(x) {
                u[lane] = x;
                valid |= 1 << lane;
            }
        }
        // Lanes without a valid u are left out of the traversal.
        let mut segs = [[0.0f32; 6]; LANES];
        for lane in lanes_of(valid) {
            segs[lane] = self.segs.get(lane).copied().unwrap_or([0.0; 6]);
        }
        let (found, distance, voxel) = if self.options.exponential {
            let mut acc = SampleBeerX8::new(f32x8::new(u.map(beer_threshold)));
            let _ = drive_x8(&v, &segs, valid, self.options, &mut acc, self.counter);
            (acc.found, acc.distance, acc.voxel)
        } else {
            let mut acc = SampleRunsX8::new(f32x8::new(u));
            let _ = drive_x8(&v, &segs, valid, self.options, &mut acc, self.counter);
            (acc.found, acc.distance, acc.voxel)
        };
        let mut out = [None; LANES];
        for lane in lanes_of(found & valid) {
            out[lane] = Some(to_flight(distance[lane], voxel[lane]));
        }
        out
    }
}

/// Runs a packet accumulator over the traversal `options` selects, for the lanes in `live`;
/// returns the lanes whose result is NaN (invalid input or options).
#[inline(always)]
fn drive_x8<S: Channel, G: Channel, A: AccumulateX8, C: Counter>(
    v: &View<'_, S, G>,
    segs: &[[f32; 6]; LANES],
    live: u32,
    options: &MarchOptions,
    acc: &mut A,
    counter: &mut C,
) -> u32 {
    let n = v.n as f32;
    match options.mode {
        Mode::Exact => {
            let r = setup_x8(v.grid, segs, 0.0, n);
            dda_x8(v, &r, live, acc, counter);
            r.invalid.to_bitmask() & live
        }
        Mode::FixedStep(step) => {
            let r = setup_x8(v.grid, segs, -0.5, n + 0.5);
            let bad = march_x8(v, &r, live, step * v.grid.voxel_size(), true, acc, counter);
            (r.invalid.to_bitmask() & live) | bad
        }
    }
}

/// Transmittance of up to eight segments as one packet (lane `i` = `segs[i]`; lanes past
/// `segs.len()` are inert and return 1). Same modes and invalid-input results as
/// [`march::transmittance`](crate::march::transmittance), within a few ulp of it per lane.
#[must_use]
pub fn transmittance_packet(grid: &SparseGrid, segs: &[[f32; 6]], options: &MarchOptions) -> [f32; LANES] {
    transmittance_packet_counted(grid, segs, options, &mut NoCounter)
}

/// [`transmittance_packet`], reporting to `counter` per lane mask ([`LaneCounts`] keeps lanes
/// apart, [`Counts`](crate::counters::Counts) sums them).
///
/// [`LaneCounts`]: crate::counters::LaneCounts
pub fn transmittance_packet_counted<C: Counter>(
    grid: &SparseGrid,
    segs: &[[f32; 6]],
    options: &MarchOptions,
    counter: &mut C,
) -> [f32; LANES] {
    with_view(grid, !options.exponential, PacketT { segs, options, counter })
}

/// Free-flight samples of up to eight segments as one packet (`us[i]` for `segs[i]`), as
/// [`march::sample`](crate::march::sample) per lane; lanes without a segment or a valid `u`
/// give `None`.
#[must_use]
pub fn sample_packet(grid: &SparseGrid, segs: &[[f32; 6]], us: &[f32], options: &MarchOptions) -> [Option<FreeFlight>; LANES] {
    sample_packet_counted(grid, segs, us, options, &mut NoCounter)
}

/// [`sample_packet`], reporting to `counter`.
pub fn sample_packet_counted<C: Counter>(
    grid: &SparseGrid,
    segs: &[[f32; 6]],
    us: &[f32],
    options: &MarchOptions,
    counter: &mut C,
) -> [Option<FreeFlight>; LANES] {
    with_view(grid, !options.exponential, PacketSample { segs, us, options, counter })
}

struct StreamT<'a, C> {
    segs: &'a [[f32; 6]],
    out: &'a mut [f32],
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for StreamT<'_, C> {
    type Out = ();
    #[inline(always)]
    fn run<S: Channel, G: Channel>(self, v: View<'_, S, G>) {
        let (segs, out, counter) = (self.segs, self.out, self.counter);
        if self.options.exponential {
            stream_x8(&v, segs, out, |out| BeerStreamX8 { beer: BeerX8 { depth: f32x8::splat(0.0) }, out }, counter);
        } else if G::BYTES != 0 {
            stream_x8(&v, segs, out, |out| VoxelRunsX8::<S, G, STREAM_ROWS>::new(v, out), counter);
        } else {
            stream_x8(&v, segs, out, ColumnRunsX8::<STREAM_ROWS>::new, counter);
        }
    }
}

/// Transmittance of every segment in `segs` into `out` (same length) on eight refilled lanes:
/// in [`Mode::Exact`] each lane takes the next segment as soon as enough lanes are free, so
/// incoherent rays keep the lanes busy; fixed steps go packet by packet. Per lane the result is
/// that of [`transmittance_packet`] (the same traversal and accumulation; bitwise equal).
pub fn transmittance_stream(grid: &SparseGrid, segs: &[[f32; 6]], options: &MarchOptions, out: &mut [f32]) {
    transmittance_stream_counted(grid, segs, options, out, &mut NoCounter);
}

/// [`transmittance_stream`], reporting to `counter` (lane bits are lane slots, not rays).
pub fn transmittance_stream_counted<C: Counter>(
    grid: &SparseGrid,
    segs: &[[f32; 6]],
    options: &MarchOptions,
    out: &mut [f32],
    counter: &mut C,
) {
    match options.mode {
        Mode::Exact => with_view(grid, !options.exponential, StreamT { segs, out, options, counter }),
        Mode::FixedStep(_) => {
            for (chunk, o) in segs.chunks(LANES).zip(out.chunks_mut(LANES)) {
                let t = transmittance_packet_counted(grid, chunk, options, counter);
                for (dst, src) in o.iter_mut().zip(t) {
                    *dst = src;
                }
            }
        }
    }
}
