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

use crate::lanes::{F32x8, LANES};
use crate::pair::F32x8x2;
use crate::packet::{lanes_of, mask_from_bits, slot_x8, AccumulateX8, Refill, VisitX8, VoxelAt};
use crate::traverse::{Channel, View};

/// Rows each column of a stream holds before the columns are stepped: 24 KB of entries, which
/// stay in the first-level cache.
pub(crate) const STREAM_ROWS: usize = 128;

/// Rows for one packet of eight rays, whose columns are stepped when it ends.
pub(crate) const PACKET_ROWS: usize = 16;

/// Columns per lane. One step is a long dependency chain (guess, `exp`, divide, `exp`) and
/// consecutive steps of one column wait on each other; the processor overlaps the steps of
/// different columns.
const CHAINS: usize = 2;

/// One row of every column: three 32-bit words per entry, whose meaning is the accumulator's.
#[derive(Clone, Copy, Debug)]
struct Row {
    a: [[f32; LANES]; CHAINS],
    b: [[u32; LANES]; CHAINS],
    c: [[u32; LANES]; CHAINS],
}

/// One row as the step phase reads it: per chain, the lanes whose column reaches the row and
/// the entry's words.
struct Entries {
    has: [f32x8; CHAINS],
    a: [f32x8; CHAINS],
    b: [i32x8; CHAINS],
    c: [i32x8; CHAINS],
}

/// [`CHAINS`] columns per lane, `ROWS` entries deep.
#[derive(Debug)]
struct Columns<const ROWS: usize> {
    rows: [Row; ROWS],
    /// Entries in each column.
    len: [[u32; LANES]; CHAINS],
    /// The column each lane writes to.
    column: [usize; LANES],
}

impl<const ROWS: usize> Columns<ROWS> {
    fn new() -> Self {
        let row = Row { a: [[0.0; LANES]; CHAINS], b: [[0; LANES]; CHAINS], c: [[0; LANES]; CHAINS] };
        Columns { rows: [row; ROWS], len: [[0; LANES]; CHAINS], column: [0; LANES] }
    }

    /// Appends entry `(a, b, c)` of each lane in `bits` to the lane's column; true if a column
    /// is full (the caller steps them before the next push). Every lane writes, and only the
    /// lanes in `bits` count their entry: no branch on which lanes push (occupancy is
    /// unpredictable). Columns are never full on entry, so every write is in range.
    #[inline(always)]
    fn push(&mut self, bits: u32, a: &[f32; LANES], b: &[u32; LANES], c: &[u32; LANES]) -> bool {
        let mut longest = 0;
        for lane in 0..LANES {
            let col = self.column[lane] % CHAINS;
            let len = &mut self.len[col][lane];
            if let Some(row) = self.rows.get_mut(*len as usize) {
                row.a[col][lane] = a[lane];
                row.b[col][lane] = b[lane];
                row.c[col][lane] = c[lane];
            }
            *len += bits >> lane & 1;
            longest = longest.max(*len);
        }
        longest as usize >= ROWS
    }

    /// The lanes in `bits` write their next ray to their next column.
    fn next_column(&mut self, bits: u32) {
        for lane in lanes_of(bits) {
            self.column[lane] = (self.column[lane] + 1) % CHAINS;
        }
    }

    /// Runs `entry` on the first rows, in order, and moves the entries left to the front. `all`
    /// takes every entry; otherwise as many rows as every column has, and at least half the
    /// rows, so the lanes are busy in all but the few rows of columns that lag behind.
    #[inline(always)]
    fn drain(&mut self, all: bool, mut entry: impl FnMut(&Entries)) {
        let lens: [f32x8; CHAINS] = core::array::from_fn(|c| f32x8::new(self.len[c].map(|l| l as f32)));
        let longest = self.len.iter().flatten().copied().max().unwrap_or(0);
        let shortest = self.len.iter().flatten().copied().min().unwrap_or(0);
        let rows = if all { longest } else { shortest.max(ROWS as u32 / 2).min(longest) };
        for (r, row) in self.rows.iter().take(rows as usize).enumerate() {
            let at = f32x8::splat(r as f32);
            entry(&Entries {
                has: lens.map(|len| len.simd_gt(at)),
                a: row.a.map(f32x8::new),
                b: row.b.map(wide::bytemuck::cast),
                c: row.c.map(wide::bytemuck::cast),
            });
        }
        for (c, lens) in self.len.iter_mut().enumerate() {
            for (lane, len) in lens.iter_mut().enumerate() {
                let left = len.saturating_sub(rows);
                for i in 0..left as usize {
                    let Some(&from) = self.rows.get(i + rows as usize) else { break };
                    if let Some(to) = self.rows.get_mut(i) {
                        to.a[c][lane] = from.a[c][lane];
                        to.b[c][lane] = from.b[c][lane];
                        to.c[c][lane] = from.c[c][lane];
                    }
                }
                *len = left;
            }
        }
    }
}

