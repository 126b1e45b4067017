//! `nonexp chart march`: error against time of the exact DDA and of fixed-step marching at
//! several step sizes, exponential and non-exponential, on the embedded shell scene or a grid
//! file, for each storage choice of the grid's channels.

use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use nonexp_grid::procedural::shell;
use nonexp_grid::{SparseGrid, Storage};
use nonexp_simd::camera::Camera;
use nonexp_simd::march::{count_many, transmittance_many, MarchOptions, Mode};
use nonexp_simd::segment::random_segments;
use nonexp_simd::Segment;
use plotters::prelude::*;
use rayon::prelude::*;

use crate::atomic;
use crate::chart::inverse::check_png_path;
use crate::font;
use crate::progress::Progress;
use nonexp_simd::reference;

pub const LONG_ABOUT: &str = "\
Chart error against cost for the grid marchers: the exact DDA and fixed-step marching with steps \
of 2, 1, 0.5, 0.25 and 0.125 voxel lengths, each non-exponential and exponential (Beer-Lambert), \
on the embedded scene procedural::shell(N) (a hollow sphere in the unit cube, sigma_t = 20, gamma \
varying over the surface) with two ray sets: pinhole-camera rays (the default camera, WxH \
pixels) and random segments with endpoints uniform in [-0.3, 1.3]^3. --grid FILE charts a grid \
file instead (.nxg, .npy or .vol); both ray sets are placed in its box as they are in the unit \
cube.

Storage: every variant is also run on the grid converted to each --storage choice (f32 always; \
compact: half-float sigma_t, 8-bit gamma and albedo, 16-bit SGGX entries; compact8: 8-bit SGGX \
entries too), against the references of the f32 grid, so that the error includes the \
quantisation. The lower panels chart the means of every storage choice side by side, with the \
payload bytes read per ray.

Time: ns per ray, the 8-lane packet marcher on one thread (transmittance_many, one thread), median of \
--passes timed passes over the whole ray set, all variants interleaved within each pass so that \
machine noise hits all of them alike (run a release build on an idle machine).

Error: mean and max |T - T_ref| over the ray set, on a log axis. The two kinds of marcher \
integrate different fields, and each is measured against a reference of its own field:
  fixed step  the trilinear field (voxel centres, sigma-weighted gamma). Reference: the same \
midpoint estimator in f64 at a step of 1/64 voxel (converged: its difference to the f64 \
estimator at 1/32 voxel is reported in the caption and the CSV, row method=ref-1/32).
  exact DDA   the nearest-neighbour field (piecewise constant). Reference: an f64 brute force \
(every axis-plane crossing collected and sorted, each piece's voxel from its midpoint, pieces \
composed with the core's telescoping step in f64), so its error is f32 rounding only.
Nearest and trilinear are different fields: the DDA's curve is not its distance to the \
trilinear answer (that difference is in the CSV, method=nearest-vs-trilinear).

Writes FILE.png and FILE.csv with the columns \
set,model,method,step_voxels,field,reference,rays,ns_per_ray,mean_abs_error,max_abs_error,\
storage,payload_bytes_per_ray. Prints a table and the paths written. Takes about 30-60 s at the \
defaults. Exit status 0 on \
success, 2 on bad arguments, 1 if a file cannot be written.";

#[derive(Args, Debug)]
pub struct MarchArgs {
    /// The PNG to write; the numbers go next to it with the extension .csv.
    #[arg(short, long, value_name = "FILE.png", default_value = "out/march.png")]
    pub output: PathBuf,
    /// Resolution N of the shell(N) grid (unused with --grid).
    #[arg(long, value_name = "N", default_value_t = 64, value_parser = clap::value_parser!(u32).range(8..=256))]
    pub grid_res: u32,
    /// Camera rays, WIDTHxHEIGHT.
    #[arg(long, value_name = "WxH", default_value = "160x100")]
    pub camera: String,
    /// Number of random segments.
    #[arg(long, value_name = "N", default_value_t = 8000, value_parser = clap::value_parser!(u32).range(8..=10_000_000))]
    pub random: u32,
    /// Timed passes per variant (the median is reported).
    #[arg(long, value_name = "P", default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub passes: u32,
    /// Seed of the random segments.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// A grid file (.nxg, .npy, .vol) to chart instead of shell(N).
    #[arg(long, value_name = "FILE")]
    pub grid: Option<PathBuf>,
    /// Storage choices to compare, comma-separated (f32 is always measured: it is the
    /// reference the others' quantisation is measured against).
    #[arg(
        long,
        value_name = "LIST",
        value_delimiter = ',',
        default_value = "f32,compact,compact8"
    )]
    pub storage: Vec<Storage>,
}

