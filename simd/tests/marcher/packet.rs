//! Packets against the scalar path, lane by lane: coherent camera packets and incoherent random
//! segments, every mode, free-flight sampling, partial packets, and the rayon/serial drivers.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use nonexp_core::rng::SplitMix64;
use nonexp_grid::procedural::random_grid;
use nonexp_grid::procedural::shell;
use nonexp_grid::procedural::shell_exponential;
use nonexp_grid::{GridBuilder, SparseGrid};
use nonexp_simd::camera::Camera;
use nonexp_simd::counters::{Counts, LaneCounts, NoCounter};
use nonexp_simd::march::{
    count_many, sample, sample_counted, sample_many, sample_many_counted, transmittance,
    transmittance_counted, transmittance_many, transmittance_many_counted, FreeFlight,
    MarchOptions,
};
use nonexp_simd::packet::{sample_packet, transmittance_packet};
use nonexp_simd::segment::random_segments;
use nonexp_simd::Segment;

/// Lane vs scalar tolerance on T. Both paths visit the same voxels with bitwise the same
/// pieces and depths; they differ only in the step: the scalar f32 API works in f64 and
/// rounds once, the lanes work in f32 (within 2.5 units of 2^-24 per step, `lanes.rs`), so a
/// ray with k flushes differs by up to ~2.5 k 2^-24. Measured: below 1e-6.
const LANE_TOL: f32 = 4e-6;

fn all_options() -> Vec<MarchOptions> {
    vec![
        MarchOptions::exact(),
        MarchOptions::exact().exponential(),
        MarchOptions::fixed_step(0.5),
        MarchOptions::fixed_step(0.5).exponential(),
        MarchOptions::fixed_step(2.0),
    ]
}

/// `grid` with an SGGX matrix of its own in every voxel: `(1 - k) n n^T + k I / 3` for a random
/// unit normal `n` and `k` in `[0.05, 1]` (a valid, positive definite `S`). Without
/// `off_diagonal` the normals are axes, so the off-diagonal entries are 0 and stored once.
pub(crate) fn with_random_matrices(
    mut grid: SparseGrid,
    seed: u64,
    off_diagonal: bool,
) -> SparseGrid {
    let mut r = SplitMix64::new(seed);
    let occ = grid.occupied_voxels() as usize;
    let mut m: [Vec<f32>; 6] = Default::default();
    for _ in 0..occ {
        let n = if off_diagonal {
            let v: [f64; 3] = core::array::from_fn(|_| r.uniform(-1.0, 1.0));
            let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
            v.map(|c| c / len)
        } else {
            let mut v = [0.0; 3];
            v[(r.uniform(0.0, 3.0) as usize).min(2)] = 1.0;
            v
        };
        let k = r.uniform(0.05, 1.0);
        let entry = |a: usize, b: usize| {
            let identity = if a == b { k / 3.0 } else { 0.0 };
            ((1.0 - k) * n[a] * n[b] + identity) as f32
        };
        for (c, (a, b)) in [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)].into_iter().enumerate()
        {
            m[c].push(entry(a, b));
        }
    }
    for (kind, values) in nonexp_grid::SGGX_CHANNELS.into_iter().zip(m) {
        grid.add_channel(kind, values).unwrap();
    }
    grid
}

fn cases() -> Vec<(&'static str, SparseGrid, Vec<Segment>)> {
    let cam = Camera::default().segments(96, 60);
    let cam_sggx = cam.clone();
    vec![
        ("shell64 camera (coherent)", shell(64), cam.clone()),
        ("shell64 exp-only camera", shell_exponential(64), cam),
        ("random24 random (incoherent)", random_grid(24, 0.4, 7), random_segments(4000, 5)),
        ("shell64 random (incoherent)", shell(64), random_segments(4000, 6)),
        (
            "random13 placed random",
            random_grid(13, 0.5, 3).with_placement([0.1, -0.2, 0.05], 0.09).unwrap(),
            random_segments(3000, 7),
        ),
        (
            "random24 SGGX random (incoherent)",
            with_random_matrices(random_grid(24, 0.4, 7), 31, true),
            random_segments(4000, 8),
        ),
        ("shell64 axis-aligned SGGX camera", with_random_matrices(shell(64), 32, false), cam_sggx),
    ]
}

