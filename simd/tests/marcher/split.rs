//! Split voxels ([`nonexp_grid::split`]) against theory: Beer-Lambert and the telescoping step
//! over the two parts of a voxel cut by a plane, with the cut where the plane meets the ray;
//! a split into two equal parts changes nothing; rays that miss the plane read one part; free
//! flights land in the part and at the distance the closed forms give; the crossings and the
//! fixed-step samples name the part each piece or sample point lies in (planes evaluated here,
//! in `f64`); and packets, streams and batches agree with the scalar path on random split grids.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use nonexp_core::kernel::transmittance as kernel;
use nonexp_core::rng::SplitMix64;
use nonexp_core::step::step;
use nonexp_grid::procedural::random_grid;
use nonexp_grid::{ChannelKind, SparseGrid, SplitPlane, Storage, SGGX_CHANNELS};
use nonexp_simd::counters::{Counts, LaneCounts, NoCounter};
use nonexp_simd::march::{
    sample, sample_many, transmittance, transmittance_counted, transmittance_many, MarchOptions,
};
use nonexp_simd::packet::{sample_packet, transmittance_packet, transmittance_stream};
use nonexp_simd::segment::random_segments;
use nonexp_simd::traverse::{crossings, samples, Crossing, NO_SLOT};
use nonexp_simd::Segment;

// ---------------------------------------------------------------------------------------------
// A small placed grid with one split voxel, (1, 1, 1), and dyadic coordinates throughout, so
// that index-space points, crossing distances and piece lengths are exact in f32.

const N: u32 = 4;
const ORIGIN: [f32; 3] = [0.5, -0.25, 1.0];
const VS: f32 = 0.25;
const SPLIT: [u32; 3] = [1, 1, 1];

/// `u_x = 1/2`: the first part is `u_x <= 1/2`.
const X_HALF: SplitPlane = SplitPlane { normal: [1.0, 0.0, 0.0], offset: 0.5 };
/// `u_x + u_y = 1`: along x at `u_y = 1/4` the cut is at `u_x = 3/4`.
const DIAGONAL: SplitPlane = SplitPlane { normal: [1.0, 1.0, 0.0], offset: 1.0 };

/// Lane vs scalar tolerance on T in fixed-step mode (as `packet.rs`).
const LANE_TOL: f32 = 4e-6;

/// World point of index-space point `p` (exact for the dyadic points used here).
fn world(p: [f32; 3]) -> [f32; 3] {
    core::array::from_fn(|a| ORIGIN[a] + p[a] * VS)
}

/// The segment between two index-space points.
fn seg(a: [f32; 3], b: [f32; 3]) -> Segment {
    Segment::new(world(a), world(b))
}

/// One f32 ulp at `x` (its magnitude).
fn ulp(x: f64) -> f64 {
    let a = (x as f32).abs();
    f64::from(f32::from_bits(a.to_bits() + 1) - a)
}

fn ulps(got: f32, want: f64) -> f64 {
    (f64::from(got) - want).abs() / ulp(want)
}

/// The small grid: `occupied` voxels (which must hold [`SPLIT`]), voxel [`SPLIT`] split by
/// `plane`, values `(sigma_t, gamma)` per slot from `values` (others 1 and 1/2). Returns the
/// grid and the slots of the split voxel's first and second parts (by the documented rule: the
/// second part of the only split is slot `occupied + 0`).
fn small(
    occupied: &[[u32; 3]],
    plane: SplitPlane,
    values: &[([u32; 3], bool, f32, f32)],
) -> (SparseGrid, u32, u32) {
    let mut sigma = vec![0.0f32; (N * N * N) as usize];
    for v in occupied {
        sigma[(v[0] + N * (v[1] + N * v[2])) as usize] = 1.0;
    }
    let gamma = vec![0.5f32; sigma.len()];
    let g = SparseGrid::from_dense(N, &sigma, Some(&gamma))
        .unwrap()
        .with_placement(ORIGIN, VS)
        .unwrap();
    let a = g.slot(SPLIT[0], SPLIT[1], SPLIT[2]).unwrap();
    let b = g.occupied_voxels();
    let mut g = g.split(vec![(a, plane)]).unwrap();
    assert_eq!(g.payload_slots(), b + 1);
    let mut s = vec![1.0f32; g.payload_slots() as usize];
    let mut y = vec![0.5f32; s.len()];
    for &(v, second, sv, gv) in values {
        let slot = if second { b } else { g.slot(v[0], v[1], v[2]).unwrap() };
        s[slot as usize] = sv;
        y[slot as usize] = gv;
    }
    g.set_channel(ChannelKind::SigmaT, s).unwrap();
    g.set_channel(ChannelKind::Gamma, y).unwrap();
    (g, a, b)
}

fn crossings_of(grid: &SparseGrid, s: &Segment) -> Vec<Crossing> {
    let mut out = Vec::new();
    crossings(grid, s, &mut out).unwrap();
    out
}

/// `(slot, entry, length)` expected of each crossing, world units, within 4 ulp.
fn assert_crossings(grid: &SparseGrid, s: &Segment, want: &[([u32; 3], u32, f64, f64)]) {
    let got = crossings_of(grid, s);
    assert_eq!(got.len(), want.len(), "{s:?}: {got:?}");
    for (c, &(voxel, slot, entry, length)) in got.iter().zip(want) {
        assert_eq!((c.voxel, c.slot), (voxel, slot), "{s:?}: {got:?}");
        assert!(ulps(c.entry, entry) <= 4.0, "{s:?}: entry {} vs {entry}", c.entry);
        assert!(ulps(c.length, length) <= 4.0, "{s:?}: length {} vs {length}", c.length);
    }
}

