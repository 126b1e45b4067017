//! The scalar traversal against references written here, independently of the code under test:
//! an f64 "all plane crossings" DDA (as the OpenVDB peer's `check.py`), an f64 dense fixed-step
//! marcher, closed forms from theory, hand-counted counters, and degenerate rays.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use nonexp_core::rng::SplitMix64;
use nonexp_core::sampling::sample_distance;
use nonexp_core::step::step;
use nonexp_grid::procedural::random_grid;
use nonexp_grid::procedural::shell;
use nonexp_grid::{GridBuilder, SparseGrid};
use nonexp_simd::counters::{Counts, LaneCounts, NoCounter};
use nonexp_simd::march::{sample, transmittance, transmittance_counted, MarchOptions, Mode};
use nonexp_simd::packet::transmittance_packet;
use nonexp_simd::segment::random_segments;
use nonexp_simd::traverse::step_bound;
use nonexp_simd::Segment;

/// One piece of the reference: `[t0, t1]` of the segment parameter in voxel `v` (if occupied).
struct Piece {
    t0: f64,
    t1: f64,
    sigma: f64,
    gamma: f64,
    voxel: [i64; 3],
}

/// The segment's endpoints in index space, `(p - origin) / voxel_size` rounded once to f32 as
/// IEEE arithmetic defines it: the one rounding any f32 traversal makes before anything else.
/// The reference starts from these (in f64 from there on) because for a segment lying exactly
/// in a voxel face this rounding alone decides which voxel it is in (a unit-cube grid of n = 24
/// has 1.0 / f32(1/24) = 24.0 in f32 but 23.999999 in f64).
fn index_endpoints(grid: &SparseGrid, seg: &Segment) -> ([f64; 3], [f64; 3]) {
    let (o, vs) = (grid.origin(), grid.voxel_size());
    let a = [0, 1, 2].map(|k| f64::from((seg.start[k] - o[k]) / vs));
    let b = [0, 1, 2].map(|k| f64::from((seg.end[k] - o[k]) / vs));
    (a, b)
}

/// All axis-plane crossings of the segment in f64, sorted; each piece's voxel from its midpoint.
fn reference_pieces(grid: &SparseGrid, seg: &Segment) -> (Vec<Piece>, f64) {
    let n = grid.resolution() as i64;
    let p0 = [0, 1, 2].map(|a| f64::from(seg.start[a]));
    let p1 = [0, 1, 2].map(|a| f64::from(seg.end[a]));
    let len = ((p1[0] - p0[0]).powi(2) + (p1[1] - p0[1]).powi(2) + (p1[2] - p0[2]).powi(2)).sqrt();
    let (a, b) = index_endpoints(grid, seg);
    let mut ts = vec![0.0, 1.0];
    for k in 0..3 {
        if a[k] != b[k] {
            for m in 0..=n {
                let t = (m as f64 - a[k]) / (b[k] - a[k]);
                if t > 0.0 && t < 1.0 {
                    ts.push(t);
                }
            }
        }
    }
    ts.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let mut pieces = Vec::new();
    for w in ts.windows(2) {
        let (t0, t1) = (w[0], w[1]);
        if t1 <= t0 {
            continue;
        }
        let tm = 0.5 * (t0 + t1);
        let v = [0, 1, 2].map(|k| (a[k] + tm * (b[k] - a[k])).floor() as i64);
        if v.iter().any(|&c| c < 0 || c >= n) {
            continue;
        }
        let (s, g) = grid.voxel(v[0] as u32, v[1] as u32, v[2] as u32);
        if s > 0.0 {
            pieces.push(Piece { t0, t1, sigma: f64::from(s), gamma: f64::from(g), voxel: v });
        }
    }
    (pieces, len)
}

/// Reference transmittance: f64 telescoping step per piece (no fusing), or Beer-Lambert.
fn reference_t(grid: &SparseGrid, seg: &Segment, exponential: bool) -> f64 {
    let (pieces, len) = reference_pieces(grid, seg);
    if exponential {
        let depth: f64 = pieces.iter().map(|p| p.sigma * (p.t1 - p.t0) * len).sum();
        return (-depth).exp();
    }
    pieces.iter().fold(1.0, |t, p| step(t, p.sigma * (p.t1 - p.t0) * len, p.gamma))
}

/// Reference free flight: (distance, voxel) where T falls to u, by f64 pieces.
fn reference_sample(
    grid: &SparseGrid,
    seg: &Segment,
    u: f64,
    exponential: bool,
) -> Option<(f64, [i64; 3])> {
    let (pieces, len) = reference_pieces(grid, seg);
    let mut t = 1.0f64;
    for p in pieces {
        let ds = (p.t1 - p.t0) * len;
        let g = if exponential { 1.0 } else { p.gamma };
        if let Some(d) = sample_distance(t, u, p.sigma, g, ds) {
            return Some((p.t0 * len + d, p.voxel));
        }
        t = step(t, p.sigma * ds, g);
    }
    None
}

/// Worst |T - T_ref| over segments, with the segment that gave it.
fn worst(grid: &SparseGrid, segs: &[Segment], options: &MarchOptions) -> (f64, [f32; 6]) {
    let mut out = (0.0, [0.0; 6]);
    for s in segs {
        let got = f64::from(transmittance(grid, s, options));
        let want = reference_t(grid, s, options.exponential);
        let err = (got - want).abs();
        assert!(!err.is_nan(), "NaN for {s:?}: got {got}, want {want}");
        if err > out.0 {
            out = (err, s.to_array());
        }
    }
    out
}

/// The f32 DDA's own rounding: segment parameters are f32 (about 2^-24 relative to the
/// distance from the start), so each piece boundary moves by ~1e-7 world units; with sigma up
/// to 20 per unit length and up to ~70 pieces this is a few 1e-6 in T; the f32 step adds
/// ~2^-24 per flush. Measured maxima: 1.6e-5 (grid placed at (1, -2, 0.5), where the f32
/// index coordinates are coarsest), 6e-6 on the unit cube (printed with --nocapture).
const T_TOL: f64 = 4e-5;

