//! Meshes beyond plain OBJ at the command line: a textured plane's render against its closed
//! form, glTF with external buffers and images voxelized, the files a mesh brings protected
//! from outputs, devices refused in every role, unknown extensions named, and the input bounds
//! in `--help`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::f64::consts::PI;
use std::fs;
use std::path::{Path, PathBuf};

use nonexp_render::image::Image;

fn fixture(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../mesh/tests/fixtures").join(path)
}

/// An 8x1 PNG, four red texels then four blue, each 255 or 0 (sRGB-decoded to exactly 1 or 0).
fn red_blue_png() -> Vec<u8> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, 8, 1);
    encoder.set_color(png::ColorType::Rgb);
    let mut writer = encoder.write_header().unwrap();
    let row: Vec<u8> = (0..8).flat_map(|i| if i < 4 { [255, 0, 0] } else { [0, 0, 255] }).collect();
    writer.write_image_data(&row).unwrap();
    drop(writer);
    bytes
}

/// A square of side 200 in z = 0 textured with [`red_blue_png`], `u = x / 200 + 1/2`: bilinear
/// filtering keeps `x` in `[-87.5, -12.5]` exactly red (between the centres of texels 0 and 3)
/// and `[12.5, 87.5]` exactly blue.
fn textured_plane(dir: &Path) -> PathBuf {
    fs::write(dir.join("rb.png"), red_blue_png()).unwrap();
    fs::write(dir.join("t.mtl"), "newmtl rb\nmap_Kd rb.png\n").unwrap();
    let obj = dir.join("t.obj");
    fs::write(
        &obj,
        "mtllib t.mtl\nv -100 -100 0\nv 100 -100 0\nv 100 100 0\nv -100 100 0\n\
         vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl rb\nf 1/1 2/2 3/3 4/4\n",
    )
    .unwrap();
    obj
}

