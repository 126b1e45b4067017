//! Dense import and export: `.npy` and `.vol` files built byte by byte here (and, when python3
//! with numpy is available, written by numpy itself), their error messages, and
//! [`import_dense`]'s checks.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use nonexp_grid::dense::npy::{read_npy, write_channel, NpyError};
use nonexp_grid::dense::vol::{read_vol, save_vol, write_vol_channels, VolError};
use nonexp_grid::dense::{import_dense, ImportError, Placement};
use nonexp_grid::{ChannelData, ChannelKind, SparseGrid};

/// A `.npy` file: magic, version, header length, the dict padded to a multiple of 64, data.
fn npy_bytes(major: u8, dict: &str, data: &[u8]) -> Vec<u8> {
    let preamble = if major == 1 { 10 } else { 12 };
    let mut header = dict.as_bytes().to_vec();
    while !(preamble + header.len() + 1).is_multiple_of(64) {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut bytes = b"\x93NUMPY".to_vec();
    bytes.extend_from_slice(&[major, 0]);
    if major == 1 {
        bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    } else {
        bytes.extend_from_slice(&(header.len() as u32).to_le_bytes());
    }
    bytes.extend_from_slice(&header);
    bytes.extend_from_slice(data);
    bytes
}

fn f32_le(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn f32_be(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_be_bytes()).collect()
}

fn dict(descr: &str, fortran: bool, shape: &str) -> String {
    let order = if fortran { "True" } else { "False" };
    format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape}, }}")
}

/// 3^3 values, index = x + 3 (y + 3 z), value = 100 z + 10 y + x.
fn ramp3() -> Vec<f32> {
    (0..27).map(|i| (100 * (i / 9) + 10 * (i / 3 % 3) + i % 3) as f32).collect()
}

#[test]
fn npy_float32_in_every_version_and_byte_order() {
    let values = ramp3();
    for major in [1, 2, 3] {
        let bytes = npy_bytes(major, &dict("<f4", false, "(3, 3, 3)"), &f32_le(&values));
        let v = read_npy(bytes.as_slice()).unwrap();
        assert_eq!((v.shape, v.channels, v.placement), ([3, 3, 3], 1, None));
        assert_eq!(v.values, values, "version {major}");
    }
    let bytes = npy_bytes(1, &dict(">f4", false, "(3, 3, 3)"), &f32_be(&values));
    assert_eq!(read_npy(bytes.as_slice()).unwrap().values, values);
}

fn npy_err(bytes: &[u8]) -> String {
    let e: NpyError = read_npy(bytes).unwrap_err();
    e.to_string()
}

