//! A program's output files, checked before its work and committed together after it.
//!
//! A run with several outputs (an image, its preview and a report; a chart's CSV, table and
//! picture) should leave all of them or none: a report that cannot be written, a full disk
//! before the last file, or a name the file system refuses must not leave the others behind
//! looking complete. [`check`] finds what can be found before the work (a name too long, a
//! directory that cannot be written, a block device); [`OutputSet`] stages every output
//! ([`atomic_file::stage`]) and renames them all at the end, holding a lock on each output
//! directory, so that two runs writing the same names leave the whole set of one of them.

use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use crate::atomic_file::{self, Destination, Staged};

/// The longest file name (one path component, in bytes) the file systems we run on accept.
pub const NAME_MAX: usize = 255;

/// Why an output cannot be written.
#[derive(Debug)]
pub enum OutputProblem {
    /// The path cannot name an output: a directory, a block device, a socket, a link loop, or
    /// a name longer than [`NAME_MAX`]. The user's to fix.
    Unusable(String),
    /// The file system refuses (no permission, no such device): what was tried, and why it
    /// failed.
    Io(String, String),
}

impl fmt::Display for OutputProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutputProblem::Unusable(m) => f.write_str(m),
            OutputProblem::Io(m, cause) => write!(f, "{m}: {cause}"),
        }
    }
}

impl std::error::Error for OutputProblem {}

/// The directory a file lives in (`.` for a bare file name).
fn directory_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Fails unless `out` can be written: a name the file system accepts, where a file can be
/// created (its nearest existing ancestor is a directory that can be written, probed with a
/// file of our own, removed at once), or a stream such as `/dev/stdout`.
pub fn check(out: &Path) -> Result<(), OutputProblem> {
    check_name_lengths(out, out)?;
    let target = match atomic_file::destination(out) {
        Ok(Destination::Stream(_)) => return Ok(()),
        Ok(Destination::File(target)) => target,
        Err(e) if e.kind() == io::ErrorKind::InvalidInput => {
            return Err(OutputProblem::Unusable(e.to_string()))
        }
        Err(e) => return Err(OutputProblem::Io(out.display().to_string(), e.to_string())),
    };
    check_name_lengths(out, &target)?;
    let parent = directory_of(&target);
    let dir = parent
        .ancestors()
        .find(|d| !d.as_os_str().is_empty() && d.exists())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    if !dir.is_dir() {
        return Err(OutputProblem::Io(
            format!("{}: {} is not a directory", out.display(), dir.display()),
            "an output's directory must be a directory".to_string(),
        ));
    }
    let probe = dir.join(format!(".nonexp-probe-{}", std::process::id()));
    fs::OpenOptions::new().write(true).create_new(true).open(&probe).map_err(|e| {
        OutputProblem::Io(
            format!("{}: cannot write in {}", out.display(), dir.display()),
            e.to_string(),
        )
    })?;
    let _ = fs::remove_file(&probe);
    Ok(())
}

/// Checks a run's files before any work: every input is a regular file that can be opened
/// (see [`crate::input_file`]), no output is a directory, names an input (through links,
/// `..` or hard links) or another output, and every output can be written ([`check`]).
/// `(role, path)` pairs; the role (an argument name or flag) goes into the message. A problem
/// with the machine rather than the names (an unwritable directory) is an
/// [`OutputProblem::Io`]; every other is [`OutputProblem::Unusable`].
pub fn check_run(inputs: &[(&str, &Path)], outputs: &[(&str, &Path)]) -> Result<(), OutputProblem> {
    use OutputProblem::{Io, Unusable};
    for (role, path) in inputs {
        if let Err(e) = crate::input_file::open(path, u64::MAX) {
            return Err(if e.is_bad_input() {
                Unusable(format!("{e} ({role})"))
            } else {
                Io(format!("reading {role}"), e.to_string())
            });
        }
    }
    for (i, (flag, out)) in outputs.iter().enumerate() {
        if out.is_dir() {
            return Err(Unusable(format!(
                "{}: is a directory, expected a file path ({flag})",
                out.display()
            )));
        }
        if let Some((role, input)) = inputs.iter().find(|(_, input)| same_file(out, input)) {
            return Err(Unusable(format!(
                "refusing to overwrite the input file {} ({role}) with {flag} {}",
                input.display(),
                out.display()
            )));
        }
        let earlier = outputs.iter().take(i);
        if let Some((other_flag, _)) =
            earlier.into_iter().find(|(_, o)| o == out || same_file(out, o))
        {
            return Err(Unusable(format!(
                "{other_flag} and {flag} name the same file {}",
                out.display()
            )));
        }
        check(out).map_err(|e| match e {
            Unusable(m) => Unusable(format!("{m} ({flag})")),
            Io(m, cause) => Io(format!("{m} ({flag})"), cause),
        })?;
    }
    Ok(())
}

