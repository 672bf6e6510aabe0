//! The periodic broadband excitation: a Schroeder-phased multisine on a sweep's frequency grid,
//! repeated so that the FRF is read over whole periods (leakage-free) and its noise from the
//! scatter between periods ([`crate::analysis::multisine_frf`]). The plan a user edits, and the
//! sample-exact schedule that a 1 kHz generator plays and the estimator reads back.
//!
//! # Period and lines
//! The grid `start_hz, start_hz + step_hz, … ≤ end_hz` of a [`SweepPlan`] becomes the lines
//! `f_k = m_k / (N ts)`, harmonics `m_k = start_hz/step_hz + k` of one period of
//! `N = 1 / (step_hz · ts)` samples: 4 s (4000 samples at 1 kHz) for the thesis's 0.25 Hz
//! grid. So `start_hz` must be a whole multiple of `step_hz` and `1/step_hz` a whole number of
//! samples (tolerance 1e-9); a plan that is not is refused, naming what would do.
//!
//! # Phases, amplitude and crest factor
//! Every line has the same amplitude `a` and Schroeder's phase `φ_k = −π k (k − 1) / K`
//! (k = 1 … K, K lines; Schroeder 1970): the sum sweeps the band once per period like a chirp,
//! so its crest factor (peak / rms) stays low: 1.85 for the traverse's 781 lines and the
//! elevation's 761 (a single sine has √2), where random phases give about 3.6. The signal is
//! then scaled so that its largest **sample** over the period is exactly the plan's
//! `amplitude` (the torque the stepped sine applies: the command is held between samples, so
//! the samples are what the motor gets): `a = amplitude / max_n |Σ_k cos(2π m_k n / N + φ_k)|`. No line at DC or Nyquist, so
//! the signal is zero-mean and its rms is `a √(K/2)`.
//!
//! # Start phase and fade-in
//! An integrating axis (1/(Js)) keeps a rate offset set by where in the period the torque
//! starts, and keeps turning at the rate the last period leaves it with. The schedule starts the
//! period at the sample `n0` where the period's running sum `S(n) = Σ_{j<n} x(j)` is closest to
//! its mean (a circular shift: the samples, hence the crest factor, are unchanged; the stored
//! phases include it): a rigid body then ends the excitation almost at rest. The first transient
//! period fades in over its first half with a raised cosine `½(1 − cos(π (j + 1) / F))`,
//! `F = N/2` (2 s for the thesis's grid), and plays its second half at full amplitude: no torque
//! step, an envelope slow against the lowest line (10 of its cycles) that leaves practically no
//! rate offset whatever the plant's delay and resonances, and half a period for the plant to
//! settle before the analysis. The transient periods are played and discarded by the estimator,
//! like a stepped sine's settling cycles.

use crate::analysis::sweep::{MAX_SWEEP_SAMPLES, SERVO_SAMPLE_PERIOD_S, SweepPlan};
use crate::error::{Error, Result, check_positive};

/// Analysed periods of the presets: 6 × 4 s after one transient period, 28 s in all.
pub const DEFAULT_PERIODS: u32 = 6;

/// Transient periods of the presets (the first fades in).
pub const DEFAULT_TRANSIENT_PERIODS: u32 = 1;

/// Largest number of periods (analysed or transient): they travel as u16 on the wire.
pub const MAX_PERIODS: u32 = u16::MAX as u32;

/// Longest period, samples (2^20: 17.5 min at 1 kHz; the firmware holds one period in a table).
pub const MAX_PERIOD_SAMPLES: u64 = 1 << 20;

/// Most lines × samples per period: synthesizing the period and the DFT of each analysed
/// period cost that many operations (the thesis's traverse grid: 781 × 4000 = 3.1e6).
pub const MAX_LINE_SAMPLES: u64 = 1 << 28;

/// Relative tolerance of the whole-number checks (harmonics, samples per period).
const WHOLE_TOL: f64 = 1e-9;

/// A multisine plan: which lines (a sweep's grid), how large, how many periods.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MultisinePlan {
    /// First line (Hz), > 0, a whole multiple of `step_hz`.
    pub start_hz: f64,
    /// Last line (Hz) at most; above `start_hz`, below the Nyquist frequency.
    pub end_hz: f64,
    /// Line spacing (Hz), the inverse of the period; `1/step_hz` a whole number of samples.
    pub step_hz: f64,
    /// Peak of the signal (Nm for a torque excitation, rad/s for a speed one), > 0: no sample
    /// exceeds it.
    pub amplitude: f64,
    /// Periods analysed, ≥ 2 (their scatter is the noise estimate).
    pub periods: u32,
    /// Leading periods played and discarded (the first one fades in), ≥ 0.
    pub transient_periods: u32,
}

