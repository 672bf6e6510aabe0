//! The frequency sweeps of a recorded session, read back for identification: which sweeps were
//! run (the `StartSweep` commands of the command log, with the plan, axis and loop they carried),
//! where each one's sample 0 lies in the recorded telemetry, and the torque command and gyro
//! rate of the swept axis over the sweep, ready for [`estimate_frf`].
//!
//! # Finding sample 0
//! The device applies a command between two ticks of its 1 kHz loop and answers at once, so in
//! the recorded byte stream the `StartSweep` ACK lies between the last telemetry frame before
//! the sweep and the first frame of it. The command log keeps each command's wire id
//! (`cmd_id`), and the ACK in `telemetry.bin` carries the same id: sample 0 of the schedule is
//! the first telemetry frame after that ACK whose status shows SWEEP_ACTIVE on the axis. (The
//! simulator draws sample 0 in the first tick after the command, so that is the very next
//! frame; a device that starts a tick or a few later is followed, up to
//! [`START_SEARCH_FRAMES`] frames.) Sample k is then the frame at device time
//! `time_us(sample 0) + k ms`. Where the recording carries the `sweep_frequency` signal, every
//! sample's frequency is checked against the schedule (`frequency_mismatches`).
//!
//! Sessions recorded before the command log held the wire id fall back on host time: the
//! first rising edge of SWEEP_ACTIVE on the axis in the chunks recorded from 25 ms before the
//! command was sent (a chunk spans at most 20 ms).
//!
//! # The end of a sweep
//! The simulator takes the sweep off the axis in the tick of its last sample, so that frame
//! already shows SWEEP_ACTIVE cleared; any earlier frame without it means the sweep was stopped
//! (AbortSweep, e-stop, the host watchdog): [`SweepEnd::Aborted`] with the samples before it.
//! A recording that ends first gives [`SweepEnd::RecordingEnded`]; missing frames are filled
//! by linear interpolation when at most [`MAX_FILLED_GAP`] in a row are missing (counted in
//! `filled_samples`), and a longer gap, a test channel without the two signals or at a divider
//! other than 1 end the usable record ([`SweepEnd::TelemetryGap`]). Either way the FRF has the
//! frequencies whose analysis window the record covers.
//!
//! # Settling allowance
//! The wire's `StartSweep` has no settling allowance (it only matters to the estimator).
//! `gimbal-bench sweep` writes its plan, settle cycles included, as a session note
//! ([`plan_note`]); without one the default is [`DEFAULT_SETTLE_CYCLES`], at most cycles − 1
//! (as the console's sweep panel does), unless the caller gives one.

use std::collections::HashMap;

use anyhow::{Result, bail};
use serde::Serialize;

use crate::analysis::frf::{FrfPoint, estimate_frf};
use crate::analysis::sweep::{
    DEFAULT_SETTLE_CYCLES, SERVO_SAMPLE_PERIOD_S, SweepPlan, SweepSchedule,
};
use crate::link::{Axis, AxisSignal, GlobalSignal, SignalId, StatusFlags, SweepLoop};
use crate::session::manifest::CommandLogEntry;
use crate::session::reader::SessionReader;
use crate::session::stream::{StreamDecoder, StreamItem};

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
}

/// One sweep of a session, with the record of its swept axis.
#[derive(Debug, Clone)]
pub struct RecordedSweep {
    pub axis: Axis,
    /// The plan of the `StartSweep` command, with the settling allowance of `settle_from`.
    pub plan: SweepPlan,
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
    /// Samples whose recorded `sweep_frequency` differs from the schedule's (0 if not recorded).
    pub frequency_mismatches: u64,
    /// Samples whose `sweep_frequency` was checked.
    pub frequency_checked: u64,
    /// Torque command and gyro rate of the axis, sample 0 first (SI: Nm, rad/s).
    pub torque_command: Vec<f64>,
    pub gyro_rate: Vec<f64>,
}

impl RecordedSweep {
    /// The plan's schedule at the servo unit's 1 kHz.
    pub fn schedule(&self) -> crate::error::Result<SweepSchedule> {
        self.plan.schedule(SERVO_SAMPLE_PERIOD_S)
    }

    /// Samples recorded from sample 0 on.
    pub fn samples(&self) -> usize {
        self.torque_command.len()
    }

    /// The FRF, torque command → gyro rate, of the frequencies whose analysis window the record
    /// covers (empty if not even the first one's).
    pub fn frf(&self) -> crate::error::Result<Vec<FrfPoint>> {
        let schedule = self.schedule()?;
        let first = schedule.steps().first().map_or(0, |s| s.end_sample());
        if (self.samples() as u64) < first {
            return Ok(Vec::new());
        }
        estimate_frf(&schedule, &self.torque_command, &self.gyro_rate)
    }
}

