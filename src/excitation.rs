//! An excitation on a servo unit's axis — the stepped sine (`StartSweep`) or the periodic
//! multisine (`StartMultisine`) — and the two rules every front end shares about it:
//!
//! - **The preflight** ([`preflight`]): the plan valid and sample-exact at 1 kHz, a stepped
//!   sine's cycles within the u16 that `StartSweep` carries, the device's capabilities (sweeps,
//!   bit 7 for the multisine), and the amplitude — the largest sample — within the device's
//!   torque limit (open loop) or speed limit (closed speed loop), so the excitation never
//!   saturates. `gimbal-bench sweep` and the console's sweep panel both run it before sending.
//! - **Sample 0** ([`SampleZero`]): docs/protocol.md ("The multisine") defines it as the first
//!   telemetry frame after the start command's ACK whose status shows SWEEP_ACTIVE on the
//!   swept axis: the device applies a command between two ticks and answers at once, and sets
//!   the bit from the tick that plays sample 0 on (a device such as the device kit may start a
//!   tick or a few later). `session::sweeps` applies it from the ACK in the recorded stream; a
//!   live host (`sweep`, the console), which receives the ACK and the telemetry on separate
//!   channels, applies it from the moment it sends the start — the same frame, since the start
//!   is sent only to an axis not sweeping, so no frame before the ACK shows the bit.

use crate::analysis::multisine::{MultisinePlan, MultisineSchedule};
use crate::analysis::sweep::{SERVO_SAMPLE_PERIOD_S, SweepPlan, SweepSchedule};
use crate::link::{Axis, AxisParam, Capabilities, StatusFlags, SweepLoop};

/// What a recorded sweep played: the plan of its start command.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepExcitation {
    /// `StartSweep`: a stepped sine, with the settling allowance of `settle_from`.
    Stepped(SweepPlan),
    /// `StartMultisine`: a periodic multisine (transient and analysed periods from the command).
    Multisine(MultisinePlan),
}

impl SweepExcitation {
    /// `stepped` or `multisine`, as the CLI and JSON name it.
    pub fn name(&self) -> &'static str {
        match self {
            SweepExcitation::Stepped(_) => "stepped",
            SweepExcitation::Multisine(_) => "multisine",
        }
    }

    /// `sweep` or `multisine`, for messages.
    pub fn name_in_words(&self) -> &'static str {
        match self {
            SweepExcitation::Stepped(_) => "sweep",
            SweepExcitation::Multisine(_) => "multisine",
        }
    }

    /// The plan as JSON (a [`SweepPlan`] or a [`MultisinePlan`]).
    pub fn plan_json(&self) -> serde_json::Value {
        match self {
            SweepExcitation::Stepped(p) => serde_json::json!(p),
            SweepExcitation::Multisine(p) => serde_json::json!(p),
        }
    }

    /// The sample-exact schedule at the servo unit's 1 kHz.
    pub fn schedule(&self) -> crate::error::Result<RecordedSchedule> {
        Ok(match self {
            SweepExcitation::Stepped(p) => {
                RecordedSchedule::Stepped(p.schedule(SERVO_SAMPLE_PERIOD_S)?)
            }
            SweepExcitation::Multisine(p) => {
                RecordedSchedule::Multisine(p.schedule(SERVO_SAMPLE_PERIOD_S)?)
            }
        })
    }
}

/// The schedule of a recorded sweep, either kind.
#[derive(Debug, Clone)]
pub enum RecordedSchedule {
    Stepped(SweepSchedule),
    Multisine(MultisineSchedule),
}

impl RecordedSchedule {
    /// Samples of the whole excitation.
    pub fn total_samples(&self) -> u64 {
        match self {
            RecordedSchedule::Stepped(s) => s.total_samples(),
            RecordedSchedule::Multisine(s) => s.total_samples(),
        }
    }

    /// Duration of the whole excitation (s).
    pub fn duration_s(&self) -> f64 {
        match self {
            RecordedSchedule::Stepped(s) => s.duration_s(),
            RecordedSchedule::Multisine(s) => s.duration_s(),
        }
    }

    /// FRF points a complete record gives: the stepped sine's frequencies, the multisine's lines.
    pub fn points(&self) -> usize {
        match self {
            RecordedSchedule::Stepped(s) => s.steps().len(),
            RecordedSchedule::Multisine(s) => s.lines().len(),
        }
    }

