//! The frequency sweeps of a recorded session, read back for identification: which sweeps were
//! run — the `StartSweep` (stepped sine) and `StartMultisine` (periodic multisine) commands of
//! the command log, with the plan, axis and loop they carried — where each one's sample 0 lies
//! in the recorded telemetry, and the torque command and gyro rate of the swept axis over the
//! excitation, ready for [`estimate_frf`] or [`estimate_multisine_frf`]. Both kinds are one
//! [`RecordedSweep`], its [`SweepExcitation`] saying which; [`RecordedSweep::frf`] picks the
//! estimator (a multisine's coherence is the estimate's, see
//! [`crate::analysis::multisine_frf`]).
//!
//! # Finding sample 0
//! The device applies a command between two ticks of its 1 kHz loop and answers at once, so in
//! the recorded byte stream the start command's ACK lies between the last telemetry frame
//! before the excitation and the first frame of it. The command log keeps each command's wire
//! id (`cmd_id`), and the ACK in `telemetry.bin` carries the same id: sample 0 of the schedule
//! is the first telemetry frame after that ACK whose status shows SWEEP_ACTIVE on the axis (a
//! multisine sets the same bit) — the one definition of sample 0, [`SampleZero`], which the
//! console and `gimbal-bench sweep` apply live. (The simulator draws sample 0 in the first tick after the
//! command, so that is the very next frame; a device that starts a tick or a few later is
//! followed, up to [`START_SEARCH_FRAMES`] frames.) Sample k is then the frame at device time
//! `time_us(sample 0) + k ms`. Where the recording carries the `sweep_frequency` signal, every
//! sample's frequency is checked against the schedule (`frequency_mismatches`): the stepped
//! sine's current frequency, or during a multisine its fundamental 1/period, which the device
//! reports for every sample of it.
//!
//! Sessions recorded before the command log held the wire id fall back on host time: the
//! first rising edge of SWEEP_ACTIVE on the axis in the chunks recorded from 25 ms before the
//! command was sent (a chunk spans at most 20 ms).
//!
//! # The end of a sweep
//! The simulator takes the excitation off the axis in the tick of its last sample, so that
//! frame already shows SWEEP_ACTIVE cleared; any earlier frame without it means it was stopped
//! (AbortSweep, e-stop, the host watchdog): [`SweepEnd::Aborted`] with the samples before it.
//! A recording that ends first gives [`SweepEnd::RecordingEnded`]; missing frames are filled
//! by linear interpolation when at most [`MAX_FILLED_GAP`] in a row are missing (counted in
//! `filled_samples`), and a longer gap, a test channel without the two signals or at a divider
//! other than 1 end the usable record ([`SweepEnd::TelemetryGap`]). Either way the FRF has the
//! frequencies whose analysis window the record covers: for a stepped sine each frequency's
//! own, for a multisine all lines or none (it needs the transient periods and two analysed
//! ones; the analysed periods the record covers are used).
//!
//! # Settling allowance
//! The wire's `StartSweep` has no settling allowance (it only matters to the estimator).
//! `gimbal-bench sweep` writes its plan, settle cycles included, as a session note
//! ([`plan_note`]); without one the default is [`DEFAULT_SETTLE_CYCLES`], at most cycles − 1
//! (as the console's sweep panel does), unless the caller gives one. A `StartMultisine`
//! carries its transient periods (the multisine's settling) and analysed periods itself, so
//! it needs no note ([`SettleSource::Command`]) and a caller's settle does not apply to it.

use std::collections::HashMap;

use anyhow::{Result, bail};
use serde::Serialize;

use crate::analysis::frf::{FrfPoint, estimate_frf_over_gaps};
use crate::analysis::multisine::MultisinePlan;
use crate::analysis::multisine_frf::estimate_multisine_frf;
use crate::analysis::sweep::{DEFAULT_SETTLE_CYCLES, SweepPlan};
use crate::link::{Axis, AxisSignal, GlobalSignal, SignalId, StatusFlags, SweepLoop};
use crate::session::integrity::Integrity;
use crate::session::manifest::CommandLogEntry;
use crate::session::reader::SessionReader;
use crate::session::stream::StreamItem;

/// Start of the session note in which `gimbal-bench sweep` stores its plan.
pub const PLAN_NOTE_PREFIX: &str = "sweep plan ";

/// Longest run of missing telemetry frames filled by linear interpolation.
pub const MAX_FILLED_GAP: u64 = 2;

/// Frames after the `StartSweep` ACK within which the sweep must show up in the status.
pub const START_SEARCH_FRAMES: usize = 100;

