//! `nonexp bench [--json]`: the headline speed ratios, measured side by side in one run; and
//! `nonexp bench --grid G --segments S.csv`: throughput of our exact transmittance on given
//! files (to put next to the OpenVDB peer's numbers on the same data).

use std::fs::File;
use std::io::BufReader;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use nonexp_measure::files::{self, Throughput};
use nonexp_measure::fitted;
use nonexp_measure::headline::{self, Settings};
use nonexp_measure::json::{comparison_json, cpu_json, cpu_line, fitted_json, timed_json};
use nonexp_simd::march::MarchOptions;
use nonexp_simd::Segment;
use serde_json::{json, Map, Value};

use crate::csv_filter::{for_each_row, RowError};
use crate::error::UsageError;
use crate::grid_input;
use crate::progress::Progress;

fn available_parallelism() -> usize {
    std::thread::available_parallelism().map_or(0, std::num::NonZeroUsize::get)
}

pub const LONG_ABOUT: &str = "\
Measure the headline speed ratios side by side in one run (a release build; takes about 10-30 s \
on a 2-core machine plus the fitted grid's build, --quick a couple of seconds with tiny workloads for smoke tests). Each \
comparison alternates its variants pass by pass (A B A B ...), after one untimed warm-up pass \
each, and compares the median pass times, so machine noise hits both sides alike.

  packet_vs_scalar_coherent    8-lane packet marcher (transmittance_many, one thread) vs the scalar \
single-ray marcher (transmittance_many with Lanes::Scalar), throughput ratio, one thread: shell(128), the \
400x250 default camera (100,000 rays), exact DDA, non-exponential.
  packet_vs_scalar_incoherent  the same on 100,000 random segments (endpoints uniform in \
[-0.3, 1.3]^3) through shell(128); ..._random24 on random_grid(24) (40% occupied, every voxel its \
own gamma).
  nonexp_vs_exp                cost ratio non-exponential / exponential, packet marcher, one \
thread, shell(128) camera rays (..._random24: random segments on random_grid(24), where no runs \
of equal gamma fuse).
  cores_scaling                throughput with 2 threads / 1 thread: transmittance_many in pools of 2 and 1 threads on \
rayon pools of 1 and 2 threads, shell(128) camera rays.
  nonexp_vs_exp_fitted         nonexp_vs_exp on a fitted grid: city-building (the procedural scene) \
