//! Far and long segments: endpoints from 1 to `f32::MAX` away from the grid, both directions,
//! exact DDA and fixed steps, transmittance and free-flight sampling, scalar, packet and stream
//! paths, against references that do not use the marchers' traversal:
//!
//! - closed forms on a grid of constant `sigma_t` and `gamma` (axis-aligned chords of known
//!   length: `T = f(sigma chord, gamma)`, the flight at `tau_U / sigma` past the entry);
//! - the `f64` oracle (`nonexp_simd::reference`, its own clip and plane crossings) on a
//!   near segment of the *same line*: the far endpoints are exact multiples of one direction
//!   through the world origin, so the line is known exactly and the near segment's `f64`
//!   answer is the far segment's.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use core::ops::ControlFlow;

use nonexp_core::inverse::optical_depth;
use nonexp_core::kernel::transmittance as kernel;
use nonexp_grid::procedural::shell;
use nonexp_grid::{SparseGrid, SGGX_CHANNELS};
use nonexp_simd::march::{sample, sample_many, transmittance, transmittance_many, MarchOptions};
use nonexp_simd::packet::{sample_packet, transmittance_packet};
use nonexp_simd::reference;
use nonexp_simd::traverse::{for_each_crossing, samples};
use nonexp_simd::Segment;

/// Distances of the far endpoints from the grid (world units).
const FAR: [f32; 6] = [1.0, 1.0e3, 1.0e6, 1.0e20, 1.0e38, f32::MAX];

/// The target: absolute error in `T` against `f64`.
const T_TOL: f64 = 5e-6;

/// Exact DDA and fixed steps of one and a half voxel, both models.
fn modes() -> Vec<MarchOptions> {
    let mut v = Vec::new();
    for o in [MarchOptions::exact(), MarchOptions::fixed_step(1.0), MarchOptions::fixed_step(0.5)] {
        v.push(o);
        v.push(o.exponential());
    }
    v
}

/// `T` of every segment by every path: scalar one by one, packets of eight, and the batch
/// driver (refilled streams in exact mode) on one thread.
fn all_paths(
    grid: &SparseGrid,
    segs: &[Segment],
    o: &MarchOptions,
) -> Vec<(&'static str, Vec<f32>)> {
    let scalar = segs.iter().map(|s| transmittance(grid, s, &o.scalar())).collect();
    let packet = segs
        .chunks(8)
        .flat_map(|c| {
            transmittance_packet(grid, c, o, &mut nonexp_simd::counters::NoCounter)
                .into_iter()
                .take(c.len())
        })
        .collect();
    let many = transmittance_many(grid, segs, &o.one_thread());
    vec![("scalar", scalar), ("packet", packet), ("stream", many)]
}

/// Free flights of every segment by every path, as distances (`None`: no event).
fn all_flights(
    grid: &SparseGrid,
    segs: &[Segment],
    us: &[f32],
    o: &MarchOptions,
) -> Vec<(&'static str, Vec<Option<f32>>)> {
    let scalar = segs
        .iter()
        .zip(us)
        .map(|(s, &u)| sample(grid, s, u, &o.scalar()).map(|f| f.distance))
        .collect();
    let packet = segs
        .chunks(8)
        .zip(us.chunks(8))
        .flat_map(|(c, u)| {
            sample_packet(grid, c, u, o, &mut nonexp_simd::counters::NoCounter)
                .into_iter()
                .take(c.len())
                .map(|f| f.map(|f| f.distance))
        })
        .collect();
    let many = sample_many(grid, segs, us, &o.one_thread())
        .into_iter()
        .map(|f| f.map(|f| f.distance))
        .collect();
    vec![("scalar", scalar), ("packet", packet), ("many", many)]
}

/// One ulp of `f32` at `x` (normal range).
fn ulp(x: f64) -> f64 {
    let x = x.abs() as f32;
    f64::from(f32::from_bits(x.to_bits() + 1) - x)
}