fn placed(grid: SparseGrid, origin: [f32; 3], vs: f32) -> SparseGrid {
    grid.with_placement(origin, vs).unwrap()
}

/// Random segments around a grid placed at `origin` with voxel `vs`: endpoints uniform in the
/// box widened by 30% on each side.
fn segments_around(grid: &SparseGrid, count: usize, seed: u64) -> Vec<Segment> {
    let ext = grid.voxel_size() * grid.resolution() as f32;
    let o = grid.origin();
    random_segments(count, seed)
        .into_iter()
        .map(|s| {
            let s = s.to_array();
            Segment::from(core::array::from_fn::<f32, 6, _>(|i| o[i % 3] + s[i] * ext))
        })
        .collect()
}

/// Hard segments in index space, mapped to world: axis-aligned, in faces, along edges, corner
/// endpoints (voxel and brick corners), diagonals through corners, tiny, zero-length, outside,
/// and each reversed.
fn awkward_segments(grid: &SparseGrid, seed: u64) -> Vec<Segment> {
    let n = grid.resolution() as f64;
    let mut rng = SplitMix64::new(seed);
    let mut idx: Vec<[f64; 6]> = Vec::new();
    let int = |rng: &mut SplitMix64, lo: f64, hi: f64| (rng.uniform(lo, hi + 1.0)).floor();
    for _ in 0..300 {
        // axis-aligned, generic position
        let p: [f64; 3] = core::array::from_fn(|_| rng.uniform(-0.3 * n, 1.3 * n));
        let mut q = p;
        q[(rng.next_u64() % 3) as usize] += rng.uniform(-1.2 * n, 1.2 * n);
        idx.push([p[0], p[1], p[2], q[0], q[1], q[2]]);
    }
    for _ in 0..300 {
        // in voxel faces (one integer coordinate) or along edges (two)
        let ax = (rng.next_u64() % 3) as usize;
        let mut p: [f64; 3] = core::array::from_fn(|_| int(&mut rng, 0.0, n));
        if rng.next_f64() < 0.5 {
            let other = (ax + 1 + (rng.next_u64() % 2) as usize) % 3;
            p[other] = rng.uniform(0.0, n);
        }
        p[ax] = rng.uniform(-0.3 * n, 1.3 * n);
        let mut q = p;
        q[ax] = rng.uniform(-0.3 * n, 1.3 * n);
        idx.push([p[0], p[1], p[2], q[0], q[1], q[2]]);
    }
    for _ in 0..300 {
        // endpoints on voxel corners, half of them on brick corners
        let brick = rng.next_f64() < 0.5;
        let corner = |rng: &mut SplitMix64| -> [f64; 3] {
            core::array::from_fn(|_| {
                if brick {
                    8.0 * int(rng, -1.0, (n / 8.0).ceil())
                } else {
                    int(rng, -3.0, n + 3.0)
                }
            })
        };
        let p = corner(&mut rng);
        let q = if rng.next_f64() < 0.5 {
            corner(&mut rng)
        } else {
            core::array::from_fn(|_| rng.uniform(-0.3 * n, 1.3 * n))
        };
        idx.push([p[0], p[1], p[2], q[0], q[1], q[2]]);
    }
    for _ in 0..200 {
        // diagonals through corners (three simultaneous crossings at every step)
        let p: [f64; 3] = core::array::from_fn(|_| int(&mut rng, 0.0, n - 1.0));
        let k = int(&mut rng, 1.0, 12.0);
        let s: [f64; 3] = core::array::from_fn(|_| if rng.next_f64() < 0.5 { -k } else { k });
        idx.push([p[0], p[1], p[2], p[0] + s[0], p[1] + s[1], p[2] + s[2]]);
    }
    for _ in 0..200 {
        // tiny (a thousandth of a voxel to a third), inside the grid
        let p: [f64; 3] = core::array::from_fn(|_| rng.uniform(0.0, n));
        let scale = 10f64.powf(rng.uniform(-3.0, -0.5));
        let q: [f64; 3] = core::array::from_fn(|i| p[i] + scale * rng.uniform(-1.0, 1.0));
        idx.push([p[0], p[1], p[2], q[0], q[1], q[2]]);
    }
    let m = n / 2.0;
    idx.push([m, m, m, m, m, m]); // zero length
    idx.push([-2.0, -2.0, -2.0, -1.0, 1.2 * n, 0.3 * n]); // outside
    idx.push([n, 0.3 * n, 0.3 * n, 1.2 * n, 0.7 * n, 0.3 * n]); // from the far face outward
    idx.push([0.0, 0.0, 0.0, n, n, n]); // main diagonal, corner to corner
    idx.push([n, n, n, 0.0, 0.0, 0.0]);
    let vs = grid.voxel_size();
    let o = grid.origin();
    let mut out: Vec<Segment> = idx
        .iter()
        .map(|s| {
            Segment::from(core::array::from_fn::<f32, 6, _>(|i| {
                (f64::from(o[i % 3]) + s[i] * f64::from(vs)) as f32
            }))
        })
        .collect();
    let reversed: Vec<Segment> = out.iter().map(|s| Segment::new(s.end, s.start)).collect();
    out.extend(reversed);
    out
}

fn test_grids() -> Vec<(&'static str, SparseGrid)> {
    vec![
        ("random24 unit cube", random_grid(24, 0.4, 7)),
        ("random13 (n % 8 != 0) placed", placed(random_grid(13, 0.5, 11), [-0.3, 0.1, 2.0], 0.07)),
        ("random37 sparse placed", placed(random_grid(37, 0.05, 12), [1.0, -2.0, 0.5], 0.03)),
        ("random16 power-of-two voxel", placed(random_grid(16, 0.4, 13), [-1.0, 0.0, 0.5], 0.0625)),
        ("shell40", shell(40)),
    ]
}

