//! The stepped-sine frequency sweep (thesis 4.3, tables 4.1 and 4.2): the plan a user edits, and
//! its sample-exact schedule that a 1 kHz generator follows and the FRF estimator reads back.
//!
//! # Schedule and rounding
//! The sweep visits `start_hz, start_hz + step_hz, …` up to the last value `≤ end_hz` (computed as
//! `start_hz + i · step_hz`, never by accumulation; a tolerance of 1e-9 steps lets an end that is
//! on the grid be reached despite rounding). At each frequency `f` the generator emits
//! `amplitude · sin(2π f j ts)` for `j = 0 .. n − 1`, where
//! `n = ceil(cycles / (f · ts))` samples (again with a 1e-9 tolerance, so an exact integer number of
//! samples is not bumped by one): every step starts at zero phase on a sample boundary and lasts an
//! integer number of samples covering at least `cycles` full periods. The first
//! `ceil(settle_cycles / (f · ts))` samples of a step are the settling part that the FRF estimator
//! skips; the rest is its analysis window.
//!
//! The thesis does not state a settling allowance; `settle_cycles = 5` (of the 25 cycles) is
//! gimbal-bench's default, enough for the closed torque loop (200–300 Hz bandwidth) and the
//! bi-quad resonances to settle at the frequencies swept.
//!
//! # Example: driving a 1 kHz simulation and reading the FRF back
//! ```
//! use gimbal_bench::analysis::{SweepPlan, estimate_frf};
//! let schedule = SweepPlan::elevation().schedule(1e-3)?;
//! // The generator yields one torque sample per 1 ms tick, O(1) each.
//! let torque: Vec<f64> = schedule.generator().map(|s| s.value).collect();
//! // Stand-in plant: the rate is the torque delayed by 4 samples, halved.
//! let rate: Vec<f64> = (0..torque.len()).map(|k| if k >= 4 { 0.5 * torque[k - 4] } else { 0.0 }).collect();
//! let frf = estimate_frf(&schedule, &torque, &rate)?;
//! assert_eq!(frf.len(), 761); // 10–200 Hz in 0.25 Hz steps
//! assert!((frf[0].mag_db - 20.0 * 0.5f64.log10()).abs() < 1e-9);
//! assert!((frf[0].phase_deg + 360.0 * 10.0 * 4e-3).abs() < 1e-6); // −14.4° at 10 Hz
//! # Ok::<(), gimbal_bench::Error>(())
//! ```

use crate::error::{Error, Result, check_positive};
use std::borrow::Cow;

/// Sample period of the servo unit's loops and of the test channel (1 kHz), in seconds
/// ([`crate::unit::TS`]).
pub const SERVO_SAMPLE_PERIOD_S: f64 = crate::unit::TS;

/// Largest number of frequency steps a plan may have (guards against a tiny `step_hz`).
pub const MAX_SWEEP_STEPS: usize = 100_000;

/// Largest number of samples a sweep may have (2^40: about 35 years at 1 kHz; guards overflow).
pub const MAX_SWEEP_SAMPLES: u64 = 1 << 40;

/// Tolerance (in steps or in samples) that keeps exact grid values from being lost to rounding.
const GRID_TOL: f64 = 1e-9;

/// A stepped-sine sweep plan: which frequencies, how many cycles each, how large.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepPlan {
    /// First frequency (Hz), > 0.
    pub start_hz: f64,
    /// Last frequency (Hz), > `start_hz` and below the Nyquist frequency.
    pub end_hz: f64,
    /// Frequency increment (Hz), > 0.
    pub step_hz: f64,
    /// Full sine periods applied at each frequency, ≥ 1.
    pub cycles: u32,
    /// Sine amplitude (Nm for a torque sweep), > 0.
    pub amplitude: f64,
    /// Leading periods of each step that the FRF estimator discards (transient), < `cycles`.
    pub settle_cycles: u32,
}

/// Default settling allowance (periods per step) used by the axis presets.
pub const DEFAULT_SETTLE_CYCLES: u32 = 5;

/// Fewest samples in a step's analysis window: the sine fit has four parameters, and the
/// coherence needs residual degrees of freedom to mean anything.
pub const MIN_WINDOW_SAMPLES: usize = 12;

