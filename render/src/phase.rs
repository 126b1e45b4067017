//! Phase functions: isotropic, and the SGGX diffuse microflake phase function (Heitz et al.
//! 2015), the paper's appearance model for voxels that hold pieces of surface.
//!
//! A voxel of flat surface filtered into a grid carries `S = E[n n^T]` of its normals. Its
//! microflakes are diffuse reflectors: light arriving from `wi` meets a flake of normal `wm`
//! drawn from the flakes visible from `wi` (density `max(0, wi.wm) D(wm) / sigma(wi)`) and
//! leaves in a cosine lobe around `wm`. Sampling follows that story exactly (weight 1). The
//! value for a given pair of directions is an integral over flakes with no closed form; one
//! visible flake gives an unbiased estimate, which is all next-event estimation needs.

use core::f64::consts::PI;

use nonexp_core::rng::SplitMix64;

use crate::warp;

/// How a medium scatters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Uniform over the sphere, `1 / (4 pi)`.
    Isotropic,
    /// SGGX diffuse microflakes with matrix `[xx, yy, zz, xy, xz, yz]`.
    SggxDiffuse([f32; 6]),
}

/// A symmetric 3x3 matrix from its six entries `[xx, yy, zz, xy, xz, yz]`.
fn matrix(s: [f32; 6]) -> [[f64; 3]; 3] {
    let s = s.map(f64::from);
    [[s[0], s[3], s[4]], [s[3], s[1], s[5]], [s[4], s[5], s[2]]]
}

/// `a^T S b`.
fn form(s: &[[f64; 3]; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (0..3).map(|j| a[i] * s[i][j] * b[j]).sum::<f64>()).sum()
}

fn normalize(v: [f64; 3]) -> Option<[f64; 3]> {
    let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (len > 0.0 && len.is_finite()).then(|| v.map(|c| c / len))
}

/// The share of `S`'s trace added to its diagonal before sampling. Flat-surface voxels store
/// a rank-one `S = n n^T`, for which the sampler's disk has zero width and its square roots
/// lose every digit: the f32-rounded matrix (entries off by up to 6e-8) comes out slightly
/// indefinite as often as not. A floor of 1e-6 lies above that rounding, so the matrix is
/// positive definite and the mapping well conditioned in f64, and it spreads the normals like
/// a GGX lobe of roughness 1e-3, which moves a flat voxel's shading by about 0.1%.
pub const SGGX_SAMPLING_FLOOR: f64 = 1e-6;

/// A flake normal visible from unit `wi`, drawn from `max(0, wi.wm) D(wm) / sigma(wi)` (Heitz
/// et al. 2015, Sec. 3.3: a cosine-weighted point of the disk, mapped through the square root
/// of `S` projected on a frame around `wi`), for `S` with [`SGGX_SAMPLING_FLOOR`] added.
/// `None` only for an `S` that is zero or not finite.
#[must_use]
pub fn sggx_visible_normal(s: [f32; 6], wi: [f64; 3], r: &mut SplitMix64) -> Option<[f64; 3]> {
    let mut m = matrix(s);
    let floor = SGGX_SAMPLING_FLOOR * (m[0][0] + m[1][1] + m[2][2]);
    for (a, row) in m.iter_mut().enumerate() {
        row[a] += floor;
    }
    let (wk, wj) = warp::frame(wi);
    let s_kk = form(&m, wk, wk);
    let s_jj = form(&m, wj, wj);
    let s_ii = form(&m, wi, wi);
    let s_kj = form(&m, wk, wj);
    let s_ki = form(&m, wk, wi);
    let s_ji = form(&m, wj, wi);
    let det = s_kk * (s_jj * s_ii - s_ji * s_ji) - s_kj * (s_kj * s_ii - s_ji * s_ki)
        + s_ki * (s_kj * s_ji - s_jj * s_ki);
    let tmp = (s_jj * s_ii - s_ji * s_ji).max(0.0).sqrt();
    if !(s_ii > 0.0 && tmp > 0.0) {
        return None;
    }
    let inv_sqrt_ii = 1.0 / s_ii.sqrt();
    let mk = [det.abs().sqrt() / tmp, 0.0, 0.0];
    let mj = [-inv_sqrt_ii * (s_ki * s_ji - s_kj * s_ii) / tmp, inv_sqrt_ii * tmp, 0.0];
    let mi = [inv_sqrt_ii * s_ki, inv_sqrt_ii * s_ji, inv_sqrt_ii * s_ii];
    let [u, v, w] = warp::cosine_local(r);
    let local = normalize(core::array::from_fn(|a| u * mk[a] + v * mj[a] + w * mi[a]))?;
    normalize(core::array::from_fn(|a| local[0] * wk[a] + local[1] * wj[a] + local[2] * wi[a]))
}