#[test]
fn packets_match_scalar_lane_by_lane() {
    for (name, grid, segs) in cases() {
        for options in all_options() {
            let mut worst = 0.0f32;
            for chunk in segs.chunks(8) {
                let t = transmittance_packet(&grid, chunk, &options, &mut NoCounter);
                for (lane, seg) in chunk.iter().enumerate() {
                    let want = transmittance(&grid, seg, &options);
                    let err = (t[lane] - want).abs();
                    assert!(
                        err <= LANE_TOL,
                        "{name} {options:?} {seg:?}: lane {} vs scalar {want}",
                        t[lane]
                    );
                    worst = worst.max(err);
                }
            }
            println!("{name} {options:?}: max |lane - scalar| = {worst:.2e}");
        }
    }
}

#[test]
fn packet_counts_equal_scalar_counts_per_lane() {
    // Same voxels visited, same payload read, lane by lane (a stronger check than T).
    for (name, grid, segs) in cases() {
        for options in [
            MarchOptions::exact(),
            MarchOptions::exact().exponential(),
            MarchOptions::fixed_step(0.7),
        ] {
            for chunk in segs.chunks(8).step_by(3) {
                let mut lanes = LaneCounts::default();
                let _ = transmittance_packet(&grid, chunk, &options, &mut lanes);
                for (lane, seg) in chunk.iter().enumerate() {
                    let mut c = Counts::default();
                    let _ = transmittance_counted(&grid, seg, &options, &mut c);
                    assert_eq!(lanes.0[lane], c, "{name} {options:?} {seg:?}");
                }
            }
        }
    }
}

#[test]
fn packet_sampling_matches_scalar_lane_by_lane() {
    for (name, grid, segs) in cases() {
        for options in [
            MarchOptions::exact(),
            MarchOptions::exact().exponential(),
            MarchOptions::fixed_step(0.5),
        ] {
            let mut rng = SplitMix64::new(9);
            let us: Vec<f32> = (0..segs.len()).map(|_| rng.uniform(0.01, 0.99) as f32).collect();
            let (mut worst, mut events) = (0.0f32, 0);
            for (chunk, u) in segs.chunks(8).zip(us.chunks(8)) {
                let got = sample_packet(&grid, chunk, u, &options, &mut NoCounter);
                for (lane, seg) in chunk.iter().enumerate() {
                    let want = sample(&grid, seg, u[lane], &options);
                    match (got[lane], want) {
                        (Some(g), Some(w)) => {
                            events += 1;
                            assert_eq!(
                                g.voxel, w.voxel,
                                "{name} {options:?} {seg:?} u={}",
                                u[lane]
                            );
                            worst = worst.max((g.distance - w.distance).abs());
                        }
                        (None, None) => {}
                        (g, w) => panic!(
                            "{name} {options:?} {seg:?} u={}: lane {g:?} vs scalar {w:?}",
                            u[lane]
                        ),
                    }
                }
            }
            println!(
                "{name} {options:?}: {events} events, max |distance lane - scalar| = {worst:.2e}"
            );
            // Distances are differences of f32 depths divided by sigma: a few ulp of the segment
            // length (<= 4 world units here); measured 1.7e-5 worst (fixed steps, sigma 0.1).
            // segment length (<= 4 world units here).
            assert!(worst < 5e-5, "{name} {options:?}: {worst:e}");
            assert!(events > 50, "{name}");
        }
    }
}

