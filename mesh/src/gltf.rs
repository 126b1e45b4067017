//! glTF 2.0 (`.gltf` with embedded or external buffers, `.glb`): every triangle primitive of
//! the default scene, placed by its node transforms, coloured by `baseColorFactor` times
//! `baseColorTexture`.
//!
//! The `gltf` crate parses and validates the document; its buffers and images are read here,
//! through `input_file` for external files, so that no path a document names is read unchecked.
//! glTF's texture coordinates already run down from the image's top row.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use glam::{Mat4, Vec3};
use gltf::mesh::Mode;

use super::{limits, read_input, Mesh, Note, Shading, Texture};
use crate::error::{Error, Result};

/// `%XX` escapes of a relative URI decoded (glTF URIs are RFC 3986 references).
fn percent_decoded(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while let Some(&b) = bytes.get(i) {
        let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
        match (b, hex.and_then(|h| u8::from_str_radix(h, 16).ok())) {
            (b'%', Some(v)) => {
                out.push(v);
                i += 3;
            }
            _ => {
                out.push(b);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The bytes a URI refers to: a `data:` URI decoded, any other read as a file beside the
/// document under `limit`.
fn uri_bytes(uri: &str, dir: &Path, limit: u64, role: &str, what: &str) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, payload) = rest.split_once(";base64,").ok_or_else(|| {
            Error::Input(format!("{what}: {role}: a data URI that is not base64"))
        })?;
        return base64::engine::general_purpose::STANDARD
            .decode(payload)
            .map_err(|e| Error::Input(format!("{what}: {role}: bad base64 ({e})")));
    }
    if uri.contains("://") {
        return Err(Error::Input(format!(
            "{what}: {role} {uri:?} is not a file beside the document"
        )));
    }
    read_input(&dir.join(percent_decoded(uri)), limit, role)
}

/// The glTF document and its buffers' bytes.
struct Document {
    document: gltf::Document,
    buffers: Vec<Vec<u8>>,
}

fn read_document(path: &Path) -> Result<Document> {
    let what = format!("mesh {}", path.display());
    let bytes = read_input(path, limits::MESH_BYTES, "mesh")?;
    let gltf = gltf::Gltf::from_slice(&bytes)
        .map_err(|e| Error::Input(format!("{what}: not a readable glTF 2.0 file ({e})")))?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut blob = gltf.blob;
    let mut buffers = Vec::new();
    for buffer in gltf.document.buffers() {
        let role = format!("glTF buffer {}", buffer.index());
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => blob.take().ok_or_else(|| {
                Error::Input(format!("{what}: {role} refers to a missing GLB chunk"))
            })?,
            gltf::buffer::Source::Uri(uri) => {
                uri_bytes(uri, dir, limits::GLTF_BUFFER_BYTES, &role, &what)?
            }
        };
        if data.len() < buffer.length() {
            return Err(Error::Input(format!(
                "{what}: {role} has {} bytes, fewer than the {} it declares",
                data.len(),
                buffer.length()
            )));
        }
        buffers.push(data);
    }
    Ok(Document { document: gltf.document, buffers })
}

/// The texture image's encoded bytes.
fn image_bytes(doc: &Document, image: &gltf::Image, dir: &Path, what: &str) -> Result<Vec<u8>> {
    let role = format!("glTF image {}", image.index());
    match image.source() {
        gltf::image::Source::View { view, .. } => {
            let start = view.offset();
            doc.buffers
                .get(view.buffer().index())
                .and_then(|b| b.get(start..start.saturating_add(view.length())))
                .map(<[u8]>::to_vec)
                .ok_or_else(|| Error::Input(format!("{what}: {role} lies outside its buffer")))
        }
        gltf::image::Source::Uri { uri, .. } => {
            uri_bytes(uri, dir, limits::TEXTURE_BYTES, &role, what)
        }
    }
}

/// What a material gives each triangle: its factor, and its texture with the set of texture
/// coordinates it reads.
struct Material {
    factor: [f32; 3],
    texture: Option<(u32, u32)>,
}

