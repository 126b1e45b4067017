//! The exact march: the occupied voxels of the [`Dda`]'s cells, their payload read and fed with
//! their exact lengths to an accumulator.

use nonexp_grid::split::NOT_SPLIT;

use super::accumulate::Accumulate;
use super::channels::Channel;
use super::dda::Dda;
use super::extinction::Extinction;
use super::setup::RaySetup;
use super::split::split_pieces;
use super::view::{View, SPLIT_RECORD_BYTES};
use crate::counters::Counter;

/// Exact DDA: walks every voxel the clipped segment crosses, skipping empty bricks whole, and
/// feeds occupied voxels with their exact segment lengths to `acc`. The mask bit is read first;
/// only occupied voxels read payload.
#[inline(always)]
pub(crate) fn dda<S: Extinction, G: Channel, A: Accumulate, C: Counter>(
    v: &View<'_, S, G>,
    r: &RaySetup<f32>,
    acc: &mut A,
    counter: &mut C,
) {
    for cell in Dda::new(v, r) {
        if !cell.voxel_level {
            counter.brick_steps(1);
            continue;
        }
        counter.voxel_steps(1);
        let Some(brick) = v.brick(cell.brick) else { continue };
        let (x, y, z) = (cell.ijk[0] as u32, cell.ijk[1] as u32, cell.ijk[2] as u32);
        let Some(slot) = brick.slot(x, y, z) else { continue };
        counter.payload(1, v.bytes() + v.split_index_bytes());
        let (s, s_new, voxel) = (cell.s, cell.s_exit, cell.ijk.map(|c| c as f32));
        let stop = match v.splits.of_slot().get(slot as usize) {
            Some(&split) if split != NOT_SPLIT => {
                counter.payload(1, v.bytes() + SPLIT_RECORD_BYTES);
                split_pieces(v, r, acc, slot, split, s, s_new, voxel)
            }
            _ => {
                let (sigma, gamma) = (v.sigma.extinction(slot, r.dn), Channel::at(v.gamma, slot));
                acc.piece_in(slot, sigma, gamma, s, s_new - s, voxel)
            }
        };
        if stop {
            return;
        }
    }
}
