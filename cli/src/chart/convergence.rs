//! `nonexp chart convergence`: L1 loss against iteration for both models on the procedural
//! scenes, and the table of sparse sizes, held-out losses and fit times per resolution.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use plotters::prelude::*;

use crate::atomic;
use crate::error::UsageError;
use crate::font;
use crate::progress::Progress;
use nonexp_prefilter::fit::{FitOptions, Model};
use nonexp_prefilter::mesh::RayCaster;
use nonexp_prefilter::pipeline::{self, Case};
use nonexp_prefilter::scene;
use nonexp_prefilter::voxel_class::VoxelClass;

pub const LONG_ABOUT: &str = "\
Run the prefiltering pipeline (scene -> surface voxelization -> fit of each of --models) on \
the procedural scenes and chart the training L1 loss against iteration for each model at --res \
(the paper's convergence figure), plus a table per scene and resolution (--table-res): \
occupied voxels, % empty, grid file size, final held-out L1 of exp and nonexp, how much lower \
nonexp is, and the fit times; with nonexp-split (voxelize --split, then fit --model \
nonexp-split: mixed-normal voxels cut in two parts) also its held-out L1, how much lower than \
exp, its fit time, split voxels and file size.

Writes (parent directories created, files replaced atomically):
  FILE.png         one panel per scene: batch L1 per Adam step, exp and nonexp, at --res
  FILE.csv         the curves: scene,model,resolution,iteration,epoch,batch_l1
  FILE_table.md    the table, markdown
  FILE_table.csv   scene,resolution,occupied_voxels,percent_empty,file_bytes,exp_heldout_l1,\
nonexp_heldout_l1,nonexp_lower_percent,exp_fit_s,nonexp_fit_s,fit_time_ratio,voxelize_s, then \
per voxel class C (one_normal, mixed_normals, aggregate, grazed; see 'nonexp fit --help') \
C_voxel_share,C_exp_heldout_l1,C_nonexp_heldout_l1,C_nonexp_lower_percent (empty where a class \
has no held-out segments), then split_heldout_l1,split_lower_percent (against exp),\
split_fit_s,split_fit_time_ratio (against nonexp),split_voxels,split_file_bytes,\
split_file_ratio (against the unsplit grid's file), then per class C_split_heldout_l1,\
C_split_lower_percent (all empty without nonexp-split in --models). Both models see the same \
held-out segments (they are anchored in the same voxels). The markdown has a second table of \
the classes.

Every fit uses the 'nonexp fit' defaults unless --epochs is given. This is long work (minutes \
per 128^3 scene on two cores); a progress bar shows which fit runs. Exit status 0 on success, \
2 on bad arguments, 1 if a file cannot be written.";

#[derive(Args, Debug)]
pub struct ConvergenceArgs {
    /// The PNG to write; the CSV and tables go beside it.
    #[arg(short, long, value_name = "FILE.png", default_value = "out/convergence.png")]
    pub output: PathBuf,
    /// Scenes, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "plane,checkerboards,fractal,city-building,city,trees"
    )]
    pub scenes: Vec<String>,
    /// Resolution of the convergence curves (4..=256).
    #[arg(long, default_value_t = 64)]
    pub res: u32,
    /// Resolutions of the table, comma separated (the curve resolution is always included).
    #[arg(long, value_delimiter = ',', default_value = "16,32,64,128")]
    pub table_res: Vec<u32>,
    /// Epochs per fit (0..=1000000).
    #[arg(long, default_value_t = FitOptions::default().epochs, value_parser = clap::value_parser!(u32).range(0..=i64::from(crate::fit_cmd::MAX_EPOCHS)))]
    pub epochs: u32,
    /// Seed of scenes, voxelization and fits.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Models to fit, comma separated (exp and nonexp are needed for the table).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "exp,nonexp,nonexp-split")]
    pub models: Vec<crate::fit_cmd::Model>,
}

/// One scene's results at every resolution.
pub struct SceneResult {
    pub name: String,
    pub cases: Vec<Case>,
}

fn usage(m: String) -> anyhow::Error {
    UsageError(m).into()
}

