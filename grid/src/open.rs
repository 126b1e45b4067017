//! One entry point for every grid file this crate reads: [`open`] a path, get a [`SparseGrid`].
//!
//! The format is chosen by the extension, as the command-line tool's GRID argument chooses it,
//! so that a file opens the same way from Rust and from `nonexp`: `.npy` and `.vol` are dense
//! `sigma_t` volumes ([`crate::dense`], imported with `gamma = 1`), `.vdb` is an OpenVDB file
//! ([`crate::vdb`]), and any other extension is a nonexp grid file ([`crate::format`],
//! conventionally `.nxg`), whose magic number then says whether it is one.
//!
//! Every file must be a regular file (a FIFO or a device is refused before it is read). Dense
//! volumes and `.vdb` files are read whole, so [`OpenOptions::max_memory`] bounds them; a
//! `.nxg` file needs no bound, as its reader reads no further than its header allows.
//!
//! ```no_run
//! use std::path::Path;
//! use nonexp_grid::open::{open, open_with, OpenOptions};
//! let grid = open(Path::new("cloud.nxg"))?;
//! let smoke = open_with(Path::new("smoke.vdb"), &OpenOptions::new().grid("smoke").scale(20.0))?;
//! # Ok::<(), nonexp_grid::open::OpenError>(())
//! ```

use core::fmt;
use std::path::{Path, PathBuf};

use crate::dense::{self, DenseKind, ImportError};
use crate::format::{self, FormatError};
use crate::input_file::{self, InputFileError, Problem};
use crate::sparse::SparseGrid;
use crate::vdb::{self, VdbError, VdbImport, VdbOptions};

/// The kinds of grid file [`open`] reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GridFormat {
    /// A nonexp grid file (`.nxg`, and every extension not named below).
    Nxg,
    /// A dense NumPy `.npy` `sigma_t` volume.
    Npy,
    /// A dense Mitsuba 3 `.vol` `sigma_t` volume.
    Vol,
    /// An OpenVDB `.vdb` file.
    Vdb,
}

impl GridFormat {
    /// The format `path`'s extension names (case-insensitive). An unknown or missing extension
    /// is [`GridFormat::Nxg`]: grid files are not always called `.nxg`, and the magic number
    /// refuses what is not one.
    #[must_use]
    pub fn of(path: &Path) -> GridFormat {
        match DenseKind::of(path) {
            Some(DenseKind::Npy) => GridFormat::Npy,
            Some(DenseKind::Vol) => GridFormat::Vol,
            None if has_extension(path, "vdb") => GridFormat::Vdb,
            None => GridFormat::Nxg,
        }
    }
}

fn has_extension(path: &Path, ext: &str) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

/// Bytes per active voxel a `.vdb` import may hold at once, an upper estimate: the leaf values
/// as read (8 B per voxel of a leaf, active or not), the bricks' two values (8 B), the grid's
/// payload and index, and the file itself (the 10^6-voxel cloud peaks at 40 MB in all:
/// BENCHMARKS "OpenVDB files in, NanoVDB out").
pub const VDB_BYTES_PER_VOXEL: u64 = 40;

/// The default [`OpenOptions::max_memory`], 4 GiB: what a workstation holds, and the command-line
/// tool's default `--max-memory`.
pub const DEFAULT_MAX_MEMORY: u64 = 4 << 30;

/// How [`open_with`] reads a file: the `.vdb` choices (ignored for the other formats, which
/// hold one density) and the memory bound.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OpenOptions<'n> {
    /// `.vdb`: the density grid; `None` takes `density`, or the file's only scalar grid.
    pub grid: Option<&'n str>,
    /// `.vdb`: the grid `gamma` is read from (same file and transform); `None` is `gamma = 1`.
    pub gamma_grid: Option<&'n str>,
    /// `.vdb`: `sigma_t = scale * density` (per world unit).
    pub scale: f64,
    /// The most memory reading may take, in bytes: the length of a dense volume, and the
    /// active voxels of a `.vdb` file at [`VDB_BYTES_PER_VOXEL`] each.
    pub max_memory: u64,
}

impl Default for OpenOptions<'_> {
    fn default() -> Self {
        OpenOptions::new()
    }
}

impl<'n> OpenOptions<'n> {
    /// The density grid `density` (or the only scalar one), `gamma = 1`, scale 1, 4 GiB.
    #[must_use]
    pub const fn new() -> Self {
        OpenOptions { grid: None, gamma_grid: None, scale: 1.0, max_memory: DEFAULT_MAX_MEMORY }
    }

    /// Takes the density from the `.vdb` grid `name`.
    #[must_use]
    pub const fn grid(self, name: &'n str) -> Self {
        OpenOptions { grid: Some(name), ..self }
    }

    /// Takes `gamma` from the `.vdb` grid `name`.
    #[must_use]
    pub const fn gamma_grid(self, name: &'n str) -> Self {
        OpenOptions { gamma_grid: Some(name), ..self }
    }

    /// `sigma_t = scale * density` for `.vdb` input.
    #[must_use]
    pub const fn scale(self, scale: f64) -> Self {
        OpenOptions { scale, ..self }
    }

    /// Bounds the memory reading may take, in bytes.
    #[must_use]
    pub const fn max_memory(self, bytes: u64) -> Self {
        OpenOptions { max_memory: bytes, ..self }
    }

