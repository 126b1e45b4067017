//! Triangle scenes: loading any Wavefront OBJ and casting rays against it.
//!
//! The triangles are the ground truth the prefiltering pipeline fits a volume to: voxelization
//! asks which voxels they touch and which colour a ray sees, fitting asks whether a segment is
//! blocked. OBJ parsing is `tobj`'s and the BVH is `obvhs`'s (a compressed 8-wide BVH with SIMD
//! traversal); this module only adapts both to what the pipeline asks.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use glam::Vec3A;
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;

/// Diffuse colour of faces without a material (or whose `.mtl` is missing): the 0.5 grey of
/// Mitsuba 3's `diffuse` BSDF, so that a mesh renders alike in both.
pub const DEFAULT_COLOUR: [f32; 3] = [0.5, 0.5, 0.5];

/// A triangle soup with one diffuse colour per triangle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub triangles: Vec<[[f32; 3]; 3]>,
    /// Linear RGB diffuse reflectance (`Kd`) of each triangle.
    pub colours: Vec<[f32; 3]>,
}

/// The material libraries (`mtllib`) an OBJ file names that exist, resolved as the loader
/// resolves them (beside the OBJ): inputs too, so outputs must not overwrite them.
pub fn material_libraries(obj: &Path) -> Vec<PathBuf> {
    let Ok(text) = std::fs::read(obj) else { return Vec::new() };
    let dir = obj.parent().unwrap_or(Path::new(""));
    let mut out = Vec::new();
    for line in text.split(|&b| b == b'\n') {
        let line = String::from_utf8_lossy(line);
        let mut words = line.split_whitespace();
        if words.next() == Some("mtllib") {
            for name in words {
                let path = dir.join(name);
                if path.is_file() && !out.contains(&path) {
                    out.push(path);
                }
            }
        }
    }
    out
}

/// OBJ keywords the loader reads or may ignore without loss (texture coordinates, normals,
/// groups and smoothing do not change a diffuse triangle soup).
const KNOWN_KEYWORDS: [&str; 11] =
    ["v", "vt", "vn", "f", "o", "g", "s", "mtllib", "usemtl", "l", "p"];

/// What a pass over the OBJ text finds that `tobj` passes over in silence.
#[derive(Default)]
struct TextScan {
    /// Lines with a keyword the loader does not know: count, first line number and text.
    unknown: (usize, Option<(usize, String)>),
    /// Materials named by `usemtl`, in order of first use.
    used_materials: Vec<String>,
    /// Whether a `mtllib` line names a library.
    names_library: bool,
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
            "mtllib" => out.names_library |= words.next().is_some(),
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

/// The OBJ text `tobj` is given: positions, faces, groups and materials only. Normals and texture
/// coordinates, which a diffuse triangle soup does not use, are dropped with their face indices:
/// `tobj` panics on a face whose relative normal index points before the first normal
/// (`fuzz/`'s obj_mesh target found it), and what is not parsed cannot fail.
fn geometry_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("vn" | "vt" | "vp") => {}
            Some("f") => {
                out.push('f');
                for corner in words {
                    out.push(' ');
                    out.push_str(corner.split('/').next().unwrap_or(corner));
                }
            }
            _ => out.push_str(line),
        }
        out.push('\n');
    }
    out
}

/// Whether the triangle has zero area (its edges are parallel, or a corner repeats).
fn degenerate(t: &[[f32; 3]; 3]) -> bool {
    let e = |a: usize| [t[a][0] - t[0][0], t[a][1] - t[0][1], t[a][2] - t[0][2]];
    let (u, v) = (e(1), e(2));
    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    n == [0.0; 3]
}

impl Mesh {
    /// Reads an OBJ file as [`Mesh::load_with_notes`] does, printing each note as a warning on
    /// stderr (`warning: FILE: note`).
    pub fn load(path: &Path) -> Result<Mesh> {
        let (mesh, notes) = Mesh::load_with_notes(path)?;
        for note in notes {
            eprintln!("warning: {}: {note}", path.display());
        }
        Ok(mesh)
    }

