//! Single-ray traversal of a [`SparseGrid`]: the scalar reference path.
//!
//! # Design
//!
//! A segment is walked in *index space* (voxel `(i, j, k)` is the unit cube at `(i, j, k)`),
//! parameterised by world distance `s` from its start, so a piece's world length is a difference
//! of two `s` values and `sigma_t * ds` needs no further scaling. The segment is first cut to
//! the grid's box in `f64` (`near_part`), so that index coordinates stay of the size of `n`
//! whatever the endpoints; `setup` then clips that part to the box exactly, once; then one state struct is advanced by small verbs, as in NanoVDB's HDDA and
//! pbrt's `DDAMajorantIterator`:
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
//!
//! The fixed-step marcher (`march`) samples trilinearly at midpoints of equal steps and
//! skips brick cells where [`SparseGrid::interpolation_support`] says every sample is zero; a
//! skipped sample would have changed nothing, so skipping is exact.

use core::ops::ControlFlow;

use nonexp_core::Real;

use crate::counters::{Counter, NoCounter};
use crate::lanes::F32x8;
use crate::segment::{Clip, Segment};
use crate::sggx::projected_area_of;
use nonexp_grid::split::{Splits, NOT_SPLIT};
use nonexp_grid::{Brick, ChannelData, SparseGrid, EMPTY_BRICK};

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

/// Largest number of fixed-step samples per segment (the sample index stays exact in `f32`).
pub const MAX_SAMPLES: f32 = 16_777_216.0;

/// The float operations the traversal needs beyond [`Real`], for `f32` and [`F32x8`].
pub(crate) trait Lane: Real {
    /// `self * a + b` fused where the target has FMA (as `wide` does), else two roundings:
    /// the scalar and packet paths then round identically.
    fn fma(self, a: Self, b: Self) -> Self;
    fn floor(self) -> Self;
}

impl Lane for f32 {
    #[inline(always)]
    fn fma(self, a: f32, b: f32) -> f32 {
        if cfg!(target_feature = "fma") {
            f32::mul_add(self, a, b)
        } else {
            self * a + b
        }
    }
    #[inline(always)]
    fn floor(self) -> f32 {
        f32::floor(self)
    }
}

impl Lane for F32x8 {
    #[inline(always)]
    fn fma(self, a: F32x8, b: F32x8) -> F32x8 {
        F32x8(self.0.mul_add(a.0, b.0))
    }
    #[inline(always)]
    fn floor(self) -> F32x8 {
        F32x8(self.0.floor())
    }
}

/// The trilinear stencil of an index-space point (voxel centres at `i + 1/2`): the lowest of
/// the eight corner voxels and the weights `[1 - f, f]` per axis. Every fixed-step path (scalar,
/// packet, SGGX, the differentiable samples) weights its corners through this, so they agree
/// bit for bit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stencil<L> {
    /// Index coordinates of corner `(0, 0, 0)` (exact integers).
    pub base: [L; 3],
    weights: [[L; 2]; 3],
}

impl<L: Lane> Stencil<L> {
    #[inline(always)]
    pub fn at(x: [L; 3]) -> Self {
        let one = L::splat(1.0);
        let u = x.map(|c| c - L::splat(0.5));
        let base = u.map(Lane::floor);
        let f = [u[0] - base[0], u[1] - base[1], u[2] - base[2]];
        Stencil { base, weights: [[one - f[0], f[0]], [one - f[1], f[1]], [one - f[2], f[2]]] }
    }

    /// The weight of corner `base + (dx, dy, dz)`, each 0 or 1.
    #[inline(always)]
    pub fn weight(&self, dx: usize, dy: usize, dz: usize) -> L {
        (self.weights[0][dx] * self.weights[1][dy]) * self.weights[2][dz]
    }
}

/// The interpolated mode of a stencil: the mean of the corners' `gamma` weighted by their
/// share of the interpolated `sigma_t`, so that an empty corner has no say and a field of one
/// mode keeps it.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ModeMix<L> {
    /// The interpolated `sigma_t` so far.
    pub sigma: L,
    weighted: L,
}