#[test]
fn exact_dda_matches_the_f64_crossing_reference() {
    for (name, grid) in test_grids() {
        for exponential in [false, true] {
            let options = MarchOptions { mode: Mode::Exact, exponential, ..MarchOptions::exact() };
            let random = segments_around(&grid, 3000, 99);
            let (err, seg) = worst(&grid, &random, &options);
            println!("{name} exp={exponential}: random max |T - T_ref| = {err:.2e} ({seg:?})");
            assert!(err < T_TOL, "{name} exp={exponential}: {err:e} at {seg:?}");
            let awkward = awkward_segments(&grid, 5);
            let (err, seg) = worst(&grid, &awkward, &options);
            println!("{name} exp={exponential}: awkward max |T - T_ref| = {err:.2e} ({seg:?})");
            assert!(err < T_TOL, "{name} exp={exponential}: {err:e} at {seg:?}");
        }
    }
}

#[test]
fn the_reference_can_fail() {
    // A DDA that put every piece half a voxel off (the OpenVDB transform trap) is caught: shift
    // the grid by half a voxel and compare against the unshifted reference.
    let grid = random_grid(24, 0.4, 7);
    let shifted = grid.clone().with_placement([0.5 / 24.0; 3], 1.0 / 24.0).unwrap();
    let segs = segments_around(&grid, 500, 3);
    let worst = segs
        .iter()
        .map(|s| {
            (f64::from(transmittance(&shifted, s, &MarchOptions::exact()))
                - reference_t(&grid, s, false))
            .abs()
        })
        .fold(0.0, f64::max);
    assert!(worst > 100.0 * T_TOL, "{worst}");
}

/// Length of the part of a world segment inside the box `[lo, hi]^3` (f64 slab test).
fn inside_length(seg: &Segment, lo: f64, hi: f64) -> f64 {
    let p: [f64; 3] = core::array::from_fn(|i| f64::from(seg.start[i]));
    let q: [f64; 3] = core::array::from_fn(|i| f64::from(seg.end[i]));
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        let d = q[k] - p[k];
        if d == 0.0 {
            if p[k] < lo || p[k] >= hi {
                return 0.0;
            }
        } else {
            let (a, b) = ((lo - p[k]) / d, (hi - p[k]) / d);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    let len = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
    (t1 - t0).max(0.0) * len
}

#[test]
fn uniform_grid_gives_the_closed_forms() {
    // FTC: constant sigma and gamma along the ray give f(sigma L, gamma) however the voxels cut it.
    let n = 20;
    let (sigma, gamma) = (3.5f32, 0.35f32);
    let full = SparseGrid::from_dense(
        n,
        &vec![sigma; (n * n * n) as usize],
        Some(&vec![gamma; (n * n * n) as usize]),
    )
    .unwrap();
    let beer = SparseGrid::from_dense(n, &vec![sigma; (n * n * n) as usize], None).unwrap();
    let mut worst = [0.0f64; 3];
    for seg in segments_around(&full, 2000, 8) {
        let l = inside_length(&seg, 0.0, 1.0);
        let tau = f64::from(sigma) * l;
        let want = nonexp_core::kernel::transmittance(tau, f64::from(gamma));
        let got = f64::from(transmittance(&full, &seg, &MarchOptions::exact()));
        worst[0] = worst[0].max((got - want).abs());
        let got = f64::from(transmittance(&beer, &seg, &MarchOptions::exact()));
        worst[1] = worst[1].max((got - (-tau).exp()).abs());
        let got = f64::from(transmittance(&full, &seg, &MarchOptions::exact().exponential()));
        worst[2] = worst[2].max((got - (-tau).exp()).abs());
    }
    println!(
        "uniform grid: f(sigma L, g) {:.2e}, gamma = 1 {:.2e}, --exp {:.2e}",
        worst[0], worst[1], worst[2]
    );
    assert!(worst.iter().all(|&w| w < 4e-6), "{worst:?}");
}

#[test]
fn invalid_and_empty_segments() {
    let grid = random_grid(16, 0.5, 1);
    let o = MarchOptions::exact();
    for bad in [
        [f32::NAN, 0.5, 0.5, 0.5, 0.5, 0.5],
        [0.5, 0.5, 0.5, f32::INFINITY, 0.5, 0.5],
        [f32::NEG_INFINITY, 0.5, 0.5, f32::INFINITY, 0.5, 0.5],
    ]
    .map(Segment::from)
    {
        assert!(transmittance(&grid, &bad, &o).is_nan(), "{bad:?}");
        assert!(transmittance(&grid, &bad, &o.exponential()).is_nan());
        assert!(transmittance(&grid, &bad, &MarchOptions::fixed_step(0.5)).is_nan());
        assert_eq!(sample(&grid, &bad, 0.5, &o), None);
    }
    for empty in [
        [0.5f32, 0.5, 0.5, 0.5, 0.5, 0.5],
        [-1.0, -1.0, -1.0, -0.5, 2.0, -1.0],
        [2.0, 0.0, 0.0, 3.0, 1.0, 1.0],
    ]
    .map(Segment::from)
    {
        assert_eq!(transmittance(&grid, &empty, &o), 1.0);
        assert_eq!(transmittance(&grid, &empty, &MarchOptions::fixed_step(0.5)), 1.0);
    }
    let seg = Segment::from([-0.1, 0.5, 0.5, 1.1, 0.5, 0.5]);
    assert!(transmittance(&grid, &seg, &MarchOptions::fixed_step(0.0)).is_nan());
    assert!(transmittance(&grid, &seg, &MarchOptions::fixed_step(-1.0)).is_nan());
    assert!(transmittance(&grid, &seg, &MarchOptions::fixed_step(1e-9)).is_nan()); // > 2^24 samples
    for u in [0.0, 1.0, -0.5, 2.0, f32::NAN] {
        assert_eq!(sample(&grid, &seg, u, &o), None);
    }
}

/// Rays a naive DDA gets wrong or never finishes: zero direction components, starts exactly on
/// voxel and brick boundaries (with and without the direction pointing out), huge coordinates
/// (where `s + ds == s` in f32), lying in the grid's faces. Each must stay strictly below the
/// iteration bound (a spinning loop would hit it exactly) and agree with the reference.
fn degenerate_rays(n: f32) -> Vec<Segment> {
    let v = 1.0 / n;
    let b = 8.0 * v;
    [
        [0.5, 0.5, 0.5, 0.5, 0.5, 1.5],      // only z moves
        [b, b, -0.5, b, b, 1.5],             // along a brick edge
        [b, 0.3, 0.3, b, 0.3, 0.7],          // in a brick face
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],      // along the grid's edge
        [1.0, 0.5, 0.5, 1.0, 0.5, 0.2],      // in the far x face (outside: half-open voxels)
        [1.0, 1.0, 1.0, 0.0, 0.0, 0.0],      // corner to corner, reversed
        [b, b, b, b - 0.5, b + 0.5, b],      // brick corner, diagonal in a plane
        [2.0 * b, 0.5, 0.5, -1.0, 0.5, 0.5], // on a brick boundary pointing backwards
        [3.0 * v, 3.0 * v, 3.0 * v, 3.0 * v - 1e-7, 3.0 * v, 3.0 * v], // tiny, backwards off a corner
        [-1e30, 0.5, 0.5, 1e30, 0.5, 0.5],                             // huge coordinates
        [-1e30, -1e30, -1e30, 1e30, 1e30, 1e30],
        [0.3, 0.4, -1e30, 0.3, 0.4, 1e30],
        [0.5, 0.5, 0.5, 0.5 + 1e-30, 0.5, 0.5], // direction below f32 resolution
        [0.25, 0.25, 0.25, 0.25 + 1e-38, 0.25 + 1e-38, 1.25],
    ]
    .into_iter()
    .map(Segment::from)
    .collect()
}

