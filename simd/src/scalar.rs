//! The scalar reference marcher: one segment at a time over [`crate::traverse`], with the same
//! accumulation rules as the packets (runs of equal `gamma`, fused past the kink; Beer-Lambert
//! as one `exp` of the summed depth; free-flight events solved inside their voxel).

use nonexp_core::inverse::optical_depth;
use nonexp_core::sampling::sample_distance;
use nonexp_core::step::step;
use nonexp_core::Real;

use crate::counters::Counter;
use crate::flight::{beer_threshold, to_flight, valid_u, FreeFlight, THRESHOLD_SLACK};
use crate::options::{MarchOptions, Mode};
use crate::segment::Segment;
use crate::tail::in_tail_of_both;
use crate::traverse::{
    dda, march, setup_segment, with_view, Accumulate, Channel, Extinction, Lane, View, WithView,
};
use nonexp_grid::SparseGrid;

/// Transmittance by runs of equal `gamma` (the fused telescoping update), one ray; runs past
/// the kink continue across changes of `gamma` ([`in_tail_of_both`]).
struct Runs {
    t: f32,
    gamma: f32,
    depth: f32,
}

impl Runs {
    fn new() -> Self {
        Runs { t: 1.0, gamma: 1.0, depth: 0.0 }
    }
    #[inline(always)]
    fn flush(&mut self) {
        if self.depth > 0.0 {
            self.t = step(self.t, self.depth, self.gamma);
        }
    }
    /// Starts a run in mode `gamma` if it differs from the current one; returns true if it did.
    #[inline(always)]
    fn enter(&mut self, gamma: f32) -> bool {
        // IEEE equality: the only two bit patterns it merges, -0 and +0, are the same mode.
        if gamma != self.gamma {
            if in_tail_of_both(self.t, self.gamma, gamma) {
                // Only the exponential part is left in either mode: the run goes on.
                self.gamma = gamma;
                return false;
            }
            self.flush();
            self.gamma = gamma;
            self.depth = 0.0;
            return true;
        }
        false
    }
    fn finish(mut self) -> f32 {
        self.flush();
        self.t
    }
}

impl Accumulate for Runs {
    #[inline(always)]
    fn piece(&mut self, sigma: f32, gamma: f32, _s: f32, ds: f32, _voxel: [f32; 3]) -> bool {
        self.enter(gamma);
        self.depth = Lane::fma(sigma, ds, self.depth);
        false
    }
}

/// Exponential transmittance: sums optical depth.
struct Beer {
    depth: f32,
}

impl Accumulate for Beer {
    #[inline(always)]
    fn piece(&mut self, sigma: f32, _gamma: f32, _s: f32, ds: f32, _voxel: [f32; 3]) -> bool {
        self.depth = Lane::fma(sigma, ds, self.depth);
        false
    }
}

/// Free-flight sampling by runs (see `crate::packet` for the lanes version).
struct SampleRuns {
    runs: Runs,
    u: f32,
    threshold: f32,
    hit: Option<(f32, [f32; 3])>,
}

impl Accumulate for SampleRuns {
    #[inline(always)]
    fn piece(&mut self, sigma: f32, gamma: f32, s: f32, ds: f32, voxel: [f32; 3]) -> bool {
        let r = &mut self.runs;
        if r.enter(gamma) {
            self.threshold = f32::NAN;
        }
        if self.threshold.is_nan() {
            self.threshold = optical_depth(self.u, r.gamma) - optical_depth(r.t, r.gamma);
        }
        let after = Lane::fma(sigma, ds, r.depth);
        if after >= self.threshold - self.threshold.abs() * THRESHOLD_SLACK {
            let t_entry = step(r.t, r.depth, r.gamma);
            if let Some(d) = sample_distance(t_entry, self.u, sigma, r.gamma, f32::INFINITY) {
                if d <= ds {
                    self.hit = Some((s + d, voxel));
                    return true;
                }
            }
        }
        r.depth = after;
        false
    }
}

/// Free-flight sampling in exponential mode.
struct SampleBeer {
    depth: f32,
    threshold: f32,
    hit: Option<(f32, [f32; 3])>,
}