impl<L: Lane> ModeMix<L> {
    #[inline(always)]
    pub fn new() -> Self {
        ModeMix { sigma: L::splat(0.0), weighted: L::splat(0.0) }
    }

    /// A corner with weighted extinction `ws` (weight times `sigma_t`) in mode `gamma`.
    #[inline(always)]
    pub fn add(&mut self, ws: L, gamma: L) {
        self.sigma = self.sigma + ws;
        self.weighted = ws.fma(gamma, self.weighted);
    }

    /// The mixed mode in `[0, 1]`; 1 where no corner has extinction.
    #[inline(always)]
    pub fn gamma(&self) -> L {
        let (zero, one) = (L::splat(0.0), L::splat(1.0));
        L::select(self.sigma.gt(zero), (self.weighted / self.sigma).max(zero).min(one), one)
    }
}

/// `[f(0), f(1), f(2)]`, written out: `array::map` is not always inlined, and in the DDA's
/// inner loop a call per step costs more than the step.
#[inline(always)]
pub(crate) fn per_axis<T>(f: impl Fn(usize) -> T) -> [T; 3] {
    [f(0), f(1), f(2)]
}

/// [`per_axis`] for the six entries of an SGGX matrix.
#[inline(always)]
fn per_entry<T>(f: impl Fn(usize) -> T) -> [T; 6] {
    [f(0), f(1), f(2), f(3), f(4), f(5)]
}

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

/// A per-voxel channel as the traversal reads it: one value, or one per payload slot.
pub(crate) trait Channel: Copy {
    /// A value depends on the voxel's payload slot (false: one value for the grid, never read
    /// from the payload).
    const PER_VOXEL: bool;
    /// Bytes read per occupied voxel (0 for a value stored once).
    fn bytes(self) -> u32;
    fn at(self, slot: u32) -> f32;
    /// [`Channel::at`] of the slots (`u32` as bits) in the lanes of `lanes`; other lanes:
    /// anything.
    fn at_x8(self, slots: wide::i32x8, lanes: wide::f32x8) -> wide::f32x8;
}

/// A channel with one value (stored once, or not read at all: `gamma` in exponential mode).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Uniform(pub f32);

/// A channel with one value per payload slot.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Values<'a>(pub &'a [f32]);

impl Channel for Uniform {
    const PER_VOXEL: bool = false;
    #[inline(always)]
    fn bytes(self) -> u32 {
        0
    }
    #[inline(always)]
    fn at(self, _slot: u32) -> f32 {
        self.0
    }
    #[inline(always)]
    fn at_x8(self, _slots: wide::i32x8, _lanes: wide::f32x8) -> wide::f32x8 {
        wide::f32x8::splat(self.0)
    }
}

impl Channel for Values<'_> {
    const PER_VOXEL: bool = true;
    #[inline(always)]
    fn bytes(self) -> u32 {
        4
    }
    #[inline(always)]
    fn at(self, slot: u32) -> f32 {
        self.0[slot as usize]
    }
    #[inline(always)]
    fn at_x8(self, slots: wide::i32x8, lanes: wide::f32x8) -> wide::f32x8 {
        if i32::try_from(self.0.len()).is_ok() {
            crate::gather::f32s(self.0, slots, lanes)
        } else {
            // Slots past i32::MAX: lane by lane.
            let (slots, on): ([u32; 8], [u32; 8]) =
                (wide::bytemuck::cast(slots), wide::bytemuck::cast(lanes));
            wide::f32x8::new(core::array::from_fn(
                |l| if on[l] != 0 { self.at(slots[l]) } else { 0.0 },
            ))
        }
    }
}

/// Reads a compact channel's lanes one by one: the payload is a small share of a step's work,
/// and a byte or half-word gather has no single instruction.
#[inline(always)]
fn per_lane(slots: wide::i32x8, lanes: wide::f32x8, at: impl Fn(u32) -> f32) -> wide::f32x8 {
    let (slots, on): ([u32; 8], [u32; 8]) =
        (wide::bytemuck::cast(slots), wide::bytemuck::cast(lanes));
    wide::f32x8::new(core::array::from_fn(|l| if on[l] != 0 { at(slots[l]) } else { 0.0 }))
}

