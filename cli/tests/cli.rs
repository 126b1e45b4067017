//! End-to-end tests of the `nonexp` binary: run it as a user would and check what it prints and
//! writes. (They live in the package that defines the binary so `CARGO_BIN_EXE_nonexp` names
//! it; `cargo test --workspace` runs them.)

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::io::{Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};

/// Runs a kernel function, expects success, returns the output lines.
fn kernel(args: &[&str], stdin: &str) -> Vec<String> {
    let mut full = vec!["kernel"];
    full.extend_from_slice(args);
    let o = run_with_input(&full, stdin);
    assert!(o.status.success(), "{args:?} failed: {}", stderr(&o));
    stdout(&o).lines().map(str::to_string).collect()
}

fn parse_f64(s: &str) -> f64 {
    s.parse().unwrap_or_else(|_| panic!("not a number: {s:?}"))
}

/// `|a - b|` in units of the f64 spacing at `b`.
fn ulps64(a: f64, b: f64) -> f64 {
    (a - b).abs() / (b.abs() * f64::EPSILON).max(f64::MIN_POSITIVE)
}

#[test]
fn help_lists_every_subcommand() {
    let o = run_with_input(&["--help"], "");
    assert!(o.status.success());
    let text = stdout(&o);
    for cmd in ["kernel", "chart", "demo"] {
        assert!(text.contains(cmd), "--help does not mention {cmd}");
    }
    let o = run_with_input(&["kernel", "--help"], "");
    let text = stdout(&o);
    for f in ["eval", "inverse", "step", "lambert-w0", "NaN", "inf", "line N"] {
        assert!(text.contains(f), "kernel --help does not mention {f}");
    }
}

#[test]
fn eval_from_theory() {
    // f(0, g) = 1; f(inf, g) = 0; linear mode is opaque at tau = 2; g = 1 is e^-tau.
    let out = kernel(&["eval"], "0,0.5\n0,0\ninf,0.3\n2,0\n1,1\n1,0\n");
    assert_eq!(out, ["1", "1", "0", "0", "0.36787945", "0.5"]);
    let out = kernel(&["eval", "--f64"], "1,1\n");
    assert_eq!(out, ["0.36787944117144233"]);
}

#[test]
fn inverse_from_theory() {
    // gamma = 1: tau = -ln y; gamma = 0: tau = 2 (1 - y); y = 1: tau = 0; y = 0: inf (or 2 linear).
    let out = kernel(&["inverse"], "0.5,1\n0.25,0\n0.75,0\n1,0.3\n0,0.5\n0,0\n");
    assert_eq!(out, ["0.6931472", "1.5", "0.5", "0", "inf", "2"]);
    let out = kernel(&["inverse", "--f64"], "0.5,1\n1e-300,1\n0.3,0\n");
    assert!(ulps64(parse_f64(&out[0]), std::f64::consts::LN_2) <= 2.0, "{}", out[0]);
    assert!(ulps64(parse_f64(&out[1]), 300.0 * std::f64::consts::LN_10) <= 2.0, "{}", out[1]);
    assert!(ulps64(parse_f64(&out[2]), 1.4) <= 2.0, "{}", out[2]);
    // Round trip through eval at a general mode.
    let tau = kernel(&["inverse", "--f64"], "0.3,0.6\n");
    let back = kernel(&["eval", "--f64"], &format!("{},0.6\n", tau[0]));
    assert!((parse_f64(&back[0]) - 0.3).abs() < 1e-15, "{back:?}");
}

