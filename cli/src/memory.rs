//! Memory estimates, checked against `--max-memory` before the work allocates: a size flag that
//! asks for more than the machine can hold should fail at once, naming the flag, not after
//! minutes of swapping. The limit is 4G unless `--max-memory` says otherwise: the largest
//! image the size flags allow (16384^2) fits, and a workstation holds it.

use crate::error::UsageError;

/// The memory limit when `--max-memory` is not given (and for commands without the flag).
pub const DEFAULT_LIMIT: &str = "4G";

/// A size: bytes, or a number with `K`, `M`, `G` or `T` (powers of 1024, an optional `iB` or
/// `B` after them), e.g. `512M`, `1.5G`, `8GiB`.
pub fn parse_size(text: &str) -> Result<u64, String> {
    let t = text.trim();
    let digits = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (number, unit) = t.split_at(digits);
    let value: f64 =
        number.parse().map_err(|_| format!("{text:?} is not a size (e.g. 512M, 8G)"))?;
    let scale = match unit.trim().to_ascii_uppercase().trim_end_matches("IB").trim_end_matches('B')
    {
        "" => 1u64,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("{text:?}: unknown unit {unit:?} (K, M, G or T)")),
    };
    let bytes = value * scale as f64;
    if bytes.is_nan() || bytes < 1.0 {
        return Err(format!("{text:?}: the size must be at least 1 byte"));
    }
    if bytes >= u64::MAX as f64 {
        return Err(format!("{text:?}: the size is beyond the largest there is, 16 EiB"));
    }
    Ok(bytes as u64)
}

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
    fn sizes_parse_in_powers_of_1024() {
        assert_eq!(parse_size("4096"), Ok(4096));
        assert_eq!(parse_size("512M"), Ok(512 << 20));
        assert_eq!(parse_size("1.5G"), Ok(3 << 29));
        assert_eq!(parse_size("8GiB"), Ok(8 << 30));
        assert_eq!(parse_size("2gb"), Ok(2 << 30));
        for bad in ["", "G", "-1G", "0", "1X", "nan", "1e3"] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn estimates_over_the_limit_name_the_flag() {
        assert!(check("--res 10x10", 100, 100).is_ok());
        let e = check("--res 16384x16384", 5 << 30, 4 << 30).unwrap_err().to_string();
        assert!(e.contains("--res 16384x16384") && e.contains("5.0 GiB") && e.contains("4.0 GiB"));
    }
}
