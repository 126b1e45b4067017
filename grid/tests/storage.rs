//! Compact channel storage: what a compact file holds back is the value quantised as the format
//! says, computed here independently of the code under test, and damaged compact channels are
//! refused by name.
#![allow(clippy::unwrap_used, clippy::panic)]

use nonexp_grid::format::{decode, write_grid, FormatError};
use nonexp_grid::{ChannelData, ChannelKind, GridBuilder, SparseGrid, Storage};

/// `sigma_t` values and the binary16 values nearest to them, by hand: `1/3 = 1.0101010101b
/// x 2^-2`, `0.1 = 0x2e66`, the largest half, a subnormal (`168 x 2^-24`), and two values below
/// the smallest half (`3e-8` rounds up to `2^-24`; `1e-9` would round to 0 and is kept occupied
/// at `2^-24`).
const SIGMA: [(f32, f32); 7] = [
    (1.0 / 3.0, 1365.0 / 4096.0),
    (0.1, 819.0 / 8192.0),
    (65504.0, 65504.0),
    (1e-5, 168.0 / 16_777_216.0),
    (3e-8, 1.0 / 16_777_216.0),
    (1e-9, 1.0 / 16_777_216.0),
    (1000.1, 1000.0),
];
const GAMMA: [f32; 7] = [0.0, 0.2, 0.5, 1.0 / 3.0, 0.9999, 1.0, 0.7];

/// A 2^3 grid whose first seven voxels hold [`SIGMA`] and [`GAMMA`] and albedo red.
fn grid() -> SparseGrid {
    let mut b = GridBuilder::new(2).unwrap();
    for (v, (&(s, _), &g)) in SIGMA.iter().zip(&GAMMA).enumerate() {
        let v = v as u32;
        b.insert(v & 1, v >> 1 & 1, v >> 2, s, g);
    }
    let mut grid = b.build();
    grid.add_channel(ChannelKind::AlbedoR, GAMMA.iter().map(|g| 1.0 - g).collect()).unwrap();
    grid
}

fn bytes(grid: &SparseGrid) -> Vec<u8> {
    let mut out = Vec::new();
    write_grid(grid, &mut out).unwrap();
    out
}

