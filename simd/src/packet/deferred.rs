//! Transmittance of eight lanes with the telescoping steps deferred to a phase of their own.
//!
//! The fused update needs one step (an inverse and a kernel) per change of mode. Where every
//! voxel has its own `gamma`, the lanes of a packet change mode at different iterations, and
//! stepping at once would run the 8-wide step for two or three lanes at a time, behind the
//! traversal's lookups and a branch on their result. Instead the traversal writes each lane's
//! entries into the lane's own columns, one plain store per word, and the step phase runs down
//! all columns row by row once one is full: eight lanes wide, with [`CHAINS`] independent
//! chains per lane in flight.
//!
//! Two kinds of columns:
//! - [`VoxelRunsX8`] (grids whose `gamma` varies) takes occupied voxels by address and reads
//!   their `sigma_t` and `gamma` in the step phase, eight entries per lookup, where the lookups
//!   no longer sit on the traversal's path. It fuses runs of equal `gamma` there, exactly as the
//!   scalar marcher does voxel by voxel.
//! - [`ColumnRunsX8`] takes pieces whose payload is known (one `gamma` for the grid, or the
//!   fixed-step marcher's interpolated values), fuses runs of equal `gamma` in the traversal
//!   and writes the closed runs.
//!
//! A lane's columns run on across the rays of a refilled lane, and a lane's rays go to its
//! columns in turn. The end of a ray is an entry, whose step writes the ray's result and starts
//! the next ray's run. Every rule looks only at a column's own entries, in order, so a ray's
//! result does not depend on when its entries are stepped or on the other lanes (the stream and
//! packet drivers agree bitwise).

use nonexp_core::step::step;
use wide::{f32x8, i32x8};

use super::dda::{lanes_of, mask_from_bits, slot_x8, AccumulateX8, Stretch, VisitX8, VoxelAt};
use super::stream::Refill;
use crate::lanes::{F32x8, LANES};
use crate::pair::F32x8x2;
use crate::tail::in_tail_of_both_x8;
use crate::traverse::{Channel, Extinction, View};

/// Rows each column of a stream holds before the columns are stepped: 24 KB of entries per
/// stream, which stay in the first- and second-level caches (64 and 256 rows measured the same).
pub(crate) const STREAM_ROWS: usize = 128;

/// Rows for one packet of eight rays, whose columns are stepped when it ends.
pub(crate) const PACKET_ROWS: usize = 16;

/// Columns per lane. One step is a long dependency chain (guess, `exp`, divide, `exp`) and
/// consecutive steps of one column wait on each other; the processor overlaps the steps of
/// different columns. Two, because a row's two columns are stepped in one [`F32x8x2`] call (the
/// step phases and [`Columns::entries`] are written for two; four measured slower).
pub(crate) const CHAINS: usize = 2;
const _: () = assert!(CHAINS == 2);

/// 32-bit words of one row of every column: words `a`, then `b`, then `c` of each entry, each
/// word as `CHAINS x LANES` (column-major by chain), so that a chain's row loads as one vector.
pub(crate) const ROW_WORDS: usize = 3 * CHAINS * LANES;

/// Offset of word `b` (`c`: twice this) from word `a` of an entry.
pub(crate) const WORD_STRIDE: usize = CHAINS * LANES;

/// One entry per lane of one chain, as the step phase reads it: the lanes whose column reaches
/// the row, and the entry's words.
#[derive(Clone, Copy)]
pub(crate) struct Entry {
    has: f32x8,
    a: f32x8,
    b: i32x8,
    c: i32x8,
}

/// [`CHAINS`] columns per lane, `ROWS` entries deep.
#[derive(Debug)]
pub(crate) struct Columns<const ROWS: usize> {
    rows: [[u32; ROW_WORDS]; ROWS],
    /// Where each lane writes its next entry: the index of its word `a` in the flattened rows
    /// (row `len`, column `chain`: `len ROW_WORDS + chain LANES + lane`).
    next: [u32; LANES],
    /// The same for each lane's other column.
    other: [u32; LANES],
}

