//! Exact frequency responses of non-rational models: products, sums and feedback loops of
//! rational models, gains, fractional powers s^α and pure delays e^{−sT}, with the FOPID
//! controller in both of the thesis's forms.
//!
//! Nothing is approximated: (jω)^α = ω^α e^{jαπ/2} and e^{−jωT} are evaluated as written, so a
//! loop `L = C_fopid · G_plant · e^{−sT}` can be analysed (margins, Ms, bandwidth through
//! [`FrequencyResponse`]) before any realization of s^α is chosen. A discrete rational term is
//! evaluated at e^{jωT} and caps the model's Nyquist limit; mixing it with continuous terms is
//! the usual frequency-domain view of a sampled controller on a continuous plant (hold and
//! aliasing effects not included).

use std::f64::consts::FRAC_PI_2;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lti::frequency::{FrequencyResponse, domain_nyquist};
use crate::lti::zpk::Zpk;

/// A frequency-domain model as an expression tree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FrequencyModel {
    /// A real gain.
    Gain { k: f64 },
    /// A rational model (continuous or discrete).
    Rational { zpk: Zpk },
    /// The fractional operator s^α (α is the exponent of s: α = −0.9 integrates).
    Power { alpha: f64 },
    /// A pure delay e^{−sT}, T ≥ 0 in seconds.
    Delay { t: f64 },
    /// The product of the factors (empty: 1).
    Product { factors: Vec<FrequencyModel> },
    /// The sum of the terms (empty: 0).
    Sum { terms: Vec<FrequencyModel> },
    /// Negative feedback: forward / (1 + forward · back).
    Feedback {
        forward: Box<FrequencyModel>,
        back: Box<FrequencyModel>,
    },
}

fn finite(name: &str, v: f64) -> Result<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Error::param(name, v, "a finite number"))
    }
}

impl From<Zpk> for FrequencyModel {
    fn from(zpk: Zpk) -> Self {
        FrequencyModel::Rational { zpk }
    }
}

impl FrequencyModel {
    /// A real gain `k` (finite).
    pub fn gain(k: f64) -> Result<Self> {
        Ok(FrequencyModel::Gain {
            k: finite("gain", k)?,
        })
    }

    /// The exact fractional operator s^α (α finite; negative integrates).
    pub fn power(alpha: f64) -> Result<Self> {
        Ok(FrequencyModel::Power {
            alpha: finite("alpha", alpha)?,
        })
    }

    /// The pure delay e^{−sT} (T ≥ 0 seconds).
    pub fn delay(t: f64) -> Result<Self> {
        if !(t.is_finite() && t >= 0.0) {
            return Err(Error::param("delay", t, "a finite number of seconds ≥ 0"));
        }
        Ok(FrequencyModel::Delay { t })
    }

    /// A rational term.
    pub fn rational(zpk: Zpk) -> Self {
        FrequencyModel::Rational { zpk }
    }

    /// `self · other` (flattening nested products).
    pub fn times(self, other: FrequencyModel) -> Self {
        let mut factors = match self {
            FrequencyModel::Product { factors } => factors,
            x => vec![x],
        };
        match other {
            FrequencyModel::Product { factors: more } => factors.extend(more),
            x => factors.push(x),
        }
        FrequencyModel::Product { factors }
    }

    /// `self + other` (flattening nested sums).
    pub fn plus(self, other: FrequencyModel) -> Self {
        let mut terms = match self {
            FrequencyModel::Sum { terms } => terms,
            x => vec![x],
        };
        match other {
            FrequencyModel::Sum { terms: more } => terms.extend(more),
            x => terms.push(x),
        }
        FrequencyModel::Sum { terms }
    }

    /// Negative feedback around `self` with `back` in the return path: self / (1 + self·back).
    pub fn feedback(self, back: FrequencyModel) -> Self {
        FrequencyModel::Feedback {
            forward: Box::new(self),
            back: Box::new(back),
        }
    }

