//! Directions from uniform numbers: the sphere, the cosine-weighted hemisphere and a frame
//! around a direction.

use core::f64::consts::PI;

use nonexp_core::rng::SplitMix64;

/// A uniform direction on the unit sphere (pdf `1 / (4 pi)`).
#[must_use]
pub fn uniform_sphere(r: &mut SplitMix64) -> [f64; 3] {
    let z = r.uniform(-1.0, 1.0);
    let phi = r.uniform(0.0, 2.0 * PI);
    let rho = (1.0 - z * z).max(0.0).sqrt();
    [rho * phi.cos(), rho * phi.sin(), z]
}

/// A point of the unit disk's cosine-weighted hemisphere above it: `(x, y, z)` with
/// `x^2 + y^2 + z^2 = 1`, `z >= 0`, pdf `z / pi` (Malley's method).
#[must_use]
pub fn cosine_local(r: &mut SplitMix64) -> [f64; 3] {
    let rho = r.next_f64().sqrt();
    let phi = r.uniform(0.0, 2.0 * PI);
    let (x, y) = (rho * phi.cos(), rho * phi.sin());
    [x, y, (1.0 - x * x - y * y).max(0.0).sqrt()]
}

/// Two unit vectors that make a right-handed orthonormal frame `(s, t, n)` with unit `n`
/// (Duff et al. 2017, branchless and continuous away from `n.z = -1`).
#[must_use]
pub fn frame(n: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let sign = 1f64.copysign(n[2]);
    let a = -1.0 / (sign + n[2]);
    let b = n[0] * n[1] * a;
    ([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]], [b, sign + n[1] * n[1] * a, -n[1]])
}

/// `x s + y t + z n`.
#[must_use]
pub fn to_world(local: [f64; 3], frame: ([f64; 3], [f64; 3]), n: [f64; 3]) -> [f64; 3] {
    let (s, t) = frame;
    core::array::from_fn(|a| local[0] * s[a] + local[1] * t[a] + local[2] * n[a])
}

/// A cosine-weighted direction around unit `n` (pdf `max(0, n.w) / pi`).
#[must_use]
pub fn cosine_around(n: [f64; 3], r: &mut SplitMix64) -> [f64; 3] {
    to_world(cosine_local(r), frame(n), n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    #[test]
    fn frames_are_orthonormal() {
        let mut r = SplitMix64::new(3);
        for _ in 0..1000 {
            let n = uniform_sphere(&mut r);
            let (s, t) = frame(n);
            for (a, b, want) in [(s, s, 1.0), (t, t, 1.0), (s, t, 0.0), (s, n, 0.0), (t, n, 0.0)] {
                assert!((dot(a, b) - want).abs() < 1e-12);
            }
            // Right-handed: s x t = n.
            let c =
                [s[1] * t[2] - s[2] * t[1], s[2] * t[0] - s[0] * t[2], s[0] * t[1] - s[1] * t[0]];
            assert!(dot(c, n) > 1.0 - 1e-12);
        }
    }

    /// Moments against their integrals: for the cosine lobe E[z] = 2/3 and E[z^2] = 1/2; for
    /// the sphere E[z] = 0, E[z^2] = 1/3.
    #[test]
    fn moments_match_the_densities() {
        let mut r = SplitMix64::new(11);
        let n = 200_000;
        let (mut c1, mut c2, mut s1, mut s2) = (0.0, 0.0, 0.0, 0.0);
        let axis = [0.6, -0.8, 0.0];
        for _ in 0..n {
            let w = cosine_around(axis, &mut r);
            assert!((dot(w, w) - 1.0).abs() < 1e-12);
            let z = dot(w, axis);
            c1 += z;
            c2 += z * z;
            let u = uniform_sphere(&mut r);
            s1 += u[2];
            s2 += u[2] * u[2];
        }
        let m = f64::from(n);
        // Standard errors are below 0.0007 for all four at this n.
        assert!((c1 / m - 2.0 / 3.0).abs() < 0.003);
        assert!((c2 / m - 0.5).abs() < 0.003);
        assert!((s1 / m).abs() < 0.005);
        assert!((s2 / m - 1.0 / 3.0).abs() < 0.003);
    }
}
