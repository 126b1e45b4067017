//! `nonexp chart access`: bytes of non-empty voxel data read per path sample against
//! resolution, per scene, rendering non-exponentially and with Beer-Lambert (the paper's
//! Table 1).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use nonexp_measure::access::{self, AccessOptions, AccessScene};
use nonexp_prefilter::scene;
use nonexp_render::path::Settings;
use plotters::prelude::*;

use super::render_error::{check_scenes_and_res, parse_image};
use super::{text, Area, EXP, NONEXP};
use crate::atomic;
use crate::font;
use crate::progress::Progress;

pub const LONG_ABOUT: &str = "\
Volume access (the paper's Table 1): the bytes of non-empty voxel data read per path sample \
(multiple scattering with next-event estimation to the sun, the 'nonexp render' defaults), \
for each scene (--scenes) at each resolution (--res), rendered with the non-exponential model and \
with Beer-Lambert. The grids are the surface voxelizations as 'nonexp voxelize' writes them \
(SGGX matrices, gamma = 1 stored once), so both renders read the same channels (sigma_t and the \
six SGGX entries, 28 bytes per occupied voxel) and differ only by rounding; --fit-epochs E fits \
each model from the voxelization first (E epochs, 'nonexp fit' defaults otherwise), and the \
nonexp fit then also reads its per-voxel gamma (32 bytes). What counts is the marcher's \
counter: 4 bytes per channel stored per voxel, for every occupied voxel a free flight or a \
shadow ray visits; masks, brick tables and values stored once are index, not voxel data. The \
camera frames the mesh's bounding box, so every resolution of a scene is seen alike; the \
image is --image WxH at --spp (by default those of 'nonexp chart render-error', whose CSV has \
the same figures for its fitted grids at 16^3 and 64^3). About a minute on two cores.

