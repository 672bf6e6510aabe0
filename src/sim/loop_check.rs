//! The closed-loop check a change of speed controller gets before it is applied: is the speed
//! loop on the axis's model stable, and with what gain and phase margins and peak sensitivity
//! Ms — summarised as green / amber / red.
//!
//! Stability is decided by simulating the sampled-data loop exactly (the firmware model on the
//! axis's plant, noise off): a small speed step, then whether the error dies out or grows. The
//! margins and Ms come from the frequency response of the same loop, the realized discrete
//! controller times the plant's sampled-data response (zero-order hold, delay, bi-quads), so
//! they describe what the device would run, not the ideal operator. Margins alone cannot
//! prove stability with a delay and a fractional controller; the simulation can.

use serde::Serialize;

use crate::control::{Fopid, FopidParams};
use crate::error::Result;
use crate::lti::{FnResponse, GridOptions, peak_sensitivity, stability_margins};
use crate::plant::AxisModel;
use crate::sim::axis::{AxisServo, LoopSettings, Mode, TS, TrackInput};

/// Traffic-light summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Verdict {
    /// Stable with gain margin ≥ 6 dB, phase margin ≥ 40° and Ms ≤ 2.
    Green,
    /// Stable, but with less margin than that.
    Amber,
    /// Unstable (or the controller cannot be realized).
    Red,
}

/// The check's figures.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopCheck {
    pub stable: bool,
    /// Gain margin (dB) and its frequency (Hz); infinite/NaN when there is no phase crossover.
    pub gain_margin_db: f64,
    pub gain_margin_hz: f64,
    /// Phase margin (degrees) and the gain-crossover frequency (Hz).
    pub phase_margin_deg: f64,
    pub crossover_hz: f64,
    /// Peak sensitivity max |1/(1 + L)|.
    pub ms: f64,
    /// Ratio of the speed error's envelope at the end of the simulated step to its peak.
    pub decay: f64,
    pub verdict: Verdict,
}

/// Checks the speed loop of `controller` on `model`.
pub fn check_speed_loop(model: &AxisModel, controller: &FopidParams) -> Result<LoopCheck> {
    controller.validate()?;
    let fopid = Fopid::new(controller.clone(), TS)?;
    let plant = model.without_sensor_errors();
    let l = FnResponse::new(|w| {
        fopid.freq_response(w) * plant.sampled_frequency_response(w, TS, 0.0, 20)
    });
    let opts = GridOptions::new(
        2.0 * std::f64::consts::PI * 0.05,
        0.999 * std::f64::consts::PI / TS,
        200,
    )?;
    let m = stability_margins(&l, &opts)?;
    let ms = peak_sensitivity(&l, &opts)?.value;
    let decay = simulated_decay(&plant, controller)?;
    let stable = decay.is_finite() && decay < 0.5;
    let hz = |w: f64| w / (2.0 * std::f64::consts::PI);
    let verdict = if !stable {
        Verdict::Red
    } else if m.gm_db >= 6.0 && m.pm >= 40.0 && ms <= 2.0 {
        Verdict::Green
    } else {
        Verdict::Amber
    };
    Ok(LoopCheck {
        stable,
        gain_margin_db: m.gm_db,
        gain_margin_hz: hz(m.wcg),
        phase_margin_deg: m.pm,
        crossover_hz: hz(m.wcp),
        ms,
        decay,
        verdict,
    })
}

/// Simulates a 1 °/s speed step for 3 s; returns max |e| over the last 0.5 s divided by the
/// peak |e| after the step (∞ when the loop diverged).
fn simulated_decay(model: &AxisModel, controller: &FopidParams) -> Result<f64> {
    let mut axis = AxisServo::new(model, controller.clone(), LoopSettings::default(), 0)?;
    axis.set_mode(Mode::Speed);
    let step = 1f64.to_radians();
    axis.set_demand(step)?;
    let n = (3.0 / TS) as usize;
    let tail = (0.5 / TS) as usize;
    let (mut peak, mut last) = (0.0f64, 0.0f64);
    for k in 0..n {
        axis.tick(TrackInput::default(), false);
        let e = axis.signals().speed_error.abs();
        if !e.is_finite() || e > 1e3 * step {
            return Ok(f64::INFINITY);
        }
        peak = peak.max(e);
        if k >= n - tail {
            last = last.max(e);
        }
    }
    Ok(if peak > 0.0 { last / peak } else { 0.0 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::Axis;

    #[test]
    fn thesis_gains_pass_and_a_tenfold_gain_is_red() {
        let model = AxisModel::default_for(Axis::Traverse);
        let foc = FopidParams::pi_lambda(0.6395, 19.6296, -0.9799);
        let c = check_speed_loop(&model, &foc).unwrap();
        eprintln!("thesis FOC: {c:?}");
        // docs/gui.md: GREEN, GM 19.1 dB at 39.2 Hz, PM 46.5° at 3.1 Hz, Ms 1.36.
        assert!(c.stable, "{c:?}");
        assert_eq!(c.verdict, Verdict::Green, "{c:?}");
        let printed = |x: f64, decimals: usize| format!("{x:.decimals$}");
        assert_eq!(
            [
                printed(c.gain_margin_db, 1),
                printed(c.gain_margin_hz, 1),
                printed(c.phase_margin_deg, 1),
                printed(c.crossover_hz, 1),
                printed(c.ms, 2)
            ],
            ["19.1", "39.2", "46.5", "3.1", "1.36"],
            "{c:?}"
        );
        // Ten times the proportional gain puts the crossover beyond the resonances and the
        // delay's phase: the simulated loop diverges and the margins agree.
        let hot = FopidParams::pi_lambda(6.395, 19.6296, -0.9799);
        let h = check_speed_loop(&model, &hot).unwrap();
        eprintln!("Kp x10: {h:?}");
        assert!(!h.stable && h.verdict == Verdict::Red, "{h:?}");
        assert!(h.gain_margin_db < 0.0, "{h:?}");
    }
}
