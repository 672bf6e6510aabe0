//! Decoding a recorded device → host byte stream with the link's own [`Decoder`] and
//! [`LayoutTracker`] (the code the live client runs), counting what it finds.
//!
//! A recording may begin in the middle of a frame: the raw tap starts between two reads of
//! the port, and a read can end inside a frame. Those leading bytes (up to the first 0x00
//! delimiter) are not a frame and would count as a CRC or framing error; they are skipped and
//! reported as `leading_fragment` instead, unless they do form a valid frame.

use serde::Serialize;

use crate::link::{
    Decoder, DecoderStats, DeviceMsg, Event, LayoutTracker, TelemetrySample, parse_device,
};
use crate::session::integrity::{Loss, LossKind};

/// One message of a recorded stream, in stream order (see [`StreamDecoder::feed_items`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StreamItem<'a> {
    /// A telemetry frame unpacked with its announced layout.
    Telemetry(&'a TelemetrySample),
    /// The device acknowledged the command with this id (the command log names it).
    Ack { cmd_id: u32 },
    /// The device refused the command with this id.
    Nack { cmd_id: u32 },
    /// A device event (sweep progress and end, watchdog, e-stop, channel configuration).
    Event(Event),
}

/// Counters of a decoded stream.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StreamStats {
    /// All accepted frames (telemetry, replies, events).
    pub messages: u64,
    /// Telemetry frames unpacked (and handed on: their device time increased).
    pub telemetry: u64,
    /// Telemetry frames whose layout was never announced in the stream.
    pub unknown_layout: u64,
    /// Frames that passed the CRC but did not parse.
    pub malformed: u64,
    pub lost: u64,
    pub crc_errors: u64,
    pub framing_errors: u64,
    pub version_errors: u64,
    /// Bytes skipped before the first frame boundary.
    pub leading_fragment: u64,
    /// Bytes fed.
    pub bytes: u64,
    /// Telemetry frames left out because their device time did not come after the previous
    /// frame's (a repeated stretch or a device restart; see [`LossKind::TimeBackwards`]).
    pub out_of_order: u64,
    /// Bytes skipped after a break in the recording ([`StreamDecoder::mark_loss`]) up to the
    /// next frame boundary: the torn frame's rest, not a link error.
    pub cut_bytes: u64,
}

/// Length of the leading fragment of a stream given its bytes up to and including the first
/// 0x00: 0 when they form a valid frame (or are idle fill), else their length.
pub fn fragment_len(prefix: &[u8]) -> usize {
    let mut d = Decoder::new();
    d.feed(prefix, |_| {});
    let s = d.stats();
    if s.crc_errors + s.framing_errors + s.version_errors == 0 {
        0
    } else {
        prefix.len()
    }
}

/// Device time beyond which a 32-bit µs clock is ambiguous: half its wrap (about 35.8 min).
const HALF_WRAP: i64 = 1 << 31;

/// The last telemetry frame handed on.
#[derive(Debug, Clone, Copy)]
struct LastFrame {
    /// Device time on the session's axis, µs.
    full: u64,
    /// As the frame carried it (wraps after 2^32 µs).
    raw: u32,
    /// Host time of the chunk it came in (when fed by chunk).
    host_us: Option<u64>,
    period_us: u64,
}

/// A break the reader reported, waiting for the next frame to say where it ends.
#[derive(Debug, Clone, Copy)]
struct Pending {
    kind: LossKind,
    bytes: u64,
    /// Earliest and latest host time the reader knew for it.
    host_first_us: Option<u64>,
    host_last_us: Option<u64>,
}

/// Frames left out for their device time, in a row.
#[derive(Debug, Clone, Copy)]
struct BackRun {
    /// Device time of the earliest frame of the run (on the session's axis, may be < 0).
    earliest: i128,
    frames: u64,
}

/// The session's device-time axis and the losses on it (see [`crate::session::integrity`]).
#[derive(Debug, Default)]
struct Track {
    last: Option<LastFrame>,
    /// Host time of the chunk being fed.
    chunk_host_us: Option<u64>,
    pending: Option<Pending>,
    back: Option<BackRun>,
    losses: Vec<Loss>,
}

