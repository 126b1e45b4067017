//! What the integrator asks of a scene, whether a grid or a triangle mesh: where a ray
//! interacts first, and how much light gets through along shadow rays.
//!
//! Both kinds of scene answer the same two questions, so one integrator ([`crate::path`])
//! renders both, with the same camera, lights and path-length rules, and the images of a mesh
//! and of the grids prefiltered from it differ only by what the grids get wrong.

use nonexp_simd::counters::Counts;

use crate::phase::Phase;

/// A ray from `origin` along the unit vector `dir`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts, in world coordinates.
    pub origin: [f64; 3],
    /// Unit length: a free flight's distance, a world length, is stepped along it, so any
    /// other length would misplace every interaction.
    pub dir: [f64; 3],
}

/// Where a ray interacts first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// It leaves the scene.
    Escaped,
    /// It scatters in a medium at `point`.
    Medium {
        /// Where it scatters, in world coordinates.
        point: [f64; 3],
        /// Single-scattering albedo, linear RGB.
        albedo: [f32; 3],
        /// The phase function there, which draws the path's next direction and weighs the
        /// shadow ray towards the sun.
        phase: Phase,
    },
    /// It hits a two-sided diffuse surface at `point`.
    Surface {
        /// Where it hits, in world coordinates.
        point: [f64; 3],
        /// The unit normal on the side the ray came from.
        normal: [f64; 3],
        /// Diffuse reflectance (`Kd`), linear RGB.
        albedo: [f32; 3],
    },
}

/// Which box a scene's default camera frames. A mesh and the grid made from it frame the same
/// box when the grid keeps the mesh's bounds; images carry this name, so that a comparison of
/// two of them can say why their cameras differ.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Framing {
    /// The bounds of a mesh's triangles.
    MeshBounds,
    /// The bounds of the scene a grid was made from, kept in the grid.
    KeptSceneBounds,
    /// The occupied voxels of a grid that keeps no scene bounds.
    OccupiedVoxels,
}

impl Framing {
    /// The name images carry in their EXR header ([`Provenance`](crate::image::Provenance)).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Framing::MeshBounds => "mesh bounds",
            Framing::KeptSceneBounds => "scene bounds kept in the grid",
            Framing::OccupiedVoxels => "occupied voxels (the grid keeps no scene bounds)",
        }
    }
}

/// A scene the integrator can render.
pub trait Scene: Sync {
    /// The box around everything in the scene, `(min, max)`: what the default camera frames.
    fn bounds(&self) -> ([f64; 3], [f64; 3]);

    /// Which box [`bounds`](Self::bounds) is.
    fn framing(&self) -> Framing;

    /// The first interaction along `ray`; `u`, uniform in `(0, 1)`, picks a free-flight
    /// distance in media (surfaces ignore it).
    fn fly(&self, ray: &Ray, u: f32, counts: &mut Counts) -> Event;

    /// [`fly`](Self::fly) for each of `rays` with `us`, into `out` (all of one length): a grid
    /// marches them in packets of eight.
    fn flights(&self, rays: &[Ray], us: &[f32], out: &mut [Event], counts: &mut Counts) {
        for ((o, ray), &u) in out.iter_mut().zip(rays).zip(us) {
            *o = self.fly(ray, u, counts);
        }
    }

    /// The transmittance along each of `rays` out of the scene, into `out` (same length).
    /// Batches let a grid trace its shadow rays in packets.
    fn transmittances(&self, rays: &[Ray], out: &mut [f32], counts: &mut Counts);

    /// How far a ray leaving an interaction starts from it: along the normal of the surface
    /// or microflake it reflected about (see [`offset_along_normal`](Self::offset_along_normal)),
    /// along its own direction after isotropic scattering.
    fn offset(&self, event: &Event) -> f64;

    /// Whether rays leaving a medium event start off along the flake normal they reflected
    /// about, out of the surface the voxel stands for. Along their own direction instead (the
    /// paper's rule), a shadow ray towards a low sun clears only `offset * cos` of the smeared
    /// surface and is shadowed by the surface itself, which a mesh never is.
    fn offset_along_normal(&self) -> bool {
        true
    }
}

/// `p + t d`.
#[must_use]
pub fn along(p: [f64; 3], d: [f64; 3], t: f64) -> [f64; 3] {
    [p[0] + t * d[0], p[1] + t * d[1], p[2] + t * d[2]]
}

#[must_use]
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
