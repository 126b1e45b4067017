//! End-to-end tests of `nonexp scene`: every scene written through the binary and read back by
//! a small OBJ/MTL reader here (independent of the crate's loader), the Menger sponge's face
//! count against an occupancy grid built here, byte-for-byte determinism, the seed, and bad
//! arguments (exit status 2, a message naming the problem, nothing written).

mod common;
use common::*;

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use anyhow::{ensure, Context, Result};

const NAMES: [&str; 6] = ["plane", "checkerboards", "fractal", "city-building", "city", "trees"];

/// What the OBJ says: vertices, faces (0-based) with the material in force, the `mtllib` name.
struct Obj {
    vertices: Vec<[f64; 3]>,
    faces: Vec<([usize; 3], String)>,
    mtllib: String,
}

fn parse_obj(text: &str) -> Result<Obj> {
    let mut obj = Obj { vertices: Vec::new(), faces: Vec::new(), mtllib: String::new() };
    let mut material = String::new();
    for line in text.lines() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => {
                let c: Vec<f64> = words.map(str::parse).collect::<Result<_, _>>()?;
                ensure!(c.len() == 3, "vertex line {line:?}");
                obj.vertices.push([c[0], c[1], c[2]]);
            }
            Some("f") => {
                let i: Vec<usize> = words.map(str::parse).collect::<Result<_, _>>()?;
                ensure!(i.len() == 3, "face line {line:?} is not a triangle");
                ensure!(
                    i.iter().all(|&k| k >= 1 && k <= obj.vertices.len()),
                    "face {line:?} out of range"
                );
                ensure!(!material.is_empty(), "face before any usemtl");
                obj.faces.push(([i[0] - 1, i[1] - 1, i[2] - 1], material.clone()));
            }
            Some("usemtl") => material = words.next().context("usemtl without a name")?.to_string(),
            Some("mtllib") => {
                obj.mtllib = words.next().context("mtllib without a name")?.to_string()
            }
            _ => {}
        }
    }
    Ok(obj)
}

fn parse_mtl(text: &str) -> Result<BTreeMap<String, [f64; 3]>> {
    let mut out = BTreeMap::new();
    let mut current = None;
    for line in text.lines() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("newmtl") => {
                current = Some(words.next().context("newmtl without a name")?.to_string())
            }
            Some("Kd") => {
                let c: Vec<f64> = words.map(str::parse).collect::<Result<_, _>>()?;
                ensure!(c.len() == 3, "Kd line {line:?}");
                let name = current.clone().context("Kd before newmtl")?;
                ensure!(out.insert(name, [c[0], c[1], c[2]]).is_none(), "material defined twice");
            }
            _ => {}
        }
    }
    Ok(out)
}

/// The number after `key` in the one-line report ("... 12 triangles, ...").
fn count_before(report: &str, key: &str) -> Result<usize> {
    let words: Vec<&str> = report.split_whitespace().collect();
    let at = words
        .iter()
        .position(|w| w.trim_end_matches(',') == key)
        .context(format!("no {key} in {report}"))?;
    Ok(words.get(at.wrapping_sub(1)).context("no count")?.parse()?)
}

fn area(t: [[f64; 3]; 3]) -> f64 {
    let e1 = [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]];
    let e2 = [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]];
    let n = [
        e1[1] * e2[2] - e1[2] * e2[1],
        e1[2] * e2[0] - e1[0] * e2[2],
        e1[0] * e2[1] - e1[1] * e2[0],
    ];
    0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
}

/// Writes scene `name` with `seed` as `dir/NAME.obj` and reads both files back.
fn write_scene(dir: &Path, name: &str, seed: u64) -> Result<(String, Vec<u8>, Vec<u8>)> {
    let obj = dir.join(format!("{name}.obj"));
    let o = run(&["scene", name, "-o", s(&obj), "--seed", &seed.to_string()]);
    ensure!(o.status.success(), "{name}: {}", stderr(&o));
    Ok((stdout(&o), fs::read(&obj)?, fs::read(obj.with_extension("mtl"))?))
}

