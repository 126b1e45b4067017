//! What a march computes, and how a batch of segments is spread over lanes and threads.

/// How the segment is integrated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// Voxel DDA with exact segment lengths (nearest-neighbour field).
    Exact,
    /// Fixed steps of this many voxel lengths, trilinear samples at step midpoints.
    FixedStep(f32),
}

/// Where the segments of a batch run: the calling thread, or the current `rayon` pool (the
/// global one, or the one the call is made from inside, e.g. in `ThreadPool::install`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Threads {
    /// Chunks of [`RAYS_PER_TASK`](crate::march::RAYS_PER_TASK) segments as tasks of the
    /// current pool, their counters merged at the end.
    Pool,
    /// The whole batch on the calling thread, in order.
    One,
}

/// How the segments of a batch are marched: eight per packet, or one at a time on the scalar
/// reference path (for comparisons; the results agree within a few ulp).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lanes {
    /// The 8-lane packet marcher: transmittance in refilled streams (a lane whose segment ends
    /// takes the next one), free flights eight consecutive segments per packet.
    Packets,
    /// The scalar path of [`transmittance`](crate::march::transmittance) and
    /// [`sample`](crate::march::sample), one segment after another.
    Scalar,
}

/// Options shared by every marcher. `threads` and `lanes` only matter to the batch functions
/// (`transmittance_many`, `sample_many`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarchOptions {
    /// How each segment is integrated: exact DDA or fixed trilinear steps.
    pub mode: Mode,
    /// Beer-Lambert instead of the non-exponential model (`gamma` ignored).
    pub exponential: bool,
    /// In [`Mode::FixedStep`], jump over brick cells where every sample is zero. Skipping is
    /// exact; turning it off exists to show that in tests.
    pub skip_empty: bool,
    /// Where a batch runs: the current `rayon` pool or the calling thread.
    pub threads: Threads,
    /// How a batch is marched: packets of eight or the scalar path.
    pub lanes: Lanes,
}

impl Default for MarchOptions {
    fn default() -> Self {
        MarchOptions::exact()
    }
}

impl MarchOptions {
    /// Exact DDA, non-exponential, packets across the current pool.
    #[must_use]
    pub const fn exact() -> Self {
        MarchOptions {
            mode: Mode::Exact,
            exponential: false,
            skip_empty: true,
            threads: Threads::Pool,
            lanes: Lanes::Packets,
        }
    }
    /// Fixed-step trilinear marching with steps of `step` voxel lengths, non-exponential.
    #[must_use]
    pub const fn fixed_step(step: f32) -> Self {
        MarchOptions { mode: Mode::FixedStep(step), ..MarchOptions::exact() }
    }
    /// [`MarchOptions::fixed_step`] for a step from outside the program (a binding's
    /// argument): `None` unless `step` is finite and positive, since a step of zero, a negative
    /// or a NaN one never advances and an infinite one samples nothing.
    ///
    /// ```
    /// use nonexp_simd::march::MarchOptions;
    /// assert_eq!(MarchOptions::checked_fixed_step(0.5), Some(MarchOptions::fixed_step(0.5)));
    /// for bad in [0.0, -0.0, -1.0, f32::NAN, f32::INFINITY] {
    ///     assert_eq!(MarchOptions::checked_fixed_step(bad), None, "{bad}");
    /// }
    /// ```
    #[must_use]
    pub fn checked_fixed_step(step: f32) -> Option<Self> {
        (step.is_finite() && step > 0.0).then(|| MarchOptions::fixed_step(step))
    }
    /// The same options in exponential mode.
    #[must_use]
    pub const fn exponential(mut self) -> Self {
        self.exponential = true;
        self
    }
    /// The same options with batches on the calling thread only.
    #[must_use]
    pub const fn one_thread(mut self) -> Self {
        self.threads = Threads::One;
        self
    }
    /// The same options with batches on the scalar reference path.
    #[must_use]
    pub const fn scalar(mut self) -> Self {
        self.lanes = Lanes::Scalar;
        self
    }
    /// The same options without empty-space skipping in fixed-step mode.
    #[must_use]
    pub const fn without_skipping(mut self) -> Self {
        self.skip_empty = false;
        self
    }
}
