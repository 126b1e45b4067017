#![doc = include_str!("../README.md")]
#![no_std]
#![forbid(unsafe_code)]

#[cfg(feature = "std")]
extern crate std;

pub mod real;
pub mod lambert_w;
pub mod kernel;
pub mod inverse;
pub mod step;
pub mod adjoint;
pub mod sampling;
pub mod reference;
pub mod rng;
mod rational;
mod inverse_guess;

pub use real::{Precision, Real};
