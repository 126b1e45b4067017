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
//! - **yield**: each cell passed, with the part `[s, s_exit]` of the ray inside it. Reading the
//!   mask bit and the payload of a voxel is for the caller (`exact`): the DDA knows nothing of
//!   the channels or of what is accumulated.
//!
//! Degenerate rays: an axis with zero direction (or one whose reciprocal overflows) never
//! crosses a plane (`ac = -inf`, crossing `+inf`); non-finite endpoints give NaN; zero-length
//! and missing segments visit nothing. The loop also stops after [`step_bound`] iterations, a
//! bound no valid traversal reaches (see there), so no input can make it spin.

use nonexp_grid::EMPTY_BRICK;

use super::channels::Channel;
use super::extinction::Extinction;
use super::lane::{per_axis, Lane};
use super::setup::RaySetup;
use super::view::View;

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

/// A cell the DDA passes through and the part of the ray inside it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Cell {
    /// The voxel (voxel level), or the corner of the empty brick (brick level).
    pub ijk: [i32; 3],
    /// The brick-table entry of the brick holding the cell ([`EMPTY_BRICK`] at brick level).
    pub brick: u32,
    /// The cell is one voxel of an occupied brick (false: a whole empty brick).
    pub voxel_level: bool,
    /// World distance from the segment's start to where the ray enters the cell.
    pub s: f32,
    /// World distance to where it leaves the cell (clipped to the segment).
    pub s_exit: f32,
}

/// The exact DDA of one clipped ray as an iterator of the [`Cell`]s it passes, in order:
/// voxels inside occupied bricks, whole empty bricks. Empty when the ray misses the box.
pub(crate) struct Dda<'v, 'g, S, G> {
    view: &'v View<'g, S, G>,
    r: RaySetup<f32>,
    n: i32,
    ijk: [i32; 3],
    brick: u32,
    /// Cell size: 1 inside an occupied brick, 8 in an empty one.
    dim: i32,
    s: f32,
    step_dir: [i32; 3],
    face: [i32; 3],
    steps_left: u32,
}

impl<'v, 'g, S: Extinction, G: Channel> Dda<'v, 'g, S, G> {
    #[inline(always)]
    pub fn new(view: &'v View<'g, S, G>, r: &'v RaySetup<f32>) -> Self {
        let mut dda = Dda {
            view,
            r: *r,
            n: view.n as i32,
            ijk: [0; 3],
            brick: EMPTY_BRICK,
            dim: 1,
            s: r.s0,
            step_dir: r.sgn.map(|g| g as i32),
            face: r.posf.map(|p| p as i32),
            steps_left: 0,
        };
        if !r.hit {
            return dda;
        }
        let top = view.n as f32 - 1.0;
        dda.ijk = per_axis(|ax| dda.seed(ax, 0.0, top) as i32);
        let ijk = dda.ijk;
        dda.brick = view.brick_id(ijk[0] as u32 >> 3, ijk[1] as u32 >> 3, ijk[2] as u32 >> 3);
        if dda.brick == EMPTY_BRICK {
            dda.dim = 8;
            dda.ijk = ijk.map(|c| c & !7);
        }
        dda.steps_left = step_bound(view.n);
        dda
    }

    /// The voxel coordinate on axis `ax` of the position at `s`, clamped to `[lo, hi]`.
    #[inline(always)]
    fn seed(&self, ax: usize, lo: f32, hi: f32) -> f32 {
        self.s.fma(self.r.dn[ax], self.r.a[ax]).floor().max(lo).min(hi)
    }

    /// Steps to the neighbouring cell across the nearest of the crossings `next` (ties: x, then
    /// y, then z), entering its brick; ends the walk when it leaves the grid.
    #[inline(always)]
    fn step(&mut self, next: [f32; 3]) {
        let ax = if next[0] <= next[1] && next[0] <= next[2] {
            0
        } else if next[1] <= next[2] {
            1
        } else {
            2
        };
        let old = self.ijk[ax];
        let new = old + self.step_dir[ax] * self.dim;
        self.ijk[ax] = new;
        if new < 0 || new >= self.n {
            self.steps_left = 0;
            return;
        }
        if self.dim == 8 || old >> 3 != new >> 3 {
            let bc = self.ijk.map(|c| c >> 3);
            self.brick = self.view.brick_id(bc[0] as u32, bc[1] as u32, bc[2] as u32);
            if self.brick == EMPTY_BRICK {
                self.dim = 8;
                self.ijk = bc.map(|c| c << 3);
            } else if self.dim == 8 {
                self.dim = 1;
                let top = self.n as f32 - 1.0;
                for a in 0..3 {
                    let lo = (bc[a] << 3) as f32;
                    self.ijk[a] = self.seed(a, lo, (lo + 7.0).min(top)) as i32;
                }
            }
        }
    }
}

impl<S: Extinction, G: Channel> Iterator for Dda<'_, '_, S, G> {
    type Item = Cell;

    #[inline(always)]
    fn next(&mut self) -> Option<Cell> {
        if self.steps_left == 0 {
            return None;
        }
        self.steps_left -= 1;
        let (r, ijk, dim) = (&self.r, self.ijk, self.dim);
        let next = per_axis(|ax| ((ijk[ax] + self.face[ax] * dim) as f32 - r.ac[ax]) * r.ic[ax]);
        let s_exit = next[0].min(next[1]).min(next[2]).min(r.s1);
        let cell = Cell {
            ijk,
            brick: self.brick,
            voxel_level: dim == 1,
            s: self.s,
            s_exit: self.s.max(s_exit),
        };
        self.s = cell.s_exit;
        if s_exit >= r.s1 {
            self.steps_left = 0;
        } else {
            self.step(next);
        }
        Some(cell)
    }
}
