//! `nonexp chart inverse`: how accurate and how fast the f32 inverse methods are.
//!
//! Panel A plots error (ulp) against cost (ns per evaluation); panel B maps the error of each
//! method over `log10 y` and `gamma`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;

use super::InverseArgs;
use crate::atomic;
use crate::error::UsageError;
use crate::font;
use crate::progress::Progress;
use nonexp_measure::inverse::{
    self as measure, gamma_of_logit, Measurement, Method, MethodMap, MethodStats, MAP_LOGIT,
    MAP_LOGIT_EXACT, MAP_LOG_Y, MAP_MAIN_COLS, MAP_NEAR_ONE_COLS, MAP_NEAR_ONE_K, MAP_ROWS,
};

/// A number for CSV: shortest round-trip decimal, `inf` for infinity.
pub fn csv_number(v: f64) -> String {
    if v.is_infinite() && v > 0.0 {
        "inf".to_string()
    } else {
        format!("{v}")
    }
}

/// The panel-A numbers as CSV: `method,ns_per_eval,max_ulp,median_ulp,nonfinite_fraction`.
pub fn panel_a_csv(stats: &[MethodStats]) -> String {
    let mut s = String::from(
        "method,ns_per_eval,max_ulp,median_ulp,nonfinite_fraction,max_roundtrip_error\n",
    );
    for st in stats {
        s.push_str(&format!(
            "{},{:.3},{},{},{},{}\n",
            st.method.name(),
            st.ns_per_eval,
            csv_number(st.max_ulp),
            csv_number(st.median_ulp),
            csv_number(st.nonfinite_fraction),
            csv_number(st.max_roundtrip)
        ));
    }
    s
}

