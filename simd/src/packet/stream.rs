//! Streams of segments on eight lanes that are refilled as rays finish.

use wide::f32x8;

use super::dda::{lanes_of, setup_x8, DdaX8, VisitX8};
use crate::counters::Counter;
use crate::lanes::LANES;
use crate::segment::Segment;
use crate::traverse::{Channel, Extinction, View};

/// Accumulators that can end and restart single lanes (for [`stream_x8`]); they write the
/// results into the output they hold.
pub(crate) trait Refill: VisitX8 {
    /// Ends the rays in the lanes in `lanes`: lane `l` is ray `rays[l]`, whose transmittance is
    /// written now or later (at the latest by [`Refill::flush`]); NaN for the lanes in `invalid`.
    fn finish_lanes(&mut self, lanes: u32, rays: &[usize; LANES], invalid: u32);
    /// Writes every result still held.
    fn flush(&mut self);
    /// Starts fresh rays in the lanes in `lanes` (after [`Refill::finish_lanes`] on them): lane
    /// `l` is ray `rays[l]`, of index-space rate `dn` (what direction-dependent extinction
    /// needs).
    fn reset(&mut self, lanes: u32, rays: &[usize; LANES], dn: &[f32x8; 3]);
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
pub(crate) fn stream_x8<'o, S: Extinction, G: Channel, A: Refill, C: Counter>(
    v: &View<'_, S, G>,
    segs: &[Segment],
    out: &'o mut [f32],
    make: impl Fn(&'o mut [f32]) -> A,
    counter: &mut C,
) {
    let part = segs.len().div_ceil(STREAMS).max(1);
    let mut outs = out.chunks_mut(part);
    let mut accs: [A; STREAMS] = core::array::from_fn(|_| make(outs.next().unwrap_or_default()));
    let mut parts = segs.chunks(part);
    let mut streams: [Stream<'_, '_>; STREAMS] =
        core::array::from_fn(|_| Stream::new(v, parts.next().unwrap_or_default()));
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
pub(crate) const STREAMS: usize = 2;

/// One stream of [`stream_x8`]: eight refilled lanes over its segments.
pub(crate) struct Stream<'s, 'g> {
    d: DdaX8<'g>,
    lanes: StreamLanes,
    rule: RefillRule,
    segs: &'s [Segment],
    done: bool,
}

impl<'s, 'g> Stream<'s, 'g> {
    fn new<S: Extinction, G: Channel>(v: &View<'g, S, G>, segs: &'s [Segment]) -> Self {
        Stream {
            d: DdaX8::new(v),
            lanes: StreamLanes { ray: [0; LANES], held: 0, invalid: 0, next: 0 },
            rule: refill_rule(segs),
            segs,
            done: false,
        }
    }

    /// Refills lanes if it is time, then one DDA iteration; false once every ray has ended
    /// and its result is written.
    #[inline(always)]
    fn iterate<S: Extinction, G: Channel, A: Refill, C: Counter>(
        &mut self,
        v: &View<'g, S, G>,
        acc: &mut A,
        counter: &mut C,
    ) -> bool {
        if self.done {
            return false;
        }
        let free = !self.d.alive & 0xff;
        if (free.count_ones() >= self.rule.free && !self.d.nearly_done(v.n, self.rule.nearly_done))
            || self.d.alive == 0
        {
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
pub(crate) struct RefillRule {
    free: u32,
    nearly_done: f32,
}

/// For coherent input (camera rays), whose lanes end close together. Measured side by side on
/// shell(128) camera rays with two streams: 3.93-3.99x the scalar marcher at (4, 0.5),
/// 4.03-4.04x at (5, 0.5), 4.04-4.05x at (4, 0.75).
pub(crate) const REFILL_COHERENT: RefillRule = RefillRule { free: 5, nearly_done: 0.75 };

/// For incoherent input, whose lanes end at very different times: refilling at three is about
/// 8% faster on random segments than at four, and waiting for the last lanes longer (0.75)
/// about 4% slower.
pub(crate) const REFILL_INCOHERENT: RefillRule = RefillRule { free: 3, nearly_done: 0.5 };

/// Consecutive segments whose directions agree this well on average (mean cosine) count as
/// coherent: neighbouring camera rays are within a fraction of a degree, random ones average 0.
pub(crate) const COHERENT_COSINE: f32 = 0.9;

/// [`REFILL_COHERENT`] or [`REFILL_INCOHERENT`], judged from the directions of the first
/// segments. Only the speed depends on it: per lane the result is the same either way.
pub(crate) fn refill_rule(segs: &[Segment]) -> RefillRule {
    let dirs: Vec<[f32; 3]> = segs.iter().take(65).filter_map(Segment::direction).collect();
    let pairs = dirs.len().saturating_sub(1);
    if pairs == 0 {
        return REFILL_COHERENT;
    }
    let cosines: f32 =
        dirs.windows(2).map(|w| w[0][0] * w[1][0] + w[0][1] * w[1][1] + w[0][2] * w[1][2]).sum();
    if cosines / pairs as f32 >= COHERENT_COSINE {
        REFILL_COHERENT
    } else {
        REFILL_INCOHERENT
    }
}

/// Which ray each lane of [`stream_x8`] holds.
pub(crate) struct StreamLanes {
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
    fn refill<'g, S: Extinction, G: Channel, A: Refill>(
        &mut self,
        v: &View<'g, S, G>,
        segs: &[Segment],
        free: u32,
        d: &mut DdaX8<'g>,
        acc: &mut A,
    ) -> bool {
        let done = free & self.held;
        if done != 0 {
            acc.finish_lanes(done, &self.ray, self.invalid & done);
            self.held &= !done;
        }
        if self.next >= segs.len() {
            return false;
        }
        let mut batch = [Segment::default(); LANES];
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
        acc.reset(lanes, &self.ray, &r.dn.map(|d| d.0));
        self.invalid = (self.invalid & !lanes) | (r.invalid.to_bitmask() & lanes);
        self.held |= lanes;
        true
    }
}
