//! The subcommands' outputs, held until the command has done all its work and then
//! committed together (`nonexp_grid::output_files`): a failed or interrupted command leaves
//! none of them ([`discard`], and the signal handler in `lib.rs`).

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError};

use anyhow::{Context, Result};
use nonexp_grid::output_files::{self, OutputProblem, OutputSet};

use crate::error::UsageError;

/// The command's outputs.
static PENDING: Mutex<OutputSet> = Mutex::new(OutputSet::new());

/// Set by the signal handler: no output is staged or committed after it.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Parks the calling thread for good once the run is interrupted, so that the signal handler,
/// which exits the process, finds the outputs unlocked and nothing more is put in place.
fn stop_if_interrupted() {
    while INTERRUPTED.load(Ordering::SeqCst) {
        std::thread::park();
    }
}

fn pending() -> MutexGuard<'static, OutputSet> {
    PENDING.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Stages `bytes` for `path`, creating the parent directory if it is missing.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_streamed(path, |out| out.write_all(bytes))
}

/// As [`write`], with the bytes produced by `body` as they are written (for outputs that are
/// large next to what they are made from, such as a NanoVDB file).
pub fn write_streamed<F>(path: &Path, body: F) -> Result<()>
where
    F: FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
{
    stop_if_interrupted();
    pending().stage(path, body).with_context(|| format!("writing {}", path.display()))
}

/// Puts every staged output in place.
pub fn commit() -> Result<()> {
    stop_if_interrupted();
    Ok(pending().commit()?)
}

/// Drops every staged output, leaving no temporary behind.
pub fn discard() {
    pending().discard();
}

/// For a signal handler: stops every later stage and commit, then discards what is staged,
/// waiting at most `patience` for an output being staged (or committed) to finish, since a
/// stream commit may wait on a reader forever.
pub fn interrupt(patience: std::time::Duration) {
    INTERRUPTED.store(true, Ordering::SeqCst);
    let start = std::time::Instant::now();
    loop {
        match PENDING.try_lock() {
            Ok(mut set) => return set.discard(),
            Err(std::sync::TryLockError::Poisoned(p)) => return p.into_inner().discard(),
            Err(std::sync::TryLockError::WouldBlock) if start.elapsed() < patience => {
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            Err(std::sync::TryLockError::WouldBlock) => return,
        }
    }
}

/// Fails when `path` (given to `flag`) ends in the extension of a format other than `ext`, the
/// one `flag` writes (`what`): a usage error, before any work.
pub fn expect_extension(flag: &str, path: &Path, ext: &str, what: &str) -> Result<()> {
    match output_files::foreign_extension(path, ext) {
        None => Ok(()),
        Some(named) => Err(UsageError(format!(
            "{flag} {}: .{} names {named}, but {flag} writes {what} (.{ext})",
            path.display(),
            path.extension().unwrap_or_default().to_string_lossy()
        ))
        .into()),
    }
}

/// Fails unless `path` is a regular file (through links) that can be opened ([`check_paths`]
/// with one input and no output).
pub fn check_input(role: &str, path: &Path) -> Result<()> {
    check_paths(&[(role, path)], &[])
}

/// Fails unless the input `path` (given as `role`) is a regular file of at most `limit` bytes,
/// the bound named by `bound` in the message (a flag that raises it, or where it is stated).
pub fn check_size(role: &str, path: &Path, limit: u64, bound: &str) -> Result<()> {
    match nonexp_grid::input_file::open(path, limit) {
        Ok(_) => Ok(()),
        Err(e) if e.is_bad_input() => Err(UsageError(format!("{e} ({role}; {bound})")).into()),
        Err(e) => Err(anyhow::Error::new(e).context(format!("reading {role}"))),
    }
}

/// Checks a subcommand's files before any work ([`output_files::check_run`]): usage errors
/// (exit status 2), except an output directory that cannot be made or written (1: an I/O
/// failure, as it would be at the end).
pub fn check_paths(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<()> {
    match output_files::check_run(inputs, outputs) {
        Ok(()) => Ok(()),
        Err(OutputProblem::Unusable(m)) => Err(UsageError(m).into()),
        Err(OutputProblem::Io(m, cause)) => Err(anyhow::Error::msg(cause).context(m)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    #[test]
    fn creates_parents_and_replaces() -> Result<()> {
        let dir = tempfile::tempdir()?;
        let target = dir.path().join("a/b/c.txt");
        write(&target, b"one")?;
        commit()?;
        write(&target, b"two")?;
        assert_eq!(fs::read(&target)?, b"one", "staged, not yet committed");
        commit()?;
        assert_eq!(fs::read(&target)?, b"two");
        // No temp files are left behind.
        assert_eq!(fs::read_dir(dir.path().join("a/b"))?.count(), 1);
        assert!(write(dir.path(), b"x").is_err());
        Ok(())
    }
}