impl<const ROWS: usize> Columns<ROWS> {
    fn new() -> Self {
        Columns {
            rows: [[0; ROW_WORDS]; ROWS],
            next: core::array::from_fn(|lane| lane as u32),
            other: core::array::from_fn(|lane| (LANES + lane) as u32),
        }
    }

    /// Appends entry `(a, b, c)` of each lane in `bits` to the lane's column; true if a column
    /// is full (the caller steps them before the next push). Every lane writes, and only the
    /// lanes in `bits` count their entry: no branch on which lanes push (occupancy is
    /// unpredictable). Columns are never full on entry, so every write is in range.
    #[inline(always)]
    fn push(&mut self, bits: u32, a: &[f32; LANES], b: &[u32; LANES], c: &[u32; LANES]) -> bool {
        let words = self.rows.as_flattened_mut();
        let mut furthest = 0;
        for lane in 0..LANES {
            let at = self.next[lane] as usize;
            if let Some(w) = words.get_mut(at..=at + 2 * WORD_STRIDE) {
                w[0] = a[lane].to_bits();
                w[WORD_STRIDE] = b[lane];
                w[2 * WORD_STRIDE] = c[lane];
            }
            let moved = at + ROW_WORDS * (bits >> lane & 1) as usize;
            self.next[lane] = moved as u32;
            furthest = furthest.max(moved);
        }
        furthest >= ROWS * ROW_WORDS
    }

    /// The lanes in `bits` write their next ray to their next column.
    fn next_column(&mut self, bits: u32) {
        for lane in lanes_of(bits) {
            core::mem::swap(&mut self.next[lane], &mut self.other[lane]);
        }
    }

    /// The column a write position belongs to (the position names its column in the row).
    fn chain_of(at: u32) -> usize {
        at as usize % ROW_WORDS / LANES
    }

    /// The write position of column `chain` of `lane`.
    fn position(&self, chain: usize, lane: usize) -> u32 {
        if Self::chain_of(self.next[lane]) == chain {
            self.next[lane]
        } else {
            self.other[lane]
        }
    }

    /// Entries in column `chain` of each lane.
    fn lens(&self, chain: usize) -> [u32; LANES] {
        core::array::from_fn(|lane| self.position(chain, lane) / ROW_WORDS as u32)
    }

    /// Rows the step phase takes now: with `all` every entry; otherwise as many rows as every
    /// column has, and at least half the rows, so the lanes are busy in all but the few rows of
    /// columns that lag behind.
    fn due(&self, all: bool) -> usize {
        let lens: [[u32; LANES]; CHAINS] = core::array::from_fn(|c| self.lens(c));
        let longest = lens.iter().flatten().copied().max().unwrap_or(0);
        let shortest = lens.iter().flatten().copied().min().unwrap_or(0);
        (if all { longest } else { shortest.max(ROWS as u32 / 2).min(longest) }) as usize
    }

    /// Each chain's column lengths as lanes, for [`Columns::entries`].
    fn len_lanes(&self) -> [f32x8; CHAINS] {
        let [l0, l1] = [self.lens(0), self.lens(1)];
        [f32x8::new(l0.map(|l| l as f32)), f32x8::new(l1.map(|l| l as f32))]
    }

    /// The entries of row `r` of both chains (`lens` from [`Columns::len_lanes`]).
    #[inline(always)]
    fn entries(&self, r: usize, lens: &[f32x8; CHAINS]) -> [Entry; CHAINS] {
        let at = f32x8::splat(r as f32);
        let row = self.rows[r];
        let lanes = |from: usize| -> [u32; LANES] {
            let mut out = [0; LANES];
            out.copy_from_slice(&row[from..from + LANES]);
            out
        };
        let entry = |chain: usize| {
            let col = chain * LANES;
            Entry {
                has: lens[chain].simd_gt(at),
                a: wide::bytemuck::cast(lanes(col)),
                b: wide::bytemuck::cast(lanes(WORD_STRIDE + col)),
                c: wide::bytemuck::cast(lanes(2 * WORD_STRIDE + col)),
            }
        };
        [entry(0), entry(1)]
    }

