//! Validation of a model against a recorded session: the inputs the session recorded are run
//! again through the simulated servo unit on the model, and the simulated gyro rate is compared
//! with the recorded one, per segment (a stretch in one mode) and per step (a speed segment cut
//! at each jump of its demand).
//!
//! What is replayed, frame by frame in device time: the axis's recorded mode; in speed mode its
//! recorded (limited) speed demand, with the controller and loop parameters in force at that
//! point of the session (read from the session's log, applied through the device's own
//! parameter interface, as the recorded unit received them); in torque mode its recorded torque
//! command. Position and track segments are not replayed (their inputs — the position demand,
//! the tracker — are not in the speed/torque signals) and are reported as skipped. The model is
//! simulated without sensor errors: the prediction is compared with the noisy measurement.
//!
//! # Gaps
//! Where the recording misses frames (a damaged or missing stretch of the file, frames the link
//! lost), the replay runs on through the gap holding the last recorded inputs, and the gap is
//! listed ([`Validation::gaps`]) with its frames and seconds and what caused it. No stretch spans
//! a gap. If the inputs changed across it (another mode, a speed demand that jumped, another
//! torque), the replay cannot know when, so the frames after it are not compared until the
//! replay lines up again at the next mode change or (in speed mode) the next demand step; that
//! stretch is listed as skipped with the gap named. The whole-session figures cover the
//! compared frames only.

use serde::Serialize;

use crate::axis::Axis;
use crate::error::{Error, Result};
use crate::link::params::ParamId;
use crate::link::server::DeviceBackend;
use crate::link::signals::{AxisSignal, SignalId};
use crate::link::{Command, Mode, TelemetrySample};
use crate::plant::AxisModel;
use crate::session::{Integrity, LossKind, SessionReader, StreamItem};
use crate::sim::device::SimDevice;
use crate::sim::unit::UnitConfig;

/// A demand change larger than this in one tick starts a new step (rad/s).
const STEP_JUMP_RAD_S: f64 = 1e-3;
/// Shortest stretch worth a figure (frames).
const MIN_FRAMES: usize = 50;
/// Longest a gap is ticked through, in 1 ms ticks (10 s).
const MAX_GAP_TICKS: u64 = 10_000;
/// Torque commands closer than this are the same input (the signal's LSB, Nm).
const TORQUE_SAME_NM: f64 = 1.5e-3;

/// The simulated against the recorded gyro rate over one stretch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stretch {
    /// "speed", "torque", or a skipped mode.
    pub mode: String,
    /// Device time of the first and last frame (s).
    pub from_s: f64,
    pub to_s: f64,
    pub frames: usize,
    /// The speed demand after the step (rad/s), for a step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub demand_rad_s: Option<f64>,
    /// Largest |recorded gyro rate| over the stretch (rad/s): the scale of the percentages.
    pub peak_rad_s: f64,
    /// RMS and worst |simulated − recorded| as % of `peak_rad_s`.
    pub rms_pct: f64,
    pub worst_pct: f64,
    /// Why the stretch was not compared, when it was not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub skipped: Option<String>,
}

/// Frames missing from the recording between two frames the validation read.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Gap {
    /// Device time of the frames on either side (s).
    pub from_s: f64,
    pub to_s: f64,
    /// Frames and seconds missing.
    pub frames: u64,
    pub seconds: f64,
    /// What the session's integrity says caused it.
    pub cause: String,
    /// Whether the inputs changed across it (then the frames after it are not compared until
    /// the replay lines up again).
    pub inputs_changed: bool,
}

/// The validation's figures (what `gimbal-bench validate --json` prints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Validation {
    pub axis: Axis,
    pub frames: usize,
    /// Frames compared (replayed, and not in the stretch after a gap across which the inputs
    /// changed).
    pub frames_compared: usize,
    /// Over every compared frame.
    pub rms_pct: f64,
    pub worst_pct: f64,
    pub segments: Vec<Stretch>,
    pub steps: Vec<Stretch>,
    /// Where the recording misses frames, in order.
    pub gaps: Vec<Gap>,
    /// The session's integrity, as every reader reports it.
    pub integrity: Integrity,
}

