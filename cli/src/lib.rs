//! `nonexp`: the command-line layer over the library crates.
//!
//! Each subcommand lives in its own module; this file only parses arguments, dispatches and
//! turns errors into exit statuses (0 success, 1 runtime failure, 2 usage or input error).
//! It is a library beside the binary so that the fuzz targets reach the stdin CSV filters
//! exactly as the binary runs them.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

/// `println!` for reports, through [`stdout`]: a failed write does not panic, it makes the
/// exit status 1 once the work and its files are done; a broken pipe (`nonexp fit ... | head`)
/// ends the output quietly.
macro_rules! say {
    () => {
        $crate::stdout::write(format_args!("\n"))
    };
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!("{}\n", format_args!($($arg)*)))
    };
}

/// `print!` with the same rule as [`say!`].
macro_rules! say_raw {
    ($($arg:tt)*) => {
        $crate::stdout::write(format_args!($($arg)*))
    };
}

mod atomic;
mod bench_cmd;
mod chart;
mod compare_cmd;
pub mod csv_filter;
mod demo;
mod error;
mod export_cmd;
mod fit_cmd;
mod font;
mod grid_input;
mod image;
mod import_cmd;
pub mod invoke;
pub mod kernel_cmd;
mod memory;
mod progress;
mod render_cmd;
mod render_transmittance_cmd;
mod scene_cmd;
mod stdout;
pub mod transmittance_cmd;
mod voxelize_cmd;

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// Non-exponential transmittance (Vicini, Jakob, Kaplanyan 2021) from the command line.
///
/// The model: kernel f(tau, g) = g e^-tau + (1-g) max(0, 1 - tau/2) (optical depth tau >= 0,
/// transmittance mode g in [0, 1], g = 1 exponential, g = 0 linear), its inverse
/// tau = f^-1(y, g), and the telescoping ray-marching step T' = f(f^-1(T, g) + sigma dt, g).
///
/// Exit status: 0 success, 1 runtime failure (I/O, rendering, a failed write to standard
/// output), 2 usage or input error, 130 and 143 interrupted by SIGINT and SIGTERM.
///
/// Files. Every input must be a regular file (or a link to one): devices, FIFOs and sockets
/// are refused before anything is read, and each kind has a bound (EXR images 1 GiB, .vdb
/// files --max-memory, meshes and their materials and textures as `voxelize --help` says;
/// grid and .npy files are read no further than their headers allow). Outputs are checked
/// before the work (a name too long, a directory that cannot be written, an extension that
/// names another format) and written when it is done, all of a command's outputs or none:
/// each goes to a temporary beside it (.nonexp-HASH-PID-N.tmp), and all are renamed into
/// place together, under a lock on their directories. A link is written through to its
/// target; a FIFO or character device (/dev/stdout, /dev/null) is written into, not
/// replaced; block devices and sockets are refused. SIGINT and SIGTERM remove every
/// temporary before the exit; those a SIGKILL leaves are removed by the next write of the
/// same output.
const EXAMPLES: &str = "\
Examples:
  printf '0,0.5\\n1,1\\n' | nonexp kernel eval                 # T = f(tau, gamma) per row, f32
  echo '0.5,1' | nonexp kernel inverse --f64                 # tau = -ln 0.5 in f64
  nonexp chart inverse -o out/inverse.png                    # chart + out/inverse.csv
  nonexp import sigma.npy --gamma gamma.npy -o g.nxg         # dense volume -> sparse grid file
  nonexp import cloud.vdb --scale 40 -o cloud.nxg            # OpenVDB density grid -> grid file
  echo '-1,0.5,0.5,2,0.5,0.5' | nonexp transmittance g.nxg   # T along a segment (exact DDA)
  nonexp transmittance g.nxg --march 0.5 --exp < segs.csv    # fixed-step trilinear, Beer-Lambert
  nonexp render-transmittance g.nxg --res 400x250 -o t.exr   # + t.png preview
  nonexp scene city-building -o cb.obj && nonexp render cb.obj -o mesh.exr   # the reference
  nonexp render g.nxg -o nonexp.exr --stats s.json           # path-traced grid, + figures
  nonexp chart march -o out/march.png                        # marcher error vs time + out/march.csv
  nonexp bench --json                                        # headline speed ratios as JSON
  nonexp bench --grid g.npy --segments segs.csv --exp        # throughput on given files
  nonexp compare mesh.exr nonexp.exr --json -o diff.png      # MSE, RMSE, max + false-colour map
  nonexp compare --montage mesh.exr exp.exr nonexp.exr -o m.png  # side by side + differences
  nonexp export g.nxg --mitsuba out/mi --spp 64              # Mitsuba 3 scene: mitsuba out/mi/scene.xml
  nonexp demo                                                # everything into out/demo/";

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
    /// Import a dense .npy/.vol volume (sigma_t, gamma, albedo) or an OpenVDB .vdb grid into a sparse grid file.
    #[command(long_about = import_cmd::LONG_ABOUT)]
    Import(import_cmd::ImportArgs),
    /// Transmittance through a grid along segments x0,y0,z0,x1,y1,z1 read from stdin.
    #[command(long_about = transmittance_cmd::LONG_ABOUT, after_help = grid_input::GRID_HELP)]
    Transmittance(transmittance_cmd::TransmittanceArgs),
    /// Render the transmittance through a grid (pinhole camera) to an EXR plus a PNG preview.
    #[command(name = "render-transmittance", long_about = render_transmittance_cmd::LONG_ABOUT, after_help = grid_input::GRID_HELP)]
    RenderTransmittance(render_transmittance_cmd::RenderArgs),
    /// Path-trace a grid (non-exponential or --exp) or a mesh (the reference) to an RGB EXR + PNG.
    #[command(long_about = render_cmd::LONG_ABOUT, after_help = grid_input::GRID_HELP)]
    Render(render_cmd::RenderArgs),
    /// Measure the headline speed ratios (packet vs scalar, nonexp vs exp, cores, inverse).
    #[command(long_about = bench_cmd::LONG_ABOUT)]
    Bench(bench_cmd::BenchArgs),
    /// Write a procedural triangle scene (plane, checkerboards, fractal, city-building, city, trees) as OBJ + MTL.
    #[command(long_about = scene_cmd::LONG_ABOUT)]
    Scene(scene_cmd::SceneArgs),
    /// Voxelize a triangle mesh's surface into a sparse grid (initial sigma_t, gamma = 1, albedo).
    #[command(long_about = voxelize_cmd::LONG_ABOUT)]
    Voxelize(voxelize_cmd::VoxelizeArgs),
    /// Export a grid as a Mitsuba 3 scene (scene.xml + .vol volumes), dense .npy arrays, a NanoVDB or an OpenVDB file.
    #[command(long_about = export_cmd::LONG_ABOUT, after_help = grid_input::GRID_HELP)]
    Export(export_cmd::ExportArgs),
    /// Fit sigma_t and gamma per voxel to the mesh's transmittance (Adam on an L1 loss).
    #[command(long_about = fit_cmd::LONG_ABOUT)]
    Fit(fit_cmd::FitArgs),
    /// Compare EXR images: MSE, RMSE, max |A-B|; a false-colour difference image or a montage.
    #[command(long_about = compare_cmd::LONG_ABOUT, after_long_help = chart::montage::HELP)]
    Compare(compare_cmd::CompareArgs),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Kernel(args) => kernel_cmd::run(&args),
        Command::Chart(cmd) => chart::run(&cmd),
        Command::Demo(args) => demo::run(&args),
        Command::Import(args) => import_cmd::run(&args),
        Command::Transmittance(args) => transmittance_cmd::run(&args),
        Command::RenderTransmittance(args) => render_transmittance_cmd::run(&args),
        Command::Render(args) => render_cmd::run(&args),
        Command::Bench(args) => bench_cmd::run(&args),
        Command::Scene(args) => scene_cmd::run(&args),
        Command::Voxelize(args) => voxelize_cmd::run(&args),
        Command::Fit(args) => fit_cmd::run(&args),
        Command::Compare(args) => compare_cmd::run(&args),
        Command::Export(args) => export_cmd::run(&args),
    }
}

