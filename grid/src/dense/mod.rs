//! Dense volumes in and out: NumPy `.npy` ([`npy`]) and Mitsuba 3 `.vol` ([`vol`]) files, and
//! [`import_dense_with`], which turns a `sigma_t` file (and optionally `gamma` and albedo files)
//! into a [`SparseGrid`].
//!
//! Both file kinds hold a box of `nx ny nz` voxels of one or more channels, channel fastest,
//! then x, then y, then z (a NumPy array of shape `(nz, ny, nx)` or `(nz, ny, nx, c)` in C
//! order, Mitsuba's `data[((z * yres + y) * xres + x) * channels + c]`). A `sigma_t` of zero is
//! empty space; `gamma` and albedo are only looked at where `sigma_t > 0`.

pub mod npy;
pub mod vol;

use core::fmt;
use std::io::{self, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::sparse::{ChannelKind, GridBuilder, GridError, SparseGrid};

pub use npy::NpyError;
pub use vol::VolError;

/// World placement of a dense volume: the min corner and the voxel edge length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    /// World position of the volume's min corner (the low corner of voxel `(0, 0, 0)`).
    pub origin: [f32; 3],
    /// World edge length of a voxel (voxels are cubes); the box spans `shape[a] * voxel_size`
    /// along axis `a`.
    pub voxel_size: f32,
}

/// A box of values read from a dense file.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseVolume {
    /// Voxels along x, y and z.
    pub shape: [u32; 3],
    /// Values per voxel (1, or 3 for RGB albedo).
    pub channels: u32,
    /// `nx ny nz channels` values, channel fastest, then x, then y, then z.
    pub values: Vec<f32>,
    /// Where the file places the volume, if it says (`.vol` files do, `.npy` files do not).
    pub placement: Option<Placement>,
}

impl DenseVolume {
    /// The edge of the smallest cube that holds the box: the grid's resolution.
    pub fn cube(&self) -> u32 {
        self.shape.into_iter().max().unwrap_or(1)
    }

    /// Voxel `(x, y, z)` of value number `index / channels`.
    pub fn voxel_of(&self, index: usize) -> [u32; 3] {
        let v = index / self.channels.max(1) as usize;
        let [nx, ny, _] = self.shape.map(|n| n as usize);
        [(v % nx) as u32, (v / nx % ny) as u32, (v / nx / ny) as u32]
    }
}

/// Which dense file kind a path names, by its extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DenseKind {
    /// A NumPy `.npy` array ([`npy`]).
    Npy,
    /// A Mitsuba 3 `.vol` grid ([`vol`]).
    Vol,
}

impl DenseKind {
    /// The kind named by `path`'s extension (case-insensitive `.npy` or `.vol`).
    pub fn of(path: &Path) -> Option<DenseKind> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "npy" => Some(DenseKind::Npy),
            "vol" => Some(DenseKind::Vol),
            _ => None,
        }
    }
}

/// Why a dense import failed. Every variant names the file it is about.
#[derive(Debug)]
#[non_exhaustive]
pub enum ImportError {
    /// Opening or reading the file failed.
    Io {
        /// The file being read.
        path: PathBuf,
        /// The failure.
        source: io::Error,
    },
    /// The path is not a regular file (a device, a FIFO, a directory, missing).
    File(crate::input_file::InputFileError),
    /// The extension is neither `.npy` nor `.vol`.
    Extension {
        /// The file with the unknown extension.
        path: PathBuf,
    },
    /// The `.npy` file is malformed or of an unsupported kind.
    Npy {
        /// The file.
        path: PathBuf,
        /// What is wrong with its content.
        source: NpyError,
    },
    /// The `.vol` file is malformed or of an unsupported kind.
    Vol {
        /// The file.
        path: PathBuf,
        /// What is wrong with its content.
        source: VolError,
    },
    /// `sigma_t` and another channel (`what`) have different shapes.
    ShapeMismatch {
        /// The `sigma_t` file.
        sigma: PathBuf,
        /// Its voxels along x, y and z.
        sigma_shape: [u32; 3],
        /// The file whose shape differs (the one [`ImportError::path`] names).
        other: PathBuf,
        /// Its voxels along x, y and z.
        other_shape: [u32; 3],
        /// That file's role: `"gamma"` or `"albedo"`.
        what: &'static str,
    },
    /// A file holds the wrong number of values per voxel for its role.
    Channels {
        /// The file.
        path: PathBuf,
        /// Its role as the message names it: `"gamma"`, `"albedo"`, or `sigma_t` with a hint
        /// that a 3-channel volume is an albedo.
        what: &'static str,
        /// Values per voxel the file holds.
        found: u32,
        /// The counts the role takes, as text (`"1"`, `"1 (grey) or 3 (RGB)"`).
        expected: &'static str,
    },
    /// Two `.vol` files of one import (`sigma_t` and gamma, or either and the albedo) have
    /// different bounding boxes.
    PlacementMismatch {
        /// The `sigma_t` file.
        sigma: PathBuf,
        /// The placement the import holds so far: `sigma_t`'s, or, when `sigma_t` is a `.npy`
        /// file, that of the gamma `.vol` file.
        sigma_placement: Placement,
        /// The file whose box differs, gamma or albedo (the one [`ImportError::path`] names).
        gamma: PathBuf,
        /// The placement its box gives.
        gamma_placement: Placement,
    },
    /// A value is out of range (`voxel` is `(i, j, k)` = `(x, y, z)`).
    Value {
        /// The file holding the value.
        path: PathBuf,
        /// Its role: `"sigma_t"`, `"gamma"` or `"albedo"`.
        channel: &'static str,
        /// The voxel `(x, y, z)`; a NumPy array indexes it `[z, y, x]`.
        voxel: [u32; 3],
        /// The value found.
        value: f32,
        /// The rule it breaks, as text for the message.
        expected: &'static str,
    },
    /// Building the grid failed.
    Grid {
        /// The `sigma_t` file.
        path: PathBuf,
        /// Why the grid was refused (e.g. a placement beyond
        /// [`WORLD_LIMIT`](crate::sparse::WORLD_LIMIT)).
        source: GridError,
    },
}

