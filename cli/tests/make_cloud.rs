//! `tools/make_cloud.sh`: its checks run before it builds anything, so these tests need neither
//! g++ nor OpenVDB. The compiler and the header check are pointed at paths that do not exist.
#![cfg(unix)]
#![allow(clippy::unwrap_used, clippy::panic)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// Runs `bash SCRIPT ARGS` with no usable compiler or OpenVDB.
fn run_script(script: &Path, args: &[&str]) -> Output {
    Command::new("bash")
        .arg(script)
        .args(args)
        .env("CXX", "/nonexistent/bin/g++")
        .env("OPENVDB_INCLUDE_DIR", "/nonexistent/include")
        .output()
        .unwrap_or_else(|e| panic!("cannot start bash: {e}"))
}

fn run(args: &[&str]) -> Output {
    run_script(&workspace().join("tools/make_cloud.sh"), args)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn missing_compiler_and_headers_name_what_to_install() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("cloud");
    let o = run(&[out.to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("the C++ compiler '/nonexistent/bin/g++' (not on PATH)"), "{err}");
    assert!(err.contains("the OpenVDB headers (/nonexistent/include/openvdb/openvdb.h)"), "{err}");
    assert!(err.contains("apt-get install libopenvdb-dev libboost-dev g++"), "{err}");
    assert!(!out.exists(), "OUT_DIR made although nothing could be built");
}

#[test]
fn refuses_the_fixture_directory() {
    let fixtures = workspace().join("grid/tests/fixtures/vdb");
    let committed = fs::read(fixtures.join("cloud_small.vdb")).unwrap();
    for dir in [fixtures.clone(), fixtures.join("new"), workspace().join("grid/tests/fixtures")] {
        let o = run(&["--force", dir.to_str().unwrap()]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("inside the repository's test fixtures"), "{err}");
        assert!(!err.contains("missing:"), "refused only after the dependency check: {err}");
        assert!(!dir.join("cloud.vdb").exists());
    }
    assert_eq!(fs::read(fixtures.join("cloud_small.vdb")).unwrap(), committed);
}

#[test]
fn refuses_a_link_into_the_fixtures_even_with_force() {
    let tmp = tempfile::tempdir().unwrap();
    let fixture = workspace().join("grid/tests/fixtures/vdb/cloud_small.vdb");
    std::os::unix::fs::symlink(&fixture, tmp.path().join("cloud_small.vdb")).unwrap();
    let o = run(&["--force", tmp.path().to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("grid/tests/fixtures/vdb/cloud_small.vdb: it is inside"), "{err}");
}

#[test]
fn keeps_an_existing_file_without_force() {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(tmp.path().join("cloud.vdb"), "mine").unwrap();
    let o = run(&[tmp.path().to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("cloud.vdb exists; pass --force to replace it"), "{err}");
    assert!(!err.contains("missing:"), "{err}");
    // With --force the same folder passes the output checks and stops at the dependencies.
    let o = run(&["--force", tmp.path().to_str().unwrap()]);
    assert!(stderr(&o).contains("missing:"), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(tmp.path().join("cloud.vdb")).unwrap(), "mine");
}

/// A copy of the script in a fresh repository with a committed `out/cloud.vdb`.
#[test]
fn never_replaces_a_file_tracked_by_git() {
    let tmp = tempfile::tempdir().unwrap();
    let repo = tmp.path();
    fs::create_dir_all(repo.join("tools")).unwrap();
    fs::create_dir_all(repo.join("out")).unwrap();
    let script = repo.join("tools/make_cloud.sh");
    fs::copy(workspace().join("tools/make_cloud.sh"), &script).unwrap();
    fs::write(repo.join("out/cloud.vdb"), "committed").unwrap();
    let git = |args: &[&str]| {
        let o = Command::new("git")
            .arg("-C")
            .arg(repo)
            .args(["-c", "user.name=t", "-c", "user.email=t@t"])
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "git {args:?}: {}", stderr(&o));
    };
    git(&["init", "-q"]);
    git(&["add", "out/cloud.vdb"]);
    git(&["commit", "-q", "-m", "a"]);
    let o = run_script(&script, &["--force", repo.join("out").to_str().unwrap()]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("out/cloud.vdb: it is tracked by git"), "{err}");
    assert_eq!(fs::read_to_string(repo.join("out/cloud.vdb")).unwrap(), "committed");
}

#[test]
fn usage_errors_exit_2() {
    for args in [&[][..], &["--seed"], &["--seed", "x", "/tmp/a"], &["a", "b"], &["--frob", "a"]] {
        let o = run(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    let o = run(&["--help"]);
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("OUT_DIR"));
}