    /// Drops the first `rows` rows: the entries left move to the front.
    fn consume(&mut self, rows: usize) {
        let rows = rows.min(ROWS);
        for chain in 0..CHAINS {
            let lens = self.lens(chain);
            for (lane, &len) in lens.iter().enumerate() {
                let left = (len as usize).saturating_sub(rows);
                let col = chain * LANES + lane;
                for i in 0..left {
                    for w in 0..3 {
                        let k = w * WORD_STRIDE + col;
                        self.rows[i][k] = self.rows[i + rows][k];
                    }
                }
                let at = (left * ROW_WORDS + col) as u32;
                if Self::chain_of(self.next[lane]) == chain {
                    self.next[lane] = at;
                } else {
                    self.other[lane] = at;
                }
            }
        }
    }
}

/// A column's run not stepped yet: entered with transmittance `t`, mode `gamma`, summed
/// `depth`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Chain {
    t: f32x8,
    gamma: f32x8,
    depth: f32x8,
}

impl Chain {
    const START: Chain = Chain { t: f32x8::ONE, gamma: f32x8::ONE, depth: f32x8::ZERO };

    /// Writes the transmittance of the lanes in `ends` to `out[ray]` (`rays`: the ray indices
    /// as bits) and starts their next ray.
    #[inline(always)]
    fn end_rays(&mut self, ends: u32, rays: f32x8, out: &mut [f32]) {
        if ends == 0 {
            return;
        }
        let (t, rays) = (self.t.to_array(), rays.to_array());
        for lane in lanes_of(ends) {
            if let Some(o) = out.get_mut(rays[lane].to_bits() as usize) {
                *o = t[lane];
            }
        }
        let m = mask_from_bits(ends);
        self.t = m.select(Chain::START.t, self.t);
        self.gamma = m.select(Chain::START.gamma, self.gamma);
        self.depth = m.select(Chain::START.depth, self.depth);
    }

    /// Lanes whose run is past the kink of both its mode and `next`: a change of mode does not
    /// end it.
    #[inline(always)]
    fn in_tail_of_both(&self, next: f32x8) -> f32x8 {
        in_tail_of_both_x8(self.t, self.gamma, next)
    }
}

/// Steps the runs of the lanes in `f0`, `f1` (`depth > 0` there) of two chains in one call, so
/// that their dependency chains interleave ([`F32x8x2`]).
#[inline(always)]
pub(crate) fn step_chains(c0: &mut Chain, c1: &mut Chain, f0: f32x8, f1: f32x8) {
    if !(f0.any() || f1.any()) {
        return;
    }
    let (zero, one) = (f32x8::splat(0.0), f32x8::splat(1.0));
    let pair = |a: f32x8, b: f32x8| F32x8x2(F32x8(a), F32x8(b));
    let t = pair(c0.t, c1.t);
    let depth = pair(f0.select(c0.depth, zero), f1.select(c1.depth, zero));
    let gamma = pair(f0.select(c0.gamma, one), f1.select(c1.gamma, one));
    let F32x8x2(s0, s1) = step(t, depth, gamma);
    c0.t = f0.select(s0.0, c0.t);
    c1.t = f1.select(s1.0, c1.t);
}

/// The ray index of each lane as bits, for an end-of-ray entry.
pub(crate) fn ray_bits(rays: &[usize; LANES]) -> [f32; LANES] {
    rays.map(|r| f32::from_bits(u32::try_from(r).unwrap_or(u32::MAX)))
}

/// Writes NaN for the rays of the lanes in `invalid` (segments that never traversed) and
/// returns the other lanes of `lanes`, whose rays end with an entry.
pub(crate) fn valid_lanes(out: &mut [f32], rays: &[usize; LANES], lanes: u32, invalid: u32) -> u32 {
    for lane in lanes_of(invalid) {
        if let Some(o) = out.get_mut(rays[lane]) {
            *o = f32::NAN;
        }
    }
    lanes & !invalid
}

