//! Matignon's stability test for commensurate-order fractional systems (thesis 3.4.1,
//! eq 3.83–3.86), and the search for a commensurate order.
//!
//! A characteristic pseudo-polynomial Σ aₖ s^{kq} is a polynomial in λ = s^q. The system is
//! (BIBO / asymptotically) stable iff every root λᵢ satisfies |arg λᵢ| > qπ/2, for 0 < q ≤ 2
//! (q = 1 is the Hurwitz test; a root at λ = 0 is never stable).
//!
//! Limits, honestly: exponents written with d decimals give q as small as 10^{−d}, and the
//! λ-polynomial's degree is (highest exponent)/q — e.g. λ = −0.9799 in a third-order loop gives
//! degree ≈ 40 000. Roots of such polynomials are neither cheap nor accurate, so the degree is
//! capped at [`MAX_DEGREE`]; beyond it use the exact frequency-domain analysis
//! (`lti::margins` on a `FrequencyModel`), or round the exponents to fewer decimals.

use std::f64::consts::FRAC_PI_2;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_positive};
use crate::lti::poly;

/// Highest λ-polynomial degree the test accepts.
pub const MAX_DEGREE: usize = 400;

/// Outcome of Matignon's test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MatignonReport {
    /// The commensurate order q (λ = s^q).
    pub q: f64,
    /// Roots in λ.
    pub roots: Vec<Complex64>,
    /// min over roots of |arg λᵢ| − qπ/2, in radians: positive iff stable (infinite when the
    /// polynomial has no roots).
    pub margin: f64,
    /// Whether every root lies in the stable sector |arg λ| > qπ/2.
    pub stable: bool,
}

/// Matignon's test for the polynomial in λ = s^q with coefficients `coeffs` (descending
/// powers of λ), 0 < q ≤ 2.
pub fn matignon(q: f64, coeffs: &[f64]) -> Result<MatignonReport> {
    if !(q.is_finite() && q > 0.0 && q <= 2.0) {
        return Err(Error::param("q", q, "a commensurate order in (0, 2]"));
    }
    if let Some(c) = coeffs.iter().find(|c| !c.is_finite()) {
        return Err(Error::param("coeffs", c, "finite coefficients"));
    }
    let trimmed = poly::trim_leading(coeffs, 0.0);
    if trimmed.is_empty() {
        return Err(Error::param(
            "coeffs",
            "all zero",
            "a non-zero characteristic polynomial",
        ));
    }
    if trimmed.len() - 1 > MAX_DEGREE {
        return Err(Error::param(
            "degree in λ",
            trimmed.len() - 1,
            format!("at most {MAX_DEGREE} (use the frequency-domain margins instead)"),
        ));
    }
    let roots = poly::roots(trimmed);
    let limit = q * FRAC_PI_2;
    let margin = roots
        .iter()
        .map(|r| {
            if r.norm() == 0.0 {
                -limit // the origin is on the boundary of every sector: never stable
            } else {
                r.arg().abs() - limit
            }
        })
        .fold(f64::INFINITY, f64::min);
    Ok(MatignonReport {
        q,
        roots,
        margin,
        stable: margin > 0.0,
    })
}

/// A commensurate order and each exponent as an integer multiple of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Commensurate {
    /// The order q: every exponent is an integer multiple of it, q ≤ 2.
    pub q: f64,
    /// `exponents[i] = multiples[i] · q` (after shifting so the smallest exponent is 0).
    pub multiples: Vec<u64>,
    /// The shift subtracted from every exponent (the smallest exponent), i.e. the
    /// pseudo-polynomial was multiplied by s^{−shift}, which moves no roots off the origin.
    pub shift: f64,
}

