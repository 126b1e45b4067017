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
use std::time::Duration;

use common::{run, run_bounded, s, snapshot, BIN};

/// Longest a refusal may take. Every case below is refused before its work starts; the work
/// itself (a 16384^2 render, a billion rays per voxel) would take minutes to hours.
const REFUSAL_BOUND: Duration = Duration::from_secs(30);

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
    special_inputs(d);
    dir
}

/// Inputs that are not regular files, or not what their names say: a FIFO and links to it
/// under every input extension, links to `/dev/zero`, OBJ files whose material library is one
/// of those, a socket, a large file of another kind, and inputs with coordinates past the
/// world's bound.
fn special_inputs(d: &Path) {
    use std::os::unix::fs::symlink;
    let p = |name: &str| d.join(name);
    let made = Command::new("mkfifo").arg(p("fifo")).status().unwrap();
    assert!(made.success(), "mkfifo");
    for ext in ["nxg", "exr", "npy", "csv", "obj", "mtl", "vdb"] {
        symlink("fifo", p(&format!("fifo.{ext}"))).unwrap();
        symlink("/dev/zero", p(&format!("zero.{ext}"))).unwrap();
    }
    let plane = fs::read_to_string(p("mesh.obj")).unwrap();
    let with_library = |name: &str| {
        plane
            .lines()
            .map(|l| {
                if l.starts_with("mtllib") {
                    format!("mtllib {name}\n")
                } else {
                    format!("{l}\n")
                }
            })
            .collect::<String>()
    };
    fs::write(p("zero_mtl.obj"), with_library("zero.mtl")).unwrap();
    fs::write(p("fifo_mtl.obj"), with_library("fifo.mtl")).unwrap();
    drop(std::os::unix::net::UnixListener::bind(p("sock")).unwrap());
    symlink("sock", p("sock.exr")).unwrap();
    symlink("sock", p("sock.obj")).unwrap();
    // 16 MiB that are not an OpenVDB file: refused from its first bytes, not read whole.
    let big: Vec<u8> = (0u32..1 << 24).map(|i| (i.wrapping_mul(2654435761) >> 11) as u8).collect();
    fs::write(p("big.vdb"), &big).unwrap();
    fs::write(p("big.exr"), &big).unwrap();
    fs::write(p("far.csv"), "0,0,0,3e38,0,0\n").unwrap();
    fs::write(p("empty.csv"), "# x0,y0,z0,x1,y1,z1\n").unwrap();
    fs::write(p("far.obj"), "v 0 0 0\nv 3e38 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    // Within the world's bound, and too large for the BVH's f32 surface areas.
    fs::write(p("vast.obj"), "v 0 0 0\nv 2e19 0 0\nv 0 2e19 0\nf 1 2 3\n").unwrap();
    // A Mitsuba 3 grid volume whose bounding box spans 3e38: finite, and past the world's bound.
    let mut vol = b"VOL\x03".to_vec();
    for v in [1i32, 2, 2, 2, 1] {
        vol.extend_from_slice(&v.to_le_bytes());
    }
    for v in [0.0f32, 0.0, 0.0, 3e38, 3e38, 3e38].into_iter().chain([1.0; 8]) {
        vol.extend_from_slice(&v.to_le_bytes());
    }
    fs::write(p("huge.vol"), vol).unwrap();
    symlink("/dev/full", p("full.png")).unwrap();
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
    // Inputs that are not bounded regular files: refused before a byte is read.
    case("transmittance fifo.nxg", 2, "FIFO"),
    case("render-transmittance zero.nxg -o z.exr", 2, "character device"),
    case("render fifo.nxg -o r.exr", 2, "FIFO"),
    case("compare fifo.exr t.exr", 2, "FIFO"),
    case("compare big.exr t.exr", 2, "not an OpenEXR file"),
    case("import fifo.npy -o i.nxg", 2, "FIFO"),
    case("import zero.vdb -o i.nxg", 2, "character device"),
    case("import big.vdb -o i.nxg", 2, "not an OpenVDB file"),
    case("import fifo.vdb --max-memory 1K -o i.nxg", 2, "FIFO"),
    case("import npy/sigma_t.npy --max-memory 1K -o i.nxg", 2, "--max-memory"),
    case("bench --grid grid.nxg --segments fifo.csv", 2, "FIFO"),
    case("bench --grid zero.nxg --segments segs.csv", 2, "character device"),
    case("export fifo.nxg --npy out", 2, "FIFO"),
    case("fit grid.nxg fifo.obj --model nonexp -o f.nxg", 2, "FIFO"),
    case("voxelize zero.obj --res 8 -o v.nxg", 2, "character device"),
    case("voxelize zero_mtl.obj --res 8 -o v.nxg", 2, "zero.mtl"),
    case("voxelize fifo_mtl.obj --res 8 -o v.nxg", 2, "fifo.mtl"),
    case("render fifo_mtl.obj -o r.exr", 2, "fifo.mtl"),
    // Outputs that are neither files nor streams, or that cannot hold the name.
    case("scene plane -o sock.obj", 2, "socket"),
    case("render-transmittance grid.nxg --res 8x8 -o sock.exr", 2, "socket"),
    case("scene plane -o /dev/null", 2, "/dev/null"),
    case("render-transmittance grid.nxg --res 8x8 -o /dev/full", 2, ".exr"),
    // Several outputs: all or none (full.png is a link to /dev/full).
    case("render grid.nxg --res 8x8 --spp 1 -o full.exr", 1, "No space left"),
    case("render grid.nxg --res 8x8 --spp 1 -o r.exr --stats keep.png/s.json", 1, "keep.png"),
    case("render grid.nxg --res 8x8 --spp 1 -o r.exr --stats adir", 2, "adir"),
    // Finite inputs that would give NaN.
    case("render-transmittance grid.nxg --length 1e39 -o t2.exr", 2, "--length"),
    case("render-transmittance grid.nxg --eye 1e31,0,0 -o t2.exr", 2, "--eye"),
    case("transmittance huge.vol", 2, "origin and voxel size"),
    with_stdin("transmittance grid.nxg", "0,0,0,3e38,0,0\n", 2, "line 1: x1"),
    case("bench --grid grid.nxg --segments far.csv", 2, "line 1: x1"),
    // Exit status 2, naming the input.
    case("voxelize far.obj --res 8 -o v.nxg", 2, "far.obj"),
    case("voxelize vast.obj --res 8 -o v.nxg", 2, "bound of 1e18"),
    case("render vast.obj -o r.exr", 2, "vast.obj"),
    case("render far.obj -o r.exr", 2, "far.obj"),
    case("render grid.nxg --max-memory 99999999T -o r.exr", 2, "16 EiB"),
    case("render grid.nxg --max-memory 0.1 -o r.exr", 2, "at least 1 byte"),
    // Foreign extensions.
    case("import npy/sigma_t.npy -o out.npy", 2, "NumPy array"),
    case("voxelize mesh.obj --res 8 -o v.vdb", 2, "OpenVDB"),
    case("fit grid.nxg mesh.obj --model nonexp -o f.nxg --log f.json", 2, "JSON"),
    case("export grid.nxg --nanovdb g.vdb", 2, "OpenVDB"),
    case("render grid.nxg -o r.exr --stats r.csv", 2, "CSV"),
    case("scene plane -o p.ply", 2, "PLY"),
    // Input that would be ignored.
    case("bench --grid grid.nxg --segments empty.csv", 2, "no segments"),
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
        let r = run_bounded(d, &args, c.stdin, REFUSAL_BOUND);
        let (status, stderr, elapsed) = (r.status, r.stderr, r.elapsed);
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

/// Starts `nonexp ARGS` in `dir`, output discarded, and lets it work for `after`: the run, or
/// None when it had already ended.
fn running_after(dir: &Path, args: &[&str], after: Duration) -> Option<std::process::Child> {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    child.try_wait().unwrap().is_none().then_some(child)
}

/// Starts `nonexp ARGS` in `dir`, waits until it has worked for `after`, kills it (SIGKILL, no
/// chance to clean up) and returns whether it was still running when killed.
fn kill_after(dir: &Path, args: &[&str], after: Duration) -> bool {
    let Some(mut child) = running_after(dir, args, after) else { return false };
    child.kill().unwrap();
    child.wait().unwrap();
    true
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

/// The long-name cases, which need a name longer than a source line should be.
#[test]
fn names_the_file_system_cannot_hold_are_refused_before_the_work() {
    let dir = inputs();
    let d = dir.path();
    let long = format!("{}.exr", "n".repeat(252));
    let before = snapshot(d);
    for args in [
        vec!["render", "grid.nxg", "--res", "8x8", "-o", long.as_str()],
        vec!["render", "grid.nxg", "--res", "8x8", "-o", "r.exr", "--stats", long.as_str()],
        vec!["render-transmittance", "grid.nxg", "--res", "8x8", "-o", long.as_str()],
    ] {
        let args: Vec<String> = args.into_iter().map(str::to_string).collect();
        let r = run_bounded(d, &args, "", REFUSAL_BOUND);
        let (status, stderr, elapsed) = (r.status, r.stderr, r.elapsed);
        assert_eq!(status, Some(2), "{args:?}: {stderr}");
        assert!(stderr.starts_with("error: ") && stderr.contains("256 bytes long"), "{stderr}");
        assert!(elapsed < REFUSAL_BOUND);
        assert_eq!(snapshot(d), before, "{args:?}");
    }
}

/// The kind of file at `path` (not following a link), for checking that outputs leave devices,
/// FIFOs and links what they were.
fn kind(path: &Path) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = fs::symlink_metadata(path).unwrap().file_type();
    match () {
        () if t.is_symlink() => "symlink",
        () if t.is_fifo() => "fifo",
        () if t.is_char_device() => "char device",
        () if t.is_file() => "file",
        () => "other",
    }
}

/// Runs `nonexp ARGS` in `dir` while another thread reads everything from the FIFO `fifo`.
fn run_reading_fifo(dir: &Path, args: &[&str], fifo: &Path) -> (std::process::Output, Vec<u8>) {
    let path = fifo.to_path_buf();
    let reader = std::thread::spawn(move || fs::read(path).unwrap());
    let out = Command::new(BIN).args(args).current_dir(dir).output().unwrap();
    (out, reader.join().unwrap())
}

#[test]
fn outputs_that_are_devices_fifos_or_links_stay_what_they_were() {
    use std::os::unix::fs::symlink;
    let dir = inputs();
    let d = dir.path();
    let ok = |args: &[&str]| {
        let o = Command::new(BIN).args(args).current_dir(d).output().unwrap();
        assert!(o.status.success(), "{args:?}: {}", String::from_utf8_lossy(&o.stderr));
    };
    ok(&["export", "grid.nxg", "--nanovdb", "plain.nvdb"]);
    let plain = fs::read(d.join("plain.nvdb")).unwrap();
    // A FIFO, and a link to one: the reader gets the whole file, the FIFO stays a FIFO.
    Command::new("mkfifo").arg(d.join("out.nvdb")).status().unwrap();
    symlink("out.nvdb", d.join("via.nvdb")).unwrap();
    for name in ["out.nvdb", "via.nvdb"] {
        let (o, read) =
            run_reading_fifo(d, &["export", "grid.nxg", "--nanovdb", name], &d.join(name));
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(
            read == plain,
            "{name}: the reader got {} bytes, not the file's {}",
            read.len(),
            plain.len()
        );
    }
    assert!(kind(&d.join("out.nvdb")).contains("fifo"), "{}", kind(&d.join("out.nvdb")));
    assert!(kind(&d.join("via.nvdb")).contains("symlink"));
    // Character devices are written into, never replaced.
    let o = Command::new(BIN)
        .args(["export", "grid.nxg", "--nanovdb", "/dev/full"])
        .current_dir(d)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("/dev/full") && stderr.contains("No space left"), "{stderr}");
    ok(&["export", "grid.nxg", "--nanovdb", "/dev/null"]);
    for dev in ["/dev/full", "/dev/null"] {
        assert!(kind(Path::new(dev)).contains("char"), "{dev} is now {}", kind(Path::new(dev)));
    }
    // A link to a regular file is written through, atomically; the link stays a link.
    fs::write(d.join("real.nvdb"), b"old").unwrap();
    symlink("real.nvdb", d.join("link.nvdb")).unwrap();
    ok(&["export", "grid.nxg", "--nanovdb", "link.nvdb"]);
    assert!(kind(&d.join("link.nvdb")).contains("symlink"));
    assert!(fs::read(d.join("real.nvdb")).unwrap() == plain);
    let temporaries: Vec<String> = fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".nonexp-"))
        .collect();
    assert!(temporaries.is_empty(), "{temporaries:?}");
}