impl MultisinePlan {
    /// The multisine on a stepped-sine plan's grid and amplitude (its cycles and settling
    /// cycles do not apply), with the default periods.
    pub fn from_sweep(plan: &SweepPlan) -> Self {
        Self {
            start_hz: plan.start_hz,
            end_hz: plan.end_hz,
            step_hz: plan.step_hz,
            amplitude: plan.amplitude,
            periods: DEFAULT_PERIODS,
            transient_periods: DEFAULT_TRANSIENT_PERIODS,
        }
    }

    /// Traverse: the band, grid and peak torque of table 4.1 (5–200 Hz, 0.25 Hz, 7.5 Nm).
    pub fn traverse() -> Self {
        Self::from_sweep(&SweepPlan::traverse())
    }

    /// Elevation: the band, grid and peak torque of table 4.2 (10–200 Hz, 0.25 Hz, 2.5 Nm).
    pub fn elevation() -> Self {
        Self::from_sweep(&SweepPlan::elevation())
    }

    /// Validates the plan for the servo unit's 1 kHz rate.
    pub fn validate(&self) -> Result<()> {
        self.validate_for(SERVO_SAMPLE_PERIOD_S)
    }

    /// Validates the plan for a generator at sample period `ts` (s).
    pub fn validate_for(&self, ts: f64) -> Result<()> {
        self.grid(ts).map(|_| ())
    }

    /// Duration at the servo unit's 1 kHz rate (s): (transient + analysed periods) × period.
    pub fn duration_s(&self) -> Result<f64> {
        let g = self.grid(SERVO_SAMPLE_PERIOD_S)?;
        Ok(g.total_samples as f64 * SERVO_SAMPLE_PERIOD_S)
    }

    /// The line frequencies (Hz) at 1 kHz, in order.
    pub fn frequencies(&self) -> Result<Vec<f64>> {
        let g = self.grid(SERVO_SAMPLE_PERIOD_S)?;
        let t = g.period_samples as f64 * SERVO_SAMPLE_PERIOD_S;
        Ok((g.first..=g.last).map(|m| m as f64 / t).collect())
    }