/// A channel of 8-bit codes over `[lo, hi]` ([`nonexp_grid::unorm8`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Unorm8<'a> {
    pub values: &'a [u8],
    pub lo: f32,
    pub hi: f32,
}

/// A channel of 16-bit codes over `[lo, hi]` ([`nonexp_grid::unorm16`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Unorm16<'a> {
    pub values: &'a [u16],
    pub lo: f32,
    pub hi: f32,
}

/// A channel of half floats.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Half<'a>(pub &'a [u16]);

impl Channel for Unorm8<'_> {
    const PER_VOXEL: bool = true;
    #[inline(always)]
    fn bytes(self) -> u32 {
        1
    }
    #[inline(always)]
    fn at(self, slot: u32) -> f32 {
        nonexp_grid::unorm8(self.values[slot as usize], self.lo, self.hi)
    }
    #[inline(always)]
    fn at_x8(self, slots: wide::i32x8, lanes: wide::f32x8) -> wide::f32x8 {
        per_lane(slots, lanes, |slot| self.at(slot))
    }
}

impl Channel for Unorm16<'_> {
    const PER_VOXEL: bool = true;
    #[inline(always)]
    fn bytes(self) -> u32 {
        2
    }
    #[inline(always)]
    fn at(self, slot: u32) -> f32 {
        nonexp_grid::unorm16(self.values[slot as usize], self.lo, self.hi)
    }
    #[inline(always)]
    fn at_x8(self, slots: wide::i32x8, lanes: wide::f32x8) -> wide::f32x8 {
        per_lane(slots, lanes, |slot| self.at(slot))
    }
}

impl Channel for Half<'_> {
    const PER_VOXEL: bool = true;
    #[inline(always)]
    fn bytes(self) -> u32 {
        2
    }
    #[inline(always)]
    fn at(self, slot: u32) -> f32 {
        nonexp_grid::f16_to_f32(self.0[slot as usize])
    }
    #[inline(always)]
    fn at_x8(self, slots: wide::i32x8, lanes: wide::f32x8) -> wide::f32x8 {
        per_lane(slots, lanes, |slot| self.at(slot))
    }
}

