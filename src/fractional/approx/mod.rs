//! Approximations of the fractional operator s^α (any α in (-2, 2), either sign), each
//! realized as zeros/poles/gain and as second-order sections.
//!
//! α is the exponent of s: α < 0 integrates (s^-0.9 is a fractional integral of order 0.9).
//! Continuous methods (Oustaloup, refined Oustaloup, Carlson, Matsuda) are discretized by a
//! chosen rule; direct methods (Muir's recursive Tustin, CFE and PSE of a generating function)
//! are discrete by construction.

mod muir;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lti::{Discretization, Sos, Zpk, discretize};

pub use muir::muir;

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
    /// Implicit Adams.
    Adams,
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

/// Realizes `spec` at sample period `ts` (discrete), or continuous when `ts` is `None` (only
/// for continuous methods).
pub fn realize(spec: &ApproxSpec, ts: Option<f64>) -> Result<Realization> {
    crate::error::check_range("alpha", spec.alpha, -2.0, 2.0)?;
    if spec.alpha.abs() >= 2.0 {
        return Err(Error::param(
            "alpha",
            spec.alpha,
            "a finite number in (-2, 2)",
        ));
    }
    if spec.order == 0 {
        return Err(Error::param("order", 0, "an integer ≥ 1"));
    }
    if let Some(ts) = ts {
        crate::error::check_positive("ts", ts)?;
    }
    let zpk = match spec.method {
        Method::Muir => muir(spec.alpha, spec.order, require_ts(spec.method, ts)?)?,
        m => {
            return Err(Error::param(
                "method",
                m,
                "a method implemented in this build",
            ));
        }
    };
    let zpk = match (spec.method.is_continuous(), ts) {
        (true, Some(ts)) => discretize(&zpk, ts, spec.discretization)?,
        _ => zpk,
    };
    Ok(Realization::from_zpk(zpk))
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
