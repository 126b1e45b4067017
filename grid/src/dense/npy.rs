//! NumPy `.npy` files holding a float32 array of shape `(nz, ny, nx)` or `(nz, ny, nx, 3)`
//! (indexed `[z, y, x]`, C order, so x is fastest).
//!
//! The format: the magic `\x93NUMPY`, a major and a minor version byte (1.0, 2.0 or 3.0), the
//! header length (`u16` little-endian in 1.0, `u32` in 2.0 and 3.0), then the header, a Python
//! dict literal such as `{'descr': '<f4', 'fortran_order': False, 'shape': (64, 64, 64), }`
//! padded with spaces and ended by a newline, then the raw array data.
//!
//! Why a hand-written parser rather than the `npyz` crate: the subset we accept is tiny (one
//! dtype, one shape rank, C order), and what matters is the error for everything else: say
//! which dtype was found and how to convert it, say which shapes are accepted, cap the header and
//! the data size before allocating. A general reader would hand back its own error types for
//! dtypes it supports and we reject anyway, and it would add a dependency tree to a crate that
//! otherwise has two small ones. The parser below accepts the Python literal subset NumPy writes
//! (dict, tuple, list, str, int, True/False/None) and nothing else.

use core::fmt;
use std::io::{self, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use super::{count_rest, fill, read_values, DenseVolume, ShortRead};
use crate::atomic_file::write_with;
use crate::sparse::{ChannelKind, SparseGrid, MAX_RESOLUTION};

/// The `.npy` magic string.
pub const MAGIC: &[u8; 6] = b"\x93NUMPY";
/// Longest header accepted (NumPy itself writes a few hundred bytes).
pub const MAX_HEADER_BYTES: u32 = 1 << 16;

/// Why a `.npy` file could not be read.
#[derive(Debug)]
#[non_exhaustive]
pub enum NpyError {
    /// Reading failed.
    Io(std::io::Error),
    /// The file does not start with `\x93NUMPY`.
    BadMagic,
    /// A format version other than 1.0, 2.0, 3.0.
    Version {
        /// The major version byte found.
        major: u8,
        /// The minor version byte found.
        minor: u8,
    },
    /// The header length field is larger than [`MAX_HEADER_BYTES`].
    HeaderTooLong(u64),
    /// The file ends inside the preamble or the header.
    TruncatedHeader {
        /// Bytes the preamble and header need, from the start of the file.
        expected: u64,
        /// Bytes the file holds.
        found: u64,
    },
    /// The header is not a dict literal with the required keys.
    Header(String),
    /// The dtype is not float32.
    Dtype(String),
    /// The array is stored in Fortran (column-major) order.
    FortranOrder,
    /// The shape is not `(nz, ny, nx)` or `(nz, ny, nx, 3)`.
    Shape(Vec<u64>),
    /// An edge is zero or above [`MAX_RESOLUTION`].
    Resolution(u64),
    /// The data is shorter than the shape implies.
    TruncatedData {
        /// Byte offset of the data (the end of the header).
        offset: u64,
        /// Bytes of data the shape implies, 4 per value.
        expected: u64,
        /// Bytes of data the file holds.
        found: u64,
    },
    /// Bytes follow the array data.
    TrailingBytes {
        /// Byte offset of the end of the data.
        offset: u64,
        /// Bytes that follow it.
        extra: u64,
    },
}

fn shape_text(shape: &[u64]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!("({})", shape.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")),
    }
}

/// A readable name for a NumPy dtype string such as `<f8`.
fn dtype_name(descr: &str) -> String {
    let body = descr.trim_start_matches(['<', '>', '|', '=']);
    let (kind, size) = body.split_at(body.find(|c: char| c.is_ascii_digit()).unwrap_or(body.len()));
    let bits = size.parse::<u32>().ok().map(|s| s * 8);
    let base = match kind {
        "f" => "float",
        "i" => "int",
        "u" => "uint",
        "c" => "complex",
        "b" => return "bool".into(),
        "S" | "a" => return "bytes".into(),
        "U" => return "str".into(),
        "O" => return "object".into(),
        "V" => return "void".into(),
        _ => return "unknown dtype".into(),
    };
    match bits {
        Some(bits) => format!("{base}{bits}"),
        None => base.into(),
    }
}

impl fmt::Display for NpyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const CONVERT: &str = "the grid needs float32: convert with np.save(path, a.astype('<f4'))";
        match self {
            NpyError::Io(e) => write!(f, "read failed: {e}"),
            NpyError::BadMagic => write!(f, "not a NumPy .npy file (it does not start with \\x93NUMPY)"),
            NpyError::Version { major, minor } => {
                write!(f, "unsupported .npy format version {major}.{minor} (this reader knows 1.0, 2.0 and 3.0)")
            }
            NpyError::HeaderTooLong(len) => {
                write!(f, ".npy header length {len} exceeds {MAX_HEADER_BYTES} bytes (corrupt file?)")
            }
            NpyError::TruncatedHeader { expected, found } => {
                write!(f, "truncated: the .npy preamble and header need {expected} bytes, file has {found}")
            }
            NpyError::Header(msg) => write!(f, "malformed .npy header: {msg}"),
            NpyError::Dtype(descr) if descr.starts_with('[') => {
                write!(f, "structured dtype {descr} is not supported: {CONVERT}")
            }
            NpyError::Dtype(descr) => write!(f, "dtype '{descr}' ({}) is not supported: {CONVERT}", dtype_name(descr)),
            NpyError::FortranOrder => write!(
                f,
                "array is stored in Fortran order: save a C-ordered array (np.save(path, np.ascontiguousarray(a)))"
            ),
            NpyError::Shape(shape) if shape.len() == 4 => write!(
                f,
                "shape {} has {} channels: expected (nz, ny, nx) indexed [z, y, x], or (nz, ny, nx, 3) for RGB",
                shape_text(shape),
                shape.get(3).copied().unwrap_or(0)
            ),
            NpyError::Shape(shape) => write!(
                f,
                "shape {} is not 3-D: expected (nz, ny, nx) indexed [z, y, x], or (nz, ny, nx, 3) for RGB",
                shape_text(shape)
            ),
            NpyError::Resolution(n) => write!(f, "resolution {n} outside 1..={MAX_RESOLUTION}"),
            NpyError::TruncatedData { offset, expected, found } => write!(
                f,
                "truncated: expected {expected} bytes of array data at offset {offset}, file has {found} there"
            ),
            NpyError::TrailingBytes { offset, extra } => {
                write!(f, "{extra} unexpected bytes after the array data (which ends at offset {offset})")
            }
        }
    }
}

