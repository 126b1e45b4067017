//! Direction-dependent extinction: grids that carry an SGGX matrix per voxel (format version 2).
//!
//! A voxel that holds a piece of flat surface does not block all directions alike: a ray that
//! crosses the surface steeply and one that skims it over a long chord are blocked equally
//! often. The paper's appearance model (SGGX microflakes, Heitz et al. 2015) captures this with
//! a symmetric matrix `S` per voxel; the extinction along unit direction `w` is
//! `sigma_t * sqrt(w^T S w)`, the projected area of the microflakes. `nonexp voxelize` derives
//! `S = E[n n^T]` from the surface normals, and `nonexp fit` fits `sigma_t` and `gamma` with it.
//!
//! The marchers in [`crate::march`] send grids with SGGX channels here. Each segment has one
//! direction, so each voxel's extinction is a constant along it: the exact DDA's crossings
//! ([`crate::traverse::for_each_crossing`], with its step counts) or the fixed-step stencils
//! ([`crate::traverse::samples`]) with
//! scaled extinction, telescoped by the core's step, give the same estimator as for isotropic
//! grids. There is no packet path for these grids yet: packet entry points run this scalar path
//! per segment.
//!
//! Counters see what is read: the DDA's steps, and per occupied voxel 4 bytes for each channel
//! stored per voxel among `sigma_t`, `gamma` (not in exponential mode) and the six matrix
//! entries. A free flight reads nothing beyond the voxel (or step) where it stops.

use core::ops::ControlFlow;

use nonexp_core::sampling::sample_distance;
use nonexp_core::step::step;
use nonexp_core::Real;

use crate::counters::Counter;
use crate::flight::{to_flight, valid_u, FreeFlight};
use crate::options::{MarchOptions, Mode};
use crate::segment::Segment;
use crate::traverse::{near_part, samples, walk_crossings, ModeMix, NO_SLOT};
use nonexp_grid::{ChannelData, SparseGrid};

/// The six SGGX channels of a grid, `xx, yy, zz, xy, xz, yz` ([`SparseGrid::sggx`]).
pub(crate) type Channels<'g> = [&'g ChannelData; 6];

/// `sqrt(w^T S w)` for `S = [xx, yy, zz, xy, xz, yz]` and unit `w`: the factor a voxel's
/// extinction takes along `w` (0 for a negative quadratic form, which a valid `S` never has).
#[inline]
#[must_use]
pub fn projected_area(s: [f32; 6], w: [f32; 3]) -> f32 {
    let diagonal = s[0] * w[0] * w[0] + s[1] * w[1] * w[1] + s[2] * w[2] * w[2];
    let off = s[3] * w[0] * w[1] + s[4] * w[0] * w[2] + s[5] * w[1] * w[2];
    (diagonal + 2.0 * off).max(0.0).sqrt()
}

/// The matrix of payload slot `slot`.
#[inline]
fn matrix(channels: &Channels<'_>, slot: u32) -> [f32; 6] {
    channels.map(|c| c.at(slot))
}

/// One piece of constant extinction along a segment.
struct Piece {
    start: f32,
    length: f32,
    /// Extinction along the segment's direction (world units).
    sigma: f32,
    gamma: f32,
}

/// Payload bytes an occupied voxel's read costs: 4 per channel stored per voxel among
/// `sigma_t`, `gamma` (not read in exponential mode) and the six SGGX entries.
fn voxel_bytes(grid: &SparseGrid, channels: &Channels<'_>, exponential: bool) -> u32 {
    let stored = |c: &ChannelData| u32::from(matches!(c, ChannelData::PerVoxel(_)));
    let gamma = if exponential { 0 } else { stored(grid.gamma()) };
    4 * (stored(grid.sigma_t()) + gamma + channels.iter().map(|c| stored(c)).sum::<u32>())
}