/// A column's run not stepped yet: entered with transmittance `t`, mode `gamma`, summed
/// `depth`.
#[derive(Clone, Copy, Debug)]
struct Chain {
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

    /// Lanes whose run, entered with `t` in mode `gamma`, is past the kink of both `gamma`
    /// and `next` (see [`crate::march::in_tail_of_both`]): a change of mode does not end it.
    #[inline(always)]
    fn in_tail_of_both(&self, next: f32x8) -> f32x8 {
        let kink = f32x8::splat(crate::march::TAIL_KINK);
        self.t.simd_le(self.gamma * kink) & self.t.simd_le(next * kink)
    }
}

/// Steps the runs of the lanes in `flush` (`depth > 0` there) of both chains in one call, so
/// that their dependency chains interleave ([`F32x8x2`]).
#[inline(always)]
fn step_chains(chains: &mut [Chain; CHAINS], flush: [f32x8; CHAINS]) {
    if !(flush[0].any() || flush[1].any()) {
        return;
    }
    let (zero, one) = (f32x8::splat(0.0), f32x8::splat(1.0));
    let [c0, c1] = chains;
    let pair = |a: f32x8, b: f32x8| F32x8x2(F32x8(a), F32x8(b));
    let t = pair(c0.t, c1.t);
    let depth = pair(flush[0].select(c0.depth, zero), flush[1].select(c1.depth, zero));
    let gamma = pair(flush[0].select(c0.gamma, one), flush[1].select(c1.gamma, one));
    let F32x8x2(s0, s1) = step(t, depth, gamma);
    c0.t = flush[0].select(s0.0, c0.t);
    c1.t = flush[1].select(s1.0, c1.t);
}

/// The ray index of each lane as bits, for an end-of-ray entry.
fn ray_bits(rays: &[usize; LANES]) -> [f32; LANES] {
    rays.map(|r| f32::from_bits(u32::try_from(r).unwrap_or(u32::MAX)))
}

/// NaN for the rays of the lanes in `invalid` (segments that never traversed).
fn write_invalid(out: &mut [f32], rays: &[usize; LANES], invalid: u32) {
    for lane in lanes_of(invalid) {
        if let Some(o) = out.get_mut(rays[lane]) {
            *o = f32::NAN;
        }
    }
}

/// The word `b` of a [`VoxelRunsX8`] entry that ends a ray (no brick has this index).
const END_BRICK: u32 = u32::MAX;

/// Transmittance by runs of equal `gamma` for grids whose `gamma` varies, with the payload read
/// in the step phase. Entries: an occupied voxel (`a` its length `ds`, `b` its brick, `c` its
/// place in the brick: `z | half << 3 | below << 4`, see [`VoxelAt`]) or the end of a ray (`a`
/// the ray's index as bits, `b` [`END_BRICK`]).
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
}

impl<'o, 'g, S: Channel, G: Channel, const ROWS: usize> VoxelRunsX8<'o, 'g, S, G, ROWS> {
    pub fn new(view: View<'g, S, G>, out: &'o mut [f32]) -> Self {
        VoxelRunsX8 { view, chains: [Chain::START; CHAINS], columns: Columns::new(), out }
    }

    /// Inline: a call here would make the traversal loop spill its registers at every
    /// occupied voxel; only the step phase is out of line.
    #[inline(always)]
    fn push(&mut self, bits: u32, a: &[f32; LANES], b: &[u32; LANES], c: &[u32; LANES]) {
        if self.columns.push(bits, a, b, c) {
            self.step_columns(false);
        }
    }

