//! The C ABI called as C would call it: results equal the Rust batch API's segment by
//! segment, and bad arguments give their codes and messages instead of crashing.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, unsafe_code)]

use std::ffi::{CStr, CString};
use std::ptr;

use nonexp_capi::*;
use nonexp_grid::procedural::random_grid;
use nonexp_simd::march::{sample_many, transmittance_many, MarchOptions};
use nonexp_simd::segment::random_segments;

fn last_error() -> String {
    unsafe { CStr::from_ptr(nonexp_last_error()) }.to_string_lossy().into_owned()
}

#[test]
fn batches_equal_the_rust_api_and_bad_arguments_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let grid = random_grid(12, 0.4, 3);
    let path = dir.path().join("g.nxg");
    nonexp_grid::format::save(&grid, &path).unwrap();
    let c_path = CString::new(path.to_str().unwrap()).unwrap();
    let mut handle = ptr::null_mut();
    assert_eq!(unsafe { nonexp_grid_open(c_path.as_ptr(), &mut handle) }, NonexpStatus::Ok);
    assert_eq!(unsafe { nonexp_grid_resolution(handle) }, 12);

    let segments = random_segments(1001, 5);
    let flat: Vec<f32> = segments.iter().flat_map(|s| s.start.into_iter().chain(s.end)).collect();
    let n = segments.len();
    for (options, rust) in [
        (NonexpMarchOptions::default(), MarchOptions::exact()),
        (
            NonexpMarchOptions { step: 0.5, exponential: true },
            MarchOptions::fixed_step(0.5).exponential(),
        ),
    ] {
        let mut out = vec![0.0f32; n];
        let status = unsafe {
            nonexp_grid_transmittance(handle, flat.as_ptr(), n, &options, out.as_mut_ptr())
        };
        assert_eq!(status, NonexpStatus::Ok);
        assert_eq!(out, transmittance_many(&grid, &segments, &rust));
        let u: Vec<f32> = (0..n).map(|i| (i as f32 + 0.5) / n as f32).collect();
        let (mut distance, mut voxel) = (vec![0.0f32; n], vec![0u32; 3 * n]);
        let status = unsafe {
            nonexp_grid_sample(
                handle,
                flat.as_ptr(),
                u.as_ptr(),
                n,
                &options,
                distance.as_mut_ptr(),
                voxel.as_mut_ptr(),
            )
        };
        assert_eq!(status, NonexpStatus::Ok);
        for (i, f) in sample_many(&grid, &segments, &u, &rust).iter().enumerate() {
            match f {
                Some(f) => {
                    assert_eq!((distance[i], &voxel[3 * i..3 * i + 3]), (f.distance, &f.voxel[..]))
                }
                None => assert!(distance[i].is_nan() && voxel[3 * i] == u32::MAX),
            }
        }
    }

    // Bad arguments: codes and messages, no effect on the outputs.
    let mut out = vec![7.0f32; 2];
    let status = unsafe {
        nonexp_grid_transmittance(ptr::null(), flat.as_ptr(), 2, ptr::null(), out.as_mut_ptr())
    };
    assert_eq!((status, last_error().as_str()), (NonexpStatus::NullArgument, "grid is null"));
    let status =
        unsafe { nonexp_grid_transmittance(handle, ptr::null(), 2, ptr::null(), out.as_mut_ptr()) };
    assert_eq!(status, NonexpStatus::NullArgument);
    assert!(last_error().contains("segments"), "{}", last_error());
    let status = unsafe {
        nonexp_grid_transmittance(handle, flat.as_ptr(), usize::MAX, ptr::null(), out.as_mut_ptr())
    };
    assert_eq!(status, NonexpStatus::InvalidArgument);
    let nan_step = NonexpMarchOptions { step: f32::NAN, exponential: false };
    let status =
        unsafe { nonexp_grid_transmittance(handle, flat.as_ptr(), 2, &nan_step, out.as_mut_ptr()) };
    assert_eq!(status, NonexpStatus::InvalidArgument);
    assert_eq!(out, [7.0, 7.0]);
    // No segments: nothing to read or write, null pointers are fine.
    let status =
        unsafe { nonexp_grid_transmittance(handle, ptr::null(), 0, ptr::null(), ptr::null_mut()) };
    assert_eq!(status, NonexpStatus::Ok);
    unsafe { nonexp_grid_free(handle) };
    unsafe { nonexp_grid_free(ptr::null_mut()) };

    // Files: missing, not a grid, and a path that is not UTF-8.
    let garbage = dir.path().join("garbage.nxg");
    std::fs::write(&garbage, b"not a grid").unwrap();
    for (file, status) in
        [(dir.path().join("missing.nxg"), NonexpStatus::Io), (garbage, NonexpStatus::InvalidFile)]
    {
        let c = CString::new(file.to_str().unwrap()).unwrap();
        let mut h = ptr::null_mut();
        assert_eq!(unsafe { nonexp_grid_open(c.as_ptr(), &mut h) }, status);
        assert!(h.is_null());
        assert!(last_error().contains(file.to_str().unwrap()), "{}", last_error());
    }
    let latin1 = CString::new(vec![b'g', 0xE9, b'.', b'n']).unwrap();
    let mut h = ptr::null_mut();
    assert_eq!(unsafe { nonexp_grid_open(latin1.as_ptr(), &mut h) }, NonexpStatus::InvalidArgument);
    assert_eq!(unsafe { nonexp_grid_open(ptr::null(), &mut h) }, NonexpStatus::NullArgument);
}

#[test]
fn scalar_functions_are_the_cores() {
    assert_eq!(nonexp_transmittance(0.7, 0.3), nonexp_core::kernel::transmittance(0.7, 0.3));
    assert_eq!(
        nonexp_optical_depth_f32(0.4, 0.6),
        nonexp_core::inverse::optical_depth(0.4f32, 0.6)
    );
    assert_eq!(nonexp_step(0.75, 0.5, 0.0), 0.5);
    assert!(nonexp_step_f32(0.5, -1.0, 0.5).is_nan());
}