const N: u32 = 16;
const SIGMA: f32 = 3.0;
const GAMMA: f32 = 0.5;
/// A voxel centre in `y` and `z`, so the trilinear field along the chord is that of one row.
const Y: f32 = 8.5 / 16.0;
const Z: f32 = 5.5 / 16.0;
/// An end inside the grid, in the constant part of the trilinear field.
const INSIDE: f32 = 6.5 / 16.0;

/// The unit cube filled with `SIGMA` in mode `GAMMA`.
fn constant_grid() -> SparseGrid {
    let count = (N * N * N) as usize;
    SparseGrid::from_dense(N, &vec![SIGMA; count], Some(&vec![GAMMA; count])).unwrap()
}

fn closed_form_t(chord: f64, exponential: bool) -> f64 {
    let tau = f64::from(SIGMA) * chord;
    if exponential {
        (-tau).exp()
    } else {
        kernel(tau, f64::from(GAMMA))
    }
}

/// Axis-aligned segments along x at `(Y, Z)`: `(segment, chord in [0, 1], distance from the
/// start to the entry)`, from every far distance to every far distance or to `INSIDE`, both
/// directions.
fn axis_cases() -> Vec<(Segment, f64, f64)> {
    let mut out = Vec::new();
    for &a in &FAR {
        let ends: Vec<f32> = FAR.iter().map(|&b| 1.0 + b).chain([INSIDE]).collect();
        for &b in &ends {
            // The far end at 1 + b is b past the face x = 1 (f32 absorbs the 1 beyond 2^24).
            let (x0, x1) = (-a, b);
            let chord = f64::from(x1).min(1.0) - 0.0;
            out.push((Segment::new([x0, Y, Z], [x1, Y, Z]), chord, -f64::from(x0)));
            let entry = if x1 > 1.0 { f64::from(x1) - 1.0 } else { 0.0 };
            out.push((Segment::new([x1, Y, Z], [x0, Y, Z]), chord, entry));
        }
    }
    out
}

#[test]
fn constant_grid_transmittance_is_the_closed_form_from_any_distance() {
    let grid = constant_grid();
    let cases = axis_cases();
    let segs: Vec<Segment> = cases.iter().map(|c| c.0).collect();
    let mut worst = 0.0f64;
    for o in modes() {
        for (path, got) in all_paths(&grid, &segs, &o) {
            for ((seg, chord, _), t) in cases.iter().zip(&got) {
                let want = closed_form_t(*chord, o.exponential);
                let err = (f64::from(*t) - want).abs();
                worst = worst.max(err);
                assert!(err <= T_TOL, "{path} {o:?} {seg:?}: T = {t}, closed form {want}");
            }
        }
    }
    println!("constant grid, axis chords: max |T - closed form| = {worst:.3e}");
}

#[test]
fn lengths_past_f32_max_are_marched() {
    // |end - start| = 6e38 and 2 f32::MAX overflow f32; the part inside is one unit long.
    let grid = constant_grid();
    for (x0, x1) in [(-3.0e38f32, 3.0e38f32), (-f32::MAX, f32::MAX), (f32::MAX, -f32::MAX)] {
        let seg = Segment::new([x0, Y, Z], [x1, Y, Z]);
        for o in modes() {
            let t = transmittance(&grid, &seg, &o);
            let want = closed_form_t(1.0, o.exponential);
            assert!((f64::from(t) - want).abs() <= T_TOL, "{o:?} {seg:?}: {t} vs {want}");
        }
    }
}

