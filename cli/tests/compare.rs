//! End-to-end tests of `nonexp compare`: EXR images with known pixels (written with the
//! library), the printed numbers against values worked out by hand, the pictures' sizes and
//! colours against the layout of `--help`, and the error contract.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::*;

use std::fs;
use std::path::{Path, PathBuf};

use nonexp_render::image::{gray_exr_bytes, Image};
use serde_json::Value;

/// Viridis at 0 and at 1 (matplotlib's end colours #440154 and #fde725, as plotters has them).
const VIRIDIS_0: [u8; 3] = [68, 1, 84];
const VIRIDIS_1: [u8; 3] = [254, 232, 37];

fn save(dir: &Path, name: &str, width: u32, pixels: Vec<[f32; 3]>) -> PathBuf {
    let height = pixels.len() as u32 / width;
    let path = dir.join(name);
    Image { width, height, pixels }.save(&path).unwrap();
    path
}

/// `nonexp compare ARGS --json`, expecting success.
fn json(args: &[&str]) -> Value {
    let mut full = vec!["compare"];
    full.extend_from_slice(args);
    full.push("--json");
    let o = run(&full);
    assert!(o.status.success(), "{args:?} failed: {}", stderr(&o));
    serde_json::from_str(&stdout(&o)).unwrap_or_else(|e| panic!("{e}: {}", stdout(&o)))
}

/// `nonexp compare ARGS`, expecting exit status `code`; its stderr.
fn fails(args: &[&str], code: i32) -> String {
    let mut full = vec!["compare"];
    full.extend_from_slice(args);
    let o = run(&full);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {}{}", stdout(&o), stderr(&o));
    stderr(&o)
}

fn close(v: &Value, key: &str, expected: f64) {
    let got = v[key].as_f64().unwrap_or_else(|| panic!("no number {key} in {v}"));
    assert!(
        (got - expected).abs() <= 1e-12 * expected.abs().max(1.0),
        "{key}: {got} vs {expected}"
    );
}

fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn pixel(png: &(u32, u32, Vec<u8>), x: u32, y: u32) -> [u8; 3] {
    let i = ((y * png.0 + x) * 3) as usize;
    [png.2[i], png.2[i + 1], png.2[i + 2]]
}

#[test]
fn numbers_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a.exr", 2, vec![[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]]);
    let b = save(dir.path(), "b.exr", 2, vec![[0.5, 0.0, 0.0], [1.0, 2.0, 2.0]]);
    // Six channel values, differences 0.5, 0, 0, 0, 0, 1: squares sum to 1.25.
    let v = json(&[s(&a), s(&b)]);
    close(&v, "mse", 1.25 / 6.0);
    close(&v, "rmse", 0.456_435_464_587_638);
    close(&v, "max_abs", 1.0);
    assert_eq!(v["non_finite"], 0);
    assert_eq!((v["width"].as_u64(), v["height"].as_u64()), (Some(2), Some(1)));
    assert_eq!(v["a"], s(&a));
    assert_eq!(v["b"], s(&b));
    // The text report says the same.
    let o = run(&["compare", s(&a), s(&b)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("b vs a: mse 2.08333e-1"), "{text}");
    assert!(text.contains("max_abs 1.00000e0"), "{text}");
}

#[test]
fn non_finite_values_are_counted_and_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a.exr", 2, vec![[f32::NAN, 1.0, 1.0], [f32::INFINITY, 0.0, 0.0]]);
    let b = save(dir.path(), "b.exr", 2, vec![[0.0, 1.0, 0.5], [0.0, 0.0, 0.0]]);
    // Finite pairs: (1, 1), (1, 0.5), (0, 0), (0, 0): squares sum to 0.25 over 4.
    let v = json(&[s(&a), s(&b)]);
    close(&v, "mse", 0.0625);
    close(&v, "rmse", 0.25);
    close(&v, "max_abs", 0.5);
    assert_eq!(v["non_finite"], 2);
}

#[test]
fn identical_images_give_zero() {
    let dir = tempfile::tempdir().unwrap();
    let pixels = vec![[0.25, 0.5, 4.0], [1e-3, 0.0, 7.5], [2.0, 2.0, 2.0]];
    let a = save(dir.path(), "a.exr", 3, pixels.clone());
    let b = save(dir.path(), "b.exr", 3, pixels);
    let v = json(&[s(&a), s(&b)]);
    for key in ["mse", "rmse", "max_abs"] {
        assert_eq!(v[key].as_f64(), Some(0.0), "{key} in {v}");
    }
    // A one-channel (Y) EXR reads as grey: the same as an RGB image of equal channels.
    let y = dir.path().join("y.exr");
    fs::write(&y, gray_exr_bytes(1, 2, &[0.5, 2.0]).unwrap()).unwrap();
    let rgb = save(dir.path(), "rgb.exr", 1, vec![[0.5; 3], [2.0; 3]]);
    assert_eq!(json(&[s(&y), s(&rgb)])["mse"].as_f64(), Some(0.0));
}

