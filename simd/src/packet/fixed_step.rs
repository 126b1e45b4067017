//! Fixed-step trilinear marching on eight lanes.

use wide::f32x8;

use super::dda::{lanes_of, mask_from_bits, AccumulateX8};
use crate::counters::Counter;
use crate::lanes::{F32x8, LANES};
use crate::traverse::{
    per_axis, Channel, Extinction, ModeMix, RaySetup, Stencil, View, MAX_SAMPLES,
};

/// Trilinear `(sigma_t, gamma)` along rays of index-space rate `dn` for the lanes in `lanes` (same corner order and rounding as
/// the scalar [`trilinear`](crate::traverse::fixed_step::trilinear)), and the occupied corners read per lane.
#[inline(always)]
pub(crate) fn trilinear_x8<S: Extinction, G: Channel>(
    v: &View<'_, S, G>,
    x: &[f32x8; 3],
    dn: &[f32x8; 3],
    lanes: u32,
) -> (f32x8, f32x8, [u32; LANES]) {
    let stencil = Stencil::at(x.map(F32x8));
    let dn = dn.map(|d| d.to_array());
    let xs = x.map(|c| c.to_array());
    let bi = stencil.base.map(|c| c.0.round_int().to_array());
    let mut mix = ModeMix::<F32x8>::new();
    let mut reads = [0u32; LANES];
    for dz in 0..2usize {
        for dy in 0..2usize {
            for dx in 0..2usize {
                let (mut s, mut g) = ([0.0f32; LANES], [0.0f32; LANES]);
                for lane in lanes_of(lanes) {
                    if let Some((sv, gv)) = v.voxel(
                        bi[0][lane] + dx as i32,
                        bi[1][lane] + dy as i32,
                        bi[2][lane] + dz as i32,
                        [dn[0][lane], dn[1][lane], dn[2][lane]],
                        [xs[0][lane], xs[1][lane], xs[2][lane]],
                    ) {
                        s[lane] = sv;
                        g[lane] = gv;
                        reads[lane] += 1;
                    }
                }
                mix.add(stencil.weight(dx, dy, dz) * F32x8(f32x8::new(s)), F32x8(f32x8::new(g)));
            }
        }
    }
    (mix.sigma.0, mix.gamma().0, reads)
}

/// Fixed-step marching on eight lanes (see [`crate::traverse`]'s `march`). Lanes whose step
/// count exceeds [`MAX_SAMPLES`] are returned as bits (their result is NaN).
#[inline(always)]
pub(crate) fn march_x8<S: Extinction, G: Channel, A: AccumulateX8, C: Counter>(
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
    let (a, dn, ac, ic, posf) = (
        r.a.map(|x| x.0),
        r.dn.map(|x| x.0),
        r.ac.map(|x| x.0),
        r.ic.map(|x| x.0),
        r.posf.map(|x| x.0),
    );
    let (one, half, eighth, eight) =
        (f32x8::splat(1.0), f32x8::splat(0.5), f32x8::splat(0.125), f32x8::splat(8.0));
    let nbf = f32x8::splat(v.nb as f32);
    let n_max = f32x8::splat(v.n as f32 - 1.0);
    let mut k = f32x8::splat(0.0);
    let max_count = count
        .to_array()
        .iter()
        .zip(0..)
        .filter(|(_, l)| alive_bits >> l & 1 == 1)
        .map(|(c, _)| *c as u32)
        .max()
        .unwrap_or(0);
    for _ in 0..max_count.saturating_add(2) {
        let start = k.mul_add(hx, s0);
        alive_bits &= start.simd_lt(s1).to_bitmask();
        if alive_bits == 0 {
            break;
        }
        let end = (k + one).mul_add(hx, s0).min(s1);
        let mid = half * (start + end);
        let x = per_axis(|ax| mid.mul_add(dn[ax], a[ax]));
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
                let exit = per_axis(|ax| ((cell[ax] + posf[ax]) * eight - ac[ax]) * ic[ax]);
                let s_exit = exit[0].min(exit[1]).min(exit[2]);
                let first = ((s_exit - s0) / hx - half).ceil() - one;
                let jumped = (k + one).max(first.min(count));
                k = mask_from_bits(idle).select(jumped, k);
            }
        }
        if sample_bits != 0 {
            counter.voxel_steps(sample_bits);
            let (sigma, gamma, reads) = trilinear_x8(v, &x, &dn, sample_bits);
            for (lane, &r) in reads.iter().enumerate() {
                for _ in 0..r {
                    counter.payload(1 << lane, v.bytes() + v.split_index_bytes());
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
