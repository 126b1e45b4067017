//! End-to-end tests of `nonexp import`: dense `.npy` files built byte by byte here, the report's
//! numbers against the occupancy the test constructed, the written file read back, bad inputs
//! (exit status 2 and a message naming the problem) and the never-overwrite-an-input rule.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::fs;
use std::path::{Path, PathBuf};

use nonexp_grid::{Brick, ChannelData};

/// A version 1.0 `.npy` file of `descr` with the given shape and raw data.
fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}").into_bytes();
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(&header);
    bytes.extend_from_slice(data);
    bytes
}

fn f32_npy(n: usize, values: &[f32]) -> Vec<u8> {
    assert_eq!(values.len(), n * n * n);
    let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    npy("<f4", &format!("({n}, {n}, {n})"), &data)
}

const N: usize = 20;

/// sigma over 20^3: the 5 x 3 x 2 block at the origin (i < 5, j < 3, k < 2) with sigma = 1 + i,
/// and voxel (19, 19, 19) with sigma = 7. That is 31 voxels in bricks (0,0,0) and (2,2,2) of
/// the 3^3 brick table.
fn sigma() -> Vec<f32> {
    let mut s = vec![0.0f32; N * N * N];
    for k in 0..2 {
        for j in 0..3 {
            for i in 0..5 {
                s[i + N * (j + N * k)] = 1.0 + i as f32;
            }
        }
    }
    s[19 + N * (19 + N * 19)] = 7.0;
    s
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    fs::write(&p, bytes).unwrap();
    p
}

/// The value of `key` in the report (the text after the key, trimmed).
fn field<'a>(report: &'a str, key: &str) -> &'a str {
    report
        .lines()
        .find_map(|l| l.strip_prefix(key))
        .unwrap_or_else(|| panic!("no {key:?} in {report}"))
        .trim()
}

