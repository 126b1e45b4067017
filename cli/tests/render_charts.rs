//! End-to-end tests of `nonexp chart render-error` and `nonexp chart access` on tiny
//! configurations: the files and their rows, and what theory says of the numbers (the mesh
//! against itself differs by nothing, every grid differs from the mesh by more than noise,
//! what a voxel read costs in bytes), never timings.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

/// The CSV as rows of `column -> value`.
fn table(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), head.len(), "{l}");
            head.iter().cloned().zip(cells.iter().map(|c| (*c).to_string())).collect()
        })
        .collect()
}

fn num(row: &BTreeMap<String, String>, column: &str) -> f64 {
    row[column].parse().unwrap_or_else(|_| panic!("{column} = {:?} in {row:?}", row[column]))
}

fn assert_png(path: &Path) -> (u32, u32) {
    let bytes = fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    let be = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (be(16), be(20))
}

/// Bytes read per occupied voxel: a whole number of 4-byte channels (up to the CSV's rounding
/// of the two per-sample figures).
fn bytes_per_voxel(row: &BTreeMap<String, String>) -> f64 {
    let per = num(row, "bytes_per_sample") / num(row, "voxels_per_sample");
    let channels = (per / 4.0).round();
    assert!((per - 4.0 * channels).abs() < 0.02, "{per} bytes per voxel: {row:?}");
    4.0 * channels
}

