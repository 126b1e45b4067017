//! A small seeded generator for everything that must be reproducible bit for bit.
//!
//! Renderers and fitters that key one generator per pixel, voxel or segment (from a seed and
//! an index) get results that do not depend on how the work is split across threads. SplitMix64
//! is enough for that: one 64-bit state, full period, and well-mixed outputs even for
//! consecutive seeds, which is what keyed streams feed it.

/// SplitMix64 (Steele, Lea, Flood 2014).
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// The generator whose state is `seed`. Every seed, 0 included, gives the full period and
    /// the same sequence as the reference implementation (Vigna's `splitmix64.c`).
    #[must_use]
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// The next 64 uniformly distributed bits; the other draws are built on it.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }

    /// The generator of draw `index` of stream `stream` under `seed`: one independent stream
    /// per voxel, segment or pixel, so that results do not depend on how work is split between
    /// threads.
    #[must_use]
    pub fn keyed(seed: u64, stream: u64, index: u64) -> Self {
        let mut mix = SplitMix64::new(seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let base = mix.next_u64();
        SplitMix64::new(base ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03))
    }
}

#[cfg(test)]
mod tests {
    use super::SplitMix64;

    /// The first outputs for seed 0 of the reference implementation (Vigna's `splitmix64.c`).
    #[test]
    fn matches_the_reference_sequence() {
        let mut r = SplitMix64::new(0);
        assert_eq!(r.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(r.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(r.next_u64(), 0x06c4_5d18_8009_454f);
    }

    /// Keyed streams are reproducible, and neighbouring keys give unrelated streams.
    #[test]
    fn keyed_streams_are_distinct_and_repeatable() {
        let first = |seed, stream, index| SplitMix64::keyed(seed, stream, index).next_u64();
        assert_eq!(first(1, 2, 3), first(1, 2, 3));
        let mut seen =
            [first(1, 2, 3), first(1, 2, 4), first(1, 3, 3), first(2, 2, 3), first(1, 3, 2)];
        seen.sort_unstable();
        assert!(seen.windows(2).all(|w| w[0] != w[1]), "{seen:x?}");
    }
}