#[test]
fn degenerate_rays_terminate_below_the_bound() {
    for n in [8u32, 13, 24, 64] {
        let grid = random_grid(n, 0.5, u64::from(n));
        let bound = u64::from(step_bound(n));
        let mut rays = degenerate_rays(n as f32);
        rays.extend(awkward_segments(&grid, 17));
        for seg in &rays {
            for options in [MarchOptions::exact(), MarchOptions::exact().exponential()] {
                let mut c = Counts::default();
                let t = transmittance_counted(&grid, seg, &options, &mut c);
                assert!(c.steps() < bound, "n={n} {seg:?}: {} steps, bound {bound}", c.steps());
                assert!((0.0..=1.0).contains(&t), "n={n} {seg:?}: T = {t}");
                let mut lanes = LaneCounts::default();
                let tp = transmittance_packet(&grid, &[*seg; 8], &options, &mut lanes);
                assert!(lanes.0.iter().all(|l| *l == c), "n={n} {seg:?}: packet counts differ");
                assert!(tp.iter().all(|x| (x - t).abs() < 1e-5), "n={n} {seg:?}: {tp:?} vs {t}");
            }
            // Only finite, representable cases have a meaningful reference.
            if seg.to_array().iter().all(|c| c.abs() < 10.0) {
                let err = (f64::from(transmittance(&grid, seg, &MarchOptions::exact()))
                    - reference_t(&grid, seg, false))
                .abs();
                assert!(err < T_TOL, "n={n} {seg:?}: {err:e}");
            }
        }
    }
}

#[test]
fn rays_starting_inside_empty_bricks_enter_occupied_bricks_at_the_right_voxel() {
    // NanoVDB's HDDA took wrong steps when a node was larger than one voxel: the first voxel
    // after a brick-level step was snapped wrongly. One occupied voxel per brick; rays start
    // at every fractional offset inside an empty brick and cross into the occupied ones.
    let n = 32;
    let mut b = GridBuilder::new(n).unwrap();
    for (i, (x, y, z)) in [(9u32, 3u32, 4u32), (17, 12, 4), (8, 8, 8), (23, 23, 23), (0, 31, 15)]
        .into_iter()
        .enumerate()
    {
        b.insert(x, y, z, 40.0 + i as f32, 0.2 * i as f32);
    }
    let grid = b.build();
    let mut rng = SplitMix64::new(4);
    let mut worst = 0.0f64;
    let mut hits = 0;
    for _ in 0..20000 {
        let target = [
            [9.5, 3.5, 4.5],
            [17.5, 12.5, 4.5],
            [8.5, 8.5, 8.5],
            [23.5, 23.5, 23.5],
            [0.5, 31.5, 15.5],
        ][(rng.next_u64() % 5) as usize];
        let start: [f64; 3] = core::array::from_fn(|i| target[i] + rng.uniform(-12.0, 12.0));
        let aim: [f64; 3] = core::array::from_fn(|i| target[i] + rng.uniform(-0.6, 0.6));
        let end: [f64; 3] = core::array::from_fn(|i| start[i] + 2.0 * (aim[i] - start[i]));
        let seg: [f32; 6] = core::array::from_fn(|i| {
            ((if i < 3 { start[i] } else { end[i - 3] }) / f64::from(n)) as f32
        });
        let seg = Segment::from(seg);
        let want = reference_t(&grid, &seg, false);
        if want < 1.0 {
            hits += 1;
        }
        worst =
            worst.max((f64::from(transmittance(&grid, &seg, &MarchOptions::exact())) - want).abs());
    }
    println!("single-voxel bricks: {hits} hits, max error {worst:.2e}");
    assert!(hits > 5000);
    assert!(worst < T_TOL, "{worst:e}");
}