/// The word `b` of a [`VoxelRunsX8`] entry that ends a ray (no brick has this index).
pub(crate) const END_BRICK: u32 = u32::MAX;

/// The word `b` of a [`VoxelRunsX8`] entry that starts a ray whose extinction depends on its
/// direction (no brick has this index either).
pub(crate) const START_BRICK: u32 = u32::MAX - 1;

/// Transmittance by runs of equal `gamma` for grids whose `gamma` varies, with the payload read
/// in the step phase. Entries: an occupied voxel (`a` its length `ds`, `b` its brick, `c` its
/// place in the brick: `z | half << 3 | below << 4`, see [`VoxelAt`]), the end of a ray (`a`
/// the ray's index as bits, `b` [`END_BRICK`]) and, where extinction depends on direction, the
/// start of a ray (`a` the ray's index as bits, `b` [`START_BRICK`]), whose direction the step
/// phase then takes from `directions`.
///
/// The step phase applies the scalar marcher's rule voxel by voxel: a voxel of another mode
/// steps the run and starts a new one unless the run is in the tail of both modes, and the
/// voxel's depth is added as `sigma.mul_add(ds, depth)`.
#[derive(Debug)]
pub(crate) struct VoxelRunsX8<'o, 'g, S, G, const ROWS: usize> {
    view: View<'g, S, G>,
    chains: [Chain; CHAINS],
    columns: Columns<ROWS>,
    /// Where ray `i`'s result goes: `out[i]`.
    out: &'o mut [f32],
    /// The index-space rate of ray `i` (only for directional extinction; empty otherwise).
    directions: Vec<[f32; 3]>,
    /// The rate of the ray each chain's step phase is reading, per lane.
    reading: [[f32x8; 3]; CHAINS],
}

impl<'o, 'g, S: Extinction, G: Channel, const ROWS: usize> VoxelRunsX8<'o, 'g, S, G, ROWS> {
    pub fn new(view: View<'g, S, G>, out: &'o mut [f32]) -> Self {
        let directions = if S::DIRECTIONAL { vec![[0.0; 3]; out.len()] } else { Vec::new() };
        VoxelRunsX8 {
            view,
            chains: [Chain::START; CHAINS],
            columns: Columns::new(),
            out,
            directions,
            reading: [[f32x8::ZERO; 3]; CHAINS],
        }
    }

    /// Inline: a call here would make the traversal loop spill its registers at every
    /// occupied voxel; only the step phase is out of line.
    #[inline(always)]
    fn push(&mut self, bits: u32, a: &[f32; LANES], b: &[u32; LANES], c: &[u32; LANES]) {
        if self.columns.push(bits, a, b, c) {
            self.step_columns(false);
        }
    }

    /// The step phase. The chains' state stays in registers for the whole phase, and each row's
    /// payload is read while the row before it is stepped (the reads do not depend on the
    /// runs, and the step is a long chain the processor can overlap them with).
    #[inline(never)]
    fn step_columns(&mut self, all: bool) {
        let VoxelRunsX8 { view, chains, columns, out, directions, reading } = self;
        let rows = columns.due(all);
        let [mut c0, mut c1] = *chains;
        let lens = columns.len_lanes();
        let mut next = Payload::row(view, columns, &lens, 0, directions, reading);
        for r in 0..rows {
            let [(e0, p0), (e1, p1)] = next;
            if r + 1 < rows {
                next = Payload::row(view, columns, &lens, r + 1, directions, reading);
            }
            let (v0, v1) = (p0.effect(&c0), p1.effect(&c1));
            step_chains(&mut c0, &mut c1, v0.flush, v1.flush);
            p0.add(&v0, &mut c0, &e0, out);
            p1.add(&v1, &mut c1, &e1, out);
        }
        *chains = [c0, c1];
        columns.consume(rows);
    }
}

