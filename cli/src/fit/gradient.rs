//! Transmittance of one segment through per-voxel parameters, and its gradient.
//!
//! The parameters are what the optimiser moves: `a = ln(sigma_t s)` (optical depth per voxel
//! edge, in log space so it stays positive and spans opaque and clear voxels alike) and `gamma`
//! itself (kept in `[0, 1]` by projection). The non-exponential gradient runs the core's
//! memoryless adjoint backwards from the end state; where a step cannot be inverted (the
//! transmittance reached 0 or a subnormal) the forward states are recomputed once and the
//! remaining steps use them. The exponential model needs neither: `dT/da_i = -T sigma_i dt_i`.

use nonexp_core::adjoint::{adjoint_step, adjoint_step_from};
use nonexp_core::step::step;
use nonexp_simd::march::Crossing;

/// Per-voxel parameters, indexed by payload slot.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// `ln(sigma_t * voxel_size)`.
    pub log_depth: Vec<f64>,
    /// Transmittance mode in `[0, 1]` (held at 1 by the exponential model).
    pub gamma: Vec<f64>,
    /// `exp(log_depth)`, kept in step by [`Params::sync`] (once per update instead of once per
    /// crossing).
    depth: Vec<f64>,
}

impl Params {
    pub fn new(log_depth: Vec<f64>, gamma: Vec<f64>) -> Params {
        let mut p = Params { log_depth, gamma, depth: Vec::new() };
        p.sync();
        p
    }
    /// Recomputes the derived depths after `log_depth` changed.
    pub fn sync(&mut self) {
        self.depth.clear();
        self.depth.extend(self.log_depth.iter().map(|a| a.exp()));
    }
}

/// Bounds of `log_depth`: optical depth per voxel edge in `[e^-12, e^6]` (6e-6 .. 403).
pub const LOG_DEPTH_RANGE: (f64, f64) = (-12.0, 6.0);

/// The optical depth `sigma dt` of each crossing (`dt` in voxel edges).
fn depth(params: &Params, c: &Crossing, inv_voxel: f64) -> f64 {
    let d = params.depth.get(c.slot as usize).copied().unwrap_or(0.0);
    d * f64::from(c.length) * inv_voxel
}

fn gamma(params: &Params, c: &Crossing) -> f64 {
    params.gamma.get(c.slot as usize).copied().unwrap_or(1.0)
}

/// Transmittance along the crossings: telescoping steps, or Beer-Lambert when `exponential`.
pub fn transmittance(params: &Params, crossings: &[Crossing], inv_voxel: f64, exponential: bool) -> f64 {
    if exponential {
        let total: f64 = crossings.iter().map(|c| depth(params, c, inv_voxel)).sum();
        return (-total).exp();
    }
    crossings.iter().fold(1.0, |t, c| step(t, depth(params, c, inv_voxel), gamma(params, c)))
}

/// `d|t - reference| / dt`: the sign, and 0 where they agree (the subgradient that lets a
/// segment that is already right, such as a blocked one that reached T = 0, cost nothing).
pub fn l1_slope(t: f64, reference: f64) -> f64 {
    if t > reference {
        1.0
    } else if t < reference {
        -1.0
    } else {
        0.0
    }
}

/// One gradient contribution: `(slot, dL/d log_depth, dL/d gamma)`.
pub type Contribution = (u32, f64, f64);

