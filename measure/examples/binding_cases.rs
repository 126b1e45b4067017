//! Writes the grids and segments of the bench's shell and random24 cases as files, so that
//! the Python and C bindings can be timed on the same work as the Rust batch API
//! (`tools/binding_throughput.py`).
//!
//! `cargo run --release -p nonexp-measure --example binding_cases -- OUT_DIR`

use std::io::Write;
use std::path::PathBuf;

use nonexp_grid::procedural::{random_grid, shell};
use nonexp_simd::segment::random_segments;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let Some(dir) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: binding_cases OUT_DIR");
        std::process::exit(2);
    };
    std::fs::create_dir_all(&dir)?;
    // The bench's cases: shell(128) and random_grid(24) (40% occupied), 100,000 segments with
    // endpoints uniform in [-0.3, 1.3]^3.
    for (name, grid, seed) in
        [("shell128", shell(128), 1), ("random24", random_grid(24, 0.4, 7), 2)]
    {
        nonexp_grid::format::save(&grid, dir.join(format!("{name}.nxg")))?;
        let mut csv = std::io::BufWriter::new(std::fs::File::create(
            dir.join(format!("{name}_segments.csv")),
        )?);
        for s in random_segments(100_000, seed) {
            let [a, b, c] = s.start;
            let [d, e, f] = s.end;
            writeln!(csv, "{a:?},{b:?},{c:?},{d:?},{e:?},{f:?}")?;
        }
        csv.flush()?;
        println!("wrote {}", dir.join(format!("{name}.nxg")).display());
    }
    Ok(())
}
