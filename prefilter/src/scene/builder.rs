//! A small mesh builder shared by the scene generators.
//!
//! Coordinates are computed in f64 and rounded once to f32; vertices with identical f32
//! coordinates are welded through an ordered map, so files are deterministic and closed parts
//! (boxes, prisms, the sponge) have shared edges that tests can check for consistent orientation.

use std::collections::BTreeMap;

use super::Scene;

pub use crate::vec3::{add, cross, dot, normalize, scale, sub, V3};

/// Two unit vectors that complete `n` (unit) to an orthonormal basis.
pub fn basis(n: V3) -> (V3, V3) {
    let helper = if n[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let u = normalize(cross(helper, n));
    (u, cross(n, u))
}

/// Rotation of `p` by `yaw` about y, after `pitch` about x, after `roll` about z (radians).
pub fn rotate(p: V3, yaw: f64, pitch: f64, roll: f64) -> V3 {
    let (s, c) = roll.sin_cos();
    let p = [c * p[0] - s * p[1], s * p[0] + c * p[1], p[2]];
    let (s, c) = pitch.sin_cos();
    let p = [p[0], c * p[1] - s * p[2], s * p[1] + c * p[2]];
    let (s, c) = yaw.sin_cos();
    [c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2]]
}

#[derive(Default)]
pub struct Builder {
    scene: Scene,
    weld: BTreeMap<[u32; 3], u32>,
    material: u32,
}

impl Builder {
    pub fn new() -> Builder {
        Builder::default()
    }

    /// Declares a material (or finds one of that name) and makes it current.
    pub fn material(&mut self, name: &str, kd: [f32; 3]) -> u32 {
        let id = match self.scene.materials.iter().position(|(n, _)| n == name) {
            Some(i) => i as u32,
            None => {
                self.scene.materials.push((name.to_string(), kd));
                (self.scene.materials.len() - 1) as u32
            }
        };
        self.material = id;
        id
    }

    pub fn use_material(&mut self, id: u32) {
        self.material = id;
    }

    fn vertex(&mut self, p: V3) -> u32 {
        // -0.0 and 0.0 are one vertex (and "-0" never reaches the file).
        let q = p.map(|c| c as f32 + 0.0);
        let positions = &mut self.scene.positions;
        *self.weld.entry(q.map(f32::to_bits)).or_insert_with(|| {
            positions.push(q);
            (positions.len() - 1) as u32
        })
    }

    /// A triangle, counter-clockwise seen from its front. Triangles that collapse once rounded
    /// to f32 are dropped: a zero-area face is no geometry and only trips up voxelizers.
    pub fn tri(&mut self, a: V3, b: V3, c: V3) {
        let ids = [self.vertex(a), self.vertex(b), self.vertex(c)];
        if ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2] {
            return;
        }
        let p = ids.map(|i| self.scene.positions[i as usize].map(f64::from));
        let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        if dot(n, n) == 0.0 {
            return;
        }
        self.scene.faces.push(ids);
        self.scene.face_material.push(self.material);
    }

    /// A triangle turned so that its front faces along `n`.
    pub fn tri_facing(&mut self, a: V3, b: V3, c: V3, n: V3) {
        if dot(cross(sub(b, a), sub(c, a)), n) >= 0.0 {
            self.tri(a, b, c);
        } else {
            self.tri(a, c, b);
        }
    }

    /// A planar quad `a b c d` (in cyclic order), split along `a c`.
    pub fn quad(&mut self, a: V3, b: V3, c: V3, d: V3) {
        self.tri(a, b, c);
        self.tri(a, c, d);
    }

    /// A quad turned so that its front faces along `n`.
    pub fn quad_facing(&mut self, a: V3, b: V3, c: V3, d: V3, n: V3) {
        if dot(cross(sub(b, a), sub(c, a)), n) >= 0.0 {
            self.quad(a, b, c, d);
        } else {
            self.quad(a, d, c, b);
        }
    }

    /// A closed axis-aligned box, faces outward.
    pub fn cuboid(&mut self, lo: V3, hi: V3) {
        let [x0, y0, z0] = lo;
        let [x1, y1, z1] = hi;
        if x1 <= x0 || y1 <= y0 || z1 <= z0 {
            return;
        }
        self.quad_facing([x0, y0, z0], [x0, y0, z1], [x0, y1, z1], [x0, y1, z0], [-1.0, 0.0, 0.0]);
        self.quad_facing([x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1], [1.0, 0.0, 0.0]);
        self.quad_facing([x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1], [0.0, -1.0, 0.0]);
        self.quad_facing([x0, y1, z0], [x0, y1, z1], [x1, y1, z1], [x1, y1, z0], [0.0, 1.0, 0.0]);
        self.quad_facing([x0, y0, z0], [x0, y1, z0], [x1, y1, z0], [x1, y0, z0], [0.0, 0.0, -1.0]);
        self.quad_facing([x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1], [0.0, 0.0, 1.0]);
    }

    /// A closed frustum (a prism when `ra == rb`) with `sides` sides from `a` (radius `ra`) to
    /// `b` (radius `rb`), capped at both ends, faces outward.
    pub fn frustum(&mut self, a: V3, b: V3, ra: f64, rb: f64, sides: u32) {
        let axis = normalize(sub(b, a));
        let (u, v) = basis(axis);
        let ring = |centre: V3, r: f64, k: u32| {
            // k % sides: the last side closes on the first ring vertex exactly (welded, no seam).
            let t = std::f64::consts::TAU * f64::from(k % sides) / f64::from(sides);
            add(centre, add(scale(u, r * t.cos()), scale(v, r * t.sin())))
        };
        for k in 0..sides {
            let (a0, a1) = (ring(a, ra, k), ring(a, ra, k + 1));
            let (b0, b1) = (ring(b, rb, k), ring(b, rb, k + 1));
            let mid = std::f64::consts::TAU * (f64::from(k) + 0.5) / f64::from(sides);
            let out = add(scale(u, mid.cos()), scale(v, mid.sin()));
            self.quad_facing(a0, a1, b1, b0, out);
            self.tri_facing(a, a1, a0, scale(axis, -1.0));
            self.tri_facing(b, b0, b1, axis);
        }
    }

    pub fn finish(self) -> Scene {
        self.scene
    }
}
