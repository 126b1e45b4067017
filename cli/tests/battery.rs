//! Hostile input for every command, checked the same way each time: the run refuses with a
//! non-zero exit status of the documented kind (2 bad input or arguments, 1 I/O failure), an
//! `error: ` message naming what was wrong, no panic, within a bound far below the work it was
//! asked for, and the working directory afterwards byte-identical to before: no input touched,
//! no output, partial or temporary, left behind. Killed long runs leave no output either.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{run, s, BIN};

/// Longest a refusal may take. Every case below is refused before its work starts; the work
/// itself (a 16384^2 render, a billion rays per voxel) would take minutes to hours.
const REFUSAL_BOUND: Duration = Duration::from_secs(30);

/// Every file under `dir` (recursively, not following links) with its bytes; a symbolic link
/// maps to its target's path.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            let meta = fs::symlink_metadata(&path).unwrap();
            let rel = path.strip_prefix(dir).unwrap().to_path_buf();
            if meta.file_type().is_symlink() {
                let target = fs::read_link(&path).unwrap();
                out.insert(rel, target.to_string_lossy().as_bytes().to_vec());
            } else if meta.is_dir() {
                out.insert(rel.join(""), Vec::new());
                stack.push(path);
            } else {
                out.insert(rel, fs::read(&path).unwrap());
            }
        }
    }
    out
}

/// What differs between two snapshots, one line per path.
fn differences(before: &BTreeMap<PathBuf, Vec<u8>>, after: &BTreeMap<PathBuf, Vec<u8>>) -> String {
    let mut lines = Vec::new();
    for (path, bytes) in before {
        match after.get(path) {
            None => lines.push(format!("removed {}", path.display())),
            Some(b) if b != bytes => lines.push(format!("changed {}", path.display())),
            Some(_) => {}
        }
    }
    for path in after.keys().filter(|p| !before.contains_key(*p)) {
        lines.push(format!("created {}", path.display()));
    }
    lines.join(", ")
}

/// Runs `nonexp ARGS` in `dir` with `stdin`, killing it past `bound`. Returns the exit status
/// (None when killed), stderr and the time taken.
fn run_bounded(
    dir: &Path,
    args: &[String],
    stdin: &str,
    bound: Duration,
) -> (Option<i32>, String, Duration) {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    {
        use std::io::Write;
        let mut input = child.stdin.take().unwrap();
        let _ = input.write_all(stdin.as_bytes());
    }
    let mut stderr = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut text);
        text
    });
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status.code();
        }
        if start.elapsed() > bound {
            child.kill().unwrap();
            child.wait().unwrap();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let elapsed = start.elapsed();
    (status, reader.join().unwrap(), elapsed)
}

/// One hostile invocation: what it runs, the exit status it must end with, and a piece of text
/// the message must contain (the flag, the file or the problem it names).
struct Case {
    args: &'static str,
    stdin: &'static str,
    status: i32,
    names: &'static str,
}

const fn case(args: &'static str, status: i32, names: &'static str) -> Case {
    Case { args, stdin: "", status, names }
}

const fn with_stdin(
    args: &'static str,
    stdin: &'static str,
    status: i32,
    names: &'static str,
) -> Case {
    Case { args, stdin, status, names }
}