impl SweepPlan {
    /// Traverse-axis sweep of table 4.1: 5–200 Hz, 0.25 Hz steps, 25 cycles, 7.5 Nm.
    pub fn traverse() -> Self {
        Self {
            start_hz: 5.0,
            end_hz: 200.0,
            step_hz: 0.25,
            cycles: 25,
            amplitude: 7.5,
            settle_cycles: DEFAULT_SETTLE_CYCLES,
        }
    }

    /// Elevation-axis sweep of table 4.2: 10–200 Hz, 0.25 Hz steps, 25 cycles, 2.5 Nm.
    pub fn elevation() -> Self {
        Self {
            start_hz: 10.0,
            end_hz: 200.0,
            step_hz: 0.25,
            cycles: 25,
            amplitude: 2.5,
            settle_cycles: DEFAULT_SETTLE_CYCLES,
        }
    }

    /// The preset for an axis named `"traverse"` (or `"yaw"`) or `"elevation"` (or `"pitch"`),
    /// case-insensitive.
    pub fn for_axis(name: &str) -> Result<Self> {
        match name.trim().to_ascii_lowercase().as_str() {
            "traverse" | "yaw" => Ok(Self::traverse()),
            "elevation" | "pitch" => Ok(Self::elevation()),
            _ => Err(Error::param(
                "axis",
                format!("{name:?}"),
                "\"traverse\" (or \"yaw\") or \"elevation\" (or \"pitch\")",
            )),
        }
    }

    /// Validates the plan for the servo unit's 1 kHz rate.
    pub fn validate(&self) -> Result<()> {
        self.validate_for(SERVO_SAMPLE_PERIOD_S)
    }

    /// Validates the plan for a generator running at sample period `ts` (s).
    pub fn validate_for(&self, ts: f64) -> Result<()> {
        check_band(self.start_hz, self.end_hz, self.step_hz, ts)?;
        let steps = (self.end_hz - self.start_hz) / self.step_hz;
        if steps + 1.0 > MAX_SWEEP_STEPS as f64 {
            return Err(Error::param(
                "step_hz",
                self.step_hz,
                format!(
                    "a step giving at most {MAX_SWEEP_STEPS} frequencies between {} and {} Hz",
                    self.start_hz, self.end_hz
                ),
            ));
        }
        if self.cycles < 1 {
            return Err(Error::param("cycles", self.cycles, "an integer ≥ 1"));
        }
        if self.settle_cycles >= self.cycles {
            return Err(Error::param(
                "settle_cycles",
                self.settle_cycles,
                format!("an integer below cycles = {}", self.cycles),
            ));
        }
        check_positive("amplitude", self.amplitude)?;
        // The estimator fits four parameters (offset, slope, cos, sin) to each step's window
        // after the settling cycles: a window of fewer samples than MIN_WINDOW_SAMPLES fits any
        // data exactly (coherence 1) and says nothing. The shortest window is the last step's.
        let window = f64::from(self.cycles - self.settle_cycles) / (self.end_hz * ts);
        if window < MIN_WINDOW_SAMPLES as f64 {
            return Err(Error::param(
                "cycles",
                format!(
                    "{} ({} after settling)",
                    self.cycles,
                    self.cycles - self.settle_cycles
                ),
                format!(
                    "enough cycles after settling for {MIN_WINDOW_SAMPLES} samples at end_hz = {} \
                     Hz (at least {})",
                    self.end_hz,
                    (MIN_WINDOW_SAMPLES as f64 * self.end_hz * ts).ceil() as u32
                        + self.settle_cycles
                ),
            ));
        }
        Ok(())
    }

    /// The frequencies visited (Hz), in order. Errors if the plan is invalid at 1 kHz.
    pub fn frequencies(&self) -> Result<Vec<f64>> {
        self.validate()?;
        Ok(self.grid())
    }

    /// Duration of the sampled sweep at the servo unit's 1 kHz rate (s), rounding included.
    pub fn duration_s(&self) -> Result<f64> {
        Ok(self.schedule(SERVO_SAMPLE_PERIOD_S)?.duration_s())
    }

