//! Demand generators of the servo unit: step, ramp and sine offsets added to an axis's demand,
//! the stepped-sine frequency sweep (thesis tables 4.1/4.2) and the periodic multisine
//! (`analysis::multisine`), each with its progress; [`Excitation`] is whichever of the two runs.

use serde::{Deserialize, Serialize};

use crate::analysis::multisine::{MultisinePlan, MultisineSchedule};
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

/// A multisine being run, one sample per servo tick: the firmware plays one stored period
/// (the first faded in), O(1) per tick.
#[derive(Debug, Clone)]
pub struct MultisineRun {
    schedule: MultisineSchedule,
    pub sweep_loop: SweepLoop,
    k: u64,
}

/// Where a running multisine is: period `period` of `transient_periods + periods`, counted from
/// 0 (the first `transient_periods` are discarded by the estimator).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MultisineProgress {
    /// The period the next sample belongs to (the last one once the excitation is over).
    pub period: u32,
    pub transient_periods: u32,
    /// Analysed periods.
    pub periods: u32,
    /// Fraction of the samples done, in [0, 1].
    pub fraction: f64,
    pub remaining_s: f64,
}

impl MultisineRun {
    /// Schedules `plan` at the servo period `ts` (the plan is validated: nothing invalid runs).
    pub fn new(plan: &MultisinePlan, sweep_loop: SweepLoop, ts: f64) -> Result<Self> {
        Ok(Self {
            schedule: plan.schedule(ts)?,
            sweep_loop,
            k: 0,
        })
    }

    /// The schedule (for the FRF estimator).
    pub fn schedule(&self) -> &MultisineSchedule {
        &self.schedule
    }

    /// The next sample: (the fundamental, 1/period, in Hz; value), or `None` when it is over.
    pub fn next_sample(&mut self) -> Option<(f64, f64)> {
        let v = self.schedule.value_at_sample(self.k)?;
        self.k += 1;
        Some((self.schedule.fundamental_hz(), v))
    }

    /// Progress so far.
    pub fn progress(&self) -> MultisineProgress {
        let total = self.schedule.total_samples();
        let last = self.schedule.total_periods().saturating_sub(1);
        MultisineProgress {
            period: ((self.k / self.schedule.period_samples()) as u32).min(last),
            transient_periods: self.schedule.plan().transient_periods,
            periods: self.schedule.plan().periods,
            fraction: self.k as f64 / total as f64,
            remaining_s: (total - self.k.min(total)) as f64 * self.schedule.sample_period(),
        }
    }

    /// Whether every sample has been emitted.
    pub fn is_done(&self) -> bool {
        self.k >= self.schedule.total_samples()
    }
}

/// The excitation an axis runs: a stepped sine or a multisine (one at a time per axis).
#[derive(Debug, Clone)]
pub enum Excitation {
    Stepped(SweepRun),
    Multisine(MultisineRun),
}

impl Excitation {
    /// Where the excitation enters the loop.
    pub fn sweep_loop(&self) -> SweepLoop {
        match self {
            Excitation::Stepped(r) => r.sweep_loop,
            Excitation::Multisine(r) => r.sweep_loop,
        }
    }

    /// The next sample: (frequency Hz — the step's, or a multisine's fundamental; value).
    pub fn next_sample(&mut self) -> Option<(f64, f64)> {
        match self {
            Excitation::Stepped(r) => r.next_sample(),
            Excitation::Multisine(r) => r.next_sample(),
        }
    }

    /// Whether every sample has been emitted.
    pub fn is_done(&self) -> bool {
        match self {
            Excitation::Stepped(r) => r.is_done(),
            Excitation::Multisine(r) => r.is_done(),
        }
    }

    /// Duration of the whole excitation (s).
    pub fn duration_s(&self) -> f64 {
        match self {
            Excitation::Stepped(r) => r.schedule().duration_s(),
            Excitation::Multisine(r) => r.schedule().duration_s(),
        }
    }

    /// Progress in the stepped sweep's terms; a multisine's steps are its periods (all of
    /// them, transient first), its frequency the fundamental.
    pub fn progress(&self) -> SweepProgress {
        match self {
            Excitation::Stepped(r) => r.progress(),
            Excitation::Multisine(r) => {
                let p = r.progress();
                SweepProgress {
                    f_hz: r.schedule().fundamental_hz(),
                    step_index: p.period as usize,
                    steps: (p.transient_periods + p.periods) as usize,
                    fraction: p.fraction,
                    remaining_s: p.remaining_s,
                }
            }
        }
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

    #[test]
    fn multisine_run_plays_its_schedule_and_counts_periods() {
        let plan = MultisinePlan {
            start_hz: 10.0,
            end_hz: 50.0,
            step_hz: 5.0,
            amplitude: 2.0,
            periods: 3,
            transient_periods: 1,
        };
        let mut run =
            Excitation::Multisine(MultisineRun::new(&plan, SweepLoop::OpenTorque, 1e-3).unwrap());
        let Excitation::Multisine(m) = &run else {
            unreachable!()
        };
        let schedule = m.schedule().clone();
        assert_eq!(run.duration_s(), 0.8);
        let mut periods_seen = vec![run.progress().step_index];
        let mut k = 0;
        while let Some((f, v)) = run.next_sample() {
            assert_eq!((f, Some(v)), (5.0, schedule.value_at_sample(k)));
            k += 1;
            let p = run.progress().step_index;
            if periods_seen.last() != Some(&p) {
                periods_seen.push(p);
            }
        }
        assert_eq!(k, 800);
        assert_eq!(periods_seen, [0, 1, 2, 3]);
        let p = run.progress();
        assert!(run.is_done() && p.fraction == 1.0 && p.steps == 4 && p.remaining_s == 0.0);
        assert!(
            MultisineRun::new(
                &MultisinePlan { periods: 1, ..plan },
                SweepLoop::OpenTorque,
                1e-3
            )
            .is_err()
        );
    }
}