/// Runs every fit the chart and table need.
pub fn measure(args: &ConvergenceArgs) -> Result<Vec<SceneResult>> {
    for name in &args.scenes {
        if !scene::NAMES.contains(&name.as_str()) {
            return Err(usage(format!(
                "--scenes: unknown scene '{name}' (one of {})",
                scene::NAMES.join(", ")
            )));
        }
    }
    let mut resolutions: Vec<u32> = args.table_res.clone();
    resolutions.push(args.res);
    resolutions.sort_unstable();
    resolutions.dedup();
    if let Some(bad) = resolutions.iter().find(|&&n| !(4..=256).contains(&n)) {
        return Err(usage(format!("resolution {bad} out of range 4..=256 (--res / --table-res)")));
    }
    let options = FitOptions { epochs: args.epochs, seed: args.seed, ..FitOptions::default() };
    let mut models: Vec<Model> = args.models.iter().map(|&m| m.into()).collect();
    models.sort_by_key(|m| Model::ALL.iter().position(|a| a == m));
    models.dedup();
    let total = (args.scenes.len() * resolutions.len() * models.len()) as u64;
    let mut bar = Progress::new(total, "convergence");
    let mut out = Vec::new();
    for name in &args.scenes {
        let mesh = pipeline::mesh_of(&scene::generate(name, args.seed)?);
        let caster = RayCaster::new(&mesh)?;
        let mut cases = Vec::new();
        for &n in &resolutions {
            let case = pipeline::run_case(&mesh, &caster, n, &options, &models, |model| {
                bar.step(1, &format!("{name} {n}^3 {model}"));
            })?;
            cases.push(case);
        }
        out.push(SceneResult { name: name.clone(), cases });
    }
    bar.finish();
    Ok(out)
}

pub fn curves_csv(results: &[SceneResult], res: u32) -> String {
    let mut s = String::from("scene,model,resolution,iteration,epoch,batch_l1\n");
    for r in results {
        for case in r.cases.iter().filter(|c| c.resolution == res) {
            for (model, fit) in &case.fits {
                for rec in &fit.records {
                    let _ = writeln!(
                        s,
                        "{},{},{res},{},{},{}",
                        r.name,
                        model.name(),
                        rec.iteration,
                        rec.epoch,
                        rec.batch_l1
                    );
                }
            }
        }
    }
    s
}

/// `(exp held-out, nonexp held-out, % lower, exp s, nonexp s, ratio)` of a case.
fn comparison(case: &Case) -> Option<(f64, f64, f64, f64, f64, f64)> {
    let e = case.fit(Model::Exp)?;
    let n = case.fit(Model::Nonexp)?;
    let lower = 100.0 * (1.0 - n.heldout_l1 / e.heldout_l1);
    Some((e.heldout_l1, n.heldout_l1, lower, e.wall_s, n.wall_s, n.wall_s / e.wall_s))
}

/// The split model against the others: held-out L1, % lower than exp, fit seconds, fit time
/// against nonexp, split voxels, file bytes, file size against the unsplit grid.
struct SplitComparison {
    l1: f64,
    lower: f64,
    fit_s: f64,
    time_ratio: f64,
    split_voxels: u32,
    file_bytes: u64,
    file_ratio: f64,
}

fn split_comparison(case: &Case) -> Option<SplitComparison> {
    let e = case.fit(Model::Exp)?;
    let n = case.fit(Model::Nonexp)?;
    let s = case.fit(Model::NonexpSplit)?;
    let grid = case.split?;
    Some(SplitComparison {
        l1: s.heldout_l1,
        lower: 100.0 * (1.0 - s.heldout_l1 / e.heldout_l1),
        fit_s: s.wall_s,
        time_ratio: s.wall_s / n.wall_s,
        split_voxels: grid.split_voxels,
        file_bytes: grid.file_bytes,
        file_ratio: grid.file_bytes as f64 / case.file_bytes as f64,
    })
}

/// Per voxel class: the split model's held-out L1 and % lower than exp (NaN where a class has
/// no segments).
fn class_split(case: &Case) -> Option<[(f64, f64); VoxelClass::COUNT]> {
    let e = case.fit(Model::Exp)?.heldout_by_class?;
    let s = case.fit(Model::NonexpSplit)?.heldout_by_class?;
    Some(core::array::from_fn(|k| (s[k].l1, 100.0 * (1.0 - s[k].l1 / e[k].l1))))
}

/// Per voxel class of a case: `(voxel share, exp held-out, nonexp held-out, % lower)`, the
/// losses NaN where the class has no held-out segments; `None` without classes.
fn class_comparison(case: &Case) -> Option<[(f64, f64, f64, f64); VoxelClass::COUNT]> {
    let e = case.fit(Model::Exp)?.heldout_by_class?;
    let n = case.fit(Model::Nonexp)?.heldout_by_class?;
    let voxels = e.iter().map(|c| c.voxels).sum::<usize>().max(1) as f64;
    Some(core::array::from_fn(|k| {
        let lower = 100.0 * (1.0 - n[k].l1 / e[k].l1);
        (e[k].voxels as f64 / voxels, e[k].l1, n[k].l1, lower)
    }))
}

