//! End-to-end tests of `nonexp transmittance` and `nonexp render-transmittance`: grids with
//! known answers (uniform grids, built as `.npy` and imported with `nonexp import`, or saved
//! with the library), the results against theory, and the error contract.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::fs;
use std::path::{Path, PathBuf};

use nonexp_grid::format;
use nonexp_grid::SparseGrid;

/// A version 1.0 float32 `.npy` of shape (n, n, n).
fn f32_npy(n: usize, values: &[f32]) -> Vec<u8> {
    assert_eq!(values.len(), n * n * n);
    let mut header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({n}, {n}, {n}), }}")
            .into_bytes();
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(&header);
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    bytes
}

/// A uniform n^3 grid (sigma, gamma) written as two .npy files and imported with `nonexp import`.
fn imported_uniform(dir: &Path, name: &str, n: usize, sigma: f32, gamma: f32) -> PathBuf {
    let sp = dir.join(format!("{name}_sigma.npy"));
    let gp = dir.join(format!("{name}_gamma.npy"));
    fs::write(&sp, f32_npy(n, &vec![sigma; n * n * n])).unwrap();
    fs::write(&gp, f32_npy(n, &vec![gamma; n * n * n])).unwrap();
    let out = dir.join(format!("{name}.nxg"));
    let o = run_with_input(&["import", s(&sp), "--gamma", s(&gp), "-o", s(&out)], "");
    assert!(o.status.success(), "import failed: {}", stderr(&o));
    out
}

/// `nonexp transmittance ARGS` on `input`, expecting success; the values printed.
fn transmittance(args: &[&str], input: &str) -> Vec<f64> {
    let mut full = vec!["transmittance"];
    full.extend_from_slice(args);
    let o = run_with_input(&full, input);
    assert!(o.status.success(), "{args:?} failed: {}", stderr(&o));
    stdout(&o)
        .lines()
        .map(|l| l.parse().unwrap_or_else(|_| panic!("not a number: {l:?}")))
        .collect()
}

const ACROSS_X: &str = "-1,0.3,0.6,2,0.3,0.6\n"; // crosses the unit cube along x: length 1 inside
const DIAGONAL: &str = "0,0,0,1,1,1\n"; // the main diagonal: length sqrt 3

fn kernel(tau: f64, g: f64) -> f64 {
    g * (-tau).exp() + (1.0 - g) * (1.0 - tau / 2.0).max(0.0)
}

#[test]
fn uniform_grids_from_theory() {
    let dir = tempfile::tempdir().unwrap();
    let s_ = 1.5f32;
    let exp_grid = imported_uniform(dir.path(), "g1", 4, s_, 1.0);
    let lin_grid = imported_uniform(dir.path(), "g0", 4, s_, 0.0);
    let mid_grid = imported_uniform(dir.path(), "gh", 5, s_, 0.5);
    let s64 = f64::from(s_);
    // gamma = 1: exp(-s * length).
    let t = transmittance(&[s(&exp_grid)], &format!("{ACROSS_X}{DIAGONAL}"));
    assert!((t[0] - (-s64).exp()).abs() < 1e-6, "{t:?}");
    assert!((t[1] - (-s64 * 3f64.sqrt()).exp()).abs() < 1e-6, "{t:?}");
    // gamma = 0: max(0, 1 - tau/2); the diagonal's tau = 2.6 > 2 is opaque.
    let t = transmittance(&[s(&lin_grid)], &format!("{ACROSS_X}{DIAGONAL}"));
    assert!((t[0] - (1.0 - s64 / 2.0)).abs() < 1e-6, "{t:?}");
    assert_eq!(t[1], 0.0);
    // A mixed mode: the kernel at the total depth (one run of constant gamma).
    let t = transmittance(&[s(&mid_grid)], ACROSS_X);
    assert!((t[0] - kernel(s64, 0.5)).abs() < 1e-6, "{t:?}");
    // --exp ignores gamma.
    let t = transmittance(&[s(&lin_grid), "--exp"], ACROSS_X);
    assert!((t[0] - (-s64).exp()).abs() < 1e-6, "{t:?}");
    // Outside the cube (axis-aligned, beside it), zero length inside, in reverse direction.
    let t = transmittance(
        &[s(&lin_grid)],
        "-1,1.5,0.5,2,1.5,0.5\n0.5,-0.2,0.5,0.5,-3,0.5\n0.5,0.5,0.5,0.5,0.5,0.5\n2,0.3,0.6,-1,0.3,0.6\n",
    );
    assert_eq!(t[..3], [1.0, 1.0, 1.0]);
    assert!((t[3] - (1.0 - s64 / 2.0)).abs() < 1e-6, "{t:?}");
    // Half the cube: tau = s / 2.
    let t = transmittance(&[s(&mid_grid)], "0,0.5,0.5,0.5,0.5,0.5\n");
    assert!((t[0] - kernel(s64 / 2.0, 0.5)).abs() < 1e-6, "{t:?}");
}