    /// The sample-exact schedule at sample period `ts` (s): lines, phases, scaled period.
    pub fn schedule(&self, ts: f64) -> Result<MultisineSchedule> {
        let g = self.grid(ts)?;
        let n = g.period_samples as usize;
        let k_lines = (g.last - g.first + 1) as usize;
        let harmonics: Vec<u64> = (g.first..=g.last).collect();
        let schroeder: Vec<f64> = (1..=k_lines)
            .map(|k| -std::f64::consts::PI * (k * (k - 1)) as f64 / k_lines as f64)
            .collect();
        let unit = synthesize(n, &harmonics, &schroeder);
        let peak = unit.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let rms = (unit.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        if !(peak > 0.0 && peak.is_finite()) {
            return Err(Error::numerical("multisine", "a period without signal"));
        }
        let n0 = rest_start(&unit);
        let scale = self.amplitude / peak;
        let table: Vec<f64> = (0..n).map(|j| scale * unit[(j + n0) % n]).collect();
        let period_s = n as f64 * ts;
        let lines = harmonics
            .iter()
            .zip(&schroeder)
            .map(|(&m, &phi)| {
                // The shift by n0 samples turns each line's phase by 2π m n0 / N.
                let turn = ((m as u128 * n0 as u128) % n as u128) as f64 / n as f64;
                MultisineLine {
                    f_hz: m as f64 / period_s,
                    harmonic: m,
                    phase_rad: wrap_pi(phi + std::f64::consts::TAU * turn),
                }
            })
            .collect();
        Ok(MultisineSchedule {
            plan: self.clone(),
            ts,
            period_samples: g.period_samples,
            lines,
            line_amplitude: scale,
            crest_factor: peak / rms,
            start_offset: n0 as u64,
            table,
            total_samples: g.total_samples,
        })
    }

    /// Checks the plan and resolves it to whole samples.
    fn grid(&self, ts: f64) -> Result<Grid> {
        crate::analysis::sweep::check_band(self.start_hz, self.end_hz, self.step_hz, ts)?;
        let n_exact = 1.0 / (self.step_hz * ts);
        let n = n_exact.round();
        if !((n_exact - n).abs() <= WHOLE_TOL * n_exact && n >= 2.0) {
            return Err(Error::param(
                "step_hz",
                self.step_hz,
                format!(
                    "a line spacing whose period 1/step_hz is a whole number of samples at {} Hz \
                     ({} Hz / N for a whole N, e.g. 0.25 Hz: 4000 samples, 4 s)",
                    1.0 / ts,
                    1.0 / ts
                ),
            ));
        }
        if n > MAX_PERIOD_SAMPLES as f64 {
            return Err(Error::param(
                "step_hz",
                self.step_hz,
                format!(
                    "a period of at most {MAX_PERIOD_SAMPLES} samples (step_hz ≥ {:.6} Hz)",
                    1.0 / (MAX_PERIOD_SAMPLES as f64 * ts)
                ),
            ));
        }
        let first_exact = self.start_hz / self.step_hz;
        let first = first_exact.round();
        if (first_exact - first).abs() > WHOLE_TOL * first_exact || first < 1.0 {
            return Err(Error::param(
                "start_hz",
                self.start_hz,
                format!(
                    "a whole multiple of step_hz = {} (every line a harmonic of the {} s period)",
                    self.step_hz,
                    n * ts
                ),
            ));
        }
        let period_samples = n as u64;
        let first = first as u64;
        let last = ((self.end_hz / self.step_hz) * (1.0 + WHOLE_TOL)).floor() as u64;
        // end_hz < Nyquist and the tolerance above keep the last line below N/2.
        let last = last.min((period_samples - 1) / 2);
        let work = (last - first + 1) * period_samples;
        if work > MAX_LINE_SAMPLES {
            return Err(Error::param(
                "lines × samples per period",
                format!("{} × {period_samples} = {work}", last - first + 1),
                format!(
                    "at most {MAX_LINE_SAMPLES} (the period's synthesis and each period's DFT \
                     cost that many operations): narrow the band or widen step_hz"
                ),
            ));
        }
        check_positive("amplitude", self.amplitude)?;
        if !(2..=MAX_PERIODS).contains(&self.periods) {
            return Err(Error::param(
                "periods",
                self.periods,
                format!(
                    "a whole number in [2, {MAX_PERIODS}] (the scatter between periods is the \
                     noise estimate)"
                ),
            ));
        }
        if self.transient_periods > MAX_PERIODS {
            return Err(Error::param(
                "transient_periods",
                self.transient_periods,
                format!("a whole number in [0, {MAX_PERIODS}]"),
            ));
        }
        let total = u64::from(self.periods + self.transient_periods)
            .checked_mul(period_samples)
            .filter(|&t| t <= MAX_SWEEP_SAMPLES)
            .ok_or_else(|| {
                Error::param(
                    "periods",
                    self.periods,
                    format!("at most {MAX_SWEEP_SAMPLES} samples in all"),
                )
            })?;
        Ok(Grid {
            period_samples,
            first,
            last,
            total_samples: total,
        })
    }
}

/// A validated plan in whole samples.
struct Grid {
    period_samples: u64,
    first: u64,
    last: u64,
    total_samples: u64,
}

/// `Σ_k cos(2π m_k n / N + φ_k)` for n = 0 … N−1, from one table of e^{i2πj/N} (exact indices
/// `m_k n mod N`, no phase accumulation).
pub(crate) fn synthesize(n: usize, harmonics: &[u64], phases: &[f64]) -> Vec<f64> {
    let (cos_t, sin_t) = twiddles(n);
    let mut x = vec![0.0; n];
    for (&m, &phi) in harmonics.iter().zip(phases) {
        let (s, c) = phi.sin_cos();
        let m = (m % n as u64) as usize;
        let mut idx = 0usize;
        for v in x.iter_mut() {
            *v += c * cos_t[idx] - s * sin_t[idx];
            idx += m;
            if idx >= n {
                idx -= n;
            }
        }
    }
    x
}

/// cos and sin of 2πj/N, j = 0 … N−1.
pub(crate) fn twiddles(n: usize) -> (Vec<f64>, Vec<f64>) {
    (0..n)
        .map(|j| (std::f64::consts::TAU * j as f64 / n as f64).sin_cos())
        .map(|(s, c)| (c, s))
        .unzip()
}

/// The sample at which to start the period so that a rigid body ends at rest: where the running
/// sum of the period is closest to its mean.
fn rest_start(x: &[f64]) -> usize {
    let mut sums = Vec::with_capacity(x.len());
    let mut s = 0.0;
    for v in x {
        sums.push(s);
        s += v;
    }
    let mean = sums.iter().sum::<f64>() / sums.len() as f64;
    sums.iter()
        .enumerate()
        .min_by(|a, b| (a.1 - mean).abs().total_cmp(&(b.1 - mean).abs()))
        .map_or(0, |(i, _)| i)
}

/// The fade-in over the first half of the first period, `½(1 − cos(π (j + 1) / F))` for
/// `j < F = ⌊N/2⌋`, then 1: exactly 1 from sample F − 1 on, so the full-amplitude samples
/// follow without a step, and the plant has the second half of the period to forget the fade
/// before the analysis starts (its memory reaches back into the fade's last samples, which are
/// a hair below 1: a fade over the whole period left a relative error of 1e-5 on a
/// 0.9-radius filter's FRF).
fn fade_in(j: u64, n: u64) -> f64 {
    let f = (n / 2).max(1);
    if j + 1 >= f {
        1.0
    } else {
        0.5 * (1.0 - (std::f64::consts::PI * (j + 1) as f64 / f as f64).cos())
    }
}

fn wrap_pi(x: f64) -> f64 {
    let y = x.rem_euclid(std::f64::consts::TAU);
    if y > std::f64::consts::PI {
        y - std::f64::consts::TAU
    } else {
        y
    }
}

/// One line of the multisine.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MultisineLine {
    /// Frequency (Hz): `harmonic / period`.
    pub f_hz: f64,
    /// Harmonic number of the period (the DFT bin of one period).
    pub harmonic: u64,
    /// Phase of the cosine at the period's first sample (rad), in (−π, π].
    pub phase_rad: f64,
}

