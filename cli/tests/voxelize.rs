//! End-to-end tests of `nonexp voxelize`: a cube OBJ with a material, the occupancy against the
//! shell the placement predicts, the written file read back, bad arguments (exit status 2 naming
//! the problem) and the never-overwrite-the-mesh rule. The ignored test measures timings.

mod common;
use common::*;

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{anyhow, ensure, Context, Result};
use nonexp_grid::{ChannelData, ChannelKind, SparseGrid};

/// The unit cube `[0, 1]^3` as six quads, red through `cube.mtl`.
fn write_cube(dir: &Path) -> Result<PathBuf> {
    fs::write(dir.join("cube.mtl"), "newmtl red\nKd 1 0 0\n")?;
    let obj = dir.join("cube.obj");
    fs::write(
        &obj,
        "mtllib cube.mtl\n\
         v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n\
         usemtl red\n\
         f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n",
    )?;
    Ok(obj)
}

/// The value of `key` in the report (the text after the key, trimmed).
fn field<'a>(report: &'a str, key: &str) -> Result<&'a str> {
    report
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .map(str::trim)
        .ok_or_else(|| anyhow!("no {key:?} in {report}"))
}

fn channel(grid: &SparseGrid, kind: ChannelKind) -> Result<&ChannelData> {
    grid.extra_channels()
        .iter()
        .find(|(k, _)| *k == kind)
        .map(|(_, c)| c)
        .ok_or_else(|| anyhow!("no {kind:?} channel"))
}

/// Voxel index of world coordinate `x` on axis `a`, failing if `x` is near a voxel plane.
fn index_of(grid: &SparseGrid, a: usize, x: f64) -> Result<i64> {
    let u = (x - f64::from(grid.origin()[a])) / f64::from(grid.voxel_size());
    ensure!((u - u.round()).abs() > 0.1, "{x} lies on a voxel plane ({u})");
    Ok(u.floor() as i64)
}

