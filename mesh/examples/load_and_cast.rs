//! What the renderer and the prefilter do with a triangle mesh: load it with its materials,
//! build the BVH ([`RayCaster`]) and cast rays against it, reading back where each ray hits,
//! which triangle, and the diffuse colour there ([`Mesh::colour_at`]).
//!
//! `cargo run --release -p nonexp-mesh --example load_and_cast`. The mesh is the OBJ fixture
//! `tests/fixtures/obj/quad.obj`: the unit square in the plane z = 0 as two triangles (0 below
//! the diagonal x = y, 1 above it), textured with a 2x2 image whose texels are blue, white
//! (bottom row) and red, green (top row). Rays straight down from z = 2 hit at distance 2;
//! the example fails if a hit's distance or triangle is not the one the geometry gives.

use std::path::Path;

use nonexp_mesh::{Mesh, RayCaster};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/obj/quad.obj");
    // The notes say what the file holds that the diffuse model drops (here the MTL's `Ka`,
    // `Ks`, `Ns`, and the `Kd` that `map_Kd` replaces).
    let (mesh, notes) = Mesh::load_with_notes(&path)?;
    for note in &notes {
        println!("note: {note}");
    }
    let (lo, hi) = mesh.bounds();
    println!(
        "{}: {} triangles, {} texture(s), bounds {lo:?} to {hi:?}",
        path.display(),
        mesh.triangles.len(),
        mesh.textures.len()
    );
    let caster = RayCaster::new(&mesh)?;

    // `(origin, direction, expected hit)`. The first two start over texel centres (white,
    // red: the texture's exact colours), the next two off them (bilinear blends, mostly blue
    // and mostly green). `t` is in units of the direction's length, so the last ray, with a
    // direction twice as long from z = 3, hits at t = 1.5. The one outside the square misses.
    let down = [0.0, 0.0, -1.0];
    let rays = [
        ([0.75, 0.25, 2.0], down, Some((2.0, 0))),
        ([0.25, 0.75, 2.0], down, Some((2.0, 1))),
        ([0.2, 0.3, 2.0], down, Some((2.0, 1))),
        ([0.8, 0.7, 2.0], down, Some((2.0, 0))),
        ([1.5, 0.5, 2.0], down, None),
        ([0.6, 0.3, 3.0], [0.0, 0.0, -2.0], Some((1.5, 0))),
    ];
    for (origin, dir, want) in rays {
        let hit = caster.first_hit(origin, dir, f32::INFINITY);
        match hit {
            Some((t, tri)) => {
                let p: [f32; 3] = core::array::from_fn(|a| origin[a] + t * dir[a]);
                let c = mesh.colour_at(tri, p.map(f64::from));
                println!(
                    "ray from {origin:?} along {dir:?}: t = {t}, triangle {tri}, at {p:?}, \
                     colour {:.3} {:.3} {:.3}",
                    c[0], c[1], c[2]
                );
            }
            None => println!("ray from {origin:?} along {dir:?}: no hit"),
        }
        let agrees = match (hit, want) {
            (Some((t, tri)), Some((t_want, tri_want))) => {
                (t - t_want).abs() <= 1e-5 * t_want && tri == tri_want
            }
            (None, None) => true,
            _ => false,
        };
        if !agrees {
            return Err(
                format!("ray from {origin:?}: hit {hit:?}, the geometry gives {want:?}").into()
            );
        }
    }

    // Visibility between two points, as shadow rays and the prefilter's chords use it.
    let through = caster.segment_blocked([0.5, 0.4, 1.0], [0.5, 0.4, -1.0]);
    let beside = caster.segment_blocked([1.5, 0.4, 1.0], [1.5, 0.4, -1.0]);
    println!("segment through the square blocked: {through}; beside it: {beside}");
    if !through || beside {
        return Err("segment_blocked disagrees with the geometry".into());
    }
    Ok(())
}
