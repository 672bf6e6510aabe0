//! `session.json`: what a session is (who, when, which device and configuration) and, after a
//! clean close, what happened in it.
//!
//! Device-specific parts (hello, signal catalogue, parameters, commands) are stored as JSON
//! values so that sessions stay readable when the protocol gains fields.

use serde::{Deserialize, Serialize};

/// Version of the session folder layout.
pub const SESSION_FORMAT: u32 = 1;

/// The manifest of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    pub format: u32,
    pub name: String,
    /// Creation time, RFC 3339 UTC.
    pub created: String,
    pub tool_version: String,
    /// The device's hello as received.
    pub hello: serde_json::Value,
    /// The signal catalogue in force (ids, names, units, scales).
    pub signal_catalogue: serde_json::Value,
    /// All device parameters at the start of the session.
    pub parameters_at_start: serde_json::Value,
    /// Test-channel configuration at the start.
    #[serde(default)]
    pub test_channel: serde_json::Value,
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
            tool_version: env!("CARGO_PKG_VERSION").to_string(),
            hello,
            signal_catalogue,
            parameters_at_start,
            test_channel: serde_json::Value::Null,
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
    pub command: serde_json::Value,
    /// `{"ack": …}`, `{"nack": {"code": …, "reason": …}}` or `{"timeout": …}`.
    pub outcome: serde_json::Value,
    #[serde(default)]
    pub round_trip_us: Option<u64>,
}

/// Totals written at a clean close.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub frames: u64,
    pub lost: u64,
    pub crc_errors: u64,
    pub duration_s: f64,
    pub bytes: u64,
}