impl Accumulate for SampleBeer {
    #[inline(always)]
    fn piece(&mut self, sigma: f32, _gamma: f32, s: f32, ds: f32, voxel: [f32; 3]) -> bool {
        let after = Lane::fma(sigma, ds, self.depth);
        if after >= self.threshold {
            let d = ((self.threshold - self.depth) / sigma).max(0.0).min(ds);
            self.hit = Some((s + d, voxel));
            return true;
        }
        self.depth = after;
        false
    }
}

/// Runs a scalar accumulator over the traversal `options` selects; the offset of the part
/// marched (`RaySetup::offset`), or `None` if the options are invalid for this segment (NaN
/// result).
#[inline(always)]
fn drive<S: Extinction, G: Channel, A: Accumulate, C: Counter>(
    v: &View<'_, S, G>,
    seg: &Segment,
    options: &MarchOptions,
    skip: bool,
    acc: &mut A,
    counter: &mut C,
) -> Option<f32> {
    let g = v.grid;
    let n = v.n as f32;
    match options.mode {
        Mode::Exact => {
            let r = setup_segment(g, seg, 0.0, n);
            if r.invalid {
                return None;
            }
            dda(v, &r, acc, counter);
            Some(r.offset)
        }
        Mode::FixedStep(step) => {
            let r = setup_segment(g, seg, -0.5, n + 0.5);
            if r.invalid {
                return None;
            }
            march(v, &r, step * g.voxel_size(), skip, acc, counter).then_some(r.offset)
        }
    }
}

struct ScalarT<'a, C> {
    seg: &'a Segment,
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for ScalarT<'_, C> {
    type Out = f32;
    #[inline(always)]
    fn run<S: Extinction, G: Channel>(self, v: View<'_, S, G>) -> f32 {
        if self.options.exponential {
            let mut acc = Beer { depth: 0.0 };
            if drive(&v, self.seg, self.options, self.options.skip_empty, &mut acc, self.counter)
                .is_none()
            {
                return f32::NAN;
            }
            Real::exp(-acc.depth)
        } else {
            let mut acc = Runs::new();
            if drive(&v, self.seg, self.options, self.options.skip_empty, &mut acc, self.counter)
                .is_none()
            {
                return f32::NAN;
            }
            acc.finish()
        }
    }
}

struct ScalarSample<'a, C> {
    seg: &'a Segment,
    u: f32,
    options: &'a MarchOptions,
    counter: &'a mut C,
}

impl<C: Counter> WithView for ScalarSample<'_, C> {
    type Out = Option<FreeFlight>;
    #[inline(always)]
    fn run<S: Extinction, G: Channel>(self, v: View<'_, S, G>) -> Option<FreeFlight> {
        if !valid_u(self.u) {
            return None;
        }
        let (hit, offset) = if self.options.exponential {
            let mut acc = SampleBeer { depth: 0.0, threshold: beer_threshold(self.u), hit: None };
            let offset = drive(&v, self.seg, self.options, true, &mut acc, self.counter);
            (acc.hit, offset)
        } else {
            let mut acc =
                SampleRuns { runs: Runs::new(), u: self.u, threshold: f32::NAN, hit: None };
            let offset = drive(&v, self.seg, self.options, true, &mut acc, self.counter);
            (acc.hit, offset)
        };
        let offset = offset.unwrap_or(0.0);
        hit.map(|(d, voxel)| to_flight(d + offset, voxel))
    }
}

/// Transmittance along `seg`, one ray.
pub(crate) fn transmittance<C: Counter>(
    grid: &SparseGrid,
    seg: &Segment,
    options: &MarchOptions,
    counter: &mut C,
) -> f32 {
    with_view(grid, !options.exponential, ScalarT { seg, options, counter })
}

/// Free-flight sampling along `seg`, one ray.
pub(crate) fn sample<C: Counter>(
    grid: &SparseGrid,
    seg: &Segment,
    u: f32,
    options: &MarchOptions,
    counter: &mut C,
) -> Option<FreeFlight> {
    with_view(grid, !options.exponential, ScalarSample { seg, u, options, counter })
}
