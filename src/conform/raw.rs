//! The raw side of the conformance suite: frames sent and read byte for byte, below the
//! [`Client`](crate::link::Client), so that checks can send what no client would (bad CRCs,
//! garbage, unknown types, out-of-range fields, a reused command id) and see exactly what the
//! device answers, in which version and with which sequence numbers.

use std::time::{Duration, Instant};

use crate::link::frame::CRC32;
use crate::link::message::{AckValue, DeviceMsg, Event, Nack, kind, parse_device};
use crate::link::{Decoder, DecoderStats, Frame, MAX_ENCODED, Transport, cobs};

/// A frame the device sent, owned.
#[derive(Debug, Clone)]
pub struct RawFrame {
    pub version: u8,
    pub kind: u8,
    pub seq: u16,
    pub payload: Vec<u8>,
    /// When it was decoded (host clock).
    pub at: Instant,
}

impl RawFrame {
    /// The frame as the link's parser sees it.
    pub fn frame(&self) -> Frame<'_> {
        Frame {
            version: self.version,
            kind: self.kind,
            seq: self.seq,
            payload: &self.payload,
        }
    }

    /// The `cmd_id` of an ACK or NACK.
    pub fn reply_id(&self) -> Option<u32> {
        if (self.kind == kind::ACK || self.kind == kind::NACK) && self.payload.len() >= 4 {
            Some(u32::from_le_bytes([
                self.payload[0],
                self.payload[1],
                self.payload[2],
                self.payload[3],
            ]))
        } else {
            None
        }
    }
}

/// What the device answered to one command.
#[derive(Debug, Clone)]
pub enum Answer {
    Ack(RawFrame),
    Nack(RawFrame, Nack),
}

impl Answer {
    /// The NACK, if it was one.
    pub fn nack(&self) -> Option<&Nack> {
        match self {
            Answer::Nack(_, n) => Some(n),
            Answer::Ack(_) => None,
        }
    }

    /// The frame it came in.
    pub fn raw(&self) -> &RawFrame {
        match self {
            Answer::Ack(f) | Answer::Nack(f, _) => f,
        }
    }

    /// The ACK's value, parsed (`None` for a NACK or an unparsable ACK).
    pub fn ack_value<T>(&self, read: impl FnOnce(&AckValue<'_>) -> Option<T>) -> Option<T> {
        let Answer::Ack(f) = self else { return None };
        match parse_device(&f.frame()) {
            Ok(DeviceMsg::Ack { value, .. }) => read(&value),
            _ => None,
        }
    }
}

/// A transport read and written frame by frame, with everything received kept.
pub struct RawLink {
    transport: Transport,
    dec: Decoder,
    seq: u16,
    /// Every frame received so far, in order.
    pub frames: Vec<RawFrame>,
    /// Bytes received so far.
    pub bytes: u64,
    next_id: u32,
}

impl RawLink {
    pub fn new(transport: Transport) -> Self {
        Self {
            transport,
            dec: Decoder::new(),
            seq: 0,
            frames: Vec::new(),
            bytes: 0,
            // Far from any id a client starts from (a clock-derived value).
            next_id: 0x7e57_0000,
        }
    }

    /// Gives the transport back (for the client phase).
    pub fn into_transport(self) -> Transport {
        self.transport
    }

    /// Decoder counters of what was received.
    pub fn stats(&self) -> DecoderStats {
        self.dec.stats()
    }

    /// A fresh command id.
    pub fn id(&mut self) -> u32 {
        self.next_id = self.next_id.wrapping_add(1);
        self.next_id
    }

    /// Sends raw bytes.
    pub fn send_bytes(&self, bytes: &[u8]) {
        let _ = self.transport.tx.send(bytes.to_vec());
    }

    /// The wire bytes of a body (version, type, our seq, payload) with its CRC, optionally
    /// spoiled (the CRC's first byte flipped).
    pub fn encode(&mut self, version: u8, kind: u8, payload: &[u8], bad_crc: bool) -> Vec<u8> {
        let mut body = Vec::with_capacity(payload.len() + 8);
        body.push(version);
        body.push(kind);
        body.extend_from_slice(&self.seq.to_le_bytes());
        body.extend_from_slice(payload);
        let mut crc = CRC32.checksum(&body).to_le_bytes();
        if bad_crc {
            crc[0] ^= 0x5a;
        }
        body.extend_from_slice(&crc);
        self.seq = self.seq.wrapping_add(1);
        let mut wire = vec![0u8; cobs::max_encoded_len(body.len()) + 1];
        let n = cobs::encode(&body, &mut wire);
        wire.truncate(n);
        wire.push(0);
        wire
    }

    /// Sends a command frame: `cmd_id` then `args`.
    pub fn send_command(&mut self, version: u8, kind: u8, cmd_id: u32, args: &[u8]) {
        let mut payload = cmd_id.to_le_bytes().to_vec();
        payload.extend_from_slice(args);
        let wire = self.encode(version, kind, &payload, false);
        self.send_bytes(&wire);
    }

    /// Receives for `d`, keeping every frame.
    pub fn pump(&mut self, d: Duration) {
        let end = Instant::now() + d;
        loop {
            let now = Instant::now();
            if now >= end {
                break;
            }
            match self.transport.rx.recv_timeout(end - now) {
                Ok(chunk) => self.take(&chunk),
                Err(_) => break,
            }
        }
    }

    fn take(&mut self, chunk: &[u8]) {
        self.bytes += chunk.len() as u64;
        let at = Instant::now();
        let frames = &mut self.frames;
        self.dec.feed(chunk, |f| {
            frames.push(RawFrame {
                version: f.version,
                kind: f.kind,
                seq: f.seq,
                payload: f.payload.to_vec(),
                at,
            })
        });
    }

    /// Waits up to `timeout` for the answer to `cmd_id` among frames received from index
    /// `from` on.
    pub fn answer(&mut self, cmd_id: u32, from: usize, timeout: Duration) -> Option<Answer> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(f) = self.frames[from.min(self.frames.len())..]
                .iter()
                .find(|f| f.reply_id() == Some(cmd_id))
            {
                return Some(match parse_device(&f.frame()) {
                    Ok(DeviceMsg::Nack { nack, .. }) => Answer::Nack(f.clone(), nack),
                    _ => Answer::Ack(f.clone()),
                });
            }
            let now = Instant::now();
            if now >= end {
                return None;
            }
            match self
                .transport
                .rx
                .recv_timeout((end - now).min(Duration::from_millis(20)))
            {
                Ok(chunk) => self.take(&chunk),
                Err(crossbeam_channel::RecvTimeoutError::Timeout) => {}
                Err(_) => return None,
            }
        }
    }

    /// Sends a command and waits for its answer.
    pub fn call(
        &mut self,
        version: u8,
        kind: u8,
        args: &[u8],
        timeout: Duration,
    ) -> (u32, Option<Answer>) {
        let id = self.id();
        let from = self.frames.len();
        self.send_command(version, kind, id, args);
        (id, self.answer(id, from, timeout))
    }

    /// Events received from index `from` on.
    pub fn events_since(&self, from: usize) -> Vec<Event> {
        self.frames[from.min(self.frames.len())..]
            .iter()
            .filter(|f| f.kind == kind::EVENT)
            .filter_map(|f| match parse_device(&f.frame()) {
                Ok(DeviceMsg::Event(e)) => Some(e),
                _ => None,
            })
            .collect()
    }
}

/// Largest wire frame the host's decoder takes, delimiter included.
pub const MAX_WIRE: usize = MAX_ENCODED;