/// Fixed steps, in voxel lengths.
pub const STEPS: [f32; 5] = [2.0, 1.0, 0.5, 0.25, 0.125];
/// Step of the converged trilinear reference, voxel lengths.
pub const REF_STEP: f64 = 1.0 / 64.0;
/// Step of the convergence check of the reference.
pub const CHECK_STEP: f64 = 1.0 / 32.0;

/// One measured variant on one ray set.
#[derive(Clone, Debug)]
pub struct Row {
    pub set: &'static str,
    pub storage: Storage,
    pub exponential: bool,
    /// `None` = exact DDA.
    pub step: Option<f32>,
    pub rays: usize,
    pub ns_per_ray: f64,
    pub mean_err: f64,
    pub max_err: f64,
    /// Payload bytes the marcher reads per ray (the storage's widths times the voxels read).
    pub bytes_per_ray: f64,
}

impl Row {
    fn model(&self) -> &'static str {
        if self.exponential {
            "exp"
        } else {
            "nonexp"
        }
    }
}

/// Reference-quality numbers per set (not timed).
#[derive(Clone, Debug)]
pub struct RefCheck {
    pub set: &'static str,
    pub exponential: bool,
    /// f64 estimator at 1/32 against 1/64: (mean, max).
    pub check: (f64, f64),
    /// Nearest-neighbour exact against trilinear reference: (mean, max).
    pub fields: (f64, f64),
}

pub struct MarchMeasurement {
    /// What was marched: `shell(N)`, or the grid file's name.
    pub scene: String,
    pub camera: (u32, u32),
    pub random: usize,
    pub passes: u32,
    pub rows: Vec<Row>,
    pub checks: Vec<RefCheck>,
    pub elapsed: f64,
}

fn errors(t: &[f32], r: &[f64]) -> (f64, f64) {
    let (mut sum, mut max, mut count) = (0.0f64, 0.0f64, 0usize);
    for (&a, &b) in t.iter().zip(r) {
        if !b.is_finite() {
            continue;
        }
        let e = if a.is_finite() { (f64::from(a) - b).abs() } else { f64::INFINITY };
        sum += e;
        max = max.max(e);
        count += 1;
    }
    (if count == 0 { f64::NAN } else { sum / count as f64 }, max)
}

