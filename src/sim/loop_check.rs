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

use num_complex::Complex64;
use serde::Serialize;

use crate::control::{Fopid, FopidParams};
use crate::error::Result;
use crate::lti::{FnResponse, GridOptions, peak_sensitivity, stability_margins};
use crate::plant::AxisModel;
use crate::shaping::{Shaping, ShapingRuntime};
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

/// The simulated step's error must fall below this fraction of its peak for the loop to count
/// as stable.
pub const STABLE_DECAY: f64 = 0.5;

/// Aliases summed in the plant's sampled-data response of the check.
const LOOP_ALIASES: usize = 20;

/// The speed loop as the check sees it: the realized discrete controller (the servo unit's
/// [`Fopid`] at [`TS`]) times the plant's sampled-data response (zero-order hold, delay,
/// bi-quads, sensor errors off). The check's margins and Ms, and any Bode plot of the loop that
/// should agree with them, are taken from here.
#[derive(Debug, Clone)]
pub struct SpeedLoop {
    fopid: Fopid,
    plant: AxisModel,
    shaping: ShapingRuntime,
}

impl SpeedLoop {
    /// The loop of `controller` on `model` (the controller validated and realized first).
    pub fn new(model: &AxisModel, controller: &FopidParams) -> Result<Self> {
        Self::with_shaping(model, controller, &Shaping::none())
    }

    /// The loop with the filters and the observer of `shaping` between the controller and the
    /// plant.
    pub fn with_shaping(
        model: &AxisModel,
        controller: &FopidParams,
        shaping: &Shaping,
    ) -> Result<Self> {
        controller.validate()?;
        Ok(Self {
            fopid: Fopid::new(controller.clone(), TS)?,
            plant: model.without_sensor_errors(),
            shaping: ShapingRuntime::new(shaping, TS)?,
        })
    }

    /// The realized controller C at `w` (rad/s).
    pub fn controller(&self, w: f64) -> Complex64 {
        self.fopid.freq_response(w)
    }

    /// The plant's sampled-data response P at `w` (rad/s), as the controller's output sees
    /// it: through the filters, with the observer closed around it.
    pub fn plant(&self, w: f64) -> Complex64 {
        let p = self
            .plant
            .sampled_frequency_response(w, TS, 0.0, LOOP_ALIASES);
        self.shaping.shaped_plant(p, w)
    }

    /// The open loop L = C·P at `w` (rad/s).
    pub fn open_loop(&self, w: f64) -> Complex64 {
        self.controller(w) * self.plant(w)
    }
}

/// One frequency of the loop's Bode plot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LoopPoint {
    pub f_hz: f64,
    /// Open loop L = C·P.
    pub open_loop: Complex64,
    /// Closed loop T = L / (1 + L): speed demand → gyro rate.
    pub closed_loop: Complex64,
    /// Sensitivity S = 1 / (1 + L): what of a disturbance (or the demand, as error) remains.
    pub sensitivity: Complex64,
}

/// The open loop, closed loop and sensitivity of `controller` on `model` at `f_hz`, from the
/// same [`SpeedLoop`] as [`check_speed_loop`], so the figures agree with the check's.
pub fn loop_bode(
    model: &AxisModel,
    controller: &FopidParams,
    f_hz: &[f64],
) -> Result<Vec<LoopPoint>> {
    loop_bode_shaped(model, controller, &Shaping::none(), f_hz)
}

/// [`loop_bode`] with the filters and the observer of `shaping` in the loop.
pub fn loop_bode_shaped(
    model: &AxisModel,
    controller: &FopidParams,
    shaping: &Shaping,
    f_hz: &[f64],
) -> Result<Vec<LoopPoint>> {
    let lp = SpeedLoop::with_shaping(model, controller, shaping)?;
    let one = Complex64::new(1.0, 0.0);
    Ok(f_hz
        .iter()
        .map(|&f| {
            let l = lp.open_loop(2.0 * std::f64::consts::PI * f);
            LoopPoint {
                f_hz: f,
                open_loop: l,
                closed_loop: l / (one + l),
                sensitivity: one / (one + l),
            }
        })
        .collect())
}

/// Checks the speed loop of `controller` on `model`.
pub fn check_speed_loop(model: &AxisModel, controller: &FopidParams) -> Result<LoopCheck> {
    check_speed_loop_shaped(model, controller, &Shaping::none())
}

/// [`check_speed_loop`] with the filters and the observer of `shaping` in the loop (in the
/// margins and in the simulated step alike).
pub fn check_speed_loop_shaped(
    model: &AxisModel,
    controller: &FopidParams,
    shaping: &Shaping,
) -> Result<LoopCheck> {
    let lp = SpeedLoop::with_shaping(model, controller, shaping)?;
    let plant = &lp.plant;
    let l = FnResponse::new(|w| lp.open_loop(w));
    let opts = GridOptions::new(
        2.0 * std::f64::consts::PI * 0.05,
        0.999 * std::f64::consts::PI / TS,
        200,
    )?;
    let m = stability_margins(&l, &opts)?;
    let ms = peak_sensitivity(&l, &opts)?.value;
    let decay = simulated_decay_shaped(plant, controller, shaping)?;
    let stable = decay.is_finite() && decay < STABLE_DECAY;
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

/// The check's stability test on the full simulator (also the tuner's for a nonlinear plant):
/// simulates a 1 °/s speed step for 3 s; returns max |e| over the last 0.5 s divided by the
/// peak |e| after the step (∞ when the loop diverged).
pub fn simulated_decay(model: &AxisModel, controller: &FopidParams) -> Result<f64> {
    simulated_decay_shaped(model, controller, &Shaping::none())
}

/// [`simulated_decay`] with `shaping` in the loop.
pub fn simulated_decay_shaped(
    model: &AxisModel,
    controller: &FopidParams,
    shaping: &Shaping,
) -> Result<f64> {
    let mut axis = AxisServo::new(model, controller.clone(), LoopSettings::default(), 0)?;
    axis.set_shaping(shaping)?;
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

    #[test]
    fn the_loop_bode_agrees_with_the_check() {
        let model = AxisModel::default_for(Axis::Traverse);
        let foc = FopidParams::pi_lambda(0.6395, 19.6296, -0.9799);
        let c = check_speed_loop(&model, &foc).unwrap();
        let p = loop_bode(&model, &foc, &[c.crossover_hz, c.gain_margin_hz]).unwrap();
        // |L| = 1 at the gain crossover, its phase is 180° + PM below zero there; at the phase
        // crossover |L| is the gain margin below 0 dB.
        let db = |z: Complex64| 20.0 * z.norm().log10();
        assert!(db(p[0].open_loop).abs() < 0.01, "{:?}", p[0]);
        let ph = p[0].open_loop.arg().to_degrees();
        assert!((ph + 180.0 - c.phase_margin_deg).abs() < 0.1, "{ph} {c:?}");
        assert!(
            (db(p[1].open_loop) + c.gain_margin_db).abs() < 0.05,
            "{:?}",
            p[1]
        );
        for q in &p {
            let one = Complex64::new(1.0, 0.0);
            assert!((q.closed_loop + q.sensitivity - one).norm() < 1e-12);
        }
    }
}
