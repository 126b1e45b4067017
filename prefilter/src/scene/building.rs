//! `city-building` and `city`: opaque architecture, the paper's stress case of thin walls and
//! slabs with openings, which a coarse voxel sees as partial and strongly correlated coverage.
//! Everything is closed axis-aligned boxes, outward-facing.

use nonexp_core::rng::SplitMix64;

use super::builder::{Builder, V3};
use super::Scene;

/// A box spanning `along` on axis `axis` (0 = x, 2 = z), `across` on the other horizontal
/// axis and `height` on y.
fn span_box(
    b: &mut Builder,
    axis: usize,
    along: (f64, f64),
    across: (f64, f64),
    height: (f64, f64),
) {
    let (lo, hi): (V3, V3) = if axis == 0 {
        ([along.0, height.0, across.0], [along.1, height.1, across.1])
    } else {
        ([across.0, height.0, along.0], [across.1, height.1, along.1])
    };
    b.cuboid(lo, hi);
}

/// Openings in a wall: how many, their width, and their bottom and top above the wall's foot.
#[derive(Clone, Copy)]
struct Openings {
    count: u32,
    width: f64,
    sill: f64,
    top: f64,
}

/// A wall from `along.0` to `along.1` built as boxes around evenly spaced openings: full-height
/// piers between them, a sill box below and a lintel box above each.
fn wall(
    b: &mut Builder,
    axis: usize,
    along: (f64, f64),
    across: (f64, f64),
    height: (f64, f64),
    o: Openings,
) {
    let n = f64::from(o.count);
    let pier = (along.1 - along.0 - n * o.width) / (n + 1.0);
    if o.count == 0 || pier <= 0.0 {
        span_box(b, axis, along, across, height);
        return;
    }
    let (y0, y1) = height;
    for j in 0..=o.count {
        let s = along.0 + f64::from(j) * (pier + o.width);
        span_box(b, axis, (s, s + pier), across, height);
        if j < o.count {
            let w = (s + pier, s + pier + o.width);
            span_box(b, axis, w, across, (y0, y0 + o.sill));
            span_box(b, axis, w, across, (y0 + o.top, y1));
        }
    }
}

/// One six-storey office block on `[-0.8, 0.8]^2 x [-1, 1]`: floor slabs, brick outer walls
/// with window openings (a storefront on the ground floor), plastered interior walls with
/// doors, columns, a roof with a parapet and a stair housing.
pub fn city_building() -> Scene {
    let mut b = Builder::new();
    let concrete = b.material("slab", [0.62, 0.62, 0.6]);
    let brick = b.material("brick", [0.55, 0.25, 0.17]);
    let roof = b.material("roof", [0.22, 0.22, 0.25]);
    let plaster = b.material("plaster", [0.86, 0.84, 0.78]);
    let column = b.material("column", [0.48, 0.48, 0.5]);
    let housing = b.material("housing", [0.7, 0.66, 0.56]);
    let (w, d) = (0.8, 0.8);
    let (storey, slab, thick) = (0.3, 0.04, 0.04);
    let floors = 6u32;
    for i in 0..=floors {
        b.use_material(if i == floors { roof } else { concrete });
        let y = -1.0 + f64::from(i) * storey;
        b.cuboid([-w, y, -d], [w, y + slab, d]);
    }
    let windows_front = Openings { count: 5, width: 0.16, sill: 0.08, top: 0.2 };
    let windows_side = Openings { count: 4, width: 0.18, sill: 0.08, top: 0.2 };
    let storefront = Openings { count: 3, width: 0.3, sill: 0.0, top: 0.2 };
    let door = Openings { count: 1, width: 0.15, sill: 0.0, top: 0.2 };
    let doors = Openings { count: 2, width: 0.15, sill: 0.0, top: 0.2 };
    for i in 0..floors {
        let y = (-1.0 + f64::from(i) * storey + slab, -1.0 + f64::from(i + 1) * storey);
        b.use_material(brick);
        let front = if i == 0 { storefront } else { windows_front };
        wall(&mut b, 0, (-w, w), (d - thick, d), y, front);
        wall(&mut b, 0, (-w, w), (-d, -d + thick), y, windows_front);
        wall(&mut b, 2, (-d + thick, d - thick), (w - thick, w), y, windows_side);
        wall(&mut b, 2, (-d + thick, d - thick), (-w, -w + thick), y, windows_side);
        b.use_material(plaster);
        wall(&mut b, 0, (-w + thick, 0.18), (-0.02, 0.02), y, door);
        wall(&mut b, 2, (-d + thick, d - thick), (0.18, 0.22), y, doors);
        b.use_material(column);
        for (cx, cz) in [(-0.45, -0.45), (-0.45, 0.45), (0.45, -0.45), (0.45, 0.45)] {
            b.cuboid([cx - 0.03, y.0, cz - 0.03], [cx + 0.03, y.1, cz + 0.03]);
        }
    }
    let top = -1.0 + f64::from(floors) * storey + slab;
    let parapet = (top, top + 0.08);
    b.use_material(brick);
    span_box(&mut b, 0, (-w, w), (d - thick, d), parapet);
    span_box(&mut b, 0, (-w, w), (-d, -d + thick), parapet);
    span_box(&mut b, 2, (-d + thick, d - thick), (w - thick, w), parapet);
    span_box(&mut b, 2, (-d + thick, d - thick), (-w, -w + thick), parapet);
    b.use_material(housing);
    b.cuboid([-0.5, top, 0.1], [-0.15, 1.0, 0.45]);
    b.finish()
}