impl std::error::Error for NpyError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            NpyError::Io(e) => Some(e),
            _ => None,
        }
    }
}

/// A Python literal as found in a `.npy` header.
#[derive(Clone, Debug, PartialEq)]
enum Lit {
    Str(String),
    Int(u64),
    Bool(bool),
    None,
    Seq(Vec<Lit>),
    Dict(Vec<(Lit, Lit)>),
}

/// Recursive-descent parser over the header bytes.
struct Parser<'a> {
    s: &'a [u8],
    i: usize,
}

const MAX_DEPTH: u32 = 16;

impl Parser<'_> {
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }
    fn skip_ws(&mut self) {
        while self.peek().is_some_and(|c| c.is_ascii_whitespace()) {
            self.i += 1;
        }
    }
    fn err<T>(&self, what: &str) -> Result<T, String> {
        match self.peek() {
            Some(c) => Err(format!("{what} at byte {} (found {:?})", self.i, char::from(c))),
            None => Err(format!("{what} at byte {} (end of header)", self.i)),
        }
    }
    fn expect(&mut self, c: u8) -> Result<(), String> {
        self.skip_ws();
        if self.peek() == Some(c) {
            self.i += 1;
            Ok(())
        } else {
            self.err(&format!("expected {:?}", char::from(c)))
        }
    }
    fn value(&mut self, depth: u32) -> Result<Lit, String> {
        if depth > MAX_DEPTH {
            return self.err("nesting too deep");
        }
        self.skip_ws();
        match self.peek() {
            Some(b'{') => {
                self.i += 1;
                let mut items = Vec::new();
                loop {
                    self.skip_ws();
                    if self.peek() == Some(b'}') {
                        self.i += 1;
                        return Ok(Lit::Dict(items));
                    }
                    let key = self.value(depth + 1)?;
                    self.expect(b':')?;
                    let value = self.value(depth + 1)?;
                    items.push((key, value));
                    self.skip_ws();
                    match self.peek() {
                        Some(b',') => self.i += 1,
                        Some(b'}') => {}
                        _ => return self.err("expected ',' or '}' in dict"),
                    }
                }
            }
            Some(open @ (b'(' | b'[')) => {
                let close = if open == b'(' { b')' } else { b']' };
                self.i += 1;
                let mut items = Vec::new();
                loop {
                    self.skip_ws();
                    if self.peek() == Some(close) {
                        self.i += 1;
                        return Ok(Lit::Seq(items));
                    }
                    items.push(self.value(depth + 1)?);
                    self.skip_ws();
                    match self.peek() {
                        Some(b',') => self.i += 1,
                        Some(c) if c == close => {}
                        _ => return self.err("expected ',' or closing bracket"),
                    }
                }
            }
            Some(quote @ (b'\'' | b'"')) => {
                self.i += 1;
                let mut text = Vec::new();
                loop {
                    match self.peek() {
                        None => return self.err("unterminated string"),
                        Some(b'\\') => {
                            self.i += 1;
                            match self.peek() {
                                Some(c) => text.push(c),
                                None => return self.err("unterminated string"),
                            }
                        }
                        Some(c) if c == quote => break,
                        Some(c) => text.push(c),
                    }
                    self.i += 1;
                }
                self.i += 1;
                Ok(Lit::Str(String::from_utf8_lossy(&text).into_owned()))
            }
            Some(b'0'..=b'9') => {
                let mut v: u64 = 0;
                while let Some(d @ b'0'..=b'9') = self.peek() {
                    v = match v.checked_mul(10).and_then(|v| v.checked_add(u64::from(d - b'0'))) {
                        Some(v) => v,
                        None => return self.err("integer too large"),
                    };
                    self.i += 1;
                }
                // Python 2 long suffix, as old NumPy wrote it.
                if matches!(self.peek(), Some(b'L' | b'l')) {
                    self.i += 1;
                }
                Ok(Lit::Int(v))
            }
            Some(b'-') => self.err("negative number"),
            _ => {
                for (word, lit) in
                    [("True", Lit::Bool(true)), ("False", Lit::Bool(false)), ("None", Lit::None)]
                {
                    if self.s.get(self.i..).is_some_and(|r| r.starts_with(word.as_bytes())) {
                        self.i += word.len();
                        return Ok(lit);
                    }
                }
                self.err("expected a Python literal")
            }
        }
    }
}