/// The inputs every case may read, made by the tool itself in a fresh directory: a voxelized
/// plane (`grid.nxg` from `mesh.obj` + `mesh.mtl`), another scene's mesh, the plane moved off the grid, a transmittance image
/// and one of another size, dense `.npy` arrays, segments, and files that are broken on purpose.
fn inputs() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let ok = |args: &[&str]| {
        let o = run(args);
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    let p = |name: &str| d.join(name);
    ok(&["scene", "plane", "-o", s(&p("mesh.obj"))]);
    ok(&["scene", "city-building", "-o", s(&p("other.obj"))]);
    ok(&[
        "voxelize",
        s(&p("mesh.obj")),
        "--res",
        "8",
        "--rays-per-voxel",
        "4",
        "-o",
        s(&p("grid.nxg")),
    ]);
    ok(&["render-transmittance", s(&p("grid.nxg")), "--res", "8x8", "-o", s(&p("t.exr"))]);
    ok(&["render-transmittance", s(&p("grid.nxg")), "--res", "16x8", "-o", s(&p("wide.exr"))]);
    ok(&["export", s(&p("grid.nxg")), "--npy", s(&p("npy"))]);
    let grid = fs::read(p("grid.nxg")).unwrap();
    fs::write(p("trunc.nxg"), &grid[..grid.len() / 2]).unwrap();
    fs::write(p("keep.png"), &grid).unwrap();
    fs::hard_link(p("grid.nxg"), p("hard.exr")).unwrap();
    #[cfg(unix)]
    std::os::unix::fs::symlink("grid.nxg", p("link.exr")).unwrap();
    let garbage: Vec<u8> = (0u32..4096).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect();
    fs::write(p("garbage.bin"), &garbage).unwrap();
    fs::write(p("garbage.npy"), &garbage).unwrap();
    fs::write(p("garbage.exr"), &garbage).unwrap();
    fs::write(p("garbage.obj"), &garbage).unwrap();
    let npy = fs::read(p("npy/sigma_t.npy")).unwrap();
    fs::write(p("trunc.npy"), &npy[..npy.len() - 7]).unwrap();
    let moved: String = fs::read_to_string(p("mesh.obj"))
        .unwrap()
        .lines()
        .map(|l| match l.strip_prefix("v ") {
            Some(xyz) => {
                let c: Vec<f64> = xyz.split_whitespace().map(|v| v.parse().unwrap()).collect();
                format!("v {} {} {}\n", c[0] + 10.0, c[1], c[2])
            }
            None => format!("{l}\n"),
        })
        .collect();
    fs::write(p("moved.obj"), moved).unwrap();
    fs::write(p("nan.obj"), "v 0 0 0\nv 1 0 0\nv 0 nan 1\nf 1 2 3\n").unwrap();
    fs::write(p("segs.csv"), "0,0.5,0.5,1,0.5,0.5\n").unwrap();
    fs::write(p("bad.csv"), "0,0.5,0.5,1,0.5,0.5\n0,0.5,x,1,0.5,0.5\n").unwrap();
    let vdb = Path::new(env!("CARGO_MANIFEST_DIR")).join("../grid/tests/fixtures/vdb");
    for name in ["nonuniform", "levelset", "huge", "nan", "int"] {
        fs::copy(vdb.join(format!("{name}.vdb")), p(&format!("{name}.vdb"))).unwrap();
    }
    let fog = fs::read(vdb.join("fog_blosc.vdb")).unwrap();
    fs::write(p("fog.vdb"), &fog).unwrap();
    fs::write(p("trunc.vdb"), &fog[..fog.len() * 2 / 3]).unwrap();
    fs::write(p("garbage.vdb"), &garbage).unwrap();
    fs::create_dir(p("adir")).unwrap();
    dir
}

