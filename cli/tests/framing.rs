//! Default cameras of a mesh and of the grids made from it: `voxelize` keeps the mesh's bounds in
//! the grid and `fit` hands them on, so `render` and `render-transmittance` frame all three
//! alike; the printed camera flags give back the same image; `compare` warns when two images'
//! cameras differ, and says why when a grid keeps no bounds.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::path::Path;

use nonexp_grid::format;
use nonexp_render::image::Image;

fn ok(args: &[&str]) -> String {
    let o = run(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    stdout(&o)
}

/// The value of the line starting with `key` in a command's summary.
fn line<'a>(text: &'a str, key: &str) -> &'a str {
    let found = text.lines().find_map(|l| l.strip_prefix(key));
    found.unwrap_or_else(|| panic!("no {key:?} line in {text}")).trim()
}

/// A plane scene voxelized at 16^3 and fitted for one epoch, in `dir`.
fn mesh_and_grids(dir: &Path) -> (String, String, String) {
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    ok(&["scene", "plane", "-o", &p("plane.obj")]);
    ok(&["voxelize", &p("plane.obj"), "--res", "16", "-o", &p("plane.nxg")]);
    ok(&[
        "fit",
        &p("plane.nxg"),
        &p("plane.obj"),
        "--model",
        "nonexp",
        "--epochs",
        "1",
        "-o",
        &p("fit.nxg"),
    ]);
    (p("plane.obj"), p("plane.nxg"), p("fit.nxg"))
}

#[test]
fn a_mesh_and_its_grids_get_one_default_camera() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, voxels, fitted) = mesh_and_grids(dir.path());
    // The mesh's bounds, from the OBJ the scene command wrote, are what both grids keep.
    let mesh_bounds = nonexp_prefilter::mesh::Mesh::load(Path::new(&mesh)).unwrap().bounds();
    for grid in [&voxels, &fitted] {
        let kept = format::load(Path::new(grid)).unwrap().scene_bounds().unwrap();
        assert_eq!((kept.lo, kept.hi), mesh_bounds, "{grid}");
    }
    let render = |scene: &str, out: &str| {
        let out = dir.path().join(out);
        let text = ok(&["render", scene, "--res", "24x16", "--spp", "1", "-o", s(&out)]);
        (line(&text, "camera").to_string(), line(&text, "framing").to_string())
    };
    let (mesh_camera, mesh_framing) = render(&mesh, "mesh.exr");
    assert_eq!(mesh_framing, "mesh bounds");
    for (grid, out) in [(&voxels, "voxels.exr"), (&fitted, "fitted.exr")] {
        let (camera, framing) = render(grid, out);
        assert_eq!(camera, mesh_camera, "{grid}");
        assert_eq!(framing, "scene bounds kept in the grid");
    }
    let p = |n: &str| dir.path().join(n);
    let o = run(&["compare", s(&p("mesh.exr")), s(&p("fitted.exr"))]);
    assert!(o.status.success() && !stderr(&o).contains("warning"), "{}", stderr(&o));
    // render-transmittance frames the grid as render does, and says so.
    let text = ok(&["render-transmittance", &fitted, "--res", "24x16", "-o", s(&p("t.exr"))]);
    let camera = line(&text, "camera");
    assert!(camera.starts_with(&mesh_camera), "{camera} against {mesh_camera}");
    assert!(camera.contains("--length"), "{camera}");
}

#[test]
fn printed_camera_flags_give_back_the_same_image() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, fitted) = mesh_and_grids(dir.path());
    let p = |n: &str| dir.path().join(n);
    let text = ok(&["render-transmittance", &fitted, "--res", "30x20", "-o", s(&p("a.exr"))]);
    let b = p("b.exr");
    let mut args = vec!["render-transmittance", &fitted, "--res", "30x20", "-o", s(&b)];
    let flags = line(&text, "camera").to_string();
    args.extend(flags.split(' '));
    let again = ok(&args);
    assert_eq!(line(&again, "camera"), flags);
    let (a, b) = (Image::load(&p("a.exr")).unwrap(), Image::load(&p("b.exr")).unwrap());
    assert_eq!(a, b, "the printed camera {flags} renders another image");
    // The view is on the grid: some rays are blocked, some miss.
    assert!(a.pixels.iter().any(|v| v[0] < 0.9) && a.pixels.iter().any(|v| v[0] == 1.0));
}

#[test]
fn compare_warns_when_a_grid_without_bounds_was_framed_by_its_voxels() {
    let dir = tempfile::tempdir().unwrap();
    let (mesh, _, fitted) = mesh_and_grids(dir.path());
    let p = |n: &str| dir.path().join(n);
    // The same grid, its scene bounds forgotten (as a grid from before they were kept).
    let grid = format::load(Path::new(&fitted)).unwrap().with_scene_bounds(None).unwrap();
    format::save(&grid, p("unbounded.nxg")).unwrap();
    let render = ["--res", "24x16", "--spp", "1", "-o"];
    ok(&[&["render", &mesh][..], &render, &[s(&p("mesh.exr"))]].concat());
    let text = ok(&[&["render", s(&p("unbounded.nxg"))][..], &render, &[s(&p("u.exr"))]].concat());
    assert_eq!(line(&text, "framing"), "occupied voxels (the grid keeps no scene bounds)");
    let o = run(&["compare", s(&p("mesh.exr")), s(&p("u.exr"))]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("different cameras") && err.contains("keeps no scene bounds"), "{err}");
    // Rendered with the mesh's camera flags, the two compare without a warning.
    let mesh_text = ok(&[&["render", &mesh][..], &render, &[s(&p("mesh2.exr"))]].concat());
    let (unbounded, u2) = (p("unbounded.nxg"), p("u2.exr"));
    let mut args = vec!["render", s(&unbounded), "--res", "24x16", "--spp", "1"];
    let flags = line(&mesh_text, "camera").to_string();
    args.extend(flags.split(' '));
    args.extend(["-o", s(&u2)]);
    ok(&args);
    let o = run(&["compare", s(&p("mesh2.exr")), s(&p("u2.exr"))]);
    assert!(o.status.success() && !stderr(&o).contains("warning"), "{}", stderr(&o));
}
