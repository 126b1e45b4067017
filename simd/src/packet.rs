//! Packets of eight segments, one per lane of [`F32x8`]: the same traversal as
//! [`traverse`](crate::traverse), lane by lane.
//!
//! Every lane has its own DDA state (cell corner, cell size, distance reached, cached brick),
//! so the rays of a packet need not be coherent: lanes step through different cells, switch
//! between brick and voxel level independently and finish at different times; finished and
//! padding lanes are masked off. The state lives in `f32x8` registers (cell corners as exact
//! integers in `f32`), so crossing, stepping, seeding and clipping run eight-wide with the same
//! operations, in the same order, as the scalar path: both visit the same voxels with bitwise
//! the same pieces. `wide` has no gather, so the brick table, masks and payload are read by a
//! small loop over the lanes that need them.
//!
//! Per-piece math is the core's generic code on [`F32x8`]:
//! [`step`](nonexp_core::step::step) for run flushes, [`optical_depth`] and
//! [`sample_distance`] for free-flight sampling. Runs of equal `gamma` are fused per lane: a
//! lane flushes (one inverse and one kernel) only when its own `gamma` changes, and the step is
//! evaluated once for all lanes that flush in that iteration; lanes that do not flush are given
//! `gamma = 1`, depth 0 so that they never pull in the general branch.

use nonexp_core::inverse::optical_depth;
use nonexp_core::sampling::sample_distance;
use nonexp_core::step::step;
use nonexp_core::Real;
use wide::{f32x8, i32x8};