impl Phase {
    /// A direction leaving the scattering point, for light arriving from unit `wi` (pointing
    /// away from the point, back along the incoming ray), drawn from the phase function itself:
    /// its weight is 1.
    pub fn sample(&self, wi: [f64; 3], r: &mut SplitMix64) -> [f64; 3] {
        self.sample_with_flake(wi, r).0
    }

    /// [`sample`](Self::sample), with the flake normal the direction was reflected about
    /// (`None` for the isotropic phase): the side of the surface the new ray leaves from.
    pub fn sample_with_flake(
        &self,
        wi: [f64; 3],
        r: &mut SplitMix64,
    ) -> ([f64; 3], Option<[f64; 3]>) {
        match *self {
            Phase::Isotropic => (warp::uniform_sphere(r), None),
            Phase::SggxDiffuse(s) => match sggx_visible_normal(s, wi, r) {
                Some(wm) => (warp::cosine_around(wm, r), Some(wm)),
                None => (warp::uniform_sphere(r), None),
            },
        }
    }

    /// An unbiased estimate of the phase function's value from `wi` to `wo` (both unit,
    /// pointing away from the point): exact for the isotropic one, one visible flake for SGGX.
    pub fn value(&self, wi: [f64; 3], wo: [f64; 3], r: &mut SplitMix64) -> f64 {
        self.value_with_flake(wi, wo, r).0
    }

