//! `fractal`: a Menger sponge, detail at every scale down to the finest voxel grids the
//! pipeline fits (27 cells across at level 3), so coverage is fractional at every resolution.

use super::builder::Builder;
use super::Scene;

/// Whether cell `(i, j, k)` of the `3^level` grid is solid: at no level may two of its three
/// base-3 digits be the middle digit.
pub fn filled(level: u32, i: u32, j: u32, k: u32) -> bool {
    let (mut i, mut j, mut k) = (i, j, k);
    for _ in 0..level {
        if u32::from(i % 3 == 1) + u32::from(j % 3 == 1) + u32::from(k % 3 == 1) >= 2 {
            return false;
        }
        i /= 3;
        j /= 3;
        k /= 3;
    }
    true
}

/// The level-`level` sponge filling `[-1, 1]^3`: only faces between a solid cell and an empty
/// one (or the outside), each unit face as two triangles facing outward, one colour per axis.
pub fn menger(level: u32) -> Scene {
    let n = 3u32.pow(level);
    let h = 2.0 / f64::from(n);
    let solid = |i: i64, j: i64, k: i64| {
        let inside = |c: i64| (0..i64::from(n)).contains(&c);
        inside(i) && inside(j) && inside(k) && filled(level, i as u32, j as u32, k as u32)
    };
    let mut b = Builder::new();
    let axis_materials = [
        b.material("sponge-x", [0.8, 0.45, 0.2]),
        b.material("sponge-y", [0.85, 0.7, 0.35]),
        b.material("sponge-z", [0.65, 0.3, 0.15]),
    ];
    let coord = |c: i64| -1.0 + h * c as f64;
    for k in 0..i64::from(n) {
        for j in 0..i64::from(n) {
            for i in 0..i64::from(n) {
                if !solid(i, j, k) {
                    continue;
                }
                let cell = [i, j, k];
                for axis in 0..3 {
                    for side in [0i64, 1] {
                        let mut nb = cell;
                        nb[axis] += 2 * side - 1;
                        if solid(nb[0], nb[1], nb[2]) {
                            continue;
                        }
                        let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
                        let corner = |d1: i64, d2: i64| {
                            let mut c = cell;
                            c[axis] += side;
                            c[a1] += d1;
                            c[a2] += d2;
                            c.map(coord)
                        };
                        let mut normal = [0.0; 3];
                        normal[axis] = (2 * side - 1) as f64;
                        b.use_material(axis_materials[axis]);
                        b.quad_facing(
                            corner(0, 0),
                            corner(1, 0),
                            corner(1, 1),
                            corner(0, 1),
                            normal,
                        );
                    }
                }
            }
        }
    }
    b.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::tests::{area, assert_closed_outward, corners};

    /// Surface area of the level-n sponge of side 1: A_n = 2 (20/9)^n + 4 (8/9)^n.
    fn area_of_unit_sponge(level: i32) -> f64 {
        2.0 * (20.0f64 / 9.0).powi(level) + 4.0 * (8.0f64 / 9.0).powi(level)
    }

    #[test]
    fn face_count_area_and_volume_match_the_sponge() {
        for level in 0..=3u32 {
            let scene = menger(level);
            let cells = 3f64.powi(level as i32);
            // A_n in units of one cell face: cells^2 squares, each two triangles.
            let squares = area_of_unit_sponge(level as i32) * cells * cells;
            assert!((squares - squares.round()).abs() < 1e-6);
            assert_eq!(scene.triangle_count(), 2 * squares.round() as usize, "level {level}");
            // Side 2: area 4 A_n, volume 8 (20/27)^n.
            let total: f64 = (0..scene.triangle_count()).map(|f| area(corners(&scene, f))).sum();
            let want = 4.0 * area_of_unit_sponge(level as i32);
            assert!((total - want).abs() < 1e-4 * want, "level {level}: area {total} vs {want}");
            let volume = assert_closed_outward(&scene);
            let want = 8.0 * (20.0f64 / 27.0).powi(level as i32);
            assert!(
                (volume - want).abs() < 1e-4 * want,
                "level {level}: volume {volume} vs {want}"
            );
        }
    }

    #[test]
    fn the_middle_cross_is_empty() {
        // The centre cell and the centres of the faces at level 1; the corners stay.
        assert!(!filled(1, 1, 1, 1));
        assert!(!filled(1, 1, 1, 0) && !filled(1, 0, 1, 1) && !filled(1, 1, 2, 1));
        assert!(filled(1, 0, 0, 0) && filled(1, 1, 0, 0) && filled(1, 2, 2, 2));
        // Level 3: 20^3 solid cells.
        let solid =
            (0..27u32 * 27 * 27).filter(|c| filled(3, c % 27, c / 27 % 27, c / 729)).count();
        assert_eq!(solid, 8000);
    }
}
