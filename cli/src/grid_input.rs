//! The GRID argument of `transmittance`, `render-transmittance` and `bench --grid`, read by
//! [`nonexp_grid::open()`], and the flag values the grid commands share.

use anyhow::Result;
use nonexp_grid::open::{OpenError, OpenOptions};
use nonexp_grid::{SparseGrid, Storage};
use std::path::Path;

use crate::error::UsageError;
use nonexp_measure::readable::{number, numbers, plural};

/// What the GRID argument accepts (for `--help` texts).
pub const GRID_HELP: &str = "\
GRID is a nonexp grid file (written by 'nonexp import', conventionally .nxg; any extension \
other than .npy/.vol/.vdb is read as a grid file). A dense sigma_t volume (.npy float32 (nz, ny, nx) \
or Mitsuba 3 .vol) or an OpenVDB .vdb file (its 'density' grid, or its only scalar grid) is \
also accepted and imported on the fly as 'nonexp import' would, with gamma = 1 everywhere \
(exponential). A missing, unreadable-as-grid or invalid file is an input \
error (exit status 2) with a message naming the file and the problem.";

/// The `--storage` values of the commands that write grids, for clap (listed in `--help`).
pub fn storage_parser() -> impl clap::builder::TypedValueParser<Value = Storage> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(Storage::NAMES)
        .map(|name: String| name.parse::<Storage>().unwrap_or_default())
}

/// Loads the grid `path` names; `role` names the argument in messages (e.g. "GRID").
pub fn load(path: &Path, role: &str) -> Result<SparseGrid> {
    crate::atomic::check_input(role, path)?;
    nonexp_grid::open_with(path, &OpenOptions::new())
        .map_err(|e| open_error(e, role, "grids are read up to 4 GiB"))
}

/// `e` as the command's error: a usage error (exit status 2) naming the file and `role` when
/// the file is at fault, with `bound` saying how large an input may be when it is too large;
/// an I/O failure (1) otherwise.
pub fn open_error(e: OpenError, role: &str, bound: &str) -> anyhow::Error {
    if e.is_too_large() {
        return UsageError(format!("{e} ({role}; {bound})")).into();
    }
    if !e.is_bad_input() {
        let what = format!("reading {} ({role})", e.path().display());
        return anyhow::Error::new(e).context(what);
    }
    UsageError(match &e {
        OpenError::Grid { path, source } => {
            format!("error: {}: not a valid nonexp grid file ({role}): {source}", path.display())
        }
        OpenError::Dense(_) => format!("error: {role}: {e}"),
        _ => e.to_string(),
    })
    .into()
}

/// `"x,y,z"` as three finite numbers (a clap value parser).
pub fn parse_vec3(text: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!("expected three comma-separated numbers x,y,z, found {:?}", text));
    }
    let mut v = [0.0; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        let x: f64 = p.parse().map_err(|_| format!("{p:?} is not a number"))?;
        if !(x.is_finite() && x.abs() <= f64::from(nonexp_grid::WORLD_LIMIT)) {
            return Err(format!(
                "{p:?} is not a finite number within the world's bound of {:e}",
                nonexp_grid::WORLD_LIMIT
            ));
        }
        *slot = x;
    }
    Ok(v)
}

/// A positive length within the world's bound, in world units (a clap value parser).
pub fn parse_length(text: &str) -> Result<f64, String> {
    let v: f64 = text.trim().parse().map_err(|_| format!("{text:?} is not a number"))?;
    if !(v > 0.0 && v <= f64::from(nonexp_grid::WORLD_LIMIT)) {
        return Err(format!(
            "{text:?}: the length must be positive and at most the world's bound of {:e}",
            nonexp_grid::WORLD_LIMIT
        ));
    }
    Ok(v)
}

/// A positive finite number of voxel lengths for `--march` (a clap value parser).
pub fn parse_step(text: &str) -> Result<f32, String> {
    let v: f32 = text.trim().parse().map_err(|_| format!("{text:?} is not a number"))?;
    if !(MIN_STEP..=MAX_STEP).contains(&v) {
        return Err(format!(
            "{text:?}: the step must be between 1/256 and 64 voxel lengths ({MIN_STEP} to {MAX_STEP})"
        ));
    }
    Ok(v)
}

/// The finest `--march` step, in voxel lengths: 256 samples per voxel crossed, far finer than
/// the marchers' error needs (BENCHMARKS "Marching error vs cost") and a bound on the work.
pub const MIN_STEP: f32 = 1.0 / 256.0;
/// The coarsest `--march` step, in voxel lengths.
pub const MAX_STEP: f32 = 64.0;

/// The marching options of `--march STEP` / `--exp`.
pub fn options(march: Option<f32>, exp: bool) -> nonexp_simd::march::MarchOptions {
    use nonexp_simd::march::MarchOptions;
    let o = match march {
        Some(step) => MarchOptions::fixed_step(step),
        None => MarchOptions::exact(),
    };
    if exp {
        o.exponential()
    } else {
        o
    }
}

/// One line describing the grid (resolution, occupancy, placement).
pub fn describe(grid: &SparseGrid) -> String {
    format!(
        "{}^3, {}, origin ({}), voxel size {}",
        grid.resolution(),
        plural(grid.occupied_voxels(), "occupied voxel"),
        numbers(grid.origin().map(f64::from)),
        number(f64::from(grid.voxel_size()))
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vec3_and_step() {
        assert_eq!(parse_vec3("1, -2,3.5"), Ok([1.0, -2.0, 3.5]));
        assert!(parse_vec3("1,2").is_err());
        assert!(parse_vec3("1,2,x").is_err());
        assert!(parse_vec3("1,2,inf").is_err());
        assert_eq!(parse_step("0.5"), Ok(0.5));
        assert_eq!(parse_step("0.00390625"), Ok(MIN_STEP));
        assert_eq!(parse_step("64"), Ok(MAX_STEP));
        for bad in ["0", "-1", "nan", "inf", "abc", "0.0001", "0.0039", "64.5"] {
            assert!(parse_step(bad).is_err(), "{bad}");
        }
    }
}