/// One decoded frame with what the replay needs of it.
struct Frame {
    host_us: u64,
    time_us: u64,
    period_us: u64,
    mode: Option<Mode>,
    demand: f64,
    torque: f64,
    gyro: f64,
}

/// Validates `model` (of `axis`) against the session.
pub fn validate(reader: &SessionReader, axis: Axis, model: &AxisModel) -> Result<Validation> {
    if model.axis != axis {
        return Err(Error::param(
            "model",
            format!("a {} model", model.axis),
            format!("a model of the {axis} axis"),
        ));
    }
    let (frames, integrity) = frames(reader, axis)?;
    let (gaps, after_gap) = gaps(&frames, &integrity);
    let mut config = UnitConfig::thesis_defaults(1)?;
    let quiet = model.without_sensor_errors();
    match axis {
        Axis::Traverse => config.traverse = quiet,
        Axis::Elevation => config.elevation = quiet,
    }
    let mut dev = SimDevice::with_config(config)?;
    let mut in_force: Vec<(ParamId, f64)> = Vec::new();
    let mut mode = Mode::Off;
    let gyro_id = SignalId::axis(axis, AxisSignal::GyroRate);
    let mut simulated = Vec::with_capacity(frames.len());
    let mut last_time = None;
    for f in &frames {
        // Parameters the device acknowledged up to this frame's host time.
        let now = reader.parameters_at(f.host_us);
        if now != in_force {
            for (id, v) in &now {
                if id.axis_of() == Some(axis) && !in_force.contains(&(*id, *v)) {
                    dev.set_param(*id, *v).map_err(|n| {
                        Error::Other(format!(
                            "the session's {id} = {v} is refused by the simulator: {}",
                            n.reason
                        ))
                    })?;
                }
            }
            in_force = now;
        }
        if let Some(m) = f.mode
            && m != mode
        {
            command(&mut dev, Command::SetMode { axis, mode: m })?;
            mode = m;
        }
        let value = match mode {
            Mode::Speed => Some(f.demand),
            Mode::Torque => Some(f.torque),
            _ => None,
        };
        if let Some(value) = value {
            command(&mut dev, Command::SetDemand { axis, value })?;
        }
        // Lost frames: the unit ran on; tick once per millisecond of device time (a gap of
        // more than MAX_GAP_TICKS ms is run through as that long: the replay has settled on the
        // held inputs by then).
        let ticks = last_time.map_or(1, |t: u64| {
            (f.time_us.saturating_sub(t).saturating_add(500) / 1000).clamp(1, MAX_GAP_TICKS)
        });
        for _ in 0..ticks {
            dev.tick();
        }
        last_time = Some(f.time_us);
        simulated.push(dev.signal(gyro_id));
    }
    let floor = frames.iter().map(|f| f.gyro.abs()).fold(0.0, f64::max);
    let ctx = Context {
        frames: &frames,
        simulated: &simulated,
        gaps: &gaps,
        after_gap: &after_gap,
        floor,
    };
    let segments = stretches(&ctx, false);
    let steps = stretches(&ctx, true);
    let replayed = |k: usize| matches!(frames[k].mode, Some(Mode::Speed | Mode::Torque));
    if !(0..frames.len()).any(replayed) {
        return Err(Error::Other(format!(
            "the session has no {axis} frames in speed or torque mode to replay"
        )));
    }
    let compared: Vec<usize> = (0..frames.len())
        .filter(|&k| replayed(k) && after_gap[k].is_none())
        .collect();
    let whole = figures(&frames, &simulated, &compared, floor);
    Ok(Validation {
        axis,
        frames: frames.len(),
        frames_compared: compared.len(),
        rms_pct: whole.0,
        worst_pct: whole.1,
        segments,
        steps,
        gaps,
        integrity,
    })
}