fn errors64(a: &[f64], b: &[f64]) -> (f64, f64) {
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for (x, y) in a.iter().zip(b) {
        let e = (x - y).abs();
        sum += e;
        max = max.max(e);
    }
    (sum / a.len().max(1) as f64, max)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

struct Refs {
    nearest: [Vec<f64>; 2],
    trilinear: [Vec<f64>; 2],
    check: [Vec<f64>; 2],
}

fn references(grid: &SparseGrid, segs: &[Segment]) -> Refs {
    let near: Vec<(f64, f64)> = segs
        .par_iter()
        .map_init(Vec::new, |scratch, s| {
            (
                reference::nearest(grid, s, false, scratch).0,
                reference::nearest(grid, s, true, scratch).0,
            )
        })
        .collect();
    let tri: Vec<(f64, f64)> =
        segs.par_iter().map(|s| reference::trilinear(grid, s, REF_STEP)).collect();
    let chk: Vec<(f64, f64)> =
        segs.par_iter().map(|s| reference::trilinear(grid, s, CHECK_STEP)).collect();
    let split =
        |v: &[(f64, f64)]| [v.iter().map(|p| p.0).collect(), v.iter().map(|p| p.1).collect()];
    Refs { nearest: split(&near), trilinear: split(&tri), check: split(&chk) }
}

fn options(step: Option<f32>, exponential: bool) -> MarchOptions {
    let o =
        MarchOptions { mode: step.map_or(Mode::Exact, Mode::FixedStep), ..MarchOptions::exact() };
    if exponential {
        o.exponential()
    } else {
        o
    }
}

/// The grid and ray sets of a run.
pub struct Workload {
    pub scene: String,
    pub grid: SparseGrid,
    pub camera: (u32, u32),
    pub random: usize,
    pub seed: u64,
}

/// `p` in the unit cube's coordinates, placed in the grid's box.
fn place(grid: &SparseGrid, p: [f32; 3]) -> [f32; 3] {
    let (o, width) = (grid.origin(), grid.resolution() as f32 * grid.voxel_size());
    [o[0] + p[0] * width, o[1] + p[1] * width, o[2] + p[2] * width]
}

/// Runs the measurement on `work.grid` stored as each of `storages` (f32 first, always).
pub fn measure(work: &Workload, storages: &[Storage], passes: u32) -> Result<MarchMeasurement> {
    let start = Instant::now();
    let mut choices = vec![Storage::F32];
    choices.extend(storages.iter().copied().filter(|&c| c != Storage::F32));
    choices.dedup();
    let grids: Vec<(Storage, SparseGrid)> = choices
        .iter()
        .map(|&c| Ok((c, work.grid.clone().with_storage(c)?)))
        .collect::<Result<_, nonexp_grid::GridError>>()
        .with_context(|| format!("converting {} to each storage choice", work.scene))?;
    let reference = &grids[0].1;
    let placed = |segs: Vec<Segment>| -> Vec<Segment> {
        segs.into_iter()
            .map(|s| Segment { start: place(reference, s.start), end: place(reference, s.end) })
            .collect()
    };
    let sets: [(&'static str, Vec<Segment>); 2] = [
        ("camera", placed(Camera::default().segments(work.camera.0, work.camera.1))),
        ("random", placed(random_segments(work.random, work.seed))),
    ];
    let variants: Vec<(bool, Option<f32>)> = [false, true]
        .iter()
        .flat_map(|&e| std::iter::once((e, None)).chain(STEPS.iter().map(move |&s| (e, Some(s)))))
        .collect();
    let runs = (grids.len() * sets.len() * variants.len()) as u64;
    let total = 2 + runs * (1 + u64::from(passes));
    let mut progress = Progress::new(total, "references");
    let refs: Vec<Refs> = sets
        .iter()
        .map(|(_, segs)| {
            let r = references(reference, segs);
            progress.step(1, "references");
            r
        })
        .collect();
    let mut rows = Vec::new();
    let mut checks = Vec::new();
    for ((name, segs), r) in sets.iter().zip(&refs) {
        for (m, exponential) in [false, true].into_iter().enumerate() {
            checks.push(RefCheck {
                set: name,
                exponential,
                check: errors64(&r.check[m], &r.trilinear[m]),
                fields: errors64(&r.nearest[m], &r.trilinear[m]),
            });
        }
        for (storage, grid) in &grids {
            for &(exponential, step) in &variants {
                let o = options(step, exponential).one_thread();
                let t = transmittance_many(grid, segs, &o);
                let m = usize::from(exponential);
                let reference = if step.is_some() { &r.trilinear[m] } else { &r.nearest[m] };
                let (mean_err, max_err) = errors(&t, reference);
                let bytes = count_many(grid, segs, &o).payload_bytes;
                rows.push(Row {
                    set: name,
                    storage: *storage,
                    exponential,
                    step,
                    rays: segs.len(),
                    ns_per_ray: f64::NAN,
                    mean_err,
                    max_err,
                    bytes_per_ray: bytes as f64 / segs.len().max(1) as f64,
                });
                progress.step(1, "errors");
            }
        }
    }
    // Timing: every pass runs every variant on every set and storage, in the same order.
    let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(passes as usize); rows.len()];
    for _ in 0..passes {
        let mut i = 0;
        for (_, segs) in &sets {
            for (_, grid) in &grids {
                for &(exponential, step) in &variants {
                    let o = options(step, exponential);
                    let t0 = Instant::now();
                    let t = transmittance_many(black_box(grid), black_box(segs), &o.one_thread());
                    black_box(&t);
                    if let Some(v) = times.get_mut(i) {
                        v.push(t0.elapsed().as_secs_f64() * 1e9 / segs.len().max(1) as f64);
                    }
                    i += 1;
                    progress.step(1, "timing");
                }
            }
        }
    }
    for (row, t) in rows.iter_mut().zip(times.iter_mut()) {
        row.ns_per_ray = median(t);
    }
    progress.finish();
    Ok(MarchMeasurement {
        scene: work.scene.clone(),
        camera: work.camera,
        random: work.random,
        passes,
        rows,
        checks,
        elapsed: start.elapsed().as_secs_f64(),
    })
}

pub fn csv(m: &MarchMeasurement) -> String {
    let mut s = String::from("set,model,method,step_voxels,field,reference,rays,ns_per_ray,mean_abs_error,max_abs_error,storage,payload_bytes_per_ray\n");
    for r in &m.rows {
        let (method, step, field, reference) = match r.step {
            None => ("exact-dda", String::new(), "nearest", "f64-brute-force-nearest"),
            Some(h) => ("fixed-step", format!("{h}"), "trilinear", "f64-fixed-step-1/64"),
        };
        let _ = writeln!(
            s,
            "{},{},{method},{step},{field},{reference},{},{:.3},{:e},{:e},{},{:.1}",
            r.set,
            r.model(),
            r.rays,
            r.ns_per_ray,
            r.mean_err,
            r.max_err,
            r.storage,
            r.bytes_per_ray
        );
    }
    for c in &m.checks {
        let model = if c.exponential { "exp" } else { "nonexp" };
        let rays = m.rows.iter().find(|r| r.set == c.set).map_or(0, |r| r.rays);
        let _ = writeln!(
            s,
            "{},{model},ref-1/32,0.03125,trilinear,f64-fixed-step-1/64,{rays},,{:e},{:e},f32,",
            c.set, c.check.0, c.check.1
        );
        let _ = writeln!(
            s,
            "{},{model},nearest-vs-trilinear,,nearest,f64-fixed-step-1/64,{rays},,{:e},{:e},f32,",
            c.set, c.fields.0, c.fields.1
        );
    }
    s
}

use super::{text, Area};

use super::{EXP, NONEXP};
const WIDTH: u32 = 1800;
const HEIGHT: u32 = 1700;
/// Height of the lower (storage) panels.
const STORAGE_HEIGHT: u32 = 640;
/// Errors below this are drawn on it (exact zeros).
const FLOOR: f64 = 1e-10;

fn pow10_label(v: f64) -> String {
    let e = v.log10().round();
    if (v.log10() - e).abs() > 1e-6 {
        return String::new();
    }
    match e as i32 {
        0 => "1".to_string(),
        1 => "10".to_string(),
        2 => "100".to_string(),
        3 => "1000".to_string(),
        -1 => "0.1".to_string(),
        k => format!("1e{k}"),
    }
}

/// The 1-2-5 values in `[lo, hi]` (tick positions of the time axis).
pub(crate) fn ticks125(lo: f64, hi: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut decade = 10f64.powf(lo.max(1e-300).log10().floor());
    while decade <= hi && out.len() < 64 {
        for m in [1.0, 2.0, 5.0] {
            let v = m * decade;
            if v >= lo && v <= hi {
                out.push(v);
            }
        }
        decade *= 10.0;
    }
    out
}

/// Tick label on the time axis: 1-2-5 values (`200`, `500`, `1000`, `2e4`), others blank.
pub(crate) fn tick125(v: f64) -> String {
    if v.is_nan() || v <= 0.0 {
        return String::new();
    }
    let e = v.log10().floor();
    let m = v / 10f64.powf(e);
    let r = m.round();
    if (m - r).abs() > 1e-6 * m || !(r == 1.0 || r == 2.0 || r == 5.0) {
        return String::new();
    }
    if (1.0..1e4).contains(&v) {
        format!("{}", v.round())
    } else if r == 1.0 {
        pow10_label(v)
    } else {
        format!("{r}e{e}")
    }
}

fn step_label(h: f32) -> String {
    if h == 0.5 {
        "½".to_string()
    } else if h == 0.25 {
        "¼".to_string()
    } else if h == 0.125 {
        "⅛".to_string()
    } else {
        format!("{h}")
    }
}

/// Axis ranges `(time, error)` that hold `rows`' times and errors.
fn ranges(rows: &[&Row], with_max: bool) -> ((f64, f64), (f64, f64)) {
    let ns = rows.iter().map(|r| r.ns_per_ray).filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = ns.fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    let x = if lo.is_finite() { (lo / 1.6, hi * 1.6) } else { (1.0, 1e4) };
    let errs = rows
        .iter()
        .flat_map(|r| [r.mean_err, if with_max { r.max_err } else { r.mean_err }])
        .filter(|v| v.is_finite());
    let (emin, emax) = errs
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (if v > 0.0 { a.min(v) } else { a }, b.max(v)));
    let y0 =
        if emin.is_finite() { 10f64.powf((emin.max(FLOOR) / 3.0).log10().floor()) } else { FLOOR };
    let y1 = 10f64.powf((emax.max(1e-3) * 3.0).log10().ceil()).min(10.0);
    (x, (y0, y1))
}

