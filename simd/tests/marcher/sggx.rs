//! Direction-dependent extinction (grids with SGGX channels) against theory: an isotropic
//! matrix is a rescaled isotropic grid, a flat one gives `f(sigma |w . n| l)` on a homogeneous
//! grid, free-flight distances land where the transmittance equals `u`, and the batch entry
//! points (packets) agree with the scalar path.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use nonexp_core::kernel::transmittance as kernel;
use nonexp_core::rng::SplitMix64;
use nonexp_grid::procedural::random_grid;
use nonexp_grid::{SparseGrid, SGGX_CHANNELS};
use nonexp_simd::march::{sample, sample_many, transmittance, transmittance_many, MarchOptions};
use nonexp_simd::sggx::projected_area;
use nonexp_simd::Segment;

fn with_matrix(mut grid: SparseGrid, m: [f32; 6]) -> SparseGrid {
    let occ = grid.occupied_voxels() as usize;
    for (c, kind) in SGGX_CHANNELS.into_iter().enumerate() {
        grid.add_channel(kind, vec![m[c]; occ]).unwrap();
    }
    grid
}

fn segments(n: usize, lo: f64, hi: f64, seed: u64) -> Vec<Segment> {
    let mut r = SplitMix64::new(seed);
    (0..n)
        .map(|_| Segment::from(core::array::from_fn::<f32, 6, _>(|_| r.uniform(lo, hi) as f32)))
        .collect()
}

fn all_options() -> Vec<MarchOptions> {
    let mut v = Vec::new();
    for o in [MarchOptions::exact(), MarchOptions::fixed_step(0.5), MarchOptions::fixed_step(1.3)] {
        v.push(o);
        v.push(o.exponential());
    }
    v
}

#[test]
fn projected_area_is_the_norm_of_the_flake_projection() {
    // S = n n^T: |n . w|; S = I/3: 1/sqrt(3); S = diag(a, b, c) on axis w: sqrt of that entry.
    let n = [0.6f32, 0.0, 0.8];
    let flat = [n[0] * n[0], n[1] * n[1], n[2] * n[2], n[0] * n[1], n[0] * n[2], n[1] * n[2]];
    let mut r = SplitMix64::new(1);
    for _ in 0..1000 {
        let w: [f32; 3] = core::array::from_fn(|_| r.uniform(-1.0, 1.0) as f32);
        let l = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        let w = w.map(|c| c / l);
        let want = (n[0] * w[0] + n[1] * w[1] + n[2] * w[2]).abs();
        // The quadratic form is accurate to rounding; its square root near grazing (w^T S w ~
        // 1e-8) amplifies that, so compare squares.
        let a = projected_area(flat, w);
        assert!((a * a - want * want).abs() < 1e-6, "{w:?}: {a} vs {want}");
        assert!(
            (projected_area([1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0, 0.0, 0.0], w)
                - 3f32.sqrt().recip())
            .abs()
                < 1e-6
        );
    }
    assert_eq!(projected_area([0.25, 4.0, 9.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0]), 2.0);
}

/// `S = I/3` scales every voxel's extinction by `1/sqrt(3)` in every direction: the same as
/// the isotropic grid with `sigma_t / sqrt(3)`, in every mode.
#[test]
fn an_isotropic_matrix_is_a_rescaled_grid() {
    let base = random_grid(14, 0.3, 4).with_placement([-1.0, 0.5, 2.0], 0.2).unwrap();
    let s = 3f32.sqrt().recip();
    let iso = with_matrix(base.clone(), [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0, 0.0, 0.0]);
    // The rescaled grid: same voxels and gammas, sigma_t / sqrt(3).
    let coords = base.occupied_coordinates();
    let mut builder = nonexp_grid::GridBuilder::new(14).unwrap();
    for c in &coords {
        let (sigma, g) = base.voxel(c[0], c[1], c[2]);
        builder.insert(c[0], c[1], c[2], sigma * s, g);
    }
    let scaled = builder.build().with_placement([-1.0, 0.5, 2.0], 0.2).unwrap();
    let segs = segments(600, -1.5, 5.0, 7);
    for o in all_options() {
        let mut worst = 0.0f32;
        for seg in &segs {
            let a = transmittance(&iso, seg, &o);
            let b = transmittance(&scaled, seg, &o);
            worst = worst.max((a - b).abs());
        }
        println!("{o:?}: max |T(S = I/3) - T(sigma / sqrt 3)| = {worst:.2e}");
        assert!(worst < 2e-5, "{o:?}: {worst}");
    }
}

