//! A recorded session's report as a document: its Markdown section (link health, speed steps,
//! sweeps, parameters, notes) and the figures it names, from a [`SessionReport`].

use std::fmt::Write as _;

use super::figures::{AxisSpec, Figure, Panel, Series, Style};
use super::markdown::{exp, figure, fixed, table};
use super::session::{SessionReport, SweepFrf};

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
    s.push_str(&link_health_section(r));
    s.push_str(&steps_section(r, prefix));
    s.push_str(&sweeps_section(r, prefix));
    s.push_str(&parameters_section(r, prefix));
    s.push_str(&notes_section(r));
    s
}

/// A table and, below it, the figure that plots its rows.
fn table_and_figure(header: &[&str], rows: &[Vec<String>], name: &str, caption: &str) -> String {
    let mut s = table(header, rows);
    s.push('\n');
    s.push_str(&figure(name, caption));
    s.push('\n');
    s
}

/// The manifest's summary and what the reader recovered, then every integrity finding.
fn link_health_section(r: &SessionReport) -> String {
    let mut s = String::new();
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
    s
}

/// The steps found, their metrics and plot.
fn steps_section(r: &SessionReport, prefix: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "### Speed steps\n");
    if r.steps.is_empty() {
        let _ = writeln!(
            s,
            "No speed step: no acknowledged `SetDemand` changed the level of an axis in speed mode.\n"
        );
        return s;
    }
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
                .map_or_else(|e| e.clone(), |i| exp(i.itse, 3));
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
    s.push_str(&table_and_figure(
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
        &format!("{prefix}-steps"),
        "The speed steps, from 0.1 s before each (gyro rate; dashed: the demand)",
    ));
    s
}

/// The sweeps with their FRF's extent, and what was left out of them.
fn sweeps_section(r: &SessionReport, prefix: &str) -> String {
    let mut s = String::new();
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
        s.push_str(&table_and_figure(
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
            &format!("{prefix}-frf"),
            "FRF of the sweeps (torque command → gyro rate)",
        ));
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
    s
}

/// The parameters changed (from the command log), with their start values and answers.
fn parameters_section(r: &SessionReport, prefix: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "### Parameters\n");
    if r.changes.is_empty() {
        let _ = writeln!(
            s,
            "No parameter was changed during the session ({} parameters at the start).\n",
            r.params_at_start.len()
        );
        return s;
    }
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
    s.push_str(&table_and_figure(
        &[
            "host time (s)",
            "parameter",
            "at the start",
            "set to",
            "answer",
        ],
        &rows,
        &format!("{prefix}-params"),
        "The parameters changed, over the session (host time)",
    ));
    s
}

/// The user's notes with their host times.
fn notes_section(r: &SessionReport) -> String {
    let mut s = String::new();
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

/// The session's figures (those its Markdown names): the steps, the sweeps' FRF and the
/// parameters, each only if the session has any.
pub fn figures(r: &SessionReport, prefix: &str) -> Vec<(String, Figure)> {
    let mut out = Vec::new();
    if !r.steps.is_empty() {
        out.push((format!("{prefix}-steps"), steps_figure(r)));
    }
    let with_points: Vec<&SweepFrf> = r.sweeps.iter().filter(|w| !w.frf.is_empty()).collect();
    if !with_points.is_empty() {
        out.push((format!("{prefix}-frf"), frf_figure(r, &with_points)));
    }
    if !r.changes.is_empty() {
        out.push((format!("{prefix}-params"), parameters_figure(r)));
    }
    out
}

/// Every step's gyro rate and its demand (dashed) from 0.1 s before it, in one panel.
fn steps_figure(r: &SessionReport) -> Figure {
    let mut series = Vec::new();
    for (k, st) in r.steps.iter().enumerate() {
        let rec = &st.record;
        let in_deg = |y: &[f64]| -> Vec<(f64, f64)> {
            rec.t
                .iter()
                .zip(y)
                .map(|(&t, &y)| (t, y.to_degrees()))
                .collect()
        };
        series.push(Series::new(
            &format!("{} at {} s", st.axis, fixed(rec.step_time_s, 2)),
            in_deg(&rec.response),
            Style::Line,
            k,
        ));
        series.push(Series::new("", in_deg(&rec.demand), Style::Dashed, k));
    }
    Figure::single(
        &format!("Speed steps of {}", r.name),
        AxisSpec::linear("time from the step (s)"),
        AxisSpec::linear("rate (°/s)"),
        series,
    )
}

/// The Bode plot of the sweeps' FRF points.
fn frf_figure(r: &SessionReport, sweeps: &[&SweepFrf]) -> Figure {
    let mut mag = Vec::new();
    let mut ph = Vec::new();
    for (k, w) in sweeps.iter().enumerate() {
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
    Figure::bode(
        &format!("Sweeps of {}", r.name),
        AxisSpec::log("frequency (Hz)"),
        "magnitude (dB rad/s per Nm)",
        mag,
        ph,
    )
}

/// One panel per parameter changed (in the order first changed), its value over host time.
fn parameters_figure(r: &SessionReport) -> Figure {
    let mut names: Vec<&str> = Vec::new();
    for c in &r.changes {
        if !names.contains(&c.name.as_str()) {
            names.push(&c.name);
        }
    }
    let panels: Vec<Panel> = names
        .iter()
        .map(|&n| {
            let series = vec![Series::new("", staircase(r, n), Style::Line, 0)];
            Panel::new(AxisSpec::linear(n), series)
        })
        .collect();
    let height = (260 * panels.len() as u32).clamp(360, 1400);
    Figure {
        height,
        ..Figure::stacked(
            &format!("Parameters of {}", r.name),
            AxisSpec::linear("host time (s)"),
            panels,
        )
    }
}

/// A parameter's value as a staircase from its start value through every acknowledged
/// change to the session's end.
fn staircase(r: &SessionReport, name: &str) -> Vec<(f64, f64)> {
    let mut pts = Vec::new();
    let mut v = r.params_at_start.iter().find(|p| p.0 == name).map(|p| p.1);
    if let Some(v0) = v {
        pts.push((0.0, v0));
    }
    for c in r
        .changes
        .iter()
        .filter(|c| c.name == name && c.outcome == "ack")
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
    pts
}
