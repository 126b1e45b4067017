//! Throughput of the core functions, side by side in one run:
//! `cargo bench -p nonexp-core --bench core`.
#![allow(clippy::unwrap_used)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nonexp_core::inverse::optical_depth;
use nonexp_core::kernel::transmittance;
use nonexp_core::lambert_w::lambert_w0;
use nonexp_core::reference::{closed_form, newton};
use nonexp_core::step::step;
use std::hint::black_box;

const N: usize = 4096;

/// Deterministic inputs: y log-uniform over [1e-6, 1] and uniform, gamma uniform in [0, 1].
fn inputs() -> Vec<(f32, f32)> {
    let mut s = 0x2545f4914f6cdd1du64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..N)
        .map(|i| {
            let y = if i % 2 == 0 { 10f64.powf(-6.0 * next()) } else { next() };
            (y as f32, next() as f32)
        })
        .collect()
}

fn bench_inverse(c: &mut Criterion) {
    let xs = inputs();
    let xs64: Vec<(f64, f64)> = xs.iter().map(|&(y, g)| (f64::from(y), f64::from(g))).collect();
    let mut group = c.benchmark_group("inverse");
    group.throughput(Throughput::Elements(N as u64));
    group.bench_function("ours_f32", |b| {
        b.iter(|| xs.iter().map(|&(y, g)| optical_depth(black_box(y), g)).sum::<f32>())
    });
    group.bench_function("ours_f64", |b| {
        b.iter(|| xs64.iter().map(|&(y, g)| optical_depth(black_box(y), g)).sum::<f64>())
    });
    for k in [1usize, 2, 3, 5, 8] {
        group.bench_with_input(BenchmarkId::new("newton_f32", k), &k, |b, &k| {
            b.iter(|| xs.iter().map(|&(y, g)| newton(black_box(y), g, k)).sum::<f32>())
        });
    }
    group.bench_function("closed_form_f32", |b| {
        b.iter(|| xs.iter().map(|&(y, g)| closed_form(black_box(y), g)).sum::<f32>())
    });
    group.finish();
}

fn bench_kernel_and_step(c: &mut Criterion) {
    let xs = inputs();
    let taus: Vec<(f32, f32)> = xs.iter().map(|&(y, g)| (-4.0 * y.ln().max(-3.0), g)).collect();
    let mut group = c.benchmark_group("kernel");
    group.throughput(Throughput::Elements(N as u64));
    group.bench_function("eval_f32", |b| {
        b.iter(|| taus.iter().map(|&(t, g)| transmittance(black_box(t), g)).sum::<f32>())
    });
    group.bench_function("step_f32", |b| {
        b.iter(|| xs.iter().map(|&(t, g)| step(black_box(t), 0.3, g)).sum::<f32>())
    });
    group.bench_function("step_f32_exponential", |b| {
        b.iter(|| xs.iter().map(|&(t, _)| step(black_box(t), 0.3, 1.0)).sum::<f32>())
    });
    group.finish();
}

fn bench_lambert_w(c: &mut Criterion) {
    let xs: Vec<f64> =
        inputs().iter().map(|&(y, g)| f64::from(y) * 50.0 * f64::from(g) - 0.3678).collect();
    let xs32: Vec<f32> = xs.iter().map(|&x| x as f32).collect();
    let mut group = c.benchmark_group("lambert_w0");
    group.throughput(Throughput::Elements(N as u64));
    group.bench_function("ours_f64", |b| {
        b.iter(|| xs.iter().map(|&x| lambert_w0(black_box(x))).sum::<f64>())
    });
    group.bench_function("lambert_w_crate_f64", |b| {
        b.iter(|| xs.iter().map(|&x| lambert_w::lambert_w0(black_box(x))).sum::<f64>())
    });
    group.bench_function("ours_f32", |b| {
        b.iter(|| xs32.iter().map(|&x| lambert_w0(black_box(x))).sum::<f32>())
    });
    group.bench_function("lambert_w_crate_f32", |b| {
        b.iter(|| xs32.iter().map(|&x| lambert_w::lambert_w0f(black_box(x))).sum::<f32>())
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench_inverse, bench_kernel_and_step, bench_lambert_w
}
criterion_main!(benches);
