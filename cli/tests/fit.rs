//! End-to-end tests of `nonexp fit` on a small voxelized scene: the fit lowers the held-out
//! loss, the outputs keep the input's voxels, placement and albedo, the summary and log hold
//! what they promise, the result does not depend on the thread count, and bad input is refused
//! with exit status 2 and nothing overwritten.

mod common;
use common::*;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{anyhow, ensure, Context, Result};
use nonexp_grid::format::load;
use nonexp_grid::{ChannelData, ChannelKind, SparseGrid};

/// `nonexp scene checkerboards` voxelized at 12^3: (mesh, grid).
fn small_case(dir: &Path) -> Result<(PathBuf, PathBuf)> {
    let mesh = dir.join("boards.obj");
    let grid = dir.join("boards.nxg");
    let o = run(&["scene", "checkerboards", "-o", s(&mesh)]);
    ensure!(o.status.success(), "scene: {}", stderr(&o));
    let o = run(&["voxelize", s(&mesh), "--res", "12", "-o", s(&grid)]);
    ensure!(o.status.success(), "voxelize: {}", stderr(&o));
    Ok((mesh, grid))
}

fn fit_args<'a>(grid: &'a Path, mesh: &'a Path, model: &'a str, out: &'a Path) -> Vec<&'a str> {
    vec![
        "fit",
        s(grid),
        s(mesh),
        "--model",
        model,
        "-o",
        s(out),
        "--epochs",
        "24",
        "--heldout",
        "1500",
        "--heldout-rays",
        "16",
    ]
}

fn json(path: &Path) -> Result<serde_json::Value> {
    Ok(serde_json::from_str(&fs::read_to_string(path)?)?)
}

fn number(v: &serde_json::Value, key: &str) -> Result<f64> {
    v.get(key)
        .and_then(serde_json::Value::as_f64)
        .ok_or_else(|| anyhow!("summary has no number {key}: {v}"))
}

fn values(grid: &SparseGrid, c: &ChannelData) -> Vec<f32> {
    (0..grid.occupied_voxels()).map(|slot| c.at(slot)).collect()
}

