//! The exact voxel DDA on eight lanes: per-lane state, brick and voxel lookups by gather.

use nonexp_grid::split::NOT_SPLIT;
use nonexp_grid::SparseGrid;
use wide::{f32x8, i32x8, u32x8};

use crate::counters::Counter;
use crate::gather::{self, BRICK_WORDS, FIRST_WORD, PREFIX_WORD};
use crate::lanes::{F32x8, LANES};
use crate::segment::Segment;
use crate::traverse::{
    near_part, per_axis, setup, step_bound, Channel, Extinction, RaySetup, View, SPLIT_RECORD_BYTES,
};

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
pub(crate) fn pad(segs: &[Segment]) -> ([Segment; LANES], u32) {
    let mut out = [Segment::default(); LANES];
    let mut live = 0u32;
    for (lane, (slot, seg)) in out.iter_mut().zip(segs).enumerate() {
        *slot = *seg;
        live |= 1 << lane;
    }
    (out, live)
}

/// Clips the [`near_part`]s of eight segments to the box `[lo, hi)^3` (index units).
#[inline(always)]
pub(crate) fn setup_x8(
    grid: &SparseGrid,
    segs: &[Segment; LANES],
    lo: f32,
    hi: f32,
) -> RaySetup<F32x8> {
    // Loops, not `array::map`, which is not always inlined here.
    let mut coords = [[0.0f32; LANES]; 6];
    let mut offsets = [0.0f32; LANES];
    for (lane, seg) in segs.iter().enumerate() {
        let (near, offset) = near_part(grid, seg);
        for (c, x) in near.to_array().into_iter().enumerate() {
            coords[c][lane] = x;
        }
        offsets[lane] = offset;
    }
    let col = |c: usize| F32x8::from_array(coords[c]);
    let p0 = [col(0), col(1), col(2)];
    let p1 = [col(3), col(4), col(5)];
    let (lo, hi) = (F32x8::splat_f32(lo), F32x8::splat_f32(hi));
    let mut r = setup(grid.origin(), grid.voxel_size(), p0, p1, lo, hi);
    r.offset = F32x8::from_array(offsets);
    r
}

/// What the packet traversal feeds: pieces for the lanes in `occ`.
pub(crate) trait AccumulateX8 {
    /// Pieces `[s, s + ds]` of constant `sigma_t > 0` and `gamma` for the lanes set in `occ`
    /// (a mask). Returns the lanes that want to stop, as bits.
    fn pieces(
        &mut self,
        occ: f32x8,
        sigma: f32x8,
        gamma: f32x8,
        s: f32x8,
        ds: f32x8,
        voxel: &[f32x8; 3],
    ) -> u32;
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
pub(crate) fn slot_x8(bricks: &[nonexp_grid::Brick], at: &VoxelAt, occ: f32x8) -> i32x8 {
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
    let prefix = wide::bytemuck::cast::<u32x8, i32x8>(
        (wide::bytemuck::cast::<i32x8, u32x8>(pair) >> odd) & u32x8::splat(0xffff),
    );
    first + prefix + below
}

/// What one DDA iteration crossed, per lane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stretch<'a> {
    /// World distance from the segment's start to where the cell is entered.
    pub s: f32x8,
    /// World length inside the cell.
    pub ds: f32x8,
    /// The cell's index coordinates.
    pub voxel: &'a [f32x8; 3],
    /// The ray's index units per world unit: direction-dependent extinction reads it.
    pub dn: &'a [f32x8; 3],
    /// The ray's index-space start: where a split voxel's plane cuts the piece.
    pub a: &'a [f32x8; 3],
}

/// What the exact DDA feeds: the occupied voxels of the lanes in `occ_bits`, crossed over
/// `[s, s + ds]`. Accumulators of pieces ([`AccumulateX8`]) get the voxels' payload read here
/// and now; an accumulator can instead take the addresses and read the payload later, eight
/// entries at a time (`deferred::VoxelRunsX8`).
pub(crate) trait VisitX8 {
    /// Returns the lanes that want to stop, as bits.
    fn visit<S: Extinction, G: Channel>(
        &mut self,
        v: &View<'_, S, G>,
        occ_bits: u32,
        at: &VoxelAt,
        crossed: &Stretch<'_>,
    ) -> u32;
}