#[test]
fn free_flights_are_measured_from_the_original_start() {
    let grid = constant_grid();
    let cases = axis_cases();
    let segs: Vec<Segment> = cases.iter().map(|c| c.0).collect();
    let mut worst = 0.0f64;
    for &u in &[0.5f32, 0.2] {
        let us = vec![u; segs.len()];
        // Exact DDA and steps of one voxel: past the first step (weight 1/2 on the entry face)
        // both give the flight at tau_U / sigma past the entry.
        for o in [MarchOptions::exact(), MarchOptions::fixed_step(1.0)] {
            for o in [o, o.exponential()] {
                let tau = if o.exponential {
                    -f64::from(u).ln()
                } else {
                    optical_depth(f64::from(u), f64::from(GAMMA))
                };
                let inside = tau / f64::from(SIGMA);
                assert!(inside > 1.0 / 32.0 && inside < 0.9, "tau {tau}");
                for (path, got) in all_flights(&grid, &segs, &us, &o) {
                    for ((seg, chord, entry), d) in cases.iter().zip(&got) {
                        let want = (inside < chord - 1.0 / 32.0).then_some(entry + inside);
                        match (d, want) {
                            (Some(d), Some(w)) => {
                                let err = (f64::from(*d) - w).abs();
                                let tol = (4.0 * ulp(w)).max(2e-6);
                                worst = worst.max(err / tol);
                                assert!(err <= tol, "{path} {o:?} u={u} {seg:?}: {d} vs {w}");
                            }
                            (None, None) => {}
                            _ => panic!("{path} {o:?} u={u} {seg:?}: {d:?} vs {want:?}"),
                        }
                    }
                }
            }
        }
    }
    println!("constant grid flights: max error / tolerance = {worst:.3}");
}

#[test]
fn crossings_and_samples_are_measured_from_the_original_start() {
    let grid = constant_grid();
    for &a in &FAR {
        let seg = Segment::new([-a, Y, Z], [INSIDE, Y, Z]);
        let (mut first, mut total) = (None, 0.0f64);
        for_each_crossing(&grid, &seg, |c| {
            first.get_or_insert(c.entry);
            total += f64::from(c.length);
            ControlFlow::Continue(())
        })
        .unwrap();
        let first = f64::from(first.unwrap());
        assert!(
            (first - f64::from(a)).abs() <= (2.0 * ulp(f64::from(a))).max(1e-6),
            "{a}: {first}"
        );
        assert!((total - f64::from(INSIDE)).abs() < 1e-6, "{a}: {total}");
        let mut out = Vec::new();
        samples(&grid, &seg, 1.0, &mut out).unwrap();
        // The first step starts on the box of the interpolation, half a voxel before x = 0.
        let want = f64::from(a) - 1.0 / 32.0;
        let start = f64::from(out.first().unwrap().start);
        assert!((start - want).abs() <= (2.0 * ulp(want)).max(1e-6), "{a}: {start} vs {want}");
        let length: f64 = out.iter().map(|s| f64::from(s.length)).sum();
        assert!((length - f64::from(INSIDE) - 1.0 / 32.0).abs() < 1e-6, "{a}: {length}");
    }
}

#[test]
fn sggx_grids_march_far_segments_too() {
    // S = identity: projected area 1 in every direction, so the closed form is unchanged.
    let mut grid = constant_grid();
    let occ = grid.occupied_voxels() as usize;
    for (c, kind) in SGGX_CHANNELS.into_iter().enumerate() {
        grid.add_channel(kind, vec![if c < 3 { 1.0 } else { 0.0 }; occ]).unwrap();
    }
    for (seg, chord, entry) in axis_cases() {
        for o in modes() {
            let t = transmittance(&grid, &seg, &o);
            let want = closed_form_t(chord, o.exponential);
            assert!((f64::from(t) - want).abs() <= T_TOL, "{o:?} {seg:?}: {t} vs {want}");
        }
        let o = MarchOptions::exact();
        let inside = optical_depth(0.5f64, f64::from(GAMMA)) / f64::from(SIGMA);
        if inside < chord {
            let d = f64::from(sample(&grid, &seg, 0.5, &o).unwrap().distance);
            let w = entry + inside;
            assert!((d - w).abs() <= (4.0 * ulp(w)).max(2e-6), "{seg:?}: {d} vs {w}");
        }
    }
}

