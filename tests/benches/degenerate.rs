//! Mesh preparation on degenerate meshes against random triangles, side by side in one run:
//! `cargo bench -p nonexp-tests --bench degenerate`.
//!
//! Each case times the three steps a voxelization runs on a mesh: dropping coincident copies
//! and building the BVH (`bvh`), the occupied voxels at 32^3 (`occupied`), and the whole
//! voxelization at 16^3 with 8 chords per voxel (`voxelize`), at 20k and 200k triangles:
//!
//! - `random`: triangles of edge about 1/100 of the unit cube, anywhere in it (the baseline);
//! - `coincident`: one triangle spanning the cube, repeated;
//! - `nested`: concentric similar triangles in one plane, scaled from 1 down to 1/n;
//! - `point`: slivers of edge 1e-4 around one point, in random directions.
#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use nonexp_core::rng::SplitMix64;
use nonexp_prefilter::coincident::without_coincident;
use nonexp_prefilter::mesh::{Mesh, RayCaster, DEFAULT_COLOUR};
use nonexp_prefilter::voxelize::{occupied_with_triangle, placement, voxelize, VoxelizeOptions};
use std::hint::black_box;
use std::time::Duration;

fn mesh(triangles: Vec<[[f32; 3]; 3]>) -> Mesh {
    let colours = vec![DEFAULT_COLOUR; triangles.len()];
    Mesh::untextured(triangles, colours)
}

fn random(n: usize) -> Mesh {
    let mut rng = SplitMix64::new(7);
    let mut point = |c: [f32; 3], r: f64| c.map(|x| x + rng.uniform(-r, r) as f32);
    mesh(
        (0..n)
            .map(|_| {
                let c = point([0.5; 3], 0.5);
                [point(c, 0.01), point(c, 0.01), point(c, 0.01)]
            })
            .collect(),
    )
}

fn coincident(n: usize) -> Mesh {
    mesh(vec![[[0.0, 0.0, 0.0], [1.0, 0.0, 0.3], [0.0, 1.0, 1.0]]; n])
}

fn nested(n: usize) -> Mesh {
    let corners = [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.3], [0.0, 1.0, 1.0]];
    let centre: [f32; 3] = std::array::from_fn(|a| corners.iter().map(|c| c[a]).sum::<f32>() / 3.0);
    mesh(
        (0..n)
            .map(|i| {
                let s = 1.0 - i as f32 / n as f32;
                corners.map(|c| std::array::from_fn(|a| centre[a] + s * (c[a] - centre[a])))
            })
            .collect(),
    )
}

fn point(n: usize) -> Mesh {
    let mut rng = SplitMix64::new(9);
    let mut near = || [0.5f32; 3].map(|x| x + rng.uniform(-1e-4, 1e-4) as f32);
    let mut triangles: Vec<[[f32; 3]; 3]> = (0..n).map(|_| [near(), near(), near()]).collect();
    // Two far corners give the mesh a unit extent, so the point sits inside one voxel.
    triangles.push([[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
    triangles.push([[1.0; 3], [0.0, 1.0, 1.0], [1.0, 0.0, 1.0]]);
    mesh(triangles)
}

fn prepared(mesh: Mesh) -> (Mesh, RayCaster) {
    let (mesh, _) = without_coincident(mesh);
    let caster = RayCaster::new(&mesh).unwrap();
    (mesh, caster)
}

/// A case's name and the mesh it makes of a size.
type Maker = (&'static str, fn(usize) -> Mesh);

fn degenerate(c: &mut Criterion) {
    let makers: [Maker; 4] =
        [("random", random), ("coincident", coincident), ("nested", nested), ("point", point)];
    let options = VoxelizeOptions { rays_per_voxel: 8, ..VoxelizeOptions::default() };
    for size in [20_000, 200_000] {
        let mut group = c.benchmark_group(format!("degenerate_{size}"));
        group.sample_size(10).warm_up_time(Duration::from_millis(500));
        group.measurement_time(Duration::from_secs(3));
        for (name, make) in makers {
            let input = make(size);
            group.bench_function(BenchmarkId::new("bvh", name), |b| {
                b.iter(|| prepared(black_box(input.clone())))
            });
            let (mesh, caster) = prepared(input);
            let coarse = placement(mesh.bounds(), 32);
            group.bench_function(BenchmarkId::new("occupied", name), |b| {
                b.iter(|| occupied_with_triangle(black_box(&mesh), &coarse))
            });
            let p = placement(mesh.bounds(), 16);
            group.bench_function(BenchmarkId::new("voxelize", name), |b| {
                b.iter(|| voxelize(black_box(&mesh), &caster, &p, &options, |_| {}).unwrap())
            });
        }
        group.finish();
    }
}

criterion_group!(benches, degenerate);
criterion_main!(benches);