/// A number for the CSV, empty when not finite.
fn cell(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        String::new()
    }
}

pub fn table_csv(results: &[SceneResult]) -> String {
    let mut s = String::from(
        "scene,resolution,occupied_voxels,percent_empty,file_bytes,exp_heldout_l1,nonexp_heldout_l1,nonexp_lower_percent,exp_fit_s,nonexp_fit_s,fit_time_ratio,voxelize_s",
    );
    for class in VoxelClass::ALL {
        let c = class.name();
        let _ = write!(
            s,
            ",{c}_voxel_share,{c}_exp_heldout_l1,{c}_nonexp_heldout_l1,{c}_nonexp_lower_percent"
        );
    }
    s.push_str(",split_heldout_l1,split_lower_percent,split_fit_s,split_fit_time_ratio,split_voxels,split_file_bytes,split_file_ratio");
    for class in VoxelClass::ALL {
        let c = class.name();
        let _ = write!(s, ",{c}_split_heldout_l1,{c}_split_lower_percent");
    }
    s.push('\n');
    for r in results {
        for c in &r.cases {
            if let Some((e, n, lower, es, ns, ratio)) = comparison(c) {
                let _ = write!(
                    s,
                    "{},{},{},{:.3},{},{e:.6},{n:.6},{lower:.2},{es:.3},{ns:.3},{ratio:.4},{:.3}",
                    r.name,
                    c.resolution,
                    c.memory.occupied_voxels,
                    c.memory.percent_empty(),
                    c.file_bytes,
                    c.voxelize_s
                );
                let classes = class_comparison(c);
                for k in 0..VoxelClass::COUNT {
                    let (share, e, n, lower) =
                        classes.map_or((f64::NAN, f64::NAN, f64::NAN, f64::NAN), |t| t[k]);
                    let _ = write!(
                        s,
                        ",{},{},{},{}",
                        cell(share, 4),
                        cell(e, 6),
                        cell(n, 6),
                        cell(lower, 2)
                    );
                }
                match split_comparison(c) {
                    Some(t) => {
                        let _ = write!(
                            s,
                            ",{:.6},{:.2},{:.3},{:.4},{},{},{:.4}",
                            t.l1,
                            t.lower,
                            t.fit_s,
                            t.time_ratio,
                            t.split_voxels,
                            t.file_bytes,
                            t.file_ratio
                        );
                    }
                    None => s.push_str(",,,,,,,"),
                }
                let classes = class_split(c);
                for k in 0..VoxelClass::COUNT {
                    let (l1, lower) = classes.map_or((f64::NAN, f64::NAN), |t| t[k]);
                    let _ = write!(s, ",{},{}", cell(l1, 6), cell(lower, 2));
                }
                s.push('\n');
            }
        }
    }
    s
}

