//! SIMD evaluation of the nonexp model.
//!
//! `nonexp-core` writes every formula once, generically over its [`Real`](nonexp_core::Real)
//! and [`Precision`](nonexp_core::Precision) traits, with branches as masks and selects. This
//! crate supplies the eight-lane type those formulas run on, [`lanes::F32x8`] over
//! [`wide::f32x8`], so that the kernel, its inverse, the telescoping step and Lambert W evaluate
//! eight inputs per call with the same code as the scalar API (see [`lanes`] for the accuracy
//! relative to the scalar paths).
//!
//! On those lanes it marches segments ([`Segment`]) through a [`nonexp_grid::SparseGrid`]: a
//! public traversal of the occupied voxels a segment crosses ([`traverse`]), the scalar and
//! 8-ray packet marchers for transmittance and free-flight sampling behind one API ([`march`]),
//! direction-dependent (SGGX) extinction ([`sggx`]), pinhole camera rays ([`camera`]) and
//! `rayon` across packets; brute-force `f64` marchers ([`reference`](mod@reference)) measure their error.
//!
//! ```
//! use nonexp_grid::SparseGrid;
//! use nonexp_simd::{march::{transmittance, MarchOptions}, Segment};
//! // A 2^3 grid filled with sigma_t = 4 in mode gamma = 0.5 (unit cube: voxels 1/2 wide).
//! let grid = SparseGrid::from_dense(2, &[4.0; 8], Some(&[0.5; 8])).unwrap();
//! let seg = Segment::new([-1.0, 0.25, 0.25], [2.0, 0.25, 0.25]); // length 1 inside
//! let t = transmittance(&grid, &seg, &MarchOptions::exact());
//! assert!((t - nonexp_core::kernel::transmittance(4.0_f32, 0.5)).abs() < 1e-6);
//! ```
//!
//! # Why a newtype
//!
//! The traits belong to `nonexp-core` and `f32x8` to `wide`, so the orphan rule forbids
//! `impl Real for wide::f32x8` here (and the core, being `no_std` and dependency-light, should not
//! depend on `wide`). [`lanes::F32x8`] is a `#[repr(transparent)]` wrapper with a public field:
//! converting to and from `wide::f32x8` or `[f32; 8]` is free, and the wrapper is where lane
//! semantics the core relies on (NaN handling of `min`/`max`, subnormal `ln`, accurate `exp_m1`
//! and `ln_1p`) are pinned down. The comparison mask gets its own type, [`lanes::M32x8`], so a
//! mask cannot be mixed up with a value.
//!
//! # Target features
//!
//! Without AVX, `wide::f32x8` is two 128-bit SSE halves; with `-C target-feature=+avx2,+fma`
//! it is one 256-bit register and `mul_add` is fused. Both configurations give results within the
//! same bounds. With AVX2 the packet marcher's table lookups are gather instructions (`gather`,
//! the crate's only `unsafe`: every index is checked against its slice first); without it they
//! are loops over the lanes, with the same results.
#![deny(unsafe_code)] // one exception: the gather instructions in `gather`
#![warn(missing_docs)]

pub mod camera;
pub mod counters;
mod flight;
mod gather;
pub mod lanes;
pub mod march;
mod math;
mod options;
pub mod packet;
pub mod pair;
pub mod reference;
mod scalar;
pub mod segment;
pub mod sggx;
mod tail;
pub mod traverse;

pub use lanes::{F32x8, M32x8};
pub use segment::Segment;