/// The lanes of `e` that start a ray switch `reading` to that ray's rate.
#[inline(always)]
fn take_directions(e: &Entry, directions: &[[f32; 3]], reading: &mut [f32x8; 3]) {
    let start =
        e.has & wide::bytemuck::cast::<i32x8, f32x8>(e.b.simd_eq(i32x8::splat(START_BRICK as i32)));
    let bits = start.to_bitmask();
    if bits == 0 {
        return;
    }
    let rays: [u32; LANES] = wide::bytemuck::cast(e.a);
    let mut lanes = [reading[0].to_array(), reading[1].to_array(), reading[2].to_array()];
    for lane in lanes_of(bits) {
        let dn = directions[rays[lane] as usize];
        for (ax, axis) in lanes.iter_mut().enumerate() {
            axis[lane] = dn[ax];
        }
    }
    *reading = [f32x8::new(lanes[0]), f32x8::new(lanes[1]), f32x8::new(lanes[2])];
}

/// The payload of one row of a [`VoxelRunsX8`] chain: which lanes hold a voxel and which the
/// end of a ray, and the voxels' `sigma_t` and `gamma`.
#[derive(Clone, Copy)]
pub(crate) struct Payload {
    voxel: f32x8,
    end: f32x8,
    sigma: f32x8,
    gamma: f32x8,
}

/// What a row does to its chain's run.
#[derive(Clone, Copy)]
pub(crate) struct Effect {
    change: f32x8,
    restart: f32x8,
    /// Lanes whose run is stepped before the entry: a restart or the end of the ray.
    flush: f32x8,
}

impl Payload {
    /// Row `r` of both chains with its payload, after taking the rays that start in it.
    /// Rows must be read in order: `reading` follows the rays down the columns.
    #[inline(always)]
    fn row<S: Extinction, G: Channel, const ROWS: usize>(
        view: &View<'_, S, G>,
        columns: &Columns<ROWS>,
        lens: &[f32x8; CHAINS],
        r: usize,
        directions: &[[f32; 3]],
        reading: &mut [[f32x8; 3]; CHAINS],
    ) -> [(Entry, Payload); CHAINS] {
        let [e0, e1] = columns.entries(r, lens);
        if S::DIRECTIONAL {
            take_directions(&e0, directions, &mut reading[0]);
            take_directions(&e1, directions, &mut reading[1]);
        }
        [(e0, Payload::read(view, &e0, &reading[0])), (e1, Payload::read(view, &e1, &reading[1]))]
    }

    #[inline(always)]
    fn read<S: Extinction, G: Channel>(view: &View<'_, S, G>, e: &Entry, dn: &[f32x8; 3]) -> Self {
        let marker =
            |m: u32| wide::bytemuck::cast::<i32x8, f32x8>(e.b.simd_eq(i32x8::splat(m as i32)));
        let end = e.has & marker(END_BRICK);
        let voxel = if S::DIRECTIONAL { e.has & !end & !marker(START_BRICK) } else { e.has & !end };
        let at = VoxelAt {
            brick: e.b,
            z: e.c & i32x8::splat(7),
            half: (e.c >> 3_u32) & i32x8::splat(1),
            below: e.c >> 4_u32,
        };
        let slot = slot_x8(view.bricks, &at, voxel);
        Payload {
            voxel,
            end,
            sigma: view.sigma.extinction_x8(slot, voxel, dn),
            gamma: Channel::at_x8(view.gamma, slot, voxel),
        }
    }

    #[inline(always)]
    fn effect(&self, chain: &Chain) -> Effect {
        let change = self.voxel & self.gamma.simd_ne(chain.gamma);
        let restart = change & !chain.in_tail_of_both(self.gamma);
        let flush = (restart | self.end) & chain.depth.simd_gt(f32x8::splat(0.0));
        Effect { change, restart, flush }
    }

    /// After the step: the voxel's mode and depth join the run; ended rays are written.
    #[inline(always)]
    fn add(&self, effect: &Effect, chain: &mut Chain, e: &Entry, out: &mut [f32]) {
        chain.gamma = effect.change.select(self.gamma, chain.gamma);
        let open = effect.restart.select(f32x8::splat(0.0), chain.depth);
        chain.depth = self.voxel.select(self.sigma.mul_add(e.a, open), chain.depth);
        chain.end_rays(self.end.to_bitmask(), e.a, out);
    }
}