#[test]
fn fixed_step_marching_converges_on_uniform_grids() {
    let dir = tempfile::tempdir().unwrap();
    let grid = imported_uniform(dir.path(), "gh", 8, 1.5, 0.5);
    let exact = kernel(1.5, 0.5);
    // From outside to outside, the trilinear field integrates to the same depth as the
    // nearest-neighbour field (it ramps down over the half voxel on each side).
    for step in ["1", "0.5", "0.25", "0.1"] {
        let t = transmittance(
            &[s(&grid), "--march", step],
            &format!("{ACROSS_X}-1,0.5,0.5,2,0.5,0.5\n"),
        );
        for v in &t {
            assert!((v - exact).abs() < 2e-3, "step {step}: {t:?} vs {exact}");
        }
        let t = transmittance(&[s(&grid), "--march", step, "--exp"], ACROSS_X);
        assert!((t[0] - (-1.5f64).exp()).abs() < 2e-3, "step {step} --exp: {t:?}");
    }
    // A bad step is a usage error.
    let o = run_with_input(&["transmittance", s(&grid), "--march", "0"], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("step"), "{}", stderr(&o));
}

#[test]
fn malformed_rows_stop_after_printing_earlier_rows() {
    let dir = tempfile::tempdir().unwrap();
    let grid = imported_uniform(dir.path(), "g1", 2, 1.0, 1.0);
    // 5000 good rows (more than one batch), a comment, a blank line, then a bad row.
    let mut input = String::new();
    for _ in 0..5000 {
        input.push_str(ACROSS_X);
    }
    input.push_str("# comment\n\n1,2,3,4,5\n");
    input.push_str(ACROSS_X);
    let o = run_with_input(&["transmittance", s(&grid)], &input);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).starts_with("error: line 5003: expected 6 fields"), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(out.lines().count(), 5000);
    assert!(out.lines().all(|l| l == "0.36787945"), "{}", &out[..40]);
    // A field that is not a number, on the first line.
    let o = run_with_input(&["transmittance", s(&grid)], "a,0,0,1,1,1\n");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("line 1: field 1 (x0)"), "{}", stderr(&o));
    // Non-finite endpoints are not an error: NaN.
    let t = run_with_input(&["transmittance", s(&grid)], "nan,0,0,1,1,1\n0,0,0,inf,1,1\n");
    assert!(t.status.success());
    assert_eq!(stdout(&t), "NaN\nNaN\n");
}

#[test]
fn threads_and_batches_do_not_change_results() {
    let dir = tempfile::tempdir().unwrap();
    let grid = nonexp_grid::procedural::random_grid(12, 0.4, 3);
    let path = dir.path().join("r.nxg");
    format::save(&grid, &path).unwrap();
    let mut input = String::new();
    for seg in nonexp_simd::segment::random_segments(9000, 5) {
        let row: Vec<String> = seg.to_array().iter().map(|v| format!("{v:?}")).collect();
        input.push_str(&row.join(","));
        input.push('\n');
    }
    let a = run_with_input(&["transmittance", s(&path)], &input);
    let b = run_with_input(&["transmittance", s(&path), "--threads", "1"], &input);
    assert!(a.status.success() && b.status.success());
    assert_eq!(stdout(&a), stdout(&b));
    assert_eq!(stdout(&a).lines().count(), 9000);
    // Within f32 rounding of the library's scalar path.
    let scalar: Vec<f32> = nonexp_simd::segment::random_segments(9000, 5)
        .iter()
        .map(|sg| {
            nonexp_simd::march::transmittance(&grid, sg, &nonexp_simd::march::MarchOptions::exact())
        })
        .collect();
    for (line, want) in stdout(&a).lines().zip(&scalar) {
        let got: f32 = line.parse().unwrap();
        assert!((got - want).abs() <= 1e-6, "{got} vs {want}");
    }
}