#[test]
fn partial_packets_leave_padding_lanes_inert() {
    let grid = random_grid(24, 0.4, 7);
    let segs = random_segments(7, 8);
    for options in all_options() {
        for live in 0..=7 {
            let t = transmittance_packet(&grid, &segs[..live], &options, &mut NoCounter);
            for lane in 0..8 {
                if lane < live {
                    assert!(
                        (t[lane] - transmittance(&grid, &segs[lane], &options)).abs() <= LANE_TOL
                    );
                } else {
                    assert_eq!(t[lane], 1.0, "padding lane {lane} of {live}");
                }
            }
            let mut lanes = LaneCounts::default();
            let _ = transmittance_packet(&grid, &segs[..live], &options, &mut lanes);
            assert!(
                lanes.0[live..].iter().all(|c| *c == Counts::default()),
                "padding lanes counted"
            );
            let us = vec![0.3f32; live];
            let f = sample_packet(&grid, &segs[..live], &us, &options, &mut NoCounter);
            assert!(f[live..].iter().all(Option::is_none));
            let mut c = Counts::default();
            let _ = sample_packet(&grid, &segs[..live], &us, &options, &mut c);
            let mut scalar = Counts::default();
            for (s, u) in segs[..live].iter().zip(&us) {
                let _ = sample_counted(&grid, s, *u, &options, &mut scalar);
            }
            assert_eq!(c, scalar);
        }
    }
    // Mixed invalid lanes: NaN where the scalar path gives NaN, others unaffected.
    let mut mixed = random_segments(8, 9);
    mixed[2].start[0] = f32::NAN;
    mixed[5].end[1] = f32::INFINITY;
    let t = transmittance_packet(&grid, &mixed, &MarchOptions::exact(), &mut NoCounter);
    for (lane, seg) in mixed.iter().enumerate() {
        let want = transmittance(&grid, seg, &MarchOptions::exact());
        assert!(
            want.is_nan() == t[lane].is_nan()
                && (want.is_nan() || (want - t[lane]).abs() <= LANE_TOL)
        );
    }
}

/// The bits of a free flight, so that batches compare bit for bit.
fn flight_bits(f: &Option<FreeFlight>) -> Option<(u32, [u32; 3])> {
    f.map(|f| (f.distance.to_bits(), f.voxel))
}

#[test]
fn counted_batches_equal_uncounted_batches_and_the_scalar_path() {
    let grid = shell(48);
    // 1003 = 125 packets and a tail of 3, spread over tasks of 512 rays with a tail of its own.
    let segs = random_segments(1003, 21);
    let mut rng = SplitMix64::new(22);
    let us: Vec<f32> = (0..segs.len()).map(|_| rng.uniform(0.01, 0.99) as f32).collect();
    for base in [MarchOptions::exact(), MarchOptions::exact().exponential()]
        .into_iter()
        .chain([MarchOptions::fixed_step(0.7)])
    {
        for options in [base, base.one_thread(), base.scalar(), base.scalar().one_thread()] {
            let scalar_lanes = options.lanes == nonexp_simd::march::Lanes::Scalar;
            let plain = transmittance_many(&grid, &segs, &options);
            let (mut t, mut counts) = (vec![0.0; segs.len()], Counts::default());
            transmittance_many_counted(&grid, &segs, &options, &mut t, &mut counts);
            let mut t_uncounted = vec![0.0; segs.len()];
            transmittance_many_counted(&grid, &segs, &options, &mut t_uncounted, &mut NoCounter);
            let (mut want_counts, mut lane) = (Counts::default(), 0);
            for (chunk, got) in segs.chunks(8).zip(t.chunks(8)) {
                let packet = transmittance_packet(&grid, chunk, &options, &mut NoCounter);
                for (i, seg) in chunk.iter().enumerate() {
                    let want = transmittance_counted(&grid, seg, &options, &mut want_counts);
                    let (g, p) = (got[i], plain[lane]);
                    assert_eq!(g.to_bits(), p.to_bits(), "{options:?} {seg:?}: {g} vs {p}");
                    assert_eq!(g.to_bits(), t_uncounted[lane].to_bits(), "{options:?} {seg:?}");
                    if scalar_lanes {
                        assert_eq!(g.to_bits(), want.to_bits(), "{options:?} {seg:?}");
                    } else {
                        assert_eq!(g.to_bits(), packet[i].to_bits(), "{options:?} {seg:?}");
                        assert!((g - want).abs() <= LANE_TOL, "{options:?} {seg:?}: {g} {want}");
                    }
                    lane += 1;
                }
            }
            assert_eq!(counts, want_counts, "{options:?}");
            assert_eq!(count_many(&grid, &segs, &options), want_counts, "{options:?}");

            let plain = sample_many(&grid, &segs, &us, &options);
            let (mut f, mut counts) = (vec![None; segs.len()], Counts::default());
            sample_many_counted(&grid, &segs, &us, &options, &mut f, &mut counts);
            let mut want_counts = Counts::default();
            for (i, seg) in segs.iter().enumerate() {
                let want = sample_counted(&grid, seg, us[i], &options, &mut want_counts);
                assert_eq!(flight_bits(&f[i]), flight_bits(&plain[i]), "{options:?} {seg:?}");
                if scalar_lanes {
                    assert_eq!(flight_bits(&f[i]), flight_bits(&want), "{options:?} {seg:?}");
                } else {
                    assert_eq!(f[i].map(|f| f.voxel), want.map(|w| w.voxel), "{options:?}");
                }
            }
            for (chunk, (u, got)) in segs.chunks(8).zip(us.chunks(8).zip(f.chunks(8))) {
                if !scalar_lanes {
                    let packet = sample_packet(&grid, chunk, u, &options, &mut NoCounter);
                    assert!(got.iter().zip(&packet).all(|(g, p)| flight_bits(g) == flight_bits(p)));
                }
            }
            assert_eq!(counts, want_counts, "{options:?}");
        }
    }
    // Fewer `u` than segments: the rest have no flight and count nothing.
    let mut f = vec![Some(FreeFlight { distance: 0.0, voxel: [0; 3] }); 20];
    let mut counts = Counts::default();
    sample_many_counted(&grid, &segs[..20], &us[..13], &MarchOptions::exact(), &mut f, &mut counts);
    let mut want_counts = Counts::default();
    for (i, seg) in segs[..13].iter().enumerate() {
        let _ = sample_counted(&grid, seg, us[i], &MarchOptions::exact(), &mut want_counts);
    }
    assert!(f[13..].iter().all(Option::is_none));
    assert_eq!(counts, want_counts);
}