#[test]
fn fitting_lowers_the_loss_and_keeps_the_grid_structure() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mesh, grid_path) = small_case(dir.path())?;
    let input = load(&grid_path)?;
    for model in ["nonexp", "exp"] {
        let out = dir.path().join(format!("{model}.nxg"));
        let log = dir.path().join(format!("{model}.csv"));
        let summary = dir.path().join(format!("{model}.json"));
        let mut args = fit_args(&grid_path, &mesh, model, &out);
        args.extend(["--log", s(&log), "--summary", s(&summary)]);
        let o = run(&args);
        ensure!(o.status.success(), "{model}: {}", stderr(&o));
        ensure!(stdout(&o).contains("held-out"), "{}", stdout(&o));

        let v = json(&summary)?;
        ensure!(v.get("model").and_then(serde_json::Value::as_str) == Some(model), "{v}");
        ensure!(number(&v, "epochs")? == 24.0, "{v}");
        let (train, heldout, before) =
            (number(&v, "train_l1")?, number(&v, "heldout_l1")?, number(&v, "initial_heldout_l1")?);
        ensure!(number(&v, "wall_s")? > 0.0, "{v}");
        ensure!((0.0..=1.0).contains(&train) && (0.0..=1.0).contains(&heldout), "{v}");
        let q: Vec<f64> = v
            .get("gamma_quartiles")
            .and_then(serde_json::Value::as_array)
            .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
            .unwrap_or_default();
        ensure!(
            q.len() == 5
                && q.windows(2).all(|w| w[0] <= w[1])
                && q.iter().all(|g| (0.0..=1.0).contains(g)),
            "{v}"
        );
        ensure!(model == "nonexp" || q == [1.0; 5], "exp must hold gamma at 1: {q:?}");
        // The initial sigma_t is a per-voxel estimate only; fitting must improve on it clearly.
        ensure!(heldout < 0.8 * before, "{model}: held-out {heldout} vs {before} before fitting");

        // The split by voxel class covers every voxel and every held-out segment once.
        let classes = v.get("heldout_by_class").and_then(serde_json::Value::as_object);
        let classes = classes.ok_or_else(|| anyhow!("no heldout_by_class: {v}"))?;
        let names: Vec<&str> = classes.keys().map(String::as_str).collect();
        ensure!(names.len() == 4, "{names:?}");
        for name in ["one_normal", "mixed_normals", "aggregate", "grazed"] {
            ensure!(classes.contains_key(name), "no class {name}: {names:?}");
        }
        let total = |key: &str| -> Result<f64> {
            classes.values().map(|c| number(c, key)).sum::<Result<f64>>()
        };
        ensure!(total("voxels")? == input.occupied_voxels() as f64, "{v}");
        ensure!(total("segments")? == number(&v, "heldout_segments")?, "{v}");
        ensure!((total("voxel_share")? - 1.0).abs() < 1e-12, "{v}");
        let one = &classes["one_normal"];
        ensure!(number(one, "heldout_l1")? < number(one, "initial_heldout_l1")?, "{v}");
        ensure!(stdout(&o).contains("held-out L1, one_normal"), "{}", stdout(&o));

        // One log row per Adam step: epochs x ceil(voxels / batch), loss before each step.
        let text = fs::read_to_string(&log)?;
        let mut lines = text.lines();
        ensure!(lines.next() == Some("iteration,epoch,batch_l1"), "{text}");
        let rows: Vec<&str> = lines.collect();
        let steps = 24 * (input.occupied_voxels() as usize).div_ceil(16_000);
        ensure!(
            rows.len() == steps && number(&v, "iterations")? == steps as f64,
            "{} rows, {steps} steps",
            rows.len()
        );
        for (i, row) in rows.iter().enumerate() {
            let f: Vec<&str> = row.split(',').collect();
            ensure!(f.len() == 3 && f[0] == i.to_string(), "row {row}");
            let l: f64 = f[2].parse().context("batch_l1")?;
            ensure!((0.0..=1.0).contains(&l), "row {row}");
        }

        let fitted = load(&out)?;
        ensure!(fitted.resolution() == input.resolution() && fitted.origin() == input.origin());
        ensure!(fitted.voxel_size() == input.voxel_size());
        ensure!(fitted.occupied_voxels() == input.occupied_voxels(), "voxels changed");
        ensure!(
            fitted.occupied_coordinates() == input.occupied_coordinates(),
            "voxel order changed"
        );
        let sigma = values(&fitted, fitted.sigma_t());
        ensure!(sigma.iter().all(|s| s.is_finite() && *s > 0.0));
        ensure!(sigma != values(&input, input.sigma_t()), "sigma_t did not move");
        match (model, fitted.gamma()) {
            ("exp", ChannelData::Constant(g)) => ensure!(*g == 1.0, "exp gamma {g}"),
            ("exp", _) => return Err(anyhow!("exp fit stored gamma per voxel")),
            (_, c) => {
                let g = values(&fitted, c);
                ensure!(g.iter().all(|g| (0.0..=1.0).contains(g)), "gamma out of [0, 1]");
                ensure!(g.iter().any(|&g| g < 0.99), "nonexp fit left gamma at 1");
            }
        }
        // The SGGX matrices go through unchanged; the appearance step (on by default) refits
        // the albedo, within [0, 1].
        ensure!(
            fitted.extra_channels().len() == input.extra_channels().len()
                && !input.extra_channels().is_empty()
        );
        let is_albedo = |k: &ChannelKind| {
            matches!(k, ChannelKind::AlbedoR | ChannelKind::AlbedoG | ChannelKind::AlbedoB)
        };
        let mut albedo_moved = false;
        for ((ka, a), (kb, b)) in fitted.extra_channels().iter().zip(input.extra_channels()) {
            ensure!(ka == kb, "{ka:?} vs {kb:?}");
            if is_albedo(ka) {
                let v = values(&fitted, a);
                ensure!(v.iter().all(|x| (0.0..=1.0).contains(x)), "{ka:?} out of [0, 1]");
                albedo_moved |= v != values(&input, b);
            } else {
                ensure!(values(&fitted, a) == values(&input, b), "{ka:?} changed");
            }
        }
        ensure!(albedo_moved, "{model}: the appearance step left the albedo as it was");
        ensure!(v.get("appearance") == Some(&serde_json::Value::Bool(true)), "{v}");
        ensure!(number(&v, "appearance_s")? > 0.0, "{v}");
        ensure!(stdout(&o).contains("albedo refitted"), "{}", stdout(&o));

        // Without it, the albedo goes through unchanged.
        let kept = dir.path().join(format!("{model}-kept.nxg"));
        let mut args = fit_args(&grid_path, &mesh, model, &kept);
        args.extend(["--appearance", "none"]);
        let o = run(&args);
        ensure!(o.status.success(), "{model}: {}", stderr(&o));
        let kept = load(&kept)?;
        for ((ka, a), (_, b)) in kept.extra_channels().iter().zip(input.extra_channels()) {
            ensure!(values(&kept, a) == values(&input, b), "--appearance none: {ka:?} changed");
        }
    }
    Ok(())
}