#[test]
fn bad_grid_files_exit_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.nxg");
    let o = run_with_input(&["transmittance", s(&missing)], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("missing.nxg") && stderr(&o).contains("no such file"),
        "{}",
        stderr(&o)
    );
    let junk = dir.path().join("junk.nxg");
    fs::write(&junk, b"this is not a grid").unwrap();
    let o = run_with_input(&["transmittance", s(&junk)], ACROSS_X);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("junk.nxg") && stderr(&o).contains("bad magic"), "{}", stderr(&o));
    assert!(stdout(&o).is_empty());
    // A valid file cut short.
    let good = imported_uniform(dir.path(), "g", 4, 1.0, 1.0);
    let bytes = fs::read(&good).unwrap();
    let cut = dir.path().join("cut.nxg");
    fs::write(&cut, &bytes[..bytes.len() - 9]).unwrap();
    let o =
        run_with_input(&["render-transmittance", s(&cut), "-o", s(&dir.path().join("x.exr"))], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cut.nxg"), "{}", stderr(&o));
    // A dense .npy is imported on the fly (gamma = 1).
    let npy = dir.path().join("dense.npy");
    fs::write(&npy, f32_npy(2, &[2.0; 8])).unwrap();
    let t = transmittance(&[s(&npy)], ACROSS_X);
    assert!((t[0] - (-2.0f64).exp()).abs() < 1e-6);
}

/// Reads the one-channel EXR: (width, height, channel names, values).
fn read_exr(path: &Path) -> (usize, usize, Vec<String>, Vec<f32>) {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .non_parallel()
        .from_file(path)
        .unwrap();
    let layer = &image.layer_data[0];
    let names = layer.channel_data.list.iter().map(|c| c.name.to_string()).collect();
    let values = match &layer.channel_data.list[0].sample_data {
        FlatSamples::F32(v) => v.clone(),
        other => panic!("expected f32 samples, found {other:?}"),
    };
    (layer.size.width(), layer.size.height(), names, values)
}

fn read_png(path: &Path) -> (u32, u32, png::ColorType, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width, info.height, info.color_type, buf)
}

/// An n^3 grid with only the central 2^3 block occupied (sigma 6, gamma 0.3).
fn central_block(n: u32) -> SparseGrid {
    let n_us = n as usize;
    let mut sigma = vec![0.0f32; n_us.pow(3)];
    let c = n_us / 2;
    for k in c - 1..=c {
        for j in c - 1..=c {
            for i in c - 1..=c {
                sigma[i + n_us * (j + n_us * k)] = 6.0;
            }
        }
    }
    let gamma = vec![0.3f32; n_us.pow(3)];
    SparseGrid::from_dense(n, &sigma, Some(&gamma)).unwrap()
}

#[test]
fn render_writes_exr_and_png_of_the_requested_size() {
    let dir = tempfile::tempdir().unwrap();
    let grid_path = dir.path().join("block.nxg");
    format::save(&central_block(8), &grid_path).unwrap();
    let out = dir.path().join("img/t.exr");
    let o = run_with_input(
        &["render-transmittance", s(&grid_path), "--res", "40x25", "-o", s(&out)],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("40x25") && stdout(&o).contains("rays/s"), "{}", stdout(&o));
    let (w, h, names, t) = read_exr(&out);
    assert_eq!((w, h), (40, 25));
    assert_eq!(names, ["Y"]);
    assert_eq!(t.len(), 40 * 25);
    // The corners see no occupied voxel; the centre looks through the block.
    for &i in &[0, 39, 40 * 24, 40 * 25 - 1] {
        assert_eq!(t[i], 1.0, "pixel {i}");
    }
    let centre = t[12 * 40 + 20];
    assert!(centre < 0.9, "centre T = {centre}");
    assert!(t.iter().all(|v| (0.0..=1.0).contains(v)));
    let (pw, ph, color, px) = read_png(&dir.path().join("img/t.png"));
    assert_eq!((pw, ph, color), (40, 25, png::ColorType::Grayscale));
    assert_eq!(px[0], 255);
    assert!(px[12 * 40 + 20] < 250);
    // The exponential image is different (gamma = 0.3 is not exponential) and also valid.
    let out_exp = dir.path().join("t_exp.exr");
    let o = run_with_input(
        &["render-transmittance", s(&grid_path), "--res", "40x25", "--exp", "-o", s(&out_exp)],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, _, _, te) = read_exr(&out_exp);
    assert!((te[12 * 40 + 20] - centre).abs() > 1e-3, "{} vs {centre}", te[12 * 40 + 20]);
}

