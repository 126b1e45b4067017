//! End-to-end tests of `nonexp chart march`, `nonexp chart reciprocity` and `nonexp bench` (tiny
//! workloads: these check the outputs' structure and the counts, never timings).

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::fs;

use serde_json::Value;

#[test]
fn chart_march_writes_png_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let png_path = dir.path().join("charts/march.png");
    let o = run(&[
        "chart",
        "march",
        "-o",
        s(&png_path),
        "--grid-res",
        "16",
        "--camera",
        "16x10",
        "--random",
        "64",
        "--passes",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png_bytes = fs::read(&png_path).unwrap();
    assert_eq!(&png_bytes[..8], b"\x89PNG\r\n\x1a\n");
    let csv = fs::read_to_string(dir.path().join("charts/march.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("set,model,method,step_voxels,field,reference,rays,ns_per_ray,mean_abs_error,max_abs_error,storage,payload_bytes_per_ray")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 2 sets x 3 storage choices x 2 models x (exact + 5 steps), then per set and model the two
    // reference checks.
    assert_eq!(rows.len(), 2 * 3 * 2 * 6 + 2 * 2 * 2);
    for r in &rows {
        assert_eq!(r.len(), 12, "{r:?}");
    }
    for r in rows.iter().filter(|r| r[2] == "exact-dda" || r[2] == "fixed-step") {
        let ns: f64 = r[7].parse().unwrap();
        let mean: f64 = r[8].parse().unwrap();
        let max: f64 = r[9].parse().unwrap();
        assert!(ns > 0.0 && mean.is_finite() && max >= mean, "{r:?}");
        if r[2] == "exact-dda" {
            if r[10] == "f32" {
                // f32 rounding of the exact field only.
                assert!(max < 1e-4, "{r:?}");
            }
            assert_eq!(r[4], "nearest");
        } else {
            assert_eq!(r[4], "trilinear");
        }
    }
    let find = |set: &str, model: &str, method: &str, storage: &str| -> &Vec<&str> {
        rows.iter()
            .find(|r| r[0] == set && r[1] == model && r[2] == method && r[10] == storage)
            .unwrap()
    };
    let value = |r: &Vec<&str>, column: usize| -> f64 { r[column].parse().unwrap() };
    // shell(N) stores sigma_t once and gamma per voxel: non-exponential rays read 4 bytes of
    // gamma per voxel at f32 and 1 byte as an 8-bit code; exponential rays read no payload.
    for set in ["camera", "random"] {
        let f32_bytes = value(find(set, "nonexp", "exact-dda", "f32"), 11);
        assert!(f32_bytes > 0.0);
        for compact in ["compact", "compact8"] {
            let r = find(set, "nonexp", "exact-dda", compact);
            assert!((value(r, 11) - f32_bytes / 4.0).abs() < 0.06, "{r:?} vs {f32_bytes}");
            assert_eq!(value(find(set, "exp", "exact-dda", compact), 11), 0.0);
        }
    }
    // 8-bit gamma codes add their quantisation to the exact DDA's error.
    let f32_err = value(find("camera", "nonexp", "exact-dda", "f32"), 8);
    assert!(value(find("camera", "nonexp", "exact-dda", "compact"), 8) > f32_err);
    // Coarse steps are less accurate than fine ones (mean error, non-exponential, camera).
    let err = |step: &str| -> f64 {
        rows.iter()
            .find(|r| r[0] == "camera" && r[1] == "nonexp" && r[3] == step && r[10] == "f32")
            .unwrap()[8]
            .parse()
            .unwrap()
    };
    assert!(err("2") > err("0.125"), "{} vs {}", err("2"), err("0.125"));
    // Bad output names are usage errors.
    let o = run(&["chart", "march", "-o", s(&dir.path().join("m.jpg"))]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn chart_march_charts_a_grid_file_for_the_storage_choices_given() {
    let dir = tempfile::tempdir().unwrap();
    let grid_path = dir.path().join("random.nxg");
    // Per-voxel sigma_t and gamma, off the unit cube: the ray sets follow the grid's box.
    let grid = nonexp_grid::procedural::random_grid(16, 0.5, 3)
        .with_placement([10.0, -2.0, 3.0], 0.25)
        .unwrap();
    nonexp_grid::format::save(&grid, &grid_path).unwrap();
    let png_path = dir.path().join("m.png");
    let args = ["chart", "march", "-o", s(&png_path), "--grid", s(&grid_path)];
    let small = ["--camera", "16x10", "--random", "64", "--passes", "1", "--storage", "compact8"];
    let o = run(&[&args[..], &small[..]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = fs::read_to_string(dir.path().join("m.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.split(',').collect()).collect();
    // f32 is always measured: 2 sets x 2 storage choices x 2 models x 6 methods, and the checks.
    assert_eq!(rows.len(), 2 * 2 * 2 * 6 + 2 * 2 * 2);
    let bytes = |storage: &str| -> f64 {
        let r = rows
            .iter()
            .find(|r| {
                r[0] == "camera" && r[1] == "nonexp" && r[2] == "exact-dda" && r[10] == storage
            })
            .unwrap();
        r[11].parse().unwrap()
    };
    // sigma_t 4 -> 2 bytes (half), gamma 4 -> 1 byte: 3/8 of the f32 payload.
    assert!(bytes("f32") > 0.0);
    // Exact f32 marching stays at f32 rounding: the rays and the references see one grid.
    for r in rows.iter().filter(|r| r[2] == "exact-dda" && r[10] == "f32") {
        assert!(r[9].parse::<f64>().unwrap() < 1e-4, "{r:?}");
    }
    assert!((bytes("compact8") / bytes("f32") - 3.0 / 8.0).abs() < 1e-3, "{csv}");
    // An unknown storage choice names the flag's value and exits 2.
    let o = run(&[&args[..], &["--storage", "f16"][..]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("f16"), "{}", stderr(&o));
}

#[test]
fn chart_reciprocity_writes_png_csv_and_table() {
    let dir = tempfile::tempdir().unwrap();
    let png_path = dir.path().join("render/recip.png");
    let o = run(&["chart", "reciprocity", "-o", s(&png_path), "--samples", "5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(&png_path).unwrap()));
    let info = decoder.read_info().unwrap();
    assert!(info.info().width > 800 && info.info().height > 400);
    let csv = fs::read_to_string(dir.path().join("render/recip.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("gamma_0,gamma_1,sigma_0,sigma_1,t_ab,t_ba,abs_diff"));
    let rows: Vec<Vec<f64>> =
        lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    // Two gamma pairs, 5 x 5 samples (sigma = 0, 1, 2, 3, 4) each.
    assert_eq!(rows.len(), 2 * 5 * 5);
    for r in &rows {
        assert_eq!(r.len(), 7, "{r:?}");
        assert!([[0.1, 0.5], [0.0, 1.0]].contains(&[r[0], r[1]]), "{r:?}");
        assert!(
            [0.0, 1.0, 2.0, 3.0, 4.0].contains(&r[2]) && [0.0, 1.0, 2.0, 3.0, 4.0].contains(&r[3])
        );
        assert_eq!(r[6], (r[4] - r[5]).abs(), "{r:?}");
        if r[2] == 0.0 || r[3] == 0.0 {
            assert_eq!(r[6], 0.0, "an empty voxel is reciprocal: {r:?}");
        }
    }
    // (0, 1) at (1, 1): linear then exponential gives (1 - 1/2) e^-1, exponential then linear
    // max(0, e^-1 - 1/2) = 0; this is the largest difference on the grid.
    let at = |g0: f64, s0: f64, s1: f64| {
        rows.iter().find(|r| r[0] == g0 && r[2] == s0 && r[3] == s1).unwrap().clone()
    };
    let r = at(0.0, 1.0, 1.0);
    assert!((r[4] - 0.5 * (-1f64).exp()).abs() < 1e-15 && r[5] == 0.0, "{r:?}");
    let md = fs::read_to_string(dir.path().join("render/recip.md")).unwrap();
    assert!(md.contains("| 0 | 1 | 0.1839 | 1 | 1 |"), "{md}");
    assert!(md.contains("| 0.1 | 0.5 |"), "{md}");
    assert!(stdout(&o).contains("max \\|dT\\|"), "{}", stdout(&o));
    // Bad output names and sample counts are usage errors.
    let o = run(&["chart", "reciprocity", "-o", s(&dir.path().join("r.jpg"))]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["chart", "reciprocity", "-o", s(&png_path), "--samples", "1"]);
    assert_eq!(o.status.code(), Some(2));
}

const RATIOS: [&str; 9] = [
    "packet_vs_scalar_coherent",
    "packet_vs_scalar_incoherent",
    "nonexp_vs_exp",
    "cores_scaling",
    "inverse_vs_newton5",
    "nonexp_vs_exp_fitted",
    "sggx_packet_vs_scalar",
    "split_vs_nonexp_fitted",
    "split_vs_nonexp_fitted_scalar",
];

#[test]
fn bench_json_has_the_headline_ratios() {
    let o = run(&["bench", "--quick", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert_eq!(text.trim().lines().count(), 1, "one JSON object on one line");
    let v: Value = serde_json::from_str(&text).unwrap();
    for key in RATIOS {
        let r = v[key].as_f64().unwrap_or_else(|| panic!("{key} missing in {text}"));
        assert!(r.is_finite() && r > 0.0, "{key} = {r}");
    }
    for key in ["packet_vs_scalar_incoherent_random24", "nonexp_vs_exp_random24"] {
        assert!(v[key].as_f64().is_some_and(|r| r.is_finite() && r > 0.0), "{key}");
    }
    for key in RATIOS {
        let r = v["best_pass_ratios"][key].as_f64().unwrap_or_else(|| panic!("best {key}"));
        assert!(r.is_finite() && r > 0.0, "best {key} = {r}");
    }
    let d = &v["details"]["packet_vs_scalar_coherent"];
    assert!(d["voxel_steps_per_pass"].as_u64().unwrap() > 0);
    for variant in ["packet", "scalar"] {
        let x = &d["variants"][variant];
        assert!(x["segments_per_s"].as_f64().unwrap() > 0.0);
        assert!(x["voxel_steps_per_s"].as_f64().unwrap() > 0.0);
        assert_eq!(x["times_s"].as_array().unwrap().len(), 3);
    }
    // The fitted grid of --quick: city-building at 16^3, 2 epochs, with SGGX matrices.
    let f = &v["fitted_grid"];
    assert_eq!(f["scene"].as_str(), Some("city-building"), "{f}");
    assert_eq!((f["resolution"].as_u64(), f["epochs"].as_u64()), (Some(16), Some(2)), "{f}");
    assert_eq!(f["sggx"].as_bool(), Some(true), "{f}");
    assert!(f["occupied_voxels"].as_u64().unwrap() > 100, "{f}");
    let q: Vec<f64> =
        f["gamma_quartiles"].as_array().unwrap().iter().filter_map(Value::as_f64).collect();
    assert!(q.len() == 5 && q.windows(2).all(|w| w[0] <= w[1]), "{f}");
    assert!(q[0] >= 0.0 && q[4] <= 1.0 && q[0] < 1.0, "some mode left 1: {f}");
    // Both fitted comparisons march through the grid; their variants and workloads.
    for (key, variants, segments) in [
        ("nonexp_vs_exp_fitted", ["exp", "nonexp"], 2000),
        ("sggx_packet_vs_scalar", ["packet", "scalar"], 40 * 25),
        ("split_vs_nonexp_fitted", ["nonexp", "split"], 2000),
        ("split_vs_nonexp_fitted_scalar", ["nonexp", "split"], 2000),
    ] {
        let d = &v["details"][key];
        assert_eq!(d["segments"].as_u64(), Some(segments), "{key}: {d}");
        assert!(d["voxel_steps_per_pass"].as_u64().unwrap() > segments / 4, "{key}: {d}");
        assert!(d["description"].as_str().unwrap().contains("fitted city-building 16^3"));
        for variant in variants {
            assert!(d["variants"][variant]["segments_per_s"].as_f64().unwrap() > 0.0, "{key}");
        }
    }
    assert!(v["cpu"]["detected"].is_object() && v["cpu"]["compiled"]["avx2"].is_boolean());
    assert!(v["threads_global_pool"].as_u64().unwrap() >= 1);
    // Without --json: a table naming every ratio.
    let o = run(&["bench", "--quick", "--repeat", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for key in RATIOS {
        assert!(stdout(&o).contains(key), "{key}");
    }
}

#[test]
fn bench_on_files_counts_from_theory() {
    let dir = tempfile::tempdir().unwrap();
    // A full 4^3 grid; every segment crosses the cube along x (4 voxels) or misses it.
    let grid = nonexp_grid::SparseGrid::from_dense(4, &[2.0; 64], None).unwrap();
    let gp = dir.path().join("g.nxg");
    nonexp_grid::format::save(&grid, &gp).unwrap();
    let sp = dir.path().join("s.csv");
    let mut csv = String::from("# x0,y0,z0,x1,y1,z1\n");
    for i in 0..100 {
        let y = 0.05 + 0.009 * f64::from(i);
        csv.push_str(&format!("-1,{y},0.4,2,{y},0.4\n5,5,5,6,6,6\n"));
    }
    fs::write(&sp, csv).unwrap();
    let o =
        run(&["bench", "--grid", s(&gp), "--segments", s(&sp), "--exp", "--repeat", "2", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["segments"].as_u64(), Some(200));
    assert_eq!(v["dense_voxels_crossed"].as_u64(), Some(400));
    assert_eq!(v["voxel_steps_per_pass"].as_u64(), Some(400));
    assert_eq!(v["parallel_matches_serial"].as_bool(), Some(true));
    let sum_t = v["sum_t"].as_f64().unwrap();
    assert!((sum_t - (100.0 * (-2.0f64).exp() + 100.0)).abs() < 1e-3, "{sum_t}");
    for variant in ["scalar", "packet", "parallel"] {
        assert!(v["variants"][variant]["segments_per_s"].as_f64().unwrap() > 0.0, "{variant}");
    }
    // The table form.
    let o = run(&["bench", "--grid", s(&gp), "--segments", s(&sp), "--repeat", "1"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("dense_voxels_crossed=400"), "{}", stdout(&o));
    // A malformed segments file: exit 2 naming the file and line.
    fs::write(&sp, "0,0,0,1,1,1\n0,0,0,1\n").unwrap();
    let o = run(&["bench", "--grid", s(&gp), "--segments", s(&sp)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("s.csv: line 2:"), "{}", stderr(&o));
    // --grid without --segments is a usage error (clap).
    let o = run(&["bench", "--grid", s(&gp)]);
    assert_eq!(o.status.code(), Some(2));
}
