//! Triangle meshes: loading them (Wavefront OBJ with MTL, glTF 2.0, PLY) and casting rays
//! against them. The prefilter voxelizes and fits against them, the renderer draws them as
//! the reference; this crate is what both need and nothing more, so a renderer that embeds
//! the reference does not pull in the voxelizer and the fit.
//!
//! The triangles are the ground truth the prefiltering pipeline fits a volume to: voxelization
//! asks which voxels they touch and which colour a ray sees, fitting asks whether a segment is
//! blocked. Parsing is `tobj`'s, `gltf`'s and `ply-rs-bw`'s, images are `image`'s, and the BVH
//! is `obvhs`'s (a compressed 8-wide BVH with SIMD traversal); this crate adapts them to what
//! the pipeline asks: a triangle soup whose diffuse colour is a function of the point hit.
//!
//! Every file a mesh brings (the mesh, its material libraries, textures and buffers) is read
//! through [`nonexp_grid::input_file`] under one of the bounds of [`limits`], so a device, a FIFO
//! or an oversized file is refused before it is read.

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod bvh;
pub mod error;
mod gltf;
mod obj;
mod ply;
pub mod texture;

pub use error::{Error, Result};

use std::fmt;
use std::path::{Path, PathBuf};

use glam::Vec3A;
use nonexp_grid::input_file::{self, InputFileError};
use obvhs::cwbvh::CwBvh;
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle;

pub use texture::Texture;

/// Diffuse colour of faces without a material (or whose `.mtl` is missing): the 0.5 grey of
/// Mitsuba 3's `diffuse` BSDF, so that a mesh renders alike in both.
pub const DEFAULT_COLOUR: [f32; 3] = [0.5, 0.5, 0.5];

/// The largest inputs a mesh may bring, each file checked before it is read. They are far
/// above any real asset and far below what would exhaust a machine.
pub mod limits {
    /// A mesh file (OBJ, glTF JSON or GLB, PLY): 4 GiB.
    pub const MESH_BYTES: u64 = 4 << 30;
    /// A material library (MTL): 64 MiB.
    pub const MATERIAL_LIBRARY_BYTES: u64 = 64 << 20;
    /// One texture image file (PNG or JPEG): 1 GiB.
    pub const TEXTURE_BYTES: u64 = 1 << 30;
    /// One decoded texture: 2^28 pixels (16384 x 16384), 3 GiB as linear RGB floats.
    pub const TEXTURE_PIXELS: u64 = 1 << 28;
    /// One external glTF buffer: 4 GiB.
    pub const GLTF_BUFFER_BYTES: u64 = 4 << 30;
    /// The bounds as a sentence, for the `--help` of commands that read meshes.
    pub const SUMMARY: &str = "Meshes: .obj (with its .mtl and map_Kd textures), .gltf or .glb \
        (glTF 2.0), .ply. Input bounds: mesh files 4 GiB, material libraries 64 MiB, texture \
        images 1 GiB and 2^28 pixels each, glTF buffers 4 GiB; coordinates within 1e18 of the \
        origin.";
}

/// The largest mesh coordinate [`Mesh::load`] accepts, in absolute value: the BVH builder's
/// surface-area heuristic squares extents in `f32`, which overflow (and its binning fails) for
/// meshes about 1e19 across.
pub const MESH_COORDINATE_LIMIT: f32 = 1e18;

/// The mesh file extensions [`Mesh::load`] reads.
pub const MESH_EXTENSIONS: [&str; 4] = ["obj", "gltf", "glb", "ply"];

/// How the diffuse colour varies over one triangle.
#[derive(Clone, Debug, PartialEq)]
pub enum Shading {
    /// The triangle's entry of [`Mesh::colours`] everywhere.
    Constant,
    /// `factor` times a texture of [`Mesh::textures`], at image coordinates (`s` right, `t`
    /// down from the top row) interpolated from the corners'.
    Textured {
        /// Index into [`Mesh::textures`].
        texture: u32,
        /// Image coordinates of the three corners.
        st: [[f32; 2]; 3],
        /// Linear RGB the texture is multiplied by.
        factor: [f32; 3],
    },
    /// Linear RGB at each corner, interpolated.
    VertexColours([[f32; 3]; 3]),
}

/// A triangle soup whose diffuse colour is constant per triangle, or textured, or interpolated
/// from vertex colours.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Corners of each triangle.
    pub triangles: Vec<[[f32; 3]; 3]>,
    /// Linear RGB diffuse reflectance (`Kd`) of each triangle; for a textured or vertex-coloured
    /// triangle, its mean colour, which stands in where no point on it is known.
    pub colours: Vec<[f32; 3]>,
    /// How each triangle's colour varies; empty when every triangle is [`Shading::Constant`],
    /// so that untextured meshes cost what they did.
    pub shading: Vec<Shading>,
    /// The images [`Shading::Textured`] refers to.
    pub textures: Vec<Texture>,
}