/// `--snap-modes EPS`: 0 writes the very grid an unsnapped fit writes, 0.5 leaves only pure
/// modes in the file; the loss before snapping is the unsnapped fit's, the loss after it is
/// the one reported as heldout_l1.
#[test]
fn snapping_modes_reports_both_losses_and_writes_pure_modes() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mesh, grid_path) = small_case(dir.path())?;
    let fit = |eps: Option<&str>, name: &str| -> Result<(PathBuf, serde_json::Value, String)> {
        let out = dir.path().join(format!("{name}.nxg"));
        let summary = dir.path().join(format!("{name}.json"));
        let mut args = fit_args(&grid_path, &mesh, "nonexp", &out);
        args.extend(["--summary", s(&summary)]);
        if let Some(eps) = eps {
            args.extend(["--snap-modes", eps]);
        }
        let o = run(&args);
        ensure!(o.status.success(), "{name}: {}", stderr(&o));
        Ok((out, json(&summary)?, stdout(&o)))
    };
    let (plain, plain_v, _) = fit(None, "plain")?;
    let plain_l1 = number(&plain_v, "heldout_l1")?;
    ensure!(number(&plain_v, "heldout_l1_before_snap")? == plain_l1, "{plain_v}");
    ensure!(number(&plain_v, "snapped_voxels")? == 0.0, "{plain_v}");
    let plain_grid = load(&plain)?;
    let plain_gamma = values(&plain_grid, plain_grid.gamma());
    let mixed = plain_gamma.iter().filter(|&&g| g > 0.0 && g < 1.0).count();
    ensure!(mixed > 0, "the unsnapped fit has no mode strictly between 0 and 1");

    let (zero, zero_v, zero_out) = fit(Some("0"), "zero")?;
    ensure!(fs::read(&zero)? == fs::read(&plain)?, "--snap-modes 0 changed the grid");
    ensure!(number(&zero_v, "snapped_voxels")? == 0.0, "{zero_v}");
    ensure!(number(&zero_v, "heldout_l1")? == plain_l1, "{zero_v}");
    ensure!(number(&zero_v, "heldout_l1_before_snap")? == plain_l1, "{zero_v}");
    ensure!(number(&zero_v, "snap_modes")? == 0.0, "{zero_v}");
    ensure!(zero_out.contains("before snapping"), "{zero_out}");

    let (half, half_v, half_out) = fit(Some("0.5"), "half")?;
    let g = values(&load(&half)?, load(&half)?.gamma());
    ensure!(g.iter().all(|&g| g == 0.0 || g == 1.0), "a mode is not pure after --snap-modes 0.5");
    ensure!(g.len() == plain_gamma.len());
    // Every pure mode of the unsnapped grid stays where it was.
    for (a, b) in plain_gamma.iter().zip(&g) {
        ensure!(!(*a == 0.0 || *a == 1.0) || a == b, "pure mode {a} became {b}");
    }
    let snapped = number(&half_v, "snapped_voxels")?;
    ensure!(snapped >= mixed as f64 && snapped <= g.len() as f64, "{snapped} vs {mixed} mixed");
    ensure!(number(&half_v, "pure_mode_share")? == 1.0, "{half_v}");
    ensure!(
        (number(&half_v, "snapped_share")? - snapped / g.len() as f64).abs() < 1e-12,
        "{half_v}"
    );
    ensure!(number(&half_v, "heldout_l1_before_snap")? == plain_l1, "{half_v}");
    let after = number(&half_v, "heldout_l1")?;
    ensure!(after != plain_l1 && (0.0..=1.0).contains(&after), "{half_v}");
    ensure!(half_out.contains(&format!("{after:.5} after")), "{half_out}");
    Ok(())
}