impl Track {
    /// The frame's device time on the session's axis, or `None` to leave it out (it does not
    /// come after the last frame handed on).
    fn place(&mut self, raw: u32, divider: u16) -> Option<u64> {
        let period_us = u64::from(divider.max(1)) * 1000;
        let Some(l) = self.last else {
            let full = u64::from(raw);
            if let Some(p) = self.pending.take() {
                // A break before the first frame: how much it held is known only from host time.
                let seconds = match (p.host_first_us, self.chunk_host_us) {
                    (Some(a), Some(b)) if b > a => (b - a) as f64 / 1e6,
                    _ => 0.0,
                };
                self.losses.push(Loss {
                    kind: p.kind,
                    from_s: None,
                    to_s: Some(full as f64 / 1e6),
                    host_s: p.host_first_us.map(|h| h as f64 / 1e6),
                    frames: (seconds * 1e6 / period_us as f64).round() as u64,
                    seconds,
                    bytes: p.bytes,
                    estimated: true,
                    period_s: period_us as f64 / 1e6,
                });
            }
            self.last = Some(LastFrame {
                full,
                raw,
                host_us: self.chunk_host_us,
                period_us,
            });
            return Some(full);
        };
        // The clock wraps every 2^32 µs: within intact data each frame is the one nearest
        // the previous (a small step back is a step back, never a wrap).
        let delta = i128::from(raw.wrapping_sub(l.raw) as i32);
        let mut full = i128::from(l.full) + delta;
        if self.pending.is_some()
            && let (Some(now), Some(then)) = (self.chunk_host_us, l.host_us)
        {
            // Across a break of more than half a wrap, host time says how many wraps passed.
            let host_advance = i128::from(now) - i128::from(then);
            let off = host_advance - delta;
            if off.abs() > i128::from(HALF_WRAP) {
                full += ((off as f64 / (1u64 << 32) as f64).round() as i128) << 32;
            }
        }
        // Beyond the axis (a damaged clock): left out like a step back.
        let full = full.clamp(-1, i128::from(u64::MAX));
        if full <= i128::from(l.full) {
            let run = self.back.get_or_insert(BackRun {
                earliest: full,
                frames: 0,
            });
            run.frames = run.frames.saturating_add(1);
            run.earliest = run.earliest.min(full);
            return None;
        }
        let full = full as u64;
        if let Some(run) = self.back.take() {
            self.losses.push(Loss {
                kind: LossKind::TimeBackwards,
                from_s: Some(l.full as f64 / 1e6),
                to_s: Some(run.earliest.max(0) as f64 / 1e6),
                host_s: self.chunk_host_us.map(|h| h as f64 / 1e6),
                frames: run.frames,
                seconds: run.frames.saturating_mul(l.period_us) as f64 / 1e6,
                bytes: 0,
                estimated: false,
                period_s: l.period_us as f64 / 1e6,
            });
        }
        let dt = full - l.full;
        let period = period_us.max(l.period_us);
        let frames = ((dt as f64 / period as f64).round() as u64).saturating_sub(1);
        let loss = |kind, bytes, host_s| Loss {
            kind,
            from_s: Some(l.full as f64 / 1e6),
            to_s: Some(full as f64 / 1e6),
            host_s,
            frames,
            seconds: frames.saturating_mul(period) as f64 / 1e6,
            bytes,
            estimated: false,
            period_s: period as f64 / 1e6,
        };
        if let Some(p) = self.pending.take() {
            self.losses.push(loss(
                p.kind,
                p.bytes,
                p.host_first_us.map(|h| h as f64 / 1e6),
            ));
        } else if u128::from(dt) * 2 > u128::from(period) * 3 {
            self.losses.push(loss(
                LossKind::LinkGap,
                0,
                self.chunk_host_us.map(|h| h as f64 / 1e6),
            ));
        }
        self.last = Some(LastFrame {
            full,
            raw,
            host_us: self.chunk_host_us,
            period_us,
        });
        Some(full)
    }

