//! The extinction a traversal reads along a ray: a channel's `sigma_t`, or `sigma_t` scaled by
//! the SGGX projected area ([`crate::sggx`]).

use super::channels::{AnyChannel, Channel};
use super::lane::per_axis;
use crate::lanes::F32x8;
use crate::sggx::projected_area_of;

/// [`per_axis`] for the six entries of an SGGX matrix.
#[inline(always)]
fn per_entry<T>(f: impl Fn(usize) -> T) -> [T; 6] {
    [f(0), f(1), f(2), f(3), f(4), f(5)]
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