/// `--march STEP` fits through the fixed-step trilinear estimator: the fit lowers the held-out
/// loss clearly, the summary names the estimator, the results differ from the exact DDA's,
/// and a step that is not positive is refused.
#[test]
fn fixed_step_fits_lower_the_loss_and_say_so() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mesh, grid) = small_case(dir.path())?;
    let mut results = Vec::new();
    for march in [None, Some("0.5")] {
        for model in ["nonexp", "exp"] {
            let out = dir.path().join(format!("{model}{}.nxg", march.unwrap_or("x")));
            let summary = dir.path().join(format!("{model}{}.json", march.unwrap_or("x")));
            let mut args = fit_args(&grid, &mesh, model, &out);
            args.extend(["--summary", s(&summary)]);
            if let Some(h) = march {
                args.extend(["--march", h]);
            }
            let o = run(&args);
            ensure!(o.status.success(), "{model} {march:?}: {}", stderr(&o));
            let v = json(&summary)?;
            let (heldout, before) = (number(&v, "heldout_l1")?, number(&v, "initial_heldout_l1")?);
            ensure!(
                heldout < 0.8 * before,
                "{model} {march:?}: held-out {heldout} vs {before} before fitting"
            );
            match march {
                Some(_) => ensure!(number(&v, "march")? == 0.5, "{v}"),
                None => ensure!(
                    v.get("march").and_then(serde_json::Value::as_str) == Some("exact"),
                    "{v}"
                ),
            }
            results.push((before, fs::read(&out)?));
        }
    }
    // Different estimators: different starting losses and different fitted grids.
    ensure!(
        results[0].0 != results[2].0 && results[0].1 != results[2].1,
        "--march changed nothing"
    );
    let bad_out = dir.path().join("bad.nxg");
    let mut bad = fit_args(&grid, &mesh, "exp", &bad_out);
    bad.extend(["--march", "0"]);
    let o = run(&bad);
    ensure!(o.status.code() == Some(2) && stderr(&o).contains("--march"), "{}", stderr(&o));
    Ok(())
}

/// The voxelized grid carries SGGX matrices; a fit uses and keeps them, `--isotropic` ignores
/// them and hands none on, and the two fits differ.
#[test]
fn sggx_matrices_are_used_unless_isotropic() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mesh, grid) = small_case(dir.path())?;
    ensure!(load(&grid)?.sggx().is_some(), "voxelize wrote no SGGX channels");
    let mut fitted = Vec::new();
    for (flag, extinction) in [(None, "sggx"), (Some("--isotropic"), "isotropic")] {
        let out = dir.path().join(format!("{extinction}.nxg"));
        let summary = dir.path().join(format!("{extinction}.json"));
        let mut args = fit_args(&grid, &mesh, "nonexp", &out);
        args.extend(["--summary", s(&summary)]);
        args.extend(flag);
        let o = run(&args);
        ensure!(o.status.success(), "{extinction}: {}", stderr(&o));
        let v = json(&summary)?;
        ensure!(v.get("extinction").and_then(serde_json::Value::as_str) == Some(extinction), "{v}");
        // Classes come from the grid's normal statistics, used for extinction or not.
        ensure!(v.get("heldout_by_class").is_some_and(serde_json::Value::is_object), "{v}");
        let g = load(&out)?;
        ensure!(
            g.sggx().is_some() == (extinction == "sggx"),
            "{extinction}: SGGX channels {:?}",
            g.sggx().is_some()
        );
        fitted.push(values(&g, g.sigma_t()));
    }
    ensure!(fitted[0] != fitted[1], "--isotropic changed nothing");
    Ok(())
}

