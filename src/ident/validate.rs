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

use serde::Serialize;

use crate::axis::Axis;
use crate::error::{Error, Result};
use crate::link::params::ParamId;
use crate::link::server::DeviceBackend;
use crate::link::signals::{AxisSignal, SignalId};
use crate::link::{Command, Mode, TelemetrySample};
use crate::plant::AxisModel;
use crate::session::{SessionReader, StreamDecoder};
use crate::sim::device::SimDevice;
use crate::sim::unit::UnitConfig;

/// A demand change larger than this in one tick starts a new step (rad/s).
const STEP_JUMP_RAD_S: f64 = 1e-3;
/// Shortest stretch worth a figure (frames).
const MIN_FRAMES: usize = 50;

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

/// The validation's figures (what `gimbal-bench validate --json` prints).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Validation {
    pub axis: Axis,
    pub frames: usize,
    /// Over every replayed frame.
    pub rms_pct: f64,
    pub worst_pct: f64,
    pub segments: Vec<Stretch>,
    pub steps: Vec<Stretch>,
}

/// One decoded frame with what the replay needs of it.
struct Frame {
    host_us: u64,
    time_us: u64,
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
    let frames = frames(reader, axis)?;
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
        // Lost frames: the unit ran on; tick once per millisecond of device time.
        let ticks = last_time.map_or(1, |t: u64| {
            ((f.time_us.saturating_sub(t) + 500) / 1000).max(1)
        });
        for _ in 0..ticks {
            dev.tick();
        }
        last_time = Some(f.time_us);
        simulated.push(dev.signal(gyro_id));
    }
    let floor = frames.iter().map(|f| f.gyro.abs()).fold(0.0, f64::max);
    let segments = stretches(&frames, &simulated, false, floor);
    let steps = stretches(&frames, &simulated, true, floor);
    let replayed: Vec<usize> = (0..frames.len())
        .filter(|&k| matches!(frames[k].mode, Some(Mode::Speed | Mode::Torque)))
        .collect();
    if replayed.is_empty() {
        return Err(Error::Other(format!(
            "the session has no {axis} frames in speed or torque mode to replay"
        )));
    }
    let whole = figures(&frames, &simulated, &replayed, floor);
    Ok(Validation {
        axis,
        frames: frames.len(),
        rms_pct: whole.0,
        worst_pct: whole.1,
        segments,
        steps,
    })
}

fn command(dev: &mut SimDevice, cmd: Command) -> Result<()> {
    dev.handle(&cmd)
        .map(|_| ())
        .map_err(|n| Error::Other(format!("the simulator refused {cmd:?}: {}", n.reason)))
}

/// Every frame of the session, with its chunk's host time, for the axis's four signals.
fn frames(reader: &SessionReader, axis: Axis) -> Result<Vec<Frame>> {
    let ids = [
        AxisSignal::Mode,
        AxisSignal::SpeedDemand,
        AxisSignal::TorqueCommand,
        AxisSignal::GyroRate,
    ]
    .map(|s| SignalId::axis(axis, s));
    let mut d = StreamDecoder::with_layouts(&reader.manifest.known_layouts());
    let mut out = Vec::new();
    let mut missing: Option<Vec<String>> = None;
    for (host_us, bytes) in reader.chunks() {
        d.feed(bytes, |s: &TelemetrySample| {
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
                mode: v[0].and_then(|m| Mode::from_u8(m as u8)),
                demand: v[1].unwrap_or(0.0),
                torque: v[2].unwrap_or(0.0),
                gyro: v[3].unwrap_or(0.0),
            });
        });
    }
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
    Ok(out)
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

/// The stretches: runs of one mode, and (`steps`) speed runs cut at each demand jump.
fn stretches(frames: &[Frame], simulated: &[f64], steps: bool, floor: f64) -> Vec<Stretch> {
    let mut out = Vec::new();
    let mut start = 0;
    for k in 1..=frames.len() {
        let cut = k == frames.len()
            || frames[k].mode != frames[start].mode
            || (steps
                && frames[k].mode == Some(Mode::Speed)
                && (frames[k].demand - frames[k - 1].demand).abs() > STEP_JUMP_RAD_S);
        if !cut {
            continue;
        }
        let idx: Vec<usize> = (start..k).collect();
        let mode = frames[start].mode;
        let replayed = matches!(mode, Some(Mode::Speed | Mode::Torque));
        let keep = if steps {
            mode == Some(Mode::Speed) && idx.len() >= MIN_FRAMES
        } else {
            true
        };
        if keep {
            let (rms_pct, worst_pct) = if replayed {
                figures(frames, simulated, &idx, floor)
            } else {
                (f64::NAN, f64::NAN)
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
                rms_pct: if replayed { rms_pct } else { 0.0 },
                worst_pct: if replayed { worst_pct } else { 0.0 },
                skipped: (!replayed).then(|| match mode {
                    Some(Mode::Off) => "axis off: not compared".into(),
                    _ => "not replayed: its inputs (position demand, tracker) are not among the \
                          speed and torque signals"
                        .into(),
                }),
            });
        }
        start = k;
    }
    out
}