#[test]
fn render_error_quick_writes_chart_tables_and_montage() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("out/re.png");
    let o = run(&["chart", "render-error", "--quick", "-o", s(&png)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (w, h) = assert_png(&png);
    assert!(w > 800 && h > 300, "{w}x{h}");
    // Montage: five columns (mesh, naive, exp, nonexp, nonexp-split) of 256-pixel tiles (16 px
    // magnified 16x).
    let (mw, mh) = assert_png(&dir.path().join("out/montage-plane-8.png"));
    assert_eq!((mw, mh), (16 + 5 * (256 + 16), 16 + 2 * (30 + 256 + 16) + 110));
    let rows = table(&dir.path().join("out/re.csv"));
    let methods: Vec<&str> = rows.iter().map(|r| r["method"].as_str()).collect();
    assert_eq!(methods, ["mesh", "mesh-reseeded", "naive", "exp", "nonexp", "nonexp-split"]);
    let models: Vec<&str> = rows.iter().map(|r| r["transmittance"].as_str()).collect();
    assert_eq!(models, ["mesh", "mesh", "exp", "exp", "nonexp", "nonexp"]);
    for r in &rows {
        assert_eq!((r["scene"].as_str(), r["res"].as_str()), ("plane", "8"), "{r:?}");
        // The protocol: 8x8 pixels for 8^3, the grids at 2 spp and the mesh at 4 times that.
        let spp = if r["transmittance"] == "mesh" { 8.0 } else { 2.0 };
        assert_eq!(num(r, "samples"), 8.0 * 8.0 * spp, "{r:?}");
        assert_eq!(num(r, "non_finite"), 0.0, "{r:?}");
        assert!((num(r, "mse_x100") - 100.0 * num(r, "mse")).abs() < 1e-6, "{r:?}");
        assert!((num(r, "rmse") - num(r, "mse").sqrt()).abs() < 1e-6, "{r:?}");
    }
    let by = |m: &str| rows.iter().find(|r| r["method"] == m).unwrap();
    // The reference against itself, and a mesh reads no voxel data.
    assert_eq!(num(by("mesh"), "mse"), 0.0);
    assert_eq!(num(by("mesh"), "max_abs"), 0.0);
    for m in ["mesh", "mesh-reseeded"] {
        assert_eq!(num(by(m), "bytes_per_sample"), 0.0, "{m}");
        assert_eq!(by(m)["occupied_voxels"], "", "{m}");
    }
    // Another seed is other noise; an 8^3 slab of voxels is not a thin plane.
    let floor = num(by("mesh-reseeded"), "mse");
    assert!(floor > 0.0);
    for m in ["naive", "exp", "nonexp", "nonexp-split"] {
        assert!(num(by(m), "mse") > floor, "{m}: {} vs noise {floor}", num(by(m), "mse"));
        assert!(num(by(m), "occupied_voxels") > 0.0);
    }
    // The fits keep the voxelization's voxels. A voxel of side s = 3.2 / 8 (the plane's
    // largest extent 2 plus margins of 1.5 voxels) holds at most sqrt(2) s^2 of a plane of
    // area 2.25, so at least 10 voxels are occupied.
    let occupied = num(by("naive"), "occupied_voxels");
    assert!((10.0..=512.0).contains(&occupied), "{occupied}");
    for m in ["exp", "nonexp", "nonexp-split"] {
        assert_eq!(num(by(m), "occupied_voxels"), occupied, "{m}");
    }
    // Fits ran 2 epochs and report a held-out loss; the naive grid is not fitted.
    for m in ["exp", "nonexp", "nonexp-split"] {
        assert_eq!(num(by(m), "fit_epochs"), 2.0);
        assert!(num(by(m), "heldout_l1") > 0.0 && num(by(m), "heldout_l1") < 1.0);
    }
    assert_eq!(by("naive")["fit_epochs"], "");
    // The nonexp fit reads its own gamma per voxel, which Beer-Lambert never reads: 4 bytes
    // more per voxel than the exp fit, whose other channels (sigma_t, the SGGX matrices) are
    // the same.
    assert_eq!(bytes_per_voxel(by("nonexp")), bytes_per_voxel(by("exp")) + 4.0);
    // A plane has no mixed-normal voxels: its split grid has no splits and reads what nonexp's
    // does.
    assert_eq!(bytes_per_voxel(by("nonexp-split")), bytes_per_voxel(by("nonexp")));
    assert!(num(by("nonexp"), "time_ratio_nonexp_over_exp") > 0.0);
    assert_eq!(by("exp")["time_ratio_nonexp_over_exp"], "");
    // The noise taken out: the mesh's variance is half its two seeds' MSE, and each grid's
    // bias^2 is its MSE less both variances.
    let mesh_var = num(by("mesh"), "noise_var");
    assert!((mesh_var - floor / 2.0).abs() <= 1e-6 * floor, "{mesh_var} vs {floor}");
    for m in ["naive", "exp", "nonexp", "nonexp-split"] {
        let r = by(m);
        assert!(num(r, "noise_var") > 0.0, "{m}");
        let want = num(r, "mse") - num(r, "noise_var") - mesh_var;
        assert!((num(r, "bias2") - want).abs() <= 1e-6 * num(r, "mse"), "{m}: {r:?}");
        // The plane seen from the default camera: every channel alike, near the mesh's.
        let b = num(r, "brightness_r");
        assert!((0.5..1.5).contains(&b), "{m}: brightness {b}");
        assert_eq!(r["brightness_r"], r["brightness_b"], "{m}: a grey plane");
    }
    for m in ["exp", "nonexp", "nonexp-split"] {
        assert!(num(by(m), "appearance_s") >= 0.0, "{m}: the appearance step ran");
    }
    assert_eq!(by("naive")["appearance_s"], "");
    let md = fs::read_to_string(dir.path().join("out/re.md")).unwrap();
    assert!(md.contains("| plane | 8^3 |"), "{md}");
    assert!(md.contains("SGGX"), "{md}");
    assert!(md.contains("city-building 64^3: nonexp bias^2 <= 0.8 x exp's | not measured"), "{md}");
    assert!(md.contains("plane 8^3: naive bias^2 >= 3 x the best fit's"), "{md}");
    assert!(md.contains("## Brightness against the mesh"), "{md}");
    assert!(stdout(&o).contains("wrote"), "{}", stdout(&o));
}

#[test]
fn render_error_refuses_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("re.png");
    for (args, needle) in [
        (&["--scenes", "nope"][..], "city-building"),
        (&["--res", "2"][..], "--res"),
        (&["--image", "0x4"][..], "--image"),
    ] {
        let mut all = vec!["chart", "render-error", "--quick", "-o", s(&png)];
        all.extend_from_slice(args);
        let o = run(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    let o = run(&["chart", "render-error", "--quick", "-o", s(&dir.path().join("re.txt"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!png.exists());
}

#[test]
fn access_quick_writes_chart_and_tables() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("access.png");
    let o = run(&["chart", "access", "--quick", "-o", s(&png)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_png(&png);
    let rows = table(&dir.path().join("access.csv"));
    let keys: Vec<(String, String)> =
        rows.iter().map(|r| (r["res"].clone(), r["transmittance"].clone())).collect();
    let want = [("8", "nonexp"), ("8", "exp"), ("16", "nonexp"), ("16", "exp")];
    assert_eq!(keys, want.map(|(a, b)| (a.to_string(), b.to_string())));
    for r in &rows {
        assert_eq!(r["scene"], "plane");
        assert_eq!(num(r, "samples"), 16.0 * 16.0 * 2.0);
        assert!(num(r, "bytes_per_sample") > 0.0, "{r:?}");
        assert!(num(r, "voxel_steps_per_sample") >= num(r, "voxels_per_sample"), "{r:?}");
    }
    // The voxelized grid stores gamma once (1 everywhere), so the model reads no more per
    // voxel than Beer-Lambert does; sigma_t is stored per voxel.
    for res in ["8", "16"] {
        let pair: Vec<f64> = rows.iter().filter(|r| r["res"] == res).map(bytes_per_voxel).collect();
        assert_eq!(pair[0], pair[1], "{res}");
        assert!(pair[0] >= 4.0 && pair[0] <= 28.0, "{pair:?}");
    }
    let md = fs::read_to_string(dir.path().join("access.md")).unwrap();
    assert!(md.contains("| plane |"), "{md}");
    assert!(md.contains("Sublinear growth"), "{md}");
    assert!(md.contains("126.5, 125.9, 152.1, 150.1"), "the paper's row for the plane: {md}");

    // Fitted grids: the nonexp fit's gamma is per voxel, 4 more bytes per voxel read.
    let fitted = dir.path().join("fitted.png");
    let o =
        run(&["chart", "access", "--quick", "--res", "8", "--fit-epochs", "2", "-o", s(&fitted)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows = table(&dir.path().join("fitted.csv"));
    assert_eq!(rows.len(), 2);
    assert_eq!(bytes_per_voxel(&rows[0]), bytes_per_voxel(&rows[1]) + 4.0);
}
