//! The speed steps of a recorded session, found and measured as the live console does: a
//! `SetDemand` that changes the level, or a step generator, on an axis in speed mode arms a
//! [`StepCapture`] (same spec: demand `axis.speed_demand`, response `axis.gyro_rate`, 0.1 s
//! before, the console's capture length after, 2 s to find the step), placed where the
//! command was answered; the capture then finds the demand's departure and measures the
//! window (`analysis::step` metrics and ITSE) exactly as live.

use serde_json::Value;

use super::{LoadOptions, Review, ReviewCommand};
use crate::link::{Axis, AxisSignal, ParamId, SignalId};
use crate::store::{CaptureState, StepCapture, StepCaptureSpec, StepRecord, TelemetryStore};

/// Mode code of speed mode on the wire and in the `axis.mode` signal.
const SPEED_MODE: f64 = 2.0;
/// How long the live console waits for the demand to step, s.
const STEP_TIMEOUT_S: f64 = 2.0;

/// One speed step of the session.
#[derive(Debug, Clone, PartialEq)]
pub struct ReviewStep {
    pub axis: Axis,
    /// The command that made it (index into [`Review::commands`]).
    pub command: usize,
    /// Device time of the command, s.
    pub commanded_s: f64,
    pub label: String,
    /// The capture with its metrics, or why there is none.
    pub record: Result<StepRecord, String>,
    /// The parameter set in force (index into [`Review::param_sets`]).
    pub param_set: usize,
}

impl ReviewStep {
    /// The axis's parameters in force at the step.
    pub fn axis_params(&self, review: &Review) -> Vec<(ParamId, f64)> {
        review.param_sets[self.param_set]
            .params
            .iter()
            .filter(|(id, _)| id.axis_of() == Some(self.axis))
            .copied()
            .collect()
    }
}

/// The mode of `axis` at device time `t`: the last acknowledged `SetMode` before it, else
/// the `axis.mode` signal if the channel carried it.
fn mode_is_speed(review: &Review, modes: &[Option<bool>; 2], axis: Axis, t: f64) -> bool {
    if let Some(m) = modes[axis as usize] {
        return m;
    }
    let key = SignalId::axis(axis, AxisSignal::Mode).0;
    review
        .store
        .sample_near(key, t)
        .is_some_and(|(_, v)| v == SPEED_MODE)
}

/// The newest demand sample at or before `t` (the level before a command).
fn demand_before(store: &TelemetryStore, key: u8, t: f64) -> Option<f64> {
    let end = store.index_at_or_after(t + 1e-9 * t.abs().max(1.0));
    (store.first_index()..end)
        .rev()
        .take(50)
        .map(|n| store.value_at(key, n))
        .find(|v| !v.is_nan())
}

/// The level a command asks for, if it is a speed step: `(reference, label)`.
fn step_of(c: &ReviewCommand, axis: Axis, before: f64) -> Option<(f64, String)> {
    let cmd = &c.entry.command;
    match c.kind() {
        "SetDemand" => {
            let v = cmd.get("value").and_then(Value::as_f64)?;
            ((v - before).abs() > 1e-9)
                .then(|| (v, format!("{axis} speed step {before} to {v} rad/s")))
        }
        "SetGenerator" => {
            let g = cmd.get("generator")?;
            if g.get("kind").and_then(Value::as_str) != Some("step") {
                return None;
            }
            let a = g.get("amplitude").and_then(Value::as_f64)?;
            Some((before + a, format!("{axis} step generator {a:+} rad/s")))
        }
        _ => None,
    }
}

/// Every speed step of the session, in command order.
pub fn find_steps(review: &Review, options: &LoadOptions) -> Vec<ReviewStep> {
    let mut modes: [Option<bool>; 2] = [None, None];
    // The last acknowledged demand per axis: the level the console compares a new one with.
    let mut acked: [Option<f64>; 2] = [None, None];
    let mut out = Vec::new();
    for (i, c) in review.commands.iter().enumerate() {
        let Some(axis) = c.axis() else { continue };
        if !c.outcome.is_ack() {
            continue;
        }
        if c.kind() == "SetMode" {
            modes[axis as usize] = c
                .entry
                .command
                .get("mode")
                .and_then(Value::as_str)
                .map(|m| m == "Speed");
            continue;
        }
        if !matches!(c.kind(), "SetDemand" | "SetGenerator") {
            continue;
        }
        let demand = SignalId::axis(axis, AxisSignal::SpeedDemand).0;
        // Else the stored level (f32) before the command, as a session may start mid-run.
        let before = acked[axis as usize]
            .or_else(|| demand_before(&review.store, demand, c.device_s))
            .unwrap_or(0.0);
        if c.kind() == "SetDemand" {
            acked[axis as usize] = c.entry.command.get("value").and_then(Value::as_f64);
        }
        if !mode_is_speed(review, &modes, axis, c.device_s) {
            continue;
        }
        let Some((reference, label)) = step_of(c, axis, before) else {
            continue;
        };
        let spec = StepCaptureSpec {
            label: label.clone(),
            demand,
            response: SignalId::axis(axis, AxisSignal::GyroRate).0,
            reference,
            commanded_at_s: c.device_s,
            pre_s: options.step_pre_s,
            duration_s: options.step_duration_s,
            timeout_s: STEP_TIMEOUT_S,
        };
        let mut cap = StepCapture::arm_at(spec, &review.store);
        let record = match cap.poll(&review.store).clone() {
            CaptureState::Done(r) => Ok(*r),
            CaptureState::Failed(why) => Err(why),
            CaptureState::Recording { step_time_s } => Err(format!(
                "the recording ends {:.3} s after the step at {step_time_s:.3} s, before the \
                 {} s capture window closes",
                review.store.newest_time().unwrap_or(step_time_s) - step_time_s,
                options.step_duration_s
            )),
            CaptureState::Waiting => Err("no telemetry after the command".into()),
        };
        out.push(ReviewStep {
            axis,
            command: i,
            commanded_s: c.device_s,
            label,
            record,
            param_set: review.param_set_at(c.device_s),
        });
    }
    out
}
