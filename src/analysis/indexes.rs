//! Performance indexes of an error signal e(t) (thesis 5.3.2, eq 5.6–5.12): the costs that the
//! optimal tuning minimises over a speed-step error.
//!
//! | index | thesis | integral |
//! |---|---|---|
//! | ITAE | eq 5.6 | ∫ t·abs(e) dt |
//! | ITSE | eq 5.7 | ∫ t·e² dt |
//! | IAE | eq 5.8 | ∫ abs(e) dt |
//! | ISE | eq 5.9 | ∫ e² dt |
//! | ISE + ė² | eq 5.10 | ∫ (e² + ė²) dt |
//! | IAE + abs(ė) | eq 5.11 | ∫ (abs(e) + abs(ė)) dt |
//! | ITSE from the first crossing | eq 5.12 | ∫ from t₀ of t·e² dt |
//!
//! All integrals run over the record by the trapezoidal rule on the sampled integrand. The time
//! weight is the time value as given (the thesis's Simulink clock), so pass times that start at 0
//! at the step. `ė` is the numerical derivative of [`derivative`] (central differences inside,
//! one-sided at the ends). In eq 5.12, `t₀` is the first crossing of feedback and command, i.e. the
//! first time e(t) reaches zero or changes sign from its initial sign (linearly interpolated):
//! the "first rising triangular part" is left out. If e never crosses, `t₀` is the record's start,
//! so a response that never reaches the command is not rewarded with a small cost.

use crate::analysis::signal::check_sample_period;
use crate::analysis::signal::{
    check_finite, check_len, check_same_len, check_time, derivative, finite_or_err, uniform_times,
};
use crate::error::Result;

/// One of the thesis's cost functions, for choosing the optimiser's cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum PerformanceIndex {
    /// Integral of absolute error, eq 5.8.
    Iae,
    /// Integral of squared error, eq 5.9.
    Ise,
    /// Integral of time-weighted absolute error, eq 5.6.
    Itae,
    /// Integral of time-weighted squared error, eq 5.7 (the thesis's choice, tables 6.1–6.2).
    Itse,
    /// Integral of squared error plus squared error derivative, eq 5.10.
    IseDerivative,
    /// Integral of absolute error plus absolute error derivative, eq 5.11.
    IaeDerivative,
    /// ITSE from the first crossing of feedback and command, eq 5.12.
    ItseFirstCrossing,
}

impl PerformanceIndex {
    /// All seven, in the order of the thesis's list (eq 5.6 to 5.12).
    pub const ALL: [PerformanceIndex; 7] = [
        PerformanceIndex::Itae,
        PerformanceIndex::Itse,
        PerformanceIndex::Iae,
        PerformanceIndex::Ise,
        PerformanceIndex::IseDerivative,
        PerformanceIndex::IaeDerivative,
        PerformanceIndex::ItseFirstCrossing,
    ];

    /// Short label as in the thesis (e.g. `"ITSE"`, `"ISE + ė²"`).
    pub fn label(self) -> &'static str {
        match self {
            PerformanceIndex::Iae => "IAE",
            PerformanceIndex::Ise => "ISE",
            PerformanceIndex::Itae => "ITAE",
            PerformanceIndex::Itse => "ITSE",
            PerformanceIndex::IseDerivative => "ISE + ė²",
            PerformanceIndex::IaeDerivative => "IAE + |ė|",
            PerformanceIndex::ItseFirstCrossing => "ITSE from first crossing",
        }
    }

    /// The thesis equation number (e.g. `"5.7"`).
    pub fn equation(self) -> &'static str {
        match self {
            PerformanceIndex::Itae => "5.6",
            PerformanceIndex::Itse => "5.7",
            PerformanceIndex::Iae => "5.8",
            PerformanceIndex::Ise => "5.9",
            PerformanceIndex::IseDerivative => "5.10",
            PerformanceIndex::IaeDerivative => "5.11",
            PerformanceIndex::ItseFirstCrossing => "5.12",
        }
    }

    /// This index of the error `e` sampled at times `t`.
    pub fn evaluate(self, t: &[f64], e: &[f64]) -> Result<f64> {
        validate(t, e)?;
        let v = match self {
            PerformanceIndex::Iae => trapz(t, e, |_, v| v.abs()),
            PerformanceIndex::Ise => trapz(t, e, |_, v| v * v),
            PerformanceIndex::Itae => trapz(t, e, |ti, v| ti * v.abs()),
            PerformanceIndex::Itse => trapz(t, e, |ti, v| ti * v * v),
            PerformanceIndex::IseDerivative => {
                let d = derivative(t, e)?;
                trapz(t, e, |_, v| v * v) + trapz(t, &d, |_, v| v * v)
            }
            PerformanceIndex::IaeDerivative => {
                let d = derivative(t, e)?;
                trapz(t, e, |_, v| v.abs()) + trapz(t, &d, |_, v| v.abs())
            }
            PerformanceIndex::ItseFirstCrossing => itse_from_first_crossing(t, e).0,
        };
        finite_or_err(self.label(), v)
    }
}

