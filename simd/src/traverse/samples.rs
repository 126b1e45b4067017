//! The public face of the fixed-step march: the samples of a segment with their trilinear
//! stencils, for a differentiable marcher.

use nonexp_grid::SparseGrid;

use super::accumulate::Accumulate;
use super::channels::Channel;
use super::crossings::InvalidSegment;
use super::extinction::Extinction;
use super::fixed_step::{march, Stencil};
use super::lane::per_axis;
use super::setup::setup_segment;
use super::view::{with_view, View, WithView};
use crate::counters::NoCounter;
use crate::segment::Segment;

/// One fixed-step sample of a segment with its trilinear stencil: the payload slots of the
/// eight corner voxels ([`NO_SLOT`] where empty or outside, weight 0) and their weights, in the
/// corner order of the forward marcher (x fastest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// World distance from the segment's start to the step's start.
    pub start: f32,
    /// World length of the step.
    pub length: f32,
    /// Payload slot of each corner voxel (of a split voxel, the part on the sample point's side
    /// of its plane), [`NO_SLOT`] where the corner is empty, outside the grid or weighs 0.
    pub slots: [u32; 8],
    /// Trilinear weight of each corner at the step's midpoint, 0 where the slot is
    /// [`NO_SLOT`]: the weights sum to 1 less the share of those corners.
    pub weights: [f32; 8],
}

/// Slot of an empty corner in a [`Sample`].
pub const NO_SLOT: u32 = u32::MAX;

/// The fixed-step samples (steps of `step` voxel lengths, as
/// [`Mode::FixedStep`](crate::options::Mode::FixedStep) marches them) that touch an occupied
/// voxel, in order along the segment, with their trilinear stencils, appended to `out`: the
/// fixed-step counterpart of [`crossings`](crate::traverse::crossings), for a differentiable marcher. With the grid's own
/// values the stencils give back the forward marcher's `sigma_t` and `gamma`.
///
/// # Errors
/// [`InvalidSegment`] for non-finite endpoints, a step that is not positive, or one that would
/// need more than [`MAX_SAMPLES`](crate::traverse::MAX_SAMPLES) samples.
pub fn samples(
    grid: &SparseGrid,
    seg: &Segment,
    step: f32,
    out: &mut Vec<Sample>,
) -> Result<(), InvalidSegment> {
    struct Collect<'a, 'g> {
        grid: &'g SparseGrid,
        offset: f32,
        out: &'a mut Vec<Sample>,
    }
    impl Accumulate for Collect<'_, '_> {
        const POINTS: bool = true;
        #[inline(always)]
        fn piece(&mut self, _sigma: f32, _gamma: f32, _s: f32, _ds: f32, _voxel: [f32; 3]) -> bool {
            false
        }
        #[inline(always)]
        fn point(&mut self, x: [f32; 3], start: f32, ds: f32) {
            let stencil = Stencil::at(x);
            let b = stencil.base.map(|c| c as i32);
            let n = self.grid.resolution() as i32;
            let start = start + self.offset;
            let mut sample = Sample { start, length: ds, slots: [NO_SLOT; 8], weights: [0.0; 8] };
            let mut any = false;
            for corner in 0..8usize {
                let (dx, dy, dz) = (corner & 1, corner >> 1 & 1, corner >> 2);
                let (i, j, k) = (b[0] + dx as i32, b[1] + dy as i32, b[2] + dz as i32);
                if i < 0 || j < 0 || k < 0 || i >= n || j >= n || k >= n {
                    continue;
                }
                if let Some(slot) = self.grid.slot(i as u32, j as u32, k as u32) {
                    let occupied = self.grid.occupied_voxels();
                    let lowest = [i as f32, j as f32, k as f32];
                    let u = per_axis(|ax| x[ax] - lowest[ax]);
                    let slot = self.grid.splits().part_at(slot, occupied, u);
                    let weight = stencil.weight(dx, dy, dz);
                    if weight > 0.0 {
                        sample.slots[corner] = slot;
                        sample.weights[corner] = weight;
                        any = true;
                    }
                }
            }
            if any {
                self.out.push(sample);
            }
        }
    }
    struct Visit<'a> {
        seg: &'a Segment,
        step: f32,
        out: &'a mut Vec<Sample>,
    }
    impl WithView for Visit<'_> {
        type Out = Result<(), InvalidSegment>;
        fn run<S: Extinction, G: Channel>(self, v: View<'_, S, G>) -> Self::Out {
            let r = setup_segment(v.grid, self.seg, -0.5, v.n as f32 + 0.5);
            if r.invalid {
                return Err(InvalidSegment);
            }
            let h = self.step * v.grid.voxel_size();
            let mut acc = Collect { grid: v.grid, offset: r.offset, out: self.out };
            if march(&v, &r, h, true, &mut acc, &mut NoCounter) {
                Ok(())
            } else {
                Err(InvalidSegment)
            }
        }
    }
    with_view(grid, false, Visit { seg, step, out })
}
