//! Throughput on a given grid and segment set (what `nonexp bench --grid G --segments S.csv`
//! runs, side by side with the OpenVDB peer on the same files).

use nonexp_grid::SparseGrid;
use nonexp_simd::counters::Counts;
use nonexp_simd::march::{count_many, transmittance_many, MarchOptions};
use nonexp_simd::reference;
use nonexp_simd::Segment;
use rayon::prelude::*;

use crate::headline::{pool, Timed};
use crate::timing::{alternate, checksum, Variant};

/// What was measured.
#[derive(Clone, Debug)]
pub struct Throughput {
    /// Counts of one pass of the scalar traversal.
    pub counts: Counts,
    /// Voxels of the dense `n^3` box the segments cross: an algorithm-independent count, as the
    /// peer's `dense_voxels_crossed`.
    pub dense_voxels_crossed: u64,
    /// Sum of the transmittances of one single-thread packet pass over all segments: a
    /// checksum to compare with the peer's on the same files.
    pub sum_t: f64,
    /// Largest `|T_packet - T_scalar|` over the segments, the two marchers on one thread each:
    /// zero when the packet path reproduces the scalar one.
    pub max_abs_packet_minus_scalar: f32,
    /// Whether the packet marcher on `threads` threads gave bit-for-bit the transmittances of
    /// the packet marcher on one.
    pub parallel_matches_serial: bool,
    /// `scalar`, `packet` (one thread each), `parallel` and `parallel_warm` (`threads` each),
    /// with the thread count of each.
    pub variants: Vec<(Timed, usize)>,
}

/// Times the scalar marcher and the packet marcher on one thread and the packet marcher on
/// `threads`, `passes` alternating passes each; `parallel_warm` runs right after an untimed
/// parallel pass (steady state: on a VM, waking idle vCPUs can cost about a millisecond per
/// pass, which dominates passes of a few milliseconds).
///
/// # Errors
/// When the thread pool cannot start.
pub fn measure(
    grid: &SparseGrid,
    segs: &[Segment],
    options: &MarchOptions,
    threads: usize,
    passes: u32,
) -> Result<Throughput, String> {
    let pool = pool(threads)?;
    let counts = count_many(grid, segs, options);
    let dense_voxels_crossed: u64 = segs
        .par_iter()
        .map_init(Vec::new, |scratch, s| {
            let mut c = 0u64;
            reference::pieces(grid, s, scratch, |_, _| c += 1);
            c
        })
        .sum();
    let packet = transmittance_many(grid, segs, &options.one_thread());
    let scalar = transmittance_many(grid, segs, &options.scalar().one_thread());
    let parallel = pool.install(|| transmittance_many(grid, segs, options));
    let max_abs_packet_minus_scalar =
        packet.iter().zip(&scalar).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    let parallel_matches_serial =
        parallel.iter().zip(&packet).all(|(a, b)| a.to_bits() == b.to_bits());
    let sum_t = checksum(&packet);
    let mut v = [
        Variant::new("scalar", || {
            checksum(&transmittance_many(grid, segs, &options.scalar().one_thread()))
        }),
        Variant::new("packet", || checksum(&transmittance_many(grid, segs, &options.one_thread()))),
        Variant::new("parallel", || {
            checksum(&pool.install(|| transmittance_many(grid, segs, options)))
        }),
        Variant::new("parallel_warm", || {
            checksum(&pool.install(|| transmittance_many(grid, segs, options)))
        })
        .warm(),
    ];
    alternate(&mut v, passes);
    let variants =
        v.iter().zip([1, 1, threads, threads]).map(|(var, th)| (Timed::from(var), th)).collect();
    Ok(Throughput {
        counts,
        dense_voxels_crossed,
        sum_t,
        max_abs_packet_minus_scalar,
        parallel_matches_serial,
        variants,
    })
}
