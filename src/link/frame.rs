//! The frame layer: header, CRC-32 and COBS framing, an encoder and a streaming decoder.
//!
//! On the wire a frame is `COBS(body) 0x00` where
//! `body = version u8 | type u8 | seq u16 LE | payload | CRC-32/ISO-HDLC LE` (see
//! `docs/protocol.md`). The decoder is fed arbitrary byte chunks, keeps one fixed buffer,
//! decodes COBS in place and hands out borrowed [`Frame`] views: no allocation per frame.
//! Any garbage costs at most the frame it touches; the next 0x00 resynchronizes.

use super::cobs;
use crc::{CRC_32_ISO_HDLC, Crc, Table};

/// Protocol version this build speaks (version 2 added the loop-shaping commands, their
/// reply, the `SHAPING` capability and the `disturbance_estimate` signal to version 1).
pub const PROTOCOL_VERSION: u8 = 2;
/// Oldest version the decoder still accepts: version 2 only added to version 1, so a
/// version-1 frame (a recorded session, an old device or host) decodes unchanged.
pub const MIN_PROTOCOL_VERSION: u8 = 1;
/// Header bytes before the payload: version, type, sequence number.
pub const HEADER_LEN: usize = 4;
/// Trailer bytes after the payload: the CRC-32.
pub const CRC_LEN: usize = 4;
/// Largest body (header + payload + CRC) a frame may have.
pub const MAX_BODY: usize = 1024;
/// Largest payload.
pub const MAX_PAYLOAD: usize = MAX_BODY - HEADER_LEN - CRC_LEN;
/// Largest encoded frame including the 0x00 delimiter.
pub const MAX_ENCODED: usize = cobs::max_encoded_len(MAX_BODY) + 1;

/// CRC-32/ISO-HDLC (poly 0x04C11DB7 reflected, init and xorout 0xFFFFFFFF; check value of
/// "123456789" is 0xCBF43926), slice-by-16 tables built at compile time.
pub static CRC32: Crc<u32, Table<16>> = Crc::<u32, Table<16>>::new(&CRC_32_ISO_HDLC);

/// Wire size of a frame with `payload_len` payload bytes in the worst case of COBS overhead,
/// including the delimiter.
pub const fn encoded_len_worst(payload_len: usize) -> usize {
    cobs::max_encoded_len(HEADER_LEN + payload_len + CRC_LEN) + 1
}

/// Writes a payload into a fixed buffer; overflow is remembered rather than panicking.
pub struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
    overflow: bool,
}

impl<'a> Writer<'a> {
    /// A writer at the start of `buf`.
    pub fn new(buf: &'a mut [u8]) -> Self {
        Writer {
            buf,
            pos: 0,
            overflow: false,
        }
    }
    /// Appends bytes.
    pub fn put(&mut self, bytes: &[u8]) {
        match self.buf.get_mut(self.pos..self.pos + bytes.len()) {
            Some(dst) => {
                dst.copy_from_slice(bytes);
                self.pos += bytes.len();
            }
            None => self.overflow = true,
        }
    }
    pub fn u8(&mut self, v: u8) {
        self.put(&[v]);
    }
    pub fn u16(&mut self, v: u16) {
        self.put(&v.to_le_bytes());
    }
    pub fn u32(&mut self, v: u32) {
        self.put(&v.to_le_bytes());
    }
    pub fn f32(&mut self, v: f32) {
        self.put(&v.to_le_bytes());
    }
    pub fn f64(&mut self, v: f64) {
        self.put(&v.to_le_bytes());
    }
    /// A string as length byte + UTF-8 bytes (callers keep it ≤ 255 bytes).
    pub fn str(&mut self, s: &str) {
        let b = s.as_bytes();
        let n = b.len().min(255);
        self.u8(n as u8);
        self.put(&b[..n]);
    }
    /// Bytes written so far.
    pub fn len(&self) -> usize {
        self.pos
    }
    /// True when nothing was written.
    pub fn is_empty(&self) -> bool {
        self.pos == 0
    }
    /// True when a write did not fit.
    pub fn overflowed(&self) -> bool {
        self.overflow
    }
}

/// Why a frame or payload could not be parsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("payload truncated")]
    Truncated,
    #[error("unknown message type 0x{0:02x}")]
    UnknownType(u8),
    #[error("bad value in field {0}")]
    BadValue(&'static str),
    /// A command field whose value its layout does not allow (an axis byte 7, an unknown
    /// signal id): the device answers NACK Malformed with this text as the reason.
    #[error("invalid {field} = {value}: allowed {allowed}")]
    Invalid {
        field: &'static str,
        value: u32,
        allowed: &'static str,
    },
    /// A command field of a valid layout whose value is outside its range (a divider of 0):
    /// NACK OutOfRange with this text as the reason.
    #[error("invalid {field} = {value}: allowed {allowed}")]
    OutOfRange {
        field: &'static str,
        value: u32,
        allowed: &'static str,
    },
    #[error("trailing bytes after the payload")]
    Trailing,
    #[error("frame does not fit the maximum frame size")]
    TooLong,
}

