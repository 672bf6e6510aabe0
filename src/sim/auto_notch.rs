//! Auto-notch: from the model in use (identified or shipped) and a controller, proposes a
//! notch at every resonance that limits the loop — where the open loop |L| comes within
//! [`NEAR_DB`] of 0 dB, or where the sensitivity peaks — and reports the loop before and after
//! each, so the user can accept, edit or drop them. It sits beside the loop check it relies on
//! (not in `shaping`, which the simulated firmware runs: that would close a circle).

use serde::Serialize;

use crate::control::FopidParams;
use crate::error::Result;
use crate::plant::AxisModel;
use crate::sim::loop_check::{LoopCheck, check_speed_loop_shaped, loop_bode_shaped};

use crate::shaping::{FilterSpec, MAX_FILTERS, Shaping};

/// A resonance whose open-loop gain is within this of 0 dB limits the loop.
pub const NEAR_DB: f64 = 12.0;

/// The notch should bring |L| at the resonance this far below 0 dB.
pub const TARGET_DB: f64 = -15.0;

/// One proposed notch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NotchProposal {
    pub notch: FilterSpec,
    /// The resonance (the model's bi-quad pole) it sits on.
    pub resonance_hz: f64,
    /// |L| at the resonance before (dB).
    pub loop_gain_db: f64,
    /// Why it is proposed.
    pub reason: String,
}

/// The proposals and the loop before and after all of them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AutoNotch {
    pub proposals: Vec<NotchProposal>,
    pub before: LoopCheck,
    pub after: LoopCheck,
    /// The shaping with every proposal added to `base`.
    pub shaping: Shaping,
}

/// Proposes notches for `controller` on `model`, on top of the shaping `base` (its filters are
/// kept; at most [`MAX_FILTERS`] in all).
pub fn auto_notch(
    model: &AxisModel,
    controller: &FopidParams,
    base: &Shaping,
) -> Result<AutoNotch> {
    let before = check_speed_loop_shaped(model, controller, base)?;
    let res: Vec<f64> = model.biquads.iter().map(|b| b.pole_freq_hz).collect();
    let l = loop_bode_shaped(model, controller, base, &res)?;
    let ms_hz = before_peak_hz(model, controller, base)?;
    let mut proposals = Vec::new();
    for (b, p) in model.biquads.iter().zip(&l) {
        let gain_db = 20.0 * p.open_loop.norm().log10();
        let near_peak = ms_hz.is_some_and(|f| (f / b.pole_freq_hz).ln().abs() < 0.15);
        if gain_db < -NEAR_DB && !near_peak {
            continue;
        }
        if b.pole_freq_hz > crate::shaping::filter::max_freq_hz(crate::unit::TS) {
            continue;
        }
        // Deep enough to bring |L| to the target; as wide as the resonance, and at least a
        // tenth of its frequency so a model error of a few % stays inside the notch.
        let depth = (TARGET_DB - gain_db).clamp(-40.0, -6.0);
        let width = (4.0 * b.pole_damping * b.pole_freq_hz).max(0.1 * b.pole_freq_hz);
        let notch = FilterSpec::notch(b.pole_freq_hz, width, depth)?;
        proposals.push(NotchProposal {
            notch,
            resonance_hz: b.pole_freq_hz,
            loop_gain_db: gain_db,
            reason: if near_peak {
                format!("the sensitivity peaks here (|L| {gain_db:.1} dB)")
            } else {
                format!("|L| is {gain_db:.1} dB here, within {NEAR_DB} dB of 0 dB")
            },
        });
    }
    // The most limiting first, as many as the chain has room for.
    proposals.sort_by(|a, b| b.loop_gain_db.total_cmp(&a.loop_gain_db));
    proposals.truncate(MAX_FILTERS.saturating_sub(base.filters.len()));
    let mut shaping = base.clone();
    shaping.filters.extend(proposals.iter().map(|p| p.notch));
    let after = check_speed_loop_shaped(model, controller, &shaping)?;
    Ok(AutoNotch {
        proposals,
        before,
        after,
        shaping,
    })
}

/// Frequency (Hz) of the sensitivity peak when it lies above the crossover region (a
/// resonance), else `None`.
fn before_peak_hz(
    model: &AxisModel,
    controller: &FopidParams,
    base: &Shaping,
) -> Result<Option<f64>> {
    let grid: Vec<f64> = (0..400)
        .map(|i| 10f64.powf(0.5 + 2.15 * i as f64 / 399.0))
        .collect();
    let l = loop_bode_shaped(model, controller, base, &grid)?;
    let peak = l
        .iter()
        .max_by(|a, b| a.sensitivity.norm().total_cmp(&b.sensitivity.norm()))
        .map(|p| p.f_hz);
    Ok(peak.filter(|&f| f > 10.0))
}