/// Finds the commensurate order of a set of exponents: each (after subtracting the smallest)
/// is approximated by the continued-fraction convergent p/d with d ≤ `max_denominator` within
/// `tol`; then q = gcd(numerators over the common denominator) / lcm(denominators), reduced by
/// an integer factor if needed so that q ≤ 2.
///
/// Errors when an exponent has no such rational approximation (e.g. √2 with small
/// denominators) or the common denominator overflows.
pub fn commensurate_order(
    exponents: &[f64],
    max_denominator: u64,
    tol: f64,
) -> Result<Commensurate> {
    check_positive("tol", tol)?;
    if max_denominator == 0 {
        return Err(Error::param("max_denominator", 0, "an integer ≥ 1"));
    }
    if exponents.is_empty() {
        return Err(Error::param("exponents", "none", "at least one exponent"));
    }
    if let Some(e) = exponents.iter().find(|e| !e.is_finite()) {
        return Err(Error::param("exponents", e, "finite numbers"));
    }
    let shift = exponents.iter().copied().fold(f64::INFINITY, f64::min);
    let mut fracs = Vec::with_capacity(exponents.len());
    for &e in exponents {
        let x = e - shift;
        let (p, d) = best_rational(x, max_denominator);
        if (x - p as f64 / d as f64).abs() > tol {
            return Err(Error::param(
                "exponent",
                e,
                format!(
                    "a rational number with denominator ≤ {max_denominator} (within {tol:e}); \
                     best found {p}/{d}"
                ),
            ));
        }
        fracs.push((p, d));
    }
    let overflow = || {
        Error::param(
            "exponents",
            format!("{exponents:?}"),
            "a common denominator below 2^63",
        )
    };
    let mut lcm: u64 = 1;
    for &(_, d) in &fracs {
        lcm = lcm.checked_mul(d / gcd(lcm, d)).ok_or_else(overflow)?;
    }
    let nums: Vec<u64> = fracs
        .iter()
        .map(|&(p, d)| p.checked_mul(lcm / d).ok_or_else(overflow))
        .collect::<Result<_>>()?;
    let g = nums.iter().copied().fold(0, gcd);
    if g == 0 {
        // All exponents equal: a constant pseudo-polynomial, any order describes it.
        return Ok(Commensurate {
            q: 1.0,
            multiples: vec![0; nums.len()],
            shift,
        });
    }
    let mut q = g as f64 / lcm as f64;
    let mut multiples: Vec<u64> = nums.iter().map(|n| n / g).collect();
    if q > 2.0 {
        let k = (q / 2.0).ceil();
        q /= k;
        multiples.iter_mut().for_each(|m| *m *= k as u64);
    }
    Ok(Commensurate {
        q,
        multiples,
        shift,
    })
}

/// Matignon's test on a pseudo-polynomial given as (coefficient, exponent of s) terms, e.g.
/// the characteristic equation of a fractional loop. Terms with equal exponents add.
pub fn matignon_pseudo(
    terms: &[(f64, f64)],
    max_denominator: u64,
    tol: f64,
) -> Result<MatignonReport> {
    let exps: Vec<f64> = terms.iter().map(|t| t.1).collect();
    let com = commensurate_order(&exps, max_denominator, tol)?;
    let degree = com.multiples.iter().copied().max().unwrap_or(0) as usize;
    if degree > MAX_DEGREE {
        return Err(Error::param(
            "degree in λ = s^q",
            degree,
            format!(
                "at most {MAX_DEGREE} (q = {} is too fine; use the frequency-domain margins, \
                 or give the exponents with fewer decimals)",
                com.q
            ),
        ));
    }
    let mut coeffs = vec![0.0; degree + 1];
    for (&(c, _), &m) in terms.iter().zip(com.multiples.iter()) {
        if !c.is_finite() {
            return Err(Error::param("coefficient", c, "finite numbers"));
        }
        coeffs[degree - m as usize] += c;
    }
    matignon(com.q, &coeffs)
}

/// Best rational approximation p/d of x ≥ 0 with d ≤ max_d (continued-fraction convergents and
/// the last semiconvergent).
fn best_rational(x: f64, max_d: u64) -> (u64, u64) {
    let (mut p0, mut d0, mut p1, mut d1) = (0u64, 1u64, 1u64, 0u64);
    let mut r = x;
    for _ in 0..64 {
        let a = r.floor();
        if a > 1e15 {
            break;
        }
        let a = a as u64;
        let Some(d2) = a.checked_mul(d1).and_then(|v| v.checked_add(d0)) else {
            break;
        };
        let Some(p2) = a.checked_mul(p1).and_then(|v| v.checked_add(p0)) else {
            break;
        };
        if d2 > max_d {
            // Semiconvergent with the largest allowed denominator, if it is closer.
            let k = (max_d - d0) / d1.max(1);
            let (ps, ds) = (p0 + k * p1, d0 + k * d1);
            if d1 > 0 && ds > 0 {
                let err_s = (x - ps as f64 / ds as f64).abs();
                let err_c = (x - p1 as f64 / d1 as f64).abs();
                if err_s < err_c {
                    return (ps, ds);
                }
            }
            break;
        }
        (p0, d0, p1, d1) = (p1, d1, p2, d2);
        let frac = r - a as f64;
        if frac.abs() < 1e-12 {
            break;
        }
        r = 1.0 / frac;
    }
    if d1 == 0 {
        (x.round() as u64, 1)
    } else {
        (p1, d1)
    }
}

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rational_approximations() {
        assert_eq!(best_rational(0.9799, 10_000), (9799, 10_000));
        assert_eq!(best_rational(0.5, 100), (1, 2));
        assert_eq!(best_rational(std::f64::consts::PI, 200), (355, 113));
        assert_eq!(best_rational(2.0, 10), (2, 1));
    }
}
