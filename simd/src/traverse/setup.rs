//! Ray set-up: a segment's part near the grid, transformed to index space and clipped to the
//! grid's box once, with the constants every crossing is computed from.

use nonexp_grid::SparseGrid;

use super::lane::Lane;
use crate::segment::{Clip, Segment};

/// True where `x` is finite.
#[inline(always)]
fn finite<L: Lane>(x: L) -> L::Mask {
    x.abs().lt(L::splat(f64::INFINITY))
}

/// A segment prepared for traversal: index-space origin and direction per world unit, the
/// crossing constants and the clipped range `[s0, s1]` (world distance from the start).
#[derive(Clone, Copy, Debug)]
pub(crate) struct RaySetup<L: Lane> {
    /// Index-space start point.
    pub a: [L; 3],
    /// Index units per world unit along the segment.
    pub dn: [L; 3],
    /// Crossing origin: `a`, or `-inf` on axes that never cross a plane.
    pub ac: [L; 3],
    /// World units per index unit (`1 / dn`), or 1 on axes that never cross a plane.
    pub ic: [L; 3],
    /// 1 where the direction is positive, else 0 (which face of a cell is crossed next).
    pub posf: [L; 3],
    /// +1 or -1: the direction of a step.
    pub sgn: [L; 3],
    pub s0: L,
    pub s1: L,
    /// The segment is finite and overlaps the box with positive length.
    pub hit: L::Mask,
    /// Some endpoint is not finite: the result is NaN.
    pub invalid: L::Mask,
    /// World distance from the caller's segment start to the start of the part marched
    /// (`near_part`): what free-flight distances and crossing entries add back.
    pub offset: L,
}

/// Transforms a world segment to index space and clips it to the box `[lo, hi)^3` (index
/// units): `[0, n)` for the DDA, `[-1/2, n + 1/2)` for trilinear marching.
#[inline(always)]
pub(crate) fn setup<L: Lane>(
    origin: [f32; 3],
    voxel_size: f32,
    p0: [L; 3],
    p1: [L; 3],
    lo: L,
    hi: L,
) -> RaySetup<L> {
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let inf = L::splat(f64::INFINITY);
    let vs = L::splat(f64::from(voxel_size));
    let delta = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
    // Length scaled by the largest component, so that squares cannot overflow (|d| > 1.8e19).
    let m = delta[0].abs().max(delta[1].abs()).max(delta[2].abs());
    let q = delta.map(|d| d / m);
    let len = L::select(m.gt(zero), m * q[2].fma(q[2], q[1].fma(q[1], q[0] * q[0])).sqrt(), zero);
    let scale = len * vs;
    let mut valid = finite(len);
    for p in p0.iter().chain(p1.iter()) {
        valid = valid & finite(*p);
    }
    let mut out = RaySetup {
        a: [zero; 3],
        dn: [zero; 3],
        ac: [zero; 3],
        ic: [one; 3],
        posf: [zero; 3],
        sgn: [one; 3],
        s0: zero,
        s1: zero,
        hit: valid,
        invalid: !valid,
        offset: zero,
    };
    let (mut s0, mut s1) = (zero, len);
    for ax in 0..3 {
        let a = (p0[ax] - L::splat(f64::from(origin[ax]))) / vs;
        let dn = delta[ax] / scale;
        let ic = scale / delta[ax];
        let enabled = finite(ic);
        let positive = dn.gt(zero);
        let (t_lo, t_hi) = ((lo - a) * ic, (hi - a) * ic);
        let inside = a.ge(lo) & a.lt(hi);
        let never = L::select(inside, -inf, inf);
        let near = L::select(enabled, t_lo.min(t_hi), never);
        let far = L::select(enabled, t_lo.max(t_hi), -never);
        s0 = s0.max(near);
        s1 = s1.min(far);
        out.a[ax] = a;
        out.dn[ax] = L::select(enabled, dn, zero);
        out.ac[ax] = L::select(enabled, a, -inf);
        out.ic[ax] = L::select(enabled, ic, one);
        out.posf[ax] = L::select(positive, one, zero);
        out.sgn[ax] = L::select(positive, one, -one);
    }
    out.s0 = s0;
    out.s1 = s1;
    out.hit = valid & s0.lt(s1);
    out
}

/// The part of `seg` inside the grid's box grown by one voxel, and the world distance from
/// `seg.start` to its start. Every marcher sets up this part, not `seg`: `setup` works in `f32`,
/// where an endpoint at `1e6` would put the index-space start at `1e6 / voxel_size` and the
/// crossings whole voxels off (and a length past `f32::MAX` would overflow). The voxel of margin
/// leaves the exact clip, to `[0, n)` or `[-1/2, n + 1/2)`, to `setup`. A part that misses the
/// box is a zero-length segment (nothing visited); non-finite input is passed on for `setup` to
/// flag.
///
/// Segments whose endpoints lie within one grid width of the box are their own near part:
/// their index coordinates are at most `2n` in size, so `setup` loses at most one bit to the
/// clipped part's, and the `f64` clip (a third of a packet's setup on short random segments)
/// is skipped.
#[inline]
pub(crate) fn near_part(grid: &SparseGrid, seg: &Segment) -> (Segment, f32) {
    let (o, width) = (grid.origin(), grid.resolution() as f32 * grid.voxel_size());
    let near = |p: [f32; 3]| (0..3).all(|a| p[a] >= o[a] - width && p[a] <= o[a] + 2.0 * width);
    if near(seg.start) && near(seg.end) {
        return (*seg, 0.0);
    }
    let vs = f64::from(grid.voxel_size());
    let width = f64::from(grid.resolution()) * vs;
    let o = grid.origin().map(f64::from);
    match seg.clip_to_box(o.map(|c| c - vs), o.map(|c| c + width + vs)) {
        Clip::Inside { segment, offset } => (segment, offset as f32),
        Clip::Outside => (Segment::new(grid.origin(), grid.origin()), 0.0),
        Clip::Invalid => (*seg, 0.0),
    }
}

/// [`setup`] of the [`near_part`] of `seg`, for the box `[lo, hi)^3` (index units).
#[inline(always)]
pub(crate) fn setup_segment(grid: &SparseGrid, seg: &Segment, lo: f32, hi: f32) -> RaySetup<f32> {
    let (near, offset) = near_part(grid, seg);
    let mut r = setup(grid.origin(), grid.voxel_size(), near.start, near.end, lo, hi);
    r.offset = offset;
    r
}
