//! `nonexp fit`: fits sigma_t (and gamma) of a voxelized grid to the mesh's transmittance.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::{Args, ValueEnum};

pub const LONG_ABOUT: &str = "Fit sigma_t and gamma per voxel to a mesh's transmittance.";

/// Which transmittance model the fit uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Model {
    /// Per-voxel gamma in [0, 1] is fitted with sigma_t.
    Nonexp,
    /// Beer-Lambert: gamma is held at 1.
    Exp,
}

#[derive(Args, Debug)]
pub struct FitArgs {
    /// Voxelized grid (from 'nonexp voxelize').
    pub grid: PathBuf,
    /// The mesh it was voxelized from.
    pub mesh: PathBuf,
    /// Transmittance model.
    #[arg(long, value_enum)]
    pub model: Model,
    /// Output grid file.
    #[arg(short, long, value_name = "FITTED")]
    pub output: PathBuf,
    /// Epochs (each occupied voxel anchors one segment per epoch).
    #[arg(long)]
    pub epochs: Option<u32>,
    /// Write the loss per iteration as CSV.
    #[arg(long, value_name = "CSV")]
    pub log: Option<PathBuf>,
    /// Write a JSON summary.
    #[arg(long, value_name = "JSON")]
    pub summary: Option<PathBuf>,
}

pub fn run(_args: &FitArgs) -> Result<()> {
    bail!("not yet implemented")
}
