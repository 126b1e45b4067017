//! An embedder whose voxels live in its own data structure brings them into a grid, saves it
//! and opens it again.
//!
//! The embedder here keeps its medium in chunks of `8^3` voxels (a dense `density` and `gamma`
//! per chunk, zero density for empty space), as a simulation or an editor might. Each chunk
//! goes into a [`BrickBuilder`] as one brick: a 512-bit occupancy mask and the values of the
//! occupied voxels in mask-bit order, with no per-voxel sort. The same voxels given one by one
//! to a [`GridBuilder`] (for data that is not chunked) build the same grid. The grid is then
//! placed in the world, given an albedo (one value per payload slot, in the order
//! [`SparseGrid::occupied_coordinates`] lists the voxels), written with
//! [`nonexp_grid::format::save`] to a temporary `.nxg` file, opened again with
//! [`nonexp_grid::open`], and checked voxel by voxel against the embedder's data.
//!
//! `cargo run --release -p nonexp-grid --example build_and_open`

use std::error::Error;

use nonexp_grid::{BrickBuilder, ChannelKind, GridBuilder, SparseGrid, BRICK_EDGE, BRICK_VOXELS};

/// Voxels along one edge of the embedder's grid: not a multiple of 8, so the last chunk along
/// each axis reaches past the grid and its voxels there must stay empty.
const N: u32 = 20;

/// One `8^3` block of the embedder's medium; `chunk` is its position in blocks.
struct Chunk {
    chunk: [u32; 3],
    /// Extinction per world unit, `x + 8 y + 64 z` for local voxel `(x, y, z)`; 0 is empty.
    density: [f32; BRICK_VOXELS],
    /// Transmittance mode in `[0, 1]`, same indexing.
    gamma: [f32; BRICK_VOXELS],
}

/// The embedder's medium: a ball of radius 8 voxels around the grid's centre, denser inside,
/// more exponential towards the top; only chunks holding some of it are kept.
fn embedder_medium() -> Vec<Chunk> {
    let chunks_per_axis = N.div_ceil(BRICK_EDGE);
    let mut chunks = Vec::new();
    for cz in 0..chunks_per_axis {
        for cy in 0..chunks_per_axis {
            for cx in 0..chunks_per_axis {
                let mut chunk = Chunk {
                    chunk: [cx, cy, cz],
                    density: [0.0; BRICK_VOXELS],
                    gamma: [0.0; BRICK_VOXELS],
                };
                for local in 0..BRICK_VOXELS as u32 {
                    let [x, y, z] = [local % 8, local / 8 % 8, local / 64];
                    let voxel = [8 * cx + x, 8 * cy + y, 8 * cz + z];
                    if voxel.iter().any(|&c| c >= N) {
                        continue;
                    }
                    let r2: f32 =
                        voxel.iter().map(|&c| (c as f32 + 0.5 - N as f32 / 2.0).powi(2)).sum();
                    let r = r2.sqrt() / 8.0;
                    if r < 1.0 {
                        chunk.density[local as usize] = 4.0 * (1.0 - r) + 0.5;
                        chunk.gamma[local as usize] = 0.25 + 0.5 * voxel[2] as f32 / N as f32;
                    }
                }
                if chunk.density.iter().any(|&d| d > 0.0) {
                    chunks.push(chunk);
                }
            }
        }
    }
    chunks
}

/// The embedder's albedo at a voxel: greyer towards +x.
fn albedo_at(voxel: [u32; 3]) -> f32 {
    0.5 + 0.4 * voxel[0] as f32 / N as f32
}

/// One brick per chunk: bit `x + 8 y` of mask word `z` per occupied voxel, and the values of
/// those voxels in bit order (which `x + 8 y + 64 z` ascending is).
fn from_bricks(chunks: &[Chunk]) -> Result<SparseGrid, Box<dyn Error>> {
    let mut builder = BrickBuilder::new(N)?;
    let (mut sigma_t, mut gamma) = (Vec::new(), Vec::new());
    for chunk in chunks {
        let mut mask = [0u64; 8];
        sigma_t.clear();
        gamma.clear();
        for (local, (&d, &g)) in chunk.density.iter().zip(&chunk.gamma).enumerate() {
            if d > 0.0 {
                mask[local / 64] |= 1 << (local % 64);
                sigma_t.push(d);
                gamma.push(g);
            }
        }
        builder.push(chunk.chunk, mask, &sigma_t, &gamma)?;
    }
    Ok(builder.build()?)
}

