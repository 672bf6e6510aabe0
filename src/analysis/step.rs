//! Step-response metrics (thesis tables 5.2–5.15, figures 4.49–4.50): dead time, delay time, rise
//! time, peak and overshoot, settling time and steady-state error of a sampled response.
//!
//! # Definitions
//! With `y0` the initial value (see [`StepOptions::initial_value`]), `r` the reference (the
//! commanded level after the step) and `Δ = r − y0`, the response is normalised as
//! `x(t) = (y(t) − y0) / Δ` (so a negative step works the same). All times are measured from the
//! step time, and all level crossings are linearly interpolated between samples.
//! - **dead time**: first time `x` reaches `departure` (default 2 %): the first departure from rest.
//! - **delay time**: first time `x` reaches 50 % (Ogata's delay time).
//! - **rise time**: from the first time `x` reaches `rise_low` (10 %) to the first time after that
//!   it reaches `rise_high` (90 %).
//! - **peak**: largest `x` after the step (in the step's direction); **overshoot** is
//!   `100 · (x_peak − 1)` % relative to the reference, and `overshoot_final_pct` the same relative
//!   to the steady-state value; 0 when the response never passes it.
//! - **steady state**: the mean `y_ss` of the last `final_window` share of the post-step samples;
//!   it exists only if every sample of that window lies within ±`settling_band · |Δ|` of `y_ss`.
//!   Otherwise the response has not settled within the record and the
//!   settling time, steady-state value, error and final overshoot are `None`.
//! - **settling time**: the time after which `y` stays within ±`settling_band · |Δ|` of `y_ss`;
//!   `None` when the response never departed (never reached `departure`): a response that
//!   never moved has not settled, it never started (it reported 0 s for a loop with Kp = 0).
//! - **steady-state error**: `r − y_ss`.
//!
//! Noise: crossings are first crossings, so noise larger than the `departure` band makes the dead
//! time early; noise larger than the settling band makes the response "not settled".

use crate::analysis::signal::{check_finite, check_len, check_same_len, check_time};
use crate::error::{Error, Result, check_range};

/// Levels and windows of the step metrics; [`Default`] gives the usual textbook values.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepOptions {
    /// Initial value `y0`; `None`: the mean of the samples before the step time, or 0 when there
    /// are none (response assumed at rest).
    pub initial_value: Option<f64>,
    /// Normalised level of the first departure (dead time), default 0.02.
    pub departure: f64,
    /// Lower rise-time level, default 0.1.
    pub rise_low: f64,
    /// Upper rise-time level, default 0.9.
    pub rise_high: f64,
    /// Half-width of the settling band as a share of |Δ|, default 0.02.
    pub settling_band: f64,
    /// Share of the post-step samples averaged for the steady-state value, default 0.1.
    pub final_window: f64,
}

impl Default for StepOptions {
    fn default() -> Self {
        Self {
            initial_value: None,
            departure: 0.02,
            rise_low: 0.1,
            rise_high: 0.9,
            settling_band: 0.02,
            final_window: 0.1,
        }
    }
}

/// Metrics of one step response; times in seconds after the step time.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepMetrics {
    /// Initial value `y0` used.
    pub initial_value: f64,
    /// First departure (normalised level `departure`); `None` if never reached.
    pub dead_time_s: Option<f64>,
    /// Time to 50 %; `None` if never reached.
    pub delay_time_s: Option<f64>,
    /// 10–90 % rise time; `None` if either level is never reached.
    pub rise_time_s: Option<f64>,
    /// Peak value of `y` after the step (in the step's direction).
    pub peak_value: f64,
    /// Time of the peak.
    pub peak_time_s: f64,
    /// Overshoot relative to the reference, % of |Δ| (≥ 0).
    pub overshoot_pct: f64,
    /// Overshoot relative to the steady-state value, % (≥ 0); `None` if not settled.
    pub overshoot_final_pct: Option<f64>,
    /// Time after which `y` stays in the settling band; `None` if not settled.
    pub settling_time_s: Option<f64>,
    /// Steady-state value `y_ss`; `None` if not settled.
    pub steady_state_value: Option<f64>,
    /// `r − y_ss`; `None` if not settled.
    pub steady_state_error: Option<f64>,
}

