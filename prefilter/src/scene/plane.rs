//! `plane`: the simplest opaque occluder, one tilted quad.

use super::builder::{add, scale, Builder};
use super::Scene;

/// A square of side 1.5 centred at the origin, spanned by the orthonormal pair (2,2,1)/3 and
/// (1,-2,2)/3: tilted against every axis, so its bounds span all three (1.5 x 2 x 1.5) and a
/// voxelization sees every orientation of partial coverage.
pub fn plane() -> Scene {
    let mut b = Builder::new();
    b.material("plane", [0.7, 0.7, 0.7]);
    let h = 0.75;
    let u = scale([2.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0], h);
    let v = scale([1.0 / 3.0, -2.0 / 3.0, 2.0 / 3.0], h);
    let c = |su: f64, sv: f64| add(scale(u, su), scale(v, sv));
    b.quad(c(-1.0, -1.0), c(1.0, -1.0), c(1.0, 1.0), c(-1.0, 1.0));
    b.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::{area, corners};

    #[test]
    fn one_flat_square_tilted_against_every_axis() {
        let scene = plane();
        assert_eq!(scene.triangle_count(), 2);
        let total: f64 = (0..2).map(|f| area(corners(&scene, f))).sum();
        assert!((total - 1.5 * 1.5).abs() < 1e-5, "{total}");
        // Coplanar: the fourth corner lies in the plane of the first three.
        assert_eq!(scene.positions.len(), 4);
        let p: Vec<[f64; 3]> = scene.positions.iter().map(|q| q.map(f64::from)).collect();
        let e = |i: usize| super::super::builder::sub(p[i], p[0]);
        let n = super::super::builder::normalize(super::super::builder::cross(e(1), e(2)));
        assert!(super::super::builder::dot(n, e(3)).abs() < 1e-6);
        assert!(n.iter().all(|c| c.abs() > 0.2), "normal {n:?} is close to an axis plane");
    }
}