/// What the header says about the array.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NpyHeader {
    /// The dtype string, e.g. `<f4` (a structured dtype is shown as `[...]`).
    pub descr: String,
    /// Whether the data is column-major (Fortran order), which [`read_npy`] refuses.
    pub fortran_order: bool,
    /// The `shape` tuple as written, outermost axis first (`(nz, ny, nx)` for a volume). Any
    /// rank parses; [`read_npy`] accepts 3, or 4 with 1 or 3 channels last.
    pub shape: Vec<u64>,
}

/// Parses the header dict (the text after the length field).
pub fn parse_header(text: &[u8]) -> Result<NpyHeader, NpyError> {
    let mut p = Parser { s: text, i: 0 };
    let dict = p.value(0).map_err(NpyError::Header)?;
    p.skip_ws();
    if p.i != text.len() {
        return Err(NpyError::Header(format!("unexpected text after the dict at byte {}", p.i)));
    }
    let Lit::Dict(items) = dict else {
        return Err(NpyError::Header("the header is not a dict".into()));
    };
    let get = |key: &'static str| {
        items
            .iter()
            .find(|(k, _)| *k == Lit::Str(key.into()))
            .map(|(_, v)| v)
            .ok_or_else(|| NpyError::Header(format!("missing key '{key}'")))
    };
    let descr = match get("descr")? {
        Lit::Str(s) => s.clone(),
        Lit::Seq(_) => "[...]".into(),
        other => return Err(NpyError::Header(format!("'descr' is {other:?}, expected a string"))),
    };
    let fortran_order = match get("fortran_order")? {
        Lit::Bool(b) => *b,
        other => {
            return Err(NpyError::Header(format!(
                "'fortran_order' is {other:?}, expected True or False"
            )))
        }
    };
    let shape = match get("shape")? {
        Lit::Seq(dims) => dims
            .iter()
            .map(|d| match d {
                Lit::Int(v) => Ok(*v),
                other => Err(NpyError::Header(format!("shape entry {other:?} is not an integer"))),
            })
            .collect::<Result<Vec<u64>, NpyError>>()?,
        other => return Err(NpyError::Header(format!("'shape' is {other:?}, expected a tuple"))),
    };
    Ok(NpyHeader { descr, fortran_order, shape })
}

