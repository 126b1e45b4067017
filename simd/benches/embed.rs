//! What bringing an embedder's voxels in costs next to marching them, side by side in one run:
//! `cargo bench -p nonexp-simd --bench embed`.
//!
//! An embedder whose voxels live in its own `8^3` chunks hands them to
//! `nonexp_grid::BrickBuilder` (one copy, no per-voxel sort) and then marches the grid the
//! marchers read directly. Timed on the 128^3 shell: building the grid from every brick's mask
//! and values ("bricks_in", criterion elements = occupied voxels), and one pass of 400x250
//! camera rays ("camera_pass", elements = segments). Their time ratio says how many march passes
//! the copy costs; a trait over foreign voxels would cost on every pass instead.
#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nonexp_grid::procedural::shell;
use nonexp_grid::{BrickBuilder, SparseGrid, BRICK_EDGE};
use nonexp_simd::camera::Camera;
use nonexp_simd::march::{transmittance_many, MarchOptions};
use std::hint::black_box;

/// One chunk as the embedder keeps it: where it is, which voxels it holds, their values.
struct Chunk {
    brick: [u32; 3],
    mask: [u64; 8],
    sigma_t: Vec<f32>,
    gamma: Vec<f32>,
}

/// The grid's bricks as an embedder's own chunks.
fn chunks_of(grid: &SparseGrid) -> Vec<Chunk> {
    let b = grid.bricks_per_axis();
    let mut chunks = Vec::new();
    for bz in 0..b {
        for by in 0..b {
            for bx in 0..b {
                let Some(brick) = grid.brick(bx, by, bz) else { continue };
                let (mut sigma_t, mut gamma) = (Vec::new(), Vec::new());
                for bit in 0..512u32 {
                    let (x, y, z) = (bit % 8, bit / 8 % 8, bit / 64);
                    if brick.occupied(x, y, z) {
                        let e = BRICK_EDGE;
                        let (s, g) = grid.voxel(bx * e + x, by * e + y, bz * e + z);
                        sigma_t.push(s);
                        gamma.push(g);
                    }
                }
                chunks.push(Chunk { brick: [bx, by, bz], mask: brick.mask, sigma_t, gamma });
            }
        }
    }
    chunks
}

fn bricks_in(n: u32, chunks: &[Chunk]) -> SparseGrid {
    let mut builder = BrickBuilder::new(n).unwrap();
    for c in chunks {
        builder.push(c.brick, c.mask, &c.sigma_t, &c.gamma).unwrap();
    }
    builder.build().unwrap()
}

fn bench_embed(c: &mut Criterion) {
    let grid = shell(128);
    let chunks = chunks_of(&grid);
    let built = bricks_in(grid.resolution(), &chunks);
    for (i, j, k) in [(0, 0, 0), (64, 64, 1), (127, 5, 64)] {
        assert_eq!(built.voxel(i, j, k), grid.voxel(i, j, k), "voxel ({i}, {j}, {k})");
    }
    assert_eq!(built.occupied_voxels(), grid.occupied_voxels());
    let segments = Camera::default().segments(400, 250);
    let options = MarchOptions::exact();
    let mut g = c.benchmark_group("shell128_embed");
    g.sample_size(20);
    g.throughput(Throughput::Elements(u64::from(grid.occupied_voxels())));
    g.bench_function("bricks_in", |b| b.iter(|| bricks_in(128, black_box(&chunks))));
    g.throughput(Throughput::Elements(segments.len() as u64));
    g.bench_function("camera_pass", |b| {
        b.iter(|| transmittance_many(black_box(&built), black_box(&segments), &options))
    });
    g.finish();
}

criterion_group!(benches, bench_embed);
criterion_main!(benches);
