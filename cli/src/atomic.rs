//! Atomic output files for the subcommands: the library's temp-file-and-rename writer, plus
//! creating missing parent directories and error context.

use std::fs;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use nonexp_grid::atomic_file::write_with;

use crate::error::UsageError;

/// The directory `path` lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `path` atomically, creating the parent directory if it is missing.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_streamed(path, |out| out.write_all(bytes))
}

/// As [`write`], with the bytes produced by `body` as they are written (for outputs that are
/// large next to what they are made from, such as a NanoVDB file).
pub fn write_streamed<F>(path: &Path, body: F) -> Result<()>
where
    F: FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
{
    if path.is_dir() {
        bail!("{} is a directory, expected a file path", path.display());
    }
    let dir = parent_dir(path);
    fs::create_dir_all(&dir).with_context(|| format!("creating directory {}", dir.display()))?;
    write_with(path, body).with_context(|| format!("writing {}", path.display()))
}

/// Whether `a` and `b` name the same existing file (through symlinks, `..`, hard links).
pub fn same_file(a: &Path, b: &Path) -> bool {
    let (Ok(ca), Ok(cb)) = (fs::canonicalize(a), fs::canonicalize(b)) else {
        return false;
    };
    if ca == cb {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(ma), Ok(mb)) = (fs::metadata(&ca), fs::metadata(&cb)) {
            return ma.dev() == mb.dev() && ma.ino() == mb.ino();
        }
    }
    false
}

/// Fails unless a file can be created where `out` would go: its nearest existing ancestor is a
/// directory we can write to (probed with a file of our own, removed at once). Runs before the
/// work, so that a long run does not end on an output it cannot write.
fn check_writable(flag: &str, out: &Path) -> Result<()> {
    let parent = parent_dir(out);
    let dir = parent
        .ancestors()
        .find(|d| !d.as_os_str().is_empty() && d.exists())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    if !dir.is_dir() {
        bail!("{}: {} is not a directory ({flag})", out.display(), dir.display());
    }
    let probe = dir.join(format!(".nonexp-probe-{}", std::process::id()));
    fs::OpenOptions::new().write(true).create_new(true).open(&probe).with_context(|| {
        format!("{}: cannot write in {} ({flag})", out.display(), dir.display())
    })?;
    let _ = fs::remove_file(&probe);
    Ok(())
}

/// Checks a subcommand's files before any work: every input exists and is a file, no output is
/// a directory, names an input, or names another output, and every output's directory can be
/// written. `(role, path)` pairs; the role (an argument name or flag) goes into the message.
/// Failures are usage errors (exit status 2), except an output directory that cannot be made
/// or written (1: an I/O failure, as it would be at the end).
pub fn check_paths(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<()> {
    let usage = |m: String| -> anyhow::Error { UsageError(m).into() };
    for (role, path) in inputs {
        if !path.exists() {
            return Err(usage(format!("{}: no such file ({role})", path.display())));
        }
        if path.is_dir() {
            return Err(usage(format!(
                "{}: is a directory, expected a file ({role})",
                path.display()
            )));
        }
    }
    for (i, (flag, out)) in outputs.iter().enumerate() {
        if out.is_dir() {
            return Err(usage(format!(
                "{}: is a directory, expected a file path ({flag})",
                out.display()
            )));
        }
        for (role, input) in inputs {
            if same_file(out, input) {
                return Err(usage(format!(
                    "refusing to overwrite the input file {} ({role}) with {flag} {}",
                    input.display(),
                    out.display()
                )));
            }
        }
        for (other_flag, other) in outputs.iter().take(i) {
            if out == other || same_file(out, other) {
                return Err(usage(format!(
                    "{other_flag} and {flag} name the same file {}",
                    out.display()
                )));
            }
        }
        check_writable(flag, out)?;
    }
    Ok(())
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