#[test]
fn npy_rejections_say_what_is_wrong() {
    let data = f32_le(&ramp3());
    let e = npy_err(&npy_bytes(1, &dict("<f8", false, "(3, 3, 3)"), &[0; 216]));
    assert!(
        e.contains("dtype '<f8' (float64) is not supported") && e.contains("astype('<f4')"),
        "{e}"
    );
    let e = npy_err(&npy_bytes(1, &dict("|u1", false, "(3, 3, 3)"), &[0; 27]));
    assert!(e.contains("'|u1' (uint8)"), "{e}");
    let e = npy_err(&npy_bytes(1, &dict("<f4", true, "(3, 3, 3)"), &data));
    assert!(e.contains("Fortran order"), "{e}");
    let e = npy_err(&npy_bytes(1, &dict("<f4", false, "(9, 3)"), &data));
    assert!(e.contains("shape (9, 3) is not 3-D") && e.contains("(nz, ny, nx)"), "{e}");
    let e = npy_err(&npy_bytes(1, &dict("<f4", false, "(27,)"), &data));
    assert!(e.contains("shape (27,) is not 3-D"), "{e}");
    let e = npy_err(&npy_bytes(1, &dict("<f4", false, "(3, 3, 1, 2)"), &data));
    assert!(e.contains("has 2 channels"), "{e}");
    let e = npy_err(&npy_bytes(1, &dict("<f4", false, "(3, 1, 3, 3, 1)"), &data));
    assert!(e.contains("not 3-D"), "{e}");
    let e = npy_err(&npy_bytes(1, &dict("<f4", false, "(0, 0, 0)"), &[]));
    assert!(e.contains("resolution 0"), "{e}");
    let e = npy_err(&npy_bytes(1, &dict("<f4", false, "(3, 3, 3)"), &data[..100]));
    assert!(
        e.contains("truncated: expected 108 bytes of array data at offset 128, file has 100 there"),
        "{e}"
    );
    let mut long = data.clone();
    long.extend_from_slice(&[0; 5]);
    let e = npy_err(&npy_bytes(1, &dict("<f4", false, "(3, 3, 3)"), &long));
    assert!(e.contains("5 unexpected bytes after the array data"), "{e}");
    let e = npy_err(b"VOL\x03 not numpy");
    assert!(e.contains("not a NumPy .npy file"), "{e}");
    let mut v4 = npy_bytes(1, &dict("<f4", false, "(3, 3, 3)"), &data);
    v4[6] = 4;
    assert!(npy_err(&v4).contains("unsupported .npy format version 4.0"));
    let mut huge = b"\x93NUMPY\x02\x00".to_vec();
    huge.extend_from_slice(&u32::MAX.to_le_bytes());
    assert!(npy_err(&huge).contains("header length 4294967295 exceeds"));
    let e = npy_err(&npy_bytes(1, "{'descr': '<f4', 'shape': (3, 3, 3)}", &data));
    assert!(e.contains("missing key 'fortran_order'"), "{e}");
    let e = npy_err(&npy_bytes(
        1,
        "{'descr': [('x', '<f4')], 'fortran_order': False, 'shape': (3, 3, 3)}",
        &data,
    ));
    assert!(e.contains("structured dtype"), "{e}");
    // Every truncation of a small file is an error, never a panic.
    let full = npy_bytes(1, &dict("<f4", false, "(3, 3, 3)"), &data);
    for len in 0..full.len() {
        assert!(read_npy(&full[..len]).is_err(), "prefix {len}");
    }
}

/// A `.vol` file built byte by byte.
fn vol_bytes(
    version: u8,
    encoding: i32,
    res: [i32; 3],
    channels: i32,
    bbox: [f32; 6],
    data: &[f32],
) -> Vec<u8> {
    let mut bytes = b"VOL".to_vec();
    bytes.push(version);
    for v in [encoding, res[0], res[1], res[2], channels] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    for v in bbox {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    bytes.extend_from_slice(&f32_le(data));
    bytes
}

const UNIT: [f32; 6] = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0];

#[test]
fn vol_hand_made() {
    let values = ramp3();
    let bbox = [-1.0, 2.0, 0.5, 2.0, 5.0, 3.5];
    let v = read_vol(vol_bytes(3, 1, [3, 3, 3], 1, bbox, &values).as_slice()).unwrap();
    assert_eq!(v.shape, [3, 3, 3]);
    assert_eq!(v.values, values);
    assert_eq!(v.placement, Some(Placement { origin: [-1.0, 2.0, 0.5], voxel_size: 1.0 }));

    let err = |bytes: Vec<u8>| -> String {
        let e: VolError = read_vol(bytes.as_slice()).unwrap_err();
        e.to_string()
    };
    assert!(
        err(vol_bytes(2, 1, [3, 3, 3], 1, UNIT, &values)).contains("unsupported .vol version 2")
    );
    assert!(
        err(vol_bytes(3, 2, [3, 3, 3], 1, UNIT, &values)).contains("encoding 2: only 1 (float32)")
    );
    assert!(err(vol_bytes(3, 1, [3, 3, 3], 6, UNIT, &values)).contains("6 channels"));
    // 27 voxels of 1/3 along x but 1/9 along y: not cubes.
    assert!(err(vol_bytes(3, 1, [3, 9, 1], 1, UNIT, &values)).contains("cubic voxels"));
    assert!(
        err(vol_bytes(3, 1, [-3, -3, -3], 1, UNIT, &values)).contains("resolution -3 x -3 x -3")
    );
    let e = err(vol_bytes(3, 1, [3, 3, 3], 1, [0.0, 0.0, 0.0, 1.0, 1.0, 2.0], &values));
    assert!(e.contains("does not give cubic voxels"), "{e}");
    assert!(err(vol_bytes(3, 1, [3, 3, 3], 1, [0.0, 0.0, 0.0, 0.0, 1.0, 1.0], &values))
        .contains("is empty"));
    let e = err(vol_bytes(3, 1, [3, 3, 3], 1, UNIT, &values[..20]));
    assert!(e.contains("expected 108 bytes of voxel data at offset 48, file has 80"), "{e}");
    let mut long = values.clone();
    long.push(1.0);
    assert!(err(vol_bytes(3, 1, [3, 3, 3], 1, UNIT, &long)).contains("4 unexpected bytes"));
    assert!(err(b"NUMPY".to_vec()).contains("not a Mitsuba .vol file"));
    let full = vol_bytes(3, 1, [3, 3, 3], 1, UNIT, &values);
    for len in 0..full.len() {
        assert!(read_vol(&full[..len]).is_err(), "prefix {len}");
    }
}

