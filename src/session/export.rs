//! Export: a session's telemetry decoded through the link's decoder and written as CSV, one
//! row per telemetry frame, one column per signal with its unit in the header.
//!
//! Columns: `time [s]` (device time), then every signal that any layout in the recording
//! carries, in order of first appearance. A frame whose layout lacks a column (the channel was
//! reconfigured) leaves that cell empty. Values are written in Rust's shortest round-trip
//! form, so a CSV reader gets back exactly the decoded `f64`.

use std::io::Write;

use anyhow::{Context, Result};

use crate::link::{SignalId, TelemetrySample};
use crate::session::integrity::Integrity;
use crate::session::reader::SessionReader;
use crate::session::stream::{StreamItem, StreamStats};

/// A session's telemetry, decoded.
#[derive(Debug, Clone)]
pub struct Decoded {
    /// Every telemetry frame in the order recorded, device time always increasing.
    pub samples: Vec<TelemetrySample>,
    pub stats: StreamStats,
    /// What the session lost, and whether it agrees with its manifest and index.
    pub integrity: Integrity,
}

/// Decodes every recovered chunk of a session ([`SessionReader::decode_items`]).
pub fn decode(reader: &SessionReader) -> Decoded {
    let mut samples = Vec::new();
    let d = reader.decode_items(|_, item| {
        if let StreamItem::Telemetry(s) = item {
            samples.push(*s);
        }
    });
    Decoded {
        samples,
        stats: d.stats,
        integrity: d.integrity,
    }
}

/// The CSV columns of a set of samples: every signal carried, in order of first appearance.
pub fn columns(samples: &[TelemetrySample]) -> Vec<SignalId> {
    let mut cols: Vec<SignalId> = Vec::new();
    let mut last_config = None;
    for s in samples {
        if last_config == Some(s.config_id) {
            continue;
        }
        last_config = Some(s.config_id);
        for &id in s.config.signals() {
            if !cols.contains(&id) {
                cols.push(id);
            }
        }
    }
    cols
}

/// The column names: `time [s]`, then `name [unit]` per signal.
fn column_names(cols: &[SignalId]) -> Vec<String> {
    let mut names = vec![String::from("time [s]")];
    for id in cols {
        let unit = id.info().map(|i| i.unit).unwrap_or("-");
        names.push(format!("{id} [{unit}]"));
    }
    names
}

/// The header line: `time [s]`, then `name [unit]` per column.
pub fn header(cols: &[SignalId]) -> String {
    column_names(cols).join(",")
}

/// Writes the samples as CSV; returns the number of rows.
pub fn write_csv(samples: &[TelemetrySample], out: &mut impl Write) -> Result<usize> {
    write_csv_columns(samples, &columns(samples), out)
}

/// Writes the samples as CSV with the columns `cols` (e.g. those of the whole session, so a
/// span's rows are exactly the whole export's rows for it); returns the number of rows.
pub fn write_csv_columns(
    samples: &[TelemetrySample],
    cols: &[SignalId],
    out: &mut impl Write,
) -> Result<usize> {
    let mut t = crate::table::Writer::new(out, "", &column_names(cols))
        .context("writing the CSV header")?;
    for s in samples {
        let time = std::iter::once(Some(s.time_us as f64 / 1e6));
        t.row(time.chain(cols.iter().map(|&id| s.get(id))))
            .context("writing a CSV row")?;
    }
    t.finish().context("writing the CSV")?;
    Ok(samples.len())
}