/// A channel whose representation is known only at run time. The SGGX entries take it, since
/// a grid may store any of them once (an axis-aligned scene has no off-diagonal terms), and so
/// do compact `sigma_t` and `gamma`: each representation read at compile time would be one
/// more copy of every marcher, in every crate that calls one. The branch is the same for every
/// read of a march, so it costs a predicted jump.
#[derive(Clone, Copy, Debug)]
pub(crate) enum AnyChannel<'a> {
    Uniform(Uniform),
    Values(Values<'a>),
    Unorm8(Unorm8<'a>),
    Unorm16(Unorm16<'a>),
    Half(Half<'a>),
}

impl<'a> AnyChannel<'a> {
    fn of(data: &'a ChannelData) -> Self {
        match data {
            ChannelData::Constant(v) => AnyChannel::Uniform(Uniform(*v)),
            ChannelData::PerVoxel(v) => AnyChannel::Values(Values(v)),
            ChannelData::Unorm8 { values, lo, hi } => {
                AnyChannel::Unorm8(Unorm8 { values, lo: *lo, hi: *hi })
            }
            ChannelData::Unorm16 { values, lo, hi } => {
                AnyChannel::Unorm16(Unorm16 { values, lo: *lo, hi: *hi })
            }
            ChannelData::Half(v) => AnyChannel::Half(Half(v)),
        }
    }
}

/// Read per voxel whatever the variant: a constant held here reads the same for every slot.
impl Channel for AnyChannel<'_> {
    const PER_VOXEL: bool = true;
    #[inline(always)]
    fn bytes(self) -> u32 {
        match self {
            AnyChannel::Uniform(c) => Channel::bytes(c),
            AnyChannel::Values(c) => Channel::bytes(c),
            AnyChannel::Unorm8(c) => Channel::bytes(c),
            AnyChannel::Unorm16(c) => Channel::bytes(c),
            AnyChannel::Half(c) => Channel::bytes(c),
        }
    }
    #[inline(always)]
    fn at(self, slot: u32) -> f32 {
        match self {
            AnyChannel::Uniform(c) => c.at(slot),
            AnyChannel::Values(c) => c.at(slot),
            AnyChannel::Unorm8(c) => c.at(slot),
            AnyChannel::Unorm16(c) => c.at(slot),
            AnyChannel::Half(c) => c.at(slot),
        }
    }
    #[inline(always)]
    fn at_x8(self, slots: wide::i32x8, lanes: wide::f32x8) -> wide::f32x8 {
        match self {
            AnyChannel::Uniform(c) => c.at_x8(slots, lanes),
            AnyChannel::Values(c) => c.at_x8(slots, lanes),
            AnyChannel::Unorm8(c) => c.at_x8(slots, lanes),
            AnyChannel::Unorm16(c) => c.at_x8(slots, lanes),
            AnyChannel::Half(c) => c.at_x8(slots, lanes),
        }
    }
}

/// The extinction a traversal reads: `sigma_t` alone, or `sigma_t` scaled by the SGGX
/// projected area along the ray. The direction goes in as the ray's index-space rate `dn`
/// (index units per world unit, what the traversal already holds); an isotropic channel
/// ignores it, so isotropic grids pay nothing for the argument.
pub(crate) trait Extinction: Copy {
    /// A value depends on the voxel's payload slot (false: one value for the grid).
    const PER_VOXEL: bool;
    /// A value depends on the direction: the deferred payload reads of the packet marcher,
    /// which no longer know the ray, do not apply.
    const DIRECTIONAL: bool;
    /// Bytes read per occupied voxel.
    fn bytes(self) -> u32;
    fn extinction(self, slot: u32, dn: [f32; 3]) -> f32;
    /// [`Extinction::extinction`] of the slots in the lanes of `lanes`; other lanes: anything.
    fn extinction_x8(
        self,
        slots: wide::i32x8,
        lanes: wide::f32x8,
        dn: &[wide::f32x8; 3],
    ) -> wide::f32x8;
}

impl<C: Channel> Extinction for C {
    const PER_VOXEL: bool = C::PER_VOXEL;
    const DIRECTIONAL: bool = false;
    #[inline(always)]
    fn bytes(self) -> u32 {
        Channel::bytes(self)
    }
    #[inline(always)]
    fn extinction(self, slot: u32, _dn: [f32; 3]) -> f32 {
        Channel::at(self, slot)
    }
    #[inline(always)]
    fn extinction_x8(
        self,
        slots: wide::i32x8,
        lanes: wide::f32x8,
        _dn: &[wide::f32x8; 3],
    ) -> wide::f32x8 {
        Channel::at_x8(self, slots, lanes)
    }
}

/// `sigma_t` scaled by the SGGX projected area along the ray ([`crate::sggx`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Sggx<'a, S> {
    pub sigma: S,
    /// `xx, yy, zz, xy, xz, yz`.
    pub matrix: [AnyChannel<'a>; 6],
    /// World units per index unit: turns the traversal's `dn` back into the unit direction.
    pub voxel_size: f32,
}

impl<S: Channel> Extinction for Sggx<'_, S> {
    const PER_VOXEL: bool = true;
    const DIRECTIONAL: bool = true;
    #[inline(always)]
    fn bytes(self) -> u32 {
        self.sigma.bytes() + self.matrix.iter().map(|&c| Channel::bytes(c)).sum::<u32>()
    }
    #[inline(always)]
    fn extinction(self, slot: u32, dn: [f32; 3]) -> f32 {
        let w = per_axis(|ax| dn[ax] * self.voxel_size);
        let m = per_entry(|e| self.matrix[e].at(slot));
        Channel::at(self.sigma, slot) * projected_area_of(m, w)
    }
    #[inline(always)]
    fn extinction_x8(
        self,
        slots: wide::i32x8,
        lanes: wide::f32x8,
        dn: &[wide::f32x8; 3],
    ) -> wide::f32x8 {
        let vs = wide::f32x8::splat(self.voxel_size);
        let w = per_axis(|ax| F32x8(dn[ax] * vs));
        let m = per_entry(|e| F32x8(self.matrix[e].at_x8(slots, lanes)));
        Channel::at_x8(self.sigma, slots, lanes) * projected_area_of(m, w).0
    }
}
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

/// What the traversal feeds: pieces of constant `sigma_t > 0` and `gamma`.
pub(crate) trait Accumulate {
    /// A piece `[s, s + ds]` (world distance from the segment start) in `voxel` (index
    /// coordinates; for fixed-step samples, the voxel of the sample point). Returns true to stop.
    fn piece(&mut self, sigma: f32, gamma: f32, s: f32, ds: f32, voxel: [f32; 3]) -> bool;
    /// [`Self::piece`] of payload slot `slot` (exact traversal only): for accumulators that
    /// report where a piece lies, as the public crossings do.
    #[inline(always)]
    fn piece_in(
        &mut self,
        _slot: u32,
        sigma: f32,
        gamma: f32,
        s: f32,
        ds: f32,
        voxel: [f32; 3],
    ) -> bool {
        self.piece(sigma, gamma, s, ds, voxel)
    }
    /// Accumulators that want the fixed-step sample points themselves (to interpolate on their
    /// own, as a differentiable marcher does) set this; `march` then calls [`Self::point`]
    /// instead of interpolating and calling `piece`. A constant, so others pay nothing.
    const POINTS: bool = false;
    /// A fixed-step sample at index-space point `x` covering `[s, s + ds]`.
    fn point(&mut self, _x: [f32; 3], _s: f32, _ds: f32) {}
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

/// Bytes a marcher reads for a split voxel beyond its two parts' payload: the plane.
pub(crate) const SPLIT_RECORD_BYTES: u32 = core::mem::size_of::<nonexp_grid::SplitPlane>() as u32;
/// Bytes every voxel visit reads in a grid with split voxels: its entry of the split index.
pub(crate) const SPLIT_INDEX_BYTES: u32 = 4;

/// The piece `[s, s_new]` of a ray through split voxel `slot` (corner `voxel`), cut where it
/// crosses the plane into at most two pieces, each fed with its own part's payload. The plane's
/// side is affine along the ray, so the cut is the zero of the line through its values at the
/// piece's ends, inside the piece by construction.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn split_pieces<S: Extinction, G: Channel, A: Accumulate>(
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

/// Trilinear `(sigma_t, gamma)` at index-space point `x` with voxel centres at `i + 1/2`;
/// `gamma` is the sigma-weighted mean of the corners (1 where `sigma_t` is 0). Also returns the
/// number of occupied corners read. Corner order and rounding are those of the packet path.
#[inline(always)]
pub(crate) fn trilinear<S: Extinction, G: Channel>(
    v: &View<'_, S, G>,
    x: [f32; 3],
    dn: [f32; 3],
) -> (f32, f32, u32) {
    let stencil = Stencil::at(x);
    let b = stencil.base.map(|c| c as i32);
    let (mut mix, mut reads) = (ModeMix::new(), 0u32);
    for dz in 0..2usize {
        for dy in 0..2usize {
            for dx in 0..2usize {
                if let Some((s, g)) =
                    v.voxel(b[0] + dx as i32, b[1] + dy as i32, b[2] + dz as i32, dn, x)
                {
                    mix.add(stencil.weight(dx, dy, dz) * s, g);
                    reads += 1;
                }
            }
        }
    }
    (mix.sigma, mix.gamma(), reads)
}

/// Fixed-step marching: midpoint samples of steps of `h` (world units) along the segment
/// clipped to `[-1/2, n + 1/2)^3`, the last step shortened to end at the end. `skip` jumps over
/// brick cells without interpolation support (bitwise the same result as not skipping).
/// Returns false if the step is invalid or would need more than [`MAX_SAMPLES`] samples.
#[inline(always)]
pub(crate) fn march<S: Extinction, G: Channel, A: Accumulate, C: Counter>(
    v: &View<'_, S, G>,
    r: &RaySetup<f32>,
    h: f32,
    skip: bool,
    acc: &mut A,
    counter: &mut C,
) -> bool {
    if !r.hit {
        return true;
    }
    let (s0, s1) = (r.s0, r.s1);
    let count = ((s1 - s0) / h).ceil();
    if !(h > 0.0 && count <= MAX_SAMPLES) {
        return false;
    }
    let nbf = v.nb as f32;
    let nf = v.n as f32;
    let mut k = 0.0f32;
    // At most `count` samples plus one for rounding of `count`; skips only shorten this.
    for _ in 0..(count as u32).saturating_add(2) {
        let start = k.fma(h, s0);
        // (No NaN here: s0, s1 and h are finite.)
        if start >= s1 {
            break;
        }
        let end = (k + 1.0).fma(h, s0).min(s1);
        let mid = 0.5 * (start + end);
        let x = per_axis(|ax| mid.fma(r.dn[ax], r.a[ax]));
        if skip {
            let cell = x.map(|c| (c * 0.125).floor().max(-1.0).min(nbf));
            if !v.grid.interpolation_support(cell[0] as i32, cell[1] as i32, cell[2] as i32) {
                counter.brick_steps(1);
                let exit = per_axis(|ax| ((cell[ax] + r.posf[ax]) * 8.0 - r.ac[ax]) * r.ic[ax]);
                let s_exit = exit[0].min(exit[1]).min(exit[2]);
                // The first sample at or after the cell exit is ceil(.. - 1/2); step back one
                // so that rounding can never skip a sample beyond it.
                let first = ((s_exit - s0) / h - 0.5).ceil() - 1.0;
                k = (k + 1.0).max(first.min(count));
                continue;
            }
        }
        counter.voxel_steps(1);
        if A::POINTS {
            acc.point(x, start, end - start);
            k += 1.0;
            continue;
        }
        let (sigma, gamma, reads) = trilinear(v, x, r.dn);
        for _ in 0..reads {
            counter.payload(1, v.bytes() + v.split_index_bytes());
        }
        if sigma > 0.0 {
            let voxel = x.map(|c| c.floor().max(0.0).min(nf - 1.0));
            if acc.piece(sigma, gamma, start, end - start, voxel) {
                return true;
            }
        }
        k += 1.0;
    }
    true
}

/// One occupied voxel a segment crosses, as the exact DDA walks it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// Index coordinates.
    pub voxel: [u32; 3],
    /// The voxel's payload slot in the grid's channels ([`ChannelData::at`]); for a split
    /// voxel, the slot of the part this crossing lies in (one crossing per part crossed).
    pub slot: u32,
    /// World distance from the segment's start to where it enters the voxel (clipped to the
    /// segment).
    pub entry: f32,
    /// World length inside the voxel: the difference of the two crossing distances as the DDA
    /// computes it (what the marchers multiply `sigma_t` by), not `exit - entry` rounded again.
    pub length: f32,
}

impl Crossing {
    /// World distance from the segment's start to where it leaves the voxel.
    #[must_use]
    pub fn exit(&self) -> f32 {
        self.entry + self.length
    }
}

/// The segment is invalid: an endpoint or its length is not finite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InvalidSegment;

impl core::fmt::Display for InvalidSegment {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("segment endpoint or length is not finite")
    }
}

