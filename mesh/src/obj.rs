//! Wavefront OBJ with its MTL material libraries and their `map_Kd` textures.
//!
//! `tobj` parses; this module reads every file through `input_file`, checks what `tobj` passes
//! over in silence (unknown lines, undefined materials, invalid `Kd`), and names each MTL
//! statement the diffuse model does not use, once per statement and file.

use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::{limits, read_input, Mesh, Note, Shading, Texture, DEFAULT_COLOUR};
use crate::error::{Error, Result};

/// OBJ keywords the loader reads or may ignore without loss (normals, groups and smoothing do
/// not change a diffuse triangle soup).
const KNOWN_KEYWORDS: [&str; 11] =
    ["v", "vt", "vn", "f", "o", "g", "s", "mtllib", "usemtl", "l", "p"];

/// MTL statements the diffuse model reads: the material's name, its colour and its texture.
const USED_MTL_STATEMENTS: [&str; 3] = ["newmtl", "Kd", "map_Kd"];

/// What a pass over the OBJ text finds that `tobj` passes over in silence.
#[derive(Default)]
struct TextScan {
    /// Lines with a keyword the loader does not know: count, first line number and text.
    unknown: (usize, Option<(usize, String)>),
    /// Materials named by `usemtl`, in order of first use.
    used_materials: Vec<String>,
    /// The libraries `mtllib` lines name, in order.
    libraries: Vec<String>,
}

fn scan(text: &str) -> TextScan {
    let mut out = TextScan::default();
    for (number, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let Some(keyword) = words.next() else { continue };
        if keyword.starts_with('#') {
            continue;
        }
        match keyword {
            "usemtl" => {
                let name = words.collect::<Vec<_>>().join(" ");
                if !out.used_materials.contains(&name) {
                    out.used_materials.push(name);
                }
            }
            "mtllib" => out.libraries.extend(words.map(str::to_string)),
            k if KNOWN_KEYWORDS.contains(&k) => {}
            _ => {
                out.unknown.0 += 1;
                if out.unknown.1.is_none() {
                    out.unknown.1 = Some((number + 1, line.trim().chars().take(80).collect()));
                }
            }
        }
    }
    out
}

/// Whether a statement the diffuse model does not read says what it assumes anyway: the
/// colour-only and diffuse illumination models (`illum 0`, `illum 1`) and full opacity (`d 1`,
/// `Tr 0`), as this project's own scene writer emits them.
fn agrees_with_diffuse(keyword: &str, value: &str) -> bool {
    let number = value.trim().parse::<f64>().ok();
    match keyword {
        "illum" => matches!(value.trim(), "0" | "1"),
        "d" => number == Some(1.0),
        "Tr" => number == Some(0.0),
        _ => false,
    }
}

/// The MTL statements the diffuse model does not use, each with the number of materials that
/// have it, in order of first appearance.
fn unused_statements(mtl: &str) -> Vec<(String, usize)> {
    let mut out: Vec<(String, usize)> = Vec::new();
    let mut in_material: Vec<String> = Vec::new();
    for line in mtl.lines() {
        let line = line.trim();
        let Some(keyword) = line.split_whitespace().next() else { continue };
        if keyword.starts_with('#') || agrees_with_diffuse(keyword, &line[keyword.len()..]) {
            continue;
        }
        if keyword == "newmtl" {
            in_material.clear();
        }
        if USED_MTL_STATEMENTS.contains(&keyword) || in_material.iter().any(|k| k == keyword) {
            continue;
        }
        in_material.push(keyword.to_string());
        match out.iter_mut().find(|(k, _)| k == keyword) {
            Some((_, count)) => *count += 1,
            None => out.push((keyword.to_string(), 1)),
        }
    }
    out
}