/// The cases, by command. Paths are relative to the inputs' directory, where each case runs.
const CASES: &[Case] = &[
    // scene
    case("scene nosuch -o a.obj", 2, "nosuch"),
    case("scene plane -o adir", 2, "adir"),
    case("scene plane --seed -1 -o a.obj", 2, "--seed"),
    case("scene plane -o /proc/a.obj", 1, "/proc"),
    // voxelize
    case("voxelize mesh.obj --res 8 -o mesh.obj", 2, "mesh.obj"),
    case("voxelize mesh.obj --res 8 -o mesh.mtl", 2, "mesh.mtl"),
    case("voxelize mesh.obj --res 0 -o v.nxg", 2, "--res"),
    case("voxelize mesh.obj --res 100000 -o v.nxg", 2, "--res"),
    case("voxelize mesh.obj --rays-per-voxel 1000000000 -o v.nxg", 2, "--rays-per-voxel"),
    case("voxelize nan.obj --res 8 -o v.nxg", 2, "vertex 2"),
    case("voxelize garbage.obj --res 8 -o v.nxg", 2, "garbage.obj"),
    case("voxelize missing.obj --res 8 -o v.nxg", 2, "missing.obj"),
    case("voxelize mesh.obj --res 8 -o /proc/v.nxg", 1, "/proc"),
    // import
    case("import garbage.bin -o i.nxg", 2, "garbage.bin"),
    case("import garbage.npy -o i.nxg", 2, "garbage.npy"),
    case("import trunc.npy -o i.nxg", 2, "trunc.npy"),
    case("import npy/sigma_t.npy -o npy/sigma_t.npy", 2, "sigma_t.npy"),
    case("import npy/sigma_t.npy --export-vol npy/sigma_t.npy -o i.nxg", 2, "sigma_t.npy"),
    case("import npy/sigma_t.npy --gamma garbage.npy -o i.nxg", 2, "garbage.npy"),
    case("import npy/sigma_t.npy -o /proc/i.nxg", 1, "/proc"),
    case("import garbage.vdb -o i.nxg", 2, "not an OpenVDB file"),
    case("import trunc.vdb -o i.nxg", 2, "truncated"),
    case("import nonuniform.vdb -o i.nxg", 2, "ScaleMap"),
    case("import levelset.vdb -o i.nxg", 2, "level set"),
    case("import huge.vdb -o i.nxg", 2, "--max-memory"),
    case("import nan.vdb -o i.nxg", 2, "NaN"),
    case("import int.vdb -o i.nxg", 2, "Tree_int32_5_4_3"),
    case("import fog.vdb --grid smoke -o i.nxg", 2, "--grid smoke"),
    case("import fog.vdb --gamma-grid smoke -o i.nxg", 2, "--gamma-grid smoke"),
    case("import fog.vdb --scale 0 -o i.nxg", 2, "--scale"),
    case("import fog.vdb --scale 1e309 -o i.nxg", 2, "--scale"),
    case("import fog.vdb --scale 1e300 -o i.nxg", 2, "--scale"),
    case("import fog.vdb --gamma npy/sigma_t.npy -o i.nxg", 2, "--gamma-grid"),
    case("import npy/sigma_t.npy --grid density -o i.nxg", 2, "--grid"),
    case("import npy/sigma_t.npy --albedo garbage.npy -o i.nxg", 2, "garbage.npy"),
    case("import fog.vdb -o fog.vdb", 2, "fog.vdb"),
    case("import fog.vdb --max-memory 1K -o i.nxg", 2, "--max-memory"),
    case("transmittance nan.vdb --exp", 2, "nan.vdb"),
    // export
    case("export trunc.nxg --npy out", 2, "trunc.nxg"),
    case("export grid.nxg --mitsuba out --spp 0", 2, "--spp"),
    case("export grid.nxg --npy grid.nxg", 1, "not a directory"),
    case("export grid.nxg --mitsuba out --res 0x0", 2, "--res"),
    case("export grid.nxg --npy /proc/npy", 1, "/proc"),
    case("export grid.nxg --mitsuba /proc/mi", 1, "/proc"),
    case("export trunc.nxg --nanovdb out.nvdb", 2, "trunc.nxg"),
    case("export grid.nxg --nanovdb grid.nxg", 2, "grid.nxg"),
    case("export grid.nxg --nanovdb hard.exr", 2, "hard.exr"),
    case("export grid.nxg --nanovdb link.exr", 2, "link.exr"),
    case("export grid.nxg --nanovdb npy", 2, "npy"),
    case("export grid.nxg --nanovdb keep.png/g.nvdb", 1, "keep.png"),
    case("export grid.nxg --nanovdb /proc/g.nvdb", 1, "/proc"),
    case("export grid.nxg --vdb grid.nxg", 2, "grid.nxg"),
    case("export grid.nxg --vdb link.exr", 2, "link.exr"),
    case("export grid.nxg --vdb npy", 2, "npy"),
    case("export grid.nxg --vdb /proc/g.vdb", 1, "/proc"),
    // fit
    case("fit grid.nxg mesh.obj --model nonexp -o grid.nxg", 2, "grid.nxg"),
    case("fit grid.nxg mesh.obj --model nonexp -o f.nxg --summary mesh.mtl", 2, "mesh.mtl"),
    case("fit grid.nxg mesh.obj --model nonexp -o f.nxg --log link.exr", 2, "link.exr"),
    case("fit grid.nxg moved.obj --model nonexp -o f.nxg", 2, "moved.obj"),
    case("fit grid.nxg mesh.obj --model nonexp -o f.nxg --epochs -1", 2, "--epochs"),
    case("fit grid.nxg mesh.obj --model nonexp -o f.nxg --heldout 100000000000", 2, "--heldout"),
    case("fit grid.nxg mesh.obj --model nonexp -o f.nxg --batch 100000000000", 2, "--batch"),
    case("fit grid.nxg mesh.obj --model nonexp -o f.nxg --jitter-rays 0", 2, "--jitter-rays"),
    case("fit trunc.nxg mesh.obj --model nonexp -o f.nxg", 2, "trunc.nxg"),
    case("fit grid.nxg nan.obj --model nonexp -o f.nxg", 2, "vertex 2"),
    case("fit grid.nxg mesh.obj --model nonexp -o /proc/f.nxg", 1, "/proc"),
    // render
    case("render keep.png -o keep.exr", 2, "keep.png"),
    case("render grid.nxg -o hard.exr", 2, "hard.exr"),
    case("render grid.nxg -o r.exr --stats link.exr", 2, "link.exr"),
    case("render grid.nxg --res 16384x16384 -o r.exr", 2, "--max-memory"),
    case("render grid.nxg --spp 0 -o r.exr", 2, "--spp"),
    case("render grid.nxg --march 0.0001 -o r.exr", 2, "--march"),
    case("render garbage.bin -o r.exr", 2, "garbage.bin"),
    case("render nan.obj -o r.exr", 2, "vertex 2"),
    case("render grid.nxg -o /proc/r.exr", 1, "/proc"),
    // render-transmittance
    case("render-transmittance keep.png -o keep.exr", 2, "keep.png"),
    case("render-transmittance grid.nxg -o link.exr", 2, "link.exr"),
    case("render-transmittance grid.nxg --march 0.0001 -o r.exr", 2, "--march"),
    case(
        "render-transmittance grid.nxg --res 16384x16384 --max-memory 1G -o r.exr",
        2,
        "--max-memory",
    ),
    case("render-transmittance grid.nxg --res 16385x1 -o r.exr", 2, "--res"),
    case("render-transmittance trunc.nxg -o r.exr", 2, "trunc.nxg"),
    case("render-transmittance grid.nxg -o /proc/r.exr", 1, "/proc"),
    // transmittance
    with_stdin("transmittance grid.nxg", "0,0.5,0.5,1,0.5\n", 2, "line 1"),
    with_stdin("transmittance trunc.nxg", "0,0.5,0.5,1,0.5,0.5\n", 2, "trunc.nxg"),
    with_stdin("transmittance grid.nxg --threads 0", "", 2, "--threads"),
    with_stdin("transmittance grid.nxg --march -1", "", 2, "--march"),
    // compare
    case("compare t.exr wide.exr", 2, "wide.exr"),
    case("compare t.exr garbage.exr", 2, "garbage.exr"),
    case("compare t.exr wide.exr --montage -o wide.exr", 2, "wide.exr"),
    case("compare t.exr t.exr -o hard.exr", 2, "hard.exr"),
    case("compare t.exr missing.exr", 2, "missing.exr"),
    case("compare t.exr t.exr -o /proc/d.png", 1, "/proc"),
    case("compare --montage t.exr t.exr -o t.exr", 2, "t.exr"),
    // bench
    case("bench --grid garbage.bin --segments segs.csv", 2, "garbage.bin"),
    case("bench --grid grid.nxg --segments bad.csv", 2, "line 2"),
    case("bench --repeat 0", 2, "--repeat"),
    // kernel
    with_stdin("kernel eval", "0.5\n", 2, "line 1"),
    with_stdin("kernel newton", "0.5,0.5,1000\n", 2, "line 1"),
    with_stdin("kernel nosuch", "", 2, "nosuch"),
    // chart
    case("chart march --grid garbage.bin -o c.png", 2, "garbage.bin"),
    case("chart march --grid grid.nxg -o grid.nxg", 2, "grid.nxg"),
    case("chart inverse -o adir", 2, "adir"),
    case("chart inverse -o /proc/c.png", 1, "/proc"),
    case("chart march --grid grid.nxg --storage f64 -o c.png", 2, "f64"),
    // demo
    case("demo -o grid.nxg", 2, "grid.nxg"),
    case("demo --inputs 0 -o d", 2, "--inputs"),
    case("demo -o /proc/d", 1, "/proc"),
    case("demo --prefilter-res 100000 -o d", 2, "--prefilter-res"),
    case("demo --prefilter-epochs 4000000000 -o d", 2, "--prefilter-epochs"),
    case("chart convergence --epochs 4000000000 -o c.png", 2, "--epochs"),
    case("chart convergence --res 100000 -o c.png", 2, "--res"),
];

