//! A recorded session's report, gathered: link health (from the manifest's summary and the
//! reader's recovery), the speed steps found in it with their metrics (the console's step
//! capture, `store::StepCapture`, replayed over the recording), the FRF of every sweep
//! (`session::sweeps`), the parameters over time (the command log's `SetParam`s) and the
//! user's notes. [`super::session_doc`] writes it as Markdown and figures.

use std::path::Path;

use anyhow::{Result, bail};

use crate::link::{AxisSignal, SignalId};
use crate::plant::Axis;
use crate::session::describe::{hello_from_json, params_from_json};
use crate::session::sweeps::{find_sweeps, loop_name};
use crate::session::{MANIFEST_FILE, SessionReader};
use crate::store::{CaptureState, StepCapture, StepCaptureSpec, StepRecord, TelemetryStore};

/// Seconds of a step kept before and after it (the console's defaults).
const STEP_PRE_S: f64 = 0.1;
const STEP_DURATION_S: f64 = 1.0;
const STEP_TIMEOUT_S: f64 = 2.0;

/// Opens `dir` as a session, refusing what this version cannot read, each as one line.
pub fn open(dir: &Path) -> Result<SessionReader> {
    if !dir.is_dir() {
        bail!("invalid --session {}: not a directory", dir.display());
    }
    if !dir.join(MANIFEST_FILE).is_file() {
        bail!(
            "invalid --session {}: not a session folder (no {MANIFEST_FILE})",
            dir.display()
        );
    }
    // The manifest's versions first: a newer session must be refused by its version, not by
    // whatever field this version fails to parse.
    let text = crate::input::read_capped(&dir.join(MANIFEST_FILE), &crate::input::SESSION_JSON)
        .map_err(|e| {
            anyhow::anyhow!("invalid --session {}: {MANIFEST_FILE}: {e}", dir.display())
        })?;
    let v: serde_json::Value = serde_json::from_slice(&text).map_err(|e| {
        anyhow::anyhow!(
            "invalid --session {}: {MANIFEST_FILE} is not JSON: {e}",
            dir.display()
        )
    })?;
    if let Err(why) = crate::session::check_readable(&v) {
        bail!("invalid --session {}: {why}", dir.display());
    }
    SessionReader::open(dir)
        .map_err(|e| anyhow::anyhow!("invalid --session {}: {}", dir.display(), one_line(&e)))
}

fn one_line(e: &anyhow::Error) -> String {
    format!("{e:#}").replace('\n', " ")
}

/// A step found in a session.
#[derive(Debug, Clone)]
pub struct FoundStep {
    pub axis: Axis,
    pub record: StepRecord,
}

/// A sweep of the session with its FRF.
#[derive(Debug, Clone)]
pub struct SweepFrf {
    pub axis: Axis,
    pub excitation: String,
    pub sweep_loop: String,
    pub complete: bool,
    /// Samples missing inside its record, in words (their frequencies are left out).
    pub gaps: Vec<String>,
    pub frf: Vec<crate::analysis::FrfPoint>,
    pub planned: usize,
}

/// A parameter change of the command log.
#[derive(Debug, Clone)]
pub struct ParamChange {
    pub host_s: f64,
    pub name: String,
    pub value: f64,
    /// "ack", "nack: …", "timeout".
    pub outcome: String,
}

/// Everything a session's report shows.
#[derive(Debug, Clone)]
pub struct SessionReport {
    pub dir: String,
    pub name: String,
    pub created: String,
    pub device: String,
    pub duration_s: f64,
    pub closed_cleanly: bool,
    /// (frames, lost, CRC errors, framing errors) from the manifest's summary, if closed.
    pub summary: Option<crate::session::manifest::Summary>,
    /// Frames decoded from the recording now.
    pub decoded_frames: usize,
    pub recovery: crate::session::reader::Recovery,
    /// What the recording lost, as every reader reports it.
    pub integrity: crate::session::Integrity,
    pub steps: Vec<FoundStep>,
    pub sweeps: Vec<SweepFrf>,
    pub sweep_remarks: Vec<String>,
    pub params_at_start: Vec<(String, f64)>,
    pub changes: Vec<ParamChange>,
    pub notes: Vec<(f64, String)>,
}

