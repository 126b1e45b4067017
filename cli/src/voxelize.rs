//! Binary surface voxelization of a triangle mesh into a sparse grid with initial extinction.
//!
//! Only voxels a triangle touches are occupied (closed solids are not filled), so the grid costs
//! `O(n^2)` voxels for a surface rather than `O(n^3)`. Each occupied voxel then gets the
//! paper's initial guess (Vicini et al. 2021, step 3): the extinction that makes a homogeneous
//! exponential voxel block as many random chords as the triangles inside it do, and the mean
//! colour the chords see.

use anyhow::{bail, Result};
use nonexp_simd::grid::{ChannelKind, GridBuilder, SparseGrid};
use nonexp_simd::scenes::SplitMix64;
use rayon::prelude::*;

use crate::mesh::{Mesh, RayCaster};

/// Where the `n^3` grid sits in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub origin: [f32; 3],
    pub voxel_size: f32,
    pub resolution: u32,
}

/// Fraction of the largest extent left empty on each side at high resolutions.
pub const MARGIN_FRACTION: f64 = 0.02;
/// Empty margin in voxels on each side at resolutions of 8 and more, when larger than
/// [`MARGIN_FRACTION`]. A half-integer keeps axis-aligned extreme faces (walls, floors, a box's
/// sides) in the middle of a voxel layer instead of on a voxel plane, where a closed-box test
/// would occupy the layers on both sides.
pub const MARGIN_VOXELS: f64 = 1.5;

