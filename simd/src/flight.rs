//! Free-flight events and the rules every free-flight sampler shares.

use nonexp_core::Real;

/// A free-flight event: where along the segment the transmittance fell to `U`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FreeFlight {
    /// World distance from the segment's start.
    pub distance: f32,
    /// The voxel it happened in (for fixed steps: the voxel of the step's sample point,
    /// clamped to the grid).
    pub voxel: [u32; 3],
}

/// Relative slack on a run's threshold depth before the exact per-voxel check is made: the
/// threshold is a difference of two inverses, a few ulp off, and a voxel it says is one early
/// is only solved exactly, never skipped.
pub(crate) const THRESHOLD_SLACK: f32 = 1.0e-5;

/// `-ln U`, the exponential threshold depth (scalar, so both paths use the same value).
#[inline]
pub(crate) fn beer_threshold(u: f32) -> f32 {
    -Real::ln(u)
}

/// Free-flight samples must be strictly inside `(0, 1)`.
#[inline]
pub(crate) fn valid_u(u: f32) -> bool {
    u > 0.0 && u < 1.0
}

pub(crate) fn to_flight(distance: f32, voxel: [f32; 3]) -> FreeFlight {
    FreeFlight { distance, voxel: voxel.map(|c| c as u32) }
}
