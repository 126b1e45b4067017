//! Binary surface voxelization of a triangle mesh into a sparse grid with initial extinction.
//!
//! Only voxels a triangle touches are occupied (closed solids are not filled), so the grid costs
//! `O(n^2)` voxels for a surface rather than `O(n^3)`. Each occupied voxel then gets the
//! paper's initial guess (Vicini et al. 2021, step 3): the extinction that makes a homogeneous
//! exponential voxel block as many random chords as the triangles inside it do, and the mean
//! colour the chords see.

use crate::error::{Error, Result};
use nonexp_core::rng::SplitMix64;
use nonexp_grid::{ChannelKind, GridBuilder, SparseGrid, SGGX_CHANNELS};
use nonexp_simd::sggx::projected_area;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering};

use crate::mesh::{Mesh, RayCaster};
use crate::split_plane::{self, Hit};
use crate::vec3::{cross, dot, sub};
use crate::visible_albedo;
use crate::voxel_class::VoxelClass;
pub use crate::voxel_class::ISOTROPIC_SGGX;
use nonexp_grid::SplitPlane;

/// Where the `n^3` grid sits in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// World position of the grid's minimum corner.
    pub origin: [f32; 3],
    /// Edge of one cubic voxel, world units.
    pub voxel_size: f32,
    /// Voxels along each axis, the `n` of `n^3`.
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
    let m = if n >= 8 {
        MARGIN_FRACTION.max(MARGIN_VOXELS / (f64::from(n) - 2.0 * MARGIN_VOXELS))
    } else {
        MARGIN_FRACTION
    };
    let edge = extent * (1.0 + 2.0 * m);
    Placement {
        origin: centre.map(|c| (c - 0.5 * edge) as f32),
        voxel_size: (edge / f64::from(n)) as f32,
        resolution: n,
    }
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

/// Triangle `tri` in the voxel coordinates of `p` (voxel `(i, j, k)` = `[i, i+1] x ...`).
pub(crate) fn voxel_coordinates(tri: &[[f32; 3]; 3], p: &Placement) -> [[f64; 3]; 3] {
    let o = p.origin.map(f64::from);
    let s = f64::from(p.voxel_size);
    tri.map(|v| std::array::from_fn(|a| (f64::from(v[a]) - o[a]) / s))
}

/// The range of voxels `lo..=hi` the bounds of triangle `q` (in voxel coordinates) touch in an
/// `n^3` grid, and the axis its normal points along most; `None` outside the grid or for NaN.
pub(crate) fn voxel_range(q: &[[f64; 3]; 3], n: u32) -> Option<([i64; 3], [i64; 3], usize)> {
    let nf = f64::from(n);
    let mut lo = [0i64; 3];
    let mut hi = [0i64; 3];
    for a in 0..3 {
        let mn = q[0][a].min(q[1][a]).min(q[2][a]);
        let mx = q[0][a].max(q[1][a]).max(q[2][a]);
        if !(mn <= nf && mx >= 0.0) {
            return None;
        }
        // Closed voxel boxes: voxel i touches [mn, mx] iff i <= mx and i + 1 >= mn.
        lo[a] = ((mn.ceil() - 1.0).max(0.0)) as i64;
        hi[a] = (mx.floor().min(nf - 1.0)) as i64;
        if lo[a] > hi[a] {
            return None;
        }
    }
    let normal = cross(sub(q[1], q[0]), sub(q[2], q[0]));
    let d = (0..3).fold(0, |best, a| if normal[a].abs() > normal[best].abs() { a } else { best });
    Some((lo, hi, d))
}

/// The voxels triangle `q` (in voxel coordinates) touches, as `key(i, j, k)` pushed onto `out`.
pub(crate) fn triangle_voxels(
    q: &[[f64; 3]; 3],
    n: u32,
    key: impl Fn(u32, u32, u32) -> u64,
    out: &mut Vec<u64>,
) {
    let Some((lo, hi, d)) = voxel_range(q, n) else { return };
    let normal = cross(sub(q[1], q[0]), sub(q[2], q[0]));
    // Sweep the two axes the triangle spreads over most; along the third (the normal's dominant
    // axis) only the few voxels the plane passes through in that column are tested.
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
                    let z = (offset - normal[u] * (iu as f64 + cu) - normal[w] * (iw as f64 + cw))
                        / normal[d];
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
/// sorted by key. Unbounded: the occupancy module's bounded version refuses meshes whose
/// triangles lie over one another by the hundred.
pub fn occupied_with_triangle(mesh: &Mesh, p: &Placement) -> Vec<(u32, u32)> {
    dense_pass(mesh, p, &|_| {})
}

/// Triangles per progress step of [`dense_pass`].
const CHUNK: usize = 4096;

/// Each occupied voxel's key `(i n + j) n + k` with the lowest index of a triangle touching it,
/// sorted by key. `progress` is called with the number of triangles just done.
pub(crate) fn dense_pass(
    mesh: &Mesh,
    p: &Placement,
    progress: &(dyn Fn(u64) + Sync),
) -> Vec<(u32, u32)> {
    let n = u64::from(p.resolution);
    let cells = (n * n * n) as usize;
    let lowest: Vec<AtomicU32> = (0..cells).map(|_| AtomicU32::new(u32::MAX)).collect();
    mesh.triangles.par_chunks(CHUNK).enumerate().for_each(|(chunk, tris)| {
        let mut keys = Vec::new();
        for (i, tri) in tris.iter().enumerate() {
            let t = (chunk * CHUNK + i) as u32;
            keys.clear();
            let key = |i: u32, j: u32, k: u32| (u64::from(i) * n + u64::from(j)) * n + u64::from(k);
            triangle_voxels(&voxel_coordinates(tri, p), p.resolution, key, &mut keys);
            for &k in &keys {
                if let Some(l) = lowest.get(k as usize) {
                    l.fetch_min(t, Ordering::Relaxed);
                }
            }
        }
        progress(tris.len() as u64);
    });
    lowest
        .iter()
        .enumerate()
        .filter_map(|(key, l)| {
            let t = l.load(Ordering::Relaxed);
            (t != u32::MAX).then_some((key as u32, t))
        })
        .collect()
}

fn unkey(key: u32, n: u32) -> [u32; 3] {
    [key / (n * n), (key / n) % n, key % n]
}

/// Every voxel whose closed box overlaps a triangle, sorted (by `i`, then `j`, then `k`),
/// without duplicates.
pub fn occupied_voxels(mesh: &Mesh, p: &Placement) -> Vec<[u32; 3]> {
    occupied_with_triangle(mesh, p).into_iter().map(|(key, _)| unkey(key, p.resolution)).collect()
}

/// How [`voxelize`] builds the grid; the default stores SGGX matrices, splits no voxel and
/// takes the visible albedo.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct VoxelizeOptions {
    /// Random chords per voxel for the initial extinction, albedo and normal distribution.
    pub rays_per_voxel: u32,
    /// Keys each voxel's chords (with the voxel's index) and the exterior lines of the
    /// visible albedo: the same seed gives the same grid whatever the thread count.
    pub seed: u64,
    /// Store each voxel's SGGX matrix (direction-dependent extinction from the surface
    /// normals); without it extinction is isotropic.
    pub sggx: bool,
    /// Cut mixed-normal voxels in two ([`crate::split_plane`]), each part with its own
    /// extinction and normals: the grid of the `nonexp-split` model. Needs `sggx`.
    pub split: bool,
    /// Where a voxel's albedo comes from.
    pub albedo: AlbedoSource,
}

