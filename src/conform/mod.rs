//! The conformance suite (`gimbal-bench conform`): every requirement of docs/protocol.md as a
//! numbered check run against any device over any transport — the simulator, the device kit's
//! reference firmware, a servo unit on a serial port — each with pass, fail or skip and the
//! evidence it saw. The host is the judge: a device conforms when every check that applies to
//! it (by its capabilities) passes.
//!
//! The suite starts with a line check that says in a person's words what is wrong when
//! nothing works (nothing received, bytes but no frames, frames with CRC errors), then runs the
//! frame-level checks on the raw line ([`raw`], [`line`]) and the rest through the host's own
//! [`Client`](crate::link::Client) ([`device`]). Motion checks move an axis by at most
//! [`MOTION_TORQUE_NM`] of torque or [`MOTION_SPEED_RAD_S`] of speed for under a second each,
//! and are left out with [`Options::motion`] false.

pub mod device;
pub mod line;
pub mod raw;
pub mod report;

use serde::Serialize;

use crate::link::{Hello, Transport};

/// Largest torque a motion check applies (Nm): an excitation's peak.
pub const MOTION_TORQUE_NM: f64 = 0.05;
/// Largest speed demand a motion check sends (rad/s).
pub const MOTION_SPEED_RAD_S: f64 = 0.05;

/// How the suite runs.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Run the checks that move an axis (speed demand, sweep, multisine, watchdog under speed).
    pub motion: bool,
    /// Line rate (for the budget checks).
    pub baud: u32,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            motion: true,
            baud: crate::link::DEFAULT_BAUD,
        }
    }
}

/// A check's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "lowercase", tag = "outcome", content = "reason")]
pub enum Outcome {
    Pass,
    Fail,
    /// Not applicable to this device or not run, with the reason.
    Skip(String),
}

/// One numbered requirement and what was seen.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// "6.2": section of the suite, then the check.
    pub id: String,
    /// What is required, in a line.
    pub title: String,
    /// Where docs/protocol.md says so.
    pub spec: &'static str,
    #[serde(flatten)]
    pub outcome: Outcome,
    /// What was seen: figures, the device's words, what was expected.
    pub evidence: String,
}

/// The whole run.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The transport checked.
    pub port: String,
    /// The device's identity, once its Hello was read.
    pub device: Option<DeviceId>,
    pub checks: Vec<Check>,
    /// Whether the motion checks were run.
    pub motion: bool,
}

/// The identity a device gave.
#[derive(Debug, Clone, Serialize)]
pub struct DeviceId {
    pub firmware: String,
    pub kind: String,
    pub protocol_version: u8,
    pub capabilities: u32,
}

impl From<&Hello> for DeviceId {
    fn from(h: &Hello) -> Self {
        Self {
            firmware: h.firmware.as_str().to_string(),
            kind: format!("{:?}", h.kind).to_lowercase(),
            protocol_version: h.protocol_version,
            capabilities: h.capabilities.0,
        }
    }
}

impl Report {
    /// Counts of (passed, failed, skipped).
    pub fn counts(&self) -> (usize, usize, usize) {
        let mut c = (0, 0, 0);
        for k in &self.checks {
            match k.outcome {
                Outcome::Pass => c.0 += 1,
                Outcome::Fail => c.1 += 1,
                Outcome::Skip(_) => c.2 += 1,
            }
        }
        c
    }

    /// True when no check failed and at least one passed.
    pub fn conforms(&self) -> bool {
        let (p, f, _) = self.counts();
        f == 0 && p > 0
    }

    /// The check with this id.
    pub fn check(&self, id: &str) -> Option<&Check> {
        self.checks.iter().find(|c| c.id == id)
    }

    /// The ids of the failed checks.
    pub fn failed(&self) -> Vec<&str> {
        self.checks
            .iter()
            .filter(|c| c.outcome == Outcome::Fail)
            .map(|c| c.id.as_str())
            .collect()
    }
}

/// Collects checks as they run.
#[derive(Debug, Default)]
pub struct Recorder {
    pub checks: Vec<Check>,
}

impl Recorder {
    /// Records a check that passed when `ok`.
    pub fn check(
        &mut self,
        id: &str,
        title: &str,
        spec: &'static str,
        ok: bool,
        evidence: impl Into<String>,
    ) -> bool {
        self.checks.push(Check {
            id: id.into(),
            title: title.into(),
            spec,
            outcome: if ok { Outcome::Pass } else { Outcome::Fail },
            evidence: evidence.into(),
        });
        ok
    }

    /// Records a check not run, with the reason.
    pub fn skip(&mut self, id: &str, title: &str, spec: &'static str, why: impl Into<String>) {
        self.checks.push(Check {
            id: id.into(),
            title: title.into(),
            spec,
            outcome: Outcome::Skip(why.into()),
            evidence: String::new(),
        });
    }
}

/// "6.12" → (6, 12), for ordering.
fn check_number(id: &str) -> (u32, u32) {
    let mut it = id.split('.').map(|p| p.parse().unwrap_or(u32::MAX));
    (it.next().unwrap_or(0), it.next().unwrap_or(0))
}

/// Runs the whole suite on `transport` (a freshly opened line to the device).
pub fn run(transport: Transport, opts: &Options) -> Report {
    let port = transport.description.clone();
    let mut rec = Recorder::default();
    let mut raw = raw::RawLink::new(transport);
    let line_ok = line::run(&mut raw, &mut rec);
    let mut device = None;
    if line_ok {
        device = device::run(raw.into_transport(), opts, &mut rec);
    } else {
        device::skip_all(
            &mut rec,
            "the line check failed: nothing else can be checked",
        );
    }
    // In the order of their numbers (the raw line's totals, 2.1 and 2.2, are taken last).
    let mut checks = rec.checks;
    checks.sort_by_key(|c| check_number(&c.id));
    Report {
        port,
        device,
        checks,
        motion: opts.motion,
    }
}
