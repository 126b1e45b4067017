//! `nonexp import SIGMA [--gamma GAMMA] -o GRID [--export-vol FILE.vol]`: dense volumes (NumPy
//! `.npy`, Mitsuba 3 `.vol`) into a sparse grid file, with a short report of what was written.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use nonexp_grid::dense::{import_dense, vol};
use nonexp_grid::format;
use nonexp_grid::{ChannelData, SparseGrid, Storage};

use crate::atomic;
use crate::error::UsageError;

pub const LONG_ABOUT: &str = "\
Import a dense sigma_t volume (and optionally a gamma volume) into a sparse grid file.

Input formats, chosen by extension:
  .npy  NumPy array, dtype float32 ('<f4' or '>f4'), C order, shape (n, n, n) indexed [z, y, x] \
(x fastest), format versions 1.0 to 3.0. Placed in the unit cube (voxel size 1/n).
  .vol  Mitsuba 3 grid volume: 'VOL' version 3, float32 encoding, n x n x n, 1 channel. Its \
bounding box (a cube) gives the placement: origin = min corner, voxel size = edge / n.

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
    /// sigma_t as a dense n^3 volume (.npy float32 or .vol)
    #[arg(value_name = "SIGMA")]
    pub sigma: PathBuf,
    /// gamma volume of the same shape (default: 1 everywhere, exponential)
    #[arg(long, value_name = "GAMMA")]
    pub gamma: Option<PathBuf>,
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

fn check_paths(args: &ImportArgs) -> Result<()> {
    let mut inputs = vec![("SIGMA", args.sigma.as_path())];
    if let Some(g) = &args.gamma {
        inputs.push(("GAMMA", g.as_path()));
    }
    let mut outputs = vec![("-o", args.output.as_path())];
    if let Some(v) = &args.export_vol {
        outputs.push(("--export-vol", v.as_path()));
    }
    atomic::check_paths(&inputs, &outputs)
}

/// The report printed after a successful import.
pub fn report(grid: &SparseGrid, output: &Path, file_bytes: u64) -> String {
    let m = grid.memory();
    let n = grid.resolution();
    let table = u64::from(grid.bricks_per_axis()).pow(3);
    let gamma = match grid.gamma() {
        ChannelData::Constant(g) if *g == 1.0 => "constant 1 (exponential everywhere)".to_string(),
        ChannelData::Constant(g) => format!("constant {g}"),
        _ => "per voxel".to_string(),
    };
    let o = grid.origin();
    format!(
        "wrote {}\n\
         resolution       {n}^3 ({} voxels)\n\
         occupied voxels  {} ({:.2}% empty)\n\
         bricks           {} of {table} occupied (8^3 voxels each)\n\
         gamma            {gamma}\n\
         placement        origin ({}, {}, {}), voxel size {}\n\
         memory           payload {} B, index {} B, total {} B\n\
         file size        {file_bytes} B\n",
        output.display(),
        m.dense_voxels(),
        m.occupied_voxels,
        m.percent_empty(),
        m.occupied_bricks,
        o[0],
        o[1],
        o[2],
        grid.voxel_size(),
        m.payload_bytes,
        m.index_bytes,
        m.total_bytes(),
    )
}

/// `nonexp import`.
pub fn run(args: &ImportArgs) -> Result<()> {
    check_paths(args)?;
    let grid = match import_dense(&args.sigma, args.gamma.as_deref()) {
        Ok(grid) => grid,
        Err(e) if e.io_error().is_some() => {
            return Err(anyhow::Error::new(e).context("import: reading input"))
        }
        Err(e) => return Err(usage(e.to_string())),
    };
    let grid = grid
        .with_storage(args.storage)
        .map_err(|e| usage(format!("--storage {}: {e}", args.storage)))?;
    let mut bytes = Vec::with_capacity(usize::try_from(format::encoded_len(&grid)).unwrap_or(0));
    format::write_grid(&grid, &mut bytes).context("import: encoding the grid")?;
    atomic::write(&args.output, &bytes)?;
    drop(bytes);
    let file_bytes = fs::metadata(&args.output)
        .with_context(|| format!("reading the size of {}", args.output.display()))?
        .len();
    let mut text = report(&grid, &args.output, file_bytes);
    if let Some(path) = &args.export_vol {
        let mut dense = Vec::new();
        vol::write_vol(&grid, &mut dense).context("import: encoding the .vol file")?;
        atomic::write(path, &dense)?;
        text.push_str(&format!("vol              {} ({} B)\n", path.display(), dense.len()));
    }
    say_raw!("{text}");
    Ok(())
}