    /// The sample-exact schedule at sample period `ts` (s). See the module docs for rounding.
    pub fn schedule(&self, ts: f64) -> Result<SweepSchedule> {
        self.validate_for(ts)?;
        let mut steps = Vec::new();
        let mut start = 0u64;
        for (index, f_hz) in self.grid().into_iter().enumerate() {
            let n = samples_for(self.cycles, f_hz, ts);
            let settle = samples_for(self.settle_cycles, f_hz, ts);
            steps.push(SweepStep {
                index,
                f_hz,
                start_sample: start,
                n_samples: n,
                settle_samples: settle,
            });
            start = start
                .checked_add(n)
                .filter(|&e| e <= MAX_SWEEP_SAMPLES)
                .ok_or_else(|| {
                    Error::param(
                        "sweep length",
                        format!("over {MAX_SWEEP_SAMPLES} samples"),
                        "at most that many (lower cycles or raise start_hz)",
                    )
                })?;
        }
        Ok(SweepSchedule {
            plan: self.clone(),
            ts,
            steps,
            total_samples: start,
        })
    }

    /// Frequency grid of a validated plan.
    fn grid(&self) -> Vec<f64> {
        let n = ((self.end_hz - self.start_hz) / self.step_hz + GRID_TOL).floor() as usize;
        (0..=n)
            .map(|i| self.start_hz + i as f64 * self.step_hz)
            .collect()
    }
}

/// Samples covering at least `cycles` periods of `f_hz` at `ts` (tolerant of rounding).
/// Saturates at `u64::MAX` for absurd inputs, which the schedule's length check then rejects.
fn samples_for(cycles: u32, f_hz: f64, ts: f64) -> u64 {
    (cycles as f64 / (f_hz * ts) - GRID_TOL).ceil().max(0.0) as u64
}

/// One frequency of a scheduled sweep.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepStep {
    /// Position in the sweep (0 for the first frequency).
    pub index: usize,
    /// Frequency (Hz).
    pub f_hz: f64,
    /// Index of the step's first sample in the whole sweep.
    pub start_sample: u64,
    /// Samples in the step (≥ `cycles` periods).
    pub n_samples: u64,
    /// Leading samples of the step that the FRF estimator skips (≥ `settle_cycles` periods).
    pub settle_samples: u64,
}

impl SweepStep {
    /// One past the step's last sample in the whole sweep.
    pub fn end_sample(&self) -> u64 {
        self.start_sample + self.n_samples
    }
}

/// A sweep plan resolved to whole samples at one sample period.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SweepSchedule {
    plan: SweepPlan,
    ts: f64,
    steps: Vec<SweepStep>,
    total_samples: u64,
}

impl SweepSchedule {
    /// The plan this schedule was built from.
    pub fn plan(&self) -> &SweepPlan {
        &self.plan
    }

    /// Sample period (s).
    pub fn sample_period(&self) -> f64 {
        self.ts
    }

    /// The frequency steps in order.
    pub fn steps(&self) -> &[SweepStep] {
        &self.steps
    }

    /// Samples in the whole sweep.
    pub fn total_samples(&self) -> u64 {
        self.total_samples
    }

    /// Duration of the whole sweep (s): `total_samples · ts`.
    pub fn duration_s(&self) -> f64 {
        self.total_samples as f64 * self.ts
    }

    /// The step that sample `k` belongs to (binary search, O(log steps)); `None` past the end.
    pub fn step_at_sample(&self, k: u64) -> Option<&SweepStep> {
        let i = self.steps.partition_point(|s| s.end_sample() <= k);
        self.steps.get(i)
    }

    /// Frequency (Hz) and generator output at sample `k`; `None` past the end of the sweep.
    pub fn value_at_sample(&self, k: u64) -> Option<(f64, f64)> {
        let step = self.step_at_sample(k)?;
        let j = k - step.start_sample;
        Some((step.f_hz, self.value_in_step(step, j)))
    }

    /// Frequency (Hz) and generator output at time `t` (s since the sweep started), taken at the
    /// nearest sample `round(t / ts)`; `None` before the start, past the end or for a NaN time.
    pub fn value_at(&self, t: f64) -> Option<(f64, f64)> {
        let k = (t / self.ts).round();
        if !(k >= 0.0 && k < self.total_samples as f64) {
            return None;
        }
        self.value_at_sample(k as u64)
    }