/// A multisine plan resolved to whole samples: one scaled period and how it is played.
#[derive(Debug, Clone, PartialEq)]
pub struct MultisineSchedule {
    plan: MultisinePlan,
    ts: f64,
    period_samples: u64,
    lines: Vec<MultisineLine>,
    line_amplitude: f64,
    crest_factor: f64,
    start_offset: u64,
    table: Vec<f64>,
    total_samples: u64,
}

impl MultisineSchedule {
    /// The plan.
    pub fn plan(&self) -> &MultisinePlan {
        &self.plan
    }

    /// Sample period (s).
    pub fn sample_period(&self) -> f64 {
        self.ts
    }

    /// Samples per period, N.
    pub fn period_samples(&self) -> u64 {
        self.period_samples
    }

    /// The period (s), `N · ts`.
    pub fn period_s(&self) -> f64 {
        self.period_samples as f64 * self.ts
    }

    /// The fundamental (Hz), `1 / period`: the line spacing.
    pub fn fundamental_hz(&self) -> f64 {
        1.0 / self.period_s()
    }

    /// The lines in order of frequency.
    pub fn lines(&self) -> &[MultisineLine] {
        &self.lines
    }

    /// Amplitude of every line (units of the plan's amplitude).
    pub fn line_amplitude(&self) -> f64 {
        self.line_amplitude
    }