/// A cube around the centre of `bounds` with edge `extent * (1 + 2 m)`, `extent` the largest
/// side of the bounds and `m` the margin fraction: `max(2%, 1.5 voxels)` for `n >= 8`, else 2%.
/// Flat bounds still get a cube; bounds that are a single point get a unit extent.
pub fn placement(bounds: ([f32; 3], [f32; 3]), n: u32) -> Placement {
    let (lo, hi) = bounds;
    let centre: [f64; 3] = std::array::from_fn(|a| 0.5 * (f64::from(lo[a]) + f64::from(hi[a])));
    let mut extent = (0..3).map(|a| f64::from(hi[a]) - f64::from(lo[a])).fold(0.0, f64::max);
    if !(extent > 0.0 && extent.is_finite()) {
        extent = 1.0;
    }
    let n = n.max(1);
    let m = if n >= 8 { MARGIN_FRACTION.max(MARGIN_VOXELS / (f64::from(n) - 2.0 * MARGIN_VOXELS)) } else { MARGIN_FRACTION };
    let edge = extent * (1.0 + 2.0 * m);
    Placement {
        origin: centre.map(|c| (c - 0.5 * edge) as f32),
        voxel_size: (edge / f64::from(n)) as f32,
        resolution: n,
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Whether the triangle and the closed box (centre, half extents) share a point: the
/// separating-axis test of Akenine-Möller ("Fast 3D triangle-box overlap testing", 2001) over
/// the 3 box axes, the triangle's normal and the 9 cross products of box axes and edges.
/// Touching counts as overlap. Computed in f64: differences and products of f32 inputs are then
/// exact or nearly so, which is what decides the touching cases.
#[allow(dead_code)] // library API, used by the tests
pub fn triangle_box_overlap(tri: &[[f32; 3]; 3], box_centre: [f32; 3], half: [f32; 3]) -> bool {
    let t = tri.map(|p| p.map(f64::from));
    overlap(&t, box_centre.map(f64::from), half.map(f64::from))
}

/// [`triangle_box_overlap`] on f64 input.
fn overlap(tri: &[[f64; 3]; 3], c: [f64; 3], h: [f64; 3]) -> bool {
    let v = tri.map(|p| sub(p, c));
    // Box axes: the triangle's bounds against the box.
    for a in 0..3 {
        let lo = v[0][a].min(v[1][a]).min(v[2][a]);
        let hi = v[0][a].max(v[1][a]).max(v[2][a]);
        if lo > h[a] || hi < -h[a] {
            return false;
        }
    }
    let edges = [sub(v[1], v[0]), sub(v[2], v[1]), sub(v[0], v[2])];
    let separates = |axis: [f64; 3]| {
        let p = v.map(|q| dot(axis, q));
        let r = h[0] * axis[0].abs() + h[1] * axis[1].abs() + h[2] * axis[2].abs();
        p[0].min(p[1]).min(p[2]) > r || p[0].max(p[1]).max(p[2]) < -r
    };
    // Edge x box-axis cross products (a zero axis never separates).
    for e in &edges {
        for a in 0..3 {
            let mut unit = [0.0; 3];
            unit[a] = 1.0;
            if separates(cross(unit, *e)) {
                return false;
            }
        }
    }
    // The triangle's plane (a zero normal for degenerate triangles never separates, and the
    // tests above are complete for segments and points).
    !separates(cross(edges[0], edges[1]))
}

/// The voxels triangle `tri` (in voxel coordinates, voxel `(i, j, k)` = `[i, i+1] x ...`)
/// touches, as `(key, tri_index)` pairs pushed onto `out`.
fn triangle_voxels(q: &[[f64; 3]; 3], n: u32, key: impl Fn(u32, u32, u32) -> u64, out: &mut Vec<u64>) {
    let nf = f64::from(n);
    let mut lo = [0i64; 3];
    let mut hi = [0i64; 3];
    for a in 0..3 {
        let mn = q[0][a].min(q[1][a]).min(q[2][a]);
        let mx = q[0][a].max(q[1][a]).max(q[2][a]);
        if !(mn <= nf && mx >= 0.0) {
            return; // outside the grid, or NaN
        }
        // Closed voxel boxes: voxel i touches [mn, mx] iff i <= mx and i + 1 >= mn.
        lo[a] = ((mn.ceil() - 1.0).max(0.0)) as i64;
        hi[a] = (mx.floor().min(nf - 1.0)) as i64;
        if lo[a] > hi[a] {
            return;
        }
    }
    let normal = cross(sub(q[1], q[0]), sub(q[2], q[0]));
    // Sweep the two axes the triangle spreads over most; along the third (the normal's dominant
    // axis) only the few voxels the plane passes through in that column are tested.
    let d = (0..3).fold(0, |best, a| if normal[a].abs() > normal[best].abs() { a } else { best });
    let (u, w) = ((d + 1) % 3, (d + 2) % 3);
    let offset = dot(normal, q[0]);
    let flat = normal[d] == 0.0 || !normal[d].is_finite();
    let half = [0.5; 3];
    for iu in lo[u]..=hi[u] {
        for iw in lo[w]..=hi[w] {
            let (mut k0, mut k1) = (lo[d], hi[d]);
            if !flat {
                let mut zmin = f64::INFINITY;
                let mut zmax = f64::NEG_INFINITY;
                for (cu, cw) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)] {
                    let z = (offset - normal[u] * (iu as f64 + cu) - normal[w] * (iw as f64 + cw)) / normal[d];
                    zmin = zmin.min(z);
                    zmax = zmax.max(z);
                }
                // One voxel of slack on each side absorbs rounding; the exact test decides.
                k0 = k0.max(zmin.ceil() as i64 - 2);
                k1 = k1.min(zmax.floor() as i64 + 1);
            }
            for id in k0..=k1 {
                let mut cell = [0i64; 3];
                cell[u] = iu;
                cell[w] = iw;
                cell[d] = id;
                let centre = cell.map(|c| c as f64 + 0.5);
                if overlap(q, centre, half) {
                    out.push(key(cell[0] as u32, cell[1] as u32, cell[2] as u32));
                }
            }
        }
    }
}

