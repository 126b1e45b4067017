//! End-to-end tests of `nonexp render`: a Lambertian plane from an OBJ + MTL written by hand
//! against its closed form (Kd, sun and environment flags, Mitsuba's sun convention), an empty
//! grid that shows the environment, the --stats figures, and the error contract.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::f64::consts::PI;
use std::fs;
use std::path::Path;

use nonexp_render::image::Image;

/// A square of side 200 in z = 0 with material `m` of Kd (0.5, 0.25, 0.8).
fn plane_obj(dir: &Path) -> std::path::PathBuf {
    fs::write(dir.join("p.mtl"), "newmtl m\nKd 0.5 0.25 0.8\n").unwrap();
    let obj = dir.join("p.obj");
    fs::write(
        &obj,
        "mtllib p.mtl\nv -100 -100 0\nv 100 -100 0\nv 100 100 0\nv -100 100 0\nusemtl m\nf 1 2 3 4\n",
    )
    .unwrap();
    obj
}

/// Every pixel of `plane_obj` seen from above under `--sun 0.6,0,-0.8 --sun-irradiance 3,2,1
/// --env 0.3,0.4,0.5` shows the closed form `Kd (E cos(theta) / pi + L_env)`, cos(theta) = 0.8.
fn assert_lit_plane(image: &Image) {
    let kd = [0.5, 0.25, 0.8];
    let (e, l) = ([3.0, 2.0, 1.0], [0.3, 0.4, 0.5]);
    for p in &image.pixels {
        for c in 0..3 {
            let want = kd[c] * (e[c] * 0.8 / PI + l[c]);
            assert!((f64::from(p[c]) - want).abs() < 1e-5, "{p:?}: channel {c} should be {want}");
        }
    }
}

#[test]
fn a_plane_renders_its_closed_form_and_reports_its_figures() {
    let dir = tempfile::tempdir().unwrap();
    let obj = plane_obj(dir.path());
    let out = dir.path().join("img.exr");
    let stats = dir.path().join("s.json");
    // Light travelling (0.6, 0, -0.8): cos(theta) = 0.8 on the upper side.
    let o = run(&[
        "render",
        s(&obj),
        "-o",
        s(&out),
        "--res",
        "5x4",
        "--spp",
        "3",
        "--eye",
        "0.3,0.2,10",
        "--target",
        "0,0,0",
        "--fov",
        "10",
        "--sun",
        "0.6,0,-0.8",
        "--sun-irradiance",
        "3,2,1",
        "--env",
        "0.3,0.4,0.5",
        "--stats",
        s(&stats),
        "--threads",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let image = Image::load(&out).unwrap();
    assert_eq!((image.width, image.height), (5, 4));
    assert_lit_plane(&image);
    assert_eq!(&fs::read(dir.path().join("img.png")).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let json: serde_json::Value = serde_json::from_slice(&fs::read(&stats).unwrap()).unwrap();
    assert_eq!(json["samples"], 5 * 4 * 3);
    assert_eq!(json["threads"], 1);
    assert_eq!(json["bytes_per_sample"], 0.0, "a mesh reads no voxel data");
    for field in ["wall_s", "samples_per_s", "voxel_steps_per_sample"] {
        assert!(json[field].as_f64().unwrap() >= 0.0, "{field}: {}", json[field]);
    }
}

#[test]
fn an_empty_grid_shows_the_environment() {
    let dir = tempfile::tempdir().unwrap();
    let grid = nonexp_grid::SparseGrid::from_dense(8, &[0.0; 512], None).unwrap();
    let path = dir.path().join("empty.nxg");
    nonexp_grid::format::save(&grid, &path).unwrap();
    let out = dir.path().join("e.exr");
    let o = run(&["render", s(&path), "-o", s(&out), "--res", "6x6", "--env", "0.25,0.5,1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let image = Image::load(&out).unwrap();
    assert!(image.pixels.iter().all(|p| *p == [0.25, 0.5, 1.0]), "{:?}", image.pixels[0]);
}

#[test]
fn bad_arguments_exit_2_and_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let obj = plane_obj(dir.path());
    let out = dir.path().join("o.exr");
    let missing = dir.path().join("none.nxg");
    let mtl = dir.path().join("p.mtl");
    for (args, needle) in [
        (vec!["render", s(&missing), "-o", s(&out)], "none.nxg"),
        (vec!["render", s(&obj), "-o", "x.png"], ".exr"),
        (vec!["render", s(&obj), "-o", s(&out), "--res", "0x4"], "--res"),
        (vec!["render", s(&obj), "-o", s(&out), "--sun", "0,0,0"], "--sun"),
        (vec!["render", s(&obj), "-o", s(&out), "--fov", "180"], "field of view"),
        (vec!["render", s(&obj), "-o", s(&out), "--stats", s(&mtl)], "refusing to overwrite"),
        (vec!["render", s(&obj), "-o", s(&out), "--env", "-1,0,0"], "negative"),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    assert!(!out.exists(), "nothing is written when the arguments are bad");
    assert_eq!(fs::read_to_string(&mtl).unwrap(), "newmtl m\nKd 0.5 0.25 0.8\n");
}

/// `--filter gaussian` moves samples up to two pixels from their pixel's centre: on a uniform
/// plane every pixel still shows the closed form exactly. An unknown filter is refused.
#[test]
fn the_gaussian_filter_keeps_a_uniform_plane_exact() {
    let dir = tempfile::tempdir().unwrap();
    let obj = plane_obj(dir.path());
    let out = dir.path().join("g.exr");
    let args = [
        "render",
        s(&obj),
        "-o",
        s(&out),
        "--res",
        "6x5",
        "--spp",
        "4",
        "--eye",
        "0.3,0.2,10",
        "--target",
        "0,0,0",
        "--fov",
        "10",
        "--sun",
        "0.6,0,-0.8",
        "--sun-irradiance",
        "3,2,1",
        "--env",
        "0.3,0.4,0.5",
        "--filter",
        "gaussian",
    ];
    let o = run(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let image = Image::load(&out).unwrap();
    assert_eq!((image.width, image.height), (6, 5));
    assert_lit_plane(&image);
    let mut bad = args.to_vec();
    *bad.last_mut().unwrap() = "tent";
    let o = run(&bad);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--filter"), "{}", stderr(&o));
}
