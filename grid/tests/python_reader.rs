//! The Python reader of docs/grid-format.md (`tools/read_grid.py`) against files the Rust writer
//! produced: every voxel's slot and every channel value must agree. That check needs python3
//! with numpy, which the README's test command does not: it is ignored there, and `.ci/run`
//! installs numpy and runs it with `--ignored` (a missing numpy then fails it). The check that
//! the document shows the script's reader verbatim always runs.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use nonexp_core::rng::SplitMix64;
use nonexp_grid::dense::npy::read_npy;
use nonexp_grid::format;
use nonexp_grid::{ChannelData, ChannelKind, GridBuilder, SparseGrid, Storage};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

#[test]
fn the_document_shows_the_tested_reader() {
    let script = std::fs::read_to_string(root().join("tools/read_grid.py")).unwrap();
    let begin = "# --- reader: begin ---\n";
    let start = script.find(begin).unwrap() + begin.len();
    let end = script.find("# --- reader: end ---").unwrap();
    let reader = script[start..end].trim_end();
    let doc = std::fs::read_to_string(root().join("docs/grid-format.md")).unwrap();
    let block = format!("```python\n{reader}\n```");
    assert!(
        doc.contains(&block),
        "docs/grid-format.md does not show tools/read_grid.py's reader verbatim"
    );
}

fn python_numpy() -> bool {
    Command::new("python3").args(["-c", "import numpy"]).output().is_ok_and(|o| o.status.success())
}

fn random_grid(n: u32, fill: f64, seed: u64) -> SparseGrid {
    let mut rng = SplitMix64::new(seed);
    let mut b = GridBuilder::new(n).unwrap();
    for k in 0..n {
        for j in 0..n {
            for i in 0..n {
                if rng.next_f64() < fill {
                    b.insert(i, j, k, (0.1 + rng.next_f64() * 5.0) as f32, rng.next_f64() as f32);
                }
            }
        }
    }
    b.build()
}

fn load_npy(path: &Path) -> Vec<f32> {
    let v = read_npy(std::fs::File::open(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    v.values
}

#[test]
#[ignore = "needs python3 with numpy: run by .ci/run after installing numpy"]
fn python_reader_agrees_with_the_grid() {
    assert!(python_numpy(), "python3 with numpy is needed for this test (pip install numpy)");
    let mut extra = random_grid(11, 0.3, 5);
    let occ = extra.occupied_voxels() as usize;
    extra
        .add_channel(ChannelKind::AlbedoG, (0..occ).map(|s| s as f32 / occ as f32).collect())
        .unwrap();
    extra.add_channel(ChannelKind::AlbedoR, vec![0.75; occ]).unwrap();
    // Version 2: the SGGX channels.
    let mut sggx = random_grid(10, 0.3, 6);
    let occ = sggx.occupied_voxels() as usize;
    for (c, kind) in nonexp_grid::SGGX_CHANNELS.into_iter().enumerate() {
        sggx.add_channel(kind, (0..occ).map(|s| ((s + c) % 4) as f32 * 0.25).collect()).unwrap();
    }
    // Version 3: compact storage (half floats, 8- and 16-bit codes).
    let compact_sggx = sggx.clone().with_storage(Storage::Compact).unwrap();
    let compact8_sggx = sggx.clone().with_storage(Storage::Compact8).unwrap();
    let compact_extra = extra.clone().with_storage(Storage::Compact).unwrap();
    let grids = vec![
        ("compact-sggx", compact_sggx),
        ("compact8-sggx", compact8_sggx),
        ("compact-extra", compact_extra),
        ("sggx", sggx),
        ("random", random_grid(19, 0.25, 1)),
        ("empty", GridBuilder::new(12).unwrap().build()),
        ("constant", SparseGrid::from_dense(9, &[3.0; 729], None).unwrap()),
        ("extra", extra),
        ("placed", random_grid(8, 0.5, 3).with_placement([1.5, -2.0, 0.25], 0.375).unwrap()),
    ];
    let dir = tempfile::tempdir().unwrap();
    let script = root().join("tools/read_grid.py");
    for (name, grid) in grids {
        let file = dir.path().join(format!("{name}.nxg"));
        format::save(&grid, &file).unwrap();
        let out = dir.path().join(name);
        std::fs::create_dir(&out).unwrap();
        let o = Command::new("python3").arg(&script).arg(&file).arg(&out).output().unwrap();
        assert!(o.status.success(), "{name}: {}", String::from_utf8_lossy(&o.stderr));
        let summary = String::from_utf8(o.stdout).unwrap();
        let get = |key: &str| -> String {
            summary
                .lines()
                .find_map(|l| l.strip_prefix(&format!("{key}=")))
                .unwrap_or_else(|| panic!("{name}: no {key} in {summary}"))
                .to_string()
        };
        let n = grid.resolution();
        assert_eq!(get("n"), n.to_string(), "{name}");
        assert_eq!(get("occupied"), grid.occupied_voxels().to_string(), "{name}");
        assert_eq!(get("bricks"), grid.bricks().len().to_string(), "{name}");
        let origin: Vec<f32> = get("origin").split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(origin, grid.origin(), "{name}");
        assert_eq!(get("voxel_size").parse::<f32>().unwrap(), grid.voxel_size(), "{name}");

        let slots = load_npy(&out.join("slots.npy"));
        let sigma = load_npy(&out.join("sigma_t.npy"));
        let gamma = load_npy(&out.join("gamma.npy"));
        let extras: Vec<(ChannelKind, &ChannelData, Vec<f32>)> = grid
            .extra_channels()
            .iter()
            .map(|(k, c)| (*k, c, load_npy(&out.join(format!("{}.npy", k.name())))))
            .collect();
        for k in 0..n {
            for j in 0..n {
                for i in 0..n {
                    let idx = (i + n * (j + n * k)) as usize;
                    let slot = grid.slot(i, j, k);
                    assert_eq!(
                        slots[idx],
                        slot.map_or(-1.0, |s| s as f32),
                        "{name} ({i}, {j}, {k})"
                    );
                    let (s, g) = grid.voxel(i, j, k);
                    assert_eq!(sigma[idx], s, "{name} ({i}, {j}, {k})");
                    assert_eq!(
                        gamma[idx],
                        if slot.is_some() { g } else { 0.0 },
                        "{name} ({i}, {j}, {k})"
                    );
                    for (kind, data, values) in &extras {
                        let want = slot.map_or(0.0, |s| data.at(s));
                        assert_eq!(values[idx], want, "{name} {} ({i}, {j}, {k})", kind.name());
                    }
                }
            }
        }
    }
    // A corrupted file is refused by the Python reader too.
    let file = dir.path().join("random.nxg");
    let mut bytes = std::fs::read(&file).unwrap();
    bytes[100] ^= 1;
    std::fs::write(&file, &bytes).unwrap();
    let o = Command::new("python3").arg(&script).arg(&file).output().unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("checksum mismatch"));
}
