//! The C example compiled with the system's C compiler (the one Rust links with), linked
//! against this build's static library and run on a grid whose transmittance has a closed
//! form; the example checks its own results and exits 1 on a mismatch.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;
use std::process::Command;

use nonexp_grid::{format, SparseGrid};

#[test]
fn the_c_example_builds_links_and_agrees_with_the_closed_form() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    // Integration tests run from target/<profile>/deps, where cargo leaves the static library.
    let deps = std::env::current_exe().unwrap().parent().unwrap().to_path_buf();
    let library = deps.join("libnonexp_capi.a");
    assert!(library.exists(), "{} was not built", library.display());
    let dir = tempfile::tempdir().unwrap();
    let program = dir.path().join("march");
    let compiler = std::env::var("CC").unwrap_or_else(|_| "cc".to_string());
    let built = Command::new(&compiler)
        .arg(crate_dir.join("examples/march.c"))
        .arg("-I")
        .arg(crate_dir.join("include"))
        .arg(&library)
        .args(["-lpthread", "-ldl", "-lm", "-o"])
        .arg(&program)
        .output()
        .unwrap_or_else(|e| panic!("{compiler} could not be run: {e}"));
    assert!(built.status.success(), "{compiler}: {}", String::from_utf8_lossy(&built.stderr));
    // The unit cube, 4^3 voxels of sigma_t = 2, exponential.
    let grid = SparseGrid::from_dense(4, &[2.0; 64], None).unwrap();
    let path = dir.path().join("cube.nxg");
    format::save(&grid, &path).unwrap();
    let run = Command::new(&program).arg(&path).arg("2").output().unwrap();
    let out = String::from_utf8_lossy(&run.stdout);
    println!("{out}");
    assert!(run.status.success(), "the C example failed:\n{out}");
    assert!(out.contains("all results agree with the closed forms"), "{out}");
    assert!(out.contains("no/such/grid.nxg"), "the error message names the file:\n{out}");
}
