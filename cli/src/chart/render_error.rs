//! `nonexp chart render-error`: image error against the triangle reference of the naive
//! voxelization, the exponential fit and the non-exponential fit (the thesis's Fig. 7.12), the
//! render cost of the two fits, and a montage per scene and resolution.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::builder::TypedValueParser;
use clap::Args;
use nonexp_measure::render_eval::{self, CaseResult, EvalOptions, Method, SceneResult};
use nonexp_prefilter::fit::FitOptions;
use nonexp_prefilter::scene;
use nonexp_render::face_class::FaceClass;
use nonexp_render::path::{PixelFilter, Settings};
use plotters::prelude::*;

use super::{text, Area, EXP, NONEXP, SPLIT};
use crate::atomic;
use crate::error::UsageError;
use crate::font;
use crate::progress::Progress;

pub const LONG_ABOUT: &str = "\
Image error of prefiltered grids against the triangle mesh they come from, under the thesis's \
protocol (Fig. 7.12), per scene and resolution. For each scene (--scenes) and resolution (--res) \
the mesh is rendered as the reference, and five grids are rendered with the same camera \
(framing the MESH's bounding box, the 'nonexp render' default view) and the same lights (the \
'nonexp render' defaults: sun travelling (-0.3, -1, 0.8) of irradiance 3, environment 0.3):

  naive         the surface voxelization as 'nonexp voxelize' writes it (initial sigma_t, \
gamma = 1), rendered with Beer-Lambert (--exp)
  exp           'nonexp fit --model exp' of it, rendered with Beer-Lambert
  nonexp        'nonexp fit --model nonexp' of it, rendered with the non-exponential model
  nonexp-split  'nonexp fit --model nonexp-split' of 'nonexp voxelize --split'

Protocol (the defaults): the image is N x N pixels for an N^3 grid (16x16 for 16^3; --image WxH \
fixes one size for all), grids at --spp 1024 samples per pixel and the mesh at 4 times that, \
Mitsuba's gaussian pixel filter (--filter; standard deviation 0.5 pixel), unbounded paths with \
Russian roulette. Every image is rendered twice, with seeds far apart, so that the noise can \
be taken out: bias^2 = MSE(A, M) - var(A) - var(M), each var half the MSE between an image's \
two renders, MSE over pixels and R, G, B (linear values), reported x100 as the thesis does. \
Brightness: a grid image's sum over the pixels where the mesh is seen over the mesh's sum \
there, per channel, and per face class of the mesh's primary hit at each pixel centre: up \
(normal within 45 degrees of +y), sunlit (cos >= 0.35 to the sun, no cast shadow), grazed (0 < \
cos < 0.35), in shadow (turned away or in a cast shadow).

Voxelization and fits use the commands' defaults: SGGX matrices from the surface normals (the \
renderer then uses the SGGX diffuse microflake phase function and direction-dependent \
extinction), 64 chords per voxel, the visible albedo, seed 1, the exact voxel DDA, 'nonexp \
fit's 256 epochs and its appearance step (each fitted grid's albedo refitted to the mesh's \
colour along exterior rays; naive keeps the voxelization's; --appearance none skips it). The whole chart takes about 20 \
to 30 minutes on two cores, most of it in the 64^3 fits; --epochs E shortens every fit.

Render cost: each fitted grid is rendered --timing-passes times, exp and nonexp alternating, on \
all threads; the ratio of wall times nonexp / exp is taken per pass and its median reported \
(and, less disturbed by other work on the machine, the ratio of the best times).

Writes (parent directories created, files replaced atomically):
  FILE.png                       bars of bias^2 x100 (log scale) per scene, one panel per resolution
  FILE.csv                       scene,res,method,transmittance,mse,mse_x100,rmse,max_abs,\
