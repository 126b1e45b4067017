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

use anyhow::Result;

use crate::error::UsageError;

/// The scene names `generate` accepts.
pub const NAMES: [&str; 6] = ["plane", "checkerboards", "fractal", "city-building", "city", "trees"];

/// A triangle mesh with one diffuse material per face.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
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
            return Err(UsageError(format!("unknown scene '{name}'; valid scenes: {}", NAMES.join(", "))).into());
        }
    })
}

impl Scene {
    pub fn triangle_count(&self) -> usize {
        self.faces.len()
    }

    /// Axis-aligned bounds `(min, max)` of the vertices.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &self.positions {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        (lo, hi)
    }
}