fn panel(area: &Area, m: &MarchMeasurement, set: &'static str, title: &str) -> Result<()> {
    let rows: Vec<&Row> =
        m.rows.iter().filter(|r| r.set == set && r.storage == Storage::F32).collect();
    let ((x0, x1), (y0, y1)) = ranges(&rows, true);
    let at = |v: f64| v.max(y0);

    let mut chart = ChartBuilder::on(area)
        .caption(title, text(24))
        .margin(18)
        .x_label_area_size(60)
        .y_label_area_size(90)
        .build_cartesian_2d(
            (x0..x1).log_scale().with_key_points(ticks125(x0, x1)),
            (y0..y1).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("time per ray (ns, log scale; one thread, packet marcher, median of passes)")
        .y_desc("|T − T_ref| (log scale)")
        .x_label_formatter(&|v| tick125(*v))
        .y_label_formatter(&|v| pow10_label(*v))
        .label_style(text(17))
        .axis_desc_style(text(18))
        .x_max_light_lines(1)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;

    for exponential in [false, true] {
        let c = if exponential { EXP } else { NONEXP };
        let name = if exponential { "exponential" } else { "non-exponential" };
        let fixed: Vec<&&Row> =
            rows.iter().filter(|r| r.exponential == exponential && r.step.is_some()).collect();
        let mean: Vec<(f64, f64)> = fixed.iter().map(|r| (r.ns_per_ray, at(r.mean_err))).collect();
        let max: Vec<(f64, f64)> = fixed.iter().map(|r| (r.ns_per_ray, at(r.max_err))).collect();
        chart
            .draw_series(LineSeries::new(mean.clone(), c.stroke_width(3)))?
            .label(format!("{name}, fixed step (trilinear field): mean"))
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(-12, 0), (12, 0)], c.stroke_width(3))
                    + Circle::new((0, 0), 5, c.filled())
            });
        chart.draw_series(mean.iter().map(|&p| Circle::new(p, 6, c.filled())))?;
        chart
            .draw_series(DashedLineSeries::new(max.clone(), 8, 6, c.stroke_width(2)))?
            .label(format!("{name}, fixed step (trilinear field): max"))
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(-12, 0), (-3, 0)], c.stroke_width(2))
                    + PathElement::new(vec![(3, 0), (12, 0)], c.stroke_width(2))
                    + TriangleMarker::new((0, 0), 6, c.filled())
            });
        chart.draw_series(max.iter().map(|&p| TriangleMarker::new(p, 7, c.filled())))?;
        // Step sizes next to the mean points (below for one model, above for the other).
        let dy = if exponential { 10 } else { -26 };
        for r in &fixed {
            if let Some(h) = r.step {
                chart.draw_series(std::iter::once(
                    EmptyElement::at((r.ns_per_ray, at(r.mean_err)))
                        + Text::new(format!("h={}", step_label(h)), (8, dy), text(15).color(&c)),
                ))?;
            }
        }
        if let Some(r) = rows.iter().find(|r| r.exponential == exponential && r.step.is_none()) {
            let (pm, px) = ((r.ns_per_ray, at(r.mean_err)), (r.ns_per_ray, at(r.max_err)));
            chart
                .draw_series(std::iter::once(PathElement::new(vec![pm, px], c.stroke_width(1))))?;
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(pm) + Rectangle::new([(-6, -6), (6, 6)], c.filled()),
                ))?
                .label(format!("{name}, exact DDA (nearest field): mean"))
                .legend(move |(x, y)| Rectangle::new([(x - 6, y - 6), (x + 6, y + 6)], c.filled()));
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(px) + Rectangle::new([(-6, -6), (6, 6)], c.stroke_width(2)),
                ))?
                .label(format!("{name}, exact DDA (nearest field): max"))
                .legend(move |(x, y)| {
                    Rectangle::new([(x - 6, y - 6), (x + 6, y + 6)], c.stroke_width(2))
                });
            chart.draw_series(std::iter::once(
                EmptyElement::at(pm)
                    + Text::new(
                        "exact DDA",
                        (10, if exponential { 4 } else { -20 }),
                        text(15).color(&c),
                    ),
            ))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .label_font(text(15))
        .margin(10)
        .draw()?;
    Ok(())
}