#[test]
fn counters_are_exact_on_a_hand_built_grid() {
    // n = 16: brick (0,0,0) holds voxels (1,1,1) and (2,1,1); everything else is empty.
    let n = 16;
    let mut b = GridBuilder::new(n).unwrap();
    b.insert(1, 1, 1, 2.0, 0.5);
    b.insert(2, 1, 1, 3.0, 0.25);
    let grid = b.build();
    let w = |i: f32| i / 16.0;
    // Along x through voxel row (., 1, 1): 8 voxels of brick 0 (2 occupied), then brick 1 empty.
    let seg = Segment::from([w(-1.0), w(1.5), w(1.5), w(17.0), w(1.5), w(1.5)]);
    let mut c = Counts::default();
    let t = transmittance_counted(&grid, &seg, &MarchOptions::exact(), &mut c);
    assert_eq!(c, Counts { voxel_steps: 8, brick_steps: 1, occupied_voxels: 2, payload_bytes: 16 });
    let want = step(step(1.0f64, 2.0 / 16.0, 0.5), 3.0 / 16.0, 0.25);
    assert!((f64::from(t) - want).abs() < 1e-6);
    // Exponential mode does not read gamma.
    let mut c = Counts::default();
    let _ = transmittance_counted(&grid, &seg, &MarchOptions::exact().exponential(), &mut c);
    assert_eq!(c, Counts { voxel_steps: 8, brick_steps: 1, occupied_voxels: 2, payload_bytes: 8 });
    // Ending inside voxel 1: two voxel steps, one payload read.
    let short = Segment::from([w(-1.0), w(1.5), w(1.5), w(1.5), w(1.5), w(1.5)]);
    let mut c = Counts::default();
    let _ = transmittance_counted(&grid, &short, &MarchOptions::exact(), &mut c);
    assert_eq!(c, Counts { voxel_steps: 2, brick_steps: 0, occupied_voxels: 1, payload_bytes: 8 });
    // Along y at x = 5.5: only empty space. Brick (0,0,0) is occupied, so 8 voxel steps there,
    // then brick (0,1,0) is one brick step.
    let miss = Segment::from([w(5.5), w(-1.0), w(1.5), w(5.5), w(17.0), w(1.5)]);
    let mut c = Counts::default();
    assert_eq!(transmittance_counted(&grid, &miss, &MarchOptions::exact(), &mut c), 1.0);
    assert_eq!(c, Counts { voxel_steps: 8, brick_steps: 1, occupied_voxels: 0, payload_bytes: 0 });
    // A constant channel costs no bytes: same sigma and gamma in both voxels.
    let mut b = GridBuilder::new(n).unwrap();
    b.insert(1, 1, 1, 2.0, 0.5);
    b.insert(2, 1, 1, 2.0, 0.5);
    let constant = b.build();
    let mut c = Counts::default();
    let _ = transmittance_counted(&constant, &seg, &MarchOptions::exact(), &mut c);
    assert_eq!(c, Counts { voxel_steps: 8, brick_steps: 1, occupied_voxels: 2, payload_bytes: 0 });
    // The diagonal through brick (0,0,0) and brick (1,1,1): voxel (i,i,i) steps through three
    // planes each time (x, then y, then z: zero-length pieces in between).
    let diag = Segment::from([w(0.5), w(0.25), w(0.75), w(15.5), w(15.25), w(15.75)]);
    let mut c = Counts::default();
    let _ = transmittance_counted(&grid, &diag, &MarchOptions::exact(), &mut c);
    assert_eq!(c.occupied_voxels, 1, "{c:?}"); // passes voxel (1,1,1) only
                                               // Fixed steps: every sample reads its occupied trilinear corners.
    let mut c = Counts::default();
    let _ = transmittance_counted(&grid, &seg, &MarchOptions::fixed_step(1.0), &mut c);
    // Samples at x = -0.5 + (k + 1/2) along row y = z = 1.5 (centre of voxel 1): corners (x0, 1, 1)
    // and (x0 + 1, 1, 1) plus neighbours in y, z that are empty. x-samples 0.0 .. 17.0; the ones
    // in [0.5, 3.5) read voxel 1 or 2: x = 1.0 (0,1), 2.0 (1,2), 3.0 (2,3) -> 1 + 2 + 1 = 4 reads,
    // and x = 0.0 reads voxel... (-1, 0): none.
    assert_eq!(c.occupied_voxels, 4, "{c:?}");
}

/// Dense f64 fixed-step marcher written here: the same sample positions by definition (clip
/// to [-1/2, n + 1/2)^3 in index space, midpoints of steps of h, last step shortened), every
/// sample interpolated from `grid.voxel`, no skipping.
fn reference_march(grid: &SparseGrid, seg: &Segment, step_voxels: f64, exponential: bool) -> f64 {
    let n = f64::from(grid.resolution());
    let vs = f64::from(grid.voxel_size());
    let o = grid.origin().map(f64::from);
    let p0: [f64; 3] = core::array::from_fn(|i| f64::from(seg.start[i]));
    let p1: [f64; 3] = core::array::from_fn(|i| f64::from(seg.end[i]));
    let len = ((p1[0] - p0[0]).powi(2) + (p1[1] - p0[1]).powi(2) + (p1[2] - p0[2]).powi(2)).sqrt();
    let a: [f64; 3] = core::array::from_fn(|i| (p0[i] - o[i]) / vs);
    let d: [f64; 3] = core::array::from_fn(|i| (p1[i] - p0[i]) / (len * vs));
    let (mut s0, mut s1) = (0.0f64, len);
    for k in 0..3 {
        if d[k] == 0.0 {
            if a[k] < -0.5 || a[k] >= n + 0.5 {
                return 1.0;
            }
        } else {
            let (x, y) = ((-0.5 - a[k]) / d[k], (n + 0.5 - a[k]) / d[k]);
            s0 = s0.max(x.min(y));
            s1 = s1.min(x.max(y));
        }
    }
    let h = step_voxels * vs;
    let (mut t, mut depth) = (1.0f64, 0.0f64);
    let mut k = 0.0;
    while s0 + k * h < s1 {
        let start = s0 + k * h;
        let end = (start + h).min(s1);
        let mid = 0.5 * (start + end);
        let x: [f64; 3] = core::array::from_fn(|i| a[i] + mid * d[i] - 0.5);
        let (mut sigma, mut sg) = (0.0, 0.0);
        for c in 0..8 {
            let corner: [f64; 3] = core::array::from_fn(|i| x[i].floor() + f64::from((c >> i) & 1));
            let w: f64 = (0..3).map(|i| 1.0 - (x[i] - corner[i]).abs()).product();
            if corner.iter().all(|&v| v >= 0.0 && v < n) {
                let (s, g) = grid.voxel(corner[0] as u32, corner[1] as u32, corner[2] as u32);
                sigma += w * f64::from(s);
                sg += w * f64::from(s) * f64::from(g);
            }
        }
        let gamma = if sigma > 0.0 { (sg / sigma).clamp(0.0, 1.0) } else { 1.0 };
        if exponential {
            depth += sigma * (end - start);
        } else {
            t = step(t, sigma * (end - start), gamma);
        }
        k += 1.0;
    }
    if exponential {
        (-depth).exp()
    } else {
        t
    }
}