/// Reads a payload field by field.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }
    /// Takes `n` bytes.
    pub fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        let s = self
            .buf
            .get(self.pos..self.pos + n)
            .ok_or(DecodeError::Truncated)?;
        self.pos += n;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    pub fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.take(1)?[0])
    }
    pub fn u16(&mut self) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.arr()?))
    }
    pub fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    pub fn f32(&mut self) -> Result<f32, DecodeError> {
        Ok(f32::from_le_bytes(self.arr()?))
    }
    pub fn f64(&mut self) -> Result<f64, DecodeError> {
        Ok(f64::from_le_bytes(self.arr()?))
    }
    /// A length-prefixed UTF-8 string.
    pub fn str(&mut self) -> Result<&'a str, DecodeError> {
        let n = self.u8()? as usize;
        std::str::from_utf8(self.take(n)?).map_err(|_| DecodeError::BadValue("string"))
    }
    /// The rest of the payload.
    pub fn rest(&mut self) -> &'a [u8] {
        let s = &self.buf[self.pos..];
        self.pos = self.buf.len();
        s
    }
    /// Fails unless every byte was consumed.
    pub fn finish(&self) -> Result<(), DecodeError> {
        if self.pos == self.buf.len() {
            Ok(())
        } else {
            Err(DecodeError::Trailing)
        }
    }
}

/// Numbers frames and encodes them.
#[derive(Debug, Clone)]
pub struct Encoder {
    seq: u16,
    version: u8,
}

impl Default for Encoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Encoder {
    /// An encoder whose first frame has sequence number 0, writing [`PROTOCOL_VERSION`].
    pub fn new() -> Self {
        Encoder {
            seq: 0,
            version: PROTOCOL_VERSION,
        }
    }

    /// An encoder writing frames of `version` (e.g. 1, to talk to a version-1 peer).
    pub fn with_version(version: u8) -> Self {
        Encoder { seq: 0, version }
    }

    /// The version byte the next frame will carry.
    pub fn version(&self) -> u8 {
        self.version
    }

    /// Writes later frames in `version` (the sequence numbering goes on).
    pub fn set_version(&mut self, version: u8) {
        self.version = version;
    }

    /// The sequence number the next frame will carry.
    pub fn next_seq(&self) -> u16 {
        self.seq
    }

    /// Encodes one frame of message type `kind` whose payload `fill` writes; returns the wire
    /// bytes (`out[..n]`, delimiter included). Fails only if the payload exceeds `MAX_PAYLOAD`.
    pub fn encode_with(
        &mut self,
        kind: u8,
        out: &mut [u8; MAX_ENCODED],
        fill: impl FnOnce(&mut Writer<'_>),
    ) -> Result<usize, DecodeError> {
        let mut body = [0u8; MAX_BODY];
        body[0] = self.version;
        body[1] = kind;
        body[2..4].copy_from_slice(&self.seq.to_le_bytes());
        let plen = {
            let mut w = Writer::new(&mut body[HEADER_LEN..MAX_BODY - CRC_LEN]);
            fill(&mut w);
            if w.overflowed() {
                return Err(DecodeError::TooLong);
            }
            w.len()
        };
        let n = HEADER_LEN + plen;
        let crc = CRC32.checksum(&body[..n]);
        body[n..n + CRC_LEN].copy_from_slice(&crc.to_le_bytes());
        let m = cobs::encode(&body[..n + CRC_LEN], &mut out[..]);
        out[m] = 0;
        self.seq = self.seq.wrapping_add(1);
        Ok(m + 1)
    }
}

/// One received frame, borrowed from the decoder's buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<'a> {
    /// Protocol version of the header ([`MIN_PROTOCOL_VERSION`]..=[`PROTOCOL_VERSION`]).
    pub version: u8,
    /// Message type.
    pub kind: u8,
    /// Sequence number.
    pub seq: u16,
    /// Payload bytes (between header and CRC).
    pub payload: &'a [u8],
}