/// The sweeps found in a session.
#[derive(Debug, Clone, Default)]
pub struct SessionSweeps {
    /// In the order they were started.
    pub sweeps: Vec<RecordedSweep>,
    /// Remarks for the user: refused sweeps, sweeps in the telemetry that the log lacks.
    pub remarks: Vec<String>,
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
        self.status.axis_has(axis, StatusFlags::SWEEP_ACTIVE)
    }
}

/// A `StartSweep` of the command log.
#[derive(Debug, Clone)]
struct Started {
    axis: Axis,
    plan: SweepPlan,
    sweep_loop: SweepLoop,
    host_time_us: u64,
    cmd_id: Option<u32>,
}

/// Reads every sweep of a session: the `StartSweep` commands the device acknowledged (or whose
/// answer was lost), located in the telemetry as the module docs describe. `settle` overrides
/// the settling allowance of every sweep. Fails if the session has no sweep at all, or if
/// `settle` is not below a sweep's cycles.
pub fn find_sweeps(reader: &SessionReader, settle: Option<u32>) -> Result<SessionSweeps> {
    let mut out = SessionSweeps::default();
    let mut started = Vec::new();
    for entry in &reader.commands {
        if entry.command.get("type").and_then(|t| t.as_str()) != Some("StartSweep") {
            continue;
        }
        if let Some(nack) = entry.outcome.get("nack") {
            out.remarks.push(format!(
                "a sweep started at {:.3} s was refused by the device: {}",
                entry.host_time_us as f64 / 1e6,
                nack.get("reason").and_then(|r| r.as_str()).unwrap_or("?")
            ));
            continue;
        }
        match parse_start(entry) {
            Some(s) => started.push(s),
            None => out.remarks.push(format!(
                "the StartSweep logged at {:.3} s could not be read: {}",
                entry.host_time_us as f64 / 1e6,
                entry.command
            )),
        }
    }
    if started.is_empty() {
        bail!("the session holds no sweep (no StartSweep the device accepted in its command log)");
    }
    let notes: Vec<(u64, Axis, SweepLoop, SweepPlan)> = reader
        .manifest
        .notes
        .iter()
        .filter_map(|n| parse_note(&n.text).map(|(a, l, p)| (n.host_time_us, a, l, p)))
        .collect();
    let (frames, acks) = decode_frames(reader);
    let mut next_index = [0usize; 2];
    let mut matched_starts: Vec<(Axis, usize)> = Vec::new();
    for s in started {
        let mut plan = s.plan.clone();
        let settle_from = if let Some(n) = settle {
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
        } else if let Some(p) = note_for(&notes, &s) {
            plan.settle_cycles = p.settle_cycles.min(plan.cycles.saturating_sub(1));
            SettleSource::Note
        } else {
            plan.settle_cycles = DEFAULT_SETTLE_CYCLES.min(plan.cycles.saturating_sub(1));
            SettleSource::Default
        };
        let schedule = match plan.schedule(SERVO_SAMPLE_PERIOD_S) {
            Ok(sch) => sch,
            Err(e) => {
                out.remarks.push(format!(
                    "the {} sweep started at {:.3} s has a plan this tool cannot schedule: {e}",
                    s.axis,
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
            plan,
            sweep_loop: s.sweep_loop,
            settle_from,
            command_host_time_us: s.host_time_us,
            start_time_us: None,
            end: SweepEnd::NotSeen,
            reason: Some("no telemetry frame after the command shows the sweep running".into()),
            filled_samples: 0,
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

fn parse_start(e: &CommandLogEntry) -> Option<Started> {
    let c = &e.command;
    let num = |k: &str| c.get(k).and_then(|v| v.as_f64());
    let axis: Axis = c.get("axis")?.as_str()?.parse().ok()?;
    let sweep_loop = match c.get("loop")?.as_str()? {
        "OpenTorque" => SweepLoop::OpenTorque,
        "ClosedSpeed" => SweepLoop::ClosedSpeed,
        _ => return None,
    };
    let cycles = u32::try_from(c.get("cycles")?.as_u64()?).ok()?;
    Some(Started {
        axis,
        plan: SweepPlan {
            start_hz: num("start_hz")?,
            end_hz: num("end_hz")?,
            step_hz: num("step_hz")?,
            cycles,
            amplitude: num("amplitude")?,
            settle_cycles: 0,
        },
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

/// The plan note written for this sweep: same axis, loop and wire plan, nearest in host time.
fn note_for<'a>(
    notes: &'a [(u64, Axis, SweepLoop, SweepPlan)],
    s: &Started,
) -> Option<&'a SweepPlan> {
    notes
        .iter()
        .filter(|(_, a, l, p)| {
            *a == s.axis
                && *l == s.sweep_loop
                && p.start_hz == s.plan.start_hz
                && p.end_hz == s.plan.end_hz
                && p.step_hz == s.plan.step_hz
                && p.cycles == s.plan.cycles
                && p.amplitude == s.plan.amplitude
        })
        .min_by_key(|(t, ..)| t.abs_diff(s.host_time_us))
        .map(|(_, _, _, p)| p)
}

/// Every telemetry frame of the session (reduced), and for each acknowledged command id the
/// number of frames decoded before its ACK.
fn decode_frames(reader: &SessionReader) -> (Vec<Frame>, HashMap<u32, usize>) {
    let mut d = StreamDecoder::with_layouts(&reader.manifest.known_layouts());
    let mut frames = Vec::new();
    let mut acks = HashMap::new();
    let ids = |kind| Axis::ALL.map(|a| SignalId::axis(a, kind));
    let (tq, gy) = (ids(AxisSignal::TorqueCommand), ids(AxisSignal::GyroRate));
    let sweep_id = SignalId::global(GlobalSignal::SweepFrequency);
    for (host_us, bytes) in reader.chunks() {
        d.feed_items(bytes, |item| match item {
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
    }
    (frames, acks)
}

/// The index of sample 0's frame, searching from frame `from` on.
fn locate_start(
    frames: &[Frame],
    acks: &HashMap<u32, usize>,
    s: &Started,
    from: usize,
) -> Option<usize> {
    if let Some(&a) = s.cmd_id.and_then(|id| acks.get(&id)) {
        let a = a.max(from);
        return frames
            .iter()
            .enumerate()
            .skip(a)
            .take(START_SEARCH_FRAMES)
            .find(|(_, f)| f.active(s.axis))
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
fn collect(frames: &[Frame], j0: usize, schedule: &SweepSchedule, sweep: &mut RecordedSweep) {
    let axis = sweep.axis;
    let ai = axis as usize;
    let n = schedule.total_samples();
    let t0 = frames[j0].time_us;
    sweep.start_time_us = Some(t0);
    let (u, y) = (&mut sweep.torque_command, &mut sweep.gyro_rate);
    let mut end = SweepEnd::RecordingEnded;
    let mut reason = None;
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
            let (hz, step) = schedule
                .step_at_sample(k)
                .map_or((0.0, 0), |s| (s.f_hz, s.index));
            reason = Some(format!(
                "the device stopped the sweep at sample {k} of {n} ({hz} Hz, frequency {} of {})",
                step + 1,
                schedule.steps().len()
            ));
            break;
        }
        let gap = k - have;
        if gap > MAX_FILLED_GAP {
            end = SweepEnd::TelemetryGap;
            reason = Some(format!(
                "{gap} telemetry frames are missing after sample {}",
                have.saturating_sub(1)
            ));
            break;
        }
        if gap > 0 {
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
        if let (Some(hz), Some(step)) = (f.sweep_hz, schedule.step_at_sample(k)) {
            sweep.frequency_checked += 1;
            // u16 with a 0.01 Hz LSB: the recorded value is within half an LSB.
            if (hz - step.f_hz).abs() > 0.0051 {
                sweep.frequency_mismatches += 1;
            }
        }
        u.push(tq);
        y.push(gy);
    }
    if u.len() as u64 == n {
        end = SweepEnd::Completed;
        reason = None;
    } else if end == SweepEnd::RecordingEnded {
        reason = Some(format!(
            "the recording ends after {} of the sweep's {n} samples",
            u.len()
        ));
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
            plan: plan(),
            sweep_loop: SweepLoop::OpenTorque,
            settle_from: SettleSource::Given,
            command_host_time_us: 0,
            start_time_us: None,
            end: SweepEnd::NotSeen,
            reason: None,
            filled_samples: 0,
            frequency_mismatches: 0,
            frequency_checked: 0,
            torque_command: Vec::new(),
            gyro_rate: Vec::new(),
        }
    }

    /// The frames of the whole sweep from device time 5 ms: torque = the schedule, rate =
    /// half of it; SWEEP_ACTIVE on all but the last sample's frame, then 10 idle frames.
    fn frames(schedule: &SweepSchedule) -> Vec<Frame> {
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
        let schedule = plan().schedule(1e-3).unwrap();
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
    fn short_gaps_are_filled_long_ones_cut_the_record() {
        let schedule = plan().schedule(1e-3).unwrap();
        let mut f = frames(&schedule);
        f.drain(50..52); // samples 50 and 51 lost: filled
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!(
            (s.end, s.filled_samples, s.samples()),
            (SweepEnd::Completed, 2, 300)
        );
        f.drain(220..223); // three more in a row, in the second frequency: cut there
        let mut s = sweep();
        collect(&f, 0, &schedule, &mut s);
        assert_eq!(s.end, SweepEnd::TelemetryGap);
        assert_eq!(s.samples(), 222);
        assert!(
            s.reason
                .as_deref()
                .unwrap()
                .contains("3 telemetry frames are missing")
        );
        assert_eq!(s.frf().unwrap().len(), 1, "the first frequency is complete");
    }

    #[test]
    fn an_early_inactive_frame_is_an_abort_and_the_end_of_the_recording_a_cut() {
        let schedule = plan().schedule(1e-3).unwrap();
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
        let schedule = plan().schedule(1e-3).unwrap();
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
}