#[test]
fn fixed_step_skipping_equals_the_dense_march() {
    for (name, grid) in test_grids() {
        for step_voxels in [0.3f32, 1.0, 2.7] {
            for exponential in [false, true] {
                let options = MarchOptions {
                    mode: Mode::FixedStep(step_voxels),
                    exponential,
                    ..MarchOptions::exact()
                };
                let mut segs = segments_around(&grid, 400, 21);
                segs.extend(awkward_segments(&grid, 6).into_iter().step_by(7));
                let mut worst = 0.0f64;
                for s in &segs {
                    let got = transmittance(&grid, s, &options);
                    // Skipping changes nothing, bit for bit.
                    let dense = transmittance(&grid, s, &options.without_skipping());
                    assert_eq!(got.to_bits(), dense.to_bits(), "{name} {s:?}");
                    let want = reference_march(&grid, s, f64::from(step_voxels), exponential);
                    worst = worst.max((f64::from(got) - want).abs());
                }
                println!("{name} step {step_voxels} exp={exponential}: max |T - T_dense_f64| = {worst:.2e}");
                // Measured at most 3e-6 (f32 sample positions and steps against f64).
                assert!(worst < 1e-5, "{name} step {step_voxels}: {worst:e}");
            }
        }
    }
}

#[test]
fn fixed_step_equals_exact_where_the_field_is_constant() {
    // A grid constant over a large region: trilinear = nearest = constant away from its border,
    // so fixed steps of any length give the exact DDA's answer.
    let n = 32;
    let mut b = GridBuilder::new(n).unwrap();
    for k in 4..28 {
        for j in 4..28 {
            for i in 4..28 {
                b.insert(i, j, k, 6.0, 0.4);
            }
        }
    }
    let grid = b.build();
    let mut rng = SplitMix64::new(31);
    let mut worst = 0.0f32;
    for _ in 0..500 {
        // Both endpoints in [5.5, 26.5]^3 (index), more than half a voxel inside the block.
        let seg: [f32; 6] = core::array::from_fn(|_| (rng.uniform(5.5, 26.5) / 32.0) as f32);
        let seg = Segment::from(seg);
        let exact = transmittance(&grid, &seg, &MarchOptions::exact());
        for step_voxels in [0.1f32, 0.5, 1.0, 3.0] {
            let t = transmittance(&grid, &seg, &MarchOptions::fixed_step(step_voxels));
            worst = worst.max((t - exact).abs());
        }
    }
    println!("constant region: max |T_fixed - T_exact| = {worst:.2e}");
    assert!(worst < 2e-6, "{worst:e}");
}

#[test]
fn free_flight_matches_the_reference() {
    for (name, grid) in test_grids() {
        for exponential in [false, true] {
            let options = MarchOptions { mode: Mode::Exact, exponential, ..MarchOptions::exact() };
            let mut rng = SplitMix64::new(77);
            let segs = segments_around(&grid, 2000, 41);
            let (mut worst, mut events, mut voxel_mismatch) = (0.0f64, 0, 0);
            for s in &segs {
                let u = rng.uniform(0.02, 0.98) as f32;
                let got = sample(&grid, s, u, &options);
                let want = reference_sample(&grid, s, f64::from(u), exponential);
                match (got, want) {
                    (Some(g), Some((d, v))) => {
                        events += 1;
                        worst = worst.max((f64::from(g.distance) - d).abs());
                        if g.voxel.map(i64::from) != v {
                            voxel_mismatch += 1;
                        }
                    }
                    (None, None) => {}
                    (g, w) => {
                        // Only acceptable when T at the end is within rounding of u.
                        let t_end = reference_t(&grid, s, exponential);
                        assert!(
                            (t_end - f64::from(u)).abs() < T_TOL,
                            "{name}: {s:?} u={u}: {g:?} vs {w:?}, T_end {t_end}"
                        );
                    }
                }
            }
            println!("{name} exp={exponential}: {events} events, max distance error {worst:.2e}, {voxel_mismatch} voxel mismatches");
            assert!(events > 100, "{name}: {events}");
            assert!(
                worst < 1e-4 * f64::from(grid.voxel_size() * grid.resolution() as f32),
                "{name}: {worst:e}"
            );
            assert_eq!(voxel_mismatch, 0, "{name}");
        }
    }
}

