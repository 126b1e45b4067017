//! `nonexp chart reciprocity`: heat maps of `|T(a->b) - T(b->a)|` across two adjacent voxels
//! over their extinctions, for the seed's two gamma pairs (its Fig. 1). The numbers come from
//! `nonexp_measure::reciprocity`; this module only formats them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::Args;
use nonexp_measure::reciprocity::{self as measure, Cell, Map, Options};
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use super::{text, Area};
use crate::atomic;
use crate::chart::inverse::{check_png_path, csv_number};
use crate::font;

pub const LONG_ABOUT: &str = "\
Chart the non-reciprocity of the telescoping model across two adjacent voxels, each one unit \
long along the ray (the paper's supplementary Fig. 1). Voxel 0 has extinction sigma_0 and mode \
gamma_0, voxel 1 sigma_1 and gamma_1. T(a->b) starts at T = 1 and steps through voxel 0, then \
voxel 1, with the core's f64 telescoping step T' = f(f^-1(T, gamma) + sigma, gamma); T(b->a) \
steps through voxel 1, then voxel 0. The step is exact for piecewise-constant voxels, so the \
difference is the model's, not a discretisation error.

Two heat maps of |T(a->b) - T(b->a)| over sigma_0, sigma_1 in [0, 4] (N x N samples, both ends \
included), for (gamma_0, gamma_1) = (0.1, 0.5) and (0, 1), on one colour scale. The difference \
is zero on the axes (an empty voxel), for equal modes and for opaque pairs.

Writes FILE.png, FILE.csv with the columns gamma_0,gamma_1,sigma_0,sigma_1,t_ab,t_ba,abs_diff \
(one row per sample and gamma pair, 2 N^2 rows) and FILE.md, a table of the largest difference, \
where it is and the mean over the samples. Prints the table and the paths written.

With --grid GRID (a fitted grid), the same question in a picture: GRID rendered \
non-exponentially ('nonexp render' defaults, --image, --spp) with shadow rays marched from the \
scattering point to the sun and again from the sun back to the point, with the same seed, so \
the two images differ by the model's non-reciprocity alone; a third render with another seed \
gives the Monte Carlo noise to compare with. FILE-image.png is the montage of the three and \
their differences; the MSEs go into FILE.md.

Exit status 0 on success, 2 on bad arguments or a bad GRID, 1 if a file cannot be written.";

#[derive(Args, Debug)]
pub struct ReciprocityArgs {
    /// The PNG to write; the grid goes next to it as .csv, the summary as .md.
    #[arg(short, long, value_name = "FILE.png", default_value = "docs/render/reciprocity.png")]
    pub output: PathBuf,
    /// Samples per sigma axis, including 0 and 4 (81: steps of 0.05).
    #[arg(long, value_name = "N", default_value_t = 81, value_parser = clap::value_parser!(u32).range(2..=1001))]
    pub samples: u32,
    /// A fitted grid to render with shadow rays both ways (see above).
    #[arg(long, value_name = "GRID")]
    pub grid: Option<PathBuf>,
    /// Image size of the --grid renders.
    #[arg(long, value_name = "WxH", default_value = "200x200")]
    pub image: String,
    /// Samples per pixel of the --grid renders.
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub spp: u32,
}

