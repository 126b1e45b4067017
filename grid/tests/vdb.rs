//! The `.vdb` reader against files OpenVDB 10 wrote, and against OpenVDB's own dump of each
//! (`tools/make_vdb_fixtures.sh`: `NAME.expect.csv`, read back with `openvdb::io::File`).
#![allow(clippy::unwrap_used, clippy::panic)]

use std::collections::HashMap;
use std::path::PathBuf;

use nonexp_grid::vdb::{import_vdb, VdbOptions};
use nonexp_grid::ChannelKind;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/vdb").join(name)
}

/// OpenVDB's dump: `# key=value` lines, then `i,j,k,value` voxels and `tile,x,y,z,edge,value`
/// tiles (active ones).
struct Expect {
    keys: HashMap<String, String>,
    voxels: Vec<([i32; 3], f64)>,
}

fn expect(name: &str) -> Expect {
    let text = std::fs::read_to_string(fixture(name)).unwrap();
    let mut keys = HashMap::new();
    let mut voxels = Vec::new();
    for line in text.lines() {
        if let Some(kv) = line.strip_prefix("# ") {
            if let Some((k, v)) = kv.split_once('=') {
                keys.insert(k.to_string(), v.to_string());
            }
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f[0] == "tile" {
            let n: Vec<i32> = f[1..5].iter().map(|x| x.parse().unwrap()).collect();
            let v: f64 = f[5].parse().unwrap();
            for z in 0..n[3] {
                for y in 0..n[3] {
                    for x in 0..n[3] {
                        voxels.push(([n[0] + x, n[1] + y, n[2] + z], v));
                    }
                }
            }
        } else if f.len() >= 4 {
            let c = [f[0].parse().unwrap(), f[1].parse().unwrap(), f[2].parse().unwrap()];
            voxels.push((c, f[3].parse().unwrap()));
        }
    }
    Expect { keys, voxels }
}

fn triple<T: std::str::FromStr>(text: &str) -> Vec<T>
where
    T::Err: std::fmt::Debug,
{
    text.split(',').map(|x| x.parse().unwrap()).collect()
}

fn options(grid: Option<&str>) -> VdbOptions<'_> {
    VdbOptions { grid, gamma_grid: None, scale: 1.0, max_voxels: 1 << 32 }
}

/// Every active voxel of OpenVDB's dump has its value at the right place, and nothing else
/// is occupied.
fn check_against_openvdb(file: &str, grid: Option<&str>, expect_file: &str) {
    let bytes = std::fs::read(fixture(file)).unwrap();
    let (sparse, report) = import_vdb(&bytes, &options(grid)).unwrap();
    let e = expect(expect_file);
    let count: u64 = e.keys["active_voxel_count"].parse().unwrap();
    assert_eq!(report.active_voxels, count, "{file}");
    assert_eq!(e.voxels.len() as u64, count, "{expect_file} lists every active voxel");
    let bbox: Vec<i32> = triple(&e.keys["index_bbox"]);
    assert_eq!(report.index_min.to_vec(), bbox[..3].to_vec(), "{file}");
    assert_eq!(report.index_max.to_vec(), bbox[3..].to_vec(), "{file}");
    let h: f64 = e.keys["voxel_size"].parse().unwrap();
    let t: Vec<f64> = triple(&e.keys["translation"]);
    assert_eq!(report.transform.voxel_size, h, "{file}");
    assert_eq!(report.transform.translation.to_vec(), t, "{file}");
    // Our voxel i' = i - base covers origin + [i', i'+1) h: its centre is OpenVDB's index
    // point i, at h i + t.
    let o = sparse.origin();
    let vs = sparse.voxel_size();
    for d in 0..3 {
        let centre = f64::from(o[d]) + 0.5 * f64::from(vs);
        let openvdb = h * f64::from(report.base[d]) + t[d];
        assert!((centre - openvdb).abs() < 1e-6 * (1.0 + openvdb.abs()), "{file}: axis {d}");
    }
    let mut occupied = 0u32;
    for &(c, v) in &e.voxels {
        let local = [0, 1, 2].map(|d| u32::try_from(c[d] - report.base[d]).unwrap());
        let got = sparse.value(ChannelKind::SigmaT, local[0], local[1], local[2]).unwrap_or(0.0);
        assert_eq!(got, v as f32, "{file}: voxel {c:?}");
        if v > 0.0 {
            occupied += 1;
        }
    }
    assert_eq!(sparse.occupied_voxels(), occupied, "{file}: no voxel beyond OpenVDB's active ones");
}