/// A compact decimal for the markdown table: exponent notation below 1e-3.
fn short(v: f32) -> String {
    if v != 0.0 && v.abs() < 1e-3 {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// The accuracy and cost table of the inverse (`demo`'s `inverse_accuracy.md`).
pub fn accuracy_md(m: &Measurement) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Inverse kernel in f32: accuracy and cost\n");
    let _ = writeln!(
        s,
        "`tau = f^-1(y, gamma)` for {} f32 inputs in (0,1] x [0,1] (uniform, log-uniform `y` down to the \
         smallest subnormal, `y` near 1, the kink `y = gamma e^-2`, `gamma` near 0 and 1, and a grid of hard \
         cases). Error in ulp of f32 against the f64 inverse of the same inputs; round trip \
         `|f(tau) - y|` with `f` in f64 at the f32 `tau` (finite results only). Time: median of {} runs \
         over all inputs, one core, this process.\n",
        m.n_inputs, m.reps
    );
    let _ = writeln!(s, "| method | ns/eval | max ulp | median ulp | non-finite | max \\|f(f^-1(y)) - y\\| | worst finite input (y, gamma) | worst round trip at (y, gamma) |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---|---|");
    for st in &m.stats {
        let (wy, wg, _) = st.worst_finite;
        let worst =
            if wy.is_nan() { "-".to_string() } else { format!("({}, {})", short(wy), short(wg)) };
        let (ry, rg) = st.worst_roundtrip;
        let worst_rt =
            if ry.is_nan() { "-".to_string() } else { format!("({}, {})", short(ry), short(rg)) };
        let _ = writeln!(
            s,
            "| {} | {:.2} | {} | {} | {:.3}% | {:.3e} | {} | {} |",
            st.method.label(),
            st.ns_per_eval,
            fmt_ulp(st.max_ulp),
            fmt_ulp(st.median_ulp),
            100.0 * st.nonfinite_fraction,
            st.max_roundtrip,
            worst,
            worst_rt
        );
    }
    let _ = writeln!(
        s,
        "\nNewton-k is the official PyTorch/CUDA operator's iteration (its start guess and clamps, k steps, \
         the operator uses 5); the closed form is `A + W0(B e^-A)` evaluated literally in f32. \
         A max of `inf` means some results were NaN or infinite. Chart: `inverse.png`."
    );
    s
}

pub const LONG_ABOUT: &str = "\
Chart the f32 inverse tau = f^-1(y, gamma): ours (nonexp_core::inverse::optical_depth::<f32>), the \
official operator's Newton iteration with k = 1..8 steps, and the closed form A + W0(B e^-A) \
evaluated literally.

Errors are in ulp of f32 at the reference tau, the f64 inverse on the same f32 inputs (within 2 \
ulp of f64, far below an f32 ulp). Times are measured in this process on one core: each method \
runs over the same input array R times and the median time per evaluation is reported (run a \
release build, on an idle machine).

Panel A: max and median error against ns per evaluation, one point pair per method, over N inputs \
in (0,1] x [0,1] (uniform, log-uniform y down to subnormals, y near 1, the kink y = gamma e^-2, \
gamma near 0 and 1, and a grid of hard cases). NaN or infinite results are plotted on a cap line \
and their fraction is listed. Panel B: the largest error in each cell of a grid over log10 y and \
gamma (logit scale, exact 0 and 1 in the outer rows), with a strip y = 1 - 10^-k that zooms into \
y -> 1.

Writes FILE.png and, next to it, FILE.csv with the columns \
method,ns_per_eval,max_ulp,median_ulp,nonfinite_fraction (ulp as numbers or 'inf'). Prints the \
paths written. Exit status 0 on success, 2 on bad arguments, 1 if a file cannot be written.";

const WIDTH: u32 = 1800;
const HEIGHT: u32 = 2700;

/// Colour scale of panel B: log10 of the error in ulp, from correctly rounded to 10^8.
const LOG_LO: f64 = -std::f64::consts::LOG10_2;
const LOG_HI: f64 = 8.0;
const NONFINITE: RGBColor = RGBColor(220, 0, 0);
const NO_INPUT: RGBColor = RGBColor(255, 255, 255);
/// Floor of panel A's log axis (errors of exactly 0 are drawn there).
const FLOOR: f64 = 1e-2;

use super::{text, Area};

fn method_color(m: Method) -> RGBColor {
    match m {
        Method::Ours => RGBColor(0, 84, 200),
        Method::ClosedForm => RGBColor(0, 140, 60),
        Method::Newton(k) => {
            // Light orange (k = 1) to dark red (k = 8).
            let t = (f64::from(k.clamp(1, 8)) - 1.0) / 7.0;
            let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
            RGBColor(lerp(245.0, 140.0), lerp(160.0, 0.0), lerp(40.0, 40.0))
        }
    }
}

fn error_color(e: f64) -> RGBColor {
    if e.is_nan() {
        NO_INPUT
    } else if e.is_infinite() {
        NONFINITE
    } else {
        let v = e.max(1e-300).log10().clamp(LOG_LO, LOG_HI);
        ViridisRGB::get_color_normalized(v, LOG_LO, LOG_HI)
    }
}

/// `10^v` as a tick label: 0.01, 0.1, 1, 10, 100, then 1e3 ...
fn pow10_label(v: f64) -> String {
    let e = v.log10().round();
    if (v.log10() - e).abs() > 1e-6 {
        return format!("{v:.3e}");
    }
    match e as i32 {
        -2 => "0.01".to_string(),
        -1 => "0.1".to_string(),
        0 => "1".to_string(),
        1 => "10".to_string(),
        2 => "100".to_string(),
        k => format!("1e{k}"),
    }
}

/// Tick label of the logit gamma axis.
fn gamma_label(u: f64) -> String {
    if u <= -MAP_LOGIT_EXACT {
        return "0".to_string();
    }
    if u >= MAP_LOGIT_EXACT {
        return "1".to_string();
    }
    let g = gamma_of_logit(u);
    if g < 1e-3 {
        format!("{g:.0e}")
    } else if g <= 0.999 {
        let s = format!("{g:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("1-{:.0e}", 1.0 - g)
    }
}

pub fn fmt_ulp(v: f64) -> String {
    if v.is_infinite() {
        "inf".to_string()
    } else if v >= 1e4 {
        format!("{v:.1e}")
    } else if v >= 10.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

fn panel_a(area: &Area, m: &Measurement) -> Result<()> {
    let stats = &m.stats;
    let (plot_area, side) = area.split_horizontally(1330);
    let max_ns = stats.iter().map(|s| s.ns_per_eval).fold(1.0, f64::max);
    let finite_max = stats.iter().map(|s| s.max_ulp).filter(|v| v.is_finite()).fold(1.0, f64::max);
    let cap = 10f64.powf(finite_max.log10().ceil() + 1.0);
    let y_top = cap * 8.0;
    let x_max = max_ns * 1.12;

    let mut chart = ChartBuilder::on(&plot_area)
        .caption("A. Accuracy vs cost, f32 (lower left is better)", text(26))
        .margin(16)
        .x_label_area_size(64)
        .y_label_area_size(96)
        .build_cartesian_2d(0.0..x_max, (FLOOR..y_top).log_scale())?;
    let x_desc = format!(
        "time per evaluation (ns; median of {} runs over {} inputs, one core)",
        m.reps, m.n_inputs
    );
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("error of τ (ulp of f32, log scale)")
        .y_label_formatter(&|v| pow10_label(*v))
        .x_label_formatter(&|v| format!("{v:.0}"))
        .label_style(text(17))
        .axis_desc_style(text(19))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;

    // Reference lines: correctly rounded (0.5 ulp) and the cap for non-finite results.
    let grey = RGBColor(120, 120, 120);
    chart.draw_series(DashedLineSeries::new(
        [(0.0, 0.5), (x_max, 0.5)],
        6,
        5,
        grey.stroke_width(1),
    ))?;
    chart.draw_series(std::iter::once(Text::new(
        "0.5 ulp = correctly rounded",
        (x_max * 0.005, 0.62),
        text(15).color(&grey),
    )))?;
    chart.draw_series(DashedLineSeries::new(
        [(0.0, cap), (x_max, cap)],
        8,
        6,
        NONFINITE.stroke_width(2),
    ))?;
    chart.draw_series(std::iter::once(Text::new(
        format!("cap ({}): methods with NaN/inf results have their max (and median if non-finite) plotted here", pow10_label(cap)),
        (x_max * 0.005, cap * 2.4),
        text(15).color(&NONFINITE),
    )))?;

    // Markers first, then labels placed where they collide with neither markers nor labels.
    let marker_r = 11;
    let mut occupied: Vec<(i32, i32, i32, i32)> = Vec::new();
    let at = |v: f64| if v.is_finite() { v.max(FLOOR) } else { cap };
    for st in stats {
        let c = method_color(st.method);
        let (x, y_max, y_med) = (st.ns_per_eval, at(st.max_ulp), at(st.median_ulp));
        chart.draw_series(LineSeries::new([(x, y_max), (x, y_med)], c.stroke_width(2)))?;
        chart.draw_series(std::iter::once(TriangleMarker::new((x, y_max), 10, c.filled())))?;
        chart.draw_series(std::iter::once(Circle::new((x, y_med), 7, c.filled())))?;
        for y in [y_max, y_med] {
            let (px, py) = chart.backend_coord(&(x, y));
            occupied.push((px - marker_r, py - marker_r, px + marker_r, py + marker_r));
        }
    }
    let overlaps = |a: (i32, i32, i32, i32), b: &(i32, i32, i32, i32)| {
        a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
    };
    let label_style = text(16);
    for st in stats {
        let c = method_color(st.method);
        let label = st.method.label();
        let (w, h) = plot_area.estimate_text_size(&label, &label_style)?;
        let (w, h) = (w as i32, h as i32);
        let (x, y_med) = (st.ns_per_eval, at(st.median_ulp));
        let (px, py) = chart.backend_coord(&(x, y_med));
        let candidates = [
            (12, -h / 2),
            (-12 - w, -h / 2),
            (12, 8),
            (-12 - w, 8),
            (12, -8 - h),
            (-12 - w, -8 - h),
            (-w / 2, 12),
            (-w / 2, -12 - h),
            (12, 8 + h),
            (-12 - w, 8 + h),
        ];
        let free = candidates.iter().copied().find(|&(dx, dy)| {
            let bx = (px + dx, py + dy, px + dx + w, py + dy + h);
            !occupied.iter().any(|o| overlaps(bx, o))
        });
        let (dx, dy) = free.unwrap_or(candidates[0]);
        occupied.push((px + dx, py + dy, px + dx + w, py + dy + h));
        chart.draw_series(std::iter::once(
            EmptyElement::at((x, y_med))
                + Text::new(label, (dx, dy), label_style.clone().color(&c)),
        ))?;
    }

    // Side block: legend and the numbers.
    let side = side.margin(70, 10, 10, 10);
    let mut y = 0;
    let line = 24;
    side.draw(&TriangleMarker::new((12, y + 10), 10, BLACK.filled()))?;
    side.draw_text("max error over the inputs", &text(17), (30, y))?;
    y += line;
    side.draw(&Circle::new((12, y + 10), 7, BLACK.filled()))?;
    side.draw_text("median error", &text(17), (30, y))?;
    y += line;
    side.draw(&PathElement::new(vec![(2, y + 10), (24, y + 10)], NONFINITE.stroke_width(2)))?;
    side.draw_text("cap: non-finite (NaN/inf)", &text(17), (30, y))?;
    y += line + 16;
    side.draw_text("method: max / median ulp,", &text(17), (0, y))?;
    y += line - 4;
    side.draw_text("  non-finite results", &text(17), (0, y))?;
    y += line + 4;
    for st in stats {
        let c = method_color(st.method);
        side.draw(&Rectangle::new([(0, y + 3), (14, y + 17)], c.filled()))?;
        side.draw_text(
            &format!(
                "{}: {} / {}, {:.2}%",
                st.method.label(),
                fmt_ulp(st.max_ulp),
                fmt_ulp(st.median_ulp),
                100.0 * st.nonfinite_fraction
            ),
            &text(16),
            (22, y),
        )?;
        y += line;
    }
    y += 16;
    for note in [
        "Reference: f64 inverse of",
        "the same f32 inputs.",
        "Error = |τ − τ_ref| / ulp_f32(τ_ref).",
        "Newton-k: official operator's",
        "start guess and clamps, k steps.",
        "Closed form: A + W0(B e^−A)",
        "in f32 arithmetic.",
        "1.7e7 ulp ~ 2^24: a result of 0",
        "(or 100% off) where tau_ref > 0.",
    ] {
        side.draw_text(note, &text(15).color(&RGBColor(60, 60, 60)), (0, y))?;
        y += 20;
    }
    Ok(())
}

/// Fills a chart's plot area with the cells of one strip.
fn draw_cells<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    cells: &[f64],
    cols: usize,
    x_range: (f64, f64),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (x0, x1) = x_range;
    let (u0, u1) = MAP_LOGIT;
    let dx = (x1 - x0) / cols as f64;
    let du = (u1 - u0) / MAP_ROWS as f64;
    chart.draw_series(cells.iter().enumerate().map(|(i, &e)| {
        let (row, col) = (i / cols, i % cols);
        let (xa, ua) = (x0 + dx * col as f64, u0 + du * row as f64);
        Rectangle::new([(xa, ua), (xa + dx, ua + du)], error_color(e).filled())
    }))?;
    // Separators of the exact gamma = 0 and gamma = 1 rows.
    for u in [-MAP_LOGIT_EXACT, MAP_LOGIT_EXACT] {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x0, u), (x1, u)],
            WHITE.stroke_width(1),
        )))?;
    }
    Ok(())
}

