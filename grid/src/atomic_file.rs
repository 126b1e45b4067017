//! Atomic file output for the library's `save` helpers (and the `nonexp` binary's outputs): the
//! bytes go to a temporary file in the target's directory, which is synced and then renamed over
//! the target. A reader never sees a half-written file under the target name, and a failed write
//! leaves the old file (if any) as it was.
//!
//! Writing is split in two so that a program with several outputs can commit all of them or
//! none: [`stage`] writes and syncs the temporary, [`Staged::commit`] renames it. Every
//! temporary that exists is known to this module, so that a signal handler can remove them
//! ([`remove_temporaries`]) before the process exits, and each is named after its target
//! (`.nonexp-<hash of the target's name>-<pid>-<n>.tmp`, beside the target), so that the next
//! write of the same target removes those a killed process left.
//!
//! Only regular files are replaced. A symbolic link is written through (its final target is
//! replaced, the link stays a link). A character device or a FIFO (`/dev/null`, `/dev/stdout`,
//! a named pipe) is what a user names to stream the output somewhere, so its bytes are written
//! into it at commit, never renamed over it. Block devices and sockets are refused.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

/// The temporaries that exist now, created and removed under this lock.
static LIVE: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Tells this process's temporaries apart.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Symbolic links followed before a path is called a loop.
const MAX_LINKS: usize = 40;

fn live() -> MutexGuard<'static, Vec<PathBuf>> {
    LIVE.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Where an output's bytes go.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Destination {
    /// A regular file (existing or not) at the end of any symbolic links: replaced atomically.
    File(PathBuf),
    /// A character device or FIFO: written into directly.
    Stream(PathBuf),
}

fn invalid(path: &Path, what: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidInput, format!("{}: {what}", path.display()))
}

/// Where writing `path` puts its bytes, following symbolic links; refuses directories, block
/// devices, sockets and link loops.
pub fn destination(path: &Path) -> io::Result<Destination> {
    let mut target = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        let meta = match fs::symlink_metadata(&target) {
            Ok(m) => m,
            Err(e)
                if matches!(e.kind(), io::ErrorKind::NotFound | io::ErrorKind::NotADirectory) =>
            {
                return Ok(Destination::File(target))
            }
            Err(e) => return Err(e),
        };
        let kind = meta.file_type();
        if kind.is_symlink() {
            let link = fs::read_link(&target)?;
            target = match target.parent() {
                Some(dir) if link.is_relative() => dir.join(link),
                _ => link,
            };
            continue;
        }
        if kind.is_file() {
            return Ok(Destination::File(target));
        }
        if kind.is_dir() {
            return Err(invalid(path, "is a directory, expected a file path"));
        }
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileTypeExt;
            if kind.is_char_device() || kind.is_fifo() {
                return Ok(Destination::Stream(target));
            }
            if kind.is_block_device() {
                return Err(invalid(path, "is a block device; outputs are files, FIFOs or character devices such as /dev/stdout"));
            }
        }
        return Err(invalid(
            path,
            "is a socket or other special file; outputs are files, FIFOs or character devices such as /dev/stdout",
        ));
    }
    Err(invalid(path, "has too many levels of symbolic links"))
}

/// The directory a file lives in (`.` for a bare file name).
fn directory_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The prefix of every temporary for `target`: FNV-1a of its file name, so that the name stays
/// short whatever the target's length.
fn temporary_prefix(target: &Path) -> String {
    let name = target.file_name().map_or(&[][..], |n| n.as_encoded_bytes());
    let hash =
        name.iter().fold(0x811c_9dc5_u32, |h, &b| (h ^ u32::from(b)).wrapping_mul(0x0100_0193));
    format!(".nonexp-{hash:08x}-")
}

