//! Frequency-response (FRF) estimation from a stepped-sine sweep (thesis 4.3: torque command →
//! gyro rate), and the response at one frequency from a steady sine record.
//!
//! # Method
//! For each step of the [`SweepSchedule`], the settling samples are skipped and the analysis
//! window of the input and of the output is fitted, by linear least squares, with
//! `offset + slope · t + a · cos(ωt) + b · sin(ωt)` (the four-parameter sine fit; `ω` is the step's
//! known frequency, `t` counts from the step's first sample). Least squares is exact for a sine
//! over any whole number of samples, so the window need not hold an integer number of periods; the
//! offset and slope absorb the constant and drifting part of an integrating plant's rate output
//! (the 1/(Js) of the gimbal keeps whatever rate the previous step left) and gyro bias drift.
//! The response is `H = Y / U`, the ratio of the output's and the input's phasors `b + i·a`.
//!
//! # Conventions
//! - `mag_db = 20 log10 |H|`.
//! - `phase_deg` is the output's phase relative to the input (negative = output lags). The first
//!   point of a sweep is in (−180°, 180°]; each following point is unwrapped to lie within 180° of
//!   the previous one, so a delay shows as a phase falling continuously with frequency.
//! - `coherence` is the fraction of the output's energy in the analysis window, after removing
//!   the fitted offset and slope, that the fitted fundamental explains: 1 for a clean sine, lower
//!   with noise, harmonics or unsettled transients; always in [0, 1].

use crate::analysis::signal::{check_finite, check_len, check_same_len, check_sample_period};
use crate::analysis::sweep::SweepSchedule;
use crate::error::{Error, Result};
use nalgebra::{Matrix4, Vector4};
use num_complex::Complex64;

/// The estimated response at one frequency.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrfPoint {
    /// Frequency (Hz).
    pub f_hz: f64,
    /// Gain, `20 log10 |Y/U|` (dB).
    pub mag_db: f64,
    /// Phase of the output relative to the input (degrees); see the module docs for unwrapping.
    pub phase_deg: f64,
    /// Share of the output energy explained by the fundamental, in [0, 1].
    pub coherence: f64,
}

impl FrfPoint {
    /// The response as a complex number `|H| e^{i φ}`.
    pub fn response(&self) -> Complex64 {
        Complex64::from_polar(10f64.powf(self.mag_db / 20.0), self.phase_deg.to_radians())
    }
}

/// A record fitted with `offset + slope · t + amplitude · sin(ωt + phase)` by least squares.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SineFit {
    /// Frequency of the fitted sine (Hz), as given.
    pub f_hz: f64,
    /// Amplitude of the sine (units of the data), ≥ 0.
    pub amplitude: f64,
    /// Phase at the record's first sample (rad), in (−π, π].
    pub phase_rad: f64,
    /// Constant part at the record's first sample.
    pub offset: f64,
    /// Linear drift (units per second).
    pub slope: f64,
    /// Share of the detrended energy explained by the sine, in [0, 1].
    pub explained: f64,
}

impl SineFit {
    /// The sine's phasor `amplitude · e^{i phase}`.
    pub fn phasor(&self) -> Complex64 {
        Complex64::from_polar(self.amplitude, self.phase_rad)
    }
}

/// Fits `offset + slope · t + amplitude · sin(2π f t + phase)` to `y` sampled at `ts` (`t = 0` at
/// the first sample). Needs at least 4 samples spanning at least one period, `0 < f < 1/(2 ts)`.
pub fn fit_sine(f_hz: f64, ts: f64, y: &[f64]) -> Result<SineFit> {
    check_sample_period(ts)?;
    check_frequency(f_hz, ts)?;
    check_len("y", y, 4)?;
    check_finite("y", y)?;
    let periods = y.len() as f64 * ts * f_hz;
    if periods < 1.0 {
        return Err(Error::param(
            "length of y",
            y.len(),
            format!(
                "at least one period of {f_hz} Hz ({} samples)",
                (1.0 / (f_hz * ts)).ceil()
            ),
        ));
    }
    fit_window(f_hz, ts, y, 0)
}