/// Runs that reach the tail keep going across changes of gamma (one exp for the whole opaque
/// stretch); the result must equal the voxel-by-voxel chain of core steps in f64.
#[test]
fn tail_runs_merge_across_gamma_changes() {
    use nonexp_grid::GridBuilder;
    use nonexp_simd::march::{transmittance, MarchOptions};
    use nonexp_simd::packet::transmittance_packet;
    let n = 16u32;
    let gammas =
        [0.2f32, 0.9, 0.5, 0.05, 1.0, 0.7, 0.3, 0.6, 0.0, 0.8, 0.4, 0.95, 0.1, 0.65, 0.35, 0.5];
    for sigma in [2.0f32, 8.0, 24.0] {
        let mut b = GridBuilder::new(n).unwrap();
        for (i, &g) in gammas.iter().enumerate() {
            b.insert(i as u32, 3, 5, sigma, g);
        }
        let grid = b.build();
        let (y, z) = (3.5 / n as f32, 5.5 / n as f32);
        let seg = Segment::from([-0.5, y, z, 1.5, y, z]);
        let mut t = 1.0f64;
        for &g in &gammas {
            t = nonexp_core::step::step(t, f64::from(sigma) / f64::from(n), f64::from(g));
        }
        let scalar = transmittance(&grid, &seg, &MarchOptions::exact());
        let packet = transmittance_packet(&grid, &[seg; 8], &MarchOptions::exact(), &mut NoCounter);
        // Relative: deep in the tail T is tiny, and an absolute bound would say nothing.
        let tol = 2e-5 * t;
        assert!(t < 1e-3 || sigma < 8.0, "the opaque cases must reach the tail");
        assert!((f64::from(scalar) - t).abs() <= tol, "sigma {sigma}: scalar {scalar} vs {t}");
        for lane in packet {
            assert!((f64::from(lane) - t).abs() <= tol, "sigma {sigma}: packet {lane} vs {t}");
        }
    }
}

#[test]
fn crossings_give_the_same_transmittance_and_slots_match_coordinates() {
    use nonexp_core::step::step;
    use nonexp_simd::march::{transmittance, MarchOptions};
    use nonexp_simd::traverse::{crossings, Crossing};
    let grid = nonexp_grid::procedural::random_grid(24, 0.3, 7)
        .with_placement([0.0; 3], 1.0)
        .unwrap_or_else(|_| unreachable!());
    let coords = grid.occupied_coordinates();
    assert_eq!(coords.len(), grid.occupied_voxels() as usize);
    for (slot, c) in coords.iter().enumerate() {
        assert_eq!(grid.slot(c[0], c[1], c[2]), Some(slot as u32), "voxel {c:?}");
    }
    let mut rng = nonexp_core::rng::SplitMix64::new(3);
    let mut out: Vec<Crossing> = Vec::new();
    let mut visited = 0;
    for _ in 0..2000 {
        let seg: [f32; 6] = core::array::from_fn(|_| rng.uniform(-4.0, 28.0) as f32);
        let seg = Segment::from(seg);
        out.clear();
        assert!(crossings(&grid, &seg, &mut out).is_ok());
        // Voxel by voxel, with the voxel's own (sigma, gamma), the telescoping steps give the
        // marcher's transmittance (theory: the exact DDA's result is the product of its steps).
        let mut t = 1.0f64;
        for c in &out {
            let [i, j, k] = coords[c.slot as usize];
            let (s, g) = grid.voxel(i, j, k);
            t = step(t, f64::from(s) * f64::from(c.length), f64::from(g));
        }
        let marched = f64::from(transmittance(&grid, &seg, &MarchOptions::exact()));
        assert!((t - marched).abs() < 2e-5 + 1e-4 * marched, "{t} vs {marched} on {seg:?}");
        visited += out.len();
        let length: f64 = out.iter().map(|c| f64::from(c.length)).sum();
        let (p0, p1) = (seg.start, seg.end);
        let full =
            ((p1[0] - p0[0]).powi(2) + (p1[1] - p0[1]).powi(2) + (p1[2] - p0[2]).powi(2)).sqrt();
        assert!(length <= f64::from(full) * (1.0 + 1e-5) + 1e-5);
    }
    assert!(visited > 10_000, "segments crossed only {visited} voxels");
    assert!(
        crossings(&grid, &Segment::from([f32::NAN, 0.0, 0.0, 1.0, 1.0, 1.0]), &mut out).is_err()
    );
}

/// The stencils of `samples`, evaluated with the grid's own values, give the dense f64
/// fixed-step reference (written here) for both models; every stencil slot is an occupied
/// voxel at most one voxel from the sample, and its weights are those of trilinear
/// interpolation (they sum to 1 over all eight corners, occupied or not).
#[test]
fn fixed_step_samples_rebuild_the_fixed_step_march() {
    use nonexp_simd::traverse::{samples, Sample, NO_SLOT};
    for (name, grid) in test_grids() {
        let coords = grid.occupied_coordinates();
        let mut out: Vec<Sample> = Vec::new();
        for step_voxels in [0.5f32, 1.3] {
            let mut segs = segments_around(&grid, 300, 33);
            segs.extend(awkward_segments(&grid, 8).into_iter().step_by(5));
            let (mut worst, mut used) = (0.0f64, 0usize);
            for s in &segs {
                out.clear();
                if samples(&grid, s, step_voxels, &mut out).is_err() {
                    continue;
                }
                let (mut t, mut depth) = (1.0f64, 0.0f64);
                for sample in &out {
                    assert!(
                        sample.length > 0.0
                            && sample.length <= step_voxels * grid.voxel_size() * 1.0001
                    );
                    let (mut sigma, mut sg, mut weights) = (0.0f64, 0.0f64, 0.0f64);
                    for (&slot, &w) in sample.slots.iter().zip(&sample.weights) {
                        assert!((0.0..=1.0).contains(&w));
                        if slot == NO_SLOT {
                            assert_eq!(w, 0.0);
                            continue;
                        }
                        let [i, j, k] = coords[slot as usize];
                        let (sv, g) = grid.voxel(i, j, k);
                        assert!(sv > 0.0, "{name}: stencil slot {slot} is empty");
                        sigma += f64::from(w) * f64::from(sv);
                        sg += f64::from(w) * f64::from(sv) * f64::from(g);
                        weights += f64::from(w);
                        used += 1;
                    }
                    assert!(
                        weights > 0.0 && weights <= 1.0 + 1e-5,
                        "{name}: weights sum to {weights}"
                    );
                    let gamma = if sigma > 0.0 { (sg / sigma).clamp(0.0, 1.0) } else { 1.0 };
                    t = step(t, sigma * f64::from(sample.length), gamma);
                    depth += sigma * f64::from(sample.length);
                }
                let want = reference_march(&grid, s, f64::from(step_voxels), false);
                let want_exp = reference_march(&grid, s, f64::from(step_voxels), true);
                worst = worst.max((t - want).abs()).max(((-depth).exp() - want_exp).abs());
            }
            println!("{name} step {step_voxels}: max |T(stencils) - T_dense_f64| = {worst:.2e}");
            assert!(worst < 1e-5, "{name} step {step_voxels}: {worst:e}");
            assert!(used > 1000, "{name}: only {used} stencil corners");
        }
    }
    let grid = &test_grids()[0].1;
    let mut out = Vec::new();
    assert!(
        samples(grid, &Segment::from([f32::NAN, 0.0, 0.0, 1.0, 1.0, 1.0]), 0.5, &mut out).is_err()
    );
    assert!(samples(grid, &Segment::from([0.0, 0.0, 0.0, 1.0, 1.0, 1.0]), 0.0, &mut out).is_err());
    assert!(out.is_empty());
}

