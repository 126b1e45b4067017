//! Eight-lane lookups at per-lane indices for the packet traversal: brick-table entries, words
//! of bricks (mask halves, first slot, prefix counts) and channel values.
//!
//! With AVX2 compiled in (`-C target-feature=+avx2`, as this workspace's builds are; see the
//! README) each lookup is one masked `vpgatherdd`/`vgatherdps`; without it, a loop over the
//! lanes. Which one is chosen by the target features the embedding build compiles with, never
//! by the machine that builds it. Both versions check every index against its slice first and
//! give 0 for lanes that are off or out of range, so the lookups are safe for any input (the
//! grid reader's fuzz target relies on lookups staying in range): the `unsafe` below is the
//! gather instruction alone, on indices already checked.
#![allow(unsafe_code)]

use wide::{f32x8, i32x8, u32x8};

use nonexp_grid::Brick;

/// 32-bit words per [`Brick`] (`repr(C)`: the mask's 16 halves, `first`, 4 words of prefix
/// counts, 4 bytes of padding).
pub(crate) const BRICK_WORDS: i32 = (core::mem::size_of::<Brick>() / 4) as i32;
/// Word of `first` in a brick.
pub(crate) const FIRST_WORD: i32 = (core::mem::offset_of!(Brick, first) / 4) as i32;
/// Word holding `prefix[0]` and `prefix[1]` (then 2, 3 in the next word, and so on).
pub(crate) const PREFIX_WORD: i32 = (core::mem::offset_of!(Brick, prefix) / 4) as i32;
const _: () = assert!(core::mem::offset_of!(Brick, mask) == 0);
const _: () = assert!(core::mem::offset_of!(Brick, first) == 64);
const _: () = assert!(core::mem::offset_of!(Brick, prefix) == 68);
const _: () = assert!(core::mem::size_of::<Brick>() == 4 * BRICK_WORDS as usize);

/// Lanes of `mask` (all-ones lanes, as comparisons give) whose index lies in `0..len`.
#[inline(always)]
fn in_range(mask: f32x8, idx: i32x8, len: usize) -> i32x8 {
    let len = i32::try_from(len).unwrap_or(i32::MAX);
    let m: i32x8 = wide::bytemuck::cast(mask);
    m & !idx.simd_lt(i32x8::splat(0)) & idx.simd_lt(i32x8::splat(len))
}