/// Least-squares fit of the window `y`, whose first sample is `k0` samples after the phase
/// reference (so phases of windows from one step are comparable).
fn fit_window(f_hz: f64, ts: f64, y: &[f64], k0: u64) -> Result<SineFit> {
    let n = y.len();
    let w = std::f64::consts::TAU * f_hz * ts; // rad per sample
    // Centred, scaled abscissa for the trend column keeps the Gram matrix well conditioned.
    let mid = (n as f64 - 1.0) / 2.0;
    let scale = n as f64;
    let mut gram = Matrix4::<f64>::zeros();
    let mut rhs = Vector4::<f64>::zeros();
    let mut yy = 0.0;
    let rows = y.iter().enumerate().map(|(j, &v)| {
        let phase = w * (k0 + j as u64) as f64;
        let (s, c) = phase.sin_cos();
        (Vector4::new(c, s, 1.0, (j as f64 - mid) / scale), v)
    });
    for (x, v) in rows {
        gram += x * x.transpose();
        rhs += x * v;
        yy += v * v;
    }
    let chol = gram.cholesky().ok_or_else(|| {
        Error::numerical(
            "sine fit",
            format!("sine at {f_hz} Hz indistinguishable from a line over {n} samples"),
        )
    })?;
    let p = chol.solve(&rhs);
    let (a, b, c0, c1) = (p[0], p[1], p[2], p[3]);
    // Residual energies: full model, and the line alone (the baseline of `explained`).
    let ssr_full = (yy - p.dot(&rhs)).max(0.0);
    let (sum_y, sum_xy, sum_xx) =
        y.iter()
            .enumerate()
            .fold((0.0, 0.0, 0.0), |(sy, sxy, sxx), (j, &v)| {
                let x = (j as f64 - mid) / scale;
                (sy + v, sxy + x * v, sxx + x * x)
            });
    let ssr_line = (yy - sum_y * sum_y / n as f64 - sum_xy * sum_xy / sum_xx).max(0.0);
    let explained = if ssr_line > 0.0 {
        (1.0 - ssr_full / ssr_line).clamp(0.0, 1.0)
    } else {
        0.0
    };
    // y ≈ a cos φ + b sin φ = A sin(φ + θ) with A cos θ = b, A sin θ = a.
    let amplitude = a.hypot(b);
    let phase_rad = a.atan2(b);
    let slope = c1 / (scale * ts);
    let offset = c0 - c1 * mid / scale;
    let fit = SineFit {
        f_hz,
        amplitude,
        phase_rad,
        offset,
        slope,
        explained,
    };
    if [amplitude, phase_rad, offset, slope, explained]
        .iter()
        .all(|v| v.is_finite())
    {
        Ok(fit)
    } else {
        Err(Error::numerical(
            "sine fit",
            "non-finite result (input values too large)",
        ))
    }
}

fn check_frequency(f_hz: f64, ts: f64) -> Result<()> {
    let nyquist = 0.5 / ts;
    if f_hz.is_finite() && f_hz > 0.0 && f_hz < nyquist {
        Ok(())
    } else {
        Err(Error::param(
            "f_hz",
            f_hz,
            format!("a frequency in (0, {nyquist}) Hz (below Nyquist)"),
        ))
    }
}

/// `Y / U` of two fits as an FRF point with the principal phase in (−180°, 180°].
fn ratio(f_hz: f64, u: &SineFit, y: &SineFit) -> Result<FrfPoint> {
    if u.amplitude.is_nan() || u.amplitude <= 0.0 {
        return Err(Error::numerical(
            "frequency response",
            format!("the input has no component at {f_hz} Hz"),
        ));
    }
    let h = y.phasor() / u.phasor();
    let mag_db = 20.0 * h.norm().log10();
    if !mag_db.is_finite() {
        return Err(Error::numerical(
            "frequency response",
            format!("the output has no measurable component at {f_hz} Hz"),
        ));
    }
    let mut phase_deg = h.arg().to_degrees();
    if phase_deg <= -180.0 {
        phase_deg += 360.0;
    }
    Ok(FrfPoint {
        f_hz,
        mag_db,
        phase_deg,
        coherence: y.explained,
    })
}

/// Response at `f_hz` from a steady sine record: `input` and `output` sampled at `ts`, equal
/// lengths, at least one period. Phase in (−180°, 180°].
pub fn sine_response(f_hz: f64, ts: f64, input: &[f64], output: &[f64]) -> Result<FrfPoint> {
    check_same_len("input", input, "output", output)?;
    let u = fit_sine(f_hz, ts, input)?;
    let y = fit_sine(f_hz, ts, output)?;
    ratio(f_hz, &u, &y)
}

/// Estimates the FRF from a recorded stepped-sine sweep. `input` (e.g. the torque command) and
/// `output` (e.g. the gyro rate) are sampled at the schedule's period, sample 0 being the sweep's
/// first sample. Steps whose analysis window the record does not fully cover are left out (a
/// truncated record gives the frequencies it completed); an error if none is covered.
pub fn estimate_frf(
    schedule: &SweepSchedule,
    input: &[f64],
    output: &[f64],
) -> Result<Vec<FrfPoint>> {
    check_finite("input", input)?;
    check_finite("output", output)?;
    estimate_frf_over_gaps(schedule, input, output)
}

