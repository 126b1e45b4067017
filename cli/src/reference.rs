//! Brute-force `f64` references for the marchers, written independently of `nonexp-simd`'s
//! traversal (only `SparseGrid::voxel` and `interpolation_support` are shared):
//!
//! - [`nearest`]: the exact transmittance of the nearest-neighbour (piecewise-constant) field.
//!   Every axis-plane crossing of the segment inside the grid box is collected and sorted, each
//!   piece's voxel is found from its midpoint (as the OpenVDB peer's `check.py` does), and the
//!   pieces are composed with the core's telescoping step in `f64` (or summed, for Beer-Lambert).
//!   Exact up to `f64` rounding for the field the DDA integrates.
//! - [`trilinear`]: fixed-step midpoint marching of the trilinear field (voxel centres at
//!   `i + 1/2`, empty voxels 0, `gamma` weighted by `sigma_t`), all in `f64`; at small steps
//!   (1/64 voxel) this is the converged reference for the fixed-step marcher.
//!
//! Both take the segment's `f32` endpoints as exact.

use nonexp_core::step::step;
use nonexp_simd::grid::SparseGrid;

/// Index-space start, index-space direction (per unit parameter) and world length.
fn to_index(grid: &SparseGrid, seg: &[f32; 6]) -> Option<([f64; 3], [f64; 3], f64)> {
    let o = grid.origin().map(f64::from);
    let vs = f64::from(grid.voxel_size());
    let p0 = [0, 1, 2].map(|a| f64::from(seg[a]));
    let p1 = [0, 1, 2].map(|a| f64::from(seg[a + 3]));
    if p0.iter().chain(&p1).any(|c| !c.is_finite()) {
        return None;
    }
    let d = [0, 1, 2].map(|a| p1[a] - p0[a]);
    let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let a = [0, 1, 2].map(|ax| (p0[ax] - o[ax]) / vs);
    let da = [0, 1, 2].map(|ax| d[ax] / vs);
    Some((a, da, length))
}

