//! Memory estimates, checked against `--max-memory` before the work allocates: a size flag that
//! asks for more than the machine can hold should fail at once, naming the flag, not after
//! minutes of swapping. The limit is 4G unless `--max-memory` says otherwise: the largest
//! image the size flags allow (16384^2) fits, and a workstation holds it.

use crate::error::UsageError;

/// The memory limit when `--max-memory` is not given (and for commands without the flag).
pub const DEFAULT_LIMIT: &str = "4G";

pub use nonexp_grid::input_file::parse_size;

/// Bytes per pixel of `render-transmittance`: the f32 image, its EXR encoding and the PNG
/// preview (10.1 measured at 4096x4096: peak resident 172.7 MB against 17.8 MB at 1024x1024).
pub const TRANSMITTANCE_BYTES_PER_PIXEL: u64 = 11;
/// Bytes per pixel of `render`: the RGB f32 image, its EXR and PNG encodings (32 measured from
/// 256x256 to 1024x1024, grid and mesh alike).
pub const RENDER_BYTES_PER_PIXEL: u64 = 34;

/// The memory of an image of `width x height` at `per_pixel` bytes, plus the input file (what
/// the scene takes once loaded, about).
pub fn image_estimate(width: u32, height: u32, per_pixel: u64, input: &std::path::Path) -> u64 {
    let input = std::fs::metadata(input).map_or(0, |m| m.len());
    u64::from(width) * u64::from(height) * per_pixel + input
}

pub use nonexp_grid::input_file::human_bytes as show;

/// Fails when `estimate` (bytes) exceeds `limit`, naming what asked for it (`what`, e.g.
/// `--res 16384x16384`).
pub fn check(what: &str, estimate: u64, limit: u64) -> anyhow::Result<()> {
    if estimate > limit {
        return Err(UsageError(format!(
            "error: {what} needs about {} of memory, over the limit of {} (raise it with --max-memory)",
            show(estimate),
            show(limit)
        ))
        .into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn estimates_over_the_limit_name_the_flag() {
        assert!(check("--res 10x10", 100, 100).is_ok());
        let e = check("--res 16384x16384", 5 << 30, 4 << 30).unwrap_err().to_string();
        assert!(e.contains("--res 16384x16384") && e.contains("5.0 GiB") && e.contains("4.0 GiB"));
    }
}
