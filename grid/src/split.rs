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
///
/// The file stores the normal in 4 bytes, as octahedral 16-bit codes ([`SplitPlane::codes`]):
/// the planes of a grid are always the ones those codes give ([`Splits::new`] rounds them), so
/// what a fit saw is what its file holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplitPlane {
    /// The normal, in index coordinates; finite and not zero, of any length (a grid's planes
    /// are scaled to `|n_x| + |n_y| + |n_z| = 1`, [`SplitPlane::stored`]).
    pub normal: [f32; 3],
    /// The plane is where `normal . u == offset`; `u` runs over `[0, 1]^3` inside the voxel.
    pub offset: f32,
}

/// Steps of an octahedral code per unit, a power of two so that codes decode exactly and the
/// planes of axis-aligned and diagonal faces are stored without rounding (a direction to about
/// 6e-5 rad otherwise).
const OCTAHEDRAL_SCALE: f32 = 16384.0;

/// `+1` for `+0` and above, else `-1` (`signum` gives `-1` for `-0`).
fn sign(x: f32) -> f32 {
    if x >= 0.0 {
        1.0
    } else {
        -1.0
    }
}

impl SplitPlane {
    /// The octahedral codes of the normal's direction, and the offset as it is: what the file
    /// holds. Exact for the planes of a grid, which [`SplitPlane::stored`] made (their normals
    /// are what codes give); `None` for an invalid plane.
    #[must_use]
    pub fn codes(&self) -> Option<([i16; 2], f32)> {
        if !self.is_valid() {
            return None;
        }
        let l1 = self.normal.iter().map(|c| c.abs()).sum::<f32>();
        let [x, y, z] = self.normal.map(|c| c / l1);
        let (u, v) =
            if z < 0.0 { ((1.0 - y.abs()) * sign(x), (1.0 - x.abs()) * sign(y)) } else { (x, y) };
        let code = |t: f32| {
            (t * OCTAHEDRAL_SCALE).round().clamp(-OCTAHEDRAL_SCALE, OCTAHEDRAL_SCALE) as i16
        };
        Some(([code(u), code(v)], self.offset))
    }

    /// The plane of octahedral `codes` and `offset` (as [`SplitPlane::codes`] gives them).
    #[must_use]
    pub fn from_codes(codes: [i16; 2], offset: f32) -> SplitPlane {
        let [u, v] = codes.map(|c| f32::from(c.clamp(-16384, 16384)) / OCTAHEDRAL_SCALE);
        let z = 1.0 - u.abs() - v.abs();
        let (x, y) =
            if z < 0.0 { ((1.0 - v.abs()) * sign(u), (1.0 - u.abs()) * sign(v)) } else { (u, v) };
        SplitPlane { normal: [x, y, z], offset }
    }

    /// The plane the file can hold nearest to this one, scaled to `|n_x| + |n_y| + |n_z| = 1`
    /// (`None` for an invalid plane, or an offset that overflows when scaled).
    #[must_use]
    pub fn stored(&self) -> Option<SplitPlane> {
        let (codes, offset) = self.codes()?;
        if SplitPlane::from_codes(codes, offset) == *self {
            return Some(*self); // already stored: rounding again must not move it
        }
        let offset = offset / self.normal.iter().map(|c| c.abs()).sum::<f32>();
        offset.is_finite().then(|| SplitPlane::from_codes(codes, offset))
    }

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
    SlotOutOfRange {
        /// The slot named.
        slot: u32,
        /// The grid's occupied voxels: valid slots are `0..occupied`.
        occupied: u32,
    },
    /// Two splits name the same slot.
    Duplicate {
        /// The slot named twice.
        slot: u32,
    },
    /// A plane is not finite, has a zero normal, or its offset overflows when scaled.
    Plane {
        /// The slot whose plane is refused.
        slot: u32,
    },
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
    /// The splits of a grid with `occupied` voxels; `list` in any order. Each plane becomes the
    /// nearest one the file holds ([`SplitPlane::stored`]).
    pub fn new(occupied: u32, mut list: Vec<(u32, SplitPlane)>) -> Result<Splits, SplitError> {
        if list.is_empty() {
            return Ok(Splits::default());
        }
        list.sort_by_key(|&(slot, _)| slot);
        let mut of_slot = vec![NOT_SPLIT; occupied as usize];
        for (index, &(slot, _)) in list.iter().enumerate() {
            let Some(entry) = of_slot.get_mut(slot as usize) else {
                return Err(SplitError::SlotOutOfRange { slot, occupied });
            };
            if *entry != NOT_SPLIT {
                return Err(SplitError::Duplicate { slot });
            }
            *entry = index as u32;
        }
        for (slot, plane) in &mut list {
            *plane = plane.stored().ok_or(SplitError::Plane { slot: *slot })?;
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
    /// Whether no voxel is split: then every per-voxel channel holds one value per occupied
    /// voxel and the index is empty.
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
    /// The planes, split `i`'s at `planes()[i]`, as the file holds them
    /// ([`SplitPlane::stored`]).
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
    /// Bytes of the index in memory (the per-slot table, first slots and planes).
    #[must_use]
    pub fn index_bytes(&self) -> usize {
        4 * self.of_slot.len() + (4 + core::mem::size_of::<SplitPlane>()) * self.primary.len()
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
    fn stored_planes_keep_their_side_and_round_trip_their_codes() {
        let mut r = 0x9e37_79b9_u32;
        let mut next = || {
            r ^= r << 13;
            r ^= r >> 17;
            r ^= r << 5;
            (r as f32 / u32::MAX as f32) * 2.0 - 1.0
        };
        for _ in 0..20_000 {
            let plane = SplitPlane { normal: [next(), next(), next()], offset: next() };
            let stored = plane.stored().unwrap();
            let (codes, offset) = stored.codes().unwrap();
            assert_eq!(SplitPlane::from_codes(codes, offset), stored, "{plane:?}");
            assert_eq!(stored.stored(), Some(stored), "storing is idempotent: {plane:?}");
            // The same plane, to the codes' resolution: points well off it keep their side.
            let l1 = plane.normal.iter().map(|c| c.abs()).sum::<f32>();
            for _ in 0..4 {
                let u = [next(), next(), next()].map(|c| 0.5 + 0.5 * c);
                let d = plane.side(u) / l1;
                if d.abs() > 1e-3 {
                    assert_eq!(d > 0.0, stored.side(u) > 0.0, "{plane:?} at {u:?}");
                }
            }
        }
        for axis in [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [-0.0, 0.0, 1.0]] {
            let stored = SplitPlane { normal: axis, offset: 0.5 }.stored().unwrap();
            assert_eq!(stored, SplitPlane { normal: axis, offset: 0.5 }, "axes are exact");
        }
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