/// Step metrics with the default options (2 % departure, 10–90 % rise, 2 % settling band).
pub fn step_metrics(t: &[f64], y: &[f64], reference: f64, step_time: f64) -> Result<StepMetrics> {
    step_metrics_with(t, y, reference, step_time, &StepOptions::default())
}

/// Step metrics of the response `y(t)` to a step to `reference` at `step_time`.
///
/// Needs at least 3 samples at or after the step time, strictly increasing finite times, finite
/// values and `reference ≠ y0`.
pub fn step_metrics_with(
    t: &[f64],
    y: &[f64],
    reference: f64,
    step_time: f64,
    opts: &StepOptions,
) -> Result<StepMetrics> {
    check_len("t", t, 3)?;
    check_same_len("t", t, "y", y)?;
    check_time("t", t)?;
    check_finite("y", y)?;
    check_options(opts)?;
    if !reference.is_finite() {
        return Err(Error::param("reference", reference, "a finite number"));
    }
    let first = t.partition_point(|&ti| ti < step_time);
    let last_t = t.last().copied().unwrap_or(0.0);
    if !step_time.is_finite() || t.len() - first < 3 {
        return Err(Error::param(
            "step_time",
            step_time,
            format!(
                "a finite time with at least 3 samples at or after it (record ends at {last_t})"
            ),
        ));
    }
    let y0 = match opts.initial_value {
        Some(v) if v.is_finite() => v,
        Some(v) => return Err(Error::param("initial_value", v, "a finite number")),
        None if first > 0 => y[..first].iter().sum::<f64>() / first as f64,
        None => 0.0,
    };
    let delta = reference - y0;
    if !delta.is_finite() || delta.abs() <= 1e-300 {
        return Err(Error::param(
            "reference",
            reference,
            format!("a level different from the initial value {y0}"),
        ));
    }
    let tp = &t[first..];
    let x: Vec<f64> = y[first..].iter().map(|v| (v - y0) / delta).collect();
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::numerical(
            "step metrics",
            "normalised response overflows (step too small for the values)",
        ));
    }
    let rel = |time: f64| time - step_time;

    let dead = first_crossing(tp, &x, opts.departure, 0).map(|(tc, _)| rel(tc));
    let delay = first_crossing(tp, &x, 0.5, 0).map(|(tc, _)| rel(tc));
    let rise = first_crossing(tp, &x, opts.rise_low, 0).and_then(|(t_lo, i_lo)| {
        first_crossing(tp, &x, opts.rise_high, i_lo).map(|(t_hi, _)| t_hi - t_lo)
    });

    let (i_peak, x_peak) =
        x.iter()
            .copied()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |(ib, xb), (i, v)| {
                if v > xb { (i, v) } else { (ib, xb) }
            });
    let peak_value = y0 + x_peak * delta;
    let peak_time = rel(tp[i_peak]);
    let overshoot_pct = (100.0 * (x_peak - 1.0)).max(0.0);

    // Steady state from the final window.
    let n = x.len();
    let n_final = ((n as f64 * opts.final_window).ceil() as usize).clamp(1, n);
    let tail = &x[n - n_final..];
    let x_ss = tail.iter().sum::<f64>() / n_final as f64;
    let band = opts.settling_band;
    let settled = tail.iter().all(|&v| (v - x_ss).abs() <= band);
    let (settling, ss_value, ss_error, os_final) = if settled {
        let y_ss = y0 + x_ss * delta;
        let settling = if dead.is_some() {
            settling_time(tp, &x, x_ss, band).map(rel)
        } else {
            None
        };
        let os_final = if x_ss > 0.0 {
            Some((100.0 * (x_peak - x_ss) / x_ss).max(0.0))
        } else {
            None
        };
        (settling, Some(y_ss), Some(reference - y_ss), os_final)
    } else {
        (None, None, None, None)
    };

    Ok(StepMetrics {
        initial_value: y0,
        dead_time_s: dead,
        delay_time_s: delay,
        rise_time_s: rise,
        peak_value,
        peak_time_s: peak_time,
        overshoot_pct,
        overshoot_final_pct: os_final,
        settling_time_s: settling,
        steady_state_value: ss_value,
        steady_state_error: ss_error,
    })
}

