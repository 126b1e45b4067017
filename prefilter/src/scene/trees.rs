//! `trees`: aggregate geometry, the case the non-exponential model is for: tens of thousands
//! of small, randomly oriented leaves whose coverage inside a voxel is correlated (clumped in
//! crowns) rather than uniformly random, around closed opaque trunks and branches.

use nonexp_core::rng::SplitMix64;

use super::builder::{add, basis, scale, Builder, V3};
use super::Scene;
use crate::vec3::random_unit;

/// Leaves in the whole scene, shared between the crowns by volume.
const LEAVES: f64 = 40_000.0;
const TREES: usize = 5;

enum Crown {
    /// Centre and radii.
    Ellipsoid { centre: V3, radii: V3 },
    /// Centre of the base disc, base radius, apex height.
    Cone { base: V3, radius: f64, apex: f64 },
}

impl Crown {
    fn volume(&self) -> f64 {
        match self {
            Crown::Ellipsoid { radii, .. } => {
                4.0 / 3.0 * std::f64::consts::PI * radii[0] * radii[1] * radii[2]
            }
            Crown::Cone { base, radius, apex } => {
                std::f64::consts::PI * radius * radius * (apex - base[1]) / 3.0
            }
        }
    }

    /// A uniform point inside (rejection from the bounding box).
    fn sample(&self, rng: &mut SplitMix64) -> V3 {
        loop {
            let q = [rng.uniform(-1.0, 1.0), rng.uniform(0.0, 1.0), rng.uniform(-1.0, 1.0)];
            match self {
                Crown::Ellipsoid { centre, radii } => {
                    let y = 2.0 * q[1] - 1.0;
                    if q[0] * q[0] + y * y + q[2] * q[2] <= 1.0 {
                        return [
                            centre[0] + radii[0] * q[0],
                            centre[1] + radii[1] * y,
                            centre[2] + radii[2] * q[2],
                        ];
                    }
                }
                Crown::Cone { base, radius, apex } => {
                    if q[0] * q[0] + q[2] * q[2] <= (1.0 - q[1]) * (1.0 - q[1]) {
                        return [
                            base[0] + radius * q[0],
                            base[1] + (apex - base[1]) * q[1],
                            base[2] + radius * q[2],
                        ];
                    }
                }
            }
        }
    }
}

/// Tree bases on the ground, at least `spacing` apart (rejection; fewer if it cannot fit).
fn bases(rng: &mut SplitMix64, spacing: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for _ in 0..1000 {
        if out.len() == TREES {
            break;
        }
        let p = (rng.uniform(-0.58, 0.58), rng.uniform(-0.58, 0.58));
        if out.iter().all(|q| (p.0 - q.0).powi(2) + (p.1 - q.1).powi(2) >= spacing * spacing) {
            out.push(p);
        }
    }
    out
}

/// A branch from `start` along azimuth `azimuth` and elevation `elevation`.
fn branch(b: &mut Builder, start: V3, azimuth: f64, elevation: f64, length: f64, radius: f64) {
    let dir = [azimuth.cos() * elevation.cos(), elevation.sin(), azimuth.sin() * elevation.cos()];
    b.frustum(start, add(start, scale(dir, length)), radius, radius * 0.4, 6);
}