/// The --grid renders: forward and reversed shadow rays with one seed, forward with another;
/// returns the markdown lines of their differences.
fn image_difference(args: &ReciprocityArgs, grid_path: &Path, png: &Path) -> Result<String> {
    use nonexp_render::lights::Lights;
    use nonexp_render::medium::GridMedium;
    use nonexp_render::path::{render, Settings};
    use nonexp_render::scene::Scene;
    use nonexp_simd::camera::Camera;
    let (width, height) = crate::image::parse_res(&args.image)?;
    let grid = crate::grid_input::load(grid_path, "--grid")?;
    let forward = GridMedium::new(&grid);
    let reversed = GridMedium::new(&grid).with_shadow_rays_reversed();
    let (lo, hi) = Scene::bounds(&forward);
    let camera = Camera::showing(lo, hi, width, height);
    let settings = Settings { width, height, spp: args.spp, ..Settings::default() };
    let lights = Lights::default();
    let a = render(&forward, &lights, &camera, &settings).image;
    let b = render(&reversed, &lights, &camera, &settings).image;
    let c =
        render(&forward, &lights, &camera, &Settings { seed: settings.seed + 1, ..settings }).image;
    let out = image_path(png);
    let report = super::montage::montage(
        &[("point -> sun", &a), ("sun -> point", &b), ("point -> sun, another seed", &c)],
        &out,
    )?;
    let mse = |i: usize| report.differences.get(i).map_or(f64::NAN, |d| d.mse);
    say!("wrote {}", out.display());
    Ok(format!(
        "\n## A fitted grid rendered with shadow rays both ways\n\n\
         `{}` ({}x{}, {} spp, `nonexp render` defaults, non-exponential), shadow rays marched \
         from the point to the sun and from the sun to the point with the same seed: MSE {:.3e}. \
         Monte Carlo noise (the same render with another seed): MSE {:.3e}. Montage: `{}`.\n",
        grid_path.file_name().and_then(|n| n.to_str()).unwrap_or_default(),
        width,
        height,
        args.spp,
        mse(0),
        mse(1),
        out.file_name().and_then(|n| n.to_str()).unwrap_or_default()
    ))
}

/// The grid of every map: `gamma_0,gamma_1,sigma_0,sigma_1,t_ab,t_ba,abs_diff`.
pub fn csv(maps: &[Map]) -> String {
    let mut s = String::from("gamma_0,gamma_1,sigma_0,sigma_1,t_ab,t_ba,abs_diff\n");
    for m in maps {
        for c in &m.cells {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{},{}",
                m.gamma[0],
                m.gamma[1],
                c.sigma[0],
                c.sigma[1],
                csv_number(c.forward),
                csv_number(c.backward),
                csv_number(c.abs_diff())
            );
        }
    }
    s
}

/// The summary table, markdown.
pub fn table_md(maps: &[Map]) -> String {
    let n = maps.first().map_or(0, |m| m.options.samples);
    let mut s = String::from("# Reciprocity across two voxels\n\n");
    let _ = writeln!(
        s,
        "|T(a→b) − T(b→a)| for two adjacent voxels of unit length, T(a→b) through voxel 0 then \
         voxel 1 with the f64 telescoping step, over sigma_0, sigma_1 in [0, 4] ({n} × {n} \
         samples). Written by `nonexp chart reciprocity`; the grid is in the CSV beside this file.\n"
    );
    s.push_str(
        "| gamma_0 | gamma_1 | max \\|dT\\| | at sigma_0 | at sigma_1 | T(a→b) there | T(b→a) there | mean \\|dT\\| |\n",
    );
    s.push_str("|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for m in maps {
        let p = m.peak();
        let _ = writeln!(
            s,
            "| {} | {} | {:.4} | {} | {} | {:.4} | {:.4} | {:.4} |",
            m.gamma[0],
            m.gamma[1],
            p.abs_diff(),
            p.sigma[0],
            p.sigma[1],
            p.forward,
            p.backward,
            m.mean()
        );
    }
    s.push_str(
        "\nFor (0, 1) the closed forms are T(a→b) = max(0, 1 − sigma_0/2) e^−sigma_1 and \
         T(b→a) = max(0, e^−sigma_1 − sigma_0/2); their difference peaks at exactly 1/4 at \
         (sigma_0, sigma_1) = (1, ln 2), between the samples.\n",
    );
    s
}

const WIDTH: u32 = 1700;
const HEIGHT: u32 = 860;
const GREY: RGBColor = RGBColor(60, 60, 60);

/// The top of the shared colour scale: the largest difference rounded up to 0.05.
fn scale_top(maps: &[Map]) -> f64 {
    let max = maps.iter().map(|m| m.peak().abs_diff()).fold(0.0, f64::max);
    ((max / 0.05).ceil() * 0.05).max(0.05)
}

fn colour(v: f64, top: f64) -> RGBColor {
    ViridisRGB::get_color_normalized(v.clamp(0.0, top), 0.0, top)
}

