//! `nonexp scene`: writes a procedural triangle scene as OBJ + MTL.

use std::path::PathBuf;

use anyhow::{bail, Result};
use clap::Args;

pub const LONG_ABOUT: &str = "Write a procedural triangle scene as Wavefront OBJ plus MTL.";

#[derive(Args, Debug)]
pub struct SceneArgs {
    /// Scene name: plane, checkerboards, fractal, city-building, city, trees.
    pub name: String,
    /// Output OBJ path (the .mtl is written beside it).
    #[arg(short, long, value_name = "OBJ")]
    pub output: PathBuf,
    /// Seed for the scenes with random parts.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

pub fn run(_args: &SceneArgs) -> Result<()> {
    bail!("not yet implemented")
}
