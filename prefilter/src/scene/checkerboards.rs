//! `checkerboards`: flat opaque panels with a high-frequency colour pattern, so a prefiltered
//! volume has to average colour as well as coverage, at several orientations to the voxel grid.

use super::builder::{add, rotate, scale, Builder, V3};
use super::Scene;

/// One panel: centre, the two in-plane half-axes, checks per side and the two colours.
struct Panel {
    centre: V3,
    u: V3,
    v: V3,
    checks: u32,
    colours: [(&'static str, [f32; 3]); 2],
}

fn panels() -> Vec<Panel> {
    let deg = std::f64::consts::PI / 180.0;
    let tilted = |centre: V3, half: f64, yaw: f64, pitch: f64, roll: f64, checks, colours| Panel {
        centre,
        u: rotate([half, 0.0, 0.0], yaw * deg, pitch * deg, roll * deg),
        v: rotate([0.0, half, 0.0], yaw * deg, pitch * deg, roll * deg),
        checks,
        colours,
    };
    let black = ("black", [0.05, 0.05, 0.05]);
    let white = ("white", [0.9, 0.9, 0.9]);
    let red = ("red", [0.75, 0.1, 0.08]);
    let cream = ("cream", [0.9, 0.85, 0.7]);
    let blue = ("blue", [0.1, 0.2, 0.75]);
    let yellow = ("yellow", [0.9, 0.8, 0.1]);
    let green = ("green", [0.1, 0.6, 0.15]);
    let magenta = ("magenta", [0.75, 0.1, 0.6]);
    let orange = ("orange", [0.95, 0.45, 0.05]);
    let teal = ("teal", [0.05, 0.5, 0.5]);
    vec![
        // The room corner: floor, back wall, left wall (axis-aligned).
        Panel {
            centre: [0.0, -1.0, 0.0],
            u: [1.0, 0.0, 0.0],
            v: [0.0, 0.0, -1.0],
            checks: 12,
            colours: [black, white],
        },
        Panel {
            centre: [0.0, 0.0, -1.0],
            u: [1.0, 0.0, 0.0],
            v: [0.0, 1.0, 0.0],
            checks: 12,
            colours: [red, cream],
        },
        Panel {
            centre: [-1.0, 0.0, 0.0],
            u: [0.0, 0.0, -1.0],
            v: [0.0, 1.0, 0.0],
            checks: 10,
            colours: [blue, white],
        },
        // A small horizontal shelf (axis-aligned, floating).
        Panel {
            centre: [0.675, -0.7, 0.675],
            u: [0.275, 0.0, 0.0],
            v: [0.0, 0.0, -0.275],
            checks: 6,
            colours: [green, cream],
        },
        // Three tilted panels in free space, apart from each other and from the walls.
        tilted([-0.1, -0.35, 0.2], 0.4, 45.0, -30.0, 10.0, 8, [blue, yellow]),
        tilted([0.5, 0.5, -0.35], 0.35, -30.0, 20.0, 35.0, 6, [green, magenta]),
        tilted([-0.45, 0.55, 0.5], 0.3, 70.0, 55.0, -20.0, 7, [orange, teal]),
    ]
}

pub fn checkerboards() -> Scene {
    let mut b = Builder::new();
    for p in panels() {
        let ids = p.colours.map(|(name, kd)| b.material(name, kd));
        let n = p.checks;
        let corner = |i: u32, j: u32| {
            let s = 2.0 * f64::from(i) / f64::from(n) - 1.0;
            let t = 2.0 * f64::from(j) / f64::from(n) - 1.0;
            add(p.centre, add(scale(p.u, s), scale(p.v, t)))
        };
        for j in 0..n {
            for i in 0..n {
                b.use_material(ids[((i + j) % 2) as usize]);
                b.quad(corner(i, j), corner(i + 1, j), corner(i + 1, j + 1), corner(i, j + 1));
            }
        }
    }
    b.finish()
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::scene::tests::corners;

    fn length(a: [f64; 3], b: [f64; 3]) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    }

    fn unit_normal(t: [[f64; 3]; 3]) -> [f64; 3] {
        let e1 = [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]];
        let e2 = [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]];
        super::super::builder::normalize(super::super::builder::cross(e1, e2))
    }

    /// The checker property: two coplanar triangles sharing an edge are one check (same
    /// colour) exactly when that edge is the longest of both, the check's diagonal; across any
    /// other edge the colour alternates.
    #[test]
    fn neighbouring_checks_alternate_colours() {
        let scene = checkerboards();
        let mut by_edge: BTreeMap<(u32, u32), Vec<usize>> = BTreeMap::new();
        for (f, face) in scene.faces.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (face[k], face[(k + 1) % 3]);
                by_edge.entry((a.min(b), a.max(b))).or_default().push(f);
            }
        }
        let (mut same, mut different) = (0, 0);
        for (&(a, b), faces) in &by_edge {
            if faces.len() != 2 {
                continue;
            }
            let (f, g) = (faces[0], faces[1]);
            let (tf, tg) = (corners(&scene, f), corners(&scene, g));
            let (nf, ng) = (unit_normal(tf), unit_normal(tg));
            if (nf[0] * ng[0] + nf[1] * ng[1] + nf[2] * ng[2]) < 0.999 {
                continue; // different panels meeting at a corner
            }
            let edge = length(
                scene.positions[a as usize].map(f64::from),
                scene.positions[b as usize].map(f64::from),
            );
            let longest =
                |t: [[f64; 3]; 3]| (0..3).map(|k| length(t[k], t[(k + 1) % 3])).fold(0.0, f64::max);
            let diagonal = edge >= 0.999 * longest(tf) && edge >= 0.999 * longest(tg);
            let alike = scene.face_material[f] == scene.face_material[g];
            assert_eq!(alike, diagonal, "triangles {f} and {g}");
            if alike {
                same += 1;
            } else {
                different += 1;
            }
        }
        // One diagonal per check, and about two alternating edges per check.
        assert_eq!(same, scene.triangle_count() / 2);
        assert!(different > scene.triangle_count() / 2, "{different}");
    }

    #[test]
    fn panels_face_several_ways() {
        let scene = checkerboards();
        let mut tilted = 0;
        let mut aligned = [0; 3];
        for f in 0..scene.triangle_count() {
            let n = unit_normal(corners(&scene, f));
            match (0..3).find(|&a| n[a].abs() > 0.9999) {
                Some(a) => aligned[a] += 1,
                None => tilted += 1,
            }
        }
        assert!(aligned.iter().all(|&c| c > 0), "{aligned:?}");
        assert!(tilted > 0);
    }
}
