//! Marching a compactly stored grid reads the compact values themselves: its results equal,
//! bit for bit, those of the `f32` grid holding the decoded values, in every mode, scalar and
//! in packets, while the counters report the smaller payload.
#![allow(clippy::unwrap_used, clippy::panic)]

use nonexp_core::rng::SplitMix64;
use nonexp_grid::procedural::random_grid;
use nonexp_grid::{ChannelData, SparseGrid, Storage, SGGX_CHANNELS};
use nonexp_simd::counters::Counts;
use nonexp_simd::march::{count_many, sample, transmittance, transmittance_many, MarchOptions};
use nonexp_simd::packet::transmittance_packet;
use nonexp_simd::Segment;

fn segments(n: usize, seed: u64) -> Vec<Segment> {
    let mut r = SplitMix64::new(seed);
    (0..n)
        .map(|_| Segment::from(core::array::from_fn::<f32, 6, _>(|_| r.uniform(-0.3, 1.3) as f32)))
        .collect()
}

fn all_options() -> Vec<MarchOptions> {
    let mut v = Vec::new();
    for o in [MarchOptions::exact(), MarchOptions::fixed_step(0.02), MarchOptions::fixed_step(0.07)]
    {
        v.push(o);
        v.push(o.exponential());
    }
    v
}

/// A random grid with per-voxel SGGX matrices (`n n^T` of a varying normal).
fn with_sggx(mut grid: SparseGrid) -> SparseGrid {
    let occ = grid.occupied_voxels() as usize;
    let mut r = SplitMix64::new(9);
    let normals: Vec<[f32; 3]> = (0..occ)
        .map(|_| {
            let v: [f32; 3] = core::array::from_fn(|_| r.uniform(-1.0, 1.0) as f32);
            let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
            v.map(|c| c / l)
        })
        .collect();
    let pairs = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];
    for (kind, (a, b)) in SGGX_CHANNELS.into_iter().zip(pairs) {
        grid.add_channel(kind, normals.iter().map(|n| n[a] * n[b]).collect()).unwrap();
    }
    grid
}

fn check(name: &str, grid: &SparseGrid, storage: Storage) {
    let compact = grid.clone().with_storage(storage).unwrap();
    assert!(matches!(compact.sigma_t(), ChannelData::Half(_)), "{name}");
    let decoded = compact.clone().with_storage(Storage::F32).unwrap();
    assert!(matches!(decoded.sigma_t(), ChannelData::PerVoxel(_)), "{name}");
    let segs = segments(400, 3);
    for o in all_options() {
        for (i, s) in segs.iter().enumerate() {
            let (a, b) = (transmittance(&compact, s, &o), transmittance(&decoded, s, &o));
            assert_eq!(a.to_bits(), b.to_bits(), "{name} {o:?} scalar segment {i}: {a} vs {b}");
            let u = 0.3 + 0.4 * (i % 7) as f32 / 7.0;
            assert_eq!(sample(&compact, s, u, &o), sample(&decoded, s, u, &o), "{name} {o:?} {i}");
        }
        for (c, chunk) in segs.chunks(8).enumerate() {
            let a = transmittance_packet(&compact, chunk, &o, &mut Counts::default());
            let b = transmittance_packet(&decoded, chunk, &o, &mut Counts::default());
            for lane in 0..8 {
                assert_eq!(
                    a[lane].to_bits(),
                    b[lane].to_bits(),
                    "{name} {o:?} packet {c} lane {lane}: {} vs {}",
                    a[lane],
                    b[lane]
                );
            }
        }
        let (a, b) =
            (transmittance_many(&compact, &segs, &o), transmittance_many(&decoded, &segs, &o));
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            assert_eq!(x.to_bits(), y.to_bits(), "{name} {o:?} stream segment {i}");
        }
    }
}

#[test]
fn compact_grids_march_as_their_decoded_values() {
    check("random", &random_grid(20, 0.3, 5), Storage::Compact);
    check("sggx", &with_sggx(random_grid(16, 0.3, 6)), Storage::Compact);
    check("sggx 8-bit", &with_sggx(random_grid(16, 0.3, 6)), Storage::Compact8);
}

/// Bytes per occupied voxel read: sigma_t 2 (half) and gamma 1 (8 bits) against 4 + 4; the
/// SGGX entries add 6 x 2 (or 6 x 1) against 6 x 4.
#[test]
fn counters_report_the_compact_payload() {
    let segs = segments(300, 4);
    let o = MarchOptions::exact();
    for (grid, f32_bytes, compact_bytes, compact8_bytes) in
        [(random_grid(20, 0.3, 5), 8, 3, 3), (with_sggx(random_grid(16, 0.3, 6)), 32, 15, 9)]
    {
        let full = count_many(&grid, &segs, &o);
        assert!(full.occupied_voxels > 0);
        assert_eq!(full.payload_bytes, f32_bytes * full.occupied_voxels);
        for (storage, bytes) in
            [(Storage::Compact, compact_bytes), (Storage::Compact8, compact8_bytes)]
        {
            let c = count_many(&grid.clone().with_storage(storage).unwrap(), &segs, &o);
            assert_eq!(c.occupied_voxels, full.occupied_voxels, "{storage}");
            assert_eq!(c.payload_bytes, bytes * c.occupied_voxels, "{storage}");
        }
    }
}