#[test]
fn every_scene_reads_back_as_it_was_reported() -> Result<()> {
    let dir = tempfile::tempdir()?;
    for name in NAMES {
        let (report, obj_bytes, mtl_bytes) = write_scene(dir.path(), name, 1)?;
        ensure!(report.lines().count() == 1 && report.starts_with(name), "{report}");
        let obj = parse_obj(std::str::from_utf8(&obj_bytes)?)?;
        let mtl = parse_mtl(std::str::from_utf8(&mtl_bytes)?)?;
        ensure!(obj.mtllib == format!("{name}.mtl"), "{name}: mtllib {}", obj.mtllib);
        ensure!(report.contains(&obj.mtllib), "{report}");
        ensure!(count_before(&report, "triangles")? == obj.faces.len(), "{name}: {report}");
        ensure!(count_before(&report, "vertices")? == obj.vertices.len(), "{name}: {report}");
        ensure!(count_before(&report, "materials")? == mtl.len(), "{name}: {report}");
        ensure!(
            obj.vertices.iter().flatten().all(|c| c.is_finite() && c.abs() <= 1.5),
            "{name}: coordinates"
        );
        for (face, material) in &obj.faces {
            let kd = mtl
                .get(material)
                .with_context(|| format!("{name}: usemtl {material} not in the MTL"))?;
            ensure!(kd.iter().all(|c| (0.0..=1.0).contains(c)), "{name}: Kd {kd:?}");
            ensure!(area(face.map(|i| obj.vertices[i])) > 1e-7, "{name}: degenerate face {face:?}");
        }
        // A patterned scene shows more than one colour.
        let used: std::collections::BTreeSet<&String> = obj.faces.iter().map(|(_, m)| m).collect();
        ensure!(name == "plane" || used.len() >= 2, "{name}: {} colours", used.len());
    }
    Ok(())
}

/// Solid cells of the level-3 sponge, from the definition: a cell is removed when, at some
/// scale, it lies in the middle of two of the three axes.
fn sponge_cell(i: usize, j: usize, k: usize) -> bool {
    let (mut i, mut j, mut k) = (i, j, k);
    for _ in 0..3 {
        if [i, j, k].iter().filter(|&&d| d % 3 == 1).count() >= 2 {
            return false;
        }
        (i, j, k) = (i / 3, j / 3, k / 3);
    }
    true
}

#[test]
fn the_fractal_has_exactly_the_exposed_faces_of_the_sponge() -> Result<()> {
    const N: usize = 27;
    let solid = |c: [i64; 3]| {
        c.iter().all(|&v| (0..N as i64).contains(&v))
            && sponge_cell(c[0] as usize, c[1] as usize, c[2] as usize)
    };
    let mut exposed = 0usize;
    for k in 0..N as i64 {
        for j in 0..N as i64 {
            for i in 0..N as i64 {
                if !solid([i, j, k]) {
                    continue;
                }
                for axis in 0..3 {
                    for step in [-1, 1] {
                        let mut nb = [i, j, k];
                        nb[axis] += step;
                        exposed += usize::from(!solid(nb));
                    }
                }
            }
        }
    }
    // Surface area of the unit level-3 sponge, 2 (20/9)^3 + 4 (8/9)^3, in cell faces.
    let closed_form =
        (2.0 * (20.0f64 / 9.0).powi(3) + 4.0 * (8.0f64 / 9.0).powi(3)) * (N * N) as f64;
    ensure!((closed_form - exposed as f64).abs() < 1e-6, "{exposed} vs {closed_form}");

    let dir = tempfile::tempdir()?;
    let (_, obj_bytes, _) = write_scene(dir.path(), "fractal", 1)?;
    let obj = parse_obj(std::str::from_utf8(&obj_bytes)?)?;
    ensure!(
        obj.faces.len() == 2 * exposed,
        "{} triangles, {} exposed cell faces",
        obj.faces.len(),
        exposed
    );
    // Every triangle is half a cell face: area (2/27)^2 / 2 for the sponge filling [-1, 1]^3.
    let half_face = (2.0 / N as f64).powi(2) / 2.0;
    for (face, _) in &obj.faces {
        let a = area(face.map(|i| obj.vertices[i]));
        ensure!((a - half_face).abs() < 1e-5 * half_face, "a triangle of area {a}");
    }
    Ok(())
}

