//! Procedural triangle scenes modelled on the paper's test set, written as OBJ + MTL.
//!
//! Every scene is a pure function of its name and seed (no clocks, no hash-map order), so the
//! voxelize/fit pipeline can be re-run on byte-identical inputs.

mod builder;
mod building;
mod checkerboards;
mod fractal;
mod obj;
mod plane;
mod trees;

use crate::error::{Error, Result};

/// The scene names `generate` accepts.
pub const NAMES: [&str; 6] =
    ["plane", "checkerboards", "fractal", "city-building", "city", "trees"];

/// A triangle mesh with one diffuse material per face.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// Vertex positions in world units; the voxelizer fits its grid to their bounds.
    pub positions: Vec<[f32; 3]>,
    /// Vertex indices, 0-based, counter-clockwise seen from the front.
    pub faces: Vec<[u32; 3]>,
    /// Index into `materials` of each face.
    pub face_material: Vec<u32>,
    /// Material name and diffuse colour (`Kd`, linear RGB).
    pub materials: Vec<(String, [f32; 3])>,
}

/// The scene `name`; `seed` matters for `city` and `trees` only.
pub fn generate(name: &str, seed: u64) -> Result<Scene> {
    Ok(match name {
        "plane" => plane::plane(),
        "checkerboards" => checkerboards::checkerboards(),
        "fractal" => fractal::menger(3),
        "city-building" => building::city_building(),
        "city" => building::city(seed),
        "trees" => trees::trees(seed),
        _ => {
            return Err(Error::Input(format!(
                "unknown scene '{name}'; valid scenes: {}",
                NAMES.join(", ")
            )));
        }
    })
}