/// What the decoder has seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecoderStats {
    /// Bytes fed.
    pub bytes: u64,
    /// Frames accepted (valid COBS, CRC and version).
    pub frames: u64,
    /// Frames whose CRC did not match.
    pub crc_errors: u64,
    /// Delimited blocks that were not a frame: bad COBS, too short or too long.
    pub framing_errors: u64,
    /// Frames of a protocol version outside [`MIN_PROTOCOL_VERSION`]..=[`PROTOCOL_VERSION`].
    pub version_errors: u64,
    /// Frames missing between accepted ones, from sequence-number gaps (mod 2^16).
    pub lost_frames: u64,
    /// Sequence jumps backwards or by ≥ 32768 (a device restart or a duplicate): not counted
    /// as loss, the numbering restarts from the new frame.
    pub seq_resets: u64,
}

/// Streaming frame decoder with one fixed buffer.
pub struct Decoder {
    buf: [u8; MAX_ENCODED],
    len: usize,
    overflow: bool,
    last_seq: Option<u16>,
    stats: DecoderStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder that has seen nothing.
    pub fn new() -> Self {
        Decoder {
            buf: [0; MAX_ENCODED],
            len: 0,
            overflow: false,
            last_seq: None,
            stats: DecoderStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Forgets the last sequence number (e.g. on reconnect), so the next frame is not
    /// compared with one from before.
    pub fn reset_sequence(&mut self) {
        self.last_seq = None;
    }

    /// Drops the bytes of a frame begun but not yet delimited, without counting an error: the
    /// stream is known to break here (a reader skipped a damaged stretch of a recording), so
    /// those bytes and the next ones up to a delimiter belong to no frame. The sequence number
    /// is kept: the frames missing across the break count as lost.
    pub fn discard_partial(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// Feeds a chunk of received bytes; calls `on_frame` for every accepted frame in it.
    pub fn feed(&mut self, mut data: &[u8], mut on_frame: impl FnMut(Frame<'_>)) {
        self.stats.bytes += data.len() as u64;
        while !data.is_empty() {
            match memchr::memchr(0, data) {
                Some(i) => {
                    self.append(&data[..i]);
                    data = &data[i + 1..];
                    self.end_of_block(&mut on_frame);
                }
                None => {
                    self.append(data);
                    data = &[];
                }
            }
        }
    }

    fn append(&mut self, bytes: &[u8]) {
        if self.overflow {
            return;
        }
        match self.buf.get_mut(self.len..self.len + bytes.len()) {
            Some(dst) => {
                dst.copy_from_slice(bytes);
                self.len += bytes.len();
            }
            None => self.overflow = true,
        }
    }

    fn end_of_block(&mut self, on_frame: &mut impl FnMut(Frame<'_>)) {
        let len = std::mem::take(&mut self.len);
        if std::mem::take(&mut self.overflow) {
            self.stats.framing_errors += 1;
            return;
        }
        if len == 0 {
            return; // idle delimiter
        }
        let Some(n) = cobs::decode_in_place(&mut self.buf[..len]) else {
            self.stats.framing_errors += 1;
            return;
        };
        if n < HEADER_LEN + CRC_LEN {
            self.stats.framing_errors += 1;
            return;
        }
        let body = &self.buf[..n];
        let (data, crc) = body.split_at(n - CRC_LEN);
        if CRC32.checksum(data) != u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]) {
            self.stats.crc_errors += 1;
            return;
        }
        if !(MIN_PROTOCOL_VERSION..=PROTOCOL_VERSION).contains(&data[0]) {
            self.stats.version_errors += 1;
            return;
        }
        let seq = u16::from_le_bytes([data[2], data[3]]);
        if let Some(last) = self.last_seq {
            let gap = seq.wrapping_sub(last).wrapping_sub(1);
            if gap < 0x8000 {
                self.stats.lost_frames += gap as u64;
            } else {
                self.stats.seq_resets += 1;
            }
        }
        self.last_seq = Some(seq);
        self.stats.frames += 1;
        on_frame(Frame {
            version: data[0],
            kind: data[1],
            seq,
            payload: &data[HEADER_LEN..],
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value() {
        assert_eq!(CRC32.checksum(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn frame_round_trip_and_loss_count() {
        let mut enc = Encoder::new();
        let mut dec = Decoder::new();
        let mut out = [0u8; MAX_ENCODED];
        let mut stream = Vec::new();
        for i in 0..5u8 {
            let n = enc
                .encode_with(0x82, &mut out, |w| w.put(&[i, 0, 0, i]))
                .unwrap();
            if i != 2 {
                stream.extend_from_slice(&out[..n]);
            }
        }
        let mut got = Vec::new();
        dec.feed(&stream, |f| got.push((f.seq, f.payload.to_vec())));
        assert_eq!(got.len(), 4);
        assert_eq!(got[2], (3, vec![3, 0, 0, 3]));
        assert_eq!(dec.stats().lost_frames, 1);
        assert_eq!(encoded_len_worst(4), 4 + 4 + 4 + 1 + 1);
    }
}
