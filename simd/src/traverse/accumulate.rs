//! What the traversal feeds: pieces of constant extinction, or fixed-step sample points.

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