fn draw_map(cell: &Area, map: &MethodMap, st: Option<&MethodStats>) -> Result<()> {
    let (title, body) = cell.split_vertically(30);
    let summary = st.map_or(String::new(), |s| {
        format!(
            "  (max {} ulp, median {}, {:.2}% non-finite)",
            fmt_ulp(s.max_ulp),
            fmt_ulp(s.median_ulp),
            100.0 * s.nonfinite_fraction
        )
    });
    title.draw_text(
        &format!("{}{summary}", map.method.label()),
        &text(19).color(&method_color(map.method)),
        (90, 6),
    )?;
    let width = body.dim_in_pixel().0;
    let (main_area, near_area) = body.split_horizontally((f64::from(width) * 0.75) as u32);

    let mut main = ChartBuilder::on(&main_area)
        .margin_top(4)
        .margin_right(6)
        .margin_bottom(4)
        .x_label_area_size(44)
        .y_label_area_size(86)
        .build_cartesian_2d(MAP_LOG_Y.0..MAP_LOG_Y.1, MAP_LOGIT.0..MAP_LOGIT.1)?;
    main.configure_mesh()
        .disable_mesh()
        .x_labels(10)
        .y_labels(9)
        .x_label_formatter(&|v| {
            if v.abs() < 1e-9 {
                "1".to_string()
            } else {
                format!("1e{v:.0}")
            }
        })
        .y_label_formatter(&|u| gamma_label(*u))
        .x_desc("y (log scale)")
        .y_desc("γ (logit scale)")
        .label_style(text(14))
        .axis_desc_style(text(15))
        .draw()?;
    draw_cells(&mut main, &map.main, MAP_MAIN_COLS, MAP_LOG_Y)?;

    let mut near = ChartBuilder::on(&near_area)
        .margin_top(4)
        .margin_right(14)
        .margin_bottom(4)
        .x_label_area_size(44)
        .y_label_area_size(8)
        .build_cartesian_2d(MAP_NEAR_ONE_K.0..MAP_NEAR_ONE_K.1, MAP_LOGIT.0..MAP_LOGIT.1)?;
    near.configure_mesh()
        .disable_mesh()
        .disable_y_axis()
        .x_labels(4)
        .x_label_formatter(&|k| format!("1-1e-{k:.0}"))
        .x_desc("y = 1 − 10^−k (zoom into y → 1)")
        .label_style(text(14))
        .axis_desc_style(text(15))
        .draw()?;
    draw_cells(&mut near, &map.near_one, MAP_NEAR_ONE_COLS, MAP_NEAR_ONE_K)?;
    Ok(())
}