/// Each occupied voxel's key `(i n + j) n + k` with the lowest index of a triangle touching it,
/// sorted by key.
pub(crate) fn occupied_with_triangle(mesh: &Mesh, p: &Placement) -> Vec<(u32, u32)> {
    let n = p.resolution;
    let o = p.origin.map(f64::from);
    let s = f64::from(p.voxel_size);
    let nn = u64::from(n);
    let mut pairs: Vec<u64> = mesh
        .triangles
        .par_iter()
        .enumerate()
        .flat_map_iter(|(t, tri)| {
            let q = tri.map(|v| std::array::from_fn(|a| (f64::from(v[a]) - o[a]) / s));
            let mut out = Vec::new();
            let key = |i: u32, j: u32, k: u32| ((u64::from(i) * nn + u64::from(j)) * nn + u64::from(k)) << 32 | t as u64;
            triangle_voxels(&q, n, key, &mut out);
            out
        })
        .collect();
    pairs.par_sort_unstable();
    pairs.dedup_by_key(|v| *v >> 32);
    pairs.into_iter().map(|v| ((v >> 32) as u32, v as u32)).collect()
}

fn unkey(key: u32, n: u32) -> [u32; 3] {
    [key / (n * n), (key / n) % n, key % n]
}

/// Every voxel whose closed box overlaps a triangle, sorted (by `i`, then `j`, then `k`),
/// without duplicates.
#[allow(dead_code)] // library API, used by the tests
pub fn occupied_voxels(mesh: &Mesh, p: &Placement) -> Vec<[u32; 3]> {
    occupied_with_triangle(mesh, p).into_iter().map(|(key, _)| unkey(key, p.resolution)).collect()
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VoxelizeOptions {
    /// Random chords per voxel for the initial extinction and albedo.
    pub rays_per_voxel: u32,
    pub seed: u64,
}

impl Default for VoxelizeOptions {
    fn default() -> Self {
        VoxelizeOptions { rays_per_voxel: 64, seed: 1 }
    }
}

/// What the random chords of one voxel found.
struct VoxelEstimate {
    sigma_t: f32,
    albedo: [f32; 3],
}

/// The initial extinction from the fraction of unblocked chords, clamped so that a voxel every
/// chord crosses stays finite and a voxel no chord hit (it only grazes a triangle) keeps a small
/// positive extinction and so stays occupied.
pub fn initial_sigma(unblocked: u32, rays: u32, voxel_size: f64) -> f64 {
    let r = f64::from(rays.max(1));
    let v = (f64::from(unblocked) / r).clamp(0.5 / r, 1.0 - 0.5 / r);
    -v.ln() / voxel_size
}

/// Random chords through voxel `cell`: uniform point in the box, uniform direction, the line
/// clipped to the box. One closest-hit query per chord answers both "blocked?" and "which
/// colour?".
fn estimate(
    mesh: &Mesh,
    caster: &RayCaster,
    p: &Placement,
    cell: [u32; 3],
    key: u32,
    fallback_triangle: u32,
    options: &VoxelizeOptions,
) -> VoxelEstimate {
    let s = f64::from(p.voxel_size);
    let lo: [f64; 3] = std::array::from_fn(|a| f64::from(p.origin[a]) + s * f64::from(cell[a]));
    let hi: [f64; 3] = std::array::from_fn(|a| f64::from(p.origin[a]) + s * f64::from(cell[a] + 1));
    let mut rng = SplitMix64::new(options.seed ^ SplitMix64::new(u64::from(key)).next_u64());
    let mut unblocked = 0u32;
    let mut colour = [0.0f64; 3];
    let mut hits = 0u32;
    for _ in 0..options.rays_per_voxel {
        let x: [f64; 3] = std::array::from_fn(|a| rng.uniform(lo[a], hi[a]));
        let z = rng.uniform(-1.0, 1.0);
        let phi = rng.uniform(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        let d = [r * phi.cos(), r * phi.sin(), z];
        let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
        for a in 0..3 {
            if d[a] != 0.0 {
                let (ta, tb) = ((lo[a] - x[a]) / d[a], (hi[a] - x[a]) / d[a]);
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        let a: [f32; 3] = std::array::from_fn(|i| (x[i] + t0 * d[i]) as f32);
        let b: [f32; 3] = std::array::from_fn(|i| (x[i] + t1 * d[i]) as f32);
        let dir = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        match caster.first_hit(a, dir, 1.0) {
            Some((_, tri)) => {
                hits += 1;
                let c = mesh.colours.get(tri as usize).copied().unwrap_or(crate::mesh::DEFAULT_COLOUR);
                for (acc, v) in colour.iter_mut().zip(c) {
                    *acc += f64::from(v);
                }
            }
            None => unblocked += 1,
        }
    }
    let albedo = if hits > 0 {
        colour.map(|c| (c / f64::from(hits)) as f32)
    } else {
        mesh.colours.get(fallback_triangle as usize).copied().unwrap_or(crate::mesh::DEFAULT_COLOUR)
    };
    let sigma = initial_sigma(unblocked, options.rays_per_voxel, s) as f32;
    VoxelEstimate { sigma_t: sigma.max(f32::MIN_POSITIVE), albedo }
}

/// The surface voxelization with initial `sigma_t`, `gamma = 1` (stored once) and albedo.
///
/// Albedo is the mean `Kd` of the first triangle each chord hits inside the voxel; a voxel no
/// chord hit takes the colour of the lowest-numbered triangle touching it. Every voxel seeds
/// its own generator from `(seed, voxel index)`, so the result does not depend on the number of
/// threads. `progress` is called with the number of voxels just finished.
#[allow(dead_code)] // library API (nonexp fit, tests); the command sizes its progress bar first
pub fn voxelize(
    mesh: &Mesh,
    caster: &RayCaster,
    p: &Placement,
    options: &VoxelizeOptions,
    progress: impl Fn(u64) + Sync,
) -> Result<SparseGrid> {
    voxelize_occupied(mesh, caster, p, &occupied_with_triangle(mesh, p), options, progress)
}

/// [`voxelize`] given the output of [`occupied_with_triangle`] (so that a caller can size a
/// progress bar first).
pub(crate) fn voxelize_occupied(
    mesh: &Mesh,
    caster: &RayCaster,
    p: &Placement,
    voxels: &[(u32, u32)],
    options: &VoxelizeOptions,
    progress: impl Fn(u64) + Sync,
) -> Result<SparseGrid> {
    if options.rays_per_voxel == 0 {
        bail!("voxelize: rays per voxel must be at least 1");
    }
    let n = p.resolution;
    let estimates: Vec<VoxelEstimate> = voxels
        .par_chunks(256)
        .flat_map_iter(|chunk| {
            let out: Vec<VoxelEstimate> = chunk
                .iter()
                .map(|&(key, tri)| estimate(mesh, caster, p, unkey(key, n), key, tri, options))
                .collect();
            progress(chunk.len() as u64);
            out
        })
        .collect();
    let mut builder = GridBuilder::new(n)?;
    for (&(key, _), e) in voxels.iter().zip(&estimates) {
        let [i, j, k] = unkey(key, n);
        builder.insert(i, j, k, e.sigma_t, 1.0);
    }
    let mut grid = builder.build().with_placement(p.origin, p.voxel_size)?;
    if grid.occupied_voxels() as usize != voxels.len() {
        bail!("voxelize: {} voxels found but {} stored", voxels.len(), grid.occupied_voxels());
    }
    let mut albedo = vec![[0.0f32; 3]; voxels.len()];
    for (&(key, _), e) in voxels.iter().zip(&estimates) {
        let [i, j, k] = unkey(key, n);
        if let Some(slot) = grid.slot(i, j, k).and_then(|s| albedo.get_mut(s as usize)) {
            *slot = e.albedo;
        }
    }
    for (c, kind) in [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB].into_iter().enumerate() {
        grid.add_channel(kind, albedo.iter().map(|a| a[c]).collect())?;
    }
    Ok(grid)
}
