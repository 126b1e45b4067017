//! Input files checked before a byte of them is read: every file the tool reads must be a
//! regular file (through symbolic links) no longer than a bound its caller states.
//!
//! Reading a path blindly is how `/dev/zero` named as a material library takes all the memory
//! of a machine, a FIFO hangs a run forever, and a gigabyte of something else is read whole
//! before its first four bytes are found wrong. The file is opened non-blocking (a FIFO swapped
//! in after the check cannot hang the open), checked again through the open handle, and read
//! through a `take` of one byte past the bound, so a file that grows while it is read is
//! caught too.

use std::fmt;
use std::fs::{self, File};
use std::io::{self, Read};
use std::path::{Path, PathBuf};

/// What is wrong with an input file, before or while it is read.
#[derive(Debug)]
pub enum Problem {
    /// Nothing exists at the path.
    Missing,
    /// The path is a directory.
    Directory,
    /// A device, FIFO or socket: reading it may never end, or never begin.
    NotRegular(&'static str),
    /// The file is longer than the caller's bound (`len` may be a lower bound, for a file that
    /// grew while it was read).
    TooLarge {
        /// The file's length in bytes.
        len: u64,
        /// The caller's bound in bytes.
        limit: u64,
    },
    /// The first bytes show a file of another kind.
    WrongKind(String),
    /// The file system refused (permissions, I/O errors).
    Io(io::Error),
}

/// An input file that cannot be read, with its path.
#[derive(Debug)]
pub struct InputFileError {
    /// The path as given.
    pub path: PathBuf,
    /// What is wrong with it.
    pub problem: Problem,
}

impl InputFileError {
    /// Whether the input itself is at fault (exit status 2) rather than the machine (1).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        !matches!(self.problem, Problem::Io(_))
    }

    /// The error as the `io::Error` a plain open would have given, for callers whose error
    /// type has room for I/O failures only: a missing file is `NotFound`, a refusal of the
    /// file system its own error; what is wrong with the file itself comes back as `Err`.
    pub fn into_io_error(self) -> Result<io::Error, InputFileError> {
        match self.problem {
            Problem::Io(e) => Ok(e),
            Problem::Missing => Ok(io::Error::new(io::ErrorKind::NotFound, "no such file")),
            _ => Err(self),
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::Missing => write!(f, "no such file"),
            Problem::Directory => write!(f, "is a directory, expected a file"),
            Problem::NotRegular(kind) => write!(f, "is {kind}, not a regular file"),
            Problem::TooLarge { len, limit } => write!(
                f,
                "is {}, over the limit of {} for this input",
                human_bytes(*len),
                human_bytes(*limit)
            ),
            Problem::WrongKind(what) => write!(f, "{what}"),
            Problem::Io(e) => write!(f, "cannot be read ({e})"),
        }
    }
}

impl fmt::Display for InputFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.problem)
    }
}

impl std::error::Error for InputFileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match &self.problem {
            Problem::Io(e) => Some(e),
            _ => None,
        }
    }
}

/// `bytes` in the unit that reads best (`3.2 GiB`).
#[must_use]
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    match bytes {
        0..=1023 => format!("{bytes} B"),
        1024..=1_048_575 => format!("{:.1} KiB", b / 1024.0),
        1_048_576..=1_073_741_823 => format!("{:.1} MiB", b / 1_048_576.0),
        _ => format!("{:.1} GiB", b / 1_073_741_824.0),
    }
}

/// A size as a person types it ([`human_bytes`]'s inverse): bytes, or a number with `K`, `M`, `G` or `T` (powers of 1024, an optional `iB` or
/// `B` after them), e.g. `512M`, `1.5G`, `8GiB`.
#[must_use = "the parsed size or why it is not one"]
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

/// The kind of a file that is neither a regular file nor a directory, as a message names it.
fn kind_of(file_type: fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if file_type.is_char_device() {
            return "a character device";
        }
        if file_type.is_block_device() {
            return "a block device";
        }
        if file_type.is_socket() {
            return "a socket";
        }
    }
    let _ = file_type;
    "not a file"
}

/// Why `meta` cannot be read as an input, if it cannot.
fn check(meta: &fs::Metadata, limit: u64) -> Result<(), Problem> {
    if meta.is_dir() {
        return Err(Problem::Directory);
    }
    if !meta.is_file() {
        return Err(Problem::NotRegular(kind_of(meta.file_type())));
    }
    if meta.len() > limit {
        return Err(Problem::TooLarge { len: meta.len(), limit });
    }
    Ok(())
}

/// Opens `path` for reading if it is a regular file of at most `limit` bytes: the open file and
/// its length.
pub fn open(path: &Path, limit: u64) -> Result<(File, u64), InputFileError> {
    let fail = |problem| InputFileError { path: path.to_path_buf(), problem };
    let meta = match fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Err(fail(Problem::Missing)),
        Err(e) => return Err(fail(Problem::Io(e))),
    };
    check(&meta, limit).map_err(fail)?;
    let mut options = fs::OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(|e| fail(Problem::Io(e)))?;
    let meta = file.metadata().map_err(|e| fail(Problem::Io(e)))?;
    check(&meta, limit).map_err(fail)?;
    Ok((file, meta.len()))
}

