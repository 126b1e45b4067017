//! The OpenEXR reader on hostile files that the exr_image fuzz target found.

#![allow(clippy::panic)]

use nonexp_render::image::{Image, MAX_EXR_SAMPLES};

/// A 356-byte file whose header declares a layer of billions of samples: decoding it allocated
/// 3.3 GB and aborted. It is refused from its header, naming the count and the limit.
#[test]
fn a_header_claiming_gigabytes_is_refused_before_decoding() {
    let bytes = include_bytes!("data/exr_huge_header.exr").to_vec();
    match Image::from_exr_bytes(bytes) {
        Ok(image) => panic!("accepted a {}x{} image", image.width, image.height),
        Err(e) => {
            assert!(e.contains("samples") && e.contains(&MAX_EXR_SAMPLES.to_string()), "{e}");
        }
    }
}
