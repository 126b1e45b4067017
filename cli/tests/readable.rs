//! The summaries a person reads: no `NaN` rows, counted nouns in the right number, and no value
//! written as a long run of digits, on inputs that used to give each.
#![allow(clippy::unwrap_used)]
mod common;
use common::*;

use std::fs;

/// Every run of digits (a decimal point inside counts as part of the run) longer than `max`.
fn long_numbers(text: &str, max: usize) -> Vec<String> {
    let mut found = Vec::new();
    let mut run = String::new();
    for c in text.chars().chain(std::iter::once(' ')) {
        if c.is_ascii_digit() || (c == '.' && !run.is_empty()) {
            run.push(c);
        } else {
            if run.chars().filter(char::is_ascii_digit).count() > max {
                found.push(run.clone());
            }
            run.clear();
        }
    }
    found
}

/// Fails on `NaN`, on `1 threads` and its kin, and on numbers of more than 10 digits.
fn assert_readable(what: &str, text: &str) {
    assert!(!text.contains("NaN"), "{what} printed NaN:\n{text}");
    for noun in ["threads", "segments", "voxels", "epochs", "steps", "triangles", "rays"] {
        let one = format!(" 1 {noun}");
        assert!(!text.contains(&one), "{what} printed '{one}':\n{text}");
    }
    let long = long_numbers(text, 10);
    assert!(long.is_empty(), "{what} printed {long:?}:\n{text}");
}

fn ok(o: &std::process::Output, what: &str) -> String {
    let (out, err) = (stdout(o), stderr(o));
    assert!(o.status.success(), "{what} failed:\n{out}\n{err}");
    assert_readable(what, &format!("{out}\n{err}"));
    out
}

#[test]
fn the_digit_run_check_can_fail() {
    assert_eq!(
        long_numbers("a 12345678901 b 1.5 c 0.000000000000015", 10),
        ["12345678901".to_string(), "0.000000000000015".to_string()]
    );
    assert!(long_numbers("size 271636 B, 0.06896552", 10).is_empty());
}

/// A plane 1e-20 across: sigma0 about 1e21 and a voxel size of about 1e-21, which printed as
/// 20-digit decimals; no --res, which takes its default of 64.
#[test]
fn a_tiny_mesh_voxelizes_with_short_numbers_at_the_default_resolution() {
    let tmp = tempfile::tempdir().unwrap();
    let obj = tmp.path().join("tiny.obj");
    fs::write(&obj, "v -1e-20 0 -1e-20\nv 1e-20 0 -1e-20\nv 1e-20 0 1e-20\nv -1e-20 0 1e-20\nf 1 2 3\nf 1 3 4\n")
        .unwrap();
    let grid = tmp.path().join("tiny.nxg");
    let out = ok(&run(&["voxelize", s(&obj), "-o", s(&grid)]), "voxelize");
    // Edge 2e-20 plus 1.5 voxels each side at 64^3: voxel 2e-20 / 61 = 3.2786885e-22, origin
    // minus half the cube, 32 voxels: -1.0491803e-20.
    assert!(out.contains("resolution       64^3, voxel size 3.27868"), "{out}");
    assert!(out.contains("e-22, origin (-1.049"), "{out}");
}

/// The plane has no mixed-normal or aggregate voxels: those classes hold no held-out segment.
#[test]
fn a_fit_with_empty_voxel_classes_says_so() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    ok(&run(&["scene", "plane", "-o", s(&dir.join("p.obj"))]), "scene");
    let grid = dir.join("p.nxg");
    ok(&run(&["voxelize", s(&dir.join("p.obj")), "--res", "16", "-o", s(&grid)]), "voxelize");
    let o = run(&[
        "render-transmittance",
        s(&grid),
        "--threads",
        "1",
        "--res",
        "8x8",
        "-o",
        s(&dir.join("t.exr")),
    ]);
    // Only its time line: the camera line prints the f64 eye in full, which its file still does.
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let time = out.lines().find(|l| l.starts_with("time ")).unwrap_or_default();
    assert_readable("render-transmittance", time);
    assert!(time.contains(" s on 1 thread, ") && time.ends_with(" rays/s"), "{out}");
    let fitted = dir.join("f.nxg");
    let (mesh, summary) = (dir.join("p.obj"), dir.join("s.json"));
    let o = run(&[
        "fit",
        s(&grid),
        s(&mesh),
        "--model",
        "nonexp",
        "--epochs",
        "1",
        "-o",
        s(&fitted),
        "--summary",
        s(&summary),
    ]);
    let out = ok(&o, "fit");
    assert!(out.contains(", 1 epoch (1 step) in "), "{out}");
    let empty: Vec<&str> = out.lines().filter(|l| l.contains("(none held out)")).collect();
    assert_eq!(empty.len(), 2, "{out}");
    assert!(empty.iter().all(|l| l.ends_with("0 segments (none held out)")), "{out}");
    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&summary).unwrap()).unwrap();
    assert!(json["heldout_by_class"]["aggregate"]["heldout_l1"].is_null(), "{json}");
    assert_eq!(json["heldout_by_class"]["aggregate"]["segments"], 0);
}
