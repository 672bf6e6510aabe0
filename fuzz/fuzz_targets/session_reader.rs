//! The session reader on any bytes: a `telemetry.bin` and an `index.bin` of any shape, read
//! whole and streamed. Both must agree, never panic, hand on telemetry in increasing device
//! time only, and never call a session clean that recovery found anything wrong with.
//!
//! Input: byte 0 flags (bit 0: an index, bit 1: a summary, bit 2: no file magic prepended),
//! bytes 1–2 the index's length (u16 LE), then the index, then 4 bytes of the summary's frame
//! count (u32 LE), then the telemetry after its file magic.

#![no_main]

use gimbal_bench::session::format::FILE_MAGIC;
use gimbal_bench::session::{Manifest, ScanEvent, SessionReader, StreamItem, Summary};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&flags, rest)) = data.split_first() else {
        return;
    };
    let Some((len, rest)) = rest.split_first_chunk::<2>() else {
        return;
    };
    let ilen = usize::from(u16::from_le_bytes(*len)).min(rest.len());
    let (index, rest) = rest.split_at(ilen);
    let Some((frames, rest)) = rest.split_first_chunk::<4>() else {
        return;
    };
    let index = (flags & 1 != 0).then_some(index);
    let mut telemetry = Vec::with_capacity(rest.len() + 8);
    if flags & 4 == 0 {
        telemetry.extend_from_slice(FILE_MAGIC);
    }
    telemetry.extend_from_slice(rest);
    let mut manifest = Manifest::new(
        "fuzz",
        serde_json::json!({"kind": "simulated", "protocol_version": 1}),
        serde_json::json!([]),
        serde_json::json!({}),
    );
    if flags & 2 != 0 {
        manifest.summary = Some(Summary {
            frames: u64::from(u32::from_le_bytes(*frames)),
            bytes: rest.len() as u64,
            ..Default::default()
        });
    }
    let whole = SessionReader::from_bytes(manifest.clone(), telemetry.clone(), index);
    let mut streamed_bytes = Vec::new();
    let streamed = SessionReader::from_stream(manifest, &telemetry[..], index, |e| {
        if let ScanEvent::Chunk { bytes, .. } = e {
            streamed_bytes.extend_from_slice(bytes);
        }
    });
    match (whole, streamed) {
        (Ok(w), Ok(s)) => {
            assert_eq!(w.recovery, s.recovery, "whole and streamed recover alike");
            let held: Vec<u8> = w.chunks().flat_map(|(_, b)| b.iter().copied()).collect();
            assert_eq!(
                held, streamed_bytes,
                "whole and streamed deliver the same bytes"
            );
            let mut last: Option<u64> = None;
            let mut rows = 0u64;
            let d = w.decode_items(|_, item| {
                if let StreamItem::Telemetry(t) = item {
                    assert!(last.is_none_or(|l| t.time_us > l), "time went back");
                    last = Some(t.time_us);
                    rows += 1;
                }
            });
            let i = &d.integrity;
            assert_eq!(rows, d.stats.telemetry);
            assert_eq!(i.frames_read, d.stats.telemetry + d.stats.unknown_layout);
            if i.clean {
                assert!(w.recovery.is_clean(), "clean with {:?}", w.recovery);
            }
            for l in &i.losses {
                assert!(l.seconds.is_finite() && l.seconds >= 0.0, "{l:?}");
                let _ = l.describe();
            }
            let _ = i.headline();
        }
        (Err(_), Err(_)) => {}
        (w, s) => panic!(
            "whole {:?} and streamed {:?} disagree",
            w.is_ok(),
            s.is_ok()
        ),
    }
});