/// Line style and marker of a storage choice in the lower panels.
fn storage_style(storage: Storage) -> (&'static str, u32) {
    match storage {
        Storage::F32 => ("solid", 3),
        Storage::Compact => ("dashed", 2),
        Storage::Compact8 => ("dotted", 2),
    }
}

fn storage_marker<DB: DrawingBackend, P: Clone + 'static>(
    storage: Storage,
    p: P,
    c: RGBColor,
) -> DynElement<'static, DB, P> {
    match storage {
        Storage::F32 => Circle::new(p, 6, c.filled()).into_dyn(),
        Storage::Compact => TriangleMarker::new(p, 8, c.stroke_width(2)).into_dyn(),
        Storage::Compact8 => Cross::new(p, 7, c.stroke_width(2)).into_dyn(),
    }
}

/// Mean error against time for every storage choice: fixed steps as lines, the exact DDA as a
/// lone marker, with the payload bytes per ray in the legend.
fn storage_panel(area: &Area, m: &MarchMeasurement, set: &'static str, title: &str) -> Result<()> {
    let rows: Vec<&Row> = m.rows.iter().filter(|r| r.set == set).collect();
    let ((x0, x1), (y0, y1)) = ranges(&rows, false);
    let at = |v: f64| v.max(y0);
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(22))
        .margin(18)
        .x_label_area_size(56)
        .y_label_area_size(90)
        .build_cartesian_2d(
            (x0..x1).log_scale().with_key_points(ticks125(x0, x1)),
            (y0..y1).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("time per ray (ns, log scale; one thread, packet marcher, median of passes)")
        .y_desc("mean |T − T_ref(f32 grid)|")
        .x_label_formatter(&|v| tick125(*v))
        .y_label_formatter(&|v| pow10_label(*v))
        .label_style(text(17))
        .axis_desc_style(text(18))
        .x_max_light_lines(1)
        .light_line_style(RGBColor(240, 240, 240))
        .bold_line_style(RGBColor(210, 210, 210))
        .draw()?;
    let mut storages: Vec<Storage> = rows.iter().map(|r| r.storage).collect();
    storages.dedup();
    for exponential in [false, true] {
        let c = if exponential { EXP } else { NONEXP };
        let name = if exponential { "exp" } else { "non-exp" };
        for &storage in &storages {
            let of: Vec<&&Row> = rows
                .iter()
                .filter(|r| r.exponential == exponential && r.storage == storage)
                .collect();
            let line: Vec<(f64, f64)> = of
                .iter()
                .filter(|r| r.step.is_some())
                .map(|r| (r.ns_per_ray, at(r.mean_err)))
                .collect();
            let exact = of.iter().find(|r| r.step.is_none());
            let bytes = |step: Option<f32>| {
                of.iter().find(|r| r.step == step).map_or(f64::NAN, |r| r.bytes_per_ray)
            };
            let (style, width) = storage_style(storage);
            let label = format!(
                "{name}, {storage} ({style}): {:.0} B/ray exact DDA, {:.0} B/ray h=½",
                bytes(None),
                bytes(Some(0.5))
            );
            let series = match storage {
                Storage::F32 => {
                    chart.draw_series(LineSeries::new(line.clone(), c.stroke_width(width)))?
                }
                Storage::Compact => chart.draw_series(DashedLineSeries::new(
                    line.clone(),
                    10,
                    6,
                    c.stroke_width(width),
                ))?,
                Storage::Compact8 => chart.draw_series(DashedLineSeries::new(
                    line.clone(),
                    3,
                    5,
                    c.stroke_width(width),
                ))?,
            };
            series.label(label).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(-12, 0), (12, 0)], c.stroke_width(width))
                    + storage_marker(storage, (0, 0), c)
            });
            chart.draw_series(line.iter().map(|&p| storage_marker(storage, p, c)))?;
            if let Some(r) = exact {
                let p = (r.ns_per_ray, at(r.mean_err));
                chart.draw_series(std::iter::once(storage_marker(storage, p, c)))?;
                if storage == Storage::F32 {
                    chart.draw_series(std::iter::once(
                        EmptyElement::at(p)
                            + Text::new(
                                "exact DDA",
                                (10, if exponential { 4 } else { -20 }),
                                text(15).color(&c),
                            ),
                    ))?;
                }
            }
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .label_font(text(15))
        .margin(10)
        .draw()?;
    Ok(())
}