pub fn table_md(results: &[SceneResult], epochs: u32, elapsed: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Prefiltering: sparse size, held-out L1 and fit time per scene and resolution\n"
    );
    let _ = writeln!(
        s,
        "Surface voxelization, then {epochs} epochs of Adam per model ('nonexp fit' defaults). Held-out L1: mean \
         |T - T_ref| on segments never trained on. Fit time: wall seconds on {}, including ray casting. \
         Measured in {elapsed:.0} s.\n",
        nonexp_measure::readable::plural_n(rayon::current_num_threads(), "thread")
    );
    let _ = writeln!(s, "| scene | res | occupied voxels | % empty | file size | exp L1 | nonexp L1 | nonexp lower by | exp fit | nonexp fit | time ratio |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in results {
        for c in &r.cases {
            if let Some((e, n, lower, es, ns, ratio)) = comparison(c) {
                let _ = writeln!(
                    s,
                    "| {} | {}^3 | {} | {:.1}% | {:.2} MB | {e:.4} | {n:.4} | {lower:.1}% | {es:.1} s | {ns:.1} s | {ratio:.3} |",
                    r.name,
                    c.resolution,
                    c.memory.occupied_voxels,
                    c.memory.percent_empty(),
                    c.file_bytes as f64 / 1e6
                );
            }
        }
    }
    let splits: Vec<(&str, u32, SplitComparison)> = results
        .iter()
        .flat_map(|r| {
            r.cases
                .iter()
                .filter_map(|c| Some((r.name.as_str(), c.resolution, split_comparison(c)?)))
        })
        .collect();
    if !splits.is_empty() {
        let _ = writeln!(
            s,
            "\n## nonexp-split: mixed-normal voxels cut in two\n\nThe same voxels and held-out segments; \
             each mixed-normal voxel whose hits form two groups is cut by a plane into two parts with \
             their own sigma_t, gamma and SGGX matrix ('nonexp voxelize --help'). Fit time against \
             nonexp's, file size against the unsplit grid's.\n"
        );
        let _ = writeln!(s, "| scene | res | split voxels | split L1 | lower than exp by | fit | fit time ratio | file size | file ratio |");
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
        for (name, res, t) in &splits {
            let _ = writeln!(
                s,
                "| {name} | {res}^3 | {} | {:.4} | {:.1}% | {:.1} s | {:.3} | {:.2} MB | {:.3} |",
                t.split_voxels,
                t.l1,
                t.lower,
                t.fit_s,
                t.time_ratio,
                t.file_bytes as f64 / 1e6,
                t.file_ratio
            );
        }
    }
    let _ = writeln!(
        s,
        "\n## Held-out L1 by voxel class\n\nEach held-out segment counts in the class of the voxel it \
         is anchored in, by the spread of the voxel's normals (see 'nonexp fit --help'): share of \
         the occupied voxels, and how much lower nonexp's loss is than exp's (and nonexp-split's, \
         after the slash).\n"
    );
    let names: Vec<&str> = VoxelClass::ALL.iter().map(|c| c.name()).collect();
    let _ = writeln!(s, "| scene | res | {} |", names.join(" | "));
    let _ = writeln!(s, "|---|---:|{}", "---:|".repeat(names.len()));
    for r in results {
        for c in &r.cases {
            let Some(classes) = class_comparison(c) else {
                continue;
            };
            let split = class_split(c);
            let cells: Vec<String> = classes
                .iter()
                .enumerate()
                .map(|(k, &(share, _, _, lower))| {
                    let split_lower = split.map_or(f64::NAN, |t| t[k].1);
                    match (lower.is_finite(), split_lower.is_finite()) {
                        (true, true) => {
                            format!(
                                "{:.1}% of voxels: {lower:.1}% / {split_lower:.1}%",
                                100.0 * share
                            )
                        }
                        (true, false) => format!("{:.1}% of voxels: {lower:.1}%", 100.0 * share),
                        _ => format!("{:.1}% of voxels", 100.0 * share),
                    }
                })
                .collect();
            let _ = writeln!(s, "| {} | {}^3 | {} |", r.name, c.resolution, cells.join(" | "));
        }
    }
    s
}

use super::{text, Area};

use super::{EXP, NONEXP, SPLIT};
const WIDTH: u32 = 1800;
const HEIGHT: u32 = 1100;

/// Centred moving average over `window` points (the paper's thick lines average 40
/// iterations); centred so the smooth curve does not lag the raw one.
fn smoothed(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let half = window / 2;
    let mut prefix = Vec::with_capacity(points.len() + 1);
    prefix.push(0.0);
    for p in points {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + p.1);
    }
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(points.len());
            let sum = prefix[hi] - prefix[lo];
            (p.0, sum / (hi - lo).max(1) as f64)
        })
        .collect()
}

/// 1-2-5 ticks, or five log-spaced ones where the range holds fewer than three of those (a
/// loss that moves by less than a factor of two still gets a labelled axis).
fn y_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let ticks = super::march::ticks125(lo, hi);
    if ticks.len() >= 3 {
        return ticks;
    }
    (0..5).map(|i| lo * (hi / lo).powf((f64::from(i) + 0.5) / 5.0)).collect()
}