/// Something a user should hear about a mesh: the file it is about (the mesh, or a material
/// library it names) and what.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Note {
    /// The file the note is about.
    pub file: PathBuf,
    /// What was found.
    pub message: String,
}

impl fmt::Display for Note {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.file.display(), self.message)
    }
}

/// An input file that cannot be read, as the pipeline's error: the input's fault (exit status
/// 2) or the machine's, with its role (`"material library"`) before the path.
fn input_error(e: &InputFileError, role: &str) -> Error {
    let message = format!("{role} {e}");
    if e.is_bad_input() {
        Error::Input(message)
    } else {
        Error::Internal(message)
    }
}

/// Reads an input file under `limit`, an error naming it by `role` if it cannot be read.
pub(crate) fn read_input(path: &Path, limit: u64, role: &str) -> Result<Vec<u8>> {
    input_file::read(path, limit).map_err(|e| input_error(&e, role))
}

/// The extension of `path`, lower case, if it is one [`Mesh::load`] reads.
fn mesh_format(path: &Path) -> Result<&'static str> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    MESH_EXTENSIONS.into_iter().find(|&known| known == ext).ok_or_else(|| {
        Error::Input(format!(
            "mesh {}: unknown mesh format {:?}; expected one of .obj, .gltf, .glb, .ply",
            path.display(),
            ext
        ))
    })
}

/// Whether `path` names a mesh by its extension.
#[must_use]
pub fn is_mesh_path(path: &Path) -> bool {
    mesh_format(path).is_ok()
}

/// The other files a mesh reads that exist (material libraries and their textures, glTF
/// buffers and images), each with its role: inputs too, so outputs must not overwrite them.
#[must_use]
pub fn companion_files(mesh: &Path) -> Vec<(String, PathBuf)> {
    let mut files = match mesh_format(mesh) {
        Ok("obj") => obj::companion_files(mesh),
        Ok("gltf" | "glb") => gltf::companion_files(mesh),
        _ => Vec::new(),
    };
    files.retain(|(_, p)| p.is_file());
    let mut seen = Vec::new();
    files.retain(|(_, p)| {
        let new = !seen.contains(p);
        seen.push(p.clone());
        new
    });
    files
}

/// Whether the triangle has zero area (its edges are parallel, or a corner repeats).
fn degenerate(t: &[[f32; 3]; 3]) -> bool {
    let e = |a: usize| [t[a][0] - t[0][0], t[a][1] - t[0][1], t[a][2] - t[0][2]];
    let (u, v) = (e(1), e(2));
    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    n == [0.0; 3]
}

/// The barycentric weights `(b1, b2)` of corners 1 and 2 of `t` at the point of its plane
/// nearest `p`, clamped into the triangle (a hit point carries the rounding of its ray).
fn barycentrics(t: &[[f32; 3]; 3], p: [f64; 3]) -> (f64, f64) {
    let c = t.map(|v| v.map(f64::from));
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let (e1, e2, d) = (sub(c[1], c[0]), sub(c[2], c[0]), sub(p, c[0]));
    let (a11, a12, a22) = (dot(e1, e1), dot(e1, e2), dot(e2, e2));
    let (r1, r2) = (dot(d, e1), dot(d, e2));
    let det = a11 * a22 - a12 * a12;
    if det.is_nan() || det <= 0.0 {
        return (0.0, 0.0);
    }
    let b1 = ((a22 * r1 - a12 * r2) / det).clamp(0.0, 1.0);
    let b2 = ((a11 * r2 - a12 * r1) / det).clamp(0.0, 1.0 - b1);
    (b1, b2)
}

/// `w0 a + w1 b + w2 c` for the barycentric weights of corners 1 and 2.
fn interpolate<const N: usize>(corners: &[[f32; N]; 3], (b1, b2): (f64, f64)) -> [f64; N] {
    let b0 = 1.0 - b1 - b2;
    core::array::from_fn(|i| {
        b0 * f64::from(corners[0][i])
            + b1 * f64::from(corners[1][i])
            + b2 * f64::from(corners[2][i])
    })
}

impl Mesh {
    /// A mesh with one constant colour per triangle.
    #[must_use]
    pub fn untextured(triangles: Vec<[[f32; 3]; 3]>, colours: Vec<[f32; 3]>) -> Mesh {
        Mesh { triangles, colours, ..Mesh::default() }
    }

    /// Reads a mesh as [`Mesh::load_with_notes`] does, printing each note as a warning on
    /// stderr (`warning: FILE: note`).
    pub fn load(path: &Path) -> Result<Mesh> {
        let (mesh, notes) = Mesh::load_with_notes(path)?;
        for note in notes {
            eprintln!("warning: {note}");
        }
        Ok(mesh)
    }

