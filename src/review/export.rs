//! CSV export of a span of a reviewed session, row for row what `gimbal-bench export` writes
//! for the frames in that span: the session's bytes decoded again at full precision (the
//! store keeps `f32`), with the whole session's columns and the same header and number form
//! ([`crate::session::export::write_csv_columns`]).

use std::io::Write;
use std::path::Path;

use anyhow::{Result, bail};

use super::Review;
use crate::link::TelemetrySample;
use crate::session::export::write_csv_columns;
use crate::session::reader::{ScanEvent, SessionReader};
use crate::session::stream::{StreamDecoder, StreamItem};

/// The frames with device time in `[t0_s, t1_s]`, decoded from the session's file (streamed:
/// only the span is held).
pub fn span_samples(review: &Review, t0_s: f64, t1_s: f64) -> Result<Vec<TelemetrySample>> {
    if !(t0_s.is_finite() && t1_s.is_finite() && t0_s <= t1_s) {
        bail!("invalid span {t0_s} … {t1_s} s: allowed finite times, start ≤ end");
    }
    let mut dec = StreamDecoder::with_layouts(&review.manifest.known_layouts());
    let mut out = Vec::new();
    // Device time in µs as the frames carry it, so the comparison is exact.
    let (a, b) = ((t0_s * 1e6).ceil() as u64, (t1_s * 1e6).floor() as u64);
    // Through the same breaks as the whole decode, so the frames are export's frames.
    SessionReader::open_streaming(&review.dir, |e| match e {
        ScanEvent::Chunk {
            host_time_us,
            bytes,
            ..
        } => dec.feed_chunk(host_time_us, bytes, |item| {
            if let StreamItem::Telemetry(s) = item
                && (a..=b).contains(&s.time_us)
            {
                out.push(*s);
            }
        }),
        other => {
            if let Some(k) = other.as_break() {
                dec.mark_loss(k.kind, k.len, k.host_time_us);
            }
        }
    })?;
    Ok(out)
}

/// Writes the span `[t0_s, t1_s]` as CSV to `out`; returns the number of rows.
pub fn write_span_csv(
    review: &Review,
    t0_s: f64,
    t1_s: f64,
    out: &mut impl Write,
) -> Result<usize> {
    let samples = span_samples(review, t0_s, t1_s)?;
    write_csv_columns(&samples, &review.columns, out)
}

/// Writes the span as a new CSV file at `path`, atomically (one that exists is refused;
/// complete or not at all).
pub fn export_span_csv(review: &Review, t0_s: f64, t1_s: f64, path: &Path) -> Result<usize> {
    Ok(crate::output::write_file_with(path, false, |w| {
        write_span_csv(review, t0_s, t1_s, w)
    })?)
}
