//! A triangle mesh as a scene: the reference that prefiltered grids are judged against.
//!
//! Every triangle is a two-sided Lambertian reflector of its material's `Kd` (Mitsuba's
//! `twosided` `diffuse`), found through the prefilter's BVH, so the reference sees exactly the
//! triangles the grids were prefiltered from.

use nonexp_mesh::{Mesh, RayCaster};
use nonexp_simd::counters::Counts;

use crate::scene::{dot, Event, Framing, Ray, Scene};

/// A mesh ready for rays.
pub struct MeshScene {
    mesh: Mesh,
    caster: RayCaster,
    bounds: ([f64; 3], [f64; 3]),
    epsilon: f64,
}

/// Rays leaving a surface start this fraction of the scene's diagonal above it, far above the
/// f32 rounding of a hit point and far below any feature of a scene.
const EPSILON_PER_DIAGONAL: f64 = 1e-5;

fn sub(a: [f32; 3], b: [f32; 3]) -> [f64; 3] {
    core::array::from_fn(|i| f64::from(a[i]) - f64::from(b[i]))
}

impl MeshScene {
    /// Builds the BVH.
    ///
    /// # Errors
    /// The mesh has no triangles.
    pub fn new(mesh: Mesh) -> nonexp_mesh::Result<MeshScene> {
        let caster = RayCaster::new(&mesh)?;
        let (lo, hi) = mesh.bounds();
        let bounds = (lo.map(f64::from), hi.map(f64::from));
        let diagonal = (0..3).map(|a| (bounds.1[a] - bounds.0[a]).powi(2)).sum::<f64>().sqrt();
        let epsilon = EPSILON_PER_DIAGONAL * diagonal.max(f64::from(f32::MIN_POSITIVE));
        Ok(MeshScene { mesh, caster, bounds, epsilon })
    }

    /// The mesh given to [`MeshScene::new`]: its triangles and the colours the surfaces
    /// reflect ([`Mesh::colour_at`]).
    #[must_use]
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The first hit along the ray, if any: distance and triangle.
    fn hit(&self, ray: &Ray) -> Option<(f64, u32)> {
        let to32 = |v: [f64; 3]| v.map(|c| c as f32);
        self.caster
            .first_hit(to32(ray.origin), to32(ray.dir), f32::INFINITY)
            .map(|(t, tri)| (f64::from(t), tri))
    }
}

impl Scene for MeshScene {
    fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        self.bounds
    }

    fn framing(&self) -> Framing {
        Framing::MeshBounds
    }

    fn fly(&self, ray: &Ray, _u: f32, _counts: &mut Counts) -> Event {
        let Some((t, tri)) = self.hit(ray) else { return Event::Escaped };
        let Some(corners) = self.mesh.triangles.get(tri as usize) else { return Event::Escaped };
        let (e1, e2) = (sub(corners[1], corners[0]), sub(corners[2], corners[0]));
        let n = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        let len = dot(n, n).sqrt();
        if len.is_nan() || len <= 0.0 {
            // A degenerate triangle the BVH still reports: pass through it.
            return Event::Escaped;
        }
        let side = if dot(n, ray.dir) > 0.0 { -1.0 / len } else { 1.0 / len };
        let point = crate::scene::along(ray.origin, ray.dir, t);
        Event::Surface {
            point,
            normal: n.map(|c| c * side),
            albedo: self.mesh.colour_at(tri, point),
        }
    }

    fn transmittances(&self, rays: &[Ray], out: &mut [f32], _counts: &mut Counts) {
        for (o, ray) in out.iter_mut().zip(rays) {
            *o = if self.hit(ray).is_some() { 0.0 } else { 1.0 };
        }
    }

    fn offset(&self, _event: &Event) -> f64 {
        self.epsilon
    }
}