#[test]
fn the_result_does_not_depend_on_the_thread_count() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mesh, grid) = small_case(dir.path())?;
    let mut files = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}.nxg"));
        let mut args = fit_args(&grid, &mesh, "nonexp", &out);
        args[8] = "6"; // --epochs
        let o = Command::new(BIN).args(&args).env("RAYON_NUM_THREADS", threads).output()?;
        ensure!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        files.push(fs::read(&out)?);
    }
    ensure!(files[0] == files[1], "1 and 2 threads gave different grids");
    Ok(())
}

#[test]
fn a_mesh_the_grid_was_not_voxelized_from_is_refused_or_warned_about() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mesh, grid) = small_case(dir.path())?;
    let loaded = nonexp_grid::format::load(&grid)?;
    let (o, edge) = (loaded.origin(), loaded.voxel_size() * loaded.resolution() as f32);
    let at = |u: f32, v: f32, w: f32| [o[0] + u * edge, o[1] + v * edge, o[2] + w * edge];
    let vertex = |p: [f32; 3]| format!("v {} {} {}\n", p[0], p[1], p[2]);
    let out = dir.path().join("out.nxg");
    // Inside the grid's box, but one small triangle: almost none of the grid's voxels touch it.
    let other = dir.path().join("other.obj");
    let small = [at(0.45, 0.45, 0.5), at(0.55, 0.45, 0.5), at(0.5, 0.55, 0.5)];
    fs::write(&other, format!("{}f 1 2 3\n", small.map(vertex).concat()))?;
    let o = run(&fit_args(&grid, &other, "exp", &out));
    ensure!(o.status.code() == Some(2), "status {:?}: {}", o.status.code(), stderr(&o));
    let err = stderr(&o);
    ensure!(err.starts_with("error: ") && err.contains("does not match the mesh"), "{err}");
    ensure!(
        err.contains("of the grid's") && err.contains("occupied voxels touch the mesh"),
        "{err}"
    );
    ensure!(!out.exists());
    // The grid's own mesh plus a large triangle across the box: every grid voxel is on the
    // mesh, but many of the mesh's voxels are empty in the grid: fitted, with a warning.
    let text = fs::read_to_string(&mesh)?;
    let vertices = text.lines().filter(|l| l.starts_with("v ")).count();
    let large = [at(0.1, 0.1, 0.1), at(0.9, 0.1, 0.9), at(0.1, 0.9, 0.9)];
    let extra = format!(
        "{}f {} {} {}\n",
        large.map(vertex).concat(),
        vertices + 1,
        vertices + 2,
        vertices + 3
    );
    let more = dir.path().join("more.obj");
    fs::write(&more, format!("{text}\n{extra}"))?;
    let o = run(&fit_args(&grid, &more, "exp", &out));
    ensure!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    ensure!(err.contains("warning: ") && err.contains("matches the mesh"), "{err}");
    ensure!(err.contains("100.0% of the grid's"), "{err}");
    // The grid's own mesh: no warning.
    let o = run(&fit_args(&grid, &mesh, "exp", &out));
    ensure!(o.status.success(), "{}", stderr(&o));
    ensure!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    Ok(())
}

