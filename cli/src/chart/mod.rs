//! `nonexp chart …`: charts rendered to PNG with the numbers behind them as CSV.

pub mod access;
pub mod convergence;
pub mod inverse;
pub mod march;
pub mod montage;
pub mod reciprocity;
pub mod render_error;

use clap::{Args, Subcommand};

#[derive(Subcommand, Debug)]
pub enum ChartCommand {
    /// The f32 inverse tau = f^-1(y, gamma): accuracy vs cost and stability maps of ours,
    /// Newton-1..8 (the official operator) and the literal closed form.
    #[command(long_about = inverse::LONG_ABOUT)]
    Inverse(InverseArgs),
    /// Grid marchers: error against time of the exact DDA and fixed-step marching (several
    /// step sizes), exponential and non-exponential, on the embedded shell scene.
    #[command(long_about = march::LONG_ABOUT)]
    March(march::MarchArgs),
    /// Prefiltering: L1 loss against iteration for exp and nonexp fits on the procedural
    /// scenes, plus a table of sparse sizes, held-out losses and fit times per resolution.
    #[command(long_about = convergence::LONG_ABOUT)]
    Convergence(convergence::ConvergenceArgs),
    /// Image error against the triangle reference (MSE x100) of the naive voxelization, the exp
    /// fit and the nonexp fit per scene and resolution, their render cost, and montages.
    #[command(name = "render-error", long_about = render_error::LONG_ABOUT)]
    RenderError(render_error::RenderErrorArgs),
    /// Volume access: bytes of voxel data read per path sample against resolution per scene,
    /// nonexp and exp renders, and whether it grows sublinearly.
    #[command(long_about = access::LONG_ABOUT)]
    Access(access::AccessArgs),
    /// Non-reciprocity |T(a->b) - T(b->a)| across two voxels over sigma_0, sigma_1 in [0, 4],
    /// heat maps for (gamma_0, gamma_1) = (0.1, 0.5) and (0, 1), plus the grid as CSV.
    #[command(long_about = reciprocity::LONG_ABOUT)]
    Reciprocity(reciprocity::ReciprocityArgs),
}

/// How much `chart inverse` (and `demo`) measures.
#[derive(Args, Debug, Clone)]
pub struct MeasureArgs {
    /// Number of (y, gamma) f32 inputs the errors and timings of panel A are taken over.
    #[arg(long, value_name = "N", default_value_t = 100_000, value_parser = clap::value_parser!(u32).range(100..=20_000_000))]
    pub inputs: u32,
    /// Timing repetitions per method; the median time is reported.
    #[arg(long, value_name = "R", default_value_t = 9, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub reps: u32,
    /// Seed of the input sweep (the same seed gives the same inputs).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl MeasureArgs {
    pub fn options(&self) -> nonexp_measure::inverse::Options {
        nonexp_measure::inverse::Options {
            inputs: self.inputs as usize,
            reps: self.reps as usize,
            seed: self.seed,
        }
    }
}

#[derive(Args, Debug)]
pub struct InverseArgs {
    /// The PNG to write; the numbers of panel A go next to it with the extension .csv.
    /// Parent directories are created; both files are replaced atomically.
    #[arg(short, long, value_name = "FILE.png", default_value = "out/inverse.png")]
    pub output: std::path::PathBuf,
    #[command(flatten)]
    pub measure: MeasureArgs,
}

pub fn run(cmd: &ChartCommand) -> anyhow::Result<()> {
    match cmd {
        ChartCommand::Inverse(args) => inverse::run(args),
        ChartCommand::March(args) => march::run(args),
        ChartCommand::Convergence(args) => convergence::run(args),
        ChartCommand::RenderError(args) => render_error::run(args),
        ChartCommand::Access(args) => access::run(args),
        ChartCommand::Reciprocity(args) => reciprocity::run(args),
    }
}

/// A drawing area of a chart bitmap.
pub type Area<'a> =
    plotters::prelude::DrawingArea<plotters::prelude::BitMapBackend<'a>, plotters::coord::Shift>;

/// Chart text in the embedded font.
pub fn text(size: u32) -> plotters::style::TextStyle<'static> {
    use plotters::style::IntoFont as _;
    (crate::font::FAMILY, f64::from(size)).into_font().color(&plotters::style::BLACK)
}

/// The two models' colours in every chart.
pub const NONEXP: plotters::style::RGBColor = plotters::style::RGBColor(0, 84, 200);
pub const EXP: plotters::style::RGBColor = plotters::style::RGBColor(220, 110, 0);
pub const SPLIT: plotters::style::RGBColor = plotters::style::RGBColor(0, 150, 70);

/// An 8-bit RGB PNG of a rendered chart bitmap.
pub fn rgb_png(width: u32, height: u32, pixels: &[u8]) -> anyhow::Result<Vec<u8>> {
    use anyhow::Context;
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, width, height);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().context("encoding PNG")?;
        writer.write_image_data(pixels).context("encoding PNG")?;
        writer.finish().context("encoding PNG")?;
    }
    Ok(out)
}
