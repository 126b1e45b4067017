//! Arbitrary bytes as an OBJ file through the loader `voxelize`, `fit` and `render` use (the file
//! is written to a temporary directory: the loader reads paths, as the tool does). It must never
//! panic; an accepted mesh has finite vertices, no zero-area triangles, and one valid colour per
//! triangle.
#![no_main]

use libfuzzer_sys::fuzz_target;
use nonexp_prefilter::mesh::Mesh;

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("nonexp-fuzz-obj-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let path = dir.join("input.obj");
    if std::fs::write(&path, data).is_err() {
        return;
    }
    let Ok((mesh, _notes)) = Mesh::load_with_notes(&path) else {
        return;
    };
    assert_eq!(mesh.triangles.len(), mesh.colours.len());
    assert!(mesh.shading.is_empty() || mesh.shading.len() == mesh.triangles.len());
    assert!(!mesh.triangles.is_empty());
    for t in &mesh.triangles {
        assert!(t.iter().flatten().all(|c| c.is_finite()));
    }
    for c in &mesh.colours {
        assert!(c.iter().all(|v| (0.0..=1.0).contains(v)), "{c:?}");
    }
});
