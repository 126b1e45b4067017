//! The public face of the exact DDA: the occupied voxels a segment crosses.

use core::ops::ControlFlow;

use nonexp_grid::SparseGrid;

use super::accumulate::Accumulate;
use super::channels::Channel;
use super::dda::dda;
use super::extinction::Extinction;
use super::setup::setup_segment;
use super::view::{with_view, View, WithView};
use crate::counters::{Counter, NoCounter};
use crate::segment::Segment;

/// One occupied voxel a segment crosses, as the exact DDA walks it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// Index coordinates.
    pub voxel: [u32; 3],
    /// The voxel's payload slot in the grid's channels ([`ChannelData::at`](nonexp_grid::ChannelData::at)); for a split
    /// voxel, the slot of the part this crossing lies in (one crossing per part crossed).
    pub slot: u32,
    /// World distance from the segment's start to where it enters the voxel (clipped to the
    /// segment).
    pub entry: f32,
    /// World length inside the voxel: the difference of the two crossing distances as the DDA
    /// computes it (what the marchers multiply `sigma_t` by), not `exit - entry` rounded again.
    pub length: f32,
}

impl Crossing {
    /// World distance from the segment's start to where it leaves the voxel.
    #[must_use]
    pub fn exit(&self) -> f32 {
        self.entry + self.length
    }
}

/// The segment is invalid: an endpoint or its length is not finite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InvalidSegment;

impl core::fmt::Display for InvalidSegment {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("segment endpoint or length is not finite")
    }
}

impl std::error::Error for InvalidSegment {}

/// The public face of the exact DDA: every occupied voxel `seg` crosses, in order along it,
/// goes to `visit` until it returns [`ControlFlow::Break`]. Empty bricks are skipped whole and
/// empty voxels by their mask bit, without reading payload, exactly as the marchers do; the
/// lengths are theirs bit for bit, so a caller that steps its own payload through them (a
/// differentiable marcher, direction-dependent extinction, a renderer's own estimator) gets the
/// marchers' transmittance. Zero-length touches of a voxel are included.
///
/// ```
/// use core::ops::ControlFlow;
/// use nonexp_grid::SparseGrid;
/// use nonexp_simd::{traverse::for_each_crossing, Segment};
/// let grid = SparseGrid::from_dense(2, &[0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], None).unwrap();
/// let seg = Segment::new([0.0, 0.25, 0.25], [1.0, 0.25, 0.25]);
/// let mut seen = Vec::new();
/// for_each_crossing(&grid, &seg, |c| {
///     seen.push((c.voxel, c.entry, c.exit()));
///     ControlFlow::Continue(())
/// })
/// .unwrap();
/// assert_eq!(seen, vec![([1, 0, 0], 0.5, 1.0)]);
/// ```
///
/// # Errors
/// [`InvalidSegment`] for non-finite endpoints (nothing is visited).
pub fn for_each_crossing(
    grid: &SparseGrid,
    seg: &Segment,
    visit: impl FnMut(Crossing) -> ControlFlow<()>,
) -> Result<(), InvalidSegment> {
    walk_crossings(grid, seg, &mut NoCounter, visit)
}

/// Drops payload events and passes the steps on: the caller of [`walk_crossings`] reads the
/// payload itself, so it counts those bytes.
struct StepsOnly<'c, C>(&'c mut C);

impl<C: Counter> Counter for StepsOnly<'_, C> {
    #[inline(always)]
    fn voxel_steps(&mut self, lanes: u32) {
        self.0.voxel_steps(lanes);
    }
    #[inline(always)]
    fn brick_steps(&mut self, lanes: u32) {
        self.0.brick_steps(lanes);
    }
    #[inline(always)]
    fn payload(&mut self, _lanes: u32, _bytes: u32) {}
}

/// [`for_each_crossing`], reporting the DDA's voxel and brick steps to `counter` (not payload
/// bytes: what `visit` reads is for it to count).
pub(crate) fn walk_crossings<C: Counter>(
    grid: &SparseGrid,
    seg: &Segment,
    counter: &mut C,
    visit: impl FnMut(Crossing) -> ControlFlow<()>,
) -> Result<(), InvalidSegment> {
    struct Visit<'a, 'c, F, C> {
        seg: &'a Segment,
        counter: StepsOnly<'c, C>,
        visit: F,
    }
    struct Pieces<'a, 'g, F> {
        grid: &'g SparseGrid,
        offset: f32,
        visit: &'a mut F,
    }
    impl<F: FnMut(Crossing) -> ControlFlow<()>> Accumulate for Pieces<'_, '_, F> {
        #[inline(always)]
        fn piece(&mut self, _sigma: f32, _gamma: f32, s: f32, ds: f32, voxel: [f32; 3]) -> bool {
            let voxel = voxel.map(|c| c as u32);
            match self.grid.slot(voxel[0], voxel[1], voxel[2]) {
                Some(slot) => self.piece_in(slot, 0.0, 1.0, s, ds, voxel.map(|c| c as f32)),
                None => false,
            }
        }
        #[inline(always)]
        fn piece_in(
            &mut self,
            slot: u32,
            _sigma: f32,
            _gamma: f32,
            s: f32,
            ds: f32,
            voxel: [f32; 3],
        ) -> bool {
            let voxel = voxel.map(|c| c as u32);
            let entry = s + self.offset;
            (self.visit)(Crossing { voxel, slot, entry, length: ds }).is_break()
        }
    }
    impl<F: FnMut(Crossing) -> ControlFlow<()>, C: Counter> WithView for Visit<'_, '_, F, C> {
        type Out = Result<(), InvalidSegment>;
        fn run<S: Extinction, G: Channel>(mut self, v: View<'_, S, G>) -> Self::Out {
            let r = setup_segment(v.grid, self.seg, 0.0, v.n as f32);
            if r.invalid {
                return Err(InvalidSegment);
            }
            let mut pieces = Pieces { grid: v.grid, offset: r.offset, visit: &mut self.visit };
            dda(&v, &r, &mut pieces, &mut self.counter);
            Ok(())
        }
    }
    with_view(grid, false, Visit { seg, counter: StepsOnly(counter), visit })
}

/// The occupied voxels `seg` crosses ([`for_each_crossing`]), appended to `out`.
///
/// # Errors
/// [`InvalidSegment`] for non-finite endpoints (nothing is appended).
pub fn crossings(
    grid: &SparseGrid,
    seg: &Segment,
    out: &mut Vec<Crossing>,
) -> Result<(), InvalidSegment> {
    for_each_crossing(grid, seg, |c| {
        out.push(c);
        ControlFlow::Continue(())
    })
}
