//! `nonexp_grid::open` against the format-specific readers: every format opens to the grid its
//! own reader gives, and what cannot be opened is named.
#![allow(clippy::unwrap_used, clippy::panic)]

use std::fs;
use std::path::{Path, PathBuf};

use nonexp_grid::dense::{import_dense, vol};
use nonexp_grid::format::{self, FormatError};
use nonexp_grid::input_file::Problem;
use nonexp_grid::open::{open_vdb, GridFormat};
use nonexp_grid::vdb::{import_vdb, VdbOptions};
use nonexp_grid::{open, open_with, OpenError, OpenOptions, SparseGrid};

fn vdb_fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/vdb").join(name)
}

/// A 4^3 grid with two occupied voxels: sigma_t 2 at (1, 0, 0) and 5 at (3, 2, 1).
fn two_voxels() -> SparseGrid {
    let mut sigma = [0.0_f32; 64];
    sigma[1] = 2.0;
    sigma[3 + 4 * 2 + 16] = 5.0;
    SparseGrid::from_dense(4, &sigma, None).unwrap()
}

fn write(path: &Path, bytes: &[u8]) -> PathBuf {
    fs::write(path, bytes).unwrap();
    path.to_path_buf()
}

#[test]
fn formats_are_chosen_by_extension() {
    let of = |p: &str| GridFormat::of(Path::new(p));
    assert_eq!(of("a.nxg"), GridFormat::Nxg);
    assert_eq!(of("a.NPY"), GridFormat::Npy);
    assert_eq!(of("dir.vdb/a.vol"), GridFormat::Vol);
    assert_eq!(of("a.Vdb"), GridFormat::Vdb);
    assert_eq!(of("a.grid"), GridFormat::Nxg);
    assert_eq!(of("a"), GridFormat::Nxg);
}

#[test]
fn a_grid_file_opens_as_format_load_reads_it() {
    let dir = tempfile::tempdir().unwrap();
    let grid = two_voxels();
    for name in ["g.nxg", "g.grid", "g"] {
        let path = dir.path().join(name);
        format::save(&grid, &path).unwrap();
        let opened = open(&path).unwrap();
        assert_eq!(opened, format::load(&path).unwrap(), "{name}");
        assert_eq!((opened.voxel(1, 0, 0), opened.voxel(3, 2, 1)), ((2.0, 1.0), (5.0, 1.0)));
        assert_eq!(opened.occupied_voxels(), 2);
    }
}

#[test]
fn dense_volumes_open_as_the_importer_reads_them_with_gamma_one() {
    let dir = tempfile::tempdir().unwrap();
    let npy = dir.path().join("s.npy");
    let value = |i, j, k| if (i, j, k) == (3, 2, 1) { 5.0 } else { 0.0 };
    nonexp_grid::dense::npy::write_npy(4, fs::File::create(&npy).unwrap(), value).unwrap();
    let mut bytes = Vec::new();
    vol::write_vol(&two_voxels(), &mut bytes).unwrap();
    let vol = write(&dir.path().join("s.vol"), &bytes);
    for path in [&npy, &vol] {
        let opened = open(path).unwrap();
        assert_eq!(opened, import_dense(path, None).unwrap(), "{}", path.display());
        assert_eq!(opened.voxel(3, 2, 1), (5.0, 1.0), "{}", path.display());
    }
    assert_eq!(open(&npy).unwrap().occupied_voxels(), 1);
    assert_eq!(open(&vol).unwrap().occupied_voxels(), 2);
}