fn check_options(o: &StepOptions) -> Result<()> {
    check_range("departure", o.departure, 0.0, 1.0)?;
    check_range("rise_low", o.rise_low, 0.0, 1.0)?;
    check_range("rise_high", o.rise_high, 0.0, 1.0)?;
    if o.rise_high <= o.rise_low {
        return Err(Error::param(
            "rise_high",
            o.rise_high,
            format!("a level above rise_low = {}", o.rise_low),
        ));
    }
    check_range("settling_band", o.settling_band, 0.0, 1.0)?;
    if o.settling_band <= 0.0 {
        return Err(Error::param(
            "settling_band",
            o.settling_band,
            "a share in (0, 1]",
        ));
    }
    check_range("final_window", o.final_window, 0.0, 1.0)?;
    if o.final_window <= 0.0 {
        return Err(Error::param(
            "final_window",
            o.final_window,
            "a share in (0, 1]",
        ));
    }
    Ok(())
}

/// First time at or after sample `from` at which `x` reaches `level` (from below), linearly
/// interpolated; also returns the index of the sample at or after the crossing.
fn first_crossing(t: &[f64], x: &[f64], level: f64, from: usize) -> Option<(f64, usize)> {
    let i = from + x.get(from..)?.iter().position(|&v| v >= level)?;
    if i == 0 || x[i - 1] >= level {
        return Some((t[i], i));
    }
    let (x0, x1) = (x[i - 1], x[i]);
    let frac = (level - x0) / (x1 - x0);
    Some((t[i - 1] + frac * (t[i] - t[i - 1]), i))
}

/// Time (absolute) after which `x` stays within `x_ss ± band`, interpolating the entry into the
/// band after the last sample outside it; the first sample's time if it never leaves.
fn settling_time(t: &[f64], x: &[f64], x_ss: f64, band: f64) -> Option<f64> {
    let outside = |v: f64| (v - x_ss).abs() > band;
    let Some(k) = x.iter().rposition(|&v| outside(v)) else {
        return t.first().copied();
    };
    let (t0, t1) = (*t.get(k)?, *t.get(k + 1)?);
    let (x0, x1) = (x[k], x[k + 1]);
    // Edge of the band that the segment crosses on its way in.
    let edge = if x0 > x_ss { x_ss + band } else { x_ss - band };
    let frac = ((edge - x0) / (x1 - x0)).clamp(0.0, 1.0);
    Some(t0 + frac * (t1 - t0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramp_then_hold_has_exact_interpolated_levels() {
        // y rises linearly from 0 at t = 1 to 2 at t = 2, then holds: Δ = 2.
        let t: Vec<f64> = (0..=400).map(|k| k as f64 * 0.01).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&ti| (2.0 * (ti - 1.0)).clamp(0.0, 2.0))
            .collect();
        let m = step_metrics(&t, &y, 2.0, 1.0).unwrap();
        assert!((m.rise_time_s.unwrap() - 0.8).abs() < 1e-9, "{m:?}");
        assert!((m.delay_time_s.unwrap() - 0.5).abs() < 1e-9, "{m:?}");
        assert!((m.dead_time_s.unwrap() - 0.02).abs() < 1e-9, "{m:?}");
        assert!((m.settling_time_s.unwrap() - 0.98).abs() < 1e-9, "{m:?}");
        assert_eq!(m.overshoot_pct, 0.0);
        assert!(m.steady_state_error.unwrap().abs() < 1e-12);
    }

    #[test]
    fn never_settling_response_gives_none_not_nan() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 1e-3).collect();
        let y: Vec<f64> = t.iter().map(|&ti| 1.0 + (60.0 * ti).sin()).collect();
        let m = step_metrics(&t, &y, 1.0, 0.0).unwrap();
        assert!(m.settling_time_s.is_none() && m.steady_state_error.is_none());
        assert!((m.overshoot_pct - 100.0).abs() < 0.1, "{m:?}");
    }

    #[test]
    fn bad_inputs_are_errors() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let y = [0.0, 1.0, 1.0, 1.0];
        assert!(step_metrics(&t, &y, 0.0, 0.0).is_err()); // no step
        assert!(step_metrics(&t, &y, 1.0, 2.5).is_err()); // too few samples after
        assert!(step_metrics(&t, &y[..3], 1.0, 0.0).is_err());
        let opts = StepOptions {
            rise_low: 0.9,
            rise_high: 0.1,
            ..Default::default()
        };
        assert!(step_metrics_with(&t, &y, 1.0, 0.0, &opts).is_err());
    }
}