    /// Reads an OBJ file: polygons are triangulated, zero-area triangles dropped. Returns the
    /// mesh and what a user should hear about: lines the loader does not know (counted, the
    /// first shown), a material library that does not load, materials used but not defined
    /// (their faces take [`DEFAULT_COLOUR`]), `Kd` values changed to be valid, and dropped
    /// triangles. Errors name the file and what is wrong.
    pub fn load_with_notes(path: &Path) -> Result<(Mesh, Vec<String>)> {
        if !path.is_file() {
            return Err(Error::Input(format!("mesh {}: no such file", path.display())));
        }
        let text = std::fs::read(path)
            .map_err(|e| Error::Input(format!("mesh {}: cannot be read ({e})", path.display())))?;
        let scanned = scan(&String::from_utf8_lossy(&text));
        let mut notes = Vec::new();
        if let (count @ 1.., Some((line, first))) = &scanned.unknown {
            notes.push(format!(
                "{count} line(s) not understood and skipped; the first, line {line}: {first:?}"
            ));
        }
        let options =
            tobj::LoadOptions { triangulate: true, single_index: false, ..Default::default() };
        let geometry = geometry_only(&String::from_utf8_lossy(&text));
        let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        let (models, materials) =
            tobj::load_obj_buf(&mut geometry.as_bytes(), &options, |library| {
                tobj::load_mtl(dir.join(library))
            })
            .map_err(|e| {
                Error::Input(format!("mesh {}: not a readable OBJ file ({e})", path.display()))
            })?;
        let materials = match materials {
            Ok(m) => m,
            Err(e) => {
                if scanned.names_library || !scanned.used_materials.is_empty() {
                    notes.push(format!("materials not loaded ({e}); every face is grey"));
                }
                Vec::new()
            }
        };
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
        let colours: Vec<[f32; 3]> = materials
            .iter()
            .map(|m| m.diffuse.map_or(DEFAULT_COLOUR, |kd| diffuse(&m.name, kd, &mut notes)))
            .collect();
        let mut mesh = Mesh::default();
        let mut dropped = 0usize;
        for model in &models {
            let m = &model.mesh;
            let colour =
                m.material_id.and_then(|id| colours.get(id).copied()).unwrap_or(DEFAULT_COLOUR);
            for tri in m.indices.chunks_exact(3) {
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
                if degenerate(&corners) {
                    dropped += 1;
                    continue;
                }
                mesh.triangles.push(corners);
                mesh.colours.push(colour);
            }
        }
        if dropped > 0 {
            notes.push(format!("{dropped} triangle(s) of zero area dropped"));
        }
        if mesh.triangles.is_empty() {
            return Err(Error::Input(format!("mesh {}: no triangles", path.display())));
        }
        Ok((mesh, notes))
    }

    /// The diffuse colour (`Kd`) of triangle `tri`, [`DEFAULT_COLOUR`] where it has none.
    #[must_use]
    pub fn colour(&self, tri: u32) -> [f32; 3] {
        self.colours.get(tri as usize).copied().unwrap_or(DEFAULT_COLOUR)
    }

    /// Axis-aligned bounds `(min, max)` of all vertices.
    pub fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in self.triangles.iter().flatten() {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        (lo, hi)
    }
}

/// Ray queries against a [`Mesh`] through a BVH. Shared by all threads (queries take `&self`).
pub struct RayCaster {
    bvh: CwBvh,
    triangles: Vec<Triangle>,
}

fn v3(p: [f32; 3]) -> Vec3A {
    Vec3A::from_array(p)
}

/// A ray direction with every `-0.0` made `+0.0`. The BVH picks a ray's octant from the sign
/// test `c < 0` but slabs from `1 / c`: for `-0.0` these disagree (`-inf` slabs in a positive
/// octant) and the ray misses every triangle, which is what a shadow ray towards a sun with an
/// exactly axis-aligned component (negated `+0.0`) would be.
fn without_negative_zeros(d: Vec3A) -> Vec3A {
    Vec3A::from_array(d.to_array().map(|c| if c == 0.0 { 0.0 } else { c }))
}

impl RayCaster {
    /// Builds the BVH ([`crate::bvh`]: `O(n log n)` even on degenerate meshes).
    pub fn new(mesh: &Mesh) -> Result<RayCaster> {
        RayCaster::with_progress(mesh, &|_| {})
    }

    /// [`RayCaster::new`], calling `progress` with the number of triangles just placed in the
    /// BVH (`mesh.triangles.len()` in all).
    pub fn with_progress(mesh: &Mesh, progress: &(dyn Fn(u64) + Sync)) -> Result<RayCaster> {
        if mesh.triangles.is_empty() {
            return Err(Error::Internal("cannot cast rays against an empty mesh".to_string()));
        }
        let triangles: Vec<Triangle> = mesh
            .triangles
            .iter()
            .map(|t| Triangle { v0: v3(t[0]), v1: v3(t[1]), v2: v3(t[2]) })
            .collect();
        let bvh = crate::bvh::build(&triangles, progress);
        Ok(RayCaster { bvh, triangles })
    }

    fn triangle(&self, bvh_index: usize) -> Option<&Triangle> {
        let id = *self.bvh.primitive_indices.get(bvh_index)?;
        self.triangles.get(id as usize)
    }