impl ImportError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            ImportError::Io { path, .. }
            | ImportError::Extension { path }
            | ImportError::Npy { path, .. }
            | ImportError::Vol { path, .. }
            | ImportError::Value { path, .. }
            | ImportError::Channels { path, .. }
            | ImportError::Grid { path, .. } => path,
            ImportError::File(e) => &e.path,
            ImportError::ShapeMismatch { other, .. } => other,
            ImportError::PlacementMismatch { gamma, .. } => gamma,
        }
    }
    /// The underlying I/O error, if reading failed (as opposed to the content being invalid).
    pub fn io_error(&self) -> Option<&io::Error> {
        match self {
            ImportError::Io { source, .. } => Some(source),
            ImportError::Npy { source: NpyError::Io(e), .. }
            | ImportError::Vol { source: VolError::Io(e), .. } => Some(e),
            _ => None,
        }
    }
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ImportError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            ImportError::File(e) => write!(f, "{e}"),
            ImportError::Extension { path } => write!(
                f,
                "{}: unknown file kind: expected a .npy (NumPy float32 array) or .vol (Mitsuba 3 grid) file",
                path.display()
            ),
            ImportError::Npy { path, source } => write!(f, "{}: {source}", path.display()),
            ImportError::Vol { path, source } => write!(f, "{}: {source}", path.display()),
            ImportError::ShapeMismatch { sigma, sigma_shape: [a, b, c], other, other_shape: [x, y, z], what } => write!(
                f,
                "{}: {what} is {x} x {y} x {z} voxels but sigma_t ({}) is {a} x {b} x {c}: both must have the same shape",
                other.display(),
                sigma.display()
            ),
            ImportError::Channels { path, what, found, expected } => write!(
                f,
                "{}: {found} values per voxel, but {what} takes {expected}",
                path.display()
            ),
            ImportError::PlacementMismatch { sigma, sigma_placement, gamma, gamma_placement } => write!(
                f,
                "{}: gamma's bounding box (origin {:?}, voxel size {}) differs from sigma_t's in {} (origin {:?}, voxel size {})",
                gamma.display(),
                gamma_placement.origin,
                gamma_placement.voxel_size,
                sigma.display(),
                sigma_placement.origin,
                sigma_placement.voxel_size
            ),
            ImportError::Value { path, channel, voxel: [i, j, k], value, expected } => write!(
                f,
                "{}: {channel} at voxel (x, y, z) = ({i}, {j}, {k}) (array index [{k}, {j}, {i}]) is {value}: {expected}",
                path.display()
            ),
            ImportError::Grid { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for ImportError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ImportError::Io { source, .. } => Some(source),
            ImportError::Npy { source, .. } => Some(source),
            ImportError::Vol { source, .. } => Some(source),
            ImportError::Grid { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Reads a dense `.npy` or `.vol` file (by extension).
pub fn load_dense(path: &Path) -> Result<DenseVolume, ImportError> {
    let kind =
        DenseKind::of(path).ok_or_else(|| ImportError::Extension { path: path.to_path_buf() })?;
    let io_err = |source| ImportError::Io { path: path.to_path_buf(), source };
    if path.is_dir() {
        return Err(io_err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "is a directory, expected a file",
        )));
    }
    let (file, _) = crate::input_file::open(path, u64::MAX)
        .map_err(|e| e.into_io_error().map_or_else(ImportError::File, io_err))?;
    let file = BufReader::with_capacity(1 << 20, file);
    match kind {
        DenseKind::Npy => npy::read_npy(file)
            .map_err(|source| ImportError::Npy { path: path.to_path_buf(), source }),
        DenseKind::Vol => vol::read_vol(file)
            .map_err(|source| ImportError::Vol { path: path.to_path_buf(), source }),
    }
}

