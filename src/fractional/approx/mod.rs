//! Approximations of the fractional operator s^α (any α in (-2, 2), either sign), each
//! realized as zeros/poles/gain and as second-order sections.
//!
//! α is the exponent of s: α < 0 integrates (s^-0.9 is a fractional integral of order 0.9).
//! Continuous methods (Oustaloup, refined Oustaloup, Carlson, Matsuda) are discretized by a
//! chosen rule; direct methods (Muir's recursive Tustin, CFE and PSE of a generating function)
//! are discrete by construction.

//!
//! For |α| > 1 the band-limited methods split `s^α = s^n · s^(α−n)` and realize the integer
//! part `s^n` exactly (see [`integer`]); the details per method are in `docs/approximations.md`.

mod carlson;
mod gf;
mod integer;
mod matsuda;
mod muir;
mod oustaloup;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lti::{Discretization, Domain, Sos, Zpk, discretize};

pub use carlson::carlson;
pub use gf::{cfe, generating_series, pade, pse};
pub use integer::{integer_power, integer_power_discrete};
pub use matsuda::matsuda;
pub use muir::{muir, muir_polynomial};
pub use oustaloup::{oustaloup, refined_oustaloup};

/// The band [ωb, ωh] in rad/s used when a spec gives none (the thesis's, eq 5.1).
pub const DEFAULT_BAND: (f64, f64) = (1e-3, 1e3);

/// The approximation methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Oustaloup's recursive approximation (ORA), continuous, band [ωb, ωh].
    Oustaloup,
    /// Refined Oustaloup (Xue's modified filter), continuous, band [ωb, ωh].
    RefinedOustaloup,
    /// Recursive Tustin (Muir recursion), discrete.
    Muir,
    /// Continued-fraction expansion of a generating function, discrete.
    Cfe,
    /// Power-series expansion (Grünwald–Letnikov weights, finite length) of a generating
    /// function, discrete.
    Pse,
    /// Carlson's iteration, continuous.
    Carlson,
    /// Matsuda's method (interpolation of s^α at logarithmically spaced points), continuous.
    Matsuda,
}

impl Method {
    /// All methods, in the order the CLI lists them.
    pub const ALL: [Method; 7] = [
        Method::Oustaloup,
        Method::RefinedOustaloup,
        Method::Muir,
        Method::Cfe,
        Method::Pse,
        Method::Carlson,
        Method::Matsuda,
    ];

    /// The CLI name.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Oustaloup => "oustaloup",
            Method::RefinedOustaloup => "refined-oustaloup",
            Method::Muir => "muir",
            Method::Cfe => "cfe",
            Method::Pse => "pse",
            Method::Carlson => "carlson",
            Method::Matsuda => "matsuda",
        }
    }

    /// Whether the method produces a continuous realization (then discretized by a rule).
    pub fn is_continuous(&self) -> bool {
        matches!(
            self,
            Method::Oustaloup | Method::RefinedOustaloup | Method::Carlson | Method::Matsuda
        )
    }
}

impl std::str::FromStr for Method {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Method::ALL
            .iter()
            .copied()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                Error::param(
                    "method",
                    s,
                    "one of oustaloup, refined-oustaloup, muir, cfe, pse, carlson, matsuda",
                )
            })
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Generating functions of table 3.2 (the s ↔ z maps expanded by CFE or PSE).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rule {
    /// Forward Euler.
    Euler,
    /// Backward Euler.
    BackwardEuler,
    /// Tustin (bilinear).
    Tustin,
    /// Al-Alaoui (γ = 7/8 blend of backward Euler and Tustin).
    AlAlaoui,
    /// Implicit Adams (γ = 3/2 in the family of eq 3.58).
    Adams,
}

impl Rule {
    /// All rules, in the order the CLI lists them.
    pub const ALL: [Rule; 5] = [
        Rule::Euler,
        Rule::BackwardEuler,
        Rule::Tustin,
        Rule::AlAlaoui,
        Rule::Adams,
    ];

    /// The CLI name.
    pub fn name(&self) -> &'static str {
        match self {
            Rule::Euler => "euler",
            Rule::BackwardEuler => "backward-euler",
            Rule::Tustin => "tustin",
            Rule::AlAlaoui => "al-alaoui",
            Rule::Adams => "adams",
        }
    }

    /// γ of the family `s ≈ (1/T)(1 − z⁻¹)/(γ + (1 − γ) z⁻¹)` (thesis eq 3.58, table 3.2).
    pub fn gamma(&self) -> f64 {
        match self {
            Rule::Euler => 0.0,
            Rule::BackwardEuler => 1.0,
            Rule::Tustin => 0.5,
            Rule::AlAlaoui => 7.0 / 8.0,
            Rule::Adams => 1.5,
        }
    }

    /// The generating function itself, `w(z⁻¹) ≈ s`, evaluated at a point z.
    pub fn eval(&self, z: num_complex::Complex64, ts: f64) -> num_complex::Complex64 {
        let g = self.gamma();
        let q = 1.0 / z;
        (1.0 - q) / ((g + (1.0 - g) * q) * ts)
    }
}

