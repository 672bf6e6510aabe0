//! A recorded session's report: link health (from the manifest's summary and the reader's
//! recovery), the speed steps found in it with their metrics and plots (the console's step
//! capture, `store::StepCapture`, replayed over the recording), the FRF of every sweep
//! (`session::sweeps`), the parameters over time (the command log's `SetParam`s) and the
//! user's notes.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Result, bail};

use super::figures::{AxisSpec, Figure, Panel, Series, Style};
use super::markdown::{fixed, table};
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

/// The session's Markdown; figures named `{prefix}-…` as [`figures`] names them.
pub fn markdown(r: &SessionReport, prefix: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "## Session `{}`\n", r.name);
    let _ = writeln!(
        s,
        "Folder `{}`, created {}, device {}, {} s{}.\n",
        r.dir,
        r.created,
        r.device,
        fixed(r.duration_s, 1),
        if r.closed_cleanly {
            ""
        } else {
            " (not closed cleanly: recovered)"
        }
    );
    let _ = writeln!(s, "### Link health\n");
    let mut rows = Vec::new();
    if let Some(sm) = &r.summary {
        rows.push(vec![
            "telemetry frames (manifest)".into(),
            sm.frames.to_string(),
        ]);
        rows.push(vec![
            "frames lost (sequence gaps)".into(),
            sm.lost.to_string(),
        ]);
        rows.push(vec!["CRC errors".into(), sm.crc_errors.to_string()]);
        rows.push(vec!["framing errors".into(), sm.framing_errors.to_string()]);
        rows.push(vec!["messages".into(), sm.messages.to_string()]);
        rows.push(vec!["bytes".into(), sm.bytes.to_string()]);
        rows.push(vec!["stop reason".into(), sm.stop_reason.clone()]);
    } else {
        rows.push(vec![
            "summary".into(),
            "none (the recorder did not close the session)".into(),
        ]);
    }
    rows.push(vec![
        "telemetry frames decoded now".into(),
        r.decoded_frames.to_string(),
    ]);
    rows.push(vec![
        "damaged regions skipped".into(),
        r.recovery.damaged.len().to_string(),
    ]);
    rows.push(vec![
        "torn tail (bytes)".into(),
        r.recovery.truncated_tail.to_string(),
    ]);
    rows.push(vec!["recording".into(), r.integrity.headline()]);
    s.push_str(&table(&["", "value"], &rows));
    s.push('\n');
    if !r.integrity.remarks.is_empty() {
        let _ = writeln!(
            s,
            "What the recording lost or holds out of place (its steps and sweeps are measured on \
             what remains; a sweep's frequencies that a gap cuts are left out):\n"
        );
        for remark in &r.integrity.remarks {
            let _ = writeln!(s, "- {remark}");
        }
        s.push('\n');
    }
    let _ = writeln!(s, "### Speed steps\n");
    if r.steps.is_empty() {
        let _ = writeln!(
            s,
            "No speed step: no acknowledged `SetDemand` changed the level of an axis in speed mode.\n"
        );
    } else {
        let rows: Vec<Vec<String>> = r
            .steps
            .iter()
            .map(|st| {
                let rec = &st.record;
                let (os, rise, settle, fin) = match &rec.metrics {
                    Ok(m) => (
                        fixed(m.overshoot_pct, 1),
                        m.rise_time_s.map_or("n/a".into(), |x| fixed(x * 1e3, 1)),
                        m.settling_time_s
                            .map_or("not settled".into(), |x| fixed(x * 1e3, 1)),
                        m.steady_state_value
                            .map_or("n/a".into(), |x| fixed(x.to_degrees(), 3)),
                    ),
                    Err(e) => (e.clone(), String::new(), String::new(), String::new()),
                };
                let itse = rec
                    .indexes
                    .as_ref()
                    .map_or_else(|e| e.clone(), |i| super::markdown::exp(i.itse, 3));
                vec![
                    st.axis.name().into(),
                    fixed(rec.step_time_s, 3),
                    format!("{} °/s", fixed(rec.reference.to_degrees(), 3)),
                    os,
                    rise,
                    settle,
                    fin,
                    itse,
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "axis",
                "device time (s)",
                "to",
                "overshoot (%)",
                "rise (ms)",
                "settling (ms)",
                "final (°/s)",
                "ITSE",
            ],
            &rows,
        ));
        s.push('\n');
        s.push_str(&super::markdown::figure(
            &format!("{prefix}-steps"),
            "The speed steps, from 0.1 s before each (gyro rate; dashed: the demand)",
        ));
        s.push('\n');
    }
    let _ = writeln!(s, "### Sweeps\n");
    if r.sweeps.is_empty() {
        let _ = writeln!(s, "No sweep in this session.\n");
    } else {
        let rows: Vec<Vec<String>> = r
            .sweeps
            .iter()
            .map(|w| {
                vec![
                    w.axis.name().into(),
                    w.excitation.clone(),
                    w.sweep_loop.clone(),
                    format!("{} of {}", w.frf.len(), w.planned),
                    if w.complete { "completed" } else { "stopped" }.into(),
                    w.frf.first().map_or("n/a".into(), |p| {
                        format!("{} dB at {} Hz", fixed(p.mag_db, 2), p.f_hz)
                    }),
                    fixed(
                        w.frf
                            .iter()
                            .map(|p| p.coherence)
                            .fold(f64::INFINITY, f64::min),
                        4,
                    ),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "axis",
                "excitation",
                "loop",
                "frequencies",
                "end",
                "first point",
                "lowest coherence",
            ],
            &rows,
        ));
        s.push('\n');
        s.push_str(&super::markdown::figure(
            &format!("{prefix}-frf"),
            "FRF of the sweeps (torque command → gyro rate)",
        ));
        s.push('\n');
    }
    for remark in &r.sweep_remarks {
        let _ = writeln!(s, "- {remark}");
    }
    for w in &r.sweeps {
        for g in &w.gaps {
            let _ = writeln!(s, "- {} {}: {g}", w.axis, w.excitation);
        }
    }
    if !r.sweep_remarks.is_empty() || r.sweeps.iter().any(|w| !w.gaps.is_empty()) {
        s.push('\n');
    }
    let _ = writeln!(s, "### Parameters\n");
    if r.changes.is_empty() {
        let _ = writeln!(
            s,
            "No parameter was changed during the session ({} parameters at the start).\n",
            r.params_at_start.len()
        );
    } else {
        let rows: Vec<Vec<String>> = r
            .changes
            .iter()
            .map(|c| {
                let before = r
                    .params_at_start
                    .iter()
                    .find(|p| p.0 == c.name)
                    .map_or("n/a".into(), |p| format!("{}", p.1));
                vec![
                    fixed(c.host_s, 3),
                    format!("`{}`", c.name),
                    before,
                    format!("{}", c.value),
                    c.outcome.clone(),
                ]
            })
            .collect();
        s.push_str(&table(
            &[
                "host time (s)",
                "parameter",
                "at the start",
                "set to",
                "answer",
            ],
            &rows,
        ));
        s.push('\n');
        s.push_str(&super::markdown::figure(
            &format!("{prefix}-params"),
            "The parameters changed, over the session (host time)",
        ));
        s.push('\n');
    }
    let _ = writeln!(s, "### Notes\n");
    if r.notes.is_empty() {
        let _ = writeln!(s, "No notes.\n");
    } else {
        for (t, text) in &r.notes {
            let _ = writeln!(s, "- {} s: {}", fixed(*t, 3), text.replace('\n', " "));
        }
        s.push('\n');
    }
    s
}