fn fix_crc(b: &mut [u8]) {
    let end = b.len() - 4;
    let crc = crc32fast::hash(&b[..end]);
    b[end..].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn compact_values_are_the_quantised_values() {
    let compact = grid().with_storage(Storage::Compact).unwrap();
    let file = bytes(&compact);
    assert_eq!(u32::from_le_bytes(file[8..12].try_into().unwrap()), 3);
    let back = decode(&file).unwrap();
    assert_eq!(back, compact);
    for (v, (&(_, s), &g)) in SIGMA.iter().zip(&GAMMA).enumerate() {
        let v = v as u32;
        let (i, j, k) = (v & 1, v >> 1 & 1, v >> 2);
        let q = (g * 255.0).round() / 255.0;
        assert_eq!(back.voxel(i, j, k), (s, q), "voxel {v}");
        let albedo = ((1.0 - g) * 255.0).round() / 255.0;
        assert_eq!(back.value(ChannelKind::AlbedoR, i, j, k), Some(albedo), "voxel {v}");
    }
    assert!(matches!(back.sigma_t(), ChannelData::Half(_)));
    assert!(matches!(back.gamma(), ChannelData::Unorm8 { lo: 0.0, hi: 1.0, .. }));
    // 2 + 1 + 1 bytes per voxel instead of 12.
    assert_eq!(back.memory().payload_bytes, 7 * 4);
    assert_eq!(back.bytes_per_voxel_visit(), 3);
}

#[test]
fn back_to_f32_keeps_the_quantised_values_and_converting_twice_changes_nothing() {
    let compact = grid().with_storage(Storage::Compact).unwrap();
    let again = compact.clone().with_storage(Storage::Compact).unwrap();
    assert_eq!(again, compact);
    let full = compact.clone().with_storage(Storage::F32).unwrap();
    assert!(matches!(full.sigma_t(), ChannelData::PerVoxel(_)));
    assert_eq!(u32::from_le_bytes(bytes(&full)[8..12].try_into().unwrap()), 1);
    for v in 0..7u32 {
        let (i, j, k) = (v & 1, v >> 1 & 1, v >> 2);
        assert_eq!(full.voxel(i, j, k), compact.voxel(i, j, k));
    }
}

#[test]
fn sggx_codes_span_the_channel_range() {
    let mut g = grid();
    let m: Vec<f32> = (0..7).map(|i| -0.5 + i as f32 / 6.0).collect();
    for kind in nonexp_grid::SGGX_CHANNELS {
        let values = if kind.code() <= 7 { m.iter().map(|x| x + 0.5).collect() } else { m.clone() };
        g.add_channel(kind, values).unwrap();
    }
    for (storage, top) in [(Storage::Compact, 65535.0f32), (Storage::Compact8, 255.0)] {
        let back = decode(&bytes(&g.clone().with_storage(storage).unwrap())).unwrap();
        let xy = back.channel(ChannelKind::SggxXy).unwrap();
        for (slot, &x) in m.iter().enumerate() {
            // lo = -0.5, hi = 0.5 + 1e-8ish: the values' own min and max.
            let (lo, hi) = (m[0], m[6]);
            let q = ((x - lo) / (hi - lo) * top).round();
            let want = lo + (hi - lo) * (q / top);
            assert_eq!(xy.at(slot as u32), want, "{storage} slot {slot}");
        }
    }
}

#[test]
fn a_sigma_above_the_largest_half_is_refused() {
    let mut b = GridBuilder::new(2).unwrap();
    b.insert(0, 0, 0, 1.0, 1.0);
    b.insert(1, 0, 0, 70000.0, 0.5);
    let e = b.build().with_storage(Storage::Compact).unwrap_err().to_string();
    assert!(e.contains("sigma_t[1] = 70000 is out of range"), "{e}");
}

/// Offsets in the file of `grid()` stored compactly: one brick, so channels start at
/// `64 + 4 + 84`; sigma_t holds 7 halves, gamma then has its range and 7 codes.
const SIGMA_AT: usize = 152;
const GAMMA_AT: usize = SIGMA_AT + 8 + 14;

type Edit<'a> = Box<dyn FnOnce(&mut Vec<u8>) + 'a>;

fn corrupt(edit: impl FnOnce(&mut Vec<u8>)) -> String {
    let mut b = bytes(&grid().with_storage(Storage::Compact).unwrap());
    edit(&mut b);
    fix_crc(&mut b);
    match decode(&b) {
        Ok(_) => panic!("edit accepted"),
        Err(FormatError::ChecksumMismatch { .. }) => panic!("checksum not fixed"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn damaged_compact_channels_are_refused_by_name() {
    // The layout the offsets assume.
    let b = bytes(&grid().with_storage(Storage::Compact).unwrap());
    assert_eq!(&b[SIGMA_AT..SIGMA_AT + 8], &[0, 0, 0, 0, 4, 0, 0, 0]);
    assert_eq!(&b[GAMMA_AT..GAMMA_AT + 8], &[1, 0, 0, 0, 2, 0, 0, 0]);
    let put_f32 =
        |b: &mut Vec<u8>, at: usize, v: f32| b[at..at + 4].copy_from_slice(&v.to_le_bytes());
    let cases: Vec<(Edit<'_>, &str)> = vec![
        (Box::new(|b| put_f32(b, GAMMA_AT + 8, f32::NAN)), "gamma code range [NaN, 1]"),
        (Box::new(|b| put_f32(b, GAMMA_AT + 12, f32::INFINITY)), "gamma code range [0, inf]"),
        (Box::new(|b| put_f32(b, GAMMA_AT + 8, 2.0)), "must be finite with lo <= hi"),
        // Codes over [0, 2]: the value of code 255 is 2, outside gamma's range.
        (Box::new(|b| put_f32(b, GAMMA_AT + 12, 2.0)), "gamma value"),
        // A zero half is not a positive sigma_t.
        (
            Box::new(|b| b[SIGMA_AT + 8..SIGMA_AT + 10].copy_from_slice(&[0, 0])),
            "sigma_t value 0 at slot 0",
        ),
        // Half infinity.
        (
            Box::new(|b| b[SIGMA_AT + 8..SIGMA_AT + 10].copy_from_slice(&[0, 0x7c])),
            "sigma_t value inf",
        ),
        // Half floats for gamma, 8-bit codes for sigma_t: no marcher reads these.
        (Box::new(|b| b[GAMMA_AT + 4] = 4), "storage tag 4 is unknown or not allowed for gamma"),
        (Box::new(|b| b[SIGMA_AT + 4] = 2), "storage tag 2 is unknown or not allowed for sigma_t"),
        // Compact tags in a version-2 file.
        (Box::new(|b| b[8] = 2), "not allowed for sigma_t in version 2"),
        // One code short: the next channel's header is read one byte early.
        (
            Box::new(|b| {
                b.remove(GAMMA_AT + 16);
            }),
            "channel 2 at offset 197: unknown channel kind",
        ),
        // One code too many: the next channel's header is read one byte late.
        (Box::new(|b| b.insert(GAMMA_AT + 16, 0)), "channel 2 at offset 197: unknown channel kind"),
    ];
    for (edit, want) in cases {
        let e = corrupt(edit);
        assert!(e.contains(want), "{e:?} lacks {want:?}");
    }
}
