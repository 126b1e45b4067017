//! Fixed-step marching: trilinear samples at the midpoints of equal steps. Brick cells where
//! [`SparseGrid::interpolation_support`](nonexp_grid::SparseGrid::interpolation_support) says
//! every sample is zero are skipped; a skipped sample would have changed nothing, so skipping is
//! exact.

use super::accumulate::Accumulate;
use super::channels::Channel;
use super::extinction::Extinction;
use super::lane::{per_axis, Lane};
use super::setup::RaySetup;
use super::view::View;
use crate::counters::Counter;

/// Largest number of fixed-step samples per segment (the sample index stays exact in `f32`).
pub const MAX_SAMPLES: f32 = 16_777_216.0;

/// The trilinear stencil of an index-space point (voxel centres at `i + 1/2`): the lowest of
/// the eight corner voxels and the weights `[1 - f, f]` per axis. Every fixed-step path (scalar,
/// packet, SGGX, the differentiable samples) weights its corners through this, so they agree
/// bit for bit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stencil<L> {
    /// Index coordinates of corner `(0, 0, 0)` (exact integers).
    pub base: [L; 3],
    weights: [[L; 2]; 3],
}

impl<L: Lane> Stencil<L> {
    #[inline(always)]
    pub fn at(x: [L; 3]) -> Self {
        let one = L::splat(1.0);
        let u = x.map(|c| c - L::splat(0.5));
        let base = u.map(Lane::floor);
        let f = [u[0] - base[0], u[1] - base[1], u[2] - base[2]];
        Stencil { base, weights: [[one - f[0], f[0]], [one - f[1], f[1]], [one - f[2], f[2]]] }
    }

    /// The weight of corner `base + (dx, dy, dz)`, each 0 or 1.
    #[inline(always)]
    pub fn weight(&self, dx: usize, dy: usize, dz: usize) -> L {
        (self.weights[0][dx] * self.weights[1][dy]) * self.weights[2][dz]
    }
}

/// The interpolated mode of a stencil: the mean of the corners' `gamma` weighted by their
/// share of the interpolated `sigma_t`, so that an empty corner has no say and a field of one
/// mode keeps it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ModeMix<L> {
    /// The interpolated `sigma_t` so far.
    pub sigma: L,
    weighted: L,
}

impl<L: Lane> ModeMix<L> {
    #[inline(always)]
    pub fn new() -> Self {
        ModeMix { sigma: L::splat(0.0), weighted: L::splat(0.0) }
    }

    /// A corner with weighted extinction `ws` (weight times `sigma_t`) in mode `gamma`.
    #[inline(always)]
    pub fn add(&mut self, ws: L, gamma: L) {
        self.sigma = self.sigma + ws;
        self.weighted = ws.fma(gamma, self.weighted);
    }

    /// The mixed mode in `[0, 1]`; 1 where no corner has extinction.
    #[inline(always)]
    pub fn gamma(&self) -> L {
        let (zero, one) = (L::splat(0.0), L::splat(1.0));
        L::select(self.sigma.gt(zero), (self.weighted / self.sigma).max(zero).min(one), one)
    }
}

/// Trilinear `(sigma_t, gamma)` at index-space point `x` with voxel centres at `i + 1/2`;
/// `gamma` is the sigma-weighted mean of the corners (1 where `sigma_t` is 0). Also returns the
/// number of occupied corners read. Corner order and rounding are those of the packet path.
#[inline(always)]
pub(crate) fn trilinear<S: Extinction, G: Channel>(
    v: &View<'_, S, G>,
    x: [f32; 3],
    dn: [f32; 3],
) -> (f32, f32, u32) {
    let stencil = Stencil::at(x);
    let b = stencil.base.map(|c| c as i32);
    let (mut mix, mut reads) = (ModeMix::new(), 0u32);
    for dz in 0..2usize {
        for dy in 0..2usize {
            for dx in 0..2usize {
                if let Some((s, g)) =
                    v.voxel(b[0] + dx as i32, b[1] + dy as i32, b[2] + dz as i32, dn, x)
                {
                    mix.add(stencil.weight(dx, dy, dz) * s, g);
                    reads += 1;
                }
            }
        }
    }
    (mix.sigma, mix.gamma(), reads)
}

/// Fixed-step marching: midpoint samples of steps of `h` (world units) along the segment
/// clipped to `[-1/2, n + 1/2)^3`, the last step shortened to end at the end. `skip` jumps over
/// brick cells without interpolation support (bitwise the same result as not skipping).
/// Returns false if the step is invalid or would need more than [`MAX_SAMPLES`] samples.
#[inline(always)]
pub(crate) fn march<S: Extinction, G: Channel, A: Accumulate, C: Counter>(
    v: &View<'_, S, G>,
    r: &RaySetup<f32>,
    h: f32,
    skip: bool,
    acc: &mut A,
    counter: &mut C,
) -> bool {
    if !r.hit {
        return true;
    }
    let (s0, s1) = (r.s0, r.s1);
    let count = ((s1 - s0) / h).ceil();
    if !(h > 0.0 && count <= MAX_SAMPLES) {
        return false;
    }
    let nbf = v.nb as f32;
    let nf = v.n as f32;
    let mut k = 0.0f32;
    // At most `count` samples plus one for rounding of `count`; skips only shorten this.
    for _ in 0..(count as u32).saturating_add(2) {
        let start = k.fma(h, s0);
        // (No NaN here: s0, s1 and h are finite.)
        if start >= s1 {
            break;
        }
        let end = (k + 1.0).fma(h, s0).min(s1);
        let mid = 0.5 * (start + end);
        let x = per_axis(|ax| mid.fma(r.dn[ax], r.a[ax]));
        if skip {
            let cell = x.map(|c| (c * 0.125).floor().max(-1.0).min(nbf));
            if !v.grid.interpolation_support(cell[0] as i32, cell[1] as i32, cell[2] as i32) {
                counter.brick_steps(1);
                let exit = per_axis(|ax| ((cell[ax] + r.posf[ax]) * 8.0 - r.ac[ax]) * r.ic[ax]);
                let s_exit = exit[0].min(exit[1]).min(exit[2]);
                // The first sample at or after the cell exit is ceil(.. - 1/2); step back one
                // so that rounding can never skip a sample beyond it.
                let first = ((s_exit - s0) / h - 0.5).ceil() - 1.0;
                k = (k + 1.0).max(first.min(count));
                continue;
            }
        }
        counter.voxel_steps(1);
        if A::POINTS {
            acc.point(x, start, end - start);
            k += 1.0;
            continue;
        }
        let (sigma, gamma, reads) = trilinear(v, x, r.dn);
        for _ in 0..reads {
            counter.payload(1, v.bytes() + v.split_index_bytes());
        }
        if sigma > 0.0 {
            let voxel = x.map(|c| c.floor().max(0.0).min(nf - 1.0));
            if acc.piece(sigma, gamma, start, end - start, voxel) {
                return true;
            }
        }
        k += 1.0;
    }
    true
}