non_finite,samples,samples_per_s,median_wall_s,bytes_per_sample,voxels_per_sample,\
voxel_steps_per_sample,occupied_voxels,fit_epochs,fit_s,heldout_l1,time_ratio_nonexp_over_exp,\
time_ratio_best,wall_s (the timed renders' seconds, ';'-separated),noise_var,bias2,bias2_x100,\
brightness_r,brightness_g,brightness_b,brightness_up,brightness_sunlit,brightness_grazed,\
brightness_in_shadow,appearance_s
  FILE.md                        the tables (with the thesis's numbers), the settings and the \
issue's targets, pass or fail
  montage-SCENE-RES.png          beside FILE.png: mesh | naive | exp | nonexp | nonexp-split, \
differences below, from pictures rendered at --display WxH (default 200x200, --display-spp 16, \
box filter; --display none: the measured images themselves)

--quick: a tiny run for tests (plane, 8^3, 8x8 pixels, 2 spp, 16x16 pictures, 2 epochs, one \
timing pass); explicit flags override it. A progress bar shows the stage. Exit status 0 on \
success, 2 on bad arguments, 1 if a file cannot be written.";

#[derive(Args, Debug)]
pub struct RenderErrorArgs {
    /// The PNG to write; the CSV, the table and the montages go beside it.
    #[arg(short, long, value_name = "FILE.png", default_value = "docs/render/render-error.png")]
    pub output: PathBuf,
    /// Grid resolutions, comma separated [default: 16,64].
    #[arg(long, value_delimiter = ',', value_name = "N,...")]
    pub res: Option<Vec<u32>>,
    /// Scenes, comma separated [default: all six].
    #[arg(long, value_delimiter = ',', value_name = "NAME,...")]
    pub scenes: Option<Vec<String>>,
    /// Samples per pixel of the grids' images; the mesh gets 4 times as many [default: 1024].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub spp: Option<u32>,
    /// Image size WIDTHxHEIGHT for every resolution [default: N x N for an N^3 grid].
    #[arg(long, value_name = "WxH", value_parser = parse_image)]
    pub image: Option<(u32, u32)>,
    /// Pixel filter of the measured images: gaussian (Mitsuba's, the thesis's protocol) or box.
    #[arg(long, value_name = "FILTER", default_value = "gaussian", value_parser = crate::render_cmd::filter_parser())]
    pub filter: PixelFilter,
    /// Size of the montages' pictures, WIDTHxHEIGHT, or 'none' for the measured images
    /// [default: 200x200].
    #[arg(long, value_name = "WxH|none", value_parser = parse_display)]
    pub display: Option<Option<(u32, u32)>>,
    /// The appearance step after each fit, as 'nonexp fit --appearance': colour (default) or
    /// none.
    #[arg(long, value_name = "STEP", action = clap::ArgAction::Set, default_value = "colour", value_parser = clap::builder::PossibleValuesParser::new(["colour", "none"]).map(|s| s == "colour"))]
    pub appearance: bool,
    /// Samples per pixel of the montages' pictures [default: 16].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub display_spp: Option<u32>,
    /// Epochs of each fit [default: 256, as 'nonexp fit'].
    #[arg(long, value_name = "E", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub epochs: Option<u32>,
    /// Timed renders of each fitted grid [default: 3].
    #[arg(long, value_name = "P", value_parser = clap::value_parser!(u32).range(1..=100))]
    pub timing_passes: Option<u32>,
    /// Seed of the scenes, voxelization, fits and images.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A tiny configuration for tests (see above).
    #[arg(long)]
    pub quick: bool,
}

/// Parses `WxH`.
pub fn parse_image(text: &str) -> Result<(u32, u32), String> {
    let lower = text.trim().to_ascii_lowercase();
    let parsed = lower.split_once('x').and_then(|(w, h)| {
        let (w, h): (u32, u32) = (w.trim().parse().ok()?, h.trim().parse().ok()?);
        ((1..=4096).contains(&w) && (1..=4096).contains(&h)).then_some((w, h))
    });
    parsed.ok_or_else(|| format!("{text:?}: expected WIDTHxHEIGHT, both in 1..=4096"))
}

/// Parses `WxH` or `none`.
pub fn parse_display(text: &str) -> Result<Option<(u32, u32)>, String> {
    if text.trim().eq_ignore_ascii_case("none") {
        return Ok(None);
    }
    parse_image(text).map(Some)
}

/// The grids' samples per pixel in multiples of which the mesh reference is rendered.
pub const MESH_SPP_FACTOR: u32 = 4;

/// Checks scene names and resolutions (usage errors name the flag).
pub fn check_scenes_and_res(scenes: &[String], res: &[u32]) -> Result<()> {
    let usage = |m: String| -> anyhow::Error { UsageError(m).into() };
    if let Some(bad) = scenes.iter().find(|s| !scene::NAMES.contains(&s.as_str())) {
        let names = scene::NAMES.join(", ");
        return Err(usage(format!("error: --scenes: unknown scene '{bad}' (one of {names})")));
    }
    if scenes.is_empty() || res.is_empty() {
        return Err(usage("error: --scenes and --res need at least one value".into()));
    }
    if let Some(bad) = res.iter().find(|&&n| !(4..=256).contains(&n)) {
        return Err(usage(format!("error: --res {bad}: resolutions must be in 4..=256")));
    }
    Ok(())
}

/// The run the flags describe.
struct Plan {
    scenes: Vec<String>,
    res: Vec<u32>,
    options: EvalOptions,
}

impl RenderErrorArgs {
    fn plan(&self) -> Result<Plan> {
        let q = self.quick;
        let scenes = self.scenes.clone().unwrap_or_else(|| {
            let all = if q { &["plane"][..] } else { &scene::NAMES[..] };
            all.iter().map(|s| (*s).to_string()).collect()
        });
        let res = self.res.clone().unwrap_or_else(|| if q { vec![8] } else { vec![16, 64] });
        check_scenes_and_res(&scenes, &res)?;
        let (width, height) = self.image.unwrap_or((8, 8));
        let epochs = self.epochs.unwrap_or(if q { 2 } else { FitOptions::default().epochs });
        let filter = self.filter;
        let settings = Settings {
            width,
            height,
            spp: self.spp.unwrap_or(if q { 2 } else { 1024 }),
            seed: self.seed,
            filter,
            ..Settings::default()
        };
        let display = self.display.unwrap_or(Some(if q { (16, 16) } else { (200, 200) }));
        let display = display.map(|(width, height)| Settings {
            width,
            height,
            spp: self.display_spp.unwrap_or(if q { 2 } else { 16 }),
            seed: self.seed,
            ..Settings::default()
        });
        let options = EvalOptions {
            settings,
            image_per_resolution: self.image.is_none(),
            mesh_spp_factor: MESH_SPP_FACTOR,
            display,
            fit: FitOptions { epochs, seed: self.seed, ..FitOptions::default() },
            voxelize: nonexp_prefilter::voxelize::VoxelizeOptions {
                seed: self.seed,
                ..Default::default()
            },
            timing_passes: self.timing_passes.unwrap_or(if q { 1 } else { 3 }),
            scene_seed: self.seed,
            appearance: self.appearance,
            ..EvalOptions::default()
        };
        Ok(Plan { scenes, res, options })
    }
}

/// The files `-o FILE.png` implies, besides the montages.
pub fn paths(png: &Path) -> [PathBuf; 3] {
    [png.to_path_buf(), png.with_extension("csv"), png.with_extension("md")]
}

/// The montage of `scene` at `res`, beside the chart.
pub fn montage_path(png: &Path, scene: &str, res: u32) -> PathBuf {
    let dir = png.parent().map(Path::to_path_buf).unwrap_or_default();
    dir.join(format!("montage-{scene}-{res}.png"))
}

pub fn run(args: &RenderErrorArgs) -> Result<()> {
    super::inverse::check_png_path(&args.output)?;
    let plan = args.plan()?;
    let [png, csv, md] = paths(&args.output);
    let montages: Vec<PathBuf> = plan
        .scenes
        .iter()
        .flat_map(|s| plan.res.iter().map(|&n| montage_path(&png, s, n)))
        .collect();
    let mut outputs =
        vec![("-o", png.as_path()), ("the CSV", csv.as_path()), ("the table", md.as_path())];
    outputs.extend(montages.iter().map(|p| ("a montage", p.as_path())));
    atomic::check_paths(&[], &outputs)?;
    let start = Instant::now();
    let total = plan.options.steps(plan.res.len()) * plan.scenes.len() as u64;
    let mut bar = Progress::new(total, "render-error");
    let mut results = Vec::with_capacity(plan.scenes.len());
    for name in &plan.scenes {
        let r = render_eval::evaluate_scene(name, &plan.res, &plan.options, &mut |n, what| {
            bar.step(n, what);
        })?;
        for case in &r.cases {
            write_montage(case, &montage_path(&png, name, case.resolution))?;
        }
        results.push(r);
    }
    bar.finish();
    let elapsed = start.elapsed().as_secs_f64();
    atomic::write(&csv, csv_text(&results).as_bytes())?;
    let table = md_text(&results, &plan.options, elapsed);
    atomic::write(&md, table.as_bytes())?;
    atomic::write(&png, &render_png(&results, &plan.options)?)?;
    say_raw!("{table}");
    for p in [&png, &csv, &md].into_iter().chain(&montages) {
        say!("wrote {}", p.display());
    }
    Ok(())
}

/// Mesh | naive | exp | nonexp | nonexp-split, with their differences to the mesh.
fn write_montage(case: &CaseResult, out: &Path) -> Result<()> {
    let entries: Vec<(&str, &nonexp_render::image::Image)> = [
        (Method::Mesh, "mesh"),
        (Method::Naive, "naive"),
        (Method::Exp, "exp fit"),
        (Method::Nonexp, "nonexp fit"),
        (Method::NonexpSplit, "nonexp-split fit"),
    ]
    .iter()
    .filter_map(|(m, label)| case.method(*m).map(|x| (*label, x.picture())))
    .collect();
    super::montage::montage(&entries, out)?;
    Ok(())
}

fn transmittance_name(method: Method) -> &'static str {
    match method.exponential() {
        None => "mesh",
        Some(true) => "exp",
        Some(false) => "nonexp",
    }
}

/// The CSV: one row per scene, resolution and method.
pub fn csv_text(results: &[SceneResult]) -> String {
    let mut s = String::from(
        "scene,res,method,transmittance,mse,mse_x100,rmse,max_abs,non_finite,samples,samples_per_s,median_wall_s,bytes_per_sample,voxels_per_sample,voxel_steps_per_sample,occupied_voxels,fit_epochs,fit_s,heldout_l1,time_ratio_nonexp_over_exp,time_ratio_best,wall_s,noise_var,bias2,bias2_x100,brightness_r,brightness_g,brightness_b,brightness_up,brightness_sunlit,brightness_grazed,brightness_in_shadow,appearance_s\n",
    );
    for r in results {
        for c in &r.cases {
            for m in &c.methods {
                let f = &m.shot.figures;
                let d = &m.difference;
                let median_wall = f.samples as f64 / f.samples_per_s();
                let (epochs, fit_s, heldout) = m.fit.map_or_else(
                    || (String::new(), String::new(), String::new()),
                    |x| {
                        (
                            x.epochs.to_string(),
                            format!("{:.3}", x.wall_s),
                            format!("{:.6}", x.heldout_l1),
                        )
                    },
                );
                let grid = m.method.exponential().is_some();
                let occupied = if grid { c.occupied_voxels.to_string() } else { String::new() };
                let (ratio, best) = if m.method == Method::Nonexp {
                    (format!("{:.4}", c.time_ratio()), format!("{:.4}", c.best_time_ratio()))
                } else {
                    (String::new(), String::new())
                };
                let walls: Vec<String> = f.wall_s.iter().map(|w| format!("{w:.4}")).collect();
                let walls = walls.join(";");
                let b = &m.brightness;
                let bright: Vec<String> =
                    b.channels.iter().chain(&b.classes).map(|v| format!("{v:.4}")).collect();
                let appearance_s = m
                    .fit
                    .and_then(|f| f.appearance_s)
                    .map_or_else(String::new, |v| format!("{v:.3}"));
                let _ = writeln!(
                    s,
                    "{},{},{},{},{:.6e},{:.6},{:.6e},{:.6e},{},{},{:.1},{:.4},{:.3},{:.4},{:.4},{occupied},{epochs},{fit_s},{heldout},{ratio},{best},{walls},{:.6e},{:.6e},{:.6},{},{appearance_s}",
                    r.name,
                    c.resolution,
                    m.method.name(),
                    transmittance_name(m.method),
                    d.mse,
                    100.0 * d.mse,
                    d.rmse,
                    d.max_abs,
                    d.non_finite,
                    f.samples,
                    f.samples_per_s(),
                    median_wall,
                    f.bytes_per_sample,
                    f.voxels_per_sample,
                    f.voxel_steps_per_sample,
                    m.noise_var,
                    m.bias2,
                    100.0 * m.bias2,
                    bright.join(","),
                );
            }
        }
    }
    s
}

/// Thesis Fig. 7.12 (MSE x 100): naive, Loubet and Neyret 2017, non-exponential, at 16^3
/// and 64^3, image resolution equal to grid resolution.
pub const THESIS: [(&str, u32, [f64; 3]); 10] = [
    ("checkerboards", 16, [3.62, 1.65, 0.43]),
    ("checkerboards", 64, [5.26, 0.12, 0.18]),
    ("fractal", 16, [0.87, 2.44, 0.74]),
    ("fractal", 64, [1.13, 2.32, 0.45]),
    ("city-building", 16, [1.91, 1.25, 0.15]),
    ("city-building", 64, [2.82, 0.57, 0.26]),
    ("trees", 16, [0.51, 0.93, 0.55]),
    ("trees", 64, [0.53, 0.58, 0.09]),
    ("city", 16, [1.23, 1.50, 0.26]),
    ("city", 64, [0.96, 0.38, 0.04]),
];

/// The targets: nonexp's bias^2 at most this fraction of exp's on these scenes at 64^3.
pub const NONEXP_OVER_EXP_TARGET: f64 = 0.8;
pub const OPAQUE_TARGET_SCENES: [&str; 2] = ["city-building", "checkerboards"];
/// Brightness within this fraction of the mesh's, per channel, and per face class.
pub const CHANNEL_TOLERANCE: f64 = 0.03;
pub const CLASS_TOLERANCE: f64 = 0.08;
/// Naive's bias^2 at least this multiple of the best fit's.
pub const NAIVE_OVER_BEST_TARGET: f64 = 3.0;
/// Nonexp render time at most this multiple of exp's.
pub const TIME_RATIO_TARGET: f64 = 1.15;

/// The fits whose best is judged against naive.
const FITS: [Method; 3] = [Method::Exp, Method::Nonexp, Method::NonexpSplit];

fn x100(v: Option<f64>) -> String {
    v.map_or_else(|| "-".into(), |v| super::montage::number(100.0 * v))
}

fn verdict(pass: bool) -> &'static str {
    if pass {
        "PASS"
    } else {
        "FAIL"
    }
}

