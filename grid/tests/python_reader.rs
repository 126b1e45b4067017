//! The Python reader of docs/grid-format.md (`tools/read_grid.py`) against files the Rust writer
//! produced: every voxel's slot, every split and every payload slot's channel values must agree.
//! That check needs python3 with numpy, which the README's test command does not: it is ignored
//! there, and `.ci/run` installs numpy and runs it with `--ignored` (a missing numpy then fails
//! it). The check that the document shows the script's reader verbatim always runs.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

use nonexp_core::rng::SplitMix64;
use nonexp_grid::dense::npy::{parse_header, read_npy, NpyHeader};
use nonexp_grid::format;
use nonexp_grid::{ChannelData, ChannelKind, GridBuilder, SparseGrid, SplitPlane, Storage};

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

/// An `.npy` file of any dtype and shape (`read_npy` takes only volumes): its header and data.
fn load_npy_raw(path: &Path) -> (NpyHeader, Vec<u8>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00", "{}", path.display());
    let end = 10 + usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    let header = parse_header(&bytes[10..end]).unwrap();
    (header, bytes[end..].to_vec())
}

/// A float32 array of `shape` from an `.npy` file.
fn load_f32(path: &Path, shape: &[u64]) -> Vec<f32> {
    let (header, data) = load_npy_raw(path);
    assert_eq!(
        (header.descr.as_str(), header.shape.as_slice()),
        ("<f4", shape),
        "{}",
        path.display()
    );
    data.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect()
}

/// A version 4 grid: a third of the voxels split (one plane through lattice points of
/// `parts.npy`, so a point on the plane is checked), each second part with values of its own.
fn split_grid() -> SparseGrid {
    let grid = random_grid(13, 0.3, 7);
    let occ = grid.occupied_voxels();
    let mut rng = SplitMix64::new(8);
    let mut unit = move || rng.next_f64() as f32;
    let mut list: Vec<(u32, SplitPlane)> = (0..occ)
        .filter(|s| s % 3 == 1)
        .map(|s| {
            let normal = [unit() * 2.0 - 1.0, unit() * 2.0 - 1.0, unit() * 2.0 - 1.0];
            (s, SplitPlane { normal, offset: unit() - 0.5 })
        })
        .rev()
        .collect();
    list.push((0, SplitPlane { normal: [0.0, 0.0, 1.0], offset: 0.5 }));
    let mut g = grid.split(list).unwrap();
    let m = g.payload_slots() as usize;
    assert!(m > occ as usize + 1);
    let sigma = (0..m).map(|s| 0.1 + (s % 7) as f32 * 0.5).collect();
    g.set_channel(ChannelKind::SigmaT, sigma).unwrap();
    g.set_channel(ChannelKind::Gamma, (0..m).map(|s| (s % 5) as f32 * 0.25).collect()).unwrap();
    g.add_channel(ChannelKind::AlbedoB, (0..m).map(|s| (s % 11) as f32 / 10.0).collect()).unwrap();
    g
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
    // Version 4: split voxels, at f32 and compact.
    let split = split_grid();
    let compact_split = split.clone().with_storage(Storage::Compact8).unwrap();
    // Version 5: the scene bounds, with and without splits.
    let bounds = Some(nonexp_grid::SceneBounds { lo: [-0.5, 0.125, 0.0], hi: [0.75, 1.5, 0.3] });
    let bounded = random_grid(9, 0.4, 7).with_scene_bounds(bounds).unwrap();
    let bounded_split = split.clone().with_scene_bounds(bounds).unwrap();
    let grids = vec![
        ("bounded", bounded),
        ("bounded-split", bounded_split),
        ("split", split),
        ("compact-split", compact_split),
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
        // Version 5 exactly when the scene bounds are kept, else 4 when voxels are split.
        let version = u32::from_le_bytes(std::fs::read(&file).unwrap()[8..12].try_into().unwrap());
        let expected = match (grid.scene_bounds(), grid.splits().is_empty()) {
            (Some(_), _) => Some(5),
            (None, false) => Some(4),
            (None, true) => None,
        };
        match expected {
            Some(v) => assert_eq!(version, v, "{name}"),
            None => assert!(version < 4, "{name}: version {version}"),
        }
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
        let kept = summary.lines().find_map(|l| l.strip_prefix("scene_bounds="));
        let kept: Option<Vec<f32>> =
            kept.map(|b| b.split(',').map(|c| c.parse().unwrap()).collect());
        let written = grid.scene_bounds().map(|b| [b.lo, b.hi].concat());
        assert_eq!(kept, written, "{name}");
        let mut kinds: Vec<&str> = grid.channel_kinds().iter().map(|k| k.name()).collect();
        kinds.sort_unstable();
        assert_eq!(get("channels"), kinds.join(","), "{name}");

        // The splits, and every channel at every payload slot (second parts included).
        let splits = grid.splits();
        assert_eq!(get("splits"), splits.len().to_string(), "{name}");
        let (header, records) = load_npy_raw(&out.join("splits.npy"));
        assert_eq!(header.shape, [u64::from(splits.len())], "{name}");
        let word = |r: &[u8], at: usize| u32::from_le_bytes(r[at..at + 4].try_into().unwrap());
        let read: Vec<(u32, SplitPlane)> = records
            .chunks_exact(20)
            .map(|r| {
                let f = |at| f32::from_bits(word(r, at));
                (word(r, 0), SplitPlane { normal: [f(4), f(8), f(12)], offset: f(16) })
            })
            .collect();
        let want: Vec<(u32, SplitPlane)> =
            splits.primary().iter().copied().zip(splits.planes().iter().copied()).collect();
        assert_eq!(read, want, "{name}");
        let m = grid.payload_slots();
        for kind in grid.channel_kinds() {
            let file = out.join(format!("{}.payload.npy", kind.name()));
            let values = load_f32(&file, &[u64::from(m)]);
            let data = grid.channel(kind).unwrap();
            for (s, &v) in values.iter().enumerate() {
                assert_eq!(v, data.at(s as u32), "{name} {} slot {s}", kind.name());
            }
        }
        // Which part holds a point: the 5^3 lattice of quarters in every split voxel.
        let occ = grid.occupied_voxels();
        let parts = load_f32(&out.join("parts.npy"), &[u64::from(splits.len()), 125]);
        for (&slot, row) in splits.primary().iter().zip(parts.chunks_exact(125)) {
            for (p, &got) in row.iter().enumerate() {
                let u = [p % 5, p / 5 % 5, p / 25].map(|q| q as f32 / 4.0);
                let want = splits.part_at(slot, occ, u);
                assert_eq!(got, want as f32, "{name} slot {slot} at {u:?}");
            }
        }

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