    fn vdb(&self) -> VdbOptions<'n> {
        VdbOptions {
            grid: self.grid,
            gamma_grid: self.gamma_grid,
            scale: self.scale,
            max_voxels: self.max_memory / VDB_BYTES_PER_VOXEL,
        }
    }
}

/// Why [`open`] failed. Every variant names the file.
#[derive(Debug)]
#[non_exhaustive]
pub enum OpenError {
    /// The path is no readable regular file within the bound (missing, a directory, a FIFO, too
    /// long, unreadable), or a `.vdb` that does not start with OpenVDB's magic number.
    File(InputFileError),
    /// A nonexp grid file (or a file of an unknown extension) that does not decode: a wrong
    /// magic number is [`FormatError::BadMagic`].
    Grid {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: FormatError,
    },
    /// A dense `.npy` / `.vol` volume that does not import.
    Dense(ImportError),
    /// An OpenVDB file whose content does not import.
    Vdb {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: VdbError,
    },
}

impl OpenError {
    /// The file the error is about.
    #[must_use]
    pub fn path(&self) -> &Path {
        match self {
            OpenError::File(e) => &e.path,
            OpenError::Grid { path, .. } | OpenError::Vdb { path, .. } => path,
            OpenError::Dense(e) => e.path(),
        }
    }

    /// Whether the file is longer than the memory bound (which a larger bound would let in).
    #[must_use]
    pub fn is_too_large(&self) -> bool {
        matches!(self, OpenError::File(InputFileError { problem: Problem::TooLarge { .. }, .. }))
    }

    /// Whether the file is at fault (missing, of another kind, malformed) rather than the
    /// machine (a read that failed part way).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        match self {
            OpenError::File(e) => e.is_bad_input(),
            OpenError::Grid { source: FormatError::Io(e), .. } => {
                e.kind() == std::io::ErrorKind::UnexpectedEof
            }
            OpenError::Dense(e) => e.io_error().is_none(),
            OpenError::Grid { .. } | OpenError::Vdb { .. } => true,
        }
    }
}

impl fmt::Display for OpenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OpenError::File(e) => write!(f, "{e}"),
            OpenError::Grid { path, source } => {
                write!(f, "{}: not a valid nonexp grid file: {source}", path.display())
            }
            OpenError::Dense(e) => write!(f, "{e}"),
            OpenError::Vdb { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for OpenError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            OpenError::File(e) => Some(e),
            OpenError::Grid { source, .. } => Some(source),
            OpenError::Dense(e) => Some(e),
            OpenError::Vdb { source, .. } => Some(source),
        }
    }
}

/// Opens the grid file at `path`, whatever its format ([`GridFormat::of`]), with the default
/// [`OpenOptions`].
///
/// # Errors
/// When the file is missing or no regular file, over 4 GiB (a dense volume or `.vdb`), or not
/// a valid file of its format; the error names the file and the problem.
pub fn open(path: impl AsRef<Path>) -> Result<SparseGrid, OpenError> {
    open_with(path, &OpenOptions::new())
}

/// Opens the grid file at `path` as [`open`] does, with `options`.
///
/// # Errors
/// As [`open`], with the bound of `options`.
pub fn open_with(path: impl AsRef<Path>, options: &OpenOptions) -> Result<SparseGrid, OpenError> {
    let path = path.as_ref();
    match GridFormat::of(path) {
        GridFormat::Nxg => open_nxg(path),
        GridFormat::Npy | GridFormat::Vol => open_dense(path, options.max_memory),
        GridFormat::Vdb => open_vdb(path, options).map(|(grid, _)| grid),
    }
}

fn open_nxg(path: &Path) -> Result<SparseGrid, OpenError> {
    let (file, _) = input_file::open(path, u64::MAX).map_err(OpenError::File)?;
    format::read_grid(file).map_err(|source| OpenError::Grid { path: path.to_path_buf(), source })
}

fn open_dense(path: &Path, max_memory: u64) -> Result<SparseGrid, OpenError> {
    input_file::open(path, max_memory).map_err(OpenError::File)?;
    dense::import_dense(path, None).map_err(OpenError::Dense)
}

/// Opens the OpenVDB file at `path` whatever its extension, with what the import found (grid
/// names, transform, counts) for a report.
///
/// # Errors
/// As [`open`]: a file that does not start with OpenVDB's magic number is refused after its
/// first bytes ([`OpenError::File`]), a file whose content does not import is
/// [`OpenError::Vdb`].
pub fn open_vdb(path: &Path, options: &OpenOptions) -> Result<(SparseGrid, VdbImport), OpenError> {
    let vdb = options.vdb();
    let limit = vdb.max_voxels.saturating_mul(VDB_BYTES_PER_VOXEL);
    let bytes = input_file::read_after_prefix(path, limit, vdb::MAGIC.len(), |head| {
        if head == vdb::MAGIC {
            Ok(())
        } else {
            Err("not an OpenVDB file (it does not start with the VDB magic number)".to_string())
        }
    })
    .map_err(OpenError::File)?;
    vdb::import_vdb(&bytes, &vdb)
        .map_err(|source| OpenError::Vdb { path: path.to_path_buf(), source })
}
