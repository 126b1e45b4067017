//! `nonexp fit`: fits sigma_t (and gamma) of a voxelized grid to the mesh's transmittance.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, ValueEnum};
use nonexp_grid::format;
use nonexp_grid::{SparseGrid, Storage};

use crate::atomic;
use crate::error::UsageError;
use crate::grid_input;
use crate::progress::{with_bar, Progress};
use nonexp_prefilter::appearance;
use nonexp_prefilter::coincident::without_coincident_noted;
use nonexp_prefilter::fit::{FitOptions, FitReport, Problem};
use nonexp_prefilter::mesh::{Mesh, RayCaster};
use nonexp_prefilter::mesh_match::MeshMatch;

pub const LONG_ABOUT: &str = "\
Fit sigma_t and gamma per voxel so the grid's transmittance matches the mesh's (the paper's \
prefiltering step). GRID comes from 'nonexp voxelize MESH' and fixes which voxels exist and \
where the grid sits; its sigma_t is the starting point, gamma starts at 1.

Loss: mean |T(x, y) - T_ref(x, y)| (L1) over random segments 20 voxels long through occupied \
voxels: each epoch every occupied voxel anchors one fresh segment (a uniform point in it, a \
uniform direction, the point uniform along the segment). T is the grid's transmittance by the \
exact voxel DDA (telescoping steps for nonexp, Beer-Lambert for exp), or with --march STEP by \
fixed steps of STEP voxels through the trilinearly interpolated field (the paper's estimator, \
what 'nonexp transmittance --march STEP' computes; gradients reach all eight corners). When \
GRID has SGGX matrices S (nonexp voxelize writes them), a voxel's extinction along the \
segment's direction w is sigma_t * sqrt(w^T S w), as every marcher of this tool computes it for \
such grids; --isotropic ignores them (and the fitted grid has none). T_ref is the fraction of \
--jitter-rays copies of the segment, shifted perpendicular to it by a Gaussian of standard \
deviation s/6 (s = voxel size), that no triangle blocks (a BVH over the triangles).

Models: exp (Beer-Lambert, gamma held at 1), nonexp (the paper's: sigma_t and gamma per voxel) \
and nonexp-split (nonexp on a grid from 'nonexp voxelize --split', whose mixed-normal voxels are \
cut in two parts by a plane, each part with its own sigma_t, gamma and SGGX matrix: a segment's \
piece inside such a voxel divides at the plane into two steps of the telescoping march, and the \
gradient reaches each part). A split grid is fitted by nonexp-split only, and nonexp-split \
needs a split grid; the fitted grid keeps the planes. Split voxels count as mixed_normals in \
heldout_by_class, so the classes and the held-out segments are those of the unsplit grid.

Optimiser: Adam on ln(sigma_t s) and gamma (projected into [0, 1]), one step per --batch \
segments, learning rates decaying geometrically by --lr-final over the fit. Gradients: the \
core's memoryless adjoint (reverse steps that invert the forward ones), falling back to \
recomputed states where a step cannot be inverted (T reached 0); exp uses dT/dsigma = -T dt. \
All cores; the result does not depend on the thread count. A progress bar shows the loss.

Held-out loss: --heldout segments from a separate random stream, never trained on, with \
--heldout-rays jittered rays each; reported before and after the fit, and split by the class of \
each segment's anchor voxel (grids with SGGX matrices): one_normal (the largest eigenvalue of \
the voxel's normal moment E[n n^T] is at least 0.9: flat surface), aggregate (the smallest is at \
least 0.1: normals in every direction, as foliage, or a three-face corner), grazed (no chord of \
the voxelizer hit the surface, so no normals: the isotropic matrix) and mixed_normals (the rest: \
edges, creases, window reveals). heldout_by_class in the summary has, per class, \
voxels, voxel_share, segments, initial_heldout_l1 and heldout_l1 (null without segments); it is \
null for grids without SGGX matrices.