impl std::str::FromStr for Rule {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        Rule::ALL
            .iter()
            .copied()
            .find(|r| r.name() == s)
            .ok_or_else(|| {
                Error::param(
                    "rule",
                    s,
                    "one of euler, backward-euler, tustin, al-alaoui, adams",
                )
            })
    }
}

impl std::fmt::Display for Rule {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What to approximate and how.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ApproxSpec {
    pub method: Method,
    /// Exponent of s, in (-2, 2).
    pub alpha: f64,
    /// Approximation order N (meaning per method: Oustaloup 2N+1 pole/zero pairs, Muir/CFE
    /// recursion degree, PSE memory length in samples, Carlson iterations, Matsuda points).
    pub order: usize,
    /// Generating function for CFE/PSE (default Tustin for CFE, backward Euler for PSE).
    pub rule: Option<Rule>,
    /// Band [ωb, ωh] in rad/s for the band-limited continuous methods.
    pub band: Option<(f64, f64)>,
    /// How continuous methods are discretized.
    pub discretization: Discretization,
}

/// A realization: the same system as zpk and as sections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Realization {
    pub zpk: Zpk,
    pub sos: Sos,
}

impl Realization {
    /// Wraps a zpk, computing its sections.
    pub fn from_zpk(zpk: Zpk) -> Self {
        let sos = zpk.to_sos();
        Self { zpk, sos }
    }
}

impl ApproxSpec {
    /// A spec with the defaults: no rule (the method's default), the default band, Tustin.
    pub fn new(method: Method, alpha: f64, order: usize) -> Self {
        Self {
            method,
            alpha,
            order,
            rule: None,
            band: None,
            discretization: Discretization::Tustin,
        }
    }

    /// The generating function used by CFE/PSE: the given rule, else Tustin (CFE) or backward
    /// Euler (PSE, the Grünwald–Letnikov weights).
    pub fn effective_rule(&self) -> Option<Rule> {
        match self.method {
            Method::Cfe => Some(self.rule.unwrap_or(Rule::Tustin)),
            Method::Pse => Some(self.rule.unwrap_or(Rule::BackwardEuler)),
            _ => None,
        }
    }

    /// The band in rad/s (the default band when none was given).
    pub fn effective_band(&self) -> (f64, f64) {
        self.band.unwrap_or(DEFAULT_BAND)
    }
}

/// Largest order accepted (the realizations stay accurate there; beyond it nothing improves).
pub const MAX_ORDER: usize = 30;

/// Smallest band edge ωb a band-limited method takes, rad/s.
pub const MIN_BAND_RAD_S: f64 = 1e-12;
/// Largest band edge ωh, rad/s: with [1e-300, 1e300] ORA's ratio (ωh/ωb) left f64 and its
/// zeros came out as −inf ("invalid zeros = -inf+0i").
pub const MAX_BAND_RAD_S: f64 = 1e12;

