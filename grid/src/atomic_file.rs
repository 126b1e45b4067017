//! Atomic file output for the library's `save` helpers (and the `nonexp` binary's outputs): the bytes go to a temporary file in the
//! target's directory, which is synced and then renamed over the target. A reader never sees a
//! half-written file under the target name, and a failed write leaves the old file (if any) as it
//! was; the temporary file is removed when the write fails.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Writes `path` atomically with whatever `body` writes into the (buffered) temporary file.
/// The parent directory must exist.
pub fn write_with<F>(path: &Path, body: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    if path.is_dir() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{} is a directory, expected a file path", path.display()),
        ));
    }
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let tmp = tempfile::Builder::new().prefix(".nonexp-").suffix(".tmp").tempfile_in(dir)?;
    {
        let mut out = BufWriter::with_capacity(1 << 16, tmp.as_file());
        body(&mut out)?;
        out.flush()?;
    }
    tmp.as_file().sync_all()?;
    #[cfg(unix)]
    {
        // Temporary files are created 0600; outputs are ordinary files.
        use std::os::unix::fs::PermissionsExt;
        fs::set_permissions(tmp.path(), fs::Permissions::from_mode(0o644))?;
    }
    tmp.persist(path).map_err(|e| e.error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn failed_writes_leave_the_old_file_and_no_temporaries() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.bin");
        write_with(&target, |w| w.write_all(b"first")).unwrap();
        let failed = write_with(&target, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("simulated failure"))
        });
        assert!(failed.is_err());
        assert_eq!(fs::read(&target).unwrap(), b"first");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        write_with(&target, |w| w.write_all(b"second")).unwrap();
        assert_eq!(fs::read(&target).unwrap(), b"second");
        assert!(write_with(dir.path(), |w| w.write_all(b"x")).is_err());
    }
}