Snapping (--snap-modes EPS, EPS in [0, 0.5], --model nonexp only: an exp fit has every gamma \
at 1 already and refuses the flag): after the fit every gamma within EPS of 0 becomes exactly 0 \
and every other gamma within EPS of 1 exactly 1, pure modes the marchers step without the \
general inverse. The held-out loss is evaluated before and after snapping on the same segments; \
heldout_l1 is always the loss of the grid written.

Outputs: FITTED, a grid file with the same voxels and placement, the fitted sigma_t and gamma \
(stored once when constant, as for exp), and GRID's albedo channels. --log writes \
iteration,epoch,batch_l1 (one row per Adam step, loss before the step); --summary writes JSON \
with model, epochs, iterations, train_l1 (mean over the last epoch), heldout_l1, \
initial_heldout_l1, wall_s, occupied_voxels, resolution, segments_per_epoch, batch, lr_depth, \
lr_gamma, lr_final, jitter_rays, heldout_segments, heldout_rays, seed, march, threads, \
reference_share (thread time in ray casting), fallback_share, extinction (sggx or isotropic), gamma_quartiles (minimum, \
quartiles, maximum of the fitted gamma, after snapping), snap_modes (EPS, or null), \
heldout_l1_before_snap (equal to heldout_l1 without snapping), snapped_voxels, snapped_share \
(of the occupied voxels), pure_mode_share (gamma exactly 0 or 1 in the written grid) and \
heldout_by_class. All files are written atomically, after the fit; inputs are never overwritten.

Exit status: 0 success, 2 bad arguments or input (missing or invalid grid or mesh, an output \
naming an input), 1 a file cannot be written.";

/// Which transmittance model the fit uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Model {
    /// Per-voxel gamma in [0, 1] is fitted with sigma_t (the paper's model).
    Nonexp,
    /// Beer-Lambert: gamma is held at 1.
    Exp,
    /// nonexp with mixed-normal voxels split in two parts, each with its own sigma_t, gamma
    /// and SGGX matrix (GRID from 'nonexp voxelize --split').
    NonexpSplit,
}

impl Model {
    pub fn name(self) -> &'static str {
        nonexp_prefilter::fit::Model::from(self).name()
    }
}

impl From<Model> for nonexp_prefilter::fit::Model {
    fn from(m: Model) -> Self {
        match m {
            Model::Nonexp => nonexp_prefilter::fit::Model::Nonexp,
            Model::Exp => nonexp_prefilter::fit::Model::Exp,
            Model::NonexpSplit => nonexp_prefilter::fit::Model::NonexpSplit,
        }
    }
}