/// Longest a session chunk collects bytes, plus a margin (the host-time fallback).
const CHUNK_SPAN_US: u64 = 25_000;

/// The loop a sweep runs in, as the CLI and JSON name it.
pub fn loop_name(l: SweepLoop) -> &'static str {
    match l {
        SweepLoop::OpenTorque => "torque",
        SweepLoop::ClosedSpeed => "speed",
    }
}

/// The note `gimbal-bench sweep` adds to its session: the plan as the host meant it, with the
/// settling allowance the wire command does not carry.
pub fn plan_note(axis: Axis, plan: &SweepPlan, sweep_loop: SweepLoop) -> String {
    let v = serde_json::json!({"axis": axis.name(), "loop": loop_name(sweep_loop), "plan": plan});
    format!("{PLAN_NOTE_PREFIX}{v}")
}

/// How a recorded sweep ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SweepEnd {
    /// Every sample of the schedule is in the recording.
    Completed,
    /// The device stopped the sweep early (AbortSweep, e-stop, watchdog).
    Aborted,
    /// The recording ends before the sweep does.
    RecordingEnded,
    /// Telemetry missing (a longer gap, or a channel without the signals at 1 kHz).
    TelemetryGap,
    /// The device acknowledged the start, but no telemetry frame shows the sweep running.
    NotSeen,
}

impl SweepEnd {
    /// In words, for messages.
    pub fn describe(self) -> &'static str {
        match self {
            SweepEnd::Completed => "completed",
            SweepEnd::Aborted => "aborted",
            SweepEnd::RecordingEnded => "cut off by the end of the recording",
            SweepEnd::TelemetryGap => "cut off by missing telemetry",
            SweepEnd::NotSeen => "never seen running",
        }
    }
}

/// Where a sweep's settling allowance comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SettleSource {
    /// The plan note of `gimbal-bench sweep`.
    Note,
    /// Given by the caller.
    Given,
    /// [`DEFAULT_SETTLE_CYCLES`], at most cycles − 1.
    Default,
    /// The command itself: a multisine's transient periods travel in `StartMultisine`.
    Command,
}

use crate::excitation::SampleZero;
pub use crate::excitation::{RecordedSchedule, SweepExcitation};

/// One sweep of a session, with the record of its swept axis.
#[derive(Debug, Clone)]
pub struct RecordedSweep {
    pub axis: Axis,
    /// The plan of the start command; a stepped one with the settling allowance of
    /// `settle_from`.
    pub excitation: SweepExcitation,
    pub sweep_loop: SweepLoop,
    pub settle_from: SettleSource,
    /// Host time the command was sent (µs since the session's start).
    pub command_host_time_us: u64,
    /// Device time of sample 0 (µs), if the sweep was seen running.
    pub start_time_us: Option<u64>,
    pub end: SweepEnd,
    /// Why the record stops where it does (`None` when completed).
    pub reason: Option<String>,
    /// Samples filled by interpolation over short telemetry gaps.
    pub filled_samples: u64,
    /// Longer runs of samples missing inside a stepped sine's record (a gap in the recording,
    /// or frames the link lost): NaN in the record, and every frequency whose analysis window
    /// they cut is left out of the FRF; the frequencies on either side stand.
    pub gaps: Vec<SweepGap>,
    /// Samples whose recorded `sweep_frequency` differs from the schedule's (0 if not recorded).
    pub frequency_mismatches: u64,
    /// Samples whose `sweep_frequency` was checked.
    pub frequency_checked: u64,
    /// Torque command and gyro rate of the axis, sample 0 first (SI: Nm, rad/s).
    pub torque_command: Vec<f64>,
    pub gyro_rate: Vec<f64>,
}

/// Samples missing from a recorded sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepGap {
    /// The first missing sample and how many are missing.
    pub from_sample: u64,
    pub samples: u64,
    /// Device time of the frames on either side, s.
    pub from_s: f64,
    pub to_s: f64,
}

impl SweepGap {
    /// In words.
    pub fn describe(&self) -> String {
        format!(
            "samples {}–{} ({} frames between {:.3} s and {:.3} s)",
            self.from_sample,
            self.from_sample + self.samples - 1,
            self.samples,
            self.from_s,
            self.to_s
        )
    }
}

impl RecordedSweep {
    /// How it ended, in words: [`SweepEnd::describe`], and the samples missing from the record.
    pub fn end_in_words(&self) -> String {
        let missing: u64 = self.gaps.iter().map(|g| g.samples).sum();
        if missing == 0 {
            self.end.describe().to_string()
        } else {
            format!(
                "{}, {missing} samples missing from the recording",
                self.end.describe()
            )
        }
    }

