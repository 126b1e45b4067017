//! `nonexp voxelize`: triangle mesh -> sparse grid file with initial sigma_t, gamma = 1, albedo.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::Args;
use nonexp_grid::format;
use nonexp_grid::{ChannelData, SparseGrid, Storage};

use crate::atomic;
use crate::error::UsageError;
use crate::progress::with_bar;
use nonexp_measure::readable::{number, numbers};
use nonexp_prefilter::coincident::without_coincident_noted;
use nonexp_prefilter::mesh::{Mesh, RayCaster};
use nonexp_prefilter::occupancy::occupied_within_bounds;
use nonexp_prefilter::voxelize::{
    placement, voxelize_occupied, AlbedoSource, Placement, VoxelizeOptions,
};

/// Largest accepted --res (a surface at 256^3 is a few million voxels at most).
pub const MAX_RES: u32 = 256;

pub const LONG_ABOUT: &str = "\
Voxelize the surface of a triangle mesh into a sparse grid file, with the initial extinction \
and albedo of each occupied voxel (the starting point of 'nonexp fit').

Occupancy: a voxel is occupied when its closed box overlaps some triangle (exact \
separating-axis test). Only the surface is voxelized: the inside of a closed solid stays empty, \
so the grid holds O(n^2) voxels, not O(n^3).

Placement: a cube around the centre of the mesh's bounding box whose edge is the largest extent \
plus a margin on each side of 2% of it, or 1.5 voxels if that is more (for N >= 8). The \
half-voxel keeps axis-aligned outer faces in the middle of a voxel layer rather than on a voxel \
plane. Flat meshes still get a cube. Voxel size = edge / N.

Initial extinction (per unit world length): R random chords per occupied voxel (a uniform \
point in the voxel, a uniform direction, the line clipped to the voxel box). With V the \
fraction of chords no triangle crosses, sigma0 = -ln(V) / s, s the voxel size: the extinction \
of a homogeneous exponential voxel that lets the same fraction of chords of length ~s through. \
V is clamped to [1/(2R), 1 - 1/(2R)], so a voxel every chord crosses stays finite and a voxel a \
triangle only grazes (no chord hit) keeps a small positive sigma0 and stays occupied. \
gamma = 1 everywhere (exponential; stored once, no per-voxel cost).