    /// Reads a mesh by its extension: `.obj` (with its MTL and `map_Kd` textures), `.gltf` or
    /// `.glb` (glTF 2.0), `.ply`. Returns the mesh and what a user should hear about (what the
    /// file holds that the diffuse model drops or that had to be changed to be valid). Errors
    /// name the file, its role and what is wrong.
    pub fn load_with_notes(path: &Path) -> Result<(Mesh, Vec<Note>)> {
        let (mesh, notes) = match mesh_format(path)? {
            "obj" => obj::load(path)?,
            "ply" => ply::load(path)?,
            _ => gltf::load(path)?,
        };
        if mesh.triangles.is_empty() {
            return Err(Error::Input(format!("mesh {}: no triangles", path.display())));
        }
        let limit = MESH_COORDINATE_LIMIT;
        let far = mesh
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().flatten().any(|c| c.abs() > limit));
        if let Some((index, corners)) = far {
            return Err(Error::Input(format!(
                "mesh {}: triangle {index} (counted from 0) has a corner in {corners:?}, beyond the bound of {limit:e} on mesh coordinates (past it, the BVH's surface areas overflow f32)",
                path.display()
            )));
        }
        Ok((mesh, notes))
    }

    /// Appends a triangle unless it has zero area; whether it was kept.
    fn push(&mut self, corners: [[f32; 3]; 3], colour: [f32; 3], shading: Shading) -> bool {
        if degenerate(&corners) {
            return false;
        }
        if shading != Shading::Constant || !self.shading.is_empty() {
            self.shading.resize(self.triangles.len(), Shading::Constant);
            self.shading.push(shading);
        }
        self.triangles.push(corners);
        self.colours.push(colour);
        true
    }

    /// The diffuse colour (`Kd`) of triangle `tri`, [`DEFAULT_COLOUR`] where it has none; for a
    /// textured or vertex-coloured triangle its mean colour. Where a point on the triangle is
    /// known, [`Mesh::colour_at`] is the colour there.
    #[must_use]
    pub fn colour(&self, tri: u32) -> [f32; 3] {
        self.colours.get(tri as usize).copied().unwrap_or(DEFAULT_COLOUR)
    }

    /// The diffuse colour of triangle `tri` at the point `p` on it (a ray's hit point): the
    /// texture sampled there (bilinear, repeating), the vertex colours interpolated, or the
    /// triangle's constant colour.
    #[must_use]
    pub fn colour_at(&self, tri: u32, p: [f64; 3]) -> [f32; 3] {
        let (Some(shading), Some(corners)) =
            (self.shading.get(tri as usize), self.triangles.get(tri as usize))
        else {
            return self.colour(tri);
        };
        match shading {
            Shading::Constant => self.colour(tri),
            Shading::Textured { texture, st, factor } => {
                let Some(image) = self.textures.get(*texture as usize) else {
                    return self.colour(tri);
                };
                let [s, t] = interpolate(st, barycentrics(corners, p));
                let texel = image.sample(s as f32, t as f32);
                core::array::from_fn(|i| texel[i] * factor[i])
            }
            Shading::VertexColours(c) => interpolate(c, barycentrics(corners, p)).map(|v| v as f32),
        }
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
        Mesh::untextured(
            vec![
                [[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z]],
                [[0.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]],
            ],
            vec![DEFAULT_COLOUR; 2],
        )
    }

    /// Barycentrics of the right triangle `(0,0,0), (1,0,0), (0,1,0)` are the point's `x` and
    /// `y` (its height above the plane does not count); untextured triangles keep no shading.
    #[test]
    fn colours_at_points_interpolate_the_corners() -> crate::error::TestResult {
        let mut mesh = Mesh::default();
        let right = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        assert!(mesh.push(right, [0.2; 3], Shading::Constant));
        assert!(!mesh.push([[0.0; 3]; 3], [0.2; 3], Shading::Constant), "zero area");
        assert!(mesh.shading.is_empty() && mesh.triangles.len() == 1);
        let rgb = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(mesh.push(right, [1.0 / 3.0; 3], Shading::VertexColours(rgb)));
        assert_eq!(mesh.shading, vec![Shading::Constant, Shading::VertexColours(rgb)]);
        assert_eq!(mesh.colour_at(0, [0.3, 0.3, 0.0]), [0.2; 3]);
        assert_eq!(mesh.colour_at(1, [0.25, 0.5, 0.7]), [0.25, 0.25, 0.5]);
        assert_eq!(mesh.colour_at(1, [2.0, -1.0, 0.0]), [0.0, 1.0, 0.0], "clamped to corner 1");
        let texture = Texture::from_linear(2, 1, vec![[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        mesh.textures.push(texture.ok_or("texture")?);
        let st = [[0.25, 0.5], [0.75, 0.5], [0.25, 0.5]];
        let factor = [0.5, 1.0, 1.0];
        assert!(mesh.push(right, [0.0; 3], Shading::Textured { texture: 0, st, factor }));
        assert_eq!(mesh.colour_at(2, [0.0, 0.0, 0.0]), [0.5, 0.0, 0.0], "factor times texel");
        assert_eq!(mesh.colour_at(2, [1.0, 0.0, 0.0]), [0.0, 0.0, 1.0]);
        Ok(())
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
}