    /// Largest sample over a period: the plan's amplitude.
    pub fn peak(&self) -> f64 {
        self.table.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    /// Rms over a period, `line_amplitude · √(K/2)`.
    pub fn rms(&self) -> f64 {
        (self.table.iter().map(|v| v * v).sum::<f64>() / self.table.len() as f64).sqrt()
    }

    /// Peak over rms of the sampled period.
    pub fn crest_factor(&self) -> f64 {
        self.crest_factor
    }

    /// Largest change between consecutive samples per second (units/s): for a speed
    /// excitation, the acceleration it asks of the limiter.
    pub fn peak_slope_per_s(&self) -> f64 {
        let n = self.table.len();
        (0..n)
            .map(|j| (self.table[(j + 1) % n] - self.table[j]).abs())
            .fold(0.0, f64::max)
            / self.ts
    }

    /// Where in the Schroeder period the schedule starts (samples): see the module docs.
    pub fn start_offset(&self) -> u64 {
        self.start_offset
    }

    /// One full-amplitude period, N samples (the firmware's table).
    pub fn period(&self) -> &[f64] {
        &self.table
    }

    /// Samples of the transient periods, discarded by the estimator.
    pub fn transient_samples(&self) -> u64 {
        u64::from(self.plan.transient_periods) * self.period_samples
    }

    /// All periods, transient and analysed.
    pub fn total_periods(&self) -> u32 {
        self.plan.transient_periods + self.plan.periods
    }

    /// Samples of the whole excitation.
    pub fn total_samples(&self) -> u64 {
        self.total_samples
    }

    /// Duration of the whole excitation (s).
    pub fn duration_s(&self) -> f64 {
        self.total_samples as f64 * self.ts
    }

    /// Sample range of analysed period `p` (0-based, after the transient), `None` past the last.
    pub fn analysed_period(&self, p: u32) -> Option<std::ops::Range<u64>> {
        (p < self.plan.periods).then(|| {
            let a = self.transient_samples() + u64::from(p) * self.period_samples;
            a..a + self.period_samples
        })
    }

    /// The period (counted from 0 over transient and analysed ones) that sample `k` is in.
    pub fn period_at_sample(&self, k: u64) -> Option<u32> {
        (k < self.total_samples).then(|| (k / self.period_samples) as u32)
    }

    /// The excitation's sample `k` (the first period faded in when there is a transient);
    /// `None` past the end.
    pub fn value_at_sample(&self, k: u64) -> Option<f64> {
        if k >= self.total_samples {
            return None;
        }
        let j = k % self.period_samples;
        let v = self.table[j as usize];
        Some(
            if k < self.period_samples && self.plan.transient_periods > 0 {
                let w = fade_in(j, self.period_samples);
                w * v
            } else {
                v
            },
        )
    }

    /// The figures a report shows.
    pub fn summary(&self) -> MultisineSummary {
        MultisineSummary {
            period_s: self.period_s(),
            period_samples: self.period_samples,
            lines: self.lines.len(),
            first_hz: self.lines.first().map_or(0.0, |l| l.f_hz),
            last_hz: self.lines.last().map_or(0.0, |l| l.f_hz),
            line_amplitude: self.line_amplitude,
            peak: self.peak(),
            crest_factor: self.crest_factor,
            periods: self.plan.periods,
            transient_periods: self.plan.transient_periods,
            duration_s: self.duration_s(),
        }
    }
}

/// A multisine's design in figures (the `multisine` object of `sim --json`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MultisineSummary {
    pub period_s: f64,
    pub period_samples: u64,
    pub lines: usize,
    pub first_hz: f64,
    pub last_hz: f64,
    /// Amplitude of each line (Nm or rad/s).
    pub line_amplitude: f64,
    /// Largest sample (the plan's amplitude).
    pub peak: f64,
    /// Peak over rms.
    pub crest_factor: f64,
    pub periods: u32,
    pub transient_periods: u32,
    pub duration_s: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> MultisinePlan {
        MultisinePlan {
            start_hz: 10.0,
            end_hz: 100.0,
            step_hz: 2.0,
            amplitude: 3.0,
            periods: 3,
            transient_periods: 1,
        }
    }

    #[test]
    fn thesis_grid_is_harmonics_of_a_4_s_period() {
        let s = MultisinePlan::traverse().schedule(1e-3).unwrap();
        assert_eq!(s.period_samples(), 4000);
        assert_eq!(s.period_s(), 4.0);
        assert_eq!(s.lines().len(), 781);
        assert_eq!(s.total_samples(), 28_000);
        assert_eq!(MultisinePlan::traverse().duration_s().unwrap(), 28.0);
        // The lines are the stepped sine's grid, each a whole number of cycles per period.
        let grid = SweepPlan::traverse().frequencies().unwrap();
        for (l, f) in s.lines().iter().zip(&grid) {
            assert!((l.f_hz - f).abs() < 1e-12, "{} vs {f}", l.f_hz);
            let cycles = l.f_hz * s.period_s();
            assert_eq!(cycles, l.harmonic as f64);
        }
        assert_eq!((s.lines()[0].harmonic, s.lines()[780].harmonic), (20, 800));
        // Elevation: 10–200 Hz, 761 lines.
        let e = MultisinePlan::elevation().schedule(1e-3).unwrap();
        assert_eq!(e.lines().len(), 761);
        assert_eq!(e.lines()[0].harmonic, 40);
    }