/// The public visitor: it yields exactly what `crossings` collects (bit for bit), each voxel
/// is the occupied voxel of its slot, the crossings come in order along the segment (each one
/// entered no earlier than the previous and left before the next is entered, up to rounding),
/// and `ControlFlow::Break` after the k-th crossing stops the walk there.
#[test]
fn for_each_crossing_visits_the_crossings_in_order_and_stops_on_break() {
    use core::ops::ControlFlow;
    use nonexp_simd::traverse::{crossings, for_each_crossing, Crossing};
    let same = |a: &Crossing, b: &Crossing| {
        a.voxel == b.voxel
            && a.slot == b.slot
            && a.entry.to_bits() == b.entry.to_bits()
            && a.length.to_bits() == b.length.to_bits()
    };
    let (mut segments_hit, mut visited, mut breaks) = (0usize, 0usize, 0usize);
    for (name, grid) in test_grids() {
        let n = grid.resolution();
        let coords = grid.occupied_coordinates();
        let mut segs = segments_around(&grid, 150, 61);
        segs.extend(awkward_segments(&grid, 19).into_iter().step_by(9));
        let mut want: Vec<Crossing> = Vec::new();
        for s in &segs {
            want.clear();
            assert!(crossings(&grid, s, &mut want).is_ok(), "{name} {s:?}");
            let mut got: Vec<Crossing> = Vec::new();
            let r = for_each_crossing(&grid, s, |c| {
                got.push(c);
                ControlFlow::Continue(())
            });
            assert!(r.is_ok(), "{name} {s:?}");
            assert_eq!(got.len(), want.len(), "{name} {s:?}: {got:?} vs {want:?}");
            for (g, w) in got.iter().zip(&want) {
                assert!(same(g, w), "{name} {s:?}: visitor {g:?} vs crossings {w:?}");
            }
            for c in &got {
                let [i, j, k] = c.voxel;
                assert!(i < n && j < n && k < n, "{name} {s:?}: {c:?} outside the grid");
                assert_eq!(grid.slot(i, j, k), Some(c.slot), "{name} {s:?}: {c:?}");
                assert_eq!(coords[c.slot as usize], c.voxel, "{name} {s:?}: {c:?}");
                assert!(c.entry >= 0.0 && c.length >= 0.0, "{name} {s:?}: {c:?}");
            }
            for w in got.windows(2) {
                assert!(
                    w[1].entry >= w[0].entry,
                    "{name} {s:?}: entries decrease: {:?} then {:?}",
                    w[0],
                    w[1]
                );
                assert!(
                    w[0].exit() <= w[1].entry + 1e-6,
                    "{name} {s:?}: {:?} overlaps {:?}",
                    w[0],
                    w[1]
                );
            }
            if let Some(last) = got.last() {
                assert!(
                    last.exit() <= s.length() * (1.0 + 1e-6) + 1e-6,
                    "{name} {s:?}: {last:?} past the end"
                );
                segments_hit += 1;
            }
            visited += got.len();
            // Break after the k-th crossing: exactly the first k, and no call after the break.
            for k in 1..=want.len() {
                let mut first: Vec<Crossing> = Vec::new();
                let r = for_each_crossing(&grid, s, |c| {
                    first.push(c);
                    if first.len() == k {
                        ControlFlow::Break(())
                    } else {
                        ControlFlow::Continue(())
                    }
                });
                assert!(r.is_ok(), "{name} {s:?}");
                assert_eq!(
                    first.len(),
                    k,
                    "{name} {s:?}: break after {k} gave {} crossings",
                    first.len()
                );
                assert!(
                    first.iter().zip(&want).all(|(a, b)| same(a, b)),
                    "{name} {s:?}: break after {k}: {first:?}"
                );
                breaks += 1;
            }
        }
    }
    println!(
        "for_each_crossing: {segments_hit} segments hit, {visited} crossings, {breaks} breaks"
    );
    assert!(segments_hit > 800, "only {segments_hit} segments crossed anything");
    assert!(visited > 5000, "only {visited} crossings");
    assert!(breaks == visited);
    // Invalid segments visit nothing.
    let grid = random_grid(16, 0.5, 2);
    let mut calls = 0;
    let r = for_each_crossing(&grid, &Segment::from([f32::NAN, 0.5, 0.5, 0.5, 0.5, 1.5]), |_| {
        calls += 1;
        ControlFlow::Continue(())
    });
    assert!(r.is_err() && calls == 0, "{r:?}, {calls} calls");
}
