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
use nonexp_simd::traverse::{Crossing, Sample, NO_SLOT};
use nonexp_simd::F32x8;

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
    /// Parameters from both vectors, one entry per payload slot each, with the derived depths
    /// computed once here.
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

/// One step of a segment's march as the gradient sees it: an optical depth and a mode made
/// from the parameters, and the chain rule back to them. Exact crossings read one voxel;
/// fixed-step samples interpolate eight.
pub trait Stencil {
    /// `(sigma dt, gamma)` of the step (`dt` in voxel edges).
    fn depth_and_mode(&self, params: &Params, inv_voxel: f64) -> (f64, f64);
    /// Pushes the parameters' shares of `d/d(sigma dt) = d_depth` and `d/dgamma = d_mode`.
    fn push(
        &self,
        params: &Params,
        inv_voxel: f64,
        d_depth: f64,
        d_mode: f64,
        out: &mut Vec<Contribution>,
    );
    /// Scales each voxel's extinction along this segment by `factor(slot)` (direction-dependent
    /// extinction: the voxel's projected area in the segment's direction).
    fn scale_extinction(&mut self, factor: impl Fn(u32) -> f32);
}

impl Stencil for Crossing {
    #[inline]
    fn depth_and_mode(&self, params: &Params, inv_voxel: f64) -> (f64, f64) {
        (depth(params, self, inv_voxel), gamma(params, self))
    }
    #[inline]
    fn push(
        &self,
        params: &Params,
        inv_voxel: f64,
        d_depth: f64,
        d_mode: f64,
        out: &mut Vec<Contribution>,
    ) {
        // d(sigma dt)/d(log_depth) = sigma dt.
        out.push((self.slot, d_depth * depth(params, self, inv_voxel), d_mode));
    }
    fn scale_extinction(&mut self, factor: impl Fn(u32) -> f32) {
        self.length *= factor(self.slot);
    }
}

/// A fixed-step sample: `sigma dt = dt sum w_c d_c` and the depth-weighted mean mode
/// `gamma = sum w_c d_c g_c / sum w_c d_c` over the occupied corners `c` (as the forward
/// marcher interpolates).
impl Stencil for Sample {
    #[inline]
    fn depth_and_mode(&self, params: &Params, inv_voxel: f64) -> (f64, f64) {
        let (density, weighted) =
            self.corners(params).fold((0.0, 0.0), |(d, w), (_, wd, g)| (d + wd, w + wd * g));
        let mode = if density > 0.0 { (weighted / density).clamp(0.0, 1.0) } else { 1.0 };
        (density * f64::from(self.length) * inv_voxel, mode)
    }
    #[inline]
    fn push(
        &self,
        params: &Params,
        inv_voxel: f64,
        d_depth: f64,
        d_mode: f64,
        out: &mut Vec<Contribution>,
    ) {
        let (density, weighted) =
            self.corners(params).fold((0.0, 0.0), |(d, w), (_, wd, g)| (d + wd, w + wd * g));
        if density <= 0.0 {
            return;
        }
        let mode = weighted / density;
        let dt = f64::from(self.length) * inv_voxel;
        for (slot, wd, g) in self.corners(params) {
            // d/d log_depth_c of w_c d_c is w_c d_c itself.
            out.push((
                slot,
                wd * (d_depth * dt + d_mode * (g - mode) / density),
                d_mode * wd / density,
            ));
        }
    }
    fn scale_extinction(&mut self, factor: impl Fn(u32) -> f32) {
        for (w, &slot) in self.weights.iter_mut().zip(&self.slots) {
            if slot != NO_SLOT {
                *w *= factor(slot);
            }
        }
    }
}

/// The occupied corners of a sample: `(slot, w_c d_c, g_c)`.
trait Corners {
    fn corners<'a>(&'a self, params: &'a Params) -> impl Iterator<Item = (u32, f64, f64)> + 'a;
}

impl Corners for Sample {
    #[inline]
    fn corners<'a>(&'a self, params: &'a Params) -> impl Iterator<Item = (u32, f64, f64)> + 'a {
        self.slots.iter().zip(&self.weights).filter(|(&slot, _)| slot != NO_SLOT).map(
            move |(&slot, &w)| {
                let i = slot as usize;
                (slot, f64::from(w) * params.depth[i], params.gamma[i])
            },
        )
    }
}

