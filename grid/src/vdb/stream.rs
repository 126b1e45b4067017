//! A bounds-checked cursor over the bytes of a `.vdb` file: every read names the offset it
//! failed at, so a truncated or corrupt file gives an error that says where, never a panic or
//! an allocation the file cannot back.

use super::VdbError;

/// Reads little-endian values from a byte slice, front to back.
pub(crate) struct Stream<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Stream<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Stream<'a> {
        Stream { bytes, pos: 0 }
    }

    /// The byte offset of the next read.
    pub(crate) fn pos(&self) -> usize {
        self.pos
    }

    /// Moves to `offset` (from a grid descriptor), which must lie inside the file.
    pub(crate) fn seek(&mut self, offset: u64, what: &str) -> Result<(), VdbError> {
        match usize::try_from(offset) {
            Ok(o) if o <= self.bytes.len() => {
                self.pos = o;
                Ok(())
            }
            _ => Err(VdbError::new(format!(
                "{what} at byte {offset} lies past the end of the file ({} bytes): the file is truncated or corrupt",
                self.bytes.len()
            ))),
        }
    }

    /// The next `n` bytes.
    pub(crate) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], VdbError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.bytes.len());
        match end {
            Some(end) => {
                let out = &self.bytes[self.pos..end];
                self.pos = end;
                Ok(out)
            }
            None => Err(VdbError::new(format!(
                "truncated: {what} needs {n} bytes at byte {}, but the file has {} bytes",
                self.pos,
                self.bytes.len()
            ))),
        }
    }

    pub(crate) fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], VdbError> {
        let mut out = [0u8; N];
        out.copy_from_slice(self.take(N, what)?);
        Ok(out)
    }

    pub(crate) fn u8(&mut self, what: &str) -> Result<u8, VdbError> {
        Ok(self.array::<1>(what)?[0])
    }

    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, VdbError> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn i32(&mut self, what: &str) -> Result<i32, VdbError> {
        Ok(i32::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn i64(&mut self, what: &str) -> Result<i64, VdbError> {
        Ok(i64::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn u64(&mut self, what: &str) -> Result<u64, VdbError> {
        Ok(u64::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn f64(&mut self, what: &str) -> Result<f64, VdbError> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }

    pub(crate) fn vec3d(&mut self, what: &str) -> Result<[f64; 3], VdbError> {
        Ok([self.f64(what)?, self.f64(what)?, self.f64(what)?])
    }

    pub(crate) fn coord(&mut self, what: &str) -> Result<[i32; 3], VdbError> {
        Ok([self.i32(what)?, self.i32(what)?, self.i32(what)?])
    }

    /// A string stored as a `u32` length and that many bytes (OpenVDB's `readString`). Names
    /// are shown in messages, so bytes that are not UTF-8 are replaced, not refused.
    pub(crate) fn string(&mut self, what: &str) -> Result<String, VdbError> {
        let len = self.u32(what)? as usize;
        Ok(String::from_utf8_lossy(self.take(len, what)?).into_owned())
    }

    /// A bit mask of `words` 64-bit words (OpenVDB's `NodeMask::load`).
    pub(crate) fn mask(&mut self, words: usize, what: &str) -> Result<Vec<u64>, VdbError> {
        let bytes = self.take(words * 8, what)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|c| u64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect())
    }
}
