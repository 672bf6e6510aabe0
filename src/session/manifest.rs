//! `session.json`: what a session is (who, when, which device and configuration) and, after a
//! clean close, what happened in it.
//!
//! Device-specific parts (hello, signal catalogue, parameters, commands) are stored as JSON
//! values so that sessions stay readable when the protocol gains fields.

use serde::{Deserialize, Serialize};

/// Version of the session folder layout.
pub const SESSION_FORMAT: u32 = 1;

/// Refuses, in one line, a manifest this build cannot read — read loosely as JSON first, so a
/// newer layout is named as newer rather than as broken: a `format` newer than
/// [`SESSION_FORMAT`] (or none), or a hello of a newer link protocol than
/// [`crate::link::PROTOCOL_VERSION`] (its frames would not decode). Every reader of sessions
/// (the session reader, the review, the report, the library) refuses through here.
pub fn check_readable(manifest: &serde_json::Value) -> Result<(), String> {
    let format = manifest.get("format").and_then(|f| f.as_u64());
    match format {
        Some(f) if f > u64::from(SESSION_FORMAT) => {
            let tool = manifest
                .get("tool_version")
                .and_then(|t| t.as_str())
                .unwrap_or("unknown");
            return Err(format!(
                "session format {f} is newer than this gimbal-bench reads (format \
                 {SESSION_FORMAT}; written by gimbal-bench {tool}): open it with a newer \
                 gimbal-bench"
            ));
        }
        Some(_) => {}
        None => return Err("session.json has no session format number".into()),
    }
    if let Some(p) = manifest
        .get("hello")
        .and_then(|h| h.get("protocol_version"))
        .and_then(|p| p.as_u64())
        && p > u64::from(crate::link::PROTOCOL_VERSION)
    {
        return Err(format!(
            "recorded with protocol version {p}, newer than this gimbal-bench decodes (version \
             {}): open it with a newer gimbal-bench",
            crate::link::PROTOCOL_VERSION
        ));
    }
    Ok(())
}

/// The manifest of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub name: String,
    /// Creation time, RFC 3339 UTC.
    pub created: String,
    /// The session's host-time origin as Unix time in µs: every `host_time_us` in the session
    /// counts from here (set by [`crate::session::SessionWriter::create`]).
    #[serde(default)]
    pub started_unix_us: u64,
    pub tool_version: String,
    /// The device's hello as received.
    pub hello: serde_json::Value,
    /// The signal catalogue in force (ids, names, units, scales).
    pub signal_catalogue: serde_json::Value,
    /// All device parameters at the start of the session.
    pub parameters_at_start: serde_json::Value,
    /// Test-channel configuration at the start (as the recorder configured it).
    #[serde(default)]
    pub test_channel: serde_json::Value,
    /// The layout in force when recording began, before the recorder re-announced one: it
    /// unpacks telemetry that arrived between the start and the recorder's Config ACK.
    #[serde(default)]
    pub layout_at_start: serde_json::Value,
    /// User notes, in order.
    #[serde(default)]
    pub notes: Vec<Note>,
    /// Every command sent, with its ACK/NACK (complete after a clean close; while recording,
    /// and after a crash, `commands.jsonl` is the source).
    #[serde(default)]
    pub commands: Vec<CommandLogEntry>,
    /// Filled at a clean close.
    #[serde(default)]
    pub summary: Option<Summary>,
}

impl Manifest {
    /// Layouts known at the start of the recording (for decoders of its bytes).
    pub fn known_layouts(&self) -> Vec<(u8, crate::link::ChannelConfig)> {
        crate::session::describe::channel_from_json(&self.layout_at_start)
            .into_iter()
            .collect()
    }

    /// A manifest for a new session created now.
    pub fn new(
        name: &str,
        hello: serde_json::Value,
        signal_catalogue: serde_json::Value,
        parameters_at_start: serde_json::Value,
    ) -> Self {
        Self {
            format: SESSION_FORMAT,
            name: name.to_string(),
            created: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
            started_unix_us: 0,
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            hello,
            signal_catalogue,
            parameters_at_start,
            test_channel: serde_json::Value::Null,
            layout_at_start: serde_json::Value::Null,
            notes: Vec::new(),
            commands: Vec::new(),
            summary: None,
        }
    }
}

/// A user note at a host time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Note {
    pub host_time_us: u64,
    pub text: String,
}

/// One command sent and what the device answered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandLogEntry {
    /// Host time the command was sent, µs since the session's start.
    pub host_time_us: u64,
    /// The command id on the wire: its ACK/NACK in `telemetry.bin` carries the same id, which
    /// places the answer among the telemetry frames (absent in sessions recorded before
    /// gimbal-bench logged it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cmd_id: Option<u32>,
    pub command: serde_json::Value,
    /// `{"ack": …}`, `{"nack": {"code": …, "reason": …}}` or `{"timeout": …}`.
    pub outcome: serde_json::Value,
    #[serde(default)]
    pub round_trip_us: Option<u64>,
}

/// Totals written at a clean close. The frame counts come from decoding the recorded bytes
/// (the same decoder as the live link), so they describe exactly what the session holds.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Summary {
    /// Telemetry frames recorded (CRC good).
    pub frames: u64,
    /// Frames missing by sequence-number gaps (all message types share the counter).
    pub lost: u64,
    pub crc_errors: u64,
    /// Host time from the session's start to the close, s.
    pub duration_s: f64,
    /// Bytes recorded.
    pub bytes: u64,
    /// All frames recorded (telemetry, ACK/NACK, events).
    #[serde(default)]
    pub messages: u64,
    /// Delimited blocks that were not frames (bad COBS, wrong length).
    #[serde(default)]
    pub framing_errors: u64,
    /// Telemetry frames whose layout the recording does not announce (0 when the recorder
    /// put the layout in, as it always does).
    #[serde(default)]
    pub unknown_layout: u64,
    /// Bytes before the first frame boundary (a recording that began mid-frame).
    #[serde(default)]
    pub leading_fragment: u64,
    /// Why recording stopped: "requested", "duration", "device lost".
    #[serde(default)]
    pub stop_reason: String,
}