/// A homogeneous grid whose voxels all hold one flat surface of normal z: along unit `w` the
/// extinction is `sigma |w_z|`, so `T = f(sigma |w_z| l, gamma)` for the length `l` inside.
#[test]
fn a_flat_matrix_scales_by_the_normal_component() {
    let n = 10u32;
    let (sigma, g) = (3.0f32, 0.3f32);
    let dense = vec![sigma; (n * n * n) as usize];
    let gammas = vec![g; (n * n * n) as usize];
    let grid = with_matrix(
        SparseGrid::from_dense(n, &dense, Some(&gammas)).unwrap(),
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
    );
    let mut r = SplitMix64::new(3);
    for _ in 0..500 {
        // Segments inside the unit cube: the whole length is inside.
        let p: [f32; 6] = core::array::from_fn(|_| r.uniform(0.02, 0.98) as f32);
        let d = [p[3] - p[0], p[4] - p[1], p[5] - p[2]];
        let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        let tau = sigma * (d[2] / l).abs() * l;
        let want = kernel(tau, g);
        let got = transmittance(&grid, &Segment::from(p), &MarchOptions::exact());
        assert!((got - want).abs() < 2e-5, "{p:?}: {got} vs {want}");
        let beer = transmittance(&grid, &Segment::from(p), &MarchOptions::exact().exponential());
        assert!((beer - (-tau).exp()).abs() < 2e-5, "{p:?}: {beer} vs {}", (-tau).exp());
    }
    // Parallel to the surface: nothing blocks.
    assert_eq!(
        transmittance(
            &grid,
            &Segment::from([0.1, 0.2, 0.5, 0.9, 0.7, 0.5]),
            &MarchOptions::exact()
        ),
        1.0
    );
}

/// The free-flight distance is where the transmittance of the segment cut there equals `u`.
#[test]
fn free_flights_land_where_transmittance_is_u() {
    let grid = with_matrix(random_grid(12, 0.4, 9), [0.5, 0.2, 0.3, 0.1, -0.05, 0.0]);
    let segs = segments(400, -0.2, 1.2, 11);
    let mut r = SplitMix64::new(5);
    let mut landed = 0;
    for o in all_options() {
        for seg in &segs {
            let u = r.uniform(0.05, 0.95) as f32;
            let Some(f) = sample(&grid, seg, u, &o) else {
                assert!(
                    transmittance(&grid, seg, &o) > u - 1e-5,
                    "{o:?} {seg:?}: no event but T < u"
                );
                continue;
            };
            let (p0, p1) = (seg.start, seg.end);
            let d = [p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]];
            let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let cut: [f32; 6] = core::array::from_fn(|i| {
                if i < 3 {
                    p0[i]
                } else {
                    p0[i - 3] + d[i - 3] / l * f.distance
                }
            });
            if let nonexp_simd::march::Mode::FixedStep(_) = o.mode {
                // A cut segment has other step positions; check only the bracket.
                assert!(f.distance >= 0.0 && f.distance <= l * 1.0001);
            } else {
                let t = transmittance(&grid, &Segment::from(cut), &o);
                assert!((t - u).abs() < 1e-4, "{o:?} {seg:?}: T at the event {t} vs u {u}");
            }
            landed += 1;
        }
    }
    assert!(landed > 500, "only {landed} events");
}

/// The batch entry points (packets) give the scalar path's values: the same voxels and
/// extinction, the lanes' f32 steps within the packet tolerance (`packet.rs`).
#[test]
fn batches_agree_with_the_scalar_path() {
    let grid = with_matrix(random_grid(16, 0.3, 2), [0.4, 0.4, 0.2, 0.05, 0.0, -0.1]);
    let segs = segments(300, -0.3, 1.3, 13);
    let us: Vec<f32> = (0..segs.len()).map(|i| (i as f32 + 0.5) / segs.len() as f32).collect();
    let mut events = 0;
    for o in all_options() {
        let many = transmittance_many(&grid, &segs, &o);
        let flights = sample_many(&grid, &segs, &us, &o);
        for (i, seg) in segs.iter().enumerate() {
            let want = transmittance(&grid, seg, &o);
            assert!((many[i] - want).abs() <= 4e-6, "{o:?} {seg:?}: {} vs {want}", many[i]);
            match (flights[i], sample(&grid, seg, us[i], &o)) {
                (Some(a), Some(b)) => {
                    assert_eq!(a.voxel, b.voxel, "{o:?} {seg:?}");
                    assert!((a.distance - b.distance).abs() < 5e-5, "{o:?} {seg:?}");
                    events += 1;
                }
                (None, None) => {}
                (a, b) => panic!("{o:?} {seg:?}: packet {a:?} vs scalar {b:?}"),
            }
        }
    }
    assert!(events > 300, "{events} events");
}