#[derive(Args, Debug, Clone)]
pub struct FitArgs {
    /// Voxelized grid (from 'nonexp voxelize').
    pub grid: PathBuf,
    /// The mesh it was voxelized from (.obj, .gltf, .glb, .ply).
    #[arg(long_help = format!("The mesh it was voxelized from. {}", nonexp_prefilter::mesh::limits::SUMMARY))]
    pub mesh: PathBuf,
    /// Transmittance model.
    #[arg(long, value_enum)]
    pub model: Model,
    /// Output grid file.
    #[arg(short, long, value_name = "FITTED")]
    pub output: PathBuf,
    /// Epochs (0..=1000000; each occupied voxel anchors one segment per epoch).
    #[arg(long, default_value_t = FitOptions::default().epochs)]
    pub epochs: u32,
    /// Write the loss per Adam step as CSV (iteration,epoch,batch_l1).
    #[arg(long, value_name = "CSV")]
    pub log: Option<PathBuf>,
    /// Write a JSON summary.
    #[arg(long, value_name = "JSON")]
    pub summary: Option<PathBuf>,
    /// Segments per Adam step (1..=1048576).
    #[arg(long, default_value_t = FitOptions::default().batch)]
    pub batch: usize,
    /// Initial learning rate of ln(sigma_t s).
    #[arg(long, default_value_t = FitOptions::default().lr_depth)]
    pub lr_depth: f64,
    /// Initial learning rate of gamma.
    #[arg(long, default_value_t = FitOptions::default().lr_gamma)]
    pub lr_gamma: f64,
    /// Factor the learning rates decay by over the fit (geometrically).
    #[arg(long, default_value_t = FitOptions::default().lr_final)]
    pub lr_final: f64,
    /// Jittered rays per training segment (the filtered reference; 1..=4096).
    #[arg(long, default_value_t = FitOptions::default().jitter_rays)]
    pub jitter_rays: u32,
    /// Held-out segments (1..=1048576).
    #[arg(long, default_value_t = FitOptions::default().heldout_segments)]
    pub heldout: usize,
    /// Jittered rays per held-out segment (1..=4096).
    #[arg(long, default_value_t = FitOptions::default().heldout_rays)]
    pub heldout_rays: u32,
    /// Seed of every random stream.
    #[arg(long, default_value_t = FitOptions::default().seed)]
    pub seed: u64,
    /// March fixed steps of STEP voxels with trilinear interpolation (the paper's estimator)
    /// instead of the exact voxel DDA.
    #[arg(long, value_name = "STEP")]
    pub march: Option<f32>,
    /// Ignore GRID's SGGX matrices: extinction the same in every direction (the fitted grid
    /// has none).
    #[arg(long)]
    pub isotropic: bool,
    /// After the fit, set gamma within EPS of 0 to 0 and within EPS of 1 to 1 (EPS in [0, 0.5],
    /// --model nonexp only).
    #[arg(long, value_name = "EPS", allow_negative_numbers = true)]
    pub snap_modes: Option<f64>,
    /// Precision the fitted grid's per-voxel channels are stored at: f32 (full; the fit itself always works in f32); compact (sigma_t as half
    /// floats, gamma and albedo as 8-bit codes over [0, 1], SGGX entries as 16-bit codes over
    /// their range: 3 to 15 instead of 8 to 32 bytes read per voxel); compact8 (SGGX entries
    /// 8-bit too). Marchers read the compact values directly; compact files are format
    /// version 3. Fails if a sigma_t exceeds 65504 (the largest half float).
    #[arg(long, value_name = "STORAGE", default_value = "f32", value_parser = crate::grid_input::storage_parser())]
    pub storage: Storage,
    /// After the fit, refit each voxel's albedo so that rays from outside the scene meet, where
    /// the fitted grid scatters them, the colour the mesh shows them (see above): 'colour'
    /// (default) or 'none' (keep the voxelization's albedo).
    #[arg(long, value_name = "STEP", action = clap::ArgAction::Set, default_value = "colour", value_parser = PossibleValuesParser::new(["colour", "none"]).map(|s| s == "colour"))]
    pub appearance: bool,
}

/// One fit to run: inputs, outputs and settings, as the flags give them or as the demo sets them.
#[derive(Clone, Debug)]
pub struct FitJob {
    pub grid: PathBuf,
    pub mesh: PathBuf,
    pub output: PathBuf,
    pub log: Option<PathBuf>,
    pub summary: Option<PathBuf>,
    pub options: FitOptions,
    /// Ignore the grid's SGGX matrices.
    pub isotropic: bool,
    /// Precision the fitted grid is written at (the fit works in f32).
    pub storage: Storage,
    pub model: Model,
    /// Run the appearance step ([`appearance::refit`]) after the fit.
    pub appearance: bool,
}

impl FitJob {
    fn model(&self) -> &'static str {
        self.model.name()
    }

    /// A split grid is fitted by the split model only, and the split model needs one.
    fn check_model(&self, grid: &SparseGrid) -> Result<()> {
        if let Some(why) = nonexp_prefilter::fit::Model::from(self.model).mismatch(grid) {
            return Err(usage(format!("{}: {why}", self.grid.display())));
        }
        if self.model == Model::NonexpSplit && self.isotropic {
            return Err(usage("--isotropic does not apply to --model nonexp-split: its parts differ by their SGGX matrices".to_string()));
        }
        Ok(())
    }

    fn check_paths(&self) -> Result<()> {
        let companions = nonexp_prefilter::mesh::companion_files(&self.mesh);
        let mut inputs = vec![("GRID", self.grid.as_path()), ("MESH", self.mesh.as_path())];
        inputs.extend(companions.iter().map(|(role, p)| (role.as_str(), p.as_path())));
        let mut outputs = vec![("-o", self.output.as_path())];
        if let Some(p) = &self.log {
            outputs.push(("--log", p.as_path()));
        }
        if let Some(p) = &self.summary {
            outputs.push(("--summary", p.as_path()));
        }
        atomic::check_paths(&inputs, &outputs)?;
        atomic::expect_extension("-o", &self.output, "nxg", "a nonexp grid")?;
        if let Some(p) = &self.log {
            atomic::expect_extension("--log", p, "csv", "a CSV table")?;
        }
        match &self.summary {
            Some(p) => atomic::expect_extension("--summary", p, "json", "a JSON document"),
            None => Ok(()),
        }
    }
}