#[test]
fn bad_input_is_refused_and_nothing_is_overwritten() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let (mesh, grid) = small_case(dir.path())?;
    let grid_bytes = fs::read(&grid)?;
    let out = dir.path().join("out.nxg");
    let expect_usage = |args: Vec<&str>, needle: &str| -> Result<()> {
        let o = run(&args);
        ensure!(
            o.status.code() == Some(2),
            "{args:?}: status {:?}, {}",
            o.status.code(),
            stderr(&o)
        );
        ensure!(stderr(&o).contains(needle), "{args:?}: {:?} not in {}", needle, stderr(&o));
        Ok(())
    };
    expect_usage(fit_args(&grid, &dir.path().join("none.obj"), "nonexp", &out), "no such file")?;
    expect_usage(fit_args(&grid, &mesh, "nonexp", &grid), "refusing to overwrite")?;
    expect_usage(fit_args(&grid, &mesh, "nonexp", &mesh), "refusing to overwrite")?;
    expect_usage(fit_args(&grid, &mesh, "linear", &out), "linear")?;
    let mut zero_rays = fit_args(&grid, &mesh, "exp", &out);
    zero_rays.extend(["--jitter-rays", "0"]);
    expect_usage(zero_rays, "--jitter-rays")?;
    let mut same = fit_args(&grid, &mesh, "exp", &out);
    same.extend(["--log", s(&out)]);
    expect_usage(same, "name the same file")?;
    for eps in ["0.6", "-0.1", "nan"] {
        let mut bad = fit_args(&grid, &mesh, "nonexp", &out);
        bad.extend(["--snap-modes", eps]);
        expect_usage(bad, "--snap-modes")?;
    }
    let mut exp_snap = fit_args(&grid, &mesh, "exp", &out);
    exp_snap.extend(["--snap-modes", "0.1"]);
    expect_usage(exp_snap, "--snap-modes")?;
    // A mesh the grid was not voxelized from (moved far away) is caught before any work.
    let far = dir.path().join("far.obj");
    fs::write(&far, "v 10 10 10\nv 11 10 10\nv 11 11 10\nf 1 2 3\n")?;
    expect_usage(fit_args(&grid, &far, "exp", &out), "does not cover")?;
    // Not a grid file.
    expect_usage(fit_args(&mesh, &mesh, "exp", &out), "GRID")?;
    ensure!(fs::read(&grid)? == grid_bytes, "the input grid changed");
    ensure!(!out.exists(), "an output was written by a refused run");
    Ok(())
}

/// `chart convergence`'s table carries the held-out loss by voxel class: four columns per
/// class after the fixed ones, the voxel shares summing to one, a plane's voxels all one-normal
/// or grazed, a building's mostly edges at this coarse resolution.
#[test]
fn the_convergence_table_splits_the_loss_by_voxel_class() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let png = dir.path().join("c.png");
    let o = run(&[
        "chart",
        "convergence",
        "--scenes",
        "plane,city-building",
        "--res",
        "12",
        "--table-res",
        "12",
        "--epochs",
        "3",
        "-o",
        s(&png),
    ]);
    ensure!(o.status.success(), "{}", stderr(&o));
    let text = fs::read_to_string(dir.path().join("c_table.csv"))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    ensure!(header.len() == 12 + 16 + 7 + 8, "{header:?}");
    ensure!(header[11] == "voxelize_s" && header[12] == "one_normal_voxel_share", "{header:?}");
    ensure!(header[27] == "grazed_nonexp_lower_percent", "{header:?}");
    ensure!(header[28] == "split_heldout_l1" && header[34] == "split_file_ratio", "{header:?}");
    ensure!(header[42] == "grazed_split_lower_percent", "{header:?}");
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    ensure!(rows.len() == 2 && rows.iter().all(|r| r.len() == header.len()), "{text}");
    let at = |row: &[&str], name: &str| -> Result<f64> {
        let k = header.iter().position(|h| *h == name).context(name.to_string())?;
        row[k].parse::<f64>().with_context(|| format!("{name}: '{}'", row[k]))
    };
    for row in &rows {
        let shares: Result<Vec<f64>> = ["one_normal", "mixed_normals", "aggregate", "grazed"]
            .iter()
            .map(|c| at(row, &format!("{c}_voxel_share")))
            .collect();
        ensure!((shares?.iter().sum::<f64>() - 1.0).abs() < 1e-3, "{row:?}");
    }
    let plane = &rows[0];
    ensure!(plane[0] == "plane", "{plane:?}");
    ensure!(at(plane, "mixed_normals_voxel_share")? == 0.0, "{plane:?}");
    let k = header.iter().position(|h| *h == "mixed_normals_exp_heldout_l1").unwrap_or(0);
    ensure!(plane[k].is_empty(), "a class without segments has empty losses: {plane:?}");
    ensure!(at(&rows[1], "mixed_normals_voxel_share")? > 0.2, "{:?}", rows[1]);
    // The building's edges are split; the plane has none to split.
    ensure!(at(&rows[1], "split_voxels")? > 0.0 && at(plane, "split_voxels")? == 0.0);
    ensure!(at(&rows[1], "split_file_ratio")? > 1.0, "{:?}", rows[1]);
    ensure!(at(&rows[1], "split_heldout_l1")? > 0.0, "{:?}", rows[1]);
    let md = fs::read_to_string(dir.path().join("c_table.md"))?;
    ensure!(
        md.contains("## Held-out L1 by voxel class") && md.contains("| city-building | 12^3 |")
    );
    Ok(())
}