/// Renders the chart to PNG bytes.
pub fn render_png(m: &MarchMeasurement) -> Result<Vec<u8>> {
    font::register()?;
    let mut pixels = vec![255u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let (title, rest) = root.split_vertically(70);
        let (body, rest) = rest.split_vertically(HEIGHT - 70 - 170 - STORAGE_HEIGHT);
        let (foot, lower) = rest.split_vertically(170);
        title.draw_text(
            &format!(
                "Marching error vs cost on {}: exact DDA and fixed steps h (voxel lengths)",
                m.scene
            ),
            &text(26),
            (20, 12),
        )?;
        title.draw_text(
            &format!(
                "f32 marchers of nonexp-simd; {} passes timed, variants interleaved; measured in {:.1} s",
                m.passes, m.elapsed
            ),
            &text(16).color(&RGBColor(60, 60, 60)),
            (20, 46),
        )?;
        let panels = body.split_evenly((1, 2));
        let cam_title = format!("camera rays ({}x{}, default camera)", m.camera.0, m.camera.1);
        let rnd_title = format!("{} random segments in [-0.3, 1.3]^3", m.random);
        if let [a, b] = panels.as_slice() {
            panel(a, m, "camera", &format!("{cam_title}, f32 storage"))?;
            panel(b, m, "random", &format!("{rnd_title}, f32 storage"))?;
        }
        if let [a, b] = lower.split_evenly((1, 2)).as_slice() {
            storage_panel(a, m, "camera", &format!("{cam_title}: each storage choice"))?;
            storage_panel(b, m, "random", &format!("{rnd_title}: each storage choice"))?;
        }
        let grey = RGBColor(50, 50, 50);
        let check =
            |set: &str, e: bool| m.checks.iter().find(|c| c.set == set && c.exponential == e);
        let fmt = |c: Option<&RefCheck>, f: fn(&RefCheck) -> (f64, f64)| {
            c.map_or("-".to_string(), |c| {
                let (a, b) = f(c);
                format!("mean {a:.1e}, max {b:.1e}")
            })
        };
        let lines = [
            "Fixed step (lines; circles mean, triangles max): samples the TRILINEAR field at step midpoints. Reference: the same midpoint estimator in f64 at h = 1/64 voxel.".to_string(),
            format!(
                "   Convergence of that reference (f64 at 1/32 vs 1/64, non-exp / exp): camera {} / {}; random {} / {}.",
                fmt(check("camera", false), |c| c.check),
                fmt(check("camera", true), |c| c.check),
                fmt(check("random", false), |c| c.check),
                fmt(check("random", true), |c| c.check)
            ),
            "Exact DDA (squares; filled mean, hollow max): integrates the NEAREST-NEIGHBOUR field exactly. Reference: f64 brute force of that field (sorted plane crossings, f64 telescoping step): f32 rounding only.".to_string(),
            format!(
                "   Nearest and trilinear are different fields (not an error of either marcher): |T_nearest − T_trilinear| non-exp camera {}, random {}.",
                fmt(check("camera", false), |c| c.fields),
                fmt(check("random", false), |c| c.fields)
            ),
            "Errors of exactly 0 are drawn on the bottom axis. Time: ns per ray, 8-lane packets on one thread (transmittance_many, one thread), median of the passes.".to_string(),
            "Below: the grid converted to each storage choice, marched against the references of the f32 grid (the error includes the quantisation); lines fixed steps, lone markers the exact DDA.".to_string(),
        ];
        for (i, l) in lines.iter().enumerate() {
            foot.draw_text(l, &text(16).color(&grey), (24, 8 + 26 * i as i32))?;
        }
        root.present()?;
    }
    super::rgb_png(WIDTH, HEIGHT, &pixels)
}