impl std::error::Error for InvalidSegment {}

/// The public face of the exact DDA: every occupied voxel `seg` crosses, in order along it,
/// goes to `visit` until it returns [`ControlFlow::Break`]. Empty bricks are skipped whole and
/// empty voxels by their mask bit, without reading payload, exactly as the marchers do; the
/// lengths are theirs bit for bit, so a caller that steps its own payload through them (a
/// differentiable marcher, direction-dependent extinction, a renderer's own estimator) gets the
/// marchers' transmittance. Zero-length touches of a voxel are included.
///
/// ```
/// use core::ops::ControlFlow;
/// use nonexp_grid::SparseGrid;
/// use nonexp_simd::{traverse::for_each_crossing, Segment};
/// let grid = SparseGrid::from_dense(2, &[0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], None).unwrap();
/// let seg = Segment::new([0.0, 0.25, 0.25], [1.0, 0.25, 0.25]);
/// let mut seen = Vec::new();
/// for_each_crossing(&grid, &seg, |c| {
///     seen.push((c.voxel, c.entry, c.exit()));
///     ControlFlow::Continue(())
/// })
/// .unwrap();
/// assert_eq!(seen, vec![([1, 0, 0], 0.5, 1.0)]);
/// ```
///
/// # Errors
/// [`InvalidSegment`] for non-finite endpoints (nothing is visited).
pub fn for_each_crossing(
    grid: &SparseGrid,
    seg: &Segment,
    visit: impl FnMut(Crossing) -> ControlFlow<()>,
) -> Result<(), InvalidSegment> {
    walk_crossings(grid, seg, &mut NoCounter, visit)
}

