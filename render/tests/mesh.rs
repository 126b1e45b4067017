//! The triangle reference against closed forms: a Lambertian plane under a sun and a constant
//! environment reflects `Kd (E cos(theta) / pi + L_env)`, exactly, from the side the light is
//! on, and `Kd L_env` from the other.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::f64::consts::PI;

use nonexp_mesh::Mesh;
use nonexp_render::lights::{Lights, Sun};
use nonexp_render::mesh::MeshScene;
use nonexp_render::path::{render, Settings};
use nonexp_simd::camera::Camera;

/// A square of side 200 in the plane z = 0, centred on the origin, of reflectance `kd`.
fn plane(kd: [f32; 3]) -> MeshScene {
    let s = 100.0;
    let (a, b, c, d) = ([-s, -s, 0.0], [s, -s, 0.0], [s, s, 0.0], [-s, s, 0.0]);
    MeshScene::new(Mesh::untextured(vec![[a, b, c], [a, c, d]], vec![kd; 2])).unwrap()
}

/// A narrow camera looking at the origin from `z` (above for positive `z`).
fn looking_from(z: f64) -> Camera {
    Camera {
        eye: [0.3, 0.2, z],
        target: [0.0; 3],
        up: [0.0, 1.0, 0.0],
        vfov_degrees: 10.0,
        length: 1e3,
    }
}

#[test]
fn a_lambertian_plane_reflects_the_closed_form() {
    let kd = [0.5f32, 0.25, 0.8];
    let scene = plane(kd);
    // Light travelling down and sideways: cos(theta) = 0.8 on the upper side.
    let sun = Sun { direction: [0.6, 0.0, -0.8], irradiance: [3.0, 2.0, 1.0] };
    let env = [0.3f32, 0.4, 0.5];
    let lights = Lights { sun: Some(sun), environment: env };
    for max_depth in [2, 5, -1] {
        let settings = Settings { width: 6, height: 5, spp: 4, max_depth, ..Settings::default() };
        let above = render(&scene, &lights, &looking_from(10.0), &settings);
        let below = render(&scene, &lights, &looking_from(-10.0), &settings);
        for c in 0..3 {
            let (kd, e, l) = (f64::from(kd[c]), f64::from(sun.irradiance[c]), f64::from(env[c]));
            let lit = kd * (e * 0.8 / PI + l);
            let unlit = kd * l;
            for p in &above.image.pixels {
                assert!((f64::from(p[c]) - lit).abs() < 1e-5, "depth {max_depth}: {p:?} vs {lit}");
            }
            for p in &below.image.pixels {
                assert!((f64::from(p[c]) - unlit).abs() < 1e-5, "{p:?} vs {unlit}");
            }
        }
    }
    // Depth 1 sees only emitters: the plane is black.
    let settings = Settings { width: 4, height: 4, spp: 2, max_depth: 1, ..Settings::default() };
    let r = render(&scene, &lights, &looking_from(10.0), &settings);
    assert!(r.image.pixels.iter().all(|p| *p == [0.0; 3]));
}

/// Sunlight from below does not reach the upper side through the plane: seen from above it
/// reflects the environment alone, `Kd L_env`.
#[test]
fn a_plane_shades_its_far_side_from_the_sun() {
    let scene = plane([0.5; 3]);
    let lights = Lights {
        sun: Some(Sun { direction: [0.0, 0.0, 1.0], irradiance: [5.0; 3] }),
        environment: [0.2; 3],
    };
    let settings = Settings { width: 4, height: 4, spp: 4, ..Settings::default() };
    // The sun shines from below; seen from above, only the environment lights the plane.
    let r = render(&scene, &lights, &looking_from(10.0), &settings);
    for p in &r.image.pixels {
        assert!((f64::from(p[0]) - 0.1).abs() < 1e-6, "{p:?}");
    }
}

/// A sun whose direction has an exactly zero component (its shadow rays then carry `-0.0`)
/// still casts shadows: a square at height 1 shades the ground under the camera completely,
/// and with no environment and direct light only (the lit ground would light the square's
/// underside, which lights the shaded ground) that ground is black. Without the shadow, the
/// closed form is `Kd E cos(theta) / pi`.
#[test]
fn a_sun_along_an_axis_plane_casts_shadows() {
    let s = 100.0;
    let ground =
        [[[-s, -s, 0.0], [s, -s, 0.0], [s, s, 0.0]], [[-s, -s, 0.0], [s, s, 0.0], [-s, s, 0.0]]];
    // Its shadow along (0, 0.45, -1) covers x in [-0.5, 0.5], y in [-0.5, 0.2] on the ground,
    // which the camera sees at |x|, |y| <= 0.18; the camera's rays pass height 1 at y >= -0.14.
    let (a, b, c, d) =
        ([-0.5, -0.95, 1.0], [0.5, -0.95, 1.0], [0.5, -0.25, 1.0], [-0.5, -0.25, 1.0]);
    let triangles = [ground[0], ground[1], [a, b, c], [a, c, d]].to_vec();
    let scene = MeshScene::new(Mesh::untextured(triangles, vec![[0.5; 3]; 4])).unwrap();
    let lights = Lights {
        sun: Some(Sun { direction: [0.0, 0.45, -1.0], irradiance: [5.0; 3] }),
        environment: [0.0; 3],
    };
    let camera = Camera { vfov_degrees: 2.0, ..looking_from(10.0) };
    let settings = Settings { width: 4, height: 4, spp: 4, max_depth: 2, ..Settings::default() };
    let r = render(&scene, &lights, &camera, &settings);
    let lit = 0.5 * 5.0 * (1.0 / 1.2025f64.sqrt()) / PI;
    for p in &r.image.pixels {
        assert!(p[0] == 0.0, "{p:?}: the ground is lit ({lit:.4} unshadowed)");
    }
    // The same scene with the sun turned a hair off the axis plane: the same shadow.
    let lights =
        Lights { sun: Some(Sun { direction: [1e-4, 0.45, -1.0], irradiance: [5.0; 3] }), ..lights };
    let r = render(&scene, &lights, &camera, &settings);
    assert!(r.image.pixels.iter().all(|p| p[0] == 0.0));
}
