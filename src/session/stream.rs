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
    /// Telemetry frames unpacked.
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

/// A streaming decoder of recorded bytes.
#[derive(Default)]
pub struct StreamDecoder {
    dec: Decoder,
    layouts: LayoutTracker,
    synced: bool,
    prefix: Vec<u8>,
    stats: StreamStats,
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

    /// Feeds recorded bytes; calls `on_item` for every message decoded, in stream order:
    /// telemetry frames (unpacked), ACKs and NACKs (by command id) and events. Where a
    /// command's ACK lies among the telemetry frames tells which frame first shows it applied.
    pub fn feed_items(&mut self, bytes: &[u8], mut on_item: impl FnMut(StreamItem<'_>)) {
        self.stats.bytes += bytes.len() as u64;
        let mut rest = bytes;
        if !self.synced {
            match memchr::memchr(0, rest) {
                None => {
                    self.prefix.extend_from_slice(rest);
                    return;
                }
                Some(i) => {
                    self.prefix.extend_from_slice(&rest[..=i]);
                    rest = &rest[i + 1..];
                    self.synced = true;
                    let prefix = std::mem::take(&mut self.prefix);
                    let skip = fragment_len(&prefix);
                    self.stats.leading_fragment = skip as u64;
                    if skip == 0 {
                        self.decode(&prefix, &mut on_item);
                    }
                }
            }
        }
        self.decode(rest, &mut on_item);
    }

    fn decode(&mut self, bytes: &[u8], on_item: &mut impl FnMut(StreamItem<'_>)) {
        let layouts = &mut self.layouts;
        let st = &mut self.stats;
        self.dec.feed(bytes, |f| match parse_device(&f) {
            Ok(msg) => {
                match msg {
                    DeviceMsg::Ack { cmd_id, .. } => on_item(StreamItem::Ack { cmd_id }),
                    DeviceMsg::Nack { cmd_id, .. } => on_item(StreamItem::Nack { cmd_id }),
                    DeviceMsg::Event(e) => on_item(StreamItem::Event(e)),
                    DeviceMsg::Telemetry(_) => {}
                }
                let is_telemetry = matches!(msg, DeviceMsg::Telemetry(_));
                match layouts.observe(f.seq, &msg) {
                    Some(sample) => {
                        st.telemetry += 1;
                        on_item(StreamItem::Telemetry(&sample));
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
        StreamStats {
            messages: d.frames,
            lost: d.lost_frames,
            crc_errors: d.crc_errors,
            framing_errors: d.framing_errors,
            version_errors: d.version_errors,
            leading_fragment: if self.synced {
                self.stats.leading_fragment
            } else {
                self.prefix.len() as u64
            },
            ..self.stats
        }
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
                time_us: i * 1000,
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
}
