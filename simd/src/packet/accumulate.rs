//! What the packet traversal feeds: transmittance and free-flight accumulators, eight lanes.

use nonexp_core::inverse::optical_depth;
use nonexp_core::sampling::sample_distance;
use nonexp_core::step::step;
use nonexp_core::Real;
use wide::f32x8;

use super::dda::{lanes_of, mask_from_bits, AccumulateX8};
use super::stream::Refill;
use crate::flight::THRESHOLD_SLACK;
use crate::lanes::{F32x8, LANES};
use crate::tail::in_tail_of_both_x8;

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
    fn pieces(
        &mut self,
        occ: f32x8,
        sigma: f32x8,
        gamma: f32x8,
        _s: f32x8,
        ds: f32x8,
        _voxel: &[f32x8; 3],
    ) -> u32 {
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
    pub(crate) beer: BeerX8,
    pub(crate) out: &'o mut [f32],
}

impl AccumulateX8 for BeerStreamX8<'_> {
    #[inline(always)]
    fn pieces(
        &mut self,
        occ: f32x8,
        sigma: f32x8,
        gamma: f32x8,
        s: f32x8,
        ds: f32x8,
        voxel: &[f32x8; 3],
    ) -> u32 {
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
    fn reset(&mut self, lanes: u32, _rays: &[usize; LANES], _dn: &[f32x8; 3]) {
        self.beer.depth = mask_from_bits(lanes).select(f32x8::splat(0.0), self.beer.depth);
    }
}

impl AccumulateX8 for BeerX8 {
    #[inline(always)]
    fn pieces(
        &mut self,
        occ: f32x8,
        sigma: f32x8,
        _gamma: f32x8,
        _s: f32x8,
        ds: f32x8,
        _voxel: &[f32x8; 3],
    ) -> u32 {
        self.depth = occ.select(sigma.mul_add(ds, self.depth), self.depth);
        0
    }
}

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
pub(crate) fn record(
    distance: &mut [f32; LANES],
    voxel: &mut [[f32; 3]; LANES],
    bits: u32,
    d: f32x8,
    vox: &[f32x8; 3],
) {
    let (d, vx, vy, vz) = (d.to_array(), vox[0].to_array(), vox[1].to_array(), vox[2].to_array());
    for lane in lanes_of(bits) {
        distance[lane] = d[lane];
        voxel[lane] = [vx[lane], vy[lane], vz[lane]];
    }
}

impl AccumulateX8 for SampleRunsX8 {
    #[inline(always)]
    fn pieces(
        &mut self,
        occ: f32x8,
        sigma: f32x8,
        gamma: f32x8,
        s: f32x8,
        ds: f32x8,
        voxel: &[f32x8; 3],
    ) -> u32 {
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
            let thr =
                (F32x8(optical_depth(F32x8(u), F32x8(g)).0) - optical_depth(F32x8(t), F32x8(g))).0;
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
        SampleBeerX8 {
            depth: f32x8::splat(0.0),
            threshold,
            distance: [f32::NAN; LANES],
            voxel: [[0.0; 3]; LANES],
            found: 0,
        }
    }
}

impl AccumulateX8 for SampleBeerX8 {
    #[inline(always)]
    fn pieces(
        &mut self,
        occ: f32x8,
        sigma: f32x8,
        _gamma: f32x8,
        s: f32x8,
        ds: f32x8,
        voxel: &[f32x8; 3],
    ) -> u32 {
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
