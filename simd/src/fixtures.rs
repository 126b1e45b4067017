//! Test inputs for the marchers: random segment sets and brute-force `f64` oracles
//! (the `fixtures` feature, for tests, benchmarks and the demo; never a marching path).
//!
//! The procedural grids they run on are `nonexp_grid::fixtures`.

pub mod oracle;

use nonexp_core::rng::SplitMix64;

use crate::segment::Segment;

/// `count` segments with both endpoints uniform in `[-0.3, 1.3]^3` (the peer's random
/// segments): incoherent rays, many of them partly or wholly outside the unit cube.
#[must_use]
pub fn random_segments(count: usize, seed: u64) -> Vec<Segment> {
    let mut rng = SplitMix64::new(seed);
    (0..count)
        .map(|_| {
            Segment::from(core::array::from_fn::<f32, 6, _>(|_| rng.uniform(-0.3, 1.3) as f32))
        })
        .collect()
}