#[test]
fn voxelize_writes_the_shell_of_a_cube() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let obj = write_cube(dir.path())?;
    let out = dir.path().join("cube.nxg");
    for n in [16u32, 41] {
        let o = run(&[
            "voxelize",
            s(&obj),
            "--res",
            &n.to_string(),
            "-o",
            s(&out),
            "--rays-per-voxel",
            "32",
        ]);
        ensure!(o.status.success(), "{}", stderr(&o));
        let r = stdout(&o);
        let grid = nonexp_grid::format::load(&out)?;
        ensure!(grid.resolution() == n);
        // The placement holds the cube with a margin, and the faces are mid-voxel: the shell is
        // one voxel thick, side l = voxels spanned by [0, 1].
        let s_vox = f64::from(grid.voxel_size());
        for a in 0..3 {
            let o = f64::from(grid.origin()[a]);
            ensure!(
                o < -0.02 && o + f64::from(n) * s_vox > 1.02,
                "axis {a}: grid [{o}, ..] does not hold the cube with a margin"
            );
        }
        let l = (index_of(&grid, 0, 1.0)? - index_of(&grid, 0, 0.0)? + 1) as u32;
        let expected = l.pow(3) - (l - 2).pow(3);
        ensure!(
            grid.occupied_voxels() == expected,
            "n={n}: {} voxels, shell of side {l} has {expected}",
            grid.occupied_voxels()
        );
        let mid = ((0.5 - f64::from(grid.origin()[0])) / s_vox) as u32;
        ensure!(grid.slot(mid, mid, mid).is_none(), "the inside is filled");

        // A red cube: albedo (1, 0, 0) everywhere, stored once; gamma 1 stored once.
        ensure!(channel(&grid, ChannelKind::AlbedoR)? == &ChannelData::Constant(1.0));
        ensure!(channel(&grid, ChannelKind::AlbedoG)? == &ChannelData::Constant(0.0));
        ensure!(channel(&grid, ChannelKind::AlbedoB)? == &ChannelData::Constant(0.0));
        ensure!(grid.gamma() == &ChannelData::Constant(1.0));
        match grid.sigma_t() {
            ChannelData::PerVoxel(v) => ensure!(
                v.iter().all(|x| x.is_finite() && *x > 0.0),
                "sigma0 not finite and positive"
            ),
            ChannelData::Constant(x) => ensure!(x.is_finite() && *x > 0.0),
            _ => ensure!(false, "sigma_t stored compactly without --storage"),
        }

        // The report.
        let empty = 100.0 * (1.0 - f64::from(expected) / f64::from(n).powi(3));
        ensure!(field(&r, "occupied voxels")? == format!("{expected} ({empty:.3}% empty)"), "{r}");
        ensure!(field(&r, "triangles")? == "12", "{r}");
        ensure!(
            field(&r, "resolution")?
                .starts_with(&format!("{n}^3, voxel size {}", grid.voxel_size())),
            "{r}"
        );
        let bytes = fs::metadata(&out)?.len();
        ensure!(
            field(&r, "file size")? == format!("{bytes} B ({:.3} MB)", bytes as f64 / 1e6),
            "{r}"
        );
        ensure!(
            field(&r, "wall time")?.contains("occupancy")
                && field(&r, "wall time")?.ends_with(" s)"),
            "{r}"
        );
        ensure!(field(&r, "sigma0")?.contains("gamma = 1"), "{r}");
    }
    // Same seed, same file; another seed, other sigma0.
    let a = fs::read(&out)?;
    let o = run(&["voxelize", s(&obj), "--res", "41", "-o", s(&out), "--rays-per-voxel", "32"]);
    ensure!(o.status.success() && fs::read(&out)? == a, "not reproducible");
    let o = run(&[
        "voxelize",
        s(&obj),
        "--res",
        "41",
        "-o",
        s(&out),
        "--rays-per-voxel",
        "32",
        "--seed",
        "2",
    ]);
    ensure!(o.status.success() && fs::read(&out)? != a, "--seed has no effect");
    Ok(())
}

#[test]
fn bad_arguments_exit_with_status_2_and_name_the_problem() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let obj = write_cube(dir.path())?;
    let out = dir.path().join("g.nxg");
    for res in ["0", "300"] {
        let o = run(&["voxelize", s(&obj), "--res", res, "-o", s(&out)]);
        ensure!(o.status.code() == Some(2), "--res {res}: {:?}", o.status);
        let e = stderr(&o);
        ensure!(e.contains("--res") && e.contains("256") && e.contains(res), "--res {res}: {e}");
    }
    for rays in ["0", "4097", "1000000000", "-1"] {
        let o = run(&["voxelize", s(&obj), "--res", "8", "-o", s(&out), "--rays-per-voxel", rays]);
        let e = stderr(&o);
        ensure!(o.status.code() == Some(2), "--rays-per-voxel {rays}: {e}");
        ensure!(e.contains("--rays-per-voxel") && e.contains("1..=4096"), "{rays}: {e}");
    }
    let missing = dir.path().join("none.obj");
    let o = run(&["voxelize", s(&missing), "--res", "8", "-o", s(&out)]);
    ensure!(o.status.code() == Some(2) && stderr(&o).contains("none.obj"), "{}", stderr(&o));
    let o = run(&["voxelize", s(&obj), "--res", "8", "-o", s(dir.path())]);
    ensure!(o.status.code() == Some(2) && stderr(&o).contains("directory"), "{}", stderr(&o));
    ensure!(!out.exists(), "a failed run wrote output");
    Ok(())
}