    /// True if some triangle crosses the segment from `p0` to `p1` (endpoints excluded up to
    /// float rounding). A zero-length or non-finite segment is never blocked.
    pub fn segment_blocked(&self, p0: [f32; 3], p1: [f32; 3]) -> bool {
        let d = without_negative_zeros(v3(p1) - v3(p0));
        let len = d.length();
        if !(len > 0.0 && len.is_finite() && p0.iter().all(|c| c.is_finite())) {
            return false;
        }
        let ray = Ray::new(v3(p0), d / len, 0.0, len);
        !self.bvh.ray_traverse_miss(ray, |r, id| {
            self.triangle(id).map_or(f32::INFINITY, |t| t.intersect(r))
        })
    }

    /// The nearest triangle along the ray `origin + t dir` (`dir` need not be unit length; `t`
    /// is in its units) for `t` in `[0, t_max)`: `(t, triangle index)`.
    pub fn first_hit(&self, origin: [f32; 3], dir: [f32; 3], t_max: f32) -> Option<(f32, u32)> {
        let d = without_negative_zeros(v3(dir));
        if !(d.length_squared() > 0.0
            && d.is_finite()
            && origin.iter().all(|c| c.is_finite())
            && t_max > 0.0)
        {
            return None;
        }
        let ray = Ray::new(v3(origin), d, 0.0, t_max);
        let mut hit = RayHit::none();
        if self.bvh.ray_traverse(ray, &mut hit, |r, id| {
            self.triangle(id).map_or(f32::INFINITY, |t| t.intersect(r))
        }) {
            let id = *self.bvh.primitive_indices.get(hit.primitive_id as usize)?;
            Some((hit.t, id))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(z: f32) -> Mesh {
        Mesh {
            triangles: vec![
                [[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z]],
                [[0.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]],
            ],
            colours: vec![DEFAULT_COLOUR; 2],
        }
    }

    /// Rays with a `-0.0` direction component (a shadow ray towards a sun travelling along
    /// `(0, -0.45, 1)` has one) hit what the same ray with `+0.0` hits, in a tree deep enough to
    /// have inner nodes.
    #[test]
    fn negative_zero_direction_components_still_hit() -> crate::error::TestResult {
        let mut mesh = square(0.5);
        for i in 0..200 {
            let x = 3.0 + i as f32;
            mesh.triangles.push([[x, 0.0, 0.0], [x + 0.5, 0.0, 0.0], [x, 0.5, 0.0]]);
            mesh.colours.push(DEFAULT_COLOUR);
        }
        let caster = RayCaster::new(&mesh)?;
        for dir in [[-0.0, 0.1, 1.0], [-0.0, -0.0, 1.0], [0.1, -0.0, 1.0], [-0.0, 0.45, 1.0]] {
            for t_max in [f32::INFINITY, 10.0] {
                let hit = caster.first_hit([0.3, 0.6, 0.0], dir, t_max);
                assert!(hit.is_some_and(|(t, _)| (t - 0.5).abs() < 1e-6), "{dir:?}: {hit:?}");
            }
            let end = [0.3 + 2.0 * dir[0], 0.6 + 2.0 * dir[1], 2.0 * dir[2]];
            assert!(caster.segment_blocked([0.3, 0.6, 0.0], end), "{dir:?}");
        }
        Ok(())
    }

    #[test]
    fn segments_through_a_square_are_blocked_and_beside_it_are_not() -> crate::error::TestResult {
        let caster = RayCaster::new(&square(0.5))?;
        assert!(caster.segment_blocked([0.3, 0.6, 0.0], [0.4, 0.5, 1.0]));
        assert!(!caster.segment_blocked([0.3, 0.6, 0.0], [0.3, 0.6, 0.4]), "ends before the plane");
        assert!(!caster.segment_blocked([1.3, 0.6, 0.0], [1.3, 0.6, 1.0]), "passes beside");
        assert!(!caster.segment_blocked([0.3, 0.6, 0.0], [0.3, 0.6, 0.0]), "zero length");
        assert!(!caster.segment_blocked([f32::NAN, 0.6, 0.0], [0.3, 0.6, 1.0]));
        let (t, id) = caster
            .first_hit([0.2, 0.7, 0.0], [0.0, 0.0, 2.0], 10.0)
            .ok_or_else(|| "miss".to_string())?;
        assert!((t - 0.25).abs() < 1e-6, "t = {t} in units of |dir| = 2");
        assert_eq!(id, 1);
        assert!(caster.first_hit([0.2, 0.7, 0.0], [0.0, 0.0, 1.0], 0.4).is_none());
        Ok(())
    }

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

    #[test]
    fn problems_tobj_passes_over_are_named() -> crate::error::TestResult {
        let dir = tempfile::tempdir()?;
        let quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
        let notes = |name: &str, obj: &str| -> Result<(Mesh, Vec<String>)> {
            let path = dir.path().join(name);
            std::fs::write(&path, obj).map_err(|e| Error::Input(e.to_string()))?;
            Mesh::load_with_notes(&path)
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
        // Normals and texture coordinates are not read: a relative normal index before the
        // first normal made the parser panic (a crash the obj_mesh fuzz target found).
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