/// Reads a float32 `(nz, ny, nx)` or `(nz, ny, nx, 3)` array. `<f4` and `>f4` are accepted; everything else is rejected
/// with the reason (see [`NpyError`]). The values are not range-checked here.
pub fn read_npy(mut r: impl Read) -> Result<DenseVolume, NpyError> {
    let mut pre = [0u8; 10];
    let got = fill(&mut r, &mut pre).map_err(NpyError::Io)?;
    let head = pre.get(..got.min(6)).unwrap_or_default();
    if head != &MAGIC[..head.len()] {
        return Err(NpyError::BadMagic);
    }
    if got < pre.len() {
        return Err(NpyError::TruncatedHeader { expected: pre.len() as u64, found: got as u64 });
    }
    let [_, _, _, _, _, _, major, minor, l0, l1] = pre;
    let (header_len, mut offset) = match (major, minor) {
        (1, 0) => (u32::from(u16::from_le_bytes([l0, l1])), 10u64),
        (2, 0) | (3, 0) => {
            let mut more = [0u8; 2];
            let got2 = fill(&mut r, &mut more).map_err(NpyError::Io)?;
            if got2 < 2 {
                return Err(NpyError::TruncatedHeader { expected: 12, found: 10 + got2 as u64 });
            }
            (u32::from_le_bytes([l0, l1, more[0], more[1]]), 12u64)
        }
        _ => return Err(NpyError::Version { major, minor }),
    };
    if header_len > MAX_HEADER_BYTES {
        return Err(NpyError::HeaderTooLong(u64::from(header_len)));
    }
    let mut text = vec![0u8; header_len as usize];
    let got = fill(&mut r, &mut text).map_err(NpyError::Io)?;
    if got < text.len() {
        return Err(NpyError::TruncatedHeader {
            expected: offset + u64::from(header_len),
            found: offset + got as u64,
        });
    }
    offset += u64::from(header_len);
    let header = parse_header(&text)?;
    let swap = match header.descr.as_str() {
        "<f4" => false,
        ">f4" => true,
        _ => return Err(NpyError::Dtype(header.descr)),
    };
    if header.fortran_order {
        return Err(NpyError::FortranOrder);
    }
    let (zyx, channels) = match *header.shape.as_slice() {
        [z, y, x] => ([z, y, x], 1),
        [z, y, x, c @ (1 | 3)] => ([z, y, x], c),
        _ => return Err(NpyError::Shape(header.shape)),
    };
    if let Some(&n) = zyx.iter().find(|&&n| n == 0 || n > u64::from(MAX_RESOLUTION)) {
        return Err(NpyError::Resolution(n));
    }
    let count = zyx.iter().product::<u64>() * channels;
    let values = match read_values(&mut r, count, swap) {
        Ok(v) => v,
        Err(ShortRead::Io(e)) => return Err(NpyError::Io(e)),
        Err(ShortRead::Eof(found)) => {
            return Err(NpyError::TruncatedData { offset, expected: 4 * count, found })
        }
    };
    let extra = count_rest(&mut r).map_err(NpyError::Io)?;
    if extra > 0 {
        return Err(NpyError::TrailingBytes { offset: offset + 4 * count, extra });
    }
    let [z, y, x] = zyx.map(|n| n as u32);
    Ok(DenseVolume { shape: [x, y, z], channels: channels as u32, values, placement: None })
}

