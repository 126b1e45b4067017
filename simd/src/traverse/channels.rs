//! The per-voxel channels as the traversal reads them: a value stored once, full `f32`, 8- and
//! 16-bit codes over a range and half floats, one value per lane or eight at a time.

use nonexp_grid::ChannelData;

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
    pub(super) fn of(data: &'a ChannelData) -> Self {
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
