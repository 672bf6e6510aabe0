//! Sessions: crash-safe recording of everything received, reading and recovery, replay and
//! export.
//!
//! A session is a folder `sessions/<name>/`:
//! - `session.json` — the manifest: when, which tool version, the device's hello, the signal
//!   catalogue and all parameters at start, user notes; at a clean close also the command log
//!   and a summary.
//! - `telemetry.bin` — every byte received from the device, exactly as received, in
//!   append-only checksummed chunks (see [`format`]). Replay feeds these bytes through the same
//!   decoder as a live link.
//! - `index.bin` — (host time, byte offset) of every synced chunk, for fast seeking; rebuilt
//!   from `telemetry.bin` when missing or damaged.
//! - `commands.jsonl` — every command sent with its host time and its ACK/NACK, one JSON object
//!   per line, appended as it happens (the crash-safe source of the manifest's command log).
//! - `annotations.json` — the user's notes and tags (optional; written by [`library`] only,
//!   atomically, beside the recorded files, which it never touches).
//!
//! Data is flushed and synced to disk at least every 100 ms, so a killed recorder loses at
//! most the last 100 ms (see `docs/sessions.md`).
//!
//! [`Recorder`] records a live [`crate::link::Client`]; [`Replay`] plays a session back
//! through a passive client; [`export`] writes its telemetry as CSV; [`sweeps`] finds the
//! frequency sweeps it holds and their records for the FRF estimator; [`library`] lists the
//! sessions of a folder from their manifests, without decoding them.

pub mod describe;
pub mod export;
pub mod format;
pub mod integrity;
pub mod library;
pub mod manifest;
pub mod reader;
pub mod recorder;
pub mod replay;
pub mod stream;
pub mod sweeps;
pub mod writer;

pub use export::{Decoded, decode, write_csv};
pub use integrity::{Integrity, Loss, LossKind};
pub use library::{
    Annotations, Column, Condition, Listing, SessionEntry, SessionInfo, list_sessions,
    load_annotations, save_annotations,
};
pub use manifest::{CommandLogEntry, Manifest, Summary, check_readable};
pub use reader::{Break, Decoding, Recovery, ScanEvent, SessionReader};
pub use recorder::{Recorder, RecorderOptions, RecorderStatus};
pub use replay::{Replay, ReplayPacing};
pub use stream::{StreamDecoder, StreamItem, StreamStats};
pub use sweeps::{
    RecordedSchedule, RecordedSweep, SessionSweeps, SweepEnd, SweepExcitation, SweepGap,
    find_sweeps,
};
pub use writer::SessionWriter;

/// File names inside a session folder.
pub const MANIFEST_FILE: &str = "session.json";
pub const TELEMETRY_FILE: &str = "telemetry.bin";
pub const INDEX_FILE: &str = "index.bin";
pub const COMMANDS_FILE: &str = "commands.jsonl";
pub use library::ANNOTATIONS_FILE;
