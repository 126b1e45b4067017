//! A sparse grid and the batch marchers over `(N, 6)` segment arrays (start x, y, z, end x,
//! y, z, world units), exact or fixed step, non-exponential or Beer-Lambert.

use std::path::{Path, PathBuf};

use nonexp_grid::open::{OpenError, OpenOptions};
use nonexp_grid::{ChannelKind, SparseGrid};
use nonexp_simd::march::{sample_many, transmittance_many, MarchOptions};
use nonexp_simd::Segment;
use numpy::{PyArray1, PyReadonlyArray1};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;

/// Free-flight distances and the voxels they ended in (three per flight).
type Flights<'py> = (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<i64>>);

/// A sparse grid, read and validated once.
#[pyclass(module = "nonexp", frozen)]
pub struct Grid {
    grid: SparseGrid,
    /// The file it was opened from, which [`Grid::save`] never writes over.
    source: Option<PathBuf>,
}

/// Whether `a` and `b` name the same existing file (through links and `..` alike).
fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

fn options(step: Option<f32>, exponential: bool) -> PyResult<MarchOptions> {
    let options = match step {
        None => MarchOptions::exact(),
        Some(s) => MarchOptions::checked_fixed_step(s).ok_or_else(|| {
            PyValueError::new_err(format!(
                "step {s}: a fixed step is a positive number of voxel lengths"
            ))
        })?,
    };
    Ok(if exponential { options.exponential() } else { options })
}

fn segments(flat: &PyReadonlyArray1<'_, f32>) -> PyResult<Vec<Segment>> {
    let values = flat.as_slice().map_err(|e| PyValueError::new_err(format!("segments: {e}")))?;
    if !values.len().is_multiple_of(6) {
        return Err(PyValueError::new_err(format!(
            "segments: {} values are not rows of 6 (start x, y, z, end x, y, z)",
            values.len()
        )));
    }
    let (rows, _) = values.as_chunks::<6>();
    Ok(rows.iter().map(|&r| Segment::from(r)).collect())
}

#[pymethods]
impl Grid {
    /// Opens a grid file of any supported kind (`.nxg`; dense `.npy` / `.vol` with gamma 1;
    /// OpenVDB `.vdb`, its density `grid` scaled by `scale`, gamma from `gamma_grid`). Errors
    /// carry the reader's message, naming the file and the problem.
    #[staticmethod]
    #[pyo3(signature = (path, grid=None, gamma_grid=None, scale=1.0))]
    fn open(
        path: PathBuf,
        grid: Option<&str>,
        gamma_grid: Option<&str>,
        scale: f64,
    ) -> PyResult<Grid> {
        let options = OpenOptions { grid, gamma_grid, scale, ..OpenOptions::new() };
        match nonexp_grid::open_with(&path, &options) {
            Ok(grid) => Ok(Grid { grid, source: Some(path) }),
            Err(e @ OpenError::File(_)) => Err(PyOSError::new_err(e.to_string())),
            Err(e) => Err(PyValueError::new_err(e.to_string())),
        }
    }