Albedo (--albedo visible, the default): the colour the outside of the scene sees in the \
voxel. R x occupied-voxels random lines from outside the grid's box (uniform over lines, so \
every surface is hit in proportion to its area and to how much of the outside sees it) find \
their first triangle, whose diffuse colour (Kd of the .mtl, grey without one) is credited to \
the voxel (the part of a split voxel) that holds the hit; the voxel's albedo is the mean of \
those colours, with the chords' mean colour counted as 2 more hits, so a voxel the outside \
never sees keeps the chords' colour. A face hidden inside the object (a floor slab's top \
behind a facade) then does not tint the voxel a viewer sees. --albedo chords: the chords' mean \
alone, the mean Kd of the first triangle each chord hits inside the voxel (every face alike); \
a voxel no chord hit takes the colour of the lowest-numbered triangle touching it. Stored as \
the channels albedo_r, albedo_g, albedo_b.

Direction-dependent extinction (SGGX, the paper's microflake model): S = E[n n^T] over the unit \
normals of the triangles the chords hit (isotropic I/3 where none was hit), stored as the \
channels sggx_xx .. sggx_yz (grid format version 2). A voxel's extinction along unit direction \
w is then sigma_t * sqrt(w^T S w): a voxel holding one flat surface blocks a ray in proportion \
to |n . w|, so it is as opaque to a ray crossing the surface steeply as to one crossing it at a \
grazing angle over a longer chord. With S, the stored sigma_t is sigma0 divided by the chords' \
mean projected area. --isotropic leaves S out (and sigma_t = sigma0): every direction alike, \
24 bytes per voxel less.

Split voxels (--split, for 'nonexp fit --model nonexp-split'): every mixed-normal voxel (the \
largest eigenvalue of S below 0.9 and the smallest below 0.1: an edge, crease or window \
reveal, where two faces meet) is cut in two by a plane between the hit points of its two main \
normal groups (two-means on the hit normals' axes; the plane's normal runs from one group's \
centroid to the other's, its offset misplaces the fewest hits). Each part gets the S of the \
hits on its side and its own sigma_t, and later its own gamma: a ray's piece inside the voxel \
divides at the plane into two pieces the telescoping march takes exactly. A voxel whose groups \
have fewer than 3 hits each stays whole. The grid is format version 4, with one 12-byte \
record (slot, plane) per split voxel and a second payload slot in every channel. Needs SGGX \
(refuses --isotropic).

Degenerate meshes: triangles that coincide exactly with an earlier one (the same three \
corners in any order and the same colour) are dropped, with a warning that counts them: no \
ray can see a copy, and each copy would make every voxel and ray there cost once more. \
Triangles that lie over one another without coinciding (nested, a fan of large triangles) \
cannot be dropped, and make both the occupancy and the chords cost in proportion to the \
overlap, so the mesh is refused (exit status 2) when its triangles together span more than \
16777216 (2^24) voxel columns at the resolution asked (a triangle spans the columns its \
bounding box covers across the axis its normal is nearest; a surface spans about two thirds of \
a column per occupied voxel, so no surface a 256^3 grid can hold comes near). The message gives the count; \
a lower --res divides it by about the square of the factor. The BVH is built top down in \
O(n log n) whatever the triangles are.

The result depends only on the mesh, N, R and --seed (every voxel seeds its own generator), \
not on the number of threads.

Output: GRID in the nonexp grid format (docs/grid-format.md), written atomically (temporary \
file, then rename); an existing GRID is replaced, the mesh itself never.

Report on stdout: triangles, resolution, voxel size and origin, occupied voxels and the empty \
percentage, the sigma0 range, file size in bytes and MB, and the wall time.

Exit status: 0 success; 2 bad input or usage (--res outside 1..=256, --rays-per-voxel outside 1..=4096, \
missing or unreadable mesh, a mesh beyond the bound above, output that is the mesh or a \
directory), with a message naming the problem; 1 I/O or other runtime failure.";

/// The most chords per voxel: 64 times the default, sigma0's noise 8 times lower, and on a
/// 256^3 surface (about 4e5 occupied voxels) some 1.6e9 chords, minutes of work.
pub const MAX_RAYS_PER_VOXEL: u32 = 4096;

#[derive(Args, Debug)]
pub struct VoxelizeArgs {
    /// Input mesh (.obj with its .mtl and textures, .gltf, .glb, .ply).
    #[arg(long_help = format!("Input mesh. {}", nonexp_prefilter::mesh::limits::SUMMARY))]
    pub mesh: PathBuf,
    /// Grid resolution n (n^3 voxels), at most 256; 64 resolves a scene's facades and
    /// window reveals and fits in seconds.
    #[arg(long, value_name = "N", default_value_t = 64)]
    pub res: u32,
    /// Output grid file.
    #[arg(short, long, value_name = "GRID")]
    pub output: PathBuf,
    /// Random chords per voxel for sigma0 and albedo, 1..=4096 (the work grows with
    /// R x occupied voxels; sigma0's noise falls as 1/sqrt(R)).
    #[arg(long, value_name = "R", default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_RAYS_PER_VOXEL)))]
    pub rays_per_voxel: u32,
    /// Seed of the chords' random numbers.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Leave out the SGGX normal distribution: isotropic extinction.
    #[arg(long)]
    pub isotropic: bool,
    /// Cut mixed-normal voxels in two by a plane between their faces, each part with its own
    /// sigma_t, gamma and SGGX matrix: the grid of --model nonexp-split (format version 4).
    #[arg(long, conflicts_with = "isotropic")]
    pub split: bool,
    /// Where each voxel's albedo comes from: visible (the colour seen from outside the scene,
    /// the chords' mean as a prior) or chords (the mean colour of every face the chords hit
    /// inside the voxel).
    #[arg(long, value_name = "SOURCE", default_value = "visible", value_parser = PossibleValuesParser::new(["visible", "chords"]).map(|s| if s == "chords" { AlbedoSource::Chords } else { AlbedoSource::Visible }))]
    pub albedo: AlbedoSource,
    /// Precision the per-voxel channels are stored at: f32 (full); compact (sigma_t as half
    /// floats, gamma and albedo as 8-bit codes over [0, 1], SGGX entries as 16-bit codes over
    /// their range: 3 to 15 instead of 8 to 32 bytes read per voxel); compact8 (SGGX entries
    /// 8-bit too). Marchers read the compact values directly; compact files are format
    /// version 3. Fails if a sigma_t exceeds 65504 (the largest half float).
    #[arg(long, value_name = "STORAGE", default_value = "f32", value_parser = crate::grid_input::storage_parser())]
    pub storage: Storage,
}

fn usage(message: String) -> anyhow::Error {
    UsageError(message).into()
}

fn check_args(mesh: &Path, res: u32, output: &Path, options: &VoxelizeOptions) -> Result<()> {
    if !(1..=MAX_RES).contains(&res) {
        return Err(usage(format!("--res {res} is outside 1..={MAX_RES}")));
    }
    if !(1..=MAX_RAYS_PER_VOXEL).contains(&options.rays_per_voxel) {
        return Err(usage(format!(
            "--rays-per-voxel {} is outside 1..={MAX_RAYS_PER_VOXEL}",
            options.rays_per_voxel
        )));
    }
    let companions = nonexp_prefilter::mesh::companion_files(mesh);
    let mut inputs = vec![("MESH", mesh)];
    inputs.extend(companions.iter().map(|(role, p)| (role.as_str(), p.as_path())));
    atomic::check_paths(&inputs, &[("-o", output)])?;
    atomic::expect_extension("-o", output, "nxg", "a nonexp grid")?;
    Ok(())
}

/// `(min, max, mean)` of the extinction channel.
fn sigma_range(grid: &SparseGrid) -> (f32, f32, f64) {
    match grid.sigma_t() {
        ChannelData::Constant(v) => (*v, *v, f64::from(*v)),
        data => {
            let values = data.to_f32();
            let lo = values.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let mean =
                values.iter().map(|&v| f64::from(v)).sum::<f64>() / values.len().max(1) as f64;
            (lo, hi, mean)
        }
    }
}

/// The report printed after a successful voxelization.
fn report(
    mesh: &Mesh,
    grid: &SparseGrid,
    p: &Placement,
    output: &Path,
    file_bytes: u64,
    phases: [f64; 4],
) -> String {
    let [load, occupancy, chords, total] = phases;
    let m = grid.memory();
    let n = p.resolution;
    let (lo, hi, mean) = sigma_range(grid);
    format!(
        "wrote {}\n\
         triangles        {}\n\
         resolution       {n}^3, voxel size {}, origin ({})\n\
         occupied voxels  {} ({:.3}% empty){}\n\
         sigma0           {} .. {} (mean {}) per unit length, gamma = 1\n\
         file size        {file_bytes} B ({:.3} MB)\n\
         wall time        {total:.3} s (mesh + BVH {load:.3} s, occupancy {occupancy:.3} s, chords {chords:.3} s)\n",
        output.display(),
        mesh.triangles.len(),
        number(f64::from(p.voxel_size)),
        numbers(p.origin.map(f64::from)),
        m.occupied_voxels,
        m.percent_empty(),
        match grid.splits().len() {
            0 => String::new(),
            k => format!(", {k} split in two ({:.1}%)", 100.0 * f64::from(k) / m.occupied_voxels as f64),
        },
        number(f64::from(lo)),
        number(f64::from(hi)),
        number(mean),
        file_bytes as f64 / 1e6,
    )
}

/// `nonexp voxelize`.
pub fn run(args: &VoxelizeArgs) -> Result<()> {
    let options = VoxelizeOptions {
        rays_per_voxel: args.rays_per_voxel,
        seed: args.seed,
        sggx: !args.isotropic,
        split: args.split,
        albedo: args.albedo,
    };
    voxelize_file(&args.mesh, args.res, &args.output, &options, args.storage)
}

/// Voxelizes the mesh file `mesh_path` at `res`^3 into the grid file `output`, and reports.
pub fn voxelize_file(
    mesh_path: &Path,
    res: u32,
    output: &Path,
    options: &VoxelizeOptions,
    storage: Storage,
) -> Result<()> {
    let start = Instant::now();
    check_args(mesh_path, res, output, options)?;
    let mesh = without_coincident_noted(Mesh::load(mesh_path)?, mesh_path);
    let caster =
        with_bar(mesh.triangles.len() as u64, "BVH", |b| RayCaster::with_progress(&mesh, b))?;
    let loaded = start.elapsed().as_secs_f64();
    let p = placement(mesh.bounds(), res);
    let voxels = with_bar(mesh.triangles.len() as u64, "occupancy", |b| {
        occupied_within_bounds(&mesh, &p, b)
    })
    .map_err(|e| usage(format!("mesh {}: {e}", mesh_path.display())))?;
    let occupied = start.elapsed().as_secs_f64();
    let grid = with_bar(voxels.len() as u64, "voxelize", |b| {
        voxelize_occupied(&mesh, &caster, &p, &voxels, options, b)
    })?;
    let chords = start.elapsed().as_secs_f64();
    let grid =
        grid.with_storage(storage).map_err(|e| usage(format!("--storage {storage}: {e}")))?;
    let mut bytes = Vec::with_capacity(usize::try_from(format::encoded_len(&grid)).unwrap_or(0));
    format::write_grid(&grid, &mut bytes).context("voxelize: encoding the grid")?;
    atomic::write(output, &bytes)?;
    let file_bytes = bytes.len() as u64;
    drop(bytes);
    say_raw!(
        "{}",
        report(
            &mesh,
            &grid,
            &p,
            output,
            file_bytes,
            [loaded, occupied - loaded, chords - occupied, start.elapsed().as_secs_f64()]
        )
    );
    Ok(())
}