    #[test]
    fn every_line_completes_whole_cycles_in_the_period() {
        // The DFT of one period has the lines exactly at their bins (a N/2 e^{iφ}) and nothing
        // between them: the period repeats without a seam.
        let s = small().schedule(1e-3).unwrap();
        let x = s.period();
        let n = x.len();
        let dft = |m: usize| -> num_complex::Complex64 {
            x.iter()
                .enumerate()
                .map(|(j, v)| {
                    num_complex::Complex64::from_polar(
                        *v,
                        -std::f64::consts::TAU * ((m * j) % n) as f64 / n as f64,
                    )
                })
                .sum()
        };
        let a = s.line_amplitude();
        let harmonics: Vec<u64> = s.lines().iter().map(|l| l.harmonic).collect();
        for m in 0..n / 2 {
            let got = dft(m);
            if let Some(l) = s.lines().iter().find(|l| l.harmonic == m as u64) {
                let want = num_complex::Complex64::from_polar(a * n as f64 / 2.0, l.phase_rad);
                assert!(
                    (got - want).norm() < 1e-9 * want.norm(),
                    "bin {m}: {got} vs {want}"
                );
            } else {
                assert!(
                    got.norm() < 1e-9 * a * n as f64,
                    "bin {m} not a line: {got}"
                );
                assert!(!harmonics.contains(&(m as u64)));
            }
        }
        // The stored phases rebuild the stored period.
        let phases: Vec<f64> = s.lines().iter().map(|l| l.phase_rad).collect();
        let rebuilt = synthesize(n, &harmonics, &phases);
        for (r, v) in rebuilt.iter().zip(x) {
            assert!((a * r - v).abs() < 1e-9);
        }
    }