/// Every marcher on a grid with a matrix of its own per voxel (off-diagonal terms, per-voxel
/// `sigma_t` and `gamma`) against the `f64` oracle, which scales each voxel's extinction by the
/// projected area on its own: the exact DDA against the nearest-neighbour field, fixed steps
/// against the `f64` midpoint estimator at the same step. Tolerance: the `f32` rounding of
/// about 50 steps per segment, as for isotropic grids (`far_segments.rs`).
#[test]
fn marchers_match_the_f64_oracle_on_per_voxel_matrices() {
    use nonexp_simd::reference;
    let grid = crate::packet::with_random_matrices(random_grid(16, 0.4, 5), 9, true);
    let segs = segments(400, -0.3, 1.3, 17);
    let mut scratch = Vec::new();
    let mut worst = 0.0f64;
    for o in all_options() {
        let want: Vec<f64> = segs
            .iter()
            .map(|seg| match o.mode {
                nonexp_simd::march::Mode::Exact => {
                    reference::nearest(&grid, seg, o.exponential, &mut scratch).0
                }
                nonexp_simd::march::Mode::FixedStep(h) => {
                    let (t, beer) = reference::trilinear(&grid, seg, f64::from(h));
                    if o.exponential {
                        beer
                    } else {
                        t
                    }
                }
            })
            .collect();
        assert!(want.iter().filter(|&&t| t < 0.5).count() > 40, "{o:?}: the segments cross");
        for scalar in [false, true] {
            let options = if scalar { o.scalar() } else { o };
            let got = transmittance_many(&grid, &segs, &options);
            for ((seg, t), w) in segs.iter().zip(&got).zip(&want) {
                let err = (f64::from(*t) - w).abs();
                worst = worst.max(err);
                assert!(err <= 5e-6, "{options:?} {seg:?}: T = {t}, f64 oracle {w}");
            }
        }
    }
    println!("per-voxel SGGX matrices: max |T - f64 oracle| = {worst:.3e}");
}

/// Counters see what the SGGX path reads: the same DDA steps and occupied voxels as the grid
/// without matrices, 4 more bytes for each of the six entries per voxel; a free flight reads
/// the crossings up to the one it stops in and no further.
#[test]
fn counters_see_the_matrices_and_flights_stop_reading() {
    use nonexp_simd::counters::Counts;
    use nonexp_simd::march::{sample_counted, transmittance_counted};
    use nonexp_simd::traverse::crossings;
    let plain = random_grid(20, 0.3, 21);
    // A matrix of its own in every voxel (one shared by all would be stored once, and a value
    // stored once is not voxel data).
    let mut grid = plain.clone();
    let occ = grid.occupied_voxels();
    for (c, kind) in SGGX_CHANNELS.into_iter().enumerate() {
        let base = [0.5f32, 0.2, 0.3, 0.1, -0.05, 0.01][c];
        let values = (0..occ).map(|slot| base * (1.0 + slot as f32 / occ as f32)).collect();
        grid.add_channel(kind, values).unwrap();
    }
    let segs = segments(300, -0.3, 1.3, 17);
    let mut r = SplitMix64::new(19);
    let (mut stopped_early, mut read) = (0, 0);
    for (o, per_voxel) in
        [(MarchOptions::exact(), 4 * 8), (MarchOptions::exact().exponential(), 4 * 7)]
    {
        for seg in &segs {
            let (mut a, mut b) = (Counts::default(), Counts::default());
            let _ = transmittance_counted(&plain, seg, &o.scalar(), &mut a);
            let _ = transmittance_counted(&grid, seg, &o, &mut b);
            assert_eq!(
                (b.voxel_steps, b.brick_steps, b.occupied_voxels),
                (a.voxel_steps, a.brick_steps, a.occupied_voxels),
                "{seg:?}"
            );
            assert_eq!(b.payload_bytes, per_voxel * b.occupied_voxels, "{seg:?}");
            read += b.occupied_voxels;
            let u = r.uniform(0.05, 0.95) as f32;
            let mut c = Counts::default();
            let flight = sample_counted(&grid, seg, u, &o, &mut c);
            let mut all = Vec::new();
            crossings(&grid, seg, &mut all).unwrap();
            let want = match flight {
                Some(f) => all.iter().filter(|x| x.entry <= f.distance).count() as u64,
                None => all.len() as u64,
            };
            assert_eq!(c.occupied_voxels, want, "{seg:?} u {u}: {flight:?}");
            assert_eq!(c.payload_bytes, per_voxel * want);
            stopped_early += usize::from(want < all.len() as u64);
        }
    }
    assert!(read > 1000 && stopped_early > 50, "{read} voxels read, {stopped_early} early stops");
}