/// Every exact-mode transmittance entry point on `s`: the scalar path within 4 ulp of `want`;
/// packets and batches (whose steps run in f32 lanes) within [`LANE_TOL`] of it, and the
/// batch's lanes bitwise equal to the packet's.
fn assert_exact_t(grid: &SparseGrid, s: &Segment, options: &MarchOptions, want: f64) {
    let scalar = transmittance(grid, s, options);
    assert!(ulps(scalar, want) <= 4.0, "{options:?} {s:?}: {scalar} vs {want}");
    let packet = transmittance_packet(grid, &[*s, *s, *s], options, &mut NoCounter);
    let near = |t: f32| f64::from(t - scalar).abs() <= f64::from(LANE_TOL);
    assert!(packet[..3].iter().all(|&t| near(t)), "{options:?} {s:?}: {packet:?} vs {want}");
    assert!(packet[1..3].iter().all(|t| t.to_bits() == packet[0].to_bits()), "{packet:?}");
    assert!(packet[3..].iter().all(|&t| t == 1.0), "padding lanes: {packet:?}");
    let many = transmittance_many(grid, &[*s; 9], options);
    assert!(many.iter().all(|t| t.to_bits() == packet[0].to_bits()), "{many:?} vs {packet:?}");
}

// ---------------------------------------------------------------------------------------------
// 1. Beer-Lambert through a split voxel, and where the crossings cut.

#[test]
fn exponential_through_a_split_voxel_sums_each_parts_depth() {
    let (sa, sb) = (3.0f32, 7.0f32);
    let w = f64::from(VS);
    let exp = MarchOptions::exact().exponential();
    // Plane u_x = 1/2: half a voxel width in each part.
    let (g, a, b) = small(&[SPLIT], X_HALF, &[(SPLIT, false, sa, 0.5), (SPLIT, true, sb, 0.5)]);
    let want = (-(f64::from(sa) * 0.5 * w + f64::from(sb) * 0.5 * w)).exp();
    let fwd = seg([-1.0, 1.375, 1.625], [5.0, 1.375, 1.625]);
    let rev = seg([5.0, 1.375, 1.625], [-1.0, 1.375, 1.625]);
    for s in [fwd, rev] {
        assert_exact_t(&g, &s, &exp, want);
    }
    // Entering at u_x = 0 (side < 0) the first part comes first; from the other side, second.
    assert_crossings(&g, &fwd, &[(SPLIT, a, 2.0 * w, 0.5 * w), (SPLIT, b, 2.5 * w, 0.5 * w)]);
    assert_crossings(&g, &rev, &[(SPLIT, b, 3.0 * w, 0.5 * w), (SPLIT, a, 3.5 * w, 0.5 * w)]);

    // Plane u_x + u_y = 1 crossed along x at u_y = 1/4: cut at u_x = 3/4.
    let (g, a, b) = small(&[SPLIT], DIAGONAL, &[(SPLIT, false, sa, 0.5), (SPLIT, true, sb, 0.5)]);
    let want = (-(f64::from(sa) * 0.75 * w + f64::from(sb) * 0.25 * w)).exp();
    let fwd = seg([-1.0, 1.25, 1.625], [5.0, 1.25, 1.625]);
    let rev = seg([5.0, 1.25, 1.625], [-1.0, 1.25, 1.625]);
    for s in [fwd, rev] {
        assert_exact_t(&g, &s, &exp, want);
    }
    assert_crossings(&g, &fwd, &[(SPLIT, a, 2.0 * w, 0.75 * w), (SPLIT, b, 2.75 * w, 0.25 * w)]);
    assert_crossings(&g, &rev, &[(SPLIT, b, 3.0 * w, 0.25 * w), (SPLIT, a, 3.25 * w, 0.75 * w)]);
    // The same diagonal met along y at u_x = 1/4 (cut at u_y = 3/4), and along z (no cut:
    // u_x + u_y = 1/4 + 5/8 < 1 everywhere on it, the first part only).
    let along_y = seg([1.25, -1.0, 1.625], [1.25, 5.0, 1.625]);
    assert_crossings(
        &g,
        &along_y,
        &[(SPLIT, a, 2.0 * w, 0.75 * w), (SPLIT, b, 2.75 * w, 0.25 * w)],
    );
    let along_z = seg([1.25, 1.625, -1.0], [1.25, 1.625, 5.0]);
    assert_crossings(&g, &along_z, &[(SPLIT, a, 2.0 * w, w)]);
    assert_exact_t(&g, &along_z, &exp, (-f64::from(sa) * w).exp());
}

// ---------------------------------------------------------------------------------------------
// 2. Two equal parts are the whole voxel.

/// A random grid (`random_grid(n, fill, seed)`, placed if asked) and its split: every
/// `every`-th occupied voxel cut by a random plane through a random point of the voxel. The
/// second parts keep their voxel's values (as `split` documents). Also returns the splits.
fn random_split(
    n: u32,
    fill: f64,
    seed: u64,
    every: u32,
    placement: Option<([f32; 3], f32)>,
) -> (SparseGrid, SparseGrid, Vec<(u32, SplitPlane)>) {
    let mut whole = random_grid(n, fill, seed);
    if let Some((o, vs)) = placement {
        whole = whole.with_placement(o, vs).unwrap();
    }
    let mut r = SplitMix64::new(seed ^ 0x5911_7000);
    let mut list = Vec::new();
    for slot in (0..whole.occupied_voxels()).step_by(every as usize) {
        let v: [f64; 3] = core::array::from_fn(|_| r.uniform(-1.0, 1.0));
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
        let normal = v.map(|c| c / len);
        let p: [f64; 3] = core::array::from_fn(|_| r.uniform(0.15, 0.85));
        let offset = normal[0] * p[0] + normal[1] * p[1] + normal[2] * p[2];
        list.push((slot, SplitPlane { normal: normal.map(|c| c as f32), offset: offset as f32 }));
    }
    let split = whole.clone().split(list.clone()).unwrap();
    (whole, split, list)
}