/// Fails when a component of `path` (the output `out`, or where its links lead) is longer than
/// [`NAME_MAX`].
fn check_name_lengths(out: &Path, path: &Path) -> Result<(), OutputProblem> {
    for part in path.components() {
        let len = part.as_os_str().len();
        if len > NAME_MAX {
            return Err(OutputProblem::Unusable(format!(
                "{}: a name in it is {len} bytes long, over the {NAME_MAX} a file name may have",
                out.display()
            )));
        }
    }
    Ok(())
}

/// Whether `a` and `b` name the same existing file (through symlinks, `..`, hard links).
#[must_use]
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

/// File extensions that name a format this project reads or writes, with that format's name.
const KNOWN_EXTENSIONS: [(&str, &str); 18] = [
    ("nxg", "a nonexp grid"),
    ("npy", "a NumPy array"),
    ("vol", "a Mitsuba 3 volume"),
    ("vdb", "an OpenVDB file"),
    ("nvdb", "a NanoVDB file"),
    ("exr", "an OpenEXR image"),
    ("png", "a PNG image"),
    ("jpg", "a JPEG image"),
    ("jpeg", "a JPEG image"),
    ("csv", "a CSV table"),
    ("json", "a JSON document"),
    ("md", "a Markdown table"),
    ("xml", "a Mitsuba scene"),
    ("obj", "a Wavefront OBJ mesh"),
    ("mtl", "a material library"),
    ("gltf", "a glTF scene"),
    ("glb", "a binary glTF scene"),
    ("ply", "a PLY mesh"),
];

/// When `path`'s extension names a format other than `expected` (an extension, without the
/// dot), what it names: writing one format under another's name makes a file that every
/// reader, this tool included, refuses. Unknown extensions and none are accepted.
#[must_use]
pub fn foreign_extension(path: &Path, expected: &str) -> Option<&'static str> {
    let ext = path.extension()?.to_str()?.to_ascii_lowercase();
    if ext == expected || (expected == "jpg" && ext == "jpeg") {
        return None;
    }
    KNOWN_EXTENSIONS.iter().find(|(known, _)| *known == ext).map(|(_, what)| *what)
}

/// Outputs staged and not yet committed, in the order they were written.
#[derive(Debug, Default)]
pub struct OutputSet {
    staged: Vec<Staged>,
    /// Directories made for the staged outputs, outermost first: removed again (when empty)
    /// if the outputs are discarded, so that a failed run leaves no trace.
    made_directories: Vec<PathBuf>,
}

impl OutputSet {
    /// An empty set.
    #[must_use]
    pub const fn new() -> Self {
        OutputSet { staged: Vec::new(), made_directories: Vec::new() }
    }

