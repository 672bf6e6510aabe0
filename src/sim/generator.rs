//! Demand generators of the servo unit: step, ramp and sine offsets added to an axis's demand,
//! and the stepped-sine frequency sweep (thesis tables 4.1/4.2) with its progress.

use serde::{Deserialize, Serialize};

use crate::analysis::sweep::{SweepPlan, SweepSchedule};
use crate::error::{Error, Result, check_positive, check_range};

/// A generator added to the demand of the axis's current mode (its unit: Nm in torque mode,
/// rad/s in speed mode, rad in position mode).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Generator {
    /// A step of `amplitude` at the generator's start.
    Step { amplitude: f64 },
    /// A ramp of `rate` per second from the generator's start, held at `limit` (magnitude).
    Ramp { rate: f64, limit: f64 },
    /// A sine of `amplitude` at `freq_hz`, starting at zero phase.
    Sine { amplitude: f64, freq_hz: f64 },
}

impl Generator {
    /// Checks the generator's fields.
    pub fn validate(&self) -> Result<()> {
        match *self {
            Generator::Step { amplitude } => {
                check_range("step.amplitude", amplitude, -1e6, 1e6).map(|_| ())
            }
            Generator::Ramp { rate, limit } => {
                check_range("ramp.rate", rate, -1e6, 1e6)?;
                check_positive("ramp.limit", limit).map(|_| ())
            }
            Generator::Sine { amplitude, freq_hz } => {
                check_range("sine.amplitude", amplitude, -1e6, 1e6)?;
                check_range("sine.freq_hz", freq_hz, 1e-3, 500.0).map(|_| ())
            }
        }
    }

    /// The offset `t` seconds after the generator started.
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Generator::Step { amplitude } => amplitude,
            Generator::Ramp { rate, limit } => (rate * t).clamp(-limit, limit),
            Generator::Sine { amplitude, freq_hz } => {
                amplitude * (std::f64::consts::TAU * freq_hz * t).sin()
            }
        }
    }
}

/// Where the sweep sine enters the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SweepLoop {
    /// Added to the torque command with the speed loop open (the thesis's identification).
    OpenTorque,
    /// Added to the speed demand with the speed loop closed (amplitude in rad/s).
    ClosedSpeed,
}

/// A sweep being run, one sample per servo tick.
#[derive(Debug, Clone)]
pub struct SweepRun {
    schedule: SweepSchedule,
    pub sweep_loop: SweepLoop,
    k: u64,
}

/// Where a running sweep is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepProgress {
    pub f_hz: f64,
    pub step_index: usize,
    pub steps: usize,
    /// Fraction of the sweep's samples done, in [0, 1].
    pub fraction: f64,
    pub remaining_s: f64,
}

impl SweepRun {
    /// Schedules `plan` at the servo period `ts`.
    pub fn new(plan: &SweepPlan, sweep_loop: SweepLoop, ts: f64) -> Result<Self> {
        let schedule = plan.schedule(ts)?;
        if schedule.total_samples() == 0 {
            return Err(Error::param(
                "sweep",
                "an empty schedule",
                "at least one frequency step",
            ));
        }
        Ok(Self {
            schedule,
            sweep_loop,
            k: 0,
        })
    }

    /// The schedule (for the FRF estimator).
    pub fn schedule(&self) -> &SweepSchedule {
        &self.schedule
    }

    /// The next sample: (frequency Hz, value), or `None` when the sweep is over.
    pub fn next_sample(&mut self) -> Option<(f64, f64)> {
        let v = self.schedule.value_at_sample(self.k)?;
        self.k += 1;
        Some(v)
    }

    /// Progress so far.
    pub fn progress(&self) -> SweepProgress {
        let total = self.schedule.total_samples();
        let step = self
            .schedule
            .step_at_sample(self.k.min(total.saturating_sub(1)));
        SweepProgress {
            f_hz: step.map(|s| s.f_hz).unwrap_or(0.0),
            step_index: step.map(|s| s.index).unwrap_or(0),
            steps: self.schedule.steps().len(),
            fraction: self.k as f64 / total as f64,
            remaining_s: (total - self.k.min(total)) as f64 * self.schedule.sample_period(),
        }
    }

    /// Whether every sample has been emitted.
    pub fn is_done(&self) -> bool {
        self.k >= self.schedule.total_samples()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generators_and_sweep_progress() {
        assert_eq!(Generator::Step { amplitude: 2.0 }.value(5.0), 2.0);
        assert_eq!(
            Generator::Ramp {
                rate: 3.0,
                limit: 4.0
            }
            .value(1.0),
            3.0
        );
        assert_eq!(
            Generator::Ramp {
                rate: -3.0,
                limit: 4.0
            }
            .value(2.0),
            -4.0
        );
        assert!(
            (Generator::Sine {
                amplitude: 1.0,
                freq_hz: 0.25
            }
            .value(1.0)
                - 1.0)
                .abs()
                < 1e-12
        );
        assert!(
            Generator::Sine {
                amplitude: 1.0,
                freq_hz: 0.0
            }
            .validate()
            .is_err()
        );
        let plan = SweepPlan {
            start_hz: 10.0,
            end_hz: 20.0,
            step_hz: 5.0,
            cycles: 5,
            amplitude: 1.0,
            settle_cycles: 1,
        };
        let mut run = SweepRun::new(&plan, SweepLoop::OpenTorque, 1e-3).unwrap();
        // 10 Hz: 500 samples, 15 Hz: 334, 20 Hz: 250.
        let mut n = 0;
        while run.next_sample().is_some() {
            n += 1;
        }
        assert_eq!(n, 500 + 334 + 250);
        assert!(run.is_done() && run.progress().fraction == 1.0);
    }
}