    /// Sample k as the device reports it: (`sweep_frequency`, value) — the stepped sine's
    /// frequency, or a multisine's fundamental 1/period.
    pub fn value_at_sample(&self, k: u64) -> Option<(f64, f64)> {
        match self {
            RecordedSchedule::Stepped(s) => s.value_at_sample(k),
            RecordedSchedule::Multisine(s) => s.value_at_sample(k).map(|v| (s.fundamental_hz(), v)),
        }
    }

    /// Where sample k lies, in words: "12.5 Hz, frequency 31 of 781" or "period 3 of 7".
    pub fn position(&self, k: u64) -> String {
        match self {
            RecordedSchedule::Stepped(s) => {
                let (hz, step) = s.step_at_sample(k).map_or((0.0, 0), |s| (s.f_hz, s.index));
                format!("{hz} Hz, frequency {} of {}", step + 1, s.steps().len())
            }
            RecordedSchedule::Multisine(s) => format!(
                "period {} of {}",
                s.period_at_sample(k).map_or(0, |p| p + 1),
                s.total_periods()
            ),
        }
    }
}

/// The device parameter that bounds an excitation's amplitude in `sweep_loop`, with the
/// quantity's name and unit: the torque limit (Nm) open loop, the speed limit (rad/s) closed.
pub fn amplitude_limit(sweep_loop: SweepLoop) -> (AxisParam, &'static str, &'static str) {
    match sweep_loop {
        SweepLoop::OpenTorque => (AxisParam::TorqueLimit, "torque", "Nm"),
        SweepLoop::ClosedSpeed => (AxisParam::SpeedLimit, "speed", "rad/s"),
    }
}

/// What the preflight needs to know of the device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceFacts {
    /// The capabilities of its hello.
    pub capabilities: Capabilities,
    /// The value of the loop's [`amplitude_limit`] parameter it holds; `None` while not known
    /// (the amplitude is then not checked).
    pub limit: Option<f64>,
}

/// Why an excitation may not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreflightError {
    /// The plan itself is invalid (the error names the field and what is allowed).
    #[error("{0}")]
    Plan(crate::error::Error),
    /// More cycles per frequency than `StartSweep`'s u16 carries.
    #[error("invalid cycles = {0}: allowed at most 65535 (the StartSweep command carries a u16)")]
    Cycles(u32),
    /// The device's hello lacks the sweep capability.
    #[error("the device does not offer frequency sweeps (its hello lacks the sweep capability)")]
    NoSweeps,
    /// The device's hello lacks the multisine (capability bit 7).
    #[error(
        "the device does not offer the multisine (its hello lacks capability bit 7): choose \
         the stepped sine"
    )]
    NoMultisine,
    /// The amplitude exceeds the device's limit: the excitation would saturate.
    #[error(
        "invalid amplitude = {amplitude}: allowed at most the device's {axis}.{quantity}_limit = \
         {limit} {unit} (the {what} would saturate)"
    )]
    Amplitude {
        axis: Axis,
        amplitude: f64,
        limit: f64,
        quantity: &'static str,
        unit: &'static str,
        /// `sine`, or `multisine's peak` (a multisine's amplitude is its largest sample).
        what: &'static str,
    },
}

/// The checks of the plan alone (before any device is asked): valid, sample-exact at the
/// servo unit's 1 kHz, a stepped sine's cycles within `StartSweep`'s u16. Gives the schedule.
pub fn check_plan(excitation: &SweepExcitation) -> Result<RecordedSchedule, PreflightError> {
    if let SweepExcitation::Stepped(p) = excitation
        && p.cycles > u16::MAX as u32
    {
        return Err(PreflightError::Cycles(p.cycles));
    }
    excitation.schedule().map_err(PreflightError::Plan)
}

/// The whole preflight of `excitation` on `axis` in `sweep_loop` against the device
/// described by `device`: [`check_plan`], the capabilities, the amplitude against the limit.
pub fn preflight(
    axis: Axis,
    excitation: &SweepExcitation,
    sweep_loop: SweepLoop,
    device: &DeviceFacts,
) -> Result<RecordedSchedule, PreflightError> {
    let schedule = check_plan(excitation)?;
    if !device.capabilities.has(Capabilities::SWEEP) {
        return Err(PreflightError::NoSweeps);
    }
    if matches!(excitation, SweepExcitation::Multisine(_))
        && !device.capabilities.has(Capabilities::MULTISINE)
    {
        return Err(PreflightError::NoMultisine);
    }
    let (amplitude, what) = match excitation {
        SweepExcitation::Stepped(p) => (p.amplitude, "sine"),
        SweepExcitation::Multisine(p) => (p.amplitude, "multisine's peak"),
    };
    if let Some(limit) = device.limit
        && amplitude > limit
    {
        let (_, quantity, unit) = amplitude_limit(sweep_loop);
        return Err(PreflightError::Amplitude {
            axis,
            amplitude,
            limit,
            quantity,
            unit,
            what,
        });
    }
    Ok(schedule)
}