    /// A generator yielding every sample of the sweep in order with O(1) work per sample.
    pub fn generator(&self) -> SweepGenerator<'_> {
        SweepGenerator {
            schedule: Cow::Borrowed(self),
            step: 0,
            j: 0,
        }
    }

    /// The same generator owning its schedule, for a simulator that keeps it across ticks.
    pub fn into_generator(self) -> SweepGenerator<'static> {
        SweepGenerator {
            schedule: Cow::Owned(self),
            step: 0,
            j: 0,
        }
    }

    /// `amplitude · sin(2π f j ts)`, computed from the in-step index (no phase accumulation).
    fn value_in_step(&self, step: &SweepStep, j: u64) -> f64 {
        let phase = std::f64::consts::TAU * step.f_hz * (j as f64 * self.ts);
        self.plan.amplitude * phase.sin()
    }
}

/// One sample from a [`SweepGenerator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepSample {
    /// Index of the frequency step.
    pub step_index: usize,
    /// Frequency of the step (Hz).
    pub f_hz: f64,
    /// Generator output (units of the plan's amplitude).
    pub value: f64,
}

/// Iterator over the samples of a [`SweepSchedule`], one per call, O(1) each; ends with the sweep.
/// Borrows its schedule ([`SweepSchedule::generator`]) or owns it
/// ([`SweepSchedule::into_generator`]).
#[derive(Debug, Clone)]
pub struct SweepGenerator<'a> {
    schedule: Cow<'a, SweepSchedule>,
    step: usize,
    j: u64,
}

impl SweepGenerator<'_> {
    /// The schedule being followed.
    pub fn schedule(&self) -> &SweepSchedule {
        &self.schedule
    }

    /// Index (in the whole sweep) of the sample the next call will return.
    pub fn position(&self) -> u64 {
        self.schedule
            .steps
            .get(self.step)
            .map_or(self.schedule.total_samples, |s| s.start_sample + self.j)
    }
}

impl Iterator for SweepGenerator<'_> {
    type Item = SweepSample;

    fn next(&mut self) -> Option<SweepSample> {
        let step = *self.schedule.steps.get(self.step)?;
        let value = self.schedule.value_in_step(&step, self.j);
        self.j += 1;
        if self.j >= step.n_samples {
            self.step += 1;
            self.j = 0;
        }
        Some(SweepSample {
            step_index: step.index,
            f_hz: step.f_hz,
            value,
        })
    }
}

