//! Arbitrary bytes into the OpenEXR reader of `nonexp compare`: it must never panic, and an
//! accepted image has one pixel per position.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_render::image::Image;

fuzz_target!(|data: &[u8]| {
    let Ok(image) = Image::from_exr_bytes(data.to_vec()) else {
        return;
    };
    assert_eq!(image.pixels.len() as u64, u64::from(image.width) * u64::from(image.height));
});