#[test]
fn step_from_theory() {
    // gamma = 1: T e^-s; gamma = 0: T - s/2 (floored at 0); T = 0 stays 0.
    let out = kernel(&["step", "--f64"], "0.5,1,1\n0.75,0.5,0\n0.1,1,0\n0,3,0.4\n");
    assert!(ulps64(parse_f64(&out[0]), 0.5 * (-1.0f64).exp()) <= 2.0, "{}", out[0]);
    assert_eq!(out[1..], ["0.5", "0", "0"]);
    let out = kernel(&["step"], "0.5,1,1\n");
    assert_eq!(out, ["0.18393973"]);
    // Telescoping: two steps in one mode equal one step with the summed depth.
    let two = kernel(
        &["step", "--f64"],
        &format!("{},0.9,0.6\n", kernel(&["step", "--f64"], "1,0.3,0.6\n")[0]),
    );
    let one = kernel(&["eval", "--f64"], "1.2,0.6\n");
    assert!((parse_f64(&two[0]) - parse_f64(&one[0])).abs() < 1e-15);
}

#[test]
fn lambert_w0_from_theory() {
    let out = kernel(&["lambert-w0", "--f64"], "2.718281828459045\n1\n0\ninf\n");
    assert!((parse_f64(&out[0]) - 1.0).abs() <= 2.0 * f64::EPSILON, "{}", out[0]);
    // W0(1) = Omega = 0.5671432904097838729999686622103555497538...
    assert!(ulps64(parse_f64(&out[1]), 0.567_143_290_409_783_8) <= 2.0, "{}", out[1]);
    assert_eq!(out[2..], ["0", "inf"]);
    // f32: correctly rounded Omega, and the shortest f32 decimal.
    assert_eq!(kernel(&["lambert-w0"], "1\n2.7182817\n"), ["0.56714326", "1"]);
}

#[test]
fn extra_functions() {
    assert_eq!(kernel(&["omega", "--f64"], "1\n-inf\n"), ["1", "0"]);
    let d = kernel(&["d-tau", "--f64"], "0,0\n2,0\n");
    assert_eq!(d[0], "-0.5");
    assert_eq!(parse_f64(&d[1]), 0.0); // the right derivative at the kink (printed as 0 or -0)
    assert_eq!(kernel(&["d-gamma", "--f64"], "0,0.5\n"), ["0"]);
    assert_eq!(kernel(&["inverse-derivatives", "--f64"], "0.5,0\n")[0].split(',').count(), 3);
    // The published methods: Newton-5 stops short at the design brief's example (tau = 4.84),
    // the literal closed form is NaN for gamma = 1.
    let newton = kernel(&["newton", "--f64"], "1.06e-3,0.134,5\n1.06e-3,0.134,60\n");
    let exact = parse_f64(&kernel(&["inverse", "--f64"], "1.06e-3,0.134\n")[0]);
    assert!((parse_f64(&newton[0]) - exact).abs() > 0.5, "{newton:?} vs {exact}");
    assert!((parse_f64(&newton[1]) - exact).abs() < 1e-12, "{newton:?} vs {exact}");
    assert_eq!(kernel(&["closed-form"], "0.5,1\n0.25,0\n"), ["NaN", "1.5"]);
    let o = run_with_input(&["kernel", "newton"], "0.5,1,2.5\n");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).starts_with("error: line 1: field 3 (k)"), "{}", stderr(&o));
}

#[test]
fn comments_blank_lines_and_whitespace() {
    let out = kernel(&["eval"], "# tau,gamma\n\n   \n  0 ,  0.5  \n#0,0\n\t1 ,1\r\n");
    assert_eq!(out, ["1", "0.36787945"]);
}

#[test]
fn out_of_domain_gives_nan_not_an_error() {
    let out = kernel(&["inverse"], "1.5,0.5\n0.5,1.5\n-0.1,0.5\nNaN,0.5\n");
    assert_eq!(out, ["NaN", "NaN", "NaN", "NaN"]);
    assert_eq!(kernel(&["eval"], "-1,0.5\n"), ["NaN"]);
    assert_eq!(kernel(&["step"], "0.5,-1,0.5\n"), ["NaN"]);
    assert_eq!(kernel(&["lambert-w0"], "-1\n"), ["NaN"]);
}

