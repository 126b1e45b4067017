//! `nonexp voxelize`: triangle mesh -> sparse grid file with initial sigma_t, gamma = 1, albedo.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

pub const LONG_ABOUT: &str = "Voxelize the surface of a triangle mesh into a sparse grid file.";

#[derive(Args, Debug)]
pub struct VoxelizeArgs {
    /// Input mesh (Wavefront OBJ, with or without materials).
    pub mesh: PathBuf,
    /// Grid resolution n (n^3 voxels), at most 256.
    #[arg(long, value_name = "N")]
    pub res: u32,
    /// Output grid file.
    #[arg(short, long, value_name = "GRID")]
    pub output: PathBuf,
}

pub fn run(_args: &VoxelizeArgs) -> Result<()> {
    bail!("not yet implemented")
}
