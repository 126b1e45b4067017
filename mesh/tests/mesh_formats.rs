//! Meshes written by tools nobody here wrote (fixtures/README.md names each and its licence),
//! read through [`Mesh::load_with_notes`]: a textured OBJ from trimesh, a textured glTF from the
//! Khronos sample models, and PLY files from plyfile. Expected values come from the files'
//! own contents as their writers describe them, never from the loaders.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};

use nonexp_mesh::texture::srgb_to_linear;
use nonexp_mesh::{Mesh, Shading};

fn fixture(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures").join(path)
}

fn close(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
}

/// trimesh's textured square: its 2x2 texture has red and green on the image's top row and
/// blue and white at the bottom, and texture coordinates equal to `(x, y)`; OBJ's `v` runs up,
/// so the texel centres at `uv = (0.25 | 0.75, 0.25 | 0.75)` show blue, white, red and green.
#[test]
fn a_trimesh_obj_is_textured_with_v_up() {
    let (mesh, notes) = Mesh::load_with_notes(&fixture("obj/quad.obj")).unwrap();
    assert_eq!(mesh.triangles.len(), 2);
    assert_eq!(mesh.textures.len(), 1);
    assert_eq!(mesh.textures[0].size(), (2, 2));
    for (x, y, want) in [
        (0.25, 0.25, [0.0, 0.0, 1.0]),
        (0.75, 0.25, [1.0, 1.0, 1.0]),
        (0.25, 0.75, [1.0, 0.0, 0.0]),
        (0.75, 0.75, [0.0, 1.0, 0.0]),
    ] {
        // The point lies in triangle 0 below the diagonal x = y, in triangle 1 above it.
        let tri = if x > y { 0 } else { 1 };
        let got = mesh.colour_at(tri, [x, y, 0.0]);
        assert!(close(got, want, 1e-6), "({x}, {y}): {got:?}, want {want:?}");
    }
    // Midway between the four texel centres, bilinear filtering gives their mean.
    let centre = mesh.colour_at(0, [0.5, 0.5, 0.0]);
    assert!(close(centre, [0.5, 0.5, 0.5], 1e-6), "{centre:?}");
    let messages: Vec<String> = notes.iter().map(ToString::to_string).collect();
    for statement in ["Ka", "Ks", "Ns"] {
        let want =
            format!("material.mtl: '{statement}' (1 material) is not used by the diffuse model");
        assert!(
            messages.iter().filter(|m| m.ends_with(&want)).count() == 1,
            "{statement}: {messages:?}"
        );
    }
    assert!(
        messages.iter().any(|m| m.contains("Kd [0.4, 0.4, 0.4] is not applied")),
        "{messages:?}"
    );
    assert_eq!(messages.len(), 4, "{messages:?}");
}

/// The Khronos BoxTextured cube: 6 faces of 2 triangles, the node's matrix (columns
/// `(1,0,0), (0,0,-1), (0,1,0)`) maps `(x, y, z)` to `(x, z, -y)`, and the first triangle's
/// corners are the buffer's first three positions `(-0.5,-0.5,0.5), (0.5,-0.5,0.5),
/// (-0.5,0.5,0.5)` with texture coordinates `(6,0), (5,0), (6,1)`.
#[test]
fn the_khronos_textured_box_reads_with_its_node_transform() {
    let (mesh, notes) = Mesh::load_with_notes(&fixture("gltf/BoxTextured.gltf")).unwrap();
    assert!(notes.is_empty(), "{notes:?}");
    assert_eq!(mesh.triangles.len(), 12);
    assert_eq!(mesh.bounds(), ([-0.5; 3], [0.5; 3]));
    let want = [[-0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [-0.5, 0.5, -0.5]];
    assert_eq!(mesh.triangles[0], want);
    let Shading::Textured { texture, st, factor } = &mesh.shading[0] else {
        panic!("{:?}", mesh.shading[0])
    };
    assert_eq!(*factor, [1.0; 3], "no baseColorFactor: 1");
    let want_st = [[6.0, 0.0], [5.0, 0.0], [6.0, 1.0]];
    for (a, b) in st.iter().flatten().zip(want_st.iter().flatten()) {
        assert!((a - b).abs() < 1e-6, "{st:?}");
    }
    assert_eq!(mesh.textures[*texture as usize].size(), (256, 256));
    assert!(mesh.shading.iter().all(|s| matches!(s, Shading::Textured { .. })));
}

/// The box's image decoded by the `png` crate on its own, through the sRGB curve: the loader's
/// texture agrees texel by texel (sampled at the texel centres).
#[test]
fn the_khronos_texture_decodes_to_linear_srgb() {
    let text = std::fs::read_to_string(fixture("gltf/BoxTextured.gltf")).unwrap();
    let start = text.find("data:image/png;base64,").unwrap() + "data:image/png;base64,".len();
    let end = start + text[start..].find('"').unwrap();
    use base64::Engine as _;
    let png_bytes = base64::engine::general_purpose::STANDARD.decode(&text[start..end]).unwrap();
    let mut decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut pixels).unwrap();
    assert_eq!((info.width, info.height, info.color_type), (256, 256, png::ColorType::Rgb));
    let mesh = Mesh::load(&fixture("gltf/BoxTextured.gltf")).unwrap();
    let texture = &mesh.textures[0];
    for (x, y) in [(0, 0), (37, 200), (128, 128), (255, 17), (90, 255)] {
        let p = &pixels[3 * (256 * y + x)..][..3];
        let want = [0, 1, 2].map(|c| srgb_to_linear(f32::from(p[c]) / 255.0));
        let got = texture.sample((x as f32 + 0.5) / 256.0, (y as f32 + 0.5) / 256.0);
        assert!(close(got, want, 1e-6), "texel ({x}, {y}): {got:?}, want {want:?}");
    }
}

/// plyfile's square, ASCII and binary: corners red, green, blue, white; the quad face fans into
/// triangles `(0,1,2)` and `(0,2,3)`, so the centre, on the diagonal from corner 0 to corner 2,
/// takes the mean of red and blue, and a triangle's mean colour is its corners' mean.
#[test]
fn plyfile_squares_in_ascii_and_binary_carry_vertex_colours() {
    let ascii = Mesh::load_with_notes(&fixture("ply/quad_ascii.ply")).unwrap();
    let binary = Mesh::load_with_notes(&fixture("ply/quad_binary.ply")).unwrap();
    assert_eq!(ascii, binary, "the same data in both encodings");
    let (mesh, notes) = ascii;
    assert!(notes.is_empty(), "{notes:?}");
    assert_eq!(mesh.triangles.len(), 2);
    assert_eq!(mesh.triangles[0], [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]);
    assert!(close(mesh.colour_at(0, [0.0, 0.0, 0.0]), [1.0, 0.0, 0.0], 1e-6));
    assert!(close(mesh.colour_at(0, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], 1e-6));
    assert!(close(mesh.colour_at(1, [0.0, 1.0, 0.0]), [1.0, 1.0, 1.0], 1e-6));
    assert!(close(mesh.colour_at(0, [0.5, 0.5, 0.0]), [0.5, 0.0, 0.5], 1e-6));
    assert!(close(mesh.colour(0), [1.0 / 3.0; 3], 1e-6), "{:?}", mesh.colour(0));
}