    /// Whether every sample of the schedule is in the record (completed, nothing missing).
    pub fn is_complete(&self) -> bool {
        self.end == SweepEnd::Completed && self.gaps.is_empty()
    }

    /// The plan's schedule at the servo unit's 1 kHz.
    pub fn schedule(&self) -> crate::error::Result<RecordedSchedule> {
        self.excitation.schedule()
    }

    /// Whether it was a multisine.
    pub fn is_multisine(&self) -> bool {
        matches!(self.excitation, SweepExcitation::Multisine(_))
    }

    /// Samples recorded from sample 0 on.
    pub fn samples(&self) -> usize {
        self.torque_command.len()
    }

    /// The FRF, torque command → gyro rate, of the frequencies whose analysis window the record
    /// covers (empty if not even the first one's): a stepped sine's by [`estimate_frf`], a
    /// multisine's by [`estimate_multisine_frf`] over the analysed periods recorded (all lines,
    /// or none with fewer than two).
    pub fn frf(&self) -> crate::error::Result<Vec<FrfPoint>> {
        match self.schedule()? {
            RecordedSchedule::Stepped(schedule) => {
                let first = schedule.steps().first().map_or(0, |s| s.end_sample());
                if (self.samples() as u64) < first {
                    return Ok(Vec::new());
                }
                estimate_frf_over_gaps(&schedule, &self.torque_command, &self.gyro_rate)
            }
            RecordedSchedule::Multisine(schedule) => {
                let need = schedule.transient_samples() + 2 * schedule.period_samples();
                if (self.samples() as u64) < need {
                    return Ok(Vec::new());
                }
                estimate_multisine_frf(&schedule, &self.torque_command, &self.gyro_rate)
                    .map(|f| f.points)
            }
        }
    }
}

/// The sweeps found in a session.
#[derive(Debug, Clone, Default)]
pub struct SessionSweeps {
    /// In the order they were started.
    pub sweeps: Vec<RecordedSweep>,
    /// Remarks for the user: refused sweeps, sweeps in the telemetry that the log lacks.
    pub remarks: Vec<String>,
    /// The session's integrity, from the same decode.
    pub integrity: Integrity,
}

/// One telemetry frame, reduced to what a sweep needs.
#[derive(Debug, Clone, Copy)]
struct Frame {
    time_us: u64,
    host_us: u64,
    status: StatusFlags,
    divider: u16,
    torque: [Option<f64>; 2],
    gyro: [Option<f64>; 2],
    sweep_hz: Option<f64>,
}

impl Frame {
    fn active(&self, axis: Axis) -> bool {
        SampleZero::shows_running(axis, self.status)
    }
}

/// A `StartSweep` or `StartMultisine` of the command log.
#[derive(Debug, Clone)]
struct Started {
    axis: Axis,
    excitation: SweepExcitation,
    sweep_loop: SweepLoop,
    host_time_us: u64,
    cmd_id: Option<u32>,
}