/// Realizes `spec` at sample period `ts` (discrete), or continuous when `ts` is `None` (only
/// for continuous methods).
///
/// α = 0 gives unity. Errors name the offending parameter: α outside (-2, 2) or not finite,
/// order 0 or above [`MAX_ORDER`], a band that is not 0 < ωb < ωh, a rule given to a method
/// that has none, a discrete method without `ts`, Carlson with an α it cannot reach.
pub fn realize(spec: &ApproxSpec, ts: Option<f64>) -> Result<Realization> {
    let alpha = spec.alpha;
    if !(alpha.is_finite() && alpha.abs() < 2.0) {
        return Err(Error::param("alpha", alpha, "a finite number in (-2, 2)"));
    }
    if spec.order == 0 || spec.order > MAX_ORDER {
        return Err(Error::param(
            "order",
            spec.order,
            format!("an integer in [1, {MAX_ORDER}]"),
        ));
    }
    if let Some(ts) = ts {
        crate::error::check_positive("ts", ts)?;
    }
    if spec.rule.is_some() && spec.effective_rule().is_none() {
        return Err(Error::param(
            "rule",
            spec.rule.map_or("", |r| r.name()),
            format!("no rule: only cfe and pse take one, not {}", spec.method),
        ));
    }
    let (wb, wh) = spec.effective_band();
    if spec.method.is_continuous() {
        crate::error::check_positive("wb", wb)?;
        for (name, w) in [("wb", wb), ("wh", wh)] {
            if !(MIN_BAND_RAD_S..=MAX_BAND_RAD_S).contains(&w) {
                return Err(Error::param(
                    name,
                    w,
                    format!(
                        "a band edge in [{}, {}] rad/s",
                        crate::error::Num(MIN_BAND_RAD_S),
                        crate::error::Num(MAX_BAND_RAD_S)
                    ),
                ));
            }
        }
        if !(wh.is_finite() && wh > wb) {
            return Err(Error::param(
                "wh",
                wh,
                format!(
                    "a finite frequency above wb = {} rad/s",
                    crate::error::Num(wb)
                ),
            ));
        }
    }
    let domain = match ts {
        Some(ts) => Domain::Discrete { ts },
        None => Domain::Continuous,
    };
    if alpha == 0.0 {
        return Ok(Realization::from_zpk(Zpk::gain_only(1.0, domain)));
    }
    if !spec.method.is_continuous() {
        let ts = require_ts(spec.method, ts)?;
        let zpk = match spec.method {
            // Beyond |α| = 1 the raw recursion is unstable: split off an exact Tustin s^(±1).
            Method::Muir if alpha.abs() > 1.0 => {
                let n = alpha.signum() as i32;
                muir(alpha - n as f64, spec.order, ts)?.series(&integer_power_discrete(
                    n,
                    ts,
                    Discretization::Tustin,
                )?)?
            }
            Method::Muir => muir(alpha, spec.order, ts)?,
            Method::Cfe => cfe(
                alpha,
                spec.order,
                spec.effective_rule().unwrap_or(Rule::Tustin),
                ts,
            )?,
            _ => pse(
                alpha,
                spec.order,
                spec.effective_rule().unwrap_or(Rule::BackwardEuler),
                ts,
            )?,
        };
        return Ok(Realization::from_zpk(zpk));
    }
    // Band-limited continuous methods: integer part n exact, fractional part approximated.
    let (n, frac) = split_alpha(spec.method, alpha);
    let frac_zpk = match spec.method {
        Method::Oustaloup => oustaloup(frac, spec.order, wb, wh)?,
        Method::RefinedOustaloup => refined_oustaloup(frac, spec.order, wb, wh)?,
        Method::Carlson => carlson(frac, spec.order, wb, wh)?,
        _ => matsuda(frac, spec.order, wb, wh)?,
    };
    // The refined filter's zero at s = 0 cancels one integrator of the split exactly.
    let (frac_zpk, n) = cancel_origin_zero(frac_zpk, n);
    let zpk = match ts {
        None => frac_zpk.series(&integer_power(n))?,
        Some(ts) => {
            let d = if frac == 0.0 {
                Zpk::gain_only(1.0, Domain::Discrete { ts })
            } else {
                discretize(&frac_zpk, ts, spec.discretization)?
            };
            d.series(&integer_power_discrete(n, ts, spec.discretization)?)?
        }
    };
    Ok(Realization::from_zpk(zpk))
}

/// Splits α into the exact integer part n and the part the method approximates.
///
/// Oustaloup, Carlson and Matsuda approximate any |β| ≤ 1 directly, so only |α| > 1 is split
/// (Muir likewise, with an exact Tustin `s^(±1)`)
/// (n = ±1, β = α ∓ 1, same sign). The refined Oustaloup filter is defined for 0 < β < 1 only,
/// so it always takes n = ⌊α⌋ (for α in (−1, 0): s^α = s^-1 · s^(α+1)).
pub fn split_alpha(method: Method, alpha: f64) -> (i32, f64) {
    if method == Method::RefinedOustaloup {
        let n = alpha.floor();
        return (n as i32, alpha - n);
    }
    if alpha.abs() > 1.0 {
        let n = alpha.signum();
        (n as i32, alpha - n)
    } else {
        (0, alpha)
    }
}

/// Removes zeros at s = 0 of `h` against integrator poles of the integer part `s^n` (n < 0).
fn cancel_origin_zero(mut h: Zpk, mut n: i32) -> (Zpk, i32) {
    while n < 0 {
        match h.zeros.iter().position(|z| z.norm() == 0.0) {
            Some(i) => {
                h.zeros.swap_remove(i);
                n += 1;
            }
            None => break,
        }
    }
    (h, n)
}

/// Exact `(jω)^α`, the ideal operator a realization is compared against.
pub fn ideal_response(alpha: f64, w: f64) -> num_complex::Complex64 {
    num_complex::Complex64::from_polar(w.powf(alpha), alpha * std::f64::consts::FRAC_PI_2)
}

/// Magnitude (dB) and phase (degrees, wrapped to (−180, 180]) error of `h` against `s^α` at
/// `w` rad/s: `20 log10 |h/s^α|` and `arg(h/s^α)`.
pub fn response_error(h: &Zpk, alpha: f64, w: f64) -> (f64, f64) {
    let r = h.freq_response(w) / ideal_response(alpha, w);
    (20.0 * r.norm().log10(), r.arg().to_degrees())
}

/// Checks a band [ωb, ωh] in rad/s: ωb > 0 and ωh above it.
pub(crate) fn check_band(wb: f64, wh: f64) -> Result<()> {
    crate::error::check_positive("wb", wb)?;
    if !(wh.is_finite() && wh > wb) {
        return Err(Error::param(
            "wh",
            wh,
            format!("a frequency above wb = {} rad/s", crate::error::Num(wb)),
        ));
    }
    Ok(())
}

fn require_ts(method: Method, ts: Option<f64>) -> Result<f64> {
    ts.ok_or_else(|| {
        Error::param(
            "ts",
            "none (--continuous)",
            format!("a sample period > 0: {method} is a discrete method"),
        )
    })
}
