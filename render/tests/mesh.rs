//! The triangle reference against closed forms: a Lambertian plane under a sun and a constant
//! environment reflects `Kd (E cos(theta) / pi + L_env)`, exactly, from the side the light is
//! on, and `Kd L_env` from the other.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::f64::consts::PI;

use nonexp_prefilter::mesh::Mesh;
use nonexp_render::lights::{Lights, Sun};
use nonexp_render::mesh::MeshScene;
use nonexp_render::path::{render, Settings};
use nonexp_simd::camera::Camera;

/// A square of side 200 in the plane z = 0, centred on the origin, of reflectance `kd`.
fn plane(kd: [f32; 3]) -> MeshScene {
    let s = 100.0;
    let (a, b, c, d) = ([-s, -s, 0.0], [s, -s, 0.0], [s, s, 0.0], [-s, s, 0.0]);
    MeshScene::new(Mesh { triangles: vec![[a, b, c], [a, c, d]], colours: vec![kd; 2] }).unwrap()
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
