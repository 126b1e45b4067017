//! Single-ray traversal of a [`SparseGrid`](nonexp_grid::SparseGrid): the scalar reference path,
//! and the layer the packet marchers ([`crate::packet`]) share with it.
//!
//! A segment is walked in *index space* (voxel `(i, j, k)` is the unit cube at `(i, j, k)`),
//! parameterised by world distance `s` from its start, so a piece's world length is a difference
//! of two `s` values and `sigma_t * ds` needs no further scaling. The segment is first cut to
//! the grid's box in `f64` (`near_part`), so that index coordinates stay of the size of `n`
//! whatever the endpoints; `setup` then clips that part to the box exactly, once. Then either
//! the exact DDA (`dda`) walks the voxels it crosses, or the fixed-step marcher (`march`)
//! samples it trilinearly; both feed pieces of constant extinction to an accumulator.
//!
//! One concept per module, each using only those listed before it:
//!
//! - `lane`: the float operations shared by `f32` and [`F32x8`](crate::lanes::F32x8).
//! - `setup`: a segment's part near the grid, in index space, clipped to the box.
//! - `channels`: the per-voxel channel decoders (`f32`, constants, 8- and 16-bit codes, halves).
//! - `extinction`: `sigma_t`, or `sigma_t` scaled by the SGGX projected area along the ray.
//! - `view`: the grid with its channel representation fixed at compile time, and the dispatch.
//! - `accumulate`: what the traversal feeds.
//! - `split`: the two parts of a split voxel along a ray.
//! - `dda`: the exact voxel DDA.
//! - `fixed_step`: trilinear interpolation and the fixed-step march.
//! - `crossings`, `samples`: the public faces of the DDA and the fixed-step march.

mod accumulate;
mod channels;
mod crossings;
mod dda;
mod extinction;
mod fixed_step;
mod lane;
mod samples;
mod setup;
mod split;
mod view;

pub use self::crossings::{crossings, for_each_crossing, Crossing, InvalidSegment};
pub use self::dda::step_bound;
pub use self::fixed_step::MAX_SAMPLES;
pub use self::samples::{samples, Sample, NO_SLOT};

pub(crate) use self::accumulate::Accumulate;
pub(crate) use self::channels::Channel;
pub(crate) use self::dda::dda;
pub(crate) use self::extinction::Extinction;
pub(crate) use self::fixed_step::{march, ModeMix, Stencil};
pub(crate) use self::lane::{per_axis, Lane};
pub(crate) use self::setup::{near_part, setup, setup_segment, RaySetup};
pub(crate) use self::view::{with_view, View, WithView, SPLIT_RECORD_BYTES};