/// Writes a float32 `(n, n, n)` array as NumPy does (format version 1.0, `<f4`, C order, the
/// header padded to a multiple of 64 bytes): element `[k, j, i]` holds `value(i, j, k)`, x
/// fastest, as [`read_npy`] and `numpy.load` read it. The data is streamed row by row.
pub fn write_npy(n: u32, w: impl Write, value: impl Fn(u32, u32, u32) -> f32) -> io::Result<()> {
    let mut out = BufWriter::with_capacity(1 << 16, w);
    let mut header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({n}, {n}, {n}), }}");
    while !(MAGIC.len() + 4 + header.len() + 1).is_multiple_of(64) {
        header.push(' ');
    }
    header.push('\n');
    let len = u16::try_from(header.len()).map_err(|_| io::Error::other("npy header too long"))?;
    out.write_all(MAGIC)?;
    out.write_all(&[1, 0])?;
    out.write_all(&len.to_le_bytes())?;
    out.write_all(header.as_bytes())?;
    let mut row = Vec::with_capacity(4 * n as usize);
    for k in 0..n {
        for j in 0..n {
            row.clear();
            for i in 0..n {
                row.extend_from_slice(&value(i, j, k).to_le_bytes());
            }
            out.write_all(&row)?;
        }
    }
    out.flush()
}

/// Writes one channel of the grid as a dense `(n, n, n)` `.npy` ([`write_npy`]), 0 in empty
/// voxels (and everywhere, for a channel the grid does not have). `nonexp import` reads the
/// `sigma_t` and `gamma` files back into the same grid, placed in the unit cube.
pub fn write_channel(grid: &SparseGrid, kind: ChannelKind, w: impl Write) -> io::Result<()> {
    write_npy(grid.resolution(), w, |i, j, k| grid.value(kind, i, j, k).unwrap_or(0.0))
}

/// The file [`save_channels`] writes a channel to: its name, `.npy` (`sigma_t.npy`, ...).
pub fn channel_file(kind: ChannelKind) -> String {
    format!("{}.npy", kind.name())
}

/// Writes every channel of the grid ([`SparseGrid::channel_kinds`]) into the directory `dir`
/// (created if missing) as [`channel_file`], each atomically. Returns the paths written.
///
/// # Errors
/// Writing a file failed (the message names it).
pub fn save_channels(grid: &SparseGrid, dir: &Path) -> io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)
        .map_err(|e| io::Error::new(e.kind(), format!("creating {}: {e}", dir.display())))?;
    let mut written = Vec::new();
    for kind in grid.channel_kinds() {
        let path = dir.join(channel_file(kind));
        write_with(&path, |w| write_channel(grid, kind, w))
            .map_err(|e| io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn header_dicts_as_numpy_writes_them() {
        let h =
            parse_header(b"{'descr': '<f4', 'fortran_order': False, 'shape': (4, 4, 4), }   \n")
                .unwrap();
        assert_eq!(
            h,
            NpyHeader { descr: "<f4".into(), fortran_order: false, shape: vec![4, 4, 4] }
        );
        let h = parse_header(b"{\"shape\":(3,),\"fortran_order\":True,\"descr\":\"|u1\"}").unwrap();
        assert_eq!(h.shape, vec![3]);
        assert!(h.fortran_order);
        let h = parse_header(
            b"{'descr': [('a', '<f4'), ('b', '<i8')], 'fortran_order': False, 'shape': (2L, 2L)}",
        )
        .unwrap();
        assert_eq!(h.descr, "[...]");
        assert_eq!(h.shape, vec![2, 2]);
    }

    #[test]
    fn malformed_headers_say_where() {
        for bad in [
            &b""[..],
            b"{",
            b"{'descr' '<f4'}",
            b"{'descr': '<f4}",
            b"[1, 2]",
            b"{'shape': (-1,)}",
            b"{} x",
        ] {
            let e = parse_header(bad).unwrap_err();
            assert!(matches!(e, NpyError::Header(_)), "{e}");
        }
        let deep = [b'('; 100];
        assert!(parse_header(&deep).unwrap_err().to_string().contains("too deep"));
        let e = parse_header(b"{'descr': '<f4', 'shape': (1, 1, 1)}").unwrap_err();
        assert!(e.to_string().contains("missing key 'fortran_order'"), "{e}");
    }

    #[test]
    fn dtype_names() {
        assert_eq!(dtype_name("<f8"), "float64");
        assert_eq!(dtype_name("<f2"), "float16");
        assert_eq!(dtype_name("|u1"), "uint8");
        assert_eq!(dtype_name("<i4"), "int32");
        assert_eq!(dtype_name("|b1"), "bool");
    }
}