/// Five trees on a ground quad over `[-1, 1]^2` (y = -1): broadleaves (ellipsoid crowns,
/// branches splaying upwards) and at least one conifer (cone crown, whorls of branches); 40k
/// leaves, each a small equilateral triangle with a uniformly random orientation.
pub fn trees(seed: u64) -> Scene {
    let mut rng = SplitMix64::new(seed);
    let mut b = Builder::new();
    b.material("ground", [0.3, 0.33, 0.18]);
    b.quad([-1.0, -1.0, -1.0], [-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [1.0, -1.0, -1.0]);
    let bark = b.material("bark", [0.33, 0.22, 0.12]);
    let leaf = [
        b.material("leaf-0", [0.12, 0.42, 0.08]),
        b.material("leaf-1", [0.2, 0.55, 0.1]),
        b.material("leaf-2", [0.3, 0.6, 0.15]),
        b.material("leaf-3", [0.08, 0.32, 0.06]),
    ];
    let needle =
        [b.material("needle-0", [0.05, 0.25, 0.1]), b.material("needle-1", [0.1, 0.32, 0.14])];
    let deg = std::f64::consts::PI / 180.0;
    let mut crowns = Vec::new();
    for (t, (x, z)) in bases(&mut rng, 0.55).into_iter().enumerate() {
        let height = rng.uniform(1.35, 1.85);
        let conifer = t == 0 || rng.next_f64() < 0.25;
        b.use_material(bark);
        if conifer {
            let apex = -1.0 + height;
            let base = [x, -1.0 + 0.25 * height, z];
            let radius = rng.uniform(0.26, 0.36);
            b.frustum([x, -1.0, z], [x, apex - 0.08 * height, z], 0.04, 0.012, 10);
            for whorl in 0..4 {
                let f = (f64::from(whorl) + 0.5) / 4.0 * 0.8;
                let y = base[1] + (apex - base[1]) * f;
                let reach = radius * (1.0 - f) * 0.85;
                let turn = rng.uniform(0.0, std::f64::consts::TAU);
                for k in 0..4 {
                    let azimuth = turn + f64::from(k) * std::f64::consts::FRAC_PI_2;
                    branch(&mut b, [x, y, z], azimuth, rng.uniform(-10.0, 5.0) * deg, reach, 0.012);
                }
            }
            crowns.push((Crown::Cone { base, radius, apex }, true));
        } else {
            let radii = [rng.uniform(0.28, 0.4), rng.uniform(0.3, 0.4), rng.uniform(0.28, 0.4)];
            let centre = [x, -1.0 + height - radii[1], z];
            b.frustum([x, -1.0, z], centre, 0.045, 0.028, 10);
            let count = 5 + rng.next_u64() % 3;
            for _ in 0..count {
                let start = [x, centre[1] - rng.uniform(0.0, 0.6) * radii[1], z];
                let azimuth = rng.uniform(0.0, std::f64::consts::TAU);
                let elevation = rng.uniform(20.0, 55.0) * deg;
                branch(&mut b, start, azimuth, elevation, 0.75 * radii[0], 0.018);
            }
            crowns.push((Crown::Ellipsoid { centre, radii }, false));
        }
    }
    let total: f64 = crowns.iter().map(|(c, _)| c.volume()).sum();
    for (crown, conifer) in &crowns {
        let count = (LEAVES * crown.volume() / total).round() as u32;
        for _ in 0..count {
            let p = crown.sample(&mut rng);
            let (u, v) = basis(random_unit(&mut rng));
            let size = if *conifer { rng.uniform(0.014, 0.022) } else { rng.uniform(0.018, 0.03) };
            let turn = rng.uniform(0.0, std::f64::consts::TAU);
            let corner = |k: f64| {
                let a = turn + k * std::f64::consts::TAU / 3.0;
                add(p, add(scale(u, size * a.cos()), scale(v, size * a.sin())))
            };
            let shade = rng.next_u64() as usize;
            b.use_material(if *conifer {
                needle[shade % needle.len()]
            } else {
                leaf[shade % leaf.len()]
            });
            b.tri(corner(0.0), corner(1.0), corner(2.0));
        }
    }
    b.finish()
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;
    use crate::scene::tests::{area, corners};

    #[test]
    fn many_small_green_leaves_and_brown_wood() {
        for seed in [1, 2, 3] {
            let scene = trees(seed);
            let mut count: BTreeMap<&str, usize> = BTreeMap::new();
            for (f, &m) in scene.face_material.iter().enumerate() {
                let (name, kd) = &scene.materials[m as usize];
                let kind = name.split('-').next().unwrap_or_default();
                *count.entry(kind).or_default() += 1;
                if kind == "leaf" || kind == "needle" {
                    assert!(kd[1] > kd[0] && kd[1] > kd[2], "{name} is not green");
                    assert!(area(corners(&scene, f)) < 0.002, "leaf {f} is not small");
                }
                if kind == "bark" {
                    assert!(kd[0] > kd[1] && kd[1] > kd[2], "{name} is not brown");
                }
            }
            let leaves =
                count.get("leaf").copied().unwrap_or(0) + count.get("needle").copied().unwrap_or(0);
            assert!((20_000..=60_000).contains(&leaves), "seed {seed}: {leaves} leaves");
            assert!(count.get("bark").copied().unwrap_or(0) > 200, "seed {seed}: {count:?}");
            assert!(count.contains_key("needle"), "seed {seed}: no conifer");
        }
    }

    /// Random orientation: the leaf normals' mean is near zero and every axis has its share.
    #[test]
    fn leaves_face_every_way() {
        let scene = trees(1);
        let mut sum = [0.0f64; 3];
        let mut abs = [0.0f64; 3];
        let mut n = 0.0;
        for (f, &m) in scene.face_material.iter().enumerate() {
            if !scene.materials[m as usize].0.starts_with("leaf") {
                continue;
            }
            let t = corners(&scene, f);
            let e1 = super::super::builder::sub(t[1], t[0]);
            let e2 = super::super::builder::sub(t[2], t[0]);
            let normal = super::super::builder::normalize(super::super::builder::cross(e1, e2));
            for a in 0..3 {
                sum[a] += normal[a];
                abs[a] += normal[a].abs();
            }
            n += 1.0;
        }
        for a in 0..3 {
            assert!((sum[a] / n).abs() < 0.03, "axis {a}: mean {}", sum[a] / n);
            // E|n_a| = 1/2 for uniform directions.
            assert!((abs[a] / n - 0.5).abs() < 0.03, "axis {a}: mean |n| {}", abs[a] / n);
        }
    }
}