    #[test]
    fn crest_factor_is_schroeder_low_and_the_peak_is_the_amplitude() {
        for plan in [
            MultisinePlan::traverse(),
            MultisinePlan::elevation(),
            small(),
        ] {
            let s = plan.schedule(1e-3).unwrap();
            // The largest sample is the amplitude, within rounding, and never above it; the
            // faded first period stays below it too.
            assert!(s.peak() <= plan.amplitude && s.peak() > plan.amplitude * (1.0 - 1e-12));
            let faded = (0..s.total_samples())
                .map(|k| s.value_at_sample(k).unwrap().abs())
                .fold(0.0, f64::max);
            assert!(faded <= plan.amplitude);
            let k = s.lines().len() as f64;
            assert!((s.rms() - s.line_amplitude() * (k / 2.0).sqrt()).abs() < 1e-9 * s.rms());
            assert!((s.crest_factor() - s.peak() / s.rms()).abs() < 1e-9);
            // Schroeder's phases: a chirp-like sum with a nearly constant envelope, whose crest
            // factor approaches a single sine's √2 (the envelope's ripple and the sampling of
            // the peak keep it a little above); 2 bounds it. Random phases: a Gaussian-like sum
            // whose peak over 4000 samples is about √(2 ln 4000) ≈ 4 rms (tested below).
            println!(
                "{} lines: crest factor {:.3}, line amplitude {:.4}",
                s.lines().len(),
                s.crest_factor(),
                s.line_amplitude()
            );
            assert!(s.crest_factor() < 2.0, "crest factor {}", s.crest_factor());
            assert!(s.crest_factor() > std::f64::consts::SQRT_2 * 0.99);
        }
        // The same lines with pseudo-random phases have a far higher crest factor.
        let s = MultisinePlan::traverse().schedule(1e-3).unwrap();
        let h: Vec<u64> = s.lines().iter().map(|l| l.harmonic).collect();
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let random: Vec<f64> = h
            .iter()
            .map(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU
            })
            .collect();
        let x = synthesize(4000, &h, &random);
        let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / 4000.0).sqrt();
        println!("random phases: crest factor {:.3}", peak / rms);
        assert!(peak / rms > 1.5 * s.crest_factor());
    }

    #[test]
    fn a_rigid_body_ends_the_excitation_at_rest_without_a_rate_offset() {
        // The rate of a 1/(Js) body under the held samples is the running sum × ts / J.
        let s = MultisinePlan::traverse().schedule(1e-3).unwrap();
        let n = s.period_samples();
        let mut sum = 0.0;
        let mut sums = Vec::new();
        for k in 0..s.total_samples() {
            sum += s.value_at_sample(k).unwrap();
            sums.push(sum);
        }
        let analysed = &sums[s.transient_samples() as usize..];
        let mean = analysed.iter().sum::<f64>() / analysed.len() as f64;
        let swing =
            analysed.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / analysed.len() as f64;
        // The offset and the final value are a small fraction of the rate's periodic swing,
        // and of one sample's torque (what an arbitrary start could leave: up to 7.5 Nm·ms).
        println!(
            "running sum: mean {mean:.3e}, end {sum:.3e}, rms swing {:.3e} (Nm·samples)",
            swing.sqrt()
        );
        assert!(mean.abs() < 0.05 * swing.sqrt());
        assert!(sum.abs() < 0.05 * swing.sqrt());
        assert!(sum.abs() < 0.5 * s.plan().amplitude);
        // Starting elsewhere in the period would leave a much larger offset.
        let x = s.period();
        let worst = (0..n as usize)
            .map(|j| x[..j].iter().sum::<f64>())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(worst > 20.0 * sum.abs().max(mean.abs()));
    }

    #[test]
    fn values_fade_in_then_repeat_and_end() {
        let s = small().schedule(1e-3).unwrap();
        let n = s.period_samples();
        assert_eq!(n, 500);
        assert!(s.value_at_sample(0).unwrap().abs() < 1e-4 * s.period()[0].abs().max(1e-3));
        assert_eq!(
            s.value_at_sample(n / 2 - 1),
            Some(s.period()[n as usize / 2 - 1])
        );
        assert_eq!(s.value_at_sample(n - 1), Some(s.period()[n as usize - 1]));
        for j in [1, 17, 250, 499] {
            assert_eq!(s.value_at_sample(n + j), s.value_at_sample(2 * n + j));
            assert_eq!(s.value_at_sample(n + j), Some(s.period()[j as usize]));
            assert!(s.value_at_sample(j).unwrap().abs() <= s.period()[j as usize].abs());
        }
        assert_eq!(s.value_at_sample(4 * n), None);
        assert_eq!(s.period_at_sample(4 * n - 1), Some(3));
        assert_eq!(s.analysed_period(0), Some(n..2 * n));
        assert_eq!(s.analysed_period(3), None);
        // Without a transient the first period is played at full amplitude.
        let plain = MultisinePlan {
            transient_periods: 0,
            ..small()
        }
        .schedule(1e-3)
        .unwrap();
        assert_eq!(plain.value_at_sample(7), Some(plain.period()[7]));
        assert_eq!(plain.analysed_period(0), Some(0..n));
    }

    #[test]
    fn invalid_plans_are_refused_by_name() {
        let base = MultisinePlan::traverse();
        let cases: [(MultisinePlan, &str); 9] = [
            (
                MultisinePlan {
                    step_hz: 0.3,
                    ..base.clone()
                },
                "whole number of samples",
            ),
            (
                MultisinePlan {
                    start_hz: 5.1,
                    ..base.clone()
                },
                "whole multiple of step_hz",
            ),
            (
                MultisinePlan {
                    end_hz: 500.0,
                    ..base.clone()
                },
                "Nyquist",
            ),
            (
                MultisinePlan {
                    end_hz: 4.0,
                    ..base.clone()
                },
                "end_hz",
            ),
            (
                MultisinePlan {
                    periods: 1,
                    ..base.clone()
                },
                "periods",
            ),
            (
                MultisinePlan {
                    amplitude: 0.0,
                    ..base.clone()
                },
                "amplitude",
            ),
            (
                MultisinePlan {
                    step_hz: 1e-4,
                    start_hz: 5.0,
                    ..base.clone()
                },
                "at most",
            ),
            (
                MultisinePlan {
                    step_hz: 0.01,
                    ..base.clone()
                },
                "lines × samples per period",
            ),
            (
                MultisinePlan {
                    transient_periods: 70_000,
                    ..base.clone()
                },
                "transient_periods",
            ),
        ];
        for (plan, word) in cases {
            let msg = plan.validate().unwrap_err().to_string();
            assert!(msg.contains(word), "{msg} should say {word}");
        }
        assert!(base.schedule(0.0).is_err());
    }
}