/// Most epochs a fit may run (`fit`, `chart convergence`, the demo), so that a mistyped count
/// is refused at once (the fits in BENCHMARKS.md run 256 epochs at most).
pub const MAX_EPOCHS: u32 = 1_000_000;

/// Most segments a batch or the held-out set may hold: each keeps its reference and its voxel
/// crossings in memory, dozens of crossings on a 64^3 grid and hundreds at 256^3.
const MAX_SEGMENTS: usize = 1 << 20;

fn usage(message: String) -> anyhow::Error {
    UsageError(message).into()
}

impl FitArgs {
    /// The job the flags describe, with every value checked.
    pub fn job(&self) -> Result<FitJob> {
        Ok(FitJob {
            grid: self.grid.clone(),
            mesh: self.mesh.clone(),
            output: self.output.clone(),
            log: self.log.clone(),
            summary: self.summary.clone(),
            options: self.options()?,
            isotropic: self.isotropic,
            storage: self.storage,
            model: self.model,
            appearance: self.appearance,
        })
    }

    fn options(&self) -> Result<FitOptions> {
        let positive = |v: f64, flag: &str| -> Result<()> {
            if v > 0.0 && v.is_finite() {
                Ok(())
            } else {
                Err(usage(format!("{flag} must be a positive finite number, got {v}")))
            }
        };
        positive(self.lr_depth, "--lr-depth")?;
        positive(self.lr_gamma, "--lr-gamma")?;
        positive(self.lr_final, "--lr-final")?;
        for (v, flag) in [(self.batch, "--batch"), (self.heldout, "--heldout")] {
            if !(1..=MAX_SEGMENTS).contains(&v) {
                return Err(usage(format!("{flag} must be in 1..={MAX_SEGMENTS}, got {v}")));
            }
        }
        for (v, flag) in
            [(self.jitter_rays, "--jitter-rays"), (self.heldout_rays, "--heldout-rays")]
        {
            if v == 0 || v > 4096 {
                return Err(usage(format!("{flag} must be in 1..=4096, got {v}")));
            }
        }
        if let Some(h) = self.march {
            if !(h.is_finite() && (0.01..=64.0).contains(&h)) {
                return Err(usage(format!("--march must be a step of 0.01 to 64 voxels, got {h}")));
            }
        }
        if let Some(eps) = self.snap_modes {
            if !(0.0..=0.5).contains(&eps) {
                return Err(usage(format!("--snap-modes must be in [0, 0.5], got {eps}")));
            }
            if self.model == Model::Exp {
                return Err(usage(
                    "--snap-modes applies to --model nonexp only (exp holds every gamma at 1)"
                        .to_string(),
                ));
            }
        }
        if self.epochs > MAX_EPOCHS {
            return Err(usage(format!(
                "--epochs must be at most {MAX_EPOCHS}, got {}",
                self.epochs
            )));
        }
        Ok(FitOptions {
            exponential: self.model == Model::Exp,
            epochs: self.epochs,
            batch: self.batch,
            lr_depth: self.lr_depth,
            lr_gamma: self.lr_gamma,
            lr_final: self.lr_final,
            jitter_rays: self.jitter_rays,
            heldout_segments: self.heldout,
            heldout_rays: self.heldout_rays,
            seed: self.seed,
            march: self.march,
            snap_modes: self.snap_modes,
        })
    }
}

