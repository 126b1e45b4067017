//! One untimed pass of one marcher, for instruction counts under valgrind (immune to the load
//! of a shared machine, unlike wall time):
//!
//! ```sh
//! cargo bench -p nonexp-simd --bench march_instructions --no-run
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/deps/march_instructions-* CASE PATH MODE
//! ```
//!
//! `CASE` = `shell128_camera` | `random24_random` | `shell128_random`, `PATH` = `scalar` |
//! `packet` (packet by packet) | `stream` (refilled lanes) | `none` (setup only: grids and segments, to subtract) | `count` (prints the DDA
//! step counts), `MODE` = `exact` | `exp` |
//! `fixed1`. An optional fourth argument repeats the pass (for sampling profilers such as
//! `perf record -e cpu-clock`, which need more than one pass to see the marcher).
#![allow(clippy::unwrap_used, clippy::panic)]

use nonexp_grid::procedural::random_grid;
use nonexp_grid::procedural::shell;
use nonexp_simd::camera::Camera;
use nonexp_simd::counters::NoCounter;
use nonexp_simd::march::{count_many, transmittance_many, MarchOptions};
use nonexp_simd::segment::random_segments;
use nonexp_simd::Segment;
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let get = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let (case, path, mode) = (get(0, "shell128_camera"), get(1, "packet"), get(2, "exact"));
    let (grid, segs) = match case.as_str() {
        "shell128_camera" => (shell(128), Camera::default().segments(400, 250)),
        "random24_random" => (random_grid(24, 0.4, 7), random_segments(10_000, 7)),
        "shell128_random" => (shell(128), random_segments(100_000, 8)),
        other => panic!("unknown case {other}"),
    };
    let options = match mode.as_str() {
        "exact" => MarchOptions::exact(),
        "exp" => MarchOptions::exact().exponential(),
        "fixed1" => MarchOptions::fixed_step(1.0),
        other => panic!("unknown mode {other}"),
    };
    let repeat: usize = get(3, "1").parse().unwrap_or(1);
    let mut sum = 0.0f32;
    for _ in 0..repeat {
        sum += one_pass(&grid, &segs, &options, &case, &path, &mode);
    }
    if path == "count" {
        let c = count_many(&grid, &segs, &options);
        println!(
            "{case} {path} {mode}: sum T = {sum}, {} rays, {} steps ({} voxel, {} brick)",
            segs.len(),
            c.steps(),
            c.voxel_steps,
            c.brick_steps
        );
    }
}

fn one_pass(
    grid: &nonexp_grid::SparseGrid,
    segs: &[Segment],
    options: &MarchOptions,
    case: &str,
    path: &str,
    mode: &str,
) -> f32 {
    match path {
        "scalar" => transmittance_many(grid, black_box(segs), &(*options).scalar().one_thread())
            .iter()
            .sum(),
        "packet" => segs
            .chunks(8)
            .map(|c| {
                nonexp_simd::packet::transmittance_packet(
                    grid,
                    black_box(c),
                    options,
                    &mut NoCounter,
                )[..c.len()]
                    .iter()
                    .sum::<f32>()
            })
            .sum(),
        "stream" => {
            transmittance_many(grid, black_box(segs), &(*options).one_thread()).iter().sum()
        }
        "none" | "count" => 0.0,
        // Iterations against lane steps: how full the lanes are.
        "streamutil" => {
            let mut it = Iterations(0, 0);
            let mut out = vec![0.0; segs.len()];
            nonexp_simd::packet::transmittance_stream(grid, segs, options, &mut out, &mut it);
            println!(
                "{case} {mode}: {} stream iterations, {} lane steps, lanes {:.0}% full",
                it.0,
                it.1,
                100.0 * it.1 as f64 / (8.0 * it.0 as f64)
            );
            0.0
        }
        "util" => {
            let mut it = Iterations(0, 0);
            for chunk in segs.chunks(8) {
                let _ = nonexp_simd::packet::transmittance_packet(grid, chunk, options, &mut it);
            }
            println!(
                "{case} {mode}: {} packet iterations, {} lane steps, lanes {:.0}% full",
                it.0,
                it.1,
                100.0 * it.1 as f64 / (8.0 * it.0 as f64)
            );
            0.0
        }
        other => panic!("unknown path {other}"),
    }
}

/// Counts traversal iterations (one `voxel_steps` call each) and lane steps.
struct Iterations(u64, u64);

impl nonexp_simd::counters::Counter for Iterations {
    fn voxel_steps(&mut self, lanes: u32) {
        self.0 += 1;
        self.1 += u64::from(lanes.count_ones());
    }
    fn brick_steps(&mut self, lanes: u32) {
        self.1 += u64::from(lanes.count_ones());
    }
    fn payload(&mut self, _: u32, _: u32) {}
}
