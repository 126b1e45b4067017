//! Direction-dependent extinction: grids that carry an SGGX matrix per voxel (format version 2).
//!
//! A voxel that holds a piece of flat surface does not block all directions alike: a ray that
//! crosses the surface steeply and one that skims it over a long chord are blocked equally
//! often. The paper's appearance model (SGGX microflakes, Heitz et al. 2015) captures this with
//! a symmetric matrix `S` per voxel; the extinction along unit direction `w` is
//! `sigma_t * sqrt(w^T S w)`, the projected area of the microflakes. `nonexp voxelize` derives
//! `S = E[n n^T]` from the surface normals, and `nonexp fit` fits `sigma_t` and `gamma` with it.
//!
//! Each segment has one direction, so each voxel's extinction is a constant along it: every
//! marcher in [`crate::march`] (scalar and packet, exact DDA and fixed steps, transmittance and
//! free flights) reads the scaled extinction where it would read `sigma_t` and otherwise runs
//! unchanged, so SGGX grids get the same estimators, fused runs and lane-by-lane agreement as
//! isotropic ones. The packet marcher reads an SGGX voxel's payload during the traversal (the
//! deferred reads of its step phase no longer know the ray's direction).
//!
//! Counters see what is read: per occupied voxel the stored width (4 bytes at `f32`, 1 or 2 as
//! compact codes) of each channel stored per voxel among `sigma_t`, `gamma` (not in
//! exponential mode) and the six matrix entries. A free flight
//! reads nothing beyond the voxel (or step) where it stops.

use nonexp_core::Real;

/// `sqrt(w^T S w)` for `S = [xx, yy, zz, xy, xz, yz]` and unit `w`: the factor a voxel's
/// extinction takes along `w` (0 for a negative quadratic form, which a valid `S` never has).
#[inline]
#[must_use]
pub fn projected_area(s: [f32; 6], w: [f32; 3]) -> f32 {
    projected_area_of(s, w)
}

/// [`projected_area`] on any lanes, with the same operations in the same order, so that the
/// scalar and packet marchers scale extinction identically.
#[inline(always)]
pub(crate) fn projected_area_of<L: Real>(s: [L; 6], w: [L; 3]) -> L {
    let diagonal = s[0] * w[0] * w[0] + s[1] * w[1] * w[1] + s[2] * w[2] * w[2];
    let off = s[3] * w[0] * w[1] + s[4] * w[0] * w[2] + s[5] * w[1] * w[2];
    (diagonal + L::splat(2.0) * off).max(L::splat(0.0)).sqrt()
}