impl<A: AccumulateX8> VisitX8 for A {
    #[inline(always)]
    fn visit<S: Extinction, G: Channel>(
        &mut self,
        v: &View<'_, S, G>,
        occ_bits: u32,
        at: &VoxelAt,
        crossed: &Stretch<'_>,
    ) -> u32 {
        let occ = mask_from_bits(occ_bits);
        let split = !v.splits.is_empty();
        let slot = if View::<S, G>::PER_VOXEL || split {
            slot_x8(v.bricks, at, occ)
        } else {
            i32x8::splat(0)
        };
        if split && any_split(v, occ_bits, slot) {
            return split_pieces_x8(self, v, occ_bits, slot, crossed);
        }
        let sigma = v.sigma.extinction_x8(slot, occ, crossed.dn);
        let gamma = Channel::at_x8(v.gamma, slot, occ);
        self.pieces(occ, sigma, gamma, crossed.s, crossed.ds, crossed.voxel)
    }
}

/// Whether a lane of `occ_bits` is in a split voxel: most steps of a split grid are not, and
/// they take the packet's ordinary reads.
#[inline(always)]
fn any_split<S: Extinction, G: Channel>(v: &View<'_, S, G>, occ_bits: u32, slot: i32x8) -> bool {
    let slots: [u32; LANES] = wide::bytemuck::cast(slot);
    let index = v.splits.of_slot();
    lanes_of(occ_bits).any(|l| index.get(slots[l] as usize).is_some_and(|&s| s != NOT_SPLIT))
}