fn panel(area: &Area, name: &str, case: &Case) -> Result<()> {
    let points = |model: Model| -> Vec<(f64, f64)> {
        case.fit(model)
            .map(|f| {
                f.records.iter().map(|r| (f64::from(r.iteration), r.batch_l1.max(1e-6))).collect()
            })
            .unwrap_or_default()
    };
    let curves: Vec<(Model, Vec<(f64, f64)>)> =
        case.fits.iter().map(|(m, _)| (*m, points(*m))).collect();
    let all = curves.iter().flat_map(|(_, p)| p.iter());
    let x1 = all.clone().map(|p| p.0).fold(1.0f64, f64::max);
    let (lo, hi) = all.map(|p| p.1).fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let (y0, y1) = if lo.is_finite() { (lo / 1.15, hi * 1.15) } else { (1e-3, 1.0) };
    let change = |lower: f64| {
        if lower >= 0.0 {
            format!("{lower:.1}% lower")
        } else {
            format!("{:.1}% higher", -lower)
        }
    };
    // With the split model's figures the line is long: the voxel count goes (it is in the table).
    let title = match (comparison(case), split_comparison(case)) {
        (Some((e, n, lower, _, _, _)), Some(t)) => format!(
            "{name}: exp {e:.4}, nonexp {n:.4} ({}), split {:.4} ({})",
            change(lower),
            t.l1,
            change(t.lower)
        ),
        (Some((e, n, lower, _, _, _)), None) => format!(
            "{name}, {} voxels: held-out exp {e:.4}, nonexp {n:.4} ({})",
            case.memory.occupied_voxels,
            change(lower)
        ),
        _ => name.to_string(),
    };
    let size = if case.fit(Model::NonexpSplit).is_some() { 14 } else { 17 };
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(size))
        .margin(14)
        .x_label_area_size(46)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..x1, (y0..y1).log_scale().with_key_points(y_ticks(y0, y1)))?;
    chart
        .configure_mesh()
        .x_desc("iteration (Adam step)")
        .y_desc("batch L1 (log)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .x_labels(6)
        .x_max_light_lines(1)
        .y_label_formatter(&|v| if *v >= 0.01 { format!("{v:.3}") } else { format!("{v:.1e}") })
        .label_style(text(14))
        .axis_desc_style(text(15))
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(215, 215, 215))
        .draw()?;
    let window = (curves.iter().map(|(_, p)| p.len()).max().unwrap_or(0) / 25).clamp(1, 40);
    for (model, pts) in curves {
        let (c, label) = match model {
            Model::Exp => (EXP, "exponential (gamma = 1)"),
            Model::Nonexp => (NONEXP, "non-exponential (gamma fitted)"),
            Model::NonexpSplit => (SPLIT, "nonexp-split (mixed voxels cut in two)"),
        };
        chart.draw_series(LineSeries::new(pts.clone(), c.mix(0.35).stroke_width(1)))?;
        chart
            .draw_series(LineSeries::new(smoothed(&pts, window), c.stroke_width(3)))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font(text(14))
        .draw()?;
    Ok(())
}

/// The chart of the curves at resolution `res`.
pub fn render_png(results: &[SceneResult], res: u32, epochs: u32) -> Result<Vec<u8>> {
    font::register()?;
    let mut pixels = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, body) = root.split_vertically(64);
        title.draw_text(
            &format!("Fitting convergence at {res}^3: L1 transmittance loss per Adam step, by model ({epochs} epochs)"),
            &text(24),
            (20, 10),
        )?;
        title.draw_text(
            "Each step: up to 16000 random segments (20 voxels long) through occupied voxels against jittered triangle visibility; loss before the step. Thin: per step; thick: moving average.",
            &text(15).color(&RGBColor(60, 60, 60)),
            (20, 40),
        )?;
        let cols = if results.len() > 4 { 3 } else { results.len().clamp(1, 2) };
        let rows = results.len().div_ceil(cols).max(1);
        let panels = body.split_evenly((rows, cols));
        for (area, r) in panels.iter().zip(results) {
            if let Some(case) = r.cases.iter().find(|c| c.resolution == res) {
                panel(area, &r.name, case)?;
            }
        }
        root.present()?;
    }
    super::rgb_png(WIDTH, HEIGHT, &pixels)
}

/// The files `-o FILE.png` implies.
pub fn paths(png: &Path) -> [PathBuf; 4] {
    let stem = png
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "convergence".into());
    let dir = png.parent().map(Path::to_path_buf).unwrap_or_default();
    [
        png.to_path_buf(),
        png.with_extension("csv"),
        dir.join(format!("{stem}_table.md")),
        dir.join(format!("{stem}_table.csv")),
    ]
}

pub fn run(args: &ConvergenceArgs) -> Result<()> {
    if args.output.extension().and_then(|e| e.to_str()) != Some("png") {
        return Err(usage(format!("-o {}: expected a .png path", args.output.display())));
    }
    let [png, csv, md, table] = paths(&args.output);
    let outputs = [
        ("-o", png.as_path()),
        ("curves", csv.as_path()),
        ("table", md.as_path()),
        ("table", table.as_path()),
    ];
    atomic::check_paths(&[], &outputs)?;
    let start = Instant::now();
    let results = measure(args)?;
    let elapsed = start.elapsed().as_secs_f64();
    // The numbers first: they took long to get, the picture is cheap to redo.
    atomic::write(&csv, curves_csv(&results, args.res).as_bytes())?;
    let md_text = table_md(&results, args.epochs, elapsed);
    atomic::write(&md, md_text.as_bytes())?;
    atomic::write(&table, table_csv(&results).as_bytes())?;
    atomic::write(&png, &render_png(&results, args.res, args.epochs)?)?;
    say_raw!("{md_text}");
    for p in [&png, &csv, &md, &table] {
        say!("wrote {}", p.display());
    }
    Ok(())
}