/// The grid must have been voxelized from the mesh ([`MeshMatch`]): refused if not, warned
/// about if only in part.
fn check_cover(grid: &SparseGrid, mesh: &Mesh, args: &FitJob) -> Result<()> {
    let found = MeshMatch::of(grid, mesh);
    let (grid_name, mesh_name) = (args.grid.display(), args.mesh.display());
    if let Some(why) = found.refusal() {
        return Err(usage(format!("{grid_name} (GRID) and {mesh_name} (MESH): {why}")));
    }
    if let Some(what) = found.warning() {
        eprintln!("warning: {grid_name}: {what} ({mesh_name})");
    }
    Ok(())
}

/// The summary JSON.
pub fn summary_json(args: &FitJob, grid: &SparseGrid, report: &FitReport) -> serde_json::Value {
    let isotropic = grid.sggx().is_none() || args.isotropic;
    let run = nonexp_measure::json::FitRun {
        model: args.model(),
        isotropic,
        appearance: args.appearance,
    };
    nonexp_measure::json::fit_summary(&run, &args.options, grid, report)
}

/// Loads, fits, returns the report and the fitted grid; writes nothing.
pub fn fit_files(args: &FitJob, quiet: bool) -> Result<(SparseGrid, FitReport, SparseGrid)> {
    let options = &args.options;
    args.check_paths()?;
    let grid = grid_input::load(&args.grid, "GRID")?;
    args.check_model(&grid)?;
    let mesh = without_coincident_noted(Mesh::load(&args.mesh)?, &args.mesh);
    check_cover(&grid, &mesh, args)?;
    let caster =
        with_bar(mesh.triangles.len() as u64, "BVH", |b| RayCaster::with_progress(&mesh, b))?;
    let mut problem = Problem::new(&grid, &caster);
    if args.isotropic {
        problem = problem.isotropic();
    }
    let steps = u64::from(options.epochs)
        * (grid.occupied_voxels() as usize).div_ceil(options.batch) as u64;
    let mut bar = (!quiet).then(|| Progress::new(steps, args.model()));
    let report = problem.fit(options, |epoch, loss| {
        if let Some(bar) = bar.as_mut() {
            bar.step(1, &format!("{} epoch {} L1 {loss:.4}", args.model(), epoch + 1));
        }
    });
    if let Some(bar) = bar {
        bar.finish();
    }
    let (mut fitted, mut report) = (problem.fitted_grid(&report.params)?, report);
    if args.appearance {
        let exponential = args.model == Model::Exp;
        let (_, s) = appearance::refit(&mut fitted, &mesh, &caster, options.seed, exponential)?;
        report.appearance_s = Some(s);
    }
    Ok((grid, report, fitted))
}

/// Writes the fitted grid, the log and the summary.
pub fn write_outputs(
    args: &FitJob,
    grid: &SparseGrid,
    report: &FitReport,
    fitted: &SparseGrid,
) -> Result<()> {
    let stored = fitted
        .clone()
        .with_storage(args.storage)
        .map_err(|e| usage(format!("--storage {}: {e}", args.storage)))?;
    let mut bytes = Vec::with_capacity(format::encoded_len(&stored) as usize);
    format::write_grid(&stored, &mut bytes)?;
    atomic::write(&args.output, &bytes)?;
    if let Some(path) = &args.log {
        atomic::write(path, nonexp_measure::json::fit_log_csv(report).as_bytes())?;
    }
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&summary_json(args, grid, report))?;
        atomic::write(path, format!("{json}\n").as_bytes())?;
    }
    Ok(())
}

fn print_report(args: &FitJob, grid: &SparseGrid, report: &FitReport, output: &Path) {
    say_raw!("{}", nonexp_measure::fit_report::lines(args.model(), grid, &args.options, report));
    say!("  wrote {}", output.display());
}

pub fn run(args: &FitArgs) -> Result<()> {
    let args = &args.job()?;
    let (grid, report, fitted) = fit_files(args, false)?;
    write_outputs(args, &grid, &report, &fitted)?;
    print_report(args, &grid, &report, &args.output);
    for path in [&args.log, &args.summary].into_iter().flatten() {
        say!("  wrote {}", path.display());
    }
    Ok(())
}
