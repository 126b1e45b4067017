//! Split voxels: an occupied voxel cut by a plane into two parts, each with its own payload.
//!
//! A voxel on an edge or a crease holds two faces, and one `(sigma_t, gamma, S)` cannot tell
//! which side of the edge a ray passed. A split voxel keeps its payload slot for the part where
//! [`SplitPlane::side`] is negative and gets a second slot, `occupied + split index`, for the
//! rest: every per-voxel channel of a grid with `k` splits holds `occupied + k` values. Each
//! part is then a voxel of its own to every marcher: a ray's piece inside the voxel divides at
//! the plane into at most two pieces of constant payload, which the telescoping march takes
//! exactly, as it takes voxels.
//!
//! Only the voxels that need it are split (the `nonexp-split` model splits mixed-normal voxels),
//! so a grid without splits carries nothing of this: an empty index, no second slots.

/// Index of [`Splits::of_slot`] for a voxel that is not split.
pub const NOT_SPLIT: u32 = u32::MAX;

/// The plane `normal . u = offset` in a voxel's own index coordinates `u` (the voxel is
/// `[0, 1]^3`), so a plane means the same in every voxel and at every placement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplitPlane {
    pub normal: [f32; 3],
    pub offset: f32,
}

impl SplitPlane {
    /// Negative (or zero) in the voxel's first part, positive in its second. Affine in `u`, so
    /// along a ray it changes sign at most once: the one formula every marcher cuts pieces by.
    #[inline(always)]
    #[must_use]
    pub fn side(&self, u: [f32; 3]) -> f32 {
        let [a, b, c] = self.normal;
        // Plain products, not `mul_add`: without FMA hardware that is a library call.
        a * u[0] + b * u[1] + c * u[2] - self.offset
    }

    /// Finite, with a normal that is not zero.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        let finite = self.normal.iter().all(|c| c.is_finite()) && self.offset.is_finite();
        finite && self.normal.iter().any(|&c| c != 0.0)
    }
}

/// The split voxels of a grid.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Splits {
    /// Per occupied slot, its split's index or [`NOT_SPLIT`]; empty when nothing is split, so a
    /// marcher's test for a split is one bounds check that always fails.
    of_slot: Vec<u32>,
    /// Per split, ascending: the first part's slot.
    primary: Vec<u32>,
    /// Per split: its plane.
    planes: Vec<SplitPlane>,
}

/// Why a set of splits was refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SplitError {
    /// A split names a slot past the occupied voxels.
    SlotOutOfRange { slot: u32, occupied: u32 },
    /// Two splits name the same slot.
    Duplicate { slot: u32 },
    /// A plane is not finite or has a zero normal.
    Plane { slot: u32 },
}

impl core::fmt::Display for SplitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SplitError::SlotOutOfRange { slot, occupied } => {
                write!(f, "split of slot {slot}, but only {occupied} voxels are occupied")
            }
            SplitError::Duplicate { slot } => write!(f, "slot {slot} is split twice"),
            SplitError::Plane { slot } => {
                write!(f, "the plane of split slot {slot} is not finite or has a zero normal")
            }
        }
    }
}

impl Splits {
    /// The splits of a grid with `occupied` voxels; `list` in any order.
    pub fn new(occupied: u32, mut list: Vec<(u32, SplitPlane)>) -> Result<Splits, SplitError> {
        if list.is_empty() {
            return Ok(Splits::default());
        }
        list.sort_by_key(|&(slot, _)| slot);
        let mut of_slot = vec![NOT_SPLIT; occupied as usize];
        for (index, &(slot, plane)) in list.iter().enumerate() {
            let Some(entry) = of_slot.get_mut(slot as usize) else {
                return Err(SplitError::SlotOutOfRange { slot, occupied });
            };
            if *entry != NOT_SPLIT {
                return Err(SplitError::Duplicate { slot });
            }
            if !plane.is_valid() {
                return Err(SplitError::Plane { slot });
            }
            *entry = index as u32;
        }
        Ok(Splits {
            of_slot,
            primary: list.iter().map(|s| s.0).collect(),
            planes: list.iter().map(|s| s.1).collect(),
        })
    }