/// The session's figures (those its Markdown names).
pub fn figures(r: &SessionReport, prefix: &str) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    if !r.steps.is_empty() {
        let mut series = Vec::new();
        for (k, st) in r.steps.iter().enumerate() {
            let rec = &st.record;
            series.push(Series::new(
                &format!("{} at {} s", st.axis, fixed(rec.step_time_s, 2)),
                rec.t
                    .iter()
                    .zip(&rec.response)
                    .map(|(&t, &y)| (t, y.to_degrees()))
                    .collect(),
                Style::Line,
                k,
            ));
            series.push(Series::new(
                "",
                rec.t
                    .iter()
                    .zip(&rec.demand)
                    .map(|(&t, &y)| (t, y.to_degrees()))
                    .collect(),
                Style::Dashed,
                k,
            ));
        }
        out.push((
            format!("{prefix}-steps"),
            Figure::single(
                &format!("Speed steps of {}", r.name),
                AxisSpec::linear("time from the step (s)"),
                AxisSpec::linear("rate (°/s)"),
                series,
            ),
        ));
    }
    let with_points: Vec<&SweepFrf> = r.sweeps.iter().filter(|w| !w.frf.is_empty()).collect();
    if !with_points.is_empty() {
        let mut mag = Vec::new();
        let mut ph = Vec::new();
        for (k, w) in with_points.iter().enumerate() {
            let name = format!("{} {} ({})", w.axis, w.excitation, w.sweep_loop);
            mag.push(Series::new(
                &name,
                w.frf.iter().map(|p| (p.f_hz, p.mag_db)).collect(),
                Style::Points,
                k,
            ));
            ph.push(Series::new(
                "",
                w.frf.iter().map(|p| (p.f_hz, p.phase_deg)).collect(),
                Style::Points,
                k,
            ));
        }
        out.push((
            format!("{prefix}-frf"),
            Figure {
                title: format!("Sweeps of {}", r.name),
                x: AxisSpec::log("frequency (Hz)"),
                panels: vec![
                    Panel {
                        y: AxisSpec::linear("magnitude (dB rad/s per Nm)"),
                        series: mag,
                        markers: Vec::new(),
                    },
                    Panel {
                        y: AxisSpec::linear("phase (°)"),
                        series: ph,
                        markers: Vec::new(),
                    },
                ],
                width: 900,
                height: 720,
            },
        ));
    }
    if !r.changes.is_empty() {
        let mut names: Vec<&str> = Vec::new();
        for c in &r.changes {
            if !names.contains(&c.name.as_str()) {
                names.push(&c.name);
            }
        }
        let panels = names
            .iter()
            .map(|&n| {
                // A staircase from the start value through every acknowledged change.
                let mut pts = Vec::new();
                let mut v = r.params_at_start.iter().find(|p| p.0 == n).map(|p| p.1);
                if let Some(v0) = v {
                    pts.push((0.0, v0));
                }
                for c in r
                    .changes
                    .iter()
                    .filter(|c| c.name == n && c.outcome == "ack")
                {
                    if let Some(prev) = v {
                        pts.push((c.host_s, prev));
                    }
                    pts.push((c.host_s, c.value));
                    v = Some(c.value);
                }
                if let Some(last) = v {
                    pts.push((r.duration_s, last));
                }
                Panel {
                    y: AxisSpec::linear(n),
                    series: vec![Series::new("", pts, Style::Line, 0)],
                    markers: Vec::new(),
                }
            })
            .collect::<Vec<_>>();
        let height = (260 * panels.len() as u32).clamp(360, 1400);
        out.push((
            format!("{prefix}-params"),
            Figure {
                title: format!("Parameters of {}", r.name),
                x: AxisSpec::linear("host time (s)"),
                panels,
                width: 900,
                height,
            },
        ));
    }
    out
}