impl Default for VoxelizeOptions {
    fn default() -> Self {
        VoxelizeOptions {
            rays_per_voxel: 64,
            seed: 1,
            sggx: true,
            split: false,
            albedo: AlbedoSource::Visible,
        }
    }
}

/// Where a voxel's albedo comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum AlbedoSource {
    /// The mean colour the voxel's chords hit: every face inside the voxel alike.
    Chords,
    /// The colour the outside of the scene sees in the voxel ([`crate::visible_albedo`]), the
    /// chords' mean where it sees little: a hidden face does not tint what a viewer sees.
    #[default]
    Visible,
}

/// What the random chords of one voxel found.
struct VoxelEstimate {
    sigma_t: f32,
    albedo: [f32; 3],
    /// `E[n n^T]` over the normals the chords hit: `xx, yy, zz, xy, xz, yz`.
    sggx: [f32; 6],
    /// A mixed-normal voxel's cut (`sigma_t` and `sggx` above are then its first part's).
    split: Option<SecondPart>,
}

/// The plane of a split voxel, and its second part's `sigma_t` and SGGX matrix.
type SecondPart = (SplitPlane, f32, [f32; 6]);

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
    let mut normals = [0.0f64; 6];
    let mut directions = Vec::with_capacity(options.rays_per_voxel as usize);
    let mut hit_list: Vec<Hit> = Vec::new();
    for _ in 0..options.rays_per_voxel {
        let x: [f64; 3] = std::array::from_fn(|a| rng.uniform(lo[a], hi[a]));
        let z = rng.uniform(-1.0, 1.0);
        let phi = rng.uniform(0.0, std::f64::consts::TAU);
        let r = (1.0 - z * z).max(0.0).sqrt();
        let d = [r * phi.cos(), r * phi.sin(), z];
        directions.push(d);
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
            Some((t, tri)) => {
                hits += 1;
                let world: [f64; 3] =
                    std::array::from_fn(|i| f64::from(a[i]) + f64::from(t) * f64::from(dir[i]));
                if options.split {
                    if let Some(n) = mesh.triangles.get(tri as usize).and_then(unit_normal) {
                        let point = std::array::from_fn(|i| (world[i] - lo[i]) / s);
                        hit_list.push(Hit { point, normal: n });
                    }
                }
                let c = mesh.colour_at(tri, world);
                for (acc, v) in colour.iter_mut().zip(c) {
                    *acc += f64::from(v);
                }
                if let Some(n) = mesh.triangles.get(tri as usize).and_then(unit_normal) {
                    for (acc, v) in normals.iter_mut().zip([
                        n[0] * n[0],
                        n[1] * n[1],
                        n[2] * n[2],
                        n[0] * n[1],
                        n[0] * n[2],
                        n[1] * n[2],
                    ]) {
                        *acc += v;
                    }
                }
            }
            None => unblocked += 1,
        }
    }
    let albedo = if hits > 0 {
        colour.map(|c| (c / f64::from(hits)) as f32)
    } else {
        mesh.colour(fallback_triangle)
    };
    // Trace 1 by construction (unit normals); a voxel whose hits had no usable normal stays
    // isotropic.
    let trace = normals[0] + normals[1] + normals[2];
    let sggx: [f64; 6] =
        if trace > 0.0 { normals.map(|v| v / trace) } else { ISOTROPIC_SGGX.map(f64::from) };
    // sigma0 is the extinction the chords saw on average over their directions; the stored
    // sigma_t is the factor of the projected area, so divide by the chords' mean projected area.
    let sigma0 = initial_sigma(unblocked, options.rays_per_voxel, s);
    let sigma_for = |m: [f32; 6]| {
        let mean_area = match options.sggx {
            true => {
                directions
                    .iter()
                    .map(|&w| f64::from(projected_area(m, w.map(|c| c as f32))))
                    .sum::<f64>()
                    / directions.len().max(1) as f64
            }
            false => 1.0,
        };
        ((sigma0 / mean_area.max(1e-3)) as f32).max(f32::MIN_POSITIVE)
    };
    let sggx = sggx.map(|v| v as f32);
    let cut = (options.split && options.sggx && VoxelClass::of(sggx) == VoxelClass::MixedNormals)
        .then(|| split_plane::choose(&hit_list))
        .flatten();
    match cut {
        Some(cut) => {
            let [first, second] = cut.moments.map(|m| m.map(|v| v as f32));
            VoxelEstimate {
                sigma_t: sigma_for(first),
                albedo,
                sggx: first,
                split: Some((cut.plane, sigma_for(second), second)),
            }
        }
        None => VoxelEstimate { sigma_t: sigma_for(sggx), albedo, sggx, split: None },
    }
}