    /// A break reported by the reader (merged with one already waiting).
    fn mark(&mut self, kind: LossKind, bytes: u64, host_us: Option<u64>) {
        match &mut self.pending {
            Some(p) => {
                p.bytes = p.bytes.saturating_add(bytes);
                // The first cause names the loss; a missing chunk inside a damaged stretch is
                // the same loss.
                p.host_first_us = p.host_first_us.or(host_us);
                p.host_last_us = host_us.or(p.host_last_us);
            }
            None => {
                self.pending = Some(Pending {
                    kind,
                    bytes,
                    host_first_us: host_us,
                    host_last_us: host_us,
                })
            }
        }
    }

    /// The end of the stream: a break still waiting reached it.
    fn end(&mut self) {
        let last = self.last;
        if let (Some(run), Some(l)) = (self.back.take(), last) {
            self.losses.push(Loss {
                kind: LossKind::TimeBackwards,
                from_s: Some(l.full as f64 / 1e6),
                to_s: Some(run.earliest.max(0) as f64 / 1e6),
                host_s: None,
                frames: run.frames,
                seconds: run.frames.saturating_mul(l.period_us) as f64 / 1e6,
                bytes: 0,
                estimated: false,
                period_s: l.period_us as f64 / 1e6,
            });
        }
        if let Some(p) = self.pending.take() {
            let period_us = last.map_or(1000, |l| l.period_us);
            // Without a summary, the host time of what the index lists beyond the last frame
            // bounds it from below.
            let seconds = match (p.host_last_us, last.and_then(|l| l.host_us)) {
                (Some(a), Some(b)) if a > b => (a - b) as f64 / 1e6,
                _ => 0.0,
            };
            self.losses.push(Loss {
                kind: p.kind,
                from_s: last.map(|l| l.full as f64 / 1e6),
                to_s: None,
                host_s: p.host_first_us.map(|h| h as f64 / 1e6),
                frames: (seconds * 1e6 / period_us as f64).round() as u64,
                seconds,
                bytes: p.bytes,
                estimated: true,
                period_s: period_us as f64 / 1e6,
            });
        }
    }
}

/// How the decoder finds the next frame boundary.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
enum Sync {
    /// At the start of the recording: bytes before the first delimiter are the leading
    /// fragment.
    #[default]
    Start,
    /// In step with the frames.
    Synced,
    /// After a break the reader reported: bytes before the next delimiter are the torn
    /// frame's rest.
    AfterLoss,
}

/// A streaming decoder of recorded bytes.
#[derive(Default)]
pub struct StreamDecoder {
    dec: Decoder,
    layouts: LayoutTracker,
    sync: Sync,
    prefix: Vec<u8>,
    stats: StreamStats,
    track: Track,
}

impl StreamDecoder {
    /// A decoder at the start of a recording.
    pub fn new() -> Self {
        Self::default()
    }

    /// A decoder that already knows `layouts` (see [`crate::session::Manifest::known_layouts`]).
    pub fn with_layouts(layouts: &[(u8, crate::link::ChannelConfig)]) -> Self {
        let mut d = Self::new();
        for &(config_id, config) in layouts {
            let ev = DeviceMsg::Event(crate::link::Event::ChannelConfig { config_id, config });
            d.layouts.observe(0, &ev);
        }
        d
    }

    /// Feeds recorded bytes; calls `on_sample` for every telemetry frame unpacked.
    pub fn feed(&mut self, bytes: &[u8], mut on_sample: impl FnMut(&TelemetrySample)) {
        self.feed_items(bytes, |item| {
            if let StreamItem::Telemetry(s) = item {
                on_sample(s);
            }
        });
    }