/// Writes the chart and its CSV; returns the two paths.
pub fn write(m: &MarchMeasurement, png_path: &Path) -> Result<(PathBuf, PathBuf)> {
    let bytes = render_png(m)?;
    let csv_path = png_path.with_extension("csv");
    atomic::write(png_path, &bytes)?;
    atomic::write(&csv_path, csv(m).as_bytes())?;
    Ok((png_path.to_path_buf(), csv_path))
}

pub fn run(args: &MarchArgs) -> Result<()> {
    check_png_path(&args.output)?;
    if let Some(grid) = &args.grid {
        let csv = args.output.with_extension("csv");
        crate::atomic::check_paths(
            &[("--grid", grid.as_path())],
            &[("-o", args.output.as_path()), ("-o (its CSV)", csv.as_path())],
        )?;
    }
    let camera = crate::image::parse_res(&args.camera).map_err(|_| {
        crate::error::UsageError(format!(
            "error: --camera {:?}: expected WIDTHxHEIGHT, e.g. 160x100",
            args.camera
        ))
    })?;
    if let Some(dir) = args.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating directory {}", dir.display()))?;
    }
    let (scene, grid) = match &args.grid {
        Some(path) => (path.display().to_string(), crate::grid_input::load(path, "--grid")?),
        None => (
            format!("shell({}) (sigma_t = 20, gamma over the surface)", args.grid_res),
            shell(args.grid_res),
        ),
    };
    let work = Workload { scene, grid, camera, random: args.random as usize, seed: args.seed };
    let m = measure(&work, &args.storage, args.passes)?;
    say!(
        "{:<7} {:<9} {:<7} {:<10} {:>10} {:>12} {:>12} {:>8}",
        "set",
        "storage",
        "model",
        "method",
        "ns/ray",
        "mean err",
        "max err",
        "B/ray"
    );
    for r in &m.rows {
        let method = r.step.map_or("exact DDA".to_string(), |h| format!("step {h}"));
        say!(
            "{:<7} {:<9} {:<7} {:<10} {:>10.1} {:>12.3e} {:>12.3e} {:>8.1}",
            r.set,
            r.storage.name(),
            r.model(),
            method,
            r.ns_per_ray,
            r.mean_err,
            r.max_err,
            r.bytes_per_ray
        );
    }
    let (png, csv) = write(&m, &args.output)?;
    say!("measured in {:.1} s", m.elapsed);
    say!("wrote {}", png.display());
    say!("wrote {}", csv.display());
    Ok(())
}