/// A facade colour: a few stone, brick and glass tones, jittered per building.
fn facade_colour(rng: &mut SplitMix64) -> [f32; 3] {
    const PALETTE: [[f64; 3]; 6] = [
        [0.75, 0.72, 0.65],
        [0.6, 0.3, 0.2],
        [0.45, 0.47, 0.5],
        [0.85, 0.82, 0.75],
        [0.35, 0.42, 0.5],
        [0.7, 0.55, 0.4],
    ];
    let base = PALETTE[(rng.next_u64() % PALETTE.len() as u64) as usize];
    base.map(|c| (c + rng.uniform(-0.06, 0.06)).clamp(0.02, 0.98) as f32)
}

/// Windows as thin boxes standing 4 mm proud of each side of the box `lo..hi`, a grid of one
/// per cell of about 0.05 across and 0.06 high; a few are lit.
fn window_grid(b: &mut Builder, rng: &mut SplitMix64, lo: V3, hi: V3, dark: u32, lit: u32) {
    let (proud, cell_w, cell_h) = (0.004, 0.05, 0.06);
    let rows = ((hi[1] - lo[1]) / cell_h).floor() as u32;
    for (axis, across) in [(0usize, lo[2]), (0, hi[2]), (2, lo[0]), (2, hi[0])] {
        let (a0, a1) = if axis == 0 { (lo[0], hi[0]) } else { (lo[2], hi[2]) };
        let cols = ((a1 - a0) / cell_w).floor() as u32;
        if cols == 0 {
            continue;
        }
        let step = (a1 - a0) / f64::from(cols);
        let outward = if across == lo[2] || across == lo[0] { -1.0 } else { 1.0 };
        let across =
            if outward < 0.0 { (across - proud, across) } else { (across, across + proud) };
        for r in 0..rows.saturating_sub(1) {
            let y = lo[1] + cell_h * (f64::from(r) + 0.5);
            for c in 0..cols {
                let s = a0 + step * (f64::from(c) + 0.25);
                b.use_material(if rng.next_f64() < 0.15 { lit } else { dark });
                span_box(b, axis, (s, s + step * 0.5), across, (y, y + cell_h * 0.55));
            }
        }
    }
}

