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
        Panel { centre: [0.0, -1.0, 0.0], u: [1.0, 0.0, 0.0], v: [0.0, 0.0, -1.0], checks: 12, colours: [black, white] },
        Panel { centre: [0.0, 0.0, -1.0], u: [1.0, 0.0, 0.0], v: [0.0, 1.0, 0.0], checks: 12, colours: [red, cream] },
        Panel { centre: [-1.0, 0.0, 0.0], u: [0.0, 0.0, -1.0], v: [0.0, 1.0, 0.0], checks: 10, colours: [blue, white] },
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