/// The MD report: settings, the error table, brightness, cost and the targets.
pub fn md_text(results: &[SceneResult], options: &EvalOptions, elapsed: f64) -> String {
    let mut s = String::new();
    let (fit_s, render_s) = time_split(results);
    let st = &options.settings;
    let size = if options.image_per_resolution {
        "N x N pixels for an N^3 grid".to_string()
    } else {
        format!("{}x{} pixels", st.width, st.height)
    };
    let filter = match st.filter {
        PixelFilter::Box => "box",
        PixelFilter::Gaussian => "gaussian (Mitsuba's, standard deviation 0.5 pixel)",
    };
    let _ = writeln!(s, "# Image error of prefiltered grids against the triangle reference\n");
    let _ = writeln!(
        s,
        "The thesis's protocol (Fig. 7.12): each scene's mesh and its grids rendered by `nonexp render`'s path tracer \
         with one camera (framing the mesh's bounding box) and the default lights, {size}, {filter} pixel filter, \
         grids at {} spp and the mesh at {} spp, seeds {} and {} + {:#x}, unbounded paths. Grids: `naive` = the \
         surface voxelization (`nonexp voxelize` defaults: initial sigma_t, gamma = 1, visible albedo) rendered with \
         Beer-Lambert; `exp` = `nonexp fit --model exp`, rendered with Beer-Lambert; `nonexp` = `nonexp fit --model \
         nonexp`, rendered non-exponentially; `nonexp-split` = `nonexp fit --model nonexp-split` of `nonexp \
         voxelize --split`. Every fit: {} epochs, then {}, and otherwise the `nonexp fit` defaults. SGGX extinction \
         and the SGGX diffuse microflake phase function throughout.\n",
        st.spp,
        st.spp.saturating_mul(options.mesh_spp_factor.max(1)),
        st.seed,
        st.seed,
        render_eval::RESEED,
        options.fit.epochs,
        if options.appearance { "the appearance step (albedo refitted to the mesh's colour)" } else { "no appearance step" },
    );
    let _ = writeln!(
        s,
        "`bias^2` = MSE(grid, mesh) - var(grid) - var(mesh), each var half the MSE between an image's two renders: \
         the squared error with the Monte Carlo noise of both images taken out (it can come out slightly negative \
         when a grid is within noise of the mesh). `noise` is the mesh image's variance. Measured in {elapsed:.0} s \
         on {}: {fit_s:.0} s fitting, {render_s:.0} s rendering.\n",
        nonexp_measure::readable::plural_n(rayon::current_num_threads(), "thread")
    );
    error_table(&mut s, results);
    brightness_table(&mut s, results);
    cost_table(&mut s, results, options);
    targets(&mut s, results);
    s
}

