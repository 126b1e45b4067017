//! `nonexp transmittance GRID [--march STEP] [--exp] [--threads N]`: transmittance along world
//! segments read as CSV from stdin, one result per line on stdout.

use std::io::{BufRead, Write};
use std::path::PathBuf;

use clap::Args;
use nonexp_grid::SparseGrid;
use nonexp_simd::march::{transmittance_many, MarchOptions};
use nonexp_simd::Segment;

use crate::csv_filter::{for_each_row, run_stdio, segment_row, RowError, Shortest};
use crate::grid_input;

/// `nonexp transmittance --help`.
pub const LONG_ABOUT: &str = "\
Transmittance through a sparse voxel grid along world-space segments read as CSV from stdin, \
one result per line on stdout.

Input: one segment per line, 'x0,y0,z0,x1,y1,z1' (world coordinates of the two endpoints, \
parsed as f32; spaces around fields allowed). Blank lines and lines starting with '#' are \
skipped. The default grid placement is the unit cube [0,1]^3 (voxel size 1/n).

Model: by default the exact voxel DDA of the nearest-neighbour field (each voxel constant, \
exact segment lengths) composed with the non-exponential telescoping step \
T' = f(f^-1(T, gamma) + sigma_t ds, gamma), which is exact for that field. --march STEP \
instead samples the trilinearly interpolated field (voxel centres, gamma weighted by sigma_t) \
at the midpoints of fixed steps of STEP voxel lengths (world step = STEP x voxel size), the \
estimator of the paper; it converges as STEP -> 0 and reaches half a voxel outside the grid. \
--exp uses Beer-Lambert, T = exp(-sum sigma_t ds), on the same traversal; gamma is ignored. \
A grid with SGGX matrices S (from 'nonexp voxelize' and 'nonexp fit') has direction-dependent \
extinction: sigma_t of every voxel is scaled by sqrt(w^T S w) along the segment's direction w \
(packets on all cores, as for other grids).

Output: T in [0, 1] per segment, f32, shortest round-trip decimal ('1', '0.36787945', \
'1e-30'). A segment that misses the grid or has zero length gives 1; non-finite endpoints (or a \
--march step count above 2^24 for that segment) give 'NaN'. Rows are processed in batches of \
4096 on all cores (--threads to choose), so output appears per batch and at the end of input, \
always in input order.

Exit status: 0 on success, also when stdout is closed early (broken pipe); 2 on a bad GRID \
(message naming the file and the problem), bad arguments, or a malformed row (wrong number of \
fields, a field that is not a number): the run stops there with 'error: line N: <what is wrong>' on \
stderr, N counting every input line from 1, after printing the results of every row before it; \
1 on a read or write failure.";

/// Rows per batch given to the parallel packet marcher.
pub const BATCH: usize = 4096;

/// The flags of `nonexp transmittance`.
#[derive(Args, Debug)]
pub struct TransmittanceArgs {
    /// The grid (nonexp grid file; .npy/.vol are imported on the fly with gamma = 1).
    #[arg(value_name = "GRID")]
    pub grid: PathBuf,
    /// Fixed-step trilinear marching with steps of STEP voxel lengths (default: exact DDA).
    #[arg(long, value_name = "STEP", value_parser = grid_input::parse_step)]
    pub march: Option<f32>,
    /// Beer-Lambert (exponential) transmittance; gamma is ignored.
    #[arg(long)]
    pub exp: bool,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: Option<u32>,
}

/// Builds a rayon pool of `threads` workers, or `None` for the global pool.
pub fn pool(threads: Option<u32>) -> anyhow::Result<Option<rayon::ThreadPool>> {
    match threads {
        None => Ok(None),
        Some(n) => Ok(Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n as usize)
                .build()
                .map_err(|e| anyhow::anyhow!("cannot start {n} threads: {e}"))?,
        )),
    }
}

struct Batch<'a> {
    grid: &'a SparseGrid,
    options: MarchOptions,
    pool: Option<&'a rayon::ThreadPool>,
    segments: Vec<Segment>,
}

impl Batch<'_> {
    fn flush<W: Write + ?Sized>(&mut self, out: &mut W) -> std::io::Result<()> {
        if self.segments.is_empty() {
            return Ok(());
        }
        let (grid, segs, options) = (self.grid, &self.segments, &self.options);
        let t = match self.pool {
            Some(p) => p.install(|| transmittance_many(grid, segs, options)),
            None => transmittance_many(grid, segs, options),
        };
        for v in t {
            writeln!(out, "{}", Shortest(v))?;
        }
        self.segments.clear();
        Ok(())
    }
}

/// The filter from `input` to `out`: rows before a malformed one are all written before the
/// error is returned.
pub fn filter<R: BufRead + ?Sized, W: Write + ?Sized>(
    grid: &SparseGrid,
    options: MarchOptions,
    pool: Option<&rayon::ThreadPool>,
    input: &mut R,
    out: &mut W,
) -> Result<(), RowError> {
    let mut batch = Batch { grid, options, pool, segments: Vec::with_capacity(BATCH) };
    let mut values: Vec<f32> = Vec::with_capacity(6);
    let result = for_each_row(input, |line, text| {
        batch.segments.push(segment_row(text, line, &mut values)?);
        if batch.segments.len() >= BATCH {
            batch.flush(out)?;
        }
        Ok(())
    });
    match result {
        // Stdout failed: nothing more can be written.
        Err(RowError::Io(e)) if batch.segments.is_empty() => Err(RowError::Io(e)),
        other => {
            batch.flush(out)?;
            other
        }
    }
}

/// `nonexp transmittance`: the grid read once, then the segments streamed from stdin.
pub fn run(args: &TransmittanceArgs) -> anyhow::Result<()> {
    let grid = grid_input::load(&args.grid, "GRID")?;
    let options = grid_input::options(args.march, args.exp);
    let pool = pool(args.threads)?;
    run_stdio("transmittance", |input, out| filter(&grid, options, pool.as_ref(), input, out))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> SparseGrid {
        match SparseGrid::from_dense(2, &[1.0; 8], Some(&[1.0; 8])) {
            Ok(g) => g,
            Err(e) => unreachable!("{e}"),
        }
    }

    #[test]
    fn batches_keep_order_and_print_before_errors() {
        let g = grid();
        let mut input = String::new();
        for i in 0..(BATCH + 10) {
            // Alternate crossing (T = e^-1) and missing (T = 1) segments.
            if i % 2 == 0 {
                input.push_str("-1,0.5,0.5,2,0.5,0.5\n");
            } else {
                input.push_str("5,5,5,6,6,6\n");
            }
        }
        input.push_str("1,2,3\n");
        let mut out = Vec::new();
        let r = filter(&g, MarchOptions::exact(), None, &mut input.as_bytes(), &mut out);
        assert!(matches!(r, Err(RowError::Input { line, .. }) if line as usize == BATCH + 11));
        let text = String::from_utf8_lossy(&out);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), BATCH + 10);
        for (i, l) in lines.iter().enumerate() {
            assert_eq!(*l, if i % 2 == 0 { "0.36787945" } else { "1" }, "row {i}");
        }
    }
}