/// Drops payload events and passes the steps on: the caller of [`walk_crossings`] reads the
/// payload itself, so it counts those bytes.
struct StepsOnly<'c, C>(&'c mut C);

impl<C: Counter> Counter for StepsOnly<'_, C> {
    #[inline(always)]
    fn voxel_steps(&mut self, lanes: u32) {
        self.0.voxel_steps(lanes);
    }
    #[inline(always)]
    fn brick_steps(&mut self, lanes: u32) {
        self.0.brick_steps(lanes);
    }
    #[inline(always)]
    fn payload(&mut self, _lanes: u32, _bytes: u32) {}
}

/// [`for_each_crossing`], reporting the DDA's voxel and brick steps to `counter` (not payload
/// bytes: what `visit` reads is for it to count).
pub(crate) fn walk_crossings<C: Counter>(
    grid: &SparseGrid,
    seg: &Segment,
    counter: &mut C,
    visit: impl FnMut(Crossing) -> ControlFlow<()>,
) -> Result<(), InvalidSegment> {
    struct Visit<'a, 'c, F, C> {
        seg: &'a Segment,
        counter: StepsOnly<'c, C>,
        visit: F,
    }
    struct Pieces<'a, 'g, F> {
        grid: &'g SparseGrid,
        offset: f32,
        visit: &'a mut F,
    }
    impl<F: FnMut(Crossing) -> ControlFlow<()>> Accumulate for Pieces<'_, '_, F> {
        #[inline(always)]
        fn piece(&mut self, _sigma: f32, _gamma: f32, s: f32, ds: f32, voxel: [f32; 3]) -> bool {
            let voxel = voxel.map(|c| c as u32);
            match self.grid.slot(voxel[0], voxel[1], voxel[2]) {
                Some(slot) => self.piece_in(slot, 0.0, 1.0, s, ds, voxel.map(|c| c as f32)),
                None => false,
            }
        }
        #[inline(always)]
        fn piece_in(
            &mut self,
            slot: u32,
            _sigma: f32,
            _gamma: f32,
            s: f32,
            ds: f32,
            voxel: [f32; 3],
        ) -> bool {
            let voxel = voxel.map(|c| c as u32);
            let entry = s + self.offset;
            (self.visit)(Crossing { voxel, slot, entry, length: ds }).is_break()
        }
    }
    impl<F: FnMut(Crossing) -> ControlFlow<()>, C: Counter> WithView for Visit<'_, '_, F, C> {
        type Out = Result<(), InvalidSegment>;
        fn run<S: Extinction, G: Channel>(mut self, v: View<'_, S, G>) -> Self::Out {
            let r = setup_segment(v.grid, self.seg, 0.0, v.n as f32);
            if r.invalid {
                return Err(InvalidSegment);
            }
            let mut pieces = Pieces { grid: v.grid, offset: r.offset, visit: &mut self.visit };
            dda(&v, &r, &mut pieces, &mut self.counter);
            Ok(())
        }
    }
    with_view(grid, false, Visit { seg, counter: StepsOnly(counter), visit })
}