/// Lets values such as `-1` reach their flag's range check, which names the flag and its
/// range, instead of being taken for an unknown flag.
fn negative_values_reach_range_checks(command: clap::Command) -> clap::Command {
    command
        .mut_args(
            |a| if a.get_action().takes_values() { a.allow_negative_numbers(true) } else { a },
        )
        .mut_subcommands(negative_values_reach_range_checks)
}

/// One style for every message: `error: ` first.
fn error_line(message: &str) -> String {
    if message.starts_with("error:") {
        message.to_string()
    } else {
        format!("error: {message}")
    }
}

/// The `nonexp` binary: parses the arguments, runs the subcommand, maps its outcome to the exit
/// status.
pub fn main() -> ExitCode {
    let matches = negative_values_reach_range_checks(Cli::command()).get_matches();
    let cli = match Cli::from_arg_matches(&matches) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    remove_temporaries_on_signals();
    match run_committed(cli).and_then(|()| stdout::finish()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            let failure = invoke::Failure::from(&err);
            eprintln!("{}", error_line(&failure.message));
            ExitCode::from(failure.status)
        }
    }
}

/// Runs the subcommand and puts its outputs in place, all of them or, when it fails, none.
fn run_committed(cli: Cli) -> anyhow::Result<()> {
    let outcome = run(cli).and_then(|()| atomic::commit());
    if outcome.is_err() {
        atomic::discard();
    }
    outcome
}

/// On SIGINT or SIGTERM: removes every temporary of the run (staged outputs included, so that
/// nothing of an interrupted run is left) and exits with the shell's status for the signal,
/// 128 + its number (130, 143). SIGKILL cannot be caught; the temporaries it leaves are
/// removed by the next write of the same output (`nonexp_grid::atomic_file`).
fn remove_temporaries_on_signals() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(signal) = signals.forever().next() {
            atomic::interrupt(std::time::Duration::from_secs(2));
            let _held = nonexp_grid::atomic_file::remove_temporaries();
            let name = if signal == SIGINT { "SIGINT" } else { "SIGTERM" };
            eprintln!("\ninterrupted by {name}: no output written");
            std::process::exit(128 + signal);
        }
    });
}