/// All seven indexes of one error record.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PerformanceIndexes {
    /// ∫ abs(e) dt, eq 5.8.
    pub iae: f64,
    /// ∫ e² dt, eq 5.9.
    pub ise: f64,
    /// ∫ t·abs(e) dt, eq 5.6.
    pub itae: f64,
    /// ∫ t·e² dt, eq 5.7.
    pub itse: f64,
    /// ∫ (e² + ė²) dt, eq 5.10.
    pub ise_derivative: f64,
    /// ∫ (abs(e) + abs(ė)) dt, eq 5.11.
    pub iae_derivative: f64,
    /// ∫ from t₀ of t·e² dt, eq 5.12.
    pub itse_first_crossing: f64,
    /// The first crossing t₀ (s, same clock as `t`); `None` if e never crosses zero.
    pub first_crossing_s: Option<f64>,
}

impl PerformanceIndexes {
    /// The value of one index.
    pub fn get(&self, index: PerformanceIndex) -> f64 {
        match index {
            PerformanceIndex::Iae => self.iae,
            PerformanceIndex::Ise => self.ise,
            PerformanceIndex::Itae => self.itae,
            PerformanceIndex::Itse => self.itse,
            PerformanceIndex::IseDerivative => self.ise_derivative,
            PerformanceIndex::IaeDerivative => self.iae_derivative,
            PerformanceIndex::ItseFirstCrossing => self.itse_first_crossing,
        }
    }
}

/// All seven indexes of the error `e` sampled at the strictly increasing times `t` (≥ 2 samples).
pub fn performance_indexes(t: &[f64], e: &[f64]) -> Result<PerformanceIndexes> {
    validate(t, e)?;
    let d = derivative(t, e)?;
    let iae = trapz(t, e, |_, v| v.abs());
    let ise = trapz(t, e, |_, v| v * v);
    let (itse_fc, crossing) = itse_from_first_crossing(t, e);
    let out = PerformanceIndexes {
        iae,
        ise,
        itae: trapz(t, e, |ti, v| ti * v.abs()),
        itse: trapz(t, e, |ti, v| ti * v * v),
        ise_derivative: ise + trapz(t, &d, |_, v| v * v),
        iae_derivative: iae + trapz(t, &d, |_, v| v.abs()),
        itse_first_crossing: itse_fc,
        first_crossing_s: crossing,
    };
    for v in [
        out.iae,
        out.ise,
        out.itae,
        out.itse,
        out.ise_derivative,
        out.iae_derivative,
        out.itse_first_crossing,
    ] {
        finite_or_err("performance indexes", v)?;
    }
    Ok(out)
}

/// [`performance_indexes`] for an error sampled at `t = k · ts`, `k = 0, 1, …`.
pub fn performance_indexes_uniform(ts: f64, e: &[f64]) -> Result<PerformanceIndexes> {
    check_sample_period(ts)?;
    performance_indexes(&uniform_times(ts, e.len()), e)
}

fn validate(t: &[f64], e: &[f64]) -> Result<()> {
    check_len("t", t, 2)?;
    check_same_len("t", t, "e", e)?;
    check_time("t", t)?;
    check_finite("e", e)
}

/// Trapezoidal rule on the sampled integrand `f(t_k, v_k)`.
fn trapz(t: &[f64], v: &[f64], f: impl Fn(f64, f64) -> f64) -> f64 {
    t.windows(2)
        .zip(v.windows(2))
        .map(|(tw, vw)| 0.5 * (tw[1] - tw[0]) * (f(tw[0], vw[0]) + f(tw[1], vw[1])))
        .sum()
}

/// First time e reaches zero or leaves its initial sign, interpolated; with its sample index
/// (the first sample at or after the crossing).
pub fn first_crossing(t: &[f64], e: &[f64]) -> Option<(f64, usize)> {
    let i0 = e.iter().position(|&v| v != 0.0)?;
    let sign = e[i0].signum();
    let k = i0 + e.get(i0..)?.iter().position(|&v| v * sign <= 0.0)?;
    let (tk, ek) = (*t.get(k)?, e[k]);
    if ek == 0.0 {
        return Some((tk, k));
    }
    let (tp, ep) = (t[k - 1], e[k - 1]);
    Some((tp + ep / (ep - ek) * (tk - tp), k))
}

/// Eq 5.12 and the crossing used (`None` and the whole-record ITSE if e never crosses).
fn itse_from_first_crossing(t: &[f64], e: &[f64]) -> (f64, Option<f64>) {
    let Some((t0, k)) = first_crossing(t, e) else {
        return (trapz(t, e, |ti, v| ti * v * v), None);
    };
    // e(t0) = 0, so the partial first interval is a triangle-like trapezoid up to t[k].
    let head = 0.5 * (t[k] - t0) * (t[k] * e[k] * e[k]);
    (head + trapz(&t[k..], &e[k..], |ti, v| ti * v * v), Some(t0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_is_interpolated() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let e = [2.0, 1.0, -1.0, -0.5];
        let (t0, k) = first_crossing(&t, &e).unwrap();
        assert_eq!((t0, k), (1.5, 2));
        assert!(first_crossing(&t, &[1.0, 0.5, 0.2, 0.1]).is_none());
        assert!(first_crossing(&t, &[0.0; 4]).is_none());
    }

    #[test]
    fn evaluate_agrees_with_the_bundle() {
        let t: Vec<f64> = (0..500).map(|k| k as f64 * 0.01).collect();
        let e: Vec<f64> = t.iter().map(|&x| (-x).exp() * (3.0 * x).cos()).collect();
        let all = performance_indexes(&t, &e).unwrap();
        for idx in PerformanceIndex::ALL {
            assert_eq!(
                idx.evaluate(&t, &e).unwrap(),
                all.get(idx),
                "{}",
                idx.label()
            );
        }
    }
}