/// The gaps between the frames read (device time jumping by more than 1.5 frame periods),
/// named by the session's integrity; and for each frame, the gap it follows when the inputs
/// changed across that gap and the replay has not lined up again since (a mode change, or in
/// speed mode a demand step).
fn gaps(frames: &[Frame], integrity: &Integrity) -> (Vec<Gap>, Vec<Option<usize>>) {
    let mut gaps = Vec::new();
    let mut after = vec![None; frames.len()];
    let mut open: Option<usize> = None;
    for k in 1..frames.len() {
        let (a, b) = (&frames[k - 1], &frames[k]);
        let period = a.period_us.max(b.period_us);
        let dt = b.time_us.saturating_sub(a.time_us);
        // The replay lines up again where the recording would cut a step anyway.
        if open.is_some()
            && (b.mode != a.mode
                || (b.mode == Some(Mode::Speed) && (b.demand - a.demand).abs() > STEP_JUMP_RAD_S))
        {
            open = None;
        }
        if dt.saturating_mul(2) > period.saturating_mul(3) {
            let (from_s, to_s) = (a.time_us as f64 / 1e6, b.time_us as f64 / 1e6);
            let frames_missing = ((dt as f64 / period as f64).round() as u64).saturating_sub(1);
            let cause = integrity
                .losses
                .iter()
                .find(|l| {
                    l.from_s.is_some_and(|f| f >= from_s - 1e-9)
                        && l.to_s.is_some_and(|t| t <= to_s + 1e-9)
                })
                .map_or_else(
                    || "frames missing".to_string(),
                    |l| match l.kind {
                        LossKind::LinkGap => "lost on the link while recording".to_string(),
                        LossKind::MissingChunk => "chunks missing from telemetry.bin".to_string(),
                        LossKind::Damaged => "a damaged stretch of telemetry.bin".to_string(),
                        LossKind::TruncatedTail => "a torn end of telemetry.bin".to_string(),
                        LossKind::MissingFrames => "frames missing from the recording".to_string(),
                        LossKind::TimeBackwards => {
                            "frames left out (device time went back)".to_string()
                        }
                    },
                );
            let changed = b.mode != a.mode
                || match b.mode {
                    Some(Mode::Speed) => (b.demand - a.demand).abs() > STEP_JUMP_RAD_S,
                    Some(Mode::Torque) => (b.torque - a.torque).abs() > TORQUE_SAME_NM,
                    _ => false,
                };
            gaps.push(Gap {
                from_s,
                to_s,
                frames: frames_missing,
                seconds: frames_missing as f64 * period as f64 / 1e6,
                cause,
                inputs_changed: changed,
            });
            open = changed.then_some(gaps.len() - 1);
        }
        after[k] = open;
    }
    (gaps, after)
}

/// What the stretches are cut from.
struct Context<'a> {
    frames: &'a [Frame],
    simulated: &'a [f64],
    gaps: &'a [Gap],
    after_gap: &'a [Option<usize>],
    floor: f64,
}

fn command(dev: &mut SimDevice, cmd: Command) -> Result<()> {
    dev.handle(&cmd)
        .map(|_| ())
        .map_err(|n| Error::Other(format!("the simulator refused {cmd:?}: {}", n.reason)))
}

/// Every frame of the session, with its chunk's host time, for the axis's four signals; and
/// the session's integrity.
fn frames(reader: &SessionReader, axis: Axis) -> Result<(Vec<Frame>, Integrity)> {
    let ids = [
        AxisSignal::Mode,
        AxisSignal::SpeedDemand,
        AxisSignal::TorqueCommand,
        AxisSignal::GyroRate,
    ]
    .map(|s| SignalId::axis(axis, s));
    let mut out = Vec::new();
    let mut missing: Option<Vec<String>> = None;
    let decoded = reader.decode_items(|host_us, item| {
        let StreamItem::Telemetry(s) = item else {
            return;
        };
        let s: &TelemetrySample = s;
        let v = ids.map(|id| s.get(id));
        if v[1..].iter().any(Option::is_none) {
            missing.get_or_insert_with(|| {
                ids[1..]
                    .iter()
                    .zip(&v[1..])
                    .filter(|(_, x)| x.is_none())
                    .map(|(id, _)| id.to_string())
                    .collect()
            });
            return;
        }
        out.push(Frame {
            host_us,
            time_us: s.time_us,
            period_us: u64::from(s.config.divider.max(1)) * 1000,
            mode: v[0].and_then(|m| Mode::from_u8(m as u8)),
            demand: v[1].unwrap_or(0.0),
            torque: v[2].unwrap_or(0.0),
            gyro: v[3].unwrap_or(0.0),
        });
    });
    if out.is_empty() {
        return Err(Error::Other(match missing {
            Some(m) => format!(
                "the session's test channel does not carry {} (needed: the {axis} speed demand, \
                 torque command and gyro rate)",
                m.join(", ")
            ),
            None => "the session holds no telemetry".into(),
        }));
    }
    Ok((out, decoded.integrity))
}

