//! The on-disk chunk format of `telemetry.bin` and `index.bin`.
//!
//! `telemetry.bin` starts with the 8-byte file magic `GBTELEM1`, then chunks:
//!
//! | bytes | field |
//! |---|---|
//! | 4 | chunk magic `0x4B4E4843` ("CHNK" little-endian) |
//! | 8 | host time of the first byte, µs since the session's start (u64 LE) |
//! | 4 | payload length n (u32 LE, at most [`MAX_CHUNK`]) |
//! | 4 | CRC-32/ISO-HDLC of the 16 header bytes above followed by the payload (u32 LE) |
//! | n | payload: received bytes, exactly as received |
//!
//! A torn or corrupted chunk fails its CRC; the reader then scans forward for the next chunk
//! magic whose CRC checks, so one bad chunk costs only itself.
//!
//! `index.bin` is a sequence of 16-byte entries: host time µs (u64 LE), chunk offset (u64 LE).

use crc::{CRC_32_ISO_HDLC, Crc};

/// File magic of `telemetry.bin`.
pub const FILE_MAGIC: &[u8; 8] = b"GBTELEM1";
/// Magic at the start of every chunk.
pub const CHUNK_MAGIC: u32 = 0x4B4E_4843;
/// Header length before the payload.
pub const CHUNK_HEADER: usize = 20;
/// Largest payload a chunk may carry (bounds memory when reading damaged files).
pub const MAX_CHUNK: usize = 1 << 20;
/// Bytes per index entry.
pub const INDEX_ENTRY: usize = 16;

const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

/// Appends one chunk (header + payload) to `out`.
pub fn encode_chunk(out: &mut Vec<u8>, host_time_us: u64, payload: &[u8]) {
    let mut header = [0u8; 16];
    header[..4].copy_from_slice(&CHUNK_MAGIC.to_le_bytes());
    header[4..12].copy_from_slice(&host_time_us.to_le_bytes());
    header[12..16].copy_from_slice(&(payload.len() as u32).to_le_bytes());
    let mut digest = CRC32.digest();
    digest.update(&header);
    digest.update(payload);
    out.extend_from_slice(&header);
    out.extend_from_slice(&digest.finalize().to_le_bytes());
    out.extend_from_slice(payload);
}

/// A chunk found in a byte buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChunkRef {
    /// Offset of the chunk header in the file.
    pub offset: u64,
    pub host_time_us: u64,
    /// Offset and length of the payload in the file.
    pub payload_offset: u64,
    pub len: usize,
}

/// Outcome of trying to parse a chunk at the start of `buf`.
#[derive(Debug, PartialEq, Eq)]
pub enum Parse {
    /// A valid chunk of `total` bytes.
    Chunk {
        host_time_us: u64,
        len: usize,
        total: usize,
    },
    /// The buffer ends inside what could be a chunk (a torn write at the end of the file).
    Truncated,
    /// Not a valid chunk here.
    Invalid,
}

/// Parses a chunk at the start of `buf`.
pub fn parse_chunk(buf: &[u8]) -> Parse {
    if buf.len() < CHUNK_HEADER {
        return if CHUNK_MAGIC
            .to_le_bytes()
            .starts_with(&buf[..buf.len().min(4)])
        {
            Parse::Truncated
        } else {
            Parse::Invalid
        };
    }
    let word = |r: std::ops::Range<usize>| -> [u8; 4] { buf[r].try_into().unwrap_or([0; 4]) };
    if u32::from_le_bytes(word(0..4)) != CHUNK_MAGIC {
        return Parse::Invalid;
    }
    let host_time_us = u64::from_le_bytes(buf[4..12].try_into().unwrap_or([0; 8]));
    let len = u32::from_le_bytes(word(12..16)) as usize;
    if len > MAX_CHUNK {
        return Parse::Invalid;
    }
    let total = CHUNK_HEADER + len;
    if buf.len() < total {
        return Parse::Truncated;
    }
    let mut digest = CRC32.digest();
    digest.update(&buf[..16]);
    digest.update(&buf[CHUNK_HEADER..total]);
    if digest.finalize() != u32::from_le_bytes(word(16..20)) {
        return Parse::Invalid;
    }
    Parse::Chunk {
        host_time_us,
        len,
        total,
    }
}

/// Encodes one index entry.
pub fn encode_index(host_time_us: u64, offset: u64) -> [u8; INDEX_ENTRY] {
    let mut e = [0u8; INDEX_ENTRY];
    e[..8].copy_from_slice(&host_time_us.to_le_bytes());
    e[8..].copy_from_slice(&offset.to_le_bytes());
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunk_round_trip_and_damage() {
        let mut buf = Vec::new();
        encode_chunk(&mut buf, 1234, b"hello");
        assert_eq!(
            parse_chunk(&buf),
            Parse::Chunk {
                host_time_us: 1234,
                len: 5,
                total: 25
            }
        );
        assert_eq!(parse_chunk(&buf[..24]), Parse::Truncated);
        assert_eq!(parse_chunk(&buf[..2]), Parse::Truncated);
        let mut bad = buf.clone();
        bad[22] ^= 0x10;
        assert_eq!(parse_chunk(&bad), Parse::Invalid);
        assert_eq!(parse_chunk(b"garbage garbage garbage"), Parse::Invalid);
    }
}