fn outcome(v: &serde_json::Value) -> String {
    if v.get("ack").is_some() {
        "ack".into()
    } else if let Some(n) = v.get("nack") {
        let reason = n.get("reason").and_then(|r| r.as_str()).unwrap_or("");
        format!("nack: {reason}")
    } else if v.get("timeout").is_some() {
        "timeout".into()
    } else {
        "error".into()
    }
}

/// Reads a session and gathers its report.
pub fn analyse(reader: &SessionReader) -> Result<SessionReport> {
    let m = &reader.manifest;
    let device = hello_from_json(&m.hello).map_or_else(
        || "unknown device".to_string(),
        |h| {
            format!(
                "{:?} {} (protocol {})",
                h.kind,
                h.firmware.as_str(),
                h.protocol_version
            )
        },
    );
    // A chunk is stamped with the host time of its first byte and gathers what arrives over
    // the next ~100 ms, so only its first frame is known to have arrived by its stamp: the
    // device time of that frame is where the host's view of device time stood at the latest
    // (a capture armed early only searches longer; one armed late would miss its step).
    let mut host_to_device: Vec<(u64, f64)> = Vec::new();
    let mut samples = Vec::new();
    let decoded = reader.decode_items(|host, item| {
        if let crate::session::StreamItem::Telemetry(s) = item {
            if host_to_device.last().is_none_or(|&(h, _)| h != host) {
                host_to_device.push((host, s.time_us as f64 / 1e6));
            }
            samples.push(*s);
        }
    });
    let device_at = |host_us: u64| -> Option<f64> {
        let i = host_to_device.partition_point(|x| x.0 <= host_us);
        i.checked_sub(1).map(|i| host_to_device[i].1)
    };
    let steps = find_steps(reader, &samples, &device_at);
    let (sweeps, sweep_remarks) = match find_sweeps(reader, None) {
        Ok(found) => {
            let mut out = Vec::new();
            for s in found.sweeps {
                let planned = s.schedule().map(|x| x.points()).unwrap_or(0);
                let frf = s.frf().unwrap_or_default();
                out.push(SweepFrf {
                    axis: s.axis,
                    excitation: s.excitation.name().to_string(),
                    sweep_loop: loop_name(s.sweep_loop).to_string(),
                    complete: s.is_complete(),
                    gaps: s.gaps.iter().map(|g| g.describe()).collect(),
                    frf,
                    planned,
                });
            }
            (out, found.remarks)
        }
        // With no settle override the only failure is "no sweep at all": not an error of the
        // report, whose section says so.
        Err(_) => (Vec::new(), Vec::new()),
    };
    let params_at_start = params_from_json(&m.parameters_at_start)
        .into_iter()
        .map(|(id, v)| (id.to_string(), v))
        .collect();
    let changes = reader
        .commands
        .iter()
        .filter(|c| c.command.get("type").and_then(|t| t.as_str()) == Some("SetParam"))
        .filter_map(|c| {
            Some(ParamChange {
                host_s: c.host_time_us as f64 / 1e6,
                name: c.command.get("param")?.as_str()?.to_string(),
                value: c.command.get("value")?.as_f64()?,
                outcome: outcome(&c.outcome),
            })
        })
        .collect();
    Ok(SessionReport {
        dir: reader.dir.display().to_string(),
        name: m.name.clone(),
        created: m.created.clone(),
        device,
        duration_s: m
            .summary
            .as_ref()
            .map_or(reader.duration_us() as f64 / 1e6, |s| s.duration_s),
        closed_cleanly: reader.recovery.closed_cleanly,
        summary: m.summary.clone(),
        decoded_frames: samples.len(),
        recovery: reader.recovery.clone(),
        integrity: decoded.integrity,
        steps,
        sweeps,
        sweep_remarks,
        params_at_start,
        changes,
        notes: m
            .notes
            .iter()
            .map(|n| (n.host_time_us as f64 / 1e6, n.text.clone()))
            .collect(),
    })
}

