//! Ingest: a session's telemetry streamed from its file (see
//! [`crate::session::SessionReader::open_streaming`]) through the link's decoder
//! ([`StreamDecoder`], the live link's code) into a [`TelemetryStore`] sized to the session,
//! noting on the way what a review needs beside the samples: where each command's ACK/NACK
//! lies in device time, the device time of every chunk (to place commands by host time), the
//! CSV columns in the order `gimbal-bench export` finds them, and where recovery lost data.

use std::collections::HashMap;

use crate::link::{SignalId, TelemetrySample};
use crate::session::StreamItem;
use crate::session::reader::ScanEvent;
use crate::session::stream::{StreamDecoder, StreamStats};
use crate::store::TelemetryStore;

/// Typical bytes per telemetry frame on the wire when nothing better is known (a frame of the
/// console's 15-signal channel is about 80 B): sizes the store before the first chunk is seen.
const BYTES_PER_FRAME_GUESS: u64 = 64;

/// Where the device answered a command, among the telemetry frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer {
    /// Device time of the newest telemetry frame before the answer, s (`None`: before any).
    pub device_s: Option<f64>,
    pub nack: bool,
}

/// A stretch of the recording that is not in the review: the session's own [`Loss`].
pub use crate::session::integrity::Loss as LostRegion;
/// What a lost region held: the session's own loss kinds ([`crate::session::integrity`]).
pub use crate::session::integrity::LossKind;

/// The ingest in progress.
pub(crate) struct Ingest {
    pub store: TelemetryStore,
    decoder: StreamDecoder,
    /// Capacity decided (from the summary or the first chunk), so later growth is the exception.
    sized: bool,
    file_len: u64,
    expected_frames: Option<u64>,
    /// (host time µs, device time s of its first frame) of every chunk that held a frame.
    pub chunk_times: Vec<(u64, f64)>,
    /// Answers by command id.
    pub answers: HashMap<u32, Answer>,
    /// CSV columns: every signal carried, in order of first appearance.
    pub columns: Vec<SignalId>,
    last_config: Option<u8>,
    /// Frames the store refused (their time did not increase in its resolution).
    pub not_increasing: u64,
    /// Bytes of intact chunks seen so far (progress).
    pub bytes_seen: u64,
    chunk: Vec<TelemetrySample>,
}

impl Ingest {
    pub fn new(
        layouts: &[(u8, crate::link::ChannelConfig)],
        file_len: u64,
        expected_frames: Option<u64>,
    ) -> Self {
        Ingest {
            store: TelemetryStore::new(1),
            decoder: StreamDecoder::with_layouts(layouts),
            sized: false,
            file_len,
            expected_frames,
            chunk_times: Vec::new(),
            answers: HashMap::new(),
            columns: Vec::new(),
            last_config: None,
            not_increasing: 0,
            bytes_seen: 0,
            chunk: Vec::new(),
        }
    }

    /// Decoder counters.
    pub fn stats(&self) -> StreamStats {
        self.decoder.stats()
    }

    /// The losses the decoder met, in stream order.
    pub fn losses(&self) -> &[LostRegion] {
        self.decoder.losses()
    }

    /// Takes one event of the file scan.
    pub fn on_event(&mut self, e: ScanEvent<'_>) {
        match e {
            ScanEvent::Chunk {
                host_time_us,
                bytes,
                ..
            } => self.on_chunk(host_time_us, bytes),
            other => {
                if let Some(b) = other.as_break() {
                    self.decoder.mark_loss(b.kind, b.len, b.host_time_us);
                }
            }
        }
    }

    /// Ends the ingest: a loss still pending reached the end of the file.
    pub fn finish(&mut self) {
        self.decoder.end();
    }

    fn on_chunk(&mut self, host_time_us: u64, bytes: &[u8]) {
        self.bytes_seen += bytes.len() as u64;
        let mut chunk = std::mem::take(&mut self.chunk);
        chunk.clear();
        let answers = &mut self.answers;
        // The answer's place: after every frame stored so far and those earlier in this chunk.
        let mut newest = self.store.newest_time();
        self.decoder
            .feed_chunk(host_time_us, bytes, |item| match item {
                StreamItem::Telemetry(s) => {
                    newest = Some(s.time_us as f64 / 1e6);
                    chunk.push(*s);
                }
                StreamItem::Ack { cmd_id } => {
                    answers.insert(
                        cmd_id,
                        Answer {
                            device_s: newest,
                            nack: false,
                        },
                    );
                }
                StreamItem::Nack { cmd_id } => {
                    answers.insert(
                        cmd_id,
                        Answer {
                            device_s: newest,
                            nack: true,
                        },
                    );
                }
                StreamItem::Event(_) => {}
            });
        if !chunk.is_empty() && !self.sized {
            self.size_store(bytes.len(), chunk.len());
        }
        if let Some(first) = chunk.first() {
            self.chunk_times
                .push((host_time_us, first.time_us as f64 / 1e6));
        }
        for s in &chunk {
            self.push(s);
        }
        self.chunk = chunk;
    }

    /// Sizes the store once: to the summary's frame count after a clean close, else to the
    /// file's length at this chunk's bytes per frame (a few per cent over).
    fn size_store(&mut self, chunk_bytes: usize, chunk_frames: usize) {
        self.sized = true;
        let estimate = match self.expected_frames {
            Some(n) if n > 0 => n + 16,
            _ => {
                let per = (chunk_bytes as u64 / chunk_frames.max(1) as u64).max(8);
                let per = if chunk_frames < 4 {
                    BYTES_PER_FRAME_GUESS
                } else {
                    per
                };
                self.file_len / per + self.file_len / per / 32 + 64
            }
        };
        let cap = usize::try_from(estimate)
            .unwrap_or(usize::MAX / 2)
            .max(4096);
        self.store = TelemetryStore::new(cap);
    }

    fn push(&mut self, s: &TelemetrySample) {
        if self.last_config != Some(s.config_id) {
            self.last_config = Some(s.config_id);
            for &id in s.config.signals() {
                if !self.columns.contains(&id) {
                    self.columns.push(id);
                }
            }
        }
        let t = s.time_us as f64 / 1e6;
        if self.store.len() == self.store.capacity() {
            // An estimate that fell short: grow by half (the store never wraps here).
            let cap = self.store.capacity();
            self.store.grow(cap + cap / 2);
        }
        let samples = s
            .config
            .signals()
            .iter()
            .map(|id| id.0)
            .zip(s.values().iter().copied());
        // The decoder hands on frames in increasing device time only; two frames a few ns
        // apart could still meet as one time in the store's seconds.
        if self.store.push_frame(t, samples).is_err() {
            self.not_increasing += 1;
        }
    }
}