#[test]
fn the_mesh_is_never_overwritten() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let obj = write_cube(dir.path())?;
    let before = fs::read(&obj)?;
    fs::create_dir(dir.path().join("sub"))?;
    let other_spelling = dir.path().join("sub/../cube.obj");
    for target in [&obj, &other_spelling] {
        let o = run(&["voxelize", s(&obj), "--res", "8", "-o", s(target)]);
        ensure!(o.status.code() == Some(2), "{:?}", o.status);
        ensure!(stderr(&o).contains("refusing to overwrite"), "{}", stderr(&o));
        ensure!(fs::read(&obj)? == before, "the mesh changed");
    }
    // The material library the mesh names is an input too.
    let mtl = dir.path().join("look.mtl");
    fs::write(&mtl, "newmtl red\nKd 1 0 0\n")?;
    let with_mtl = dir.path().join("coloured.obj");
    fs::write(
        &with_mtl,
        format!("mtllib look.mtl\nusemtl red\n{}", String::from_utf8_lossy(&before)),
    )?;
    let o = run(&["voxelize", s(&with_mtl), "--res", "8", "-o", s(&mtl)]);
    ensure!(o.status.code() == Some(2), "{:?}", o.status);
    ensure!(
        stderr(&o).contains("refusing to overwrite") && stderr(&o).contains("material library"),
        "{}",
        stderr(&o)
    );
    ensure!(fs::read_to_string(&mtl)? == "newmtl red\nKd 1 0 0\n", "the material library changed");
    Ok(())
}

/// A UV sphere of radius 0.5 with `rings x segments x 2` triangles, in two materials.
fn write_sphere(dir: &Path, rings: u32, segments: u32) -> Result<PathBuf> {
    use std::fmt::Write as _;
    fs::write(dir.join("sphere.mtl"), "newmtl a\nKd 0.9 0.2 0.1\nnewmtl b\nKd 0.1 0.3 0.9\n")?;
    let mut text = String::from("mtllib sphere.mtl\n");
    for r in 0..=rings {
        let theta = std::f64::consts::PI * f64::from(r) / f64::from(rings);
        for sgm in 0..segments {
            let phi = std::f64::consts::TAU * f64::from(sgm) / f64::from(segments);
            writeln!(
                text,
                "v {} {} {}",
                0.5 * theta.sin() * phi.cos(),
                0.5 * theta.sin() * phi.sin(),
                0.5 * theta.cos()
            )?;
        }
    }
    let v = |r: u32, sgm: u32| r * segments + sgm % segments + 1;
    for r in 0..rings {
        writeln!(text, "usemtl {}", if r % 2 == 0 { "a" } else { "b" })?;
        for sgm in 0..segments {
            writeln!(text, "f {} {} {}", v(r, sgm), v(r + 1, sgm), v(r + 1, sgm + 1))?;
            writeln!(text, "f {} {} {}", v(r, sgm), v(r + 1, sgm + 1), v(r, sgm + 1))?;
        }
    }
    let obj = dir.join("sphere.obj");
    fs::write(&obj, text)?;
    Ok(obj)
}

/// Timings and voxel counts (`cargo test --release -p nonexp-cli --test voxelize -- --ignored
/// --nocapture`).
#[test]
#[ignore = "measurement, takes tens of seconds"]
fn measure_voxelization() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let meshes = [
        ("cube (12 triangles)", write_cube(dir.path())?),
        ("sphere (50,000 triangles)", write_sphere(dir.path(), 125, 200)?),
    ];
    let out = dir.path().join("m.nxg");
    println!("mesh                       n  occupied    empty%   file MB   wall s");
    for (name, obj) in &meshes {
        for n in [64u32, 128, 256] {
            let start = Instant::now();
            let o = run(&["voxelize", s(obj), "--res", &n.to_string(), "-o", s(&out)]);
            let wall = start.elapsed().as_secs_f64();
            ensure!(o.status.success(), "{}", stderr(&o));
            let r = stdout(&o);
            let occupied = field(&r, "occupied voxels")?;
            let file = field(&r, "file size")?;
            println!("{name:<25} {n:>3}  {occupied:<28} {file:<24} {wall:.2}");
            let _ = field(&r, "wall time").context("report")?;
        }
    }
    Ok(())
}
