//! Writes a heavy mesh for timing the pipeline at scale: a bumpy torus of about `TRIANGLES`
//! triangles (a `u x v` grid of quads, two triangles each), in two colours, as OBJ + MTL.
//!
//! ```text
//! cargo run --release -p nonexp-prefilter --example heavy_mesh [TRIANGLES] [OBJ]
//! ```
//! (defaults `2000000 heavy.obj`; the `.mtl` is written beside it). Every triangle is a
//! separate piece of a closed surface, so its size in voxels falls as the count grows: at 2M
//! triangles and 128^3 a voxel holds about 20 of them.

use nonexp_prefilter::scene::Scene;
use std::f64::consts::TAU;

/// The torus's radii (centre line, tube) and the tube's relief, relative to the tube radius.
const RADII: (f64, f64) = (1.0, 0.4);
const RELIEF: [(f64, f64, f64); 3] = [(0.15, 7.0, 5.0), (0.05, 31.0, 17.0), (0.02, 97.0, 61.0)];

/// The surface point at angles `theta` (around the centre line) and `phi` (around the tube).
fn point(theta: f64, phi: f64) -> [f32; 3] {
    let bump: f64 = RELIEF.iter().map(|(a, m, k)| a * (m * theta).sin() * (k * phi).sin()).sum();
    let r = RADII.1 * (1.0 + bump);
    let ring = RADII.0 + r * phi.cos();
    [(ring * theta.cos()) as f32, (ring * theta.sin()) as f32, (r * phi.sin()) as f32]
}

fn torus(triangles: usize) -> Scene {
    let u = ((triangles as f64 / 2.0 / 2.5).sqrt() * 2.5).round().max(3.0) as u32;
    let v = ((triangles as f64 / 2.0) / f64::from(u)).round().max(3.0) as u32;
    let mut scene = Scene {
        materials: vec![("sand".into(), [0.8, 0.7, 0.5]), ("slate".into(), [0.2, 0.25, 0.3])],
        ..Scene::default()
    };
    for i in 0..u {
        for j in 0..v {
            scene
                .positions
                .push(point(TAU * f64::from(i) / f64::from(u), TAU * f64::from(j) / f64::from(v)));
        }
    }
    let at = |i: u32, j: u32| (i % u) * v + (j % v);
    for i in 0..u {
        for j in 0..v {
            let material = u32::from((i * 8 / u + j * 4 / v) % 2 == 1);
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            scene.faces.extend([[a, b, c], [a, c, d]]);
            scene.face_material.extend([material, material]);
        }
    }
    scene
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let triangles: usize = args.get(1).map_or(Ok(2_000_000), |s| s.parse())?;
    let obj = std::path::PathBuf::from(args.get(2).map_or("heavy.obj", String::as_str));
    let scene = torus(triangles);
    let mtl = obj.with_extension("mtl");
    let mtl_name = mtl.file_name().and_then(|n| n.to_str()).ok_or("OBJ path has no file name")?;
    std::fs::write(&mtl, scene.to_mtl())?;
    std::fs::write(&obj, scene.to_obj(mtl_name))?;
    println!(
        "wrote {} ({} triangles) and {}",
        obj.display(),
        scene.triangle_count(),
        mtl.display()
    );
    Ok(())
}