/// Everything the diffuse model drops from a material, as notes.
fn dropped_by_diffuse(material: &gltf::Material, notes: &mut Vec<String>) {
    let name = material
        .name()
        .map_or_else(|| format!("#{}", material.index().unwrap_or(0)), str::to_string);
    let pbr = material.pbr_metallic_roughness();
    if pbr.metallic_factor() > 0.0 {
        notes.push(format!(
            "material '{name}': metallic factor {} is dropped by the diffuse model",
            pbr.metallic_factor()
        ));
    }
    if material.emissive_factor() != [0.0; 3] || material.emissive_texture().is_some() {
        notes.push(format!("material '{name}': emission is dropped by the diffuse model"));
    }
    if material.alpha_mode() != gltf::material::AlphaMode::Opaque {
        notes.push(format!(
            "material '{name}': alpha mode {:?} is read as opaque by the diffuse model",
            material.alpha_mode()
        ));
    }
}

/// Each material's colour (by index; the default material last), loading each image once.
fn materials(
    doc: &Document,
    dir: &Path,
    what: &str,
    mesh: &mut Mesh,
    notes: &mut Vec<String>,
) -> Result<Vec<Material>> {
    let mut loaded: HashMap<usize, u32> = HashMap::new();
    let mut out = Vec::new();
    for material in doc.document.materials() {
        dropped_by_diffuse(&material, notes);
        let pbr = material.pbr_metallic_roughness();
        let [r, g, b, _] = pbr.base_color_factor();
        let factor = [r, g, b].map(|c| if c.is_finite() { c.clamp(0.0, 1.0) } else { 0.0 });
        let texture = match pbr.base_color_texture() {
            None => None,
            Some(info) => {
                let image = info.texture().source();
                let sampler = info.texture().sampler();
                if sampler.wrap_s() != gltf::texture::WrappingMode::Repeat
                    || sampler.wrap_t() != gltf::texture::WrappingMode::Repeat
                {
                    notes.push(format!(
                        "texture {}: wrap modes other than repeat are sampled as repeat",
                        info.texture().index()
                    ));
                }
                let t = match loaded.get(&image.index()) {
                    Some(&t) => t,
                    None => {
                        let bytes = image_bytes(doc, &image, dir, what)?;
                        let role = format!("{what}: glTF image {}", image.index());
                        mesh.textures.push(Texture::decode(&bytes, &role, limits::TEXTURE_PIXELS)?);
                        let t = (mesh.textures.len() - 1) as u32;
                        loaded.insert(image.index(), t);
                        t
                    }
                };
                Some((t, info.tex_coord()))
            }
        };
        out.push(Material { factor, texture });
    }
    out.push(Material { factor: [1.0; 3], texture: None });
    Ok(out)
}

/// Appends one primitive's triangles under `transform`: how many were dropped for zero area.
fn add_primitive(
    doc: &Document,
    primitive: &gltf::Primitive,
    transform: Mat4,
    materials: &[Material],
    mesh: &mut Mesh,
) -> Result<usize> {
    let reader = primitive.reader(|b| doc.buffers.get(b.index()).map(Vec::as_slice));
    let Some(positions) = reader.read_positions() else { return Ok(0) };
    let positions: Vec<[f32; 3]> =
        positions.map(|p| transform.transform_point3(Vec3::from_array(p)).to_array()).collect();
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..positions.len() as u32).collect(),
    };
    let material = primitive
        .material()
        .index()
        .and_then(|i| materials.get(i))
        .or(materials.last())
        .ok_or_else(|| Error::Internal("glTF: no default material".into()))?;
    let st: Option<Vec<[f32; 2]>> = material
        .texture
        .and_then(|(_, set)| reader.read_tex_coords(set))
        .map(|t| t.into_f32().collect());
    let (texture, mean) = match material.texture {
        Some((t, _)) => (Some(t), mesh.textures.get(t as usize).map_or([1.0; 3], Texture::mean)),
        None => (None, [1.0; 3]),
    };
    let colour: [f32; 3] = core::array::from_fn(|i| material.factor[i] * mean[i]);
    let mut dropped = 0;
    for tri in indices.chunks_exact(3) {
        let corner = |k: usize| tri.get(k).and_then(|&i| positions.get(i as usize)).copied();
        let (Some(a), Some(b), Some(c)) = (corner(0), corner(1), corner(2)) else {
            return Err(Error::Input("glTF: an index refers to a missing vertex".into()));
        };
        if ![a, b, c].iter().flatten().all(|v| v.is_finite()) {
            return Err(Error::Input("glTF: a vertex position is not finite".into()));
        }
        let uv = |k: usize| tri.get(k).and_then(|&i| st.as_ref()?.get(i as usize)).copied();
        let shading = match (texture, uv(0), uv(1), uv(2)) {
            (Some(texture), Some(u0), Some(u1), Some(u2)) => {
                Shading::Textured { texture, st: [u0, u1, u2], factor: material.factor }
            }
            _ => super::Shading::Constant,
        };
        if !mesh.push([a, b, c], colour, shading) {
            dropped += 1;
        }
    }
    Ok(dropped)
}