/// The parameter range `[t0, t1]` within `[0, 1]` where `a + t da` is inside `[lo, hi]^3`.
fn clip(a: [f64; 3], da: [f64; 3], lo: f64, hi: f64) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for ax in 0..3 {
        if da[ax] == 0.0 {
            if !(a[ax] >= lo && a[ax] < hi) {
                return None;
            }
        } else {
            let ta = (lo - a[ax]) / da[ax];
            let tb = (hi - a[ax]) / da[ax];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    (t0 < t1).then_some((t0, t1))
}

/// Calls `piece(voxel, ds)` for every positive-length piece of `seg` inside the grid box, in
/// order along the segment, `ds` in world units. `scratch` holds the sorted crossings.
pub fn pieces(
    grid: &SparseGrid,
    seg: &[f32; 6],
    scratch: &mut Vec<f64>,
    mut piece: impl FnMut([u32; 3], f64),
) {
    let Some((a, da, length)) = to_index(grid, seg) else {
        return;
    };
    if length == 0.0 {
        return;
    }
    let n = f64::from(grid.resolution());
    let Some((t0, t1)) = clip(a, da, 0.0, n) else {
        return;
    };
    scratch.clear();
    scratch.push(t0);
    scratch.push(t1);
    for ax in 0..3 {
        if da[ax] == 0.0 {
            continue;
        }
        let (xa, xb) = (a[ax] + t0 * da[ax], a[ax] + t1 * da[ax]);
        let (lo, hi) = (xa.min(xb), xa.max(xb));
        let mut m = lo.ceil();
        while m <= hi {
            let t = (m - a[ax]) / da[ax];
            if t > t0 && t < t1 {
                scratch.push(t);
            }
            m += 1.0;
        }
    }
    scratch.sort_by(f64::total_cmp);
    let nu = grid.resolution();
    for w in scratch.windows(2) {
        let (ta, tb) = (w[0], w[1]);
        if tb <= ta {
            continue;
        }
        let tm = 0.5 * (ta + tb);
        let v = [0, 1, 2].map(|ax| (a[ax] + tm * da[ax]).floor());
        if v.iter().all(|&c| c >= 0.0 && c < n) {
            let vi = v.map(|c| c as u32);
            if vi.iter().all(|&c| c < nu) {
                piece(vi, (tb - ta) * length);
            }
        }
    }
}

/// Exact `f64` transmittance of the nearest-neighbour field, and the number of voxels of the
/// dense box the segment crosses with positive length. NaN for non-finite endpoints.
pub fn nearest(
    grid: &SparseGrid,
    seg: &[f32; 6],
    exponential: bool,
    scratch: &mut Vec<f64>,
) -> (f64, u64) {
    if to_index(grid, seg).is_none() {
        return (f64::NAN, 0);
    }
    let (mut t, mut depth, mut crossed) = (1.0f64, 0.0f64, 0u64);
    pieces(grid, seg, scratch, |[i, j, k], ds| {
        crossed += 1;
        let (sigma, gamma) = grid.voxel(i, j, k);
        if sigma > 0.0 {
            let d = f64::from(sigma) * ds;
            if exponential {
                depth += d;
            } else {
                t = step(t, d, f64::from(gamma));
            }
        }
    });
    if exponential {
        t = (-depth).exp();
    }
    (t, crossed)
}

/// Trilinear `(sigma_t, gamma)` in `f64` at index point `x` (voxel centres at `i + 1/2`).
fn trilinear_at(grid: &SparseGrid, x: [f64; 3]) -> (f64, f64) {
    let n = i64::from(grid.resolution());
    let u = x.map(|c| c - 0.5);
    let base = u.map(f64::floor);
    let f = [0, 1, 2].map(|a| u[a] - base[a]);
    let b = base.map(|c| c as i64);
    let (mut sigma, mut weighted) = (0.0f64, 0.0f64);
    for dz in 0..2i64 {
        for dy in 0..2i64 {
            for dx in 0..2i64 {
                let (i, j, k) = (b[0] + dx, b[1] + dy, b[2] + dz);
                if i < 0 || j < 0 || k < 0 || i >= n || j >= n || k >= n {
                    continue;
                }
                let (s, g) = grid.voxel(i as u32, j as u32, k as u32);
                if s > 0.0 {
                    let wx = if dx == 0 { 1.0 - f[0] } else { f[0] };
                    let wy = if dy == 0 { 1.0 - f[1] } else { f[1] };
                    let wz = if dz == 0 { 1.0 - f[2] } else { f[2] };
                    let ws = wx * wy * wz * f64::from(s);
                    sigma += ws;
                    weighted += ws * f64::from(g);
                }
            }
        }
    }
    let gamma = if sigma > 0.0 {
        (weighted / sigma).clamp(0.0, 1.0)
    } else {
        1.0
    };
    (sigma, gamma)
}

/// Fixed-step midpoint marching of the trilinear field in `f64`, steps of `step_voxels` voxel
/// lengths from where the segment enters the box `[-1/2, n + 1/2]^3` (the reach of the
/// interpolation): `(non-exponential T, Beer-Lambert T)`. NaN for non-finite endpoints.
pub fn trilinear(grid: &SparseGrid, seg: &[f32; 6], step_voxels: f64) -> (f64, f64) {
    let Some((a, da, length)) = to_index(grid, seg) else {
        return (f64::NAN, f64::NAN);
    };
    let n = f64::from(grid.resolution());
    if length == 0.0 {
        return (1.0, 1.0);
    }
    let Some((t0, t1)) = clip(a, da, -0.5, n + 0.5) else {
        return (1.0, 1.0);
    };
    let vs = f64::from(grid.voxel_size());
    let h = step_voxels * vs;
    let (s0, s1) = (t0 * length, t1 * length);
    let count = ((s1 - s0) / h).ceil() as u64;
    let nb = f64::from(grid.bricks_per_axis());
    let (mut t, mut depth) = (1.0f64, 0.0f64);
    for k in 0..count {
        let start = s0 + k as f64 * h;
        let end = (start + h).min(s1);
        if end <= start {
            break;
        }
        let tm = 0.5 * (start + end) / length;
        let x = [0, 1, 2].map(|ax| a[ax] + tm * da[ax]);
        let cell = x.map(|c| (c / 8.0).floor().clamp(-1.0, nb) as i32);
        if !grid.interpolation_support(cell[0], cell[1], cell[2]) {
            continue;
        }
        let (sigma, gamma) = trilinear_at(grid, x);
        if sigma > 0.0 {
            let d = sigma * (end - start);
            depth += d;
            t = step(t, d, gamma);
        }
    }
    (t, (-depth).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform(n: u32, s: f32, g: f32) -> SparseGrid {
        let count = (n as usize).pow(3);
        match SparseGrid::from_dense(n, &vec![s; count], Some(&vec![g; count])) {
            Ok(grid) => grid,
            Err(e) => unreachable!("{e}"),
        }
    }

    #[test]
    fn uniform_grid_from_theory() {
        let g = uniform(4, 2.0, 1.0);
        let mut scratch = Vec::new();
        // Across the unit cube along x: optical depth 2.
        let seg = [-1.0, 0.3, 0.6, 2.0, 0.3, 0.6];
        let (t, crossed) = nearest(&g, &seg, false, &mut scratch);
        assert!((t - (-2.0f64).exp()).abs() < 1e-15, "{t}");
        assert_eq!(crossed, 4);
        let (tn, te) = trilinear(&g, &seg, 1.0 / 16.0);
        assert!((te - (-2.0f64).exp()).abs() < 1e-12, "{te}");
        assert!((tn - te).abs() < 1e-12);
        // Linear mode: 1 - tau/2 = 0 at tau = 2; half the cube gives 1/2.
        let lin = uniform(4, 2.0, 0.0);
        let half = [0.0, 0.3, 0.6, 0.5, 0.3, 0.6];
        assert!((nearest(&lin, &half, false, &mut scratch).0 - 0.5).abs() < 1e-15);
        // Diagonal through the whole cube: depth 2 sqrt 3 in exponential mode.
        let diag = [-0.5, -0.5, -0.5, 1.5, 1.5, 1.5];
        let (t, crossed) = nearest(&g, &diag, true, &mut scratch);
        assert!((t - (-2.0 * 3f64.sqrt()).exp()).abs() < 1e-14, "{t}");
        assert!(crossed >= 4);
        // Outside and zero length.
        assert_eq!(
            nearest(&g, &[2.0, 2.0, 2.0, 3.0, 2.0, 2.0], false, &mut scratch),
            (1.0, 0)
        );
        assert_eq!(
            nearest(&g, &[0.5, 0.5, 0.5, 0.5, 0.5, 0.5], false, &mut scratch),
            (1.0, 0)
        );
        assert!(nearest(
            &g,
            &[f32::NAN, 0.5, 0.5, 0.5, 0.5, 0.5],
            false,
            &mut scratch
        )
        .0
        .is_nan());
    }
}