    /// [`value`](Self::value), with the visible flake normal the estimate used (`None` for the
    /// isotropic phase).
    pub fn value_with_flake(
        &self,
        wi: [f64; 3],
        wo: [f64; 3],
        r: &mut SplitMix64,
    ) -> (f64, Option<[f64; 3]>) {
        match *self {
            Phase::Isotropic => (1.0 / (4.0 * PI), None),
            Phase::SggxDiffuse(s) => match sggx_visible_normal(s, wi, r) {
                Some(wm) => {
                    ((wm[0] * wo[0] + wm[1] * wo[1] + wm[2] * wo[2]).max(0.0) / PI, Some(wm))
                }
                None => (1.0 / (4.0 * PI), None),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The SGGX normal distribution, from the paper's Eq. 8: `D(w) = 1 / (pi sqrt|S|
    /// (w^T S^-1 w)^2)`, and the projected area `sigma(w) = sqrt(w^T S w)` (Eq. 9).
    fn density(s: [f32; 6], wi: [f64; 3], wm: [f64; 3]) -> f64 {
        let m = matrix(s);
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        let cof = |i: usize, j: usize| {
            let (a, b) = ((i + 1) % 3, (i + 2) % 3);
            let (c, d) = ((j + 1) % 3, (j + 2) % 3);
            m[a][c] * m[b][d] - m[a][d] * m[b][c]
        };
        let inv: [[f64; 3]; 3] =
            core::array::from_fn(|i| core::array::from_fn(|j| cof(j, i) / det));
        let q = form(&inv, wm, wm);
        let d = 1.0 / (PI * det.sqrt() * q * q);
        let cos = (wi[0] * wm[0] + wi[1] * wm[1] + wi[2] * wm[2]).max(0.0);
        cos * d / form(&m, wi, wi).sqrt()
    }

    /// Moments of sampled visible normals against the visible-normal density integrated by
    /// quadrature over the sphere, for a strongly anisotropic, rotated `S`: the sampler and the
    /// paper's closed-form density are independent descriptions of the same distribution.
    #[test]
    fn visible_normals_follow_the_density() {
        // S = R diag(1, 0.09, 0.01) R^T, R a rotation about (1, 1, 1) / sqrt 3 by 0.7 rad.
        let (c, sn) = (0.7f64.cos(), 0.7f64.sin());
        let k = [1.0 / 3f64.sqrt(); 3];
        let rot: [[f64; 3]; 3] = core::array::from_fn(|i| {
            core::array::from_fn(|j| {
                let cross = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
                let id = if i == j { 1.0 } else { 0.0 };
                c * id + sn * cross[i][j] + (1.0 - c) * k[i] * k[j]
            })
        });
        let eig = [1.0, 0.09, 0.01];
        let e = |i: usize, j: usize| (0..3).map(|a| rot[i][a] * eig[a] * rot[j][a]).sum::<f64>();
        let s = [e(0, 0), e(1, 1), e(2, 2), e(0, 1), e(0, 2), e(1, 2)].map(|v| v as f32);
        let wi = normalize([0.3, -0.5, 0.8]).unwrap();
        // Quadrature on a (theta, phi) grid (midpoint rule).
        let (nt, np) = (800, 1600);
        let (mut total, mut qx, mut qxy) = (0.0, 0.0, 0.0);
        for a in 0..nt {
            let theta = (f64::from(a) + 0.5) * PI / f64::from(nt);
            for b in 0..np {
                let phi = (f64::from(b) + 0.5) * 2.0 * PI / f64::from(np);
                let w = [theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()];
                let da = theta.sin() * (PI / f64::from(nt)) * (2.0 * PI / f64::from(np));
                let p = density(s, wi, w) * da;
                total += p;
                qx += p * w[0];
                qxy += p * w[0] * w[1];
            }
        }
        assert!((total - 1.0).abs() < 2e-3, "the density integrates to {total}");
        let mut r = SplitMix64::new(5);
        let n = 400_000;
        let (mut mx, mut mxy) = (0.0, 0.0);
        for _ in 0..n {
            let wm = sggx_visible_normal(s, wi, &mut r).unwrap();
            assert!(wm[0] * wi[0] + wm[1] * wi[1] + wm[2] * wi[2] >= -1e-12, "not visible");
            mx += wm[0];
            mxy += wm[0] * wm[1];
        }
        let (mx, mxy) = (mx / f64::from(n), mxy / f64::from(n));
        // Standard errors are below 0.0016 at this n.
        assert!((mx - qx / total).abs() < 0.006, "E[x]: sampled {mx}, integrated {qx}");
        assert!((mxy - qxy / total).abs() < 0.006, "E[xy]: sampled {mxy}, integrated {qxy}");
    }

    /// A sphere of flakes (S = I) scatters diffusely: the estimate averages to the known
    /// diffuse-sphere phase function's integral, 1 over the sphere of outgoing directions.
    #[test]
    fn the_value_estimate_integrates_to_one() {
        let phase = Phase::SggxDiffuse([0.5, 0.5, 0.5, 0.0, 0.0, 0.0]);
        let wi = [0.0, 0.0, 1.0];
        let mut r = SplitMix64::new(9);
        let n = 400_000;
        let mut sum = 0.0;
        for _ in 0..n {
            // Uniform wo: the integral is E[value] * 4 pi.
            let wo = warp::uniform_sphere(&mut r);
            sum += phase.value(wi, wo, &mut r) * 4.0 * PI;
        }
        let mean = sum / f64::from(n);
        assert!((mean - 1.0).abs() < 0.01, "{mean}");
    }

    /// A voxel of flat surface stores the rank-one `S = n n^T` (in f32, exact zeros included
    /// for an axis-aligned face). Its flakes all face `+-n`, so the diffuse-flake phase function
    /// is the Lambertian lobe of the side `wi` is on: the value estimate averages to
    /// `max(0, n'.wo) / pi` with `n' = sign(n.wi) n`, and sampled directions are cosine-
    /// distributed around `n'` (`E[n'.wo] = 2/3`). The sampler must not fall back to the
    /// isotropic phase, which gives `1 / (4 pi)`.
    #[test]
    fn a_flat_surface_scatters_as_a_lambertian_lobe() {
        let unit = |v: [f64; 3]| normalize(v).unwrap();
        let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let mut r = SplitMix64::new(11);
        for n in [unit([2.0, -1.0, -2.0]), [0.0, 0.0, 1.0], [0.0, -1.0, 0.0], unit([1.0, 1.0, 0.0])]
        {
            let s = [n[0] * n[0], n[1] * n[1], n[2] * n[2], n[0] * n[1], n[0] * n[2], n[1] * n[2]]
                .map(|v| v as f32);
            let phase = Phase::SggxDiffuse(s);
            for (wi, wo) in [
                (unit([1.25, 0.8, -1.45]), unit([0.3, 1.0, -0.8])),
                (unit([0.1, 0.2, 1.0]), unit([-0.7, 0.1, 0.7])),
                (unit([0.9, -0.5, 0.3]), unit([0.5, -0.2, 0.1])),
            ] {
                let facing = if dot(n, wi) >= 0.0 { n } else { n.map(|c| -c) };
                let want = dot(facing, wo).max(0.0) / PI;
                let k = 20_000;
                let mean = (0..k).map(|_| phase.value(wi, wo, &mut r)).sum::<f64>() / f64::from(k);
                // The sampling floor (a GGX-like lobe of roughness 1e-3) moves it by about 1e-3.
                assert!((mean - want).abs() <= 3e-3 * want + 1e-6, "n {n:?}: {mean} vs {want}");
                let cos = (0..k).map(|_| dot(facing, phase.sample(wi, &mut r))).sum::<f64>();
                let cos = cos / f64::from(k);
                // Standard error of the cosine lobe's mean at this k: 0.0017.
                assert!((cos - 2.0 / 3.0).abs() < 0.008, "n {n:?}: E[n.wo] = {cos}");
            }
        }
    }
}
