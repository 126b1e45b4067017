//! Split voxels along a ray: a voxel cut by a plane into two parts, each with its own payload.

use super::accumulate::Accumulate;
use super::channels::Channel;
use super::extinction::Extinction;
use super::lane::{per_axis, Lane};
use super::setup::RaySetup;
use super::view::View;

/// The piece `[s, s_new]` of a ray through split voxel `slot` (corner `voxel`), cut where it
/// crosses the plane into at most two pieces, each fed with its own part's payload. The plane's
/// side is affine along the ray, so the cut is the zero of the line through its values at the
/// piece's ends, inside the piece by construction.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub(super) fn split_pieces<S: Extinction, G: Channel, A: Accumulate>(
    v: &View<'_, S, G>,
    r: &RaySetup<f32>,
    acc: &mut A,
    slot: u32,
    split: u32,
    s: f32,
    s_new: f32,
    voxel: [f32; 3],
) -> bool {
    let Some(plane) = v.splits.planes().get(split as usize) else { return false };
    let second = v.occupied + split;
    let side = |t: f32| plane.side(per_axis(|ax| t.fma(r.dn[ax], r.a[ax]) - voxel[ax]));
    let (f0, f1) = (side(s), side(s_new));
    let part = |f: f32| if f > 0.0 { second } else { slot };
    let mut feed = |p: u32, from: f32, to: f32| {
        let (sigma, gamma) = (v.sigma.extinction(p, r.dn), Channel::at(v.gamma, p));
        acc.piece_in(p, sigma, gamma, from, to - from, voxel)
    };
    if (f0 > 0.0) == (f1 > 0.0) {
        return feed(part(f0), s, s_new);
    }
    let cut = (s + (s_new - s) * (f0 / (f0 - f1))).max(s).min(s_new);
    feed(part(f0), s, cut) || feed(part(f1), cut, s_new)
}