#[test]
fn render_misses_are_one_and_framing_follows_the_placement() {
    let dir = tempfile::tempdir().unwrap();
    // Placed away from the unit cube: the default camera frames its bounds.
    let grid = central_block(8).with_placement([10.0, -3.0, 2.0], 0.5).unwrap();
    let grid_path = dir.path().join("moved.nxg");
    format::save(&grid, &grid_path).unwrap();
    let out = dir.path().join("m.exr");
    let o = run_with_input(
        &["render-transmittance", s(&grid_path), "--res", "32x20", "-o", s(&out)],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, _, _, t) = read_exr(&out);
    assert!(t[10 * 32 + 16] < 0.9, "centre T = {}", t[10 * 32 + 16]);
    // A wide view from far away: most rays miss the box entirely and give exactly 1.
    let o = run_with_input(
        &[
            "render-transmittance",
            s(&grid_path),
            "--res",
            "32x20",
            "--eye",
            "12,-1,-30",
            "--fov",
            "20",
            "-o",
            s(&out),
        ],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, _, _, t) = read_exr(&out);
    assert_eq!(t[0], 1.0);
    assert!(t.iter().filter(|&&v| v == 1.0).count() > 500);
    assert!(t.iter().any(|&v| v < 1.0));
}

#[test]
fn render_usage_errors_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let grid_path = dir.path().join("block.nxg");
    format::save(&central_block(8), &grid_path).unwrap();
    let g = s(&grid_path);
    let exr = dir.path().join("t.exr");
    for (args, needle) in [
        (vec!["--res", "0x10"], "--res \"0x10\""),
        (vec!["--res", "10"], "WIDTHxHEIGHT"),
        (vec!["--res", "99999x10"], "1..=16384"),
        (vec!["--fov", "180"], "--fov"),
        (vec!["--eye", "0.5,0.5,0.5", "--target", "0.5,0.5,0.5"], "same point"),
        (vec!["--up", "0,0,0"], "--up"),
        (vec!["--march", "0.0001"], "between 1/256 and 64 voxel lengths"),
        (vec!["--march", "100"], "--march"),
    ] {
        let mut full = vec!["render-transmittance", g, "-o", s(&exr)];
        full.extend_from_slice(&args);
        let o = run_with_input(&full, "");
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
    let o = run_with_input(&["render-transmittance", g, "-o", s(&dir.path().join("t.png"))], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("must end in .exr"), "{}", stderr(&o));
    assert!(!exr.exists());
}

#[test]
fn render_never_writes_over_its_input_under_any_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid_path = d.join("block.nxg");
    format::save(&central_block(8), &grid_path).unwrap();
    let original = fs::read(&grid_path).unwrap();
    // The grid under the preview's name, under the EXR's own name, and through a link.
    let as_png = d.join("keep.png");
    fs::copy(&grid_path, &as_png).unwrap();
    let as_exr = d.join("g.exr");
    fs::copy(&grid_path, &as_exr).unwrap();
    let link = d.join("link.png");
    std::os::unix::fs::symlink(&grid_path, &link).unwrap();
    for (input, output) in
        [(&as_png, d.join("keep.exr")), (&as_exr, as_exr.clone()), (&grid_path, d.join("link.exr"))]
    {
        let o = run_with_input(&["render-transmittance", s(input), "-o", s(&output)], "");
        assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(err.starts_with("error: refusing to overwrite the input file"), "{err}");
        assert_eq!(fs::read(input).unwrap(), original);
    }
    assert!(!d.join("keep.exr").exists() && !d.join("link.exr").exists());
    assert_eq!(fs::read(&grid_path).unwrap(), original);
}