/// Directions with power-of-two components: `D v` is exact for every `f32` `D`.
const DIRECTIONS: [[f32; 3]; 3] = [[1.0, 0.5, 0.25], [-0.25, 1.0, 0.5], [0.5, -0.25, -1.0]];

/// The 64^3 shell placed so that the world origin is inside it but on no voxel plane.
fn placed_shell() -> SparseGrid {
    shell(64).with_placement([-0.3, -0.45, -0.55], 1.0 / 64.0).unwrap()
}

fn scaled(v: [f32; 3], d: f32) -> [f32; 3] {
    v.map(|c| c * d)
}

/// Segments on lines through the world origin from `-a v` to `b v` (and back), with the near
/// segment of the same line that the oracle is given.
fn oblique_cases() -> Vec<(Segment, Segment)> {
    let mut out = Vec::new();
    for v in DIRECTIONS {
        for &a in &FAR {
            for &b in FAR.iter().chain(&[0.125]) {
                let far = Segment::new(scaled(v, -a), scaled(v, b));
                let near = Segment::new(scaled(v, -a.min(2.0)), scaled(v, b.min(2.0)));
                out.push((far, near));
                out.push((Segment::new(far.end, far.start), Segment::new(near.end, near.start)));
            }
        }
    }
    out
}

#[test]
fn oblique_far_segments_match_the_f64_oracle() {
    let grid = placed_shell();
    let cases = oblique_cases();
    let segs: Vec<Segment> = cases.iter().map(|c| c.0).collect();
    let mut scratch = Vec::new();
    let mut worst = 0.0f64;
    for o in modes() {
        let want: Vec<f64> = cases
            .iter()
            .map(|(_, near)| match o.mode {
                nonexp_simd::march::Mode::Exact => {
                    reference::nearest(&grid, near, o.exponential, &mut scratch).0
                }
                nonexp_simd::march::Mode::FixedStep(h) => {
                    let (t, beer) = reference::trilinear(&grid, near, f64::from(h));
                    if o.exponential {
                        beer
                    } else {
                        t
                    }
                }
            })
            .collect();
        assert!(want.iter().any(|&t| t < 0.5), "the lines cross the shell");
        for (path, got) in all_paths(&grid, &segs, &o) {
            for ((seg, t), w) in segs.iter().zip(&got).zip(&want) {
                let err = (f64::from(*t) - w).abs();
                worst = worst.max(err);
                assert!(err <= T_TOL, "{path} {o:?} {seg:?}: T = {t}, f64 oracle {w}");
            }
        }
    }
    println!("placed shell, oblique lines: max |T - f64 oracle| = {worst:.3e}");
}

#[test]
fn the_far_axis_segment_through_the_shell_matches_the_f64_oracle() {
    // Set up in f32, this segment starts at index -6.4e7, where f32 steps by 4 voxels: the
    // crossings land whole voxels off (T = 0.039 for 0.333).
    let grid = shell(64);
    let far = Segment::new([-1.0e6, 0.5, 0.5], [1.0e6, 0.5, 0.5]);
    let near = Segment::new([-2.0, 0.5, 0.5], [2.0, 0.5, 0.5]);
    let mut scratch = Vec::new();
    for exponential in [false, true] {
        let want = reference::nearest(&grid, &near, exponential, &mut scratch).0;
        for seg in [far, Segment::new(far.end, far.start)] {
            for o in [MarchOptions::exact(), MarchOptions::exact().scalar()] {
                let o = if exponential { o.exponential() } else { o };
                let t = transmittance_many(&grid, &[seg], &o)[0];
                println!("{o:?} {seg:?}: T = {t:e}, f64 oracle {want:e}");
                assert!((f64::from(t) - want).abs() <= T_TOL, "{o:?} {seg:?}: {t} vs {want}");
            }
        }
    }
}