/// Removes what a run created (files, then their directories).
fn remove_created(dir: &Path, made: &BTreeMap<PathBuf, Vec<u8>>) {
    for path in made.keys().rev() {
        let full = dir.join(path);
        let _ = fs::remove_file(&full).or_else(|_| fs::remove_dir(&full));
    }
}

/// Sends `signal` (by name, to `kill`) to a run of `args` in `dir` after `after`; returns the
/// exit status, or None when the run ended before the signal was sent.
fn signal_after(dir: &Path, args: &[&str], signal: &str, after: Duration) -> Option<i32> {
    let mut child = running_after(dir, args, after)?;
    let sent = Command::new("kill").args([signal, &child.id().to_string()]).status().unwrap();
    assert!(sent.success(), "kill {signal}");
    child.wait().unwrap().code()
}

#[test]
fn sigint_and_sigterm_remove_every_temporary_and_exit_130_and_143() {
    let dir = inputs();
    let d = dir.path();
    // A grid whose export writes tens of megabytes, so that signals land during the writes.
    let big = {
        let n = 160usize;
        let mut npy = b"\x93NUMPY\x01\x00".to_vec();
        let mut header =
            format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({n}, {n}, {n}), }}");
        while (10 + header.len() + 1) % 64 != 0 {
            header.push(' ');
        }
        header.push('\n');
        npy.extend_from_slice(&(header.len() as u16).to_le_bytes());
        npy.extend_from_slice(header.as_bytes());
        for i in 0..n * n * n {
            npy.extend_from_slice(&(1.0 + (i % 7) as f32).to_le_bytes());
        }
        npy
    };
    fs::write(d.join("big.npy"), big).unwrap();
    let made = Command::new(BIN)
        .args(["import", "big.npy", "-o", "big.nxg"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    // Delays in ms; the export's are fractions (in %) of how long it takes whole on this
    // machine, so that the signals land while it writes however fast the machine is.
    let long_runs: [(&[&str], &[u64]); 3] = [
        (
            &[
                "fit", "grid.nxg", "mesh.obj", "--model", "nonexp", "--epochs", "1000000", "-o",
                "f.nxg", "--log", "f.csv",
            ],
            &[1500],
        ),
        (
            &[
                "render", "grid.nxg", "--spp", "1000000", "--res", "64x64", "-o", "r.exr",
                "--stats", "r.json",
            ],
            &[1500],
        ),
        (
            &["export", "big.nxg", "--npy", "out", "--nanovdb", "big.nvdb", "--vdb", "big.vdb"],
            &[10, 30, 50, 70],
        ),
    ];
    // What each run leaves when it completes, to tell a whole set of outputs from a part, and
    // how long it takes.
    let complete = |args: &[&str]| -> (BTreeMap<PathBuf, Vec<u8>>, Duration) {
        let before = snapshot(d);
        if args[0] != "export" {
            return (BTreeMap::new(), Duration::ZERO);
        }
        let start = std::time::Instant::now();
        let o = Command::new(BIN).args(args).current_dir(d).output().unwrap();
        let took = start.elapsed();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let after = snapshot(d);
        let made: BTreeMap<PathBuf, Vec<u8>> =
            after.into_iter().filter(|(p, _)| !before.contains_key(p)).collect();
        remove_created(d, &made);
        (made, took)
    };
    let mut interrupted = 0;
    for (args, delays) in long_runs {
        let (whole, took) = complete(args);
        for (signal, status) in [("-INT", 130), ("-TERM", 143)] {
            for &delay in delays {
                let ms =
                    if whole.is_empty() { delay } else { took.as_millis() as u64 * delay / 100 };
                let before = snapshot(d);
                let code = signal_after(d, args, signal, Duration::from_millis(ms));
                let after = snapshot(d);
                let made: BTreeMap<PathBuf, Vec<u8>> =
                    after.into_iter().filter(|(p, _)| !before.contains_key(p)).collect();
                let what = format!("{args:?} {signal} after {ms} ms (exit {code:?})");
                assert!(
                    made.is_empty() || (!whole.is_empty() && made == whole),
                    "{what}: a partial set of outputs: {:?}",
                    made.keys().collect::<Vec<_>>()
                );
                match code {
                    // Signalled during the commit: the commit ends, whole.
                    Some(0) | None => assert!(made == whole, "{what}"),
                    Some(c) => {
                        assert_eq!(c, status, "{what}");
                        interrupted += 1;
                    }
                }
                remove_created(d, &made);
            }
        }
    }
    assert!(interrupted >= 8, "only {interrupted} runs were still going when signalled");
}

#[test]
fn concurrent_runs_writing_the_same_names_leave_one_runs_outputs() {
    let dir = inputs();
    let d = dir.path();
    let render = |seed: &str, out: &str| -> Vec<String> {
        [
            "render",
            "grid.nxg",
            "--res",
            "32x32",
            "--spp",
            "64",
            "--seed",
            seed,
            "-o",
            out,
            "--stats",
            &out.replace(".exr", ".json"),
        ]
        .map(str::to_string)
        .to_vec()
    };
    // Each seed's outputs alone, to tell the sets apart.
    let mut alone = Vec::new();
    for seed in ["1", "2"] {
        let out = format!("alone{seed}.exr");
        let o = Command::new(BIN).args(render(seed, &out)).current_dir(d).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        alone.push((
            fs::read(d.join(&out)).unwrap(),
            fs::read(d.join(out.replace(".exr", ".png"))).unwrap(),
        ));
    }
    for trial in 0..6 {
        let children: Vec<_> = ["1", "2"]
            .map(|seed| {
                Command::new(BIN)
                    .args(render(seed, "r.exr"))
                    .current_dir(d)
                    .stdout(Stdio::null())
                    .spawn()
                    .unwrap()
            })
            .into_iter()
            .collect();
        for mut c in children {
            assert!(c.wait().unwrap().success());
        }
        let exr = fs::read(d.join("r.exr")).unwrap();
        let png = fs::read(d.join("r.png")).unwrap();
        let json: serde_json::Value =
            serde_json::from_slice(&fs::read(d.join("r.json")).unwrap()).unwrap();
        let seed = json["seed"].as_u64().unwrap() as usize;
        assert!(seed == 1 || seed == 2, "{json}");
        assert!(
            exr == alone[seed - 1].0,
            "trial {trial}: the EXR is not seed {seed}'s, as the JSON is"
        );
        assert!(
            png == alone[seed - 1].1,
            "trial {trial}: the PNG is not seed {seed}'s, as the JSON is"
        );
    }
}

/// Runs `nonexp ARGS` under `sh` with `redirect` applied to its standard output.
fn run_with_stdout(args: &str, redirect: &str, stdin: &str) -> std::process::Output {
    let script = format!("exec \"$0\" {args} {redirect}");
    let mut child = Command::new("sh")
        .args(["-c", &script, BIN])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    {
        use std::io::Write;
        let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    }
    child.wait_with_output().unwrap()
}

#[test]
fn results_lost_on_stdout_are_exit_status_1() {
    let dir = inputs();
    let grid = dir.path().join("grid.nxg");
    let grid = grid.to_str().unwrap();
    for (args, stdin) in [
        ("kernel eval".to_string(), "0.5,0.5\n"),
        ("kernel inverse".to_string(), "0.5,0.5\n"),
        (format!("transmittance {grid}"), "0,0.5,0.5,1,0.5,0.5\n"),
        ("scene plane -o ".to_string() + dir.path().join("s.obj").to_str().unwrap(), ""),
    ] {
        for (redirect, names) in
            [(">&-", "standard output is closed"), (">/dev/full", "No space left")]
        {
            let o = run_with_stdout(&args, redirect, stdin);
            let stderr = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(1), "{args} {redirect}: {stderr}");
            assert!(
                stderr.starts_with("error: ") && stderr.contains(names),
                "{args} {redirect}: {stderr}"
            );
        }
    }
}

#[test]
fn ignored_input_is_said_by_name() {
    let dir = inputs();
    let d = dir.path();
    let o = Command::new(BIN)
        .args(["render", "grid.nxg", "--res", "8x8", "--spp", "4", "-o", "rgb.exr"])
        .current_dir(d)
        .output()
        .unwrap();
    assert!(o.status.success());
    let o =
        Command::new(BIN).args(["compare", "t.exr", "rgb.exr"]).current_dir(d).output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains(
            "warning: t.exr has one channel (Y) and rgb.exr has three channels (R, G, B)"
        ),
        "{stderr}"
    );
    let o = Command::new(BIN)
        .args([
            "render", "mesh.obj", "--res", "8x8", "--spp", "1", "--exp", "--march", "0.5", "-o",
            "m.exr",
        ])
        .current_dir(d)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("mesh.obj: --exp, --march apply to grids only; a mesh ignores them"),
        "{stderr}"
    );
    let o = Command::new(BIN).args(["compare", "t.exr", "t.exr"]).current_dir(d).output().unwrap();
    assert!(o.status.success() && o.stderr.is_empty(), "{}", String::from_utf8_lossy(&o.stderr));
}