#[test]
fn malformed_row_stops_with_line_number_and_exit_2() {
    // Line 4 (counting the comment and the blank line) has one field too many.
    let o = run_with_input(&["kernel", "eval"], "0,0.5\n# c\n\n1,1,1\n2,0\n");
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(stdout(&o), "1\n");
    let err = stderr(&o);
    assert!(err.starts_with("error: line 4: "), "{err}");
    assert!(err.contains("expected 2 fields"), "{err}");

    let o = run_with_input(&["kernel", "inverse", "--f64"], "0.5,1\n0.5,abc\n");
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(stdout(&o), "0.6931471805599453\n");
    assert!(stderr(&o).starts_with("error: line 2: field 2 (gamma)"), "{}", stderr(&o));

    let o = run_with_input(&["kernel", "lambert-w0"], "1,2\n");
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).starts_with("error: line 1: expected 1 field (x), found 2"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(run_with_input(&["kernel", "nope"], "").status.code(), Some(2));
    assert_eq!(run_with_input(&["frobnicate"], "").status.code(), Some(2));
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("chart.jpg");
    let o = run_with_input(&["chart", "inverse", "-o", bad.to_str().unwrap()], "");
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains(".png"), "{}", stderr(&o));
}

#[test]
fn closed_stdout_is_not_an_error() {
    let mut child = Command::new(BIN)
        .args(["kernel", "eval"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut input = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        let rows = "0.5,0.5\n".repeat(100_000);
        for _ in 0..50 {
            if input.write_all(rows.as_bytes()).is_err() {
                break; // the child stopped reading
            }
        }
    });
    let mut out = child.stdout.take().unwrap();
    let mut first = [0u8; 64];
    out.read_exact(&mut first).unwrap();
    drop(out);
    let status = child.wait().unwrap();
    writer.join().unwrap();
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(status.success(), "status {status:?}, stderr {err}");
    assert!(err.is_empty(), "{err}");
}

/// Width and height from a PNG's IHDR, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.len() > 50_000, "suspiciously small PNG: {} bytes", bytes.len());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    // Decode it fully, so a truncated or corrupt file fails.
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (w, h));
    // Not blank: a chart has plenty of non-white pixels.
    let non_white = buf.chunks(3).filter(|p| p.iter().any(|&c| c < 200)).count();
    assert!(non_white > (w * h / 10) as usize, "only {non_white} non-white pixels");
    (w, h)
}

/// Parses a panel-A / accuracy CSV into rows of fields, checking the header.
fn csv_rows(path: &Path, header: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header));
    lines.map(|l| l.split(',').map(str::to_string).collect()).collect()
}

fn num(s: &str) -> f64 {
    if s == "inf" {
        f64::INFINITY
    } else {
        parse_f64(s)
    }
}

#[test]
fn chart_inverse_writes_png_and_csv() {
    let dir = tempfile::tempdir().unwrap();
    let png_path = dir.path().join("new/sub/inverse.png");
    let o = run_with_input(
        &["chart", "inverse", "-o", png_path.to_str().unwrap(), "--inputs", "20000", "--reps", "2"],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("inverse.png"));
    let (w, h) = png_size(&png_path);
    assert!((1000..=4000).contains(&w) && (1000..=4000).contains(&h), "{w}x{h}");

    let rows = csv_rows(
        &png_path.with_extension("csv"),
        "method,ns_per_eval,max_ulp,median_ulp,nonfinite_fraction,max_roundtrip_error",
    );
    let names: Vec<&str> = rows.iter().map(|r| r[0].as_str()).collect();
    let mut expected = vec!["ours".to_string()];
    expected.extend((1..=8).map(|k| format!("newton-{k}")));
    expected.push("closed-form".to_string());
    assert_eq!(names, expected);
    for r in &rows {
        assert_eq!(r.len(), 6);
        assert!(num(&r[1]) > 0.0, "{r:?}");
    }
    let ours = &rows[0];
    assert!(num(&ours[2]) <= 1.0, "ours max ulp {}", ours[2]);
    assert_eq!(num(&ours[4]), 0.0);
    // Newton improves with more steps (median), the literal closed form has non-finite results.
    assert!(num(&rows[1][3]) > 10.0 * num(&rows[8][3]));
    assert!(num(&rows[9][4]) > 0.01 && rows[9][2] == "inf");
    // Only the two outputs in the directory: the temp files are gone.
    assert_eq!(std::fs::read_dir(png_path.parent().unwrap()).unwrap().count(), 2);
}

