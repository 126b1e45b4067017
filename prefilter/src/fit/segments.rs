//! Training segments and their reference transmittance against the triangles.
//!
//! A segment is anchored at an occupied voxel: a uniform point inside it, a uniform direction,
//! and a length of [`SEGMENT_VOXELS`] voxels placed so the anchor falls uniformly along it (the
//! paper's "random segments about 20 voxels long through occupied voxels"). Its reference is
//! the fraction of `k` copies, shifted perpendicular to it by a Gaussian of standard deviation
//! `s / 6`, that no triangle blocks: binary visibility, filtered at the scale of a voxel.

use nonexp_core::rng::SplitMix64;
use nonexp_simd::Segment;

use crate::mesh::RayCaster;
use crate::vec3::{cross, random_unit, unit};

/// Segment length in voxels.
pub const SEGMENT_VOXELS: f32 = 20.0;

/// Where the grid sits in the world: voxel `(i, j, k)` spans `origin + s [i, i + 1]` etc.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    /// World position of the grid's minimum corner, voxel `(0, 0, 0)`'s.
    pub origin: [f32; 3],
    /// Edge of one (cubic) voxel in world units; segment lengths and depths scale with it.
    pub voxel_size: f32,
}

/// An independent random stream per `(seed, stream, index)`, so results do not depend on how
/// work is split between threads.
pub fn rng(seed: u64, stream: u64, index: u64) -> SplitMix64 {
    SplitMix64::keyed(seed, stream, index)
}

/// A standard normal pair (Box-Muller).
fn normal_pair(r: &mut SplitMix64) -> (f32, f32) {
    let u1 = 1.0 - r.next_f64(); // (0, 1]
    let u2 = r.next_f64();
    let radius = (-2.0 * u1.ln()).sqrt();
    let angle = std::f64::consts::TAU * u2;
    ((radius * angle.cos()) as f32, (radius * angle.sin()) as f32)
}

/// A uniform direction on the unit sphere.
fn direction(r: &mut SplitMix64) -> [f32; 3] {
    random_unit(r).map(|c| c as f32)
}

/// Two unit vectors perpendicular to the unit vector `d` and to each other.
fn perpendicular_basis(d: [f32; 3]) -> ([f32; 3], [f32; 3]) {
    let helper = if d[0].abs() < 0.6 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let e1 = unit(cross(d, helper));
    (e1, cross(d, e1))
}

/// A segment through voxel `voxel`.
pub fn anchored_segment(frame: &Frame, voxel: [u32; 3], r: &mut SplitMix64) -> Segment {
    let s = frame.voxel_size;
    let p: [f32; 3] =
        core::array::from_fn(|a| frame.origin[a] + s * (voxel[a] as f32 + r.next_f64() as f32));
    let d = direction(r);
    let length = SEGMENT_VOXELS * s;
    let back = r.next_f64() as f32 * length;
    let x0: [f32; 3] = core::array::from_fn(|a| p[a] - back * d[a]);
    Segment::new(x0, [x0[0] + length * d[0], x0[1] + length * d[1], x0[2] + length * d[2]])
}

/// Filtered reference visibility of `seg`: the unblocked fraction of `k` jittered copies.
pub fn reference(
    caster: &RayCaster,
    frame: &Frame,
    seg: &Segment,
    k: u32,
    r: &mut SplitMix64,
) -> f32 {
    let (p0, p1) = (seg.start, seg.end);
    let Some(d) = seg.direction().filter(|_| k > 0) else {
        return 1.0;
    };
    let (e1, e2) = perpendicular_basis(d);
    let sd = frame.voxel_size / 6.0;
    let mut free = 0u32;
    for _ in 0..k {
        let (a, b) = normal_pair(r);
        let o: [f32; 3] = core::array::from_fn(|i| sd * (a * e1[i] + b * e2[i]));
        let q0 = [p0[0] + o[0], p0[1] + o[1], p0[2] + o[2]];
        let q1 = [p1[0] + o[0], p1[1] + o[1], p1[2] + o[2]];
        if !caster.segment_blocked(q0, q1) {
            free += 1;
        }
    }
    free as f32 / k as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_pass_through_their_voxel_and_have_the_stated_length() {
        let frame = Frame { origin: [-1.0, 2.0, 0.5], voxel_size: 0.25 };
        for i in 0..2000u64 {
            let mut r = rng(9, 1, i);
            let v = [(i % 7) as u32, (i % 5) as u32, (i % 3) as u32];
            let seg = anchored_segment(&frame, v, &mut r);
            let d = seg.delta();
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            assert!((len - SEGMENT_VOXELS * 0.25).abs() < 1e-4);
            // Some point of the segment lies in the voxel's box: sample densely.
            let inside = (0..=4000).any(|t| {
                let t = t as f32 / 4000.0;
                (0..3).all(|a| {
                    let x = (seg.start[a] + t * d[a] - frame.origin[a]) / frame.voxel_size;
                    x >= v[a] as f32 - 0.01 && x <= v[a] as f32 + 1.01
                })
            });
            assert!(inside, "segment {seg:?} misses voxel {v:?}");
        }
    }

    #[test]
    fn jitter_has_the_stated_spread_and_is_perpendicular() {
        let d = unit([0.3f32, -0.5, 0.8]);
        let (e1, e2) = perpendicular_basis(d);
        let dot = |a: [f32; 3], b: [f32; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        assert!(dot(d, e1).abs() < 1e-6 && dot(d, e2).abs() < 1e-6 && dot(e1, e2).abs() < 1e-6);
        assert!((dot(e1, e1) - 1.0).abs() < 1e-6 && (dot(e2, e2) - 1.0).abs() < 1e-6);
        let mut r = rng(1, 2, 3);
        let n = 200_000;
        let (mut sum, mut sq) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let (a, b) = normal_pair(&mut r);
            sum += f64::from(a) + f64::from(b);
            sq += f64::from(a * a) + f64::from(b * b);
        }
        let mean = sum / (2.0 * n as f64);
        let var = sq / (2.0 * n as f64) - mean * mean;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.01, "mean {mean} var {var}");
    }
}