#[test]
fn every_command_refuses_hostile_input_and_leaves_everything_as_it_was() {
    let dir = inputs();
    let d = dir.path();
    let mut failures = Vec::new();
    let mut slowest = (Duration::ZERO, "");
    for c in CASES {
        let before = snapshot(d);
        let args: Vec<String> = c.args.split_whitespace().map(str::to_string).collect();
        let (status, stderr, elapsed) = run_bounded(d, &args, c.stdin, REFUSAL_BOUND);
        if elapsed > slowest.0 {
            slowest = (elapsed, c.args);
        }
        let mut wrong = Vec::new();
        match status {
            None => wrong.push(format!("killed after {REFUSAL_BOUND:?}")),
            Some(code) if code != c.status => {
                wrong.push(format!("exit {code}, expected {}", c.status))
            }
            Some(_) => {}
        }
        if !stderr.starts_with("error: ") {
            wrong.push("stderr does not start with 'error: '".to_string());
        }
        if !stderr.contains(c.names) {
            wrong.push(format!("the message does not name {:?}", c.names));
        }
        if stderr.contains("panicked") {
            wrong.push("panicked".to_string());
        }
        let after = snapshot(d);
        if after != before {
            wrong.push(format!("files: {}", differences(&before, &after)));
            // Put the directory back so the cases after this one start from the same inputs.
            for (path, bytes) in &before {
                if after.get(path) != Some(bytes) && !bytes.is_empty() {
                    let _ = fs::write(d.join(path), bytes);
                }
            }
            for path in after.keys().filter(|p| !before.contains_key(*p)) {
                let full = d.join(path);
                let _ = fs::remove_dir_all(&full).or_else(|_| fs::remove_file(&full));
            }
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "`nonexp {}`: {}\n    stderr: {}",
                c.args,
                wrong.join("; "),
                stderr.trim()
            ));
        }
    }
    eprintln!("{} hostile cases; slowest {:?} (`nonexp {}`)", CASES.len(), slowest.0, slowest.1);
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
}

