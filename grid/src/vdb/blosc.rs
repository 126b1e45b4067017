//! Decoding of Blosc 1 chunks, the compression OpenVDB writes by default (`COMPRESS_BLOSC`:
//! byte shuffle with a type size of 4, LZ4, one block per buffer).
//!
//! Written here, over `lz4_flex`, rather than bound from C-Blosc: the chunk format is small
//! and documented (a 16-byte header, block offsets, per block one or `typesize` compressed
//! streams), and a reader of files from anywhere should have bounds checks on every length
//! it is given. Only the codecs OpenVDB can produce through Blosc are needed: LZ4 (its choice)
//! and, for completeness, zlib; the others are refused by name.

use super::VdbError;

const HEADER: usize = 16;
const FLAG_SHUFFLE: u8 = 0x1;
const FLAG_MEMCPYED: u8 = 0x2;
const FLAG_BITSHUFFLE: u8 = 0x4;
const FLAG_DONT_SPLIT: u8 = 0x10;

/// Decompresses one Blosc chunk, which must hold exactly `expected` bytes (OpenVDB knows the
/// size of every buffer it reads and refuses any other).
pub(crate) fn decompress(chunk: &[u8], expected: usize) -> Result<Vec<u8>, VdbError> {
    let bad = |why: String| VdbError::new(format!("corrupt Blosc chunk: {why}"));
    let header = chunk
        .get(..HEADER)
        .ok_or_else(|| bad(format!("{} bytes, shorter than the 16-byte header", chunk.len())))?;
    let word = |at: usize| {
        u32::from_le_bytes([header[at], header[at + 1], header[at + 2], header[at + 3]])
    };
    let (version, flags, typesize) = (header[0], header[2], usize::from(header[3]));
    let (nbytes, blocksize, cbytes) = (word(4) as usize, word(8) as usize, word(12) as usize);
    if version == 0 || version > 2 {
        return Err(bad(format!("format version {version}; Blosc 1 writes versions 1 and 2")));
    }
    if nbytes != expected {
        return Err(bad(format!("holds {nbytes} bytes, the node needs {expected}")));
    }
    if cbytes != chunk.len() {
        return Err(bad(format!(
            "says it is {cbytes} bytes long, the file gives it {}",
            chunk.len()
        )));
    }
    if flags & FLAG_MEMCPYED != 0 {
        let data = chunk.get(HEADER..HEADER + nbytes).ok_or_else(|| {
            bad(format!("an uncompressed chunk of {nbytes} bytes in {} bytes", chunk.len()))
        })?;
        return Ok(data.to_vec());
    }
    if flags & FLAG_BITSHUFFLE != 0 {
        return Err(bad("bit shuffle, which OpenVDB does not write, is not supported".into()));
    }
    if nbytes == 0 {
        return Ok(Vec::new());
    }
    if blocksize == 0 || typesize == 0 {
        return Err(bad(format!("block size {blocksize}, type size {typesize}")));
    }
    let codec = flags >> 5;
    let nblocks = nbytes.div_ceil(blocksize);
    let starts = chunk.get(HEADER..HEADER + 4 * nblocks).ok_or_else(|| {
        bad(format!("{nblocks} block offsets do not fit in {} bytes", chunk.len()))
    })?;
    let mut out = vec![0u8; nbytes];
    let mut scratch = vec![0u8; blocksize.min(nbytes)];
    for (b, start) in starts.chunks_exact(4).enumerate() {
        let start = u32::from_le_bytes([start[0], start[1], start[2], start[3]]) as usize;
        let begin = b * blocksize;
        let size = blocksize.min(nbytes - begin);
        let leftover = size < blocksize;
        let splits = if flags & FLAG_DONT_SPLIT == 0 && !leftover { typesize } else { 1 };
        let split_size = size / splits;
        let mut src = start;
        let block = &mut scratch[..size];
        for s in 0..splits {
            let len = chunk
                .get(src..src + 4)
                .map(|c| i32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .ok_or_else(|| bad(format!("block {b} split {s} starts past the end")))?;
            src += 4;
            let len = usize::try_from(len)
                .map_err(|_| bad(format!("block {b} split {s} has length {len}")))?;
            let data = chunk.get(src..src.saturating_add(len)).ok_or_else(|| {
                bad(format!("block {b} split {s} ({len} bytes) runs past the end"))
            })?;
            src += len;
            let dest = &mut block[s * split_size..(s + 1) * split_size];
            if len == split_size {
                dest.copy_from_slice(data);
            } else {
                decode_split(codec, data, dest)
                    .map_err(|why| bad(format!("block {b} split {s}: {why}")))?;
            }
        }
        let target = &mut out[begin..begin + size];
        if flags & FLAG_SHUFFLE != 0 && typesize > 1 {
            unshuffle(typesize, block, target);
        } else {
            target.copy_from_slice(block);
        }
    }
    Ok(out)
}

/// Decompresses one stream of a block into `dest`, which it must fill exactly.
fn decode_split(codec: u8, data: &[u8], dest: &mut [u8]) -> Result<(), String> {
    let written = match codec {
        1 => lz4_flex::block::decompress_into(data, dest).map_err(|e| format!("LZ4: {e}"))?,
        3 => {
            let mut z = flate2::Decompress::new(true);
            z.decompress(data, dest, flate2::FlushDecompress::Finish)
                .map_err(|e| format!("zlib: {e}"))?;
            usize::try_from(z.total_out()).unwrap_or(usize::MAX)
        }
        0 => {
            return Err(
                "compressed with BloscLZ, which OpenVDB does not write; not supported".into()
            )
        }
        2 => return Err("compressed with Snappy; not supported".into()),
        4 => return Err("compressed with Zstd; not supported".into()),
        other => return Err(format!("unknown Blosc codec {other}")),
    };
    if written != dest.len() {
        return Err(format!("decoded {written} bytes, expected {}", dest.len()));
    }
    Ok(())
}

/// Undoes Blosc's byte shuffle: the block holds byte 0 of every element, then byte 1, and so
/// on; bytes past the last whole element are stored as they are.
fn unshuffle(typesize: usize, src: &[u8], dest: &mut [u8]) {
    let elements = src.len() / typesize;
    for (e, element) in dest.chunks_exact_mut(typesize).enumerate() {
        for (byte, out) in element.iter_mut().enumerate() {
            *out = src[byte * elements + e];
        }
    }
    let whole = elements * typesize;
    dest[whole..].copy_from_slice(&src[whole..]);
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// A chunk as Blosc lays it out, built by hand from the format's description: header,
    /// one block offset, then the block's streams.
    fn chunk(flags: u8, typesize: u8, nbytes: usize, streams: &[&[u8]]) -> Vec<u8> {
        let mut body = Vec::new();
        for s in streams {
            body.extend_from_slice(&(s.len() as i32).to_le_bytes());
            body.extend_from_slice(s);
        }
        let total = HEADER + 4 + body.len();
        let mut c = vec![2, 1, flags, typesize];
        c.extend_from_slice(&(nbytes as u32).to_le_bytes());
        c.extend_from_slice(&(nbytes as u32).to_le_bytes());
        c.extend_from_slice(&(total as u32).to_le_bytes());
        c.extend_from_slice(&((HEADER + 4) as u32).to_le_bytes());
        c.extend_from_slice(&body);
        c
    }

    #[test]
    fn stored_streams_are_unshuffled() {
        // Elements 0x04030201 and 0x08070605, shuffled: bytes 0 of both, then bytes 1, ...
        let shuffled = [1u8, 5, 2, 6, 3, 7, 4, 8];
        let c = chunk(FLAG_SHUFFLE | FLAG_DONT_SPLIT | (1 << 5), 4, 8, &[&shuffled]);
        assert_eq!(decompress(&c, 8).unwrap(), vec![1, 2, 3, 4, 5, 6, 7, 8]);
    }

    #[test]
    fn lz4_streams_decode() {
        let plain: Vec<u8> = (0..4096u32).flat_map(|i| (i / 64).to_le_bytes()).collect();
        let packed = lz4_flex::block::compress(&plain);
        assert!(packed.len() < plain.len());
        let c = chunk(FLAG_DONT_SPLIT | (1 << 5), 4, plain.len(), &[&packed]);
        assert_eq!(decompress(&c, plain.len()).unwrap(), plain);
    }

    #[test]
    fn wrong_sizes_and_codecs_are_refused() {
        let shuffled = [1u8, 5, 2, 6, 3, 7, 4, 8];
        let c = chunk(FLAG_SHUFFLE | FLAG_DONT_SPLIT | (1 << 5), 4, 8, &[&shuffled]);
        assert!(decompress(&c, 12).unwrap_err().to_string().contains("needs 12"));
        assert!(decompress(&c[..c.len() - 1], 8).is_err());
        let mut blosclz = c.clone();
        blosclz[2] = FLAG_DONT_SPLIT; // codec 0
        blosclz[HEADER + 4] = 4; // a stream shorter than the split, so it must be decoded
        assert!(decompress(&blosclz, 8).is_err());
        assert!(decompress(&[], 0).is_err());
    }
}