/// RMS and worst error as % of the peak recorded rate over the frames `idx` (at least 1 % of the
/// session's peak `floor`, so a stretch at rest is not divided by its noise).
fn figures(frames: &[Frame], simulated: &[f64], idx: &[usize], floor: f64) -> (f64, f64) {
    let peak = idx
        .iter()
        .map(|&k| frames[k].gyro.abs())
        .fold(0.01 * floor, f64::max);
    let (mut sq, mut worst) = (0.0, 0.0f64);
    for &k in idx {
        let e = simulated[k] - frames[k].gyro;
        sq += e * e;
        worst = worst.max(e.abs());
    }
    let rms = (sq / idx.len().max(1) as f64).sqrt();
    let scale = if peak > 0.0 { 100.0 / peak } else { 0.0 };
    (rms * scale, worst * scale)
}

/// The stretches: runs of one mode, and (`steps`) speed runs cut at each demand jump; every
/// stretch also ends at a gap, and where the frames after a gap stop or start being compared.
fn stretches(ctx: &Context<'_>, steps: bool) -> Vec<Stretch> {
    let (frames, simulated, floor) = (ctx.frames, ctx.simulated, ctx.floor);
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..=frames.len() {
        let cut = k == frames.len()
            || frames[k].mode != frames[start].mode
            || (steps
                && frames[k].mode == Some(Mode::Speed)
                && (frames[k].demand - frames[k - 1].demand).abs() > STEP_JUMP_RAD_S)
            || {
                let (a, b) = (&frames[k - 1], &frames[k]);
                b.time_us.saturating_sub(a.time_us).saturating_mul(2)
                    > a.period_us.max(b.period_us).saturating_mul(3)
            }
            || ctx.after_gap[k] != ctx.after_gap[start];
        if !cut {
            continue;
        }
        let idx: Vec<usize> = (start..k).collect();
        let mode = frames[start].mode;
        let replayed = matches!(mode, Some(Mode::Speed | Mode::Torque));
        let blind = ctx.after_gap[start].map(|g| &ctx.gaps[g]);
        let keep = if steps {
            mode == Some(Mode::Speed) && (idx.len() >= MIN_FRAMES || blind.is_some())
        } else {
            true
        };
        if keep {
            let compared = replayed && blind.is_none();
            let (rms_pct, worst_pct) = if compared {
                figures(frames, simulated, &idx, floor)
            } else {
                (0.0, 0.0)
            };
            out.push(Stretch {
                mode: mode.map_or("unknown".into(), |m| format!("{m:?}").to_lowercase()),
                from_s: frames[start].time_us as f64 * 1e-6,
                to_s: frames[k - 1].time_us as f64 * 1e-6,
                frames: idx.len(),
                demand_rad_s: steps.then(|| frames[k - 1].demand),
                peak_rad_s: idx
                    .iter()
                    .map(|&i| frames[i].gyro.abs())
                    .fold(0.0, f64::max),
                rms_pct,
                worst_pct,
                skipped: match (blind, replayed) {
                    (Some(g), true) => Some(format!(
                        "after a gap of {} frames ({:.3} s, {}) at {:.3}–{:.3} s across which the \
                         inputs changed: the replay cannot know them, not compared until it \
                         lines up again",
                        g.frames, g.seconds, g.cause, g.from_s, g.to_s
                    )),
                    (_, false) => Some(match mode {
                        Some(Mode::Off) => "axis off: not compared".into(),
                        _ => "not replayed: its inputs (position demand, tracker) are not among \
                              the speed and torque signals"
                            .into(),
                    }),
                    (None, true) => None,
                },
            });
        }
        start = k;
    }
    out
}