/// The rectangle a sample covers: half a step either side, clipped to `[0, sigma_max]`.
fn cell_rect(c: &Cell, o: &Options) -> [(f64, f64); 2] {
    let h = 0.5 * o.sigma(1);
    let lo = |v: f64| (v - h).max(0.0);
    let hi = |v: f64| (v + h).min(o.sigma_max);
    [(lo(c.sigma[0]), lo(c.sigma[1])), (hi(c.sigma[0]), hi(c.sigma[1]))]
}

/// The iso-lines of `|dT|` drawn over the maps (and marked on the colour bar).
const LEVELS: [f64; 5] = [0.01, 0.05, 0.1, 0.15, 0.2];

/// Where the level `v` crosses the segment from `a` to `b` (values `fa`, `fb`), if it does.
fn crossing(a: (f64, f64), b: (f64, f64), fa: f64, fb: f64, v: f64) -> Option<(f64, f64)> {
    if (fa < v) == (fb < v) {
        return None;
    }
    let t = (v - fa) / (fb - fa);
    Some((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)))
}

/// Marching squares: the pieces of the iso-line `|dT| = v` between the samples, linear along
/// each edge of a square of four samples (a saddle's four crossings are paired in edge order).
fn iso_segments(m: &Map, v: f64) -> Vec<[(f64, f64); 2]> {
    let n = m.options.samples;
    let at = |i0: usize, i1: usize| m.cells.get(i1 * n + i0).copied();
    let mut out = Vec::new();
    for k in 0..(n - 1) * (n - 1) {
        let (i0, i1) = (k % (n - 1), k / (n - 1));
        let corners = [at(i0, i1), at(i0 + 1, i1), at(i0 + 1, i1 + 1), at(i0, i1 + 1)];
        let [Some(c0), Some(c1), Some(c2), Some(c3)] = corners else { continue };
        let ring = [c0, c1, c2, c3, c0];
        let points: Vec<(f64, f64)> = ring
            .windows(2)
            .filter_map(|w| match w {
                [a, b] => {
                    let (pa, pb) = ((a.sigma[0], a.sigma[1]), (b.sigma[0], b.sigma[1]));
                    crossing(pa, pb, a.abs_diff(), b.abs_diff(), v)
                }
                _ => None,
            })
            .collect();
        out.extend(points.chunks_exact(2).map(|p| [p[0], p[1]]));
    }
    out
}

fn panel(area: &Area, m: &Map, top: f64) -> Result<()> {
    let p = m.peak();
    let title = format!(
        "(γ₀, γ₁) = ({}, {}):  max |ΔT| = {:.4} at (σ₀, σ₁) = ({}, {})",
        m.gamma[0],
        m.gamma[1],
        p.abs_diff(),
        p.sigma[0],
        p.sigma[1]
    );
    let s_max = m.options.sigma_max;
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(22))
        .margin(14)
        .x_label_area_size(56)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..s_max, 0.0..s_max)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(9)
        .y_labels(9)
        .x_label_formatter(&|v| format!("{v}"))
        .y_label_formatter(&|v| format!("{v}"))
        .x_desc("σ₀ (extinction of voxel 0, unit length)")
        .y_desc("σ₁ (extinction of voxel 1, unit length)")
        .label_style(text(16))
        .axis_desc_style(text(18))
        .draw()?;
    chart.draw_series(
        m.cells
            .iter()
            .map(|c| Rectangle::new(cell_rect(c, &m.options), colour(c.abs_diff(), top).filled())),
    )?;
    let line = WHITE.mix(0.75).stroke_width(1);
    for v in LEVELS.into_iter().filter(|&v| v < top) {
        chart.draw_series(iso_segments(m, v).into_iter().map(|s| PathElement::new(s, line)))?;
    }
    // The peak: a ring that stands out on dark and bright cells alike.
    let at = (p.sigma[0], p.sigma[1]);
    chart.draw_series([
        Circle::new(at, 9, BLACK.stroke_width(3)),
        Circle::new(at, 9, WHITE.stroke_width(1)),
    ])?;
    Ok(())
}

