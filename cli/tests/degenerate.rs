//! Degenerate meshes for `nonexp voxelize`: many copies of one triangle, nested triangles, a fan
//! of large triangles around one corner, slivers all at one point. Each run ends within a
//! generous bound with the documented exit status and no panic; copies are dropped with a
//! counted warning and change nothing in the grid; a mesh beyond the bound on overlapping
//! triangles is refused with exit status 2, a message naming the mesh, and the directory left
//! byte-identical.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

mod common;

use std::fmt::Write;
use std::fs;
use std::path::Path;
use std::time::{Duration, Instant};

use common::{run_bounded, snapshot};

/// Longest any case may take: each is well under a few seconds when the cost stays near
/// linear, and minutes to hours when it does not.
const BOUND: Duration = Duration::from_secs(90);

/// Runs `nonexp voxelize OBJ --res N -o grid.nxg` in `dir`, killing it past [`BOUND`]:
/// the exit status (None when killed), stdout and stderr.
fn voxelize(dir: &Path, obj: &str, res: u32) -> (Option<i32>, String, String) {
    let res = res.to_string();
    let args = ["voxelize", obj, "--res", &res, "-o", "grid.nxg", "--rays-per-voxel", "8"];
    let r = run_bounded(dir, &args, "", BOUND);
    (r.status, r.stdout, r.stderr)
}

/// An OBJ file of the given vertices and triangles (0-based indices).
fn obj(vertices: &[[f64; 3]], faces: impl Iterator<Item = [usize; 3]>) -> String {
    let mut s = String::new();
    for v in vertices {
        writeln!(s, "v {} {} {}", v[0], v[1], v[2]).unwrap();
    }
    for f in faces {
        writeln!(s, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1).unwrap();
    }
    s
}

/// One triangle spanning the whole grid, its corners on three edges of the bounding cube.
const BIG: [[f64; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.3], [0.0, 1.0, 1.0]];

/// The "occupied voxels" count of a voxelize report.
fn occupied(report: &str) -> u64 {
    let line = report.lines().find(|l| l.starts_with("occupied voxels")).unwrap();
    line.split_whitespace().nth(2).unwrap().parse().unwrap()
}

fn assert_no_panic(stderr: &str) {
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// 200000 copies of a triangle that spans the grid, its corners given in turn in all three
/// rotations: the copies are dropped, counted in a warning, and the grid is byte for byte the
/// grid of the one triangle.
#[test]
fn copies_of_a_big_triangle_are_dropped_and_change_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let copies = 200_000;
    let rotations = [[0, 1, 2], [1, 2, 0], [2, 0, 1]];
    fs::write(dir.path().join("one.obj"), obj(&BIG, std::iter::once([0, 1, 2]))).unwrap();
    let many = obj(&BIG, (0..copies).map(|i| rotations[i % 3]));
    fs::write(dir.path().join("many.obj"), many).unwrap();
    let (status, report, stderr) = voxelize(dir.path(), "one.obj", 64);
    assert_eq!(status, Some(0), "{stderr}");
    let one = fs::read(dir.path().join("grid.nxg")).unwrap();
    let (status, many_report, stderr) = voxelize(dir.path(), "many.obj", 64);
    assert_eq!(status, Some(0), "{stderr}");
    assert_no_panic(&stderr);
    let note = format!("many.obj: {} triangle(s) coincide with an earlier one", copies - 1);
    assert!(stderr.contains("warning: ") && stderr.contains(&note), "{stderr}");
    assert_eq!(fs::read(dir.path().join("grid.nxg")).unwrap(), one, "grids differ");
    assert_eq!(occupied(&report), occupied(&many_report));
}

/// A mesh whose triangles lie over one another far beyond the bound, refused before any work:
/// exit status 2, an error naming the mesh and the bound, nothing written.
fn refused(name: &str, text: String) {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join(name), text).unwrap();
    let before = snapshot(dir.path());
    let start = Instant::now();
    let (status, _, stderr) = voxelize(dir.path(), name, 64);
    assert!(start.elapsed() < BOUND);
    assert_eq!(status, Some(2), "{stderr}");
    assert_no_panic(&stderr);
    assert!(stderr.starts_with(&format!("error: mesh {name}: ")), "{stderr}");
    assert!(stderr.contains("more than the 16777216 allowed"), "{stderr}");
    assert_eq!(snapshot(dir.path()), before, "the directory changed");
}

/// 20000 concentric similar triangles in one plane, scaled from 1 down to 1/20000: each spans
/// about its area in voxel columns, 26 million at 64^3 together.
#[test]
fn nested_triangles_are_refused() {
    let n = 20_000;
    let centre: [f64; 3] = std::array::from_fn(|a| (BIG[0][a] + BIG[1][a] + BIG[2][a]) / 3.0);
    let vertices: Vec<[f64; 3]> = (0..n)
        .flat_map(|i| {
            let s = 1.0 - i as f64 / n as f64;
            BIG.map(|p| std::array::from_fn(|a| centre[a] + s * (p[a] - centre[a])))
        })
        .collect();
    refused("nested.obj", obj(&vertices, (0..n).map(|i| [3 * i, 3 * i + 1, 3 * i + 2])));
}

/// A fan of 20000 triangles around one shared corner, each reaching across the whole grid
/// (from the corner of the cube to an edge of the far face, a quarter turn in all): each spans
/// about half the 64^2 columns of a face.
#[test]
fn a_fan_of_big_triangles_around_one_vertex_is_refused() {
    let n = 20_000;
    let mut vertices = vec![[0.0, 0.0, 0.0]];
    for i in 0..=n {
        let a = i as f64 / n as f64 * std::f64::consts::FRAC_PI_2;
        vertices.push([a.cos(), a.sin(), 1.0]);
    }
    refused("fan.obj", obj(&vertices, (1..=n).map(|i| [0, i, i + 1])));
}

/// 50000 slivers of edge 2e-4 at one point, with two big triangles that give the mesh a unit
/// extent: voxelized, the slivers adding the one to eight voxels around the point to the big
/// triangles' voxels.
#[test]
fn slivers_at_one_point_are_voxelized() {
    let dir = tempfile::tempdir().unwrap();
    let frame =
        [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]];
    let mut vertices = frame.to_vec();
    vertices.push([1.0, 0.0, 1.0]);
    fs::write(dir.path().join("frame.obj"), obj(&vertices, [[0, 1, 2], [3, 4, 5]].into_iter()))
        .unwrap();
    let n = 50_000usize;
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut jitter = || {
        state =
            state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-4
    };
    for _ in 0..3 * n {
        vertices.push([0.5 + jitter(), 0.5 + jitter(), 0.5 + jitter()]);
    }
    let faces =
        [[0, 1, 2], [3, 4, 5]].into_iter().chain((0..n).map(|i| [6 + 3 * i, 7 + 3 * i, 8 + 3 * i]));
    fs::write(dir.path().join("point.obj"), obj(&vertices, faces)).unwrap();
    let (status, frame_report, stderr) = voxelize(dir.path(), "frame.obj", 64);
    assert_eq!(status, Some(0), "{stderr}");
    let (status, report, stderr) = voxelize(dir.path(), "point.obj", 64);
    assert_eq!(status, Some(0), "{stderr}");
    assert_no_panic(&stderr);
    let added = occupied(&report) - occupied(&frame_report);
    assert!((1..=8).contains(&added), "{added} voxels added by the slivers");
}