/// The frequency band of a sweep or multisine plan at sample period `ts`: `ts` > 0,
/// 0 < start_hz < end_hz < Nyquist, step_hz > 0. Each error names the field.
pub(crate) fn check_band(start_hz: f64, end_hz: f64, step_hz: f64, ts: f64) -> Result<()> {
    check_positive("sample period ts (s)", ts)?;
    let nyquist = 0.5 / ts;
    check_positive("start_hz", start_hz)?;
    if !(end_hz.is_finite() && end_hz > start_hz) {
        return Err(Error::param(
            "end_hz",
            end_hz,
            format!("a finite frequency above start_hz = {start_hz}"),
        ));
    }
    if end_hz >= nyquist {
        return Err(Error::param(
            "end_hz",
            end_hz,
            format!(
                "below the Nyquist frequency {nyquist} Hz of the {} Hz rate",
                1.0 / ts
            ),
        ));
    }
    check_positive("step_hz", step_hz)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_match_tables_4_1_and_4_2() {
        let t = SweepPlan::traverse();
        assert_eq!(
            (t.start_hz, t.end_hz, t.step_hz, t.cycles, t.amplitude),
            (5.0, 200.0, 0.25, 25, 7.5)
        );
        let e = SweepPlan::elevation();
        assert_eq!(
            (e.start_hz, e.end_hz, e.step_hz, e.cycles, e.amplitude),
            (10.0, 200.0, 0.25, 25, 2.5)
        );
        assert_eq!(SweepPlan::for_axis("Pitch").unwrap(), e);
        assert!(SweepPlan::for_axis("roll").is_err());
    }

    #[test]
    fn traverse_grid_and_rounding() {
        let plan = SweepPlan::traverse();
        let f = plan.frequencies().unwrap();
        assert_eq!(f.len(), 781); // (200 - 5) / 0.25 + 1
        assert_eq!(f[780], 200.0);
        let s = plan.schedule(1e-3).unwrap();
        // 25 cycles at 5 Hz = 5000 samples exactly, not 5001.
        assert_eq!(s.steps()[0].n_samples, 5000);
        assert_eq!(s.steps()[0].settle_samples, 1000);
        // 5.25 Hz: 25 / 5.25e-3 = 4761.9 → 4762 samples.
        assert_eq!(s.steps()[1].n_samples, 4762);
        assert_eq!(s.steps()[1].start_sample, 5000);
        // 200 Hz: 125 samples exactly.
        assert_eq!(s.steps()[780].n_samples, 125);
        let total: u64 = s.steps().iter().map(|st| st.n_samples).sum();
        assert_eq!(total, s.total_samples());
        // Continuous-time duration Σ 25 / f is a lower bound within one sample per step.
        let ideal: f64 = f.iter().map(|fi| 25.0 / fi).sum();
        assert!(s.duration_s() >= ideal && s.duration_s() < ideal + 781e-3);
        assert_eq!(plan.duration_s().unwrap(), s.duration_s());
    }

    #[test]
    fn generator_agrees_with_random_access() {
        let plan = SweepPlan {
            start_hz: 40.0,
            end_hz: 60.0,
            step_hz: 7.0,
            cycles: 3,
            amplitude: 2.0,
            settle_cycles: 1,
        };
        let s = plan.schedule(1e-3).unwrap();
        let mut n = 0u64;
        for (k, smp) in s.generator().enumerate() {
            let (f, v) = s.value_at_sample(k as u64).unwrap();
            assert_eq!((f, v), (smp.f_hz, smp.value));
            let (f2, v2) = s.value_at(k as f64 * 1e-3).unwrap();
            assert_eq!((f2, v2), (f, v));
            n += 1;
        }
        assert_eq!(n, s.total_samples());
        assert!(s.value_at_sample(n).is_none());
        // The owning generator yields the same samples and tracks its position.
        let mut owned = s.clone().into_generator();
        let first: Vec<_> = owned.by_ref().take(100).collect();
        assert_eq!(owned.position(), 100);
        assert_eq!(first, s.generator().take(100).collect::<Vec<_>>());
        assert_eq!(owned.count() as u64, n - 100);
        assert!(s.value_at(-1.0).is_none() && s.value_at(f64::NAN).is_none());
        // Each step starts at zero phase, then follows the sine of its own frequency.
        for st in s.steps() {
            let (_, v0) = s.value_at_sample(st.start_sample).unwrap();
            assert_eq!(v0, 0.0);
            let (_, v1) = s.value_at_sample(st.start_sample + 1).unwrap();
            assert!((v1 - 2.0 * (std::f64::consts::TAU * st.f_hz * 1e-3).sin()).abs() < 1e-12);
        }
        assert_eq!(
            s.steps().iter().map(|st| st.f_hz).collect::<Vec<_>>(),
            [40.0, 47.0, 54.0]
        );
    }

    #[test]
    fn validation_messages_name_the_parameter() {
        let base = SweepPlan::traverse();
        let cases: [(SweepPlan, &str); 7] = [
            (
                SweepPlan {
                    end_hz: 4.0,
                    ..base.clone()
                },
                "end_hz",
            ),
            (
                SweepPlan {
                    end_hz: 500.0,
                    ..base.clone()
                },
                "Nyquist",
            ),
            (
                SweepPlan {
                    step_hz: 0.0,
                    ..base.clone()
                },
                "step_hz",
            ),
            (
                SweepPlan {
                    step_hz: 1e-6,
                    ..base.clone()
                },
                "step_hz",
            ),
            (
                SweepPlan {
                    cycles: 0,
                    settle_cycles: 0,
                    ..base.clone()
                },
                "cycles",
            ),
            (
                SweepPlan {
                    settle_cycles: 25,
                    ..base.clone()
                },
                "settle_cycles",
            ),
            (
                SweepPlan {
                    amplitude: f64::NAN,
                    ..base.clone()
                },
                "amplitude",
            ),
        ];
        for (plan, word) in cases {
            let msg = plan.validate().unwrap_err().to_string();
            assert!(msg.contains(word), "{msg} should name {word}");
        }
        assert!(base.schedule(0.0).is_err());
    }
}