/// Seconds spent fitting and rendering.
fn time_split(results: &[SceneResult]) -> (f64, f64) {
    let (mut fit, mut render) = (0.0, 0.0);
    for r in results {
        for c in &r.cases {
            for m in &c.methods {
                fit += m.fit.map_or(0.0, |f| f.wall_s + f.appearance_s.unwrap_or(0.0));
                if m.method != Method::MeshReseeded {
                    render += m.shot.figures.wall_s.iter().sum::<f64>();
                }
            }
        }
    }
    (fit, render)
}

/// The lowest bias^2 among the fits: the method and its value.
fn best_fit(c: &CaseResult) -> Option<(Method, f64)> {
    FITS.iter()
        .filter_map(|&m| Some((m, c.bias2(m)?)))
        .filter(|(_, v)| v.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

fn error_table(s: &mut String, results: &[SceneResult]) {
    let _ = writeln!(s, "## bias^2 x 100 against the mesh\n");
    let _ = writeln!(s, "| scene | res | occupied voxels | noise | naive | exp | nonexp | nonexp-split | nonexp / exp | naive / best fit | thesis: naive, Loubet-Neyret, nonexp (MSE x 100) |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    for r in results {
        for c in &r.cases {
            let thesis = THESIS
                .iter()
                .find(|(n, res, _)| *n == r.name && *res == c.resolution)
                .map_or_else(|| "-".into(), |(_, _, v)| format!("{}, {}, {}", v[0], v[1], v[2]));
            let ratio = match (c.bias2(Method::Nonexp), c.bias2(Method::Exp)) {
                (Some(a), Some(b)) if b > 0.0 => format!("{:.2}", a / b),
                _ => "-".into(),
            };
            let naive_ratio = match (c.bias2(Method::Naive), best_fit(c)) {
                (Some(n), Some((m, b))) if b > 0.0 => format!("{:.2} ({})", n / b, m.name()),
                _ => "-".into(),
            };
            let _ = writeln!(
                s,
                "| {} | {}^3 | {} | {} | {} | {} | {} | {} | {ratio} | {naive_ratio} | {thesis} |",
                r.name,
                c.resolution,
                c.occupied_voxels,
                x100(c.noise_var()),
                x100(c.bias2(Method::Naive)),
                x100(c.bias2(Method::Exp)),
                x100(c.bias2(Method::Nonexp)),
                x100(c.bias2(Method::NonexpSplit)),
            );
        }
    }
    let _ = writeln!(
        s,
        "\nThe thesis's scenes are its own meshes (these are procedural stand-ins) and its images have their own \
         exposure, so only the ordering and the ratios are comparable.\n"
    );
}

fn brightness_table(s: &mut String, results: &[SceneResult]) {
    let _ = writeln!(s, "## Brightness against the mesh\n");
    let _ = writeln!(
        s,
        "A grid image's sum over the pixels that show the mesh over the mesh's sum there (1 is right), per channel and \
         per face class of the mesh's primary hit (channels averaged; the share of the object's pixels in brackets).\n"
    );
    let classes: Vec<&str> = FaceClass::ALL.iter().map(|c| c.name()).collect();
    let _ = writeln!(s, "| scene | res | method | R | G | B | {} |", classes.join(" | "));
    let _ = writeln!(s, "|---|---:|---|---:|---:|---:|{}", "---:|".repeat(classes.len()));
    for r in results {
        for c in &r.cases {
            for m in c.methods.iter().filter(|m| m.method.exponential().is_some()) {
                let b = &m.brightness;
                let f = |v: f64| if v.is_finite() { format!("{v:.3}") } else { "-".into() };
                let cls: Vec<String> = b.classes.iter().map(|&v| f(v)).collect();
                let _ = writeln!(
                    s,
                    "| {} | {}^3 | {} | {} | {} | {} | {} |",
                    r.name,
                    c.resolution,
                    m.method.name(),
                    f(b.channels[0]),
                    f(b.channels[1]),
                    f(b.channels[2]),
                    cls.join(" | ")
                );
            }
        }
    }
    let _ = writeln!(s);
}

fn cost_table(s: &mut String, results: &[SceneResult], options: &EvalOptions) {
    let _ = writeln!(s, "## Render cost of the fitted grids\n");
    let _ = writeln!(
        s,
        "Samples per second (median of {} renders each, exp and nonexp alternating, same image, spp and threads), \
         occupied voxels read and bytes of voxel data read per path sample. Ratio: median over the passes of \
         nonexp wall time / exp wall time. The two grids differ (each is its own model's fit), so their paths, and \
         the voxels they visit, differ too.\n",
        options.timing_passes.max(1)
    );
    let _ = writeln!(s, "| scene | res | exp samples/s | nonexp samples/s | time ratio nonexp/exp (median) | (best times) | exp voxels/sample | nonexp voxels/sample | exp bytes/sample | nonexp bytes/sample |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in results {
        for c in &r.cases {
            let (Some(e), Some(n)) = (c.method(Method::Exp), c.method(Method::Nonexp)) else {
                continue;
            };
            let (e, n) = (&e.shot.figures, &n.shot.figures);
            let _ = writeln!(
                s,
                "| {} | {}^3 | {:.0} | {:.0} | {:.3} | {:.3} | {:.2} | {:.2} | {:.1} | {:.1} |",
                r.name,
                c.resolution,
                e.samples_per_s(),
                n.samples_per_s(),
                c.time_ratio(),
                c.best_time_ratio(),
                e.voxels_per_sample,
                n.voxels_per_sample,
                e.bytes_per_sample,
                n.bytes_per_sample
            );
        }
    }
    let _ = writeln!(s);
}

/// The median over all cases of their median time ratio.
pub fn overall_time_ratio(results: &[SceneResult]) -> f64 {
    let mut v: Vec<f64> =
        results.iter().flat_map(|r| r.cases.iter().map(CaseResult::time_ratio)).collect();
    nonexp_measure::timing::median_of(&mut v)
}

fn targets(s: &mut String, results: &[SceneResult]) {
    let _ = writeln!(s, "## The issue's targets\n");
    let _ = writeln!(s, "| target | measured | result |");
    let _ = writeln!(s, "|---|---|---|");
    brightness_targets(s, results);
    opaque_targets(s, results);
    naive_targets(s, results);
    time_target(s, results);
    let _ = writeln!(
        s,
        "\nbias^2 values x 100. Chart: the PNG of the same name; montages: `montage-SCENE-RES.png`."
    );
}

/// The best fit's brightness within 3% of the mesh's in each channel and 8% in each face class.
fn brightness_targets(s: &mut String, results: &[SceneResult]) {
    for r in results {
        for c in &r.cases {
            let Some((method, _)) = best_fit(c) else { continue };
            let Some(m) = c.method(method) else { continue };
            let b = &m.brightness;
            let worst_channel = b.channels.iter().map(|v| (v - 1.0).abs()).fold(0.0f64, f64::max);
            let worst_class = b
                .classes
                .iter()
                .filter(|v| v.is_finite())
                .map(|v| (v - 1.0).abs())
                .fold(0.0f64, f64::max);
            let _ = writeln!(
                s,
                "| {} {}^3: best fit ({}) brightness within {:.0}% per channel, {:.0}% per face class | channels {:.3} / {:.3} / {:.3}, worst class off by {:.1}% | {} |",
                r.name,
                c.resolution,
                method.name(),
                100.0 * CHANNEL_TOLERANCE,
                100.0 * CLASS_TOLERANCE,
                b.channels[0],
                b.channels[1],
                b.channels[2],
                100.0 * worst_class,
                verdict(worst_channel <= CHANNEL_TOLERANCE && worst_class <= CLASS_TOLERANCE)
            );
        }
    }
}

/// Nonexp at most 0.8x exp's bias^2 on the opaque scenes at 64^3.
fn opaque_targets(s: &mut String, results: &[SceneResult]) {
    for name in OPAQUE_TARGET_SCENES {
        let target = format!("{name} 64^3: nonexp bias^2 <= {NONEXP_OVER_EXP_TARGET} x exp's");
        let case = results
            .iter()
            .find(|r| r.name == name)
            .and_then(|r| r.cases.iter().find(|c| c.resolution == 64));
        let measured = case.and_then(|c| Some((c.bias2(Method::Nonexp)?, c.bias2(Method::Exp)?)));
        let (m, v) = match measured {
            Some((n, e)) => (
                format!("{:.4} vs {:.4} (ratio {:.2})", 100.0 * n, 100.0 * e, n / e),
                verdict(n <= NONEXP_OVER_EXP_TARGET * e),
            ),
            None => ("not measured".into(), "-"),
        };
        let _ = writeln!(s, "| {target} | {m} | {v} |");
    }
}

/// Naive's bias^2 at least 3x the best fit's, case by case.
fn naive_targets(s: &mut String, results: &[SceneResult]) {
    for r in results {
        for c in &r.cases {
            let (Some(naive), Some((method, best))) = (c.bias2(Method::Naive), best_fit(c)) else {
                continue;
            };
            let _ = writeln!(
                s,
                "| {} {}^3: naive bias^2 >= {NAIVE_OVER_BEST_TARGET} x the best fit's | {:.4} vs {:.4} ({}), ratio {:.2} | {} |",
                r.name,
                c.resolution,
                100.0 * naive,
                100.0 * best,
                method.name(),
                naive / best,
                verdict(naive > 0.0 && naive >= NAIVE_OVER_BEST_TARGET * best.max(0.0))
            );
        }
    }
}

/// Nonexp render time at most 1.15x exp's.
fn time_target(s: &mut String, results: &[SceneResult]) {
    let ratio = overall_time_ratio(results);
    let ratios: Vec<f64> =
        results.iter().flat_map(|r| r.cases.iter().map(CaseResult::time_ratio)).collect();
    let within = ratios.iter().filter(|&&v| v <= TIME_RATIO_TARGET).count();
    let _ = writeln!(
        s,
        "| nonexp render time <= {TIME_RATIO_TARGET} x exp (median over cases of each case's median ratio) | {ratio:.3}; {within} of {} cases within, worst {:.3} | {} |",
        ratios.len(),
        ratios.iter().copied().fold(0.0f64, f64::max),
        verdict(ratio <= TIME_RATIO_TARGET)
    );
}

const WIDTH: u32 = 1500;
const PANEL: u32 = 440;
const TITLE: u32 = 80;
const NAIVE: RGBColor = RGBColor(140, 140, 140);

/// The chart: one panel per resolution, bars of bias^2 x 100 per scene.
pub fn render_png(results: &[SceneResult], options: &EvalOptions) -> Result<Vec<u8>> {
    font::register()?;
    let mut res: Vec<u32> =
        results.iter().flat_map(|r| r.cases.iter().map(|c| c.resolution)).collect();
    res.sort_unstable();
    res.dedup();
    let height = TITLE + PANEL * res.len().max(1) as u32;
    let mut pixels = vec![255u8; (WIDTH * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (WIDTH, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, body) = root.split_vertically(TITLE);
        let st = &options.settings;
        title.draw_text(
            "Image error against the triangle reference: naive voxelization and the exp, nonexp and nonexp-split fits (bias^2 x 100, log scale)",
            &text(24),
            (20, 10),
        )?;
        title.draw_text(
            &format!(
                "{} px, {} spp (mesh x{}), {:?} filter, {} fit epochs; noise taken out (two seeds per image); black tick: the mesh image's noise variance. Lower is better.",
                if options.image_per_resolution { "N x N".to_string() } else { format!("{}x{}", st.width, st.height) },
                st.spp, options.mesh_spp_factor, st.filter, options.fit.epochs
            ),
            &text(15).color(&RGBColor(60, 60, 60)),
            (20, 44),
        )?;
        let panels = body.split_evenly((res.len().max(1), 1));
        for (area, &n) in panels.iter().zip(&res) {
            panel(area, results, n)?;
        }
        root.present()?;
    }
    super::rgb_png(WIDTH, height, &pixels)
}

/// Slots per scene on the x axis: a bar each for naive, exp, nonexp and nonexp-split, then a
/// gap.
const SLOTS: i32 = 5;

fn panel(area: &Area, results: &[SceneResult], n: u32) -> Result<()> {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    let cases: Vec<(&str, &CaseResult)> = results
        .iter()
        .filter_map(|r| Some((r.name.as_str(), r.cases.iter().find(|c| c.resolution == n)?)))
        .collect();
    let methods = [
        (Method::Naive, NAIVE, "naive (voxelized, exp)"),
        (Method::Exp, EXP, "exp fit"),
        (Method::Nonexp, NONEXP, "nonexp fit"),
        (Method::NonexpSplit, SPLIT, "nonexp-split fit"),
    ];
    let shown =
        [Method::MeshReseeded, Method::Naive, Method::Exp, Method::Nonexp, Method::NonexpSplit];
    let values: Vec<f64> = cases
        .iter()
        .flat_map(|(_, c)| shown.iter().filter_map(|m| c.bias2(*m)))
        .map(|v| 100.0 * v)
        .filter(|v| *v > 0.0 && v.is_finite())
        .collect();
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(0.0f64, f64::max);
    let (y0, y1) = if lo.is_finite() && hi > 0.0 { (lo / 2.0, hi * 2.5) } else { (1e-3, 1.0) };
    let slots = SLOTS * cases.len().max(1) as i32;
    let names: Vec<String> = cases.iter().map(|(name, _)| (*name).to_string()).collect();
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{n}^3"), text(20))
        .margin(16)
        .x_label_area_size(36)
        .y_label_area_size(80)
        .build_cartesian_2d(
            (0..slots).into_segmented(),
            (y0..y1).log_scale().with_key_points(super::march::ticks125(y0, y1)),
        )?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .set_tick_mark_size(LabelAreaPosition::Bottom, 0)
        .x_labels(slots as usize + 1)
        .y_desc("bias^2 x 100 (log)")
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(k) if k % SLOTS == 1 => {
                names.get((k / SLOTS) as usize).cloned().unwrap_or_default()
            }
            _ => String::new(),
        })
        .y_label_formatter(&|v| super::montage::number(*v))
        .label_style(text(15))
        .axis_desc_style(text(15))
        .bold_line_style(RGBColor(220, 220, 220))
        .light_line_style(RGBColor(245, 245, 245))
        .draw()?;
    let above = text(13).pos(Pos::new(HPos::Center, VPos::Bottom));
    for (k, (method, colour, label)) in (0i32..).zip(&methods) {
        let bars: Vec<(i32, f64)> = (0i32..)
            .zip(&cases)
            .filter_map(|(i, (_, c))| Some((SLOTS * i + k, 100.0 * c.bias2(*method)?)))
            .filter(|(_, v)| *v > 0.0 && v.is_finite())
            .collect();
        let colour = *colour;
        let rect = |&(x, v): &(i32, f64)| {
            Rectangle::new(
                [(SegmentValue::Exact(x), y0), (SegmentValue::Exact(x + 1), v)],
                colour.filled(),
            )
        };
        chart
            .draw_series(bars.iter().map(rect))?
            .label(*label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 16, y + 6)], colour.filled()));
        chart.draw_series(bars.iter().map(|&(x, v)| {
            Text::new(
                super::montage::number(v),
                (SegmentValue::CenterOf(x), v * 1.04),
                above.clone(),
            )
        }))?;
    }
    let floors = (0i32..).zip(&cases).filter_map(|(i, (_, c))| Some((i, 100.0 * c.noise_var()?)));
    chart
        .draw_series(floors.filter(|(_, v)| *v > 0.0).map(|(i, v)| {
            let ends =
                vec![(SegmentValue::Exact(SLOTS * i), v), (SegmentValue::Exact(SLOTS * i + 4), v)];
            PathElement::new(ends, BLACK.stroke_width(2))
        }))?
        .label("noise floor")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .label_font(text(14))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_sizes_parse() {
        assert_eq!(parse_image("16x8"), Ok((16, 8)));
        assert_eq!(parse_image(" 200X100 "), Ok((200, 100)));
        assert!(parse_image("0x5").is_err());
        assert!(parse_image("5").is_err());
        assert!(parse_image("5x5000").is_err());
    }
}
