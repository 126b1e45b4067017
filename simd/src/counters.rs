//! Traversal counters: how many cells a ray stepped through and how many payload bytes it read.
//!
//! The marchers are generic over [`Counter`]. [`NoCounter`] is zero-sized and its methods are
//! empty and `#[inline(always)]`, so the uncounted marchers compile to the same code as if the
//! counting calls were not there (no branch, no memory); [`Counts`] adds them up. Counting is
//! per lane mask so one trait serves the scalar path (mask `1`) and packets (one bit per lane).
//!
//! What is counted (the paper's Table 1 counts "bytes of non-empty voxel data read"):
//! - `payload_bytes`: 4 bytes per non-constant channel read, per occupied voxel whose payload
//!   was read (`sigma_t`, `gamma`, and the six SGGX entries of grids that carry them). Masks,
//!   the brick table and constant channels are not counted (they are index, not voxel data).
//!   Exponential mode reads no `gamma`.
//! - `occupied_voxels`: payload reads (occupied voxels visited by the DDA; in fixed-step mode,
//!   occupied corners read by the trilinear lookups).
//! - `voxel_steps`: DDA iterations inside occupied bricks (one mask-bit test each), or samples
//!   evaluated by the fixed-step marcher.
//! - `brick_steps`: DDA iterations that crossed a whole empty brick (or, when marching, a
//!   skipped brick cell).

/// Receives counting events for the lanes set in a bit mask (bit `i` = lane `i`; the scalar
/// marchers pass `1`).
pub trait Counter {
    /// DDA iterations at voxel level (or fixed-step samples) for the lanes in `lanes`.
    fn voxel_steps(&mut self, lanes: u32);
    /// DDA iterations at brick level (a whole empty brick crossed) for the lanes in `lanes`.
    fn brick_steps(&mut self, lanes: u32);
    /// One occupied voxel's payload read by each lane in `lanes`, `bytes` bytes each.
    fn payload(&mut self, lanes: u32, bytes: u32);
}

/// Counts nothing and costs nothing: every method is empty and inlined away.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NoCounter;

impl Counter for NoCounter {
    #[inline(always)]
    fn voxel_steps(&mut self, _lanes: u32) {}
    #[inline(always)]
    fn brick_steps(&mut self, _lanes: u32) {}
    #[inline(always)]
    fn payload(&mut self, _lanes: u32, _bytes: u32) {}
}

/// Totals over every lane (and every ray) that reported to it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    /// Voxel-level DDA iterations (mask-bit tests), or fixed-step samples evaluated.
    pub voxel_steps: u64,
    /// Brick-level DDA iterations (empty bricks crossed), or skipped cells when marching.
    pub brick_steps: u64,
    /// Occupied voxels whose payload was read.
    pub occupied_voxels: u64,
    /// Payload bytes read: per occupied voxel read, the stored width of each channel read per
    /// voxel (4 bytes at `f32`, 1 or 2 for compact codes).
    pub payload_bytes: u64,
}

impl Counts {
    /// All DDA iterations: voxel plus brick steps.
    #[must_use]
    pub fn steps(&self) -> u64 {
        self.voxel_steps + self.brick_steps
    }
    /// Adds another set of counts to this one.
    pub fn add(&mut self, other: &Counts) {
        self.voxel_steps += other.voxel_steps;
        self.brick_steps += other.brick_steps;
        self.occupied_voxels += other.occupied_voxels;
        self.payload_bytes += other.payload_bytes;
    }
}

impl Counter for Counts {
    #[inline(always)]
    fn voxel_steps(&mut self, lanes: u32) {
        self.voxel_steps += u64::from(lanes.count_ones());
    }
    #[inline(always)]
    fn brick_steps(&mut self, lanes: u32) {
        self.brick_steps += u64::from(lanes.count_ones());
    }
    #[inline(always)]
    fn payload(&mut self, lanes: u32, bytes: u32) {
        let n = u64::from(lanes.count_ones());
        self.occupied_voxels += n;
        self.payload_bytes += n * u64::from(bytes);
    }
}

/// A counter the batch functions ([`crate::march::transmittance_many_counted`],
/// [`crate::march::sample_many_counted`]) can split across `rayon` tasks: each task counts into
/// its own `Self::default()`, and the tasks' counters are merged into the caller's.
pub trait BatchCounter: Counter + Default + Send {
    /// Adds the events `other` received to this counter.
    fn merge(&mut self, other: Self);
}

impl BatchCounter for NoCounter {
    #[inline(always)]
    fn merge(&mut self, _other: Self) {}
}

impl BatchCounter for Counts {
    #[inline]
    fn merge(&mut self, other: Self) {
        self.add(&other);
    }
}

/// Separate [`Counts`] for each of the eight lanes of a packet (per-ray counts from packets).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LaneCounts(pub [Counts; 8]);

impl LaneCounts {
    #[inline(always)]
    fn each(&mut self, lanes: u32, mut f: impl FnMut(&mut Counts)) {
        let mut m = lanes & 0xff;
        while m != 0 {
            let lane = m.trailing_zeros() as usize;
            m &= m - 1;
            if let Some(c) = self.0.get_mut(lane) {
                f(c);
            }
        }
    }
}

impl Counter for LaneCounts {
    #[inline(always)]
    fn voxel_steps(&mut self, lanes: u32) {
        self.each(lanes, |c| c.voxel_steps += 1);
    }
    #[inline(always)]
    fn brick_steps(&mut self, lanes: u32) {
        self.each(lanes, |c| c.brick_steps += 1);
    }
    #[inline(always)]
    fn payload(&mut self, lanes: u32, bytes: u32) {
        self.each(lanes, |c| {
            c.occupied_voxels += 1;
            c.payload_bytes += u64::from(bytes);
        });
    }
}
