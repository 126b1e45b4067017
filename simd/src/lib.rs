//! SIMD evaluation of the nonexp model.
//!
//! `nonexp-core` writes every formula once, generically over its [`Real`](nonexp_core::Real)
//! and [`Precision`](nonexp_core::Precision) traits, with branches as masks and selects. This
//! crate supplies the eight-lane type those formulas run on, [`lanes::F32x8`] over
//! [`wide::f32x8`], so that the kernel, its inverse, the telescoping step and Lambert W evaluate
//! eight inputs per call with the same code as the scalar API (see [`lanes`] for the accuracy
//! relative to the scalar paths).
//!
//! Later this crate will also hold the parts of a renderer that need lanes: a sparse voxel grid
//! and a marcher that steps a packet of eight rays through it, one ray per lane.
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

pub mod atomic_file;
pub mod dense;
pub mod format;
pub mod counters;
mod deferred;
mod gather;
pub mod grid;
pub mod lanes;
pub mod march;
mod math;
pub mod packet;
pub mod pair;
pub mod scenes;
pub mod sggx;
pub mod traverse;

pub use lanes::{F32x8, M32x8};
