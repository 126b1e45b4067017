//! What each pixel of a mesh's image shows: which kind of face its centre ray hits first.
//!
//! A grid's brightness against its mesh is worth reading per kind of face, because each kind
//! fails differently: faces turned up (roofs) and faces the sun lights squarely are lit by
//! single scattering and show self-shadowing inside a smeared surface first; faces the sun
//! grazes depend on how far a shadow ray must travel inside the surface's voxels; faces in
//! shadow see only the environment and interreflection.

use nonexp_simd::counters::Counts;

use crate::lights::Lights;
use crate::mesh::MeshScene;
use crate::scene::{along, dot, Event, Ray, Scene};
use nonexp_simd::camera::Camera;

/// The kind of face a pixel's centre ray hits first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaceClass {
    /// A face turned up (its normal, on the camera's side, within 45 degrees of +y).
    Up,
    /// Lit by the sun at `cos >= GRAZING_COS`, not in a cast shadow.
    Sunlit,
    /// Lit by the sun at `0 < cos < GRAZING_COS`, not in a cast shadow.
    Grazed,
    /// Turned away from the sun, or in another face's shadow (or no sun at all).
    InShadow,
}

/// Below this cosine between a face's normal and the sun, the sun grazes the face.
pub const GRAZING_COS: f64 = 0.35;

impl FaceClass {
    /// Every class, in the order of [`FaceClass::index`]: the rows of a per-class table.
    pub const ALL: [FaceClass; 4] =
        [FaceClass::Up, FaceClass::Sunlit, FaceClass::Grazed, FaceClass::InShadow];

    /// The name in tables and files.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            FaceClass::Up => "up",
            FaceClass::Sunlit => "sunlit",
            FaceClass::Grazed => "grazed",
            FaceClass::InShadow => "in-shadow",
        }
    }

    /// The position in [`FaceClass::ALL`].
    #[must_use]
    pub fn index(self) -> usize {
        match self {
            FaceClass::Up => 0,
            FaceClass::Sunlit => 1,
            FaceClass::Grazed => 2,
            FaceClass::InShadow => 3,
        }
    }
}

/// The class of each pixel of a `width x height` image of `scene` through `camera` (rows
/// top to bottom), from the ray through the pixel's centre; `None` where it misses the mesh.
#[must_use]
pub fn classify(
    scene: &MeshScene,
    lights: &Lights,
    camera: &Camera,
    width: u32,
    height: u32,
) -> Vec<Option<FaceClass>> {
    let view = camera.view(width, height);
    let eye = view.eye();
    let towards = lights.sun.and_then(|s| s.towards());
    let mut counts = Counts::default();
    let mut out = Vec::with_capacity(width as usize * height as usize);
    for row in 0..height {
        for col in 0..width {
            let dir = view.direction_at(f64::from(col) + 0.5, f64::from(row) + 0.5);
            let event = scene.fly(&Ray { origin: eye, dir }, 0.5, &mut counts);
            let Event::Surface { point, normal, .. } = event else {
                out.push(None);
                continue;
            };
            let class = if normal[1] >= core::f64::consts::FRAC_1_SQRT_2 {
                FaceClass::Up
            } else {
                match towards {
                    Some(l) if dot(normal, l) > 0.0 => {
                        let shadow =
                            Ray { origin: along(point, normal, scene.offset(&event)), dir: l };
                        let mut t = [1.0f32];
                        scene.transmittances(&[shadow], &mut t, &mut counts);
                        match (t[0] > 0.0, dot(normal, l) >= GRAZING_COS) {
                            (false, _) => FaceClass::InShadow,
                            (true, true) => FaceClass::Sunlit,
                            (true, false) => FaceClass::Grazed,
                        }
                    }
                    _ => FaceClass::InShadow,
                }
            };
            out.push(Some(class));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::lights::Sun;
    use nonexp_mesh::Mesh;

    /// A wall facing +x (the square x = 0, y and z in [-1, 1]) and, below it, a floor facing
    /// +y (y = -1), seen from +x and a little above: the floor's pixels are up, the wall's are
    /// sunlit, grazed or in shadow by the angle of the sun alone.
    #[test]
    fn classes_follow_the_normal_and_the_sun() {
        let wall = [[0.0, -1.0, -1.0], [0.0, 1.0, -1.0], [0.0, 1.0, 1.0], [0.0, -1.0, 1.0]];
        let floor = [[0.0, -1.0, -1.0], [4.0, -1.0, -1.0], [4.0, -1.0, 1.0], [0.0, -1.0, 1.0]];
        let quad = |q: [[f32; 3]; 4]| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]];
        let triangles = [quad(wall), quad(floor)].concat();
        let scene = MeshScene::new(Mesh::untextured(triangles, vec![[0.5; 3]; 4])).unwrap();
        let camera = Camera {
            eye: [6.0, 1.0, 0.0],
            target: [0.0, -0.2, 0.0],
            up: [0.0, 1.0, 0.0],
            vfov_degrees: 40.0,
            length: 100.0,
        };
        let count = |sun: [f64; 3], class: FaceClass| {
            let lights = Lights {
                sun: Some(Sun { direction: sun, irradiance: [1.0; 3] }),
                environment: [0.0; 3],
            };
            classify(&scene, &lights, &camera, 32, 32).iter().filter(|c| **c == Some(class)).count()
        };
        // Sun travelling -x (it lights the wall's +x face squarely), then nearly along the wall,
        // then from behind it.
        let (square, along, behind) = ([-1.0, -0.2, 0.0], [-0.2, -1.0, 0.0], [1.0, -0.2, 0.0]);
        assert!(count(square, FaceClass::Up) > 100);
        assert!(count(square, FaceClass::Sunlit) > 150);
        assert_eq!(count(square, FaceClass::Grazed) + count(square, FaceClass::InShadow), 0);
        assert!(count(along, FaceClass::Grazed) > 150);
        assert_eq!(count(along, FaceClass::Sunlit), 0);
        assert!(count(behind, FaceClass::InShadow) > 150);
        assert_eq!(count(behind, FaceClass::Sunlit) + count(behind, FaceClass::Grazed), 0);
        assert_eq!(count(behind, FaceClass::Up), count(square, FaceClass::Up));
    }
}