/// Reads a glTF 2.0 file (the default scene, or the first if none is named default).
pub(super) fn load(path: &Path) -> Result<(Mesh, Vec<Note>)> {
    let what = format!("mesh {}", path.display());
    let doc = read_document(path)?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut notes = Vec::new();
    let mut mesh = Mesh::default();
    let materials = materials(&doc, dir, &what, &mut mesh, &mut notes)?;
    let scene = doc
        .document
        .default_scene()
        .or_else(|| doc.document.scenes().next())
        .ok_or_else(|| Error::Input(format!("{what}: has no scene")))?;
    let mut stack: Vec<(gltf::Node, Mat4)> = scene.nodes().map(|n| (n, Mat4::IDENTITY)).collect();
    let (mut dropped, mut other_modes, mut visited) = (0usize, 0usize, 0usize);
    let node_count = doc.document.nodes().count();
    while let Some((node, parent)) = stack.pop() {
        visited += 1;
        if visited > node_count {
            return Err(Error::Input(format!(
                "{what}: its node hierarchy is not a tree (a node is reached twice)"
            )));
        }
        let transform = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(m) = node.mesh() {
            for primitive in m.primitives() {
                if primitive.mode() == Mode::Triangles {
                    dropped += add_primitive(&doc, &primitive, transform, &materials, &mut mesh)?;
                } else {
                    other_modes += 1;
                }
            }
        }
        stack.extend(node.children().map(|c| (c, transform)));
    }
    if other_modes > 0 {
        notes.push(format!("{other_modes} primitive(s) of points, lines or strips skipped"));
    }
    if dropped > 0 {
        notes.push(format!("{dropped} triangle(s) of zero area dropped"));
    }
    Ok((
        mesh,
        notes.into_iter().map(|message| Note { file: path.to_path_buf(), message }).collect(),
    ))
}

/// The external buffers and images a glTF file names, each with its role.
pub(super) fn companion_files(path: &Path) -> Vec<(String, PathBuf)> {
    let Ok(bytes) = read_input(path, limits::MESH_BYTES, "mesh") else { return Vec::new() };
    let Ok(gltf) = gltf::Gltf::from_slice_without_validation(&bytes) else { return Vec::new() };
    let dir = path.parent().unwrap_or(Path::new(""));
    let external = |uri: &str| !uri.starts_with("data:") && !uri.contains("://");
    let mut out = Vec::new();
    for buffer in gltf.document.buffers() {
        if let gltf::buffer::Source::Uri(uri) = buffer.source() {
            if external(uri) {
                out.push(("a glTF buffer of the mesh".to_string(), dir.join(percent_decoded(uri))));
            }
        }
    }
    for image in gltf.document.images() {
        if let gltf::image::Source::Uri { uri, .. } = image.source() {
            if external(uri) {
                out.push(("a glTF image of the mesh".to_string(), dir.join(percent_decoded(uri))));
            }
        }
    }
    out
}