/// A sphere shell of radius ~n/3 in an n^3 grid, gamma varying with x.
fn shell(n: u32) -> (Vec<f32>, Vec<f32>) {
    let c = n as f32 / 2.0;
    let mut sigma = vec![0.0; (n as usize).pow(3)];
    let mut gamma = vec![f32::NAN; sigma.len()];
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                let idx = (i + n * (j + n * k)) as usize;
                let r = ((i as f32 + 0.5 - c).powi(2)
                    + (j as f32 + 0.5 - c).powi(2)
                    + (k as f32 + 0.5 - c).powi(2))
                .sqrt();
                if (r - n as f32 / 3.0).abs() < 1.0 {
                    sigma[idx] = 1.0 + i as f32;
                    gamma[idx] = i as f32 / n as f32;
                }
            }
        }
    }
    (sigma, gamma)
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

#[test]
fn vol_export_then_import_is_the_dense_sigma() {
    let dir = tempfile::tempdir().unwrap();
    let n = 21;
    let (sigma, gamma) = shell(n);
    for placement in [None, Some(([-3.25f32, 0.5, 100.0], 0.3f32))] {
        let mut grid = SparseGrid::from_dense(n, &sigma, Some(&gamma)).unwrap();
        if let Some((o, s)) = placement {
            grid = grid.with_placement(o, s).unwrap();
        }
        let path = dir.path().join("shell.vol");
        save_vol(&grid, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes.len(), 48 + 4 * (n as usize).pow(3));
        let dense = read_vol(bytes.as_slice()).unwrap();
        assert_eq!(dense.values, sigma);
        let back = import_dense(&path, None).unwrap();
        assert_eq!(back.resolution(), n);
        assert_eq!(back.occupied_voxels(), grid.occupied_voxels());
        assert_eq!(back.sigma_t(), grid.sigma_t());
        assert_eq!(back.gamma(), &ChannelData::Constant(1.0));
        for (a, b) in back.origin().iter().zip(grid.origin()) {
            assert_eq!(*a, b);
        }
        let (got, want) = (back.voxel_size(), grid.voxel_size());
        assert!((got - want).abs() <= 2.0 * f32::EPSILON * want, "{got} vs {want}");
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn import_dense_checks_values_and_shapes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let count = 64;
    let npy = |values: &[f32]| npy_bytes(1, &dict("<f4", false, "(4, 4, 4)"), &f32_le(values));
    let mut sigma = vec![0.0f32; count];
    sigma[1] = 2.0; // (1, 0, 0)
    sigma[4 + 16 * 3] = 0.5; // (0, 1, 3)
    let mut gamma = vec![7.0f32; count]; // out of range, but only read where sigma > 0
    gamma[1] = 0.25;
    gamma[4 + 16 * 3] = 1.0;
    let s = write(d, "sigma.npy", &npy(&sigma));
    let g = write(d, "gamma.NPY", &npy(&gamma));
    let grid = import_dense(&s, Some(&g)).unwrap();
    assert_eq!(grid.occupied_voxels(), 2);
    assert_eq!(grid.voxel(1, 0, 0), (2.0, 0.25));
    assert_eq!(grid.voxel(0, 1, 3), (0.5, 1.0));
    assert_eq!((grid.origin(), grid.voxel_size()), ([0.0; 3], 0.25));
    let exp = import_dense(&s, None).unwrap();
    assert_eq!(exp.gamma(), &ChannelData::Constant(1.0));

    let msg = |e: ImportError| e.to_string();
    let mut bad = sigma.clone();
    bad[2 + 4 * 3 + 16] = f32::NAN; // (2, 3, 1)
    let p = write(d, "nan.npy", &npy(&bad));
    let e = msg(import_dense(&p, None).unwrap_err());
    assert!(
        e.contains(
            "nan.npy: sigma_t at voxel (x, y, z) = (2, 3, 1) (array index [1, 3, 2]) is NaN"
        ),
        "{e}"
    );
    bad[2 + 4 * 3 + 16] = -1.0;
    let p = write(d, "neg.npy", &npy(&bad));
    assert!(msg(import_dense(&p, None).unwrap_err()).contains("is -1: must be finite and >= 0"));
    bad[2 + 4 * 3 + 16] = f32::INFINITY;
    let p = write(d, "inf.npy", &npy(&bad));
    assert!(msg(import_dense(&p, None).unwrap_err()).contains("is inf"));

    let mut bad_gamma = gamma.clone();
    bad_gamma[1] = 1.5;
    let p = write(d, "g15.npy", &npy(&bad_gamma));
    let e = msg(import_dense(&s, Some(&p)).unwrap_err());
    assert!(
        e.contains("g15.npy: gamma at voxel (x, y, z) = (1, 0, 0)")
            && e.contains("is 1.5: outside [0, 1]"),
        "{e}"
    );

    let small =
        write(d, "small.npy", &npy_bytes(1, &dict("<f4", false, "(2, 2, 2)"), &f32_le(&[0.5; 8])));
    let e = msg(import_dense(&s, Some(&small)).unwrap_err());
    assert!(
        e.contains("gamma is 2 x 2 x 2 voxels but sigma_t") && e.contains("is 4 x 4 x 4"),
        "{e}"
    );

    let raw = write(d, "sigma.raw", &npy(&sigma));
    let e = msg(import_dense(&raw, None).unwrap_err());
    assert!(e.contains("sigma.raw: unknown file kind: expected a .npy"), "{e}");
    let e = import_dense(&d.join("missing.npy"), None).unwrap_err();
    assert!(e.io_error().is_some_and(|e| e.kind() == std::io::ErrorKind::NotFound));
    assert!(e.to_string().contains("missing.npy"));
    let f8 = write(d, "f8.npy", &npy_bytes(1, &dict("<f8", false, "(4, 4, 4)"), &[0; 512]));
    let e = msg(import_dense(&f8, None).unwrap_err());
    assert!(e.starts_with(&format!("{}: dtype '<f8'", f8.display())), "{e}");

    // .vol sigma with .npy gamma: the placement comes from the .vol.
    let vol = write(
        d,
        "sigma.vol",
        &vol_bytes(3, 1, [4, 4, 4], 1, [1.0, 1.0, 1.0, 3.0, 3.0, 3.0], &sigma),
    );
    let grid = import_dense(&vol, Some(&g)).unwrap();
    assert_eq!((grid.origin(), grid.voxel_size()), ([1.0; 3], 0.5));
    let other = write(d, "gamma.vol", &vol_bytes(3, 1, [4, 4, 4], 1, UNIT, &gamma));
    let e = msg(import_dense(&vol, Some(&other)).unwrap_err());
    assert!(e.contains("differs from sigma_t's"), "{e}");
}

fn python_numpy() -> bool {
    Command::new("python3").args(["-c", "import numpy"]).output().is_ok_and(|o| o.status.success())
}

/// Needs python3 with numpy, which the README's test command does not: `.ci/run` installs
/// numpy and runs it with `--ignored`, where a missing numpy fails it.
#[test]
#[ignore = "needs python3 with numpy: run by .ci/run after installing numpy"]
fn npy_files_written_by_numpy() {
    assert!(python_numpy(), "python3 with numpy is needed for this test (pip install numpy)");
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let script = r#"
import sys, numpy as np
d = sys.argv[1]
a = (np.arange(5 * 5 * 5, dtype=np.float32).reshape(5, 5, 5) % 7) * np.float32(0.5)
np.save(d + "/c.npy", a)
np.save(d + "/be.npy", a.astype(">f4"))
np.save(d + "/f8.npy", a.astype(np.float64))
np.save(d + "/fortran.npy", np.asfortranarray(a))
np.save(d + "/flat.npy", a.reshape(25, 5))
np.save(d + "/box.npy", np.zeros((4, 5, 5), np.float32))
np.save(d + "/i4.npy", a.astype(np.int32))
np.save(d + "/gamma.npy", np.full((5, 5, 5), 0.25, np.float32))
"#;
    let out = Command::new("python3").args(["-c", script, d.to_str().unwrap()]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // Values by the same formula: index i = x + 5 (y + 5 z), a[z, y, x] = (i % 7) * 0.5.
    let want: Vec<f32> = (0..125).map(|i| (i % 7) as f32 * 0.5).collect();
    let read = |name: &str| read_npy(std::fs::File::open(d.join(name)).unwrap());
    assert_eq!(read("c.npy").unwrap().values, want);
    assert_eq!(read("be.npy").unwrap().values, want);
    assert!(read("f8.npy").unwrap_err().to_string().contains("'<f8' (float64)"));
    assert!(read("i4.npy").unwrap_err().to_string().contains("'<i4' (int32)"));
    assert!(read("fortran.npy").unwrap_err().to_string().contains("Fortran order"));
    assert!(read("flat.npy").unwrap_err().to_string().contains("shape (25, 5) is not 3-D"));
    let boxed = read("box.npy").unwrap();
    assert_eq!((boxed.shape, boxed.channels), ([5, 5, 4], 1));
    let grid = import_dense(&d.join("c.npy"), Some(&d.join("gamma.npy"))).unwrap();
    assert_eq!(grid.occupied_voxels() as usize, want.iter().filter(|&&v| v > 0.0).count());
    assert_eq!(grid.gamma(), &ChannelData::Constant(0.25));
    assert_eq!(grid.voxel(3, 0, 0), (1.5, 0.25));
}

#[test]
fn npy_export_then_import_is_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let n = 13;
    let (sigma, gamma) = shell(n);
    let grid = SparseGrid::from_dense(n, &sigma, Some(&gamma)).unwrap();
    let mut paths = Vec::new();
    for kind in [ChannelKind::SigmaT, ChannelKind::Gamma] {
        let mut bytes = Vec::new();
        write_channel(&grid, kind, &mut bytes).unwrap();
        // NumPy aligns the data to 64 bytes; the header is the one NumPy writes.
        assert_eq!(bytes.len(), 128 + 4 * (n as usize).pow(3));
        assert!(bytes.starts_with(b"\x93NUMPY\x01\x00\x76\x00{'descr': '<f4', 'fortran_order': False, 'shape': (13, 13, 13), }"));
        assert_eq!(bytes[127], b'\n');
        let dense = read_npy(bytes.as_slice()).unwrap();
        // 0 in empty voxels, the voxel's value elsewhere.
        let want: Vec<f32> = match kind {
            ChannelKind::SigmaT => sigma.clone(),
            _ => sigma.iter().zip(&gamma).map(|(&s, &g)| if s > 0.0 { g } else { 0.0 }).collect(),
        };
        assert_eq!(dense.values, want);
        paths.push(write(dir.path(), &format!("{}.npy", kind.name()), &bytes));
    }
    let back = import_dense(&paths[0], Some(&paths[1])).unwrap();
    assert_eq!(back, grid);
}

#[test]
fn vol_with_three_channels() {
    let grid = SparseGrid::from_dense(2, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0], None)
        .unwrap()
        .with_placement([1.0, 2.0, 3.0], 0.5)
        .unwrap();
    let mut bytes = Vec::new();
    write_vol_channels(&grid, &mut bytes, |i, j, k| [i as f32, j as f32, k as f32 + 10.0]).unwrap();
    let word = |at: usize| <[u8; 4]>::try_from(&bytes[at..at + 4]).unwrap();
    let ints: Vec<i32> = (4..24).step_by(4).map(|at| i32::from_le_bytes(word(at))).collect();
    assert_eq!(ints, [1, 2, 2, 2, 3]);
    let floats: Vec<f32> =
        (24..bytes.len()).step_by(4).map(|at| f32::from_le_bytes(word(at))).collect();
    assert_eq!(floats[..6], [1.0, 2.0, 3.0, 2.0, 3.0, 4.0]);
    // x fastest, then y, then z; channels interleaved.
    assert_eq!(floats[6..9], [0.0, 0.0, 10.0]);
    assert_eq!(floats[9..12], [1.0, 0.0, 10.0]);
    assert_eq!(floats[12..15], [0.0, 1.0, 10.0]);
    assert_eq!(floats[6 + 3 * 7..], [1.0, 1.0, 11.0]);
}