/// The optical depth `sigma dt` of a crossing (`dt` in voxel edges).
fn depth(params: &Params, c: &Crossing, inv_voxel: f64) -> f64 {
    let d = params.depth[c.slot as usize];
    d * f64::from(c.length) * inv_voxel
}

fn gamma(params: &Params, c: &Crossing) -> f64 {
    params.gamma[c.slot as usize]
}

/// Transmittance along the steps: telescoping, or Beer-Lambert when `exponential`.
pub fn transmittance<S: Stencil>(
    params: &Params,
    steps: &[S],
    inv_voxel: f64,
    exponential: bool,
) -> f64 {
    if exponential {
        let total: f64 = steps.iter().map(|c| c.depth_and_mode(params, inv_voxel).0).sum();
        return (-total).exp();
    }
    steps.iter().fold(1.0, |t, c| {
        let (sd, g) = c.depth_and_mode(params, inv_voxel);
        step(t, sd, g)
    })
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

/// Pushes `d_t * dT/dparam` for every step onto `out` given `t`, the transmittance at the
/// end (from [`transmittance`]). Returns true if the memoryless adjoint had to fall back to
/// recomputed states. `states` is scratch space.
#[allow(clippy::too_many_arguments)]
pub fn backward<S: Stencil>(
    params: &Params,
    steps: &[S],
    inv_voxel: f64,
    exponential: bool,
    t: f64,
    d_t: f64,
    states: &mut Vec<f64>,
    out: &mut Vec<Contribution>,
) -> bool {
    if d_t == 0.0 || steps.is_empty() {
        return false;
    }
    if exponential {
        // dT/d(sigma dt) = -T for every step.
        for c in steps {
            c.push(params, inv_voxel, -d_t * t, 0.0, out);
        }
        return false;
    }
    let mut t = t;
    let mut d_t = d_t;
    let mut recomputed = false;
    for (i, c) in steps.iter().enumerate().rev() {
        let (sd, g) = c.depth_and_mode(params, inv_voxel);
        let back = if recomputed {
            adjoint_step_from(states[i], sd, g, d_t)
        } else {
            match adjoint_step(t, sd, g, d_t) {
                Ok(back) => back,
                Err(_) => {
                    // Recompute the states before each step once; later steps read them.
                    states.clear();
                    let mut s = 1.0;
                    for c in steps {
                        states.push(s);
                        let (sd, g) = c.depth_and_mode(params, inv_voxel);
                        s = step(s, sd, g);
                    }
                    recomputed = true;
                    adjoint_step_from(states[i], sd, g, d_t)
                }
            }
        };
        if !(back.d_sigma_dt.is_finite() && back.d_gamma.is_finite() && back.d_t_prev.is_finite()) {
            // Defensive: a non-finite derivative would poison Adam's moments for good.
            break;
        }
        c.push(params, inv_voxel, back.d_sigma_dt, back.d_gamma, out);
        t = back.t_prev;
        d_t = back.d_t_prev;
    }
    recomputed
}

/// Segments per packet: one per `f32` SIMD lane.
pub const LANES: usize = nonexp_simd::lanes::LANES;

/// The depth and mode of lane `k`'s `i`-th step, or an empty step (`sigma dt = 0`, which
/// the core's step leaves unchanged, in exponential mode) where the lane has no such step.
fn lane_step<S: Stencil>(
    params: &Params,
    lanes: &[&[S]],
    k: usize,
    i: Option<usize>,
    inv_voxel: f64,
) -> (f64, f64) {
    match lanes.get(k).and_then(|cs| cs.get(i?)) {
        Some(c) => c.depth_and_mode(params, inv_voxel),
        None => (0.0, 1.0),
    }
}

/// Non-exponential transmittance of up to [`LANES`] segments at once, lane `k` holding
/// `lanes[k]` (f32 lanes; missing lanes read as empty segments). Lanes that ran out of
/// crossings take empty steps. `states[j]` receives every lane's state before step `j`, and
/// `states[max len]` the final one: the checkpoints of [`backward_x8`].
pub fn transmittance_x8<S: Stencil>(
    params: &Params,
    lanes: &[&[S]],
    inv_voxel: f64,
    states: &mut Vec<[f32; LANES]>,
) -> [f64; LANES] {
    let steps = lanes.iter().take(LANES).map(|cs| cs.len()).max().unwrap_or(0);
    states.clear();
    let mut t = F32x8::splat_f32(1.0);
    for j in 0..steps {
        states.push(t.to_array());
        let mut sd = [0.0f32; LANES];
        let mut g = [1.0f32; LANES];
        for k in 0..LANES {
            let (d, m) = lane_step(params, lanes, k, Some(j), inv_voxel);
            sd[k] = d as f32;
            g[k] = m as f32;
        }
        t = step(t, F32x8::from_array(sd), F32x8::from_array(g));
    }
    let end = t.to_array();
    states.push(end);
    end.map(f64::from)
}

/// The packet form of [`backward`] for the non-exponential model: pushes `d_t[k] * dT/dparam`
/// for every crossing of every lane onto `out`, given the forward pass's `states` (from
/// [`transmittance_x8`] on the same lanes). Lanes are aligned at their ends, so reverse step
/// `j` handles crossing `len_k - 1 - j` of lane `k`; lanes that are done, or have `d_t = 0`,
/// take empty steps with zero adjoint and push nothing.
///
/// Each reverse step is first the core's memoryless adjoint; where that cannot recover a state
/// (some lane's transmittance is 0 or subnormal) the step uses the stored states instead.
/// Returns the bitmask of lanes that needed them.
pub fn backward_x8<S: Stencil>(
    params: &Params,
    lanes: &[&[S]],
    inv_voxel: f64,
    d_t: &[f64; LANES],
    states: &[[f32; LANES]],
    out: &mut Vec<Contribution>,
) -> u32 {
    let len: [usize; LANES] = core::array::from_fn(|k| match lanes.get(k) {
        Some(cs) if d_t[k] != 0.0 => cs.len(),
        _ => 0,
    });
    let steps = len.iter().copied().max().unwrap_or(0);
    let end = states.last().copied().unwrap_or([1.0; LANES]);
    // Current state and adjoint per lane; idle lanes hold T = 1, which always inverts.
    let mut t: [f32; LANES] = core::array::from_fn(|k| if len[k] > 0 { end[k] } else { 1.0 });
    let mut adj: [f32; LANES] =
        core::array::from_fn(|k| if len[k] > 0 { d_t[k] as f32 } else { 0.0 });
    let mut dead = [false; LANES];
    let mut fallbacks = 0u32;
    for j in 0..steps {
        let mut sd = [0.0f32; LANES];
        let mut g = [1.0f32; LANES];
        let mut prev = [1.0f32; LANES];
        let mut active = [false; LANES];
        for k in 0..LANES {
            if j < len[k] && !dead[k] {
                let i = len[k] - 1 - j;
                let (d, m) = lane_step(params, lanes, k, Some(i), inv_voxel);
                sd[k] = d as f32;
                g[k] = m as f32;
                prev[k] = states.get(i).map_or(0.0, |s| s[k]);
                active[k] = true;
            } else {
                // Keep idle lanes at a state that inverts (and contributes nothing).
                t[k] = 1.0;
                adj[k] = 0.0;
            }
        }
        let (sdv, gv, dv) = (F32x8::from_array(sd), F32x8::from_array(g), F32x8::from_array(adj));
        let back = match adjoint_step(F32x8::from_array(t), sdv, gv, dv) {
            Ok(back) => back,
            Err(_) => {
                let lost: u32 = (0..LANES)
                    .filter(|&k| active[k] && (t[k] < f32::MIN_POSITIVE || t[k].is_nan()))
                    .fold(0, |m, k| m | 1 << k);
                // A lane inconsistent with its step (not a tiny T): blame every active lane.
                let lost = if lost == 0 {
                    (0..LANES).filter(|&k| active[k]).fold(0, |m, k| m | 1 << k)
                } else {
                    lost
                };
                fallbacks |= lost;
                adjoint_step_from(F32x8::from_array(prev), sdv, gv, dv)
            }
        };
        let (tp, dsd, dg, dtp) = (
            back.t_prev.to_array(),
            back.d_sigma_dt.to_array(),
            back.d_gamma.to_array(),
            back.d_t_prev.to_array(),
        );
        for k in 0..LANES {
            if !active[k] {
                continue;
            }
            if !(dsd[k].is_finite() && dg[k].is_finite() && dtp[k].is_finite()) {
                // Defensive, as in the scalar path: the lane stops contributing.
                dead[k] = true;
                continue;
            }
            if let Some(c) = lanes.get(k).and_then(|cs| cs.get(len[k] - 1 - j)) {
                c.push(params, inv_voxel, f64::from(dsd[k]), f64::from(dg[k]), out);
            }
            t[k] = tp[k];
            adj[k] = dtp[k];
        }
    }
    fallbacks
}

#[cfg(test)]
mod tests {
    use super::*;

    /// L(p) = sum over segments of |T(p) - ref|, and its gradient by `backward`.
    fn loss_and_gradient<S: Stencil>(
        p: &Params,
        segs: &[(Vec<S>, f64)],
        exp: bool,
    ) -> (f64, Vec<f64>, Vec<f64>, u32) {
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

    fn loss<S: Stencil>(p: &Params, segs: &[(Vec<S>, f64)], exp: bool) -> f64 {
        segs.iter().map(|(cs, r)| (transmittance(p, cs, 1.0, exp) - r).abs()).sum()
    }

    type Segments = Vec<(Vec<Crossing>, f64)>;

    /// A small random grid's parameters and world segments, every ninth voxel linear and dense
    /// so some segments reach T = 0 exactly.
    fn random_setup(
    ) -> crate::test_support::TestResult<(nonexp_grid::SparseGrid, Params, Vec<nonexp_simd::Segment>)>
    {
        let grid =
            nonexp_grid::procedural::random_grid(6, 0.6, 11).with_placement([0.0; 3], 1.0)?;
        let m = grid.occupied_voxels() as usize;
        let mut r = crate::fit::segments::rng(5, 0, 0);
        let params = Params::new(
            (0..m).map(|i| if i % 9 == 0 { 1.6 } else { r.uniform(-2.5, 0.7) }).collect(),
            (0..m).map(|i| if i % 9 == 0 { 0.0 } else { r.uniform(0.05, 0.95) }).collect(),
        );
        let segs = (0..400)
            .map(|_| {
                nonexp_simd::Segment::from(core::array::from_fn::<f32, 6, _>(|_| {
                    r.uniform(-1.0, 7.0) as f32
                }))
            })
            .collect();
        Ok((grid, params, segs))
    }

    /// References away from the transmittance so `|T - ref|` is smooth at the parameters.
    fn reference_of(i: usize) -> f64 {
        if i.is_multiple_of(2) {
            1.5
        } else {
            -0.5
        }
    }

    /// The random problem's segments as exact crossings.
    fn random_problem() -> crate::test_support::TestResult<(Params, Segments)> {
        let (grid, params, world) = random_setup()?;
        let mut segs = Vec::new();
        for (i, seg) in world.iter().enumerate() {
            let mut cs = Vec::new();
            let _ = nonexp_simd::traverse::crossings(&grid, seg, &mut cs);
            segs.push((cs, reference_of(i)));
        }
        Ok((params, segs))
    }

    /// Gradients against central differences, both models; `fallback` demands that some
    /// segment exercised the non-exponential fallback.
    fn check_against_finite_differences<S: Stencil>(
        params: &Params,
        segs: &[(Vec<S>, f64)],
        fallback: bool,
    ) {
        let m = params.gamma.len();
        for exp in [false, true] {
            let (_, ga, gg, fallbacks) = loss_and_gradient(params, segs, exp);
            if !exp && fallback {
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
                let fd = (loss(&plus, segs, exp) - loss(&minus, segs, exp)) / (2.0 * h);
                assert!(
                    (fd - ga[slot]).abs() <= 1e-6 + 1e-5 * fd.abs(),
                    "exp {exp} slot {slot}: d/da {} vs fd {fd}",
                    ga[slot]
                );
                if !exp && params.gamma[slot] > 0.0 {
                    let mut plus = params.clone();
                    let mut minus = params.clone();
                    plus.gamma[slot] += h;
                    minus.gamma[slot] -= h;
                    let fd = (loss(&plus, segs, exp) - loss(&minus, segs, exp)) / (2.0 * h);
                    assert!(
                        (fd - gg[slot]).abs() <= 1e-6 + 1e-5 * fd.abs(),
                        "slot {slot}: d/dg {} vs fd {fd}",
                        gg[slot]
                    );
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
    }

    /// Exact crossings, including segments that linear voxels make fully opaque (the fallback
    /// path).
    #[test]
    fn gradients_match_finite_differences() -> crate::test_support::TestResult<()> {
        let (params, segs) = random_problem()?;
        check_against_finite_differences(&params, &segs, true);
        Ok(())
    }

    /// Fixed-step trilinear samples: the gradient reaches all eight corners, through the
    /// interpolated depth and the depth-weighted mode.
    #[test]
    fn fixed_step_gradients_match_finite_differences() -> crate::test_support::TestResult<()> {
        let (grid, params, world) = random_setup()?;
        for step in [0.45f32, 1.0] {
            let mut segs = Vec::new();
            for (i, seg) in world.iter().enumerate() {
                let mut samples = Vec::new();
                let _ = nonexp_simd::traverse::samples(&grid, seg, step, &mut samples);
                segs.push((samples, reference_of(i)));
            }
            assert!(segs.iter().map(|s| s.0.len()).sum::<usize>() > 2000);
            check_against_finite_differences(&params, &segs, false);
        }
        Ok(())
    }

    /// Split voxels: a segment's pieces in the two parts of a voxel are two steps with their
    /// own parameters, and the gradient reaches each part (exact and fixed steps).
    #[test]
    fn split_voxel_gradients_match_finite_differences() -> crate::test_support::TestResult<()> {
        let (grid, _, world) = random_setup()?;
        let occupied = grid.occupied_voxels();
        let planes = (0..occupied).step_by(3).map(|slot| {
            let t = f64::from(slot) * 0.37;
            let normal = [t.cos() as f32, t.sin() as f32, 0.5];
            (slot, nonexp_grid::SplitPlane { normal, offset: 0.2 + (t.sin() as f32).abs() * 0.6 })
        });
        let grid = grid.split(planes.collect())?;
        let slots = grid.payload_slots() as usize;
        let mut r = crate::fit::segments::rng(6, 0, 0);
        let params = Params::new(
            (0..slots).map(|i| if i % 9 == 0 { 1.6 } else { r.uniform(-2.5, 0.7) }).collect(),
            (0..slots).map(|i| if i % 9 == 0 { 0.0 } else { r.uniform(0.05, 0.95) }).collect(),
        );
        let mut exact = Vec::new();
        for (i, seg) in world.iter().enumerate() {
            let mut cs = Vec::new();
            let _ = nonexp_simd::traverse::crossings(&grid, seg, &mut cs);
            exact.push((cs, reference_of(i)));
        }
        let second_parts = exact.iter().flat_map(|s| &s.0).filter(|c| c.slot >= occupied);
        assert!(second_parts.count() > 200, "too few pieces in second parts");
        check_against_finite_differences(&params, &exact, true);
        let mut stepped = Vec::new();
        for (i, seg) in world.iter().enumerate() {
            let mut samples = Vec::new();
            let _ = nonexp_simd::traverse::samples(&grid, seg, 0.45, &mut samples);
            stepped.push((samples, reference_of(i)));
        }
        check_against_finite_differences(&params, &stepped, false);
        Ok(())
    }

    /// Per-slot sums of contributions.
    fn per_slot(out: &[Contribution], m: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let (mut a, mut g, mut mag) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
        for &(slot, da, dg) in out {
            let s = slot as usize;
            a[s] += da;
            g[s] += dg;
            mag[s] += da.abs() + dg.abs();
        }
        (a, g, mag)
    }

    fn close(packet: f64, scalar: f64, scale: f64) -> bool {
        (packet - scalar).abs() <= 1e-5 + 1e-3 * scale.max(scalar.abs())
    }

    /// The packet path against the scalar f64 path, segment by segment: transmittance, and the
    /// gradient of each lane alone and of the whole packet, on the random grid's segments in
    /// groups of every size 1..=8 (with segments outside the grid: no steps); exact crossings
    /// and fixed-step samples.
    #[test]
    fn packet_matches_scalar() -> crate::test_support::TestResult<()> {
        let (params, segs) = random_problem()?;
        check_packet_against_scalar(&params, segs, true);
        let (grid, params, world) = random_setup()?;
        let mut segs = Vec::new();
        for (i, seg) in world.iter().enumerate() {
            let mut samples = Vec::new();
            let _ = nonexp_simd::traverse::samples(&grid, seg, 0.6, &mut samples);
            segs.push((samples, reference_of(i)));
        }
        check_packet_against_scalar(&params, segs, false);
        Ok(())
    }

    fn check_packet_against_scalar<S: Stencil>(
        params: &Params,
        mut segs: Vec<(Vec<S>, f64)>,
        opaque_needed: bool,
    ) {
        let params = params.clone();
        let m = params.gamma.len();
        for i in 0..12 {
            segs.insert(i * 31, (Vec::new(), reference_of(i)));
        }
        let mut states = Vec::new();
        let mut scalar_states = Vec::new();
        let (mut packet_fallbacks, mut scalar_fallbacks, mut compared, mut opaque) =
            (0u32, 0u32, 0usize, 0usize);
        let (mut out, mut reference) = (Vec::new(), Vec::new());
        let mut rest = &segs[..];
        let mut size = 1;
        while !rest.is_empty() {
            let (group, tail) = rest.split_at(size.min(rest.len()));
            rest = tail;
            size = size % LANES + 1;
            let lanes: Vec<&[S]> = group.iter().map(|(cs, _)| cs.as_slice()).collect();
            let t = transmittance_x8(&params, &lanes, 1.0, &mut states);
            let mut d_t = [0.0; LANES];
            reference.clear();
            for (k, (cs, r)) in group.iter().enumerate() {
                let ts = transmittance(&params, cs, 1.0, false);
                assert!((t[k] - ts).abs() <= 1e-5, "lane {k}: T {} vs scalar {ts}", t[k]);
                if ts == 0.0 {
                    opaque += 1;
                }
                d_t[k] = l1_slope(t[k], *r);
                assert_eq!(d_t[k], l1_slope(ts, *r));
                // Each lane alone (the others still in the packet's forward pass).
                let mut one = [0.0; LANES];
                one[k] = d_t[k];
                out.clear();
                packet_fallbacks +=
                    backward_x8(&params, &lanes, 1.0, &one, &states, &mut out).count_ones();
                let mut lane_ref = Vec::new();
                if backward(&params, cs, 1.0, false, ts, d_t[k], &mut scalar_states, &mut lane_ref)
                {
                    scalar_fallbacks += 1;
                }
                assert_eq!(out.len(), lane_ref.len(), "lane {k}: contribution count");
                for (p, q) in out.iter().zip(&lane_ref) {
                    assert_eq!(p.0, q.0);
                    assert!(
                        close(p.1, q.1, 0.0),
                        "lane {k} slot {}: d/da {} vs scalar {}",
                        p.0,
                        p.1,
                        q.1
                    );
                    assert!(
                        close(p.2, q.2, 0.0),
                        "lane {k} slot {}: d/dg {} vs scalar {}",
                        p.0,
                        p.2,
                        q.2
                    );
                    compared += 1;
                }
                reference.extend_from_slice(&lane_ref);
            }
            // The whole packet at once.
            out.clear();
            backward_x8(&params, &lanes, 1.0, &d_t, &states, &mut out);
            assert_eq!(out.len(), reference.len());
            let ((pa, pg, _), (sa, sg, mag)) = (per_slot(&out, m), per_slot(&reference, m));
            for s in 0..m {
                assert!(
                    close(pa[s], sa[s], mag[s]),
                    "slot {s}: packet d/da {} vs scalar {}",
                    pa[s],
                    sa[s]
                );
                assert!(
                    close(pg[s], sg[s], mag[s]),
                    "slot {s}: packet d/dg {} vs scalar {}",
                    pg[s],
                    sg[s]
                );
            }
        }
        if opaque_needed {
            assert!(
                opaque > 0 && scalar_fallbacks > 0 && packet_fallbacks > 0,
                "fallbacks {scalar_fallbacks} / {packet_fallbacks}"
            );
        }
        assert!(compared > 1000, "only {compared} contributions compared");
    }
}