/// The speed steps of a session as the console captures them: a `SetDemand` in speed mode
/// that changes the level arms a [`StepCapture`] at the device time the host had seen; the
/// telemetry is then fed through a store as it arrived.
fn find_steps(
    reader: &SessionReader,
    samples: &[crate::link::TelemetrySample],
    device_at: &dyn Fn(u64) -> Option<f64>,
) -> Vec<FoundStep> {
    struct Arm {
        axis: Axis,
        at_s: f64,
        reference: f64,
        before: f64,
    }
    let mut arms = Vec::new();
    let mut mode = [false; 2];
    let mut level = [0.0f64; 2];
    for c in &reader.commands {
        if c.outcome.get("ack").is_none() {
            continue;
        }
        let axis = match c.command.get("axis").and_then(|a| a.as_str()) {
            Some(a) => match a.parse::<Axis>() {
                Ok(a) => a,
                Err(_) => continue,
            },
            None => continue,
        };
        let i = axis as usize;
        match c.command.get("type").and_then(|t| t.as_str()) {
            Some("SetMode") => {
                mode[i] = c.command.get("mode").and_then(|m| m.as_str()) == Some("Speed");
                level[i] = 0.0;
            }
            Some("SetDemand") => {
                let Some(v) = c.command.get("value").and_then(|v| v.as_f64()) else {
                    continue;
                };
                if mode[i]
                    && (v - level[i]).abs() > 1e-9
                    && let Some(at_s) = device_at(c.host_time_us)
                {
                    arms.push(Arm {
                        axis,
                        at_s,
                        reference: v,
                        before: level[i],
                    });
                }
                level[i] = v;
            }
            _ => {}
        }
    }
    if arms.is_empty() || samples.is_empty() {
        return Vec::new();
    }
    let mut store = TelemetryStore::new(samples.len() + 16);
    let keys: Vec<(SignalId, u8)> = Axis::ALL
        .iter()
        .flat_map(|&a| {
            [AxisSignal::SpeedDemand, AxisSignal::GyroRate].map(|s| SignalId::axis(a, s))
        })
        .map(|id| (id, id.0))
        .collect();
    let mut active: Vec<(Axis, StepCapture)> = Vec::new();
    let mut next = 0;
    let mut found = Vec::new();
    for s in samples {
        let t = s.time_us as f64 / 1e6;
        // Arm every capture whose command the host sent before this frame arrived.
        while next < arms.len() && arms[next].at_s < t {
            let a = &arms[next];
            let spec = StepCaptureSpec {
                label: format!(
                    "{} speed step {} to {} rad/s",
                    a.axis, a.before, a.reference
                ),
                demand: SignalId::axis(a.axis, AxisSignal::SpeedDemand).0,
                response: SignalId::axis(a.axis, AxisSignal::GyroRate).0,
                reference: a.reference,
                commanded_at_s: a.at_s,
                pre_s: STEP_PRE_S,
                duration_s: STEP_DURATION_S,
                timeout_s: STEP_TIMEOUT_S,
            };
            active.push((a.axis, StepCapture::arm(spec, &store)));
            next += 1;
        }
        let values = keys.iter().filter_map(|&(id, k)| s.get(id).map(|v| (k, v)));
        if store.push_frame(t, values).is_err() {
            continue;
        }
        active.retain_mut(|(axis, cap)| match cap.poll(&store) {
            CaptureState::Done(r) => {
                found.push(FoundStep {
                    axis: *axis,
                    record: (**r).clone(),
                });
                false
            }
            CaptureState::Failed(_) => false,
            _ => true,
        });
    }
    found
}