/// Starts `nonexp ARGS` in `dir`, waits until it has worked for `after`, kills it (SIGKILL, no
/// chance to clean up) and returns whether it was still running when killed.
fn kill_after(dir: &Path, args: &[&str], after: Duration) -> bool {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    let running = child.try_wait().unwrap().is_none();
    child.kill().unwrap();
    child.wait().unwrap();
    running
}

#[test]
fn killed_long_runs_leave_no_output_and_their_inputs_intact() {
    let dir = inputs();
    let d = dir.path();
    let long_runs: [&[&str]; 3] = [
        &[
            "fit",
            "grid.nxg",
            "mesh.obj",
            "--model",
            "nonexp",
            "--epochs",
            "1000000",
            "-o",
            "f.nxg",
            "--summary",
            "f.json",
            "--log",
            "f.csv",
        ],
        &[
            "render", "grid.nxg", "--spp", "1000000", "--res", "64x64", "-o", "r.exr", "--stats",
            "r.json",
        ],
        &["voxelize", "other.obj", "--res", "256", "--rays-per-voxel", "4096", "-o", "v.nxg"],
    ];
    for args in long_runs {
        let before = snapshot(d);
        assert!(
            kill_after(d, args, Duration::from_millis(1500)),
            "{args:?} ended before it was killed"
        );
        let after = snapshot(d);
        assert!(after == before, "{args:?}, killed: {}", differences(&before, &after));
    }
}
