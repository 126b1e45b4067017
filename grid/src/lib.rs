//! Sparse voxel grids for the non-exponential transmittance model.
//!
//! A [`SparseGrid`] stores per-voxel channels (`sigma_t`, `gamma`, albedo, SGGX matrices) for
//! the occupied voxels of an `n^3` grid only, in `8^3` bricks with occupancy masks, so that
//! memory grows with the surface of a scene and a marcher can skip empty space without reading
//! payload ([`sparse`]). Grids are saved in the checksummed `.nxg` format ([`format`](mod@format), see
//! `docs/grid-format.md`), imported from and exported to dense NumPy `.npy` and Mitsuba 3 `.vol`
//! volumes ([`dense`]), exported to NanoVDB `.nvdb` files ([`nanovdb`]), and every file is
//! written atomically ([`atomic_file`]). [`open()`] reads any of the files it knows (`.nxg`,
//! `.npy`, `.vol`, `.vdb`) by extension: the one call an embedder needs to get a grid.
//!
//! This crate knows nothing of transmittance: `nonexp-simd` marches through its grids.
//!
//! ```
//! use nonexp_grid::{format, SparseGrid};
//! // A 2^3 grid with one occupied voxel (sigma_t = 4, gamma = 0.5) at (1, 0, 0).
//! let mut sigma = [0.0_f32; 8];
//! sigma[1] = 4.0;
//! let grid = SparseGrid::from_dense(2, &sigma, Some(&[0.5; 8])).unwrap();
//! assert_eq!(grid.occupied_voxels(), 1);
//! assert_eq!(grid.voxel(1, 0, 0), (4.0, 0.5));
//! let mut bytes = Vec::new();
//! format::write_grid(&grid, &mut bytes).unwrap();
//! assert_eq!(format::decode(&bytes).unwrap().voxel(1, 0, 0), (4.0, 0.5));
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod atomic_file;
pub mod dense;
pub mod format;
pub mod input_file;
pub mod nanovdb;
pub mod open;
pub mod output_files;
pub mod procedural;
pub mod sparse;
pub mod split;
pub mod storage;
pub mod vdb;

pub use open::{open, open_with, GridFormat, OpenError, OpenOptions};
pub use sparse::{
    f16_to_f32, unorm16, unorm8, Brick, BrickBuilder, ChannelData, ChannelKind, GridBuilder,
    GridError, MemoryReport, SceneBounds, SparseGrid, BRICK_EDGE, BRICK_VOXELS, EMPTY_BRICK,
    MAX_RESOLUTION, SGGX_CHANNELS, WORLD_LIMIT,
};
pub use split::{SplitPlane, Splits};
pub use storage::Storage;