fn colour_bar(area: &Area) -> Result<()> {
    let (bar_area, keys) = area.split_horizontally(1250);
    let mut bar = ChartBuilder::on(&bar_area)
        .margin_left(96)
        .margin_right(20)
        .margin_top(12)
        .x_label_area_size(56)
        .build_cartesian_2d(LOG_LO..LOG_HI, 0.0..1.0)?;
    bar.configure_mesh()
        .disable_mesh()
        .disable_y_axis()
        .x_labels(10)
        .x_label_formatter(&|v| {
            if (*v - LOG_HI).abs() < 1e-9 {
                "≥ 1e8".to_string()
            } else {
                pow10_label(10f64.powf(*v))
            }
        })
        .x_desc(
            "max error in the cell (ulp of f32, log colour scale; ≤ 0.5 ulp is correctly rounded)",
        )
        .label_style(text(15))
        .axis_desc_style(text(17))
        .draw()?;
    let steps = 400;
    bar.draw_series((0..steps).map(|i| {
        let a = LOG_LO + (LOG_HI - LOG_LO) * i as f64 / steps as f64;
        let b = LOG_LO + (LOG_HI - LOG_LO) * (i + 1) as f64 / steps as f64;
        Rectangle::new(
            [(a, 0.0), (b, 1.0)],
            ViridisRGB::get_color_normalized(0.5 * (a + b), LOG_LO, LOG_HI).filled(),
        )
    }))?;
    let keys = keys.margin(14, 0, 10, 0);
    keys.draw(&Rectangle::new([(0, 0), (40, 26)], NONFINITE.filled()))?;
    keys.draw_text("non-finite result (NaN/inf)", &text(16), (50, 4))?;
    keys.draw(&Rectangle::new([(0, 40), (40, 66)], NO_INPUT.filled()))?;
    keys.draw(&Rectangle::new([(0, 40), (40, 66)], BLACK.stroke_width(1)))?;
    keys.draw_text("no input in the cell", &text(16), (50, 44))?;
    Ok(())
}