/// Unit normal of a triangle in f64; `None` if degenerate.
fn unit_normal(t: &[[f32; 3]; 3]) -> Option<[f64; 3]> {
    let p = t.map(|v| v.map(f64::from));
    let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
    let l = dot(n, n).sqrt();
    (l > 0.0 && l.is_finite()).then(|| n.map(|c| c / l))
}

/// The surface voxelization with initial `sigma_t`, `gamma = 1` (stored once) and albedo.
///
/// Albedo is the mean `Kd` of the first triangle each chord hits inside the voxel; a voxel no
/// chord hit takes the colour of the lowest-numbered triangle touching it. Every voxel seeds
/// its own generator from `(seed, voxel index)`, so the result does not depend on the number of
/// threads. `progress` is called with the number of voxels just finished.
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
pub fn voxelize_occupied(
    mesh: &Mesh,
    caster: &RayCaster,
    p: &Placement,
    voxels: &[(u32, u32)],
    options: &VoxelizeOptions,
    progress: impl Fn(u64) + Sync,
) -> Result<SparseGrid> {
    if options.rays_per_voxel == 0 {
        return Err(Error::Internal("voxelize: rays per voxel must be at least 1".to_string()));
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
    let (lo, hi) = mesh.bounds();
    let kept = Some(nonexp_grid::SceneBounds { lo, hi }).filter(nonexp_grid::SceneBounds::is_valid);
    let mut grid =
        builder.build().with_placement(p.origin, p.voxel_size)?.with_scene_bounds(kept)?;
    if grid.occupied_voxels() as usize != voxels.len() {
        return Err(Error::Internal(format!(
            "voxelize: {} voxels found but {} stored",
            voxels.len(),
            grid.occupied_voxels()
        )));
    }
    let mut albedo = vec![[0.0f32; 3]; voxels.len()];
    for (&(key, _), e) in voxels.iter().zip(&estimates) {
        let [i, j, k] = unkey(key, n);
        if let Some(slot) = grid.slot(i, j, k).and_then(|s| albedo.get_mut(s as usize)) {
            *slot = e.albedo;
        }
    }
    for (c, kind) in
        [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB].into_iter().enumerate()
    {
        grid.add_channel(kind, albedo.iter().map(|a| a[c]).collect())?;
    }
    if options.sggx {
        let mut sggx = vec![ISOTROPIC_SGGX; voxels.len()];
        for (&(key, _), e) in voxels.iter().zip(&estimates) {
            let [i, j, k] = unkey(key, n);
            if let Some(slot) = grid.slot(i, j, k).and_then(|s| sggx.get_mut(s as usize)) {
                *slot = e.sggx;
            }
        }
        for (c, kind) in SGGX_CHANNELS.into_iter().enumerate() {
            grid.add_channel(kind, sggx.iter().map(|m| m[c]).collect())?;
        }
    }
    let cuts: Vec<(u32, &SecondPart)> = voxels
        .iter()
        .zip(&estimates)
        .filter_map(|(&(key, _), e)| {
            let [i, j, k] = unkey(key, n);
            Some((grid.slot(i, j, k)?, e.split.as_ref()?))
        })
        .collect();
    if !cuts.is_empty() {
        grid = grid.split(cuts.iter().map(|(slot, c)| (*slot, c.0)).collect())?;
        // Second parts are numbered in slot order after the occupied voxels.
        let mut ordered = cuts;
        ordered.sort_by_key(|c| c.0);
        let mut sigma = grid.sigma_t().to_f32();
        sigma.truncate(grid.occupied_voxels() as usize);
        sigma.extend(ordered.iter().map(|c| c.1 .1));
        grid.set_channel(ChannelKind::SigmaT, sigma)?;
        for (c, kind) in SGGX_CHANNELS.into_iter().enumerate() {
            let Some(channel) = grid.channel(kind) else { continue };
            let mut values: Vec<f32> =
                (0..grid.occupied_voxels()).map(|slot| channel.at(slot)).collect();
            values.extend(ordered.iter().map(|cut| cut.1 .2[c]));
            grid.set_channel(kind, values)?;
        }
    }
    if options.albedo == AlbedoSource::Visible {
        let lines = u64::from(options.rays_per_voxel) * u64::from(grid.occupied_voxels());
        let hits = visible_albedo::exterior_hits(mesh, caster, &grid, lines, options.seed);
        let kinds = [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB];
        let channels = kinds.map(|k| grid.channel(k).cloned());
        let prior: Vec<[f32; 3]> = (0..grid.payload_slots())
            .map(|slot| channels.each_ref().map(|c| c.as_ref().map_or(0.0, |c| c.at(slot))))
            .collect();
        let albedo = hits.mean_with_prior(&prior, visible_albedo::CHORD_PRIOR_HITS);
        for (c, kind) in kinds.into_iter().enumerate() {
            grid.set_channel(kind, albedo.iter().map(|a| a[c]).collect())?;
        }
    }
    Ok(grid)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::DEFAULT_COLOUR;
    use crate::test_support::{ensure, TestResult};

    // ---------------------------------------------------------------------------------------
    // Reference for the overlap test: Sutherland-Hodgman clipping of the triangle against the
    // six planes of the box. The clipped polygon is non-empty exactly when they share a point.

    fn clip(poly: &[[f64; 3]], axis: usize, bound: f64, keep_below: bool) -> Vec<[f64; 3]> {
        let inside = |p: &[f64; 3]| if keep_below { p[axis] <= bound } else { p[axis] >= bound };
        let cut = |p: &[f64; 3], q: &[f64; 3]| {
            let t = (bound - p[axis]) / (q[axis] - p[axis]);
            let mut r: [f64; 3] = std::array::from_fn(|a| p[a] + t * (q[a] - p[a]));
            r[axis] = bound;
            r
        };
        let mut out = Vec::new();
        for (i, cur) in poly.iter().enumerate() {
            let prev = &poly[(i + poly.len() - 1) % poly.len()];
            match (inside(prev), inside(cur)) {
                (true, true) => out.push(*cur),
                (false, true) => {
                    out.push(cut(prev, cur));
                    out.push(*cur);
                }
                (true, false) => out.push(cut(prev, cur)),
                (false, false) => {}
            }
        }
        out
    }

    fn clipped_nonempty(tri: &[[f64; 3]; 3], c: [f64; 3], h: [f64; 3]) -> bool {
        let mut poly = tri.to_vec();
        for a in 0..3 {
            poly = clip(&poly, a, c[a] + h[a], true);
            poly = clip(&poly, a, c[a] - h[a], false);
            if poly.is_empty() {
                return false;
            }
        }
        true
    }

    /// A point of the triangle inside the closed box proves overlap.
    fn sampled_point_inside(tri: &[[f64; 3]; 3], c: [f64; 3], h: [f64; 3]) -> bool {
        let steps = 24;
        for a in 0..=steps {
            for b in 0..=steps - a {
                let (u, v) = (f64::from(a) / f64::from(steps), f64::from(b) / f64::from(steps));
                let p: [f64; 3] = std::array::from_fn(|k| {
                    tri[0][k] + u * (tri[1][k] - tri[0][k]) + v * (tri[2][k] - tri[0][k])
                });
                if (0..3).all(|k| (p[k] - c[k]).abs() <= h[k]) {
                    return true;
                }
            }
        }
        false
    }

    fn to_f32(v: [f64; 3]) -> [f32; 3] {
        v.map(|x| x as f32)
    }

    /// A random triangle; every fourth is degenerate (a segment or a point).
    fn random_triangle(rng: &mut SplitMix64, snap: bool, spread: f64) -> [[f64; 3]; 3] {
        let mut coord = || {
            let x = rng.uniform(-spread, spread);
            if snap {
                (x * 4.0).round() / 4.0
            } else {
                (x as f32) as f64
            }
        };
        let mut t: [[f64; 3]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| coord()));
        match rng.next_u64() % 8 {
            0 => t[2] = t[0],
            1 => t[2] = std::array::from_fn(|a| t[0][a] + 2.0 * (t[1][a] - t[0][a])),
            2 => {
                t[1] = t[0];
                t[2] = t[0];
            }
            3 => {
                // Axis-aligned: all three corners in one plane normal to an axis.
                let a = (rng.next_u64() % 3) as usize;
                t[1][a] = t[0][a];
                t[2][a] = t[0][a];
            }
            _ => {}
        }
        t
    }

    #[test]
    fn overlap_matches_clipping_on_snapped_cases_including_touching(
    ) -> crate::test_support::TestResult {
        // Quarter-integer coordinates against boxes with quarter-integer faces: many triangles
        // touch a face, edge or corner exactly. Every such distance between triangle and box is
        // 0 or far above 1e-9, so clipping against the box grown by 1e-9 is an exact reference
        // whatever its rounding.
        let mut rng = SplitMix64::new(7);
        let (mut yes, mut no, mut touching) = (0, 0, 0);
        for case in 0..60_000 {
            let tri = random_triangle(&mut rng, true, 2.0);
            let c = std::array::from_fn(|_| (rng.uniform(-1.0, 1.0) * 4.0).round() / 4.0);
            let h = std::array::from_fn(|_| f64::from((rng.next_u64() % 4 + 1) as u32) / 4.0);
            let expected = clipped_nonempty(&tri, c, h.map(|x| x + 1e-9));
            let got = triangle_box_overlap(&tri.map(to_f32), to_f32(c), to_f32(h));
            ensure!(
                got == expected,
                "case {case}: {tri:?} box {c:?} +- {h:?}: got {got}, clipping says {expected}"
            );
            if expected && !clipped_nonempty(&tri, c, h.map(|x| x - 1e-9)) {
                touching += 1;
            }
            if got {
                yes += 1;
            } else {
                no += 1;
            }
            ensure!(
                got || !sampled_point_inside(&tri, c, h),
                "case {case}: a point of the triangle is inside the box"
            );
        }
        ensure!(
            yes > 5000 && no > 5000 && touching > 1000,
            "coverage: {yes} overlap, {no} apart, {touching} touching"
        );
        Ok(())
    }

    #[test]
    fn overlap_matches_clipping_on_random_cases() -> crate::test_support::TestResult {
        // Continuous coordinates: the reference is two-sided (box shrunk and grown by 1e-9);
        // only cases closer than that to touching are undecided, and those must be rare.
        let mut rng = SplitMix64::new(11);
        let (mut undecided, mut yes) = (0, 0);
        let eps = 1e-9;
        for case in 0..50_000 {
            let tri = random_triangle(&mut rng, false, 1.5);
            let c: [f64; 3] = std::array::from_fn(|_| rng.uniform(-0.5, 0.5) as f32 as f64);
            let h: [f64; 3] = std::array::from_fn(|_| rng.uniform(0.05, 0.6) as f32 as f64);
            let got = triangle_box_overlap(&tri.map(to_f32), to_f32(c), to_f32(h));
            let inner = clipped_nonempty(&tri, c, h.map(|x| x - eps));
            let outer = clipped_nonempty(&tri, c, h.map(|x| x + eps));
            if inner {
                ensure!(
                    got,
                    "case {case}: {tri:?} box {c:?} +- {h:?} overlaps but was reported apart"
                );
            } else if !outer {
                ensure!(
                    !got,
                    "case {case}: {tri:?} box {c:?} +- {h:?} is apart but was reported overlapping"
                );
            } else {
                undecided += 1;
            }
            if sampled_point_inside(&tri, c, h) {
                ensure!(got, "case {case}: a point of the triangle is inside the box");
            }
            yes += usize::from(got);
        }
        ensure!(undecided < 10, "{undecided} cases within 1e-9 of touching");
        ensure!(
            yes > 5000 && yes < 45_000,
            "{yes} of 50000 overlap: the cases do not exercise both answers"
        );
        Ok(())
    }

    #[test]
    fn overlap_needs_the_normal_and_edge_axes() {
        let c = [0.0f32; 3];
        let h = [1.0f32; 3];
        // Bounds overlap the box, but the plane x + y + z = 3.3 passes beyond the corner (1,1,1).
        let beyond = [[3.3, 0.0, 0.0], [0.0, 3.3, 0.0], [0.0, 0.0, 3.3]];
        assert!(!triangle_box_overlap(&beyond, c, h));
        let through = [[2.9, 0.0, 0.0], [0.0, 2.9, 0.0], [0.0, 0.0, 2.9]];
        assert!(triangle_box_overlap(&through, c, h));
        // Touching the corner exactly.
        let corner = [[3.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 3.0]];
        assert!(triangle_box_overlap(&corner, c, h));
        // A sliver in the plane z = 0 next to the box edge x = 1, y = 1, separated only by an
        // edge-cross axis: neither the bounds nor the normal separate it.
        let sliver = [[1.0, 1.6, 0.0], [1.6, 1.0, 0.0], [3.0, 3.0, 0.0]];
        assert!(!triangle_box_overlap(&sliver, c, h));
        let skew = [[0.5, 2.0, 1.5], [2.0, 0.5, 1.5], [2.0, 2.0, -1.5]];
        let expected = clipped_nonempty(&skew.map(|p| p.map(f64::from)), [0.0; 3], [1.0; 3]);
        assert_eq!(triangle_box_overlap(&skew, c, h), expected);
    }

    // ---------------------------------------------------------------------------------------
    // Occupancy

    fn quad(corners: [[f64; 3]; 4], colour: [f32; 3]) -> Mesh {
        let c = corners.map(to_f32);
        Mesh::untextured(vec![[c[0], c[1], c[2]], [c[0], c[2], c[3]]], vec![colour; 2])
    }

    fn join(meshes: &[Mesh]) -> Mesh {
        let mut m = Mesh::default();
        for part in meshes {
            m.triangles.extend_from_slice(&part.triangles);
            m.colours.extend_from_slice(&part.colours);
        }
        m
    }

    /// The surface of the box `[lo, hi]` as 12 triangles.
    fn box_mesh(lo: [f64; 3], hi: [f64; 3]) -> Mesh {
        let p = |x: usize, y: usize, z: usize| {
            [[lo[0], hi[0]][x], [lo[1], hi[1]][y], [lo[2], hi[2]][z]]
        };
        join(&[
            quad([p(0, 0, 0), p(1, 0, 0), p(1, 1, 0), p(0, 1, 0)], DEFAULT_COLOUR),
            quad([p(0, 0, 1), p(1, 0, 1), p(1, 1, 1), p(0, 1, 1)], DEFAULT_COLOUR),
            quad([p(0, 0, 0), p(1, 0, 0), p(1, 0, 1), p(0, 0, 1)], DEFAULT_COLOUR),
            quad([p(0, 1, 0), p(1, 1, 0), p(1, 1, 1), p(0, 1, 1)], DEFAULT_COLOUR),
            quad([p(0, 0, 0), p(0, 1, 0), p(0, 1, 1), p(0, 0, 1)], DEFAULT_COLOUR),
            quad([p(1, 0, 0), p(1, 1, 0), p(1, 1, 1), p(1, 0, 1)], DEFAULT_COLOUR),
        ])
    }

    fn unit(n: u32) -> Placement {
        Placement { origin: [0.0; 3], voxel_size: 1.0 / n as f32, resolution: n }
    }

    /// Voxel coordinate of world `x` on axis `a`, and how far it is from the nearest voxel plane.
    fn voxel_coord(p: &Placement, a: usize, x: f64) -> (i64, f64) {
        let u = (x - f64::from(p.origin[a])) / f64::from(p.voxel_size);
        (u.floor() as i64, (u - u.round()).abs())
    }

    #[test]
    fn placement_is_a_cube_around_the_bounds_with_a_margin() {
        for n in [1u32, 2, 7, 8, 33, 64, 77, 78, 128, 256] {
            for bounds in [
                ([-1.0f32, 2.0, 3.0], [4.0, 2.5, 3.5]),
                ([0.0, 0.0, 5.0], [1.0, 1.0, 5.0]),
                ([2.0; 3], [2.0; 3]),
            ] {
                let p = placement(bounds, n);
                let (lo, hi) = bounds;
                let extent = (0..3).map(|a| f64::from(hi[a] - lo[a])).fold(0.0, f64::max);
                let s = f64::from(p.voxel_size);
                assert!(s > 0.0 && s.is_finite(), "n={n} {bounds:?}");
                assert_eq!(p.resolution, n);
                for a in 0..3 {
                    let below = f64::from(lo[a]) - f64::from(p.origin[a]);
                    let above = f64::from(p.origin[a]) + f64::from(n) * s - f64::from(hi[a]);
                    assert!(
                        (below - above).abs() < 1e-5 * (1.0 + s * f64::from(n)),
                        "centred: n={n} {bounds:?}"
                    );
                    if extent > 0.0 && a == 0 {
                        assert!(below >= 0.02 * extent * (1.0 - 1e-5), "2% margin: n={n} {below}");
                        if n >= 8 {
                            assert!(
                                below >= 1.5 * s * (1.0 - 1e-5),
                                "1.5 voxel margin: n={n} {below} {s}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn an_axis_aligned_plane_occupies_one_layer_of_its_extent() -> crate::test_support::TestResult {
        // Through the middle of layer 5, wider than the grid: exactly n^2 voxels, all at k = 5.
        let n = 16;
        let z = (5.0 + 0.5) / f64::from(n);
        let wide =
            quad([[-1.0, -1.0, z], [2.0, -1.0, z], [2.0, 2.0, z], [-1.0, 2.0, z]], DEFAULT_COLOUR);
        let v = occupied_voxels(&wide, &unit(n));
        ensure!(v.len() == (n * n) as usize && v.iter().all(|c| c[2] == 5), "{} voxels", v.len());
        // The unit square fitted by `placement`: an odd n puts its plane mid-layer; the count is
        // the square's extent in voxels squared, from the placement.
        for n in [9u32, 33, 101] {
            let square = quad(
                [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
                DEFAULT_COLOUR,
            );
            let p = placement(square.bounds(), n);
            let (i0, d0) = voxel_coord(&p, 0, 0.0);
            let (i1, d1) = voxel_coord(&p, 0, 1.0);
            let (k, dz) = voxel_coord(&p, 2, 0.0);
            ensure!(d0 > 1e-3 && d1 > 1e-3 && dz > 0.4, "n={n}: edges or plane on a voxel plane");
            let side = (i1 - i0 + 1) as usize;
            let v = occupied_voxels(&square, &p);
            ensure!(v.len() == side * side, "n={n}: {} voxels, expected {side}^2", v.len());
            ensure!(v.iter().all(|c| i64::from(c[2]) == k), "n={n}: not one layer");
            ensure!(v.windows(2).all(|w| w[0] < w[1]), "sorted and unique");
        }
        Ok(())
    }

    /// A square of side `side` centred in the unit cube, normal along `normal`.
    fn tilted_square(normal: [f64; 3], side: f64) -> Mesh {
        let len = dot(normal, normal).sqrt();
        let nn = normal.map(|x| x / len);
        let e1 = cross(nn, [1.0, 0.0, 0.0]);
        let l1 = dot(e1, e1).sqrt();
        let e1 = e1.map(|x| x / l1);
        let e2 = cross(nn, e1);
        let h = side / 2.0;
        let corner = |a: f64, b: f64| std::array::from_fn(|k| 0.5 + a * h * e1[k] + b * h * e2[k]);
        quad(
            [corner(-1.0, -1.0), corner(1.0, -1.0), corner(1.0, 1.0), corner(-1.0, 1.0)],
            DEFAULT_COLOUR,
        )
    }

    #[test]
    fn a_tilted_plane_occupies_area_times_the_l1_norm_of_its_normal(
    ) -> crate::test_support::TestResult {
        // A closed unit cube meets a plane iff its centre is within |n|_1 / 2 of it (n a unit
        // normal), so a plane region of area A (in voxel units) occupies about A |n|_1 voxels,
        // plus a rim along its boundary.
        let normal = [1.0, 2.0, 3.0];
        let l1 = (1.0 + 2.0 + 3.0) / 14f64.sqrt();
        let side = 0.6;
        let mut counts = Vec::new();
        for n in [64u32, 128] {
            let count = occupied_voxels(&tilted_square(normal, side), &unit(n)).len();
            let area = (side * f64::from(n)).powi(2);
            let expected = area * l1;
            let rim = 4.0 * side * f64::from(n) * 1.5;
            ensure!(
                count as f64 >= expected * 0.99 && (count as f64) <= expected + rim,
                "n={n}: {count} voxels, expected {expected:.0} (+ rim {rim:.0})"
            );
            counts.push(count as f64);
        }
        let ratio = counts[1] / counts[0];
        ensure!((3.6..4.4).contains(&ratio), "doubling n multiplies the count by {ratio}, not ~4");
        Ok(())
    }

    #[test]
    fn a_closed_box_occupies_its_shell_only() -> crate::test_support::TestResult {
        // Fitted by `placement`: the faces lie mid-layer, so the count is a shell of one voxel.
        let cube = box_mesh([0.0; 3], [1.0; 3]);
        for n in [16u32, 64, 200] {
            let p = placement(cube.bounds(), n);
            let (i0, d0) = voxel_coord(&p, 0, 0.0);
            let (i1, d1) = voxel_coord(&p, 0, 1.0);
            ensure!(d0 > 0.1 && d1 > 0.1, "n={n}: faces on voxel planes");
            let l = (i1 - i0 + 1) as usize;
            let v = occupied_voxels(&cube, &p);
            ensure!(
                v.len() == l.pow(3) - (l - 2).pow(3),
                "n={n}: {} voxels, shell of side {l}",
                v.len()
            );
            let (mid, _) = voxel_coord(&p, 0, 0.5);
            let mid = mid as u32;
            ensure!(v.binary_search(&[mid, mid, mid]).is_err(), "n={n}: the centre is filled");
        }
        // At a fixed placement the count grows like n^2 (6 faces of (0.6 n)^2 voxels), not n^3.
        let inner = box_mesh([0.2; 3], [0.8; 3]);
        let counts: Vec<f64> = [32u32, 64, 128]
            .iter()
            .map(|&n| occupied_voxels(&inner, &unit(n)).len() as f64)
            .collect();
        for (w, n) in counts.windows(2).zip([32.0, 64.0]) {
            let ratio = w[1] / w[0];
            ensure!(
                (3.6..4.4).contains(&ratio),
                "doubling n = {n} multiplies the count by {ratio}: O(n^2) expected"
            );
        }
        let faces = 6.0 * (0.6f64 * 128.0).powi(2);
        ensure!(
            (counts[2] / faces - 1.0).abs() < 0.05,
            "n=128: {} voxels, about {faces:.0} expected",
            counts[2]
        );
        Ok(())
    }

    // ---------------------------------------------------------------------------------------
    // Initial extinction and albedo

    /// Probability that the line through a uniform point of the unit cube, in a uniform
    /// direction, crosses the plane z = h inside the cube: the line meets the plane at one
    /// point, and the chord crosses it iff that point lies in the unit square. Independent of
    /// the box clipping in [`estimate`] (and sampled differently: Gaussian directions).
    fn crossing_probability(h: f64, samples: u32) -> f64 {
        let mut rng = SplitMix64::new(12345);
        let mut gauss = || {
            let (u, v) = (1.0 - rng.next_f64(), rng.next_f64());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let mut crossing = 0u32;
        for _ in 0..samples {
            let x = [
                (gauss() * 1e3).rem_euclid(1.0),
                (gauss() * 1e3).rem_euclid(1.0),
                (gauss() * 1e3).rem_euclid(1.0),
            ];
            let d = [gauss(), gauss(), gauss()];
            if d[2] == 0.0 {
                continue;
            }
            let t = (h - x[2]) / d[2];
            let (qx, qy) = (x[0] + t * d[0], x[1] + t * d[1]);
            if (0.0..=1.0).contains(&qx) && (0.0..=1.0).contains(&qy) {
                crossing += 1;
            }
        }
        f64::from(crossing) / f64::from(samples)
    }

    fn wall(z: f64, colour: [f32; 3]) -> Mesh {
        quad([[-1.0, -1.0, z], [2.0, -1.0, z], [2.0, 2.0, z], [-1.0, 2.0, z]], colour)
    }

    fn channel(grid: &SparseGrid, kind: ChannelKind) -> TestResult<&nonexp_grid::ChannelData> {
        grid.extra_channels()
            .iter()
            .find(|(k, _)| *k == kind)
            .map(|(_, c)| c)
            .ok_or_else(|| format!("no {kind:?}").into())
    }

    fn albedo(grid: &SparseGrid, i: u32, j: u32, k: u32) -> TestResult<[f32; 3]> {
        let slot = grid.slot(i, j, k).ok_or_else(|| format!("({i},{j},{k}) empty"))?;
        Ok([
            channel(grid, ChannelKind::AlbedoR)?.at(slot),
            channel(grid, ChannelKind::AlbedoG)?.at(slot),
            channel(grid, ChannelKind::AlbedoB)?.at(slot),
        ])
    }

    #[test]
    fn sigma0_of_a_wall_matches_the_fraction_of_chords_it_blocks() -> crate::test_support::TestResult
    {
        let n = 8;
        let p = unit(n);
        let s = f64::from(p.voxel_size);
        let rays = 4096;
        let options = VoxelizeOptions {
            rays_per_voxel: rays,
            seed: 3,
            sggx: false,
            split: false,
            albedo: AlbedoSource::Chords,
        };
        for h in [0.5, 0.25] {
            let mesh = wall((4.0 + h) * s, [1.0, 0.0, 0.0]);
            let caster = RayCaster::new(&mesh)?;
            let grid = voxelize(&mesh, &caster, &p, &options, |_| {})?;
            ensure!(grid.occupied_voxels() == n * n, "h={h}: {} voxels", grid.occupied_voxels());
            let unblocked = 1.0 - crossing_probability(h, 2_000_000);
            let per_voxel_err = (unblocked * (1.0 - unblocked) / f64::from(rays)).sqrt();
            let mut mean = 0.0;
            for j in 0..n {
                for i in 0..n {
                    let (sigma, gamma) = grid.voxel(i, j, 4);
                    ensure!(gamma == 1.0 && sigma.is_finite() && sigma > 0.0);
                    let v = (-f64::from(sigma) * s).exp();
                    ensure!(
                        (v - unblocked).abs() < 5.0 * per_voxel_err,
                        "h={h} ({i},{j}): V = {v}, theory {unblocked}"
                    );
                    mean += v / f64::from(n * n);
                    ensure!(albedo(&grid, i, j, 4)? == [1.0, 0.0, 0.0], "a red wall is red");
                }
            }
            let err = 5.0 * per_voxel_err / f64::from(n) + 1e-3;
            ensure!(
                (mean - unblocked).abs() < err,
                "h={h}: mean V = {mean}, theory {unblocked} +- {err}"
            );
            let expected_sigma = -unblocked.ln() / s;
            ensure!(
                expected_sigma > 1.0,
                "a mid-voxel wall blocks a good fraction ({expected_sigma})"
            );
        }
        Ok(())
    }

    /// A flat wall's voxels get `S = n n^T` (every chord hit has the wall's normal), and the
    /// stored sigma_t is the isotropic sigma0 over the chords' mean projected area `mean |w_z|`
    /// (about 1/2 for uniform directions), so the chords' mean extinction is unchanged.
    #[test]
    fn sggx_of_a_flat_wall_is_its_normal() -> crate::test_support::TestResult {
        let n = 8;
        let p = unit(n);
        let s = f64::from(p.voxel_size);
        let mesh = wall(4.5 * s, [1.0, 0.0, 0.0]);
        let caster = RayCaster::new(&mesh)?;
        let rays = 2048;
        let iso = voxelize(
            &mesh,
            &caster,
            &p,
            &VoxelizeOptions {
                rays_per_voxel: rays,
                seed: 3,
                sggx: false,
                split: false,
                albedo: AlbedoSource::Chords,
            },
            |_| {},
        )?;
        let aniso = voxelize(
            &mesh,
            &caster,
            &p,
            &VoxelizeOptions {
                rays_per_voxel: rays,
                seed: 3,
                sggx: true,
                split: false,
                albedo: AlbedoSource::Chords,
            },
            |_| {},
        )?;
        ensure!(iso.sggx().is_none(), "--isotropic stores no SGGX");
        let channels = aniso.sggx().ok_or_else(|| "no SGGX channels".to_string())?;
        let want = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
        for slot in 0..aniso.occupied_voxels() {
            for (c, w) in channels.iter().zip(want) {
                ensure!(
                    (c.at(slot) - w).abs() < 1e-6,
                    "slot {slot}: S = {:?}",
                    channels.map(|c| c.at(slot))
                );
            }
            let ratio = f64::from(aniso.sigma_t().at(slot)) / f64::from(iso.sigma_t().at(slot));
            // mean |w_z| over 2048 uniform directions: 1/2 +- 3 standard errors (0.29 / 45).
            ensure!((1.0 / ratio - 0.5).abs() < 0.02, "slot {slot}: sigma ratio {ratio}");
        }
        // A tilted square: S is the outer product of its normal.
        let normal = super::super::vec3::normalize([1.0, -2.0, 0.5]);
        let tilted = tilted_square([1.0, -2.0, 0.5], 0.7);
        let caster = RayCaster::new(&tilted)?;
        let p = placement(tilted.bounds(), 12);
        let grid = voxelize(
            &tilted,
            &caster,
            &p,
            &VoxelizeOptions {
                rays_per_voxel: 64,
                seed: 1,
                sggx: true,
                split: false,
                albedo: AlbedoSource::Chords,
            },
            |_| {},
        )?;
        let channels = grid.sggx().ok_or_else(|| "no SGGX channels".to_string())?;
        let outer = [
            normal[0] * normal[0],
            normal[1] * normal[1],
            normal[2] * normal[2],
            normal[0] * normal[1],
            normal[0] * normal[2],
            normal[1] * normal[2],
        ];
        let mut hit = 0;
        for slot in 0..grid.occupied_voxels() {
            let m = channels.map(|c| f64::from(c.at(slot)));
            if m == ISOTROPIC_SGGX.map(f64::from) {
                continue; // grazed: no chord hit
            }
            hit += 1;
            for (a, b) in m.iter().zip(outer) {
                ensure!((a - b).abs() < 1e-5, "slot {slot}: S = {m:?}, n n^T = {outer:?}");
            }
        }
        ensure!(hit > grid.occupied_voxels() / 2, "only {hit} voxels were hit");
        Ok(())
    }

    #[test]
    fn a_grazed_voxel_keeps_a_small_positive_sigma0() -> crate::test_support::TestResult {
        // The wall through the middle of layer 4 ends 0.001 voxels into column i = 4: those
        // voxels are occupied, but a chord must pass through that thin strip to be blocked.
        // (A wall near a voxel *face* would not do: every chord through that face crosses it.)
        let n = 8;
        let p = unit(n);
        let s = f64::from(p.voxel_size);
        let rays = 256;
        let (z, end) = (4.5 * s, (4.0 + 1e-3) * s);
        let mesh =
            quad([[-1.0, -1.0, z], [end, -1.0, z], [end, 2.0, z], [-1.0, 2.0, z]], DEFAULT_COLOUR);
        let caster = RayCaster::new(&mesh)?;
        let grid = voxelize(
            &mesh,
            &caster,
            &p,
            &VoxelizeOptions {
                rays_per_voxel: rays,
                seed: 1,
                sggx: false,
                split: false,
                albedo: AlbedoSource::Chords,
            },
            |_| {},
        )?;
        ensure!(grid.occupied_voxels() == 5 * n && grid.slot(5, 0, 4).is_none());
        let floor = -(1.0 - 0.5 / f64::from(rays)).ln() / s;
        for j in 0..n {
            let grazed = f64::from(grid.voxel(4, j, 4).0);
            ensure!(
                grazed >= floor * (1.0 - 1e-5) && grazed * s < 0.05,
                "(4,{j}): sigma0 s = {}",
                grazed * s
            );
            let crossed = f64::from(grid.voxel(3, j, 4).0);
            ensure!(crossed * s > 0.3, "(3,{j}): sigma0 s = {}", crossed * s);
        }
        Ok(())
    }

    #[test]
    fn initial_sigma_is_clamped_to_finite_positive_values() {
        let s = 0.5;
        assert!((initial_sigma(0, 64, s) - 128f64.ln() / s).abs() < 1e-12);
        assert!((initial_sigma(64, 64, s) + (1.0 - 1.0 / 128.0f64).ln() / s).abs() < 1e-12);
        assert!((initial_sigma(32, 64, s) - 2f64.ln() / s).abs() < 1e-12);
        assert!(initial_sigma(1, 1, s) > 0.0 && initial_sigma(0, 1, s).is_finite());
    }

    #[test]
    fn a_two_colour_wall_mixes_colours_only_where_they_meet() -> crate::test_support::TestResult {
        // Red for x < 4.5 voxels, blue beyond: voxels i < 4 are red, i > 4 blue, and i = 4 holds
        // both halves, which chords hit about equally often.
        let n = 8;
        let p = unit(n);
        let s = f64::from(p.voxel_size);
        let (z, split) = (2.5 * s, 4.5 * s);
        let mesh = join(&[
            quad(
                [[-1.0, -1.0, z], [split, -1.0, z], [split, 2.0, z], [-1.0, 2.0, z]],
                [1.0, 0.0, 0.0],
            ),
            quad(
                [[split, -1.0, z], [2.0, -1.0, z], [2.0, 2.0, z], [split, 2.0, z]],
                [0.0, 0.0, 1.0],
            ),
        ]);
        let caster = RayCaster::new(&mesh)?;
        let grid = voxelize(
            &mesh,
            &caster,
            &p,
            &VoxelizeOptions {
                rays_per_voxel: 1024,
                seed: 5,
                sggx: false,
                split: false,
                albedo: AlbedoSource::Chords,
            },
            |_| {},
        )?;
        ensure!(grid.occupied_voxels() == n * n);
        for j in 0..n {
            for i in 0..n {
                let a = albedo(&grid, i, j, 2)?;
                ensure!(
                    a.iter().all(|c| (0.0..=1.0).contains(c)) && a[1] == 0.0,
                    "({i},{j}): {a:?}"
                );
                match i.cmp(&4) {
                    std::cmp::Ordering::Less => ensure!(a == [1.0, 0.0, 0.0], "({i},{j}): {a:?}"),
                    std::cmp::Ordering::Greater => {
                        ensure!(a == [0.0, 0.0, 1.0], "({i},{j}): {a:?}")
                    }
                    std::cmp::Ordering::Equal => {
                        ensure!((a[0] + a[2] - 1.0).abs() < 1e-5, "({i},{j}): {a:?}");
                        ensure!(
                            (0.35..0.65).contains(&a[0]),
                            "({i},{j}): {a:?} is not an even mix"
                        );
                    }
                }
            }
        }
        Ok(())
    }

    #[test]
    fn the_result_does_not_depend_on_the_thread_count() -> crate::test_support::TestResult {
        let mesh = join(&[
            box_mesh([0.1, 0.2, 0.15], [0.8, 0.7, 0.9]),
            tilted_square([1.0, -2.0, 0.5], 0.7),
        ]);
        let caster = RayCaster::new(&mesh)?;
        let p = placement(mesh.bounds(), 24);
        let options = VoxelizeOptions {
            rays_per_voxel: 16,
            seed: 9,
            sggx: false,
            split: false,
            albedo: AlbedoSource::Chords,
        };
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
        let a = one.install(|| voxelize(&mesh, &caster, &p, &options, |_| {}))?;
        let b = voxelize(&mesh, &caster, &p, &options, |_| {})?;
        ensure!(a == b, "1 thread and the default pool differ");
        let c = voxelize(&mesh, &caster, &p, &VoxelizeOptions { seed: 10, ..options }, |_| {})?;
        ensure!(a != c, "the seed changes nothing");
        ensure!(a.gamma() == &nonexp_grid::ChannelData::Constant(1.0), "gamma stored once");
        // One grey material: only sigma_t varies, gamma and the albedo channels are stored once.
        ensure!(
            a.memory().payload_bytes == u64::from(a.occupied_voxels()) * 4,
            "only sigma_t per voxel"
        );
        Ok(())
    }
}
