//! The link's frame decoder (`link::Decoder`, COBS + CRC + version + sequence) and the message
//! parsers on any bytes, fed in any chunking, and the session's stream decoder on top with
//! breaks between chunks. Never a panic; the counters add up; the chunking changes nothing;
//! device time only ever increases.
//!
//! Input: byte 0 the chunk size (0: all at once), byte 1 bit 0 whether a break is reported
//! before every third chunk, then the stream.

#![no_main]

use gimbal_bench::link::{Decoder, parse_command, parse_device};
use gimbal_bench::session::{LossKind, StreamDecoder, StreamItem};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let [step, flags, stream @ ..] = data else {
        return;
    };
    let step = if *step == 0 {
        stream.len().max(1)
    } else {
        usize::from(*step)
    };
    let mut dec = Decoder::new();
    let mut frames = 0u64;
    let mut seen = Vec::new();
    for c in stream.chunks(step) {
        dec.feed(c, |f| {
            frames += 1;
            seen.push((f.kind, f.seq, f.payload.to_vec()));
            let _ = parse_device(&f);
            let _ = parse_command(&f);
        });
    }
    let st = dec.stats();
    assert_eq!(st.frames, frames);
    assert_eq!(st.bytes, stream.len() as u64);
    // The same bytes in one piece: the same frames and counters.
    let mut one = Decoder::new();
    let mut again = Vec::new();
    one.feed(stream, |f| again.push((f.kind, f.seq, f.payload.to_vec())));
    assert_eq!(one.stats(), st);
    assert_eq!(again, seen);

    let mut sd = StreamDecoder::new();
    let mut last: Option<u64> = None;
    for (i, c) in stream.chunks(step).enumerate() {
        if flags & 1 != 0 && i % 3 == 2 {
            sd.mark_loss(LossKind::Damaged, c.len() as u64, Some(i as u64 * 20_000));
        }
        sd.feed_chunk(i as u64 * 20_000, c, |item| {
            if let StreamItem::Telemetry(s) = item {
                assert!(last.is_none_or(|l| s.time_us > l), "time went back");
                last = Some(s.time_us);
            }
        });
    }
    sd.end();
    let s = sd.stats();
    assert_eq!(s.bytes, stream.len() as u64);
    for l in sd.losses() {
        assert!(l.seconds.is_finite() && l.seconds >= 0.0, "{l:?}");
    }
});