/// Reads every sweep of a session: the `StartSweep` and `StartMultisine` commands the device
/// acknowledged (or whose answer was lost), located in the telemetry as the module docs
/// describe. `settle` overrides the settling allowance of every stepped sweep (a multisine's
/// transient periods are its command's). Fails if the session has no sweep at all, or if
/// `settle` is not below a stepped sweep's cycles.
pub fn find_sweeps(reader: &SessionReader, settle: Option<u32>) -> Result<SessionSweeps> {
    let mut out = SessionSweeps::default();
    let mut started = Vec::new();
    for entry in &reader.commands {
        let kind = entry.command.get("type").and_then(|t| t.as_str());
        let what = match kind {
            Some("StartSweep") => "sweep",
            Some("StartMultisine") => "multisine",
            _ => continue,
        };
        if let Some(nack) = entry.outcome.get("nack") {
            out.remarks.push(format!(
                "a {what} started at {:.3} s was refused by the device: {}",
                entry.host_time_us as f64 / 1e6,
                nack.get("reason").and_then(|r| r.as_str()).unwrap_or("?")
            ));
            continue;
        }
        match parse_start(entry) {
            Some(s) => started.push(s),
            None => out.remarks.push(format!(
                "the {} logged at {:.3} s could not be read: {}",
                kind.unwrap_or("?"),
                entry.host_time_us as f64 / 1e6,
                entry.command
            )),
        }
    }
    if started.is_empty() {
        bail!(
            "the session holds no sweep (no StartSweep or StartMultisine the device accepted in \
             its command log)"
        );
    }
    let notes: Vec<(u64, Axis, SweepLoop, SweepPlan)> = reader
        .manifest
        .notes
        .iter()
        .filter_map(|n| parse_note(&n.text).map(|(a, l, p)| (n.host_time_us, a, l, p)))
        .collect();
    let (frames, acks, integrity) = decode_frames(reader);
    out.integrity = integrity;
    let mut next_index = [0usize; 2];
    let mut matched_starts: Vec<(Axis, usize)> = Vec::new();
    for s in started {
        let (excitation, settle_from) = match &s.excitation {
            SweepExcitation::Multisine(p) => {
                if settle.is_some() {
                    out.remarks.push(format!(
                        "--settle does not apply to the {} multisine started at {:.3} s: its {} \
                         transient periods travel in its command",
                        s.axis,
                        s.host_time_us as f64 / 1e6,
                        p.transient_periods
                    ));
                }
                (s.excitation.clone(), SettleSource::Command)
            }
            SweepExcitation::Stepped(p) => {
                let (plan, from) = settled(p.clone(), settle, &notes, &s)?;
                (SweepExcitation::Stepped(plan), from)
            }
        };
        let schedule = match excitation.schedule() {
            Ok(sch) => sch,
            Err(e) => {
                out.remarks.push(format!(
                    "the {} {} started at {:.3} s has a plan this tool cannot schedule: {e}",
                    s.axis,
                    s.excitation.name(),
                    s.host_time_us as f64 / 1e6
                ));
                continue;
            }
        };
        let ai = s.axis as usize;
        let from = next_index[ai];
        let start = locate_start(&frames, &acks, &s, from);
        let mut sweep = RecordedSweep {
            axis: s.axis,
            excitation,
            sweep_loop: s.sweep_loop,
            settle_from,
            command_host_time_us: s.host_time_us,
            start_time_us: None,
            end: SweepEnd::NotSeen,
            reason: Some("no telemetry frame after the command shows the sweep running".into()),
            filled_samples: 0,
            gaps: Vec::new(),
            frequency_mismatches: 0,
            frequency_checked: 0,
            torque_command: Vec::new(),
            gyro_rate: Vec::new(),
        };
        if let Some(j) = start {
            next_index[ai] = j + 1;
            matched_starts.push((s.axis, j));
            collect(&frames, j, &schedule, &mut sweep);
        }
        out.sweeps.push(sweep);
    }
    // Sweeps the telemetry shows that no logged command started.
    for axis in Axis::ALL {
        for (j, f) in frames.iter().enumerate() {
            let rising = f.active(axis) && (j == 0 || !frames[j - 1].active(axis));
            if rising && !matched_starts.contains(&(axis, j)) {
                out.remarks.push(format!(
                    "the telemetry shows a {axis} sweep from device time {:.3} s that the command \
                     log does not hold (running when the recording began, or started by another \
                     program): its plan is unknown, so it is left out",
                    f.time_us as f64 / 1e6
                ));
            }
        }
    }
    Ok(out)
}

/// A stepped plan with its settling allowance: the caller's, the plan note's, or the default.
fn settled(
    mut plan: SweepPlan,
    settle: Option<u32>,
    notes: &[(u64, Axis, SweepLoop, SweepPlan)],
    s: &Started,
) -> Result<(SweepPlan, SettleSource)> {
    let from = if let Some(n) = settle {
        if n >= plan.cycles {
            bail!(
                "invalid --settle = {n}: allowed a whole number below cycles = {} of the {} \
                 sweep started at {:.3} s",
                plan.cycles,
                s.axis,
                s.host_time_us as f64 / 1e6
            );
        }
        plan.settle_cycles = n;
        SettleSource::Given
    } else if let Some(p) = note_for(notes, s, &plan) {
        plan.settle_cycles = p.settle_cycles.min(plan.cycles.saturating_sub(1));
        SettleSource::Note
    } else {
        plan.settle_cycles = DEFAULT_SETTLE_CYCLES.min(plan.cycles.saturating_sub(1));
        SettleSource::Default
    };
    Ok((plan, from))
}

