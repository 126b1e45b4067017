//! `nonexp`: the command-line layer over `nonexp-core`.
//!
//! Each subcommand lives in its own module; this file only parses arguments, dispatches and
//! turns errors into exit statuses (0 success, 1 runtime failure, 2 usage or input error).

mod atomic;
mod chart;
mod csv_filter;
mod demo;
mod error;
mod font;
mod kernel_cmd;
mod measure;
mod progress;
mod sweep;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::error::UsageError;

/// Non-exponential transmittance (Vicini, Jakob, Kaplanyan 2021) from the command line.
///
/// The model: kernel f(tau, g) = g e^-tau + (1-g) max(0, 1 - tau/2) (optical depth tau >= 0,
/// transmittance mode g in [0, 1], g = 1 exponential, g = 0 linear), its inverse
/// tau = f^-1(y, g), and the telescoping ray-marching step T' = f(f^-1(T, g) + sigma dt, g).
///
/// Exit status: 0 success, 1 runtime failure (I/O, rendering), 2 usage or input error.
const EXAMPLES: &str = "\
Examples:
  printf '0,0.5\\n1,1\\n' | nonexp kernel eval       # T = f(tau, gamma) per row, f32
  echo '0.5,1' | nonexp kernel inverse --f64         # tau = -ln 0.5 in f64
  nonexp chart inverse -o out/inverse.png            # chart + out/inverse.csv
  nonexp demo                                        # everything into out/demo/";

#[derive(Parser)]
#[command(name = "nonexp", version, about, long_about, propagate_version = true, after_help = EXAMPLES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate a core function on CSV rows from stdin, one result per line on stdout.
    #[command(long_about = kernel_cmd::LONG_ABOUT)]
    Kernel(kernel_cmd::KernelArgs),
    /// Render a chart to PNG (plus the numbers behind it as CSV).
    #[command(subcommand)]
    Chart(chart::ChartCommand),
    /// Write every demo artefact (charts, accuracy tables) into one directory.
    #[command(long_about = demo::LONG_ABOUT)]
    Demo(demo::DemoArgs),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Kernel(args) => kernel_cmd::run(&args),
        Command::Chart(cmd) => chart::run(&cmd),
        Command::Demo(args) => demo::run(&args),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            if let Some(usage) = err.downcast_ref::<UsageError>() {
                eprintln!("{usage}");
                ExitCode::from(2)
            } else {
                eprintln!("error: {err:#}");
                ExitCode::from(1)
            }
        }
    }
}