#[test]
fn openvdb_files_open_as_import_vdb_reads_them_with_the_options() {
    let defaults = VdbOptions { grid: None, gamma_grid: None, scale: 1.0, max_voxels: 1 << 32 };
    let path = vdb_fixture("fog_zip.vdb");
    let (expected, _) = import_vdb(&fs::read(&path).unwrap(), &defaults).unwrap();
    assert!(expected.occupied_voxels() > 0);
    assert_eq!(open(&path).unwrap(), expected);

    let path = vdb_fixture("gamma.vdb");
    let chosen = VdbOptions { gamma_grid: Some("gamma"), scale: 3.0, ..defaults };
    let (expected, report) = import_vdb(&fs::read(&path).unwrap(), &chosen).unwrap();
    let options = OpenOptions::new().gamma_grid("gamma").scale(3.0);
    assert_eq!(open_with(&path, &options).unwrap(), expected);
    let (grid, opened_report) = open_vdb(&path, &options).unwrap();
    assert_eq!(grid, expected);
    assert_eq!(opened_report.gamma_grid.as_deref(), Some("gamma"));
    assert_eq!(opened_report.active_voxels, report.active_voxels);
    assert_ne!(open(&path).unwrap(), expected, "the default gamma is 1, not the gamma grid");
}

#[test]
fn missing_files_are_named_whatever_the_extension() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["none.nxg", "none.npy", "none.vol", "none.vdb", "none"] {
        let path = dir.path().join(name);
        let e = open(&path).unwrap_err();
        assert!(matches!(&e, OpenError::File(f) if matches!(f.problem, Problem::Missing)), "{e:?}");
        assert!(e.is_bad_input() && e.path() == path);
        assert!(e.to_string().contains(name) && e.to_string().contains("no such file"), "{e}");
    }
}

#[test]
fn a_file_of_another_kind_is_named_by_the_format_its_extension_says() {
    let dir = tempfile::tempdir().unwrap();
    let text = b"just some text, no grid here\n";
    let e = open(write(&dir.path().join("notes.txt"), text)).unwrap_err();
    assert!(matches!(e, OpenError::Grid { source: FormatError::BadMagic { .. }, .. }), "{e:?}");
    assert!(e.to_string().contains("notes.txt: not a valid nonexp grid file: bad magic"), "{e}");
    let e = open(write(&dir.path().join("g.nxg"), text)).unwrap_err();
    assert!(matches!(e, OpenError::Grid { source: FormatError::BadMagic { .. }, .. }), "{e:?}");

    let e = open(write(&dir.path().join("fog.vdb"), text)).unwrap_err();
    assert!(
        matches!(&e, OpenError::File(f) if matches!(f.problem, Problem::WrongKind(_))),
        "{e:?}"
    );
    assert!(e.to_string().contains("fog.vdb: not an OpenVDB file"), "{e}");

    let e = open(write(&dir.path().join("s.npy"), text)).unwrap_err();
    assert!(matches!(e, OpenError::Dense(_)) && e.is_bad_input(), "{e:?}");
    assert!(e.to_string().contains("s.npy"), "{e}");

    let mut bytes = Vec::new();
    format::write_grid(&two_voxels(), &mut bytes).unwrap();
    let e = open(write(&dir.path().join("grid.vdb"), &bytes)).unwrap_err();
    assert!(e.to_string().contains("not an OpenVDB file"), "a grid file named .vdb: {e}");
}

#[test]
fn directories_and_inputs_over_the_bound_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let e = open(dir.path()).unwrap_err();
    assert!(matches!(&e, OpenError::File(f) if matches!(f.problem, Problem::Directory)), "{e:?}");

    let mut bytes = Vec::new();
    vol::write_vol(&two_voxels(), &mut bytes).unwrap();
    let vol = write(&dir.path().join("s.vol"), &bytes);
    let tight = OpenOptions::new().max_memory(bytes.len() as u64 - 1);
    let e = open_with(&vol, &tight).unwrap_err();
    assert!(e.is_too_large() && e.is_bad_input(), "{e:?}");
    assert!(open_with(&vol, &tight.max_memory(bytes.len() as u64)).is_ok());

    let fog = vdb_fixture("fog_zip.vdb");
    let e = open_with(&fog, &OpenOptions::new().max_memory(1024)).unwrap_err();
    assert!(e.is_too_large(), "{e:?}");
    assert!(open(&fog).is_ok(), "the default bound holds the fixture");
}