/// The occupied voxels `seg` crosses ([`for_each_crossing`]), appended to `out`.
///
/// # Errors
/// [`InvalidSegment`] for non-finite endpoints (nothing is appended).
pub fn crossings(
    grid: &SparseGrid,
    seg: &Segment,
    out: &mut Vec<Crossing>,
) -> Result<(), InvalidSegment> {
    for_each_crossing(grid, seg, |c| {
        out.push(c);
        ControlFlow::Continue(())
    })
}

/// One fixed-step sample of a segment with its trilinear stencil: the payload slots of the
/// eight corner voxels ([`NO_SLOT`] where empty or outside, weight 0) and their weights, in the
/// corner order of the forward marcher (x fastest).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// World distance from the segment's start to the step's start.
    pub start: f32,
    /// World length of the step.
    pub length: f32,
    pub slots: [u32; 8],
    pub weights: [f32; 8],
}

/// Slot of an empty corner in a [`Sample`].
pub const NO_SLOT: u32 = u32::MAX;

/// The fixed-step samples (steps of `step` voxel lengths, as
/// [`Mode::FixedStep`](crate::options::Mode::FixedStep) marches them) that touch an occupied
/// voxel, in order along the segment, with their trilinear stencils, appended to `out`: the
/// fixed-step counterpart of [`crossings`], for a differentiable marcher. With the grid's own
/// values the stencils give back the forward marcher's `sigma_t` and `gamma`.
///
/// # Errors
/// [`InvalidSegment`] for non-finite endpoints, a step that is not positive, or one that would
/// need more than [`MAX_SAMPLES`] samples.
pub fn samples(
    grid: &SparseGrid,
    seg: &Segment,
    step: f32,
    out: &mut Vec<Sample>,
) -> Result<(), InvalidSegment> {
    struct Collect<'a, 'g> {
        grid: &'g SparseGrid,
        offset: f32,
        out: &'a mut Vec<Sample>,
    }
    impl Accumulate for Collect<'_, '_> {
        const POINTS: bool = true;
        #[inline(always)]
        fn piece(&mut self, _sigma: f32, _gamma: f32, _s: f32, _ds: f32, _voxel: [f32; 3]) -> bool {
            false
        }
        #[inline(always)]
        fn point(&mut self, x: [f32; 3], start: f32, ds: f32) {
            let stencil = Stencil::at(x);
            let b = stencil.base.map(|c| c as i32);
            let n = self.grid.resolution() as i32;
            let start = start + self.offset;
            let mut sample = Sample { start, length: ds, slots: [NO_SLOT; 8], weights: [0.0; 8] };
            let mut any = false;
            for corner in 0..8usize {
                let (dx, dy, dz) = (corner & 1, corner >> 1 & 1, corner >> 2);
                let (i, j, k) = (b[0] + dx as i32, b[1] + dy as i32, b[2] + dz as i32);
                if i < 0 || j < 0 || k < 0 || i >= n || j >= n || k >= n {
                    continue;
                }
                if let Some(slot) = self.grid.slot(i as u32, j as u32, k as u32) {
                    let occupied = self.grid.occupied_voxels();
                    let lowest = [i as f32, j as f32, k as f32];
                    let u = per_axis(|ax| x[ax] - lowest[ax]);
                    let slot = self.grid.splits().part_at(slot, occupied, u);
                    let weight = stencil.weight(dx, dy, dz);
                    if weight > 0.0 {
                        sample.slots[corner] = slot;
                        sample.weights[corner] = weight;
                        any = true;
                    }
                }
            }
            if any {
                self.out.push(sample);
            }
        }
    }
    struct Visit<'a> {
        seg: &'a Segment,
        step: f32,
        out: &'a mut Vec<Sample>,
    }
    impl WithView for Visit<'_> {
        type Out = Result<(), InvalidSegment>;
        fn run<S: Extinction, G: Channel>(self, v: View<'_, S, G>) -> Self::Out {
            let r = setup_segment(v.grid, self.seg, -0.5, v.n as f32 + 0.5);
            if r.invalid {
                return Err(InvalidSegment);
            }
            let h = self.step * v.grid.voxel_size();
            let mut acc = Collect { grid: v.grid, offset: r.offset, out: self.out };
            if march(&v, &r, h, true, &mut acc, &mut NoCounter) {
                Ok(())
            } else {
                Err(InvalidSegment)
            }
        }
    }
    with_view(grid, false, Visit { seg, step, out })
}