fn panel_b(area: &Area, m: &Measurement) -> Result<()> {
    let (head, rest) = area.split_vertically(80);
    head.draw_text(
        "B. Stability maps: largest error (ulp) in each cell, 2 × 2 samples per cell, f32",
        &text(26),
        (20, 8),
    )?;
    head.draw_text(
        "Left strip: y from the smallest subnormal (1.4e-45) to 1; the kink y = γ e^−2 is the diagonal edge where log10 y = log10 γ − 0.87. \
         Right strip: y = 1 − 10^−k.",
        &text(15).color(&RGBColor(60, 60, 60)),
        (20, 44),
    )?;
    head.draw_text(
        "Rows: γ on a logit scale log10(γ / (1 − γ)) from 10^−7.5 to 1 − 10^−7.5; the outermost rows (beyond the white lines) are γ = 0 and γ = 1 exactly.",
        &text(15).color(&RGBColor(60, 60, 60)),
        (20, 62),
    )?;
    let height = rest.dim_in_pixel().1;
    let (grid, bar) = rest.split_vertically(height.saturating_sub(120));
    let cells = grid.split_evenly((5, 2));
    for (cell, map) in cells.iter().zip(&m.maps) {
        let st = m.stats.iter().find(|s| s.method == map.method);
        draw_map(&cell.margin(4, 10, 6, 6), map, st)?;
    }
    colour_bar(&bar)
}