/// A 5 x 5 grid of blocks separated by streets on a ground slab over `[-1, 1]^2` (top at
/// y = -1); each block holds one, two or four lots; each lot one building with its own colour:
/// a plain box (some with a rooftop unit), a setback tower or a box with a window grid.
/// Heights are random, taller towards the centre.
pub fn city(seed: u64) -> Scene {
    let mut rng = SplitMix64::new(seed);
    let mut b = Builder::new();
    b.material("ground", [0.2, 0.2, 0.22]);
    b.cuboid([-1.0, -1.04, -1.0], [1.0, -1.0, 1.0]);
    let dark = b.material("window", [0.08, 0.1, 0.16]);
    let lit = b.material("window-lit", [0.9, 0.8, 0.45]);
    let rooftop = b.material("rooftop", [0.5, 0.5, 0.5]);
    let (blocks, street, margin, gap) = (5u32, 0.07, 0.05, 0.03);
    let block = (2.0 - 2.0 * margin - f64::from(blocks - 1) * street) / f64::from(blocks);
    let mut index = 0u32;
    for bz in 0..blocks {
        for bx in 0..blocks {
            let x0 = -1.0 + margin + f64::from(bx) * (block + street);
            let z0 = -1.0 + margin + f64::from(bz) * (block + street);
            let split = rng.next_u64() % 4;
            let (nx, nz) = [(1u32, 1u32), (2, 1), (1, 2), (2, 2)][split as usize];
            let lot_x = (block - f64::from(nx - 1) * gap) / f64::from(nx);
            let lot_z = (block - f64::from(nz - 1) * gap) / f64::from(nz);
            for lz in 0..nz {
                for lx in 0..nx {
                    let inset = rng.uniform(0.005, 0.025);
                    let lo_x = x0 + f64::from(lx) * (lot_x + gap) + inset;
                    let lo_z = z0 + f64::from(lz) * (lot_z + gap) + inset;
                    let (hi_x, hi_z) = (lo_x + lot_x - 2.0 * inset, lo_z + lot_z - 2.0 * inset);
                    let centre = ((lo_x + hi_x) * 0.5, (lo_z + hi_z) * 0.5);
                    let r = (centre.0 * centre.0 + centre.1 * centre.1).sqrt()
                        / std::f64::consts::SQRT_2;
                    let height = (0.12 + 1.8 * rng.next_f64().powf(1.5) * (1.0 - 0.5 * r)).min(1.9);
                    let colour = facade_colour(&mut rng);
                    let own = b.material(&format!("building-{index:03}"), colour);
                    index += 1;
                    let (base, top) = (-1.0, -1.0 + height);
                    let kind = rng.next_f64();
                    if kind < 0.35 {
                        b.cuboid([lo_x, base, lo_z], [hi_x, top, hi_z]);
                        window_grid(
                            &mut b,
                            &mut rng,
                            [lo_x, base, lo_z],
                            [hi_x, top, hi_z],
                            dark,
                            lit,
                        );
                    } else if kind < 0.6 && height > 0.4 {
                        // Setbacks: two or three tiers, each narrower than the one below.
                        let tiers = 2 + (rng.next_u64() % 2) as u32;
                        let (mut lo, mut hi, mut y) = ([lo_x, lo_z], [hi_x, hi_z], base);
                        for t in 0..tiers {
                            let y1 = if t + 1 == tiers {
                                top
                            } else {
                                y + (top - y) * rng.uniform(0.4, 0.65)
                            };
                            b.cuboid([lo[0], y, lo[1]], [hi[0], y1, hi[1]]);
                            let shrink = [
                                (hi[0] - lo[0]) * rng.uniform(0.1, 0.2),
                                (hi[1] - lo[1]) * rng.uniform(0.1, 0.2),
                            ];
                            lo = [lo[0] + shrink[0], lo[1] + shrink[1]];
                            hi = [hi[0] - shrink[0], hi[1] - shrink[1]];
                            y = y1;
                        }
                    } else {
                        b.cuboid([lo_x, base, lo_z], [hi_x, top, hi_z]);
                        if rng.next_f64() < 0.5 {
                            b.use_material(rooftop);
                            let (sx, sz) = ((hi_x - lo_x) * 0.3, (hi_z - lo_z) * 0.3);
                            let (cx, cz) = (
                                centre.0 + rng.uniform(-0.5, 0.5) * sx,
                                centre.1 + rng.uniform(-0.5, 0.5) * sz,
                            );
                            b.cuboid(
                                [cx - sx * 0.5, top, cz - sz * 0.5],
                                [cx + sx * 0.5, top + 0.04, cz + sz * 0.5],
                            );
                        }
                    }
                    b.use_material(own);
                }
            }
        }
    }
    b.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{Mesh, RayCaster};

    fn mesh(scene: &Scene) -> Mesh {
        let triangles =
            scene.faces.iter().map(|f| f.map(|i| scene.positions[i as usize])).collect();
        let colours = scene.face_material.iter().map(|&m| scene.materials[m as usize].1).collect();
        Mesh::untextured(triangles, colours)
    }

    /// Rays straight through the building along z on a fine grid: the walls stop most of them,
    /// but the window openings (front and back aligned) let some through; with no openings
    /// none would pass, with no walls all would.
    #[test]
    fn walls_have_openings() -> crate::test_support::TestResult<()> {
        let caster = RayCaster::new(&mesh(&city_building()))?;
        let (mut through, mut total) = (0, 0);
        for j in 0..60 {
            for i in 0..60 {
                let x = -0.79 + 1.58 * (f64::from(i) + 0.5) / 60.0;
                let y = -0.99 + 1.78 * (f64::from(j) + 0.5) / 60.0;
                let (x, y) = (x as f32, y as f32);
                total += 1;
                if !caster.segment_blocked([x, y, -1.5], [x, y, 1.5]) {
                    through += 1;
                }
            }
        }
        assert!(through > total / 50 && through < total / 2, "{through} of {total} rays pass");
        Ok(())
    }

    /// Looking down on the city: the ground between blocks, many roof heights, nothing above
    /// y = 1; every building has its own material.
    #[test]
    fn the_city_has_streets_and_varied_heights() -> crate::test_support::TestResult<()> {
        let scene = city(1);
        let caster = RayCaster::new(&mesh(&scene))?;
        let mut heights = std::collections::BTreeSet::new();
        let mut ground = 0;
        for j in 0..100 {
            for i in 0..100 {
                let x = -0.99 + 1.98 * (f64::from(i) + 0.5) / 100.0;
                let z = -0.99 + 1.98 * (f64::from(j) + 0.5) / 100.0;
                let hit = caster.first_hit([x as f32, 2.0, z as f32], [0.0, -1.0, 0.0], 4.0);
                assert!(hit.is_some(), "the ground has a hole at {x} {z}");
                if let Some((t, _)) = hit {
                    let y = 2.0 - t;
                    assert!((-1.0 - 1e-4..=1.0).contains(&y), "{y}");
                    if y < -0.999 {
                        ground += 1;
                    } else {
                        heights.insert((y * 100.0).round() as i32);
                    }
                }
            }
        }
        assert!(ground > 1000 && ground < 8000, "{ground} of 10000 columns see the ground");
        assert!(heights.len() > 25, "{} distinct roof heights", heights.len());
        let buildings = scene.materials.iter().filter(|(n, _)| n.starts_with("building-")).count();
        assert!(buildings >= 25, "{buildings} buildings");
        Ok(())
    }
}