/// Feeds the pieces of `seg` in order to `visit` until it breaks, counting what is read: the
/// DDA's steps and each occupied voxel's payload (exact mode), or each sample evaluated and
/// each occupied corner read (fixed steps). False if the segment or the step is invalid.
fn pieces<C: Counter>(
    grid: &SparseGrid,
    channels: &Channels<'_>,
    seg: &Segment,
    options: &MarchOptions,
    counter: &mut C,
    mut visit: impl FnMut(Piece) -> ControlFlow<()>,
) -> bool {
    if !seg.is_finite() {
        return false;
    }
    // The direction of the part near the grid: that of a far segment's endpoints can overflow.
    let Some(w) = near_part(grid, seg).0.direction() else {
        // Zero length: nothing to cross (an invalid fixed step is still reported).
        return match options.mode {
            Mode::FixedStep(h) => h > 0.0,
            Mode::Exact => true,
        };
    };
    let sigma_t = grid.sigma_t();
    let gamma = grid.gamma();
    let area = |slot: u32| projected_area(matrix(channels, slot), w);
    let bytes = voxel_bytes(grid, channels, options.exponential);
    match options.mode {
        Mode::Exact => {
            let mut reads = 0u32;
            let walked = walk_crossings(grid, seg, counter, |c| {
                reads += 1;
                visit(Piece {
                    start: c.entry,
                    length: c.length,
                    sigma: sigma_t.at(c.slot) * area(c.slot),
                    gamma: gamma.at(c.slot),
                })
            });
            for _ in 0..reads {
                counter.payload(1, bytes);
            }
            walked.is_ok()
        }
        Mode::FixedStep(h) => {
            let mut ss = Vec::new();
            if samples(grid, seg, h, &mut ss).is_err() {
                return false;
            }
            for s in &ss {
                counter.voxel_steps(1);
                let mut mix = ModeMix::<f32>::new();
                for (&slot, &weight) in s.slots.iter().zip(&s.weights) {
                    if slot != NO_SLOT {
                        counter.payload(1, bytes);
                        mix.add(weight * sigma_t.at(slot) * area(slot), gamma.at(slot));
                    }
                }
                if mix.sigma > 0.0 {
                    let piece = Piece {
                        start: s.start,
                        length: s.length,
                        sigma: mix.sigma,
                        gamma: mix.gamma(),
                    };
                    if visit(piece).is_break() {
                        break;
                    }
                }
            }
            true
        }
    }
}

/// Transmittance along `seg` through a grid with SGGX `channels` (what
/// [`crate::march::transmittance`] returns for such grids; same modes and invalid-input rules).
#[must_use]
pub(crate) fn transmittance<C: Counter>(
    grid: &SparseGrid,
    channels: Channels<'_>,
    seg: &Segment,
    options: &MarchOptions,
    counter: &mut C,
) -> f32 {
    let (mut depth, mut t) = (0.0f32, 1.0f32);
    let valid = pieces(grid, &channels, seg, options, counter, |p| {
        if options.exponential {
            depth += p.sigma * p.length;
        } else {
            t = step(t, p.sigma * p.length, p.gamma);
        }
        ControlFlow::Continue(())
    });
    match (valid, options.exponential) {
        (false, _) => f32::NAN,
        (true, true) => Real::exp(-depth),
        (true, false) => t,
    }
}

/// Free-flight sampling along `seg` through a grid with SGGX `channels` (what
/// [`crate::march::sample`] returns for such grids): the distance at which the transmittance
/// falls to `u`, solved analytically inside the piece where it happens. Nothing beyond that
/// piece is read.
#[must_use]
pub(crate) fn sample<C: Counter>(
    grid: &SparseGrid,
    channels: Channels<'_>,
    seg: &Segment,
    u: f32,
    options: &MarchOptions,
    counter: &mut C,
) -> Option<FreeFlight> {
    if !valid_u(u) {
        return None;
    }
    // Voxels are found on the part near the grid (`f32` coordinates of the grid's size), flight
    // distances measured from `seg.start`.
    let (near, offset) = near_part(grid, seg);
    let w = near.direction()?;
    let n = grid.resolution() as f32;
    let mut t = 1.0f32;
    let mut found = None;
    let valid = pieces(grid, &channels, &near, options, counter, |p| {
        let g = if options.exponential { 1.0 } else { p.gamma };
        let next = step(t, p.sigma * p.length, g);
        if next > u {
            t = next;
            return ControlFlow::Continue(());
        }
        let inside = sample_distance(t, u, p.sigma, g, p.length).unwrap_or(p.length);
        // The voxel of the piece: where its middle lies (clamped to the grid).
        let mid = p.start + 0.5 * p.length;
        let voxel: [f32; 3] = core::array::from_fn(|a| {
            ((near.start[a] + mid * w[a] - grid.origin()[a]) / grid.voxel_size())
                .floor()
                .clamp(0.0, n - 1.0)
        });
        found = Some(to_flight(p.start + inside + offset, voxel));
        ControlFlow::Break(())
    });
    if valid {
        found
    } else {
        None
    }
}
