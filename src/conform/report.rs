//! The conformance report as a person reads it (a table on stdout) and as a machine reads it
//! (`--json`: the [`Report`] serialized).

use std::fmt::Write as _;

use super::{Outcome, Report};

/// The table: one row a check (id, result, requirement, evidence), then the totals.
pub fn table(r: &Report) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "conformance of {} to docs/protocol.md", r.port);
    if let Some(d) = &r.device {
        let _ = writeln!(
            out,
            "device: {} \"{}\", protocol version {}, capabilities 0x{:08x}",
            d.kind, d.firmware, d.protocol_version, d.capabilities
        );
    }
    if !r.motion {
        let _ = writeln!(out, "motion checks left out (--no-motion)");
    }
    let _ = writeln!(out);
    for c in &r.checks {
        let word = match &c.outcome {
            Outcome::Pass => "pass",
            Outcome::Fail => "FAIL",
            Outcome::Skip(_) => "skip",
        };
        let _ = writeln!(out, "{:<5} {word}  {}", c.id, c.title);
        let detail = match &c.outcome {
            Outcome::Skip(why) => why.as_str(),
            _ => c.evidence.as_str(),
        };
        if !detail.is_empty() {
            let _ = writeln!(out, "            {detail}");
        }
    }
    let (p, f, s) = r.counts();
    let _ = writeln!(
        out,
        "\n{p} passed, {f} failed, {s} skipped: {}",
        if r.conforms() {
            "the device conforms"
        } else {
            "the device does NOT conform"
        }
    );
    out
}

/// The report as JSON.
pub fn json(r: &Report) -> String {
    serde_json::to_string_pretty(r).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}