fn colour_bar(area: &Area, top: f64) -> Result<()> {
    let mut bar = ChartBuilder::on(area)
        .margin_top(60)
        .margin_bottom(70)
        .margin_left(6)
        .margin_right(10)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..1.0, 0.0..top)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| format!("{v:.2}"))
        .y_desc("|T(a→b) − T(b→a)|")
        .label_style(text(16))
        .axis_desc_style(text(18))
        .draw()?;
    let steps = 300;
    bar.draw_series((0..steps).map(|i| {
        let (a, b) = (top * i as f64 / steps as f64, top * (i + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a), (1.0, b)], colour(0.5 * (a + b), top).filled())
    }))?;
    for v in LEVELS.into_iter().filter(|&v| v < top) {
        bar.draw_series(std::iter::once(PathElement::new(
            [(0.0, v), (1.0, v)],
            WHITE.mix(0.9).stroke_width(1),
        )))?;
    }
    Ok(())
}

/// Renders the chart to PNG bytes.
pub fn render_png(maps: &[Map]) -> Result<Vec<u8>> {
    font::register()?;
    let top = scale_top(maps);
    let mut pixels = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let (head, body) = root.split_vertically(84);
        head.draw_text(
            "Non-reciprocity of the telescoping model across two adjacent voxels: |T(a→b) − T(b→a)|",
            &text(26),
            (20, 12),
        )?;
        let n = maps.first().map_or(0, |m| m.options.samples);
        let levels: Vec<String> = LEVELS.iter().map(|v| format!("{v}")).collect();
        let levels = levels.join(", ");
        head.draw_text(
            &format!(
                "T(a→b): T = 1 through voxel 0 (σ₀, γ₀), then voxel 1 (σ₁, γ₁), each step T' = f(f⁻¹(T, γ) + σ, γ) in f64; \
                 T(b→a): voxel 1 first. {n} × {n} samples, one colour scale; white lines: |ΔT| = {levels}; ring: largest difference."
            ),
            &text(16).color(&GREY),
            (20, 50),
        )?;
        let (maps_area, bar_area) = body.split_horizontally(WIDTH - 130);
        let panels = maps_area.split_evenly((1, maps.len().max(1)));
        for (area, m) in panels.iter().zip(maps) {
            panel(area, m, top)?;
        }
        colour_bar(&bar_area, top)?;
        root.present()?;
    }
    super::rgb_png(WIDTH, HEIGHT, &pixels)
}

/// The files `-o FILE.png` implies: the PNG, the CSV and the markdown table.
pub fn paths(png: &Path) -> [PathBuf; 3] {
    [png.to_path_buf(), png.with_extension("csv"), png.with_extension("md")]
}

/// The montage of the `--grid` renders, beside the chart.
fn image_path(png: &Path) -> PathBuf {
    png.with_file_name(format!(
        "{}-image.png",
        png.file_stem().and_then(|s| s.to_str()).unwrap_or("reciprocity")
    ))
}

pub fn run(args: &ReciprocityArgs) -> Result<()> {
    check_png_path(&args.output)?;
    let [png, csv_path, md] = paths(&args.output);
    let image = image_path(&png);
    let mut outputs = vec![("-o", png.as_path()), ("-o (CSV)", csv_path.as_path())];
    outputs.push(("-o (table)", md.as_path()));
    let inputs: Vec<(&str, &Path)> = args.grid.iter().map(|g| ("--grid", g.as_path())).collect();
    if args.grid.is_some() {
        outputs.push(("-o (image montage)", image.as_path()));
    }
    atomic::check_paths(&inputs, &outputs)?;
    let options = Options { samples: args.samples as usize, ..Options::default() };
    let maps = measure::measure(&options);
    let mut table = table_md(&maps);
    if let Some(grid) = &args.grid {
        table.push_str(&image_difference(args, grid, &args.output)?);
    }
    atomic::write(&csv_path, csv(&maps).as_bytes())?;
    atomic::write(&md, table.as_bytes())?;
    atomic::write(&png, &render_png(&maps)?)?;
    say_raw!("{table}");
    for p in [&png, &csv_path, &md] {
        say!("wrote {}", p.display());
    }
    Ok(())
}
