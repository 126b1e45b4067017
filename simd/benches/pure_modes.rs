//! What a record of pure-mode bricks could save, side by side in one run:
//! `cargo bench -p nonexp-simd --bench pure_modes`.
//!
//! Non-exponential marching of shell(128)'s extinction (camera rays, 8-lane streams, one
//! thread) with every voxel in one pure mode, `gamma` stored per voxel against `gamma` stored
//! once. A per-voxel channel whose every value is pure makes the marcher read and compare each
//! voxel's `gamma`; a channel stored once is what a marcher that knew every brick to be pure
//! would see. Their ratio bounds the saving of recording purity per brick from above. (One
//! corner voxel, outside the shell, holds `gamma = 0.5`, so that the grid keeps a per-voxel
//! channel of otherwise pure values.) The paper's mixed `gamma` and exponential mode are timed
//! alongside for scale.
#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nonexp_grid::procedural::shell;
use nonexp_grid::SparseGrid;
use nonexp_simd::camera::Camera;
use nonexp_simd::march::{transmittance_many, MarchOptions};
use std::hint::black_box;
use std::time::Duration;

const N: u32 = 128;

/// shell(N)'s extinction with `gamma` set by `mode`: per voxel when `odd_voxel` is set.
fn with_modes(sigma: &[f32], mode: f32, odd_voxel: bool) -> SparseGrid {
    let mut gamma = vec![mode; sigma.len()];
    if odd_voxel {
        // The corner voxel (0, 0, 0), outside the shell: occupied only for this value.
        gamma[0] = 0.5;
    }
    let mut sigma = sigma.to_vec();
    if odd_voxel {
        sigma[0] = 1.0;
    }
    SparseGrid::from_dense(N, &sigma, Some(&gamma)).unwrap()
}

fn bench_pure_modes(c: &mut Criterion) {
    let reference = shell(N);
    let n = N as usize;
    let mut sigma = vec![0.0f32; n * n * n];
    for k in 0..N {
        for j in 0..N {
            for i in 0..N {
                sigma[i as usize + n * (j as usize + n * k as usize)] = reference.voxel(i, j, k).0;
            }
        }
    }
    let segs = Camera::default().segments(400, 250);
    let grids = [
        ("mixed_gamma", reference.clone()),
        ("linear_per_voxel", with_modes(&sigma, 0.0, true)),
        ("linear_stored_once", with_modes(&sigma, 0.0, false)),
        ("exponential_per_voxel", with_modes(&sigma, 1.0, true)),
        ("exponential_stored_once", with_modes(&sigma, 1.0, false)),
    ];
    for (name, grid) in &grids {
        eprintln!("{name}: gamma per voxel {}", grid.gamma().is_per_voxel());
    }
    let options = MarchOptions::exact().one_thread();
    let mut g = c.benchmark_group("shell128_camera_pure_modes");
    g.throughput(Throughput::Elements(segs.len() as u64));
    g.sample_size(10).measurement_time(Duration::from_secs(4)).warm_up_time(Duration::from_secs(1));
    for (name, grid) in &grids {
        g.bench_function(*name, |b| {
            b.iter(|| transmittance_many(grid, black_box(&segs), &options))
        });
    }
    let exp = MarchOptions::exact().exponential().one_thread();
    g.bench_function("exp_mode", |b| {
        b.iter(|| transmittance_many(&grids[0].1, black_box(&segs), &exp))
    });
    g.finish();
}

criterion_group!(benches, bench_pure_modes);
criterion_main!(benches);