/// Renders the chart to PNG bytes.
pub fn render_png(m: &Measurement) -> Result<Vec<u8>> {
    font::register()?;
    let mut pixels = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, body) = root.split_vertically(92);
        title.draw_text("Inverse kernel τ = f⁻¹(y, γ) in f32: ours vs Newton-k (official operator) vs the literal closed form", &text(30), (20, 14))?;
        title.draw_text(
            &format!(
                "f(τ, γ) = γ e^−τ + (1 − γ) max(0, 1 − τ/2).  Errors against the f64 inverse of the same f32 inputs, in ulp of f32. \
                 {} inputs in (0,1] × [0,1]; measured in {:.1} s.",
                m.n_inputs,
                m.elapsed.as_secs_f64()
            ),
            &text(16).color(&RGBColor(60, 60, 60)),
            (20, 58),
        )?;
        let (a, b) = body.split_vertically(840);
        panel_a(&a, m)?;
        panel_b(&b.margin(20, 0, 0, 0), m)?;
        root.present()?;
    }
    super::rgb_png(WIDTH, HEIGHT, &pixels)
}

/// The CSV path next to a PNG path.
pub fn csv_path(png: &Path) -> PathBuf {
    png.with_extension("csv")
}

/// Checks that `path` names a PNG file (so its CSV sibling is a different file).
pub fn check_png_path(path: &Path) -> Result<()> {
    let is_png =
        path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(UsageError(format!(
            "error: --output {}: the chart file must end in .png",
            path.display()
        ))
        .into());
    }
    if path.is_dir() {
        return Err(
            UsageError(format!("error: --output {}: is a directory", path.display())).into()
        );
    }
    Ok(())
}

/// Writes the chart and its CSV; returns the two paths.
pub fn write(m: &Measurement, png_path: &Path) -> Result<(PathBuf, PathBuf)> {
    let png_bytes = render_png(m)?;
    let csv = csv_path(png_path);
    atomic::write(png_path, &png_bytes)?;
    atomic::write(&csv, panel_a_csv(&m.stats).as_bytes())?;
    Ok((png_path.to_path_buf(), csv))
}

pub fn run(args: &InverseArgs) -> Result<()> {
    check_png_path(&args.output)?;
    let csv = csv_path(&args.output);
    crate::atomic::check_paths(&[], &[("-o", args.output.as_path()), ("-o's CSV", csv.as_path())])?;
    let options = args.measure.options();
    let mut progress = Progress::new(options.steps(), "inputs");
    let m = measure::measure(options, |n, phase| progress.step(n, phase));
    progress.finish();
    let (png_path, csv) = write(&m, &args.output)?;
    for st in &m.stats {
        say!(
            "{:<12} {:>7.2} ns/eval  max {:>9} ulp  median {:>6} ulp  non-finite {:>6.2}%",
            st.method.label(),
            st.ns_per_eval,
            fmt_ulp(st.max_ulp),
            fmt_ulp(st.median_ulp),
            100.0 * st.nonfinite_fraction
        );
    }
    say!("wrote {}", png_path.display());
    say!("wrote {}", csv.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels() {
        assert_eq!(pow10_label(1000.0), "1e3");
        assert_eq!(pow10_label(0.01), "0.01");
        assert_eq!(gamma_label(-8.0), "0");
        assert_eq!(gamma_label(0.0), "0.5");
        assert_eq!(gamma_label(-6.0), "1e-6");
        assert_eq!(gamma_label(6.0), "1-1e-6");
        assert_eq!(gamma_label(8.0), "1");
    }
}