voxelized at 64^3 with SGGX matrices and fitted with --model nonexp --epochs 32 --lr-gamma 0.15 \
(gamma quartiles close to the default 256-epoch fit's; about 5-15 s, built once before the \
comparisons and not timed; --quick: 16^3, 2 epochs), exp marching the same \
grid with gamma ignored; 100,000 segments of length 8 from points uniform on the sphere of radius \
4 towards points uniform in [-1, 1]^3 (the grid spans about [-1.05, 1.05]^3). The grid has SGGX \
matrices: both variants read them, in packets.
  sggx_packet_vs_scalar        packet_vs_scalar on the same fitted SGGX grid: transmittance_many \
with default lanes / .scalar(), one thread, exact DDA, non-exponential, the 400x250 default \
camera direction framing the grid's box (Camera::showing).
  split_vs_nonexp_fitted       cost ratio nonexp-split / nonexp: the same scene voxelized with \
--split (mixed-normal voxels cut in two) and fitted alike, against the fitted grid above, the \
same segments, transmittance_many, one thread. Exact packets through split voxels run the \
scalar path lane by lane, so this is the packet API's cost; ..._scalar compares the scalar \
marchers (.scalar()), where the only extra work is the plane cut in split voxels.
  inverse_vs_newton5           throughput of the core's scalar f32 inverse \
(nonexp_core::inverse::optical_depth) / Newton-5 (nonexp_core::reference::newton(y, g, 5)), \
the same 65,536 inputs (y half log-uniform in [1e-6, 1], half uniform; gamma uniform).

Also reported: segments (or evaluations) per second of every variant, voxel steps per second \
(voxel-level DDA iterations counted with count_many in an untimed pass, divided by the time), \
the raw pass times, thread counts, the fitted grid ('fitted_grid' in the JSON: resolution, \
epochs, occupied voxels, gamma quartiles, held-out L1, build seconds), and the CPU features detected at run time and compiled in. \
Ratios above 1 mean the first-named variant is faster, except nonexp_vs_exp (a cost ratio). The same ratios taken from each variant's best (fastest) pass are listed too ('best_pass_ratios' in the JSON): on a loaded machine they are closer to the uncontended figures.

With --grid G --segments S.csv: time our exact transmittance over the given grid (a nonexp grid \
file, or a dense .npy/.vol imported with gamma = 1: the OpenVDB peer's input) and the segments \
(CSV x0,y0,z0,x1,y1,z1, world units; '#' and blank lines skipped; a regular file of at most 1 GiB \
with at least one segment, every finite coordinate within 1e30), exponential with --exp: the \
scalar marcher on 1 thread, the packet marcher on 1 thread, and the packet marcher on --threads \
threads (default 2), --repeat R alternating passes each (default 20); 'parallel' is timed like the \
others (its threads idle during the other variants' passes, as the peer's do), 'parallel_warm' \
right after an untimed parallel pass (steady state: on a VM, waking idle vCPUs can cost about a \
millisecond per pass, which dominates passes of a few milliseconds). Prints per pass the voxel \
steps (DDA iterations in occupied bricks), brick steps (empty 8^3 bricks crossed whole), the \
voxels of the dense n^3 box the segments cross (an algorithm-independent count, as the peer's \
dense_voxels_crossed) and sum T, then per variant the median and best pass, segments/s and \
voxel steps/s.

Output: a table on stdout, or with --json one JSON object. Exit status 0 success; 2 bad \
arguments, a bad grid or a malformed segments file ('error: S.csv: line N: ...'); 1 on I/O failure.";

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Tiny workloads (for tests): the numbers are not meaningful.
    #[arg(long)]
    pub quick: bool,
    /// Timed passes per variant (default: 21, or 20 with --grid, 3 with --quick).
    #[arg(long, value_name = "R", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub repeat: Option<u32>,
    /// Grid for the file mode (nonexp grid file, or .npy/.vol imported with gamma = 1).
    #[arg(long, value_name = "G", requires = "segments")]
    pub grid: Option<PathBuf>,
    /// Segments CSV for the file mode (x0,y0,z0,x1,y1,z1 per line).
    #[arg(long, value_name = "S.csv", requires = "grid")]
    pub segments: Option<PathBuf>,
    /// File mode: Beer-Lambert instead of non-exponential.
    #[arg(long, requires = "grid")]
    pub exp: bool,
    /// File mode: threads of the parallel variant.
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: u32,
}

fn run_headline(args: &BenchArgs) -> Result<()> {
    let start = Instant::now();
    let quick = args.quick;
    let passes = args.repeat.unwrap_or(if quick { 3 } else { 21 });
    let (n, epochs) = fitted::size(quick);
    let what = format!("fitting {} {n}^3, {epochs} epochs", fitted::SCENE);
    let mut progress = Progress::new(fitted::steps(quick), &what);
    let fit = fitted::build(quick, |k| progress.step(k, &what)).map_err(anyhow::Error::msg)?;
    progress.finish();
    let mut progress = Progress::new(headline::TOTAL as u64, "comparisons");
    let h = headline::measure(Settings { quick, passes }, &fit, |_, _| {
        progress.step(1, "comparisons");
    })
    .map_err(anyhow::Error::msg)?;
    progress.finish();
    let elapsed = start.elapsed().as_secs_f64();
    let mut root = Map::new();
    for c in &h.comparisons {
        root.insert(c.key.into(), json!(c.ratio()));
    }
    let best: Map<String, Value> =
        h.comparisons.iter().map(|c| (c.key.to_string(), json!(c.ratio_best()))).collect();
    root.insert("best_pass_ratios".into(), Value::Object(best));
    let details: Map<String, Value> = h
        .comparisons
        .iter()
        .map(|c| (c.key.to_string(), comparison_json(c, h.inverse_passes)))
        .collect();
    root.insert("details".into(), Value::Object(details));
    root.insert("fitted_grid".into(), fitted_json(&fit));
    root.insert("cpu".into(), cpu_json());
    root.insert("threads_global_pool".into(), json!(rayon::current_num_threads()));
    root.insert("available_parallelism".into(), json!(available_parallelism()));
    root.insert("passes".into(), json!(passes));
    root.insert("quick".into(), json!(quick));
    root.insert("elapsed_s".into(), json!(elapsed));
    if args.json {
        say!("{}", Value::Object(root));
        return Ok(());
    }
    let note = if quick { " (--quick: tiny workloads, not meaningful)" } else { "" };
    say!(
        "nonexp bench: ratios of median pass times, {passes} alternating passes per variant{note}"
    );
    say!(
        "{:<38} {:>7} {:>7}  {:<44} workload",
        "comparison",
        "ratio",
        "(best)",
        "per variant (median)"
    );
    for c in &h.comparisons {
        let (unit, workload) = match c.counts {
            Some(_) => ("Mseg/s", c.description.clone()),
            None => ("Meval/s", format!("{} inputs, 1 thread", c.items)),
        };
        let parts: Vec<String> = c
            .variants
            .iter()
            .map(|t| format!("{} {:.2} {unit}", t.name, c.items as f64 / t.median / 1e6))
            .collect();
        say!(
            "{:<38} {:>6.2}x {:>6.2}x  {:<44} {}",
            c.key,
            c.ratio(),
            c.ratio_best(),
            parts.join(", "),
            workload
        );
    }
    say!();
    say!("voxel steps per second (steps from count_many, untimed):");
    for c in &h.comparisons {
        let Some(k) = c.counts else { continue };
        let parts: Vec<String> = c
            .variants
            .iter()
            .map(|t| format!("{} {:.1} M", t.name, k.voxel_steps as f64 / t.median / 1e6))
            .collect();
        say!(
            "  {:<36} {} voxel + {} brick steps per pass: {}",
            c.key,
            k.voxel_steps,
            k.brick_steps,
            parts.join(", ")
        );
    }
    say!();
    say!(
        "fitted grid: {} {}^3, {} voxels, {} epochs, gamma quartiles {:.3?}, held-out L1 {:.4}, built in {:.1} s (untimed)",
        fitted::SCENE,
        fit.resolution,
        fit.grid.occupied_voxels(),
        fit.epochs,
        fit.gamma_quartiles,
        fit.heldout_l1,
        fit.build_s
    );
    say!("cpu: {}", cpu_line());
    say!(
        "threads: global pool {}, available parallelism {}; measured in {elapsed:.1} s",
        rayon::current_num_threads(),
        available_parallelism()
    );
    Ok(())
}

/// The longest `--segments` file: about 20 million rows of six numbers, 0.5 GB of segments.
const MAX_SEGMENT_FILE_BYTES: u64 = 1 << 30;

/// Reads `x0,y0,z0,x1,y1,z1` rows.
fn read_segments(path: &std::path::Path) -> Result<Vec<Segment>> {
    crate::atomic::check_size(
        "--segments",
        path,
        MAX_SEGMENT_FILE_BYTES,
        "segment files are read up to 1 GiB",
    )?;
    let file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let mut input = BufReader::new(file);
    let mut segs = Vec::new();
    let mut values: Vec<f32> = Vec::with_capacity(6);
    let r = for_each_row(&mut input, |line, text| {
        segs.push(crate::csv_filter::segment_row(text, line, &mut values)?);
        Ok(())
    });
    match r {
        Ok(()) if segs.is_empty() => Err(UsageError(format!(
            "error: {}: no segments in the file (--segments): a throughput needs at least one",
            path.display()
        ))
        .into()),
        Ok(()) => Ok(segs),
        Err(RowError::Input { line, message }) => {
            Err(UsageError(format!("error: {}: line {line}: {message}", path.display())).into())
        }
        Err(RowError::Io(e)) => {
            Err(anyhow::Error::new(e).context(format!("reading {}", path.display())))
        }
    }
}

fn run_files(
    args: &BenchArgs,
    grid_path: &std::path::Path,
    seg_path: &std::path::Path,
) -> Result<()> {
    let grid = grid_input::load(grid_path, "--grid")?;
    let segs = read_segments(seg_path)?;
    let passes = args.repeat.unwrap_or(if args.quick { 3 } else { 20 });
    let options =
        if args.exp { MarchOptions::exact().exponential() } else { MarchOptions::exact() };
    let t: Throughput = files::measure(&grid, &segs, &options, args.threads as usize, passes)
        .map_err(anyhow::Error::msg)?;
    let (n, k, crossed) = (segs.len(), t.counts, t.dense_voxels_crossed);
    let model = if args.exp { "exponential" } else { "non-exponential" };
    if args.json {
        let mut variants = Map::new();
        for (var, threads) in &t.variants {
            let mut o = timed_json(var, n, Some(k.voxel_steps), "segments");
            o.insert("threads".into(), json!(threads));
            o.insert("dda_steps_per_s".into(), json!(k.steps() as f64 / var.median));
            o.insert("dense_voxels_crossed_per_s".into(), json!(crossed as f64 / var.median));
            variants.insert(var.name.into(), Value::Object(o));
        }
        let j = json!({
            "grid": grid_path.display().to_string(),
            "segments_file": seg_path.display().to_string(),
            "resolution": grid.resolution(),
            "occupied_voxels": grid.occupied_voxels(),
            "segments": n,
            "model": model,
            "passes": passes,
            "voxel_steps_per_pass": k.voxel_steps,
            "brick_steps_per_pass": k.brick_steps,
            "dense_voxels_crossed": crossed,
            "sum_t": t.sum_t,
            "max_abs_packet_minus_scalar": t.max_abs_packet_minus_scalar,
            "parallel_matches_serial": t.parallel_matches_serial,
            "variants": Value::Object(variants),
            "cpu": cpu_json(),
        });
        say!("{j}");
        return Ok(());
    }
    say!(
        "grid={} n={} occupied_voxels={} segments={n} repeat={passes} model=exact-dda-{model}",
        grid_path.display(),
        grid.resolution(),
        grid.occupied_voxels()
    );
    say!(
        "per_pass: voxel_steps={} brick_steps={} dense_voxels_crossed={crossed} sum_T={:.8} max|packet-scalar|={:e} parallel_matches_serial={}",
        k.voxel_steps,
        k.brick_steps,
        t.sum_t,
        t.max_abs_packet_minus_scalar,
        u8::from(t.parallel_matches_serial)
    );
    for (var, threads) in &t.variants {
        let m = var.median;
        say!(
            "{:<8} threads={threads} median_pass_s={m:.6} best_pass_s={:.6} segments_per_s={:.4e} voxel_steps_per_s={:.4e} dda_steps_per_s={:.4e} dense_crossings_per_s={:.4e}",
            var.name,
            var.best,
            n as f64 / m,
            k.voxel_steps as f64 / m,
            k.steps() as f64 / m,
            crossed as f64 / m
        );
    }
    Ok(())
}

pub fn run(args: &BenchArgs) -> Result<()> {
    match (&args.grid, &args.segments) {
        (Some(g), Some(s)) => run_files(args, g, s),
        _ => run_headline(args),
    }
}