/// The same voxels one by one, in any order.
fn from_voxels(chunks: &[Chunk]) -> Result<SparseGrid, Box<dyn Error>> {
    let mut builder = GridBuilder::new(N)?;
    for chunk in chunks.iter().rev() {
        for (local, (&d, &g)) in chunk.density.iter().zip(&chunk.gamma).enumerate() {
            let [x, y, z] = [local as u32 % 8, local as u32 / 8 % 8, local as u32 / 64];
            let [cx, cy, cz] = chunk.chunk;
            if d > 0.0 {
                // try_insert: the embedder's values are checked, a bad one named.
                builder.try_insert(8 * cx + x, 8 * cy + y, 8 * cz + z, d, g)?;
            }
        }
    }
    Ok(builder.build())
}

fn main() -> Result<(), Box<dyn Error>> {
    let chunks = embedder_medium();
    let grid = from_bricks(&chunks)?;
    if from_voxels(&chunks)? != grid {
        return Err(
            "BrickBuilder and GridBuilder built different grids from the same voxels".into()
        );
    }

    // A 2-unit cube centred on the world's origin, and an RGB albedo in payload-slot order.
    let voxel_size = 2.0 / N as f32;
    let mut grid = grid.with_placement([-1.0; 3], voxel_size)?;
    let coords = grid.occupied_coordinates();
    let albedo: Vec<f32> = coords.iter().map(|&c| albedo_at(c)).collect();
    for kind in [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB] {
        grid.add_channel(kind, albedo.clone())?;
    }

    let path = std::env::temp_dir().join(format!("build-and-open-{}.nxg", std::process::id()));
    nonexp_grid::format::save(&grid, &path)?;
    let file_bytes = std::fs::metadata(&path)?.len();
    let opened = nonexp_grid::open(&path);
    std::fs::remove_file(&path)?;
    let opened = opened?;

    let memory = opened.memory();
    let centre = N / 2;
    let (sigma_t, gamma) = opened.voxel(centre, centre, centre);
    println!("{}: {file_bytes} bytes", path.display());
    println!(
        "  {n}^3 voxels of edge {voxel_size} from {:?}, {} occupied in {} bricks ({:.1} % empty)",
        opened.origin(),
        opened.occupied_voxels(),
        memory.occupied_bricks,
        memory.percent_empty(),
        n = opened.resolution(),
    );
    println!(
        "  voxel ({centre}, {centre}, {centre}): sigma_t = {sigma_t}, gamma = {gamma}, albedo = {:?}",
        opened.value(ChannelKind::AlbedoR, centre, centre, centre)
    );
    println!(
        "  memory: {} B payload + {} B index = {} B",
        memory.payload_bytes,
        memory.index_bytes,
        memory.total_bytes()
    );

    // What was opened is what was built, and holds the embedder's values.
    if opened != grid {
        return Err("the opened grid differs from the one saved".into());
    }
    if opened.resolution() != N || opened.voxel_size() != voxel_size || opened.origin() != [-1.0; 3]
    {
        return Err(format!(
            "placement read back as {}^3 voxels of {} from {:?}",
            opened.resolution(),
            opened.voxel_size(),
            opened.origin()
        )
        .into());
    }
    let mut occupied = 0;
    for chunk in &chunks {
        for (local, (&d, &g)) in chunk.density.iter().zip(&chunk.gamma).enumerate() {
            let [x, y, z] = [local as u32 % 8, local as u32 / 8 % 8, local as u32 / 64];
            let [cx, cy, cz] = chunk.chunk;
            let v = [8 * cx + x, 8 * cy + y, 8 * cz + z];
            let (want, want_albedo) = if d > 0.0 {
                occupied += 1;
                ((d, g), Some(albedo_at(v)))
            } else {
                ((0.0, 1.0), None)
            };
            let got = opened.voxel(v[0], v[1], v[2]);
            let got_albedo = opened.value(ChannelKind::AlbedoG, v[0], v[1], v[2]);
            if got != want || got_albedo != want_albedo {
                return Err(format!(
                    "voxel {v:?}: read (sigma_t, gamma) = {got:?}, albedo {got_albedo:?}; built {want:?}, albedo {want_albedo:?}"
                )
                .into());
            }
        }
    }
    if opened.occupied_voxels() != occupied {
        return Err(format!(
            "{} occupied voxels read back, the embedder has {occupied}",
            opened.occupied_voxels()
        )
        .into());
    }
    if sigma_t <= 0.0 {
        return Err(format!("the centre voxel is empty (sigma_t = {sigma_t})").into());
    }
    println!("  every voxel matches the embedder's data");
    Ok(())
}
