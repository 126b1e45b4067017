//! Exactly coincident triangles: the same three corners, in any order, and the same constant
//! colour (a textured or vertex-coloured triangle is never taken for a copy: its colours vary
//! over it, and two with the same corners may show different parts of an image).
//!
//! A copy lies on its original, so no ray sees it and no voxel gains or loses a point by it,
//! but every query pays for it: `k` copies make each voxel they touch and each ray that crosses
//! them cost `k` times as much. Dropping them keeps the work in proportion to the surface.

use crate::mesh::{Mesh, Shading};

/// A triangle's corners as bit patterns, sorted (with `-0.0` read as `0.0`, which is the same
/// point), and its colour's bits: equal exactly when two triangles coincide.
type Key = ([[u32; 3]; 3], [u32; 3]);

fn key(triangle: &[[f32; 3]; 3], colour: [f32; 3]) -> Key {
    let bits = |p: &[f32; 3]| p.map(|c| if c == 0.0 { 0 } else { c.to_bits() });
    let mut corners = triangle.each_ref().map(bits);
    corners.sort_unstable();
    (corners, colour.map(f32::to_bits))
}

/// `mesh` with every triangle that coincides with an earlier one removed, and how many were
/// removed. The first of each group keeps its place, so the order of the rest is unchanged.
#[must_use]
pub fn without_coincident(mesh: Mesh) -> (Mesh, usize) {
    let constant = |i: usize| mesh.shading.get(i).is_none_or(|s| *s == Shading::Constant);
    let keys: Vec<Option<Key>> = mesh
        .triangles
        .iter()
        .enumerate()
        .map(|(i, t)| constant(i).then(|| key(t, mesh.colour(i as u32))))
        .collect();
    let mut order: Vec<u32> = (0..keys.len() as u32).collect();
    order.sort_unstable_by_key(|&i| (keys.get(i as usize), i));
    let mut keep = vec![true; keys.len()];
    for pair in order.windows(2) {
        if let [a, b] = *pair {
            let (ka, kb) = (keys.get(a as usize), keys.get(b as usize));
            if ka.is_some_and(Option::is_some) && ka == kb {
                if let Some(k) = keep.get_mut(b as usize) {
                    *k = false;
                }
            }
        }
    }
    let removed = keep.iter().filter(|&&k| !k).count();
    if removed == 0 {
        return (mesh, 0);
    }
    let mut out = mesh;
    let mut flags = keep.iter();
    out.triangles.retain(|_| flags.next().copied().unwrap_or(true));
    let mut flags = keep.iter();
    out.colours.retain(|_| flags.next().copied().unwrap_or(true));
    let mut flags = keep.iter();
    out.shading.retain(|_| flags.next().copied().unwrap_or(true));
    (out, removed)
}

/// [`without_coincident`], saying on stderr how many were dropped (`warning: FILE: note`, as
/// [`Mesh::load`] gives its notes), so that a count in a report is not a surprise.
#[must_use]
pub fn without_coincident_noted(mesh: Mesh, path: &std::path::Path) -> Mesh {
    let (mesh, removed) = without_coincident(mesh);
    if removed > 0 {
        eprintln!(
            "warning: {}: {removed} triangle(s) coincide with an earlier one (the same corners and \
             colour) and were dropped: no ray can see them",
            path.display()
        );
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_in_any_corner_order_go_and_distinct_triangles_stay() {
        let a = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let a_rotated = [a[1], a[2], a[0]];
        let a_flipped = [a[0], a[2], a[1]];
        let a_negative_zero = [[-0.0, 0.0, 0.0], a[1], a[2]];
        let b = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 1e-7]];
        let red = [1.0, 0.0, 0.0];
        let grey = crate::mesh::DEFAULT_COLOUR;
        let mesh = Mesh {
            triangles: vec![a, b, a_rotated, a, a_flipped, a_negative_zero, a],
            colours: vec![grey, grey, grey, red, grey, grey, grey],
            ..Mesh::default()
        };
        let (out, removed) = without_coincident(mesh);
        // a (grey) x4 and a (red) x1 and b: the grey copies of a at 2, 4, 5 and 6 go.
        assert_eq!(removed, 4);
        assert_eq!(out.triangles, vec![a, b, a]);
        assert_eq!(out.colours, vec![grey, grey, red]);
    }

    #[test]
    fn textured_triangles_on_the_same_corners_are_not_copies() {
        let t = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        let textured = |s: f32| Shading::Textured {
            texture: 0,
            st: [[s, 0.0], [1.0, 0.0], [0.0, 1.0]],
            factor: [1.0; 3],
        };
        let mut mesh = Mesh::untextured(vec![t; 4], vec![crate::mesh::DEFAULT_COLOUR; 4]);
        mesh.shading = vec![textured(0.0), textured(0.5), Shading::Constant, Shading::Constant];
        let (out, removed) = without_coincident(mesh);
        assert_eq!(removed, 1, "only the second constant copy goes");
        assert_eq!(out.triangles.len(), 3);
        assert_eq!(out.shading, vec![textured(0.0), textured(0.5), Shading::Constant]);
    }
}
