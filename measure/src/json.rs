//! Measurements as JSON, for `nonexp bench --json` and the tools that read it: one shape for
//! every comparison, with the CPU features the figures were measured with.

use serde_json::{json, Map, Value};

use crate::cpu::Features;
use crate::fitted::{self, Fitted};
use crate::headline::{Comparison, Timed};
use nonexp_grid::SparseGrid;
use nonexp_prefilter::fit::snap::pure_share;
use nonexp_prefilter::fit::{FitOptions, FitReport};
use nonexp_prefilter::voxel_class::VoxelClass;
use std::fmt::Write as _;

/// The JSON of one variant over `items` items (`per` names them) with `steps` voxel steps per pass.
pub fn timed_json(t: &Timed, items: usize, steps: Option<u64>, per: &str) -> Map<String, Value> {
    let mut o = Map::new();
    o.insert("median_pass_s".into(), json!(t.median));
    o.insert("best_pass_s".into(), json!(t.best));
    o.insert(format!("{per}_per_s"), json!(items as f64 / t.median));
    if let Some(s) = steps {
        o.insert("voxel_steps_per_s".into(), json!(s as f64 / t.median));
    }
    o.insert("times_s".into(), json!(t.times));
    o
}

/// The CPU features of `f`, by name.
pub fn features_json(f: &Features) -> Value {
    Value::Object(f.list().iter().map(|(k, v)| ((*k).to_string(), json!(v))).collect())
}

/// The machine's architecture, and the CPU features it has and the build uses.
pub fn cpu_json() -> Value {
    json!({
        "arch": std::env::consts::ARCH,
        "detected": Features::detected().map_or(json!({}), |f| features_json(&f)),
        "compiled": features_json(&Features::compiled()),
    })
}

/// [`cpu_json`] as one line of text.
pub fn cpu_line() -> String {
    let list = |f: Option<Features>| {
        f.map_or(String::new(), |f| {
            f.list()
                .iter()
                .map(|(k, v)| format!("{k}={}", if *v { "yes" } else { "no" }))
                .collect::<Vec<_>>()
                .join(" ")
        })
    };
    format!(
        "detected {}; compiled in {}",
        list(Features::detected()),
        list(Some(Features::compiled()))
    )
}

/// One side-by-side comparison: its work per pass and each variant's times.
pub fn comparison_json(c: &Comparison, passes: u32) -> Value {
    let per = if c.counts.is_some() { "segments" } else { "evals" };
    let steps = c.counts.map(|k| k.voxel_steps);
    let variants: Map<String, Value> = c
        .variants
        .iter()
        .map(|t| (t.name.to_string(), Value::Object(timed_json(t, c.items, steps, per))))
        .collect();
    match c.counts {
        Some(k) => json!({
            "description": c.description,
            "segments": c.items,
            "voxel_steps_per_pass": k.voxel_steps,
            "brick_steps_per_pass": k.brick_steps,
            "occupied_voxels_read_per_pass": k.occupied_voxels,
            "payload_bytes_per_pass": k.payload_bytes,
            "variants": Value::Object(variants),
        }),
        None => json!({
            "description": c.description,
            "inputs": c.items,
            "passes": passes,
            "variants": Value::Object(variants),
        }),
    }
}

/// The fitted grid a benchmark measures on, and how it was made.
pub fn fitted_json(f: &Fitted) -> Value {
    json!({
        "scene": fitted::SCENE,
        "resolution": f.resolution,
        "epochs": f.epochs,
        "occupied_voxels": f.grid.occupied_voxels(),
        "sggx": f.grid.sggx().is_some(),
        "gamma_quartiles": f.gamma_quartiles,
        "heldout_l1": f.heldout_l1,
        "build_s": f.build_s,
    })
}

/// What a fit's summary says of the run beyond its options and report.
pub struct FitRun<'a> {
    /// The model's name (`exp`, `nonexp`, `nonexp-split`).
    pub model: &'a str,
    /// Whether the fit marched isotropic extinction (no SGGX channels, or told to).
    pub isotropic: bool,
    /// Whether the appearance step ran after the fit.
    pub appearance: bool,
}

/// The summary of a fit (`nonexp fit --summary`): its settings, losses, timings and the
/// transmittance modes it ended with.
pub fn fit_summary(
    run: &FitRun<'_>,
    options: &FitOptions,
    grid: &SparseGrid,
    report: &FitReport,
) -> Value {
    serde_json::json!({
        "model": run.model,
        "epochs": options.epochs,
        "iterations": report.records.len(),
        "train_l1": report.train_l1,
        "heldout_l1": report.heldout_l1,
        "initial_heldout_l1": report.initial_heldout_l1,
        "wall_s": report.wall_s,
        "occupied_voxels": grid.occupied_voxels(),
        "resolution": grid.resolution(),
        "segments_per_epoch": report.segments_per_epoch,
        "batch": options.batch,
        "lr_depth": options.lr_depth,
        "lr_gamma": options.lr_gamma,
        "lr_final": options.lr_final,
        "jitter_rays": options.jitter_rays,
        "heldout_segments": options.heldout_segments,
        "heldout_rays": options.heldout_rays,
        "seed": options.seed,
        "extinction": if run.isotropic { "isotropic" } else { "sggx" },
        "march": options.march.map_or(serde_json::Value::from("exact"), |h| serde_json::Value::from(f64::from(h))),
        "threads": rayon::current_num_threads(),
        "reference_share": report.reference_share,
        "fallback_share": report.fallback_share,
        "gamma_quartiles": report.gamma_quartiles(),
        "snap_modes": options.snap_modes,
        "heldout_l1_before_snap": report.heldout_l1_before_snap,
        "snapped_voxels": report.snapped_voxels,
        "snapped_share": report.snapped_voxels as f64 / report.params.gamma.len().max(1) as f64,
        "pure_mode_share": pure_share(&report.params.gamma),
        "heldout_by_class": by_class_json(report),
        "appearance": run.appearance,
        "appearance_s": report.appearance_s,
    })
}

/// The held-out loss by voxel class, keyed by class name; null without normal statistics.
fn by_class_json(report: &FitReport) -> serde_json::Value {
    let Some(by_class) = report.heldout_by_class else {
        return serde_json::Value::Null;
    };
    let voxels = by_class.iter().map(|c| c.voxels).sum::<usize>().max(1) as f64;
    let finite =
        |x: f64| if x.is_finite() { serde_json::Value::from(x) } else { serde_json::Value::Null };
    let map = VoxelClass::ALL
        .iter()
        .zip(by_class)
        .map(|(class, c)| {
            let value = serde_json::json!({
                "voxels": c.voxels,
                "voxel_share": c.voxels as f64 / voxels,
                "segments": c.segments,
                "initial_heldout_l1": finite(c.initial_l1),
                "heldout_l1": finite(c.l1),
            });
            (class.name().to_string(), value)
        })
        .collect::<serde_json::Map<_, _>>();
    serde_json::Value::Object(map)
}

/// The loss log of a fit as CSV (`nonexp fit --log`).
pub fn fit_log_csv(report: &FitReport) -> String {
    let mut s = String::from("iteration,epoch,batch_l1\n");
    for r in &report.records {
        let _ = writeln!(s, "{},{},{}", r.iteration, r.epoch, r.batch_l1);
    }
    s
}
