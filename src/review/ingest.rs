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

/// What kind of data a lost region held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LossKind {
    /// A damaged stretch of `telemetry.bin` that recovery skipped.
    Damaged,
    /// A torn end of `telemetry.bin` (the last write of a killed recorder).
    TruncatedTail,
    /// Telemetry frames missing between two received ones (device time jumps).
    FrameGap,
}

/// A stretch of the recording that is not in the review.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LostRegion {
    pub kind: LossKind,
    /// Device time of the last frame before the loss, s (`None`: at the very start).
    pub from_s: Option<f64>,
    /// Device time of the first frame after it, s (`None`: at the very end).
    pub to_s: Option<f64>,
    /// File bytes lost (damaged or torn), or frames missing (a gap).
    pub amount: u64,
}

impl LostRegion {
    /// In words, for the view and for messages.
    pub fn describe(&self) -> String {
        let at = |t: Option<f64>| t.map_or("the start".to_string(), |t| format!("{t:.3} s"));
        let end = |t: Option<f64>| t.map_or("the end".to_string(), |t| format!("{t:.3} s"));
        match self.kind {
            LossKind::Damaged => format!(
                "{} damaged bytes skipped between {} and {}",
                self.amount,
                at(self.from_s),
                end(self.to_s)
            ),
            LossKind::TruncatedTail => format!(
                "a torn end of {} bytes after {} (the last write of the recording)",
                self.amount,
                at(self.from_s)
            ),
            LossKind::FrameGap => format!(
                "about {} telemetry frames missing between {} and {}",
                self.amount,
                at(self.from_s),
                end(self.to_s)
            ),
        }
    }
}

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
    pub lost: Vec<LostRegion>,
    /// A loss met in the file, waiting for the next frame to say where it ends.
    pending_loss: Option<(LossKind, u64)>,
    /// CSV columns: every signal carried, in order of first appearance.
    pub columns: Vec<SignalId>,
    last_config: Option<u8>,
    /// Frames not stored because their device time did not increase (a device restart).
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
            lost: Vec::new(),
            pending_loss: None,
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

    fn newest_s(&self) -> Option<f64> {
        self.store.newest_time()
    }

    /// Takes one event of the file scan.
    pub fn on_event(&mut self, e: ScanEvent<'_>) {
        match e {
            ScanEvent::Chunk {
                host_time_us,
                bytes,
                ..
            } => self.on_chunk(host_time_us, bytes),
            ScanEvent::Damaged { len, .. } => {
                let amount = match self.pending_loss {
                    Some((_, a)) => a + len,
                    None => len,
                };
                self.pending_loss = Some((LossKind::Damaged, amount));
            }
            ScanEvent::TruncatedTail { len, .. } => self.lost.push(LostRegion {
                kind: LossKind::TruncatedTail,
                from_s: self.newest_s(),
                to_s: None,
                amount: len,
            }),
        }
    }

    /// Ends the ingest: a loss still pending reached the end of the file.
    pub fn finish(&mut self) {
        if let Some((kind, amount)) = self.pending_loss.take() {
            self.lost.push(LostRegion {
                kind,
                from_s: self.newest_s(),
                to_s: None,
                amount,
            });
        }
    }

    fn on_chunk(&mut self, host_time_us: u64, bytes: &[u8]) {
        self.bytes_seen += bytes.len() as u64;
        let mut chunk = std::mem::take(&mut self.chunk);
        chunk.clear();
        let answers = &mut self.answers;
        // The answer's place: after every frame stored so far and those earlier in this chunk.
        let mut newest = self.store.newest_time();
        self.decoder.feed_items(bytes, |item| match item {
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
        // The channel's frame period: the device's 1 kHz loop over the divider.
        let nominal = f64::from(s.config.divider.max(1)) * 1e-3;
        let prev = self.store.newest_time();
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
        if self.store.push_frame(t, samples).is_err() {
            self.not_increasing += 1;
            return;
        }
        if let Some(p) = prev {
            let dt = t - p;
            if let Some((kind, amount)) = self.pending_loss.take() {
                self.lost.push(LostRegion {
                    kind,
                    from_s: Some(p),
                    to_s: Some(t),
                    amount,
                });
            } else if dt > 2.5 * nominal {
                self.lost.push(LostRegion {
                    kind: LossKind::FrameGap,
                    from_s: Some(p),
                    to_s: Some(t),
                    amount: ((dt / nominal).round() as u64).saturating_sub(1),
                });
            }
        } else if let Some((kind, amount)) = self.pending_loss.take() {
            self.lost.push(LostRegion {
                kind,
                from_s: None,
                to_s: Some(t),
                amount,
            });
        }
    }
}
