//! What an embedding renderer does with a grid file: open it, march eight rays as one packet,
//! and sample a free flight along one of them.
//!
//! `cargo run --release -p nonexp-simd --example march_packet -- [GRID]`; without a GRID it
//! writes the procedural shell (a hollow sphere in the unit cube) to a temporary file first.

use nonexp_simd::counters::NoCounter;
use nonexp_simd::march::{sample, MarchOptions};
use nonexp_simd::packet::transmittance_packet;
use nonexp_simd::Segment;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (path, made) = match std::env::args_os().nth(1) {
        Some(p) => (std::path::PathBuf::from(p), false),
        None => {
            let p = std::env::temp_dir().join(format!("shell-{}.nxg", std::process::id()));
            nonexp_grid::format::save(&nonexp_grid::procedural::shell(64), &p)?;
            (p, true)
        }
    };
    let grid = nonexp_grid::open(&path);
    if made {
        std::fs::remove_file(&path)?;
    }
    let grid = grid?;
    let lo = grid.origin();
    let edge = grid.voxel_size() * grid.resolution() as f32;
    // Eight parallel rays across the grid along x, at heights from its bottom to its top.
    let rays: Vec<Segment> = (0..8)
        .map(|i| {
            let y = lo[1] + edge * (i as f32 + 0.5) / 8.0;
            let z = lo[2] + 0.5 * edge;
            Segment { start: [lo[0] - 0.1, y, z], end: [lo[0] + edge + 0.1, y, z] }
        })
        .collect();
    let options = MarchOptions::exact();
    let t = transmittance_packet(&grid, &rays, &options, &mut NoCounter);
    println!(
        "{}: {}^3 voxels, {} occupied",
        path.display(),
        grid.resolution(),
        grid.occupied_voxels()
    );
    for (i, t) in t.iter().enumerate() {
        println!("  ray {i}: T = {t:.6}");
    }
    // A free flight along the middle ray: where the transmittance falls to u.
    let u = 0.5;
    match sample(&grid, &rays[4], u, &options) {
        Some(f) => println!(
            "  free flight on ray 4 for u = {u}: {:.4} in, voxel {:?}",
            f.distance, f.voxel
        ),
        None => println!("  free flight on ray 4 for u = {u}: leaves the grid"),
    }
    Ok(())
}
