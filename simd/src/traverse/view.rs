//! The grid as the traversal reads it, with its channel representation fixed at compile time,
//! and the one dispatch from a grid's channels to the view that matches them.

use nonexp_grid::split::Splits;
use nonexp_grid::{Brick, ChannelData, SparseGrid};

use super::channels::{AnyChannel, Channel, Uniform, Values};
use super::extinction::{Extinction, Sggx};
use super::lane::per_axis;

/// The grid as the traversal sees it, with the channel representation fixed at compile time.
#[derive(Clone, Copy, Debug)]
pub(crate) struct View<'g, S, G> {
    pub grid: &'g SparseGrid,
    pub n: u32,
    pub nb: u32,
    pub table: &'g [u32],
    pub bricks: &'g [Brick],
    pub sigma: S,
    pub gamma: G,
    /// The split voxels: none, for most grids, and then a split costs a failed bounds check.
    pub splits: &'g Splits,
    pub occupied: u32,
}

impl<'g, S: Extinction, G: Channel> View<'g, S, G> {
    /// A read needs the voxel's payload slot (false: one value for the grid, nothing read).
    pub const PER_VOXEL: bool = S::PER_VOXEL || G::PER_VOXEL;

    /// Payload bytes read per occupied voxel.
    #[inline(always)]
    pub fn bytes(&self) -> u32 {
        self.sigma.bytes() + Channel::bytes(self.gamma)
    }
    /// Bytes of split index read per occupied voxel (none without split voxels).
    #[inline(always)]
    pub fn split_index_bytes(&self) -> u32 {
        if self.splits.is_empty() {
            0
        } else {
            SPLIT_INDEX_BYTES
        }
    }

    /// Brick-table entry of brick `(bx, by, bz)` (in range), [`EMPTY_BRICK`] when empty.
    #[inline(always)]
    pub fn brick_id(&self, bx: u32, by: u32, bz: u32) -> u32 {
        let b = self.nb as usize;
        let index = bx as usize + b * (by as usize + b * bz as usize);
        self.table[index]
    }
    #[inline(always)]
    pub fn brick(&self, id: u32) -> Option<&'g Brick> {
        self.bricks.get(id as usize)
    }
    /// `(sigma_t, gamma)` of voxel `(i, j, k)` (any integers) along a ray of index-space rate
    /// `dn`, `None` if empty or outside; of a split voxel, the part on the side of index-space
    /// point `x` (the plane extended beyond the voxel).
    #[inline(always)]
    pub fn voxel(&self, i: i32, j: i32, k: i32, dn: [f32; 3], x: [f32; 3]) -> Option<(f32, f32)> {
        let n = self.n as i32;
        if i < 0 || j < 0 || k < 0 || i >= n || j >= n || k >= n {
            return None;
        }
        let corner = [i as f32, j as f32, k as f32];
        let (i, j, k) = (i as u32, j as u32, k as u32);
        let brick = self.brick(self.brick_id(i >> 3, j >> 3, k >> 3))?;
        let slot = self.part_at(brick.slot(i, j, k)?, corner, x);
        Some((self.sigma.extinction(slot, dn), Channel::at(self.gamma, slot)))
    }
    /// The slot of the part of voxel `slot` (corner `corner`) holding index-space point `x`.
    #[inline(always)]
    pub fn part_at(&self, slot: u32, corner: [f32; 3], x: [f32; 3]) -> u32 {
        self.splits.part_at(slot, self.occupied, per_axis(|ax| x[ax] - corner[ax]))
    }
}

/// Runs `body` on a [`View`] whose channel types match the grid.
pub(crate) trait WithView {
    type Out;
    fn run<S: Extinction, G: Channel>(self, view: View<'_, S, G>) -> Self::Out;
}

/// Dispatches once per call on the channel representation; `read_gamma = false` (exponential
/// mode) never reads `gamma`. Grids with SGGX matrices get the directional extinction.
///
/// Eight views: `sigma_t` and `gamma` each stored once or as full `f32` (four), both read as
/// [`AnyChannel`] when either is compact, and SGGX grids (any `sigma_t`) with `gamma` stored
/// once, as `f32`, or compact. Each view is a copy of every marcher, compiled into every crate
/// that calls one; compact channels share one because their reads cost more than the branch
/// between representations.
#[inline]
pub(crate) fn with_view<W: WithView>(grid: &SparseGrid, read_gamma: bool, w: W) -> W::Out {
    fn view<S: Extinction, G: Channel>(grid: &SparseGrid, sigma: S, gamma: G) -> View<'_, S, G> {
        View {
            grid,
            n: grid.resolution(),
            nb: grid.bricks_per_axis(),
            table: grid.brick_table(),
            bricks: grid.bricks(),
            sigma,
            gamma,
            splits: grid.splits(),
            occupied: grid.occupied_voxels(),
        }
    }
    fn sggx<W: WithView>(
        grid: &SparseGrid,
        matrix: [AnyChannel<'_>; 6],
        gamma: &ChannelData,
        w: W,
    ) -> W::Out {
        let sigma =
            Sggx { sigma: AnyChannel::of(grid.sigma_t()), matrix, voxel_size: grid.voxel_size() };
        match gamma {
            ChannelData::Constant(g) => w.run(view(grid, sigma, Uniform(*g))),
            ChannelData::PerVoxel(g) => w.run(view(grid, sigma, Values(g))),
            compact => w.run(view(grid, sigma, AnyChannel::of(compact))),
        }
    }
    use ChannelData::{Constant, PerVoxel};
    let gamma = if read_gamma { grid.gamma() } else { &Constant(1.0) };
    match (grid.sggx(), grid.sigma_t(), gamma) {
        (Some(m), _, gamma) => sggx(grid, m.map(AnyChannel::of), gamma, w),
        (None, Constant(s), Constant(g)) => w.run(view(grid, Uniform(*s), Uniform(*g))),
        (None, Constant(s), PerVoxel(g)) => w.run(view(grid, Uniform(*s), Values(g))),
        (None, PerVoxel(s), Constant(g)) => w.run(view(grid, Values(s), Uniform(*g))),
        (None, PerVoxel(s), PerVoxel(g)) => w.run(view(grid, Values(s), Values(g))),
        (None, sigma, gamma) => w.run(view(grid, AnyChannel::of(sigma), AnyChannel::of(gamma))),
    }
}

/// Bytes a marcher reads for a split voxel beyond its two parts' payload: the plane.
pub(crate) const SPLIT_RECORD_BYTES: u32 = core::mem::size_of::<nonexp_grid::SplitPlane>() as u32;
/// Bytes every voxel visit reads in a grid with split voxels: its entry of the split index.
pub(crate) const SPLIT_INDEX_BYTES: u32 = 4;