/// The pieces of the lanes in `occ_bits` through voxels with payload slots `slot`, cut where a
/// lane's voxel is split ([`nonexp_grid::split`]), as the scalar `split_pieces` cuts them (the
/// same formula, lane by lane): every lane's first piece in one call, then the second pieces of
/// the lanes whose ray crosses their voxel's plane, so each lane still sees its pieces in order.
#[inline(never)]
fn split_pieces_x8<A: AccumulateX8, S: Extinction, G: Channel>(
    acc: &mut A,
    v: &View<'_, S, G>,
    occ_bits: u32,
    slot: i32x8,
    crossed: &Stretch<'_>,
) -> u32 {
    let slots: [u32; LANES] = wide::bytemuck::cast(slot);
    let (s, ds) = (crossed.s.to_array(), crossed.ds.to_array());
    let (a, dn, voxel) = (
        crossed.a.map(|c| c.to_array()),
        crossed.dn.map(|c| c.to_array()),
        crossed.voxel.map(|c| c.to_array()),
    );
    let (mut first, mut second) = (slots, [0u32; LANES]);
    let (mut first_ds, mut second_s, mut second_ds) = (ds, [0.0f32; LANES], [0.0f32; LANES]);
    let mut cut_bits = 0u32;
    for lane in lanes_of(occ_bits) {
        let Some((plane, other)) = v.splits.of(slots[lane], v.occupied) else { continue };
        let side = |t: f32| {
            plane.side(core::array::from_fn(|ax| {
                crate::traverse::Lane::fma(t, dn[ax][lane], a[ax][lane]) - voxel[ax][lane]
            }))
        };
        let (from, to) = (s[lane], s[lane] + ds[lane]);
        let (f0, f1) = (side(from), side(to));
        let part = |f: f32| if f > 0.0 { other } else { slots[lane] };
        first[lane] = part(f0);
        if (f0 > 0.0) != (f1 > 0.0) {
            let cut = (from + (to - from) * (f0 / (f0 - f1))).max(from).min(to);
            first_ds[lane] = cut - from;
            second[lane] = part(f1);
            second_s[lane] = cut;
            second_ds[lane] = to - cut;
            cut_bits |= 1 << lane;
        }
    }
    let read = |slots: [u32; LANES], lanes: f32x8| {
        let slot: i32x8 = wide::bytemuck::cast(slots);
        (v.sigma.extinction_x8(slot, lanes, crossed.dn), Channel::at_x8(v.gamma, slot, lanes))
    };
    let occ = mask_from_bits(occ_bits);
    let (sigma, gamma) = read(first, occ);
    let mut stop = acc.pieces(occ, sigma, gamma, crossed.s, f32x8::new(first_ds), crossed.voxel);
    let rest = cut_bits & !stop;
    if rest != 0 {
        let lanes = mask_from_bits(rest);
        let (sigma, gamma) = read(second, lanes);
        let (s2, ds2) = (f32x8::new(second_s), f32x8::new(second_ds));
        stop |= acc.pieces(lanes, sigma, gamma, s2, ds2, crossed.voxel);
    }
    stop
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
    pub fn new<S: Extinction, G: Channel>(v: &View<'g, S, G>) -> Self {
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
    pub(crate) fn nearly_done(&self, n: u32, fraction: f32) -> bool {
        let planes =
            (self.s_end - self.s) * (self.dn[0].abs() + self.dn[1].abs() + self.dn[2].abs());
        let far = planes.simd_ge(f32x8::splat(fraction * n as f32)).to_bitmask() & self.alive;
        far == 0
    }

    /// Starts the rays of `r` in the lanes set in `lanes` (other lanes keep their state):
    /// seed the voxel at the clipped start, look up its brick, pick the cell size.
    #[inline(always)]
    pub fn start<S: Extinction, G: Channel>(
        &mut self,
        v: &View<'g, S, G>,
        r: &RaySetup<F32x8>,
        lanes: u32,
    ) {
        let m = mask_from_bits(lanes);
        let pick = |new: [F32x8; 3], old: [f32x8; 3]| per_axis(|ax| m.select(new[ax].0, old[ax]));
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
        let ijk = per_axis(|ax| self.seed(ax, zero, n_max));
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
    pub fn advance<S: Extinction, G: Channel, A: VisitX8, C: Counter>(
        &mut self,
        v: &View<'g, S, G>,
        acc: &mut A,
        counter: &mut C,
    ) {
        let (zero, one, eight) = (f32x8::splat(0.0), f32x8::splat(1.0), f32x8::splat(8.0));
        let eighth = f32x8::splat(0.125);
        let n_max = f32x8::splat(v.n as f32 - 1.0);
        let nfx = f32x8::splat(v.n as f32);
        let (ijk, dim) = (self.ijk, self.dim);
        let next = per_axis(|ax| (self.posf[ax].mul_add(dim, ijk[ax]) - self.ac[ax]) * self.ic[ax]);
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
            if occ_bits != 0 || !View::<S, G>::PER_VOXEL {
                let below = gather::popcount(
                    w & wide::bytemuck::cast::<u32x8, i32x8>(
                        (u32x8::splat(1) << b) - u32x8::splat(1),
                    ),
                );
                let at = VoxelAt { brick: self.brick, z, half, below };
                counter.payload(occ_bits, v.bytes() + v.split_index_bytes());
                if !v.splits.is_empty() {
                    // A split voxel reads its split record and its second part, as in `dda`.
                    let slots: [u32; LANES] =
                        wide::bytemuck::cast(slot_x8(v.bricks, &at, mask_from_bits(occ_bits)));
                    let split_bits = lanes_of(occ_bits)
                        .filter(|&l| v.splits.of(slots[l], v.occupied).is_some())
                        .fold(0u32, |b, l| b | 1 << l);
                    counter.payload(split_bits, v.bytes() + SPLIT_RECORD_BYTES);
                }
                let crossed = Stretch { s, ds: s_new - s, voxel: &ijk, dn: &self.dn, a: &self.a };
                let stop = acc.visit(v, occ_bits, &at, &crossed);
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
pub(crate) fn dda_x8<S: Extinction, G: Channel, A: VisitX8, C: Counter>(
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

/// The brick index of brick cell `bc` (brick coordinates in range, as exact integers) in the
/// lanes of `lanes`, -1 for empty bricks (and for table entries past the bricks, which the
/// scalar path also treats as empty) and for other lanes.
#[inline(always)]
pub(crate) fn brick_ids<S: Extinction, G: Channel>(
    v: &View<'_, S, G>,
    bc: &[f32x8; 3],
    lanes: f32x8,
) -> i32x8 {
    let nb = f32x8::splat(v.nb as f32);
    // Exact: brick-table indices are below 2^24.
    let index = bc[2].mul_add(nb, bc[1]).mul_add(nb, bc[0]).fast_round_int();
    let id = gather::u32s(v.table, index, lanes);
    let known = lanes
        & wide::bytemuck::cast::<i32x8, f32x8>(
            !id.simd_lt(i32x8::splat(0))
                & id.simd_lt(i32x8::splat(i32::try_from(v.bricks.len()).unwrap_or(i32::MAX))),
        );
    select_i32(known, id, i32x8::splat(-1))
}

/// Lanes whose brick index is not -1.
#[inline(always)]
pub(crate) fn has_brick(id: i32x8) -> f32x8 {
    wide::bytemuck::cast(!id.simd_lt(i32x8::splat(0)))
}

/// `mask ? a : b` on integer lanes.
#[inline(always)]
pub(crate) fn select_i32(mask: f32x8, a: i32x8, b: i32x8) -> i32x8 {
    mask.select(a, b)
}