    /// Feeds one recorded chunk, received from host time `host_time_us` on: as
    /// [`feed_items`](Self::feed_items), and the host time resolves the device clock's wrap
    /// across a long break.
    pub fn feed_chunk(
        &mut self,
        host_time_us: u64,
        bytes: &[u8],
        on_item: impl FnMut(StreamItem<'_>),
    ) {
        self.track.chunk_host_us = Some(host_time_us);
        self.feed_items(bytes, on_item);
    }

    /// Tells the decoder that the recorded stream breaks here: the reader skipped `bytes`
    /// (a damaged stretch, a torn end, chunks the index lists that the file lacks) at host
    /// time `host_time_us` if known. The frame begun before the break is dropped, and the
    /// bytes after it up to the next frame boundary are skipped (`cut_bytes`), neither counted
    /// as link errors; the next frame says how much device time the break took.
    pub fn mark_loss(&mut self, kind: LossKind, bytes: u64, host_time_us: Option<u64>) {
        self.dec.discard_partial();
        match self.sync {
            Sync::Synced => self.sync = Sync::AfterLoss,
            Sync::AfterLoss => {
                self.stats.cut_bytes += self.prefix.len() as u64;
                self.prefix.clear();
            }
            Sync::Start => {}
        }
        self.track.mark(kind, bytes, host_time_us);
    }

    /// Ends the stream: a break reported last, with no frame after it, becomes a loss at the
    /// end (and so do frames left out at the end). Call once, after the last chunk.
    pub fn end(&mut self) {
        self.track.end();
    }

    /// The losses met so far, in stream order (see [`crate::session::integrity`]).
    pub fn losses(&self) -> &[Loss] {
        &self.track.losses
    }

    /// Feeds recorded bytes; calls `on_item` for every message decoded, in stream order:
    /// telemetry frames (unpacked), ACKs and NACKs (by command id) and events. Where a
    /// command's ACK lies among the telemetry frames tells which frame first shows it applied.
    ///
    /// Telemetry carries the device time on the session's axis: the 32-bit clock unwrapped
    /// frame to frame (a step back is never taken for a wrap), and a frame whose time does not
    /// come after the previous one's is left out (counted in `out_of_order`, and a
    /// [`LossKind::TimeBackwards`] loss), so the samples handed on always go forward in time.
    pub fn feed_items(&mut self, bytes: &[u8], mut on_item: impl FnMut(StreamItem<'_>)) {
        self.stats.bytes += bytes.len() as u64;
        let mut rest = bytes;
        if self.sync != Sync::Synced {
            match memchr::memchr(0, rest) {
                None => {
                    self.prefix.extend_from_slice(rest);
                    return;
                }
                Some(i) => {
                    self.prefix.extend_from_slice(&rest[..=i]);
                    rest = &rest[i + 1..];
                    let prefix = std::mem::take(&mut self.prefix);
                    let skip = fragment_len(&prefix);
                    match self.sync {
                        Sync::AfterLoss => self.stats.cut_bytes += skip as u64,
                        _ => self.stats.leading_fragment = skip as u64,
                    }
                    self.sync = Sync::Synced;
                    if skip == 0 {
                        self.decode(&prefix, &mut on_item);
                    }
                }
            }
        }
        self.decode(rest, &mut on_item);
    }

    fn decode(&mut self, bytes: &[u8], on_item: &mut impl FnMut(StreamItem<'_>)) {
        let Self {
            dec,
            layouts,
            stats: st,
            track,
            ..
        } = self;
        dec.feed(bytes, |f| match parse_device(&f) {
            Ok(msg) => {
                match msg {
                    DeviceMsg::Ack { cmd_id, .. } => on_item(StreamItem::Ack { cmd_id }),
                    DeviceMsg::Nack { cmd_id, .. } => on_item(StreamItem::Nack { cmd_id }),
                    DeviceMsg::Event(e) => on_item(StreamItem::Event(e)),
                    DeviceMsg::Telemetry(_) => {}
                }
                let is_telemetry = matches!(msg, DeviceMsg::Telemetry(_));
                match layouts.observe(f.seq, &msg) {
                    Some(mut sample) => {
                        // The tracker's time is the frame's 32-bit clock in its low bits.
                        let raw = sample.time_us as u32;
                        match track.place(raw, sample.config.divider) {
                            Some(full) => {
                                sample.time_us = full;
                                st.telemetry += 1;
                                on_item(StreamItem::Telemetry(&sample));
                            }
                            None => st.out_of_order += 1,
                        }
                    }
                    None if is_telemetry => st.unknown_layout += 1,
                    None => {}
                }
            }
            Err(_) => st.malformed += 1,
        });
    }

    /// Every sample layout known so far (given at the start or announced in the stream).
    pub fn layouts(&self) -> Vec<(u8, crate::link::ChannelConfig)> {
        self.layouts.layouts()
    }

    /// Counters so far. A stream that never reached a frame boundary counts its bytes as the
    /// leading fragment.
    pub fn stats(&self) -> StreamStats {
        let d: DecoderStats = self.dec.stats();
        let mut s = StreamStats {
            messages: d.frames,
            lost: d.lost_frames,
            crc_errors: d.crc_errors,
            framing_errors: d.framing_errors,
            version_errors: d.version_errors,
            ..self.stats
        };
        match self.sync {
            Sync::Start => s.leading_fragment = self.prefix.len() as u64,
            Sync::AfterLoss => s.cut_bytes += self.prefix.len() as u64,
            Sync::Synced => {}
        }
        s
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::link::{ChannelConfig, Encoder, Event, SignalId, StatusFlags, TelemetryView};
    use crate::link::{MAX_ENCODED, encode_device};

    /// A layout event (config 3: the traverse gyro rate) and `n` telemetry frames of it, raw
    /// value 1000·i, as a device sends them.
    pub(crate) fn stream(n: u32) -> Vec<u8> {
        stream_from(0, n)
    }

    /// As [`stream`], the frames' device time from `t0_us` on (wrapping as the device's does).
    fn stream_from(t0_us: u32, n: u32) -> Vec<u8> {
        let mut enc = Encoder::new();
        let mut out = [0u8; MAX_ENCODED];
        let cfg = ChannelConfig::new(1, &[SignalId(1)]).unwrap();
        let mut all = Vec::new();
        let k = encode_device(
            &mut enc,
            &DeviceMsg::Event(Event::ChannelConfig {
                config_id: 3,
                config: cfg,
            }),
            &mut out,
        )
        .unwrap();
        all.extend_from_slice(&out[..k]);
        for i in 0..n {
            let data = (i as i32 * 1000).to_le_bytes();
            let view = TelemetryView {
                config_id: 3,
                time_us: t0_us.wrapping_add(i * 1000),
                status: StatusFlags(0),
                data: &data,
            };
            let k = encode_device(&mut enc, &DeviceMsg::Telemetry(view), &mut out).unwrap();
            all.extend_from_slice(&out[..k]);
        }
        all
    }

    #[test]
    fn whole_stream_decodes_in_any_chunking() {
        let bytes = stream(100);
        for chunk in [1usize, 7, 23, 4096] {
            let mut d = StreamDecoder::new();
            let mut got = Vec::new();
            for c in bytes.chunks(chunk) {
                d.feed(c, |s| got.push(s.values()[0]));
            }
            let s = d.stats();
            assert_eq!((s.telemetry, s.messages, s.leading_fragment), (100, 101, 0));
            assert_eq!(s.crc_errors + s.framing_errors + s.lost, 0);
            // gyro rate LSB 1e-6 rad/s: raw 1000·i reads 1e-3·i rad/s.
            assert!((got[42] - 0.042).abs() < 1e-12, "{}", got[42]);
        }
    }

    #[test]
    fn a_recording_that_starts_mid_frame_skips_the_fragment_not_counts_an_error() {
        let bytes = stream(10);
        // Start 5 bytes into the first frame (the layout event): its fragment is skipped; the
        // telemetry then has no layout, which the counters say.
        let mut d = StreamDecoder::new();
        d.feed(&bytes[5..], |_| {});
        let s = d.stats();
        let first_len = bytes.iter().position(|&b| b == 0).unwrap() + 1;
        assert_eq!(s.leading_fragment, (first_len - 5) as u64);
        assert_eq!(s.crc_errors + s.framing_errors, 0);
        assert_eq!((s.unknown_layout, s.telemetry, s.lost), (10, 0, 0));
    }

    /// Where each frame ends in `bytes` (just after its delimiter).
    fn frame_ends(bytes: &[u8]) -> Vec<usize> {
        bytes
            .iter()
            .enumerate()
            .filter(|&(_, &b)| b == 0)
            .map(|(i, _)| i + 1)
            .collect()
    }

    fn times(d: &mut StreamDecoder, parts: &[&[u8]]) -> Vec<u64> {
        let mut t = Vec::new();
        for p in parts {
            d.feed(p, |s| t.push(s.time_us));
        }
        d.end();
        t
    }

    #[test]
    fn a_repeated_stretch_never_moves_time_on_and_is_left_out() {
        let bytes = stream(100);
        let ends = frame_ends(&bytes);
        // Frames 41..=60 again after frame 60 (ends[0] is the layout event's, ends[k + 1]
        // frame k's): the old tracker took the step back for a wrap and put every later frame
        // 2^32 µs on.
        let (a, b) = (ends[41], ends[61]);
        let mut d = StreamDecoder::new();
        let t = times(&mut d, &[&bytes[..b], &bytes[a..b], &bytes[b..]]);
        assert_eq!(t.len(), 100);
        assert!(t.windows(2).all(|w| w[1] == w[0] + 1000), "{t:?}");
        let s = d.stats();
        assert_eq!((s.out_of_order, s.telemetry), (20, 100));
        let l = d.losses();
        assert_eq!(l.len(), 1, "{l:?}");
        assert_eq!((l[0].kind, l[0].frames), (LossKind::TimeBackwards, 20));
        assert_eq!((l[0].from_s, l[0].to_s), (Some(0.06), Some(0.041)));
    }

    #[test]
    fn the_clock_wraps_forward_only() {
        // From 2 ms before the 32-bit clock wraps: 10 frames straight through the wrap.
        let bytes = stream_from(u32::MAX - 1999, 10);
        let mut d = StreamDecoder::new();
        let t = times(&mut d, &[&bytes]);
        assert!(t.windows(2).all(|w| w[1] == w[0] + 1000), "{t:?}");
        assert_eq!(t[9], u64::from(u32::MAX - 1999) + 9000);
        assert!(d.losses().is_empty());
    }

    #[test]
    fn a_break_the_reader_reports_is_a_loss_with_its_frames_not_a_link_error() {
        let bytes = stream(100);
        let ends = frame_ends(&bytes);
        // Bytes from the middle of frame 30 to the middle of frame 50 missing.
        let (a, b) = (ends[30] + 5, ends[50] + 7);
        let mut d = StreamDecoder::new();
        d.feed(&bytes[..a], |_| {});
        d.mark_loss(LossKind::Damaged, (b - a) as u64, None);
        let mut t = Vec::new();
        d.feed(&bytes[b..], |s| t.push(s.time_us));
        d.end();
        let s = d.stats();
        assert_eq!(s.crc_errors + s.framing_errors, 0, "{s:?}");
        assert!(s.cut_bytes > 0);
        let l = d.losses();
        assert_eq!(l.len(), 1, "{l:?}");
        // Frames 29 (time 29 ms) and 51 arrive whole: 21 frames between them are gone.
        assert_eq!((l[0].kind, l[0].frames), (LossKind::Damaged, 21));
        assert_eq!((l[0].from_s, l[0].to_s), (Some(0.029), Some(0.051)));
        assert!((l[0].seconds - 0.021).abs() < 1e-12);
        // Without the break reported, the same hole reads as frames the link lost.
        let mut d = StreamDecoder::new();
        times(&mut d, &[&bytes[..ends[30]], &bytes[ends[50]..]]);
        assert_eq!(d.losses()[0].kind, LossKind::LinkGap);
        assert_eq!(d.losses()[0].frames, 20);
        // A break at the end: a loss to the end.
        let mut d = StreamDecoder::new();
        d.feed(&bytes[..a], |_| {});
        d.mark_loss(LossKind::MissingChunk, 1000, Some(90_000));
        d.end();
        let l = d.losses();
        assert_eq!((l[0].kind, l[0].to_s), (LossKind::MissingChunk, None));
    }
}