Growth: the least-squares slope k of ln(bytes) against ln(resolution) (bytes ~ res^k), per \
scene and model; k < 1 is sublinear (the issue's target).

Writes (parent directories created, files replaced atomically):
  FILE.png   one panel per scene: bytes per sample against resolution (log-log), both models, \
the paper's Table 1 and linear growth from the first resolution for comparison
  FILE.csv   scene,res,occupied_voxels,transmittance,bytes_per_sample,voxels_per_sample,\
voxel_steps_per_sample,samples,samples_per_s
  FILE.md    the table, the growth exponents and the paper's numbers

--quick: a tiny run for tests (plane at 8 and 16, 16x16 pixels, 2 spp); explicit flags override \
it. Exit status 0 on success, 2 on bad arguments, 1 if a file cannot be written.";

#[derive(Args, Debug)]
pub struct AccessArgs {
    /// The PNG to write; the CSV and the table go beside it.
    #[arg(short, long, value_name = "FILE.png", default_value = "docs/render/access.png")]
    pub output: PathBuf,
    /// Grid resolutions, comma separated [default: 16,32,64,128].
    #[arg(long, value_delimiter = ',', value_name = "N,...")]
    pub res: Option<Vec<u32>>,
    /// Scenes, comma separated [default: all six].
    #[arg(long, value_delimiter = ',', value_name = "NAME,...")]
    pub scenes: Option<Vec<String>>,
    /// Samples per pixel [default: 16].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub spp: Option<u32>,
    /// Image size WIDTHxHEIGHT [default: 200x200].
    #[arg(long, value_name = "WxH", value_parser = parse_image)]
    pub image: Option<(u32, u32)>,
    /// Fit each model this many epochs before rendering (0: the voxelized grids).
    #[arg(long, value_name = "E", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=100_000))]
    pub fit_epochs: u32,
    /// Seed of the scenes, voxelization, fits and images.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// A tiny configuration for tests (see above).
    #[arg(long)]
    pub quick: bool,
}

/// The paper's Table 1, bytes per sample at 16, 32, 64 and 128.
pub const PAPER: [(&str, [f64; 4]); 6] = [
    ("city-building", [153.1, 204.9, 231.1, 257.2]),
    ("city", [97.7, 102.6, 128.3, 161.0]),
    ("trees", [122.9, 177.9, 242.5, 283.9]),
    ("checkerboards", [230.2, 291.9, 288.8, 310.4]),
    ("fractal", [269.1, 347.8, 474.4, 532.7]),
    ("plane", [126.5, 125.9, 152.1, 150.1]),
];
pub const PAPER_RES: [u32; 4] = [16, 32, 64, 128];

fn paper(name: &str) -> Option<Vec<(f64, f64)>> {
    let (_, v) = PAPER.iter().find(|(n, _)| *n == name)?;
    Some(PAPER_RES.iter().zip(v).map(|(&r, &b)| (f64::from(r), b)).collect())
}

/// The paper's growth exponent for `name` (the same fit as ours).
pub fn paper_exponent(name: &str) -> Option<f64> {
    let points: Vec<(f64, f64)> = paper(name)?.iter().map(|&(r, b)| (r.ln(), b.ln())).collect();
    Some(access::slope(&points))
}

struct Plan {
    scenes: Vec<String>,
    res: Vec<u32>,
    options: AccessOptions,
}

impl AccessArgs {
    fn plan(&self) -> Result<Plan> {
        let q = self.quick;
        let scenes = self.scenes.clone().unwrap_or_else(|| {
            let all = if q { &["plane"][..] } else { &scene::NAMES[..] };
            all.iter().map(|s| (*s).to_string()).collect()
        });
        let res =
            self.res.clone().unwrap_or_else(|| if q { vec![8, 16] } else { PAPER_RES.to_vec() });
        check_scenes_and_res(&scenes, &res)?;
        let defaults = AccessOptions::default();
        let (w, h) = (defaults.settings.width, defaults.settings.height);
        let (width, height) = self.image.unwrap_or(if q { (16, 16) } else { (w, h) });
        let options = AccessOptions {
            settings: Settings {
                width,
                height,
                spp: self.spp.unwrap_or(if q { 2 } else { defaults.settings.spp }),
                seed: self.seed,
                ..defaults.settings
            },
            voxelize: nonexp_prefilter::voxelize::VoxelizeOptions {
                seed: self.seed,
                ..Default::default()
            },
            fit_epochs: self.fit_epochs,
            scene_seed: self.seed,
            ..defaults
        };
        Ok(Plan { scenes, res, options })
    }
}

pub fn run(args: &AccessArgs) -> Result<()> {
    super::inverse::check_png_path(&args.output)?;
    let plan = args.plan()?;
    let [png, csv, md] = paths(&args.output);
    let outputs = [("-o", png.as_path()), ("the CSV", csv.as_path()), ("the table", md.as_path())];
    atomic::check_paths(&[], &outputs)?;
    let start = Instant::now();
    let mut bar = Progress::new(access::steps(plan.res.len()) * plan.scenes.len() as u64, "access");
    let mut results = Vec::with_capacity(plan.scenes.len());
    for name in &plan.scenes {
        results.push(access::measure_access(name, &plan.res, &plan.options, &mut |n, what| {
            bar.step(n, what);
        })?);
    }
    bar.finish();
    let elapsed = start.elapsed().as_secs_f64();
    atomic::write(&csv, csv_text(&results).as_bytes())?;
    let table = md_text(&results, &plan.options, elapsed);
    atomic::write(&md, table.as_bytes())?;
    atomic::write(&png, &render_png(&results, &plan.options)?)?;
    say_raw!("{table}");
    for p in [&png, &csv, &md] {
        say!("wrote {}", p.display());
    }
    Ok(())
}

/// The CSV: one row per scene, resolution and model.
pub fn csv_text(results: &[AccessScene]) -> String {
    let mut s = String::from("scene,res,occupied_voxels,transmittance,bytes_per_sample,voxels_per_sample,voxel_steps_per_sample,samples,samples_per_s\n");
    for r in results {
        for row in &r.rows {
            for (model, f) in [("nonexp", &row.nonexp), ("exp", &row.exp)] {
                let _ = writeln!(
                    s,
                    "{},{},{},{model},{:.3},{:.4},{:.4},{},{:.1}",
                    r.name,
                    row.resolution,
                    row.occupied_voxels,
                    f.bytes_per_sample,
                    f.voxels_per_sample,
                    f.voxel_steps_per_sample,
                    f.samples,
                    f.samples_per_s()
                );
            }
        }
    }
    s
}

fn grids(options: &AccessOptions) -> String {
    if options.fit_epochs == 0 {
        "the surface voxelizations (`nonexp voxelize` defaults: SGGX, gamma = 1 stored once), rendered both ways"
            .into()
    } else {
        format!(
            "fits of {} epochs of each model from the surface voxelizations (exp rendered with Beer-Lambert, nonexp with the model)",
            options.fit_epochs
        )
    }
}

fn exponent(k: f64) -> String {
    if k.is_finite() {
        format!("{k:.2}")
    } else {
        "-".into()
    }
}

/// The MD report.
pub fn md_text(results: &[AccessScene], options: &AccessOptions, elapsed: f64) -> String {
    let mut s = String::new();
    let st = &options.settings;
    let _ = writeln!(s, "# Volume access: bytes of voxel data read per path sample\n");
    let _ = writeln!(
        s,
        "Grids: {}. Multiple scattering with next-event estimation (`nonexp render` defaults), {}x{} pixels, {} spp, \
         camera framing the mesh's bounding box. Counted: 4 bytes per channel stored per voxel (sigma_t, gamma unless \
         Beer-Lambert, six SGGX entries) for every occupied voxel a free flight or shadow ray visits. Measured in \
         {elapsed:.0} s on {}.\n",
        grids(options),
        st.width,
        st.height,
        st.spp,
        nonexp_measure::readable::plural_n(rayon::current_num_threads(), "thread")
    );
    let res: Vec<u32> =
        results.first().map(|r| r.rows.iter().map(|x| x.resolution).collect()).unwrap_or_default();
    let head: Vec<String> = res.iter().map(|r| format!("{r}^3")).collect();
    let _ = writeln!(s, "## Bytes per sample (nonexp / exp)\n");
    let _ = writeln!(
        s,
        "| scene | {} | growth k (nonexp) | growth k (exp) | paper (16, 32, 64, 128) | paper k |",
        head.join(" | ")
    );
    let _ = writeln!(s, "|---|{}---:|---:|---|---:|", "---:|".repeat(res.len()));
    for r in results {
        let cells: Vec<String> = r
            .rows
            .iter()
            .map(|x| format!("{:.1} / {:.1}", x.nonexp.bytes_per_sample, x.exp.bytes_per_sample))
            .collect();
        let paper_cells = PAPER.iter().find(|(n, _)| *n == r.name).map_or_else(
            || "-".into(),
            |(_, v)| v.iter().map(|b| format!("{b}")).collect::<Vec<_>>().join(", "),
        );
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {paper_cells} | {} |",
            r.name,
            cells.join(" | "),
            exponent(r.growth_exponent(false)),
            exponent(r.growth_exponent(true)),
            paper_exponent(&r.name).map_or_else(|| "-".into(), exponent)
        );
    }
    let _ = writeln!(
        s,
        "\n## Occupied voxels read per sample (nonexp), and occupied voxels in the grid\n"
    );
    let _ = writeln!(s, "| scene | {} |", head.join(" | "));
    let _ = writeln!(s, "|---|{}", "---:|".repeat(res.len()));
    for r in results {
        let cells: Vec<String> = r
            .rows
            .iter()
            .map(|x| format!("{:.2} ({})", x.nonexp.voxels_per_sample, x.occupied_voxels))
            .collect();
        let _ = writeln!(s, "| {} | {} |", r.name, cells.join(" | "));
    }
    let _ = writeln!(s, "\n## Sublinear growth (the issue's target: bytes per sample growing sublinearly with resolution)\n");
    let _ = writeln!(s, "| scene | k (nonexp) | k (exp) | result |");
    let _ = writeln!(s, "|---|---:|---:|---|");
    for r in results {
        let (kn, ke) = (r.growth_exponent(false), r.growth_exponent(true));
        let pass = kn < 1.0 && ke < 1.0;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} |",
            r.name,
            exponent(kn),
            exponent(ke),
            if pass { "PASS (sublinear)" } else { "FAIL" }
        );
    }
    if options.fit_epochs == 0 {
        let _ = writeln!(
            s,
            "\nOn these gamma = 1 grids the model's transmittance is Beer-Lambert's, so both renders trace the same \
             paths and read the same channels. The fitted grids' figures at 16^3 and 64^3 (nonexp fits read their \
             per-voxel gamma too, and their paths differ) are in `render-error.csv` and `render-error.md`."
        );
    }
    let _ = writeln!(
        s,
        "\nk is the least-squares slope of ln(bytes per sample) against ln(resolution): bytes ~ res^k. The paper's \
         absolute numbers count its own voxel layout and views; compare the growth, not the bytes."
    );
    s
}