#[test]
fn every_compression_reads_as_openvdb_reads_it() {
    for name in ["fog_blosc", "fog_zip", "fog_none", "fog_mask", "fog_bg", "fog_noclass"] {
        check_against_openvdb(&format!("{name}.vdb"), None, &format!("{name}.expect.csv"));
    }
}

#[test]
fn half_floats_read_as_openvdb_reads_them() {
    check_against_openvdb("fog_half.vdb", None, "fog_half.expect.csv");
}

#[test]
fn active_tiles_become_voxels() {
    check_against_openvdb("tiles.vdb", None, "tiles.expect.csv");
}

#[test]
fn double_grids_and_named_grids() {
    check_against_openvdb("double.vdb", None, "double.expect.csv");
    check_against_openvdb("multi.vdb", None, "multi.density.expect.csv");
    check_against_openvdb("multi.vdb", Some("temperature"), "multi.temperature.expect.csv");
}

#[test]
fn gamma_comes_from_the_gamma_grid_at_each_density_voxel() {
    let bytes = std::fs::read(fixture("gamma.vdb")).unwrap();
    let opts = VdbOptions { gamma_grid: Some("gamma"), ..options(None) };
    let (sparse, report) = import_vdb(&bytes, &opts).unwrap();
    let text = std::fs::read_to_string(fixture("gamma.pairs.expect.csv")).unwrap();
    let mut n = 0;
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let c = [0, 1, 2].map(|d| (f[d] as i32 - report.base[d]) as u32);
        if f[3] > 0.0 {
            assert_eq!(sparse.value(ChannelKind::SigmaT, c[0], c[1], c[2]), Some(f[3] as f32));
            assert_eq!(sparse.value(ChannelKind::Gamma, c[0], c[1], c[2]), Some(f[4] as f32));
            n += 1;
        }
    }
    assert_eq!(sparse.occupied_voxels(), n);
}

fn refusal(file: &str, opts: VdbOptions) -> String {
    let bytes = std::fs::read(fixture(file)).unwrap();
    import_vdb(&bytes, &opts).unwrap_err().to_string()
}

#[test]
fn bad_files_are_refused_with_the_reason() {
    let cases: [(&str, Option<&str>, &str); 11] = [
        ("nonuniform.vdb", None, "scales the axes differently"),
        ("rotated.vdb", None, "rotates"),
        ("vec3.vdb", None, "Tree_vec3s_5_4_3"),
        ("int.vdb", None, "Tree_int32_5_4_3"),
        ("levelset.vdb", None, "level set"),
        ("nan.vdb", None, "[1, 2, 3] is NaN"),
        ("inf.vdb", None, "[1, 2, 3] is inf"),
        ("negative.vdb", None, "is -0.5"),
        ("huge.vdb", None, "active voxels"),
        ("huge_sparse.vdb", None, "10001 voxels"),
        ("empty.vdb", None, "no active voxels"),
    ];
    for (file, grid, needle) in cases {
        let message = refusal(file, options(grid));
        assert!(message.contains(needle), "{file}: {message}");
    }
    let message = refusal("multi.vdb", options(Some("smoke")));
    assert!(
        message.contains("no grid named 'smoke'") && message.contains("'vel' (vec3s)"),
        "{message}"
    );
    let message = refusal("multi.vdb", options(Some("vel")));
    assert!(message.contains("vec3s"), "{message}");
}

#[test]
fn every_truncation_is_an_error_not_a_panic() {
    let bytes = std::fs::read(fixture("fog_blosc.vdb")).unwrap();
    let step = (bytes.len() / 997).max(1);
    for cut in (0..bytes.len()).step_by(step) {
        assert!(import_vdb(&bytes[..cut], &options(None)).is_err(), "cut at {cut}");
    }
}