#[test]
fn import_reports_the_known_occupancy() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sigma_path = write(d, "sigma.npy", &f32_npy(N, &sigma()));
    let out = d.join("grid.nxg");
    let o = run(&["import", s(&sigma_path), "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = stdout(&o);
    assert_eq!(field(&r, "resolution"), "20^3 (8000 voxels)");
    // 31 of 8000 occupied: 99.6125 % empty.
    assert_eq!(field(&r, "occupied voxels"), "31 (99.61% empty)");
    assert!(field(&r, "bricks").starts_with("2 of 27 occupied"), "{r}");
    assert_eq!(field(&r, "gamma"), "constant 1 (exponential everywhere)");
    // Payload: 31 sigma values (gamma constant); index: 27 table entries + 2 brick records.
    let index = 27 * 4 + 2 * std::mem::size_of::<Brick>();
    assert_eq!(
        field(&r, "memory"),
        format!("payload 124 B, index {index} B, total {} B", 124 + index)
    );
    // File: header 64 + table 108 + 2 x 84 + sigma (8 + 31 x 4) + gamma constant (8 + 4) + CRC 4.
    let file_len = 64 + 108 + 168 + 132 + 12 + 4;
    assert_eq!(field(&r, "file size"), format!("{file_len} B"));
    assert_eq!(fs::metadata(&out).unwrap().len(), file_len as u64);

    // The file holds the dense input.
    let grid = nonexp_grid::format::load(&out).unwrap();
    let dense = sigma();
    for k in 0..N as u32 {
        for j in 0..N as u32 {
            for i in 0..N as u32 {
                let want = dense[i as usize + N * (j as usize + N * k as usize)];
                assert_eq!(grid.voxel(i, j, k).0, want, "({i}, {j}, {k})");
            }
        }
    }
    assert_eq!((grid.origin(), grid.voxel_size()), ([0.0; 3], 1.0 / 20.0));

    // With a per-voxel gamma (read only where sigma > 0: 9 elsewhere is ignored).
    let mut gamma = vec![9.0f32; N * N * N];
    for (g, s) in gamma.iter_mut().zip(&dense) {
        if *s > 0.0 {
            *g = *s / 10.0;
        }
    }
    let gamma_path = write(d, "gamma.npy", &f32_npy(N, &gamma));
    let vol = d.join("sigma.vol");
    let o = run(&[
        "import",
        s(&sigma_path),
        "--gamma",
        s(&gamma_path),
        "-o",
        s(&out),
        "--export-vol",
        s(&vol),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r = stdout(&o);
    assert_eq!(field(&r, "gamma"), "per voxel");
    assert_eq!(
        field(&r, "memory"),
        format!("payload 248 B, index {index} B, total {} B", 248 + index)
    );
    assert_eq!(field(&r, "file size"), format!("{} B", file_len + 31 * 4 - 4));
    let grid = nonexp_grid::format::load(&out).unwrap();
    assert_eq!(grid.voxel(4, 2, 1), (5.0, 0.5));
    assert!(matches!(grid.gamma(), ChannelData::PerVoxel(v) if v.len() == 31));
    // The .vol is dense: 48-byte header + 8000 floats, and holds sigma.
    let vol_bytes = fs::read(&vol).unwrap();
    assert_eq!(vol_bytes.len(), 48 + 4 * 8000);
    assert_eq!(&vol_bytes[..4], b"VOL\x03");
    let back: Vec<f32> = vol_bytes[48..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(back, dense);
    // ... and imports back to the same grid (sigma only).
    let out2 = d.join("from_vol.nxg");
    let o = run(&["import", s(&vol), "-o", s(&out2)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(field(&stdout(&o), "occupied voxels"), "31 (99.61% empty)");
    assert_eq!(nonexp_grid::format::load(&out2).unwrap().sigma_t(), grid.sigma_t());

    // A constant gamma is stored once.
    let gamma_path = write(d, "g025.npy", &f32_npy(N, &vec![0.25; N * N * N]));
    let o = run(&["import", s(&sigma_path), "--gamma", s(&gamma_path), "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(field(&stdout(&o), "gamma"), "constant 0.25");
}

/// Runs an import expected to fail with exit status `code`; returns stderr.
fn fails(args: &[&str], code: i32) -> String {
    let o = run(args);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {}{}", stdout(&o), stderr(&o));
    assert!(stdout(&o).is_empty());
    stderr(&o)
}

#[test]
fn bad_inputs_exit_2_and_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("out.nxg");
    let o = s(&out);

    let f8 = write(d, "f8.npy", &npy("<f8", "(2, 2, 2)", &[0; 64]));
    let e = fails(&["import", s(&f8), "-o", o], 2);
    assert!(e.contains("f8.npy") && e.contains("'<f8' (float64)") && e.contains("astype"), "{e}");

    let rgb = write(d, "rgb.npy", &npy("<f4", "(2, 2, 2, 3)", &[0; 96]));
    let e = fails(&["import", s(&rgb), "-o", o], 2);
    assert!(
        e.contains("rgb.npy") && e.contains("3 values per voxel") && e.contains("--albedo"),
        "{e}"
    );

    let mut bad = sigma();
    bad[3 + N * (1 + N * 2)] = -2.0;
    let neg = write(d, "neg.npy", &f32_npy(N, &bad));
    let e = fails(&["import", s(&neg), "-o", o], 2);
    assert!(
        e.contains("neg.npy: sigma_t at voxel (x, y, z) = (3, 1, 2)") && e.contains("-2"),
        "{e}"
    );

    let good = write(d, "sigma.npy", &f32_npy(N, &sigma()));
    let mut g = vec![0.5f32; N * N * N];
    g[19 + N * (19 + N * 19)] = 1.25;
    let gamma = write(d, "gamma.npy", &f32_npy(N, &g));
    let e = fails(&["import", s(&good), "--gamma", s(&gamma), "-o", o], 2);
    assert!(
        e.contains("gamma.npy: gamma at voxel (x, y, z) = (19, 19, 19)")
            && e.contains("outside [0, 1]"),
        "{e}"
    );

    let small = write(d, "small.npy", &f32_npy(2, &[0.5; 8]));
    let e = fails(&["import", s(&good), "--gamma", s(&small), "-o", o], 2);
    assert!(
        e.contains("small.npy") && e.contains("2 x 2 x 2") && e.contains("20 x 20 x 20"),
        "{e}"
    );

    let cut = write(d, "cut.npy", &f32_npy(N, &sigma())[..1000]);
    let e = fails(&["import", s(&cut), "-o", o], 2);
    assert!(e.contains("cut.npy: truncated"), "{e}");

    let raw = write(d, "sigma.raw", b"whatever");
    let e = fails(&["import", s(&raw), "-o", o], 2);
    assert!(e.contains("sigma.raw: unknown file kind"), "{e}");

    let e = fails(&["import", s(&d.join("missing.npy")), "-o", o], 2);
    assert!(e.contains("missing.npy: no such file"), "{e}");

    let e = fails(&["import", s(&good)], 2);
    assert!(e.contains("--output"), "{e}");

    // None of the failures wrote anything.
    assert!(!out.exists());
    let names: Vec<_> = fs::read_dir(d).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert!(!names.iter().any(|n| n.to_string_lossy().ends_with(".tmp")), "{names:?}");
}

#[test]
fn inputs_are_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sigma_bytes = f32_npy(N, &sigma());
    let sigma_path = write(d, "sigma.npy", &sigma_bytes);
    let gamma_bytes = f32_npy(N, &vec![0.5; N * N * N]);
    let gamma_path = write(d, "gamma.npy", &gamma_bytes);
    let sp = s(&sigma_path);
    let gp = s(&gamma_path);

    let e = fails(&["import", sp, "-o", sp], 2);
    assert!(e.contains("refusing to overwrite the input file") && e.contains("sigma.npy"), "{e}");
    // The same file under another spelling.
    let other = format!("{}/./sub/../sigma.npy", d.display());
    fs::create_dir(d.join("sub")).unwrap();
    let e = fails(&["import", sp, "-o", &other], 2);
    assert!(e.contains("refusing to overwrite"), "{e}");
    let e = fails(&["import", sp, "--gamma", gp, "-o", gp], 2);
    assert!(e.contains("gamma.npy (GAMMA)"), "{e}");
    let e = fails(&["import", sp, "-o", s(&d.join("x.nxg")), "--export-vol", sp], 2);
    assert!(e.contains("--export-vol"), "{e}");
    #[cfg(unix)]
    {
        let link = d.join("link.nxg");
        std::os::unix::fs::symlink(&sigma_path, &link).unwrap();
        let e = fails(&["import", sp, "-o", s(&link)], 2);
        assert!(e.contains("refusing to overwrite"), "{e}");
        let hard = d.join("hard.nxg");
        fs::hard_link(&gamma_path, &hard).unwrap();
        let e = fails(&["import", sp, "--gamma", gp, "-o", s(&hard)], 2);
        assert!(e.contains("refusing to overwrite"), "{e}");
    }
    assert_eq!(fs::read(&sigma_path).unwrap(), sigma_bytes);
    assert_eq!(fs::read(&gamma_path).unwrap(), gamma_bytes);

    // An existing output is replaced on success and kept on failure.
    let out = d.join("out.nxg");
    fs::write(&out, b"old").unwrap();
    let bad = write(d, "bad.npy", &npy("<f8", "(2, 2, 2)", &[0; 64]));
    fails(&["import", s(&bad), "-o", s(&out)], 2);
    assert_eq!(fs::read(&out).unwrap(), b"old");
    let o = run(&["import", sp, "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(nonexp_grid::format::load(&out).is_ok());
}

#[test]
fn write_failures_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sigma_path = write(d, "sigma.npy", &f32_npy(N, &sigma()));
    // A regular file where the output's parent directory should be.
    let blocker = write(d, "file", b"x");
    let e = fails(&["import", s(&sigma_path), "-o", s(&blocker.join("out.nxg"))], 1);
    assert!(e.starts_with("error:") && e.contains("file"), "{e}");
}

#[test]
fn help_explains_formats() {
    let o = run(&["import", "--help"]);
    assert!(o.status.success());
    let text = stdout(&o);
    for want in [
        ".npy",
        ".vol",
        "float32",
        "(nz, ny, nx)",
        ".vdb",
        "--gamma-grid",
        "cell-centred",
        "gamma",
        "atomically",
        "Exit status",
        "--export-vol",
    ] {
        assert!(text.contains(want), "import --help lacks {want:?}");
    }
    let o = run(&["--help"]);
    assert!(stdout(&o).contains("import"));
}

/// `--storage compact` writes sigma_t as half floats (version 3): the file is the one the
/// library writes for the grid stored so, and values are the nearest halves; a sigma_t beyond
/// the largest half is an input error.
#[test]
fn storage_compact_writes_half_floats() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sigma_path = write(d, "sigma.npy", &f32_npy(N, &sigma()));
    let out = d.join("grid.nxg");
    let o = run(&["import", s(&sigma_path), "-o", s(&out), "--storage", "compact"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = fs::read(&out).unwrap();
    assert_eq!(u32::from_le_bytes(bytes[8..12].try_into().unwrap()), 3);
    let grid = nonexp_grid::format::load(&out).unwrap();
    assert!(matches!(grid.sigma_t(), ChannelData::Half(_)));
    let dense = sigma();
    for c in grid.occupied_coordinates() {
        let want = dense[c[0] as usize + N * (c[1] as usize + N * c[2] as usize)];
        let got = grid.voxel(c[0], c[1], c[2]).0;
        // Half floats keep 11 significant bits.
        assert!((got - want).abs() <= want * 2f32.powi(-11), "{c:?}: {got} vs {want}");
    }
    let mut big = sigma();
    big[0] = 1e5;
    let big_path = write(d, "big.npy", &f32_npy(N, &big));
    let e = fails(&["import", s(&big_path), "-o", s(&out), "--storage", "compact"], 2);
    assert!(e.contains("--storage compact") && e.contains("out of range"), "{e}");
    let o = run(&["import", "--help"]);
    assert!(stdout(&o).contains("compact8"), "import --help lacks the storage choices");
}

/// A box of 6 x 2 x 3 voxels with an RGB albedo, as NumPy arrays: the grid is the 6^3 cube,
/// and the albedo lands on the right voxels (read back through `export --npy`).
#[test]
fn boxes_with_albedo_import() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (nx, ny, nz) = (6usize, 2, 3);
    let sigma: Vec<f32> =
        (0..nx * ny * nz).map(|i| if i % 4 == 0 { 0.0 } else { i as f32 }).collect();
    let data: Vec<u8> = sigma.iter().flat_map(|v| v.to_le_bytes()).collect();
    let s_path = write(d, "box.npy", &npy("<f4", "(3, 2, 6)", &data));
    let albedo: Vec<f32> = (0..nx * ny * nz * 3).map(|i| (i % 7) as f32 / 8.0).collect();
    let data: Vec<u8> = albedo.iter().flat_map(|v| v.to_le_bytes()).collect();
    let a_path = write(d, "albedo.npy", &npy("<f4", "(3, 2, 6, 3)", &data));
    let out = d.join("box.nxg");
    let o = run(&["import", s(&s_path), "--albedo", s(&a_path), "-o", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("resolution       6^3"), "{text}");
    let occupied = sigma.iter().filter(|&&v| v > 0.0).count();
    assert!(text.contains(&format!("occupied voxels  {occupied} ")), "{text}");
    let grid = nonexp_grid::format::load(&out).unwrap();
    assert_eq!(grid.voxel_size(), 1.0 / 6.0);
    for (i, &v) in sigma.iter().enumerate() {
        let (x, y, z) = ((i % nx) as u32, (i / nx % ny) as u32, (i / nx / ny) as u32);
        assert_eq!(grid.voxel(x, y, z).0, v);
        for (c, kind) in [
            nonexp_grid::ChannelKind::AlbedoR,
            nonexp_grid::ChannelKind::AlbedoG,
            nonexp_grid::ChannelKind::AlbedoB,
        ]
        .into_iter()
        .enumerate()
        {
            let want = if v > 0.0 { Some(albedo[i * 3 + c]) } else { None };
            assert_eq!(grid.value(kind, x, y, z), want, "voxel ({x}, {y}, {z}) channel {c}");
        }
    }
}

/// An OpenVDB file end to end: the report names the grid, its transform and the corner, and
/// the grid file holds OpenVDB's active voxels (`fog_blosc.expect.csv`, written by OpenVDB).
#[test]
fn openvdb_files_import() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../grid/tests/fixtures/vdb");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fog.nxg");
    let vdb = fixtures.join("fog_blosc.vdb");
    let o = run(&["import", s(&vdb), "--scale", "2", "-o", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    for want in [
        "openvdb grid     'density' (fog volume), compression blosc + active values",
        "voxel size 0.05, translation (1.5, -2, 0.25)",
        "openvdb index of voxel 0  (-160, -40, -40)",
    ] {
        assert!(text.contains(want), "{want:?} in {text}");
    }
    let grid = nonexp_grid::format::load(&out).unwrap();
    let expect = fs::read_to_string(fixtures.join("fog_blosc.expect.csv")).unwrap();
    let mut n = 0;
    for line in expect.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = line.split(',').collect();
        let c: Vec<i64> = f[..3].iter().map(|v| v.parse().unwrap()).collect();
        let v: f32 = f[3].parse().unwrap();
        let local = [c[0] + 160, c[1] + 40, c[2] + 40].map(|x| x as u32);
        assert_eq!(grid.voxel(local[0], local[1], local[2]).0, 2.0 * v, "{c:?}");
        n += usize::from(v > 0.0);
    }
    assert_eq!(grid.occupied_voxels() as usize, n);
    // The same file on the fly: transmittance reads .vdb directly.
    let o = run_with_input(&["transmittance", s(&vdb), "--exp"], "0,0,0,0,0,0.001\n");
    assert_eq!(stdout(&o).trim(), "1", "a segment outside the fog is clear");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
