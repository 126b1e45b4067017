//! The exact voxel DDA of one ray, in the manner of NanoVDB's HDDA and pbrt's
//! `DDAMajorantIterator`: one state struct advanced by small verbs.
//!
//! - **one DDA, two cell sizes.** The state is the integer cell corner `ijk`, the cell size
//!   `dim` (1 inside an occupied brick, 8 in an empty one), the distance `s` reached, and the
//!   cached brick. The next crossing on each axis is recomputed from integers,
//!   `(ijk + dim [d > 0] - a) / d`, never accumulated, so errors do not grow along the ray.
//! - **step**: advance to the nearest crossing (ties: x, then y, then z), move `ijk` by `dim`
//!   on that axis, and stop when it leaves `[0, n)`. Voxel coordinates only ever move in the
//!   ray's direction, which is what bounds the loop.
//! - **enter a brick**: when the step lands in another brick, look it up in the brick table.
//!   Empty: snap `ijk` to the brick corner and continue with `dim = 8` (the whole brick is one
//!   step). Occupied after an empty brick: re-seed the voxel from the position at `s`, clamped
//!   into the brick (the brick is known exactly from the integer DDA, so rounding of the
//!   position can only pick a neighbouring voxel *of that brick*: NanoVDB's wrong steps when the
//!   node size is above 1 came from snapping without this clamp). Occupied after an occupied
//!   brick: keep the voxel, the step was exact.
//! - **visit**: at voxel level the mask bit is read first; only occupied voxels read payload
//!   and feed the accumulator a piece `(sigma_t, gamma, s, ds)`.
//!
//! Degenerate rays: an axis with zero direction (or one whose reciprocal overflows) never
//! crosses a plane (`ac = -inf`, crossing `+inf`); non-finite endpoints give NaN; zero-length
//! and missing segments visit nothing. The loop also stops after [`step_bound`] iterations, a
//! bound no valid traversal reaches (see there), so no input can make it spin.

use nonexp_grid::split::NOT_SPLIT;
use nonexp_grid::EMPTY_BRICK;

use super::accumulate::Accumulate;
use super::channels::Channel;
use super::extinction::Extinction;
use super::lane::{per_axis, Lane};
use super::setup::RaySetup;
use super::split::split_pieces;
use super::view::{View, SPLIT_RECORD_BYTES};
use crate::counters::Counter;

/// Iteration bound of the DDA for resolution `n`: `3 (n + 1) + 9 (b + 1)` with `b = ceil(n/8)`.
///
/// Why it is never reached by a valid traversal: per axis the voxel coordinate crosses at most
/// `n + 1` planes (3 (n + 1) voxel steps); empty bricks are crossed at most `3 (b + 1)` times;
/// and each of the at most `3 (b + 1)` entries into an occupied brick from empty space re-seeds
/// two coordinates from a rounded position, which can cost one extra (zero-length) step each.
#[inline]
#[must_use]
pub fn step_bound(n: u32) -> u32 {
    let b = n.div_ceil(8);
    3 * (n + 1) + 9 * (b + 1)
}

/// Exact DDA: walks every voxel the clipped segment crosses, skipping empty bricks whole, and
/// feeds occupied voxels with their exact segment lengths to `acc`.
#[inline(always)]
pub(crate) fn dda<S: Extinction, G: Channel, A: Accumulate, C: Counter>(
    v: &View<'_, S, G>,
    r: &RaySetup<f32>,
    acc: &mut A,
    counter: &mut C,
) {
    if !r.hit {
        return;
    }
    let n = v.n as i32;
    let nf = v.n as f32;
    let s_end = r.s1;
    let mut s = r.s0;
    let seed = |s: f32, ax: usize, lo: f32, hi: f32| -> f32 {
        s.fma(r.dn[ax], r.a[ax]).floor().max(lo).min(hi)
    };
    let mut ijk = per_axis(|ax| seed(s, ax, 0.0, nf - 1.0) as i32);
    let mut id = v.brick_id(ijk[0] as u32 >> 3, ijk[1] as u32 >> 3, ijk[2] as u32 >> 3);
    let mut dim: i32 = 1;
    if id == EMPTY_BRICK {
        dim = 8;
        ijk = ijk.map(|c| c & !7);
    }
    let step_dir = r.sgn.map(|g| g as i32);
    let face = r.posf.map(|p| p as i32);
    for _ in 0..step_bound(v.n) {
        let next = per_axis(|ax| ((ijk[ax] + face[ax] * dim) as f32 - r.ac[ax]) * r.ic[ax]);
        let s_exit = next[0].min(next[1]).min(next[2]).min(s_end);
        let s_new = s.max(s_exit);
        if dim == 1 {
            counter.voxel_steps(1);
            if let Some(brick) = v.brick(id) {
                let (x, y, z) = (ijk[0] as u32, ijk[1] as u32, ijk[2] as u32);
                if let Some(slot) = brick.slot(x, y, z) {
                    counter.payload(1, v.bytes() + v.split_index_bytes());
                    let voxel = ijk.map(|c| c as f32);
                    let stop = match v.splits.of_slot().get(slot as usize) {
                        Some(&split) if split != NOT_SPLIT => {
                            counter.payload(1, v.bytes() + SPLIT_RECORD_BYTES);
                            split_pieces(v, r, acc, slot, split, s, s_new, voxel)
                        }
                        _ => {
                            let (sigma, gamma) =
                                (v.sigma.extinction(slot, r.dn), Channel::at(v.gamma, slot));
                            acc.piece_in(slot, sigma, gamma, s, s_new - s, voxel)
                        }
                    };
                    if stop {
                        return;
                    }
                }
            }
        } else {
            counter.brick_steps(1);
        }
        s = s_new;
        if s_exit >= s_end {
            return;
        }
        let ax = if next[0] <= next[1] && next[0] <= next[2] {
            0
        } else if next[1] <= next[2] {
            1
        } else {
            2
        };
        let old = ijk[ax];
        let new = old + step_dir[ax] * dim;
        ijk[ax] = new;
        if new < 0 || new >= n {
            return;
        }
        if dim == 8 || old >> 3 != new >> 3 {
            let bc = ijk.map(|c| c >> 3);
            id = v.brick_id(bc[0] as u32, bc[1] as u32, bc[2] as u32);
            if id == EMPTY_BRICK {
                dim = 8;
                ijk = bc.map(|c| c << 3);
            } else if dim == 8 {
                dim = 1;
                for a in 0..3 {
                    let lo = (bc[a] << 3) as f32;
                    ijk[a] = seed(s, a, lo, (lo + 7.0).min(nf - 1.0)) as i32;
                }
            }
        }
    }
}