/// Whether process `pid` may still be running (true where that cannot be told).
fn may_be_running(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// Removes the temporaries for `target` that processes no longer running left behind.
fn remove_stale(target: &Path) {
    let prefix = temporary_prefix(target);
    let Ok(entries) = fs::read_dir(directory_of(target)) else { return };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(&prefix)) else { continue };
        let Some(pid) = rest.strip_suffix(".tmp").and_then(|r| r.split('-').next()) else {
            continue;
        };
        if pid.parse().is_ok_and(|pid| pid != std::process::id() && !may_be_running(pid)) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// A new, registered, empty temporary beside `target`.
fn create_temporary(target: &Path) -> io::Result<(PathBuf, fs::File)> {
    let dir = directory_of(target);
    let prefix = temporary_prefix(target);
    let mut live = live();
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let path = dir.join(format!("{prefix}{}-{n}.tmp", std::process::id()));
        match fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(file) => {
                live.push(path.clone());
                return Ok((path, file));
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

fn forget(temporary: &Path) {
    live().retain(|p| p != temporary);
}

/// An output written in full and not yet in place.
#[derive(Debug)]
pub struct Staged {
    /// The path as given.
    path: PathBuf,
    pending: Option<Pending>,
}

#[derive(Debug)]
enum Pending {
    /// A synced temporary to rename over the regular file `target`.
    Temporary { temporary: PathBuf, target: PathBuf },
    /// Bytes to write into a character device or FIFO.
    Stream { target: PathBuf, bytes: Vec<u8> },
}

impl Staged {
    /// The output's path as given.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The file the bytes end up in (the path with its symbolic links followed).
    #[must_use]
    pub fn target(&self) -> &Path {
        match &self.pending {
            Some(Pending::Temporary { target, .. } | Pending::Stream { target, .. }) => target,
            None => &self.path,
        }
    }

    /// Whether the output goes into a stream (a FIFO or character device) rather than a file.
    #[must_use]
    pub fn is_stream(&self) -> bool {
        matches!(self.pending, Some(Pending::Stream { .. }))
    }

    /// Puts the output in place: renames the temporary over the target, or writes the bytes
    /// into the stream.
    pub fn commit(mut self) -> io::Result<()> {
        match self.pending.take() {
            Some(Pending::Temporary { temporary, target }) => {
                let mut live = live();
                let renamed = fs::rename(&temporary, &target);
                if renamed.is_err() {
                    let _ = fs::remove_file(&temporary);
                }
                live.retain(|p| p != &temporary);
                renamed
            }
            Some(Pending::Stream { target, bytes }) => {
                let mut out = fs::OpenOptions::new().write(true).open(&target)?;
                out.write_all(&bytes)?;
                out.flush()
            }
            None => Ok(()),
        }
    }
}

impl Drop for Staged {
    /// An output dropped before its commit leaves nothing behind.
    fn drop(&mut self) {
        if let Some(Pending::Temporary { temporary, .. }) = self.pending.take() {
            let _ = fs::remove_file(&temporary);
            forget(&temporary);
        }
    }
}

/// Writes what `body` writes for `path` into a synced temporary beside its target (or into
/// memory, for a stream), ready to [`Staged::commit`]. The target's directory must exist.
pub fn stage<F>(path: &Path, body: F) -> io::Result<Staged>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    match destination(path)? {
        Destination::Stream(target) => {
            let mut bytes = Vec::new();
            body(&mut bytes)?;
            Ok(Staged {
                path: path.to_path_buf(),
                pending: Some(Pending::Stream { target, bytes }),
            })
        }
        Destination::File(target) => {
            remove_stale(&target);
            let (temporary, file) = create_temporary(&target)?;
            let staged = Staged {
                path: path.to_path_buf(),
                pending: Some(Pending::Temporary { temporary: temporary.clone(), target }),
            };
            {
                let mut out = BufWriter::with_capacity(1 << 16, &file);
                body(&mut out)?;
                out.flush()?;
            }
            file.sync_all()?;
            #[cfg(unix)]
            {
                // Temporaries are created 0600 by some platforms' defaults; outputs are
                // ordinary files.
                use std::os::unix::fs::PermissionsExt;
                fs::set_permissions(&temporary, fs::Permissions::from_mode(0o644))?;
            }
            Ok(staged)
        }
    }
}

/// Writes `path` atomically with whatever `body` writes into the (buffered) temporary file.
/// The parent directory must exist.
pub fn write_with<F>(path: &Path, body: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    stage(path, body)?.commit()
}

/// Holds off new temporaries (and commits) while it lives.
pub struct TemporariesRemoved(#[allow(dead_code)] MutexGuard<'static, Vec<PathBuf>>);

/// Removes every temporary this process has open, for a signal handler about to exit: while
/// the returned guard lives no temporary is created and no output committed.
#[must_use]
pub fn remove_temporaries() -> TemporariesRemoved {
    let mut live = live();
    for path in live.drain(..) {
        let _ = fs::remove_file(path);
    }
    TemporariesRemoved(live)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The registry of temporaries is the process's: a test that removes them all must not
    /// run beside one that is writing.
    static SERIAL: Mutex<()> = Mutex::new(());

    fn serial() -> MutexGuard<'static, ()> {
        SERIAL.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn failed_writes_leave_the_old_file_and_no_temporaries() {
        let _serial = serial();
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

    #[test]
    fn staged_outputs_appear_only_at_commit_and_vanish_when_dropped() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("b"));
        let staged_a = stage(&a, |w| w.write_all(b"A")).unwrap();
        let staged_b = stage(&b, |w| w.write_all(b"B")).unwrap();
        assert!(!a.exists() && !b.exists());
        assert_eq!(names(dir.path()).len(), 2, "two temporaries");
        staged_a.commit().unwrap();
        drop(staged_b);
        assert_eq!(names(dir.path()), ["a"]);
        assert_eq!(fs::read(&a).unwrap(), b"A");
    }

    #[test]
    fn the_temporaries_of_dead_processes_are_removed_by_the_next_write() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("image.exr");
        let prefix = temporary_prefix(&target);
        // No process has a pid above the kernel's maximum (4194304).
        let stale = dir.path().join(format!("{prefix}99999999-0.tmp"));
        let other = dir.path().join(format!("{}99999999-0.tmp", temporary_prefix(Path::new("x"))));
        fs::write(&stale, b"left by a killed run").unwrap();
        fs::write(&other, b"another target's").unwrap();
        write_with(&target, |w| w.write_all(b"new")).unwrap();
        assert!(!stale.exists());
        assert!(other.exists(), "only the target's own temporaries are removed");
    }

    #[test]
    fn removed_temporaries_are_gone_from_disk() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let staged = stage(&dir.path().join("big"), |w| w.write_all(&[0; 4096])).unwrap();
        drop(remove_temporaries());
        assert!(names(dir.path()).is_empty());
        assert!(staged.commit().is_err(), "nothing is left to commit");
        assert!(names(dir.path()).is_empty());
    }

    #[cfg(unix)]
    #[test]
    fn links_are_written_through_and_streams_written_into() {
        let _serial = serial();
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real.txt");
        fs::write(&real, b"old").unwrap();
        let link = dir.path().join("link.txt");
        std::os::unix::fs::symlink("real.txt", &link).unwrap();
        write_with(&link, |w| w.write_all(b"new")).unwrap();
        assert!(fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(fs::read(&real).unwrap(), b"new");
        assert_eq!(
            destination(Path::new("/dev/null")).unwrap(),
            Destination::Stream("/dev/null".into())
        );
        write_with(Path::new("/dev/null"), |w| w.write_all(b"gone")).unwrap();
        assert!(!fs::metadata("/dev/null").unwrap().file_type().is_file());
        let err = write_with(Path::new("/dev/full"), |w| w.write_all(b"x")).unwrap_err();
        assert_eq!(err.raw_os_error(), Some(28), "ENOSPC from /dev/full: {err}");
        let looped = dir.path().join("loop");
        std::os::unix::fs::symlink("loop", &looped).unwrap();
        assert!(destination(&looped).unwrap_err().to_string().contains("symbolic links"));
    }
}
