//! Standard output for reports and results: a write that fails is remembered and turns the
//! exit status to 1, since a result the user cannot see is a lost result.
//!
//! The standard library treats a closed standard output (`>&-`) as a sink that accepts every
//! byte, so the closed descriptor is found at start, by trying to duplicate it. A broken pipe
//! (`nonexp ... | head`) is the reader's choice and ends the output quietly.

use std::fmt;
use std::io::{self, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError};

/// Whether anything was written (or tried to be).
static WROTE: AtomicBool = AtomicBool::new(false);

/// The first failure of a write to standard output, as a message.
static FAILURE: Mutex<Option<String>> = Mutex::new(None);

/// The report of a command another program runs ([`captured`]), kept for it instead of printed:
/// a library's caller (a notebook) has no use for the process's standard output.
static CAPTURED: Mutex<Option<String>> = Mutex::new(None);

fn record(failure: String) {
    let mut first = FAILURE.lock().unwrap_or_else(PoisonError::into_inner);
    first.get_or_insert(failure);
}

/// Whether standard output is open. A process started with it closed finds it open on
/// `/dev/null`: the standard library reopens closed standard descriptors there, read-write,
/// before `main`, where a shell's `>/dev/null` opens it write-only. So on Linux a descriptor 1
/// that is `/dev/null` opened read-write was closed.
pub fn is_open() -> bool {
    let Ok(target) = std::fs::read_link("/proc/self/fd/1") else { return true };
    let Ok(info) = std::fs::read_to_string("/proc/self/fdinfo/1") else { return true };
    let flags = info
        .lines()
        .find_map(|l| l.strip_prefix("flags:"))
        .and_then(|f| u32::from_str_radix(f.trim(), 8).ok());
    let read_write = flags.is_some_and(|f| f & 0o3 == 0o2);
    !(target == std::path::Path::new("/dev/null") && read_write)
}

/// Fails at once when standard output is closed, for commands whose result goes there.
pub fn require_open() -> anyhow::Result<()> {
    if is_open() {
        Ok(())
    } else {
        anyhow::bail!("standard output is closed: the results would be lost")
    }
}

/// Writes `args` (what `say!` formats), remembering a failure.
pub fn write(args: fmt::Arguments<'_>) {
    if let Some(report) = CAPTURED.lock().unwrap_or_else(PoisonError::into_inner).as_mut() {
        // Writing to a String cannot fail.
        let _ = fmt::Write::write_fmt(report, args);
        return;
    }
    WROTE.store(true, Ordering::Relaxed);
    let result = io::stdout().lock().write_fmt(args);
    if let Err(e) = result {
        if e.kind() != io::ErrorKind::BrokenPipe {
            record(format!("writing to standard output: {e}"));
        }
    }
}

/// At the end of a command: flushes standard output and fails if any write to it failed, or if
/// it is closed and something was written to it.
pub fn finish() -> anyhow::Result<()> {
    if let Err(e) = io::stdout().flush() {
        if e.kind() != io::ErrorKind::BrokenPipe {
            record(format!("writing to standard output: {e}"));
        }
    }
    if WROTE.load(Ordering::Relaxed) && !is_open() {
        record("standard output is closed: the report was lost".to_string());
    }
    match FAILURE.lock().unwrap_or_else(PoisonError::into_inner).take() {
        Some(failure) => Err(anyhow::Error::msg(failure)),
        None => Ok(()),
    }
}

/// Runs `body` with everything it writes to standard output kept and returned beside its
/// result. Callers run one body at a time (`crate::invoke` holds a lock).
pub fn captured<T>(body: impl FnOnce() -> T) -> (T, String) {
    *CAPTURED.lock().unwrap_or_else(PoisonError::into_inner) = Some(String::new());
    let result = body();
    let report = CAPTURED.lock().unwrap_or_else(PoisonError::into_inner).take();
    (result, report.unwrap_or_default())
}