/// Whether two placements agree up to f32 rounding of the files' bounding boxes.
fn same_placement(a: &Placement, b: &Placement) -> bool {
    let close = |x: f32, y: f32, scale: f32| (x - y).abs() <= 1e-5 * scale.max(f32::MIN_POSITIVE);
    let scale = a.voxel_size.max(b.voxel_size) * 2.0;
    close(a.voxel_size, b.voxel_size, a.voxel_size.max(b.voxel_size))
        && a.origin.iter().zip(b.origin).all(|(&x, y)| close(x, y, scale.max(x.abs()).max(y.abs())))
}

/// Imports `sigma_t` (and, if given, `gamma`) from dense `.npy` / `.vol` files into a sparse
/// grid: [`import_dense_with`] without albedo.
pub fn import_dense(
    sigma_path: &Path,
    gamma_path: Option<&Path>,
) -> Result<SparseGrid, ImportError> {
    import_dense_with(sigma_path, gamma_path, None)
}

/// Imports `sigma_t`, and optionally `gamma` and an albedo (1 channel, grey, or 3, RGB), from
/// dense `.npy` / `.vol` files into a sparse grid. Zero `sigma_t` is empty space; elsewhere
/// `sigma_t` must be finite and positive, and `gamma` and albedo in `[0, 1]`. Without a gamma
/// file the grid is exponential everywhere (`gamma = 1`).
///
/// A box that is not a cube goes into the smallest cube that holds it, at its corner `(0, 0,
/// 0)`; the rest of the cube is empty and costs nothing in a sparse grid. The placement comes
/// from a `.vol` bounding box, if any (every file's box must agree); `.npy` input gets voxels
/// of edge `1 / n` for the cube's edge `n`, so a cube fills the unit cube.
pub fn import_dense_with(
    sigma_path: &Path,
    gamma_path: Option<&Path>,
    albedo_path: Option<&Path>,
) -> Result<SparseGrid, ImportError> {
    let sigma = load_dense(sigma_path)?;
    let scalar = |v: &DenseVolume, path: &Path, what| {
        if v.channels == 1 {
            Ok(())
        } else {
            Err(ImportError::Channels {
                path: path.to_path_buf(),
                what,
                found: v.channels,
                expected: "1",
            })
        }
    };
    scalar(&sigma, sigma_path, "sigma_t (a 3-channel volume is an albedo: pass it with --albedo)")?;
    if let Some(index) = sigma.values.iter().position(|&s| !(s.is_finite() && s >= 0.0)) {
        return Err(ImportError::Value {
            path: sigma_path.to_path_buf(),
            channel: "sigma_t",
            voxel: sigma.voxel_of(index),
            value: sigma.values.get(index).copied().unwrap_or(f32::NAN),
            expected: "must be finite and >= 0 (0 is empty space)",
        });
    }
    let mut placement = sigma.placement;
    let mut companion = |path: &Path, what: &'static str| -> Result<DenseVolume, ImportError> {
        let v = load_dense(path)?;
        if v.shape != sigma.shape {
            return Err(ImportError::ShapeMismatch {
                sigma: sigma_path.to_path_buf(),
                sigma_shape: sigma.shape,
                other: path.to_path_buf(),
                other_shape: v.shape,
                what,
            });
        }
        match (placement, v.placement) {
            (Some(s), Some(g)) if !same_placement(&s, &g) => {
                return Err(ImportError::PlacementMismatch {
                    sigma: sigma_path.to_path_buf(),
                    sigma_placement: s,
                    gamma: path.to_path_buf(),
                    gamma_placement: g,
                })
            }
            (None, Some(g)) => placement = Some(g),
            _ => {}
        }
        let c = v.channels as usize;
        let bad = sigma
            .values
            .iter()
            .enumerate()
            .filter(|(_, &s)| s > 0.0)
            .flat_map(|(i, _)| (i * c..i * c + c).filter_map(|j| v.values.get(j).map(|&x| (j, x))))
            .find(|(_, x)| !(0.0..=1.0).contains(x));
        if let Some((index, value)) = bad {
            return Err(ImportError::Value {
                path: path.to_path_buf(),
                channel: what,
                voxel: v.voxel_of(index),
                value,
                expected: "outside [0, 1] (checked where sigma_t > 0)",
            });
        }
        Ok(v)
    };
    let gamma = match gamma_path {
        None => None,
        Some(path) => {
            let g = companion(path, "gamma")?;
            scalar(&g, path, "gamma")?;
            Some(g)
        }
    };
    let albedo = match albedo_path {
        None => None,
        Some(path) => {
            let a = companion(path, "albedo")?;
            if !matches!(a.channels, 1 | 3) {
                return Err(ImportError::Channels {
                    path: path.to_path_buf(),
                    what: "albedo",
                    found: a.channels,
                    expected: "1 (grey) or 3 (RGB)",
                });
            }
            Some(a)
        }
    };
    let n = sigma.cube();
    let grid_err = |source| ImportError::Grid { path: sigma_path.to_path_buf(), source };
    let mut builder = GridBuilder::new(n).map_err(grid_err)?;
    let mut albedo_of = std::collections::HashMap::new();
    for (index, &s) in sigma.values.iter().enumerate() {
        if s > 0.0 {
            let [i, j, k] = sigma.voxel_of(index);
            let g = gamma.as_ref().and_then(|g| g.values.get(index).copied()).unwrap_or(1.0);
            builder.insert(i, j, k, s, g);
            if let Some(a) = &albedo {
                let c = a.channels as usize;
                let rgb = [0, 1, 2]
                    .map(|ch| a.values.get(index * c + ch.min(c - 1)).copied().unwrap_or(0.0));
                albedo_of.insert([i, j, k], rgb);
            }
        }
    }
    let mut grid = builder.build();
    if albedo.is_some() {
        let coords = grid.occupied_coordinates();
        for (ch, kind) in [ChannelKind::AlbedoR, ChannelKind::AlbedoG, ChannelKind::AlbedoB]
            .into_iter()
            .enumerate()
        {
            let values =
                coords.iter().map(|c| albedo_of.get(c).map_or(0.0, |rgb| rgb[ch])).collect();
            grid.add_channel(kind, values).map_err(grid_err)?;
        }
    }
    let placement = placement.unwrap_or(Placement { origin: [0.0; 3], voxel_size: 1.0 / n as f32 });
    grid.with_placement(placement.origin, placement.voxel_size).map_err(grid_err)
}

