//! The font charts are drawn with, embedded so that text renders on a machine without system
//! fonts: DejaVu Sans 2.37 (Bitstream Vera license, `assets/DejaVuSans-LICENSE.txt`).

use anyhow::{anyhow, Result};
use plotters::style::{register_font, FontStyle};

static DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The family name charts use.
pub const FAMILY: &str = "sans-serif";

/// Registers the embedded font under [`FAMILY`] (every style falls back to it).
pub fn register() -> Result<()> {
    register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS)
        .map_err(|_| anyhow!("the embedded font is not a valid TrueType file"))
}