impl<S: Extinction, G: Channel, const ROWS: usize> VisitX8 for VoxelRunsX8<'_, '_, S, G, ROWS> {
    #[inline(always)]
    fn visit<S2: Extinction, G2: Channel>(
        &mut self,
        _v: &View<'_, S2, G2>,
        occ_bits: u32,
        at: &VoxelAt,
        crossed: &Stretch<'_>,
    ) -> u32 {
        let place = at.z | (at.half << 3_u32) | (at.below << 4_u32);
        self.push(
            occ_bits,
            &crossed.ds.to_array(),
            &wide::bytemuck::cast(at.brick),
            &wide::bytemuck::cast(place),
        );
        0
    }
}

impl<S: Extinction, G: Channel, const ROWS: usize> Refill for VoxelRunsX8<'_, '_, S, G, ROWS> {
    #[inline(never)]
    fn finish_lanes(&mut self, lanes: u32, rays: &[usize; LANES], invalid: u32) {
        let lanes = valid_lanes(self.out, rays, lanes, invalid);
        if lanes == 0 {
            return;
        }
        self.push(lanes, &ray_bits(rays), &[END_BRICK; LANES], &[0; LANES]);
        self.columns.next_column(lanes);
    }
    fn flush(&mut self) {
        self.step_columns(true);
    }
    #[inline(always)]
    fn reset(&mut self, lanes: u32, rays: &[usize; LANES], dn: &[f32x8; 3]) {
        if !S::DIRECTIONAL {
            return;
        }
        let rates = dn.map(|d| d.to_array());
        for lane in lanes_of(lanes) {
            if let Some(d) = self.directions.get_mut(rays[lane]) {
                *d = [rates[0][lane], rates[1][lane], rates[2][lane]];
            }
        }
        self.push(lanes, &ray_bits(rays), &[START_BRICK; LANES], &[0; LANES]);
    }
}

/// The mode of a [`ColumnRunsX8`] entry that ends a ray (its depth slot holds the ray's index).
pub(crate) const END_OF_RAY: f32 = -1.0;

/// Transmittance by runs of equal `gamma` from pieces whose payload is known, the runs fused in
/// the traversal. Entries: a closed run (`a` its summed depth, `b` its mode as bits) or the end
/// of a ray (`a` the ray's index as bits, `b` [`END_OF_RAY`] as bits).
///
/// Stepping a closed run applies the rule of [`crate::packet::RunsX8`] and the scalar path: it
/// starts a new run unless the run it follows was entered in the tail of both modes, where it
/// continues that run.
#[derive(Debug)]
pub(crate) struct ColumnRunsX8<'o, const ROWS: usize> {
    chains: [Chain; CHAINS],
    columns: Columns<ROWS>,
    /// The open run of each lane: its mode and the depth summed so far.
    seg_gamma: f32x8,
    seg_depth: f32x8,
    /// Where ray `i`'s result goes: `out[i]`.
    out: &'o mut [f32],
}

impl<'o, const ROWS: usize> ColumnRunsX8<'o, ROWS> {
    pub fn new(out: &'o mut [f32]) -> Self {
        ColumnRunsX8 {
            chains: [Chain::START; CHAINS],
            columns: Columns::new(),
            seg_gamma: f32x8::ONE,
            seg_depth: f32x8::ZERO,
            out,
        }
    }

    /// Writes the open runs of the lanes in `bits`. Out of line: the traversal loop keeps only
    /// the mode test inline.
    #[inline(never)]
    fn push(&mut self, bits: u32, depth: f32x8, gamma: f32x8) {
        if self.columns.push(bits, &depth.to_array(), &wide::bytemuck::cast(gamma), &[0; LANES]) {
            self.step_columns(false);
        }
    }