    /// Split voxels.
    #[inline]
    #[must_use]
    pub fn len(&self) -> u32 {
        self.primary.len() as u32
    }
    #[inline]
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.primary.is_empty()
    }
    /// The split index of each occupied slot ([`NOT_SPLIT`] where whole); empty without splits.
    #[inline(always)]
    #[must_use]
    pub fn of_slot(&self) -> &[u32] {
        &self.of_slot
    }
    /// The first parts' slots, ascending (split `i` is `primary()[i]`).
    #[must_use]
    pub fn primary(&self) -> &[u32] {
        &self.primary
    }
    #[inline(always)]
    #[must_use]
    pub fn planes(&self) -> &[SplitPlane] {
        &self.planes
    }
    /// The split of the voxel at `slot`: its plane and its second part's slot (`occupied` is
    /// the grid's occupied voxel count).
    #[inline(always)]
    #[must_use]
    pub fn of(&self, slot: u32, occupied: u32) -> Option<(SplitPlane, u32)> {
        let &index = self.of_slot.get(slot as usize)?;
        let plane = self.planes.get(index as usize)?;
        Some((*plane, occupied + index))
    }
    /// The slot of the part of voxel `slot` that holds `u` (the voxel's own index coordinates;
    /// a point outside the voxel takes the side of the plane extended): what interpolation at a
    /// point reads.
    #[inline(always)]
    #[must_use]
    pub fn part_at(&self, slot: u32, occupied: u32, u: [f32; 3]) -> u32 {
        match self.of(slot, occupied) {
            Some((plane, second)) if plane.side(u) > 0.0 => second,
            _ => slot,
        }
    }
    /// `(split index, primary slot, plane)` of every split.
    pub fn iter(&self) -> impl Iterator<Item = (u32, u32, SplitPlane)> + '_ {
        self.primary.iter().zip(&self.planes).enumerate().map(|(i, (&p, &q))| (i as u32, p, q))
    }
    /// The list [`Splits::new`] takes.
    #[must_use]
    pub fn to_list(&self) -> Vec<(u32, SplitPlane)> {
        self.primary.iter().copied().zip(self.planes.iter().copied()).collect()
    }
    /// Bytes of the index in memory (the per-slot table and the planes).
    #[must_use]
    pub fn index_bytes(&self) -> usize {
        4 * self.of_slot.len() + 20 * self.primary.len()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    const X_HALF: SplitPlane = SplitPlane { normal: [1.0, 0.0, 0.0], offset: 0.5 };

    #[test]
    fn a_plane_sorts_points_by_side() {
        assert!(X_HALF.side([0.25, 0.9, 0.9]) < 0.0);
        assert!(X_HALF.side([0.75, 0.1, 0.1]) > 0.0);
        assert_eq!(X_HALF.side([0.5, 0.3, 0.7]), 0.0);
        let diagonal = SplitPlane { normal: [1.0, -1.0, 0.0], offset: 0.0 };
        assert!(diagonal.side([0.6, 0.4, 0.0]) > 0.0);
        assert!(diagonal.side([0.4, 0.6, 0.0]) < 0.0);
    }

    #[test]
    fn second_parts_follow_the_occupied_slots_in_slot_order() {
        let splits = Splits::new(10, vec![(7, X_HALF), (2, X_HALF)]).unwrap();
        assert_eq!(splits.len(), 2);
        assert_eq!(splits.primary(), &[2, 7]);
        assert_eq!(splits.of(2, 10).map(|s| s.1), Some(10));
        assert_eq!(splits.of(7, 10).map(|s| s.1), Some(11));
        assert_eq!(splits.of(3, 10), None);
        assert_eq!(splits.part_at(7, 10, [0.9, 0.0, 0.0]), 11);
        assert_eq!(splits.part_at(7, 10, [0.1, 0.0, 0.0]), 7);
        assert_eq!(splits.part_at(3, 10, [0.9, 0.0, 0.0]), 3);
        assert_eq!(Splits::new(10, splits.to_list()).unwrap(), splits);
    }

    #[test]
    fn bad_splits_are_refused_by_name() {
        assert_eq!(
            Splits::new(4, vec![(4, X_HALF)]),
            Err(SplitError::SlotOutOfRange { slot: 4, occupied: 4 })
        );
        assert_eq!(
            Splits::new(4, vec![(1, X_HALF), (1, X_HALF)]),
            Err(SplitError::Duplicate { slot: 1 })
        );
        let flat = SplitPlane { normal: [0.0; 3], offset: 0.0 };
        assert_eq!(Splits::new(4, vec![(0, flat)]), Err(SplitError::Plane { slot: 0 }));
        let nan = SplitPlane { normal: [1.0, 0.0, 0.0], offset: f32::NAN };
        assert_eq!(Splits::new(4, vec![(0, nan)]), Err(SplitError::Plane { slot: 0 }));
        assert!(Splits::new(4, Vec::new()).unwrap().is_empty());
    }
}