/// The 32-bit word `w` of a brick (`w < BRICK_WORDS`), as [`brick_words`] reads it.
#[cfg_attr(all(target_arch = "x86_64", target_feature = "avx2", not(test)), allow(dead_code))] // the fallback reads it
#[inline(always)]
fn brick_word(b: &Brick, w: usize) -> u32 {
    match w {
        0..16 => (b.mask[w / 2] >> (32 * (w & 1))) as u32,
        16 => b.first,
        17..21 => {
            let p = 2 * (w - 17);
            u32::from(b.prefix[p]) | u32::from(b.prefix[p + 1]) << 16
        }
        _ => 0,
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
mod imp {
    use core::arch::x86_64::{
        __m256, __m256i, _mm256_mask_i32gather_epi32, _mm256_mask_i32gather_ps, _mm256_setzero_ps,
        _mm256_setzero_si256,
    };

    use wide::{f32x8, i32x8};

    use nonexp_grid::Brick;

    #[inline(always)]
    fn m256i(v: i32x8) -> __m256i {
        wide::bytemuck::cast(v)
    }

    /// `base[idx]` as bits for the lanes in `m`, whose indices are in range.
    #[inline(always)]
    pub fn u32s(base: &[u32], idx: i32x8, m: i32x8) -> i32x8 {
        // SAFETY: every lane set in `m` has `0 <= idx < base.len()` (checked by the caller,
        // `in_range`); lanes not set in `m` are not read.
        let r = unsafe {
            _mm256_mask_i32gather_epi32::<4>(
                _mm256_setzero_si256(),
                base.as_ptr().cast::<i32>(),
                m256i(idx),
                m256i(m),
            )
        };
        wide::bytemuck::cast(r)
    }

    /// Word `idx` of the bricks viewed as one array of 32-bit words, for the lanes in `m`.
    #[inline(always)]
    pub fn brick_words(bricks: &[Brick], idx: i32x8, m: i32x8) -> i32x8 {
        // SAFETY: `Brick` is `repr(C)`, `BRICK_WORDS` words long (asserted at compile time),
        // so the slice is `BRICK_WORDS * len` readable, initialised 32-bit words (the padding
        // word is never indexed: `brick_word` maps it to 0 and callers index words 0..21); every
        // lane set in `m` is in range (checked by the caller).
        let r = unsafe {
            _mm256_mask_i32gather_epi32::<4>(
                _mm256_setzero_si256(),
                bricks.as_ptr().cast::<i32>(),
                m256i(idx),
                m256i(m),
            )
        };
        wide::bytemuck::cast(r)
    }

    /// `base[idx]` for the lanes in `m`, 0 elsewhere.
    #[inline(always)]
    pub fn f32s(base: &[f32], idx: i32x8, m: i32x8) -> f32x8 {
        let mask: __m256 = wide::bytemuck::cast(m);
        // SAFETY: as `u32s`.
        let r = unsafe {
            _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), base.as_ptr(), m256i(idx), mask)
        };
        wide::bytemuck::cast(r)
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
mod imp {
    use wide::{f32x8, i32x8};

    use nonexp_grid::Brick;

    #[inline(always)]
    fn lanes(idx: i32x8, m: i32x8) -> impl Iterator<Item = (usize, usize)> {
        let (idx, m) = (idx.to_array(), m.to_array());
        (0..8).filter(move |&l| m[l] != 0).map(move |l| (l, idx[l] as usize))
    }

    #[inline(always)]
    pub fn u32s(base: &[u32], idx: i32x8, m: i32x8) -> i32x8 {
        let mut out = [0i32; 8];
        for (l, i) in lanes(idx, m) {
            out[l] = base[i] as i32;
        }
        i32x8::new(out)
    }

    #[inline(always)]
    pub fn brick_words(bricks: &[Brick], idx: i32x8, m: i32x8) -> i32x8 {
        let words = super::BRICK_WORDS as usize;
        let mut out = [0i32; 8];
        for (l, i) in lanes(idx, m) {
            out[l] = super::brick_word(&bricks[i / words], i % words) as i32;
        }
        i32x8::new(out)
    }

    #[inline(always)]
    pub fn f32s(base: &[f32], idx: i32x8, m: i32x8) -> f32x8 {
        let mut out = [0.0f32; 8];
        for (l, i) in lanes(idx, m) {
            out[l] = base[i];
        }
        f32x8::new(out)
    }
}

/// `base[idx]` (as `i32` bits) in the lanes of `mask` whose index is in range, 0 elsewhere.
#[inline(always)]
pub(crate) fn u32s(base: &[u32], idx: i32x8, mask: f32x8) -> i32x8 {
    imp::u32s(base, idx, in_range(mask, idx, base.len()))
}

/// Word `idx` of `bricks` viewed as one array of 32-bit words ([`BRICK_WORDS`] per brick, see
/// [`brick_word`]) in the lanes of `mask` whose index is in range, 0 elsewhere.
#[inline(always)]
pub(crate) fn brick_words(bricks: &[Brick], idx: i32x8, mask: f32x8) -> i32x8 {
    let words = bricks.len().saturating_mul(BRICK_WORDS as usize);
    imp::brick_words(bricks, idx, in_range(mask, idx, words))
}

/// `base[idx]` in the lanes of `mask` whose index is in range, 0 elsewhere.
#[inline(always)]
pub(crate) fn f32s(base: &[f32], idx: i32x8, mask: f32x8) -> f32x8 {
    imp::f32s(base, idx, in_range(mask, idx, base.len()))
}

/// Eight population counts of 32-bit lanes (the SWAR bit-slice sum; AVX2 has no vector
/// `popcnt`).
#[inline(always)]
pub(crate) fn popcount(v: i32x8) -> i32x8 {
    let v: u32x8 = wide::bytemuck::cast(v);
    let v = v - ((v >> 1_u32) & u32x8::splat(0x5555_5555));
    let v = (v & u32x8::splat(0x3333_3333)) + ((v >> 2_u32) & u32x8::splat(0x3333_3333));
    let v = (v + (v >> 4_u32)) & u32x8::splat(0x0f0f_0f0f);
    wide::bytemuck::cast((v * u32x8::splat(0x0101_0101)) >> 24_u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ON: f32 = f32::from_bits(u32::MAX);

    #[test]
    fn lookups_match_the_fields_and_read_zero_off_range() {
        let b = Brick {
            mask: core::array::from_fn(|i| 0x0123_4567_89ab_cdef_u64.rotate_left(8 * i as u32)),
            first: 77,
            prefix: core::array::from_fn(|i| 1000 + i as u16),
        };
        let bricks = [b, Brick { first: 5, ..b }];
        // Every word a traversal reads (mask halves, first, prefix pairs) of both bricks.
        for brick in 0..2 {
            for w0 in [0, 8, 13] {
                let idx = i32x8::new(core::array::from_fn(|l| brick * BRICK_WORDS + w0 + l as i32));
                let got = brick_words(&bricks, idx, f32x8::splat(ON)).to_array();
                for (l, g) in got.iter().enumerate() {
                    let w = w0 as usize + l;
                    assert_eq!(
                        *g as u32,
                        brick_word(&bricks[brick as usize], w),
                        "brick {brick} word {w}"
                    );
                }
            }
        }
        assert_eq!(brick_word(&b, 16), 77);
        assert_eq!(brick_word(&b, 17), 1000 | 1001 << 16);
        assert_eq!(brick_word(&b, 1), (b.mask[0] >> 32) as u32);
        // Lanes off, negative or past the end read 0.
        let idx = i32x8::new([-1, 1, 1, 2 * BRICK_WORDS, i32::MAX, i32::MIN, 16, 17]);
        let lanes = f32x8::new([ON, 0.0, ON, ON, ON, ON, ON, ON]);
        let got = brick_words(&bricks, idx, lanes).to_array().map(|g| g as u32);
        assert_eq!(got, [0, 0, brick_word(&b, 1), 0, 0, 0, 77, 1000 | 1001 << 16]);
        let vals = [1.5f32, 2.5, 3.5];
        let got = f32s(&vals, i32x8::new([0, 1, 2, 3, -1, 2, 1, 0]), lanes).to_array();
        assert_eq!(got, [1.5, 0.0, 3.5, 0.0, 0.0, 3.5, 2.5, 1.5]);
        let table = [9u32, u32::MAX, 4];
        let got = u32s(&table, i32x8::new([0, 1, 2, 3, -7, 0, 1, 0]), f32x8::splat(ON)).to_array();
        assert_eq!(got, [9, -1, 4, 0, 0, 9, -1, 9]);
    }

    #[test]
    fn popcount_counts_bits() {
        let xs =
            [0u32, 1, u32::MAX, 0x8000_0000, 0x5555_5555, 0x0123_4567, 0xdead_beef, 0xffff_0000];
        let got = popcount(wide::bytemuck::cast(xs)).to_array();
        assert_eq!(got, xs.map(|x| x.count_ones() as i32));
    }
}