#[test]
fn many_drivers_agree() {
    let grid = shell(48);
    let segs = random_segments(3001, 12);
    let options = MarchOptions::exact();
    let serial = transmittance_many(&grid, &segs, &options.one_thread());
    let parallel = transmittance_many(&grid, &segs, &options);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let pooled = pool.install(|| transmittance_many(&grid, &segs, &options));
    assert_eq!(serial.len(), segs.len());
    // The refilled stream gives each ray exactly its packet result: with gamma per voxel (the
    // payload read in the step phase) and one gamma for the grid (runs fused in the traversal).
    let mut b = GridBuilder::new(48).unwrap();
    for [i, j, k] in grid.occupied_coordinates() {
        b.insert(i, j, k, 20.0, 0.3);
    }
    let uniform = b.build();
    for g in [&grid, &uniform] {
        for options in [
            MarchOptions::exact(),
            MarchOptions::exact().exponential(),
            MarchOptions::fixed_step(0.8),
        ] {
            let stream = transmittance_many(g, &segs, &options.one_thread());
            for (i, chunk) in segs.chunks(8).enumerate() {
                let t = transmittance_packet(g, chunk, &options, &mut NoCounter);
                for (lane, seg) in chunk.iter().enumerate() {
                    let got = stream[8 * i + lane];
                    assert!(
                        got.to_bits() == t[lane].to_bits(),
                        "{options:?} {seg:?}: stream {got} vs packet {}",
                        t[lane]
                    );
                }
            }
        }
    }
    let mut with_bad = segs.clone();
    with_bad[17].start[1] = f32::NAN;
    let t = transmittance_many(&grid, &with_bad, &options.one_thread());
    assert!(t[17].is_nan() && !t[16].is_nan() && !t[18].is_nan());
    assert_eq!(serial, parallel);
    assert_eq!(serial, pooled);
    let us: Vec<f32> =
        (0..segs.len()).map(|i| (i as f32 * 0.618_034).fract().clamp(0.01, 0.99)).collect();
    assert_eq!(
        sample_many(&grid, &segs, &us, &options),
        sample_many(&grid, &segs, &us, &options.one_thread())
    );
}