    /// The step phase. The chains' state stays in registers for the whole phase.
    #[inline(never)]
    fn step_columns(&mut self, all: bool) {
        let ColumnRunsX8 { chains, columns, out, .. } = self;
        let rows = columns.due(all);
        let [mut c0, mut c1] = *chains;
        let lens = columns.len_lanes();
        for r in 0..rows {
            let [e0, e1] = columns.entries(r, &lens);
            let (r0, r1) = (RunEntry::read(&c0, &e0), RunEntry::read(&c1, &e1));
            step_chains(&mut c0, &mut c1, r0.flush, r1.flush);
            r0.add(&mut c0, &e0, out);
            r1.add(&mut c1, &e1, out);
        }
        *chains = [c0, c1];
        columns.consume(rows);
    }
}

/// One row of a [`ColumnRunsX8`] chain, read.
#[derive(Clone, Copy)]
pub(crate) struct RunEntry {
    gamma: f32x8,
    restart: f32x8,
    flush: f32x8,
}

impl RunEntry {
    #[inline(always)]
    fn read(chain: &Chain, e: &Entry) -> Self {
        let gamma: f32x8 = wide::bytemuck::cast(e.b);
        // END_OF_RAY is negative: never in the tail, so the run is stepped.
        let restart = e.has & !chain.in_tail_of_both(gamma);
        let flush = restart & chain.depth.simd_gt(f32x8::splat(0.0));
        RunEntry { gamma, restart, flush }
    }

    #[inline(always)]
    fn add(&self, chain: &mut Chain, e: &Entry, out: &mut [f32]) {
        chain.gamma = e.has.select(self.gamma, chain.gamma);
        chain.depth = e.has.select(self.restart.select(e.a, chain.depth + e.a), chain.depth);
        chain.end_rays(
            (e.has & self.gamma.simd_eq(f32x8::splat(END_OF_RAY))).to_bitmask(),
            e.a,
            out,
        );
    }
}

impl<const ROWS: usize> AccumulateX8 for ColumnRunsX8<'_, ROWS> {
    #[inline(always)]
    fn pieces(
        &mut self,
        occ: f32x8,
        sigma: f32x8,
        gamma: f32x8,
        _s: f32x8,
        ds: f32x8,
        _voxel: &[f32x8; 3],
    ) -> u32 {
        let zero = f32x8::splat(0.0);
        let change = occ & gamma.simd_ne(self.seg_gamma);
        let close = (change & self.seg_depth.simd_gt(zero)).to_bitmask();
        if close != 0 {
            self.push(close, self.seg_depth, self.seg_gamma);
        }
        self.seg_gamma = change.select(gamma, self.seg_gamma);
        let open = change.select(zero, self.seg_depth);
        self.seg_depth = occ.select(sigma.mul_add(ds, open), self.seg_depth);
        0
    }
}

impl<const ROWS: usize> Refill for ColumnRunsX8<'_, ROWS> {
    #[inline(never)]
    fn finish_lanes(&mut self, lanes: u32, rays: &[usize; LANES], invalid: u32) {
        let lanes = valid_lanes(self.out, rays, lanes, invalid);
        if lanes == 0 {
            return;
        }
        let zero = f32x8::splat(0.0);
        let m = mask_from_bits(lanes);
        let close = (m & self.seg_depth.simd_gt(zero)).to_bitmask();
        if close != 0 {
            self.push(close, self.seg_depth, self.seg_gamma);
        }
        self.push(lanes, f32x8::new(ray_bits(rays)), f32x8::splat(END_OF_RAY));
        self.columns.next_column(lanes);
        self.seg_depth = m.select(zero, self.seg_depth);
    }
    fn flush(&mut self) {
        self.step_columns(true);
    }
    #[inline(always)]
    fn reset(&mut self, lanes: u32, _rays: &[usize; LANES], _dn: &[f32x8; 3]) {
        let m = mask_from_bits(lanes);
        // The run state is reset by the end-of-ray entry; only the open run is fresh here.
        self.seg_gamma = m.select(f32x8::splat(1.0), self.seg_gamma);
        self.seg_depth = m.select(f32x8::splat(0.0), self.seg_depth);
    }
}