/// `grid` with random `sigma_t` (`10^U(-1, 1.3)`) and `gamma` (`U(0, 1)`) in every payload slot.
fn randomise(mut grid: SparseGrid, seed: u64) -> SparseGrid {
    let mut r = SplitMix64::new(seed);
    let slots = grid.payload_slots() as usize;
    let s = (0..slots).map(|_| 10f64.powf(r.uniform(-1.0, 1.3)) as f32).collect();
    let y = (0..slots).map(|_| r.next_f64() as f32).collect();
    grid.set_channel(ChannelKind::SigmaT, s).unwrap();
    grid.set_channel(ChannelKind::Gamma, y).unwrap();
    grid
}

/// Optical depth along `s` by its crossings (f64), for tolerances.
fn depth_of(grid: &SparseGrid, s: &Segment) -> f64 {
    crossings_of(grid, s)
        .iter()
        .map(|c| f64::from(grid.sigma_t().at(c.slot)) * f64::from(c.length))
        .sum()
}

#[test]
fn a_split_into_equal_parts_changes_nothing() {
    // Theory: step(step(t, d1, g), d2, g) = step(t, d1 + d2, g), and the two pieces' lengths
    // sum to the voxel's. Only the f32 depth sums may differ, by a rounding per piece.
    let (whole, split, list) = random_split(12, 0.5, 21, 2, None);
    assert!(list.len() > 300);
    let segs = random_segments(3000, 22);
    let gammas: [Option<f32>; 5] = [None, Some(0.0), Some(0.3), Some(0.75), Some(1.0)];
    for gamma in gammas {
        let (mut w, mut s) = (whole.clone(), split.clone());
        if let Some(y) = gamma {
            w.set_channel(ChannelKind::Gamma, vec![y; w.payload_slots() as usize]).unwrap();
            s.set_channel(ChannelKind::Gamma, vec![y; s.payload_slots() as usize]).unwrap();
        }
        for options in [MarchOptions::exact(), MarchOptions::exact().exponential()] {
            let (mut worst, mut cut) = (0.0f64, 0);
            for seg in &segs {
                let a = transmittance(&w, seg, &options);
                let b = transmittance(&s, seg, &options);
                let pieces = crossings_of(&s, seg).len() - crossings_of(&w, seg).len();
                cut += pieces;
                // A few ulp of T, and a rounding of the depth per piece (|dT/d depth| <= 1).
                let tol = 4.0 * ulp(f64::from(a))
                    + (pieces as f64 + 2.0) * 2.0 * f64::from(f32::EPSILON) * depth_of(&w, seg);
                let err = f64::from((a - b).abs());
                assert!(err <= tol, "gamma {gamma:?} {options:?} {seg:?}: split {b} vs {a}");
                worst = worst.max(err / ulp(f64::from(a)));
            }
            println!("gamma {gamma:?} {options:?}: {cut} cuts, worst {worst:.1} ulp");
            assert!(cut > 1000, "too few rays cut a split voxel: {cut}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 3. Different modes in the two parts: the telescoping step, part by part, in ray order.

#[test]
fn parts_of_different_modes_telescope_in_ray_order() {
    let w = f64::from(VS);
    let (sa, ga, sb, gb) = (4.8f32, 0.15f32, 7.2f32, 0.9f32);
    let pa = |len: f64| (f64::from(sa) * len * w, f64::from(ga));
    let pb = |len: f64| (f64::from(sb) * len * w, f64::from(gb));
    let chain = |p: &[(f64, f64)]| p.iter().fold(1.0f64, |t, &(d, g)| step(t, d, g));
    let values = [(SPLIT, false, sa, ga), (SPLIT, true, sb, gb)];
    let nonexp = MarchOptions::exact();
    for (plane, y, la) in [(X_HALF, 1.375f32, 0.5), (DIAGONAL, 1.25, 0.75)] {
        let (g, _, _) = small(&[SPLIT], plane, &values);
        let fwd = seg([-1.0, y, 1.625], [5.0, y, 1.625]);
        let rev = seg([5.0, y, 1.625], [-1.0, y, 1.625]);
        let a_first = chain(&[pa(la), pb(1.0 - la)]);
        let b_first = chain(&[pb(1.0 - la), pa(la)]);
        // The non-exponential model is not commutative: the order is visible.
        assert!((a_first - b_first).abs() > 1e-3, "{a_first} vs {b_first}");
        assert_exact_t(&g, &fwd, &nonexp, a_first);
        assert_exact_t(&g, &rev, &nonexp, b_first);
    }
    // With whole neighbours on both sides: c, then the parts, then d.
    let (c, d) = ([0, 1, 1], [2, 1, 1]);
    let (sc, gc, sd, gd) = (2.0f32, 0.6f32, 5.5f32, 0.35f32);
    let mut values = values.to_vec();
    values.extend([(c, false, sc, gc), (d, false, sd, gd)]);
    let (g, a, b) = small(&[c, SPLIT, d], X_HALF, &values);
    let pc = (f64::from(sc) * w, f64::from(gc));
    let pd = (f64::from(sd) * w, f64::from(gd));
    let fwd = seg([-1.0, 1.375, 1.625], [5.0, 1.375, 1.625]);
    let rev = seg([5.0, 1.375, 1.625], [-1.0, 1.375, 1.625]);
    assert_exact_t(&g, &fwd, &nonexp, chain(&[pc, pa(0.5), pb(0.5), pd]));
    assert_exact_t(&g, &rev, &nonexp, chain(&[pd, pb(0.5), pa(0.5), pc]));
    let (sc_, sd_) = (g.slot(0, 1, 1).unwrap(), g.slot(2, 1, 1).unwrap());
    assert_crossings(
        &g,
        &fwd,
        &[
            (c, sc_, w, w),
            (SPLIT, a, 2.0 * w, 0.5 * w),
            (SPLIT, b, 2.5 * w, 0.5 * w),
            (d, sd_, 3.0 * w, w),
        ],
    );
}

// ---------------------------------------------------------------------------------------------
// 4. A ray that meets the plane only outside the voxel reads one part.

#[test]
fn rays_that_miss_the_plane_inside_the_voxel_read_one_part() {
    let w = f64::from(VS);
    let (sa, ga, sb, gb) = (4.0f32, 0.2f32, 9.0f32, 0.8f32);
    let values = [(SPLIT, false, sa, ga), (SPLIT, true, sb, gb)];
    let ta = (f64::from(sa) * w, f64::from(ga));
    let tb = (f64::from(sb) * w, f64::from(gb));
    let (g, a, b) = small(&[SPLIT], X_HALF, &values);
    // Along y and along z at u_x = 1/4 (first part) and u_x = 3/4 (second part), both ways.
    for (x, slot, (depth, mode)) in [(1.25f32, a, ta), (1.75, b, tb)] {
        for (p, q) in [
            ([x, -1.0, 1.625], [x, 5.0, 1.625]),
            ([x, 5.0, 1.625], [x, -1.0, 1.625]),
            ([x, 1.375, -1.0], [x, 1.375, 5.0]),
            ([x, 1.375, 5.0], [x, 1.375, -1.0]),
        ] {
            let s = seg(p, q);
            let entry = if p[1] == -1.0 || p[2] == -1.0 { 2.0 * w } else { 3.0 * w };
            assert_crossings(&g, &s, &[(SPLIT, slot, entry, w)]);
            assert_exact_t(&g, &s, &MarchOptions::exact(), kernel(depth, mode));
            assert_exact_t(&g, &s, &MarchOptions::exact().exponential(), (-depth).exp());
        }
    }
    // u_x + u_y / 4 = 1.1 along y at u_x = 1/2: negative in the whole voxel (the extended
    // plane is crossed at u_y = 2.4, two voxels on, in an occupied whole voxel).
    let tilted = SplitPlane { normal: [1.0, 0.25, 0.0], offset: 1.1 };
    let above = [1, 3, 1];
    let (sc, gc) = (3.0f32, 0.45f32);
    let (g, a, _) = small(&[SPLIT, above], tilted, &[values[0], values[1], (above, false, sc, gc)]);
    let s = seg([1.5, -1.0, 1.625], [1.5, 5.0, 1.625]);
    let sc_slot = g.slot(1, 3, 1).unwrap();
    assert_crossings(&g, &s, &[(SPLIT, a, 2.0 * w, w), (above, sc_slot, 4.0 * w, w)]);
    let tc = (f64::from(sc) * w, f64::from(gc));
    assert_exact_t(&g, &s, &MarchOptions::exact(), step(step(1.0, ta.0, ta.1), tc.0, tc.1));
    // u_x + u_y / 4 = 0.3 along y at u_x = 1/2: positive in the whole voxel (the extended
    // plane is crossed at u_y = -0.8, in the occupied whole voxel below, which the ray crosses
    // first).
    let tilted = SplitPlane { normal: [1.0, 0.25, 0.0], offset: 0.3 };
    let below = [1, 0, 1];
    let (g, _, b) = small(&[SPLIT, below], tilted, &[values[0], values[1], (below, false, sc, gc)]);
    let below_slot = g.slot(1, 0, 1).unwrap();
    assert_crossings(&g, &s, &[(below, below_slot, w, w), (SPLIT, b, 2.0 * w, w)]);
    assert_exact_t(&g, &s, &MarchOptions::exact(), step(step(1.0, tc.0, tc.1), tb.0, tb.1));
    assert_exact_t(&g, &s, &MarchOptions::exact().exponential(), (-(tc.0 + tb.0)).exp());
}

// ---------------------------------------------------------------------------------------------
// 5. Free flights in a split voxel.

/// Bisection for the distance `d` in `[0, hi]` where the decreasing `t(d)` equals `u`.
fn solve(t: impl Fn(f64) -> f64, u: f64, hi: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, hi);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if t(mid) > u {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn free_flights_land_in_the_right_part_at_the_analytic_distance() {
    let w = f64::from(VS);
    let (sa, ga, sb, gb) = (4.0f32, 0.25f32, 12.0f32, 0.7f32);
    let (g, a, b) = small(&[SPLIT], X_HALF, &[(SPLIT, false, sa, ga), (SPLIT, true, sb, gb)]);
    let (sa, ga, sb, gb) = (f64::from(sa), f64::from(ga), f64::from(sb), f64::from(gb));
    let half = 0.5 * w;
    let fwd = seg([-1.0, 1.375, 1.625], [5.0, 1.375, 1.625]);
    let rev = seg([5.0, 1.375, 1.625], [-1.0, 1.375, 1.625]);
    let exp = MarchOptions::exact().exponential();
    let nonexp = MarchOptions::exact();
    let (mut in_a, mut in_b) = (0, 0);
    for (s, entry, (s1, g1, slot1), (s2, g2, slot2)) in
        [(fwd, 2.0 * w, (sa, ga, a), (sb, gb, b)), (rev, 3.0 * w, (sb, gb, b), (sa, ga, a))]
    {
        let dir = s.direction().unwrap().map(f64::from);
        for tau in [0.05f64, 0.3, 0.49, 0.51, 0.9, 1.4, 1.95, 2.3] {
            let u = (-tau).exp() as f32;
            let tau = -f64::from(u).ln();
            // Beer-Lambert: the first part holds depth s1 * half, the voxel s1 * half + s2 * half.
            let want = if tau <= s1 * half {
                Some((entry + tau / s1, slot1))
            } else if tau <= (s1 + s2) * half {
                Some((entry + half + (tau - s1 * half) / s2, slot2))
            } else {
                None
            };
            // Non-exponential: T(d) part by part, solved here by bisection.
            let t_of = |d: f64| {
                let x = d - entry;
                if x <= 0.0 {
                    1.0
                } else if x <= half {
                    step(1.0, s1 * x, g1)
                } else {
                    step(step(1.0, s1 * half, g1), s2 * (x - half).min(half), g2)
                }
            };
            let t_end = t_of(entry + w);
            let want_nonexp = if f64::from(u) < t_end {
                None
            } else {
                let d = solve(t_of, f64::from(u), entry + w);
                Some((d, if d - entry <= half { slot1 } else { slot2 }))
            };
            for (options, want) in [(exp, want), (nonexp, want_nonexp)] {
                let got = sample(&g, &s, u, &options);
                let packet = sample_packet(&g, &[s, s], &[u, u], &options, &mut NoCounter);
                assert_eq!(packet[0], packet[1]);
                match (packet[0], got) {
                    (Some(p), Some(f)) => {
                        assert_eq!(p.voxel, f.voxel);
                        assert!((p.distance - f.distance).abs() <= 1e-6, "{p:?} vs {f:?}");
                    }
                    (p, f) => assert_eq!(p, f, "packet vs scalar"),
                }
                match (got, want) {
                    (None, None) => {}
                    (Some(f), Some((d, slot))) => {
                        assert_eq!(f.voxel, SPLIT);
                        assert!(
                            (f64::from(f.distance) - d).abs() <= 1e-6,
                            "{options:?} {s:?} u={u}: {} vs {d}",
                            f.distance
                        );
                        // The renderer's part at the event.
                        let p: [f64; 3] =
                            core::array::from_fn(|k| f64::from(s.start[k]) + dir[k] * d);
                        assert_eq!(g.slot_at(SPLIT, p), Some(slot), "{options:?} u={u} d={d}");
                        let q: [f64; 3] = core::array::from_fn(|k| {
                            f64::from(s.start[k]) + dir[k] * f64::from(f.distance)
                        });
                        assert_eq!(g.slot_at(SPLIT, q), Some(slot), "{options:?} u={u}");
                        if slot == a {
                            in_a += 1;
                        } else {
                            in_b += 1;
                        }
                    }
                    (got, want) => panic!("{options:?} {s:?} u={u}: {got:?} vs {want:?}"),
                }
            }
        }
    }
    assert!(in_a >= 8 && in_b >= 8, "{in_a} events in a, {in_b} in b");
}

// ---------------------------------------------------------------------------------------------
// 6. Packets, streams and batches against the scalar path on random split grids.

/// `grid` with a random positive definite SGGX matrix in every payload slot.
fn with_matrices(mut grid: SparseGrid, seed: u64) -> SparseGrid {
    let mut r = SplitMix64::new(seed);
    let mut m: [Vec<f32>; 6] = Default::default();
    for _ in 0..grid.payload_slots() {
        let v: [f64; 3] = core::array::from_fn(|_| r.uniform(-1.0, 1.0));
        let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-3);
        let n = v.map(|c| c / len);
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
    for (kind, values) in SGGX_CHANNELS.into_iter().zip(m) {
        grid.add_channel(kind, values).unwrap();
    }
    grid
}

fn split_cases() -> Vec<(&'static str, SparseGrid, Vec<Segment>)> {
    let (_, plain, _) = random_split(12, 0.5, 31, 3, None);
    let (_, placed, _) = random_split(13, 0.5, 32, 2, Some(([0.1, -0.2, 0.05], 0.09)));
    let plain = randomise(plain, 33);
    vec![
        ("random12 split", plain.clone(), random_segments(3000, 34)),
        ("random13 placed split", randomise(placed, 35), random_segments(3000, 36)),
        ("random12 split SGGX", with_matrices(plain.clone(), 37), random_segments(2000, 38)),
        (
            "random12 split compact",
            plain.with_storage(Storage::Compact).unwrap(),
            random_segments(2000, 39),
        ),
    ]
}

fn all_options() -> Vec<MarchOptions> {
    vec![
        MarchOptions::exact(),
        MarchOptions::exact().exponential(),
        MarchOptions::fixed_step(0.5),
        MarchOptions::fixed_step(0.5).exponential(),
        MarchOptions::fixed_step(2.0),
    ]
}

#[test]
fn split_packets_match_scalar_lane_by_lane() {
    for (name, grid, segs) in split_cases() {
        for options in all_options() {
            let mut worst = 0.0f32;
            for chunk in segs.chunks(8) {
                let t = transmittance_packet(&grid, chunk, &options, &mut NoCounter);
                for (lane, seg) in chunk.iter().enumerate() {
                    let want = transmittance(&grid, seg, &options);
                    let err = (t[lane] - want).abs();
                    assert!(err <= LANE_TOL, "{name} {options:?} {seg:?}: {} vs {want}", t[lane]);
                    worst = worst.max(err);
                }
            }
            println!("{name} {options:?}: max |lane - scalar| = {worst:.2e}");
            // Lane counts: the same voxels and payload, lane by lane.
            for chunk in segs.chunks(8).step_by(5) {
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
fn split_packet_sampling_matches_scalar_lane_by_lane() {
    for (name, grid, segs) in split_cases() {
        for options in [
            MarchOptions::exact(),
            MarchOptions::exact().exponential(),
            MarchOptions::fixed_step(0.5),
            MarchOptions::fixed_step(0.5).exponential(),
        ] {
            let mut rng = SplitMix64::new(40);
            let us: Vec<f32> = (0..segs.len()).map(|_| rng.uniform(0.01, 0.99) as f32).collect();
            let (mut worst, mut events) = (0.0f32, 0);
            for (chunk, u) in segs.chunks(8).zip(us.chunks(8)) {
                let got = sample_packet(&grid, chunk, u, &options, &mut NoCounter);
                for (lane, seg) in chunk.iter().enumerate() {
                    let want = sample(&grid, seg, u[lane], &options);
                    match (got[lane], want) {
                        (Some(g), Some(w)) => {
                            events += 1;
                            assert_eq!(g.voxel, w.voxel, "{name} {options:?} {seg:?}");
                            worst = worst.max((g.distance - w.distance).abs());
                        }
                        (None, None) => {}
                        (g, w) => panic!("{name} {options:?} {seg:?}: lane {g:?} vs {w:?}"),
                    }
                }
            }
            println!("{name} {options:?}: {events} events, max |distance| = {worst:.2e}");
            assert!(worst < 5e-5, "{name} {options:?}: {worst:e}");
            assert!(events > 50, "{name} {options:?}");
            // The batch drivers: packets of eight, each lane its packet's result.
            let many = sample_many(&grid, &segs, &us, &options);
            let serial = sample_many(&grid, &segs, &us, &options.one_thread());
            assert_eq!(many, serial, "{name} {options:?}");
            for (i, (chunk, u)) in segs.chunks(8).zip(us.chunks(8)).enumerate() {
                let got = sample_packet(&grid, chunk, u, &options, &mut NoCounter);
                assert_eq!(&many[8 * i..8 * i + chunk.len()], &got[..chunk.len()]);
            }
            let scalar = sample_many(&grid, &segs, &us, &options.scalar().one_thread());
            for (i, seg) in segs.iter().enumerate() {
                assert_eq!(scalar[i], sample(&grid, seg, us[i], &options));
            }
        }
    }
}

#[test]
fn split_streams_and_batches_match_packets() {
    for (name, grid, segs) in split_cases() {
        for options in all_options() {
            let mut stream = vec![0.0f32; segs.len()];
            transmittance_stream(&grid, &segs, &options, &mut stream, &mut NoCounter);
            let many = transmittance_many(&grid, &segs, &options);
            let serial = transmittance_many(&grid, &segs, &options.one_thread());
            let scalar = transmittance_many(&grid, &segs, &options.scalar().one_thread());
            for (i, chunk) in segs.chunks(8).enumerate() {
                let t = transmittance_packet(&grid, chunk, &options, &mut NoCounter);
                for (lane, seg) in chunk.iter().enumerate() {
                    let k = 8 * i + lane;
                    let got = stream[k];
                    assert_eq!(got.to_bits(), t[lane].to_bits(), "{name} {options:?} {seg:?}");
                    assert_eq!(many[k].to_bits(), got.to_bits(), "{name} {options:?} {seg:?}");
                    assert_eq!(serial[k].to_bits(), got.to_bits(), "{name} {options:?}");
                    let want = transmittance(&grid, seg, &options);
                    assert_eq!(scalar[k].to_bits(), want.to_bits(), "{name} {options:?}");
                    assert!((got - want).abs() <= LANE_TOL, "{name} {options:?} {seg:?}");
                }
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 7. The crossings of a split grid: the unsplit crossings cut at the planes.

/// Which side of `plane` the point at world distance `d` along `s` lies on, in the voxel's
/// own coordinates (f64).
fn side_at(grid: &SparseGrid, s: &Segment, d: f64, voxel: [u32; 3], plane: &SplitPlane) -> f64 {
    let (p0, p1) = (s.start.map(f64::from), s.end.map(f64::from));
    let delta: [f64; 3] = core::array::from_fn(|k| p1[k] - p0[k]);
    let len = (delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2]).sqrt();
    let (o, vs) = (grid.origin().map(f64::from), f64::from(grid.voxel_size()));
    let u: [f64; 3] =
        core::array::from_fn(|k| (p0[k] + delta[k] * (d / len) - o[k]) / vs - f64::from(voxel[k]));
    (0..3).map(|k| f64::from(plane.normal[k]) * u[k]).sum::<f64>() - f64::from(plane.offset)
}

/// Plane and second-part slot of each split voxel, by slot, from the list itself (second parts
/// follow the occupied slots in ascending first-part order).
fn plane_table(grid: &SparseGrid, list: &[(u32, SplitPlane)]) -> Vec<Option<(SplitPlane, u32)>> {
    let mut sorted = list.to_vec();
    sorted.sort_by_key(|s| s.0);
    let mut table = vec![None; grid.occupied_voxels() as usize];
    for (i, &(slot, plane)) in sorted.iter().enumerate() {
        table[slot as usize] = Some((plane, grid.occupied_voxels() + i as u32));
    }
    table
}

#[test]
fn split_crossings_cut_the_whole_crossings_at_the_planes() {
    for (placement, seed) in [(None, 51), (Some(([0.1f32, -0.2, 0.05], 0.09f32)), 52)] {
        let (whole, split, list) = random_split(12, 0.5, seed, 2, placement);
        let table = plane_table(&whole, &list);
        let segs = random_segments(3000, seed + 10);
        let (mut cut, mut checked, mut near) = (0, 0, 0);
        for s in &segs {
            let w = crossings_of(&whole, s);
            let p = crossings_of(&split, s);
            let mut rest = p.as_slice();
            for c in &w {
                let Some((plane, second)) = table[c.slot as usize] else {
                    assert_eq!(rest.first(), Some(c), "{s:?}: a whole voxel");
                    rest = &rest[1..];
                    continue;
                };
                let pieces = rest.iter().take(2).take_while(|q| q.voxel == c.voxel).count();
                assert!(pieces >= 1, "{s:?}: {c:?} missing in {p:?}");
                let (mine, tail) = rest.split_at(pieces);
                rest = tail;
                assert_eq!(mine[0].entry.to_bits(), c.entry.to_bits(), "{s:?}: {mine:?} {c:?}");
                let sum: f64 = mine.iter().map(|q| f64::from(q.length)).sum();
                let tol = 2.0 * ulp(f64::from(c.exit()));
                assert!((sum - f64::from(c.length)).abs() <= tol, "{s:?}: {mine:?} vs {c:?}");
                if pieces == 2 {
                    cut += 1;
                    assert_ne!(mine[0].slot, mine[1].slot, "{s:?}: {mine:?}");
                    assert!((mine[0].exit() - mine[1].entry).abs() <= 2.0 * tol as f32);
                }
                for q in mine {
                    assert!(q.slot == c.slot || q.slot == second, "{s:?}: {q:?}");
                    let mid = f64::from(q.entry) + 0.5 * f64::from(q.length);
                    let side = side_at(&split, s, mid, c.voxel, &plane);
                    if side.abs() < 1e-4 {
                        near += 1;
                        continue;
                    }
                    checked += 1;
                    let want = if side > 0.0 { second } else { c.slot };
                    assert_eq!(q.slot, want, "{s:?}: {q:?} at side {side}, {mine:?}");
                }
            }
            assert!(rest.is_empty(), "{s:?}: extra crossings {rest:?}");
        }
        println!("{placement:?}: {cut} voxels cut, {checked} pieces checked, {near} at the plane");
        assert!(cut > 500 && checked > 2000, "{cut} cut, {checked} checked");
    }
}

// ---------------------------------------------------------------------------------------------
// 8. Fixed-step samples read the part on the sample point's side.

/// The trilinear stencil of index-space point `x` (f64): lowest corner and per-axis weights.
fn stencil(x: [f64; 3]) -> ([i64; 3], [[f64; 2]; 3]) {
    let b = x.map(|c| (c - 0.5).floor());
    let f: [f64; 3] = core::array::from_fn(|k| x[k] - 0.5 - b[k]);
    (b.map(|c| c as i64), f.map(|f| [1.0 - f, f]))
}

#[test]
fn fixed_step_samples_read_the_part_on_the_points_side() {
    // Along x through the split voxel and its whole neighbours, steps of 1/4 voxel from u_x = 0
    // to 4: sample points at x = 1/8 + k/4, never on the plane x = 3/2.
    let values = [
        (SPLIT, false, 3.0f32, 0.2f32),
        (SPLIT, true, 11.0, 0.9),
        ([0, 1, 1], false, 2.0, 0.5),
        ([2, 1, 1], false, 6.0, 0.65),
        ([1, 0, 2], false, 1.5, 0.4),
    ];
    let occupied: Vec<[u32; 3]> = values.iter().filter(|v| !v.1).map(|v| v.0).collect();
    let (g, a, b) = small(&occupied, X_HALF, &values);
    let (y, z) = (1.375f64, 1.625f64);
    let s = seg([0.0, y as f32, z as f32], [4.0, y as f32, z as f32]);
    let mut out = Vec::new();
    samples(&g, &s, 0.25, &mut out).unwrap();
    let h = 0.25 * f64::from(VS);
    let (mut first, mut second, mut outside) = (0, 0, 0);
    // The field written here: each corner's part by the side of the sample point.
    let params = |v: [i64; 3], x: [f64; 3]| -> Option<(u32, f64, f64)> {
        if v.iter().any(|&c| c < 0 || c >= i64::from(N)) {
            return None;
        }
        let v = v.map(|c| c as u32);
        let slot = g.slot(v[0], v[1], v[2])?;
        let slot = if v == SPLIT && x[0] - 1.0 > 0.5 { b } else { slot };
        let (sv, gv) = values
            .iter()
            .find(|e| e.0 == v && (e.1 == (slot == b)))
            .map(|e| (f64::from(e.2), f64::from(e.3)))
            .unwrap();
        Some((slot, sv, gv))
    };
    let (mut depth, mut t) = (0.0f64, 1.0f64);
    for k in 0..16 {
        let x = [0.125 + 0.25 * f64::from(k), y, z];
        let (base, w) = stencil(x);
        let (mut sigma, mut weighted) = (0.0f64, 0.0f64);
        let mut slots = [NO_SLOT; 8];
        for (corner, corner_slot) in slots.iter_mut().enumerate() {
            let d = [corner & 1, corner >> 1 & 1, corner >> 2];
            let v: [i64; 3] = core::array::from_fn(|a| base[a] + d[a] as i64);
            let weight = w[0][d[0]] * w[1][d[1]] * w[2][d[2]];
            if let Some((slot, sv, gv)) = params(v, x) {
                sigma += weight * sv;
                weighted += weight * sv * gv;
                *corner_slot = slot;
                if v == [1, 1, 1] {
                    if slot == a {
                        first += 1;
                    } else {
                        second += 1;
                    }
                    if !(1.0..=2.0).contains(&x[0]) {
                        outside += 1;
                    }
                }
            }
        }
        depth += sigma * h;
        if sigma > 0.0 {
            t = step(t, sigma * h, weighted / sigma);
        }
        let got = out.iter().find(|p| (f64::from(p.start) - f64::from(k) * h).abs() < 1e-9);
        if slots == [NO_SLOT; 8] {
            assert_eq!(got, None, "sample {k} at {x:?} has no occupied corner");
            continue;
        }
        let got = got.unwrap_or_else(|| panic!("sample {k} missing: {out:?}"));
        assert_eq!(got.slots, slots, "sample {k} at {x:?}");
        assert!((f64::from(got.length) - h).abs() < 1e-9);
    }
    assert!(first >= 3 && second >= 3 && outside >= 2, "{first} {second} {outside}");
    // The forward fixed-step marchers interpolate the same field.
    for (options, want) in [
        (MarchOptions::fixed_step(0.25).exponential(), (-depth).exp()),
        (MarchOptions::fixed_step(0.25), t),
    ] {
        let got = transmittance(&g, &s, &options);
        assert!((f64::from(got) - want).abs() <= 2e-6, "{options:?}: {got} vs {want}");
        let packet = transmittance_packet(&g, &[s], &options, &mut NoCounter)[0];
        assert!((f64::from(packet) - want).abs() <= 2e-6, "{options:?}: {packet} vs {want}");
    }

    // Random split grids: every occupied corner of every sample against the plane evaluated
    // here at the sample point (the plane extended beyond the voxel).
    for (placement, seed) in [(None, 61), (Some(([0.1f32, -0.2, 0.05], 0.09f32)), 62)] {
        let (whole, split, list) = random_split(12, 0.5, seed, 2, placement);
        let table = plane_table(&whole, &list);
        let (o, vs) = (split.origin().map(f64::from), f64::from(split.voxel_size()));
        let n = i64::from(split.resolution());
        let (mut checked, mut beyond) = (0, 0);
        for s in random_segments(1500, seed + 10) {
            let mut out = Vec::new();
            samples(&split, &s, 0.7, &mut out).unwrap();
            let (p0, p1) = (s.start.map(f64::from), s.end.map(f64::from));
            let delta: [f64; 3] = core::array::from_fn(|k| p1[k] - p0[k]);
            let len = (delta[0] * delta[0] + delta[1] * delta[1] + delta[2] * delta[2]).sqrt();
            for p in &out {
                let mid = f64::from(p.start) + 0.5 * f64::from(p.length);
                let x: [f64; 3] =
                    core::array::from_fn(|k| (p0[k] + delta[k] * (mid / len) - o[k]) / vs);
                let (base, w) = stencil(x);
                let frac: [f64; 3] = core::array::from_fn(|k| x[k] - 0.5 - base[k] as f64);
                if frac.iter().any(|&f| f.min(1.0 - f) < 1e-4) {
                    continue; // the stencil itself is a rounding away from another
                }
                for corner in 0..8usize {
                    let d = [corner & 1, corner >> 1 & 1, corner >> 2];
                    let v: [i64; 3] = core::array::from_fn(|a| base[a] + d[a] as i64);
                    let weight = w[0][d[0]] * w[1][d[1]] * w[2][d[2]];
                    let slot = if v.iter().all(|&c| (0..n).contains(&c)) {
                        whole.slot(v[0] as u32, v[1] as u32, v[2] as u32)
                    } else {
                        None
                    };
                    let Some(slot) = slot else {
                        assert_eq!(p.slots[corner], NO_SLOT, "{s:?} {p:?}: empty corner {v:?}");
                        continue;
                    };
                    assert!((f64::from(p.weights[corner]) - weight).abs() < 1e-4, "{p:?}");
                    let Some((plane, second)) = table[slot as usize] else {
                        assert_eq!(p.slots[corner], slot, "{s:?} {p:?}: whole corner {v:?}");
                        continue;
                    };
                    let u: [f64; 3] = core::array::from_fn(|k| x[k] - v[k] as f64);
                    let side = (0..3).map(|k| f64::from(plane.normal[k]) * u[k]).sum::<f64>()
                        - f64::from(plane.offset);
                    if side.abs() < 1e-4 {
                        continue;
                    }
                    let want = if side > 0.0 { second } else { slot };
                    assert_eq!(p.slots[corner], want, "{s:?} {p:?}: corner {v:?} side {side}");
                    checked += 1;
                    if u.iter().any(|&c| !(0.0..=1.0).contains(&c)) {
                        beyond += 1;
                    }
                }
            }
        }
        println!("{placement:?}: {checked} split corners checked, {beyond} beyond their voxel");
        assert!(checked > 5000 && beyond > 2000, "{checked} {beyond}");
    }
}
