//! `nonexp import SIGMA [--gamma GAMMA] -o GRID [--export-vol FILE.vol]`: dense volumes (NumPy
//! `.npy`, Mitsuba 3 `.vol`) and OpenVDB `.vdb` grids into a sparse grid file, with a short
//! report of what was written.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use nonexp_grid::dense::{import_dense_with, vol};
use nonexp_grid::format;
use nonexp_grid::open::{open_vdb, GridFormat, OpenOptions};
use nonexp_grid::vdb::VdbImport;
use nonexp_grid::{ChannelData, SparseGrid, Storage};

use crate::atomic;
use crate::error::UsageError;
use nonexp_measure::readable::{list, number, numbers};

pub const LONG_ABOUT: &str = "\
Import a sigma_t volume (and optionally a gamma volume) into a sparse grid file.

Input formats, chosen by extension:
  .vdb  OpenVDB file (format versions 222 to 224, which OpenVDB 3.0 and later write; tested with 10.0). The density is the float (or \
double) grid named by --grid (default: 'density', or the file's only scalar grid), and \
sigma_t = --scale x its value on its ACTIVE voxels (inactive voxels are empty, whatever they \
store; active tiles count as the voxels they cover). --gamma-grid NAME takes gamma from \
another grid of the same file and transform, at each of those voxels (its value there, active \
or not, so its background counts). Zlib, Blosc and no compression, active-mask compression and \
half-float grids are read. Placement (cell-centred): OpenVDB centres voxel (i, j, k) at index point (i, j, k), \
so it covers index cell [i - 1/2, i + 1/2), mapped by the grid's transform, which must be a \
uniform scale plus translation (non-uniform scale, rotation and frustum maps are refused). The \
grid becomes the smallest cube, from the active voxels' index box with its minimum corner moved \
down to a multiple of 8 (OpenVDB's leaves become whole bricks); the report prints that corner \
(\"openvdb index of voxel 0\"), and every voxel covers the same world box in both programs. \
Refused, with the reason: level sets (class 'level set': convert to a fog volume first), \
vector, integer and other non-scalar grids, NaN, infinite or negative densities, spans over \
2048 voxels, more active voxels than --max-memory allows, instanced grids, and truncated or \
corrupt files. Every input must be a regular file no longer than --max-memory (a .vdb, .npy or \
.vol of another kind is refused from its first bytes).
  .npy  NumPy array, dtype float32 ('<f4' or '>f4'), C order, shape (nz, ny, nx) indexed \
[z, y, x] (x fastest), or (nz, ny, nx, 3) for an RGB albedo, format versions 1.0 to 3.0. \
Voxel size 1/n for the largest edge n, origin 0 (a cube fills the unit cube).
  .vol  Mitsuba 3 grid volume: 'VOL' version 3, float32 encoding, xres x yres x zres, 1 channel \
(3 for an RGB albedo). Its bounding box gives the placement: origin = min corner, voxel size = \
edge / resolution, which must be the same on every axis (voxels are cubes).
A box that is not a cube goes into the smallest cube that holds it, at its corner (0, 0, 0); \
the rest of the cube is empty and costs nothing. --albedo adds albedo channels (RGB, or grey \
from 1 channel), of the same shape and in [0, 1] where sigma_t > 0.

sigma_t = 0 is empty space; elsewhere sigma_t must be finite and positive. gamma must have the \
same shape and lie in [0, 1] wherever sigma_t > 0 (it is not looked at elsewhere); without \
--gamma the grid is exponential everywhere (gamma = 1, stored once).

Output: GRID in the nonexp grid format, version 1 (docs/grid-format.md: header, brick table, \
8^3 bricks with occupancy masks, one value per occupied voxel per channel, CRC-32). It is written \
atomically (temporary file, then rename), so GRID is never left half-written; an existing GRID is \
replaced, but an input file is never overwritten. --export-vol also writes sigma_t as a dense \
.vol (zeros where empty, bbox from the placement; in Mitsuba 3 set use_grid_bbox=true on the \
grid volume to use that box).

Report on stdout: resolution, occupied voxels and the empty percentage, occupied bricks, whether \
gamma is constant, memory of the grid in RAM (payload, index, total bytes) and the file size.

Exit status: 0 success; 2 bad input or usage (missing or malformed input file, wrong dtype or \
shape, out-of-range value, output that would overwrite an input), with a message naming the \
file and the problem; 1 I/O failure (reading or writing failed).";

#[derive(Args, Debug)]
pub struct ImportArgs {
    /// sigma_t as a dense n^3 volume (.npy float32 or .vol), or an OpenVDB .vdb file
    #[arg(value_name = "SIGMA")]
    pub sigma: PathBuf,
    /// gamma volume of the same shape (default: 1 everywhere, exponential); for .vdb input,
    /// use --gamma-grid
    #[arg(long, value_name = "GAMMA")]
    pub gamma: Option<PathBuf>,
    /// Albedo volume of the same shape: 3 channels (RGB; a .vol of 3 channels or an .npy of
    /// shape (nz, ny, nx, 3)) or 1 (grey), in [0, 1] where sigma_t > 0 (dense input only)
    #[arg(long, value_name = "ALBEDO")]
    pub albedo: Option<PathBuf>,
    /// .vdb input: the density grid (default: 'density', or the file's only scalar grid)
    #[arg(long, value_name = "NAME")]
    pub grid: Option<String>,
    /// .vdb input: the grid gamma is read from (same file and transform)
    #[arg(long, value_name = "NAME")]
    pub gamma_grid: Option<String>,
    /// .vdb input: sigma_t = S x the density (per world unit)
    #[arg(long, value_name = "S", default_value = "1", value_parser = parse_scale)]
    pub scale: f64,
    /// Refuse .vdb grids whose active voxels (tiles expanded) would need more memory than this
    /// to import (bytes, or K/M/G/T: 512M, 8G)
    #[arg(long, value_name = "SIZE", default_value = crate::memory::DEFAULT_LIMIT, value_parser = crate::memory::parse_size)]
    pub max_memory: u64,
    /// The grid file to write (replaced atomically)
    #[arg(short, long, value_name = "GRID")]
    pub output: PathBuf,
    /// Also write sigma_t as a dense Mitsuba 3 .vol file
    #[arg(long, value_name = "FILE.vol")]
    pub export_vol: Option<PathBuf>,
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

/// A finite, positive `--scale`.
fn parse_scale(text: &str) -> Result<f64, String> {
    let s: f64 = text.trim().parse().map_err(|_| format!("{text:?} is not a number"))?;
    if !(s.is_finite() && s > 0.0) {
        return Err(format!("{text:?}: the scale must be finite and positive"));
    }
    Ok(s)
}

fn vdb_report(r: &VdbImport) -> String {
    let t = r.transform;
    let tiles = if r.active_tiles > 0 {
        format!(" ({} from {} active tiles)", r.tile_voxels, r.active_tiles)
    } else {
        String::new()
    };
    format!(
        "openvdb grid     '{}' ({}{}), compression {}\n\
         openvdb gamma    {}\n\
         openvdb map      voxel size {}, translation ({}) (voxel centres at index points)\n\
         openvdb voxels   {} active{tiles}, index box ({}) to ({}), {} leaves\n\
         openvdb index of voxel 0  ({})\n",
        r.sigma_grid,
        r.class.as_deref().unwrap_or("no class"),
        if r.half { ", half floats" } else { "" },
        r.compression,
        r.gamma_grid
            .as_deref()
            .map_or("none (gamma = 1)".to_string(), |g| format!("from grid '{g}'")),
        number(t.voxel_size),
        numbers(t.translation),
        r.active_voxels,
        list(r.index_min),
        list(r.index_max),
        r.leaves,
        list(r.base),
    )
}

fn check_paths(args: &ImportArgs) -> Result<()> {
    let mut inputs = vec![("SIGMA", args.sigma.as_path())];
    if let Some(g) = &args.gamma {
        inputs.push(("GAMMA", g.as_path()));
    }
    if let Some(a) = &args.albedo {
        inputs.push(("ALBEDO", a.as_path()));
    }
    let mut outputs = vec![("-o", args.output.as_path())];
    if let Some(v) = &args.export_vol {
        outputs.push(("--export-vol", v.as_path()));
    }
    atomic::check_paths(&inputs, &outputs)?;
    atomic::expect_extension("-o", &args.output, "nxg", "a nonexp grid")?;
    match &args.export_vol {
        Some(v) => atomic::expect_extension("--export-vol", v, "vol", "a Mitsuba 3 volume"),
        None => Ok(()),
    }
}

/// The report printed after a successful import.
pub fn report(grid: &SparseGrid, output: &Path, file_bytes: u64) -> String {
    let m = grid.memory();
    let n = grid.resolution();
    let table = u64::from(grid.bricks_per_axis()).pow(3);
    let gamma = match grid.gamma() {
        ChannelData::Constant(g) if *g == 1.0 => "constant 1 (exponential everywhere)".to_string(),
        ChannelData::Constant(g) => format!("constant {}", number(f64::from(*g))),
        _ => "per voxel".to_string(),
    };
    format!(
        "wrote {}\n\
         resolution       {n}^3 ({} voxels)\n\
         occupied voxels  {} ({:.2}% empty)\n\
         bricks           {} of {table} occupied (8^3 voxels each)\n\
         gamma            {gamma}\n\
         placement        origin ({}), voxel size {}\n\
         memory           payload {} B, index {} B, total {} B\n\
         file size        {file_bytes} B\n",
        output.display(),
        m.dense_voxels(),
        m.occupied_voxels,
        m.percent_empty(),
        m.occupied_bricks,
        numbers(grid.origin().map(f64::from)),
        number(f64::from(grid.voxel_size())),
        m.payload_bytes,
        m.index_bytes,
        m.total_bytes(),
    )
}

/// `nonexp import`.
pub fn run(args: &ImportArgs) -> Result<()> {
    check_paths(args)?;
    let vdb = GridFormat::of(&args.sigma) == GridFormat::Vdb;
    if !vdb {
        let only_vdb = [
            ("--grid", args.grid.is_some()),
            ("--gamma-grid", args.gamma_grid.is_some()),
            ("--scale", args.scale != 1.0),
        ];
        if let Some((flag, _)) = only_vdb.iter().find(|(_, given)| *given) {
            return Err(usage(format!(
                "{flag} applies to .vdb input only; {} is a dense volume",
                args.sigma.display()
            )));
        }
    } else if args.gamma.is_some() || args.albedo.is_some() {
        return Err(usage(format!(
            "--gamma and --albedo take dense volumes; for {} use --gamma-grid NAME (a grid of the same file); albedo from .vdb is not supported",
            args.sigma.display()
        )));
    }
    let mut vdb_text = String::new();
    let grid = if vdb {
        let options = OpenOptions {
            grid: args.grid.as_deref(),
            gamma_grid: args.gamma_grid.as_deref(),
            scale: args.scale,
            max_memory: args.max_memory,
        };
        let started = std::time::Instant::now();
        let (grid, r) = open_vdb(&args.sigma, &options).map_err(|e| {
            crate::grid_input::open_error(e, "SIGMA", "raise the limit with --max-memory")
        })?;
        let seconds = started.elapsed().as_secs_f64();
        vdb_text = vdb_report(&r);
        vdb_text.push_str(&format!(
            "openvdb read     {:.1} ms (file read, decode, grid build)\n",
            seconds * 1e3
        ));
        grid
    } else {
        let dense = [
            ("SIGMA", Some(&args.sigma)),
            ("--gamma", args.gamma.as_ref()),
            ("--albedo", args.albedo.as_ref()),
        ];
        for (role, path) in dense.iter().filter_map(|(r, p)| p.map(|p| (r, p))) {
            atomic::check_size(role, path, args.max_memory, "the limit is --max-memory")?;
        }
        match import_dense_with(&args.sigma, args.gamma.as_deref(), args.albedo.as_deref()) {
            Ok(grid) => grid,
            Err(e) if e.io_error().is_some() => {
                return Err(anyhow::Error::new(e).context("import: reading input"))
            }
            Err(e) => return Err(usage(e.to_string())),
        }
    };
    let grid = grid
        .with_storage(args.storage)
        .map_err(|e| usage(format!("--storage {}: {e}", args.storage)))?;
    let mut bytes = Vec::with_capacity(usize::try_from(format::encoded_len(&grid)).unwrap_or(0));
    format::write_grid(&grid, &mut bytes).context("import: encoding the grid")?;
    atomic::write(&args.output, &bytes)?;
    let file_bytes = bytes.len() as u64;
    drop(bytes);
    let mut text = report(&grid, &args.output, file_bytes);
    text.push_str(&vdb_text);
    if let Some(path) = &args.export_vol {
        let mut dense = Vec::new();
        vol::write_vol(&grid, &mut dense).context("import: encoding the .vol file")?;
        atomic::write(path, &dense)?;
        text.push_str(&format!("vol              {} ({} B)\n", path.display(), dense.len()));
    }
    say_raw!("{text}");
    Ok(())
}