const WIDTH: u32 = 1500;
const HEIGHT: u32 = 1000;
const PAPER_COLOUR: RGBColor = RGBColor(120, 120, 120);

/// The chart: one log-log panel per scene.
pub fn render_png(results: &[AccessScene], options: &AccessOptions) -> Result<Vec<u8>> {
    font::register()?;
    let mut pixels = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, body) = root.split_vertically(76);
        title.draw_text(
            "Volume access: bytes of non-empty voxel data read per path sample against grid resolution (log-log)",
            &text(24),
            (20, 10),
        )?;
        let st = &options.settings;
        let what = if options.fit_epochs == 0 {
            "voxelized grids (gamma = 1: exp and nonexp coincide)".to_string()
        } else {
            format!("{}-epoch fits", options.fit_epochs)
        };
        title.draw_text(
            &format!("{what}, SGGX; {}x{} px, {} spp, multiple scattering + NEE. Dotted: linear growth from the first resolution; grey: the paper's Table 1.", st.width, st.height, st.spp),
            &text(15).color(&RGBColor(60, 60, 60)),
            (20, 44),
        )?;
        let cols = if results.len() > 4 { 3 } else { results.len().clamp(1, 2) };
        let rows = results.len().div_ceil(cols).max(1);
        for (area, r) in body.split_evenly((rows, cols)).iter().zip(results) {
            panel(area, r)?;
        }
        root.present()?;
    }
    super::rgb_png(WIDTH, HEIGHT, &pixels)
}