/// A start command of the log, as `session::describe` wrote it.
fn parse_start(e: &CommandLogEntry) -> Option<Started> {
    let c = &e.command;
    let num = |k: &str| c.get(k).and_then(|v| v.as_f64());
    let whole = |k: &str| u32::try_from(c.get(k)?.as_u64()?).ok();
    let axis: Axis = c.get("axis")?.as_str()?.parse().ok()?;
    let sweep_loop = match c.get("loop")?.as_str()? {
        "OpenTorque" => SweepLoop::OpenTorque,
        "ClosedSpeed" => SweepLoop::ClosedSpeed,
        _ => return None,
    };
    let excitation = match c.get("type")?.as_str()? {
        "StartSweep" => SweepExcitation::Stepped(SweepPlan {
            start_hz: num("start_hz")?,
            end_hz: num("end_hz")?,
            step_hz: num("step_hz")?,
            cycles: whole("cycles")?,
            amplitude: num("amplitude")?,
            settle_cycles: 0,
        }),
        "StartMultisine" => SweepExcitation::Multisine(MultisinePlan {
            start_hz: num("start_hz")?,
            end_hz: num("end_hz")?,
            step_hz: num("step_hz")?,
            amplitude: num("amplitude")?,
            periods: whole("periods")?,
            transient_periods: whole("transient_periods")?,
        }),
        _ => return None,
    };
    Some(Started {
        axis,
        excitation,
        sweep_loop,
        host_time_us: e.host_time_us,
        cmd_id: e.cmd_id,
    })
}

fn parse_note(text: &str) -> Option<(Axis, SweepLoop, SweepPlan)> {
    let v: serde_json::Value = serde_json::from_str(text.strip_prefix(PLAN_NOTE_PREFIX)?).ok()?;
    let axis: Axis = v.get("axis")?.as_str()?.parse().ok()?;
    let sweep_loop = match v.get("loop")?.as_str()? {
        "torque" => SweepLoop::OpenTorque,
        "speed" => SweepLoop::ClosedSpeed,
        _ => return None,
    };
    let plan: SweepPlan = serde_json::from_value(v.get("plan")?.clone()).ok()?;
    Some((axis, sweep_loop, plan))
}

/// The plan note written for this stepped sweep (wire plan `wire`): same axis, loop and wire
/// plan, nearest in host time.
fn note_for<'a>(
    notes: &'a [(u64, Axis, SweepLoop, SweepPlan)],
    s: &Started,
    wire: &SweepPlan,
) -> Option<&'a SweepPlan> {
    notes
        .iter()
        .filter(|(_, a, l, p)| {
            *a == s.axis
                && *l == s.sweep_loop
                && p.start_hz == wire.start_hz
                && p.end_hz == wire.end_hz
                && p.step_hz == wire.step_hz
                && p.cycles == wire.cycles
                && p.amplitude == wire.amplitude
        })
        .min_by_key(|(t, ..)| t.abs_diff(s.host_time_us))
        .map(|(_, _, _, p)| p)
}

/// Every telemetry frame of the session (reduced), for each acknowledged command id the
/// number of frames decoded before its ACK, and the session's integrity.
fn decode_frames(reader: &SessionReader) -> (Vec<Frame>, HashMap<u32, usize>, Integrity) {
    let mut frames = Vec::new();
    let mut acks = HashMap::new();
    let ids = |kind| Axis::ALL.map(|a| SignalId::axis(a, kind));
    let (tq, gy) = (ids(AxisSignal::TorqueCommand), ids(AxisSignal::GyroRate));
    let sweep_id = SignalId::global(GlobalSignal::SweepFrequency);
    let d = reader.decode_items(|host_us, item| match item {
        StreamItem::Telemetry(s) => frames.push(Frame {
            time_us: s.time_us,
            host_us,
            status: s.status,
            divider: s.config.divider,
            torque: [s.get(tq[0]), s.get(tq[1])],
            gyro: [s.get(gy[0]), s.get(gy[1])],
            sweep_hz: s.get(sweep_id),
        }),
        StreamItem::Ack { cmd_id } => {
            acks.entry(cmd_id).or_insert(frames.len());
        }
        _ => {}
    });
    (frames, acks, d.integrity)
}

/// The index of sample 0's frame, searching from frame `from` on.
fn locate_start(
    frames: &[Frame],
    acks: &HashMap<u32, usize>,
    s: &Started,
    from: usize,
) -> Option<usize> {
    if let Some(&a) = s.cmd_id.and_then(|id| acks.get(&id)) {
        // The one definition of sample 0 (`excitation::SampleZero`), from the ACK on.
        let a = a.max(from);
        let mut zero = SampleZero::new(s.axis);
        return frames
            .iter()
            .enumerate()
            .skip(a)
            .take(START_SEARCH_FRAMES)
            .find(|(_, f)| zero.is_sample_zero(f.time_us, f.status))
            .map(|(j, _)| j);
    }
    // No wire id (an older session) or no ACK recorded: the first rising edge from the chunks
    // that may hold the command's effect, within two seconds of host time.
    let anchor = frames
        .iter()
        .position(|f| f.host_us + CHUNK_SPAN_US >= s.host_time_us)?
        .max(from);
    let limit = s.host_time_us + 2_000_000;
    (anchor..frames.len())
        .take_while(|&j| frames[j].host_us <= limit)
        .find(|&j| frames[j].active(s.axis) && (j == 0 || !frames[j - 1].active(s.axis)))
}