/// A box that is not a cube goes into the smallest cube at its corner, with the voxel size
/// and origin its `.vol` box gives; a 3-channel `.vol` is an RGB albedo.
#[test]
fn boxes_and_albedo_volumes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 4 x 2 x 3 voxels (x, y, z) of edge 0.5 from (1, 2, 3); sigma_t = 1 + x + 4 y + 8 z.
    let shape = [4usize, 2, 3];
    let voxels = shape.iter().product::<usize>();
    let sigma: Vec<f32> = (0..voxels).map(|i| 1.0 + i as f32).collect();
    let bbox = [1.0, 2.0, 3.0, 3.0, 3.0, 4.5];
    let res = shape.map(|n| n as i32);
    let sigma_path = d.join("sigma.vol");
    std::fs::write(&sigma_path, vol_bytes(3, 1, res, 1, bbox, &sigma)).unwrap();
    let albedo: Vec<f32> = (0..voxels * 3).map(|i| (i % 3) as f32 * 0.25 + 0.1).collect();
    let albedo_path = d.join("albedo.vol");
    std::fs::write(&albedo_path, vol_bytes(3, 1, res, 3, bbox, &albedo)).unwrap();
    let grid =
        nonexp_grid::dense::import_dense_with(&sigma_path, None, Some(&albedo_path)).unwrap();
    assert_eq!(grid.resolution(), 4);
    assert_eq!(grid.origin(), [1.0, 2.0, 3.0]);
    assert_eq!(grid.voxel_size(), 0.5);
    assert_eq!(grid.occupied_voxels() as usize, voxels);
    for z in 0..3u32 {
        for y in 0..2u32 {
            for x in 0..4u32 {
                let i = (x + 4 * y + 8 * z) as usize;
                assert_eq!(grid.voxel(x, y, z).0, 1.0 + i as f32);
                for (c, kind) in [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB]
                    .into_iter()
                    .enumerate()
                {
                    assert_eq!(grid.value(kind, x, y, z), Some(c as f32 * 0.25 + 0.1));
                }
            }
        }
    }
    assert_eq!(grid.voxel(0, 3, 0).0, 0.0, "the cube beyond the box is empty");
    // A 3-channel volume as sigma_t is refused, naming --albedo.
    let e = nonexp_grid::dense::import_dense(&albedo_path, None).unwrap_err().to_string();
    assert!(e.contains("3 values per voxel") && e.contains("--albedo"), "{e}");
    // An albedo of another shape is refused.
    let other = d.join("other.vol");
    std::fs::write(
        &other,
        vol_bytes(3, 1, [4, 2, 2], 3, [1.0, 2.0, 3.0, 3.0, 3.0, 4.0], &albedo[..48]),
    )
    .unwrap();
    let e = nonexp_grid::dense::import_dense_with(&sigma_path, None, Some(&other))
        .unwrap_err()
        .to_string();
    assert!(e.contains("albedo is 4 x 2 x 2 voxels"), "{e}");
}
