//! `nonexp export GRID [--mitsuba DIR] [--npy DIR] [--nanovdb OUT.nvdb] [--vdb OUT.vdb]`: a grid as a Mitsuba 3
//! scene, as dense NumPy arrays or as a NanoVDB file (`nonexp_render::mitsuba`,
//! `nonexp_grid::dense`, `nonexp_grid::nanovdb`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use nonexp_grid::dense::npy;
use nonexp_grid::vdb::write as vdb_write;
use nonexp_grid::{nanovdb, SGGX_CHANNELS};
use nonexp_render::medium::GridMedium;
use nonexp_render::mitsuba::{self, GridScene};
use nonexp_render::scene::Scene;

use crate::{atomic, grid_input, render_cmd};

pub const LONG_ABOUT: &str = "\
Export a grid for other tools. At least one of --mitsuba, --npy, --nanovdb and --vdb; any of them may \
be combined. Every format has one value per voxel: a split voxel ('nonexp voxelize --split') is \
exported whole, with its first part's values, and a warning on stderr says so.

--mitsuba DIR writes a Mitsuba 3 scene of the grid: DIR/sigma_t.vol (1 channel), DIR/albedo.vol \
(3 channels, RGB: the grid's albedo, or 0.75 where it has none, as 'nonexp render' uses) and \
DIR/scene.xml. Render it with 'mitsuba DIR/scene.xml' or in Python with \
mi.set_variant('scalar_rgb'); mi.render(mi.load_file('DIR/scene.xml')). The conventions are \
those of 'nonexp render': the grid is a cube with a null BSDF (index-matched boundary) over the \
grid's box, filled with a heterogeneous medium whose sigma_t (per world unit) and albedo are \
gridvolumes with nearest-neighbour lookup, each to_world mapping the unit cube onto the box, \
isotropic phase; a perspective camera with fov_axis=\"y\" (--fov is the VERTICAL field of view; \
Mitsuba's default axis is x), a box pixel filter, the independent sampler with --spp samples; \
a directional sun (--sun is the direction the light travels, --sun-irradiance the irradiance on \
a surface facing it; --no-sun leaves it out) and a constant environment (--env \
radiance); the volpath integrator with --max-depth (Mitsuba's meaning: 1 = emitters seen \
directly, 2 = direct light, -1 = unbounded) and rr_depth 5. Mitsuba has only Beer-Lambert \
transmittance and isotropic extinction: a gamma other than 1 and SGGX channels are dropped, \
with a warning on stderr. Unlike 'nonexp render', Mitsuba starts the rays leaving a scattering event \
at the event, not one voxel further on: its images of a grid are darker where voxels shadow \
themselves.

--npy DIR writes each channel of the grid as a dense float32 array of shape (n, n, n) indexed \
[z, y, x], 0 in empty voxels: DIR/sigma_t.npy, DIR/gamma.npy and one file per further channel \
(albedo_r.npy, albedo_g.npy, albedo_b.npy, sggx_xx.npy ...). 'nonexp import DIR/sigma_t.npy \
--gamma DIR/gamma.npy' reads them back (placed in the unit cube: .npy has no placement).

--nanovdb OUT.nvdb writes one NanoVDB file (NanoVDB 32.4, as OpenVDB 10 and Debian 12's \
libnanovdb have it; uncompressed) of named grids whose active voxels are the grid's occupied \
voxels, background 0: sigma_t (float, class fog volume), gamma (float; left out when gamma is 1 \
everywhere, an exponential grid) and, if the grid has albedo, albedo (Vec3f, RGB; a missing \
component is 0.75, as 'nonexp render' uses). NanoVDB puts a voxel's value at its index point: \
NanoVDB index (i, j, k) is our voxel (i, j, k), and the grid's map takes it to the voxel's \
centre, world = voxel_size * (i, j, k) + origin + voxel_size / 2 (the world bounding box is \
NanoVDB's, the map of the index box [min, max + 1], so half a voxel off the voxels' cells). The \
SGGX channels are not exported (NanoVDB has no type for them), with a warning on stderr. \
Statistics and the full checksum are NanoVDB's own: 'nanovdb_validate OUT.nvdb' checks every \
node, 'nanovdb_print -l OUT.nvdb' lists the grids, their voxel counts and boxes (Debian: apt-get \
install libnanovdb-tools), 'tools/nvdb_dump.sh OUT.nvdb' prints every voxel.

--vdb OUT.vdb writes one OpenVDB file (format 224, as OpenVDB 10 writes with zip compression \
of the active values) of float grids density (sigma_t per world unit, class fog volume) and \
gamma (left out when 1 everywhere), and vec3s albedo (RGB) when the grid has all three albedo \
channels: one leaf per occupied brick, active voxels = occupied voxels, background 0. Index \
(i, j, k) is our voxel (i, j, k) and the transform (uniform scale and translation) centres it, \
world = voxel_size * (i, j, k) + origin + voxel_size / 2: OpenVDB's cell-centred convention, so \
every voxel covers the same world box in both programs. 'nonexp import OUT.vdb --gamma-grid \
gamma' reads it back; 'vdb_print -l OUT.vdb' (Debian: libopenvdb-tools) lists it. SGGX channels \
are left out, with a warning.

DIR and the directories of OUT.nvdb and OUT.vdb are created if missing; every file is written atomically; a \
file that would overwrite GRID is refused. The flags and their defaults are those of 'nonexp render'. Exit status: 0 success; 2 bad arguments or a bad GRID (message naming the file); 1 if a file \
cannot be written.";

#[derive(Args, Debug)]
#[command(group(clap::ArgGroup::new("what").required(true).multiple(true).args(["mitsuba", "npy", "nanovdb", "vdb"])))]
pub struct ExportArgs {
    /// The grid (nonexp grid file; .npy/.vol are imported on the fly with gamma = 1).
    #[arg(value_name = "GRID")]
    pub grid: PathBuf,
    /// Write a Mitsuba 3 scene (scene.xml, sigma_t.vol, albedo.vol) into DIR.
    #[arg(long, value_name = "DIR")]
    pub mitsuba: Option<PathBuf>,
    /// Write every channel as a dense .npy into DIR.
    #[arg(long, value_name = "DIR")]
    pub npy: Option<PathBuf>,
    /// Write sigma_t, gamma (unless 1 everywhere) and albedo as grids of one NanoVDB file (no SGGX).
    #[arg(long, value_name = "OUT.nvdb")]
    pub nanovdb: Option<PathBuf>,
    /// Write density (sigma_t), gamma (unless 1 everywhere) and albedo (vec3s) as grids of one
    /// OpenVDB file (zlib, active values only; no SGGX).
    #[arg(long, value_name = "OUT.vdb")]
    pub vdb: Option<PathBuf>,
    #[command(flatten)]
    pub view: render_cmd::ViewArgs,
}

/// The scene of the flags, with the defaults of 'nonexp render' (the same functions).
fn scene(medium: &GridMedium<'_>, view: &render_cmd::ViewArgs) -> Result<GridScene> {
    let settings = render_cmd::settings(view)?;
    // What the render command frames: the occupied voxels' box (Scene::bounds), not the grid's.
    let framed = Scene::bounds(medium);
    let camera = render_cmd::camera(view, framed, settings.width, settings.height)?;
    Ok(GridScene::new(medium, camera, render_cmd::lights(view)?, settings))
}

pub fn run(args: &ExportArgs) -> Result<()> {
    let grid = grid_input::load(&args.grid, "GRID")?;
    let medium = GridMedium::new(&grid);
    let scene = args.mitsuba.as_ref().map(|_| scene(&medium, &args.view)).transpose()?;
    let mut outputs: Vec<(&str, PathBuf)> = Vec::new();
    if let Some(dir) = &args.mitsuba {
        outputs.extend(mitsuba::FILES.map(|f| ("--mitsuba", dir.join(f))));
    }
    if let Some(dir) = &args.npy {
        outputs.extend(
            grid.channel_kinds().into_iter().map(|k| ("--npy", dir.join(npy::channel_file(k)))),
        );
    }
    if let Some(path) = &args.nanovdb {
        outputs.push(("--nanovdb", path.clone()));
    }
    if let Some(path) = &args.vdb {
        outputs.push(("--vdb", path.clone()));
    }
    let roles: Vec<(&str, &Path)> = outputs.iter().map(|(f, p)| (*f, p.as_path())).collect();
    atomic::check_paths(&[("GRID", args.grid.as_path())], &roles)?;
    if let Some(path) = &args.nanovdb {
        atomic::expect_extension("--nanovdb", path, "nvdb", "a NanoVDB file")?;
    }
    if let Some(path) = &args.vdb {
        atomic::expect_extension("--vdb", path, "vdb", "an OpenVDB file")?;
    }
    say!("grid   {}", grid_input::describe(&grid));
    let sggx = SGGX_CHANNELS.iter().any(|&k| grid.channel(k).is_some());
    let splits = grid.splits().len();
    let formats = [(args.npy.is_some(), "NumPy"), (args.nanovdb.is_some(), "NanoVDB")];
    for (flag, format) in formats.into_iter().chain([(args.vdb.is_some(), "OpenVDB")]) {
        if flag && sggx && format != "NumPy" {
            eprintln!(
                "warning: {}: the SGGX channels (direction-dependent extinction) are not exported to \
                 {format}, which has no type for them",
                args.grid.display()
            );
        }
        if flag && splits > 0 {
            eprintln!(
                "warning: {}: the {splits} split voxels are exported whole, with their first part's \
                 values: {format} has one value per voxel",
                args.grid.display()
            );
        }
    }
    let mut written = Vec::new();
    if let (Some(dir), Some(mut scene)) = (&args.mitsuba, scene) {
        for note in mitsuba::unsupported(&grid) {
            eprintln!("warning: {}: {note}", args.grid.display());
            scene.notes.push(note);
        }
        for name in mitsuba::FILES {
            let path = dir.join(name);
            atomic::write_streamed(&path, |w| mitsuba::write_file(name, &medium, &scene, w))
                .context("export --mitsuba")?;
            written.push(path);
        }
    }
    if let Some(dir) = &args.npy {
        for kind in grid.channel_kinds() {
            let path = dir.join(npy::channel_file(kind));
            atomic::write_streamed(&path, |w| npy::write_channel(&grid, kind, w))
                .context("export --npy")?;
            written.push(path);
        }
    }
    for path in written {
        say!("wrote  {}", path.display());
    }
    if let Some(path) = &args.nanovdb {
        atomic::write_streamed(path, |out| nanovdb::write_nanovdb(&grid, out))
            .context("export --nanovdb")?;
        say!("wrote  {} ({})", path.display(), nanovdb::exported_grids(&grid).join(", "));
    }
    if let Some(path) = &args.vdb {
        atomic::write_streamed(path, |out| vdb_write::write_vdb(&grid, out))
            .context("export --vdb")?;
        say!("wrote  {} ({})", path.display(), vdb_write::exported_grids(&grid).join(", "));
    }
    Ok(())
}