#[test]
fn sizes_that_differ_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a.exr", 4, vec![[0.0; 3]; 8]);
    let b = save(dir.path(), "b.exr", 3, vec![[0.0; 3]; 6]);
    let err = fails(&[s(&a), s(&b)], 2);
    assert!(err.contains("4x2") && err.contains("3x2"), "{err}");
    assert!(err.contains("a.exr") && err.contains("b.exr"), "{err}");
    let out = dir.path().join("m.png");
    let err = fails(&["--montage", s(&a), s(&a), s(&b), "-o", s(&out)], 2);
    assert!(err.contains("b.exr is 3x2"), "{err}");
    assert!(!out.exists());
}

#[test]
fn unreadable_or_invalid_images_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a.exr", 1, vec![[0.0; 3]]);
    let bad = dir.path().join("bad.exr");
    fs::write(&bad, b"P3 this is not an OpenEXR file").unwrap();
    let err = fails(&[s(&a), s(&bad)], 2);
    assert!(err.contains("bad.exr") && err.contains("OpenEXR"), "{err}");
    let missing = dir.path().join("missing.exr");
    let err = fails(&[s(&missing), s(&a)], 2);
    assert!(err.contains("missing.exr"), "{err}");
}

#[test]
fn bad_arguments_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a.exr", 1, vec![[0.0; 3]]);
    let b = save(dir.path(), "b.exr", 1, vec![[1.0; 3]]);
    let png = dir.path().join("m.png");
    assert!(fails(&[s(&a)], 2).contains("got 1"));
    assert!(fails(&[s(&a), s(&b), s(&b)], 2).contains("--montage"));
    assert!(fails(&["--montage", s(&a), s(&b)], 2).contains("-o"));
    assert!(fails(&[s(&a), s(&b), "-o", s(&dir.path().join("d.jpg"))], 2).contains(".png"));
    assert!(fails(&[s(&a), s(&b), "--labels", "x,y,z", "-o", s(&png)], 2).contains("3 labels"));
    assert!(!png.exists());
}

#[test]
fn never_overwrites_an_input() {
    let dir = tempfile::tempdir().unwrap();
    // An EXR under a .png name, so that -o could name it.
    let a = dir.path().join("a.png");
    let bytes = Image::filled(2, 2, [0.5; 3]).exr_bytes().unwrap();
    fs::write(&a, &bytes).unwrap();
    let b = save(dir.path(), "b.exr", 2, vec![[0.0; 3]; 4]);
    fs::create_dir(dir.path().join("sub")).unwrap();
    let same = dir.path().join("sub/../a.png");
    let err = fails(&[s(&a), s(&b), "-o", s(&same)], 2);
    assert!(err.contains("refusing to overwrite"), "{err}");
    let err = fails(&["--montage", s(&b), s(&a), "-o", s(&same)], 2);
    assert!(err.contains("refusing to overwrite"), "{err}");
    assert_eq!(fs::read(&a).unwrap(), bytes);
}

#[test]
fn write_failure_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a.exr", 1, vec![[0.0; 3]]);
    let file = dir.path().join("file");
    fs::write(&file, b"").unwrap();
    // The output's parent directory is a file.
    fails(&[s(&a), s(&a), "-o", s(&file.join("d.png"))], 1);
}