    /// Stages what `body` writes for `path` (see [`atomic_file::stage`]), creating the parent
    /// directory if it is missing; a later output for the same file replaces an earlier one.
    pub fn stage<F>(&mut self, path: &Path, body: F) -> io::Result<()>
    where
        F: FnOnce(&mut dyn io::Write) -> io::Result<()>,
    {
        if path.is_dir() {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("{} is a directory, expected a file path", path.display()),
            ));
        }
        let dir = directory_of(path);
        let mut missing: Vec<PathBuf> = dir
            .ancestors()
            .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
            .map(Path::to_path_buf)
            .collect();
        missing.reverse();
        fs::create_dir_all(&dir)?;
        self.made_directories.extend(missing);
        let staged = atomic_file::stage(path, body)?;
        self.staged.retain(|s| s.target() != staged.target());
        self.staged.push(staged);
        Ok(())
    }

    /// Puts every staged output in place, under a lock on each of their directories (taken in
    /// one order, so that concurrent runs cannot deadlock). Streams go first: a write into a
    /// FIFO or device can fail (`/dev/full`) where a rename in one directory does not, and it
    /// cannot be taken back. An error names the output that failed and those already in place.
    pub fn commit(&mut self) -> io::Result<()> {
        let mut staged = std::mem::take(&mut self.staged);
        self.made_directories.clear();
        staged.sort_by_key(|s| !s.is_stream());
        let mut dirs: Vec<PathBuf> = staged
            .iter()
            .filter(|s| !s.is_stream())
            .filter_map(|s| fs::canonicalize(directory_of(s.target())).ok())
            .collect();
        dirs.sort();
        dirs.dedup();
        let mut locks = Vec::with_capacity(dirs.len());
        for dir in &dirs {
            let handle = fs::File::open(dir)?;
            handle.lock()?;
            locks.push(handle);
        }
        let mut committed: Vec<String> = Vec::new();
        for s in staged {
            let path = s.path().display().to_string();
            if let Err(e) = s.commit() {
                let done = if committed.is_empty() {
                    String::new()
                } else {
                    format!(" (already written: {})", committed.join(", "))
                };
                return Err(io::Error::new(e.kind(), format!("writing {path}: {e}{done}")));
            }
            committed.push(path);
        }
        drop(locks);
        Ok(())
    }

    /// Drops every staged output, leaving no temporary behind.
    pub fn discard(&mut self) {
        self.staged.clear();
        for dir in self.made_directories.drain(..).rev() {
            let _ = fs::remove_dir(dir);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn foreign_extensions_are_named() {
        assert_eq!(foreign_extension(Path::new("out.npy"), "nxg"), Some("a NumPy array"));
        assert_eq!(foreign_extension(Path::new("out.NXG"), "nxg"), None);
        assert_eq!(foreign_extension(Path::new("out.grid"), "nxg"), None);
        assert_eq!(foreign_extension(Path::new("out"), "nxg"), None);
        assert_eq!(foreign_extension(Path::new("a.exr"), "png"), Some("an OpenEXR image"));
    }

    #[test]
    fn outputs_appear_together_at_commit() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("x/a.txt"), dir.path().join("x/b.txt"));
        let mut set = OutputSet::new();
        set.stage(&a, |w| w.write_all(b"one")).unwrap();
        set.stage(&b, |w| w.write_all(b"two")).unwrap();
        set.stage(&a, |w| w.write_all(b"three")).unwrap();
        assert!(!a.exists() && !b.exists());
        set.commit().unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"three");
        assert_eq!(fs::read(&b).unwrap(), b"two");
        assert_eq!(fs::read_dir(dir.path().join("x")).unwrap().count(), 2, "no temporaries");
        set.stage(&a, |w| w.write_all(b"dropped")).unwrap();
        set.stage(&dir.path().join("new/deeper/c.txt"), |w| w.write_all(b"c")).unwrap();
        set.discard();
        assert_eq!(fs::read(&a).unwrap(), b"three");
        assert_eq!(fs::read_dir(dir.path().join("x")).unwrap().count(), 2);
        assert!(!dir.path().join("new").exists(), "the directories made for it are gone too");
    }

    #[test]
    fn names_too_long_and_unwritable_places_are_found_before_the_work() {
        let dir = tempfile::tempdir().unwrap();
        let long = dir.path().join("n".repeat(NAME_MAX + 1));
        assert!(matches!(check(&long), Err(OutputProblem::Unusable(m)) if m.contains("256 bytes")));
        assert!(check(&dir.path().join("n".repeat(NAME_MAX))).is_ok());
        assert!(matches!(check(dir.path()), Err(OutputProblem::Unusable(_))));
        #[cfg(unix)]
        assert!(check(Path::new("/dev/null")).is_ok());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0, "the probe is removed");
    }
}