#[test]
fn same_seed_same_bytes_and_the_seed_matters_only_where_documented() -> Result<()> {
    let dir = tempfile::tempdir()?;
    for name in NAMES {
        let a = write_scene(&dir.path().join("a"), name, 1)?;
        let b = write_scene(&dir.path().join("b"), name, 1)?;
        ensure!(a.1 == b.1 && a.2 == b.2, "{name}: two runs differ");
        let c = write_scene(&dir.path().join("c"), name, 7)?;
        let differs = a.1 != c.1;
        ensure!(
            differs == matches!(name, "city" | "trees"),
            "{name}: seed 7 differs from seed 1: {differs}"
        );
    }
    // The default seed is 1.
    let obj = dir.path().join("default/trees.obj");
    let o = run(&["scene", "trees", "-o", s(&obj)]);
    ensure!(o.status.success(), "{}", stderr(&o));
    ensure!(
        fs::read(&obj)? == write_scene(&dir.path().join("a"), "trees", 1)?.1,
        "default seed is not 1"
    );
    Ok(())
}

#[test]
fn unknown_scene_is_exit_2_naming_the_valid_ones() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let obj = dir.path().join("x.obj");
    let o = run(&["scene", "teapot", "-o", s(&obj)]);
    ensure!(o.status.code() == Some(2), "status {:?}", o.status);
    let err = stderr(&o);
    ensure!(err.contains("teapot") && NAMES.iter().all(|n| err.contains(n)), "{err}");
    ensure!(fs::read_dir(dir.path())?.count() == 0, "something was written");
    Ok(())
}

#[test]
fn an_output_directory_is_refused_and_nothing_is_written() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let target = dir.path().join("out.obj");
    fs::create_dir(&target)?;
    let o = run(&["scene", "plane", "-o", s(&target)]);
    ensure!(o.status.code() == Some(2), "status {:?}", o.status);
    ensure!(stderr(&o).contains("directory"), "{}", stderr(&o));
    ensure!(
        fs::read_dir(dir.path())?.count() == 1 && fs::read_dir(&target)?.count() == 0,
        "something was written"
    );
    Ok(())
}

#[test]
fn any_extension_gets_the_mtl_beside_it_and_parents_are_created() -> Result<()> {
    let dir = tempfile::tempdir()?;
    let target = dir.path().join("deep/er/scene.txt");
    let o = run(&["scene", "checkerboards", "-o", s(&target)]);
    ensure!(o.status.success(), "{}", stderr(&o));
    let obj = parse_obj(&fs::read_to_string(&target)?)?;
    ensure!(obj.mtllib == "scene.mtl", "mtllib {}", obj.mtllib);
    ensure!(!parse_mtl(&fs::read_to_string(dir.path().join("deep/er/scene.mtl"))?)?.is_empty());
    let mut names: Vec<_> = fs::read_dir(dir.path().join("deep/er"))?
        .map(|e| e.map(|e| e.file_name()))
        .collect::<Result<_, _>>()?;
    names.sort();
    ensure!(names == ["scene.mtl", "scene.txt"], "{names:?}");
    // An OBJ path ending in .mtl would collide with its own material library.
    let o = run(&["scene", "plane", "-o", s(&dir.path().join("x.mtl"))]);
    ensure!(o.status.code() == Some(2), "status {:?}", o.status);
    Ok(())
}

#[test]
fn help_lists_every_scene_and_the_seed_rule() -> Result<()> {
    let o = run(&["scene", "--help"]);
    ensure!(o.status.success());
    let help = stdout(&o);
    ensure!(NAMES.iter().all(|n| help.contains(n)), "{help}");
    ensure!(help.contains("--seed") && help.contains("ignore"), "{help}");
    Ok(())
}