    /// Unity negative feedback: self / (1 + self), the complementary sensitivity of a loop.
    pub fn unity_feedback(self) -> Self {
        self.feedback(FrequencyModel::Gain { k: 1.0 })
    }

    /// FOPID in parallel form `Kp + Ki s^λ + Kd s^μ` (λ, μ exponents of s; λ = −1, μ = 1 is
    /// the integer PID). Gains and exponents must be finite.
    pub fn fopid_parallel(kp: f64, ki: f64, lambda: f64, kd: f64, mu: f64) -> Result<Self> {
        let p = Self::gain(kp)?;
        let i = Self::gain(ki)?.times(Self::power_named("lambda", lambda)?);
        let d = Self::gain(kd)?.times(Self::power_named("mu", mu)?);
        Ok(p.plus(i).plus(d))
    }

    /// FOPID in the thesis's tuning form `Kp [1 + Ki s^λ] + Kd s^μ` (eq 5.5).
    pub fn fopid_tuning(kp: f64, ki: f64, lambda: f64, kd: f64, mu: f64) -> Result<Self> {
        finite("kp", kp)?;
        finite("ki", ki)?;
        // Kp[1 + Ki s^λ] = Kp + (Kp·Ki) s^λ.
        Self::fopid_parallel(kp, kp * ki, lambda, kd, mu)
    }

    fn power_named(name: &str, alpha: f64) -> Result<Self> {
        Ok(FrequencyModel::Power {
            alpha: finite(name, alpha)?,
        })
    }

    /// The response at `w` rad/s.
    pub fn eval(&self, w: f64) -> Complex64 {
        let one = Complex64::new(1.0, 0.0);
        match self {
            FrequencyModel::Gain { k } => Complex64::new(*k, 0.0),
            FrequencyModel::Rational { zpk } => zpk.freq_response(w),
            FrequencyModel::Power { alpha } => power_response(*alpha, w),
            FrequencyModel::Delay { t } => Complex64::from_polar(1.0, -w * t),
            FrequencyModel::Product { factors } => factors.iter().map(|f| f.eval(w)).product(),
            FrequencyModel::Sum { terms } => terms.iter().map(|f| f.eval(w)).sum(),
            FrequencyModel::Feedback { forward, back } => {
                let f = forward.eval(w);
                f / (one + f * back.eval(w))
            }
        }
    }

    /// The lowest Nyquist limit of the discrete rational terms, if any.
    pub fn nyquist(&self) -> Option<f64> {
        let min = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(x), Some(y)) => Some(x.min(y)),
            (x, None) => x,
            (None, y) => y,
        };
        match self {
            FrequencyModel::Rational { zpk } => domain_nyquist(zpk.domain),
            FrequencyModel::Product { factors: v } | FrequencyModel::Sum { terms: v } => {
                v.iter().map(|f| f.nyquist()).fold(None, min)
            }
            FrequencyModel::Feedback { forward, back } => min(forward.nyquist(), back.nyquist()),
            _ => None,
        }
    }
}

/// (jω)^α on the principal branch: |ω|^α e^{±jαπ/2} (conjugate for ω < 0). At ω = 0 the limit:
/// 0 for α > 0, 1 for α = 0, infinite for α < 0.
pub fn power_response(alpha: f64, w: f64) -> Complex64 {
    if w == 0.0 {
        return match alpha.partial_cmp(&0.0) {
            Some(std::cmp::Ordering::Greater) => Complex64::new(0.0, 0.0),
            Some(std::cmp::Ordering::Equal) => Complex64::new(1.0, 0.0),
            _ => Complex64::new(f64::INFINITY, 0.0),
        };
    }
    Complex64::from_polar(w.abs().powf(alpha), w.signum() * alpha * FRAC_PI_2)
}

impl FrequencyResponse for FrequencyModel {
    fn freq_response(&self, w: f64) -> Complex64 {
        self.eval(w)
    }
    fn nyquist_limit(&self) -> Option<f64> {
        self.nyquist()
    }
}
