//! Atomic output files for the subcommands: the library's temp-file-and-rename writer, plus
//! creating missing parent directories and error context.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use nonexp_simd::atomic_file::write_with;

/// The directory `path` lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `path` atomically, creating the parent directory if it is missing.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    if path.is_dir() {
        bail!("{} is a directory, expected a file path", path.display());
    }
    let dir = parent_dir(path);
    fs::create_dir_all(&dir).with_context(|| format!("creating directory {}", dir.display()))?;
    write_with(path, |out| out.write_all(bytes)).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn creates_parents_and_replaces() -> Result<()> {
        let dir = tempfile::tempdir()?;
        let target = dir.path().join("a/b/c.txt");
        write(&target, b"one")?;
        write(&target, b"two")?;
        assert_eq!(fs::read(&target)?, b"two");
        // No temp files are left behind.
        assert_eq!(fs::read_dir(dir.path().join("a/b"))?.count(), 1);
        assert!(write(dir.path(), b"x").is_err());
        Ok(())
    }
}