/// Why [`read_values`] stopped short.
pub(crate) enum ShortRead {
    Io(io::Error),
    /// The input ended after this many bytes.
    Eof(u64),
}

/// Reads exactly `count` little-endian (or, with `swap`, big-endian) `f32` values. Memory grows
/// with the bytes actually read, so a header that claims a huge array cannot make this allocate
/// more than the input holds (plus one chunk).
pub(crate) fn read_values(
    r: &mut impl Read,
    count: u64,
    swap: bool,
) -> Result<Vec<f32>, ShortRead> {
    const CHUNK: usize = 1 << 20;
    let mut values = Vec::new();
    let mut buf = vec![0u8; CHUNK];
    let mut remaining = count.saturating_mul(4);
    let mut got: u64 = 0;
    while remaining > 0 {
        let want = remaining.min(CHUNK as u64) as usize;
        let chunk = buf.get_mut(..want).unwrap_or_default();
        let filled = fill(r, chunk).map_err(ShortRead::Io)?;
        got += filled as u64;
        if filled < want {
            return Err(ShortRead::Eof(got));
        }
        values.extend(chunk.chunks_exact(4).map(|c| {
            let bytes = [c[0], c[1], c[2], c[3]];
            f32::from_bits(if swap { u32::from_be_bytes(bytes) } else { u32::from_le_bytes(bytes) })
        }));
        remaining -= want as u64;
    }
    Ok(values)
}

/// Reads until `buf` is full or the input ends; returns the bytes read.
pub(crate) fn fill(r: &mut impl Read, buf: &mut [u8]) -> io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        let Some(rest) = buf.get_mut(filled..) else { break };
        match r.read(rest) {
            Ok(0) => break,
            Ok(k) => filled += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

/// Counts the bytes left in `r`.
pub(crate) fn count_rest(r: &mut impl Read) -> io::Result<u64> {
    io::copy(r, &mut io::sink())
}
