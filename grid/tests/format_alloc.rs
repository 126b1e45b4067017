//! Headers that claim huge sizes in small files must be rejected without reserving memory for
//! what they claim. Measured by the process's peak virtual memory (`VmPeak`, Linux), which any
//! large allocation raises even if its pages are never touched. This binary holds a single test
//! so nothing else allocates meanwhile.
#![allow(clippy::unwrap_used, clippy::panic, clippy::expect_used)]

use nonexp_grid::dense::{npy::read_npy, vol::read_vol};
use nonexp_grid::format::{decode, read_grid};
use nonexp_grid::SparseGrid;

/// Peak virtual memory of this process in bytes, if the platform says.
fn vm_peak() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmPeak:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

/// Grid files whose headers pass the caps but whose sections are absent, with a valid checksum.
fn huge_grid_headers() -> Vec<Vec<u8>> {
    let mut files = Vec::new();
    for (n, b, occupied, bricks, tail) in [
        (2048u32, 256u32, u32::MAX, 256u32.pow(3), 0usize),
        // Brick table present (1 brick per axis), brick records claimed but absent.
        (8, 1, 512, 1, 4),
    ] {
        let mut bytes = b"NONEXPG\0".to_vec();
        for f in [1, n, b, 0, 0, 0, 1.0f32.to_bits(), occupied, bricks, 5, 0] {
            bytes.extend_from_slice(&f.to_le_bytes());
        }
        bytes.resize(64 + tail, 0);
        let crc = crc32(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
        files.push(bytes);
    }
    files
}

fn huge_npy() -> Vec<u8> {
    let dict = b"{'descr': '<f4', 'fortran_order': False, 'shape': (2048, 2048, 2048), }";
    let mut header = dict.to_vec();
    while !(10 + header.len() + 1).is_multiple_of(64) {
        header.push(b' ');
    }
    header.push(b'\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(&header);
    bytes.extend_from_slice(&[0u8; 64]);
    bytes
}

fn huge_vol() -> Vec<u8> {
    let mut bytes = b"VOL\x03".to_vec();
    for v in [1i32, 2048, 2048, 2048, 1] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    for v in [0.0f32, 0.0, 0.0, 1.0, 1.0, 1.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    bytes.extend_from_slice(&[0u8; 64]);
    bytes
}

#[test]
#[cfg(target_os = "linux")]
fn huge_claims_do_not_allocate() {
    assert!(
        vm_peak().is_some(),
        "no VmPeak in /proc/self/status: the allocation cannot be measured"
    );
    // Warm up: the first allocations of this thread set up the allocator's arena.
    let small = SparseGrid::from_dense(4, &[1.0; 64], None).unwrap();
    let mut bytes = Vec::new();
    nonexp_grid::format::write_grid(&small, &mut bytes).unwrap();
    assert_eq!(decode(&bytes).unwrap(), small);
    let grids = huge_grid_headers();
    let (npy, vol) = (huge_npy(), huge_vol());
    let before = vm_peak().unwrap();
    for _ in 0..10 {
        for g in &grids {
            assert!(decode(g).is_err());
            assert!(read_grid(g.as_slice()).is_err());
        }
        let e = read_npy(npy.as_slice()).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let e = read_vol(vol.as_slice()).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
    }
    let after = vm_peak().unwrap();
    let grown = after.saturating_sub(before);
    println!("VmPeak grew by {grown} bytes");
    // The claims are 64 MiB (brick table) to 32 GiB (dense 2048^3); the readers need about the
    // input plus a 1 MiB read buffer.
    assert!(grown < 16 << 20, "peak virtual memory grew by {grown} bytes");
}