/// [`estimate_frf`] of a record with gaps: a sample that is missing (a recording's lost
/// frames) is NaN, and a step whose analysis window holds one is left out — never filled in —
/// while the steps on either side are estimated as usual (each frequency's window stands on
/// its own). Errs like [`estimate_frf`] when no step is left.
pub fn estimate_frf_over_gaps(
    schedule: &SweepSchedule,
    input: &[f64],
    output: &[f64],
) -> Result<Vec<FrfPoint>> {
    check_same_len("input", input, "output", output)?;
    for (name, x) in [("input", input), ("output", output)] {
        if let Some(v) = x.iter().find(|v| v.is_infinite()) {
            return Err(Error::param(
                name,
                v,
                "finite samples (NaN: a sample missing)",
            ));
        }
    }
    let ts = schedule.sample_period();
    let len = input.len() as u64;
    let mut points = Vec::new();
    let mut cut = 0;
    for step in schedule.steps() {
        if step.end_sample() > len {
            break;
        }
        let a = (step.start_sample + step.settle_samples) as usize;
        let b = step.end_sample() as usize;
        let (Some(u_win), Some(y_win)) = (input.get(a..b), output.get(a..b)) else {
            break;
        };
        if u_win.iter().chain(y_win).any(|v| v.is_nan()) {
            cut += 1;
            continue;
        }
        let u = fit_window(step.f_hz, ts, u_win, step.settle_samples)?;
        let y = fit_window(step.f_hz, ts, y_win, step.settle_samples)?;
        points.push(ratio(step.f_hz, &u, &y)?);
    }
    if points.is_empty() && cut > 0 {
        // Every step the record reaches is cut by a gap: nothing to estimate, which is no
        // error of the input's length.
        return Ok(points);
    }
    if points.is_empty() {
        let need = schedule.steps().first().map_or(0, |s| s.end_sample());
        return Err(Error::param(
            "length of input",
            input.len(),
            format!("at least {need} samples (the sweep's first step)"),
        ));
    }
    let mut phases: Vec<f64> = points.iter().map(|p| p.phase_deg).collect();
    unwrap_phase_deg(&mut phases);
    for (p, ph) in points.iter_mut().zip(phases) {
        p.phase_deg = ph;
    }
    Ok(points)
}

/// Beyond this magnitude (degrees) a value is not a phase: whole turns of it are no longer
/// exact in f64 arithmetic, and shifting it would not leave it within 180° of anything.
pub const MAX_UNWRAP_DEG: f64 = 1e12;

/// Unwraps a phase sequence in degrees in place: each value is shifted by a multiple of 360° to
/// lie within 180° of its predecessor. Non-finite values and values beyond ±[`MAX_UNWRAP_DEG`]
/// are left as they are and skipped.
pub fn unwrap_phase_deg(phases: &mut [f64]) {
    let mut prev: Option<f64> = None;
    for p in phases.iter_mut() {
        if p.is_nan() || p.abs() > MAX_UNWRAP_DEG {
            continue;
        }
        if let Some(q) = prev {
            *p -= 360.0 * ((*p - q) / 360.0).round();
        }
        prev = Some(*p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_sine_offset_and_slope() {
        let ts = 1e-3;
        let f = 7.3;
        let y: Vec<f64> = (0..900)
            .map(|k| {
                let t = k as f64 * ts;
                0.4 - 2.0 * t + 1.7 * (std::f64::consts::TAU * f * t + 0.9).sin()
            })
            .collect();
        let fit = fit_sine(f, ts, &y).unwrap();
        assert!((fit.amplitude - 1.7).abs() < 1e-10, "{fit:?}");
        assert!((fit.phase_rad - 0.9).abs() < 1e-10, "{fit:?}");
        assert!((fit.offset - 0.4).abs() < 1e-10, "{fit:?}");
        assert!((fit.slope + 2.0).abs() < 1e-9, "{fit:?}");
        assert!(fit.explained > 1.0 - 1e-12);
    }

    #[test]
    fn unwrap_keeps_steps_below_half_turn() {
        let mut p = [170.0, -175.0, 175.0, -170.0];
        unwrap_phase_deg(&mut p);
        assert_eq!(p, [170.0, 185.0, 175.0, 190.0]);
    }

    #[test]
    fn too_short_or_bad_frequency_is_an_error() {
        let y = vec![0.0; 10];
        assert!(
            fit_sine(5.0, 1e-3, &y)
                .unwrap_err()
                .to_string()
                .contains("period")
        );
        assert!(
            fit_sine(600.0, 1e-3, &y)
                .unwrap_err()
                .to_string()
                .contains("Nyquist")
        );
        let zero = vec![0.0; 1000];
        assert!(sine_response(5.0, 1e-3, &zero, &zero).is_err());
    }
}
