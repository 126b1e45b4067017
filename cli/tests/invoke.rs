//! `nonexp_cli::invoke::run`, the route the Python package takes: the same files, report and
//! messages as the binary, the exit status as a value, and no output left by a failed command.

mod common;
use common::*;

use std::fs;

use anyhow::{ensure, Result};
use nonexp_cli::invoke;

/// The report without its timing line, which differs between any two runs.
fn untimed(report: &str) -> String {
    report.lines().filter(|l| !l.starts_with("wall time")).collect::<Vec<_>>().join("\n")
}

#[test]
fn a_command_run_in_process_writes_what_the_binary_writes() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let obj = dir.path().join("plane.obj");
    let o = run(&["scene", "plane", "-o", s(&obj)]);
    ensure!(o.status.success(), "scene: {}", stderr(&o));
    let by_binary = dir.path().join("binary.nxg");
    let in_process = dir.path().join("in-process.nxg");
    let o = run(&["voxelize", s(&obj), "--res", "16", "-o", s(&by_binary)]);
    ensure!(o.status.success(), "voxelize: {}", stderr(&o));
    let report = invoke::run(["voxelize", s(&obj), "--res", "16", "-o", s(&in_process)])
        .map_err(|f| anyhow::anyhow!("voxelize in process failed ({}): {}", f.status, f.message))?;
    ensure!(fs::read(&by_binary)? == fs::read(&in_process)?, "the grid files differ");
    let binary_report = stdout(&o).replace(s(&by_binary), s(&in_process));
    ensure!(
        untimed(&report) == untimed(&binary_report),
        "reports differ:\n{report}\nvs\n{binary_report}"
    );
    ensure!(report.contains("occupied voxels"), "no report: {report:?}");
    Ok(())
}

#[test]
fn a_failed_command_gives_the_binarys_message_and_status_and_leaves_no_output() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let out = dir.path().join("g.nxg");
    let missing = dir.path().join("missing.obj");
    let cases: [&[&str]; 3] = [
        &["voxelize", s(&missing), "-o", s(&out)],
        &["voxelize", s(&missing), "--res", "9999", "-o", s(&out)],
        &["voxelize", "--no-such-flag"],
    ];
    for args in cases {
        let o = run(args);
        let failure = match invoke::run(args.iter().copied()) {
            Ok(report) => anyhow::bail!("{args:?} succeeded in process: {report}"),
            Err(f) => f,
        };
        ensure!(failure.status == 2, "{args:?}: status {}", failure.status);
        ensure!(o.status.code() == Some(2), "{args:?}: the binary exited {:?}", o.status);
        let printed = stderr(&o);
        ensure!(
            printed.trim_end() == format!("error: {}", failure.message),
            "{args:?}: the binary printed {printed:?}, in process {:?}",
            failure.message
        );
        ensure!(!out.exists(), "{args:?} left {}", out.display());
    }
    let failure = invoke::run(["voxelize", s(&missing), "-o", s(&out)]).err();
    ensure!(
        failure.is_some_and(|f| f.message.contains("missing.obj")),
        "the message does not name the mesh"
    );
    Ok(())
}

#[test]
fn help_is_a_report_in_process() -> Result<()> {
    let help = invoke::run(["voxelize", "--help"])
        .map_err(|f| anyhow::anyhow!("--help failed: {}", f.message))?;
    ensure!(help.contains("Voxelize the surface of a triangle mesh"), "help: {help}");
    Ok(())
}