/// Reads all of `path` if it is a regular file of at most `limit` bytes.
pub fn read(path: &Path, limit: u64) -> Result<Vec<u8>, InputFileError> {
    read_after_prefix(path, limit, 0, |_| Ok(()))
}

/// Reads `path` as [`read`] does, once its first `prefix` bytes (fewer in a shorter file) pass
/// `check`: a file of another kind is refused after a few bytes, not after all of them.
pub fn read_after_prefix(
    path: &Path,
    limit: u64,
    prefix: usize,
    check: impl FnOnce(&[u8]) -> Result<(), String>,
) -> Result<Vec<u8>, InputFileError> {
    let (file, len) = open(path, limit)?;
    let fail = |problem| InputFileError { path: path.to_path_buf(), problem };
    let mut reader = file.take(limit.saturating_add(1));
    let mut bytes = Vec::with_capacity(prefix);
    reader
        .by_ref()
        .take(prefix as u64)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(Problem::Io(e)))?;
    check(&bytes).map_err(|what| fail(Problem::WrongKind(what)))?;
    bytes.reserve(usize::try_from(len).unwrap_or(0).saturating_sub(bytes.len()));
    reader.read_to_end(&mut bytes).map_err(|e| fail(Problem::Io(e)))?;
    if bytes.len() as u64 > limit {
        return Err(fail(Problem::TooLarge { len: bytes.len() as u64, limit }));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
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
    fn regular_files_within_the_bound_are_read() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.txt");
        fs::write(&path, b"12345").unwrap();
        assert_eq!(read(&path, 5).unwrap(), b"12345");
        let e = read(&path, 4).unwrap_err();
        assert!(matches!(e.problem, Problem::TooLarge { len: 5, limit: 4 }), "{e}");
        assert!(e.is_bad_input());
        assert!(e.to_string().contains("a.txt: is 5 B, over the limit of 4 B"), "{e}");
    }

    #[test]
    fn missing_files_and_directories_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = read(&dir.path().join("nope"), 10).unwrap_err();
        assert!(matches!(e.problem, Problem::Missing) && e.to_string().ends_with("no such file"));
        let e = read(dir.path(), 10).unwrap_err();
        assert!(matches!(e.problem, Problem::Directory), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn devices_fifos_and_links_to_them_are_refused_without_reading() {
        let dir = tempfile::tempdir().unwrap();
        let e = read(Path::new("/dev/zero"), u64::MAX).unwrap_err();
        assert!(e.to_string().contains("/dev/zero: is a character device"), "{e}");
        let fifo = dir.path().join("pipe");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status().unwrap();
        assert!(made.success());
        let e = read(&fifo, u64::MAX).unwrap_err();
        assert!(e.to_string().contains("is a FIFO (named pipe)"), "{e}");
        let link = dir.path().join("link");
        std::os::unix::fs::symlink(&fifo, &link).unwrap();
        assert!(matches!(read(&link, u64::MAX).unwrap_err().problem, Problem::NotRegular(_)));
    }

    #[test]
    fn files_of_another_kind_are_refused_from_their_first_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.bin");
        fs::write(&path, vec![7u8; 1 << 20]).unwrap();
        let mut seen = 0;
        let e = read_after_prefix(&path, u64::MAX, 4, |head| {
            seen = head.len();
            Err(format!("starts with {head:?}"))
        })
        .unwrap_err();
        assert_eq!(seen, 4);
        assert!(e.is_bad_input() && e.to_string().ends_with("big.bin: starts with [7, 7, 7, 7]"));
        let all = read_after_prefix(&path, u64::MAX, 4, |_| Ok(())).unwrap();
        assert_eq!(all.len(), 1 << 20);
        assert!(read_after_prefix(&path, 1000, 4, |_| Ok(())).is_err());
    }

    #[test]
    fn a_missing_grid_file_stays_an_io_not_found() {
        let dir = tempfile::tempdir().unwrap();
        let e = crate::format::load(dir.path().join("none.nxg")).unwrap_err();
        assert!(
            matches!(&e, crate::format::FormatError::Io(io) if io.kind() == io::ErrorKind::NotFound),
            "{e:?}"
        );
        let e = crate::format::load(dir.path()).unwrap_err();
        assert!(
            matches!(&e, crate::format::FormatError::Io(io) if io.kind() == io::ErrorKind::InvalidInput),
            "{e:?}"
        );
    }

    #[test]
    fn sizes_read_in_their_unit() {
        assert_eq!(human_bytes(1023), "1023 B");
        assert_eq!(human_bytes(1536), "1.5 KiB");
        assert_eq!(human_bytes(64 << 20), "64.0 MiB");
        assert_eq!(human_bytes(3 << 30), "3.0 GiB");
    }
}
