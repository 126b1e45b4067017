//! Finite inputs inside the world's bound never give NaN: grids placed anywhere within
//! `WORLD_LIMIT`, at voxel sizes from 1e-30 to the largest the bound allows, marched with
//! segments of every scale up to the bound, exact and fixed-step, exponential and not. The
//! transmittance is always in [0, 1]; a grid past the bound is refused when it is placed.
#![allow(clippy::unwrap_used)]

use nonexp_grid::{GridError, SparseGrid, WORLD_LIMIT};
use nonexp_simd::march::{sample, transmittance, MarchOptions};
use nonexp_simd::Segment;

fn grid() -> SparseGrid {
    let sigma: Vec<f32> = (0..512).map(|i| if i % 3 == 0 { 2.0 } else { 0.0 }).collect();
    SparseGrid::from_dense(8, &sigma, Some(&[0.5; 512])).unwrap()
}

#[test]
fn marching_stays_finite_up_to_the_world_limit() {
    let limit = WORLD_LIMIT;
    let mut checked = 0;
    for vs in [1e-30f32, 1e-12, 1e-3, 1.0, 1e6, 1e15, limit / 16.0] {
        for o in [0.0f32, -limit / 2.0, limit / 2.0, -limit + 8.0 * vs * 1.01] {
            let Ok(g) = grid().with_placement([o, o, o], vs) else { continue };
            for scale in [1e-30f32, 1e-3, 1.0, 1e6, 1e15, 1e25, limit / 4.0] {
                for k in 0..40 {
                    let (a, b) = ((k as f32 * 0.37).sin(), (k as f32 * 1.3).cos());
                    let p0 = [o + scale * a, o + scale * b, o + vs * 4.0];
                    let p1 = [o - scale * b, o + scale * a * 0.5, o + vs * 4.0 + scale * 0.1];
                    let clamp = |c: f32| c.clamp(-limit, limit);
                    let seg = Segment::from([p0[0], p0[1], p0[2], p1[0], p1[1], p1[2]].map(clamp));
                    for options in [
                        MarchOptions::exact(),
                        MarchOptions::exact().exponential(),
                        MarchOptions::fixed_step(0.5),
                    ] {
                        let t = transmittance(&g, &seg, &options);
                        assert!(
                            (0.0..=1.0).contains(&t),
                            "T = {t}: vs {vs:e}, origin {o:e}, scale {scale:e}"
                        );
                        if let Some(f) = sample(&g, &seg, 0.5, &options) {
                            assert!(
                                f.distance.is_finite() && f.distance >= 0.0,
                                "{f:?}: vs {vs:e}, origin {o:e}"
                            );
                        }
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 3000, "{checked}");
}

#[test]
fn grids_past_the_world_limit_are_refused() {
    assert_eq!(grid().with_placement([0.0; 3], 3e38).unwrap_err(), GridError::Placement);
    assert_eq!(grid().with_placement([2e30, 0.0, 0.0], 1.0).unwrap_err(), GridError::Placement);
    let edge = WORLD_LIMIT / 8.0;
    assert!(grid().with_placement([0.0; 3], edge * 0.999).is_ok());
    assert!(grid().with_placement([0.0; 3], edge * 1.01).is_err());
}