/// A material's `Kd` as the renderer uses it, and what was changed: non-finite components read
/// as 0, the rest clamped to `[0, 1]` (a diffuse surface reflects at most what it receives).
fn diffuse(name: &str, kd: [f32; 3], notes: &mut Vec<String>) -> [f32; 3] {
    let used = kd.map(|c| if c.is_finite() { c.clamp(0.0, 1.0) } else { 0.0 });
    if kd.iter().any(|c| !c.is_finite()) {
        notes.push(format!("material {name:?}: Kd {kd:?} is not finite; read as {used:?}"));
    } else if used != kd {
        notes.push(format!("material {name:?}: Kd {kd:?} is outside [0, 1]; clamped to {used:?}"));
    }
    used
}

/// One corner's texture-coordinate index as an absolute 1-based index into the `vt` lines seen
/// so far, if it refers to one.
fn absolute_vt(corner: &str, seen: usize) -> Option<usize> {
    let index: i64 = corner.split('/').nth(1)?.parse().ok()?;
    let absolute = if index < 0 { seen as i64 + 1 + index } else { index };
    (1..=seen as i64).contains(&absolute).then_some(absolute as usize)
}

/// The OBJ text `tobj` is given: positions, texture coordinates, faces, groups and materials.
/// Normals are dropped with their face indices, and texture-coordinate indices are made
/// absolute and checked here (a face with one that refers to no `vt` keeps none): `tobj`
/// panics on a face whose relative normal index points before the first normal (`fuzz/`'s
/// obj_mesh target found it), and what is not given to it cannot fail.
fn geometry_and_uvs(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut vt_seen = 0usize;
    for line in text.lines() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("vn" | "vp") => {}
            Some("vt") => {
                vt_seen += 1;
                out.push_str(line);
            }
            Some("f") => {
                let corners: Vec<&str> = words.collect();
                let vts: Option<Vec<usize>> =
                    corners.iter().map(|c| absolute_vt(c, vt_seen)).collect();
                out.push('f');
                for (i, corner) in corners.iter().enumerate() {
                    out.push(' ');
                    out.push_str(corner.split('/').next().unwrap_or(corner));
                    if let Some(vt) = vts.as_ref().and_then(|v| v.get(i)) {
                        out.push_str(&format!("/{vt}"));
                    }
                }
            }
            _ => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

/// The path a `map_Kd` statement names, relative to its library's folder: options (`-s 1 1 1`,
/// `-bm 0.5`) are dropped with a note, Windows separators read as `/`.
fn texture_path(value: &str, library_dir: &Path, notes: &mut Vec<String>, name: &str) -> PathBuf {
    let value = value.trim();
    let file = if value.starts_with('-') {
        notes.push(format!(
            "material {name:?}: map_Kd options in {value:?} are not used; the last word is the image"
        ));
        value.split_whitespace().last().unwrap_or(value)
    } else {
        value
    };
    library_dir.join(file.replace('\\', "/"))
}

/// A material library as the OBJ names it: its path and text, or why it gave no materials.
struct Library {
    path: PathBuf,
    text: std::result::Result<String, String>,
}

/// The materials' shading, by material index: constant `Kd`, or a texture (whose mean stands in
/// for a triangle's colour where no point is known).
enum MaterialColour {
    Constant([f32; 3]),
    Textured { texture: u32, mean: [f32; 3] },
}

/// Each material's colour, loading each texture once.
fn material_colours(
    materials: &[tobj::Material],
    library_of: &[PathBuf],
    mesh: &mut Mesh,
    notes: &mut Vec<String>,
) -> Result<Vec<MaterialColour>> {
    let mut loaded: HashMap<PathBuf, u32> = HashMap::new();
    let mut out = Vec::with_capacity(materials.len());
    for (m, library) in materials.iter().zip(library_of) {
        let Some(map) = &m.diffuse_texture else {
            let kd = m.diffuse.map_or(DEFAULT_COLOUR, |kd| diffuse(&m.name, kd, notes));
            out.push(MaterialColour::Constant(kd));
            continue;
        };
        if let Some(kd) = m.diffuse.filter(|kd| *kd != [1.0; 3]) {
            notes.push(format!(
                "material {:?}: Kd {kd:?} is not applied: its map_Kd is the diffuse colour (as Blender reads it back)",
                m.name
            ));
        }
        let dir = library.parent().unwrap_or(Path::new(""));
        let path = texture_path(map, dir, notes, &m.name);
        let texture = match loaded.get(&path) {
            Some(&t) => t,
            None => {
                let role = format!("texture of material '{}'", m.name);
                mesh.textures.push(Texture::load(&path, &role)?);
                let t = (mesh.textures.len() - 1) as u32;
                loaded.insert(path, t);
                t
            }
        };
        let mean = mesh.textures.get(texture as usize).map_or(DEFAULT_COLOUR, Texture::mean);
        out.push(MaterialColour::Textured { texture, mean });
    }
    Ok(out)
}

/// What `tobj` reads from an OBJ and its libraries: the models, the materials, the library
/// each material comes from, and each library named.
struct Parsed {
    models: Vec<tobj::Model>,
    materials: Vec<tobj::Material>,
    library_of: Vec<PathBuf>,
    libraries: Vec<Library>,
}

/// The models, materials, each material's library and the libraries of an OBJ text. Each
/// material library is read through `input_file`: a missing or unparsable one is a note, one
/// that is not a readable file (a device, over the bound) an error.
fn parse(path: &Path, text: &str) -> Result<Parsed> {
    let options =
        tobj::LoadOptions { triangulate: true, single_index: false, ..Default::default() };
    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let libraries = RefCell::new(Vec::new());
    let library_of = RefCell::new(Vec::new());
    let fatal = RefCell::new(None);
    let geometry = geometry_and_uvs(text);
    let (models, materials) = tobj::load_obj_buf(&mut geometry.as_bytes(), &options, |name| {
        let path = dir.join(name);
        if !path.exists() {
            let text = Err(format!("material library {}: no such file", path.display()));
            libraries.borrow_mut().push(Library { path, text });
            return Err(tobj::LoadError::OpenFileFailed);
        }
        let bytes = match read_input(&path, limits::MATERIAL_LIBRARY_BYTES, "material library") {
            Ok(bytes) => bytes,
            Err(e) => {
                fatal.borrow_mut().get_or_insert(e);
                return Err(tobj::LoadError::OpenFileFailed);
            }
        };
        let mtl = String::from_utf8_lossy(&bytes).into_owned();
        let parsed = tobj::load_mtl_buf(&mut mtl.as_bytes());
        let text = match &parsed {
            Ok((m, _)) => {
                library_of.borrow_mut().extend(std::iter::repeat_n(path.clone(), m.len()));
                Ok(mtl)
            }
            Err(e) => Err(format!("material library {}: {e}", path.display())),
        };
        libraries.borrow_mut().push(Library { path, text });
        parsed
    })
    .map_err(|e| Error::Input(format!("mesh {}: not a readable OBJ file ({e})", path.display())))?;
    if let Some(e) = fatal.into_inner() {
        return Err(e);
    }
    let materials = materials.unwrap_or_default();
    let mut library_of = library_of.into_inner();
    library_of.resize(materials.len(), dir.clone());
    Ok(Parsed { models, materials, library_of, libraries: libraries.into_inner() })
}

/// Reads an OBJ file: polygons are triangulated, zero-area triangles dropped, `map_Kd` textures
/// sampled with the OBJ's texture coordinates (`v` up from the image's bottom row, the OBJ
/// convention). Notes: lines the loader does not know (counted, the first shown), a material
/// library that does not load, materials used but not defined (their faces take
/// [`DEFAULT_COLOUR`]), `Kd` values changed to be valid, MTL statements the diffuse model does
/// not use, and dropped triangles.
pub(super) fn load(path: &Path) -> Result<(Mesh, Vec<Note>)> {
    let bytes = read_input(path, limits::MESH_BYTES, "mesh")?;
    let text = String::from_utf8_lossy(&bytes);
    let scanned = scan(&text);
    let mut notes = Vec::new();
    let mut library_notes = Vec::new();
    if let (count @ 1.., Some((line, first))) = &scanned.unknown {
        notes.push(format!(
            "{count} line(s) not understood and skipped; the first, line {line}: {first:?}"
        ));
    }
    let Parsed { models, materials, library_of, libraries } = parse(path, &text)?;
    for library in &libraries {
        match &library.text {
            Ok(mtl) => {
                for (statement, count) in unused_statements(mtl) {
                    library_notes.push(Note {
                        file: library.path.clone(),
                        message: format!(
                            "'{statement}' ({count} material{}) is not used by the diffuse model",
                            if count == 1 { "" } else { "s" }
                        ),
                    });
                }
            }
            Err(e) => notes.push(format!("materials not loaded ({e}); every face is grey")),
        }
    }
    if !materials.is_empty() {
        let unknown: Vec<&String> = scanned
            .used_materials
            .iter()
            .filter(|name| !materials.iter().any(|m| &m.name == *name))
            .collect();
        if !unknown.is_empty() {
            notes.push(format!(
                "material(s) {unknown:?} used but not defined in the material library; their faces are grey"
            ));
        }
    }
    let mut mesh = Mesh::default();
    let colours = material_colours(&materials, &library_of, &mut mesh, &mut notes)?;
    let mut dropped = 0usize;
    let mut without_uvs = 0usize;
    for model in &models {
        let (d, w) = add_model(path, model, &colours, &mut mesh)?;
        dropped += d;
        without_uvs += w;
    }
    if without_uvs > 0 {
        notes.push(format!(
            "{without_uvs} textured triangle(s) without valid texture coordinates take their texture's mean colour"
        ));
    }
    if dropped > 0 {
        notes.push(format!("{dropped} triangle(s) of zero area dropped"));
    }
    let mut all: Vec<Note> =
        notes.into_iter().map(|message| Note { file: path.to_path_buf(), message }).collect();
    all.extend(library_notes);
    Ok((mesh, all))
}

/// Appends one `tobj` model's triangles: the numbers of zero-area triangles dropped and of
/// textured triangles without texture coordinates.
fn add_model(
    path: &Path,
    model: &tobj::Model,
    colours: &[MaterialColour],
    mesh: &mut Mesh,
) -> Result<(usize, usize)> {
    let m = &model.mesh;
    let material = m.material_id.and_then(|id| colours.get(id));
    let has_uvs = m.texcoord_indices.len() == m.indices.len();
    let (mut dropped, mut without_uvs) = (0, 0);
    for (t, tri) in m.indices.chunks_exact(3).enumerate() {
        let mut corners = [[0.0f32; 3]; 3];
        for (corner, &index) in corners.iter_mut().zip(tri) {
            let base = index as usize * 3;
            let p = m.positions.get(base..base + 3).ok_or_else(|| {
                Error::Input(format!(
                    "mesh {}: face refers to missing vertex {index}",
                    path.display()
                ))
            })?;
            *corner = [p[0], p[1], p[2]];
            if !corner.iter().all(|c| c.is_finite()) {
                return Err(Error::Input(format!(
                    "mesh {}: object '{}', vertex {index} (counted from 0 in the object): coordinates {corner:?} are not finite",
                    path.display(),
                    model.name
                )));
            }
        }
        let (colour, shading) = match material {
            None => (DEFAULT_COLOUR, Shading::Constant),
            Some(MaterialColour::Constant(kd)) => (*kd, Shading::Constant),
            Some(MaterialColour::Textured { texture, mean }) => {
                match has_uvs.then(|| corner_st(m, t)).flatten() {
                    Some(st) => {
                        (*mean, Shading::Textured { texture: *texture, st, factor: [1.0; 3] })
                    }
                    None => {
                        without_uvs += 1;
                        (*mean, Shading::Constant)
                    }
                }
            }
        };
        if !mesh.push(corners, colour, shading) {
            dropped += 1;
        }
    }
    Ok((dropped, without_uvs))
}

/// The image coordinates of triangle `t`'s corners: OBJ's `v` runs up from the image's bottom
/// row, so `t = 1 - v`. `None` if an index is out of range or a coordinate is not finite.
fn corner_st(m: &tobj::Mesh, t: usize) -> Option<[[f32; 2]; 3]> {
    let mut st = [[0.0f32; 2]; 3];
    for (k, out) in st.iter_mut().enumerate() {
        let index = *m.texcoord_indices.get(3 * t + k)? as usize;
        let uv = m.texcoords.get(2 * index..2 * index + 2)?;
        *out = [uv[0], 1.0 - uv[1]];
        if !out.iter().all(|c| c.is_finite()) {
            return None;
        }
    }
    Some(st)
}

/// The material libraries an OBJ names and the textures they name, each with its role.
pub(super) fn companion_files(obj: &Path) -> Vec<(String, PathBuf)> {
    let Ok(bytes) = read_input(obj, limits::MESH_BYTES, "mesh") else { return Vec::new() };
    let dir = obj.parent().unwrap_or(Path::new(""));
    let mut out = Vec::new();
    for name in scan(&String::from_utf8_lossy(&bytes)).libraries {
        let library = dir.join(name);
        let Ok(mtl) = read_input(&library, limits::MATERIAL_LIBRARY_BYTES, "material library")
        else {
            continue;
        };
        out.push(("the mesh's material library".to_string(), library.clone()));
        let mtl = String::from_utf8_lossy(&mtl);
        let Ok((materials, _)) = tobj::load_mtl_buf(&mut mtl.as_bytes()) else { continue };
        let library_dir = library.parent().unwrap_or(Path::new(""));
        for m in &materials {
            if let Some(map) = &m.diffuse_texture {
                let path = texture_path(map, library_dir, &mut Vec::new(), &m.name);
                out.push((format!("the texture of material '{}'", m.name), path));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DEFAULT_COLOUR;

    #[test]
    fn loads_obj_with_and_without_materials_and_rejects_bad_files() -> crate::error::TestResult {
        let dir = tempfile::tempdir()?;
        let obj = dir.path().join("a.obj");
        std::fs::write(dir.path().join("a.mtl"), "newmtl red\nKd 1 0 0\n")?;
        std::fs::write(
            &obj,
            "mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\nf 1 2 3 4\n",
        )?;
        let mesh = Mesh::load(&obj)?;
        assert_eq!(mesh.triangles.len(), 2, "quad triangulated");
        assert_eq!(mesh.colours, vec![[1.0, 0.0, 0.0]; 2]);
        assert_eq!(mesh.bounds(), ([0.0; 3], [1.0, 1.0, 0.0]));
        let plain = dir.path().join("b.obj");
        std::fs::write(&plain, "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")?;
        assert_eq!(Mesh::load(&plain)?.colours, vec![DEFAULT_COLOUR]);
        let empty = dir.path().join("c.obj");
        std::fs::write(&empty, "v 0 0 0\n")?;
        let err = format!("{:#}", Mesh::load(&empty).err().ok_or_else(|| "accepted".to_string())?);
        assert!(err.contains("no triangles"), "{err}");
        let missing = format!(
            "{:#}",
            Mesh::load(&dir.path().join("none.obj")).err().ok_or_else(|| "accepted".to_string())?
        );
        assert!(missing.contains("no such file"), "{missing}");
        Ok(())
    }

    /// One entry per statement, counting the materials that have it; `illum 1` and `d 1` say
    /// what the diffuse model assumes and are not counted, `illum 2` and `d 0.5` are.
    #[test]
    fn unused_mtl_statements_are_counted_once_per_material() {
        let mtl = "newmtl a\nKd 1 0 0\nKs 1 1 1\nKs 1 1 1\nillum 1\nd 1\n\
                   newmtl b\nKs 0 0 0\nillum 2\nd 0.5\nmap_Kd x.png\nmap_Bump n.png\n";
        let want = [("Ks", 2), ("illum", 1), ("d", 1), ("map_Bump", 1)]
            .map(|(k, n)| (k.to_string(), n))
            .to_vec();
        assert_eq!(unused_statements(mtl), want);
    }

    #[test]
    fn problems_tobj_passes_over_are_named() -> crate::error::TestResult {
        let dir = tempfile::tempdir()?;
        let quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
        let notes = |name: &str, obj: &str| -> Result<(Mesh, Vec<String>)> {
            let path = dir.path().join(name);
            std::fs::write(&path, obj).map_err(|e| Error::Input(e.to_string()))?;
            let (mesh, notes) = Mesh::load_with_notes(&path)?;
            Ok((mesh, notes.into_iter().map(|n| n.message).collect()))
        };
        // A clean file: no notes.
        std::fs::write(dir.path().join("ok.mtl"), "newmtl red\nKd 1 0 0\n")?;
        let (_, clean) = notes("ok.obj", &format!("mtllib ok.mtl\n{quad}usemtl red\nf 1 2 3 4\n"))?;
        assert!(clean.is_empty(), "{clean:?}");
        // Garbage lines: counted, the first shown with its line number.
        let (mesh, n) = notes("junk.obj", &format!("{quad}hello world\nf 1 2 3\nxyz 1\n"))?;
        assert_eq!(mesh.triangles.len(), 1);
        assert_eq!(n.len(), 1, "{n:?}");
        assert!(n[0].starts_with("2 line(s)") && n[0].contains("line 5: \"hello world\""), "{n:?}");
        // A missing library.
        let (mesh, n) =
            notes("nomtl.obj", &format!("mtllib none.mtl\n{quad}usemtl red\nf 1 2 3\n"))?;
        assert_eq!(mesh.colours, vec![DEFAULT_COLOUR]);
        assert!(n.len() == 1 && n[0].starts_with("materials not loaded"), "{n:?}");
        // An unknown material; a non-finite and an out-of-range Kd.
        std::fs::write(
            dir.path().join("bad.mtl"),
            "newmtl a\nKd nan 0.5 0.5\nnewmtl b\nKd 2 0.5 -1\n",
        )?;
        let obj = format!(
            "mtllib bad.mtl\n{quad}usemtl a\nf 1 2 3\nusemtl b\nf 1 3 4\nusemtl c\nf 1 2 4\n"
        );
        let (mesh, n) = notes("bad.obj", &obj)?;
        assert_eq!(mesh.colours, vec![[0.0, 0.5, 0.5], [1.0, 0.5, 0.0], DEFAULT_COLOUR]);
        assert_eq!(n.len(), 3, "{n:?}");
        assert!(n.iter().any(|m| m.contains("[\"c\"] used but not defined")), "{n:?}");
        assert!(n.iter().any(|m| m.contains("\"a\": Kd [NaN, 0.5, 0.5] is not finite")), "{n:?}");
        assert!(
            n.iter().any(|m| m.contains("\"b\": Kd [2.0, 0.5, -1.0] is outside [0, 1]")),
            "{n:?}"
        );
        // Normals are not read and texture-coordinate indices are checked before the parser
        // sees them: a relative normal index before the first normal made it panic (a crash
        // the obj_mesh fuzz target found).
        let crash = format!("{quad}vn 5 0 1\nf 1//1 2//-3 3//1\nf 1/1/1 2/2 3/-9/-9\n");
        let (mesh, n) = notes("crash.obj", &crash)?;
        assert_eq!(mesh.triangles.len(), 2);
        assert!(n.is_empty(), "{n:?}");
        // Zero-area triangles: dropped and counted.
        let (mesh, n) = notes("flat.obj", &format!("{quad}f 1 2 3\nf 1 1 2\nf 1 2 2\n"))?;
        assert_eq!(mesh.triangles.len(), 1);
        assert_eq!(n, vec!["2 triangle(s) of zero area dropped".to_string()]);
        Ok(())
    }
}
