//! Replay: a recorded session reviewed like a live device. The stored bytes go through an
//! in-process transport into a passive [`Client`] — the same decoder, layout tracking,
//! telemetry channel, health and raw tap as a live link — paced at the recorded host times or
//! as fast as the consumer takes them. A replay may start at any host time of the recording:
//! the bytes before it are decoded only for the sample layouts they announce, so telemetry
//! from the seek point on unpacks as it did live.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};

use crate::link::{Client, ClientConfig, ParamId, in_process_pair};
use crate::session::describe::hello_from_json;
use crate::session::reader::SessionReader;
use crate::session::stream::{StreamDecoder, fragment_len};

/// How fast the stored bytes are delivered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ReplayPacing {
    /// Each chunk at its recorded host time, divided by `speed` (1.0 = real time).
    RecordedTime { speed: f64 },
    /// Back to back; the passive client waits for its telemetry consumer, so nothing drops.
    AsFastAsPossible,
}

/// A replay in progress: the client to read it through.
pub struct Replay {
    client: Client,
    stop: Arc<AtomicBool>,
    /// Bytes before the first frame boundary that were not delivered (see
    /// [`crate::session::stream`]).
    pub leading_fragment: u64,
    /// The parameters in force where the replay starts ([`SessionReader::parameters_at`]):
    /// a passive client cannot ask the recording for them.
    pub parameters: Vec<(ParamId, f64)>,
    /// Where the replay starts, seconds into the recording.
    pub from_s: f64,
}

impl Replay {
    /// Starts replaying `reader`'s recovered chunks into a passive client whose hello is the
    /// manifest's.
    pub fn start(reader: &SessionReader, pacing: ReplayPacing) -> Result<Replay> {
        Replay::start_at(reader, pacing, 0.0)
    }

    /// Starts replaying from host time `from_s` (seconds since the session's start): the first
    /// chunk delivered is the first one recorded at or after it, and its bytes before the next
    /// frame boundary are skipped (counted in `leading_fragment`).
    pub fn start_at(reader: &SessionReader, pacing: ReplayPacing, from_s: f64) -> Result<Replay> {
        if let ReplayPacing::RecordedTime { speed } = pacing
            && !(speed.is_finite() && speed > 0.0)
        {
            return Err(anyhow!(
                "invalid replay speed = {speed}: allowed a finite number > 0"
            ));
        }
        let duration_s = reader.duration_us() as f64 / 1e6;
        if !(from_s.is_finite() && (0.0..=duration_s).contains(&from_s)) {
            return Err(anyhow!(
                "invalid replay start = {from_s} s: allowed 0 to {duration_s:.3} s, the length of {}",
                reader.dir.display()
            ));
        }
        let hello = hello_from_json(&reader.manifest.hello).with_context(|| {
            format!(
                "{}: the manifest's hello is not a device hello",
                reader.dir.display()
            )
        })?;
        let from_us = (from_s * 1e6).round() as u64;
        let first = reader.seek(from_us);
        // The layouts in force at the seek point: the manifest's, then any the skipped part
        // of the stream announced (a test-channel change during the recording).
        let mut skipped = StreamDecoder::with_layouts(&reader.manifest.known_layouts());
        for (_, bytes) in reader.chunks().take(first) {
            skipped.feed(bytes, |_| {});
        }
        let layouts = skipped.layouts();
        let mut chunks: Vec<(u64, Vec<u8>)> = reader
            .chunks()
            .skip(first)
            .map(|(t, b)| (t.saturating_sub(from_us), b.to_vec()))
            .collect();
        let leading_fragment = skip_fragment(&mut chunks) as u64;
        let (host, device) = in_process_pair();
        let client = Client::passive(host, hello, &layouts, ClientConfig::default())
            .map_err(|e| anyhow!("starting the replay client: {e}"))?;
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        std::thread::Builder::new()
            .name("session-replay".into())
            .spawn(move || {
                let start = Instant::now();
                for (t_us, bytes) in chunks {
                    if let ReplayPacing::RecordedTime { speed } = pacing {
                        let due = start + Duration::from_secs_f64(t_us as f64 / 1e6 / speed);
                        while Instant::now() < due {
                            if s.load(Ordering::Relaxed) {
                                return;
                            }
                            let left = due.saturating_duration_since(Instant::now());
                            std::thread::sleep(left.min(Duration::from_millis(20)));
                        }
                    }
                    if s.load(Ordering::Relaxed) || device.tx.send(bytes).is_err() {
                        return;
                    }
                }
                // Dropping the device end ends the stream: the client reports disconnected.
            })
            .context("cannot start the replay thread")?;
        Ok(Replay {
            client,
            stop,
            leading_fragment,
            parameters: reader.parameters_at(from_us),
            from_s,
        })
    }

    /// The client the recording plays through (commands are refused: it is passive).
    pub fn client(&self) -> &Client {
        &self.client
    }
}

impl Drop for Replay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.client.close();
    }
}

/// Removes the leading fragment (bytes before the first frame boundary that are no frame)
/// from the chunks; returns its length.
fn skip_fragment(chunks: &mut [(u64, Vec<u8>)]) -> usize {
    let mut prefix = Vec::new();
    let mut end = None;
    for (i, (_, b)) in chunks.iter().enumerate() {
        match memchr::memchr(0, b) {
            Some(k) => {
                prefix.extend_from_slice(&b[..=k]);
                end = Some((i, k));
                break;
            }
            None => prefix.extend_from_slice(b),
        }
    }
    let Some((last, k)) = end else {
        return 0;
    };
    let skip = fragment_len(&prefix);
    if skip > 0 {
        for (_, b) in chunks.iter_mut().take(last) {
            b.clear();
        }
        if let Some((_, b)) = chunks.get_mut(last) {
            b.drain(..=k);
        }
    }
    skip
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::link::Hello;
    use crate::session::stream::tests::stream;
    use crate::session::{Manifest, SessionWriter};

    #[test]
    fn a_recording_that_begins_mid_frame_replays_without_a_crc_error() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("mid");
        let hello = crate::session::describe::hello_json(&Hello {
            protocol_version: 1,
            kind: crate::link::DeviceKind::Simulated,
            firmware: crate::link::ShortStr::new("test"),
            capabilities: crate::link::Capabilities(0),
        });
        let m = Manifest::new("mid", hello, serde_json::json!([]), serde_json::json!({}));
        let mut w = SessionWriter::create(&dir, m).unwrap();
        let bytes = stream(50);
        // Ten bytes into the first frame (the layout event), split over three chunks.
        w.append_at(0, &bytes[10..12]).unwrap();
        w.tick_at(25_000).unwrap();
        w.append_at(30_000, &bytes[12..200]).unwrap();
        w.tick_at(55_000).unwrap();
        w.append_at(60_000, &bytes[200..]).unwrap();
        w.close(Default::default()).unwrap();
        let r = SessionReader::open(&dir).unwrap();
        assert_eq!(r.chunk_count(), 3);
        let replay = Replay::start(&r, ReplayPacing::AsFastAsPossible).unwrap();
        let first_len = bytes.iter().position(|&b| b == 0).unwrap() + 1;
        assert_eq!(replay.leading_fragment, (first_len - 10) as u64);
        let n = replay.client().telemetry().iter().count();
        let h = replay.client().health();
        assert_eq!((h.rx.crc_errors, h.rx.framing_errors), (0, 0));
        // The layout was in the lost fragment: the 50 frames cannot be unpacked, and say so.
        assert_eq!((n, h.telemetry_unknown_layout, h.rx.frames), (0, 50, 50));
    }
}
