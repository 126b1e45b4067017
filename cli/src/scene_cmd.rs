//! `nonexp scene`: writes a procedural triangle scene as OBJ + MTL.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;

use crate::error::UsageError;
use nonexp_prefilter::scene;

pub const LONG_ABOUT: &str = "\
Write a procedural triangle scene as Wavefront OBJ plus MTL.

The scenes are modelled on the test set of Vicini, Jakob and Kaplanyan (2021): geometry to be
surface-voxelized (16^3 to 256^3) and fitted with a non-exponential volume. All fill roughly
the cube [-1, 1]^3.

  plane          one tilted square (2 triangles), tilted against all three axes
  checkerboards  seven flat panels (floor, two walls, a shelf, three tilted in free space),
                 each a checker pattern of two colours, every check two triangles
  fractal        level-3 Menger sponge (27 cells across), only the faces between solid and
                 empty cells, coloured by face orientation
  city-building  one six-storey building: slabs, brick walls built around window openings,
                 interior walls with doors, columns, roof with parapet and stair housing
  city           a 5 x 5 street grid of blocks with 1-4 buildings each on a ground slab:
                 plain boxes, setback towers, boxes with window grids; a colour per building
  trees          five trees (broadleaves and conifers) on a ground quad: closed trunks and
                 branches, 40k small randomly oriented leaf triangles inside the crowns

Opaque parts are closed outward-facing boxes and prisms; leaves are single-sided triangles.

Determinism: the same name and seed always give byte-identical files. Only city and trees
use --seed (default 1); the other scenes ignore it.

Files: the OBJ at -o (any extension) and the MTL beside it with the same stem and the
extension .mtl (-o out/city.obj writes out/city.mtl); the OBJ names it in its mtllib line and
groups faces with usemtl; each material is a diffuse Kd colour. Missing parent directories are
created; both files are written atomically (temporary file, then rename).

Prints one line: scene, triangles, vertices, materials and the two paths.

Exit status: 0 success, 1 I/O failure, 2 unknown scene name or bad arguments (including an
output path that is a directory).";

#[derive(Args, Debug)]
pub struct SceneArgs {
    /// Scene name: plane, checkerboards, fractal, city-building, city, trees.
    pub name: String,
    /// Output OBJ path (the .mtl is written beside it, same stem).
    #[arg(short, long, value_name = "OBJ")]
    pub output: PathBuf,
    /// Seed for the scenes with random parts (city, trees); the others ignore it.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// The MTL path beside `obj`: same stem, extension `.mtl`.
fn mtl_path(obj: &Path) -> PathBuf {
    obj.with_extension("mtl")
}

pub fn run(args: &SceneArgs) -> Result<()> {
    write_scene(&args.name, args.seed, &args.output)
}

/// Writes the scene `name` as the OBJ `obj` and the MTL beside it, and says so.
pub fn write_scene(name: &str, seed: u64, obj: &Path) -> Result<()> {
    if obj.is_dir() {
        return Err(UsageError(format!(
            "-o {}: is a directory, expected an OBJ file path",
            obj.display()
        ))
        .into());
    }
    if let Ok(nonexp_grid::atomic_file::Destination::Stream(_)) =
        nonexp_grid::atomic_file::destination(obj)
    {
        return Err(UsageError(format!(
            "-o {}: the OBJ is written with its material library beside it, so -o must name a file",
            obj.display()
        ))
        .into());
    }
    let mtl = mtl_path(obj);
    if mtl != obj {
        crate::atomic::expect_extension("-o", obj, "obj", "a Wavefront OBJ mesh")?;
    }
    if mtl == obj {
        return Err(UsageError(format!(
            "-o {}: the OBJ path must not end in .mtl (the MTL is written beside it with that extension)",
            obj.display()
        ))
        .into());
    }
    crate::atomic::check_paths(&[], &[("-o", obj), ("-o's material library", mtl.as_path())])?;
    if mtl.is_dir() {
        return Err(UsageError(format!(
            "{}: is a directory, cannot write the MTL there",
            mtl.display()
        ))
        .into());
    }
    let mtl_name = mtl.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    // Readers take the rest of the mtllib line as the name (inner spaces are fine), so only
    // line breaks and leading or trailing white space would change which file they open.
    if mtl_name.is_empty() || mtl_name.contains(['\n', '\r']) || mtl_name.trim() != mtl_name {
        return Err(UsageError(format!(
            "-o {}: the MTL file name {mtl_name:?} cannot be named on an mtllib line",
            obj.display()
        ))
        .into());
    }
    let scene = scene::generate(name, seed)?;
    // The MTL first, so an OBJ on disk never names a missing material library.
    crate::atomic::write(&mtl, scene.to_mtl().as_bytes())?;
    crate::atomic::write(obj, scene.to_obj(&mtl_name).as_bytes())?;
    say!(
        "{}: {} triangles, {} vertices, {} materials -> {}, {}",
        name,
        scene.triangle_count(),
        scene.positions.len(),
        scene.materials.len(),
        obj.display(),
        mtl.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nonexp_prefilter::mesh::Mesh;

    /// A stem with a space still links the MTL: the colours load back, not the grey default.
    #[test]
    fn a_file_name_with_a_space_keeps_its_colours() -> Result<()> {
        let dir = tempfile::tempdir()?;
        let output = dir.path().join("my scene.obj");
        run(&SceneArgs { name: "checkerboards".into(), output: output.clone(), seed: 1 })?;
        crate::atomic::commit()?;
        assert!(dir.path().join("my scene.mtl").is_file());
        let mesh = Mesh::load(&output)?;
        assert!(mesh.colours.iter().all(|&c| c != nonexp_prefilter::mesh::DEFAULT_COLOUR));
        assert!(run(&SceneArgs {
            name: "plane".into(),
            output: dir.path().join(" lead.obj"),
            seed: 1
        })
        .is_err());
        Ok(())
    }
}