impl Scene {
    /// Faces in the scene, every one a triangle: the size a scene's costs are quoted against.
    pub fn triangle_count(&self) -> usize {
        self.faces.len()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::mesh::Mesh;

    /// The corners of face `f` in f64.
    pub fn corners(scene: &Scene, f: usize) -> [[f64; 3]; 3] {
        scene.faces[f].map(|i| scene.positions[i as usize].map(f64::from))
    }

    pub fn area(t: [[f64; 3]; 3]) -> f64 {
        let e1 = [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]];
        let e2 = [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]];
        let n = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
    }

    pub fn bounds(scene: &Scene) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &scene.positions {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        (lo, hi)
    }

    /// Closed and consistently oriented: every edge is walked as often in one direction as in
    /// the other (each closed part contributes one of each), and the enclosed volume (the
    /// divergence theorem over outward faces) is positive.
    pub fn assert_closed_outward(scene: &Scene) -> f64 {
        let mut edges: BTreeMap<(u32, u32), i64> = BTreeMap::new();
        let mut volume = 0.0;
        for (f, face) in scene.faces.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (face[k], face[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
            }
            let [p, q, r] = corners(scene, f);
            volume += (p[0] * (q[1] * r[2] - q[2] * r[1]) - p[1] * (q[0] * r[2] - q[2] * r[0])
                + p[2] * (q[0] * r[1] - q[1] * r[0]))
                / 6.0;
        }
        let open = edges.values().filter(|&&n| n != 0).count();
        assert_eq!(open, 0, "{open} edges are not matched by an opposite edge");
        assert!(volume > 0.0, "volume {volume}");
        volume
    }

    #[test]
    fn every_scene_is_well_formed_and_fills_a_cube() -> crate::test_support::TestResult {
        for (name, seed) in NAMES.iter().map(|&n| (n, 1)).chain([
            ("city", 2),
            ("city", 3),
            ("trees", 2),
            ("trees", 3),
        ]) {
            let scene = generate(name, seed)?;
            let n = scene.triangle_count();
            assert!((2..=200_000).contains(&n), "{name}: {n} triangles");
            assert!(name == "plane" || n >= 300, "{name}: {n} triangles");
            assert_eq!(scene.face_material.len(), n, "{name}");
            assert!(
                scene.faces.iter().flatten().all(|&i| (i as usize) < scene.positions.len()),
                "{name}"
            );
            assert!(
                scene.face_material.iter().all(|&m| (m as usize) < scene.materials.len()),
                "{name}"
            );
            assert!(scene.positions.iter().flatten().all(|c| c.is_finite()), "{name}");
            for (m, (mat, kd)) in scene.materials.iter().enumerate() {
                assert!(
                    !mat.is_empty() && !mat.contains(char::is_whitespace),
                    "{name}: material {mat:?}"
                );
                assert!(kd.iter().all(|c| (0.0..=1.0).contains(c)), "{name}: {mat} {kd:?}");
                assert!(
                    scene.materials[..m].iter().all(|(other, _)| other != mat),
                    "{name}: {mat} twice"
                );
            }
            let smallest = (0..n).map(|f| area(corners(&scene, f))).fold(f64::INFINITY, f64::min);
            assert!(smallest > 1e-7, "{name}: a triangle of area {smallest}");
            let (lo, hi) = bounds(&scene);
            assert!(lo.iter().chain(&hi).all(|c| c.abs() <= 1.1), "{name}: bounds {lo:?} {hi:?}");
            let extent: Vec<f32> = (0..3).map(|a| hi[a] - lo[a]).collect();
            let largest = extent.iter().fold(0.0f32, |m, &e| m.max(e));
            assert!(largest >= 1.5, "{name}: extents {extent:?}");
            assert!(
                extent.iter().all(|&e| e >= 0.5 * largest),
                "{name}: not roughly cubic, extents {extent:?}"
            );
        }
        Ok(())
    }

    #[test]
    fn obj_and_mtl_load_back_exactly() -> crate::test_support::TestResult {
        let dir = tempfile::tempdir()?;
        for name in NAMES {
            let scene = generate(name, 1)?;
            let obj = dir.path().join(format!("{name}.obj"));
            std::fs::write(dir.path().join(format!("{name}.mtl")), scene.to_mtl())?;
            std::fs::write(&obj, scene.to_obj(&format!("{name}.mtl")))?;
            let mesh = Mesh::load(&obj)?;
            assert_eq!(mesh.triangles.len(), scene.triangle_count(), "{name}");
            // The same triangles with the same colours, as exact bit patterns, in any order.
            let key = |t: [[f32; 3]; 3], c: [f32; 3]| {
                (t.map(|p| p.map(f32::to_bits)), c.map(f32::to_bits))
            };
            let mut want: Vec<_> = (0..scene.triangle_count())
                .map(|f| {
                    let t = scene.faces[f].map(|i| scene.positions[i as usize]);
                    key(t, scene.materials[scene.face_material[f] as usize].1)
                })
                .collect();
            let mut got: Vec<_> =
                mesh.triangles.iter().zip(&mesh.colours).map(|(&t, &c)| key(t, c)).collect();
            want.sort_unstable();
            got.sort_unstable();
            assert!(want == got, "{name}: the loaded triangles or colours differ");
        }
        Ok(())
    }

    #[test]
    fn same_seed_same_scene_and_only_city_and_trees_use_it() -> crate::test_support::TestResult {
        for name in NAMES {
            let a = generate(name, 1)?;
            assert!(a == generate(name, 1)?, "{name}");
            let b = generate(name, 2)?;
            let uses_seed = matches!(name, "city" | "trees");
            assert_eq!(a != b, uses_seed, "{name}");
            assert_eq!(a.to_obj("x.mtl") == b.to_obj("x.mtl"), !uses_seed, "{name}");
        }
        Ok(())
    }

    #[test]
    fn unknown_names_are_usage_errors_naming_the_scenes() {
        for bad in ["", "Plane", "menger", "city "] {
            let result = generate(bad, 1);
            assert!(result.is_err(), "{bad:?} accepted");
            if let Err(e) = result {
                assert!(matches!(e, crate::error::Error::Input(_)), "{bad:?}: {e}");
                let text = e.to_string();
                assert!(NAMES.iter().all(|n| text.contains(n)), "{text}");
            }
        }
    }

    #[test]
    fn opaque_scenes_are_closed_and_outward() -> crate::test_support::TestResult {
        for name in ["fractal", "city-building"] {
            assert_closed_outward(&generate(name, 1)?);
        }
        for seed in 1..=4 {
            assert_closed_outward(&generate("city", seed)?);
        }
        Ok(())
    }
}