/// Looking straight down at `x = -50` and `x = 50` under `--sun 0.6,0,-0.8 --sun-irradiance
/// 3,2,1 --env 0.3,0.4,0.5`, every pixel is `Kd (E cos(theta) / pi + L_env)` with cos(theta) =
/// 0.8 and Kd the texture's red, then its blue.
#[test]
fn a_textured_plane_renders_the_texture_under_its_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let obj = textured_plane(dir.path());
    for (x, kd) in [(-50.0, [1.0, 0.0, 0.0]), (50.0, [0.0, 0.0, 1.0])] {
        let out = dir.path().join(format!("img{x}.exr"));
        let (eye, target) = (format!("{x},0.2,10"), format!("{x},0,0"));
        let o = run(&[
            "render",
            s(&obj),
            "-o",
            s(&out),
            "--res",
            "5x4",
            "--spp",
            "2",
            "--eye",
            &eye,
            "--target",
            &target,
            "--fov",
            "10",
            "--sun",
            "0.6,0,-0.8",
            "--sun-irradiance",
            "3,2,1",
            "--env",
            "0.3,0.4,0.5",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
        let (e, l) = ([3.0, 2.0, 1.0], [0.3, 0.4, 0.5]);
        for p in &Image::load(&out).unwrap().pixels {
            for c in 0..3 {
                let want = kd[c] * (e[c] * 0.8 / PI + l[c]);
                assert!((f64::from(p[c]) - want).abs() < 1e-5, "x {x}: {p:?}, channel {c}: {want}");
            }
        }
    }
}

/// The Khronos box with its buffer and image moved out of the document into files beside it.
fn external_box(dir: &Path) -> PathBuf {
    use base64::Engine as _;
    let text = fs::read_to_string(fixture("gltf/BoxTextured.gltf")).unwrap();
    let mut out = text.clone();
    for (prefix, file) in [
        ("data:application/octet-stream;base64,", "box data.bin"),
        ("data:image/png;base64,", "box.png"),
    ] {
        let start = text.find(prefix).unwrap();
        let end = start + text[start..].find('"').unwrap();
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(&text[start + prefix.len()..end])
            .unwrap();
        fs::write(dir.join(file), bytes).unwrap();
        out = out.replace(&text[start..end], &file.replace(' ', "%20"));
    }
    let path = dir.join("box.gltf");
    fs::write(&path, out).unwrap();
    path
}

#[test]
fn gltf_with_external_files_voxelizes_and_its_files_are_never_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let gltf = external_box(dir.path());
    let grid = dir.path().join("box.nxg");
    let o = run(&["voxelize", s(&gltf), "--res", "8", "-o", s(&grid)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(grid.is_file());
    let obj = fixture("obj/quad.obj");
    let copy = dir.path().join("quad");
    fs::create_dir(&copy).unwrap();
    for f in ["quad.obj", "material.mtl", "material_0.png"] {
        fs::copy(obj.with_file_name(f), copy.join(f)).unwrap();
    }
    let cases = [
        (gltf.clone(), dir.path().join("box data.bin")),
        (gltf.clone(), dir.path().join("box.png")),
        (copy.join("quad.obj"), copy.join("material_0.png")),
        (copy.join("quad.obj"), copy.join("material.mtl")),
    ];
    for (mesh, input) in cases {
        let before = fs::read(&input).unwrap();
        let o = run(&["voxelize", s(&mesh), "--res", "4", "-o", s(&input)]);
        assert_eq!(o.status.code(), Some(2), "{}: {}", input.display(), stderr(&o));
        assert!(stderr(&o).contains("refusing to overwrite"), "{}", stderr(&o));
        assert_eq!(fs::read(&input).unwrap(), before, "{} unchanged", input.display());
    }
}

/// `/dev/zero` as a material library or a texture is refused by its kind, before a byte is
/// read, naming its role; an unknown extension names the ones read.
#[cfg(unix)]
#[test]
fn devices_in_any_role_and_unknown_formats_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nusemtl m\nf 1 2 3\n";
    std::os::unix::fs::symlink("/dev/zero", dir.path().join("zero.mtl")).unwrap();
    fs::write(dir.path().join("a.obj"), format!("mtllib zero.mtl\n{quad}")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.path().join("zero.png")).unwrap();
    fs::write(dir.path().join("b.mtl"), "newmtl m\nmap_Kd zero.png\n").unwrap();
    fs::write(dir.path().join("b.obj"), format!("mtllib b.mtl\n{quad}")).unwrap();
    fs::write(dir.path().join("c.stl"), "solid x\n").unwrap();
    let out = dir.path().join("o.nxg");
    for (mesh, needle) in [
        ("a.obj", "material library"),
        ("b.obj", "texture of material 'm'"),
        ("c.stl", "expected one of .obj, .gltf, .glb, .ply"),
    ] {
        let path = dir.path().join(mesh);
        let start = std::time::Instant::now();
        let o = run(&["voxelize", s(&path), "--res", "4", "-o", s(&out)]);
        assert_eq!(o.status.code(), Some(2), "{mesh}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{mesh}: {}", stderr(&o));
        if mesh != "c.stl" {
            assert!(stderr(&o).contains("is a character device"), "{mesh}: {}", stderr(&o));
        }
        assert!(start.elapsed().as_secs() < 10, "{mesh}: refused without reading");
    }
    assert!(!out.exists());
}

#[test]
fn commands_that_take_a_mesh_state_the_input_bounds() {
    for command in ["voxelize", "fit", "render"] {
        let o = run(&[command, "--help"]);
        let help = stdout(&o).split_whitespace().collect::<Vec<_>>().join(" ");
        for bound in
            ["mesh files 4 GiB", "material libraries 64 MiB", "2^28 pixels", "glTF buffers 4 GiB"]
        {
            assert!(help.contains(bound), "{command} --help lacks {bound:?}:\n{help}");
        }
        assert!(help.contains(".gltf") && help.contains(".ply"), "{command}:\n{help}");
    }
}