#[test]
fn difference_image_layout_and_colours() {
    let dir = tempfile::tempdir().unwrap();
    // 4x2: B differs from A by 0.3 in every channel at pixel (1, 0); A is NaN at (3, 1).
    let mut pa = vec![[0.0f32; 3]; 8];
    pa[7] = [f32::NAN, 0.0, 0.0];
    let mut pb = vec![[0.0f32; 3]; 8];
    pb[1] = [0.3; 3];
    let a = save(dir.path(), "a.exr", 4, pa);
    let b = save(dir.path(), "b.exr", 4, pb);
    let out = dir.path().join("new/diff.png");
    let v = json(&[s(&a), s(&b), "-o", s(&out)]);
    // Of the 7 finite per-pixel means (six 0, one 0.3) the 99th percentile is 0.3.
    close(&v["output"], "scale", f64::from(0.3f32));
    // Longer side 4 < 256: magnified 64 times, a 256 x 128 tile, centred in a body of 560;
    // PNG (560 + 2*16) x (16 + 30 + 128 + 16 + 110), the tile's corner at (16 + 152, 16 + 30).
    let png = decode(&out);
    assert_eq!((png.0, png.1), (592, 300));
    assert_eq!(
        (v["output"]["width"].as_u64(), v["output"]["height"].as_u64()),
        (Some(592), Some(300))
    );
    let (x0, y0) = (168, 46);
    assert_eq!(pixel(&png, x0 + 32, y0 + 32), VIRIDIS_0, "pixel (0, 0): no difference");
    assert_eq!(pixel(&png, x0 + 96, y0 + 32), VIRIDIS_1, "pixel (1, 0): the top of the scale");
    assert_eq!(pixel(&png, x0 + 224, y0 + 96), [255, 0, 0], "pixel (3, 1): NaN");
    assert_eq!(pixel(&png, x0 - 2, y0 + 32), [255; 3], "left of the tile");
    assert_eq!(pixel(&png, x0 + 257, y0 + 32), [255; 3], "right of the tile");
    // The colour bar below runs from viridis 0 to viridis 1 across the body (inside its
    // black frame, one column in from either end: within 2 of the end colours).
    let bar_y = 16 + 30 + 128 + 16 + 16;
    let near = |p: [u8; 3], q: [u8; 3]| p.iter().zip(&q).all(|(&a, &b)| a.abs_diff(b) <= 2);
    assert!(near(pixel(&png, 17, bar_y), VIRIDIS_0), "{:?}", pixel(&png, 17, bar_y));
    assert!(near(pixel(&png, 16 + 558, bar_y), VIRIDIS_1), "{:?}", pixel(&png, 574, bar_y));
}

#[test]
fn montage_layout() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = save(dir.path(), "mesh.exr", 4, vec![[0.5; 3]; 8]);
    let exp = save(dir.path(), "exp.exr", 4, vec![[0.25; 3]; 8]);
    let mut p = vec![[0.5; 3]; 8];
    p[0] = [1.0, 0.5, 0.5];
    let nonexp = save(dir.path(), "nonexp.exr", 4, p);
    let out = dir.path().join("m.png");
    let v = json(&["--montage", s(&mesh), s(&exp), s(&nonexp), "-o", s(&out)]);
    // Against mesh: exp differs by 0.25 everywhere; nonexp by 0.5 in one of 24 values.
    let images = v["images"].as_array().unwrap();
    assert_eq!(images.len(), 2);
    assert_eq!(images[0]["label"], "exp");
    close(&images[0], "mse", 0.0625);
    close(&images[1], "mse", 0.25 / 24.0);
    close(&images[1], "max_abs", 0.5);
    close(&v, "mse", 0.0625);
    // Three 256 x 128 tiles in columns of 256: (16 + 3 (256 + 16)) x (16 + 2 (30 + 128 + 16) + 110).
    let png = decode(&out);
    assert_eq!((png.0, png.1), (832, 474));
    // Row 1 shows the previews: mesh's 0.5 is sRGB 188.
    assert_eq!(pixel(&png, 16 + 100, 16 + 30 + 50), [188; 3]);
    // Row 2, column 2: exp's difference 0.25 everywhere; the 99th percentile of the 16
    // per-pixel means (eight 0.25, seven 0, one 0.5/3) is 0.25, the top colour.
    let row2 = 16 + 30 + 128 + 16 + 30;
    assert_eq!(pixel(&png, 16 + 272 + 100, row2 + 50), VIRIDIS_1);
    assert_eq!(pixel(&png, 16 + 544 + 200, row2 + 50), VIRIDIS_0, "nonexp equals mesh there");
    // Under the reference, no tile.
    assert_eq!(pixel(&png, 16 + 200, row2 + 100), [255; 3]);
    // Labels from --labels.
    let o = run(&["compare", "--montage", s(&mesh), s(&exp), "-o", s(&out), "--labels", "m,e"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("e vs m: mse 6.25000e-2"), "{}", stdout(&o));
}

#[test]
fn large_images_are_reduced() {
    let dir = tempfile::tempdir().unwrap();
    let a = save(dir.path(), "a.exr", 1000, vec![[0.1; 3]; 1000 * 500]);
    let b = save(dir.path(), "b.exr", 1000, vec![[0.2; 3]; 1000 * 500]);
    let out = dir.path().join("m.png");
    let o = run(&["compare", "--montage", s(&a), s(&b), "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Longer side 1000 > 768: reduced by ceil(1000 / 768) = 2 to 500 x 250 tiles;
    // (16 + 2 (500 + 16)) x (16 + 2 (30 + 250 + 16) + 110).
    let png = decode(&out);
    assert_eq!((png.0, png.1), (1048, 718));
}