#[test]
fn render_takes_camera_points_with_negative_coordinates() {
    let dir = tempfile::tempdir().unwrap();
    let grid_path = dir.path().join("block.nxg");
    format::save(&central_block(8), &grid_path).unwrap();
    let out = dir.path().join("t.exr");
    let g = s(&grid_path);
    let args = ["render-transmittance", g, "--res", "8x5", "--eye", "-2,0.5,0.5", "-o", s(&out)];
    let o = run_with_input(&args, "");
    assert!(o.status.success(), "{}", stderr(&o));
    // Looking down +x through the block's centre: the centre pixel is darkened.
    let (w, h, _, pixels) = read_exr(&out);
    assert!(pixels[(h / 2) * w + w / 2] < 0.5, "{pixels:?}");
}

#[test]
fn renders_over_the_memory_limit_are_refused_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let grid_path = dir.path().join("block.nxg");
    format::save(&central_block(8), &grid_path).unwrap();
    let out = dir.path().join("t.exr");
    let g = s(&grid_path);
    // 16384^2 pixels at 11 bytes: 2.75 GiB, over a 1G limit; the same run under 4G would start.
    for command in ["render-transmittance", "render"] {
        let args = [command, g, "--res", "16384x16384", "--max-memory", "1G", "-o", s(&out)];
        let o = run_with_input(&args, "");
        assert_eq!(o.status.code(), Some(2), "{command}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.starts_with("error: --res 16384x16384 needs about"), "{command}: {err}");
        assert!(err.contains("over the limit of 1.0 GiB"), "{command}: {err}");
        assert!(!out.exists());
    }
    let o = run_with_input(&["render-transmittance", g, "--max-memory", "1X", "-o", s(&out)], "");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--max-memory"), "{}", stderr(&o));
}

#[test]
fn an_unwritable_output_directory_fails_before_the_work() {
    let dir = tempfile::tempdir().unwrap();
    let grid_path = dir.path().join("block.nxg");
    format::save(&central_block(8), &grid_path).unwrap();
    // A file where a directory of the output path should be: an I/O failure (1), named.
    let blocker = dir.path().join("file");
    fs::write(&blocker, b"x").unwrap();
    let o = run_with_input(
        &["render-transmittance", s(&grid_path), "-o", s(&blocker.join("t.exr"))],
        "",
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("is not a directory (-o)"), "{}", stderr(&o));
    // A directory nobody may create files in (/proc): an I/O failure (1), named.
    let o = run_with_input(&["render-transmittance", s(&grid_path), "-o", "/proc/x.exr"], "");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.starts_with("error: /proc/x.exr: cannot write in /proc (-o)"), "{err}");
}

#[test]
fn help_mentions_the_grid_commands() {
    let o = run_with_input(&["--help"], "");
    assert!(o.status.success());
    for cmd in
        ["transmittance", "render-transmittance", "chart march", "bench --json", "bench --grid"]
    {
        assert!(stdout(&o).contains(cmd), "--help does not mention {cmd}");
    }
    for (cmd, needles) in [
        (
            "transmittance",
            &["x0,y0,z0,x1,y1,z1", "voxel lengths", "line N", "Exit status", "NaN"][..],
        ),
        ("render-transmittance", &["--res", ".exr", ".png", "Exit status", "rays per"][..]),
        (
            "bench",
            &["packet_vs_scalar_coherent", "inverse_vs_newton5", "--segments", "Exit status"][..],
        ),
    ] {
        let o = run_with_input(&[cmd, "--help"], "");
        assert!(o.status.success());
        for n in needles {
            assert!(stdout(&o).contains(n), "{cmd} --help does not mention {n}");
        }
    }
    let o = run_with_input(&["chart", "march", "--help"], "");
    assert!(stdout(&o).contains("1/64 voxel") && stdout(&o).contains("nearest-neighbour"));
}
