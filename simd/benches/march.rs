//! Marching throughput, side by side in one run:
//! `cargo bench -p nonexp-simd --bench march`.
//!
//! Segments per second (criterion "elements") for the scalar single-ray path and 8-lane
//! packets, non-exponential and exponential mode on the same grid and rays, fixed-step
//! marching, and 1 vs 2 threads. Before the timed groups, an untimed counting pass prints the
//! DDA steps of each case (for steps per second: steps per pass / time per pass).
#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nonexp_grid::procedural::random_grid;
use nonexp_grid::procedural::shell;
use nonexp_grid::SparseGrid;
use nonexp_simd::camera::Camera;
use nonexp_simd::counters::{Counts, NoCounter};
use nonexp_simd::march::{count_many, transmittance_many, MarchOptions};
use nonexp_simd::packet::transmittance_packet;
use nonexp_simd::segment::random_segments;
use nonexp_simd::Segment;
use std::hint::black_box;
use std::time::Duration;

struct Case {
    name: &'static str,
    grid: SparseGrid,
    segs: Vec<Segment>,
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "shell128_camera",
            grid: shell(128),
            segs: Camera::default().segments(400, 250),
        },
        Case {
            name: "random24_random",
            grid: random_grid(24, 0.4, 7),
            segs: random_segments(10_000, 7),
        },
        Case { name: "shell128_random", grid: shell(128), segs: random_segments(100_000, 8) },
    ]
}

/// Packet by packet: eight consecutive segments per packet, each packet run to its end.
fn packets(grid: &SparseGrid, segs: &[Segment], options: &MarchOptions) -> Vec<f32> {
    let mut out = Vec::with_capacity(segs.len());
    for chunk in segs.chunks(8) {
        out.extend_from_slice(
            &transmittance_packet(grid, chunk, options, &mut NoCounter)[..chunk.len()],
        );
    }
    out
}

fn report(case: &Case, label: &str, options: &MarchOptions) {
    let c: Counts = count_many(&case.grid, &case.segs, options);
    let rays = case.segs.len() as f64;
    eprintln!(
        "counts {} {label}: {} rays, {} steps ({} voxel + {} brick), {} occupied reads, {:.1} steps/ray, {:.1} payload bytes/ray",
        case.name,
        case.segs.len(),
        c.steps(),
        c.voxel_steps,
        c.brick_steps,
        c.occupied_voxels,
        c.steps() as f64 / rays,
        c.payload_bytes as f64 / rays
    );
}

fn bench_modes(c: &mut Criterion) {
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    for case in cases() {
        let exact = MarchOptions::exact();
        let exp = MarchOptions::exact().exponential();
        report(&case, "exact", &exact);
        let mut g = c.benchmark_group(case.name);
        g.throughput(Throughput::Elements(case.segs.len() as u64));
        g.sample_size(10)
            .measurement_time(Duration::from_secs(4))
            .warm_up_time(Duration::from_secs(1));
        let (grid, segs) = (&case.grid, &case.segs);
        g.bench_function("scalar_exact", |b| {
            b.iter(|| transmittance_many(grid, black_box(segs), &exact.scalar().one_thread()))
        });
        g.bench_function("packet_exact", |b| b.iter(|| packets(grid, black_box(segs), &exact)));
        g.bench_function("stream_exact", |b| {
            b.iter(|| transmittance_many(grid, black_box(segs), &exact.one_thread()))
        });
        g.bench_function("scalar_exp", |b| {
            b.iter(|| transmittance_many(grid, black_box(segs), &exp.scalar().one_thread()))
        });
        g.bench_function("packet_exp", |b| b.iter(|| packets(grid, black_box(segs), &exp)));
        g.bench_function("stream_exp", |b| {
            b.iter(|| transmittance_many(grid, black_box(segs), &exp.one_thread()))
        });
        // The rayon driver on a one-thread pool: its overhead against the plain serial loop.
        g.bench_function("rayon1_exact", |b| {
            b.iter(|| one.install(|| transmittance_many(grid, black_box(segs), &exact)))
        });
        g.finish();
    }
}

fn bench_fixed_step(c: &mut Criterion) {
    let case = &cases()[0];
    let fixed = MarchOptions::fixed_step(1.0);
    report(case, "fixed_step(1)", &fixed);
    let mut g = c.benchmark_group("shell128_camera_fixed_step1");
    g.throughput(Throughput::Elements(case.segs.len() as u64));
    g.sample_size(10).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_secs(1));
    g.bench_function("scalar", |b| {
        b.iter(|| {
            transmittance_many(&case.grid, black_box(&case.segs), &fixed.scalar().one_thread())
        })
    });
    g.bench_function("packet", |b| b.iter(|| packets(&case.grid, black_box(&case.segs), &fixed)));
    g.finish();
}

fn bench_threads(c: &mut Criterion) {
    let case = &cases()[0];
    let exact = MarchOptions::exact();
    let mut g = c.benchmark_group("shell128_camera_threads");
    g.throughput(Throughput::Elements(case.segs.len() as u64));
    g.sample_size(10).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_secs(1));
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        g.bench_function(format!("packet_exact_{threads}t"), |b| {
            b.iter(|| {
                pool.install(|| transmittance_many(&case.grid, black_box(&case.segs), &exact))
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_modes, bench_fixed_step, bench_threads);
criterion_main!(benches);
