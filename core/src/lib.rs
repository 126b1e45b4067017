#![doc = include_str!("../README.md")]
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

pub mod adjoint;
pub mod inverse;
mod inverse_guess;
pub mod kernel;
pub mod lambert_w;
mod rational;
pub mod real;
pub mod reference;
pub mod rng;
pub mod sampling;
pub mod step;

pub use real::{Precision, Real};