#[test]
fn demo_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("demo");
    let o = run_with_input(
        &["demo", "-o", out_dir.to_str().unwrap(), "--inputs", "20000", "--reps", "2"],
        "",
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    for f in ["inverse.png", "inverse.csv", "accuracy.md", "accuracy.csv"] {
        assert!(out_dir.join(f).is_file(), "{f} missing");
        assert!(text.contains(f), "summary does not list {f}");
    }
    png_size(&out_dir.join("inverse.png"));
    let rows = csv_rows(
        &out_dir.join("accuracy.csv"),
        "method,ns_per_eval,max_ulp,median_ulp,nonfinite_fraction,max_roundtrip_error",
    );
    assert_eq!(rows.len(), 10);
    // Ours round-trips to f32 rounding; the official Newton-5 is off by about 1e-3 somewhere.
    assert!(num(&rows[0][5]) < 1e-6, "ours round trip {}", rows[0][5]);
    let newton5 = rows.iter().find(|r| r[0] == "newton-5").unwrap();
    assert!(num(&newton5[5]) > 1e-4, "newton-5 round trip {}", newton5[5]);
    let md = std::fs::read_to_string(out_dir.join("accuracy.md")).unwrap();
    assert!(md.contains("| method | ns/eval | max ulp | median ulp | non-finite |"));
    assert!(md.contains("| Newton-5 |") && md.contains("| closed form |"));
}

#[test]
fn tiny_and_huge_results_use_an_exponent_and_round_trip() {
    // eval at tau = 100, gamma = 1 is e^-100 = 3.72e-44 (an f32 subnormal); f64 keeps 3.72e-44.
    let f32_out = kernel(&["eval"], "100,1\n");
    assert_eq!(f32_out, vec!["3.8e-44"]);
    assert_eq!("3.8e-44".parse::<f32>().unwrap(), (-100.0f64).exp() as f32);
    let f64_out = kernel(&["eval", "--f64"], "100,1\n");
    assert!(f64_out[0].contains("e-44"), "{f64_out:?}");
    assert_eq!(f64_out[0].parse::<f64>().unwrap(), (-100.0f64).exp());
    // W0(1e300) = 684.24720862976084924 (mpmath): the huge input parses, the result is positional.
    let w = kernel(&["lambert-w0", "--f64"], "1e300\n");
    assert!((parse_f64(&w[0]) - 684.247_208_629_760_8).abs() < 1e-12, "{w:?}");
}

/// A report into a pipe the reader has already closed (`nonexp scene ... | head -0`) ends
/// quietly with success instead of a panic: the work and its files are done by then.
#[test]
fn a_closed_stdout_pipe_is_not_a_failure() {
    let dir = tempfile::tempdir().unwrap();
    let obj = dir.path().join("p.obj");
    let mut child = std::process::Command::new(common::BIN)
        .args(["scene", "plane", "-o", obj.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // close the read end before the report is printed
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("panicked"), "status {:?}: {err}", out.status);
    assert!(obj.exists());
}

#[test]
fn negative_numbers_reach_the_range_check_of_their_flag() {
    for (args, flag) in [
        (
            vec!["fit", "g.nxg", "m.obj", "--model", "nonexp", "-o", "f.nxg", "--epochs", "-1"],
            "--epochs",
        ),
        (vec!["voxelize", "m.obj", "--res", "-8", "-o", "g.nxg"], "--res"),
        (vec!["render", "g.nxg", "-o", "r.exr", "--spp", "-4"], "--spp"),
    ] {
        let o = run(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        let err = stderr(&o);
        assert!(err.starts_with("error: invalid value '-"), "{args:?}: {err}");
        assert!(err.contains(flag) && !err.contains("unexpected argument"), "{args:?}: {err}");
    }
}