/// `voxelize --split` and `fit --model nonexp-split` end to end: the split grid is version 4,
/// the fit keeps its splits and names its model, and a model that does not match the grid is
/// refused with exit status 2 and a message naming the fix.
#[test]
fn split_grids_fit_with_the_split_model_only() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let mesh = dir.path().join("building.obj");
    let (whole, split) = (dir.path().join("whole.nxg"), dir.path().join("split.nxg"));
    let o = run(&["scene", "city-building", "-o", s(&mesh)]);
    ensure!(o.status.success(), "scene: {}", stderr(&o));
    for (grid, extra) in [(&whole, None), (&split, Some("--split"))] {
        let mut args = vec!["voxelize", s(&mesh), "--res", "12", "-o", s(grid)];
        args.extend(extra);
        let o = run(&args);
        ensure!(o.status.success(), "voxelize: {}", stderr(&o));
    }
    let g = load(&split)?;
    ensure!(!g.splits().is_empty() && g.payload_slots() > g.occupied_voxels());
    // Split voxels came in version 4; voxelized grids also keep their mesh's bounds (5).
    let bytes = fs::read(&split)?;
    ensure!(bytes[8] == 5 && bytes[48] & 1 == 1, "a voxelized split grid is version 5, flag 1");
    ensure!(load(&whole)?.splits().is_empty());
    let out = dir.path().join("fitted.nxg");
    let summary = dir.path().join("fit.json");
    let mut args = fit_args(&split, &mesh, "nonexp-split", &out);
    args.extend(["--summary", s(&summary)]);
    let o = run(&args);
    ensure!(o.status.success(), "fit: {}", stderr(&o));
    let fitted = load(&out)?;
    ensure!(fitted.splits() == g.splits(), "the fitted grid keeps the splits");
    let report = json(&summary)?;
    ensure!(report["model"] == "nonexp-split", "{report}");
    ensure!(number(&report, "heldout_l1")? < number(&report, "initial_heldout_l1")?);
    let refused = dir.path().join("refused.nxg");
    for (grid, model, message) in [
        (&split, "nonexp", "--model nonexp-split"),
        (&split, "exp", "--model nonexp-split"),
        (&whole, "nonexp-split", "voxelize --split"),
    ] {
        let o = run(&fit_args(grid, &mesh, model, &refused));
        ensure!(o.status.code() == Some(2), "{model} on {}: {}", grid.display(), stderr(&o));
        ensure!(stderr(&o).contains(message), "{}", stderr(&o));
        ensure!(!refused.exists());
    }
    let npy = dir.path().join("npy");
    let o = run(&["export", s(&out), "--npy", s(&npy)]);
    ensure!(o.status.success(), "{}", stderr(&o));
    ensure!(stderr(&o).contains("split voxels are exported whole"), "{}", stderr(&o));
    let o = run(&["voxelize", s(&mesh), "--res", "8", "--split", "--isotropic", "-o", s(&refused)]);
    ensure!(o.status.code() == Some(2) && !refused.exists(), "{}", stderr(&o));
    Ok(())
}