/// Pushes `d_t * dT/dparam` for every crossing onto `out` given `t`, the transmittance at the
/// end (from [`transmittance`]). Returns true if the memoryless adjoint had to fall back to
/// recomputed states. `states` is scratch space.
pub fn backward(
    params: &Params,
    crossings: &[Crossing],
    inv_voxel: f64,
    exponential: bool,
    t: f64,
    d_t: f64,
    states: &mut Vec<f64>,
    out: &mut Vec<Contribution>,
) -> bool {
    if d_t == 0.0 || crossings.is_empty() {
        return false;
    }
    if exponential {
        for c in crossings {
            out.push((c.slot, -d_t * t * depth(params, c, inv_voxel), 0.0));
        }
        return false;
    }
    let mut t = t;
    let mut d_t = d_t;
    let mut recomputed = false;
    for (i, c) in crossings.iter().enumerate().rev() {
        let sd = depth(params, c, inv_voxel);
        let g = gamma(params, c);
        let back = if recomputed {
            adjoint_step_from(states.get(i).copied().unwrap_or(0.0), sd, g, d_t)
        } else {
            match adjoint_step(t, sd, g, d_t) {
                Ok(back) => back,
                Err(_) => {
                    // Recompute the states before each step once; later steps read them.
                    states.clear();
                    let mut s = 1.0;
                    for c in crossings {
                        states.push(s);
                        s = step(s, depth(params, c, inv_voxel), gamma(params, c));
                    }
                    recomputed = true;
                    adjoint_step_from(states.get(i).copied().unwrap_or(0.0), sd, g, d_t)
                }
            }
        };
        if !(back.d_sigma_dt.is_finite() && back.d_gamma.is_finite() && back.d_t_prev.is_finite()) {
            // Defensive: a non-finite derivative would poison Adam's moments for good.
            break;
        }
        // d(sigma dt)/d(log_depth) = sigma dt.
        out.push((c.slot, back.d_sigma_dt * sd, back.d_gamma));
        t = back.t_prev;
        d_t = back.d_t_prev;
    }
    recomputed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// L(p) = sum over segments of |T(p) - ref|, and its gradient by `backward`.
    fn loss_and_gradient(p: &Params, segs: &[(Vec<Crossing>, f64)], exp: bool) -> (f64, Vec<f64>, Vec<f64>, u32) {
        let mut ga = vec![0.0; p.gamma.len()];
        let mut gg = vec![0.0; p.gamma.len()];
        let (mut loss, mut fallbacks) = (0.0, 0);
        let mut states = Vec::new();
        let mut out = Vec::new();
        for (cs, reference) in segs {
            let t = transmittance(p, cs, 1.0, exp);
            loss += (t - reference).abs();
            out.clear();
            if backward(p, cs, 1.0, exp, t, l1_slope(t, *reference), &mut states, &mut out) {
                fallbacks += 1;
            }
            for &(slot, a, g) in &out {
                ga[slot as usize] += a;
                gg[slot as usize] += g;
            }
        }
        (loss, ga, gg, fallbacks)
    }

    fn loss(p: &Params, segs: &[(Vec<Crossing>, f64)], exp: bool) -> f64 {
        segs.iter().map(|(cs, r)| (transmittance(p, cs, 1.0, exp) - r).abs()).sum()
    }

    /// Gradients against central differences on a small random grid's segments, both models,
    /// including segments that linear voxels make fully opaque (the fallback path).
    #[test]
    fn gradients_match_finite_differences() -> anyhow::Result<()> {
        let grid = nonexp_simd::scenes::random_grid(6, 0.6, 11).with_placement([0.0; 3], 1.0)?;
        let m = grid.occupied_voxels() as usize;
        let mut r = crate::fit::segments::rng(5, 0, 0);
        let params = Params::new(
            // Every ninth voxel linear and dense, so some segments reach T = 0 exactly.
            (0..m).map(|i| if i % 9 == 0 { 1.6 } else { r.uniform(-2.5, 0.7) }).collect(),
            (0..m).map(|i| if i % 9 == 0 { 0.0 } else { r.uniform(0.05, 0.95) }).collect(),
        );
        let mut segs = Vec::new();
        for i in 0..400 {
            let seg: [f32; 6] = core::array::from_fn(|_| r.uniform(-1.0, 7.0) as f32);
            let mut cs = Vec::new();
            nonexp_simd::march::crossings(&grid, &seg, &mut cs);
            // References away from the transmittance so |T - ref| is smooth at p.
            segs.push((cs, if i % 2 == 0 { 1.5 } else { -0.5 }));
        }
        for exp in [false, true] {
            let (_, ga, gg, fallbacks) = loss_and_gradient(&params, &segs, exp);
            if !exp {
                assert!(fallbacks > 0, "no segment exercised the fallback");
            }
            let h = 1e-6;
            let mut checked = 0;
            for slot in 0..m {
                let mut plus = params.clone();
                let mut minus = params.clone();
                plus.log_depth[slot] += h;
                minus.log_depth[slot] -= h;
                plus.sync();
                minus.sync();
                let fd = (loss(&plus, &segs, exp) - loss(&minus, &segs, exp)) / (2.0 * h);
                assert!((fd - ga[slot]).abs() <= 1e-6 + 1e-5 * fd.abs(), "exp {exp} slot {slot}: d/da {} vs fd {fd}", ga[slot]);
                if !exp && params.gamma[slot] > 0.0 {
                    let mut plus = params.clone();
                    let mut minus = params.clone();
                    plus.gamma[slot] += h;
                    minus.gamma[slot] -= h;
                    let fd = (loss(&plus, &segs, exp) - loss(&minus, &segs, exp)) / (2.0 * h);
                    assert!((fd - gg[slot]).abs() <= 1e-6 + 1e-5 * fd.abs(), "slot {slot}: d/dg {} vs fd {fd}", gg[slot]);
                }
                if ga[slot] != 0.0 {
                    checked += 1;
                }
            }
            assert!(checked > m / 2, "only {checked} of {m} voxels had a gradient");
            if exp {
                assert!(gg.iter().all(|&g| g == 0.0));
            }
        }
        Ok(())
    }
}