fn panel(area: &Area, r: &AccessScene) -> Result<()> {
    let line = |exponential: bool| -> Vec<(f64, f64)> {
        r.rows
            .iter()
            .map(|x| {
                (
                    f64::from(x.resolution),
                    if exponential { &x.exp } else { &x.nonexp }.bytes_per_sample,
                )
            })
            .filter(|p| p.1 > 0.0)
            .collect()
    };
    let (ours_n, ours_e) = (line(false), line(true));
    let reference = paper(&r.name).unwrap_or_default();
    let linear: Vec<(f64, f64)> = match (ours_n.first(), ours_n.last()) {
        (Some(&(r0, b0)), Some(&(r1, _))) => vec![(r0, b0), (r1, b0 * r1 / r0)],
        _ => Vec::new(),
    };
    let all = ours_n.iter().chain(&ours_e).chain(&reference).chain(&linear);
    let (xlo, xhi) =
        all.clone().fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (ylo, yhi) = all.fold((f64::INFINITY, 0.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (x0, x1) = if xlo.is_finite() && xhi > xlo { (xlo / 1.2, xhi * 1.2) } else { (4.0, 256.0) };
    let (y0, y1) =
        if ylo.is_finite() && yhi > 0.0 { (ylo / 1.5, yhi * 1.5) } else { (1.0, 1000.0) };
    let res_ticks: Vec<f64> = r.rows.iter().map(|x| f64::from(x.resolution)).collect();
    let title = format!(
        "{}: k = {} nonexp, {} exp (paper {})",
        r.name,
        exponent(r.growth_exponent(false)),
        exponent(r.growth_exponent(true)),
        paper_exponent(&r.name).map_or_else(|| "-".into(), exponent)
    );
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(17))
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(
            (x0..x1).log_scale().with_key_points(res_ticks),
            (y0..y1).log_scale().with_key_points(super::march::ticks125(y0, y1)),
        )?;
    chart
        .configure_mesh()
        .x_desc("resolution (voxels per side)")
        .y_desc("bytes / sample")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| super::montage::number(*v))
        .label_style(text(14))
        .axis_desc_style(text(14))
        .bold_line_style(RGBColor(220, 220, 220))
        .light_line_style(RGBColor(245, 245, 245))
        .draw()?;
    chart.draw_series(DashedLineSeries::new(linear, 4, 6, BLACK.mix(0.6).stroke_width(1)))?;
    if !reference.is_empty() {
        chart
            .draw_series(LineSeries::new(reference.clone(), PAPER_COLOUR.stroke_width(2)))?
            .label("paper Table 1")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], PAPER_COLOUR.stroke_width(2))
            });
        chart.draw_series(reference.iter().map(|&p| Circle::new(p, 3, PAPER_COLOUR.filled())))?;
    }
    for (pts, colour, label, size) in [(ours_e, EXP, "exp", 6), (ours_n, NONEXP, "nonexp", 4)] {
        chart
            .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(3)))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, size, colour.filled())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .label_font(text(13))
        .draw()?;
    Ok(())
}

/// The paths `-o FILE.png` implies.
pub fn paths(png: &Path) -> [PathBuf; 3] {
    [png.to_path_buf(), png.with_extension("csv"), png.with_extension("md")]
}