    #[inline(never)]
    fn step_columns(&mut self, all: bool) {
        let (view, chains, out) = (&self.view, &mut self.chains, &mut *self.out);
        self.columns.drain(all, |e| {
            let mut voxel = [f32x8::splat(0.0); CHAINS];
            let mut change = voxel;
            let mut gamma = voxel;
            let mut sigma = voxel;
            let mut flush = voxel;
            let mut restart = voxel;
            let mut end = voxel;
            for (c, chain) in chains.iter().enumerate() {
                end[c] = e.has[c] & wide::bytemuck::cast::<i32x8, f32x8>(e.b[c].simd_eq(i32x8::splat(END_BRICK as i32)));
                voxel[c] = e.has[c] & !end[c];
                let place = e.c[c];
                let at = VoxelAt { brick: e.b[c], z: place & i32x8::splat(7), half: (place >> 3_u32) & i32x8::splat(1), below: place >> 4_u32 };
                let slot = slot_x8(view.bricks, &at, voxel[c]);
                (sigma[c], gamma[c]) = (view.sigma.at_x8(slot, voxel[c]), view.gamma.at_x8(slot, voxel[c]));
                change[c] = voxel[c] & gamma[c].simd_ne(chain.gamma);
                restart[c] = change[c] & !chain.in_tail_of_both(gamma[c]);
                flush[c] = (restart[c] | end[c]) & chain.depth.simd_gt(f32x8::splat(0.0));
            }
            step_chains(chains, flush);
            for (c, chain) in chains.iter_mut().enumerate() {
                chain.gamma = change[c].select(gamma[c], chain.gamma);
                let open = restart[c].select(f32x8::splat(0.0), chain.depth);
                chain.depth = voxel[c].select(sigma[c].mul_add(e.a[c], open), chain.depth);
                chain.end_rays(end[c].to_bitmask(), e.a[c], out);
            }
        });
    }
}

impl<S: Channel, G: Channel, const ROWS: usize> VisitX8 for VoxelRunsX8<'_, '_, S, G, ROWS> {
    #[inline(always)]
    fn visit<S2: Channel, G2: Channel>(&mut self, _v: &View<'_, S2, G2>, occ_bits: u32, at: &VoxelAt, _s: f32x8, ds: f32x8, _voxel: &[f32x8; 3]) -> u32 {
        let place = at.z | (at.half << 3_u32) | (at.below << 4_u32);
        self.push(occ_bits, &ds.to_array(), &wide::bytemuck::cast(at.brick), &wide::bytemuck::cast(place));
        0
    }
}

impl<S: Channel, G: Channel, const ROWS: usize> Refill for VoxelRunsX8<'_, '_, S, G, ROWS> {
    #[inline(never)]
    fn finish_lanes(&mut self, lanes: u32, rays: &[usize; LANES], invalid: u32) {
        write_invalid(self.out, rays, invalid);
        let lanes = lanes & !invalid;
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
    fn reset(&mut self, _lanes: u32) {}
}

/// The mode of a [`ColumnRunsX8`] entry that ends a ray (its depth slot holds the ray's index).
const END_OF_RAY: f32 = -1.0;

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
        ColumnRunsX8 { chains: [Chain::START; CHAINS], columns: Columns::new(), seg_gamma: f32x8::ONE, seg_depth: f32x8::ZERO, out }
    }

    /// Writes the open runs of the lanes in `bits`. Out of line: the traversal loop keeps only
    /// the mode test inline.
    #[inline(never)]
    fn push(&mut self, bits: u32, depth: f32x8, gamma: f32x8) {
        if self.columns.push(bits, &depth.to_array(), &wide::bytemuck::cast(gamma), &[0; LANES]) {
            self.step_columns(false);
        }
    }

    fn step_columns(&mut self, all: bool) {
        let (chains, out) = (&mut self.chains, &mut *self.out);
        self.columns.drain(all, |e| {
            let mut restart = [f32x8::splat(0.0); CHAINS];
            let mut flush = restart;
            let mut gamma = restart;
            for (c, chain) in chains.iter().enumerate() {
                gamma[c] = wide::bytemuck::cast(e.b[c]);
                // END_OF_RAY is negative: never in the tail, so the run is stepped.
                restart[c] = e.has[c] & !chain.in_tail_of_both(gamma[c]);
                flush[c] = restart[c] & chain.depth.simd_gt(f32x8::splat(0.0));
            }
            step_chains(chains, flush);
            for (c, chain) in chains.iter_mut().enumerate() {
                let (has, d, g) = (e.has[c], e.a[c], gamma[c]);
                chain.gamma = has.select(g, chain.gamma);
                chain.depth = has.select(restart[c].select(d, chain.depth + d), chain.depth);
                chain.end_rays((has & g.simd_eq(f32x8::splat(END_OF_RAY))).to_bitmask(), d, out);
            }
        });
    }
}

impl<const ROWS: usize> AccumulateX8 for ColumnRunsX8<'_, ROWS> {
    #[inline(always)]
    fn pieces(&mut self, occ: f32x8, sigma: f32x8, gamma: f32x8, _s: f32x8, ds: f32x8, _voxel: &[f32x8; 3]) -> u32 {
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
        write_invalid(self.out, rays, invalid);
        let lanes = lanes & !invalid;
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
    fn reset(&mut self, lanes: u32) {
        let m = mask_from_bits(lanes);
        // The run state is reset by the end-of-ray entry; only the open run is fresh here.
        self.seg_gamma = m.select(f32x8::splat(1.0), self.seg_gamma);
        self.seg_depth = m.select(f32x8::splat(0.0), self.seg_depth);
    }
}