/// Finds sample 0 of an excitation in telemetry frames given in the order received (the rule
/// in the module's docs). Start it at the start's ACK (a recording) or when the start is sent
/// (a live host); feed it every frame from then on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleZero {
    axis: Axis,
    time_us: Option<u64>,
}

impl SampleZero {
    /// Looking for sample 0 of an excitation on `axis`.
    pub fn new(axis: Axis) -> Self {
        Self {
            axis,
            time_us: None,
        }
    }

    /// Whether a frame with `status` shows the excitation running on `axis`.
    pub fn shows_running(axis: Axis, status: StatusFlags) -> bool {
        status.axis_has(axis, StatusFlags::SWEEP_ACTIVE)
    }

    /// Feeds the next frame; true when it is sample 0 (once: later frames are not).
    pub fn is_sample_zero(&mut self, time_us: u64, status: StatusFlags) -> bool {
        if self.time_us.is_none() && Self::shows_running(self.axis, status) {
            self.time_us = Some(time_us);
            return true;
        }
        false
    }

    /// Device time of sample 0 (µs), once seen.
    pub fn time_us(&self) -> Option<u64> {
        self.time_us
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facts(capabilities: u32, limit: Option<f64>) -> DeviceFacts {
        DeviceFacts {
            capabilities: Capabilities(capabilities),
            limit,
        }
    }

    #[test]
    fn the_preflight_checks_plan_capabilities_and_amplitude() {
        let plan = SweepPlan::traverse();
        let stepped = SweepExcitation::Stepped(plan.clone());
        let all = Capabilities::SWEEP | Capabilities::MULTISINE;
        let l = SweepLoop::OpenTorque;
        let s = preflight(Axis::Traverse, &stepped, l, &facts(all, Some(10.0))).unwrap();
        assert_eq!(
            s.points(),
            plan.schedule(SERVO_SAMPLE_PERIOD_S).unwrap().steps().len()
        );
        assert_eq!(
            preflight(Axis::Traverse, &stepped, l, &facts(0, None)).unwrap_err(),
            PreflightError::NoSweeps
        );
        let e = preflight(Axis::Traverse, &stepped, l, &facts(all, Some(1.0))).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "invalid amplitude = {}: allowed at most the device's traverse.torque_limit = 1 \
                 Nm (the sine would saturate)",
                plan.amplitude
            )
        );
        // Not known yet: not checked.
        assert!(preflight(Axis::Traverse, &stepped, l, &facts(all, None)).is_ok());
        let ms = SweepExcitation::Multisine(MultisinePlan {
            start_hz: 20.0,
            end_hz: 60.0,
            step_hz: 1.0,
            amplitude: 1.0,
            periods: 3,
            transient_periods: 1,
        });
        assert_eq!(
            preflight(Axis::Elevation, &ms, l, &facts(Capabilities::SWEEP, None)).unwrap_err(),
            PreflightError::NoMultisine
        );
        let many = SweepExcitation::Stepped(SweepPlan {
            cycles: 70_000,
            ..plan
        });
        assert_eq!(
            check_plan(&many).unwrap_err(),
            PreflightError::Cycles(70_000)
        );
    }

    #[test]
    fn sample_zero_is_the_first_frame_showing_the_axis_sweeping() {
        let on = StatusFlags(StatusFlags::axis(
            Axis::Elevation,
            StatusFlags::SWEEP_ACTIVE,
        ));
        let other = StatusFlags(StatusFlags::axis(Axis::Traverse, StatusFlags::SWEEP_ACTIVE));
        let mut z = SampleZero::new(Axis::Elevation);
        assert!(!z.is_sample_zero(1000, StatusFlags(0)));
        assert!(!z.is_sample_zero(2000, other));
        assert!(z.is_sample_zero(3000, on));
        assert!(!z.is_sample_zero(4000, on));
        assert_eq!(z.time_us(), Some(3000));
    }
}
