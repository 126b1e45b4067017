//! Wavefront OBJ + MTL text of a scene.
//!
//! Faces are grouped by material (stable, so build order survives within a group): one
//! `usemtl` per material keeps loaders from splitting the mesh into thousands of objects.
//! Numbers are printed with Rust's shortest round-trip formatting, so a reader gets the exact
//! f32 coordinates back and equal scenes give equal bytes.

use std::fmt::Write;

use super::Scene;

impl Scene {
    /// The OBJ text; `mtl_file_name` is the `mtllib` reference (a name beside the OBJ).
    pub fn to_obj(&self, mtl_file_name: &str) -> String {
        let mut s = String::with_capacity(32 * (self.positions.len() + self.faces.len()) + 256);
        let _ = writeln!(
            s,
            "# nonexp scene: {} triangles, {} vertices, {} materials",
            self.triangle_count(),
            self.positions.len(),
            self.materials.len()
        );
        let _ = writeln!(s, "mtllib {mtl_file_name}");
        for p in &self.positions {
            let _ = writeln!(s, "v {} {} {}", p[0], p[1], p[2]);
        }
        let mut order: Vec<usize> = (0..self.faces.len()).collect();
        order.sort_by_key(|&i| self.face_material[i]);
        let mut current = None;
        for i in order {
            let m = self.face_material[i];
            if current != Some(m) {
                let name = self.materials.get(m as usize).map_or("default", |(n, _)| n.as_str());
                let _ = writeln!(s, "usemtl {name}");
                current = Some(m);
            }
            let [a, b, c] = self.faces[i];
            let _ = writeln!(s, "f {} {} {}", a + 1, b + 1, c + 1);
        }
        s
    }

    /// The MTL text: one diffuse (`Kd`) material per entry, no texture, fully opaque.
    pub fn to_mtl(&self) -> String {
        let mut s = String::from("# nonexp scene materials\n");
        for (name, kd) in &self.materials {
            let _ = writeln!(s, "\nnewmtl {name}\nKd {} {} {}\nd 1\nillum 1", kd[0], kd[1], kd[2]);
        }
        s
    }
}
