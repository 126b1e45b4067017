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