    /// A grid from a dense cube of `n^3` `sigma_t` values (x fastest: a C-ordered `[z, y, x]`
    /// array), 0 where empty, and optionally `gamma` alike (else 1 everywhere), placed with its
    /// corner at `origin` and voxels `voxel_size` wide (default `1 / n`: the unit cube, as
    /// `.npy` files import). Values are checked as a grid file's are.
    #[staticmethod]
    #[pyo3(signature = (n, sigma_t, gamma=None, origin=[0.0; 3], voxel_size=None))]
    fn from_dense(
        py: Python<'_>,
        n: u32,
        sigma_t: PyReadonlyArray1<'_, f32>,
        gamma: Option<PyReadonlyArray1<'_, f32>>,
        origin: [f32; 3],
        voxel_size: Option<f32>,
    ) -> PyResult<Grid> {
        let sigma =
            sigma_t.as_slice().map_err(|e| PyValueError::new_err(format!("sigma_t: {e}")))?;
        let gamma = match &gamma {
            Some(g) => {
                Some(g.as_slice().map_err(|e| PyValueError::new_err(format!("gamma: {e}")))?)
            }
            None => None,
        };
        let voxel_size = voxel_size.unwrap_or(1.0 / n.max(1) as f32);
        let grid = py
            .detach(|| SparseGrid::from_dense(n, sigma, gamma)?.with_placement(origin, voxel_size))
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Grid { grid, source: None })
    }

    /// Writes the grid as a `.nxg` file, atomically (a temporary beside it, then a rename):
    /// `path` is the old file or the whole new one, never a part. The file the grid was opened
    /// from is never written over.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        if path.extension().and_then(|e| e.to_str()) != Some("nxg") {
            return Err(PyValueError::new_err(format!(
                "{}: a grid is saved as a .nxg file",
                path.display()
            )));
        }
        if let Some(source) = self.source.as_deref().filter(|s| same_file(s, &path)) {
            return Err(PyValueError::new_err(format!(
                "refusing to overwrite the input file {} (the grid was opened from it)",
                source.display()
            )));
        }
        py.detach(|| nonexp_grid::format::save(&self.grid, &path))
            .map_err(|e| PyOSError::new_err(format!("writing {}: {e}", path.display())))
    }

    /// Voxels per axis.
    #[getter]
    fn resolution(&self) -> u32 {
        self.grid.resolution()
    }

    /// World position of the grid's corner `(0, 0, 0)`.
    #[getter]
    fn origin(&self) -> [f32; 3] {
        self.grid.origin()
    }

    /// World edge length of a voxel.
    #[getter]
    fn voxel_size(&self) -> f32 {
        self.grid.voxel_size()
    }

    /// Voxels with `sigma_t > 0`.
    #[getter]
    fn occupied_voxels(&self) -> u32 {
        self.grid.occupied_voxels()
    }

    /// The box of the mesh the grid was made from, `(lo, hi)`, or None.
    #[getter]
    fn scene_bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        self.grid.scene_bounds().map(|b| (b.lo, b.hi))
    }

    /// The grid's channel names: `sigma_t`, `gamma`, then the others (`albedo_r`, `sggx_xx`,
    /// ...) in file order.
    #[getter]
    fn channels(&self) -> Vec<&'static str> {
        self.grid.channel_kinds().into_iter().map(ChannelKind::name).collect()
    }

    /// Channel `name` as a flat float32 array of `n^3` values indexed `x + n (y + n z)` (the
    /// order of a C-ordered `[z, y, x]` array, as `nonexp import` reads `.npy` files), 0 in
    /// empty voxels. A split voxel gives its first part's value.
    fn dense<'py>(&self, py: Python<'py>, name: &str) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let kinds = self.grid.channel_kinds();
        let Some(&kind) = kinds.iter().find(|k| k.name() == name) else {
            let names: Vec<_> = kinds.iter().map(|k| k.name()).collect();
            return Err(PyValueError::new_err(format!(
                "no channel {name:?} in this grid (it has {})",
                names.join(", ")
            )));
        };
        let n = self.grid.resolution() as usize;
        let values = py.detach(|| {
            let mut dense = vec![0.0f32; n * n * n];
            for [i, j, k] in self.grid.occupied_coordinates() {
                let index = i as usize + n * (j as usize + n * k as usize);
                if let (Some(v), Some(slot)) =
                    (self.grid.value(kind, i, j, k), dense.get_mut(index))
                {
                    *slot = v;
                }
            }
            dense
        });
        Ok(PyArray1::from_vec(py, values))
    }

    /// Transmittance along each segment of a flat `[N * 6]` float32 array.
    #[pyo3(signature = (segments_flat, step=None, exponential=false))]
    fn transmittance<'py>(
        &self,
        py: Python<'py>,
        segments_flat: PyReadonlyArray1<'py, f32>,
        step: Option<f32>,
        exponential: bool,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let (segments, options) = (segments(&segments_flat)?, options(step, exponential)?);
        let out = py.detach(|| transmittance_many(&self.grid, &segments, &options));
        Ok(PyArray1::from_vec(py, out))
    }

    /// Free flights along each segment for uniform numbers `u`: `(distance, voxel)`, distance
    /// NaN and voxel -1 where the flight leaves the segment.
    #[pyo3(signature = (segments_flat, u, step=None, exponential=false))]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        segments_flat: PyReadonlyArray1<'py, f32>,
        u: PyReadonlyArray1<'py, f32>,
        step: Option<f32>,
        exponential: bool,
    ) -> PyResult<Flights<'py>> {
        let (segments, options) = (segments(&segments_flat)?, options(step, exponential)?);
        let u = u.as_slice().map_err(|e| PyValueError::new_err(format!("u: {e}")))?;
        if u.len() != segments.len() {
            return Err(PyValueError::new_err(format!(
                "{} values of u for {} segments",
                u.len(),
                segments.len()
            )));
        }
        let flights = py.detach(|| sample_many(&self.grid, &segments, u, &options));
        let distance = flights.iter().map(|f| f.map_or(f32::NAN, |f| f.distance)).collect();
        let voxel =
            flights.iter().flat_map(|f| f.map_or([-1; 3], |f| f.voxel.map(i64::from))).collect();
        Ok((PyArray1::from_vec(py, distance), PyArray1::from_vec(py, voxel)))
    }

    fn __repr__(&self) -> String {
        let g = &self.grid;
        format!(
            "Grid(resolution={}, occupied_voxels={}, origin={:?}, voxel_size={})",
            g.resolution(),
            g.occupied_voxels(),
            g.origin(),
            g.voxel_size()
        )
    }
}