/// Collects the samples of the sweep whose sample 0 is frame `j0`.
fn collect(frames: &[Frame], j0: usize, schedule: &RecordedSchedule, sweep: &mut RecordedSweep) {
    let axis = sweep.axis;
    let ai = axis as usize;
    let n = schedule.total_samples();
    let t0 = frames[j0].time_us;
    sweep.start_time_us = Some(t0);
    let is_stepped = matches!(schedule, RecordedSchedule::Stepped(_));
    let (u, y) = (&mut sweep.torque_command, &mut sweep.gyro_rate);
    let mut end = SweepEnd::RecordingEnded;
    let mut reason = None;
    let mut prev_time_us = t0;
    for f in &frames[j0..] {
        let k = (f.time_us.saturating_sub(t0) + 500) / 1000;
        let have = u.len() as u64;
        if k < have {
            continue; // a repeated or out-of-order frame
        }
        if k >= n {
            break;
        }
        if f.divider != 1 {
            end = SweepEnd::TelemetryGap;
            reason = Some(format!(
                "the test channel ran at divider {} (a frame every {} ms) from sample {k}: the \
                 FRF needs every 1 kHz sample (divider 1)",
                f.divider, f.divider
            ));
            break;
        }
        let (Some(tq), Some(gy)) = (f.torque[ai], f.gyro[ai]) else {
            end = SweepEnd::TelemetryGap;
            reason = Some(format!(
                "from sample {k} the test channel does not carry {axis}.torque_command and \
                 {axis}.gyro_rate"
            ));
            break;
        };
        // The last sample's frame shows the sweep already taken off the axis.
        if !f.active(axis) && k + 1 < n {
            end = SweepEnd::Aborted;
            reason = Some(format!(
                "the device stopped the {} at sample {k} of {n} ({})",
                sweep.excitation.name_in_words(),
                schedule.position(k)
            ));
            break;
        }
        let gap = k - have;
        if gap > MAX_FILLED_GAP {
            // A stepped sine's frequencies each stand on their own window: the record goes on
            // after the gap with the missing samples marked, and only the frequencies whose
            // windows the gap cuts are left out. A multisine needs whole periods in a row: its
            // record ends at the gap.
            if is_stepped && have > 0 {
                sweep.gaps.push(SweepGap {
                    from_sample: have,
                    samples: gap,
                    from_s: prev_time_us as f64 / 1e6,
                    to_s: f.time_us as f64 / 1e6,
                });
                u.extend(std::iter::repeat_n(f64::NAN, gap as usize));
                y.extend(std::iter::repeat_n(f64::NAN, gap as usize));
            } else {
                end = SweepEnd::TelemetryGap;
                reason = Some(format!(
                    "{gap} telemetry frames are missing after sample {}",
                    have.saturating_sub(1)
                ));
                break;
            }
        } else if gap > 0 {
            let Some((&u0, &y0)) = u.last().zip(y.last()) else {
                end = SweepEnd::TelemetryGap;
                reason = Some("the first samples of the sweep are missing".into());
                break;
            };
            for i in 1..=gap {
                let w = i as f64 / (gap + 1) as f64;
                u.push(u0 + w * (tq - u0));
                y.push(y0 + w * (gy - y0));
            }
            sweep.filled_samples += gap;
        }
        if let (Some(hz), Some((want, _))) = (f.sweep_hz, schedule.value_at_sample(k)) {
            sweep.frequency_checked += 1;
            // u16 with a 0.01 Hz LSB: the recorded value is within half an LSB.
            if (hz - want).abs() > 0.0051 {
                sweep.frequency_mismatches += 1;
            }
        }
        u.push(tq);
        y.push(gy);
        prev_time_us = f.time_us;
    }
    if u.len() as u64 == n {
        end = SweepEnd::Completed;
        reason = None;
    } else if end == SweepEnd::RecordingEnded {
        reason = Some(format!(
            "the recording ends after {} of the {}'s {n} samples",
            u.len(),
            sweep.excitation.name_in_words()
        ));
    }
    if !sweep.gaps.is_empty() {
        let gaps = format!(
            "{} gap{} in the record: {}; the frequencies they cut are left out",
            sweep.gaps.len(),
            if sweep.gaps.len() == 1 { "" } else { "s" },
            sweep
                .gaps
                .iter()
                .map(SweepGap::describe)
                .collect::<Vec<_>>()
                .join("; ")
        );
        reason = Some(match reason {
            Some(r) => format!("{r}; {gaps}"),
            None => gaps,
        });
    }
    sweep.end = end;
    sweep.reason = reason;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 10, 20 Hz, 2 cycles (1 settling): 200 + 100 samples.
    fn plan() -> SweepPlan {
        SweepPlan {
            start_hz: 10.0,
            end_hz: 20.0,
            step_hz: 10.0,
            cycles: 2,
            amplitude: 1.0,
            settle_cycles: 1,
        }
    }

    fn sweep() -> RecordedSweep {
        RecordedSweep {
            axis: Axis::Traverse,
            excitation: SweepExcitation::Stepped(plan()),
            sweep_loop: SweepLoop::OpenTorque,
            settle_from: SettleSource::Given,
            command_host_time_us: 0,
            start_time_us: None,
            end: SweepEnd::NotSeen,
            reason: None,
            filled_samples: 0,
            gaps: Vec::new(),
            frequency_mismatches: 0,
            frequency_checked: 0,
            torque_command: Vec::new(),
            gyro_rate: Vec::new(),
        }
    }

    /// The frames of the whole sweep from device time 5 ms: torque = the schedule, rate =
    /// half of it; SWEEP_ACTIVE on all but the last sample's frame, then 10 idle frames.
    fn frames(schedule: &RecordedSchedule) -> Vec<Frame> {
        let n = schedule.total_samples();
        (0..n + 10)
            .map(|k| {
                let v = schedule.value_at_sample(k).map_or(0.0, |(_, v)| v);
                let active = k + 1 < n;
                Frame {
                    time_us: 5000 + 1000 * k,
                    host_us: 5000 + 1000 * k,
                    status: StatusFlags(if active {
                        StatusFlags::axis(Axis::Traverse, StatusFlags::SWEEP_ACTIVE)
                    } else {
                        0
                    }),
                    divider: 1,
                    torque: [Some(v), None],
                    gyro: [Some(0.5 * v), None],
                    sweep_hz: schedule.value_at_sample(k).map(|(f, _)| f),
                }
            })
            .collect()
    }

    #[test]
    fn a_whole_sweep_is_complete_and_its_frf_exact() {
        let schedule = RecordedSchedule::Stepped(plan().schedule(1e-3).unwrap());
        let f = frames(&schedule);
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!(s.end, SweepEnd::Completed, "{:?}", s.reason);
        assert_eq!(s.samples(), 300);
        assert_eq!((s.frequency_checked, s.frequency_mismatches), (300, 0));
        let frf = s.frf().unwrap();
        assert_eq!(frf.len(), 2);
        assert!(
            frf.iter()
                .all(|p| (p.mag_db + 6.0206).abs() < 1e-3 && p.phase_deg.abs() < 1e-9)
        );
    }

    #[test]
    fn short_gaps_are_filled_long_ones_leave_out_the_frequencies_they_cut() {
        let schedule = RecordedSchedule::Stepped(plan().schedule(1e-3).unwrap());
        let mut f = frames(&schedule);
        f.drain(50..52); // samples 50 and 51 lost: filled
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!(
            (s.end, s.filled_samples, s.samples()),
            (SweepEnd::Completed, 2, 300)
        );
        assert!(s.is_complete());
        // Three more in a row in the second frequency's settling (samples 222–224): the
        // record goes on, and both frequencies stand (the settling is not analysed).
        let mut g = f.clone();
        g.drain(220..223);
        let mut s = sweep();
        collect(&g, 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::Completed, 300));
        assert!(!s.is_complete());
        assert_eq!(s.gaps.len(), 1);
        assert_eq!((s.gaps[0].from_sample, s.gaps[0].samples), (222, 3));
        assert!(
            s.reason
                .as_deref()
                .unwrap()
                .contains("1 gap in the record: samples 222–224"),
            "{:?}",
            s.reason
        );
        assert_eq!(s.frf().unwrap().len(), 2);
        // In its analysis window (samples 262–264): that frequency is left out, the first
        // stands.
        f.drain(260..263);
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::Completed, 300));
        let frf = s.frf().unwrap();
        assert_eq!(frf.len(), 1, "the first frequency is complete");
        assert_eq!(frf[0].f_hz, 10.0);
        // A gap in the first frequency's window instead: the second still stands.
        let mut f = frames(&schedule);
        f.drain(150..160);
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        let frf = s.frf().unwrap();
        assert_eq!(frf.len(), 1);
        assert_eq!(frf[0].f_hz, 20.0);
        assert!((frf[0].mag_db + 6.0206).abs() < 1e-3);
        // A multisine needs whole periods in a row: its record ends at a gap.
        let schedule = multisine().schedule().unwrap();
        let mut f = frames(&schedule);
        f.drain(3200..3210);
        let mut s = multisine();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::TelemetryGap, 3200));
        assert_eq!(
            s.frf().unwrap().len(),
            11,
            "two analysed periods before the gap"
        );
    }

    #[test]
    fn an_early_inactive_frame_is_an_abort_and_the_end_of_the_recording_a_cut() {
        let schedule = RecordedSchedule::Stepped(plan().schedule(1e-3).unwrap());
        let mut f = frames(&schedule);
        f[150].status = StatusFlags(0);
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::Aborted, 150));
        assert!(s.frf().unwrap().is_empty(), "no frequency completed");
        let f = frames(&schedule);
        let mut s = sweep();
        collect(&f[..250], 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::RecordingEnded, 250));
        assert_eq!(s.frf().unwrap().len(), 1);
    }

    #[test]
    fn a_slower_channel_or_one_without_the_signals_is_refused_where_it_starts() {
        let schedule = RecordedSchedule::Stepped(plan().schedule(1e-3).unwrap());
        let mut f = frames(&schedule);
        for x in &mut f[100..] {
            x.divider = 2;
        }
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::TelemetryGap, 100));
        assert!(s.reason.as_deref().unwrap().contains("divider 2"));
        let mut f = frames(&schedule);
        f[10].gyro = [None, None];
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::TelemetryGap, 10));
        // A frequency the schedule does not have is counted.
        let mut f = frames(&schedule);
        f[7].sweep_hz = Some(11.0);
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!(s.frequency_mismatches, 1);
    }

    /// 20–30 Hz in 1 Hz lines, 1 s periods: one transient and three analysed, 4000 samples.
    fn multisine() -> RecordedSweep {
        RecordedSweep {
            excitation: SweepExcitation::Multisine(MultisinePlan {
                start_hz: 20.0,
                end_hz: 30.0,
                step_hz: 1.0,
                amplitude: 1.0,
                periods: 3,
                transient_periods: 1,
            }),
            settle_from: SettleSource::Command,
            ..sweep()
        }
    }

    #[test]
    fn a_multisine_is_collected_checked_against_its_fundamental_and_its_frf_exact() {
        let mut s = multisine();
        let schedule = s.schedule().unwrap();
        assert_eq!((schedule.total_samples(), schedule.points()), (4000, 11));
        let f = frames(&schedule);
        // The device reports the fundamental for every sample of a multisine.
        assert!(f[..4000].iter().all(|x| x.sweep_hz == Some(1.0)));
        collect(&f, 0, &schedule, &mut s);
        assert_eq!(s.end, SweepEnd::Completed, "{:?}", s.reason);
        assert_eq!((s.frequency_checked, s.frequency_mismatches), (4000, 0));
        let frf = s.frf().unwrap();
        assert_eq!(frf.len(), 11);
        for (p, hz) in frf.iter().zip(20..=30) {
            assert_eq!(p.f_hz, hz as f64);
            assert!((p.mag_db + 6.0206).abs() < 1e-6, "{p:?}");
            assert!(
                p.phase_deg.abs() < 1e-6 && (p.coherence - 1.0).abs() < 1e-9,
                "{p:?}"
            );
        }
        // A stepped sine's frequency in the record is a mismatch.
        let mut f = frames(&schedule);
        f[1234].sweep_hz = Some(21.0);
        let mut s = multisine();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!(s.frequency_mismatches, 1);
    }

    #[test]
    fn an_aborted_multisine_keeps_the_periods_it_covered() {
        let schedule = multisine().schedule().unwrap();
        // Stopped in the last analysed period: two analysed periods remain, every line.
        let mut f = frames(&schedule);
        f[3500].status = StatusFlags(0);
        let mut s = multisine();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::Aborted, 3500));
        assert!(
            s.reason
                .as_deref()
                .unwrap()
                .contains("multisine at sample 3500 of 4000 (period 4 of 4)"),
            "{:?}",
            s.reason
        );
        assert_eq!(s.frf().unwrap().len(), 11);
        // Stopped in the second analysed period: one is not enough for the noise estimate.
        let mut f = frames(&schedule);
        f[2500].status = StatusFlags(0);
        let mut s = multisine();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!((s.end, s.samples()), (SweepEnd::Aborted, 2500));
        assert!(s.frf().unwrap().is_empty());
    }
}