use crate::counters::{Counter, NoCounter};
use crate::grid::{Brick, SparseGrid};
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
fn lanes_of(bits: u32) -> impl Iterator<Item = usize> {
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

/// Exact DDA on eight lanes (see the module docs and [`crate::traverse`]).
#[inline(always)]
pub(crate) fn dda_x8<S: Channel, G: Channel, A: AccumulateX8, C: Counter>(
    v: &View<'_, S, G>,
    r: &RaySetup<F32x8>,
    live: u32,
    acc: &mut A,
    counter: &mut C,
) {
    let mut alive_bits = r.hit.to_bitmask() & live;
    if alive_bits == 0 {
        return;
    }
    let (zero, one, eight) = (f32x8::splat(0.0), f32x8::splat(1.0), f32x8::splat(8.0));
    let eighth = f32x8::splat(0.125);
    let nf = v.n as f32;
    let n_max = f32x8::splat(nf - 1.0);
    let nfx = f32x8::splat(nf);
    let (a, dn, ac, ic, posf, sgn) = (r.a.map(|x| x.0), r.dn.map(|x| x.0), r.ac.map(|x| x.0), r.ic.map(|x| x.0), r.posf.map(|x| x.0), r.sgn.map(|x| x.0));
    let s_end = r.s1.0;
    let mut s = r.s0.0;
    let seed = |s: f32x8, ax: usize, lo: f32x8, hi: f32x8| -> f32x8 { s.mul_add(dn[ax], a[ax]).floor().max(lo).min(hi) };
    let mut ijk = [0, 1, 2].map(|ax| seed(s, ax, zero, n_max));
    // The brick each lane is in; [`NO_BRICK`] (all mask bits clear) for empty bricks, so the
    // mask-bit test below needs no branch and no lane mask: lanes at brick level read zeros.
    let mut bricks: [&Brick; LANES] = [&NO_BRICK; LANES];
    let mut occupied_bits = 0u32;
    {
        let bc = ijk.map(|c| (c * eighth).floor().round_int().to_array());
        for lane in lanes_of(alive_bits) {
            let brick = v.brick(v.brick_id(bc[0][lane] as u32, bc[1][lane] as u32, bc[2][lane] as u32));
            occupied_bits |= u32::from(brick.is_some()) << lane;
            bricks[lane] = brick.unwrap_or(&NO_BRICK);
        }
    }
    let occ0 = mask_from_bits(occupied_bits);
    let mut dim = occ0.select(one, eight);
    ijk = ijk.map(|c| occ0.select(c, (c * eighth).floor() * eight));
    for _ in 0..step_bound(v.n) {
        let next = [0, 1, 2].map(|ax| (posf[ax].mul_add(dim, ijk[ax]) - ac[ax]) * ic[ax]);
        let s_exit = next[0].min(next[1]).min(next[2]).min(s_end);
        let s_new = s.max(s_exit);
        let voxel_level = dim.simd_eq(one).to_bitmask() & alive_bits;
        counter.voxel_steps(voxel_level);
        counter.brick_steps(alive_bits & !voxel_level);
        if voxel_level != 0 {
            // Mask bit first (all eight lanes, branch-free: occupancy is unpredictable), then
            // payload for the occupied lanes only.
            let local = ijk.map(|c| c - (c * eighth).floor() * eight);
            let bit = local[1].mul_add(eight, local[0]).round_int().to_array();
            let word = local[2].round_int().to_array();
            let mut occ_bits = 0u32;
            for lane in 0..LANES {
                let w = bricks[lane].mask[word[lane] as usize & 7];
                occ_bits |= ((w >> (bit[lane] as u32 & 63)) as u32 & 1) << lane;
            }
            occ_bits &= alive_bits;
            if occ_bits != 0 {
                let (mut sig, mut gam) = ([0.0f32; LANES], [1.0f32; LANES]);
                for lane in lanes_of(occ_bits) {
                    let brick = bricks[lane];
                    let wi = word[lane] as usize & 7;
                    let b = bit[lane] as u32 & 63;
                    let below = (brick.mask[wi] & ((1u64 << b) - 1)).count_ones();
                    let slot = brick.first + u32::from(brick.prefix[wi]) + below;
                    sig[lane] = v.sigma.at(slot);
                    gam[lane] = v.gamma.at(slot);
                }
                counter.payload(occ_bits, View::<S, G>::BYTES);
                let stop = acc.pieces(mask_from_bits(occ_bits), f32x8::new(sig), f32x8::new(gam), s, s_new - s, &ijk);
                alive_bits &= !stop;
            }
        }
        s = s_new;
        alive_bits &= s_exit.simd_lt(s_end).to_bitmask();
        if alive_bits == 0 {
            return;
        }
        // Step to the nearest crossing (ties: x, then y, then z). Only the stepped coordinate
        // changes, so only it can leave the grid or the brick.
        let x_min = next[0].simd_le(next[1]) & next[0].simd_le(next[2]);
        let y_min = !x_min & next[1].simd_le(next[2]);
        let old = x_min.select(ijk[0], y_min.select(ijk[1], ijk[2]));
        let dir = x_min.select(sgn[0], y_min.select(sgn[1], sgn[2]));
        let new = dir.mul_add(dim, old);
        ijk[0] = x_min.select(new, ijk[0]);
        ijk[1] = (!x_min & y_min).select(new, ijk[1]);
        ijk[2] = (x_min | y_min).select(ijk[2], new);
        let outside = new.simd_lt(zero) | new.simd_ge(nfx);
        alive_bits &= !outside.to_bitmask();
        let crossed = dim.simd_eq(eight) | (new * eighth).floor().simd_ne((old * eighth).floor());
        let enter = crossed.to_bitmask() & alive_bits;
        if enter != 0 {
            let bc = ijk.map(|c| (c * eighth).floor());
            let bci = bc.map(|c| c.round_int().to_array());
            let mut empty_bits = 0u32;
            for lane in lanes_of(enter) {
                let brick = v.brick(v.brick_id(bci[0][lane] as u32, bci[1][lane] as u32, bci[2][lane] as u32));
                empty_bits |= u32::from(brick.is_none()) << lane;
                bricks[lane] = brick.unwrap_or(&NO_BRICK);
            }
            let empty = mask_from_bits(empty_bits);
            let reseed = mask_from_bits(enter & !empty_bits) & dim.simd_eq(eight);
            for ax in 0..3 {
                let lo = bc[ax] * eight;
                let hi = (lo + f32x8::splat(7.0)).min(n_max);
                let fresh = seed(s, ax, lo, hi);
                ijk[ax] = empty.select(lo, reseed.select(fresh, ijk[ax]));
            }
            dim = empty.select(eight, reseed.select(one, dim));
        }
    }
}

/// The brick of lanes in empty space: no mask bits set.
static NO_BRICK: Brick = Brick { mask: [0; 8], first: 0, prefix: [0; 8] };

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
    if !(h > 0.0) {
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
    /// The transmittance at the end of every lane's current run.
    pub fn finish(mut self) -> f32x8 {
        let flush = self.depth.simd_gt(f32x8::splat(0.0));
        if flush.any() {
            self.flush(flush);
        }
        self.t
    }
}

impl AccumulateX8 for RunsX8 {
    #[inline(always)]
    fn pieces(&mut self, occ: f32x8, sigma: f32x8, gamma: f32x8, _s: f32x8, ds: f32x8, _voxel: &[f32x8; 3]) -> u32 {
        let change = occ & gamma.simd_ne(self.gamma);
        let flush = change & self.depth.simd_gt(f32x8::splat(0.0));
        if flush.any() {
            self.flush(flush);
        }
        self.gamma = change.select(gamma, self.gamma);
        self.depth = change.select(f32x8::splat(0.0), self.depth);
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
            let mut acc = RunsX8::new();
            let bad = drive_x8(&v, &segs, live, self.options, &mut acc, self.counter);
            (acc.finish(), bad)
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
